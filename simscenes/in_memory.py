"""Frames with exact labels in memory, at any poses, without writing a dataset.

>>> scene = simscenes.build_scene("configs/scenes/tiny.yaml")     # built once, reused
>>> frames = simscenes.render(scene, T_wc_N44, K, (H, W))          # list[Frame], nothing written

``build_scene`` takes a config (``DatasetConfig``, a YAML path or a dict of overrides of the
defaults) and plans it as ``generate`` would; ``render`` renders frames at the poses given,
with the same renderers and the same label code as a generated dataset, so a frame rendered
here equals the dataset's frame at that pose (tested). Renderers are created per (renderer,
K, size) on first use and kept in the scene. Moving occluders are planned against a camera
path, so frames here show the static scene (use ``generate`` for occluded sequences). Its speed
is measured by ``benchmarks/memory.py`` (docs/results/rendering.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import geometry as geo
from .config import DatasetConfig, load_config, parse_config
from .errors import GeometryError
from .io.dataset import Frame
from .planning import SequencePlan, camera_K, plan
from .renderers import FrameRenderer
from .renderers.lighting import SequenceLighting


class KnownScene:
    """A planned scene and its renderers; the ``scene`` argument of ``simscenes.render``."""

    def __init__(self, cfg: DatasetConfig):
        self.cfg = cfg
        self.scene, self.K, self.plans = plan(cfg)
        self.size = (cfg.camera.height, cfg.camera.width)
        self._renderers: dict = {}

    def renderer(self, renderer: str, K: np.ndarray, size_hw: tuple[int, int], rgb: bool = True) -> FrameRenderer:
        """The frame renderer for this camera (built on first use, then kept); ``rgb=False``:
        labels only."""
        key = (renderer, np.asarray(K, dtype=np.float64).tobytes(), tuple(size_hw), rgb)
        if key not in self._renderers:
            self._renderers[key] = FrameRenderer(self.scene, K, self.cfg, renderer=renderer, size_hw=size_hw, rgb=rgb)
        return self._renderers[key]

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def __enter__(self) -> KnownScene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def build_scene(config: DatasetConfig | str | Path | dict | None = None) -> KnownScene:
    """Plan a scene once: a ``DatasetConfig``, a YAML path, or a dict (validated; None: defaults)."""
    if isinstance(config, DatasetConfig):
        cfg = config
    elif isinstance(config, dict):
        cfg = parse_config(DatasetConfig, config, "build_scene(dict)")
    else:
        cfg = load_config(config)
    return KnownScene(cfg)


def render(
    scene: KnownScene | DatasetConfig | str | Path,
    T_wc_N44: np.ndarray,
    K: np.ndarray | None = None,
    size: tuple[int, int] | None = None,
    renderer: str = "raster",
    lighting: SequenceLighting | dict | None = None,
    t: float = 0.0,
) -> list[Frame]:
    """Frames (RGB, depth, coordinates, instances, occluder mask, T_wc, K) at camera-to-world
    poses ``T_wc_N44`` (N, 4, 4) for intrinsics K (3, 3; default: the config's camera) and image
    size (H, W) (default: the config's). ``lighting``: time of day, lamp state and exposure
    (default: noon, lamps on), a ``SequenceLighting`` or the dict ``dataset.json`` stores per
    sequence (``ds.meta["splits"][split][seq]["lighting"]``); ``t``: scene time in seconds.
    Labels are dense (every pixel with a surface); ``Frame.depth`` equals ``Frame.observed_depth``."""
    ks = scene if isinstance(scene, KnownScene) else build_scene(scene)
    T_N44 = np.asarray(T_wc_N44, dtype=np.float64).reshape(-1, 4, 4)
    K = camera_K(ks.cfg) if K is None else np.asarray(K, dtype=np.float64)
    size = ks.size if size is None else (int(size[0]), int(size[1]))
    if K.shape != (3, 3) or not (K[0, 0] > 0 and K[1, 1] > 0 and np.allclose(K[2], [0, 0, 1])):
        raise GeometryError(f"K must be a pinhole 3x3 intrinsics matrix, got {K.tolist()}")
    for i, T in enumerate(T_N44):
        geo.check_pose(T, 1e-6, f"T_wc_N44[{i}]")
    fr = ks.renderer(renderer, K, size)
    light = SequenceLighting(0.5) if lighting is None else SequenceLighting.coerce(lighting)
    sp = SequencePlan(
        "memory", "memory", T_N44, np.full(len(T_N44), float(t)), light.time_of_day, -1, list(ks.scene.dynamic), light
    )
    fr.use_sequence(sp, reload=True)
    out = []
    for i in range(len(T_N44)):
        rgb, gt = fr.render(sp, i)
        out.append(
            Frame(
                rgb,
                gt.depth,
                gt.coords,
                gt.instance,
                T_N44[i].copy(),
                K.copy(),
                gt.depth > 0,
                gt.depth,
                gt.coords,
                object=gt.object,
            )
        )
    return out
