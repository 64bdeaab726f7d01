"""Known-pose test cases for geometry code: 2D-3D and 3D-3D correspondences with exact truth.

``correspondences(frame, n, ...)`` samples matches from a rendered frame (``simscenes.render``
or a dataset's ``Frame``); ``random_case(n, ...)`` builds a scene-free case (random points in
front of a random camera) for the smallest tests. Both are deterministic in ``seed``.

Example (a user's PnP solver, here OpenCV's, checked against the exact pose)::

    case = simscenes.testing.random_case(200, pixel_noise=0.5, outlier_fraction=0.2, seed=3)
    ok, rvec, tvec, _ = cv2.solvePnPRansac(case.pts_world_N3, case.uv_N2, case.K, None,
                                           reprojectionError=4 * 0.5 + 1)
    T_cw = ...  # from rvec, tvec
    t_err, r_err = simscenes.geometry.pose_errors(np.linalg.inv(T_cw), case.T_wc)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import geometry as geo
from .errors import DataError, GeometryError

#: Stream of the random draws here, distinct from every dataset stream (``streams.py``).
_STREAM = 101


@dataclass
class Correspondences:
    """n matches with their truth. ``uv_N2``: observed pixels (continuous image coordinates,
    pixel centres at j + 0.5, with pixel noise); ``pts_world_N3``: the matched world points
    (outliers: wrong points); ``pts_cam_N3``: the camera-frame points a depth sensor would
    measure (depth noise; outliers wrong too), for 3D-3D solvers; ``inlier_N``: which matches
    are true; ``K``: intrinsics in the same pixel convention as ``uv_N2`` (so ``cv2.solvePnP``
    takes ``uv_N2`` and ``K`` as they are: a convention shifts both by the same half pixel);
    ``T_wc``: the exact camera-to-world pose."""

    uv_N2: np.ndarray
    pts_world_N3: np.ndarray
    pts_cam_N3: np.ndarray
    inlier_N: np.ndarray
    K: np.ndarray
    T_wc: np.ndarray


def _rng(seed: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), _STREAM])


def _finish(rng, uv_N2, pts_world_N3, depth_N, K, T_wc, pixel_noise, depth_noise, outlier_fraction, lo, hi):
    n = len(uv_N2)
    if not 0.0 <= outlier_fraction <= 1.0:
        raise DataError(f"outlier_fraction must lie in [0, 1], got {outlier_fraction}")
    if pixel_noise < 0 or depth_noise < 0:
        raise DataError(f"noise must be >= 0, got pixel_noise={pixel_noise}, depth_noise={depth_noise}")
    ray_N3 = np.concatenate([uv_N2, np.ones((n, 1))], 1) @ np.linalg.inv(K).T  # exact pixel-centre rays, z = 1
    z = depth_N * (1.0 + depth_noise * rng.standard_normal(n)) if depth_noise else depth_N.copy()
    pts_cam = ray_N3 * z[:, None]
    uv = uv_N2 + pixel_noise * rng.standard_normal((n, 2)) if pixel_noise else uv_N2.copy()
    n_out = int(round(outlier_fraction * n))
    inlier = np.ones(n, bool)
    bad = rng.choice(n, n_out, replace=False) if n_out else np.zeros(0, int)
    inlier[bad] = False
    world = pts_world_N3.copy()
    world[bad] = rng.uniform(lo, hi, (n_out, 3))  # anywhere in the scene's box: a wrong match
    pts_cam[bad] = geo.transform_points(geo.invert_pose(T_wc), world[bad])
    pts_cam[bad] *= rng.uniform(0.5, 1.5, (n_out, 1))  # and a wrong depth for 3D-3D solvers
    return Correspondences(uv, world, pts_cam, inlier, np.asarray(K, float).copy(), np.asarray(T_wc, float).copy())


def correspondences(
    frame,
    n: int,
    pixel_noise: float = 0.0,
    depth_noise: float = 0.0,
    outlier_fraction: float = 0.0,
    seed: int = 0,
) -> Correspondences:
    """``n`` matches sampled (without replacement) among the frame's labelled pixels: pixel
    centres with their exact world points. ``pixel_noise``: std of Gaussian noise on uv (px);
    ``depth_noise``: relative std of the camera-frame depths; ``outlier_fraction``: exactly
    ``round(fraction * n)`` matches get a random world point inside the frame's labels' box."""
    valid = np.argwhere(frame.depth > 0)
    if len(valid) < n:
        raise DataError(f"the frame has {len(valid)} labelled pixels; cannot sample {n} correspondences")
    rng = _rng(seed)
    ij = valid[rng.choice(len(valid), n, replace=False)]
    uv = ij[:, ::-1].astype(np.float64) + 0.5
    world = frame.coords[ij[:, 0], ij[:, 1]].astype(np.float64)
    depth = frame.depth[ij[:, 0], ij[:, 1]].astype(np.float64)
    box = frame.coords[frame.depth > 0]
    return _finish(
        rng, uv, world, depth, frame.K, frame.T_wc, pixel_noise, depth_noise, outlier_fraction, box.min(0), box.max(0)
    )


def random_case(
    n: int,
    K: np.ndarray | None = None,
    size: tuple[int, int] = (480, 640),
    depth_range: tuple[float, float] = (1.0, 10.0),
    pixel_noise: float = 0.0,
    depth_noise: float = 0.0,
    outlier_fraction: float = 0.0,
    seed: int = 0,
) -> Correspondences:
    """A scene-free case: a random camera pose (rotation uniform, centre within 5 m of the
    origin), ``n`` random pixels of an image of ``size`` (H, W) with random depths in
    ``depth_range``, their exact world points, then the same noise and outliers as
    ``correspondences``. K defaults to a 60-degree camera of that size."""
    lo, hi = depth_range
    if not 0 < lo <= hi:
        raise GeometryError(f"depth_range must satisfy 0 < min <= max, got {depth_range}")
    H, W = size
    K = geo.intrinsics_from_fov(W, H, 60.0) if K is None else np.asarray(K, dtype=np.float64)
    rng = _rng(seed)
    q = rng.standard_normal(4)
    T_wc = geo.make_pose(geo.quat_wxyz_to_R(q / np.linalg.norm(q)), rng.uniform(-5, 5, 3))
    uv = rng.uniform([0, 0], [W, H], (n, 2))
    depth = rng.uniform(lo, hi, n)
    ray = np.concatenate([uv, np.ones((n, 1))], 1) @ np.linalg.inv(K).T
    world = geo.transform_points(T_wc, ray * depth[:, None])
    return _finish(
        rng,
        uv,
        world,
        depth,
        K,
        T_wc,
        pixel_noise,
        depth_noise,
        outlier_fraction,
        world.min(0) - 1.0,
        world.max(0) + 1.0,
    )
