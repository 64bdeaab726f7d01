"""Shared pieces of the real-dataset readers: the sidecar, sequence grouping, images. (Labels from
measured depth and points are ``io/registration.py``.)"""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np

from .. import files

#: Optional file an exporter writes next to the data: intrinsics in this package's pixel
#: convention, scene kind and name (see docs/FORMAT.md, "Exported layouts").
SIDECAR = "simscenes.json"


def read_sidecar(root: Path) -> dict:
    p = Path(root) / SIDECAR
    return files.read_json(p) if p.is_file() else {}


def read_rgb(path: Path, size_hw: tuple[int, int] | None = None) -> np.ndarray:
    """8-bit RGB from PNG or JPEG, optionally resized (area filter) to ``size_hw``."""
    if not Path(path).is_file():
        raise files.DatasetFileError(f"missing file: {path}")
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise files.DatasetFileError(f"unreadable or corrupt image: {path}")
    img = np.ascontiguousarray(img[..., ::-1])
    return img if size_hw is None else resize_rgb(img, size_hw)


def resize_rgb(img: np.ndarray, size_hw: tuple[int, int]) -> np.ndarray:
    """Area-filtered resize to (H, W); pixel centres map exactly (``geometry.scale_intrinsics``)."""
    if img.shape[:2] == tuple(size_hw):
        return img
    return cv2.resize(img, (size_hw[1], size_hw[0]), interpolation=cv2.INTER_AREA)


_SEQ_RE = re.compile(r"^(?P<seq>.+?)[-_]?frame[-_]?\d+$")


def sequence_of(key: str) -> str:
    """Sequence name from a flat frame name: ``seq-01-frame-000012`` -> ``seq-01``,
    ``seq1_frame00001`` -> ``seq1``; names without a sequence part -> ``all``."""
    m = _SEQ_RE.match(key)
    return m.group("seq") if m else "all"


def frame_key(name: str) -> str:
    """Pairing key of a file: its name up to the first dot (``seq-01-frame-000000.color.png``)."""
    return name.split(".", 1)[0]


def scene_kind_from_centres(centres_N3: np.ndarray) -> str:
    """``outdoor`` when the camera centres span more than 25 m, else ``indoor`` (picks recalls)."""
    c = np.asarray(centres_N3, dtype=np.float64).reshape(-1, 3)
    return "outdoor" if len(c) and float(np.ptp(c, axis=0).max()) > 25.0 else "indoor"
