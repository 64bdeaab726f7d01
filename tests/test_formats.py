"""Real-dataset readers (7Scenes, 12Scenes, Cambridge, DSAC*/ACE) on tiny fixtures with known
poses, and export -> read round trips."""

import json

import cv2
import numpy as np
import pytest
from conftest import REPO, tiny_config

import simscenes
from simscenes import geometry as geo
from simscenes.errors import ConfigError, ExportError
from simscenes.export import export
from simscenes.io import files
from simscenes.io.formats import detect_format
from simscenes.io.formats.cambridge import output_size
from simscenes.io.formats.sevenscenes import D2RGB

WALL_X = 3.0  # every fixture looks at the plane x = 3 (world), so depth is analytic


def wall_depth(K, T_wc, hw):
    """Analytic z-depth of the plane x = WALL_X at every pixel centre."""
    uv = geo.pixel_centres(*hw)
    d = np.concatenate([uv, np.ones(hw + (1,))], -1) @ np.linalg.inv(K).T  # camera ray with z = 1
    dw = d @ T_wc[:3, :3].T
    return ((WALL_X - T_wc[0, 3]) / dw[..., 0]).astype(np.float64)


def camera(k):
    """Cameras in front of the wall, looking roughly along +x."""
    eye = np.array([0.2 * k, 0.3 - 0.1 * k, 1.2 + 0.05 * k])
    return geo.look_at(eye, np.array([WALL_X, 0.1 * k, 1.0 + 0.1 * k]))


def noise_rgb(hw, seed):
    return np.random.default_rng(seed).integers(0, 255, hw + (3,), dtype=np.uint8)


def check_on_wall(f, tol=2e-3):
    """Labels: points on the wall, depth = their camera z, each within half a pixel of its centre."""
    v = f.label_mask
    assert v.any()
    c = f.coords[v].astype(np.float64)
    assert np.abs(c[:, 0] - WALL_X).max() < tol
    uv, z = geo.project(f.K, f.T_wc, c)
    np.testing.assert_allclose(z, f.depth[v], atol=1e-5)
    i, j = np.nonzero(v)
    assert np.abs(uv - np.stack([j + 0.5, i + 0.5], 1)).max() <= 0.5 + 1e-4


# ----------------------------------------------------------------------------- 7Scenes
def write_7scenes(root, seqs=((1, "train"), (2, "train"), (3, "test")), n=2):
    K_d = geo.intrinsics_from_index_convention(geo.intrinsics(585.0, 585.0, 320, 240))
    truth = {}
    for s, split in seqs:
        d = root / f"seq-{s:02d}"
        d.mkdir(parents=True)
        for i in range(n):
            T_rgb = camera(s + 0.5 * i)
            T_d = T_rgb @ D2RGB  # the file holds the depth sensor's pose
            files.write_png(d / f"frame-{i:06d}.color.png", noise_rgb((480, 640), s * 10 + i))
            files.write_depth_png(d / f"frame-{i:06d}.depth.png", wall_depth(K_d, T_d, (480, 640)))
            files.write_pose(d / f"frame-{i:06d}.pose.txt", T_d)
            truth[(split, f"seq-{s:02d}", i)] = T_rgb
    for split, name in (("train", "TrainSplit.txt"), ("test", "TestSplit.txt")):
        (root / name).write_text("".join(f"sequence{s}\n" for s, sp in seqs if sp == split))
    return truth


def test_7scenes_registers_raw_depth_and_poses_to_the_rgb_camera(tmp_path):
    truth = write_7scenes(tmp_path / "chess")
    ds = simscenes.load_dataset(tmp_path / "chess")
    assert (
        ds.format == "7scenes" and ds.sequences("train") == ["seq-01", "seq-02"] and ds.sequences("test") == ["seq-03"]
    )
    np.testing.assert_allclose(ds.K, [[525, 0, 320.5], [0, 525, 240.5], [0, 0, 1]])
    for (split, q, i), T in truth.items():
        f = ds.frame(split, q, i)
        np.testing.assert_allclose(f.T_wc, T, atol=1e-9)
        check_on_wall(f)
        assert f.label_mask.mean() > 0.75  # the depth camera's narrower view leaves the borders unlabelled
        # registered depth agrees with the analytic RGB-camera depth to the mm quantisation
        ref = wall_depth(f.K, f.T_wc, f.depth.shape)
        assert np.median(np.abs(f.depth[f.label_mask] - ref[f.label_mask])) < 2e-3


def test_7scenes_bad_input_names_file_and_line(tmp_path):
    write_7scenes(tmp_path / "a")
    (tmp_path / "a/TestSplit.txt").unlink()
    with pytest.raises(files.DatasetFileError, match="TestSplit.txt"):
        simscenes.load_dataset(tmp_path / "a", format="7scenes")
    write_7scenes(tmp_path / "b")
    (tmp_path / "b/TrainSplit.txt").write_text("sequence1\nseq two\n")
    with pytest.raises(files.DatasetFileError, match="TrainSplit.txt line 2"):
        simscenes.load_dataset(tmp_path / "b")
    write_7scenes(tmp_path / "c")
    pose = tmp_path / "c/seq-01/frame-000001.pose.txt"
    pose.write_text("1 0 0 0\n0 1 0 0\n0 0 1\n0 0 0 1\n")
    with pytest.raises(files.DatasetFileError, match=r"frame-000001.pose.txt line 3: expected 4 numbers"):
        simscenes.load_dataset(tmp_path / "c").frame("train", "seq-01", 1)
    pose.write_text("1 0 0 0\n0 1 0 0\n0 0 1 x\n0 0 0 1\n")
    with pytest.raises(files.DatasetFileError, match="line 3: non-numeric"):
        simscenes.load_dataset(tmp_path / "c").frame("train", "seq-01", 1)
    pose.write_text("1 0 0 0\n0 2 0 0\n0 0 1 0\n0 0 0 1\n")
    with pytest.raises(files.DatasetFileError, match="not orthonormal"):
        simscenes.load_dataset(tmp_path / "c").frame("train", "seq-01", 1)
    pose.unlink()
    with pytest.raises(files.DatasetFileError, match="has no pose file"):
        simscenes.load_dataset(tmp_path / "c")


# ----------------------------------------------------------------------------- 12Scenes
def write_12scenes(root, n_test=2, n_train=3, inf_frame=3):
    (root / "data").mkdir(parents=True)
    Kc = geo.intrinsics(116.9, 116.7, 64.6, 48.9)  # index convention, as in info.txt
    Kd = geo.intrinsics(57.2, 57.2, 32.0, 24.0)
    mat = lambda K: " ".join(f"{v:g}" for v in np.pad(K, ((0, 1), (0, 1))).ravel()[:-1]) + " 1"  # noqa: E731
    (root / "info.txt").write_text(
        "m_versionNumber = 4\nm_sensorName = StructureSensor\nm_colorWidth = 128\nm_colorHeight = 96\n"
        "m_depthWidth = 64\nm_depthHeight = 48\nm_depthShift = 1000\n"
        f"m_calibrationColorIntrinsic = {mat(Kc)}\nm_calibrationColorExtrinsic = 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n"
        f"m_calibrationDepthIntrinsic = {mat(Kd)}\nm_calibrationDepthExtrinsic = 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n"
        f"m_frames.size = {n_test + n_train}\n"
    )
    (root / "split.txt").write_text(
        f"sequence0 [frames={n_test}]  [start=0 ; end={n_test - 1}]\n"
        f"sequence1 [frames={n_train}]  [start={n_test} ; end={n_test + n_train - 1}]\n"
    )
    truth = {}
    for i in range(n_test + n_train):
        T = camera(0.4 * i)
        stem = root / "data" / f"frame-{i:06d}"
        cv2.imwrite(f"{stem}.color.jpg", noise_rgb((96, 128), i))
        files.write_depth_png(f"{stem}.depth.png", wall_depth(geo.intrinsics_from_index_convention(Kd), T, (48, 64)))
        if i == inf_frame:
            Path_ = stem.with_name(stem.name + ".pose.txt")
            Path_.write_text("-INF -INF -INF -INF\n" * 4)
        else:
            files.write_pose(f"{stem}.pose.txt", T)
            truth[i] = T
    return Kc, truth


def test_12scenes_reader_splits_skips_inf_and_registers_depth(tmp_path):
    Kc, truth = write_12scenes(tmp_path / "apt1_kitchen")
    ds = simscenes.load_dataset(tmp_path / "apt1_kitchen")
    assert ds.format == "12scenes" and ds.image_size == (48, 64)
    assert ds.num_frames("test", "sequence0") == 2 and ds.num_frames("train", "sequence1") == 2  # INF skipped
    np.testing.assert_allclose(ds.K, geo.scale_intrinsics(geo.intrinsics_from_index_convention(Kc), 0.5, 0.5))
    got = [ds.frame("test", "sequence0", i).T_wc for i in range(2)] + [
        ds.frame("train", "sequence1", i).T_wc for i in range(2)
    ]
    for T, i in zip(got, [0, 1, 2, 4]):
        np.testing.assert_allclose(T, truth[i], atol=1e-12)
    f = ds.frame("train", "sequence1", 1)
    check_on_wall(f)
    assert f.rgb.shape == (48, 64, 3)
    (tmp_path / "apt1_kitchen/split.txt").write_text("sequence0 [frames=2] [start=0 ; end=5]\n")
    with pytest.raises(files.DatasetFileError, match="split.txt line 1"):
        simscenes.load_dataset(tmp_path / "apt1_kitchen")


# ----------------------------------------------------------------------------- Cambridge
def write_cambridge(root, hw0=(108, 192), focal=150.0):
    root.mkdir(parents=True)
    rng = np.random.default_rng(3)
    pts = np.stack([np.full(200, WALL_X), rng.uniform(-1.5, 2, 200), rng.uniform(0, 2.5, 200)], 1)
    pts = np.concatenate([pts, [[2.0, 0.5, 1.2]]])  # one point in front of the wall
    K0 = geo.intrinsics(focal, focal, hw0[1] / 2, hw0[0] / 2)
    names = {
        "train": [f"seq1/frame{i:05d}.png" for i in range(1, 4)],
        "test": [f"seq2/frame{i:05d}.png" for i in (1, 2)],
    }
    poses, cams, lines = {}, [], {}
    for split, ns in names.items():
        lines[split] = ["Visual Landmark Dataset V1", "ImageFile, Camera Position [X Y Z W P Q R]", ""]
        for k, n in enumerate(ns):
            T = camera(k + (3 if split == "test" else 0))
            poses[n] = T
            (root / n).parent.mkdir(exist_ok=True)
            cv2.imwrite(str(root / n), noise_rgb(hw0, len(cams)))
            c, q = geo.centre_and_quat_cw_from_pose(T)
            lines[split].append(f"{n} " + " ".join(f"{v:.17g}" for v in (*c, *q)))
            cams.append(n)
        (root / f"dataset_{split}.txt").write_text("\n".join(lines[split]) + "\n")
    nvm = ["NVM_V3", "", str(len(cams))]
    for n in cams:
        c, q = geo.centre_and_quat_cw_from_pose(poses[n])
        nvm.append(f"{n[:-3]}jpg {focal} " + " ".join(f"{v:.10g}" for v in (*q, *c)) + " 0 0")
    nvm += ["", str(len(pts))]
    for p in pts:
        seen = [
            ci
            for ci, n in enumerate(cams)
            if (lambda uv, z: z > 0 and 0 <= uv[0] < hw0[1] and 0 <= uv[1] < hw0[0])(
                *[a[0] for a in geo.project(K0, poses[n], p[None])]
            )
        ]
        nvm.append(
            " ".join(f"{v:.10g}" for v in p) + " 128 128 128 " + str(len(seen)) + "".join(f" {ci} 0 0 0" for ci in seen)
        )
    (root / "reconstruction.nvm").write_text("\n".join(nvm) + "\n")
    return poses, pts, K0


@pytest.mark.parametrize("stride", [8, 1])
def test_cambridge_poses_focal_and_zbuffered_sparse_labels(tmp_path, stride):
    poses, pts, K0 = write_cambridge(tmp_path / "ShopFacade")
    ds = simscenes.load_dataset(tmp_path / "ShopFacade", label_stride=stride)
    assert ds.format == "cambridge" and ds.scene_kind == "outdoor"
    H, W = ds.image_size
    assert (H, W) == output_size(108, 192) == (480, 864)
    np.testing.assert_allclose(ds.K, geo.scale_intrinsics(K0, W / 192, H / 108))
    frames = [(s, q, i) for s in ("train", "test") for q in ds.sequences(s) for i in range(ds.num_frames(s, q))]
    assert len(frames) == 5
    for s, q, i in frames:
        f = ds.frame(s, q, i)
        n = f.meta["file"].split("ShopFacade/")[1]
        np.testing.assert_allclose(f.T_wc, poses[n], atol=1e-12)
        # every labelled cell holds the nearest of the points projecting into it, at its centre pixel
        uv, z = geo.project(f.K, f.T_wc, pts)
        ok = (
            (z > 0)
            & (uv[:, 0] >= 0)
            & (uv[:, 1] >= 0)
            & (uv[:, 0] < W // stride * stride)
            & (uv[:, 1] < H // stride * stride)
        )
        cells = {}
        for p, (u, v), d in zip(pts[ok], uv[ok], z[ok]):
            key = (int(v // stride), int(u // stride))
            if key not in cells or d < cells[key][1]:
                cells[key] = (p, d)
        rows, cols = np.nonzero(f.label_mask)
        assert len(rows) == len(cells) > 0
        for r, c in zip(rows, cols):
            p, d = cells[(r // stride, c // stride)]
            assert r % stride == stride // 2 and c % stride == stride // 2
            np.testing.assert_allclose(f.coords[r, c], p, atol=1e-5)
            assert abs(f.depth[r, c] - d) < 1e-4


def test_cambridge_quaternion_convention_round_trips():
    for k in range(5):
        T = camera(k) @ geo.make_pose(geo.rot_z(0.3 * k), np.zeros(3))
        c, q = geo.centre_and_quat_cw_from_pose(T)
        np.testing.assert_allclose(geo.pose_from_centre_and_quat_cw(c, q), T, atol=1e-12)
        # the quaternion is the world-to-camera rotation: it maps the world point to camera coordinates
        p = np.array([WALL_X, 0.2, 1.1])
        np.testing.assert_allclose(
            geo.quat_wxyz_to_R(q) @ (p - c), geo.transform_points(geo.invert_pose(T), p), atol=1e-12
        )


def test_cambridge_bad_input(tmp_path):
    write_cambridge(tmp_path / "a")
    nvm = tmp_path / "a/reconstruction.nvm"
    text = nvm.read_text().replace("seq1/frame00002.jpg", "seqX/frame00002.jpg")
    nvm.write_text(text)
    with pytest.raises(files.DatasetFileError, match=r"dataset_train.txt line 5: seq1/frame00002.png has no camera"):
        simscenes.load_dataset(tmp_path / "a")
    write_cambridge(tmp_path / "b")
    nvm = tmp_path / "b/reconstruction.nvm"
    lines = nvm.read_text().splitlines()
    lines[-1] = lines[-1].split(" 128 128 128 ")[0] + " 128 128 128 1 99 0 0 0"
    nvm.write_text("\n".join(lines) + "\n")
    with pytest.raises(files.DatasetFileError, match=rf"reconstruction.nvm line {len(lines)}: .*unknown camera"):
        simscenes.load_dataset(tmp_path / "b")
    write_cambridge(tmp_path / "c")
    lst = tmp_path / "c/dataset_test.txt"
    lst.write_text(lst.read_text().replace("seq2/frame00001.png", "seq2/frame00001.png 1.0"))
    with pytest.raises(files.DatasetFileError, match="dataset_test.txt line 4: expected 'image X Y Z W P Q R'"):
        simscenes.load_dataset(tmp_path / "c", format="cambridge")
    # an image path in a list file cannot leave the dataset folder (a shared folder cannot make us read elsewhere)
    write_cambridge(tmp_path / "e")
    (tmp_path / "secret.png").write_bytes((tmp_path / "e/seq2/frame00001.png").read_bytes())
    (tmp_path / "e/seq2/up").symlink_to(tmp_path)
    for evil in ("../secret.png", str(tmp_path / "secret.png"), "seq2/up/secret.png"):
        lst = tmp_path / "e/dataset_test.txt"
        good = lst.read_text()
        lst.write_text(good.replace("seq2/frame00001.png", evil, 1))
        with pytest.raises(files.DatasetFileError, match="points outside the dataset folder"):
            simscenes.load_dataset(tmp_path / "e", format="cambridge")
        lst.write_text(good)


# ----------------------------------------------------------------------------- poses alone
@pytest.mark.parametrize("fmt", ["7scenes", "12scenes", "cambridge", "dsac"])
def test_poses_read_without_images_and_match_frames(tiny_dataset, tmp_path, fmt):
    """``poses()`` reads pose files only (it works with the images gone) and equals every
    ``frame().T_wc``; a raw 7Scenes frame without depth still gets the RGB camera's pose."""
    if fmt == "7scenes":
        write_7scenes(tmp_path / "d")
        (tmp_path / "d/seq-01/frame-000001.depth.png").unlink()
    elif fmt == "12scenes":
        write_12scenes(tmp_path / "d")
    elif fmt == "cambridge":
        write_cambridge(tmp_path / "d")
    else:
        export(tiny_dataset, "dsac", tmp_path / "d", calibration="matrix")
    ds = simscenes.load_dataset(tmp_path / "d")
    seqs = [(s, q) for s in ds.splits() for q in ds.sequences(s)]
    want = {sq: [ds.frame(*sq, i).T_wc for i in range(ds.num_frames(*sq))] for sq in seqs}
    if fmt == "7scenes":
        np.testing.assert_allclose(want[("train", "seq-01")][1], camera(1.5), atol=1e-9)
    for img in [*tmp_path.glob("d/**/*.png"), *tmp_path.glob("d/**/*.jpg")]:
        img.unlink()
    for sq in seqs:
        assert np.array_equal(ds.poses(*sq), np.stack(want[sq]))


# ----------------------------------------------------------------------------- export / DSAC*
def test_dsac_export_then_read_returns_the_dataset(tiny_dataset, tmp_path):
    out = export(tiny_dataset, "dsac", tmp_path / "dsac", calibration="matrix")
    assert not (tmp_path / "dsac.partial").exists()
    assert detect_format(out) == "dsac"
    a, b = simscenes.load_dataset(tiny_dataset), simscenes.load_dataset(out)
    side = json.loads((out / "simscenes.json").read_text())
    # every split and sequence is in the sidecar (train/seq-00 and test/seq-00 both)
    assert side["sequences"] == {f"{s}/{q}": f"{s}/{q}" for s in ("train", "test") for q in a.sequences(s)}
    for split in ("train", "test"):
        for q in a.sequences(split):
            assert b.num_frames(split, q) == a.num_frames(split, q)
            for i in range(a.num_frames(split, q)):
                fa, fb = a.frame(split, q, i), b.frame(split, q, i)
                assert np.array_equal(fa.rgb, fb.rgb)
                assert np.array_equal(fa.T_wc, fb.T_wc)  # 17 significant digits: bit for bit
                np.testing.assert_allclose(fb.K, fa.K, atol=1e-12)
                v = fa.depth > 0
                assert np.array_equal(fb.depth > 0, v)
                assert np.abs(fb.depth[v] - fa.depth[v]).max() <= 0.5e-3 + 1e-6  # mm quantisation
                assert np.abs(fb.coords[v] - fa.coords[v]).max() < 2e-3
    with pytest.raises(ExportError, match="exists"):
        export(tiny_dataset, "dsac", out)


def test_dsac_export_refuses_a_camera_the_tools_cannot_describe_and_resamples_it(tiny_dataset, tmp_path):
    """The tiny camera has its principal point at the true image centre (W/2, H/2), half a pixel
    from where DSAC*/ACE put it: refused with the offset; --resample renders the frames again at
    f with a centred principal point, and that depth, back-projected the way DSAC* does
    (one focal length, centre W/2 in index units), lands on the surfaces of the original labels."""
    with pytest.raises(ExportError, match=r"principal point -0\.5, -0\.5 px.*--resample.*--calibration matrix"):
        export(tiny_dataset, "dsac", tmp_path / "d")
    assert not (tmp_path / "d").exists() and not (tmp_path / "d.partial").exists()
    out = export(tiny_dataset, "dsac", tmp_path / "d", resample=True)
    a = simscenes.load_dataset(tiny_dataset)
    H, W = a.image_size
    cal = sorted((out / "train/calibration").iterdir())[0]
    assert float(np.loadtxt(cal)) == a.K[0, 0]  # what DSAC*'s CamLocDataset reads: one number
    checked = 0
    for i in range(a.num_frames("train", "seq-01")):
        fa = a.frame("train", "seq-01", i)
        d = files.read_depth_png(out / f"train/depth/seq-01-frame-{i:06d}.depth.png")
        jj, ii = np.meshgrid(np.arange(W), np.arange(H))
        x = (jj - W / 2) / a.K[0, 0] * d  # DSAC*'s dataset.py: pixel index minus W/2, over f
        y = (ii - H / 2) / a.K[0, 0] * d
        pts = geo.transform_points(fa.T_wc, np.stack([x, y, d], -1).reshape(-1, 3)[d.ravel() > 0])
        uv, z = geo.project(a.K, fa.T_wc, pts)
        # inverse depth is affine in the image on a plane: interpolate it between the four label
        # pixel centres around each point (exact on the room's planar faces)
        g = uv - 0.5
        j0, i0 = np.floor(g[:, 0]).astype(int), np.floor(g[:, 1]).astype(int)
        ok = (j0 >= 0) & (j0 < W - 1) & (i0 >= 0) & (i0 < H - 1)
        j0, i0, fu, fv, z = j0[ok], i0[ok], g[ok, 0] - j0[ok], g[ok, 1] - i0[ok], z[ok]
        dd = fa.observed_depth
        corners = np.stack([dd[i0, j0], dd[i0, j0 + 1], dd[i0 + 1, j0], dd[i0 + 1, j0 + 1]], 1)
        valid = (corners > 0).all(1)
        inv = np.where(corners > 0, 1.0 / np.maximum(corners, 1e-9), 0.0)
        w4 = np.stack([(1 - fu) * (1 - fv), fu * (1 - fv), (1 - fu) * fv, fu * fv], 1)
        dz = np.abs(1.0 / (inv * w4).sum(1)[valid] - z[valid])
        assert np.median(dz) < 2e-3 and np.mean(dz < 0.01) > 0.8  # mm rounding; edges and silhouettes aside
        checked += valid.sum()
    assert checked > 1000


def test_dsac_init_targets_are_the_labels_at_stride_8_cell_centres(tiny_dataset, tmp_path):
    import torch

    out = export(tiny_dataset, "dsac", tmp_path / "d", calibration="matrix", init=True)
    a = simscenes.load_dataset(tiny_dataset)
    f = a.frame("test", "seq-00", 1)
    t = torch.load(out / "test/init/seq-00-frame-000001.dat")  # how DSAC* and ACE load them
    H, W = a.image_size
    assert t.dtype == torch.float32 and tuple(t.shape) == (3, -(-H // 8), -(-W // 8))
    for i in range(t.shape[1]):
        for j in range(t.shape[2]):
            c = f.observed_coords[8 * i + 4, 8 * j + 4]
            want = np.zeros(3, np.float32) if np.isnan(c).any() else c
            assert np.array_equal(t[:, i, j].numpy(), want)


def test_dsac_reader_focal_calibration_and_pairing_errors(tiny_dataset, tmp_path):
    out = export(tiny_dataset, "dsac", tmp_path / "d", calibration="matrix")
    cal = sorted((out / "test/calibration").iterdir())[0]
    cal.write_text("30.5\n")
    ds = simscenes.load_dataset(out)
    f = ds.frame("test", "seq-00", 0)
    H, W = ds.image_size
    np.testing.assert_allclose(f.K, [[30.5, 0, W / 2 + 0.5], [0, 30.5, H / 2 + 0.5], [0, 0, 1]])
    with pytest.raises(ExportError, match="generated simscenes dataset"):  # no rig to render from
        export(out, "7scenes", tmp_path / "seven", resample=True)
    assert not (tmp_path / "seven").exists() and not (tmp_path / "seven.partial").exists()
    cal.write_text("1 2\n")
    with pytest.raises(files.DatasetFileError, match="one focal length or 9 numbers"):
        simscenes.load_dataset(out).frame("test", "seq-00", 0)
    sorted((out / "train/poses").iterdir())[2].unlink()
    with pytest.raises(files.DatasetFileError, match="has no pose file"):
        simscenes.load_dataset(out)
    with pytest.raises(files.DatasetFileError, match="no known dataset format"):
        simscenes.load_dataset(tmp_path)
    with pytest.raises(ValueError, match="unknown dataset format"):
        simscenes.load_dataset(out, format="kitti")


# ----------------------------------------------------------------------------- export / 7-Scenes rig
def test_camera_presets_are_the_cameras_the_tools_assume():
    from simscenes.planning import camera_K

    cfg = tiny_config("camera.preset=7scenes")
    K = camera_K(cfg)
    assert (cfg.camera.width, cfg.camera.height) == (640, 480)
    # ACE/DSAC* setup_7scenes.py: focal 525, principal point img_w / 2 in pixel-index units
    np.testing.assert_array_equal(geo.intrinsics_to_index_convention(K), [[525, 0, 320], [0, 525, 240], [0, 0, 1]])
    for name in ("12scenes", "cambridge"):
        c = tiny_config(f"camera.preset={name}").camera
        assert geo.single_focal_mismatch(camera_K(tiny_config(f"camera.preset={name}")), c.width, c.height) == (0, 0, 0)
    with pytest.raises(ConfigError, match="unknown preset 'kinect'"):
        tiny_config("camera.preset=kinect")
    with pytest.raises(ConfigError, match="sets K"):
        tiny_config("camera.preset=7scenes", "camera.fx=500", "camera.fy=500", "camera.cx=1", "camera.cy=1")


@pytest.mark.slow
def test_7scenes_export_simulates_the_kinect_rig(seven_dataset, tmp_path):
    """Depth is the depth camera's image and pose.txt its pose (T_rgb @ D2RGB), as in 7-Scenes; our
    reader (ACE's calibrated pipeline) registers it back onto the RGB labels to sensor rounding."""
    out = export(seven_dataset, "7scenes", tmp_path / "seven")
    a, b = simscenes.load_dataset(seven_dataset), simscenes.load_dataset(out)
    side = json.loads((out / "simscenes.json").read_text())
    assert detect_format(out) == "7scenes" and side["depth_camera"]["K"][0][0] == 585.0
    dz_all = []
    for split in ("train", "test"):
        for q in a.sequences(split):
            q2 = next(k.split("/")[1] for k, v in side["sequences"].items() if v == f"{split}/{q}")
            for i in range(a.num_frames(split, q)):
                fa, fb = a.frame(split, q, i), b.frame(split, q2, i)
                raw = files.read_pose(out / q2 / f"frame-{i:06d}.pose.txt")
                np.testing.assert_array_equal(raw, fa.T_wc @ D2RGB)  # the depth camera's pose
                np.testing.assert_allclose(fb.T_wc, fa.T_wc, atol=1e-12)  # moved back to the RGB camera
                assert np.array_equal(fb.rgb, fa.rgb)
                v = (fb.depth > 0) & (fa.depth > 0)
                assert v.mean() > 0.7  # the depth camera sees less: (525 / 585)^2 = 0.81 of the RGB image
                dz_all.append(np.abs(fb.depth[v] - fa.depth[v]))
                # registered samples lie on the labelled surface: back-projected through the RGB pose
                assert np.nanmedian(np.linalg.norm(fb.coords[v] - fa.coords[v], axis=1)) < 0.01
    dz = np.concatenate(dz_all)
    assert np.median(dz) < 3e-3 and np.percentile(dz, 90) < 0.02  # mm rounding, half-pixel snap; silhouettes


@pytest.mark.slow
def test_7scenes_export_refuses_other_cameras_and_resamples_them(tiny_dataset, tmp_path):
    with pytest.raises(ExportError, match="camera.preset: 7scenes.*--resample"):
        export(tiny_dataset, "7scenes", tmp_path / "s")
    out = export(tiny_dataset, "7scenes", tmp_path / "s", resample=True)
    b = simscenes.load_dataset(out)
    assert b.image_size == (480, 640)
    np.testing.assert_array_equal(geo.intrinsics_to_index_convention(b.K), [[525, 0, 320], [0, 525, 240], [0, 0, 1]])
    f = b.frame("train", "seq-01", 2)
    assert (f.depth > 0).mean() > 0.7 and f.rgb.std() > 5  # seq-01 of the export is train/seq-00
    # the labels registered from the depth camera agree with a direct cast at the RGB camera
    from simscenes.export.rerender import Rerenderer

    with Rerenderer(simscenes.load_dataset(tiny_dataset)) as rr:
        gt = rr.labels("train", "seq-00", 2, b.K, (480, 640), f.T_wc)
    v = (f.depth > 0) & (gt.depth > 0)
    assert np.median(np.abs(f.depth[v] - gt.depth[v])) < 3e-3


def test_train_and_evaluate_on_an_exported_dataset(tiny_dataset, tmp_path):
    from typer.testing import CliRunner

    from simscenes.cli import app

    r = CliRunner().invoke(
        app, ["export", str(tiny_dataset), "--format", "dsac", "--out", str(tmp_path / "d"), "--resample", "--quiet"]
    )
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(
        app,
        [
            "train",
            str(REPO / "configs/train/tiny.yaml"),
            "--data",
            str(tmp_path / "d"),
            "--out",
            str(tmp_path / "run"),
            "--set",
            "steps=4",
            "--quiet",
        ],
    )
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(
        app, ["evaluate", str(tmp_path / "run"), "--data", str(tmp_path / "d"), "--out", str(tmp_path / "ev")]
    )
    assert r.exit_code == 0, r.output
    m = json.loads((tmp_path / "ev/metrics.json").read_text())
    assert m["estimators"]["kabsch-weighted"]["frames"] == 4
