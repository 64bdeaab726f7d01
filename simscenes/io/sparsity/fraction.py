"""``fraction:F``: a share F of the grid's cells, drawn per frame."""

from __future__ import annotations

from .base import Mode, fraction_arg, random_cells


class Fraction(Mode):
    name, syntax = "fraction", "fraction:F"
    help = "a share F in (0, 1] of the grid's cells, drawn per frame (fixed by seed and frame)"

    def parse(self, arg, spec):
        return fraction_arg(arg, spec, "fraction needs a fraction in (0, 1]")

    def choose(self, ctx, grid_valid_hw):
        return random_cells(grid_valid_hw, int(round(ctx.value * grid_valid_hw.size)), ctx.rng)
