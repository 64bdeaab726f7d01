"""Dataset readers by format name, format detection, and ``load_dataset``.

``READERS`` is the only list of formats: detection tries each reader's ``detect(root)`` in
this order. A new reader is one module with a ``Dataset`` subclass (``format``, ``signature``,
``detect``, ``_read``, ``_pose``) plus one entry here.
"""

from __future__ import annotations

from pathlib import Path

from ...errors import ConfigError, DatasetFileError
from ..dataset import Dataset
from ..noise import LabelNoise
from .cambridge import CambridgeDataset
from .colmap import ColmapDataset
from .dsac import DsacDataset
from .sevenscenes import SevenScenesDataset
from .simscenes import SimscenesDataset
from .twelvescenes import TwelveScenesDataset

READERS: dict[str, type[Dataset]] = {
    "simscenes": SimscenesDataset,
    "7scenes": SevenScenesDataset,
    "12scenes": TwelveScenesDataset,
    "cambridge": CambridgeDataset,
    "dsac": DsacDataset,
    "colmap": ColmapDataset,
}
FORMATS = ("auto",) + tuple(READERS)


def detect_format(root: str | Path) -> str:
    """Name of the format of a dataset folder, from the files it holds."""
    root = Path(root)
    if not root.is_dir():
        raise DatasetFileError(f"dataset folder not found: {root}")
    for name, reader in READERS.items():
        if reader.detect(root):
            return name
    known = "; ".join(f"{name}: {r.signature}" for name, r in READERS.items())
    raise DatasetFileError(f"{root}: no known dataset format ({known})")


def load_dataset(
    path: str | Path,
    format: str = "auto",
    sparsity: str = "dense",
    labels: str = "observed",
    label_stride: int = 1,
    seed: int = 0,
    label_noise: LabelNoise | dict | None = None,
) -> Dataset:
    """Open a dataset folder in any supported format (``auto``: detected from its files; or one of
    ``READERS``). Sparsity, label policy and label noise (``io.noise.LabelNoise`` or its dict)
    apply on load."""
    if format not in FORMATS:
        raise ConfigError(f"unknown dataset format {format!r}; use one of {FORMATS}")
    if not Path(path).is_dir():
        raise DatasetFileError(f"dataset folder not found: {path}")
    name = detect_format(path) if format == "auto" else format
    ds = READERS[name](path, sparsity=sparsity, labels=labels, label_stride=label_stride, seed=seed)
    ds.check()
    if label_noise is not None:
        ds.label_noise = label_noise if isinstance(label_noise, LabelNoise) else _noise(label_noise)
    return ds


def _noise(spec: dict) -> LabelNoise:
    from pydantic import ValidationError

    try:
        return LabelNoise.model_validate(spec)
    except ValidationError as err:
        raise ConfigError(f"label_noise: {err.errors()[0]['msg']} ({spec})") from None
