"""Pose estimators on the same predicted maps: weighted / uniform Kabsch, RANSAC over minimal
Kabsch hypotheses (``kabsch_ransac.py``), PnP + RANSAC (OpenCV) and LO-RANSAC PnP (poselib, with
its non-linear refinement).

Each takes numpy maps of one frame: world coordinates (3,h,w), depth (h,w), weights (h,w),
per-cell pixel centres uv (2,h,w) of the network-input image and its K, and returns a 4x4
camera-to-world pose, or None when the solver fails (counted as infinite error).
"""

from __future__ import annotations

import cv2
import numpy as np

from simscenes import geometry as geo

from .kabsch_ransac import kabsch_ransac

PNP_ITERATIONS = 2000
PNP_THRESHOLD_PX = 10.0


def kabsch(coords, depth, weights, uv, K, uniform: bool = False):
    import torch  # on first use: the CLI lists the estimators without loading torch

    from .losses import predicted_pose

    R, t = predicted_pose(
        torch.from_numpy(coords[None]).double(),
        torch.from_numpy(depth[None, None]).double(),
        torch.from_numpy(weights[None, None]).double(),
        torch.from_numpy(uv[None]).double(),
        torch.from_numpy(np.asarray(K)[None]).double(),
        uniform=uniform,
    )
    return geo.make_pose(R[0].numpy(), t[0].numpy())


def _matches(coords, uv):
    """The 2D-3D matches of the labelled cells: world points (M, 3) and pixel centres (M, 2)."""
    obj = coords.reshape(3, -1).T.astype(np.float64)
    img = uv.reshape(2, -1).T.astype(np.float64)
    ok = np.isfinite(obj).all(1)
    return obj[ok], img[ok]


def pnp_ransac(coords, depth, weights, uv, K, seed: int = 0):
    """OpenCV solvePnPRansac (2000 iterations, 10 px), then Levenberg-Marquardt on the inliers."""
    obj, img = _matches(coords, uv)
    if len(obj) < 4:
        return None
    cv2.setRNGSeed(seed)
    found, rvec, tvec, inliers = cv2.solvePnPRansac(
        obj,
        img,
        np.asarray(K, np.float64),
        None,
        iterationsCount=PNP_ITERATIONS,
        reprojectionError=PNP_THRESHOLD_PX,
        confidence=0.999,
        flags=cv2.SOLVEPNP_EPNP,
    )
    if not found or inliers is None or len(inliers) < 4:
        return None
    idx = inliers[:, 0]
    rvec, tvec = cv2.solvePnPRefineLM(obj[idx], img[idx], np.asarray(K, np.float64), None, rvec, tvec)
    R_cw = cv2.Rodrigues(rvec)[0]
    T_cw = geo.make_pose(R_cw, tvec[:, 0])
    if not np.all(np.isfinite(T_cw)):
        return None
    return geo.invert_pose(T_cw)


def pnp_poselib(coords, depth, weights, uv, K, seed: int = 0):
    """poselib's LO-RANSAC absolute pose (P3P, local optimisation, Cauchy-robust refinement on the
    inliers; 2000 iterations at most, 10 px): the solver of modern relocalization pipelines.
    poselib's pixel convention is COLMAP's, the top-left pixel's centre at (0.5, 0.5): ours."""
    import poselib

    obj, img = _matches(coords, uv)
    if len(obj) < 4:
        return None
    K = np.asarray(K, np.float64)
    h, w = uv.shape[1:]
    camera = {"model": "PINHOLE", "width": int(w), "height": int(h), "params": [K[0, 0], K[1, 1], K[0, 2], K[1, 2]]}
    ransac = {
        "max_iterations": PNP_ITERATIONS,
        "max_reproj_error": PNP_THRESHOLD_PX,
        "success_prob": 0.999,
        "seed": seed,
    }
    pose, info = poselib.estimate_absolute_pose(img, obj, camera, ransac, {})
    if info.get("num_inliers", 0) < 4:
        return None
    T_cw = geo.make_pose(np.asarray(pose.R), np.asarray(pose.t))
    return geo.invert_pose(T_cw) if np.all(np.isfinite(T_cw)) else None


ESTIMATORS = {
    "kabsch-weighted": lambda c, d, w, uv, K: kabsch(c, d, w, uv, K, uniform=False),
    "kabsch-uniform": lambda c, d, w, uv, K: kabsch(c, d, w, uv, K, uniform=True),
    "kabsch-ransac": kabsch_ransac,
    "pnp-ransac": pnp_ransac,
    "pnp-poselib": pnp_poselib,
}
