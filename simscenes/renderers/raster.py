"""Raster RGB with pyrender (OSMesa: single-sample rasterisation at pixel centres).

Lighting follows the sequence's time of day; the sky (no surface) is the scene's sky colour.
The OpenGL platform is chosen when the first renderer is made, never at import: the user's
``PYOPENGL_PLATFORM`` when set, else OSMesa, set only while pyrender creates its context.
"""

from __future__ import annotations

import contextlib
import os
import sys

import numpy as np

from .. import geometry as geo
from ..scene import Mesh, Scene
from .lighting import SequenceLighting, light_scale

PLATFORM_ENV = "PYOPENGL_PLATFORM"
DEFAULT_PLATFORM = "osmesa"  # depth at pixel centres (EGL's multisampled depth is offset a sub-pixel)


_chose_platform = False  # whether this module chose OpenGL's platform (it is fixed at OpenGL's import)


@contextlib.contextmanager
def _gl_platform():
    """PyOpenGL fixes its platform when ``OpenGL`` is first imported and pyrender reads it when it
    makes a context, both from ``PYOPENGL_PLATFORM``: the user's when set (or when something else
    imported OpenGL first), else OSMesa, for this block only; the environment is left as it was."""
    global _chose_platform
    if PLATFORM_ENV in os.environ or ("OpenGL" in sys.modules and not _chose_platform):
        yield
        return
    _chose_platform = True
    os.environ[PLATFORM_ENV] = DEFAULT_PLATFORM
    try:
        yield
    finally:
        os.environ.pop(PLATFORM_ENV, None)


def _fix_pyrender_program_cache() -> None:
    """pyrender keys its shader cache on ``OpenGL.contextdata.getContext()``; under OSMesa with
    PyOpenGL 3.1.10 that returns a new pointer object per call that never compares equal, so
    every draw recompiled its shader (and the cache grew without bound). Key on the address."""
    import ctypes
    import types

    import OpenGL.contextdata
    import pyrender.shader_program as sp

    def context_id():
        return ctypes.cast(OpenGL.contextdata.getContext(), ctypes.c_void_p).value

    sp.OpenGL = types.SimpleNamespace(contextdata=types.SimpleNamespace(getContext=context_id))


ATLAS_PAD = 4  # edge pixels around each packed texture, so mipmaps do not bleed a neighbour in


def _grouped(meshes: list[Mesh]) -> list[Mesh]:
    """``meshes`` with each ``group`` merged into one mesh on one texture atlas (pyrender's cost
    is per mesh: a room's dozens of small clutter objects drawn one by one cost more than the room)."""
    groups: dict[str, list[Mesh]] = {}
    out = []
    for m in meshes:
        if m.group is None or m.uv.min() < 0 or m.uv.max() > 1:
            out.append(m)
        else:
            groups.setdefault(m.group, []).append(m)
    return out + [_merged(name, ms) for name, ms in groups.items()]


def _merged(name: str, meshes: list[Mesh]) -> Mesh:
    """One mesh for ``meshes``: textures packed in shelves (tallest first), UVs moved onto them."""
    p = ATLAS_PAD
    order = sorted(range(len(meshes)), key=lambda k: (-meshes[k].texture.shape[0], k))
    width = max(1024, max(m.texture.shape[1] for m in meshes) + 2 * p)
    places, x, y, row_h = {}, 0, 0, 0
    for k in order:
        h, w = meshes[k].texture.shape[:2]
        if x + w + 2 * p > width:
            x, y, row_h = 0, y + row_h, 0
        places[k] = (x + p, y + p)
        x, row_h = x + w + 2 * p, max(row_h, h + 2 * p)
    H = y + row_h
    atlas = np.zeros((H, width, 3), np.uint8)
    verts, faces, uvs, base = [], [], [], 0
    for k, m in enumerate(meshes):
        (x0, y0), (h, w) = places[k], m.texture.shape[:2]
        atlas[y0 - p : y0 + h + p, x0 - p : x0 + w + p] = np.pad(m.texture, ((p, p), (p, p), (0, 0)), mode="edge")
        # pyrender uploads the image flipped (v = 0 is its last row): v counts from the bottom
        uvs.append(np.stack([(x0 + m.uv[:, 0] * w) / width, (H - y0 - h + m.uv[:, 1] * h) / H], 1))
        verts.append(m.vertices)
        faces.append(m.faces + base)
        base += len(m.vertices)
    return Mesh(name, np.concatenate(verts), np.concatenate(faces), np.concatenate(uvs), atlas)


def _vertex_normals(m: Mesh) -> np.ndarray:
    v, f = m.vertices, m.faces
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, f[:, k], fn)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return (n / np.where(norm > 0, norm, 1.0)).astype(np.float32)


class RasterRenderer:
    """pyrender view of a Scene at a fixed image size and K (8-bit sRGB output)."""

    linear = False  # render() returns 8-bit sRGB
    spp = 1
    exposure_ev = 0.0

    def __init__(
        self,
        scene: Scene,
        K: np.ndarray,
        width: int,
        height: int,
        znear: float = 0.05,
        zfar: float = 1000.0,
        ambient: float = 0.35,
    ):
        with _gl_platform():
            import pyrender

            _fix_pyrender_program_cache()
            self._renderer = pyrender.OffscreenRenderer(width, height)
        self._pr = pyrender
        self.scene = scene
        self._ambient = ambient
        self._time_of_day = 0.5
        self._pscene = pyrender.Scene(bg_color=[*scene.sky_color, 1.0], ambient_light=[ambient] * 3)
        for m in _grouped(scene.static):
            # pyrender sorts nodes by distance of their pose to the camera and falls back to
            # set (object-id) order on ties; a per-node centroid pose makes the draw order,
            # and so the pixels on shared edges, the same in every process.
            c = m.vertices.mean(axis=0)
            local = Mesh(m.name, m.vertices - c, m.faces, m.uv, m.texture)
            self._pscene.add(self._to_mesh(local), pose=geo.make_pose(np.eye(3), c))
        self._dyn_nodes = []
        self.set_dynamic(scene.dynamic)
        self._lights = []
        for lt in scene.lights:
            if lt.kind == "directional":
                light = pyrender.DirectionalLight(color=lt.color, intensity=lt.intensity)
                d = np.asarray(lt.direction, dtype=np.float64)
                pose = geo.look_at(np.zeros(3), d, up=(0, 1, 0) if abs(d[2]) > 0.99 * np.linalg.norm(d) else (0, 0, 1))
                self._pscene.add(light, pose=geo.opencv_to_opengl(pose))
            elif lt.kind == "point":
                light = pyrender.PointLight(color=lt.color, intensity=lt.intensity)
                self._pscene.add(light, pose=geo.make_pose(np.eye(3), lt.position))
            else:  # area lights (lamp, window) are for the path tracer
                continue
            self._lights.append((lt, light))
        K = np.asarray(K, dtype=np.float64)
        cam = pyrender.IntrinsicsCamera(fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2], znear=znear, zfar=zfar)
        self._cam_node = self._pscene.add(cam, pose=np.eye(4))

    def set_dynamic(self, objects) -> None:
        """Replace the dynamic objects (each sequence has its own occluders)."""
        for _, node in self._dyn_nodes:
            self._pscene.remove_node(node)
        self._dyn_nodes = [(o, self._pscene.add(self._to_mesh(o.mesh))) for o in objects]

    def _to_mesh(self, m: Mesh):
        pr = self._pr
        # GL reads texture rows with 4-byte alignment: an RGB row of width % 4 != 0 would be
        # read past its end (uninitialised memory, different in every process). Pad to 4.
        img, uv = m.texture, m.uv
        w = img.shape[1]
        if w % 4:
            pad = 4 - w % 4
            img = np.pad(img, ((0, 0), (0, pad), (0, 0)), mode="edge")
            uv = uv * np.array([w / (w + pad), 1.0], dtype=np.float32)
        tex = pr.Texture(source=np.ascontiguousarray(img), source_channels="RGB")
        mat = pr.MetallicRoughnessMaterial(baseColorTexture=tex, metallicFactor=0.0, roughnessFactor=1.0)
        prim = pr.Primitive(
            positions=m.vertices.astype(np.float32),
            normals=_vertex_normals(m),
            texcoord_0=uv,
            indices=m.faces,
            material=mat,
        )
        return pr.Mesh([prim], name=m.name)

    @classmethod
    def from_config(cls, scene: Scene, K: np.ndarray, size_hw: tuple[int, int], cfg) -> RasterRenderer:
        """The backend for a DatasetConfig (``camera.znear/zfar``, ``render.ambient``)."""
        return cls(scene, K, size_hw[1], size_hw[0], cfg.camera.znear, cfg.camera.zfar, cfg.render.ambient)

    def set_lighting(self, lighting: SequenceLighting) -> None:
        """Sun and point lights follow the sequence's time of day (lamps are the path tracer's)."""
        self._time_of_day = lighting.time_of_day

    def render(self, T_wc: np.ndarray, t: float = 0.0, spp: int = 1, seed: int = 0) -> np.ndarray:
        """8-bit sRGB (H, W, 3) for camera T_wc (OpenCV) at time ``t``; one sample at each pixel
        centre (``spp`` and ``seed`` do not apply to a rasteriser)."""
        return self.render_rgbd(T_wc, t)[0]

    def render_rgbd(self, T_wc: np.ndarray, t: float = 0.0, with_dynamic: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """RGB (H, W, 3) uint8 and the raster z-buffer depth (H, W) float32 (for cross-checks)."""
        scale, tint = light_scale(self._time_of_day)
        for lt, light in self._lights:
            light.intensity = lt.intensity * scale
            light.color = np.asarray(lt.color) * tint
        for o, node in self._dyn_nodes:
            node.mesh.is_visible = with_dynamic
            self._pscene.set_pose(node, o.path.pose_at(t))
        self._pscene.set_pose(self._cam_node, geo.opencv_to_opengl(T_wc))
        rgb, depth = self._renderer.render(self._pscene, flags=self._pr.RenderFlags.SKIP_CULL_FACES)
        return rgb, depth

    def close(self) -> None:
        self._renderer.delete()
