"""``sfm-exact[:F]``: the cells SfM labels (``sfm[:F]``), with the exact labels: SfM's sparsity
pattern without its noise."""

from __future__ import annotations

import numpy as np

from .sfm import Sfm, sfm_labels


class SfmExact(Sfm):
    name, syntax = "sfm-exact", "sfm-exact[:F]"
    help = "the cells sfm labels, with the exact labels (SfM's pattern without its noise)"

    def labels(self, ctx, depth_HW, coords_HW3):
        has = sfm_labels(ctx)[0] > 0
        return np.where(has, depth_HW, 0.0), np.where(has[..., None], coords_HW3, np.nan)
