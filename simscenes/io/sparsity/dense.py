"""``dense``: every cell with a surface keeps its label."""

from __future__ import annotations

from .base import Mode


class Dense(Mode):
    name, syntax, help = "dense", "dense", "every cell with a surface keeps its exact label"

    def choose(self, ctx, grid_valid_hw):
        return grid_valid_hw.copy()
