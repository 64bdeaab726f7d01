"""Camera trajectories from files: 7-Scenes sequence folders, TUM files, N x 16 matrix files.

Every reader returns camera-to-world poses T_wc (N, 4, 4) in metres with the OpenCV camera
(x right, y down, z forward) and timestamps in seconds, or None where the format has none.

- ``7scenes``: a folder of ``frame-XXXXXX.pose.txt``, each a 4x4 camera-to-world matrix (the
  7-Scenes and 12-Scenes convention; OpenCV camera).
- ``tum``: lines ``timestamp tx ty tz qx qy qz qw`` (TUM RGB-D benchmark): the camera's
  position and orientation in the world, quaternion in (x, y, z, w) order, camera-to-world;
  ``#`` starts a comment.
- ``matrix``: one pose a line, 16 numbers, row-major camera-to-world (our `localize` output
  without its leading fields reads the same way).
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from . import geometry as geo
from .errors import TrajectoryError
from .io import files

_FRAME = re.compile(r"frame-(\d+)\.pose\.txt$")


@dataclass
class PoseFile:
    """Poses (N, 4, 4) T_wc and timestamps (N,) seconds or None, read from ``source``."""

    source: Path
    format: str
    poses: np.ndarray
    timestamps: np.ndarray | None


def _numbers(path: Path, per_line: int) -> list[tuple[int, list[float]]]:
    rows = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        line = line.split("#", 1)[0].strip().replace(",", " ")
        if not line:
            continue
        try:
            vals = [float(v) for v in line.split()]
        except ValueError:
            raise TrajectoryError(f"{path}, line {n}: not numbers: {line[:60]!r}") from None
        if len(vals) != per_line:
            raise TrajectoryError(f"{path}, line {n}: {len(vals)} numbers, expected {per_line}")
        rows.append((n, vals))
    if not rows:
        raise TrajectoryError(f"{path}: no poses")
    return rows


def _checked(path: Path, n: int, T: np.ndarray) -> np.ndarray:
    if not np.all(np.isfinite(T)):
        raise TrajectoryError(f"{path}, pose at line {n}: not finite")
    if not geo.is_rotation(T[:3, :3], 1e-4):
        raise TrajectoryError(f"{path}, pose at line {n}: the rotation part is not a rotation matrix")
    if not np.allclose(T[3], [0, 0, 0, 1], atol=1e-6):
        raise TrajectoryError(f"{path}, pose at line {n}: last row {T[3].tolist()} is not [0, 0, 0, 1]")
    return T


def read_tum(path: Path) -> PoseFile:
    poses, stamps = [], []
    for n, (t, tx, ty, tz, qx, qy, qz, qw) in _numbers(path, 8):
        q = np.array([qx, qy, qz, qw])
        if not 0.9 < np.linalg.norm(q) < 1.1:
            raise TrajectoryError(f"{path}, line {n}: quaternion norm {np.linalg.norm(q):.3f} is not 1")
        poses.append(_checked(path, n, geo.make_pose(Rotation.from_quat(q).as_matrix(), np.array([tx, ty, tz]))))
        stamps.append(t)
    return PoseFile(path, "tum", np.stack(poses), np.array(stamps))


def read_matrix(path: Path) -> PoseFile:
    poses = [_checked(path, n, np.array(v).reshape(4, 4)) for n, v in _numbers(path, 16)]
    return PoseFile(path, "matrix", np.stack(poses), None)


def _seven_files(folder: Path) -> list[Path]:
    files = sorted((p for p in folder.iterdir() if _FRAME.search(p.name)), key=lambda p: int(_FRAME.search(p.name)[1]))
    if not files:
        raise TrajectoryError(f"{folder}: no frame-*.pose.txt files (not a 7-Scenes sequence folder)")
    return files


def read_7scenes(folder: Path) -> PoseFile:
    poses = []
    for p in _seven_files(folder):
        rows = _numbers(p, 4)
        if len(rows) != 4:
            raise TrajectoryError(f"{p}: {len(rows)} rows, expected a 4x4 matrix")
        poses.append(_checked(p, rows[0][0], np.array([v for _, v in rows])))
    return PoseFile(folder, "7scenes", np.stack(poses), None)


READERS = {"7scenes": read_7scenes, "tum": read_tum, "matrix": read_matrix}


def detect(path: Path) -> str:
    """The format of a trajectory source: a folder is 7-Scenes; a file by its numbers a line."""
    if path.is_dir():
        return "7scenes"
    lines = (line.split("#", 1)[0].split() for line in path.read_text().splitlines())
    first = next((f for f in lines if f), [])
    counts = {8: "tum", 16: "matrix"}
    if len(first) not in counts:
        raise TrajectoryError(f"{path}: {len(first)} numbers a line; TUM has 8, a matrix file 16")
    return counts[len(first)]


def read_trajectory(path: str | Path, fmt: str = "auto") -> PoseFile:
    """Poses of one sequence from a file or a 7-Scenes sequence folder."""
    path = Path(path)
    if not path.exists():
        raise TrajectoryError(f"trajectory not found: {path}")
    fmt = detect(path) if fmt == "auto" else fmt
    if fmt not in READERS:
        raise TrajectoryError(f"unknown trajectory format {fmt!r}; use one of {sorted(READERS)}")
    return READERS[fmt](path)


def source_sha256(path: Path) -> str:
    """sha256 of a trajectory file, or of a 7-Scenes folder's pose files (names and bytes)."""
    if not path.exists():
        raise ValueError(f"trajectory not found: {path}")
    h = hashlib.sha256()
    for p in _seven_files(path) if path.is_dir() else [path]:
        h.update(p.name.encode() + b"\0" + p.read_bytes())
    return h.hexdigest()


def write_tum(path: Path, poses: np.ndarray, timestamps: np.ndarray) -> None:
    """Poses (N, 4, 4) T_wc as a TUM file (timestamp tx ty tz qx qy qz qw)."""
    q = Rotation.from_matrix(poses[:, :3, :3]).as_quat()
    lines = ["# timestamp tx ty tz qx qy qz qw (camera-to-world, OpenCV camera)"]
    lines += [f"{t:.6f} " + " ".join(f"{v:.9f}" for v in (*T[:3, 3], *qi)) for t, T, qi in zip(timestamps, poses, q)]
    files.atomic_write_text(path, "\n".join(lines) + "\n")
