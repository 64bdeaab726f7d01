"""Quads, boxes and prisms, packed into one textured Mesh per object via a texture atlas."""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import cv2
import numpy as np

from .. import geometry as geo
from ..scene import Mesh
from .surfaces import surface
from .textures import texture


@dataclass
class Quad:
    """Four corners (p00, p10, p11, p01); texture u runs p00->p10, v runs p00->p01."""

    corners: np.ndarray  # (4, 3)

    @property
    def size_m(self) -> tuple[float, float]:
        c = self.corners
        return float(np.linalg.norm(c[1] - c[0])), float(np.linalg.norm(c[3] - c[0]))


def quad(origin, eu, ev) -> Quad:
    o, eu, ev = (np.asarray(a, dtype=np.float64) for a in (origin, eu, ev))
    return Quad(np.stack([o, o + eu, o + eu + ev, o + ev]))


def box_quads(center, size, yaw: float = 0.0) -> list[Quad]:
    """The six outward faces of a box (size = full extents) rotated by yaw about world z."""
    sx, sy, sz = (float(s) / 2 for s in size)
    R = geo.rot_z(yaw)
    c = np.asarray(center, dtype=np.float64)

    def q(o, eu, ev):
        return quad(c + R @ np.asarray(o), R @ np.asarray(eu), R @ np.asarray(ev))

    return [
        q((-sx, -sy, -sz), (2 * sx, 0, 0), (0, 0, 2 * sz)),  # -y
        q((sx, sy, -sz), (-2 * sx, 0, 0), (0, 0, 2 * sz)),  # +y
        q((-sx, sy, -sz), (0, -2 * sy, 0), (0, 0, 2 * sz)),  # -x
        q((sx, -sy, -sz), (0, 2 * sy, 0), (0, 0, 2 * sz)),  # +x
        q((-sx, -sy, sz), (2 * sx, 0, 0), (0, 2 * sy, 0)),  # top
        q((-sx, sy, -sz), (2 * sx, 0, 0), (0, -2 * sy, 0)),  # bottom
    ]


def prism_quads(center_base, radius: float, height: float, segments: int = 16) -> list[Quad]:
    """A closed-top n-gon prism (cylinder approximation) standing on ``center_base``."""
    c = np.asarray(center_base, dtype=np.float64)
    ang = np.linspace(0, 2 * np.pi, segments + 1)
    ring = np.stack([radius * np.cos(ang), radius * np.sin(ang), np.zeros_like(ang)], 1) + c
    up = np.array([0.0, 0.0, height])
    quads = [Quad(np.stack([ring[i], ring[i + 1], ring[i + 1] + up, ring[i] + up])) for i in range(segments)]
    top = c + up
    quads += [Quad(np.stack([top, ring[i] + up, ring[i + 1] + up, top])) for i in range(segments)]
    return quads


def mesh_from_quads(name: str, quads: list[Quad], kind: str, rng: np.random.Generator, tex_cfg, look=None) -> Mesh:
    """One Mesh for a set of quads; each quad gets its own cell of one texture atlas.

    ``tex_cfg.style``: rich = one procedural image (``look``, the scene's ``AppearanceConfig`` from
    config version 2: ``surfaces.py`` at its repetition; None: version 1's ``textures.py``);
    plain = one flat colour; repeated = every cell tiled with the same small tile.
    """
    n = len(quads)
    grid = int(np.ceil(np.sqrt(n)))
    largest = max(max(q.size_m) for q in quads)
    cell = int(np.clip(largest * tex_cfg.px_per_m, 8, max(8, tex_cfg.max_size // grid)))
    H = W = grid * cell
    if tex_cfg.style == "rich" and look is not None:
        atlas = surface(rng, kind, H, W, tex_cfg.px_per_m, look.repetition)
    elif tex_cfg.style == "rich":
        atlas = texture(rng, kind, H, W, tex_cfg.px_per_m)
    elif tex_cfg.style == "plain":
        atlas = np.broadcast_to(texture(rng, "plaster", 2, 2)[:1, :1], (H, W, 3)).copy()
    else:
        tile_px = max(2, int(tex_cfg.repeat_tile_m * tex_cfg.px_per_m))
        tile = texture(np.random.default_rng(zlib.crc32(kind.encode())), kind, tile_px, tile_px, tex_cfg.px_per_m)
        reps = int(np.ceil(largest / tex_cfg.repeat_tile_m))
        tiled = cv2.resize(np.tile(tile, (reps, reps, 1)), (cell, cell), interpolation=cv2.INTER_AREA)
        atlas = np.tile(tiled, (grid, grid, 1))
    verts, uvs, faces = [], [], []
    inset = 1.0 / H
    for k, q in enumerate(quads):
        r, c = divmod(k, grid)
        u0, u1 = c / grid + inset, (c + 1) / grid - inset
        v0, v1 = r / grid + inset, (r + 1) / grid - inset
        base = 4 * k
        verts.append(q.corners)
        uvs.append([[u0, v0], [u1, v0], [u1, v1], [u0, v1]])
        for tri in ((0, 1, 2), (0, 2, 3)):
            p = q.corners[list(tri)]
            if np.linalg.norm(np.cross(p[1] - p[0], p[2] - p[0])) > 1e-12:
                faces.append([base + tri[0], base + tri[1], base + tri[2]])
    # Snap to a 1e-9 m grid: corners computed as origin + edge (x0 + (x1 - x0)) differ from
    # their neighbours' in the last bit, and rays leak through such hairline gaps.
    return Mesh(name, np.round(np.concatenate(verts), 9), np.array(faces), np.concatenate(uvs), atlas)


class Surfaces:
    """Gives each mesh its texture. Version 1 (``look`` None): from the scene's stream in build
    order, as ever. Version 2: each mesh from its own stream, named by the mesh, so an appearance
    knob changes only what it names (the room's geometry and the other surfaces stay); a share
    ``look.textureless`` of the surfaces that may be plain is one flat colour."""

    def __init__(self, rng: np.random.Generator, tex_cfg, look=None):
        self.rng, self.tex_cfg, self.look = rng, tex_cfg, look
        self.base = None if look is None else int(rng.integers(0, 2**63))

    def stream(self, *names: str) -> np.random.Generator:
        """A stream of its own for the named part of a version-2 scene."""
        return np.random.default_rng([self.base, *(zlib.crc32(n.encode()) for n in names)])

    def mesh(self, name: str, quads: list[Quad], kind: str, plain_ok: bool = True) -> Mesh:
        if self.look is None:
            return mesh_from_quads(name, quads, kind, self.rng, self.tex_cfg)
        if plain_ok and self.stream("textureless", name).random() < self.look.textureless:
            kind = "flat"
        return mesh_from_quads(name, quads, kind, self.stream("surface", name), self.tex_cfg, self.look)
