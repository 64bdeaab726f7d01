"""GT sparsity, by mode: each mode is one file here (its parser, the cells it keeps, its labels
and any state it keeps across frames) and one entry in ``MODES``; the CLI help and the docs
table (``python -m simscenes.io.sparsity``) are made from this registry.

A spec is ``MODE`` or ``MODE:ARG`` (``dense``, ``count:15``, ``tracks:orb:3``, ``sfm:0.01``),
applied when loading, deterministic in (seed, split, sequence, frame).
"""

from __future__ import annotations

import numpy as np

from ... import geometry as geo
from ...errors import ConfigError
from .base import FrameContext, Mode, Sparsity, frame_rng
from .count import Count
from .dense import Dense
from .fraction import Fraction
from .keypoints import Keypoints
from .sfm import Sfm
from .sfm_exact import SfmExact
from .stride import Stride
from .tracks import Tracks

MODES: dict[str, Mode] = {
    m.name: m for m in (Dense(), Fraction(), Count(), Stride(), Keypoints(), Tracks(), Sfm(), SfmExact())
}


def spec_help() -> str:
    """One line naming every spec (the CLI's --sparsity help)."""
    return "Sparsity spec: " + ", ".join(m.syntax for m in MODES.values()) + "."


def parse_sparsity(spec: str | Sparsity) -> Sparsity:
    """Parse a sparsity spec; ``ConfigError`` names the bad part."""
    if isinstance(spec, Sparsity):
        return spec
    name, _, arg = str(spec).strip().partition(":")
    if name not in MODES:
        raise ConfigError(f"unknown sparsity mode {spec!r}; use {', '.join(m.syntax for m in MODES.values())}")
    return Sparsity(name, MODES[name].parse(arg, str(spec)))


def sparsity_mask(ctx: FrameContext, valid_HW: np.ndarray) -> np.ndarray:
    """Full-resolution bool mask of the labelled pixels (only stride-cell centres can be True)."""
    H, W = valid_HW.shape
    rows, cols = geo.label_grid_indices(H, W, ctx.stride)
    chosen = MODES[ctx.ds.sparsity.mode].choose(ctx, valid_HW[np.ix_(rows, cols)])
    mask = np.zeros((H, W), dtype=bool)
    mask[np.ix_(rows, cols)] = chosen
    return mask


def table() -> str:
    """The modes as a Markdown table (docs/FORMAT.md holds it; a test keeps the two equal)."""
    lines = ["| spec | labels |", "|---|---|"]
    return "\n".join(lines + [f"| `{m.syntax}` | {m.help} |".replace("|f", "\\|f") for m in MODES.values()])


__all__ = ["MODES", "FrameContext", "Mode", "Sparsity", "frame_rng", "parse_sparsity", "sparsity_mask", "spec_help"]
