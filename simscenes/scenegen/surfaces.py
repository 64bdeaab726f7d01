"""Surface textures of config version 2: detail at the scale of a network's cell, and a
controlled ``repetition`` (0: every tile, brick, plank and stain drawn on its own; 1: each
surface an exact tiling; in between, that share of the elements and of the detail follows a
lattice of ``PERIOD_ELEMENTS`` elements or ``PERIOD_M`` metres).

Element choices come from seeded draws per element, never from a modular hash of its row and
column, so no lattice appears unless ``repetition`` asks for one. Version 1's textures
(``textures.py``) are kept as they were: old configs keep their look and digests.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..errors import ConfigError
from .textures import colour, glass, mix, posters, stripes

KINDS = (
    "noise",
    "bricks",
    "wood",
    "tiles",
    "posters",
    "asphalt",
    "glass",
    "plaster",
    "stripes",
    "flat",
    "books",
    "picture",
    "fabric",
    "metal",
    "print",
)
PERIOD_ELEMENTS = 4  # a repeating surface's lattice, in tiles, bricks or planks along each axis
PERIOD_M = 1.0  # a repeating surface's period of continuous detail (noise, stains), metres


def metric_noise(rng, h: int, w: int, px_per_m: float, scales_m=(1.0, 0.4, 0.15, 0.06), amps=(1, 0.8, 0.6, 0.4)):
    """Value noise in [-1, 1] (roughly) with features at the given sizes in metres, (h, w) float32."""
    out = np.zeros((h, w), np.float32)
    for s, a in zip(scales_m, amps):
        step = max(1.0, s * px_per_m)
        gh, gw = int(np.ceil(h / step)) + 2, int(np.ceil(w / step)) + 2
        grid = rng.random((gh, gw), dtype=np.float32) * 2 - 1
        big = cv2.resize(grid, (int(gw * step), int(gh * step)), interpolation=cv2.INTER_CUBIC)
        out += a * big[:h, :w]
    return out / sum(amps)


def _periodic(make, rng, h: int, w: int, period_px: int):
    """``make(rng, ph, pw)`` drawn once on a period and tiled over (h, w): an exact tiling."""
    p = max(2, int(period_px))
    tile = make(rng, p, p)
    reps = (int(np.ceil(h / p)), int(np.ceil(w / p))) + (1,) * (tile.ndim - 2)
    return np.tile(tile, reps)[:h, :w]


def _detail(rng, h, w, ppm, rep, **kw):
    """Continuous detail with ``rep`` of its energy from a tiling of period ``PERIOD_M``."""
    unique = metric_noise(rng, h, w, ppm, **kw)
    tiled = _periodic(lambda r, a, b: metric_noise(r, a, b, ppm, **kw), rng, h, w, PERIOD_M * ppm)
    return (1 - rep) * unique + rep * tiled


def _element_params(rng, rows: int, cols: int, rep: float, draw):
    """Per-element parameters ``draw(rng, shape)``: each element takes, with probability ``rep``,
    the value of its place in a ``PERIOD_ELEMENTS`` lattice, else its own draw."""
    own = draw(rng, (rows, cols))  # every draw is made at any rep: a rep sweep changes only the choice
    lattice = draw(rng, (PERIOD_ELEMENTS, PERIOD_ELEMENTS))
    r, c = np.arange(rows)[:, None] % PERIOD_ELEMENTS, np.arange(cols)[None, :] % PERIOD_ELEMENTS
    follow = rng.random((rows, cols)) < rep
    if own.ndim == 3:
        follow = follow[..., None]
    return np.where(follow, lattice[r, c], own)


def _stains(rng, h, w, ppm, rep, coverage=0.6, strength=0.18):
    """Irregular darker and lighter patches 10-60 cm across (scuffs, damp, fading) over about
    ``coverage`` / 3 of the surface: a multiplier around 1."""
    n = _detail(rng, h, w, ppm, rep, scales_m=(0.5, 0.2, 0.08), amps=(1, 0.7, 0.3))
    edge = np.clip((np.abs(n) - 0.45 + 0.15 * coverage) * 6.0, 0.0, 1.0)
    return 1.0 + strength * np.sign(n) * edge


def _grid(h, w, eh: int, ew: int, stagger: float = 0.0):
    """Element row/column ids on a running-bond grid and the in-element pixel offsets."""
    rows = np.arange(h)[:, None] // eh
    shift = ((rows * stagger) % 1.0 * ew).astype(int)
    x = np.arange(w)[None, :] + shift
    cols = x // ew
    return rows, cols, np.arange(h)[:, None] % eh, x % ew


def _tiles(rng, h, w, ppm, rep):
    t = max(4, int(rng.uniform(0.2, 0.45) * ppm))
    rows, cols, oy, ox = _grid(h, w, t, t)
    palette = np.stack([colour(rng, (0.05, 0.6), (0.45, 0.95)) for _ in range(int(rng.integers(2, 6)))])
    nr, nc = int(rows.max()) + 1, int(cols.max()) + 1
    pick = _element_params(rng, nr, nc, rep, lambda r, s: r.integers(0, len(palette), s))
    tint = _element_params(rng, nr, nc, rep, lambda r, s: r.uniform(0.75, 1.2, (*s, 3)).astype(np.float32))
    base = palette[pick[rows, cols]] * tint[rows, cols]
    grout_px = max(1, t // 12)
    grout = (oy < grout_px) | (ox < grout_px)
    dirt = palette.mean(0) * (0.8 + 0.1 * _detail(rng, h, w, ppm, rep, scales_m=(0.5, 0.1)))[..., None]
    img = np.where(grout[..., None], dirt, base)
    img = (
        img * (1 + 0.08 * _detail(rng, h, w, ppm, rep))[..., None] * _stains(rng, h, w, ppm, rep, 0.3, 0.12)[..., None]
    )
    return _marks(rng, np.ascontiguousarray(img, dtype=np.float32), ppm, 2.0 * (1 - rep))


def _bricks(rng, h, w, ppm, rep):
    bh, bw = max(3, int(0.075 * ppm)), max(6, int(0.22 * ppm))
    rows, cols, oy, ox = _grid(h, w, bh, bw, stagger=0.5)
    palette = np.stack([colour(rng, (0.35, 0.8), (0.3, 0.75)) for _ in range(int(rng.integers(3, 7)))])
    nr, nc = int(rows.max()) + 1, int(cols.max()) + 1
    pick = _element_params(rng, nr, nc, rep, lambda r, s: r.integers(0, len(palette), s))
    tone = _element_params(rng, nr, nc, rep, lambda r, s: r.uniform(0.6, 1.25, s).astype(np.float32))
    base = palette[pick[rows, cols]] * tone[rows, cols][..., None]
    mortar = (oy < 1) | (ox < 1)
    img = np.where(mortar[..., None], palette.mean(0) * 1.15, base)
    patches = 1 + 0.25 * _detail(rng, h, w, ppm, rep, scales_m=(1.2, 0.5, 0.2))  # weathering visible far off
    img = img * patches[..., None] * _stains(rng, h, w, ppm, rep, 0.8, 0.25)[..., None]
    return _marks(rng, np.ascontiguousarray(img, dtype=np.float32), ppm, 2.0 * (1 - rep))


def _wood(rng, h, w, ppm, rep):
    """Planks 10-20 cm wide, 0.8-2 m long, staggered; per-plank tone and grain; knots."""
    pw, pl = max(3, int(rng.uniform(0.1, 0.2) * ppm)), max(8, int(rng.uniform(0.8, 2.0) * ppm))
    cols, rows, ox, oy = _grid(w, h, pw, pl, stagger=0.37)  # planks run along v (image rows)
    cols, rows, ox, oy = cols.T, rows.T, ox.T, oy.T
    nr, nc = int(rows.max()) + 1, int(cols.max()) + 1
    base = np.array([0.5, 0.32, 0.16], np.float32) * rng.uniform(0.6, 1.3)
    tone = _element_params(rng, nr, nc, rep, lambda r, s: r.uniform(0.75, 1.25, s).astype(np.float32))
    phase = _element_params(rng, nr, nc, rep, lambda r, s: r.uniform(0, 50, s).astype(np.float32))
    warp = _detail(rng, h, w, ppm, rep, scales_m=(0.5, 0.15), amps=(1, 0.5))
    freq = _element_params(rng, nr, nc, rep, lambda r, s: r.uniform(1.5, 5.0, s).astype(np.float32))
    grain = 0.5 + 0.5 * np.sin(2 * np.pi * (ox / max(pw, 1) * freq[rows, cols] + 4 * warp + phase[rows, cols]))
    img = mix(grain.astype(np.float32), base * 0.75, base * 1.35) * tone[rows, cols][..., None]
    seam = (ox < 1) | (oy < 1)
    img = np.where(seam[..., None], img * 0.55, img)
    knots = np.minimum(_stains(rng, h, w, ppm, rep, 0.5, 0.3), 1.0)  # dark patches only
    return img * knots[..., None]


def _marks(rng, img, ppm, per_m2: float):
    """Small unique marks: nail holes, dents and specks 1-4 cm across, darker than their surface."""
    h, w = img.shape[:2]
    for _ in range(int(min(rng.poisson(per_m2 * h * w / ppm**2), 2000))):
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        shade = tuple(float(v) for v in img[y, x] * rng.uniform(0.45, 0.8))
        axes = (max(1, int(rng.uniform(0.005, 0.02) * ppm)), max(1, int(rng.uniform(0.005, 0.02) * ppm)))
        cv2.ellipse(img, (x, y), axes, float(rng.uniform(0, 180)), 0, 360, shade, -1)
    return img


def _plaster(rng, h, w, ppm, rep):
    """Painted plaster: trowel marks, faint stains, panel seams and small marks (1-50 cm)."""
    c = colour(rng, (0.03, 0.3), (0.6, 0.95))
    n = 1 + 0.05 * _detail(rng, h, w, ppm, rep, scales_m=(0.6, 0.25, 0.1, 0.04))
    img = c[None, None] * n[..., None] * _stains(rng, h, w, ppm, rep, 0.4, 0.1)[..., None]
    seams = rng.uniform(0.9, 1.6) * ppm
    irregular = np.cumsum(rng.uniform(0.6, 1.4, int(w / seams) + 2) * seams).astype(int)
    xs = irregular if rep < 0.5 else np.arange(0, w, max(2, int(seams)))  # panel joints
    for x in xs[xs < w]:
        img[:, x : x + 1] *= 0.85
    return _marks(rng, np.ascontiguousarray(img, dtype=np.float32), ppm, 2.0 * (1 - rep))


def _noise(rng, h, w, ppm, rep):
    """Painted or laminated surfaces: two colours mixed at 5 cm-1 m, with scuffs."""
    n = 0.5 + 0.5 * _detail(rng, h, w, ppm, rep, scales_m=(0.8, 0.3, 0.1, 0.04))
    img = mix(np.clip(n, 0, 1).astype(np.float32), colour(rng), colour(rng))
    img = np.ascontiguousarray(img * _stains(rng, h, w, ppm, rep, 0.5, 0.12)[..., None], dtype=np.float32)
    return _marks(rng, img, ppm, 3.0 * (1 - rep))


def _flat(rng, h, w, ppm, rep):
    """A textureless surface: one colour and a faint 2 % unevenness at metre scale."""
    c = colour(rng, (0.0, 0.3), (0.55, 0.95))
    return c[None, None] * (1 + 0.02 * metric_noise(rng, h, w, ppm, scales_m=(1.5,), amps=(1,)))[..., None]


def _books(rng, h, w, ppm, rep):
    """Rows of book spines 2-6 cm wide, each its colour and a band or two."""
    img = np.zeros((h, w, 3), np.float32)
    x = 0
    while x < w:
        bw = max(1, int(rng.uniform(0.02, 0.06) * ppm))
        c = colour(rng, (0.2, 0.9), (0.2, 0.9))
        img[:, x : x + bw] = c
        for _ in range(int(rng.integers(0, 3))):
            y0 = int(rng.integers(0, max(1, h - 2)))
            img[y0 : y0 + max(1, h // 12), x : x + bw] = colour(rng, (0.0, 0.4), (0.7, 1.0))
        x += bw
    return img * (1 + 0.05 * metric_noise(rng, h, w, ppm, scales_m=(0.1, 0.03)))[..., None]


def _picture(rng, h, w, ppm, rep):
    """A painting: a landscape-like gradient with blobs and strokes in a border."""
    top, bottom = colour(rng, (0.3, 0.9), (0.5, 1.0)), colour(rng, (0.3, 0.9), (0.2, 0.7))
    t = np.linspace(0, 1, h, dtype=np.float32)[:, None] * np.ones((1, w), np.float32)
    img = mix(np.clip(t + 0.2 * metric_noise(rng, h, w, ppm, (0.2, 0.05)), 0, 1), top, bottom)
    img = _posters_on(rng, img, int(rng.integers(4, 12)))
    b = max(1, int(rng.uniform(0.01, 0.05) * ppm))
    frame = colour(rng, (0.0, 0.6), (0.1, 0.9))
    img[:b], img[-b:], img[:, :b], img[:, -b:] = frame, frame, frame, frame
    return img


def _posters_on(rng, img, count):
    h, w = img.shape[:2]
    for _ in range(count):
        c = tuple(float(x) for x in colour(rng, (0.4, 1.0), (0.3, 1.0)))
        x0, y0 = int(rng.integers(0, w)), int(rng.integers(0, h))
        if rng.random() < 0.5:
            cv2.circle(img, (x0, y0), int(rng.integers(1, max(2, min(h, w) // 3))), c, -1)
        else:
            cv2.line(img, (x0, y0), (int(rng.integers(0, w)), int(rng.integers(0, h))), c, int(rng.integers(1, 4)))
    return img


def _fabric(rng, h, w, ppm, rep):
    """A rug: a border, a field pattern of stripes or a medallion grid, and wear."""
    c0, c1, c2 = (colour(rng, (0.3, 0.9), (0.25, 0.8)) for _ in range(3))
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32) / ppm
    f = rng.uniform(3, 9)
    field = 0.5 + 0.5 * np.sin(2 * np.pi * f * (xx * rng.uniform(0.2, 1) + yy)) * np.cos(2 * np.pi * f * 0.5 * xx)
    img = mix(field.astype(np.float32), c0, c1)
    b = max(2, int(rng.uniform(0.06, 0.15) * ppm))
    img[:b], img[-b:], img[:, :b], img[:, -b:] = c2, c2, c2, c2
    return img * (1 + 0.12 * metric_noise(rng, h, w, ppm, (0.3, 0.08)))[..., None]


def _metal(rng, h, w, ppm, rep):
    """Painted metal (radiators, vents, switches): a light colour, faint brushed streaks."""
    c = colour(rng, (0.0, 0.25), (0.55, 0.95))
    streak = cv2.resize(rng.random((h, max(2, w // 8)), dtype=np.float32), (w, h))
    return c[None, None] * (0.92 + 0.08 * streak)[..., None]


def _print(rng, h, w, ppm, rep):
    """Printed cardboard or labels: a base colour, blocks of colour and lines of 'text'."""
    img = np.ones((h, w, 3), np.float32) * colour(rng, (0.1, 0.5), (0.5, 0.9))
    for _ in range(int(rng.integers(2, 6))):
        x0, y0 = int(rng.integers(0, w)), int(rng.integers(0, h))
        x1, y1 = x0 + int(rng.integers(2, max(3, w // 2))), y0 + int(rng.integers(2, max(3, h // 3)))
        cv2.rectangle(img, (x0, y0), (x1, y1), tuple(float(v) for v in colour(rng)), -1)
    step = max(2, int(0.015 * ppm))
    for y in range(int(rng.integers(0, step + 1)), h, 2 * step):
        if rng.random() < 0.5:
            x0 = int(rng.integers(0, max(1, w // 2)))
            img[y : y + 1, x0 : x0 + int(rng.integers(1, max(2, w - x0)))] *= 0.3
    return img


def _asphalt(rng, h, w, ppm, rep):
    g = 0.3 + 0.1 * _detail(rng, h, w, ppm, rep, scales_m=(2.0, 0.5, 0.1))
    speck = rng.random((h, w), dtype=np.float32) * 0.12
    return np.repeat((g + speck)[..., None], 3, axis=2) * _stains(rng, h, w, ppm, rep, 0.2, 0.3)[..., None]


def _poster_wall(rng, h, w, ppm, rep):
    """Version 1's posters (unique shapes), over v2 plaster."""
    return 0.5 * _plaster(rng, h, w, ppm, rep) + 0.5 * posters(rng, h, w)


_MAKE = {
    "noise": _noise,
    "bricks": _bricks,
    "wood": _wood,
    "tiles": _tiles,
    "posters": _poster_wall,
    "asphalt": _asphalt,
    "glass": lambda rng, h, w, ppm, rep: glass(rng, h, w),
    "plaster": _plaster,
    "stripes": lambda rng, h, w, ppm, rep: stripes(rng, h, w),
    "flat": _flat,
    "books": _books,
    "picture": _picture,
    "fabric": _fabric,
    "metal": _metal,
    "print": _print,
}


def surface(rng: np.random.Generator, kind: str, h: int, w: int, px_per_m: float, repetition: float) -> np.ndarray:
    """An (h, w, 3) uint8 texture of ``kind`` at ``px_per_m`` with the given repetition in [0, 1]."""
    if kind not in _MAKE:
        raise ConfigError(f"unknown surface kind {kind!r}; choose from {KINDS}")
    h, w = max(2, int(h)), max(2, int(w))
    img = _MAKE[kind](rng, h, w, float(px_per_m), float(repetition))
    return (np.clip(img, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
