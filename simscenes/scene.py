"""Backend-agnostic scene description: textured meshes, lights, dynamic objects.

Renderers "view" a ``Scene``; nothing here knows about pyrender or mitsuba.
Instance ids: 0 = static map, k >= 1 = dynamic occluder k, ``NO_SURFACE`` = nothing hit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import geometry as geo
from .errors import GeometryError

STATIC_ID = 0
NO_SURFACE = 65535


def occluder_mask(instance_HW: np.ndarray) -> np.ndarray:
    """Pixels that show a dynamic occluder: neither the static map nor no surface."""
    return (instance_HW != STATIC_ID) & (instance_HW != NO_SURFACE)


def occluder_coverage(instance_HW: np.ndarray) -> float:
    """Share of pixels showing an occluder (instance id not static and not 'no surface')."""
    return float(occluder_mask(instance_HW).mean())


@dataclass
class Mesh:
    """Triangle mesh with per-vertex UVs and one RGB texture (uint8, H x W x 3). Meshes of one
    ``group`` (UVs within [0, 1]) may be drawn as one by a raster backend; labels keep each."""

    name: str
    vertices: np.ndarray  # (V, 3) float64, object or world frame
    faces: np.ndarray  # (F, 3) int32
    uv: np.ndarray  # (V, 2) float32, texture coordinates (may exceed [0,1]: wrap)
    texture: np.ndarray  # (h, w, 3) uint8
    group: str | None = None

    def __post_init__(self):
        self.vertices = np.asarray(self.vertices, dtype=np.float64)
        self.faces = np.asarray(self.faces, dtype=np.int32)
        self.uv = np.asarray(self.uv, dtype=np.float32)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3 or len(self.vertices) < 3:
            raise GeometryError(f"mesh {self.name}: vertices must be (V>=3, 3)")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3 or len(self.faces) == 0:
            raise GeometryError(f"mesh {self.name}: faces must be (F>=1, 3)")
        if self.faces.min() < 0 or self.faces.max() >= len(self.vertices):
            raise GeometryError(f"mesh {self.name}: face index out of range")
        if self.uv.shape != (len(self.vertices), 2):
            raise GeometryError(f"mesh {self.name}: uv must be (V, 2)")
        if not np.all(np.isfinite(self.vertices)):
            raise GeometryError(f"mesh {self.name}: vertices contain NaN/Inf")
        if self.texture.dtype != np.uint8 or self.texture.ndim != 3 or self.texture.shape[2] != 3:
            raise GeometryError(f"mesh {self.name}: texture must be (h, w, 3) uint8")

    def transformed(self, T: np.ndarray) -> Mesh:
        return Mesh(self.name, geo.transform_points(T, self.vertices), self.faces, self.uv, self.texture)

    def bounds(self) -> np.ndarray:
        return np.stack([self.vertices.min(0), self.vertices.max(0)])


@dataclass
class Light:
    """Directional light (``direction`` it shines along), point light (``position``), or an
    area light for path tracing: a ``size`` (w, h) m rectangle centred at ``position``
    emitting along ``direction`` (``lamp``: ceiling lamp; ``window``: daylight through a wall).
    The raster backend uses the directional and point lights only."""

    kind: str  # "directional" | "point" | "lamp" | "window"
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    intensity: float = 3.0
    direction: tuple[float, float, float] = (0.0, 0.0, -1.0)
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    size: tuple[float, float] = (0.0, 0.0)


@dataclass
class KeyframePath:
    """Piecewise-linear pose path: times (T,) seconds, positions (T,3), yaw (T,) radians."""

    times: np.ndarray
    positions: np.ndarray
    yaws: np.ndarray

    def pose_at(self, t: float) -> np.ndarray:
        t = float(np.clip(t, self.times[0], self.times[-1]))
        p = np.array([np.interp(t, self.times, self.positions[:, k]) for k in range(3)])
        yaw = np.interp(t, self.times, np.unwrap(self.yaws))
        return geo.make_pose(geo.rot_z(yaw), p)


@dataclass
class DynamicObject:
    """A rigid object not in the static map, moving along ``path``; ``instance_id`` >= 1."""

    mesh: Mesh  # in the object's own frame
    instance_id: int
    path: KeyframePath
    kind: str = "box"
    radius: float = 0.5  # bounding radius in the ground plane (placement / clearance)

    def mesh_at(self, t: float) -> Mesh:
        return self.mesh.transformed(self.path.pose_at(t))


@dataclass
class Box2D:
    """Axis-aligned rectangle in the ground plane (x0, y0, x1, y1)."""

    x0: float
    y0: float
    x1: float
    y1: float

    def contains(self, xy: np.ndarray, margin: float = 0.0) -> np.ndarray:
        xy = np.atleast_2d(xy)
        return (
            (xy[:, 0] >= self.x0 + margin)
            & (xy[:, 0] <= self.x1 - margin)
            & (xy[:, 1] >= self.y0 + margin)
            & (xy[:, 1] <= self.y1 - margin)
        )

    def grown(self, m: float) -> Box2D:
        return Box2D(self.x0 - m, self.y0 - m, self.x1 + m, self.y1 + m)


@dataclass
class FreeGrid:
    """Free space of a scene as a ground-plane grid: ``clear_m[i, j]`` is the distance (m) from
    the centre of cell (i, j) (x = x0 + (j + 0.5) cell, y = y0 + (i + 0.5) cell) to the nearest
    cell where a camera may not stand; 0 in those cells."""

    x0: float
    y0: float
    cell: float
    clear_m: np.ndarray  # (rows, cols) float32

    def clearance(self, xy: np.ndarray) -> np.ndarray:
        xy = np.atleast_2d(xy)
        j = np.floor((xy[:, 0] - self.x0) / self.cell).astype(int)
        i = np.floor((xy[:, 1] - self.y0) / self.cell).astype(int)
        rows, cols = self.clear_m.shape
        inside = (i >= 0) & (i < rows) & (j >= 0) & (j < cols)
        out = np.zeros(len(xy), np.float32)
        out[inside] = self.clear_m[i[inside], j[inside]]
        return out


@dataclass
class Scene:
    """Everything a renderer needs. ``regions``: free-space rectangles cameras may occupy;
    ``obstacles``: footprints of static objects cameras must keep clear of; ``free``: a free-space
    grid (mesh scenes), checked as well when present."""

    kind: str
    static: list[Mesh]
    lights: list[Light]
    regions: list[Box2D]
    obstacles: list[Box2D]
    ceiling: float | None  # indoor ceiling height (None outdoors)
    sky_color: tuple[float, float, float] = (0.0, 0.0, 0.0)
    dynamic: list[DynamicObject] = field(default_factory=list)
    free: FreeGrid | None = None
    from_file: np.ndarray | None = None  # mesh scenes: 4x4 similarity from the file's frame to the scene's
    objects: bool = False  # label each static mesh as an object (mesh files: one per geometry node)

    def bounds(self) -> np.ndarray:
        b = np.stack([m.bounds() for m in self.static])
        return np.stack([b[:, 0].min(0), b[:, 1].max(0)])

    def is_free(self, xy: np.ndarray, clearance: float) -> np.ndarray:
        """True where ground-plane points lie in a region and clear of every obstacle."""
        xy = np.atleast_2d(xy)
        ok = np.zeros(len(xy), dtype=bool)
        for r in self.regions:
            ok |= r.contains(xy, clearance)
        for o in self.obstacles:
            ok &= ~o.grown(clearance).contains(xy)
        if self.free is not None:
            ok &= self.free.clearance(xy) > clearance
        return ok

    def static_merged(self) -> tuple[np.ndarray, np.ndarray]:
        """All static meshes as one (vertices, faces) pair in the world frame."""
        verts, faces, off = [], [], 0
        for m in self.static:
            verts.append(m.vertices)
            faces.append(m.faces + off)
            off += len(m.vertices)
        return np.concatenate(verts), np.concatenate(faces)
