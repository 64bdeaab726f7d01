"""``keypoints:DETECTOR``: the cells that hold a keypoint of the frame's RGB (ORB or FAST)."""

from __future__ import annotations

import cv2
import numpy as np

from ...errors import ConfigError
from .base import Mode, cells_at

DETECTORS = ("orb", "fast")


def keypoints(rgb: np.ndarray, detector: str, n: int = 500) -> np.ndarray:
    """Keypoint positions (N, 2) as continuous (u, v) on an RGB image."""
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    if detector == "orb":
        kps = cv2.ORB_create(nfeatures=n, edgeThreshold=8, patchSize=15).detect(gray, None)
    else:
        kps = cv2.FastFeatureDetector_create(threshold=20).detect(gray, None)
    return np.array([k.pt for k in kps], dtype=np.float64).reshape(-1, 2)


class Keypoints(Mode):
    name, syntax = "keypoints", "keypoints:orb|fast"
    help = "the cells holding a keypoint of the frame (ORB or FAST), as a feature-based labeller would"

    def parse(self, arg, spec):
        if arg not in DETECTORS:
            raise ConfigError(f"sparsity {spec!r}: keypoint detector must be one of {DETECTORS}")
        return arg

    def choose(self, ctx, grid_valid_hw):
        return cells_at(keypoints(ctx.raw.rgb, ctx.value), ctx.stride, grid_valid_hw)
