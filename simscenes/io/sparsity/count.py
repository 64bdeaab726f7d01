"""``count:N``: N cells per frame, drawn per frame."""

from __future__ import annotations

from ...errors import ConfigError
from .base import Mode, positive_int_arg, random_cells


class Count(Mode):
    name, syntax, help = "count", "count:N", "N cells per frame, drawn per frame (fixed by seed and frame)"

    def parse(self, arg, spec):
        return positive_int_arg(arg, spec, self.name)

    def choose(self, ctx, grid_valid_hw):
        if ctx.value > grid_valid_hw.size:
            raise ConfigError(
                f"sparsity count:{ctx.value} exceeds the {grid_valid_hw.size} cells of the stride-{ctx.stride} grid"
            )
        return random_cells(grid_valid_hw, int(ctx.value), ctx.rng)
