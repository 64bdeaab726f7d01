"""Label policies and GT sparsity, applied when loading (deterministic in seed and frame).

Spellings (CLI, configs, Python): sparsity ``dense``, ``fraction:0.01``, ``count:15``,
``stride:8``, ``keypoints:orb`` / ``keypoints:fast``, ``tracks:orb`` / ``tracks:orb:3``
(SfM-like: keypoints whose 3D point is detected in >= 2, or 3, training frames), ``sfm`` /
``sfm:0.01`` (a real pycolmap triangulation of the training frames, ``io/sfm.py``: its points
are the labels, at most a fraction F of the cells with ``sfm:F``), ``sfm-exact`` / ``sfm-exact:F``
(the same cells with the exact labels: SfM's sparsity pattern without its noise); label
policies ``observed``, ``exclude``, ``static_map``. A spec is applied on the grid of
stride-``label_stride`` cell-centre pixels (``geometry.label_grid_indices``); label values are
never changed, except by ``sfm`` (the SfM points' values).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from .. import geometry as geo
from ..errors import ConfigError
from ..streams import name_key

LABEL_POLICIES = ("observed", "exclude", "static_map")
KEYPOINT_DETECTORS = ("orb", "fast")
TRACK_PARTNERS = 8  # tracks: the training frames nearest in pose that may observe a keypoint's point
TRACK_MAX_AXIS_DEG = 60.0  # ... among those whose optical axis is within this angle of the frame's
TRACK_RADIUS_PX = 3.0  # a point counts as detected in a view if a keypoint lies this close to its projection
TRACK_DEPTH_TOL = (0.01, 0.02)  # visible if |z - depth| <= 1 cm + 2% of z at the projected pixel


@dataclass(frozen=True)
class Sparsity:
    mode: str  # dense | fraction | count | stride | keypoints | tracks | sfm | sfm-exact
    value: float | int | str | None = None  # tracks: "orb:2" (detector, min training views)

    def __str__(self) -> str:
        return self.mode if self.value is None else f"{self.mode}:{self.value}"


def parse_sparsity(spec: str | Sparsity) -> Sparsity:
    """Parse a sparsity spec string; ValueError names the bad part."""
    if isinstance(spec, Sparsity):
        return spec
    mode, _, arg = str(spec).strip().partition(":")
    if mode == "dense" and not arg:
        return Sparsity("dense")
    if mode in ("sfm", "sfm-exact"):
        if not arg:
            return Sparsity(mode)
        try:
            f = float(arg)
        except ValueError:
            f = -1.0
        if not 0.0 < f <= 1.0:
            raise ConfigError(f"sparsity {spec!r}: {mode}:F keeps at most a fraction F in (0, 1] of the grid cells")
        return Sparsity(mode, f)
    try:
        if mode == "fraction":
            f = float(arg)
            if not 0.0 < f <= 1.0:
                raise ValueError
            return Sparsity("fraction", f)
        if mode in ("count", "stride"):
            n = int(arg)
            if n < 1:
                raise ValueError
            return Sparsity(mode, n)
    except ValueError:
        raise ConfigError(
            f"sparsity {spec!r}: {mode} needs a {'fraction in (0, 1]' if mode == 'fraction' else 'positive integer'}"
        ) from None
    if mode == "keypoints":
        if arg not in KEYPOINT_DETECTORS:
            raise ConfigError(f"sparsity {spec!r}: keypoint detector must be one of {KEYPOINT_DETECTORS}")
        return Sparsity("keypoints", arg)
    if mode == "tracks":
        det, _, views = arg.partition(":")
        views = views or "2"
        if det not in KEYPOINT_DETECTORS:
            raise ConfigError(f"sparsity {spec!r}: keypoint detector must be one of {KEYPOINT_DETECTORS}")
        if not views.isdigit() or not 2 <= int(views) <= TRACK_PARTNERS:
            raise ConfigError(
                f"sparsity {spec!r}: the minimum number of training views must be an integer "
                f"in [2, {TRACK_PARTNERS}] (the frames searched per keypoint)"
            )
        return Sparsity("tracks", f"{det}:{int(views)}")
    raise ConfigError(
        f"unknown sparsity mode {spec!r}; use dense, fraction:F, count:N, stride:S, "
        f"keypoints:orb|fast, tracks:orb|fast[:MIN_VIEWS], sfm[:F] or sfm-exact[:F]"
    )


def check_policy(policy: str) -> str:
    if policy not in LABEL_POLICIES:
        raise ConfigError(f"unknown label policy {policy!r}; use one of {LABEL_POLICIES}")
    return policy


def frame_rng(seed: int, split: str, seq: str, index: int) -> np.random.Generator:
    """Generator fixed by (seed, split, sequence, frame): the same labels in every run."""
    return np.random.default_rng([seed, name_key(f"{split}/{seq}"), index])


def keypoints(rgb: np.ndarray, detector: str, n: int = 500) -> np.ndarray:
    """Keypoint positions (N, 2) as continuous (u, v) on an RGB image."""
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    if detector == "orb":
        kps = cv2.ORB_create(nfeatures=n, edgeThreshold=8, patchSize=15).detect(gray, None)
    else:
        kps = cv2.FastFeatureDetector_create(threshold=20).detect(gray, None)
    return np.array([k.pt for k in kps], dtype=np.float64).reshape(-1, 2)


def track_views(pts_world_N3: np.ndarray, views) -> np.ndarray:
    """How many of ``views`` see and detect each world point (N,): it projects inside the image
    in front of the camera, the view's depth at that pixel agrees (``TRACK_DEPTH_TOL``: nothing
    in front of it), and one of the view's keypoints lies within ``TRACK_RADIUS_PX``.

    ``views``: iterable of (T_wc, K, depth_HW, keypoints_uv_M2). Ground-truth correspondence
    stands in for descriptor matching, so a track is what a perfect matcher would find.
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
        near = cKDTree(kp_M2).query(uv[i], distance_upper_bound=TRACK_RADIUS_PX)[0] <= TRACK_RADIUS_PX
        ok[i] = (d > 0) & (np.abs(d - z[i]) <= TRACK_DEPTH_TOL[0] + TRACK_DEPTH_TOL[1] * z[i]) & near
        count += ok
    return count


def sparsity_mask(
    valid_HW: np.ndarray,
    spec: Sparsity,
    stride: int,
    rng: np.random.Generator,
    rgb: np.ndarray | None = None,
    keypoints_uv: np.ndarray | None = None,
) -> np.ndarray:
    """Full-resolution bool mask of labelled pixels (only stride-cell centres can be True).

    ``keypoints_uv`` (N, 2) replaces the keypoints detected on ``rgb`` (``tracks`` mode: the
    caller passes the keypoints that form tracks, see ``track_views``)."""
    H, W = valid_HW.shape
    rows, cols = geo.label_grid_indices(H, W, stride)
    grid_valid = valid_HW[np.ix_(rows, cols)]
    h, w = grid_valid.shape
    if spec.mode == "dense" or (spec.mode in ("sfm", "sfm-exact") and spec.value is None):
        chosen = grid_valid.copy()  # sfm: the cells holding an SfM point
    elif spec.mode == "stride":
        r, c = geo.label_grid_indices(h, w, spec.value)
        chosen = np.zeros_like(grid_valid)
        chosen[np.ix_(r, c)] = True
        chosen &= grid_valid
    elif spec.mode in ("fraction", "count", "sfm", "sfm-exact"):  # sfm:F thins the SfM cells like fraction:F
        if spec.mode == "count" and spec.value > h * w:
            raise ConfigError(f"sparsity count:{spec.value} exceeds the {h * w} cells of the stride-{stride} grid")
        idx = np.flatnonzero(grid_valid)
        n = int(round(spec.value * h * w)) if spec.mode != "count" else int(spec.value)
        pick = rng.permutation(idx)[: min(n, len(idx))]
        chosen = np.zeros(h * w, dtype=bool)
        chosen[pick] = True
        chosen = chosen.reshape(h, w)
    elif spec.mode in ("keypoints", "tracks"):
        if keypoints_uv is not None:
            uv = keypoints_uv
        elif spec.mode == "tracks":
            raise ValueError("track sparsity needs the keypoints that form tracks (keypoints_uv)")
        elif rgb is None:
            raise ValueError("keypoint sparsity needs the RGB image")
        else:
            uv = keypoints(rgb, spec.value)
        chosen = np.zeros_like(grid_valid)
        if len(uv):
            ci = np.clip(np.floor(uv[:, 1]).astype(int) // stride, 0, h - 1)
            cj = np.clip(np.floor(uv[:, 0]).astype(int) // stride, 0, w - 1)
            chosen[ci, cj] = True
        chosen &= grid_valid
    else:
        raise ValueError(f"unknown sparsity mode {spec.mode}")
    mask = np.zeros((H, W), dtype=bool)
    mask[np.ix_(rows, cols)] = chosen
    return mask
