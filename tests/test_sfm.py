"""SfM labels with pycolmap (issue 20): a real triangulation with known poses as sparse labels."""

import shutil

import numpy as np
import pytest
from conftest import tiny_config

import simscenes
from simscenes import geometry as geo
from simscenes.errors import DataError
from simscenes.generate import generate
from simscenes.io import sfm
from simscenes.io.sparsity import sfm as sfm_sparsity

STRIDE = 8


def test_sfm_labels_are_triangulated_points_z_buffered_per_cell(textured_dataset):
    ds = simscenes.load_dataset(textured_dataset, sparsity="sfm", label_stride=STRIDE)
    model = sfm_sparsity.model(ds)
    assert len(model.points) > 100 and (model.track_length >= 2).all()
    rows, cols = geo.label_grid_indices(120, 160, STRIDE)
    for q in ds.sequences("train"):
        for i in range(ds.num_frames("train", q)):
            f = ds.frame("train", q, i)
            # brute force: the nearest of the frame's observed points in each cell, at the cell centre
            P = model.points[model.seen[(q, i)]]
            uv, z = geo.project(f.K, f.T_wc, P)
            cell = {}
            for (u, v), zk, p in zip(uv, z, P):
                key = (int(v // STRIDE), int(u // STRIDE))
                if zk > 0 and 0 <= key[0] < len(rows) and 0 <= key[1] < len(cols) and zk < cell.get(key, (np.inf,))[0]:
                    cell[key] = (zk, p)
            want = np.zeros((120, 160), bool)
            for (ci, cj), (zk, p) in cell.items():
                want[rows[ci], cols[cj]] = True
                assert f.depth[rows[ci], cols[cj]] == pytest.approx(zk, rel=1e-6)
                np.testing.assert_allclose(f.coords[rows[ci], cols[cj]], p, rtol=1e-6)
            assert np.array_equal(f.label_mask, want)
    assert simscenes.load_dataset(textured_dataset, sparsity="sfm").frame("test", "seq-00", 0).label_mask.sum() == 0


def test_the_report_states_the_label_error_against_the_exact_surface(textured_dataset):
    ds = simscenes.load_dataset(textured_dataset, sparsity="sfm", label_stride=STRIDE)
    rep = sfm.report(ds, sfm_sparsity.model(ds))
    errs = []
    for q in ds.sequences("train"):
        for i in range(ds.num_frames("train", q)):
            f = ds.frame("train", q, i)
            for p in f.coords[f.label_mask]:  # each label's distance to the exact surface along its ray
                uv, z = geo.project(f.K, f.T_wc, p[None].astype(np.float64))
                j, k = int(uv[0, 0]), int(uv[0, 1])
                errs.append(abs(z[0] - f.observed_depth[k, j]))
    errs = np.array(errs)
    assert rep["label_error_m"]["median"] == pytest.approx(np.median(errs), rel=1e-6)
    assert rep["label_error_m"]["share_above_0.1"] == pytest.approx(np.mean(errs > 0.1))
    inliers = errs[errs <= 0.1]
    assert len(inliers) > 0.3 * len(errs) and inliers.max() <= 0.1  # the stated inliers lie on the surface
    assert rep["points"] == len(sfm_sparsity.model(ds).points)


def test_sfm_is_deterministic_and_cached_outside_the_dataset(textured_dataset, tmp_path, monkeypatch):
    copy, cache = tmp_path / "ds", tmp_path / "cache"
    monkeypatch.setenv("SIMSCENES_CACHE", str(cache))
    shutil.copytree(textured_dataset, copy)
    before = {p.name for p in copy.iterdir()}
    a = sfm_sparsity.model(simscenes.load_dataset(copy, sparsity="sfm"))
    (model,) = (cache / "sfm").glob("*/model.npz")
    model.write_bytes(model.read_bytes()[:100])  # a damaged cache is made again, not read
    b = sfm_sparsity.model(simscenes.load_dataset(copy, sparsity="sfm"))
    assert np.array_equal(a.points, b.points)  # single-threaded pycolmap: the same points every run
    assert len(list((cache / "sfm").iterdir())) == 1 and {p.name for p in copy.iterdir()} == before
    c = simscenes.load_dataset(copy, sparsity="sfm:0.02", label_stride=STRIDE)
    f = c.frame("train", "seq-00", 0)
    assert 0 < f.label_mask.sum() <= round(0.02 * 15 * 20)


def test_a_textureless_scene_is_a_clear_error_naming_the_dataset(tmp_path):
    out = tmp_path / "plain"
    cfg = tiny_config(
        "camera.width=160", "camera.height=120", "scene.textures.style=plain", "trajectory.train.frames=4"
    )
    generate(cfg, out, progress=False)
    with pytest.raises(DataError, match=rf"{out}.* gave 0 points"):
        simscenes.load_dataset(out, sparsity="sfm").frame("train", "seq-00", 0)


def test_sfm_exact_keeps_the_sfm_cells_with_exact_labels(textured_dataset):
    noisy = simscenes.load_dataset(textured_dataset, sparsity="sfm", label_stride=STRIDE)
    exact = simscenes.load_dataset(textured_dataset, sparsity="sfm-exact", label_stride=STRIDE)
    for i in range(4):
        a, b = noisy.frame("train", "seq-01", i), exact.frame("train", "seq-01", i)
        assert np.array_equal(a.label_mask, b.label_mask) and a.label_mask.any()
        m = b.label_mask
        assert np.array_equal(b.depth[m], b.observed_depth[m]) and not np.array_equal(a.depth[m], b.depth[m])
