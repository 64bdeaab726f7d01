"""``--format 7scenes``: the raw layout of the 7-Scenes release, so that the published setup
scripts (DSAC*'s and ACE's ``setup_7scenes.py``) turn it into what they turn real 7-Scenes into.

The Kinect rig is simulated: ``depth.png`` is rendered from a *depth camera* (f = 585 at 640x480,
beside the RGB camera by the depth-to-RGB extrinsic those scripts use) and ``pose.txt`` is the
depth camera's pose. The RGB camera must be the one those scripts hard-code (640x480, f = 525,
principal point at the centre): generate with ``camera.preset: 7scenes`` or pass ``resample`` to
render the frames again at that camera. Needs a generated simscenes dataset.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import geometry as geo
from ..errors import ConfigError, ExportError
from ..io import files
from ..io.formats.sevenscenes import D2RGB, DEPTH_F, RGB_F
from .base import Writer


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


class SevenScenesWriter(Writer):
    """``seq-XX/frame-NNNNNN.{color.png,depth.png,pose.txt}`` + ``TrainSplit.txt``/``TestSplit.txt``,
    depth and pose from the simulated depth camera."""

    format = "7scenes"
    options = frozenset({"resample"})

    @classmethod
    def check_labels(cls, labels: dict | None) -> None:
        if labels and str(labels.get("sparsity", "dense")) != "dense":
            raise ConfigError(
                "the 7scenes layout's depth is rendered densely by its depth camera: it cannot carry sparse labels"
            )

    @classmethod
    def sequence_names(cls, ds, splits) -> dict:
        """The release's names, ``seq-01``, ``seq-02``, ... over the exported splits."""
        names = {}
        for s, q in super().sequence_names(ds, splits):
            names[(s, q)] = f"seq-{len(names) + 1:02d}"
        return names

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
