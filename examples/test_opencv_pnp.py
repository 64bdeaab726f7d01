"""Testing your own pose solver with simscenes: a complete example test file.

The code under test here is ``my_pnp`` (OpenCV's ``solvePnPRansac`` stands in for yours). The
pytest plugin that ``pip install simscenes`` registers provides ``simscenes_scene`` (a small
room, planned once per session); ``simscenes.render`` renders it at known poses in memory, and
``simscenes.testing.correspondences`` samples 2D-3D matches with the exact pose, noise and
outliers. The tolerances are derived from the noise, and a perturbed pose must fail the check.
Run: ``pytest examples/test_opencv_pnp.py``.
"""

import cv2
import numpy as np
import pytest

import simscenes
from simscenes import geometry as geo
from simscenes.testing import correspondences, random_case

W, H, F = 640, 480, 500.0  # a VGA camera: 1 px of noise is 0.11 degrees of ray angle


def my_pnp(pts_world_N3, uv_N2, K):
    """The code under test: camera-to-world pose from 2D-3D matches, or None."""
    ok, rvec, tvec, inliers = cv2.solvePnPRansac(
        pts_world_N3, uv_N2, K, None, iterationsCount=2000, reprojectionError=4.0, confidence=0.9999
    )
    if not ok:
        return None
    T_cw = geo.make_pose(cv2.Rodrigues(rvec)[0], tvec.ravel())
    return geo.invert_pose(T_cw)


def assert_pose_close(T_est, T_gt, t_tol_m, r_tol_deg):
    assert T_est is not None, "the solver failed"
    t, r = geo.pose_errors(T_est, T_gt)
    assert t <= t_tol_m and r <= r_tol_deg, f"pose off by {t:.4f} m / {r:.3f} deg (tolerance {t_tol_m} / {r_tol_deg})"


def tolerance(pixel_noise):
    """Error bound for 300 inliers at 1-4 m seen by a 500 px camera: exact up to float rounding
    without noise; with noise sigma, a few times sigma / f radians in angle and metres per metre."""
    return 1e-6 + 0.004 * pixel_noise, 1e-6 + 0.25 * pixel_noise


@pytest.fixture(scope="module")
def frames(simscenes_scene):
    K = geo.intrinsics(F, F, W / 2, H / 2)
    return simscenes.render(simscenes_scene, simscenes_scene.plans[0].poses[:3], K, (H, W))


@pytest.mark.parametrize("pixel_noise", [0.0, 0.5, 2.0])
def test_my_pnp_recovers_the_rendered_pose(frames, pixel_noise):
    for k, f in enumerate(frames):
        c = correspondences(f, 400, pixel_noise=pixel_noise, outlier_fraction=0.25, seed=k)
        assert_pose_close(my_pnp(c.pts_world_N3, c.uv_N2, c.K), c.T_wc, *tolerance(pixel_noise))


def test_the_check_fails_on_a_perturbed_pose(frames):
    c = correspondences(frames[0], 400, seed=0)
    T = my_pnp(c.pts_world_N3, c.uv_N2, c.K)
    assert_pose_close(T, c.T_wc, *tolerance(0.0))
    nudged = T @ geo.make_pose(np.eye(3), [0.01, 0.0, 0.0])  # 1 cm along the camera's x axis
    with pytest.raises(AssertionError, match="pose off by 0.0100 m"):
        assert_pose_close(nudged, c.T_wc, *tolerance(0.0))


def test_my_pnp_on_a_scene_free_case():
    c = random_case(
        300, K=geo.intrinsics(F, F, W / 2, H / 2), size=(H, W), pixel_noise=0.5, outlier_fraction=0.3, seed=11
    )
    assert_pose_close(my_pnp(c.pts_world_N3, c.uv_N2, c.K), c.T_wc, 0.02, 0.2)
