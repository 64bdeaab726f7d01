import numpy as np
import pytest

from simscenes import geometry as geo


def test_projection_by_hand():
    K = geo.intrinsics(100.0, 120.0, 20.0, 15.0)
    T_wc = geo.make_pose(np.eye(3), [1.0, 2.0, 0.0])  # camera at (1,2,0) looking along +z
    uv, z = geo.project(K, T_wc, np.array([[1.5, 2.0 - 0.3, 2.0]]))
    # x_cam = 0.5, y_cam = -0.3, z = 2 -> u = 100*0.25+20 = 45, v = 120*(-0.15)+15 = -3
    np.testing.assert_allclose(uv[0], [45.0, -3.0])
    np.testing.assert_allclose(z, [2.0])


def test_backproject_inverts_projection_at_pixel_centres():
    K = geo.intrinsics(50.0, 55.0, 19.3, 16.1)
    rng = np.random.default_rng(0)
    T = geo.look_at([0.3, -1.0, 1.5], [2.0, 3.0, 1.0])
    depth = rng.uniform(0.5, 5.0, (32, 40)).astype(np.float32)
    world = geo.depth_to_world(depth, K, T)
    uv, z = geo.project(K, T, world.reshape(-1, 3))
    np.testing.assert_allclose(uv, geo.pixel_centres(32, 40).reshape(-1, 2), atol=1e-9)
    np.testing.assert_allclose(z, depth.reshape(-1), rtol=1e-6)
    np.testing.assert_allclose(geo.world_to_zdepth(T, world), depth, rtol=1e-6)


def test_pixel_centres_and_stride8_cells():
    c = geo.pixel_centres(16, 24)
    assert c[0, 0].tolist() == [0.5, 0.5] and c[3, 5].tolist() == [5.5, 3.5]
    rows, cols = geo.label_grid_indices(32, 40, 8)
    assert rows.tolist() == [4, 12, 20, 28] and cols.tolist() == [4, 12, 20, 28, 36]
    arr = np.arange(32 * 40).reshape(32, 40)
    sub = geo.subsample_labels(arr, 8)
    assert sub.shape == (4, 5) and sub[1, 2] == arr[12, 20]


def test_se3_invert_compose_relative():
    rng = np.random.default_rng(1)
    from scipy.spatial.transform import Rotation

    A = geo.make_pose(Rotation.random(random_state=1).as_matrix(), rng.normal(size=3))
    B = geo.make_pose(Rotation.random(random_state=2).as_matrix(), rng.normal(size=3))
    np.testing.assert_allclose(geo.compose(A, geo.invert_pose(A)), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(geo.compose(A, geo.relative_pose(A, B)), B, atol=1e-12)
    p = rng.normal(size=(5, 3))
    np.testing.assert_allclose(geo.transform_points(A, p), (A @ np.c_[p, np.ones(5)].T).T[:, :3])


def test_look_at_is_opencv():
    T = geo.look_at([0, 0, 1], [0, 5, 1])  # look along +y, world z up
    np.testing.assert_allclose(T[:3, 2], [0, 1, 0], atol=1e-12)  # z forward
    np.testing.assert_allclose(T[:3, 1], [0, 0, -1], atol=1e-12)  # y down
    np.testing.assert_allclose(T[:3, 0], [1, 0, 0], atol=1e-12)  # x right
    assert geo.is_rotation(T[:3, :3])


def test_camera_frame_conversions():
    T = geo.look_at([1, 2, 3], [4, 2, 3])
    gl = geo.opencv_to_opengl(T)
    np.testing.assert_allclose(-gl[:3, 2], T[:3, 2])  # OpenGL looks down -z
    np.testing.assert_allclose(gl[:3, 1], -T[:3, 1])  # OpenGL y up
    mi = geo.opencv_to_mitsuba(T)
    np.testing.assert_allclose(mi[:3, 2], T[:3, 2])
    np.testing.assert_allclose(mi[:3, 0], -T[:3, 0])  # mitsuba x left


def test_rotation_and_translation_errors():
    R = geo.rot_z(np.radians(30.0))
    assert geo.rotation_error_deg(np.eye(3), R) == pytest.approx(30.0)
    assert geo.rotation_error_deg(np.eye(3), geo.rot_z(np.pi)) == pytest.approx(180.0)
    assert geo.rotation_error_deg(R, R) == pytest.approx(0.0, abs=1e-6)
    t, r = geo.pose_errors(geo.make_pose(R, [3, 4, 0]), geo.make_pose(np.eye(3), [0, 0, 0]))
    assert t == pytest.approx(5.0) and r == pytest.approx(30.0)


def test_quaternion_roundtrip_wxyz():
    q = np.array([np.cos(0.2), 0.0, 0.0, np.sin(0.2)])  # 0.4 rad about z
    np.testing.assert_allclose(geo.quat_wxyz_to_R(q), geo.rot_z(0.4), atol=1e-12)
    np.testing.assert_allclose(geo.R_to_quat_wxyz(geo.rot_z(0.4)), q, atol=1e-12)


def test_bad_inputs():
    with pytest.raises(ValueError, match="fov_y_deg"):
        geo.intrinsics_from_fov(40, 32, 180.0)
    with pytest.raises(ValueError, match="orthonormal"):
        geo.check_pose(np.diag([2.0, 1, 1, 1]))
    with pytest.raises(ValueError, match="NaN"):
        geo.check_pose(np.full((4, 4), np.nan))
    with pytest.raises(ValueError, match="coincide"):
        geo.look_at([0, 0, 0], [0, 0, 0])
