"""Label noise (issue 20): the requested statistics, exactly where exact; seeded; consistent."""

import numpy as np
import pytest

import simscenes
from simscenes.errors import ConfigError

NOISE = {"depth_sigma": 0.05, "relative_sigma": 0.02, "outlier_fraction": 0.1, "outlier_range": [0.5, 9.0]}


def _frames(root, noise, sparsity="dense", seed=0):
    ds = simscenes.load_dataset(root, sparsity=sparsity, label_noise=noise, seed=seed)
    return [ds.frame("train", q, i) for q in ds.sequences("train") for i in range(ds.num_frames("train", q))]


def test_gaussian_noise_has_the_requested_spread_and_moves_points_along_their_rays(tiny_dataset):
    gauss = {"depth_sigma": 0.05, "relative_sigma": 0.02}
    z = []
    for f in _frames(tiny_dataset, gauss):
        m = f.label_mask
        d0, d1 = f.observed_depth[m].astype(np.float64), f.depth[m].astype(np.float64)
        z.append((d1 - d0) / np.sqrt(0.05**2 + (0.02 * d0) ** 2))
        o = f.T_wc[:3, 3]  # the world point moved along its pixel's ray with its depth
        ratio = np.linalg.norm(f.coords[m] - o, axis=1) / np.linalg.norm(f.observed_coords[m] - o, axis=1)
        np.testing.assert_allclose(ratio, d1 / d0, rtol=1e-4)
    z = np.concatenate(z)
    assert z.size > 10000 and abs(z.mean()) < 0.03 and abs(z.std() - 1.0) < 0.03, (z.mean(), z.std())


def test_outliers_are_exactly_the_requested_share_within_their_range(tiny_dataset):
    for f in _frames(tiny_dataset, {"outlier_fraction": 0.1, "outlier_range": [0.5, 9.0]}):
        m = f.label_mask
        moved = f.depth[m] != f.observed_depth[m]
        assert moved.sum() == round(0.1 * m.sum())  # exactly, drawn without replacement
        assert ((f.depth[m][moved] >= 0.5) & (f.depth[m][moved] <= 9.0)).all()


def test_noise_is_seeded_per_frame_and_leaves_the_truth_alone(tiny_dataset):
    a, b = _frames(tiny_dataset, NOISE), _frames(tiny_dataset, NOISE)
    c = _frames(tiny_dataset, NOISE, seed=1)
    exact = _frames(tiny_dataset, None)
    for fa, fb, fc, fe in zip(a, b, c, exact):
        assert np.array_equal(fa.depth, fb.depth) and not np.array_equal(fa.depth, fc.depth)
        assert np.array_equal(fa.observed_depth, fe.depth)  # the observed labels stay exact
    assert not np.array_equal(a[0].depth, a[1].depth - (a[1].observed_depth - a[0].observed_depth))


def test_noise_applies_after_sparsity_and_only_to_labels(tiny_dataset):
    for f, e in zip(_frames(tiny_dataset, NOISE, "fraction:0.2"), _frames(tiny_dataset, None, "fraction:0.2")):
        assert np.array_equal(f.label_mask, e.label_mask)
        assert (f.depth[~f.label_mask] == 0).all() and np.isnan(f.coords[~f.label_mask]).all()


def test_bad_noise_specs_are_clear_errors(tiny_dataset):
    with pytest.raises(ConfigError, match="outlier_range"):
        simscenes.load_dataset(tiny_dataset, label_noise={"outlier_range": [5, 1]})
    with pytest.raises(ConfigError, match="label_noise"):
        simscenes.load_dataset(tiny_dataset, label_noise={"depth_sigma": -1})


def test_training_reads_noisy_labels(tiny_dataset, tmp_path):
    from conftest import REPO

    from simscenes_train.config import load_train_config
    from simscenes_train.trainer import Trainer

    cfg = load_train_config(REPO / "configs/train/tiny.yaml", ["label_noise.outlier_fraction=0.5"])
    tr = Trainer(cfg, tiny_dataset, tmp_path / "run", progress=False)
    s = tr.batches.sample("seq-00", 0)
    exact = simscenes.load_dataset(tiny_dataset, label_stride=tr.source.stride).frame("train", "seq-00", 0)
    sub = np.ix_(tr.source.rows, tr.source.cols)
    assert np.mean(np.abs(s.depth - exact.depth[sub]) > 1e-6) > 0.3  # half the cells are outliers
