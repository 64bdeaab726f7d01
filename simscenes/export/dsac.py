"""``--format dsac``: ``<split>/{rgb,poses,calibration,depth[,init]}``, what DSAC* and ACE read.

Calibration files hold one focal length (what DSAC* reads; ACE reads it too, and only it in its
depth mode); both tools put the principal point at the image centre, so another camera is
refused (with the offset it would cause) unless ``resample`` renders the frames again at a camera
with that principal point, or ``calibration="matrix"`` writes the 3x3 K (read by ACE for RGB-only
training and by our reader; not by DSAC*). ``init`` adds DSAC*/ACE scene-coordinate targets at
stride 8.
"""

from __future__ import annotations

import io
import logging
import math
from pathlib import Path

import numpy as np

from .. import geometry as geo
from ..errors import ExportError
from ..io import files
from .base import Writer

CALIBRATIONS = ("focal", "matrix")
INIT_STRIDE = 8  # DSAC*/ACE network output stride: init targets at cell-centre pixels (8i + 4, 8j + 4)
log = logging.getLogger(__name__)


class DsacWriter(Writer):
    """``<split>/{rgb,depth,poses,calibration[,init]}/<seq>-frame-NNNNNN.*``."""

    format = "dsac"
    options = frozenset({"resample", "init", "calibration"})
    choices = {"calibration": CALIBRATIONS}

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
