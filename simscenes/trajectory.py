"""Camera trajectories: K sequences x N frames per split, smooth, seeded, validated.

A training sequence is a *plan*: a smooth spline through random control points in free
space, a smooth yaw offset from the walking direction and a smooth pitch. A test sequence
re-uses a training plan, displaced by up to ``test_stray_m`` / ``test_stray_deg`` and
sampled at a different phase, so test views stay within the training coverage (as in
7Scenes) unless the stray knobs are raised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from . import geometry as geo
from . import streams
from .errors import TrajectoryError
from .scene import Scene


@dataclass
class Sequence:
    name: str
    split: str
    poses: np.ndarray  # (N, 4, 4) T_wc
    timestamps: np.ndarray  # (N,) seconds from the sequence start
    time_of_day: float  # in [0, 1): recording "time", drives lighting
    source_plan: int  # index of the training plan it follows


@dataclass
class _Plan:
    ctrl_xy: np.ndarray  # (M, 2)
    heights: np.ndarray  # (M,)
    yaw_off: np.ndarray  # (M,) radians
    pitch: np.ndarray  # (M,) radians
    view_bias: float  # radians added to the walking direction (outdoor: toward a facade)


def _smooth_walk(rng, scene: Scene, cfg, length_m: float, spacing: float = 1.0) -> np.ndarray:
    """Control points of a random walk with smoothly turning heading, all in free space."""
    n = max(4, int(np.ceil(length_m / spacing)) + 3)
    region = scene.regions[int(rng.integers(len(scene.regions)))]
    for _ in range(cfg.max_attempts):
        p = np.array([rng.uniform(region.x0, region.x1), rng.uniform(region.y0, region.y1)])
        if not scene.is_free(p, cfg.min_clearance_m)[0]:
            continue
        heading = rng.uniform(-np.pi, np.pi)
        pts = [p]
        for _ in range(n - 1):
            for _ in range(24):
                h = heading + rng.normal(0, 0.5)
                q = pts[-1] + spacing * np.array([np.cos(h), np.sin(h)])
                if scene.is_free(q, cfg.min_clearance_m)[0] and region.contains(q, cfg.min_clearance_m)[0]:
                    heading, pts = h, pts + [q]
                    break
                heading += rng.choice([-1, 1]) * rng.uniform(0.5, 2.0)
            else:
                break
        if len(pts) == n:
            return np.array(pts)
    raise TrajectoryError(
        f"could not place a {length_m:.1f} m path with clearance {cfg.min_clearance_m} m in {cfg.max_attempts} "
        "attempts: the scene is too small or too cluttered for the requested trajectories "
        "(reduce trajectory.frames / speed_mps / min_clearance_m or enlarge the scene)"
    )


def _make_plan(rng, scene: Scene, cfg, n_frames: int) -> _Plan:
    length = cfg.speed_mps * n_frames * cfg.frame_step / cfg.fps
    ctrl = _smooth_walk(rng, scene, cfg, length)
    m = len(ctrl)
    bias = 0.0
    if scene.kind == "outdoor":  # look across the street toward a facade
        bias = float(rng.choice([-1.0, 1.0])) * np.pi / 2 * rng.uniform(0.5, 0.9)
    return _Plan(
        ctrl_xy=ctrl,
        heights=rng.uniform(*cfg.height_range, size=m),
        yaw_off=np.radians(rng.uniform(-cfg.yaw_offset_deg, cfg.yaw_offset_deg, size=m)),
        pitch=np.radians(rng.uniform(*cfg.pitch_range_deg, size=m)),
        view_bias=bias,
    )


def _sample(plan: _Plan, cfg, n_frames: int, phase: float, rng, stray_m=0.0, stray_rad=0.0) -> np.ndarray:
    """Poses (N,4,4) along the plan's spline at arc spacing speed*step/fps, starting at ``phase``."""
    ctrl = plan.ctrl_xy + (rng.normal(0, stray_m / np.sqrt(2), size=plan.ctrl_xy.shape) if stray_m > 0 else 0.0)
    s_ctrl = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ctrl, axis=0), axis=1))])
    xy = CubicSpline(s_ctrl, ctrl, bc_type="natural")
    dxy = xy.derivative()
    z = CubicSpline(s_ctrl, plan.heights, bc_type="natural")
    yaw_off = CubicSpline(s_ctrl, plan.yaw_off + (rng.normal(0, stray_rad, len(s_ctrl)) if stray_rad > 0 else 0.0))
    pitch = CubicSpline(s_ctrl, plan.pitch)
    step = cfg.speed_mps * cfg.frame_step / cfg.fps
    s0 = s_ctrl[1]  # start after the first control point (natural-spline ends are less smooth)
    s = s0 + phase * step + step * np.arange(n_frames)
    if s[-1] > s_ctrl[-1]:
        return None  # displaced plan got shorter than the sequence: caller retries
    poses = []
    for si in s:
        p = np.array([*xy(si), z(si)])
        d = dxy(si)
        yaw = np.arctan2(d[1], d[0]) + plan.view_bias + yaw_off(si)
        pt = pitch(si)
        fwd = np.array([np.cos(yaw) * np.cos(pt), np.sin(yaw) * np.cos(pt), np.sin(pt)])
        T = geo.look_at(p, p + fwd)
        if cfg.jitter_deg > 0 or cfg.jitter_m > 0:
            dR = Rotation.from_rotvec(rng.normal(0, np.radians(cfg.jitter_deg), 3)).as_matrix()
            T = geo.make_pose(T[:3, :3] @ dR, T[:3, 3] + rng.normal(0, cfg.jitter_m, 3))
        poses.append(T)
    return np.stack(poses)


def _valid(scene: Scene, cfg, poses, view_check) -> bool:
    if poses is None:
        return False
    xy = poses[:, :2, 3]
    if not scene.is_free(xy, cfg.min_clearance_m * 0.75).all():
        return False
    z = poses[:, 2, 3]
    if scene.ceiling is not None and np.any(z > scene.ceiling - cfg.min_clearance_m * 0.5):
        return False
    return view_check is None or view_check(poses)


def make_sequences(scene: Scene, cfg, seed: int, view_check=None) -> list[Sequence]:
    """All sequences of both splits for a scene (deterministic in ``seed``).

    ``view_check(poses) -> bool`` may reject paths whose views come too close to geometry.
    """
    out = []
    n_train = cfg.train.sequences
    n_frames_plan = max(cfg.train.frames, cfg.test.frames) + 4
    plans = []
    for k in range(n_train):
        rng = streams.rng(seed, streams.TRAIN_PLANS, k)
        for _ in range(cfg.max_attempts):
            plan = _make_plan(rng, scene, cfg, n_frames_plan)
            poses = _sample(plan, cfg, cfg.train.frames, 0.0, rng)
            if _valid(scene, cfg, poses, view_check):
                break
        else:
            raise TrajectoryError(
                f"train sequence {k}: no valid path in {cfg.max_attempts} attempts "
                "(camera too close to geometry); enlarge the scene or relax trajectory limits"
            )
        plans.append(plan)
        out.append(Sequence(f"seq-{k:02d}", "train", poses, _timestamps(cfg, len(poses)), float(rng.random()), k))
    for j in range(cfg.test.sequences):
        rng = streams.rng(seed, streams.TEST_PLANS, j)
        src = j % n_train
        for _ in range(cfg.max_attempts):
            poses = _sample(
                plans[src],
                cfg,
                cfg.test.frames,
                rng.uniform(0.25, 0.75),
                rng,
                cfg.test_stray_m,
                np.radians(cfg.test_stray_deg),
            )
            if _valid(scene, cfg, poses, view_check):
                break
        else:
            raise TrajectoryError(
                f"test sequence {j}: no valid path near training plan {src}; "
                "lower trajectory.test_stray_m or enlarge the scene"
            )
        out.append(Sequence(f"seq-{j:02d}", "test", poses, _timestamps(cfg, len(poses)), float(rng.random()), src))
    return out


def _timestamps(cfg, n: int) -> np.ndarray:
    return np.arange(n) * cfg.frame_step / cfg.fps


def apply_similarity(S: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Poses (N, 4, 4) T_wc mapped by a 4x4 similarity S (rotation, uniform scale, translation):
    camera centres move as points, orientations by S's rotation (scale leaves them alone)."""
    A = S[:3, :3]
    s = np.cbrt(np.linalg.det(A))
    if not s > 0 or not geo.is_rotation(A / s, 1e-5) or not np.allclose(S[3], [0, 0, 0, 1]):
        raise TrajectoryError("trajectory transform must be a similarity: rotation x uniform scale + translation")
    out = poses.copy()
    out[:, :3, :3] = (A / s) @ poses[:, :3, :3]
    out[:, :3, 3] = poses[:, :3, 3] @ A.T + S[:3, 3]
    return out


def given_sequences(scene: Scene, cfg, seed: int) -> list[Sequence]:
    """Sequences read from the files of ``cfg.from_`` (TrajectoryConfig), mapped into the scene
    and checked: a pose inside geometry or outside the free space is refused with its index."""
    from .trajectory_files import read_trajectory

    g = cfg.from_
    S = np.eye(4)
    if g.in_mesh_frame and scene.from_file is not None:
        S = scene.from_file
    if g.transform is not None:
        S = np.asarray(g.transform, dtype=np.float64).reshape(4, 4) @ S
    out = []
    for split, sources, stream in (("train", g.train, streams.TRAIN_PLANS), ("test", g.test, streams.TEST_PLANS)):
        for k, src in enumerate(sources):
            pf = read_trajectory(src, g.format)
            poses = apply_similarity(S, pf.poses[:: g.every])
            if pf.timestamps is not None:
                stamps = pf.timestamps[:: g.every] - pf.timestamps[0]
            else:
                stamps = np.arange(len(poses)) * g.every / cfg.fps
            _check_free(scene, poses, src, g.every)
            tod = float(streams.rng(seed, stream, k).random())
            out.append(Sequence(f"seq-{k:02d}", split, poses, stamps, tod, k if split == "train" else 0))
    return out


def _check_free(scene: Scene, poses: np.ndarray, src, every: int) -> None:
    xyz = poses[:, :3, 3]
    bad = ~scene.is_free(xyz[:, :2], 0.0) | (xyz[:, 2] <= 0.0)
    if scene.ceiling is not None:
        bad |= xyz[:, 2] >= scene.ceiling
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise TrajectoryError(
            f"trajectory {src}: pose {k * every} (camera at {np.round(xyz[k], 3).tolist()} m in the scene) lies "
            f"inside geometry or outside the scene's free space ({int(bad.sum())} of {len(bad)} poses); check "
            "trajectory.from.transform and the mesh's up_axis / scale"
        )
