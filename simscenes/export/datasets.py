"""Export a dataset to the layouts the field's tools read: 7-Scenes (raw Kinect), DSAC*/ACE and
COLMAP (``colmap.py``; the writers share ``base.Writer``).

Both follow the published conventions exactly (docs/FORMAT.md, "Exported layouts", names the
script and line of each): depth as uint16 millimetres (rounded; 0 = no measurement or beyond
65.534 m), poses as 4x4 camera-to-world text with 17 significant digits, RGB as PNG.

* ``7scenes``: the raw layout of the 7-Scenes release, so that the published setup scripts
  (DSAC*'s and ACE's ``setup_7scenes.py``) turn it into what they turn real 7-Scenes into. The
  Kinect rig is simulated: ``depth.png`` is rendered from a *depth camera* (f = 585 at 640x480,
  beside the RGB camera by the depth-to-RGB extrinsic those scripts use) and ``pose.txt`` is the
  depth camera's pose. The RGB camera must be the one those scripts hard-code (640x480,
  f = 525, principal point at the centre): generate with ``camera.preset: 7scenes`` or pass
  ``resample`` to render the frames again at that camera. Needs a generated simscenes dataset.
* ``dsac``: ``<split>/{rgb,poses,calibration,depth[,init]}``. Calibration files hold one focal
  length (what DSAC* reads; ACE reads it too, and only it in its depth mode); both tools put the
  principal point at the image centre, so another camera is refused (with the offset it would
  cause) unless ``resample`` renders the frames again at a camera with that principal point, or
  ``calibration="matrix"`` writes the 3x3 K (read by ACE for RGB-only training and by our
  reader; not by DSAC*). ``init`` adds DSAC*/ACE scene-coordinate targets at stride 8.

The export is written to ``OUT.partial`` and renamed to ``OUT`` when complete.
"""

from __future__ import annotations

import io
import logging
import math
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import geometry as geo
from ..errors import ConfigError, ExportError
from ..io import files
from ..io.formats import load_dataset
from ..io.formats.common import SIDECAR
from ..io.formats.sevenscenes import D2RGB, DEPTH_F, RGB_F
from .base import WRITTEN_BY, Writer
from .colmap import POINTS, ColmapWriter

CALIBRATIONS = ("focal", "matrix")
INIT_STRIDE = 8  # DSAC*/ACE network output stride: init targets at cell-centre pixels (8i + 4, 8j + 4)
log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DepthCamera:
    """The depth sensor of an RGB-D rig: intrinsics K (this package's convention), image size
    (H, W) and ``T_rgb_depth``, which maps depth-camera points to RGB-camera points."""

    K: np.ndarray
    size_hw: tuple[int, int]
    T_rgb_depth: np.ndarray

    @classmethod
    def kinect(cls, focal: float = DEPTH_F, T_rgb_depth: np.ndarray | None = None) -> DepthCamera:
        """7-Scenes' Kinect as the setup scripts model it: 640x480, principal point at the
        centre, the LIRIS depth-to-RGB calibration."""
        T = D2RGB if T_rgb_depth is None else geo.check_pose(np.asarray(T_rgb_depth, float), 1e-6, "T_rgb_depth")
        return cls(geo.intrinsics_single_focal(focal, 640, 480), (480, 640), T)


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
    if fmt not in EXPORT_FORMATS:
        raise ConfigError(f"unknown export format {fmt!r}; use one of {EXPORT_FORMATS}")
    if calibration not in CALIBRATIONS:
        raise ConfigError(f"unknown calibration form {calibration!r}; use one of {CALIBRATIONS}")
    if fmt != "dsac" and (init or calibration != "focal"):
        raise ConfigError("--init and --calibration apply to --format dsac only")
    if fmt == "colmap" and resample:
        raise ConfigError("--resample does not apply to --format colmap: a COLMAP PINHOLE camera holds any K")
    if (text or points != "depth") and fmt != "colmap":
        raise ConfigError("--text and --points apply to --format colmap only")
    if points not in POINTS:
        raise ConfigError(f"unknown --points {points!r}; use one of {POINTS}")
    if fmt == "7scenes" and labels and str(labels.get("sparsity", "dense")) != "dense":
        raise ConfigError(
            "the 7scenes layout's depth is rendered densely by its depth camera: it cannot carry sparse labels"
        )
    ds = load_dataset(src, **(labels or {}))
    out = Path(out)
    _check_target(Path(src), out, overwrite)
    names = {}
    for s in ("train", "test"):
        for q in ds.sequences(s) if s in ds.splits() and s in splits else []:
            names[(s, q)] = f"seq-{len(names) + 1:02d}" if fmt == "7scenes" else q
    part = out.with_name(out.name + ".partial")
    with files.exclusive(part, "simscenes export"):  # a second export into the same --out is refused
        files.clear(part)  # an interrupted export's files: start again (exports are cheap)
        writer = WRITERS[fmt](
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
        except BaseException:
            shutil.rmtree(part, ignore_errors=True)  # nothing half-written stays behind
            raise
        finally:
            writer.close()
        if out.exists():  # --overwrite: the old export goes only once the new one is complete
            shutil.rmtree(out)
        part.rename(out)
    log.info("exported %d frames of %s to %s (%s)", len(jobs), src, out, fmt)
    return out


class SevenScenesWriter(Writer):
    """``seq-XX/frame-NNNNNN.{color.png,depth.png,pose.txt}`` + ``TrainSplit.txt``/``TestSplit.txt``,
    depth and pose from the simulated depth camera."""

    def __init__(self, *a):
        super().__init__(*a)
        H, W = self.ds.image_size
        self.K0 = geo.intrinsics_single_focal(RGB_F, 640, 480)
        same = (H, W) == (480, 640) and all(
            np.allclose(self.ds.frame_K(s, q, i), self.K0, rtol=0, atol=1e-9)
            for (s, q) in self.names
            for i in range(self.ds.num_frames(s, q))
        )
        if not same and not self.resample:
            raise ExportError(
                f"the 7-Scenes layout states no intrinsics: its tools assume a 640x480 RGB camera with f = {RGB_F:g} "
                f"and the principal point at the centre, but this dataset's camera is {W}x{H} with "
                f"K = {np.round(self.ds.K, 4).tolist()}; generate with camera.preset: 7scenes, or pass --resample "
                "to render the frames again at that camera"
            )
        self.rgb_again = not same
        if self.rgb_again or not self.queries:
            self._rerenderer()  # the depth camera is always rendered (and RGB again at K0 when asked)
        dc = self.depth_camera
        self.sidecar_extra = {
            "depth": "uint16 millimetres, planar z-depth of the depth camera (raw Kinect layout), 0 = none",
            "pose": "pose.txt is the depth camera's camera-to-world pose (as in 7-Scenes)",
            "depth_camera": {
                "K": dc.K.tolist(),
                "height": dc.size_hw[0],
                "width": dc.size_hw[1],
                "T_rgb_depth": dc.T_rgb_depth.tolist(),
            },
            "resampled": self.rgb_again,
        }

    def frame(self, part: Path, s: str, q: str, i: int) -> None:
        T_wc = self.pose(s, q, i)
        dc = self.depth_camera
        T_w_depth = T_wc @ dc.T_rgb_depth
        if self.rgb_again:
            rgb = self.rerender.rgb(s, q, i, self.K0, (480, 640), T_wc)
        else:
            rgb = self.ds.frame(s, q, i).rgb
        d = part / self.names[(s, q)]
        d.mkdir(exist_ok=True)
        files.write_png(d / f"frame-{i:06d}.color.png", rgb)
        if self.queries:  # a frame to localize: no depth, the identity as a placeholder pose
            files.write_pose(d / f"frame-{i:06d}.pose.txt", np.eye(4))
            return
        depth = self.rerender.labels(s, q, i, dc.K, dc.size_hw, T_w_depth).depth
        files.write_depth_png(d / f"frame-{i:06d}.depth.png", depth)
        files.write_pose(d / f"frame-{i:06d}.pose.txt", T_w_depth)

    def finish(self, part: Path, src: Path) -> None:
        for s, fname in (("train", "TrainSplit.txt"), ("test", "TestSplit.txt")):
            lines = [f"sequence{int(v[4:])}" for (sp, _), v in self.names.items() if sp == s]
            files.atomic_write_text(part / fname, "".join(x + "\n" for x in lines))
        super().finish(part, src)


class DsacWriter(Writer):
    """``<split>/{rgb,depth,poses,calibration[,init]}/<seq>-frame-NNNNNN.*``."""

    def __init__(self, *a):
        super().__init__(*a)
        H, W = self.ds.image_size
        self.K0 = self.ds.K
        worst = None
        for s, q in self.names:
            for i in range(self.ds.num_frames(s, q)):
                m = geo.single_focal_mismatch(self.ds.frame_K(s, q, i), W, H)
                if max(abs(v) for v in m) > 1e-6 and worst is None:
                    worst = (f"{s}/{q}/{i}", m)
        self.rgb_again = worst is not None and self.calibration == "focal"
        if self.rgb_again and not self.resample:
            where, (dfy, dx, dy) = worst
            raise ExportError(
                f"DSAC* and ACE read one focal length and put the principal point at the image centre "
                f"({W / 2:g}, {H / 2:g}) in their integer pixel convention; frame {where} has fy - fx = {dfy:.4g} px "
                f"and its principal point {dx:+.4g}, {dy:+.4g} px from there, which their loaders would turn into "
                "wrong scene coordinates without an error. Pass --resample to render the frames again at a "
                "camera they describe exactly, or --calibration matrix to write the 3x3 K (ACE's RGB-only "
                "loader and simscenes read it; DSAC* does not)"
            )
        if self.rgb_again:
            self._rerenderer()
            self.K0 = geo.intrinsics_single_focal(self.ds.K[0, 0], W, H)
        if self.calibration == "matrix":
            log.warning("writing 3x3 calibration files: DSAC* and ACE's depth mode read one focal length only")
        self.sidecar_extra = {
            "depth": "uint16 millimetres, planar z-depth registered to the RGB image, 0 = none",
            "calibration": self.calibration,
            "resampled": self.rgb_again,
        }
        if self.init:
            self.sidecar_extra["init"] = (
                f"torch float32 (3, ceil(H/{INIT_STRIDE}), ceil(W/{INIT_STRIDE})) scene coordinates at "
                f"pixels ({INIT_STRIDE}i + {INIT_STRIDE // 2}, {INIT_STRIDE}j + {INIT_STRIDE // 2}), 0 = none"
            )

    def frame(self, part: Path, s: str, q: str, i: int) -> None:
        H, W = self.ds.image_size
        stem = f"{q}-frame-{i:06d}"
        kinds = (
            ("rgb", "poses", "calibration") + (() if self.queries else ("depth",)) + (("init",) if self.init else ())
        )
        sub = {k: part / s / k for k in kinds}
        for d in sub.values():
            d.mkdir(parents=True, exist_ok=True)
        if self.rgb_again:
            T_wc, K = self.pose(s, q, i), self.K0
            rgb = self.rerender.rgb(s, q, i, K, (H, W), T_wc)
            gt = self.rerender.labels(s, q, i, K, (H, W), T_wc)
            depth, coords = gt.depth, gt.coords
        else:  # the labels under the export's label spec (default: every pixel's exact depth)
            f = self.ds.frame(s, q, i)
            T_wc, K, rgb, depth, coords = f.T_wc, f.K, f.rgb, f.depth, f.coords
        files.write_png(sub["rgb"] / f"{stem}.color.png", rgb)
        if self.queries:  # a frame to localize: no depth, the identity as a placeholder pose
            T_wc = np.eye(4)
        else:
            files.write_depth_png(sub["depth"] / f"{stem}.depth.png", depth)
        files.write_pose(sub["poses"] / f"{stem}.pose.txt", T_wc)
        if self.calibration == "focal":
            files.atomic_write_text(sub["calibration"] / f"{stem}.calibration.txt", f"{float(K[0, 0])!r}\n")
        else:
            files.write_matrix(sub["calibration"] / f"{stem}.calibration.txt", geo.intrinsics_to_index_convention(K))
        if self.init:
            write_init(sub["init"] / f"{stem}.dat", coords)


WRITERS = {"7scenes": SevenScenesWriter, "dsac": DsacWriter, "colmap": ColmapWriter}  # by format name
EXPORT_FORMATS = tuple(WRITERS)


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


def write_init(path: Path, coords_HW3: np.ndarray) -> None:
    """DSAC*/ACE initialisation targets: a torch float32 tensor (3, ceil(H/8), ceil(W/8)) of the
    scene coordinates at the cell-centre pixels (8i + 4, 8j + 4); 0 where there is no label
    (their loaders treat all-zero coordinates as invalid)."""
    import torch

    H, W = coords_HW3.shape[:2]
    s = INIT_STRIDE
    h, w = math.ceil(H / s), math.ceil(W / s)
    rows = np.minimum(np.arange(h) * s + s // 2, H - 1)
    cols = np.minimum(np.arange(w) * s + s // 2, W - 1)
    c = np.nan_to_num(coords_HW3[np.ix_(rows, cols)].astype(np.float32), nan=0.0)
    buf = io.BytesIO()  # serialised in memory: a full disk is then Python's OSError naming the file
    torch.save(torch.from_numpy(np.ascontiguousarray(c.transpose(2, 0, 1))), buf)
    files.atomic_write_bytes(path, buf.getvalue())
