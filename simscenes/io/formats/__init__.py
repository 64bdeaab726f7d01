"""Dataset readers by format, and detection of a folder's format."""
from __future__ import annotations

from pathlib import Path

from .. import files
from ..dataset import Dataset, SimscenesDataset
from .cambridge import CambridgeDataset, is_cambridge
from .dsac import DsacDataset, is_dsac
from .sevenscenes import SevenScenesDataset, is_7scenes
from .twelvescenes import TwelveScenesDataset, is_12scenes

READERS = {
    "simscenes": SimscenesDataset,
    "7scenes": SevenScenesDataset,
    "12scenes": TwelveScenesDataset,
    "cambridge": CambridgeDataset,
    "dsac": DsacDataset,
}
FORMATS = ("auto",) + tuple(READERS)


def detect_format(root: str | Path) -> str:
    """Name of the format of a dataset folder, from the files it holds."""
    root = Path(root)
    if not root.is_dir():
        raise files.DatasetFileError(f"dataset folder not found: {root}")
    if (root / "dataset.json").is_file():
        return "simscenes"
    for name, probe in (("7scenes", is_7scenes), ("12scenes", is_12scenes), ("cambridge", is_cambridge),
                        ("dsac", is_dsac)):
        if probe(root):
            return name
    raise files.DatasetFileError(
        f"{root}: no known dataset format (simscenes dataset.json; 7Scenes TrainSplit.txt/TestSplit.txt; "
        "12Scenes info.txt + data/; Cambridge dataset_train.txt + reconstruction.nvm; DSAC* train/rgb)")


def open_dataset(root: str | Path, format: str = "auto", **kw) -> Dataset:
    if format not in FORMATS:
        raise ValueError(f"unknown dataset format {format!r}; use one of {FORMATS}")
    name = detect_format(root) if format == "auto" else format
    if not Path(root).is_dir():
        raise files.DatasetFileError(f"dataset folder not found: {root}")
    return READERS[name](root, **kw)
