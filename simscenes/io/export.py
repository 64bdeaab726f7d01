"""Export a dataset (any readable format) to the 7Scenes or DSAC*/ACE layout.

Depth is written as uint16 millimetres (rounded; 0 = none or beyond 65.534 m), poses as 4x4
camera-to-world text with 17 significant digits, RGB as PNG. K is written in the pixel-index
convention those tools use (``geometry.intrinsics_to_index_convention``): DSAC* calibration
files hold the 3x3 K; the 7Scenes layout has no calibration file, so K goes into the
``simscenes.json`` sidecar, which the 7Scenes reader prefers over the Kinect defaults.
The export is written to ``OUT.partial`` and renamed to ``OUT`` when complete.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from .. import geometry as geo
from ..errors import ConfigError, ExportError
from . import files
from .formats import load_dataset
from .formats.common import SIDECAR

EXPORT_FORMATS = ("7scenes", "dsac")


def _write_k(path: Path, K: np.ndarray) -> None:
    files.atomic_write_text(
        path, "\n".join(" ".join(f"{v:.17g}" for v in row) for row in geo.intrinsics_to_index_convention(K)) + "\n"
    )


def export(src: str | Path, fmt: str, out: str | Path, overwrite: bool = False, progress: bool = False) -> Path:
    """Write dataset ``src`` to ``out`` in layout ``fmt``; return ``out``."""
    if fmt not in EXPORT_FORMATS:
        raise ConfigError(f"unknown export format {fmt!r}; use one of {EXPORT_FORMATS}")
    ds = load_dataset(src)
    out = Path(out)
    if out.exists() and not overwrite:
        raise ExportError(f"{out} exists; pass --overwrite to replace it")
    seq_names = {}
    for s in ("train", "test"):
        for q in ds.sequences(s) if s in ds.splits() else []:
            seq_names[(s, q)] = f"seq-{len(seq_names) + 1:02d}" if fmt == "7scenes" else q
    jobs = [(s, q, i) for (s, q) in seq_names for i in range(ds.num_frames(s, q))]
    part = out.with_name(out.name + ".partial")
    if part.exists():
        shutil.rmtree(part)  # an interrupted export: start again (exports are cheap)
    part.mkdir(parents=True)
    try:
        _write_frames(ds, fmt, part, seq_names, jobs, progress)
        side = {
            "name": ds.name,
            "scene_kind": ds.scene_kind,
            "exported_from": str(Path(src).resolve()),
            "source_format": ds.format,
            "K": ds.K.tolist(),
            "K_convention": "pixel centre at (j + 0.5, i + 0.5) (simscenes); calibration files use integer centres",
            "depth": "uint16 millimetres, planar z-depth registered to the RGB image, 0 = none",
            "sequences": {v: f"{s}/{q}" for (s, q), v in seq_names.items()},
        }
        if fmt == "7scenes":
            for s, fname in (("train", "TrainSplit.txt"), ("test", "TestSplit.txt")):
                lines = [f"sequence{int(v[4:])}" for (sp, _), v in seq_names.items() if sp == s]
                files.atomic_write_text(part / fname, "".join(x + "\n" for x in lines))
        files.write_json(part / SIDECAR, side)
    except BaseException:
        shutil.rmtree(part, ignore_errors=True)  # nothing half-written stays behind
        raise
    if out.exists():  # --overwrite: the old export goes only once the new one is complete
        shutil.rmtree(out)
    part.rename(out)
    return out


def _write_frames(ds, fmt: str, part: Path, seq_names: dict, jobs: list, progress: bool) -> None:
    if progress:
        from tqdm import tqdm

        jobs = tqdm(jobs, desc=f"export {fmt}", unit="frame")
    for s, q, i in jobs:
        f = ds.frame(s, q, i)
        if fmt == "7scenes":
            if not np.allclose(f.K, ds.K, rtol=0, atol=1e-9):
                raise ExportError(
                    f"the 7Scenes layout holds one K per dataset, but {s}/{q}/{i} has another "
                    "K than the first frame; export with --format dsac"
                )
            d = part / seq_names[(s, q)]
            d.mkdir(exist_ok=True)
            stem = {k: d / f"frame-{i:06d}.{k}" for k in ("color.png", "depth.png", "pose.txt")}
        else:
            name = f"{q}-frame-{i:06d}"
            stem = {
                k: part / s / sub / f"{name}.{k}"
                for k, sub in (
                    ("color.png", "rgb"),
                    ("depth.png", "depth"),
                    ("pose.txt", "poses"),
                    ("calibration.txt", "calibration"),
                )
            }
            for p in stem.values():
                p.parent.mkdir(parents=True, exist_ok=True)
            _write_k(stem["calibration.txt"], f.K)
        files.write_png(stem["color.png"], f.rgb)
        files.write_depth_png(stem["depth.png"], f.observed_depth)
        files.write_pose(stem["pose.txt"], f.T_wc)
