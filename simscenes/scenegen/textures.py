"""Procedural, seeded, non-repeating textures (uint8 RGB images).

Kinds: noise, bricks, wood, tiles, posters, asphalt, glass, skin (occluders use their own palettes).
Every texture is a function of (kind, rng draws, size) only, so scenes are reproducible.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..errors import ConfigError

KINDS = ("noise", "bricks", "wood", "tiles", "posters", "asphalt", "glass", "plaster", "stripes")
OCCLUDER_KINDS = ("stripes",)  # never used by static-scene builders


def value_noise(rng: np.random.Generator, h: int, w: int, octaves: int = 5, base_cells: int = 4) -> np.ndarray:
    """Multi-octave value noise in [0, 1], shape (h, w), float32."""
    out = np.zeros((h, w), np.float32)
    amp, total = 1.0, 0.0
    for o in range(octaves):
        cells = base_cells * 2**o
        gh, gw = max(2, int(np.ceil(cells * h / max(h, w))) + 1), max(2, int(np.ceil(cells * w / max(h, w))) + 1)
        grid = rng.random((gh, gw), dtype=np.float32)
        out += amp * cv2.resize(grid, (w, h), interpolation=cv2.INTER_CUBIC)
        total += amp
        amp *= 0.55
    out /= total
    lo, hi = out.min(), out.max()
    return (out - lo) / max(hi - lo, 1e-6)


def colour(rng: np.random.Generator, sat=(0.2, 0.8), val=(0.35, 0.95)) -> np.ndarray:
    """A random RGB colour in [0, 1] of any hue, saturation and value in the given ranges."""
    hsv = np.uint8([[[rng.integers(0, 180), rng.uniform(*sat) * 255, rng.uniform(*val) * 255]]])
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0].astype(np.float32) / 255.0


def mix(n: np.ndarray, c0: np.ndarray, c1: np.ndarray) -> np.ndarray:
    """An (h, w, 3) image blending colour c0 (at n = 0) into c1 (at n = 1)."""
    return c0[None, None] * (1 - n[..., None]) + c1[None, None] * n[..., None]


def _noise(rng, h, w):
    return mix(value_noise(rng, h, w), colour(rng), colour(rng))


def _bricks(rng, h, w, px_per_m):
    bh, bw = max(2, int(0.075 * px_per_m)), max(4, int(0.22 * px_per_m))
    rows = np.arange(h)[:, None] // bh
    shift = (rows % 2) * (bw // 2)
    cols = (np.arange(w)[None, :] + shift) // bw
    brick_id = rows * 100003 + cols
    palette = np.stack([colour(rng, (0.4, 0.8), (0.35, 0.75)) for _ in range(8)])
    jitter = rng.random(4096, dtype=np.float32) * 0.3 + 0.85
    base = palette[brick_id % 8] * jitter[brick_id % 4096][..., None]
    mortar = ((np.arange(h)[:, None] % bh) < 1) | (((np.arange(w)[None, :] + shift) % bw) < 1)
    img = np.where(mortar[..., None], 0.8, base)
    return img * (0.8 + 0.2 * value_noise(rng, h, w)[..., None])


def _wood(rng, h, w):
    n = value_noise(rng, h, w, octaves=4)
    x = np.linspace(0, rng.uniform(6, 14), w)[None, :] + 3.0 * n
    rings = 0.5 + 0.5 * np.sin(2 * np.pi * x)
    c0 = np.array([0.45, 0.28, 0.13]) * rng.uniform(0.7, 1.2)
    return np.clip(mix(rings.astype(np.float32), c0, c0 * 1.6), 0, 1)


def _tiles(rng, h, w, px_per_m):
    t = max(4, int(rng.uniform(0.2, 0.5) * px_per_m))
    tid = (np.arange(h)[:, None] // t) * 7919 + (np.arange(w)[None, :] // t)
    palette = np.stack([colour(rng) for _ in range(5)])
    base = palette[(tid * 2654435761) % 5]
    grout = ((np.arange(h)[:, None] % t) < 1) | ((np.arange(w)[None, :] % t) < 1)
    img = np.where(grout[..., None], 0.25, base)
    return img * (0.85 + 0.15 * value_noise(rng, h, w)[..., None])


def posters(rng, h, w):
    """Noise covered with 6-15 random rectangles, discs and lines (float RGB)."""
    img = _noise(rng, h, w) * 0.6 + 0.2
    for _ in range(int(rng.integers(6, 16))):
        c = tuple(float(x) for x in colour(rng, (0.5, 1.0), (0.5, 1.0)))
        x0, y0 = int(rng.integers(0, w)), int(rng.integers(0, h))
        shape = rng.integers(0, 3)
        if shape == 0:
            cv2.rectangle(
                img,
                (x0, y0),
                (x0 + int(rng.integers(3, max(4, w // 3))), y0 + int(rng.integers(3, max(4, h // 3)))),
                c,
                -1,
            )
        elif shape == 1:
            cv2.circle(img, (x0, y0), int(rng.integers(2, max(3, min(h, w) // 4))), c, -1)
        else:
            cv2.line(img, (x0, y0), (int(rng.integers(0, w)), int(rng.integers(0, h))), c, int(rng.integers(1, 4)))
    return img


def _asphalt(rng, h, w):
    g = 0.25 + 0.2 * value_noise(rng, h, w, octaves=6, base_cells=8)
    speck = rng.random((h, w), dtype=np.float32) * 0.12
    return np.repeat((g + speck)[..., None], 3, axis=2)


def glass(rng, h, w):
    """Dark blue-grey reflections of low-frequency noise (float RGB)."""
    n = value_noise(rng, h, w, octaves=3, base_cells=2)
    return mix(n, np.array([0.10, 0.15, 0.22]), np.array([0.45, 0.55, 0.65]))


def _plaster(rng, h, w):
    c = colour(rng, (0.05, 0.35), (0.6, 0.95))
    return c[None, None] * (0.75 + 0.25 * value_noise(rng, h, w, octaves=6, base_cells=6)[..., None])


def stripes(rng, h, w):
    """Saturated diagonal stripes: occluders only, so they never resemble the map."""
    c0, c1 = colour(rng, (0.8, 1.0), (0.8, 1.0)), colour(rng, (0.8, 1.0), (0.2, 0.5))
    period = rng.uniform(6, 16)
    yy, xx = np.mgrid[0:h, 0:w]
    s = (np.sin(2 * np.pi * (xx + yy * rng.uniform(0.3, 1.5)) / period) > 0).astype(np.float32)
    return mix(s, c0, c1)


def texture(rng: np.random.Generator, kind: str, h: int, w: int, px_per_m: float = 48.0) -> np.ndarray:
    """An (h, w, 3) uint8 texture of the given kind."""
    if kind not in KINDS:
        raise ConfigError(f"unknown texture kind {kind!r}; choose from {KINDS}")
    h, w = max(2, int(h)), max(2, int(w))
    img = {
        "noise": lambda: _noise(rng, h, w),
        "bricks": lambda: _bricks(rng, h, w, px_per_m),
        "wood": lambda: _wood(rng, h, w),
        "tiles": lambda: _tiles(rng, h, w, px_per_m),
        "posters": lambda: posters(rng, h, w),
        "asphalt": lambda: _asphalt(rng, h, w),
        "glass": lambda: glass(rng, h, w),
        "plaster": lambda: _plaster(rng, h, w),
        "stripes": lambda: stripes(rng, h, w),
    }[kind]()
    return (np.clip(img, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
