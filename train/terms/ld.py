"""LD (paper eq. 2): mean absolute depth error."""

from __future__ import annotations

from .. import losses as L
from .base import Term


class LD(Term):
    name, kind, help = "ld", "labels", "mean absolute error of predicted to GT z-depth over labelled cells"

    def parts(self, m):
        return L.ld_parts(m.depth, m.gt_depth)
