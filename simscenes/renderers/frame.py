"""Whole frames of planned sequences: RGB (backend + sensor effects) and exact labels.

``FrameRenderer`` is built once per process (it holds the GL context / mitsuba scenes) and
renders any frame of any sequence of a plan; generation, preview and the tests all call it.
"""

from __future__ import annotations

import numpy as np

from .. import geometry as geo
from .. import streams
from .gt import GroundTruth, GroundTruthCaster
from .registry import make_rgb_backend
from .sensor import expose, linear_to_srgb8, srgb_to_linear


def shutter_samples(sp, i: int, shutter: float, n: int) -> list[tuple[np.ndarray, float]]:
    """(pose, time) of ``n`` sub-frames spread over ``shutter`` frame intervals centred on frame i
    (poses interpolated between neighbouring frames, clamped at the sequence ends)."""
    last = len(sp.poses) - 1
    out = []
    for k in range(n):
        f = float(np.clip(i + ((k + 0.5) / n - 0.5) * shutter, 0, last))
        j = min(int(np.floor(f)), max(last - 1, 0))
        a = f - j if last > 0 else 0.0
        T = geo.interpolate_pose(sp.poses[j], sp.poses[min(j + 1, last)], a)
        out.append((T, float((1 - a) * sp.timestamps[j] + a * sp.timestamps[min(j + 1, last)])))
    return out


def frame_seed(seed: int, split: str, seq: str, i: int, k: int = 0) -> int:
    """The render seed of sub-frame k of frame i (path tracer sampling)."""
    return streams.name_key(f"{seed}/{split}/{seq}/{i}/{k}")


class FrameRenderer:
    """RGB backend ``renderer`` (default: the config's; ``rgb=False``: none, labels only) plus
    the label caster, for camera K at image size ``size_hw`` (default: the config's camera)."""

    def __init__(
        self,
        scene,
        K: np.ndarray,
        cfg,
        renderer: str | None = None,
        size_hw: tuple[int, int] | None = None,
        rgb: bool = True,
    ):
        self.cfg, self.K = cfg, np.asarray(K, dtype=np.float64)
        self.size = tuple(size_hw) if size_hw else (cfg.camera.height, cfg.camera.width)
        name = renderer or cfg.render.renderer
        self.rgb = make_rgb_backend(name, scene, self.K, self.size, cfg) if rgb else None
        self.caster = GroundTruthCaster(scene, cfg.render.mitsuba_variant)
        self._seq = None

    def use_sequence(self, sp, reload: bool = False) -> None:
        """Load a sequence's occluders and lighting (nothing to do when it is already loaded,
        unless ``reload``: the same name with other objects or lighting)."""
        key = (sp.split, sp.name)
        if self._seq != key or reload:
            self.caster.set_dynamic(sp.occluders)
            if self.rgb is not None:
                self.rgb.set_dynamic(sp.occluders)
                self.rgb.set_lighting(sp.lighting)
            self._seq = key

    def render_rgb(self, sp, i: int, T_wc: np.ndarray | None = None) -> np.ndarray:
        """8-bit RGB of frame i of sequence ``sp`` (at pose ``T_wc`` if given: another camera of
        the same rig), with the config's sensor knobs."""
        self.use_sequence(sp)
        cfg, sens = self.cfg, self.cfg.render.sensor
        subs = [(sp.poses[i] if T_wc is None else T_wc, float(sp.timestamps[i]))]
        if sens.motion_blur > 0:
            subs = shutter_samples(sp, i, sens.motion_blur, sens.motion_blur_samples)
            if T_wc is not None:  # the same rig offset for every sub-frame
                offset = geo.invert_pose(sp.poses[i]) @ T_wc
                subs = [(T @ offset, t) for T, t in subs]
        ev = sp.lighting.exposure_ev + self.rgb.exposure_ev
        spp = max(1, self.rgb.spp // len(subs))
        imgs = [
            self.rgb.render(T, t, spp, frame_seed(cfg.seed, sp.split, sp.name, i, k)) for k, (T, t) in enumerate(subs)
        ]
        if not self.rgb.linear and len(subs) == 1 and ev == 0 and sens.noise_std == 0:
            return imgs[0]  # the plain 8-bit image, untouched
        lin = imgs if self.rgb.linear else [srgb_to_linear(x) for x in imgs]
        rng = streams.rng(cfg.seed, streams.SENSOR, streams.name_key(f"{sp.split}/{sp.name}"), i)
        return linear_to_srgb8(expose(np.mean(lin, axis=0), ev, sens.noise_std, rng))

    def render_labels(self, sp, i: int, T_wc: np.ndarray | None = None) -> GroundTruth:
        """Exact labels of frame i (at pose ``T_wc`` if given)."""
        self.use_sequence(sp)
        T = sp.poses[i] if T_wc is None else T_wc
        return self.caster.cast(self.K, T, self.size[0], self.size[1], float(sp.timestamps[i]))

    def render(self, sp, i: int) -> tuple[np.ndarray, GroundTruth]:
        """(8-bit RGB, exact labels) of frame i of sequence ``sp``."""
        return self.render_rgb(sp, i), self.render_labels(sp, i)

    def close(self) -> None:
        if self.rgb is not None:
            self.rgb.close()

    def __enter__(self) -> FrameRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
