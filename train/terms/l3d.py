"""L3D (paper eq. 1): mean Euclidean distance between predicted and GT world coordinates."""

from __future__ import annotations

from .. import losses as L
from .base import Term


class L3D(Term):
    name, kind, help = "l3d", "labels", "mean L2 distance of predicted to GT world coordinates over labelled cells"

    def parts(self, m):
        return L.l3d_parts(m.coords_off, m.gt_coords_off)
