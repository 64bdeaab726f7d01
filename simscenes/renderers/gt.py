"""Exact ground truth by ray casting pixel-centre rays with mitsuba (no sampler, no filter).

Rays are built by ``geometry.camera_rays`` through the exact pixel centres of a full K, so
any fx != fy or principal point is honoured. Depth is planar z, from the hit distance along
each ray (not the ray length itself); scene coordinates are that depth back-projected through
the pixel centre and the pose (``geometry.coords_from_depth``), the same function a dataset reader
uses, so labels in memory and labels loaded from a dataset are identical.
The static map and the dynamic occluders live in two mitsuba scenes, so one cast gives
both the observed labels and the static-map labels (the frame without occluders).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .. import geometry as geo
from ..scene import NO_SURFACE, STATIC_ID, Scene
from .mitsuba_variant import is_scalar, use_variant


@dataclass
class GroundTruth:
    """Exact labels of one frame; ``coords`` / ``static_coords`` derive from the depths."""

    depth: np.ndarray  # (H, W) float32 z-depth, 0 = no surface
    instance: np.ndarray  # (H, W) uint16
    static_depth: np.ndarray  # (H, W) static-map depth (the frame without occluders)
    K: np.ndarray  # (3, 3)
    T_wc: np.ndarray  # (4, 4)
    object: np.ndarray | None = None  # (H, W) uint16: static mesh k + 1 seen at the pixel, 0 = none (object scenes)

    @cached_property
    def coords(self) -> np.ndarray:
        """(H, W, 3) float32 world XYZ at pixel centres, NaN = no surface."""
        return geo.coords_from_depth(self.depth, self.K, self.T_wc)

    @cached_property
    def static_coords(self) -> np.ndarray:
        return geo.coords_from_depth(self.static_depth, self.K, self.T_wc)


def flat_positions(mi, dr, vertices: np.ndarray):
    """(V, 3) vertices -> the flat array a mitsuba mesh parameter takes (any variant)."""
    if is_scalar(mi.variant()):
        return np.ascontiguousarray(vertices, dtype=np.float32).ravel()
    return dr.ravel(mi.Point3f(np.ascontiguousarray(vertices.T, dtype=np.float32)))


def mi_mesh(mi, dr, name: str, vertices: np.ndarray, faces: np.ndarray, props=None, uv=None):
    """A mitsuba triangle mesh from numpy arrays (``props``: e.g. a BSDF, in a mi.Properties;
    ``uv``: (V, 2) texture coordinates)."""
    m = mi.Mesh(
        name,
        len(vertices),
        len(faces),
        has_vertex_normals=False,
        has_vertex_texcoords=uv is not None,
        **({} if props is None else {"props": props}),
    )
    params = mi.traverse(m)
    params["vertex_positions"] = flat_positions(mi, dr, vertices)
    if uv is not None:
        flat = np.ascontiguousarray(uv, dtype=np.float32).ravel()
        params["vertex_texcoords"] = flat if is_scalar(mi.variant()) else mi.Float(flat)
    if is_scalar(mi.variant()):
        params["faces"] = np.ascontiguousarray(faces, dtype=np.uint32).ravel()
    else:
        params["faces"] = dr.ravel(mi.Vector3u(np.ascontiguousarray(faces.T, dtype=np.uint32)))
    params.update()
    return m


class GroundTruthCaster:
    """Casts exact labels for a Scene; build once per process, call ``cast`` per frame.

    Vectorised variants (llvm, cuda) cast all rays in one kernel; ``scalar_rgb`` (the fallback
    without libLLVM) casts them one by one, with identical results up to float rounding."""

    def __init__(self, scene: Scene, variant: str = "auto"):
        self.variant = use_variant(variant)
        self._scalar = is_scalar(self.variant)
        import drjit as dr
        import mitsuba as mi

        self._mi, self._dr = mi, dr
        shapes = {}
        self._objects_lut = None
        if scene.objects:  # one shape per static mesh, so a hit names its object
            shapes = {
                f"obj{k + 1}": mi_mesh(mi, dr, f"obj{k + 1}", m.vertices, m.faces) for k, m in enumerate(scene.static)
            }
        elif scene.static:
            verts, faces = scene.static_merged()
            shapes["static"] = mi_mesh(mi, dr, "static", verts, faces)
        self._static = mi.load_dict({"type": "scene", **shapes})
        if scene.objects:
            self._objects_lut = self._lut_of(self._static)
        self._objects, self._dyn = [], None
        self.set_dynamic(scene.dynamic)
        self._dirs_cam: dict = {}

    def set_dynamic(self, objects) -> None:
        """Replace the dynamic objects (each sequence has its own occluders)."""
        mi, dr = self._mi, self._dr
        self._objects, self._dyn = list(objects), None
        if not self._objects:
            return
        shapes = {
            f"occ{o.instance_id}": mi_mesh(mi, dr, f"occ{o.instance_id}", o.mesh.vertices, o.mesh.faces)
            for o in self._objects
        }
        self._dyn = mi.load_dict({"type": "scene", **shapes})
        self._dyn_params = mi.traverse(self._dyn)
        self._lut = self._lut_of(self._dyn)

    def _lut_of(self, scene):
        """Shape -> the number its id ends in (``occ7`` -> 7, ``obj3`` -> 3): a dict by shape id
        (scalar variants) or an array indexed by the shape's registry number."""
        mi, dr = self._mi, self._dr
        if self._scalar:
            return {s.id(): int(s.id()[3:]) for s in scene.shapes()}
        reg = [int(np.array(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(s)))[0]) for s in scene.shapes()]
        lut = np.full(max(reg) + 1, NO_SURFACE, np.uint16)
        for shape, r in zip(scene.shapes(), reg):
            lut[r] = int(shape.id()[3:])
        return lut

    def _rays(self, K: np.ndarray, T_wc: np.ndarray, H: int, W: int):
        key = (H, W, tuple(np.round(K.ravel(), 12)))
        if key not in self._dirs_cam:
            _, d = geo.camera_rays(K, np.eye(4), H, W)
            self._dirs_cam[key] = d
        return T_wc[:3, 3].astype(np.float32), (self._dirs_cam[key] @ T_wc[:3, :3].T).astype(np.float32)

    def _hit(self, scene, ray):
        """(valid (N,), hit distance along each ray (N,), shape ids (N,)) for rays (o, d)."""
        mi, dr = self._mi, self._dr
        o, d = ray
        if self._scalar:
            return self._hit_scalar(scene, o, d)
        n = len(d)
        origins = np.ascontiguousarray(o.T) if o.ndim == 2 else np.repeat(o[:, None], n, axis=1)
        r = mi.Ray3f(mi.Point3f(origins), mi.Vector3f(np.ascontiguousarray(d.T)))
        si = scene.ray_intersect(r)
        valid, ids = si.is_valid(), dr.reinterpret_array(mi.UInt32, si.shape)
        dr.eval(si.t, valid, ids)  # one kernel launch for all outputs
        return np.array(valid), np.array(si.t), np.array(ids)

    def _hit_scalar(self, scene, o, d):
        mi = self._mi
        n = len(d)
        valid, dist, ids = np.zeros(n, bool), np.full(n, np.inf), np.zeros(n, np.int64)
        origins = np.broadcast_to(o, d.shape).tolist()
        for k, dk in enumerate(d.tolist()):
            si = scene.ray_intersect(mi.Ray3f(mi.Point3f(*origins[k]), mi.Vector3f(*dk)))
            if si.is_valid():
                valid[k], dist[k] = True, si.t
                lut = self._lut if scene is self._dyn else self._objects_lut
                ids[k] = lut.get(si.shape.id(), 0) if lut is not None else 0
        return valid, dist, ids

    def _named(self, lut, ids: np.ndarray) -> np.ndarray:
        """Hit shape ids -> numbers (scalar variants already give them)."""
        return ids.astype(np.uint16) if self._scalar else lut[ids]

    def static_hits(self, origins_N3: np.ndarray, dirs_N3: np.ndarray) -> np.ndarray:
        """Distance (N,) along each ray (unit ``dirs``) to the static map; inf where it escapes."""
        o = np.ascontiguousarray(origins_N3, np.float32)
        d = np.ascontiguousarray(dirs_N3, np.float32)
        if not len(d):
            return np.zeros(0)
        valid, dist, _ = self._hit(self._static, (o, d))
        return np.where(valid, dist, np.inf)

    def cast(
        self, K: np.ndarray, T_wc: np.ndarray, height: int, width: int, t: float = 0.0, with_dynamic: bool = True
    ) -> GroundTruth:
        """Labels at every pixel centre for camera (K, T_wc) at time ``t`` (seconds)."""
        T_wc = geo.check_pose(T_wc, tol=1e-4, name="T_wc")
        K = np.asarray(K, dtype=np.float64)
        ray = self._rays(K, T_wc, height, width)
        dz = ray[1] @ T_wc[:3, 2]  # z-depth per unit of hit distance along each (float32) ray
        valid, dist, sids = self._hit(self._static, ray)
        static_depth = np.where(valid, dist * dz, 0.0).astype(np.float32)
        instance = np.where(valid, STATIC_ID, NO_SURFACE).astype(np.uint16)
        obj = None
        if self._objects_lut is not None:
            obj = np.zeros(len(valid), np.uint16)
            obj[valid] = self._named(self._objects_lut, sids[valid])
        depth = static_depth
        if with_dynamic and self._dyn is not None:
            self._place_dynamic(t)
            dvalid, ddist, dids = self._hit(self._dyn, ray)
            nearer = dvalid & (~valid | (ddist < dist))
            if nearer.any():
                depth = static_depth.copy()
                depth[nearer] = (ddist[nearer] * dz[nearer]).astype(np.float32)
                instance[nearer] = self._named(self._lut, dids[nearer])
                if obj is not None:
                    obj[nearer] = 0  # an occluder covers the static object
        hw = (height, width)
        obj = None if obj is None else obj.reshape(hw)
        return GroundTruth(depth.reshape(hw), instance.reshape(hw), static_depth.reshape(hw), K, T_wc, obj)

    def _place_dynamic(self, t: float) -> None:
        mi, dr = self._mi, self._dr
        for o in self._objects:
            v = o.mesh_at(t).vertices
            self._dyn_params[f"occ{o.instance_id}.vertex_positions"] = flat_positions(mi, dr, v)
        self._dyn_params.update()
