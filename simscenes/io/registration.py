"""Labels from measured geometry, in this package's conventions: a depth map registered into the
RGB camera with a z-buffer (each label is a real sample's 3D point, within half a pixel of the
pixel centre, never interpolated), depth back-projected at pixel centres, and a sparse point
cloud (SfM) kept per grid cell by a z-buffer. Used by the real-dataset readers and ``io/sfm.py``.
"""

from __future__ import annotations

import numpy as np

from .. import geometry as geo


def register_depth(
    depth_src_HW: np.ndarray, K_src: np.ndarray, T_dst_src: np.ndarray, K_dst: np.ndarray, out_hw: tuple[int, int]
) -> np.ndarray:
    """Move a depth map into another camera: back-project every valid source pixel (centre),
    transform by ``T_dst_src`` (source camera -> destination camera), and keep at each
    destination pixel the nearest point that projects into it (z-buffer). Returns the
    destination-camera points (H, W, 3), NaN where none. Points are real depth samples, so
    they lie within half a destination pixel of the pixel centre, not exactly on it."""
    H, W = out_hw
    pts = geo.backproject_depth(depth_src_HW, K_src).reshape(-1, 3)
    pts = pts[np.isfinite(pts[:, 2])]
    pts = geo.transform_points(T_dst_src, pts)
    pts = pts[pts[:, 2] > 0]
    out = np.full((H * W, 3), np.nan)
    if not len(pts):
        return out.reshape(H, W, 3)
    uv = pts @ np.asarray(K_dst, dtype=np.float64).T
    uv = uv[:, :2] / uv[:, 2:3]
    j, i = np.floor(uv[:, 0]).astype(np.int64), np.floor(uv[:, 1]).astype(np.int64)
    inside = (i >= 0) & (i < H) & (j >= 0) & (j < W)
    pts, flat = pts[inside], (i * W + j)[inside]
    zbuf = np.full(H * W, np.inf)
    np.minimum.at(zbuf, flat, pts[:, 2])
    win = pts[:, 2] == zbuf[flat]
    out[flat[win]] = pts[win]
    return out.reshape(H, W, 3)


def points_to_labels(pts_cam_HW3: np.ndarray, T_wc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame points per pixel -> (z-depth float32, world coords float32)."""
    depth = np.nan_to_num(pts_cam_HW3[..., 2], nan=0.0).astype(np.float32)
    coords = geo.transform_points(T_wc, pts_cam_HW3).astype(np.float32)
    coords[depth <= 0] = np.nan
    return depth, coords


def depth_labels(depth_HW: np.ndarray, K: np.ndarray, T_wc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Depth registered to the RGB camera -> (depth float32, world coords at pixel centres)."""
    depth = np.asarray(depth_HW, dtype=np.float32)
    coords = geo.depth_to_world(depth, K, T_wc).astype(np.float32)
    return depth, coords


def no_labels(hw: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(hw, np.float32), np.full(hw + (3,), np.nan, np.float32)


def sparse_labels(
    pts_world_N3: np.ndarray,
    K: np.ndarray,
    T_wc: np.ndarray,
    hw: tuple[int, int],
    stride: int,
    max_depth: float = 1000.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Labels from a sparse point cloud (SfM): each stride cell keeps its nearest projected point
    (z-buffer), stored at the cell-centre pixel -> (depth, coords). Points behind the camera,
    outside the image or beyond ``max_depth`` (DSAC*'s outlier filter: 1000 m) are dropped."""
    H, W = hw
    depth = np.zeros(hw, np.float32)
    coords = np.full(hw + (3,), np.nan, np.float32)
    if not len(pts_world_N3):
        return depth, coords
    uv, z = geo.project(K, T_wc, pts_world_N3)
    h, w = H // stride, W // stride
    ci, cj = np.floor(uv[:, 1] / stride), np.floor(uv[:, 0] / stride)
    ok = (z > 0) & (z < max_depth) & (ci >= 0) & (ci < h) & (cj >= 0) & (cj < w)
    ci, cj, z, P = ci[ok].astype(np.int64), cj[ok].astype(np.int64), z[ok], pts_world_N3[ok]
    flat = ci * w + cj
    zbuf = np.full(h * w, np.inf)
    np.minimum.at(zbuf, flat, z)
    win = z == zbuf[flat]
    rows, cols = geo.label_grid_indices(H, W, stride)
    r, c = rows[ci[win]], cols[cj[win]]
    depth[r, c] = z[win]
    coords[r, c] = P[win]
    return depth, coords
