"""``kabsch-ransac``: known poses recovered from a real frame's cells with planted outlier cells,
where the paper's weighted Kabsch on every cell is pulled off; determinism; degenerate input."""

from __future__ import annotations

import numpy as np
import pytest

import simscenes
from simscenes import geometry as geo
from simscenes_train.estimators import ESTIMATORS, kabsch
from simscenes_train.kabsch_ransac import kabsch_ransac

STRIDE = 4


def _maps(tiny_dataset, split="test", seq="seq-00", index=1):
    """A real frame's exact maps at the label grid: coords (3,h,w), depth (h,w), uv (2,h,w), K, T_wc."""
    ds = simscenes.load_dataset(tiny_dataset)
    f = ds.frame(split, seq, index)
    H, W = f.depth.shape
    uv = geo.pixel_centres(H, W, STRIDE)  # (h, w, 2) centres of the label cells
    i, j = geo.label_grid_indices(H, W, STRIDE)
    depth = f.observed_depth[i][:, j].astype(np.float64)
    coords = np.moveaxis(f.observed_coords[i][:, j].astype(np.float64), -1, 0)
    return coords, depth, np.moveaxis(uv, -1, 0), f.K, f.T_wc


@pytest.mark.parametrize("share", [0.2, 0.45])
def test_recovers_the_pose_with_planted_outlier_cells(tiny_dataset, share):
    coords, depth, uv, K, T = _maps(tiny_dataset)
    rng = np.random.default_rng(3)
    valid = np.flatnonzero(depth.reshape(-1) > 0)
    bad = rng.choice(valid, int(share * len(valid)), replace=False)
    c = coords.reshape(3, -1).copy()
    c[:, bad] += rng.normal(scale=0.5, size=(3, len(bad))) + np.array([[0.6], [0.0], [0.0]])  # biased cells
    coords_bad = c.reshape(coords.shape)
    weights = np.ones_like(depth)  # the outliers as trusted as the rest
    te_k, _ = geo.pose_errors(kabsch(coords_bad, depth, weights, uv, K), T)
    T_r = kabsch_ransac(coords_bad, depth, weights, uv, K)
    te_r, re_r = geo.pose_errors(T_r, T)
    assert te_k > 0.05  # one-shot Kabsch carries the bias
    assert te_r < 1e-4 and re_r < 1e-3, (te_r, re_r)  # the inliers are exact: recovered exactly
    assert np.array_equal(T_r, kabsch_ransac(coords_bad, depth, weights, uv, K))  # deterministic in its seed


def test_noisy_inliers_and_weights_that_point_at_them(tiny_dataset):
    coords, depth, uv, K, T = _maps(tiny_dataset)
    rng = np.random.default_rng(5)
    c = coords + rng.normal(scale=0.01, size=coords.shape)  # 1 cm label noise everywhere
    valid = np.flatnonzero(depth.reshape(-1) > 0)
    bad = rng.choice(valid, len(valid) // 2, replace=False)  # half the cells wrong by ~1 m
    c = c.reshape(3, -1)
    c[:, bad] += rng.normal(scale=1.0, size=(3, len(bad)))
    w = np.ones(depth.size)
    w[bad] = 0.2  # the weights say so, not perfectly
    te, re = geo.pose_errors(kabsch_ransac(c.reshape(coords.shape), depth, w.reshape(depth.shape), uv, K), T)
    assert te < 0.02 and re < 1.0, (te, re)


def test_too_few_or_degenerate_cells_give_no_pose(tiny_dataset):
    coords, depth, uv, K, _ = _maps(tiny_dataset)
    none = np.zeros_like(depth)
    assert kabsch_ransac(coords, none, np.ones_like(depth), uv, K) is None
    w = np.zeros_like(depth)
    w.reshape(-1)[np.flatnonzero(depth.reshape(-1) > 0)[:2]] = 1.0  # two cells: no minimal set
    assert kabsch_ransac(coords, depth, w, uv, K) is None
    assert "kabsch-ransac" in ESTIMATORS
