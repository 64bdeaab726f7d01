"""The validation gate: the checks every reader's poses, intrinsics and image sizes pass (the
``Dataset`` base runs them on what any reader returns, ``load_dataset`` on what a reader
declares), so no format serves a pose or a K that another would refuse."""

from __future__ import annotations

import numpy as np

from .. import geometry as geo
from ..errors import DatasetFileError, GeometryError

POSE_TOL = 1e-4  # orthonormality and det of a read rotation (readers snap rounded text within it)
MAX_TRANSLATION_M = 1e9  # beyond Earth-centred coordinates: a camera this far is a corrupt number


def pose(T, where: str) -> np.ndarray:
    """``T`` as a finite rigid 4x4 camera-to-world transform (rotation orthonormal with det +1
    within ``POSE_TOL``, position within ``MAX_TRANSLATION_M``); else ``DatasetFileError`` naming ``where``."""
    try:
        T = geo.check_pose(np.asarray(T, dtype=np.float64), tol=POSE_TOL, name=where)
    except (GeometryError, TypeError, ValueError) as err:
        raise DatasetFileError(f"{err} (not a rigid camera pose)") from None
    if np.abs(T[:3, 3]).max() > MAX_TRANSLATION_M:
        raise DatasetFileError(f"{where}: camera position {T[:3, 3].tolist()} is beyond {MAX_TRANSLATION_M:g} m")
    return T


def image_size(size_hw, where: str) -> tuple[int, int]:
    """(H, W) of 1..65535 pixels a side; else ``DatasetFileError``."""
    try:
        H, W = (int(v) for v in size_hw)
    except (TypeError, ValueError):
        raise DatasetFileError(f"{where}: image size {size_hw!r} is not (height, width)") from None
    if not (1 <= H <= 65535 and 1 <= W <= 65535):
        raise DatasetFileError(f"{where}: image size {(H, W)} is not 1..65535 pixels a side")
    return H, W


def intrinsics(K, size_hw, where: str) -> np.ndarray:
    """``K`` as a pinhole matrix for images of ``size_hw``: finite 3x3, positive focal lengths,
    last row 0 0 1, principal point inside the image; else ``DatasetFileError``."""
    try:
        K = np.asarray(K, dtype=np.float64)
    except (TypeError, ValueError):
        raise DatasetFileError(f"{where}: intrinsics {K!r} are not a 3x3 matrix of numbers") from None
    H, W = size_hw
    if K.shape != (3, 3) or not np.isfinite(K).all():
        raise DatasetFileError(f"{where}: intrinsics must be a finite 3x3 matrix, got {K.tolist()}")
    if not (K[0, 0] > 0 and K[1, 1] > 0) or not np.array_equal(K[2], [0.0, 0.0, 1.0]) or K[1, 0] != 0:
        raise DatasetFileError(f"{where}: not a pinhole K (fx, fy > 0, last row 0 0 1): {K.tolist()}")
    if not (0 <= K[0, 2] <= W and 0 <= K[1, 2] <= H):
        raise DatasetFileError(f"{where}: principal point ({K[0, 2]:g}, {K[1, 2]:g}) lies outside the {W}x{H} image")
    return K


def unique(names, where: str) -> None:
    """Refuse two frames of one name (two poses for one image)."""
    seen = set()
    for n in names:
        if n in seen:
            raise DatasetFileError(f"{where}: two frames are named {n!r}; one image, one pose")
        seen.add(n)
