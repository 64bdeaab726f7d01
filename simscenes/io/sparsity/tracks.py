"""``tracks:DETECTOR[:MIN_VIEWS]``: SfM-like labels without SfM's noise: the frame's keypoints
whose 3D point is detected in at least MIN_VIEWS training frames (default 2; this frame counts
when it is one). Ground-truth correspondence stands in for descriptor matching, so a track is
what a perfect matcher would find. The training poses and the partner frames' keypoints are
the mode's state, kept across the frames of a dataset.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.spatial import cKDTree

from ... import geometry as geo
from ...errors import ConfigError
from .base import Mode, cells_at
from .keypoints import DETECTORS, keypoints

PARTNERS = 8  # the training frames nearest in pose that may observe a keypoint's point
MAX_AXIS_DEG = 60.0  # ... among those whose optical axis is within this angle of the frame's
RADIUS_PX = 3.0  # a point counts as detected in a view if a keypoint lies this close to its projection
DEPTH_TOL = (0.01, 0.02)  # visible if |z - depth| <= 1 cm + 2% of z at the projected pixel


def track_views(pts_world_N3: np.ndarray, views) -> np.ndarray:
    """How many of ``views`` see and detect each world point (N,): it projects inside the image
    in front of the camera, the view's depth at that pixel agrees (``DEPTH_TOL``: nothing in
    front of it), and one of the view's keypoints lies within ``RADIUS_PX``.

    ``views``: iterable of (T_wc, K, depth_HW, keypoints_uv_M2).
    """
    pts = np.asarray(pts_world_N3, dtype=np.float64).reshape(-1, 3)
    count = np.zeros(len(pts), dtype=int)
    for T_wc, K, depth_HW, kp_M2 in views:
        if not len(kp_M2) or not len(pts):
            continue
        H, W = depth_HW.shape
        uv, z = geo.project(K, T_wc, pts)
        with np.errstate(invalid="ignore"):
            inside = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 1] >= 0) & (uv[:, 0] < W) & (uv[:, 1] < H)
        ok = np.zeros(len(pts), dtype=bool)
        i = np.flatnonzero(inside)
        d = depth_HW[uv[i, 1].astype(int), uv[i, 0].astype(int)]
        near = cKDTree(kp_M2).query(uv[i], distance_upper_bound=RADIUS_PX)[0] <= RADIUS_PX
        ok[i] = (d > 0) & (np.abs(d - z[i]) <= DEPTH_TOL[0] + DEPTH_TOL[1] * z[i]) & near
        count += ok
    return count


class TrackState:
    """The training frames' poses (ids, centres, optical axes) and a cache of partner views."""

    def __init__(self, ds):
        self.ds = ds
        seqs = sorted(ds.sequences("train")) if "train" in ds.splits() else []
        self.ids = [(q, j) for q in seqs for j in range(ds.num_frames("train", q))]
        T_N44 = np.concatenate([ds.poses("train", q) for q in seqs]) if seqs else np.zeros((0, 4, 4))
        self.centres_N3, self.axes_N3 = T_N44[:, :3, 3], T_N44[:, :3, 2]
        self.view = lru_cache(maxsize=4 * PARTNERS)(self._view)

    def _view(self, seq: str, index: int, detector: str):
        r = self.ds.raw("train", seq, index)
        return r.T_wc, r.K, r.depth, keypoints(r.rgb, detector)

    def partners(self, split: str, seq: str, index: int, T_wc: np.ndarray) -> list[tuple[str, int]]:
        """The ``PARTNERS`` training frames nearest to ``T_wc`` (camera centre), among those
        looking within ``MAX_AXIS_DEG`` of its direction; never the frame itself."""
        dist_N = np.linalg.norm(self.centres_N3 - T_wc[:3, 3], axis=1)
        ok_N = self.axes_N3 @ T_wc[:3, 2] >= np.cos(np.radians(MAX_AXIS_DEG))
        if split == "train":
            ok_N[self.ids.index((seq, index))] = False
        order = np.flatnonzero(ok_N)[np.argsort(dist_N[ok_N], kind="stable")]
        return [self.ids[k] for k in order[:PARTNERS]]


class Tracks(Mode):
    name, syntax = "tracks", "tracks:orb|fast[:MIN_VIEWS]"
    help = "keypoints whose 3D point is detected in >= MIN_VIEWS (default 2) training frames: SfM's pattern, exact"

    def parse(self, arg, spec):
        det, _, views = arg.partition(":")
        views = views or "2"
        if det not in DETECTORS:
            raise ConfigError(f"sparsity {spec!r}: keypoint detector must be one of {DETECTORS}")
        if not views.isdigit() or not 2 <= int(views) <= PARTNERS:
            raise ConfigError(
                f"sparsity {spec!r}: the minimum number of training views must be an integer "
                f"in [2, {PARTNERS}] (the frames searched per keypoint)"
            )
        return f"{det}:{int(views)}"

    def choose(self, ctx, grid_valid_hw):
        det, min_views = ctx.value.split(":")
        st = ctx.state(self.name, TrackState)
        r = ctx.raw
        uv = keypoints(r.rgb, det)
        H, W = r.depth.shape
        px = np.clip(np.floor(uv).astype(int), 0, [W - 1, H - 1])
        pts = r.coords[px[:, 1], px[:, 0]].astype(np.float64)
        keep = np.isfinite(pts).all(1)
        views = [st.view(q, j, det) for q, j in st.partners(ctx.split, ctx.seq, ctx.index, r.T_wc)]
        n = track_views(pts[keep], views) + (ctx.split == "train")
        keep[keep] = n >= int(min_views)
        return cells_at(uv[keep], ctx.stride, grid_valid_hw)
