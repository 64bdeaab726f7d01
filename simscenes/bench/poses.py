"""The poses file every method writes and the evaluator reads: one line per frame,

    split seq index T_wc[0,0] ... T_wc[3,3] ms

(the 16 entries of the 4x4 camera-to-world pose, row-major, OpenCV camera, metres; then the
frame's localization time in ms, >= 0, or ``nan`` where it was not measured: ``convert-poses``
of a log without times; the evaluator counts those frames as ``untimed_frames``). A frame the
method could not localize has ``nan`` for all 16 entries (it counts as a failure: infinite
error). Lines starting with ``#`` are comments. Entries are written with 17 significant digits,
so a pose read back is the one written, bit for bit. ``read_poses`` checks a file against the
frames it must cover and names the first bad line.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from simscenes import geometry as geo
from simscenes.errors import DataError
from simscenes.io import files

HEADER = (
    "# simscenes poses: split seq index then T_wc (4x4 camera-to-world, OpenCV camera, metres) "
    "row-major (nan: not localized), then inference ms"
)
RIGID_TOL = 1e-4  # a pose's rotation must be orthonormal to this (a method's float32 output passes)

Key = tuple[str, str, int]


def write_poses(path: str | Path, rows: list[tuple[Key, np.ndarray | None, float]]) -> Path:
    """Write ``(key, T_wc or None, ms)`` rows atomically."""
    lines = [HEADER]
    for (split, seq, index), T, ms in rows:
        vals = ["nan"] * 16 if T is None else [f"{v:.17g}" for v in np.asarray(T, np.float64).ravel()]
        lines.append(f"{split} {seq} {int(index)} " + " ".join(vals) + f" {float(ms):.3f}")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    files.atomic_write_text(path, "\n".join(lines) + "\n")
    return Path(path)


def read_poses(path: str | Path, expect: list[Key] | None = None) -> dict[Key, tuple[np.ndarray | None, float]]:
    """``{key: (T_wc or None, ms)}``; ``DataError`` naming the file and line for anything malformed:
    wrong field count, non-numbers, a pose that is not rigid, a frame twice, and (with
    ``expect``) a frame missing or one that is not asked for."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"poses file not found: {path}")
    out: dict = {}
    for n, line in enumerate(files.read_text(path).splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        f = line.split()
        where = f"{path}:{n}"
        if len(f) != 20:
            raise DataError(f"{where}: expected 20 fields (split seq index, 16 pose entries, ms), got {len(f)}")
        try:
            key = (f[0], f[1], int(f[2]))
            vals = np.array([float(v) for v in f[3:19]])
            ms = float(f[19])
        except ValueError:
            raise DataError(f"{where}: not numbers where numbers belong: {line.strip()[:120]!r}") from None
        if not (ms >= 0 and math.isfinite(ms)) and not math.isnan(ms):
            raise DataError(f"{where}: the time of {key} is {ms} ms; a time is >= 0, or nan where it was not measured")
        if key in out:
            raise DataError(f"{where}: frame {key} appears twice")
        if np.isnan(vals).all():
            out[key] = (None, ms)
            continue
        T = vals.reshape(4, 4)
        if not np.isfinite(T).all() or not geo.is_rotation(T[:3, :3], RIGID_TOL) or not np.allclose(T[3], [0, 0, 0, 1]):
            raise DataError(f"{where}: the pose of {key} is not a rigid 4x4 camera-to-world matrix")
        out[key] = (T, ms)
    if expect is not None:
        want = set(expect)
        missing, extra = sorted(want - set(out)), sorted(set(out) - want)
        if missing:
            raise DataError(f"{path}: {len(missing)} frame(s) without a pose line, e.g. {missing[0]}")
        if extra:
            raise DataError(f"{path}: {len(extra)} line(s) for frames not asked for, e.g. {extra[0]}")
    return out


def from_dsac_log(log: str | Path, data: str | Path, split: str, out: str | Path, overwrite: bool = False) -> int:
    """Write the poses of a DSAC* (``test.py``), ACE (``test_ace.py``) or hloc (``localize_sfm``
    with ``--prepend_camera_name``) pose log as a simscenes poses file; returns the number of
    frames. Their lines are ``FILE qw qx qy qz tx ty tz ...`` with (q, t) the world-to-camera pose
    and FILE ``SEQ-frame-NNNNNN.color.png`` as our ``dsac`` export names it (the 7scenes export's
    sequences are mapped back through its sidecar) or ``[SPLIT/]SEQ/frame-NNNNNN.png`` as the
    ``colmap`` export does. ``out`` is a new file outside ``data`` (or ``overwrite``)."""
    import re

    from scipy.spatial.transform import Rotation

    from simscenes.io import gate
    from simscenes.io.formats.common import read_sidecar

    gate.output_file(out, [data], overwrite)
    seqs = {k.split("/", 1)[1]: v.split("/", 1)[1] for k, v in read_sidecar(Path(data)).get("sequences", {}).items()
            if k.startswith(f"{split}/")}  # fmt: skip
    name = re.compile(r"^(?P<seq>.+?)-frame-(?P<index>\d+)(?:\.color)?\.png$")
    colmap = re.compile(r"^(?:.*/)?(?P<seq>[^/]+)/frame-(?P<index>\d+)\.png$")
    rows = []
    for n, line in enumerate(files.read_text(log).splitlines(), 1):
        f = line.split()
        if not f:
            continue
        m = (name.match(Path(f[0]).name) or colmap.match(f[0])) if f else None
        if not m or len(f) < 8:
            raise DataError(
                f"{log}:{n}: not a DSAC*/ACE/hloc pose line (FILE qw qx qy qz tx ty tz ...): {line.strip()[:100]!r}"
            )
        try:
            qw, qx, qy, qz, tx, ty, tz = (float(v) for v in f[1:8])
        except ValueError:
            raise DataError(f"{log}:{n}: not numbers where the quaternion and translation belong") from None
        T_cw = geo.make_pose(Rotation.from_quat([qx, qy, qz, qw]).as_matrix(), np.array([tx, ty, tz]))
        rows.append(((split, seqs.get(m["seq"], m["seq"]), int(m["index"])), geo.invert_pose(T_cw), float("nan")))
    write_poses(out, rows)
    return len(rows)
