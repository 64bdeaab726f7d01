"""Path-traced RGB with mitsuba 3, from the same Scene the ground truth is cast from.

The mitsuba scene is built once per process: static meshes with their textures (diffuse BSDF,
sRGB bitmap), moving objects as meshes whose vertices are updated per frame, and emitters
from the scene's lights and the sequence's time of day: outdoors a sun (directional) and a
constant sky; indoors a ceiling lamp and a window per room (rectangular area lights, dimmed or
switched off per sequence). Per frame only the sensor pose, the moving vertices and the
emitter values change (``mi.traverse`` parameters), so nothing is reloaded or re-traced.
Shadows and interreflections are path traced.

Camera: mitsuba's perspective sensor with the x field of view and principal-point offset
from K; it has one focal length, so K must have fx == fy. Each sample falls uniformly in its
pixel (box filter), so pixel values integrate over the pixel footprint (anti-aliased), while
labels stay the exact pixel-centre values of the ray caster.
"""

from __future__ import annotations

import numpy as np

from .. import geometry as geo
from ..errors import RenderError
from ..scene import Scene
from . import lighting
from .gt import flat_positions, mi_mesh
from .mitsuba_variant import use_variant


def _rect_to_world(centre, normal, size) -> np.ndarray:
    """mitsuba ``rectangle`` ([-1, 1]^2 in xy, normal +z) -> world, centred, facing ``normal``."""
    n = np.asarray(normal, dtype=np.float64)
    n /= np.linalg.norm(n)
    helper = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, n)
    x /= np.linalg.norm(x)
    y = np.cross(n, x)
    M = np.eye(4)
    M[:3, :3] = np.stack([x * size[0] / 2, y * size[1] / 2, n], axis=1)
    M[:3, 3] = centre
    return M


class PathRenderer:
    """mitsuba path tracer for a Scene at a fixed image size and K (linear radiance output)."""

    linear = True  # render() returns linear radiance

    CACHE = 4  # mitsuba scenes kept, one per set of moving objects (sequence)

    def __init__(self, scene: Scene, K: np.ndarray, width: int, height: int, cfg, variant: str = "auto"):
        self.variant = use_variant(variant)
        import drjit as dr
        import mitsuba as mi

        self._mi, self._dr, self.cfg, self.scene = mi, dr, cfg, scene
        self.spp, self.exposure_ev = int(cfg.spp), float(cfg.exposure_ev)
        K = np.asarray(K, dtype=np.float64)
        if abs(K[0, 0] - K[1, 1]) > 1e-6 * K[0, 0] or abs(K[0, 1]) > 1e-12:
            raise RenderError(f"the path tracer needs square pixels without skew (fx == fy), got K={K.tolist()}")
        self.K, self.size = K, (height, width)
        self._outdoor = scene.kind == "outdoor"
        self._static = {
            f"static{k}": self._textured(m.name, m.vertices, m.faces, m.uv, m.texture)
            for k, m in enumerate(scene.static)
        }
        self._area = {f"{lt.kind}{k}": lt for k, lt in enumerate(scene.lights) if lt.kind in ("lamp", "window")}
        self._cache: dict = {}
        self._lighting = lighting.SequenceLighting(0.5)
        self.set_dynamic(scene.dynamic)

    @classmethod
    def from_config(cls, scene: Scene, K: np.ndarray, size_hw: tuple[int, int], cfg) -> PathRenderer:
        """The backend for a DatasetConfig (``render.path``, ``render.mitsuba_variant``)."""
        return cls(scene, K, size_hw[1], size_hw[0], cfg.render.path, cfg.render.mitsuba_variant)

    def _base(self) -> dict:
        mi = self._mi
        H, W = self.size
        K, c = self.K, self.cfg
        d = {
            "type": "scene",
            "integrator": {"type": "path", "max_depth": int(c.max_depth)},
            "sensor": {
                "type": "perspective",
                "fov_axis": "x",
                "fov": float(np.degrees(2 * np.arctan(W / (2 * K[0, 0])))),
                "principal_point_offset_x": float(-(K[0, 2] - W / 2) / W),
                "principal_point_offset_y": float(-(K[1, 2] - H / 2) / H),
                "near_clip": 1e-3,
                "far_clip": 1e5,
                "film": {"type": "hdrfilm", "width": W, "height": H, "rfilter": {"type": "box"}, "pixel_format": "rgb"},
                "sampler": {"type": "independent", "sample_count": int(c.spp)},
            },
            **self._static,
        }
        for key, lt in self._area.items():
            d[key] = {
                "type": "rectangle",
                "to_world": mi.ScalarTransform4f(_rect_to_world(lt.position, lt.direction, lt.size).tolist()),
                "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}},
            }
        if self._outdoor:
            d["sun"] = {
                "type": "directional",
                "direction": [0.0, 0.0, -1.0],
                "irradiance": {"type": "rgb", "value": 1.0},
            }
            d["sky"] = {"type": "constant", "radiance": {"type": "rgb", "value": 1.0}}
        return d

    def _textured(self, name, vertices, faces, uv, texture):
        mi, dr = self._mi, self._dr
        bsdf = mi.load_dict(
            {
                "type": "diffuse",
                "reflectance": {
                    "type": "bitmap",
                    "bitmap": mi.Bitmap(np.ascontiguousarray(texture)),
                    "raw": False,
                    "filter_type": "bilinear",
                    "wrap_mode": "repeat",
                },
            }
        )
        props = mi.Properties()
        props["bsdf"] = bsdf
        # pyrender (glTF) puts v = 0 at the texture's first row, mitsuba at its last: flip v
        return mi_mesh(mi, dr, name, vertices, faces, props, uv=np.stack([uv[:, 0], 1.0 - uv[:, 1]], 1))

    def set_dynamic(self, objects) -> None:
        """Use the mitsuba scene holding these moving objects (built once, kept in a small cache)."""
        objects = list(objects)
        key = tuple(id(o) for o in objects)
        if key not in self._cache:
            d = self._base()
            keys = []
            for o in objects:
                k = f"occ{o.instance_id}"
                d[k] = self._textured(k, o.mesh_at(0.0).vertices, o.mesh.faces, o.mesh.uv, o.mesh.texture)
                keys.append(k)
            sc = self._mi.load_dict(d)
            if len(self._cache) >= self.CACHE:
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = (sc, self._mi.traverse(sc), keys, objects)
        self._mi_scene, self._params, self._dyn_keys, self._objects = self._cache[key]
        self.set_lighting(self._lighting)

    def set_lighting(self, lt: lighting.SequenceLighting) -> None:
        """Emitters for a sequence's time of day and lamp state."""
        self._lighting = lt
        p, c = self._params, self.cfg
        tod = lt.time_of_day
        if self._outdoor:
            sun = lighting.daylight_colour(tod) * c.sun_intensity * (0.3 + 0.7 * lighting.sun_height(tod))
            p["sun.irradiance.value"] = sun.tolist()
            p["sun.to_world"] = self._mi.ScalarTransform4f(
                geo.look_at(np.zeros(3), lighting.sun_direction(tod), up=(1.0, 0.0, 0.0)).tolist()
            )
            p["sky.radiance.value"] = (lighting.sky_colour(self.scene.sky_color, tod) * c.sky_intensity).tolist()
        window = lighting.sky_colour((0.8, 0.9, 1.0), tod) * c.window_intensity * lighting.sun_height(tod)
        for key, a in self._area.items():
            val = (
                [c.lamp_intensity * lt.lamp_factor * v for v in (1.0, 0.92, 0.8)]
                if a.kind == "lamp"
                else window.tolist()
            )
            p[f"{key}.emitter.radiance.value"] = val
        p.update()

    def _place(self, T_wc: np.ndarray, t: float) -> None:
        mi, dr, p = self._mi, self._dr, self._params
        p["sensor.to_world"] = mi.ScalarTransform4f(geo.opencv_to_mitsuba(geo.check_pose(T_wc, 1e-4, "T_wc")).tolist())
        for key, o in zip(self._dyn_keys, self._objects):
            p[f"{key}.vertex_positions"] = flat_positions(mi, dr, o.mesh_at(t).vertices)
        p.update()

    def render(self, T_wc: np.ndarray, t: float = 0.0, spp: int | None = None, seed: int = 0) -> np.ndarray:
        """Linear RGB radiance (H, W, 3) float32 for camera T_wc at time t; deterministic in seed."""
        self._place(T_wc, t)
        img = self._mi.render(self._mi_scene, spp=int(spp or self.cfg.spp), seed=int(seed) & 0xFFFFFFFF)
        out = np.array(img, dtype=np.float32).reshape(self.size[0], self.size[1], -1)[..., :3]
        if not np.all(np.isfinite(out)):
            raise RenderError("path tracer returned NaN/Inf radiance")
        return out

    def close(self) -> None:
        """Drop the cached mitsuba scenes."""
        self._cache.clear()

    @property
    def mitsuba_scene(self):
        """The mitsuba scene as rendered (for checks of its geometry against the caster)."""
        return self._mi_scene
