"""Named random streams: every seeded draw in planning and rendering takes its generator here.

A stream is ``numpy.random.default_rng([seed, STREAM, *keys])``; the numbers are part of the
dataset definition (changing one changes every dataset), so they are fixed here once.
"""

from __future__ import annotations

import zlib

import numpy as np

SCENE = 1  # procedural scene builders
TRAIN_PLANS = 2  # training trajectories, key: plan index
TEST_PLANS = 3  # test trajectories, key: test sequence index
OCCLUDERS = 4  # occluders of a sequence, key: sequence index
LIGHTING = 5  # lamp state and exposure of a sequence, key: sequence index
SENSOR = 6  # sensor noise of a frame, keys: name_key(split/seq), frame index


def rng(seed: int, stream: int, *keys: int) -> np.random.Generator:
    """The generator of ``stream`` for ``seed`` and integer ``keys``."""
    return np.random.default_rng([seed, stream, *keys])


def name_key(text: str) -> int:
    """A stable integer key for a name (crc32), for streams keyed by e.g. ``split/seq``."""
    return zlib.crc32(text.encode())
