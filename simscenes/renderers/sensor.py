"""Tonemapping to 8-bit sRGB and the camera-realism knobs (exposure, sensor noise).

Both act on linear radiance; labels are never touched.
"""

from __future__ import annotations

import numpy as np


def srgb_to_linear(rgb8: np.ndarray) -> np.ndarray:
    c = np.asarray(rgb8, dtype=np.float32) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


def linear_to_srgb8(lin: np.ndarray) -> np.ndarray:
    """Clip to [0, 1], sRGB-encode, round to uint8."""
    c = np.clip(np.asarray(lin, dtype=np.float32), 0.0, 1.0)
    s = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)
    return np.round(s * 255.0).astype(np.uint8)


def expose(lin: np.ndarray, ev: float, noise_std: float = 0.0, rng: np.random.Generator | None = None) -> np.ndarray:
    """Scale by 2**ev, then add signal-dependent noise: sigma = noise_std * sqrt(signal + 0.01)
    (shot noise with a read-noise floor), drawn from ``rng`` (deterministic per frame)."""
    out = np.asarray(lin, dtype=np.float32) * np.float32(2.0**ev)
    if noise_std > 0:
        if rng is None:
            raise ValueError("sensor noise needs a random generator")
        sigma = noise_std * np.sqrt(np.maximum(out, 0.0) + 0.01)
        out = out + (rng.standard_normal(out.shape) * sigma).astype(np.float32)
    return out
