"""Indoor scenes: rooms in a row along x, joined by doors, with furniture."""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..scene import Box2D, Light, Scene
from .clutter import Piece, clutter, door_meshes, room_walls
from .primitives import Quad, Surfaces, box_quads, prism_quads, quad

WALL_GAP = 0.2  # thickness of the wall between adjacent rooms (the door reveal depth)
# Surfaces meeting at a concave corner overlap by this much: a ray through an exact
# knife edge between two separate quads can slip through (seen with mitsuba/Embree).
OVERLAP = 1e-3
WALL_KINDS = ("plaster", "posters", "bricks", "tiles", "noise")
FURNITURE = ("table", "shelf", "box", "column", "cabinet")
# version 2: walls as rooms have them, mostly painted plaster
WALLS_V2 = {"plaster": 0.4, "noise": 0.2, "posters": 0.15, "bricks": 0.15, "tiles": 0.1}


def _wall_with_door(x: float, y0: float, y1: float, h: float, door, inward: int) -> list[Quad]:
    """Wall plane x = const spanning [y0, y1], optional door (d0, d1, dh); faces +x if inward>0."""
    e = OVERLAP
    spans = (
        [(y0 - e, y1 + e, -e, h + e)]
        if door is None
        else [(y0 - e, door[0], -e, h + e), (door[1], y1 + e, -e, h + e), (door[0], door[1], door[2], h + e)]
    )
    quads = []
    for a, b, z0, z1 in spans:
        if b - a < 1e-6 or z1 - z0 < 1e-6:
            continue
        if inward > 0:  # normal +x
            quads.append(quad((x, a, z0), (0, b - a, 0), (0, 0, z1 - z0)))
        else:  # normal -x
            quads.append(quad((x, b, z0), (0, a - b, 0), (0, 0, z1 - z0)))
    return quads


def _furniture(kind: str, rng, room: Box2D, h_room: float):
    """Quads, footprint, texture kind for one piece placed at a random spot (or None)."""
    w, d = room.x1 - room.x0, room.y1 - room.y0
    if kind == "table":
        sx, sy, sz = rng.uniform(0.8, 1.6), rng.uniform(0.6, 1.0), rng.uniform(0.7, 0.8)
    elif kind == "shelf":
        sx, sy, sz = rng.uniform(0.8, 1.8), rng.uniform(0.3, 0.45), rng.uniform(1.4, min(2.2, h_room - 0.2))
    elif kind == "cabinet":
        sx, sy, sz = rng.uniform(0.5, 1.2), rng.uniform(0.4, 0.6), rng.uniform(0.8, 1.3)
    elif kind == "box":
        sx = sy = rng.uniform(0.3, 0.8)
        sz = rng.uniform(0.3, 0.9)
    else:
        sx = sy = 2 * rng.uniform(0.15, 0.35)
        sz = h_room
    against_wall = kind in ("shelf", "cabinet") or rng.random() < 0.5
    if against_wall:
        side = int(rng.integers(0, 4))
        if side in (0, 1):  # along a y wall
            cx = rng.uniform(room.x0 + sx / 2 + 0.05, room.x1 - sx / 2 - 0.05)
            cy = room.y0 + sy / 2 + 0.02 if side == 0 else room.y1 - sy / 2 - 0.02
        else:
            sx, sy = sy, sx
            cy = rng.uniform(room.y0 + sy / 2 + 0.05, room.y1 - sy / 2 - 0.05)
            cx = room.x0 + sx / 2 + 0.02 if side == 2 else room.x1 - sx / 2 - 0.02
    else:
        cx = rng.uniform(room.x0 + 0.6 + sx / 2, room.x1 - 0.6 - sx / 2) if w > sx + 1.2 else None
        cy = rng.uniform(room.y0 + 0.6 + sy / 2, room.y1 - 0.6 - sy / 2) if d > sy + 1.2 else None
        if cx is None or cy is None:
            return None
    foot = Box2D(cx - sx / 2, cy - sy / 2, cx + sx / 2, cy + sy / 2)
    if kind == "table":
        top = 0.05
        quads = box_quads((cx, cy, sz - top / 2), (sx, sy, top))
        leg = 0.06
        for ex in (-1, 1):
            for ey in (-1, 1):
                quads += box_quads(
                    (cx + ex * (sx / 2 - leg), cy + ey * (sy / 2 - leg), (sz - top) / 2), (leg, leg, sz - top)
                )
        return quads, foot, "wood"
    if kind == "column":
        return prism_quads((cx, cy, 0.0), sx / 2, sz), foot, "noise"
    if kind == "shelf":
        quads = box_quads((cx, cy, sz / 2), (sx, sy, sz))
        return quads, foot, "posters"
    return box_quads((cx, cy, sz / 2), (sx, sy, sz)), foot, ("wood" if kind == "cabinet" else "noise")


def _room_lights(rng, r: Box2D, h: float, look) -> list[Light]:
    """The raster backend's lights of a room: version 1 one white point light at the centre;
    version 2 one or two, moved off the centre and tinted warm to cool by ``look.light_variety``."""
    w, d = r.x1 - r.x0, r.y1 - r.y0
    total = 6.0 * w * d / 20.0
    if look is None:
        return [Light("point", position=(r.x0 + w / 2, r.y0 + d / 2, h - 0.3), intensity=total)]
    v, n = look.light_variety, 1 + int(rng.random() < 0.5 * look.light_variety)
    warmth = rng.uniform(-1, 1) * v  # -1 cool daylight .. +1 warm tungsten
    colour = np.clip(np.array([1.0 + 0.12 * warmth, 1.0, 1.0 - 0.25 * warmth]), 0, None)
    colour = tuple(float(c) for c in colour / colour.max())
    lights = []
    for _ in range(n):
        x = r.x0 + w * (0.5 + v * rng.uniform(-0.35, 0.35))
        y = r.y0 + d * (0.5 + v * rng.uniform(-0.35, 0.35))
        scale = 1 + v * rng.uniform(-0.3, 0.3)
        lights.append(Light("point", color=colour, position=(x, y, h - 0.3), intensity=total * scale / n))
    return lights


def build_indoor(cfg, tex_cfg, rng: np.random.Generator, look=None) -> Scene:
    """Rooms of random size in [size_min, size_max], joined by doors in the shared walls;
    ``look``: the scene's ``AppearanceConfig`` (config version 2: surfaces, clutter, lights)."""
    sizes = [rng.uniform(cfg.size_min, cfg.size_max) for _ in range(cfg.rooms)]
    rooms, x = [], 0.0
    for sx, sy, sz in sizes:
        rooms.append((Box2D(x, 0.0, x + sx, sy), sz))
        x += sx + WALL_GAP
    doors = []
    for (a, _), (b, _) in zip(rooms[:-1], rooms[1:]):
        span = min(a.y1, b.y1)
        if span < cfg.door_width + 0.4:
            raise ConfigError("indoor: rooms too narrow for indoor.door_width")
        d0 = rng.uniform(0.2, span - cfg.door_width - 0.2)
        doors.append((d0, d0 + cfg.door_width, cfg.door_height))
    meshes, obstacles, lights = [], [], []
    surf = Surfaces(rng, tex_cfg, look)
    e = OVERLAP
    for i, (r, h) in enumerate(rooms):
        left = doors[i - 1] if i > 0 else None
        right = doors[i] if i < len(doors) else None
        walls = [
            _wall_with_door(r.x0, r.y0, r.y1, h, left, +1),
            _wall_with_door(r.x1, r.y0, r.y1, h, right, -1),
            [quad((r.x1 + e, r.y0, -e), (r.x0 - r.x1 - 2 * e, 0, 0), (0, 0, h + 2 * e))],  # y = y0, faces +y
            [quad((r.x0 - e, r.y1, -e), (r.x1 - r.x0 + 2 * e, 0, 0), (0, 0, h + 2 * e))],  # y = y1, faces -y
        ]
        for k, wq in enumerate(walls):
            if look is None:
                kind = WALL_KINDS[int(rng.integers(len(WALL_KINDS)))]
            else:
                kind = str(rng.choice(list(WALLS_V2), p=list(WALLS_V2.values())))
            meshes.append(surf.mesh(f"room{i}_wall{k}", wq, kind))
        w, d = r.x1 - r.x0, r.y1 - r.y0
        floor = [quad((r.x0 - e, r.y0 - e, 0), (w + 2 * e, 0, 0), (0, d + 2 * e, 0))]
        meshes.append(surf.mesh(f"room{i}_floor", floor, str(rng.choice(["wood", "tiles"])), plain_ok=False))
        ceiling = [quad((r.x0 - e, r.y1 + e, h), (w + 2 * e, 0, 0), (0, -d - 2 * e, 0))]
        meshes.append(surf.mesh(f"room{i}_ceiling", ceiling, "plaster"))
        placed: list[Box2D] = []
        pieces: list[Piece] = []
        keep_out = []  # 1 m in front of each doorway stays free
        if left:
            keep_out.append(Box2D(r.x0 - 0.01, left[0] - 0.5, r.x0 + 1.0, left[1] + 0.5))
        if right:
            keep_out.append(Box2D(r.x1 - 1.0, right[0] - 0.5, r.x1 + 0.01, right[1] + 0.5))
        for k in range(cfg.furniture_per_room):
            kind = FURNITURE[int(rng.integers(len(FURNITURE)))]
            for _ in range(20):
                got = _furniture(kind, rng, r, h)
                if got is None:
                    continue
                quads, foot, tex = got
                if any(_overlap(foot.grown(0.3), p) for p in placed) or any(_overlap(foot, b) for b in keep_out):
                    continue
                placed.append(foot)
                pieces.append(
                    Piece(foot, None if kind == "column" else float(max(q.corners[:, 2].max() for q in quads)))
                )
                if look is not None and kind == "shelf":
                    tex = "books"  # version 2: a shelf is full of books
                meshes.append(surf.mesh(f"room{i}_{kind}{k}", quads, tex))
                break
        obstacles += placed
        if look is not None:
            rw = room_walls(r, left, right)
            meshes += door_meshes(surf, rw, cfg.door_height, pieces, f"room{i}")
            meshes += clutter(surf, r, h, rw, pieces, look.clutter, f"room{i}")
        lights += _room_lights(surf.stream("lights", f"room{i}") if look else rng, r, h, look)
        # path tracing: a ceiling lamp and a window (emitters 2 mm off their surfaces)
        lights.append(
            Light("lamp", position=(r.x0 + w / 2, r.y0 + d / 2, h - 0.002), direction=(0, 0, -1), size=(0.8, 0.8))
        )
        win_w, win_h = min(1.6, 0.4 * w), min(1.2, h - 1.3)
        lights.append(
            Light(
                "window",
                position=(r.x0 + w / 2, r.y1 - 0.002, 1.0 + win_h / 2),
                direction=(0, -1, 0),
                size=(win_w, win_h),
            )
        )
    for i, ((a, _), dd) in enumerate(zip(rooms[:-1], doors)):  # door reveals
        x0, x1 = a.x1 - e, a.x1 + WALL_GAP + e
        q = [
            quad((x1, dd[0], 0), (x0 - x1, 0, 0), (0, 0, dd[2])),
            quad((x0, dd[1], 0), (x1 - x0, 0, 0), (0, 0, dd[2])),
            quad((x0, dd[1], dd[2]), (x1 - x0, 0, 0), (0, dd[0] - dd[1], 0)),
            quad((x0, dd[0], 0), (x1 - x0, 0, 0), (0, dd[1] - dd[0], 0)),
        ]
        meshes.append(surf.mesh(f"door{i}", q, "wood", plain_ok=False))
    lights.append(Light("directional", direction=(0.3, 0.5, -1.0), intensity=1.5))
    return Scene(
        "indoor",
        meshes,
        lights,
        [r for r, _ in rooms],
        obstacles,
        ceiling=min(h for _, h in rooms),
        sky_color=(0.0, 0.0, 0.0),
        objects=look is not None,  # version 2 labels every piece and object (object.png)
    )


def _overlap(a: Box2D, b: Box2D) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1
