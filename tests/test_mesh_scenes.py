"""Bring your own scene and trajectory (issue 19): mesh scenes, trajectory files, export-scene,
the frozen bench suite and the golden frames."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import trimesh
import yaml
from conftest import REPO, same_tree
from scipy.spatial.transform import Rotation

import simscenes
from simscenes import geometry as geo
from simscenes.config import load_config
from simscenes.errors import ConfigError, GeometryError, TrajectoryError
from simscenes.trajectory_files import read_trajectory

SIM = [sys.executable, "-m", "simscenes.cli"]
ROOM = (4.0, 2.5, 3.0)  # x, y (up, glTF), z extents of the test room in metres


def room_glb(path, extents=ROOM, drop_face=None, colours=False):
    """A closed box room seen from inside (faces inverted), textured, y-up, floor at y = -1.25,
    centred on the origin; ``drop_face`` removes the two triangles of one wall (a hole)."""
    box = trimesh.creation.box(extents=extents)
    box.invert()
    faces = box.faces
    if drop_face is not None:
        normal_axis = np.argmax(np.abs(box.face_normals), 1)
        sign = np.sign(box.face_normals[np.arange(len(faces)), normal_axis])
        keep = ~((normal_axis == drop_face[0]) & (sign == drop_face[1]))
        faces = faces[keep]
    box = trimesh.Trimesh(box.vertices, faces, process=False)
    box = box.subdivide().subdivide()  # many faces, so the texture varies per vertex
    if colours:  # red vertices, a little green on the floor corners
        rgba = np.tile([200, 30, 30, 255], (len(box.vertices), 1))
        box.visual = trimesh.visual.ColorVisuals(box, vertex_colors=rgba)
    else:
        rng = np.random.default_rng(0)
        from PIL import Image

        img = Image.fromarray(rng.integers(0, 255, (64, 64, 3), dtype=np.uint8))
        uv = (box.vertices[:, [0, 2]] + box.vertices[:, [1, 1]]) / 4.0 + 0.5
        box.visual = trimesh.visual.TextureVisuals(uv=uv, image=img)
    if path.suffix == ".glb":
        path.write_bytes(trimesh.Scene({"room": box}).export(file_type="glb"))
    else:  # OBJ (with its .mtl and texture beside it) or PLY (vertex colours)
        box.export(path)
    return path


def _tum(path, poses, t0=0.0):
    """A TUM file written by hand: timestamp tx ty tz qx qy qz qw (camera-to-world)."""
    lines = []
    for k, T in enumerate(poses):
        qx, qy, qz, qw = Rotation.from_matrix(T[:3, :3]).as_quat()
        lines.append(f"{t0 + 0.1 * k:.3f} {T[0, 3]} {T[1, 3]} {T[2, 3]} {qx} {qy} {qz} {qw}")
    path.write_text("\n".join(lines) + "\n")
    return path


def _facing_x(x, y, z):
    """OpenCV camera at (x, y, z) (scene frame, z up) looking along +x, level."""
    return geo.look_at(np.array([x, y, z]), np.array([x + 1.0, y, z]))


def _config(tmp, glb, train, test, **mesh):
    cfg = {
        "name": "room",
        "scene": {"kind": "mesh", "mesh": {"path": glb.name, "up_axis": "y", **mesh}},
        "camera": {"width": 40, "height": 32, "fov_y_deg": 60},
        "trajectory": {
            "from": {"train": [p.name for p in train], "test": [p.name for p in test], "in_mesh_frame": False}
        },
    }
    path = tmp / "room.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def _analytic_depth(K, T_wc, H, W):
    """z-depth inside the box [-2, 2] x [-1.5, 1.5] x [0, 2.5] (scene frame) by ray-plane hits."""
    o, d = geo.camera_rays(K, T_wc, H, W)
    lo, hi = np.array([-2.0, -1.5, 0.0]), np.array([2.0, 1.5, 2.5])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(d > 0, (hi - o) / d, (lo - o) / d)
    t = np.where(np.isfinite(t), t, np.inf).min(1)
    return (t * (d @ T_wc[:3, 2])).reshape(H, W)


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".glb", ".obj"])
def test_a_textured_room_file_gives_analytic_depth_at_poses_from_a_tum_file(tmp_path, suffix):
    glb = room_glb(tmp_path / f"room{suffix}")
    poses = [_facing_x(-1.0 + 0.1 * k, 0.2, 1.5) for k in range(4)]
    train = _tum(tmp_path / "train.txt", poses)
    test = _tum(tmp_path / "test.txt", [_facing_x(0.5, -0.3, 1.4)])
    out = tmp_path / "ds"
    r = subprocess.run([*SIM, "generate", str(_config(tmp_path, glb, [train], [test])), "--out", str(out), "--quiet"],
                       capture_output=True, text=True, timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr[-3000:]
    ds = simscenes.load_dataset(out)
    assert ds.scene_kind == "indoor" and ds.num_frames("train", "seq-00") == 4
    for split, seq, n, ref in (("train", "seq-00", 4, poses), ("test", "seq-00", 1, None)):
        for i in range(n):
            f = ds.frame(split, seq, i)
            if ref is not None:
                np.testing.assert_allclose(f.T_wc, ref[i], atol=1e-6)
            depth = _analytic_depth(f.K, f.T_wc, 32, 40)
            assert (f.depth > 0).all() and np.abs(f.depth - depth).max() < 1e-4
            # coordinates lie on the box's faces
            c = f.coords.reshape(-1, 3)
            on_face = np.isclose(c, [-2, -1.5, 0], atol=1e-4) | np.isclose(c, [2, 1.5, 2.5], atol=1e-4)
            assert on_face.any(1).all()
    rgb = ds.frame("train", "seq-00", 0).rgb
    assert rgb.std() > 10  # the texture is there, not a flat colour


def test_tum_7scenes_and_matrix_files_read_back_to_the_same_camera_to_world_pose(tmp_path):
    # 90 deg about z: q = (0, 0, sin 45, cos 45) in TUM's (qx, qy, qz, qw) order
    (tmp_path / "t.txt").write_text(
        "# timestamp tx ty tz qx qy qz qw\n1.5 1 2 3 0 0 0.7071067811865476 0.7071067811865476\n"
    )
    T = np.array([[0.0, -1, 0, 1], [1, 0, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1]])
    seq = tmp_path / "seq-01"
    seq.mkdir()
    np.savetxt(seq / "frame-000000.pose.txt", T)
    np.savetxt(seq / "frame-000001.pose.txt", T)
    (tmp_path / "m.txt").write_text(" ".join(map(str, T.ravel())) + "\n")
    for src, fmt in ((tmp_path / "t.txt", "tum"), (seq, "7scenes"), (tmp_path / "m.txt", "matrix")):
        pf = read_trajectory(src)
        assert pf.format == fmt
        np.testing.assert_allclose(pf.poses[0], T, atol=1e-12)
    assert read_trajectory(tmp_path / "t.txt").timestamps.tolist() == [1.5]
    (tmp_path / "bad.txt").write_text("0 1 2 3 0 0 0 5\n")
    with pytest.raises(TrajectoryError, match="quaternion norm"):
        read_trajectory(tmp_path / "bad.txt")


def test_a_given_pose_inside_a_wall_is_refused_with_its_index(tmp_path):
    glb = room_glb(tmp_path / "room.glb")
    poses = [_facing_x(0.0, 0.0, 1.5), _facing_x(0.5, 0.0, 1.5), _facing_x(2.5, 0.0, 1.5)]  # the last: behind a wall
    cfg = _config(tmp_path, glb, [_tum(tmp_path / "a.txt", poses)], [_tum(tmp_path / "b.txt", poses[:1])])
    with pytest.raises(TrajectoryError, match=r"pose 2 \(camera at \[2.5, 0.0, 1.5\]"):
        simscenes.build_scene(cfg)


@pytest.mark.parametrize(
    "case, error, message",
    [
        ("hole", GeometryError, "not watertight enough to plan in"),
        ("no-floor", GeometryError, "no floor with free space above it"),
        ("degenerate", GeometryError, "faces are degenerate"),
        ("too-large", GeometryError, "max_faces"),
        ("missing", ConfigError, "mesh file not found"),
        ("changed", ConfigError, "the file changed"),
    ],
)
def test_bad_meshes_are_clear_errors(tmp_path, case, error, message):
    # faces picked by the axis and sign of their normal: a wall, and the floor
    hole = {"hole": (0, 1.0), "no-floor": (1, -1.0)}.get(case)
    glb = room_glb(tmp_path / "room.glb", drop_face=hole)
    mesh = {}
    if case == "degenerate":
        box = trimesh.load(glb, force="mesh")
        faces = np.vstack([box.faces, [[0, 0, 1]]])
        glb.write_bytes(trimesh.Trimesh(box.vertices, faces, process=False).export(file_type="glb"))
    if case == "too-large":
        mesh = {"max_faces": 10}
    if case == "changed":
        mesh = {"sha256": "0" * 64}
    poses = [_facing_x(0.0, 0.0, 1.5)]
    cfg = _config(tmp_path, glb, [_tum(tmp_path / "a.txt", poses)], [_tum(tmp_path / "b.txt", poses)], **mesh)
    if case == "missing":
        glb.unlink()
    with pytest.raises(error, match=message):
        simscenes.build_scene(load_config(cfg))


def test_vertex_colours_of_a_ply_are_rendered(tmp_path):
    glb = room_glb(tmp_path / "room.ply", colours=True)
    poses = [_facing_x(0.0, 0.0, 1.5)]
    cfg = _config(tmp_path, glb, [_tum(tmp_path / "a.txt", poses)], [_tum(tmp_path / "b.txt", poses)])
    with simscenes.build_scene(cfg) as ks:
        rgb = simscenes.render(ks, np.stack(poses))[0].rgb.astype(float)
    assert rgb[..., 0].mean() > 3 * rgb[..., 1].mean() and rgb[..., 0].mean() > 60  # the red of the faces


@pytest.mark.slow
def test_export_scene_round_trip_gives_the_procedural_labels_and_texture(tmp_path):
    import dataclasses

    from simscenes.renderers import GroundTruthCaster
    from simscenes.renderers.raster import RasterRenderer

    tiny = REPO / "configs/scenes/tiny.yaml"
    r = subprocess.run(
        [*SIM, "export-scene", str(tiny), "--out", str(tmp_path / "s.glb"), "--trajectories",
         str(tmp_path / "traj"), "--config-out", str(tmp_path / "frozen.yaml")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-3000:]
    loaded = trimesh.load(tmp_path / "s.glb", force="scene")  # a plain glTF reader opens it, y up
    names = set(loaded.graph.nodes_geometry)
    assert "room0_floor" in names and loaded.bounds[1][1] > 2.4  # the ceiling is up the y axis
    a = simscenes.build_scene(load_config(tiny, ["camera.width=80", "camera.height=64"]))
    b = simscenes.build_scene(load_config(tmp_path / "frozen.yaml", ["camera.width=80", "camera.height=64"]))
    ca, cb = GroundTruthCaster(a.scene), GroundTruthCaster(b.scene)
    for pa, pb in zip(a.plans, b.plans):
        np.testing.assert_allclose(pb.poses, pa.poses, atol=1e-6)  # the TUM files replay the plan
        for T in pa.poses[::2]:
            da, db = (
                ca.cast(a.K, T, 64, 80, with_dynamic=False).depth,
                cb.cast(b.K, T, 64, 80, with_dynamic=False).depth,
            )
            assert np.abs(da - db).max() < 1e-4
    # the same texture on the same surfaces: RGB equal under the same lights (the mesh scene's own differ)
    rb = RasterRenderer.from_config(dataclasses.replace(b.scene, lights=a.scene.lights), b.K, (64, 80), b.cfg)
    ra = RasterRenderer.from_config(a.scene, a.K, (64, 80), a.cfg)
    T = a.plans[0].poses[0]
    assert np.abs(ra.render(T).astype(float) - rb.render(T).astype(float)).mean() < 0.5
    ra.close(), rb.close(), a.close(), b.close()


@pytest.mark.slow
def test_a_mesh_scene_generates_trains_and_evaluates_through_the_cli(tmp_path):
    frozen, ds, run = tmp_path / "frozen.yaml", tmp_path / "ds", tmp_path / "run"
    steps = [
        ["export-scene", str(REPO / "configs/scenes/tiny.yaml"), "--out", str(tmp_path / "s.glb"),
         "--trajectories", str(tmp_path / "traj"), "--config-out", str(frozen)],
        ["generate", str(frozen), "--out", str(ds), "--quiet"],
        ["train", str(REPO / "configs/train/tiny.yaml"), "--data", str(ds), "--out", str(run), "--quiet",
         "--set", "steps=20"],
        ["evaluate", str(run), "--data", str(ds), "--out", str(tmp_path / "eval"), "--estimator", "kabsch-weighted"],
    ]  # fmt: skip
    for cmd in steps:
        r = subprocess.run([*SIM, *cmd], capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, (cmd[0], r.stderr[-3000:])
    import json

    m = json.loads((tmp_path / "eval/metrics.json").read_text())
    assert np.isfinite(m["estimators"]["kabsch-weighted"]["median_t_m"])
    r = subprocess.run([*SIM, "info", str(ds)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "indoor" in r.stdout


@pytest.mark.slow
def test_planned_paths_occluders_coverage_and_object_ids_in_a_mesh_scene(tmp_path):
    from simscenes import integrity
    from simscenes.generate import generate

    r = subprocess.run(
        [*SIM, "export-scene", str(REPO / "configs/scenes/tiny.yaml"), "--out", str(tmp_path / "s.glb")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    cfg = {
        "scene": {"kind": "mesh", "mesh": {"path": str(tmp_path / "s.glb"), "floor_z": 0.0}},
        "camera": {"width": 80, "height": 64, "fov_y_deg": 60},
        "trajectory": {"train": {"sequences": 2, "frames": 6}, "test": {"sequences": 1, "frames": 6}},
        "occluders": {"count": 2, "splits": "both", "size_range": [0.8, 1.4], "coverage_target": 0.2},
    }
    from simscenes.config import DatasetConfig, parse_config

    generate(parse_config(DatasetConfig, cfg, "test"), tmp_path / "ds", progress=False)
    ds = simscenes.load_dataset(tmp_path / "ds")
    names = ds.meta["objects"]
    floor = names.index(next(n for n in names if n.endswith("room0_floor"))) + 1
    cover, floor_pixels = [], 0
    for i in range(6):
        f = ds.frame("test", "seq-00", i)
        cover.append(f.occluder_mask.mean())
        assert ((f.object == 0) == (f.occluder_mask | (f.instance == 65535))).all()
        on_floor = f.object == floor
        floor_pixels += int(on_floor.sum())
        if on_floor.any():
            assert np.abs(f.observed_coords[on_floor][:, 2]).max() < 1e-4  # the floor's pixels lie at z = 0
    assert floor_pixels > 0
    assert abs(np.mean(cover) - 0.2) <= 0.05  # coverage steering reaches its target in a mesh scene
    assert integrity.verify(tmp_path / "ds").ok
    (tmp_path / "ds/test/seq-00/frame-000002.object.png").unlink()
    rep = integrity.verify(tmp_path / "ds")
    assert not rep.ok and ("test", "seq-00", 2) in rep.damaged


BENCH = sorted((REPO / "configs/bench").glob("*.yaml"))


@pytest.mark.slow
def test_the_bench_suite_is_frozen_small_and_regenerates_identically(tmp_path):
    names = {p.stem for p in BENCH}
    assert names == {"room-rich", "room-plain", "room-repeated", "multiroom", "street"}
    size = sum(p.stat().st_size for p in (REPO / "assets").rglob("*") if p.is_file())
    assert size < 20e6, size
    for p in BENCH:
        cfg = load_config(p)
        assert cfg.scene.kind == "mesh" and cfg.trajectory.from_ is not None
    # one scene in full twice: byte-identical (a shortened camera to keep it quick)
    sets = ["--set", "camera.width=32", "--set", "camera.height=24", "--quiet"]
    for k in (1, 2):
        cmd = [*SIM, "generate", str(REPO / "configs/bench/room-plain.yaml"), "--out", str(tmp_path / f"d{k}"), *sets]
        assert subprocess.run(cmd, capture_output=True, timeout=600).returncode == 0
    same_tree(tmp_path / "d1", tmp_path / "d2")


def test_golden_frames_match_and_catch_a_half_pixel_shift():
    from simscenes import golden

    for backend in golden.BACKENDS:
        ref = golden.stored(backend)
        assert golden.compare(ref, golden.render_frames(backend), backend) == []
        shifted = golden.compare(ref, golden.render_frames(backend, K_shift_px=0.5), backend)
        assert any("depth" in s for s in shifted) and any("RGB" in s for s in shifted), shifted


def test_a_trajectory_in_another_frame_is_mapped_in_by_its_similarity(tmp_path):
    """Poses recorded in millimetres in a frame rotated and shifted from the scene's: the
    ``transform`` similarity maps them onto the scene poses exactly."""
    glb = room_glb(tmp_path / "room.glb")
    scene_poses = np.stack([_facing_x(-1.0 + 0.2 * k, 0.1, 1.5) for k in range(3)])
    S = geo.make_pose(Rotation.from_euler("z", 30, degrees=True).as_matrix(), [0.5, -0.2, 0.0])
    S[:3, :3] *= 1000.0  # file -> scene is S^-1: the file is in mm
    file_poses = np.stack(
        [geo.make_pose(S[:3, :3] / 1000 @ T[:3, :3], S[:3, :3] @ T[:3, 3] + S[:3, 3]) for T in scene_poses]
    )
    train = tmp_path / "a.txt"
    train.write_text(
        "\n".join(" ".join(f"{v:.17g}" for v in T.ravel()) for T in file_poses) + "\n"
    )  # N x 16 matrix file
    cfg = yaml.safe_load(_config(tmp_path, glb, [train], [train]).read_text())
    cfg["trajectory"]["from"]["transform"] = np.linalg.inv(S).ravel().tolist()
    (tmp_path / "room.yaml").write_text(yaml.safe_dump(cfg))
    with simscenes.build_scene(load_config(tmp_path / "room.yaml")) as ks:
        np.testing.assert_allclose(ks.plans[0].poses, scene_poses, atol=1e-9)
