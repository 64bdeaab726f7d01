"""The testing kit for other people's code: in-memory frames, known-pose correspondences, the
pytest plugin and the torch Dataset, each checked against known truth."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch
from conftest import REPO, TINY

import simscenes
from simscenes import geometry as geo
from simscenes.config import DatasetConfig, load_config, parse_config
from simscenes.errors import ConfigError, DataError, GeometryError
from simscenes.renderers.lighting import SequenceLighting
from simscenes.testing import correspondences, random_case


def test_in_memory_frames_equal_the_generated_files(tiny_dataset, simscenes_scene):
    ds = simscenes.load_dataset(tiny_dataset)
    for split, seq in (("test", "seq-00"), ("train", "seq-01")):
        light = SequenceLighting(**ds.meta["splits"][split][seq]["lighting"])
        frames = simscenes.render(simscenes_scene, ds.poses(split, seq), ds.K, ds.image_size, lighting=light)
        assert len(frames) == ds.num_frames(split, seq)
        for i, f in enumerate(frames):
            g = ds.frame(split, seq, i)
            for name in ("rgb", "depth", "coords", "instance", "T_wc", "K", "label_mask"):
                np.testing.assert_array_equal(getattr(f, name), getattr(g, name), err_msg=name)
            assert not f.occluder_mask.any()


def test_in_memory_render_at_another_camera_and_bad_input(simscenes_scene):
    T = simscenes_scene.plans[0].poses[2]
    K = geo.intrinsics(50.0, 60.0, 30.5, 20.0)  # fx != fy, off-centre: any K is exact
    (f,) = simscenes.render(simscenes_scene, T[None], K, (48, 64))
    assert f.depth.shape == (48, 64) and f.rgb.shape == (48, 64, 3)
    v = f.depth > 0
    uv, z = geo.project(K, T, f.coords[v].astype(np.float64))
    centres = geo.pixel_centres(48, 64)[v]
    assert np.abs(uv - centres).max() < 1e-3 and np.abs(z - f.depth[v]).max() < 1e-4
    with pytest.raises(GeometryError, match=r"T_wc_N44\[0\]"):
        simscenes.render(simscenes_scene, np.eye(4)[None] * 2)
    with pytest.raises(GeometryError, match="pinhole"):
        simscenes.render(simscenes_scene, T[None], np.zeros((3, 3)))


def test_render_takes_the_lighting_dataset_json_stores_and_names_a_bad_one(tiny_dataset, simscenes_scene):
    """A sequence's stored lighting (``dataset.json``, a dict) renders that sequence's frames
    again, as ``simscenes.SequenceLighting`` does; anything else is a clear error."""
    ds = simscenes.load_dataset(tiny_dataset)
    light = ds.meta["splits"]["test"]["seq-00"]["lighting"]
    g = ds.frame("test", "seq-00", 0)
    for given in (light, simscenes.SequenceLighting(**light)):
        (f,) = simscenes.render(simscenes_scene, g.T_wc[None], ds.K, ds.image_size, lighting=given)
        assert np.array_equal(f.rgb, g.rgb) and np.array_equal(f.depth, g.depth)
    for bad in ({"time_of_day": 0.5, "sun": 1}, {"lamp_factor": 1.0}, {"time_of_day": "noon"}, 0.5):
        with pytest.raises(ConfigError, match="lighting must be a SequenceLighting or a dict"):
            simscenes.render(simscenes_scene, g.T_wc[None], lighting=bad)


def test_plugin_scene_is_the_shipped_tiny_config():
    from simscenes.pytest_plugin import TINY as PLUGIN_TINY

    assert parse_config(DatasetConfig, PLUGIN_TINY, "plugin").digest() == load_config(TINY).digest()


def test_correspondences_reproject_within_the_stated_noise(simscenes_frames):
    f = simscenes_frames[1]
    exact = correspondences(f, 300, seed=1)
    uv, z = geo.project(f.K, f.T_wc, exact.pts_world_N3)
    assert np.abs(uv - exact.uv_N2).max() < 1e-3 and exact.inlier_N.all()  # labels are exact at centres
    np.testing.assert_allclose(geo.transform_points(f.T_wc, exact.pts_cam_N3), exact.pts_world_N3, atol=1e-4)
    noisy = correspondences(f, 300, pixel_noise=1.5, depth_noise=0.01, outlier_fraction=0.25, seed=1)
    assert (~noisy.inlier_N).sum() == 75  # exactly round(0.25 * 300)
    res = geo.project(f.K, f.T_wc, noisy.pts_world_N3)[0] - noisy.uv_N2
    r_in = res[noisy.inlier_N]
    assert 1.3 < r_in.std() < 1.7 and np.abs(r_in.mean(0)).max() < 0.3  # sigma 1.5 px per axis
    assert np.median(np.linalg.norm(res[~noisy.inlier_N], axis=1)) > 10 * 1.5
    rel = np.linalg.norm(noisy.pts_cam_N3, axis=1) / np.linalg.norm(exact.pts_cam_N3, axis=1) - 1
    assert 0.007 < rel[noisy.inlier_N].std() < 0.013
    again = correspondences(f, 300, pixel_noise=1.5, depth_noise=0.01, outlier_fraction=0.25, seed=1)
    assert np.array_equal(again.uv_N2, noisy.uv_N2) and np.array_equal(again.inlier_N, noisy.inlier_N)
    with pytest.raises(DataError, match="labelled pixels"):
        correspondences(f, 10**6)


def test_random_case_is_exact_and_seeded():
    c = random_case(50, seed=4)
    uv, z = geo.project(c.K, c.T_wc, c.pts_world_N3)
    assert np.abs(uv - c.uv_N2).max() < 1e-8 and (z > 0).all()
    assert np.array_equal(random_case(50, seed=4).pts_world_N3, c.pts_world_N3)
    assert not np.array_equal(random_case(50, seed=5).pts_world_N3, c.pts_world_N3)
    with pytest.raises(GeometryError, match="depth_range"):
        random_case(5, depth_range=(2.0, 1.0))


def test_frame_dataset_with_workers_yields_the_same_tensors(tiny_dataset, tmp_path):
    from simscenes.export import export
    from simscenes.torch import FrameDataset

    for root in (tiny_dataset, export(tiny_dataset, "dsac", tmp_path / "d", calibration="matrix")):
        ds = FrameDataset(root, "train", sparsity="count:15", labels="exclude")
        assert len(ds) == 12
        item = ds[3]
        assert item["image"].shape == (3, 32, 40) and item["image"].dtype == torch.float32
        assert item["coords"].shape == (3, 32, 40) and item["mask"].shape == (1, 32, 40)
        assert int(item["mask"].sum()) == 15 and item["K"].dtype == torch.float64
        ref = simscenes.load_dataset(root).frame("train", item["seq"], item["index"])
        np.testing.assert_array_equal(item["T_wc"].numpy(), ref.T_wc)
        batches = {}
        for workers in (0, 2):
            loader = torch.utils.data.DataLoader(ds, batch_size=4, num_workers=workers)
            batches[workers] = list(loader)
        for a, b in zip(batches[0], batches[2]):
            for k in ("image", "depth", "coords", "mask", "K", "T_wc"):
                assert torch.equal(torch.nan_to_num(a[k]), torch.nan_to_num(b[k])), k


@pytest.mark.slow
def test_the_plugin_works_in_a_project_that_only_installs_simscenes(tmp_path):
    """A user's test file, in a folder of its own, gets the fixtures through the entry point."""
    (tmp_path / "test_user.py").write_text(
        textwrap.dedent(
            """
            import numpy as np
            import simscenes

            def test_frames(simscenes_frames):
                f = simscenes_frames[0]
                assert f.depth.shape == (32, 40) and (f.depth > 0).mean() > 0.9

            def test_dataset(simscenes_dataset):
                root = simscenes_dataset(camera__width=48)
                ds = simscenes.load_dataset(root)
                assert ds.image_size == (32, 48)
                print("DATASET", root)
            """
        )
    )
    cmd = [
        sys.executable,
        "-m",
        "pytest",
        "-s",
        str(tmp_path / "test_user.py"),
        "--rootdir",
        str(tmp_path),
        "-o",
        f"cache_dir={tmp_path / '.cache'}",
    ]
    runs = [subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=600) for _ in range(2)]
    for r in runs:
        assert r.returncode == 0 and "2 passed" in r.stdout, r.stdout + r.stderr
    paths = [line.split()[-1] for r in runs for line in r.stdout.splitlines() if "DATASET" in line]
    assert len(paths) == 2 and paths[0] == paths[1] and ".cache" in paths[0]  # generated once, then reused
    assert "simscenes fixtures: renderer raster" in runs[0].stdout


@pytest.mark.slow
def test_the_shipped_example_test_file_passes():
    r = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", str(REPO / "examples/test_opencv_pnp.py")],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0 and "passed" in r.stdout, r.stdout + r.stderr
