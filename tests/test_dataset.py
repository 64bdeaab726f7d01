"""Writer/reader round trip, determinism, resume and bad input on a tiny dataset."""

import filecmp
import os
import shutil

import numpy as np
import pytest
from conftest import REPO, TINY, assert_figure_png, assert_poses_close, tiny_config

import simscenes
from simscenes import geometry as geo
from simscenes import golden
from simscenes.generate import GenerationError, generate
from simscenes.io.files import DatasetFileError
from simscenes.io.formats.simscenes.layout import frame_path
from simscenes.trajectory import TrajectoryError

FIXTURES = REPO / "tests/fixtures"


def _frame_files(root):
    return sorted(p.relative_to(root) for p in root.rglob("frame-*") if p.is_file())


def test_api_and_round_trip_bit_exact(tiny_dataset):
    """What the reader returns equals what the renderers produce for that pose, bit for bit."""
    from simscenes.planning import plan
    from simscenes.renderers import FrameRenderer

    ds = simscenes.load_dataset(tiny_dataset)
    assert ds.image_size == (32, 40) and ds.K.shape == (3, 3)
    assert ds.sequences("train") == ["seq-00", "seq-01"] and ds.sequences("test") == ["seq-00"]
    assert ds.num_frames("train", "seq-00") == 6
    f = ds.frame("train", "seq-01", 3)
    assert f.rgb.dtype == np.uint8 and f.rgb.shape == (32, 40, 3)
    assert f.depth.dtype == np.float32 and f.coords.shape == (32, 40, 3) and f.instance.dtype == np.uint16
    assert f.T_wc.dtype == np.float64 and geo.is_rotation(f.T_wc[:3, :3])
    np.testing.assert_array_equal(f.T_wc, ds.poses("train", "seq-01")[3])
    cfg = tiny_config()
    scene, K, plans = plan(cfg)
    sp = [p for p in plans if p.split == "train" and p.name == "seq-01"][0]
    with FrameRenderer(scene, K, cfg) as fr:
        rgb, gt = fr.render(sp, 3)
    np.testing.assert_array_equal(f.rgb, rgb)
    np.testing.assert_array_equal(f.depth, gt.depth)
    np.testing.assert_array_equal(f.coords, gt.coords)  # NaN positions equal too
    np.testing.assert_array_equal(f.instance, gt.instance)
    # every frame: coordinates are its depth back-projected through its pose
    for seq in ds.sequences("train"):
        for i in range(ds.num_frames("train", seq)):
            fr = ds.frame("train", seq, i)
            v = fr.depth > 0
            back = geo.depth_to_world(fr.depth, ds.K, fr.T_wc)
            assert np.abs(back[v] - fr.coords[v]).max() <= 1e-4
    # the static map file holds exactly the scene's triangles
    import trimesh

    ply = trimesh.load(tiny_dataset / "scene" / "static.ply", process=False)
    verts, faces = scene.static_merged()
    np.testing.assert_allclose(np.asarray(ply.vertices), verts, atol=1e-6)
    np.testing.assert_array_equal(np.asarray(ply.faces), faces)


@pytest.mark.slow
def test_same_seed_same_bytes_other_seed_differs(tiny_dataset, tmp_path):
    again = tmp_path / "again"
    generate(tiny_config(), again, progress=False, workers=2)
    names = _frame_files(tiny_dataset)
    assert names == _frame_files(again) and len(names) > 50
    _, mismatch, errors = filecmp.cmpfiles(tiny_dataset, again, [str(n) for n in names], shallow=False)
    assert not mismatch and not errors
    other = tmp_path / "other"
    generate(tiny_config(seed=1), other, progress=False)
    a = simscenes.load_dataset(tiny_dataset).frame("train", "seq-00", 0)
    b = simscenes.load_dataset(other).frame("train", "seq-00", 0)
    assert not np.array_equal(a.rgb, b.rgb)


def test_resume_finishes_without_redoing(tiny_dataset, tmp_path):
    part = tmp_path / "part"
    shutil.copytree(tiny_dataset, part)
    done = frame_path(part, "train", "seq-00", 0, "color.png")
    mtime = done.stat().st_mtime_ns
    # simulate a kill: frame 2 lost its marker and one file; a stray temp file remains
    os.remove(frame_path(part, "train", "seq-01", 2, "meta.json"))
    os.remove(frame_path(part, "train", "seq-01", 2, "depth.exr"))
    (part / "train" / "seq-01" / ".frame-000002.depth.exr.tmp123").write_bytes(b"partial")
    generate(tiny_config(), part, progress=False)
    assert done.stat().st_mtime_ns == mtime  # finished frames untouched
    for n in ["train/seq-01/frame-000002.depth.exr", "train/seq-01/frame-000002.meta.json"]:
        assert filecmp.cmp(part / n, tiny_dataset / n, shallow=False)
    simscenes.load_dataset(part).frame("train", "seq-01", 2)


def test_target_with_other_dataset_or_files_refused(tiny_dataset, tmp_path):
    with pytest.raises(GenerationError, match="another dataset"):
        generate(tiny_config(seed=3), tiny_dataset, progress=False)
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "notes.txt").write_text("x")
    with pytest.raises(GenerationError, match="not empty"):
        generate(tiny_config(), junk, progress=False)
    with pytest.raises(GenerationError, match="refusing"):
        generate(tiny_config(), junk, progress=False, overwrite=True)
    assert (junk / "notes.txt").exists()


def test_corrupt_and_incomplete_files_named(tiny_dataset, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(tiny_dataset, bad)
    frame_path(bad, "train", "seq-00", 1, "depth.exr").write_bytes(b"not an exr")
    ds = simscenes.load_dataset(bad)
    with pytest.raises(DatasetFileError, match="frame-000001.depth.exr"):
        ds.frame("train", "seq-00", 1)
    frame_path(bad, "train", "seq-00", 2, "pose.txt").write_text("1 0 0\n0 1 0\n")
    with pytest.raises(DatasetFileError, match="frame-000002.pose.txt"):
        ds.frame("train", "seq-00", 2)
    os.remove(frame_path(bad, "train", "seq-00", 3, "color.png"))
    with pytest.raises(DatasetFileError, match="missing file.*frame-000003.color.png"):
        ds.frame("train", "seq-00", 3)
    (bad / "dataset.json").write_text("{trunc")
    with pytest.raises(DatasetFileError, match="corrupt JSON"):
        simscenes.load_dataset(bad)
    with pytest.raises(DatasetFileError, match="not found"):
        simscenes.load_dataset(tmp_path / "nowhere")


def test_scene_too_small_for_trajectories_errors(tmp_path):
    cfg = tiny_config("trajectory.train.frames=400", "trajectory.speed_mps=3.0", "trajectory.max_attempts=5")
    with pytest.raises(TrajectoryError, match="too small"):
        generate(cfg, tmp_path / "x", progress=False)
    assert not (tmp_path / "x").exists()


def test_cli_info_and_preview(tiny_dataset, tmp_path):
    from typer.testing import CliRunner

    from simscenes.cli import app

    r = CliRunner().invoke(app, ["info", str(tiny_dataset), "--sparsity", "count:15"])
    assert r.exit_code == 0, r.output
    assert "train       2 sequences, 12 frames" in r.output and "labelled 1.172% of pixels" in r.output  # 15 / (32*40)
    assert "distinct    too few SIFT matches" in r.output  # 40x32 frames: no figure, said so
    r = CliRunner().invoke(app, ["preview", str(tiny_dataset), "--out", str(tmp_path / "p.png")])
    assert r.exit_code == 0, r.output
    assert_figure_png(tmp_path / "p.png", (12, 2.4 * 4), 110)  # 4 frames: 2 per sequence
    r = CliRunner().invoke(app, ["generate", str(TINY), "--out", str(tmp_path / "y"), "--set", "camera.fov_y_deg=200"])
    assert r.exit_code == 2 and "camera.fov_y_deg" in r.output


def test_version_1_datasets_read_and_match_version_2(tmp_path):
    """The v1 fixture (coords and whole static labels stored) reads, and a v2 dataset of the same
    config (coords derived from depth, static depth stored behind occluders) holds the same labels:
    instances exactly; poses to a few ulp and RGB within the golden frames' tolerances (the fixture
    was made on another CPU); depth and coordinates to float32 rounding."""
    v1 = simscenes.load_dataset(FIXTURES / "v1-tiny-occ", labels="static_map")
    assert v1.version == 1 and (FIXTURES / "v1-tiny-occ/train/seq-00/frame-000000.coords.exr").is_file()
    out = generate(tiny_config("occluders.count=2", "occluders.splits=both"), tmp_path / "v2", progress=False)
    v2 = simscenes.load_dataset(out, labels="static_map")
    assert v2.version == 2 and not list(out.rglob("*coords.exr"))
    behind = 0
    for s in v1.splits():
        for q in v1.sequences(s):
            assert_poses_close(v1.poses(s, q), v2.poses(s, q))
            for i in range(v1.num_frames(s, q)):
                a, b = v1.frame(s, q, i), v2.frame(s, q, i)
                assert golden.rgb_differences(a.rgb, b.rgb, "raster") == []
                assert np.array_equal(a.instance, b.instance)
                v = a.observed_depth > 0
                assert np.array_equal(v, b.observed_depth > 0)
                np.testing.assert_allclose(b.observed_depth[v], a.observed_depth[v], rtol=2e-6)
                assert np.abs(b.observed_coords[v] - a.observed_coords[v]).max() <= 2e-6  # ~2 ulp at 4-8 m
                if v1.has_occluders(s, q):
                    vs = a.static_depth > 0
                    np.testing.assert_allclose(b.static_depth[vs], a.static_depth[vs], rtol=2e-6)
                    assert np.abs(b.static_coords[vs] - a.static_coords[vs]).max() <= 2e-6
                    np.testing.assert_array_equal(b.depth > 0, a.depth > 0)  # static_map labels
                    behind += int(a.occluder_mask.sum())
    assert behind > 0  # occluders were in view, so labels behind them were compared


def test_resume_refuses_another_format_or_encoding(tiny_dataset, tmp_path):
    shutil.copytree(FIXTURES / "v1-tiny-occ", tmp_path / "v1")
    with pytest.raises(GenerationError, match="format version 1"):
        generate(tiny_config("occluders.count=2", "occluders.splits=both"), tmp_path / "v1", progress=False)
    with pytest.raises(GenerationError, match="encoding"):
        generate(tiny_config("output.exr_compression=zip"), tiny_dataset, progress=False)


def test_every_encoding_is_lossless_and_keeps_the_digest(tiny_dataset, tmp_path):
    """`output.*` changes bytes on disk, never the decoded frames (float32 / 8- and 16-bit exact)."""
    ref = simscenes.load_dataset(tiny_dataset, labels="static_map")
    cfgs = [
        tiny_config("output.exr_compression=none", "output.png_compression=0"),
        tiny_config("output.exr_compression=piz", "output.png_compression=9"),
    ]
    sizes = []
    for k, cfg in enumerate(cfgs):
        assert cfg.digest() == tiny_config().digest()
        out = generate(cfg, tmp_path / f"e{k}", progress=False)
        sizes.append(sum(p.stat().st_size for p in out.rglob("frame-*")))
        ds = simscenes.load_dataset(out, labels="static_map")
        for s in ref.splits():
            for q in ref.sequences(s):
                for i in range(ref.num_frames(s, q)):
                    a, b = ref.frame(s, q, i), ds.frame(s, q, i)
                    for name in ("rgb", "depth", "instance", "T_wc"):
                        assert np.array_equal(getattr(a, name), getattr(b, name)), name
                    np.testing.assert_array_equal(a.coords, b.coords)
    assert sizes[0] > 1.5 * sizes[1]  # the encodings really differ on disk
