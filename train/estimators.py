"""Pose estimators on the same predicted maps: weighted / uniform Kabsch and PnP + RANSAC.

Each takes numpy maps of one frame: world coordinates (3,h,w), depth (h,w), weights (h,w),
per-cell pixel centres uv (2,h,w) of the network-input image and its K, and returns a 4x4
camera-to-world pose, or None when the solver fails (counted as infinite error).
"""

from __future__ import annotations

import cv2
import numpy as np
import torch

from simscenes import geometry as geo

from . import losses as L

PNP_ITERATIONS = 2000
PNP_THRESHOLD_PX = 10.0


def kabsch(coords, depth, weights, uv, K, uniform: bool = False):
    R, t = L.predicted_pose(
        torch.from_numpy(coords[None]).double(),
        torch.from_numpy(depth[None, None]).double(),
        torch.from_numpy(weights[None, None]).double(),
        torch.from_numpy(uv[None]).double(),
        torch.from_numpy(np.asarray(K)[None]).double(),
        uniform=uniform,
    )
    return geo.make_pose(R[0].numpy(), t[0].numpy())


def pnp_ransac(coords, depth, weights, uv, K, seed: int = 0):
    """OpenCV solvePnPRansac (2000 iterations, 10 px), then Levenberg-Marquardt on the inliers."""
    obj = coords.reshape(3, -1).T.astype(np.float64)
    img = uv.reshape(2, -1).T.astype(np.float64)
    ok = np.isfinite(obj).all(1)
    obj, img = obj[ok], img[ok]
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


ESTIMATORS = {
    "kabsch-weighted": lambda c, d, w, uv, K: kabsch(c, d, w, uv, K, uniform=False),
    "kabsch-uniform": lambda c, d, w, uv, K: kabsch(c, d, w, uv, K, uniform=True),
    "pnp-ransac": pnp_ransac,
}
