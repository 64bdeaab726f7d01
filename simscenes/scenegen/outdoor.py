"""Outdoor landmark-like scenes: a street between facades with windows, doors, ledges."""

from __future__ import annotations

import numpy as np

from ..scene import Box2D, Light, Scene
from .primitives import box_quads, mesh_from_quads, prism_quads, quad

PAVEMENT = 3.0
GROUND_TILE = 12.0


def _building(rng, x0, x1, y_face, side, height, tex_cfg, name, look=None):
    """Facade at y = y_face (side=+1: building extends to +y), with windows/doors/ledges."""
    depth = 10.0
    w = x1 - x0
    cy = y_face + side * depth / 2
    meshes = [
        mesh_from_quads(
            f"{name}_body",
            box_quads(((x0 + x1) / 2, cy, height / 2), (w, depth, height)),
            str(rng.choice(["bricks", "plaster", "noise"])),
            rng,
            tex_cfg,
            look,
        )
    ]
    floor_h = rng.uniform(2.8, 3.6)
    n_floors = max(1, int(height // floor_h))
    win_w, win_h = rng.uniform(0.8, 1.6), rng.uniform(1.2, 1.8)
    n_win = max(1, int(w // (win_w * 2.0)))
    xs = x0 + (np.arange(n_win) + 0.5) * w / n_win
    wins, ledges = [], []
    door_k = int(rng.integers(n_win))
    for f in range(n_floors):
        z = f * floor_h
        for k, xc in enumerate(xs):
            if f == 0 and k == door_k:
                wins += box_quads((xc, y_face - side * 0.05, 1.1), (1.2, 0.1, 2.2))
            elif f > 0 or rng.random() < 0.7:
                wins += box_quads((xc, y_face - side * 0.06, z + floor_h * 0.55), (win_w, 0.12, win_h))
        if f > 0:
            ledges += box_quads(((x0 + x1) / 2, y_face - side * 0.12, z), (w, 0.24, 0.18))
    meshes.append(mesh_from_quads(f"{name}_windows", wins, "glass", rng, tex_cfg, look))
    if ledges:
        meshes.append(mesh_from_quads(f"{name}_ledges", ledges, "plaster", rng, tex_cfg, look))
    return meshes


def build_outdoor(cfg, tex_cfg, rng: np.random.Generator, look=None) -> Scene:
    """Street along x in [0, L], facades at y = +-W/2, pavements, furniture, open sky; ``look``:
    the scene's ``AppearanceConfig`` (config version 2: its surfaces; clutter is indoor only)."""
    L, W = cfg.street_length, cfg.street_width
    half = W / 2
    meshes = []
    gx = np.arange(-10.0, L + 10.0, GROUND_TILE)
    gy = np.arange(-half - 2.0, half + 2.0, GROUND_TILE)
    for i, x in enumerate(gx):
        for j, y in enumerate(gy):
            ex, ey = min(GROUND_TILE, L + 10.0 - x), min(GROUND_TILE, half + 2.0 - y)
            meshes.append(
                mesh_from_quads(
                    f"ground_{i}_{j}", [quad((x, y, 0), (ex, 0, 0), (0, ey, 0))], "asphalt", rng, tex_cfg, look
                )
            )
    sides = (-1, 1) if cfg.both_sides else (1,)
    for side in sides:
        y_face = side * half
        cuts = np.sort(rng.uniform(0, L, cfg.buildings_per_side - 1))
        edges = np.concatenate([[0.0], cuts, [L]])
        for b, (x0, x1) in enumerate(zip(edges[:-1], edges[1:])):
            if x1 - x0 < 3.0:
                continue
            h = rng.uniform(*cfg.building_height_range)
            meshes += _building(rng, x0, x1, y_face, side, h, tex_cfg, f"bldg{side:+d}_{b}", look)
        meshes.append(
            mesh_from_quads(
                f"pavement{side:+d}",
                box_quads((L / 2, y_face - side * PAVEMENT / 2, 0.075), (L, PAVEMENT, 0.15)),
                "tiles",
                rng,
                tex_cfg,
                look,
            )
        )
    obstacles = []
    for k in range(cfg.street_furniture):
        side = sides[int(rng.integers(len(sides)))]
        x = rng.uniform(1.0, L - 1.0)
        y = side * (half - PAVEMENT + 0.5)
        kind = int(rng.integers(3))
        if kind == 0:  # lamp post
            quads, r, tex = prism_quads((x, y, 0.0), 0.08, rng.uniform(3.5, 5.0), 10), 0.1, "noise"
        elif kind == 1:  # bench
            quads, r, tex = box_quads((x, y, 0.25), (1.6, 0.5, 0.5)), 0.8, "wood"
        else:  # bin / bollard
            quads, r, tex = prism_quads((x, y, 0.0), 0.3, 1.0, 12), 0.3, "noise"
        meshes.append(mesh_from_quads(f"furniture{k}", quads, tex, rng, tex_cfg, look))
        obstacles.append(Box2D(x - r, y - r, x + r, y + r))
    region = Box2D(2.0, -half + 0.5 if -1 in sides else -half, L - 2.0, half - 0.5)
    sun = Light("directional", direction=(0.4, 0.3, -0.8), intensity=4.0)
    return Scene("outdoor", meshes, [sun], [region], obstacles, ceiling=None, sky_color=(0.55, 0.7, 0.9))
