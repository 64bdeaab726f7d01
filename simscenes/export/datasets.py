"""``export``: a dataset in the layouts the field's tools read, one writer each
(``registry.WRITERS``: 7-Scenes raw Kinect, DSAC*/ACE, COLMAP; all on ``base.Writer``).

They follow the published conventions exactly (docs/FORMAT.md, "Exported layouts", names the
script and line of each): depth as uint16 millimetres (rounded; 0 = no measurement or beyond
65.534 m), poses as 4x4 camera-to-world text with 17 significant digits, RGB as PNG. Options a
writer does not take (``Writer.options``) are refused by name. The export is written to
``OUT.partial`` and renamed to ``OUT`` when complete.
"""

from __future__ import annotations

import logging
from pathlib import Path

from ..errors import ConfigError, ExportError
from ..io import files, gate
from ..io.formats import load_dataset
from ..io.formats.common import SIDECAR
from .base import WRITTEN_BY
from .registry import EXPORT_FORMATS, WRITERS
from .sevenscenes import DepthCamera

log = logging.getLogger(__name__)


def export(
    src: str | Path,
    fmt: str,
    out: str | Path,
    overwrite: bool = False,
    progress: bool = False,
    resample: bool = False,
    calibration: str = "focal",
    init: bool = False,
    depth_camera: DepthCamera | None = None,
    splits: tuple[str, ...] = ("train", "test"),
    labels: dict | None = None,
    queries: bool = False,
    text: bool = False,
    points: str = "depth",
) -> Path:
    """Write dataset ``src`` to ``out`` in layout ``fmt`` (see the module docstring); return ``out``.

    ``splits``: the splits written. ``labels``: the label spec of the depth (and ``init``)
    written, ``load_dataset``'s ``sparsity``, ``labels``, ``label_stride``, ``seed`` and
    ``label_noise`` (default: every pixel's exact depth). ``queries``: frames to localize only:
    their images and calibration, and the identity as a placeholder pose (the tools' loaders
    want a pose file); no depth. ``text``: ``colmap``'s model as text files instead of binary.
    ``points``: ``colmap``'s points3D, from the exact depth (``depth``) or a pycolmap SfM (``sfm``)."""
    if fmt not in WRITERS:
        raise ConfigError(f"unknown export format {fmt!r}; use one of {EXPORT_FORMATS}")
    W = WRITERS[fmt]
    asked = {"resample": resample, "init": init, "calibration": calibration != "focal", "text": text,
             "points": points != "depth"}  # fmt: skip
    bad = [k for k, on in asked.items() if on and k not in W.options]
    if bad:
        takers = [f for f, w in WRITERS.items() if set(bad) <= w.options]
        where = f"--format {' or '.join(takers)} only" if takers else "no one format together"
        raise ConfigError(f"{' and '.join('--' + b for b in bad)} appl{'y' if len(bad) > 1 else 'ies'} to {where}")
    for k, allowed in W.choices.items():
        value = {"calibration": calibration, "points": points}[k]
        if value not in allowed:
            raise ConfigError(f"unknown --{k} {value!r}; use one of {allowed}")
    W.check_labels(labels)
    ds = load_dataset(src, **(labels or {}))
    out = Path(out)
    _check_target(Path(src), out, overwrite)
    names = W.sequence_names(ds, splits)
    # a second export into the same --out is refused; an earlier export there goes only once this one is complete
    with gate.staging(out, "simscenes export", replace=True) as part:
        writer = W(
            ds,
            names,
            resample,
            calibration,
            init and not queries,
            depth_camera or DepthCamera.kinect(),
            queries,
            text,
            points,
        )
        try:
            jobs = [(s, q, i) for (s, q) in names for i in range(ds.num_frames(s, q))]
            if progress:
                from tqdm import tqdm

                jobs = tqdm(jobs, desc=f"export {fmt}", unit="frame")
            for s, q, i in jobs:
                writer.frame(part, s, q, i)
            writer.finish(part, Path(src))
        finally:
            writer.close()
    log.info("exported %d frames of %s to %s (%s)", len(jobs), src, out, fmt)
    return out


def _check_target(src: Path, out: Path, overwrite: bool) -> None:
    """Refuse an ``out`` that would overwrite or mix with the source, or that ``--overwrite``
    would remove although no export made it (it must hold an export's sidecar)."""
    a, b = src.resolve(), out.resolve()
    if b == a or b.is_relative_to(a) or a.is_relative_to(b):
        where = (
            "is the source dataset" if a == b else "is inside the source" if b.is_relative_to(a) else "holds the source"
        )
        raise ExportError(f"--out {out} {where} the source dataset {src}; choose a folder apart from it")
    if not (out.exists() or out.is_symlink()):
        return
    if not overwrite:
        raise ExportError(f"{out} exists; pass --overwrite to replace an earlier export there")
    if out.is_symlink() or not out.is_dir() or not _made_by_export(out):
        raise ExportError(
            f"{out} was not written by simscenes export (it holds no {SIDECAR} of an export); --overwrite removes "
            "only an earlier export: choose another --out, or remove that folder yourself"
        )


def _made_by_export(folder: Path) -> bool:
    """Whether ``folder`` holds an export's sidecar (exports before ``written_by`` have ``source_format``)."""
    try:
        side = files.read_json(folder / SIDECAR)
    except files.DatasetFileError:
        return False
    return isinstance(side, dict) and (side.get("written_by") == WRITTEN_BY or "source_format" in side)
