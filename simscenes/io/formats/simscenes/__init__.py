"""The simscenes dataset format, in one place: ``layout`` (folders, file names, versions),
``writer`` (a frame's files and ``dataset.json``), ``manifest`` (the per-frame records, their
checks and the dataset's manifest digest) and ``reader`` (``SimscenesDataset``, versions 1 and 2).
The specification is docs/FORMAT.md.
"""

from .reader import SimscenesDataset

__all__ = ["SimscenesDataset"]
