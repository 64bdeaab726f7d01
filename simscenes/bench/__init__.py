"""The bench: what judges and sweeps any relocalizer, whoever made it, and names none.

``poses`` (the poses file every method writes and the judge reads), ``judge`` and ``metrics``
(poses files against a dataset), ``plots`` (the pictures of a judgement), ``methods`` (the
``Method`` interface, the views a method may see, the entry-point registry, ``sift-pnp`` and
command methods) and ``ablate`` (sweeps of methods x settings x variants x seeds)."""
