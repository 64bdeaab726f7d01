"""``sfm[:F]``: a real pycolmap triangulation of the training frames with the known poses
(``io/sfm.py``); its points are the labels, noisy and clustered at features; ``sfm:F`` keeps at
most a share F of the cells, drawn like ``fraction:F``. The model is the mode's state (cached
on disk in the dataset folder, in memory per dataset). Test frames get no SfM labels.
"""

from __future__ import annotations

import numpy as np

from .. import sfm as reconstruction
from .base import Mode, fraction_arg, random_cells


def model(ds):
    """The dataset's SfM model (made or read once per dataset object)."""
    store = ds.sparsity_state
    if "sfm-model" not in store:
        store["sfm-model"] = reconstruction.model_for(ds)
    return store["sfm-model"]


def sfm_labels(ctx):
    """(depth, coords) of the SfM points the frame observes, z-buffered per grid cell."""
    if ctx.split != "train":
        H, W = ctx.raw.depth.shape
        return np.zeros((H, W), np.float32), np.full((H, W, 3), np.nan, np.float32)
    r = ctx.raw
    return reconstruction.frame_labels(model(ctx.ds), ctx.ds, ctx.seq, ctx.index, r.T_wc, r.K, ctx.stride)


class Sfm(Mode):
    name, syntax = "sfm", "sfm[:F]"
    help = "a pycolmap triangulation of the training frames (known poses): its points are the labels, noisy"

    def parse(self, arg, spec):
        return (
            fraction_arg(arg, spec, f"{self.name}:F keeps at most a fraction F in (0, 1] of the grid cells")
            if arg
            else None
        )

    def labels(self, ctx, depth_HW, coords_HW3):
        return sfm_labels(ctx)

    def choose(self, ctx, grid_valid_hw):
        if ctx.value is None:
            return grid_valid_hw.copy()  # the cells holding an SfM point
        return random_cells(grid_valid_hw, int(round(ctx.value * grid_valid_hw.size)), ctx.rng)

    def describe(self, ds):
        return reconstruction.describe(reconstruction.report(ds, model(ds)))
