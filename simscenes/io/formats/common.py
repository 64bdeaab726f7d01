"""Shared pieces of the real-dataset readers: the sidecar, sequence grouping, images. (Labels from
measured depth and points are ``io/registration.py``.)"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Literal, Optional

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .. import files

#: Optional file an exporter writes next to the data: intrinsics in this package's pixel
#: convention, scene kind and name (see docs/FORMAT.md, "Exported layouts").
SIDECAR = "simscenes.json"


Row3 = list[float]


class _Open(BaseModel):
    model_config = ConfigDict(extra="allow", allow_inf_nan=False)


class DepthCameraSide(_Open):
    K: list[Row3] = Field(min_length=3, max_length=3)
    T_rgb_depth: list[list[float]] = Field(min_length=4, max_length=4)
    height: int = Field(gt=0, le=65535)
    width: int = Field(gt=0, le=65535)


class Sidecar(_Open):
    """What a reader takes from ``simscenes.json`` (the rest is description, kept as written)."""

    name: Optional[str] = None
    scene_kind: Optional[Literal["indoor", "outdoor"]] = None
    K: Optional[list[Row3]] = Field(None, min_length=3, max_length=3)
    depth_camera: Optional[DepthCameraSide] = None
    sequences: dict[str, str] = {}


def read_sidecar(root: Path) -> dict:
    """The folder's ``simscenes.json`` checked against ``Sidecar`` ({} when there is none); a
    malformed one is a ``DatasetFileError`` naming the field. Its matrices are checked as every
    reader's are (``io/validate.py``) where the reader uses them."""
    p = files.contained(root, Path(root) / SIDECAR)
    if not p.is_file():
        return {}
    data = files.read_json(p)
    try:
        Sidecar.model_validate(data)
        if isinstance(data.get("depth_camera"), dict):
            dc = data["depth_camera"]
            if any(len(r) != 3 for r in dc["K"]) or any(len(r) != 4 for r in dc["T_rgb_depth"]):
                raise ValueError("depth_camera: K must be 3x3 and T_rgb_depth 4x4")
        if data.get("K") is not None and any(len(r) != 3 for r in data["K"]):
            raise ValueError("K must be a 3x3 matrix")
    except ValidationError as err:
        e = err.errors()[0]
        where = ".".join(str(x) for x in e["loc"]) or "top level"
        raise files.DatasetFileError(f"{p}: {where}: {e['msg']}") from None
    except ValueError as err:
        raise files.DatasetFileError(f"{p}: {err}") from None
    return data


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
