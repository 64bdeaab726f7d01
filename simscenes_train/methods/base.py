"""What a relocalization method is, for ``ablate`` and ``evaluate``.

A method **fits** on a training view (``views.training_view``: the training split alone; labels
under the cell's sparsity, label policy and noise for methods that learn from labels, and the
training poses), writing what it needs into a run folder, and **localizes** queries
(``views.Query``: images and intrinsics only), writing poses files (``simscenes.bench.poses``). Every
method is judged by its poses alone (``judge.py``), so rows of different methods compare.
"""

from __future__ import annotations

from pathlib import Path

from .views import Query


class Method:
    """Base of the methods (one file each, one entry in ``METHODS``; command methods are made
    from a YAML stanza)."""

    name = "?"
    #: sparsity, label policy and label noise apply to it (a method that uses no labels shows
    #: those axes as "not applicable" in reports, and its fits are shared across them)
    uses_labels = True
    #: a sweep's variants (our network's ablations: training overrides, estimators) apply to it
    uses_variants = False
    cpus, gpus = 1, 0  # what one cell of it holds on a Ray cluster
    #: the layout its commands read (``command`` methods): the runner exports the views in it;
    #: None: it reads the views themselves (in this process)
    layout: str | None = None

    def identity(self) -> dict:
        """Everything that changes what ``fit`` computes (with the training data's digest and the
        seed, the key of its run folder)."""
        raise NotImplementedError

    def fit(self, train_view: Path, run: Path, seed: int) -> None:
        """Map the scene from the training view into ``run`` (resumable: a finished fit is kept)."""
        raise NotImplementedError

    def localize(self, queries: list[Query], run: Path, out: Path, data: Path | None = None) -> dict[str, Path]:
        """Poses of every query: ``{estimator: poses file}`` (one entry, the method's name, for a
        method with one estimator), written into ``out``. ``data``: the queries' folder in the
        method's ``layout`` (the query view itself when it has none)."""
        raise NotImplementedError
