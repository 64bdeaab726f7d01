"""``stride:S``: every S-th cell of the grid in both directions (a regular sub-grid)."""

from __future__ import annotations

import numpy as np

from ... import geometry as geo
from .base import Mode, positive_int_arg


class Stride(Mode):
    name, syntax, help = "stride", "stride:S", "every S-th cell of the grid in rows and columns"

    def parse(self, arg, spec):
        return positive_int_arg(arg, spec, self.name)

    def choose(self, ctx, grid_valid_hw):
        r, c = geo.label_grid_indices(*grid_valid_hw.shape, ctx.value)
        chosen = np.zeros_like(grid_valid_hw)
        chosen[np.ix_(r, c)] = True
        return chosen & grid_valid_hw
