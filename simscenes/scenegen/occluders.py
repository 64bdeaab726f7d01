"""Dynamic occluders: objects outside the static map, with their own textures and motion.

Each sequence gets its own occluders (instance ids 1..count), planned against that
sequence's camera path so they never intersect the camera or the static geometry.
Motion models: ``waypoints`` (walking between random free-space waypoints), ``linear``
(back and forth along a segment), ``stationary``; with ``coverage_target`` set, occluders
instead walk ahead of the camera at a distance chosen per frame (a log-spaced scan plus
refinement on exact low-resolution casts) so that they cover the target share of pixels, and
a sequence whose occluders are too small to reach it from any distance gets them grown (size,
then kind) within ``size_range`` and ``kinds``.
"""

from __future__ import annotations

import numpy as np

from ..errors import OccluderError
from ..scene import DynamicObject, KeyframePath, Scene, occluder_coverage
from .primitives import box_quads, mesh_from_quads, prism_quads

CAMERA_MARGIN = 0.4  # metres kept between an occluder's footprint and the camera
BEARINGS = (0.0, 0.15, -0.15, 0.3, -0.3, 0.5, -0.5, 0.7, -0.7)  # radians tried around the preferred one


def _occluder_mesh(kind: str, size: float, rng, tex_cfg, name: str):
    """Mesh in the object frame (z up, footprint centred at the origin) and footprint radius."""
    if kind == "person":
        r = 0.18 * size / 1.7
        quads = prism_quads((0, 0, 0), r, 0.82 * size, 10) + prism_quads((0, 0, 0.82 * size), 0.6 * r, 0.18 * size, 8)
        radius = r
    elif kind == "vehicle":
        L, W = 2.4 * size, 1.1 * size
        quads = box_quads((0, 0, 0.35 * size), (L, W, 0.5 * size)) + box_quads(
            (0, 0, 0.8 * size), (0.55 * L, W * 0.95, 0.4 * size)
        )
        radius = 0.5 * np.hypot(L, W)
    elif kind == "sign":
        quads = prism_quads((0, 0, 0), 0.03, 0.6 * size, 6) + box_quads(
            (0, 0, 0.8 * size), (0.7 * size, 0.04, 0.4 * size)
        )
        radius = 0.35 * size
    else:  # cart / box
        quads = box_quads((0, 0, 0.3 * size), (0.7 * size, 0.5 * size, 0.6 * size))
        radius = 0.5 * np.hypot(0.7 * size, 0.5 * size)
    tex = tex_cfg.model_copy(update={"style": "rich"})
    return mesh_from_quads(name, quads, "stripes", rng, tex), float(radius)


def _clear_of_cameras(xy, t_idx, cam_xy, radius) -> bool:
    return bool(np.linalg.norm(xy - cam_xy[t_idx]) > radius + CAMERA_MARGIN)


def _wander(scene, rng, cfg, cam_xy, times, radius, speed):
    """Waypoint / linear / stationary positions (N,2) and yaws for every frame."""
    n = len(times)
    for _ in range(200):
        i = int(rng.integers(n))
        p = cam_xy[i] + rng.uniform(1.5, 6.0) * np.array([np.cos(a := rng.uniform(-np.pi, np.pi)), np.sin(a)])
        if scene.is_free(p, radius)[0] and _clear_of_cameras(p, 0, cam_xy, radius):  # it starts at frame 0
            break
    else:
        raise OccluderError(
            "no free space clear of the first camera for an occluder near the camera path "
            "(occluders.size_range too large?)"
        )
    pos = [p]
    goal = p
    for k in range(1, n):
        dt = times[k] - times[k - 1]
        cur = pos[-1]
        if cfg.motion == "stationary":
            nxt = cur
        else:
            if np.linalg.norm(goal - cur) < 0.2 or not scene.is_free(goal, radius)[0]:
                for _ in range(50):
                    goal = cur + rng.uniform(1.0, 5.0) * np.array([np.cos(a := rng.uniform(-np.pi, np.pi)), np.sin(a)])
                    if cfg.motion == "linear":
                        goal = pos[0] if np.linalg.norm(cur - pos[0]) > 0.5 else cur + (goal - cur)
                    if scene.is_free(goal, radius)[0]:
                        break
            step = goal - cur
            dist = np.linalg.norm(step)
            nxt = cur + step * min(1.0, speed * dt / max(dist, 1e-9))
            if not scene.is_free(nxt, radius)[0]:
                nxt, goal = cur, cur
        if not _clear_of_cameras(nxt, k, cam_xy, radius):
            nxt = _dodge(scene, cur, cam_xy[k], radius, max(speed, 0.5) * dt)
            goal = nxt
        pos.append(nxt)
    pos = np.array(pos)
    d = np.gradient(pos, axis=0) if n > 1 else np.zeros_like(pos)
    yaw = np.where(np.linalg.norm(d, axis=1) > 1e-6, np.arctan2(d[:, 1], d[:, 0]), 0.0)
    return pos, yaw


def _dodge(scene, cur, cam, radius, step):
    """Step away from the camera (straight away, then up to +-90 deg off), staying in free space."""
    away = cur - cam
    base = np.arctan2(away[1], away[0])
    for off in (0.0, 0.5, -0.5, 1.0, -1.0, 1.57, -1.57):
        for scale in (1.0, 2.0, 4.0):
            q = cur + scale * step * np.array([np.cos(base + off), np.sin(base + off)])
            if scene.is_free(q, radius)[0] and np.linalg.norm(q - cam) > radius + CAMERA_MARGIN:
                return q
    return cur  # boxed in: make_occluders reports it if the camera really reaches it


def _escort_offsets(rng, count):
    """Per-occluder (distance factor, lateral angle) for the coverage-steered model."""
    return rng.uniform(0.8, 1.25, count), rng.uniform(-0.45, 0.45, count)


def make_occluders(scene: Scene, poses, times, K, image_hw, cfg, tex_cfg, rng, caster=None) -> list[DynamicObject]:
    """Occluders for one sequence (camera poses (N,4,4) at ``times``); [] if count == 0.

    ``caster`` (a GroundTruthCaster of the static scene) is required for ``coverage_target``.
    """
    if cfg.count == 0:
        return []
    cam_xy = poses[:, :2, 3]
    objects, sizes = [], []
    for k in range(cfg.count):
        kind = cfg.kinds[int(rng.integers(len(cfg.kinds)))]
        size = rng.uniform(*cfg.size_range)
        sizes.append(size)
        mesh, radius = _occluder_mesh(kind, size, rng, tex_cfg, f"occluder{k + 1}")
        speed = rng.uniform(*cfg.speed_range)
        if cfg.coverage_target is None:
            pos, yaw = _wander(scene, rng, cfg, cam_xy, times, radius, speed)
        else:
            pos, yaw = np.zeros((len(times), 2)), np.zeros(len(times))
        objects.append(
            DynamicObject(
                mesh,
                k + 1,
                KeyframePath(np.asarray(times, float), np.c_[pos, np.zeros(len(pos))], yaw),
                kind=kind,
                radius=radius,
            )
        )
    if cfg.coverage_target is not None:
        if caster is None:
            raise OccluderError("coverage_target needs a ground-truth caster for steering")
        achieved = _steer_coverage(scene, objects, poses, times, K, image_hw, cfg, rng, caster)
        if np.mean(achieved) < cfg.coverage_target - cfg.coverage_tolerance:
            objects = _steer_size(scene, objects, sizes, achieved, poses, times, K, image_hw, cfg, tex_cfg, rng, caster)
    for o in objects:
        for i in range(len(times)):
            if not _clear_of_cameras(o.path.positions[i, :2], i, cam_xy, o.radius):
                raise OccluderError(
                    f"occluder {o.instance_id} would touch the camera at frame {i}; "
                    "reduce occluders.size_range or count"
                )
    return objects


def _place_escorts(scene, objects, i: int, T_wc: np.ndarray, dist: float, factors, angles, prev) -> None:
    """Put every escort of frame i at about ``dist`` ahead of the camera (its own distance
    factor and bearing), on free floor; else keep its previous spot, else hide it behind."""
    fwd = T_wc[:2, 2] / max(np.linalg.norm(T_wc[:2, 2]), 1e-9)
    cam = T_wc[:2, 3]
    for j, o in enumerate(objects):
        d = max(dist * factors[j], o.radius + CAMERA_MARGIN + 0.05)
        p = None
        # preferred bearing first, then others inside the view, then nearer spots
        for scale in (1.0, 0.75, 0.5):
            dd = max(d * scale, o.radius + CAMERA_MARGIN + 0.05)
            for da in BEARINGS:
                a = np.arctan2(fwd[1], fwd[0]) + np.clip(angles[j] + da, -0.5, 0.5)
                q = cam + dd * np.array([np.cos(a), np.sin(a)])
                if scene.is_free(q, o.radius)[0]:
                    p = q
                    break
            if p is not None:
                break
        if p is None and prev[j] is not None and np.linalg.norm(prev[j] - cam) > o.radius + CAMERA_MARGIN:
            p = prev[j]
        o.path.positions[i, :2] = p if p is not None else cam - 50.0 * fwd  # behind the camera: unseen
        o.path.yaws[i] = np.arctan2(fwd[1], fwd[0]) + np.pi / 2


def _steer_coverage(scene, objects, poses, times, K, image_hw, cfg, rng, caster):
    """Place occluders ahead of the camera so each frame's coverage approaches the target
    (19 exact casts at 1/4 resolution per frame); returns each frame's coverage at that scale."""
    H, W = image_hw
    h, w = max(8, H // 4), max(8, W // 4)
    K_low = np.diag([w / W, h / H, 1.0]) @ K
    factors, angles = _escort_offsets(rng, len(objects))
    prev = [None] * len(objects)
    achieved = []
    caster.set_dynamic(objects)  # once: each cast moves the objects to the frame's poses
    for i, (T, t) in enumerate(zip(poses, times)):

        def coverage(dist, i=i, T=T, t=t, prev=prev):
            _place_escorts(scene, objects, i, T, dist, factors, angles, prev)
            return occluder_coverage(caster.cast(K_low, T, h, w, t).instance)

        # coverage is not monotonic in distance (a short box right in front of the camera is
        # below the view), so scan a log grid, then refine between the best point's neighbours
        grid = np.geomspace(0.5, 15.0, 14)
        cov = np.array([coverage(d) for d in grid])
        k = int(np.argmin(np.abs(cov - cfg.coverage_target)))
        lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
        best, best_cov = grid[k], cov[k]
        for d in np.geomspace(lo, hi, 7)[1:-1]:
            c = coverage(d)
            if abs(c - cfg.coverage_target) < abs(best_cov - cfg.coverage_target):
                best, best_cov = d, c
        _place_escorts(scene, objects, i, T, best, factors, angles, prev)
        prev = [o.path.positions[i, :2].copy() for o in objects]
        achieved.append(best_cov)
    caster.set_dynamic(scene.dynamic)
    return np.array(achieved)


#: footprint of each kind at size 1 (m^2 seen from the side, roughly): the order to grow kinds in
KIND_SCALE = {"sign": 0.3, "person": 0.4, "box": 0.45, "vehicle": 2.0}


def _steer_size(scene, objects, sizes, achieved, poses, times, K, image_hw, cfg, tex_cfg, rng, caster):
    """Occluders too small to reach the coverage target from any distance (a person seen from
    above its head, a low box under a raised view): grow them within ``size_range`` (halfway to
    its maximum, then to it), then, if needed, turn them all into the largest kind allowed, each
    time steering again; keeps the first set within the tolerance, else the best. Draws from
    ``rng`` only here, so sequences that reached their target keep their occluders."""
    child = np.random.default_rng(int(rng.integers(2**63)))
    hi = cfg.size_range[1]
    kinds = [o.kind for o in objects]
    largest = max(cfg.kinds, key=KIND_SCALE.get)
    trials = [(kinds, [s + f * (hi - s) for s in sizes]) for f in (0.5, 1.0)]
    if any(k != largest for k in kinds):
        trials.append(([largest] * len(objects), [hi] * len(objects)))
    best, best_err = objects, abs(np.mean(achieved) - cfg.coverage_target)
    for trial_kinds, trial_sizes in trials:
        grown = []
        for o, kind, size in zip(objects, trial_kinds, trial_sizes):
            mesh, radius = _occluder_mesh(kind, size, child, tex_cfg, o.mesh.name)
            path = KeyframePath(o.path.times.copy(), o.path.positions.copy(), o.path.yaws.copy())
            grown.append(DynamicObject(mesh, o.instance_id, path, kind=kind, radius=radius))
        cov = _steer_coverage(scene, grown, poses, times, K, image_hw, cfg, child, caster)
        err = abs(np.mean(cov) - cfg.coverage_target)
        if err < best_err:
            best, best_err = grown, err
        if err <= cfg.coverage_tolerance:
            break
    return best
