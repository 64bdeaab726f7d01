"""Geometry and conventions: the one place where frames, poses and pixels are defined.

Conventions (used by every other module, written into every dataset's metadata):

* Camera frame: OpenCV, x right, y down, z forward.
* Poses: 4x4 camera-to-world ``T_wc`` in metres, ``x_world = R @ y_cam + t``.
* Pixel (row i, col j) has its centre at continuous image coordinates
  ``(u, v) = (j + 0.5, i + 0.5)``; intrinsics are a full 3x3 ``K``.
* Depth: planar z-depth in metres (not ray length), 0 where nothing was hit.
* Scene coordinates: world XYZ of the surface seen at the pixel centre, NaN where none.
* Stride-s label grids take the label at the cell-centre pixel ``(s*i + s//2, s*j + s//2)``.
* Rotation error: geodesic angle in degrees; translation error: camera-centre distance (m).

Functions are numpy, batched over leading dimensions where noted.
"""

from __future__ import annotations

import numpy as np

from .errors import GeometryError

CONVENTIONS = {
    "camera_frame": "opencv (x right, y down, z forward)",
    "pose": "T_wc 4x4 camera-to-world, metres, x_world = R y_cam + t",
    "pixel_centre": "pixel (row i, col j) centre at (u, v) = (j + 0.5, i + 0.5)",
    "depth": "planar z-depth in metres, 0 = no surface",
    "coords": "world-frame XYZ float32 at pixel centres, NaN = no surface",
    "label_grid": "stride-s labels taken at cell-centre pixel (s*i + s//2, s*j + s//2), never averaged",
    "rotation_error": "geodesic angle, degrees",
    "translation_error": "camera-centre distance, metres",
}

# Fixed axis flips between camera conventions (applied on the right of T_wc).
OPENCV_TO_OPENGL = np.diag([1.0, -1.0, -1.0, 1.0])  # OpenGL: x right, y up, z backward
OPENCV_TO_MITSUBA = np.diag([-1.0, -1.0, 1.0, 1.0])  # mitsuba: x left, y up, z forward


# --------------------------------------------------------------------------- SE(3)
def make_pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Stack rotation (...,3,3) and translation (...,3) into a 4x4 pose (...,4,4)."""
    R = np.asarray(R, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def invert_pose(T: np.ndarray) -> np.ndarray:
    """Inverse of rigid transforms (...,4,4), using R^T rather than a general inverse."""
    T = np.asarray(T, dtype=np.float64)
    R_t = np.swapaxes(T[..., :3, :3], -1, -2)
    return make_pose(R_t, -np.einsum("...ij,...j->...i", R_t, T[..., :3, 3]))


def compose(*Ts: np.ndarray) -> np.ndarray:
    """Left-to-right product T1 @ T2 @ ... of poses (...,4,4)."""
    out = np.asarray(Ts[0], dtype=np.float64)
    for T in Ts[1:]:
        out = out @ np.asarray(T, dtype=np.float64)
    return out


def relative_pose(T_w_i: np.ndarray, T_w_j: np.ndarray) -> np.ndarray:
    """Pose of camera j in camera i's frame: ``iT_j = T_i^-1 T_j`` (the paper's Eq. relpose)."""
    return invert_pose(T_w_i) @ np.asarray(T_w_j, dtype=np.float64)


def transform_points(T: np.ndarray, pts_N3: np.ndarray) -> np.ndarray:
    """Apply a 4x4 pose to points (...,3): ``R p + t``."""
    T = np.asarray(T, dtype=np.float64)
    return pts_N3 @ T[:3, :3].T + T[:3, 3]


def is_rotation(R: np.ndarray, tol: float = 1e-5) -> bool:
    """True if R (3,3) is orthonormal with det +1 within ``tol``."""
    R = np.asarray(R, dtype=np.float64)
    return bool(
        R.shape == (3, 3)
        and np.all(np.isfinite(R))
        and np.abs(R @ R.T - np.eye(3)).max() < tol
        and abs(np.linalg.det(R) - 1.0) < tol
    )


def check_pose(T: np.ndarray, tol: float = 1e-5, name: str = "pose") -> np.ndarray:
    """Validate a 4x4 rigid transform; raise ValueError naming ``name`` if it is not one."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise GeometryError(f"{name}: expected a 4x4 matrix, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise GeometryError(f"{name}: contains NaN or Inf")
    if not np.allclose(T[3], [0, 0, 0, 1], atol=tol):
        raise GeometryError(f"{name}: last row is {T[3].tolist()}, expected [0, 0, 0, 1]")
    if not is_rotation(T[:3, :3], tol):
        raise GeometryError(f"{name}: rotation block is not orthonormal with det +1 (tol {tol})")
    return T


def nearest_rotation(R: np.ndarray) -> np.ndarray:
    """The rotation matrix closest (Frobenius) to a near-orthonormal R (3,3), by SVD."""
    U, _, Vt = np.linalg.svd(np.asarray(R, dtype=np.float64))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


def pose_from_centre_and_quat_cw(c_world: np.ndarray, q_cw_wxyz: np.ndarray) -> np.ndarray:
    """T_wc from a camera centre (world) and the world-to-camera rotation as a quaternion
    (w, x, y, z): the Cambridge Landmarks / PoseNet convention."""
    R_cw = quat_wxyz_to_R(q_cw_wxyz)
    return make_pose(R_cw.T, np.asarray(c_world, dtype=np.float64))


def centre_and_quat_cw_from_pose(T_wc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of ``pose_from_centre_and_quat_cw``."""
    T_wc = np.asarray(T_wc, dtype=np.float64)
    return T_wc[:3, 3].copy(), R_to_quat_wxyz(T_wc[:3, :3].T)


def interpolate_pose(T0: np.ndarray, T1: np.ndarray, a: float) -> np.ndarray:
    """Pose a fraction ``a`` in [0, 1] of the way from T0 to T1 (slerp rotation, lerp centre)."""
    from scipy.spatial.transform import Rotation, Slerp

    R = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([T0[:3, :3], T1[:3, :3]])))([a]).as_matrix()[0]
    return make_pose(R, (1 - a) * np.asarray(T0)[:3, 3] + a * np.asarray(T1)[:3, 3])


def look_at(eye: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """OpenCV camera-to-world pose at ``eye`` looking at ``target`` (world z up by default)."""
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    if np.linalg.norm(z) < 1e-9:
        raise GeometryError("look_at: eye and target coincide")
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=np.float64))  # right = forward x up (y points down)
    if np.linalg.norm(x) < 1e-9:
        raise GeometryError("look_at: viewing direction is parallel to the up vector")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_pose(np.stack([x, y, z], axis=1), eye)


def rot_z(angle_rad: float) -> np.ndarray:
    """Rotation (3,3) by ``angle_rad`` about the z axis (the optical axis for a camera)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def opencv_to_opengl(T_wc: np.ndarray) -> np.ndarray:
    """Camera-to-world in OpenGL's camera frame (pyrender) from an OpenCV T_wc."""
    return np.asarray(T_wc, dtype=np.float64) @ OPENCV_TO_OPENGL


def opencv_to_mitsuba(T_wc: np.ndarray) -> np.ndarray:
    """Camera-to-world in mitsuba's camera frame (x left, y up, z forward) from OpenCV T_wc."""
    return np.asarray(T_wc, dtype=np.float64) @ OPENCV_TO_MITSUBA


# --------------------------------------------------------------------------- errors
def rotation_error_deg(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """Geodesic angle (degrees) between rotations (...,3,3); stable near 0 and 180 degrees."""
    R_ab = np.swapaxes(np.asarray(R_a), -1, -2) @ np.asarray(R_b)
    cos = (np.trace(R_ab, axis1=-2, axis2=-1) - 1.0) / 2.0
    skew = np.stack(
        [R_ab[..., 2, 1] - R_ab[..., 1, 2], R_ab[..., 0, 2] - R_ab[..., 2, 0], R_ab[..., 1, 0] - R_ab[..., 0, 1]],
        axis=-1,
    )
    sin = np.linalg.norm(skew, axis=-1) / 2.0
    return np.degrees(np.arctan2(sin, cos))


def translation_error_m(T_a: np.ndarray, T_b: np.ndarray) -> np.ndarray:
    """Camera-centre distance (metres) between camera-to-world poses (...,4,4)."""
    return np.linalg.norm(np.asarray(T_a)[..., :3, 3] - np.asarray(T_b)[..., :3, 3], axis=-1)


def pose_errors(T_est: np.ndarray, T_gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(translation error m, rotation error deg) for camera-to-world poses (...,4,4)."""
    return translation_error_m(T_est, T_gt), rotation_error_deg(T_est[..., :3, :3], T_gt[..., :3, :3])


# --------------------------------------------------------------------------- quaternions
def quat_wxyz_to_R(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (...,3,3) from quaternion(s) (...,4) in (w, x, y, z) order (normalised)."""
    from scipy.spatial.transform import Rotation

    q = np.asarray(q, dtype=np.float64)
    if np.any(np.linalg.norm(q, axis=-1) < 1e-12):
        raise GeometryError("quaternion with zero norm")
    xyzw = np.concatenate([q[..., 1:], q[..., :1]], axis=-1).reshape(-1, 4)
    return Rotation.from_quat(xyzw).as_matrix().reshape(*q.shape[:-1], 3, 3)


def R_to_quat_wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w >= 0, from a rotation matrix (3,3)."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(np.asarray(R, dtype=np.float64)).as_quat()
    q = np.array([w, x, y, z])
    return q if w >= 0 else -q


# --------------------------------------------------------------------------- intrinsics
def intrinsics(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """Full 3x3 pinhole K."""
    if not (fx > 0 and fy > 0):
        raise GeometryError(f"focal lengths must be positive, got fx={fx}, fy={fy}")
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def intrinsics_from_fov(width: int, height: int, fov_y_deg: float) -> np.ndarray:
    """K with square pixels, principal point at the image centre and vertical field of view."""
    if not 0.0 < fov_y_deg < 180.0:
        raise GeometryError(f"fov_y_deg must lie in (0, 180), got {fov_y_deg}")
    f = 0.5 * height / np.tan(np.radians(fov_y_deg) / 2.0)
    return intrinsics(f, f, width / 2.0, height / 2.0)


def scale_intrinsics(K: np.ndarray, sx: float, sy: float) -> np.ndarray:
    """K for an image resized by (sx, sy) in (width, height), pixel-centre consistent."""
    S = np.diag([sx, sy, 1.0])
    return S @ np.asarray(K, dtype=np.float64)


def intrinsics_from_index_convention(K: np.ndarray) -> np.ndarray:
    """K written with pixel centres at integer coordinates (OpenCV calibration files, 7Scenes,
    12Scenes, DSAC*/ACE calibration) -> this package's convention (centres at j + 0.5)."""
    K = np.array(K, dtype=np.float64)
    K[0, 2] += 0.5
    K[1, 2] += 0.5
    return K


def intrinsics_to_index_convention(K: np.ndarray) -> np.ndarray:
    """Inverse of ``intrinsics_from_index_convention`` (for files other tools read)."""
    K = np.array(K, dtype=np.float64)
    K[0, 2] -= 0.5
    K[1, 2] -= 0.5
    return K


def intrinsics_single_focal(f: float, width: int, height: int) -> np.ndarray:
    """K of a camera described by one focal length, as DSAC*, ACE and the 7-Scenes / 12-Scenes
    setup scripts describe theirs: square pixels, principal point at ``(W/2, H/2)`` in the
    integer pixel-centre convention, i.e. ``(W/2 + 0.5, H/2 + 0.5)`` in this package's."""
    return intrinsics_from_index_convention(intrinsics(f, f, width / 2.0, height / 2.0))


def single_focal_mismatch(K: np.ndarray, width: int, height: int) -> tuple[float, float, float]:
    """How far K is from what a one-focal-length calibration file can state: (fy - fx,
    cx offset, cy offset) in pixels, all 0 for ``intrinsics_single_focal(K[0, 0], ...)``."""
    ref = intrinsics_single_focal(K[0, 0], width, height)
    return float(K[1, 1] - K[0, 0]), float(K[0, 2] - ref[0, 2]), float(K[1, 2] - ref[1, 2])


# --------------------------------------------------------------------------- pixels
def pixel_centres(height: int, width: int, stride: int = 1) -> np.ndarray:
    """Continuous (u, v) of the sampled pixel centres, shape (h, w, 2).

    stride 1: every pixel, ``(j + 0.5, i + 0.5)``. stride s: the cell-centre pixels
    ``(s*j + s//2, s*i + s//2)`` of each full s x s cell, plus 0.5.
    """
    rows, cols = label_grid_indices(height, width, stride)
    u, v = np.meshgrid(cols + 0.5, rows + 0.5)
    return np.stack([u, v], axis=-1)


def label_grid_indices(height: int, width: int, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the cell-centre pixels of a stride-``stride`` grid."""
    if stride < 1:
        raise GeometryError(f"stride must be >= 1, got {stride}")
    off = stride // 2 if stride > 1 else 0
    return np.arange(height // stride) * stride + off, np.arange(width // stride) * stride + off


def subsample_labels(arr: np.ndarray, stride: int) -> np.ndarray:
    """Take labels (H, W, ...) at stride-s cell-centre pixels, never averaging."""
    rows, cols = label_grid_indices(arr.shape[0], arr.shape[1], stride)
    return arr[rows][:, cols]


def project(K: np.ndarray, T_wc: np.ndarray, pts_world_N3: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project world points; return continuous (u, v) (N,2) and camera z-depth (N,)."""
    pts_cam = transform_points(invert_pose(T_wc), np.asarray(pts_world_N3, dtype=np.float64))
    z = pts_cam[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (pts_cam @ np.asarray(K, dtype=np.float64).T)[..., :2] / z[..., None]
    return uv, z


def backproject_depth(depth_HW: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Camera-frame points (H, W, 3) from planar z-depth at pixel centres (NaN where depth 0)."""
    H, W = depth_HW.shape
    uv = pixel_centres(H, W)
    Kinv = np.linalg.inv(np.asarray(K, dtype=np.float64))
    rays = np.concatenate([uv, np.ones((H, W, 1))], axis=-1) @ Kinv.T  # z component == 1
    pts = rays * depth_HW[..., None].astype(np.float64)
    pts[depth_HW <= 0] = np.nan
    return pts


def depth_to_world(depth_HW: np.ndarray, K: np.ndarray, T_wc: np.ndarray) -> np.ndarray:
    """World-frame scene coordinates (H, W, 3) from z-depth, K and T_wc (NaN where depth 0)."""
    return transform_points(T_wc, backproject_depth(depth_HW, K))


def coords_from_depth(depth_HW: np.ndarray, K: np.ndarray, T_wc: np.ndarray) -> np.ndarray:
    """Scene coordinates as labels hold them: float32 world XYZ of the z-depth at each pixel
    centre (computed in float64), NaN where the depth is 0. The one definition of the label."""
    return depth_to_world(depth_HW, K, T_wc).astype(np.float32)


def camera_rays(K: np.ndarray, T_wc: np.ndarray, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """World-frame ray origin (3,) and unit directions (H*W, 3, row-major) through every pixel centre."""
    uv = pixel_centres(height, width).reshape(-1, 2)
    Kinv = np.linalg.inv(np.asarray(K, dtype=np.float64))
    d_cam = np.concatenate([uv, np.ones((uv.shape[0], 1))], axis=1) @ Kinv.T
    d_world = d_cam @ np.asarray(T_wc)[:3, :3].T
    d_world /= np.linalg.norm(d_world, axis=1, keepdims=True)
    return np.asarray(T_wc, dtype=np.float64)[:3, 3].copy(), d_world


def world_to_zdepth(T_wc: np.ndarray, pts_world: np.ndarray) -> np.ndarray:
    """Planar camera z of world points (..., 3) for camera-to-world pose T_wc."""
    T_wc = np.asarray(T_wc, dtype=np.float64)
    return (np.asarray(pts_world, dtype=np.float64) - T_wc[:3, 3]) @ T_wc[:3, 2]
