"""RGB backends by name: the only place that lists them."""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from .base import RGBBackend
from .path import PathRenderer
from .raster import RasterRenderer

RGB_BACKENDS: dict[str, type] = {
    "raster": RasterRenderer,
    "path": PathRenderer,
}


def make_rgb_backend(name: str, scene, K: np.ndarray, size_hw: tuple[int, int], cfg) -> RGBBackend:
    """The RGB backend ``name`` for a DatasetConfig, at image size (H, W) and intrinsics K."""
    if name not in RGB_BACKENDS:
        raise ConfigError(f"unknown renderer {name!r}; use one of {sorted(RGB_BACKENDS)}")
    return RGB_BACKENDS[name].from_config(scene, K, size_hw, cfg)
