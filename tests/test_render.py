"""Ground truth against analytic truth and across the two backends."""

import numpy as np
import pytest

from simscenes import geometry as geo
from simscenes.config import TextureConfig
from simscenes.renderers import GroundTruthCaster, RasterRenderer
from simscenes.scene import NO_SURFACE, Box2D, Light, Scene
from simscenes.scenegen.primitives import mesh_from_quads, quad


def plane_scene(z=3.0, half=50.0):
    m = mesh_from_quads(
        "plane",
        [quad((-half, -half, z), (2 * half, 0, 0), (0, 2 * half, 0))],
        "noise",
        np.random.default_rng(0),
        TextureConfig(px_per_m=4),
    )
    return Scene("indoor", [m], [Light("directional")], [Box2D(-1, -1, 1, 1)], [], ceiling=None)


def test_plane_depth_is_analytic_at_pixel_centres():
    """A fronto-parallel plane at z = 3 m must give depth 3 at every pixel; a tilted camera gives
    the analytic plane depth at each pixel centre (so labels sit at centres, not corners)."""
    scene = plane_scene(3.0)
    caster = GroundTruthCaster(scene)
    K = geo.intrinsics(30.0, 36.0, 19.0, 17.5)  # fx != fy, off-centre principal point
    gt = caster.cast(K, np.eye(4), 32, 40)
    np.testing.assert_allclose(gt.depth, 3.0, atol=1e-5)
    assert (gt.instance == 0).all()
    # Tilted: camera rotated 20 deg about x. Plane z_w = 3; ray d_cam through pixel centre,
    # world z of the ray = (R d)_z * s = 3  ->  depth = s * d_cam_z with d_cam_z = 1.
    R = geo.rot_z(0.0) @ np.array([[1, 0, 0], [0, np.cos(0.35), -np.sin(0.35)], [0, np.sin(0.35), np.cos(0.35)]])
    T = geo.make_pose(R, [0.2, -0.1, 0.0])
    gt = caster.cast(K, T, 32, 40)
    uv = geo.pixel_centres(32, 40)
    d_cam = np.concatenate([uv, np.ones((32, 40, 1))], -1) @ np.linalg.inv(K).T
    expect = 3.0 / (d_cam @ R.T)[..., 2]
    np.testing.assert_allclose(gt.depth, expect, rtol=2e-6)
    # A half-pixel shift would be visible: the expected depth varies by >1e-3 m per half pixel.
    assert np.abs(np.diff(expect, axis=0)).min() > 2e-3


def test_sky_has_no_labels():
    scene = plane_scene(3.0, half=1.0)
    caster = GroundTruthCaster(scene)
    gt = caster.cast(geo.intrinsics(20, 20, 20, 16), np.eye(4), 32, 40)
    sky = gt.instance == NO_SURFACE
    assert sky.any() and (~sky).any()
    assert (gt.depth[sky] == 0).all() and np.isnan(gt.coords[sky]).all()
    assert np.isfinite(gt.coords[~sky]).all()


@pytest.mark.parametrize("kind", ["indoor", "outdoor"])
def test_coords_equal_backprojected_depth_and_raster_depth_agrees(kind):
    from conftest import tiny_config

    from simscenes.planning import camera_K
    from simscenes.scenegen import build_scene
    from simscenes.trajectory import make_sequences

    cfg = tiny_config(f"scene.kind={kind}", "camera.width=80", "camera.height=64")
    if kind == "outdoor":
        cfg = tiny_config(
            "scene.kind=outdoor",
            "camera.width=80",
            "camera.height=64",
            "trajectory.min_clearance_m=1.0",
            "scene.outdoor.street_length=30",
            "scene.outdoor.buildings_per_side=2",
            "trajectory.speed_mps=1.0",
        )
    scene = build_scene(cfg)
    K = camera_K(cfg)
    T = make_sequences(scene, cfg.trajectory, cfg.seed)[0].poses[2]
    gt = GroundTruthCaster(scene).cast(K, T, 64, 80)
    valid = gt.depth > 0
    assert valid.mean() > 0.5
    back = geo.depth_to_world(gt.depth, K, T)
    assert np.nanmax(np.abs(back[valid] - gt.coords[valid])) <= 1e-4
    rr = RasterRenderer(scene, K, 80, 64)
    rgb, zbuf = rr.render_rgbd(T)
    rr.close()
    both = valid & (zbuf > 0)
    dz = np.abs(zbuf[both] - gt.depth[both])
    assert np.median(dz) < 1e-4  # 24-bit z-buffer vs exact ray cast
    assert np.mean(dz > 1e-2) < 0.005  # disagreements only on silhouettes
    assert rgb.dtype == np.uint8 and rgb.shape == (64, 80, 3) and rgb.std() > 5


def test_closed_room_is_watertight():
    """A ray through the exact corner edge of two walls once slipped through (indoor.yaml,
    seed 0, train/seq-00/91, pixel (9, 107)); surfaces now overlap at concave corners."""
    from conftest import REPO

    from simscenes.config import load_config
    from simscenes.planning import camera_K
    from simscenes.scenegen import build_scene

    cfg = load_config(REPO / "configs/scenes/indoor.yaml")
    T = np.array(
        [
            [0.6476380889717636, 0.02735946592635685, -0.7614567389794555, 2.019620503448675],
            [0.7619401253699629, -0.027826615176063326, 0.6470493990717006, 2.6711907475116408],
            [-0.0034858376622295445, -0.9992382794469334, -0.0388678507731619, 1.2261705920764134],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
    gt = GroundTruthCaster(build_scene(cfg)).cast(camera_K(cfg), T, 120, 160)
    assert (gt.instance != NO_SURFACE).all()
