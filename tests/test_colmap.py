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
    with pytest.raises(ConfigError, match="--resample and --init apply to --format dsac only"):
        export(tiny_dataset, "colmap", tmp_path / "y", init=True, resample=True)
    with pytest.raises(ConfigError, match=r"unknown --points 'mesh'; use one of \('depth', 'sfm'\)"):
        export(tiny_dataset, "colmap", tmp_path / "y", points="mesh")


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
    assert r.exit_code == 0 and "colmap" in r.output and "\ndistinct    " in r.output, r.output  # measured on the spot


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


def _reprojection_px(rec) -> np.ndarray:
    errs = []
    for im in rec.images.values():
        cam = rec.cameras[im.camera_id]
        for p2 in im.points2D:
            if p2.has_point3D():
                uv = cam.img_from_cam((im.cam_from_world() * rec.points3D[p2.point3D_id].xyz)[None])[0]
                errs.append(float(np.linalg.norm(uv - p2.xy)))
    return np.array(errs)


@pytest.mark.slow
def test_sfm_points_are_pycolmaps_triangulation_on_the_true_surface(textured_dataset, tmp_path):
    """--points sfm: the exact poses, points3D from a real SfM whose observations reproject as
    COLMAP's triangulation left them (median well under 0.5 px, none past its 4 px filter), and
    which lie near the rendered surface (real SfM error: centimetres, not float rounding)."""
    ds = simscenes.load_dataset(textured_dataset)
    out = export(textured_dataset, "colmap", tmp_path / "sfm", points="sfm")
    rec = pycolmap.Reconstruction(str(out / "sparse" / "0"))
    assert len(rec.images) == sum(ds.num_frames("train", q) for q in ds.sequences("train"))
    for im in rec.images.values():
        _, q, stem = im.name.split("/")
        np.testing.assert_allclose(_T_wc(im), ds.poses("train", q)[int(stem[6:12])], rtol=0, atol=1e-12)
    err = _reprojection_px(rec)
    assert len(rec.points3D) > 100 and np.median(err) < 0.5 and err.max() <= 4.0 + 1e-6
    side = simscenes.io.formats.common.read_sidecar(out)
    assert side["sfm"]["points"] >= len(rec.points3D) and "SfM" in side["points3D"]
    gaps = []  # each point's depth against the true depth around its first observation (3x3 pixels: edges)
    for pt in rec.points3D.values():
        el = pt.track.elements[0]
        im = rec.images[el.image_id]
        _, q, stem = im.name.split("/")
        f = ds.frame("train", q, int(stem[6:12]))
        x, y = im.points2D[el.point2D_idx].xy
        z = (im.cam_from_world() * pt.xyz)[2]
        win = f.observed_depth[max(int(y) - 1, 0) : int(y) + 2, max(int(x) - 1, 0) : int(x) + 2]
        gaps.append(np.abs(z - win).min())
    # measured: median 5.3 cm, 68% within 10 cm (short baselines along the sequences at 160x120)
    assert np.median(gaps) < 0.1 and np.mean(np.array(gaps) < 0.1) > 0.5, (
        np.median(gaps),
        np.mean(np.array(gaps) < 0.1),
    )
    with pytest.raises(simscenes.errors.ConfigError, match="--points applies to --format colmap only"):
        export(textured_dataset, "dsac", tmp_path / "x", points="sfm")


def test_a_distorted_model_is_undistorted_by_pycolmap_into_one_the_reader_takes(exported, tmp_path):
    """``simscenes undistort``: an OPENCV camera (k1 = 0.05) becomes PINHOLE, the poses stay as
    they were, the points reproject into the undistorted keypoints, and the folder reads as a
    dataset; a second run into the same folder is refused, and nothing else is left behind."""
    import shutil

    root = tmp_path / "distorted"
    shutil.copytree(exported["bin"], root)
    rec = pycolmap.Reconstruction(str(root / "sparse" / "0"))  # the same views through a lens with k1 = 0.05:
    for cid, cam in list(rec.cameras.items()):  # its keypoints where that lens puts them
        fx, fy, cx, cy = cam.params
        rec.cameras[cid] = pycolmap.Camera(model="OPENCV", width=cam.width, height=cam.height,
                                           params=[fx, fy, cx, cy, 0.05, 0, 0, 0], camera_id=cid)  # fmt: skip
    for im in rec.images.values():
        for p2 in im.points2D:
            if p2.has_point3D():
                p3 = im.cam_from_world() * rec.points3D[p2.point3D_id].xyz
                p2.xy = rec.cameras[im.camera_id].img_from_cam(p3[None])[0]
    rec.write(str(root / "sparse" / "0"))
    with pytest.raises(DatasetFileError, match="OPENCV camera.*simscenes undistort"):
        simscenes.load_dataset(root)
    r = CliRunner().invoke(app, ["undistort", str(root), "--out", str(tmp_path / "pinhole")])
    assert r.exit_code == 0, r.output
    ds = simscenes.load_dataset(tmp_path / "pinhole")
    src = pycolmap.Reconstruction(str(root / "sparse" / "0"))
    rec = pycolmap.Reconstruction(str(tmp_path / "pinhole" / "sparse"))
    assert {c.model.name for c in rec.cameras.values()} == {"PINHOLE"}
    by_name = {im.name: im for im in src.images.values()}
    for im in rec.images.values():
        np.testing.assert_allclose(_T_wc(im), _T_wc(by_name[im.name]), rtol=0, atol=1e-9)
    assert _reprojection_px(rec).max() < 0.5
    q = ds.sequences("train")[0]
    assert ds.frame("train", q, 0).rgb.shape[:2] == ds.image_size
    r = CliRunner().invoke(app, ["undistort", str(root), "--out", str(tmp_path / "pinhole")])
    assert r.exit_code == 2 and "exists" in r.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["distorted", "pinhole"]


def test_a_model_pycolmap_reconstructs_from_the_images_alone_is_a_dataset_that_trains(textured_dataset, tmp_path):
    """A user's own capture: COLMAP's incremental SfM of the training images alone (unknown poses,
    SIFT, exhaustive matching; not our poses or points), brought to metres by its camera centres
    (COLMAP's scale is arbitrary; the method works in metres), reads as a dataset whose poses are
    the true ones to SfM error and whose SfM-like labels reproject, and `tiny` trains a few steps
    on it (one sequence a batch: COLMAP registered one sequence of the two here)."""
    import shutil

    from conftest import REPO

    from simscenes.export.undistort import undistort
    from simscenes_train.config import load_train_config
    from simscenes_train.trainer import Trainer

    pycolmap.logging.minloglevel = 2
    images = tmp_path / "capture" / "images"
    shutil.copytree(export(textured_dataset, "colmap", tmp_path / "exp") / "images" / "train", images / "train")
    db = tmp_path / "database.db"
    pycolmap.extract_features(db, images, camera_mode=pycolmap.CameraMode.SINGLE, device=pycolmap.Device.cpu)
    pycolmap.match_exhaustive(db, device=pycolmap.Device.cpu)
    opts = pycolmap.IncrementalPipelineOptions()
    opts.num_threads, opts.random_seed = 1, 0
    models = pycolmap.incremental_mapping(db, images, tmp_path / "sfm", options=opts)
    best = max(models.values(), key=lambda r: r.num_reg_images())
    n = best.num_reg_images()
    assert n >= 8, f"pycolmap registered {n} images"
    truth = simscenes.load_dataset(textured_dataset)  # metric scale, as a user's GPS or tape would give it:
    names = sorted(im.name for im in best.images.values())  # COLMAP's own frame and scale are arbitrary
    where = np.array([truth.poses("train", n.split("/")[1])[int(n.split("/")[2][6:12])][:3, 3] for n in names])
    ransac = pycolmap.RANSACOptions()
    ransac.max_error = 0.05
    best.transform(pycolmap.align_reconstruction_to_locations(best, names, where, 3, ransac))
    (tmp_path / "capture" / "sparse" / "0").mkdir(parents=True)
    best.write(str(tmp_path / "capture" / "sparse" / "0"))
    model = {c.model.name for c in best.cameras.values()}
    root = tmp_path / "capture"
    if model != {"PINHOLE"} and model != {"SIMPLE_PINHOLE"}:  # COLMAP's default SIMPLE_RADIAL: undistort first
        with pytest.raises(DatasetFileError, match="simscenes undistort"):
            simscenes.load_dataset(root)
        root = undistort(root, tmp_path / "pinhole")
    ds = simscenes.load_dataset(root, label_stride=8)
    assert ds.format == "colmap" and sum(ds.num_frames("train", q) for q in ds.sequences("train")) == n
    got = np.concatenate([ds.poses("train", q)[:, :3, 3] for q in ds.sequences("train")])
    assert np.median(np.linalg.norm(got - where, axis=1)) < 0.05  # the reader's T_wc of COLMAP's own poses
    f = ds.frame("train", ds.sequences("train")[0], 0)
    uv, z = geo.project(f.K, f.T_wc, f.coords[f.label_mask].astype(np.float64))
    assert f.label_mask.sum() > 10 and (z > 0).all()
    rows, cols = np.nonzero(f.label_mask)  # each label (at its cell's centre pixel) reprojects into its cell
    assert (np.floor(uv[:, 0] / 8) == cols // 8).all() and (np.floor(uv[:, 1] / 8) == rows // 8).all()
    cfg = load_train_config(
        REPO / "configs/train/tiny.yaml", ["steps=3", "eval_every=0", "image_height=120", "sequences_per_batch=1"]
    )
    Trainer(cfg, root, tmp_path / "run", progress=False).train()
    assert (tmp_path / "run" / "checkpoint.pt").is_file()
