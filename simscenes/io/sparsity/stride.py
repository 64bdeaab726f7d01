"""``stride:S``: every S-th cell of the grid in both directions (a regular sub-grid)."""

from __future__ import annotations

import numpy as np

from ... import geometry as geo
from ...errors import ConfigError
from .base import Mode


class Stride(Mode):
    name, syntax, help = "stride", "stride:S", "every S-th cell of the grid in rows and columns"

    def parse(self, arg, spec):
        try:
            n = int(arg)
            if n < 1:
                raise ValueError
        except ValueError:
            raise ConfigError(f"sparsity {spec!r}: stride needs a positive integer") from None
        return n

    def choose(self, ctx, grid_valid_hw):
        r, c = geo.label_grid_indices(*grid_valid_hw.shape, ctx.value)
        chosen = np.zeros_like(grid_valid_hw)
        chosen[np.ix_(r, c)] = True
        return chosen & grid_valid_hw
