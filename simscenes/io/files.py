"""Atomic file writes and strict readers for PNG, EXR and pose text files.

Every writer puts data under a temporary name in the target folder, then renames it,
so a killed process never leaves a half-written file under a final name; ``exclusive`` keeps
a second process from writing the same dataset or run folder at once.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import fcntl
import hashlib
import json
import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np

from .. import faults
from ..errors import DatasetFileError, FolderBusyError, GeometryError, SimscenesError

log = logging.getLogger(__name__)
_held: set[str] = set()  # folders this process holds through ``exclusive``


@contextmanager
def atomic_path(path: str | Path, durable: bool = False) -> Iterator[Path]:
    """A temporary path beside ``path`` (same extension) to write to; renamed onto ``path``
    when the block ends without error, removed when it raises. The one atomic-write helper.
    ``durable`` (completion markers, checkpoints): the data and the rename are on disk (fsync of
    the file, then of its folder) before the block returns, so a power cut cannot leave the name
    with lost content. Frames need it not: their meta.json records checksums a resume checks."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")
    try:
        yield tmp
        faults.at_write(path)
        if durable:
            _fsync(tmp, os.O_RDONLY)
        os.replace(tmp, path)
        if durable:
            _fsync(path.parent, os.O_RDONLY | os.O_DIRECTORY)
    except OSError as err:
        if err.filename is None:  # a failed write() names no file: name the one being written
            raise OSError(err.errno, err.strerror, str(path)) from None
        raise
    finally:
        tmp.unlink(missing_ok=True)


def _fsync(path: Path, flags: int) -> None:
    fd = os.open(path, flags)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def exclusive(folder: str | Path, what: str, wait: bool = False) -> Iterator[None]:
    """Hold ``folder`` for one writer while the block runs, creating it if missing (and removing
    it again if the block leaves it empty): ``flock`` on the folder itself, so no file is added
    to it, released when the block ends or the process dies. Held by another process:
    ``FolderBusyError`` naming ``what`` writes there, or with ``wait`` block until it is free.
    Re-entrant within a process. A file system without locks (some network mounts): a warning,
    and the block runs unguarded."""
    key = os.path.realpath(folder)
    if key in _held:
        yield
        return
    if os.path.exists(key) and not os.path.isdir(key):
        raise SimscenesError(f"{folder} is a file, not a folder; choose a folder to write to")
    created = not os.path.exists(key)
    os.makedirs(key, exist_ok=True)
    fd = os.open(key, os.O_RDONLY | os.O_DIRECTORY)
    ino = os.fstat(fd).st_ino
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except OSError as err:
            if err.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                log.warning("%s: cannot lock it (%s); a second writer would not be detected", key, err.strerror)
            else:
                raise FolderBusyError(
                    f"{folder} is being written by another process ({what}); wait for it to finish or stop it, "
                    "then run the same command again to resume, or choose another output folder"
                ) from None
        _held.add(key)
        try:
            yield
        finally:
            _held.discard(key)
            if created:  # refused before anything was written: remove the folder made for it
                with contextlib.suppress(OSError):  # written to, renamed or removed by the block: kept as is
                    if os.stat(key).st_ino == ino:
                        os.rmdir(key)  # only an empty folder
    finally:
        os.close(fd)  # releases the lock


def record(data: bytes) -> dict:
    """What a frame's ``meta.json`` records of one of its files: size and sha256."""
    return {"size": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def check_record(path: Path, rec: dict | None) -> None:
    """Raise ``DatasetFileError`` when ``path`` does not hold what its record says (size, sha256),
    or has no record (``None``): a file the layout records and its record does not is damage."""
    if rec is None:
        raise DatasetFileError(
            f"{path}: not recorded (its record in the frame's meta.json or in dataset.json is missing: damaged or "
            "edited); `simscenes verify --repair` re-renders it"
        )
    if not path.is_file():
        raise DatasetFileError(f"missing file: {path}")
    if not isinstance(rec, dict) or not isinstance(rec.get("size"), int) or not isinstance(rec.get("sha256"), str):
        raise DatasetFileError(f"{path}: its record ({rec!r}) is malformed")
    if path.stat().st_size != rec["size"] or hashlib.sha256(path.read_bytes()).hexdigest() != rec["sha256"]:
        raise DatasetFileError(
            f"{path}: damaged or edited (size or sha256 differs from its record in the frame's meta.json or in "
            "dataset.json); `simscenes verify --repair` re-renders it"
        )


def atomic_write_bytes(path: str | Path, data: bytes, durable: bool = False) -> dict:
    """Write ``data`` atomically (``durable``: see ``atomic_path``); returns its ``record``."""
    with atomic_path(path, durable) as tmp:
        tmp.write_bytes(data)
    return record(data)


def atomic_write_text(path: str | Path, text: str, durable: bool = False) -> dict:
    return atomic_write_bytes(path, text.encode(), durable)


def json_safe(obj):
    """``obj`` with every NaN or infinity (Python or numpy) as ``None``, numpy numbers as Python's:
    what JSON can hold (``json.dumps`` would write ``NaN`` / ``Infinity``, which is not JSON)."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (np.ndarray, np.generic)):
        return json_safe(obj.tolist())
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


def nulls_as_nan(d: dict) -> dict:
    """A ``json.loads`` object hook: ``null`` values (what ``json_safe`` wrote for a number that was
    not finite) read back as NaN."""
    return {k: float("nan") if v is None else v for k, v in d.items()}


def write_json(path: str | Path, obj, sort_keys: bool = True, durable: bool = False) -> dict:
    """``obj`` as JSON (NaN and infinity written as ``null``: ``json_safe``), atomically."""
    text = json.dumps(json_safe(obj), indent=1, sort_keys=sort_keys, allow_nan=False)
    return atomic_write_text(path, text + "\n", durable)


def write_csv(path: str | Path, rows: list[dict], fieldnames: list[str], durable: bool = False) -> None:
    """Rows of dicts as CSV with a header, written atomically (``durable``: see ``atomic_path``)."""
    with atomic_path(path, durable) as tmp, open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fieldnames)
        w.writeheader()
        w.writerows(rows)


def resume_csv(path: str | Path, fieldnames: list[str], keep_until: int):
    """An append-only CSV log (a ``step`` column first) resumed at step ``keep_until``: its rows
    up to that step are rewritten atomically (rows past it, which a resumed run redoes, and a
    line torn by a kill are dropped), then it is opened for appending. Returns (file, writer)."""
    path = Path(path)
    rows = []
    if path.is_file() and keep_until > 0:
        with open(path, newline="") as f:
            for r in csv.DictReader(f):
                complete = all(r.get(k) not in (None, "") for k in fieldnames)
                if complete and r["step"].isdigit() and int(r["step"]) <= keep_until:
                    rows.append({k: r[k] for k in fieldnames})
    write_csv(path, rows, fieldnames)
    f = open(path, "a", newline="")
    return f, csv.DictWriter(f, fieldnames=fieldnames)


def safe_name(name, source: str) -> str:
    """``name`` when it is one plain path component (a sequence or frame name read from a dataset
    file): not empty, no separator, ``.``/``..``, leading dot, NUL or newline, at most 255 bytes;
    else ``DatasetFileError`` naming ``source``."""
    ok = isinstance(name, str) and 0 < len(name.encode(errors="replace")) <= 255 and not name.startswith(".")
    if not ok or any(c in name for c in "/\\\0\n\r"):
        raise DatasetFileError(f"{source}: {name!r} is not a plain file or folder name; refused")
    return name


def inside(root: Path, name: str, source: str) -> Path:
    """``root / name`` for a path named inside a dataset file (``source``: which file and line);
    ``DatasetFileError`` when it would leave ``root`` (absolute, ``..``, or a link out of it) or
    holds a NUL or newline."""
    if not isinstance(name, str) or not name or any(c in name for c in "\0\n\r"):
        raise DatasetFileError(f"{source}: {name!r} is not a usable path; refused")
    root = Path(root).resolve()
    path = (root / name).resolve()
    if not path.is_relative_to(root):
        raise DatasetFileError(f"{source}: {name!r} points outside the dataset folder {root}; refused")
    return path


def contained(root: Path, path: Path) -> Path:
    """``path`` itself when, links followed, it stays inside ``root``; else ``DatasetFileError``."""
    real, top = os.path.realpath(path), os.path.realpath(root)
    if real != top and not real.startswith(top.rstrip(os.sep) + os.sep):
        raise DatasetFileError(f"{path} leads outside the dataset folder {top} (to {real}); refused")
    return Path(path)


def read_text(path: str | Path) -> str:
    """A text file's content; ``DatasetFileError`` naming it when missing or not UTF-8 text."""
    path = Path(path)
    if not path.is_file():
        raise DatasetFileError(f"missing file: {path}")
    try:
        return path.read_text()
    except UnicodeDecodeError as err:
        raise DatasetFileError(f"{path}: not a text file ({err.reason} at byte {err.start})") from None


def read_json(path: str | Path):
    path = Path(path)
    if not path.is_file():
        raise DatasetFileError(f"missing file: {path}")
    try:
        return json.loads(read_text(path))
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise DatasetFileError(f"corrupt JSON in {path}: {err}") from None


def write_png(path: str | Path, img: np.ndarray, level: int = 3) -> dict:
    """uint8 RGB (H,W,3) or uint16 / uint8 single-channel (H,W) PNG (lossless, deterministic;
    zlib ``level`` with the RLE strategy, which measured smaller and faster than the default)."""
    arr = img[..., ::-1] if img.ndim == 3 else img  # OpenCV wants BGR
    params = [cv2.IMWRITE_PNG_COMPRESSION, int(level), cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_RLE]
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(arr), params)
    if not ok:
        raise DatasetFileError(f"PNG encoding failed for {path}")
    return atomic_write_bytes(path, buf.tobytes())


def read_png(path: str | Path, channels: int, dtype) -> np.ndarray:
    path = Path(path)
    if not path.is_file():
        raise DatasetFileError(f"missing file: {path}")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DatasetFileError(f"unreadable or corrupt PNG: {path}")
    if img.dtype != dtype or (img.ndim == 3) != (channels == 3):
        raise DatasetFileError(
            f"{path}: expected {channels}-channel {np.dtype(dtype).name}, got {img.dtype} {img.shape}"
        )
    return img[..., ::-1].copy() if channels == 3 else img


EXR_COMPRESSION = {
    "none": "NO_COMPRESSION",
    "rle": "RLE_COMPRESSION",
    "zips": "ZIPS_COMPRESSION",
    "zip": "ZIP_COMPRESSION",
    "piz": "PIZ_COMPRESSION",
}  # all lossless for float32


def write_exr(path: str | Path, channels: dict[str, np.ndarray], compression: str = "zip") -> dict:
    """Float32 EXR with named 2-D channels, written atomically; returns its ``record``."""
    import OpenEXR

    header = {"compression": getattr(OpenEXR, EXR_COMPRESSION[compression]), "type": OpenEXR.scanlineimage}
    arrays = {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in channels.items()}
    with atomic_path(path) as tmp:
        OpenEXR.File(header, arrays).write(str(tmp))
        rec = record(tmp.read_bytes())
    return rec


def read_exr(path: str | Path, names: tuple[str, ...]) -> np.ndarray:
    """Read float32 channels ``names`` -> (H, W) for one name, else (H, W, len(names))."""
    import OpenEXR

    path = Path(path)
    if not path.is_file():
        raise DatasetFileError(f"missing file: {path}")
    try:
        with OpenEXR.File(str(path)) as f:
            ch = f.channels()
            missing = [n for n in names if n not in ch]
            if missing:
                raise DatasetFileError(f"{path}: missing EXR channels {missing} (has {sorted(ch)})")
            arrs = [np.asarray(ch[n].pixels) for n in names]
    except DatasetFileError:
        raise
    except Exception as err:  # OpenEXR raises plain exceptions for truncated/corrupt files
        raise DatasetFileError(f"unreadable or corrupt EXR: {path} ({err})") from None
    if any(a.dtype != np.float32 for a in arrs):
        raise DatasetFileError(f"{path}: expected float32 channels")
    return arrs[0] if len(arrs) == 1 else np.stack(arrs, axis=-1)


def write_matrix(path: str | Path, M: np.ndarray) -> dict:
    """A matrix as text, one row a line, 17 significant digits (float64 round-trips exactly)."""
    return atomic_write_text(path, "\n".join(" ".join(f"{v:.17g}" for v in row) for row in np.asarray(M)) + "\n")


def write_pose(path: str | Path, T: np.ndarray) -> dict:
    """A 4x4 pose as text (``write_matrix``)."""
    return write_matrix(path, T)


def read_numbers(path: str | Path, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    """Whitespace-separated numbers, one matrix row a line (blank lines skipped); errors name
    the file and line."""
    path = Path(path)
    if not path.is_file():
        raise DatasetFileError(f"missing file: {path}")
    out = []
    for no, line in enumerate(read_text(path).splitlines(), 1):
        if not line.strip():
            continue
        try:
            vals = [float(x) for x in line.replace(",", " ").split()]
        except ValueError:
            raise DatasetFileError(f"{path} line {no}: non-numeric entry in {line.strip()!r}") from None
        if cols is not None and len(vals) != cols:
            raise DatasetFileError(f"{path} line {no}: expected {cols} numbers, got {len(vals)}")
        out.append(vals)
    if rows is not None and len(out) != rows:
        raise DatasetFileError(f"{path}: expected {rows} rows of numbers, got {len(out)}")
    if out and len({len(r) for r in out}) > 1:
        raise DatasetFileError(f"{path}: rows have different lengths {[len(r) for r in out]}")
    return np.array(out, dtype=np.float64)


def read_pose(path: str | Path, tol: float = 1e-4, repair: bool = False) -> np.ndarray:
    """A 4x4 rigid transform as text. ``repair``: snap a rotation that passed ``tol`` to the
    nearest exact rotation (for real datasets' rounded text); simscenes files are exact."""
    from .. import geometry as geo

    T = read_numbers(path, 4, 4)
    try:
        T = geo.check_pose(T, tol=tol, name=str(path))
    except GeometryError as err:
        raise DatasetFileError(str(err)) from None
    if repair and not geo.is_rotation(T[:3, :3], 1e-12):
        T[:3, :3] = geo.nearest_rotation(T[:3, :3])
        T[3] = (0.0, 0.0, 0.0, 1.0)
    return T


def read_depth_png(path: str | Path, scale: float = 1000.0) -> np.ndarray:
    """uint16 depth PNG -> float32 metres (value / scale); 0 and 65535 are invalid (-> 0)."""
    d = read_png(path, 1, np.uint16)
    return np.where((d == 0) | (d == 65535), 0.0, d / scale).astype(np.float32)


def write_depth_png(path: str | Path, depth_m: np.ndarray, scale: float = 1000.0) -> None:
    """float metres -> uint16 PNG, rounded to 1/scale; no surface, NaN or beyond 65534/scale -> 0."""
    d = np.nan_to_num(np.asarray(depth_m, dtype=np.float64) * scale, nan=0.0)
    d = np.where((d > 0) & (d < 65534.5), np.round(d), 0).astype(np.uint16)
    write_png(path, d)
