"""Clutter of a procedural room (config version 2): small objects on furniture tops, objects on
the walls, rugs, door casings and a closed door. Each object is its own textured mesh (so the
object labels name it), seeded by the scene's stream, at ``density`` objects per m^2 of floor."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ..scene import Box2D, Mesh
from .primitives import Quad, Surfaces, box_quads, prism_quads

GAP = 0.004  # wall objects stand this far off their wall, rugs this far above the floor


@dataclass
class Piece:
    """A placed piece of furniture: its footprint and the height of its top (None: no top)."""

    foot: Box2D
    top: float | None


@dataclass
class Wall:
    """A wall's inner face: ``origin`` at floor level, tangent ``u`` (unit, along the wall) of
    ``length`` m, inward normal ``n``; doorways as (t0, t1) spans along ``u``."""

    origin: np.ndarray
    u: np.ndarray
    n: np.ndarray
    length: float
    openings: list
    taken: list = field(default_factory=list)  # (t0, t1, z0, z1) of the objects already on it

    def point(self, t: float, z: float, off: float) -> np.ndarray:
        return self.origin + t * self.u + off * self.n + np.array([0.0, 0.0, z])

    @property
    def yaw(self) -> float:
        return float(np.arctan2(self.u[1], self.u[0]))


def room_walls(r: Box2D, doors_x0, doors_x1) -> list[Wall]:
    """The four inner walls of room ``r``; doorways (d0, d1, dh) on its x0 and x1 walls."""
    X, Y = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])

    def spans(d):
        return [] if d is None else [(d[0] - r.y0, d[1] - r.y0)]

    return [
        Wall(np.array([r.x0, r.y0, 0.0]), X, Y, r.x1 - r.x0, []),
        Wall(np.array([r.x1, r.y1, 0.0]), -X, -Y, r.x1 - r.x0, []),
        Wall(np.array([r.x0, r.y1, 0.0]), -Y, X, r.y1 - r.y0, [(r.y1 - d1, r.y1 - d0) for d0, d1 in spans(doors_x0)]),
        Wall(np.array([r.x1, r.y0, 0.0]), Y, -X, r.y1 - r.y0, spans(doors_x1)),
    ]


def _wall_box(wall: Wall, t: float, z: float, w: float, h: float, d: float) -> list[Quad]:
    """A box w wide, h tall, d deep on ``wall``, its back GAP off the wall, centred at (t, z)."""
    return box_quads(wall.point(t, z, GAP + d / 2), (w, d, h), yaw=wall.yaw)


def _rotated(quads: list[Quad], R: np.ndarray, at: np.ndarray) -> list[Quad]:
    return [Quad(q.corners @ R.T + at) for q in quads]


def _blocked(wall: Wall, t0: float, t1: float, z0: float, pieces: list[Piece]) -> bool:
    """Whether wall span [t0, t1] above height z0 is behind a doorway or tall furniture."""
    if any(t0 < b + 0.1 and a - 0.1 < t1 for a, b in wall.openings):
        return True
    for p in pieces:
        if p.top is None or p.top > z0:  # a column, or furniture reaching above the object's bottom
            f = p.foot
            corners = np.array([[f.x0, f.y0, 0], [f.x1, f.y1, 0]]) - wall.origin
            ts, ns = corners @ wall.u, corners @ wall.n
            if min(ns) < 0.8 and min(ts) < t1 + 0.05 and t0 - 0.05 < max(ts):
                return True
    return False


def _on_wall(rng, wall: Wall, h_room: float, pieces):
    """One wall object (kind, quads, texture) at a free spot, or None."""
    kind = str(rng.choice(["picture", "picture", "switch", "socket", "vent", "radiator", "clock"]))
    if kind == "picture":
        w, h, d, z = rng.uniform(0.3, 1.1), rng.uniform(0.25, 0.8), 0.03, rng.uniform(1.3, 1.8)
    elif kind == "switch":
        w, h, d, z = 0.08, 0.12, 0.012, 1.1
    elif kind == "socket":
        w, h, d, z = 0.08, 0.08, 0.015, 0.3
    elif kind == "vent":
        w, h, d, z = rng.uniform(0.25, 0.5), rng.uniform(0.12, 0.25), 0.02, h_room - 0.3
    elif kind == "radiator":
        w, h, d, z = rng.uniform(0.6, 1.4), rng.uniform(0.45, 0.65), 0.09, 0.45
    else:
        w = h = 2 * rng.uniform(0.12, 0.2)
        d, z = 0.04, rng.uniform(1.9, min(2.3, h_room - 0.3))
    if wall.length < w + 0.2:
        return None
    t = rng.uniform(w / 2 + 0.05, wall.length - w / 2 - 0.05)
    box = (t - w / 2 - 0.03, t + w / 2 + 0.03, z - h / 2 - 0.03, z + h / 2 + 0.03)
    if _blocked(wall, t - w / 2, t + w / 2, z - h / 2, pieces) or any(
        box[0] < b[1] and b[0] < box[1] and box[2] < b[3] and b[2] < box[3] for b in wall.taken
    ):
        return None
    wall.taken.append(box)
    if kind == "clock":  # a disc facing the room: a prism about the wall's normal
        R = np.stack([wall.u, np.cross(wall.n, wall.u), wall.n], axis=1)  # local z -> wall normal
        return kind, _rotated(prism_quads((0, 0, 0), w / 2, d, 20), R, wall.point(t, z, GAP)), "picture"
    quads = _wall_box(wall, t, z, w, h, d)
    if kind == "radiator":  # fins
        for k in range(int(w / 0.1)):
            quads += _wall_box(wall, t - w / 2 + 0.05 + 0.1 * k, z, 0.03, h + 0.04, d + 0.03)
    return kind, quads, {"picture": "picture", "radiator": "metal", "vent": "metal"}.get(kind, "metal")


def _on_top(rng, p: Piece):
    """One small object on the top of ``p`` (kind, quads, texture), or None if it has no room."""
    f = p.foot
    kind = str(rng.choice(["books", "box", "bottle", "frame", "mug"]))
    sx, sy = f.x1 - f.x0, f.y1 - f.y0
    if min(sx, sy) < 0.25:
        return None
    cx, cy, yaw = rng.uniform(f.x0 + 0.1, f.x1 - 0.1), rng.uniform(f.y0 + 0.1, f.y1 - 0.1), rng.uniform(0, np.pi)
    z = p.top
    if kind == "books":
        quads, zz = [], z
        for _ in range(int(rng.integers(1, 5))):
            t = rng.uniform(0.02, 0.05)
            quads += box_quads((cx, cy, zz + t / 2), (rng.uniform(0.15, 0.25), rng.uniform(0.2, 0.3), t), yaw)
            yaw += rng.uniform(-0.3, 0.3)
            zz += t
        return kind, quads, "books"
    if kind == "box":
        s = rng.uniform(0.08, 0.3, 3)
        return kind, box_quads((cx, cy, z + s[2] / 2), tuple(s), yaw), "print"
    if kind == "bottle":
        r, hh = rng.uniform(0.03, 0.05), rng.uniform(0.18, 0.32)
        return kind, prism_quads((cx, cy, z), r, hh, 10) + prism_quads((cx, cy, z + hh), r / 3, 0.06, 8), "glass"
    if kind == "mug":
        return kind, prism_quads((cx, cy, z), 0.045, 0.1, 12), "noise"
    R = Rotation.from_euler("ZX", [yaw, -0.2]).as_matrix()  # a standing photo frame, leaning back
    w, h = rng.uniform(0.12, 0.25), rng.uniform(0.15, 0.3)
    return kind, _rotated(box_quads((0, 0, h / 2), (w, 0.015, h)), R, np.array([cx, cy, z])), "picture"


def _rug(rng, r: Box2D):
    w, d = min(rng.uniform(1.2, 2.6), r.x1 - r.x0 - 0.6), min(rng.uniform(0.8, 1.8), r.y1 - r.y0 - 0.6)
    if min(w, d) < 0.5:
        return None
    cx, cy = rng.uniform(r.x0 + 0.3 + w / 2, r.x1 - 0.3 - w / 2), rng.uniform(r.y0 + 0.3 + d / 2, r.y1 - 0.3 - d / 2)
    return "rug", box_quads((cx, cy, GAP + 0.005), (w, d, 0.01)), "fabric"


def _casing(wall: Wall, t0: float, t1: float, top: float) -> list[Quad]:
    """A door frame around the opening [t0, t1] x [0, top] on ``wall``: two jambs and a head."""
    c, d = 0.07, 0.02
    return (
        _wall_box(wall, t0 - c / 2, top / 2, c, top, d)
        + _wall_box(wall, t1 + c / 2, top / 2, c, top, d)
        + _wall_box(wall, (t0 + t1) / 2, top + c / 2, t1 - t0 + 2 * c, c, d)
    )


def door_meshes(surf: Surfaces, walls: list[Wall], door_h: float, pieces, prefix: str) -> list[Mesh]:
    """Casings around the room's doorways; a closed door (leaf, casing, handle) on a wall without one."""
    meshes, rng = [], surf.stream("doors", prefix)
    for k, wall in enumerate(walls):
        for a, b in wall.openings:
            meshes.append(surf.mesh(f"{prefix}_casing{k}", _casing(wall, a, b, door_h), "wood", plain_ok=False))
    closed = [w for w in walls if not w.openings and w.length > 1.6]
    for _ in range(10 if closed else 0):
        wall = closed[int(rng.integers(len(closed)))]
        t = rng.uniform(0.7, wall.length - 0.7)
        if _blocked(wall, t - 0.55, t + 0.55, 0.0, pieces):
            continue
        leaf = _wall_box(wall, t, door_h / 2, 0.9, door_h, 0.03)
        handle = _wall_box(wall, t + 0.35, 1.0, 0.12, 0.03, 0.09)
        quads = leaf + handle + _casing(wall, t - 0.45, t + 0.45, door_h)
        kind = "flat" if rng.random() < 0.5 else "wood"
        wall.openings.append((t - 0.55, t + 0.55))  # nothing hangs on the door
        meshes.append(surf.mesh(f"{prefix}_door", quads, kind, plain_ok=False))
        break
    return meshes


def clutter(surf: Surfaces, r: Box2D, h_room: float, walls, pieces: list[Piece], density: float, prefix: str):
    """Small objects for room ``r``: ``density`` tries per m^2 of floor (some find no free spot),
    a third on furniture tops, half on the walls, and a rug; each its own mesh named
    ``{prefix}_clutter{k}_{kind}``. The k-th try is the same at every density: more clutter adds objects."""
    rng = surf.stream("clutter", prefix)
    n = int(round(density * (r.x1 - r.x0) * (r.y1 - r.y0)))
    tops = [p for p in pieces if p.top is not None]
    meshes, rugs = [], 0
    for k in range(n):
        u = rng.random()
        if u < 0.35 and tops:
            got = _on_top(rng, tops[int(rng.integers(len(tops)))])
        elif u < 0.9:
            got = _on_wall(rng, walls[int(rng.integers(len(walls)))], h_room, pieces)
        else:
            got, rugs = (_rug(rng, r) if not rugs else None), 1  # one rug a room: two would overlap
        if got is not None:
            kind, quads, tex = got
            m = surf.mesh(f"{prefix}_clutter{k}_{kind}", quads, tex, plain_ok=False)
            m.group = f"{prefix}_clutter"  # the raster backend draws a room's clutter as one mesh
            meshes.append(m)
    return meshes
