"""The COLMAP export, read by pycolmap's own reader: exact poses and K, points3D that reproject
into every image of their tracks, hloc's query list, and test frames localized against the
exported model by pycolmap recover their true poses."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

import simscenes
from simscenes import geometry as geo
from simscenes.cli import app
from simscenes.errors import DatasetFileError
from simscenes.export import export

pycolmap = pytest.importorskip("pycolmap")


@pytest.fixture(scope="module")
def exported(tiny_dataset, tmp_path_factory):
    root = tmp_path_factory.mktemp("colmap")
    return {
        "bin": export(tiny_dataset, "colmap", root / "bin"),
        "text": export(tiny_dataset, "colmap", root / "text", text=True),
    }


def _T_wc(image) -> np.ndarray:
    T_cw = np.eye(4)
    T_cw[:3] = image.cam_from_world().matrix()
    return geo.invert_pose(T_cw)


def test_pycolmap_reads_the_exact_poses_k_and_points_that_reproject(tiny_dataset, exported):
    ds = simscenes.load_dataset(tiny_dataset)
    rec = pycolmap.Reconstruction(str(exported["bin"] / "sparse" / "0"))
    want = {
        f"train/{q}/frame-{i:06d}.png": T for q in ds.sequences("train") for i, T in enumerate(ds.poses("train", q))
    }
    assert {im.name for im in rec.images.values()} == set(want)
    for im in rec.images.values():
        np.testing.assert_allclose(_T_wc(im), want[im.name], rtol=0, atol=1e-12)
        fx, fy, cx, cy = rec.cameras[im.camera_id].params
        np.testing.assert_allclose([[fx, 0, cx], [0, fy, cy], [0, 0, 1]], ds.K, rtol=0, atol=1e-12)
        assert (exported["bin"] / "images" / im.name).is_file()
    assert len(rec.points3D) > 100 and np.mean([len(p.track.elements) for p in rec.points3D.values()]) > 2
    worst = 0.0
    for im in rec.images.values():
        cam = rec.cameras[im.camera_id]
        for p2 in im.points2D:
            if p2.has_point3D():
                uv = cam.img_from_cam((im.cam_from_world() * rec.points3D[p2.point3D_id].xyz)[None])[0]
                worst = max(worst, float(np.abs(uv - p2.xy).max()))
    assert worst < 1e-3  # depth points: exact up to float32 coordinates
    # our pixel-centre convention is COLMAP's: a point made at pixel (i, j) is observed at (j + 0.5, i + 0.5)
    own = [p2.xy for im in rec.images.values() for p2 in im.points2D[:5]]
    assert all(np.allclose(xy - 0.5, np.round(xy - 0.5), atol=0) for xy in own)


def test_the_text_model_is_the_binary_one_and_the_queries_list_names_every_test_frame(tiny_dataset, exported):
    a = pycolmap.Reconstruction(str(exported["bin"] / "sparse" / "0"))
    b = pycolmap.Reconstruction(str(exported["text"] / "sparse" / "0"))
    assert (exported["text"] / "sparse" / "0" / "images.txt").is_file()
    assert sorted(a.images) == sorted(b.images) and len(a.points3D) == len(b.points3D)
    for k in a.images:
        np.testing.assert_allclose(_T_wc(a.images[k]), _T_wc(b.images[k]), atol=1e-12)
    ds = simscenes.load_dataset(tiny_dataset)
    lines = (exported["bin"] / "queries_with_intrinsics.txt").read_text().splitlines()
    names = [f"test/{q}/frame-{i:06d}.png" for q in ds.sequences("test") for i in range(ds.num_frames("test", q))]
    assert [ln.split()[0] for ln in lines] == names
    f = lines[0].split()
    assert f[1:4] == ["PINHOLE", str(ds.image_size[1]), str(ds.image_size[0])]
    np.testing.assert_allclose([float(v) for v in f[4:]], [ds.K[0, 0], ds.K[1, 1], ds.K[0, 2], ds.K[1, 2]])


def test_pycolmap_localizes_test_frames_against_the_exported_model(tiny_dataset, exported):
    """Exact 2D-3D matches from the labels: the model's points seen unoccluded in a test frame's
    true view, at their projections; pycolmap's LO-RANSAC + refinement gives back the pose."""
    ds = simscenes.load_dataset(tiny_dataset)
    rec = pycolmap.Reconstruction(str(exported["bin"] / "sparse" / "0"))
    cam = next(iter(rec.cameras.values()))
    P = np.array([p.xyz for p in rec.points3D.values()])
    H, W = ds.image_size
    for q in ds.sequences("test"):
        for i in (0, ds.num_frames("test", q) - 1):
            f = ds.frame("test", q, i)
            uv, z = geo.project(f.K, f.T_wc, P)
            ok = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < W) & (uv[:, 1] >= 0) & (uv[:, 1] < H)
            px = np.floor(uv[ok]).astype(int)
            seen = np.abs(f.observed_depth[px[:, 1], px[:, 0]] - z[ok]) < 0.01 * z[ok]
            assert seen.sum() >= 12
            got = pycolmap.estimate_and_refine_absolute_pose(uv[ok][seen], P[ok][seen], cam)
            T_cw = np.eye(4)
            T_cw[:3] = got["cam_from_world"].matrix()
            t_err, r_err = geo.pose_errors(geo.invert_pose(T_cw), f.T_wc)
            assert t_err < 1e-4 and r_err < 1e-3, (q, i, t_err, r_err)


def test_colmap_export_options_that_do_not_apply_are_refused(tiny_dataset, tmp_path):
    from simscenes.errors import ConfigError

    for kw, word in (({"init": True}, "--init"), ({"resample": True}, "--resample")):
        with pytest.raises(ConfigError, match=word):
            export(tiny_dataset, "colmap", tmp_path / "x", **kw)
    with pytest.raises(ConfigError, match="--text applies to --format colmap only"):
        export(tiny_dataset, "dsac", tmp_path / "y", text=True)


def test_an_exported_model_reads_back_as_a_dataset_with_the_same_poses_k_and_labelled_cells(tiny_dataset, exported):
    ds, orig = simscenes.load_dataset(exported["bin"]), simscenes.load_dataset(tiny_dataset)
    assert ds.format == "colmap" and ds.splits() == ["train"] and ds.sequences("train") == orig.sequences("train")
    rec = pycolmap.Reconstruction(str(exported["bin"] / "sparse" / "0"))
    for q in ds.sequences("train"):
        np.testing.assert_allclose(ds.poses("train", q), orig.poses("train", q), rtol=0, atol=1e-12)
        for i in range(ds.num_frames("train", q)):
            f, g = ds.frame("train", q, i), orig.frame("train", q, i)
            np.testing.assert_allclose(f.K, g.K, rtol=0, atol=1e-12)
            assert np.array_equal(f.rgb, g.rgb)
            im = next(m for m in rec.images.values() if m.name == f"train/{q}/frame-{i:06d}.png")
            observed = {(int(p.xy[1]), int(p.xy[0])) for p in im.points2D if p.has_point3D()}
            assert set(zip(*np.nonzero(f.label_mask))) == observed  # a labelled pixel where a point is observed
            r, c = np.nonzero(f.label_mask)
            np.testing.assert_allclose(f.depth[r, c], g.observed_depth[r, c], rtol=0.02)  # the surface seen there
    r = CliRunner().invoke(app, ["info", str(exported["bin"])])
    assert r.exit_code == 0 and "colmap" in r.output, r.output


def test_a_distorted_camera_is_refused_by_name_and_a_test_list_picks_the_test_split(exported, tmp_path):
    import shutil

    root = tmp_path / "m"
    shutil.copytree(exported["text"], root)
    (root / "test_list.txt").write_text("train/seq-01/frame-000000.png\ntrain/seq-01/frame-000001.png\n")
    ds = simscenes.load_dataset(root)
    assert ds.splits() == ["test", "train"] and ds.num_frames("test", "seq-01") == 2
    cams = root / "sparse" / "0" / "cameras.txt"
    lines = [ln if ln.startswith("#") else ln.replace("PINHOLE", "SIMPLE_RADIAL").rsplit(" ", 1)[0] + " 0.1"
             for ln in cams.read_text().splitlines()]  # fmt: skip
    cams.write_text("\n".join(lines) + "\n")
    with pytest.raises(DatasetFileError, match="SIMPLE_RADIAL camera"):
        simscenes.load_dataset(root)
