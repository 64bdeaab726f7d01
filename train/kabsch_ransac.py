"""``kabsch-ransac``: RANSAC over minimal Kabsch hypotheses, refined on the inliers: the estimator
that can drop a biased cell, which the paper's one-shot weighted Kabsch cannot.

Each hypothesis is the rigid transform of three cells drawn with probability proportional to
their predicted weights (a camera point from the predicted depth, its predicted world point);
it scores the summed weights of the cells it places within ``INLIER_M`` of their world points
(DSAC*'s RGB-D mode uses 10 cm); the best is refined by weighted Kabsch on its inliers, the
inliers found again, up to ``REFINE_ROUNDS`` times. Deterministic in its seed. A labelled
departure from the paper (Sec. III-C estimates the pose by weighted Kabsch on every cell).
"""

from __future__ import annotations

import numpy as np

from simscenes import geometry as geo

HYPOTHESES = 256
INLIER_M = 0.10
REFINE_ROUNDS = 3
MIN_AREA_M2 = 1e-4  # a minimal set whose camera points span less is (nearly) collinear: no rotation


def _kabsch(y_HN3: np.ndarray, x_HN3: np.ndarray, w_HN: np.ndarray):
    """The project's weighted Kabsch (``kabsch.weighted_kabsch``) on numpy point sets."""
    import torch  # on first use: the CLI lists the estimators without loading torch

    from .kabsch import weighted_kabsch

    R, t = weighted_kabsch(*(torch.from_numpy(np.ascontiguousarray(a)) for a in (y_HN3, x_HN3, w_HN)))
    return R.numpy(), t.numpy()


def camera_points(depth_hw: np.ndarray, uv_2hw: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Each cell's camera point (h*w, 3): its depth along the ray through its pixel centre
    (``losses.backproject``, the method's own)."""
    import torch

    from .losses import backproject

    d, uv = torch.from_numpy(np.asarray(depth_hw, np.float64)), torch.from_numpy(np.asarray(uv_2hw, np.float64))
    return backproject(d[None, None], uv[None], torch.from_numpy(np.asarray(K, np.float64))[None])[0].numpy()


def kabsch_ransac(coords, depth, weights, uv, K, seed: int = 0, hypotheses: int = HYPOTHESES, inlier_m=INLIER_M):
    """T_wc (4, 4) from one frame's maps (coords (3,h,w), depth (h,w), weights (h,w), uv (2,h,w),
    K), or None when fewer than three usable cells or no non-degenerate hypothesis."""
    x_N3 = coords.reshape(3, -1).T.astype(np.float64)
    y_N3 = camera_points(depth, uv, K)
    w_N = weights.reshape(-1).astype(np.float64)
    ok = np.isfinite(x_N3).all(1) & np.isfinite(y_N3).all(1) & (y_N3[:, 2] > 0) & np.isfinite(w_N) & (w_N > 0)
    x_N3, y_N3, w_N = x_N3[ok], y_N3[ok], w_N[ok]
    if len(w_N) < 3:
        return None
    rng = np.random.default_rng(seed)
    idx_H3 = rng.choice(len(w_N), size=(hypotheses, 3), p=w_N / w_N.sum())
    ys = y_N3[idx_H3]
    area = np.linalg.norm(np.cross(ys[:, 1] - ys[:, 0], ys[:, 2] - ys[:, 0]), axis=1) / 2
    keep = area > MIN_AREA_M2
    if not keep.any():
        return None
    R, t = _kabsch(ys[keep], x_N3[idx_H3[keep]], np.ones((int(keep.sum()), 3)))
    res_HN = np.linalg.norm(np.einsum("hij,nj->hni", R, y_N3) + t[:, None] - x_N3[None], axis=2)
    score = ((res_HN < inlier_m) * w_N).sum(1)
    best = int(np.argmax(score))
    R_b, t_b = R[best], t[best]
    for _ in range(REFINE_ROUNDS):
        inl = np.linalg.norm(y_N3 @ R_b.T + t_b - x_N3, axis=1) < inlier_m
        if inl.sum() < 3:
            break
        R_new, t_new = _kabsch(y_N3[inl][None], x_N3[inl][None], w_N[inl][None])
        if np.allclose(R_new[0], R_b) and np.allclose(t_new[0], t_b):
            break
        R_b, t_b = R_new[0], t_new[0]
    T = geo.make_pose(R_b, t_b)
    return T if np.isfinite(T).all() else None
