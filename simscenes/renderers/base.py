"""The one interface every RGB backend implements (labels come from ``GroundTruthCaster``)."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..scene import Scene
from .lighting import SequenceLighting


class RGBBackend(Protocol):
    """An RGB renderer of a ``Scene`` at a fixed image size and K.

    ``render`` returns (H, W, 3): 8-bit sRGB when ``linear`` is False, linear float32 radiance
    when it is True (the frame renderer then applies exposure, noise and the sRGB curve).
    """

    linear: bool
    spp: int  # samples per pixel of a plain frame (1 for a rasteriser)
    exposure_ev: float  # the backend's own exposure offset, added to the sequence's

    @classmethod
    def from_config(cls, scene: Scene, K: np.ndarray, size_hw: tuple[int, int], cfg) -> RGBBackend:
        """Build the backend for a ``DatasetConfig`` at image size (H, W) and intrinsics K."""

    def set_dynamic(self, objects) -> None:
        """Replace the moving objects (each sequence has its own occluders)."""

    def set_lighting(self, lighting: SequenceLighting) -> None:
        """Use a sequence's time of day, lamp state and exposure."""

    def render(self, T_wc: np.ndarray, t: float, spp: int, seed: int) -> np.ndarray:
        """The image for camera-to-world ``T_wc`` (OpenCV) at time ``t``, deterministic in seed."""

    def close(self) -> None:
        """Release contexts and caches."""
