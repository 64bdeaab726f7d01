"""What a sparsity mode is: a parser for its spec, the labels it may substitute, the grid cells it
keeps, and any state it keeps across the frames of a dataset (``ctx.state(make)``).

A spec is applied on the grid of stride-``label_stride`` cell-centre pixels
(``geometry.label_grid_indices``); label values are never changed except by a mode whose labels
are its own (``sfm``: the SfM points' values).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import ConfigError
from ...streams import name_key


@dataclass(frozen=True)
class Sparsity:
    """A parsed spec: the mode's name and its argument (None: the mode's default)."""

    mode: str
    value: float | int | str | None = None

    def __str__(self) -> str:
        return self.mode if self.value is None else f"{self.mode}:{self.value}"


@dataclass
class FrameContext:
    """One frame as a mode sees it: the dataset (and its per-mode state), the frame's keys and raw
    arrays, the spec's value, the label grid's stride and the frame's random generator."""

    ds: object
    split: str
    seq: str
    index: int
    raw: object  # io.dataset.RawFrame
    value: float | int | str | None
    stride: int
    rng: np.random.Generator

    def state(self, name: str, make):
        """The dataset's state of mode ``name``, made once by ``make(ds)`` (an SfM model, the
        training poses of the track search) and kept for every later frame."""
        store = self.ds.sparsity_state
        if name not in store:
            store[name] = make(self.ds)
        return store[name]


class Mode:
    """Base of the sparsity modes (one file each, one entry in ``MODES``)."""

    name = "?"
    syntax = "?"  # how the spec is written, e.g. "count:N"
    help = "?"  # one line, for the CLI help and the docs table

    def parse(self, arg: str, spec: str):
        """The value of ``spec`` (``arg``: what follows the first colon, "" when none)."""
        if arg:
            raise ConfigError(f"sparsity {spec!r}: {self.name} takes no argument")
        return None

    def labels(self, ctx: FrameContext, depth_HW: np.ndarray, coords_HW3: np.ndarray):
        """The label values before the mask (the policy's labels by default)."""
        return depth_HW, coords_HW3

    def choose(self, ctx: FrameContext, grid_valid_hw: np.ndarray) -> np.ndarray:
        """Which cells of the grid (h, w; True: the cell has a label to give) keep their label."""
        raise NotImplementedError

    def describe(self, ds) -> str | None:
        """What ``simscenes info`` prints about the mode's state (None: nothing)."""
        return None


def frame_rng(seed: int, split: str, seq: str, index: int) -> np.random.Generator:
    """Generator fixed by (seed, split, sequence, frame): the same labels in every run."""
    return np.random.default_rng([seed, name_key(f"{split}/{seq}"), index])


def random_cells(grid_valid_hw: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` of the valid cells (all when fewer), drawn by ``rng``."""
    idx = np.flatnonzero(grid_valid_hw)
    pick = rng.permutation(idx)[: min(n, len(idx))]
    chosen = np.zeros(grid_valid_hw.size, dtype=bool)
    chosen[pick] = True
    return chosen.reshape(grid_valid_hw.shape)


def fraction_arg(arg: str, spec: str, what: str) -> float:
    try:
        f = float(arg)
    except ValueError:
        f = -1.0
    if not 0.0 < f <= 1.0:
        raise ConfigError(f"sparsity {spec!r}: {what}")
    return f


def positive_int_arg(arg: str, spec: str, name: str) -> int:
    try:
        n = int(arg)
        if n < 1:
            raise ValueError
    except ValueError:
        raise ConfigError(f"sparsity {spec!r}: {name} needs a positive integer") from None
    return n


def cells_at(uv_N2: np.ndarray, stride: int, grid_valid_hw: np.ndarray) -> np.ndarray:
    """The valid cells that hold at least one of the points ``uv_N2`` (continuous pixels)."""
    h, w = grid_valid_hw.shape
    chosen = np.zeros_like(grid_valid_hw)
    if len(uv_N2):
        ci = np.clip(np.floor(uv_N2[:, 1]).astype(int) // stride, 0, h - 1)
        cj = np.clip(np.floor(uv_N2[:, 0]).astype(int) // stride, 0, w - 1)
        chosen[ci, cj] = True
    return chosen & grid_valid_hw
