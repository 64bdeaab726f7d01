"""The across-sequence constraints (paper Sec. III-D): relative poses of frame i of sequence k
and frame i of sequence k + 1, far apart in space and time."""

from __future__ import annotations

from .. import losses as L
from .base import Term


class Across(Term):
    name, kind, help = "across", "poses", "relative poses of frames of different sequences against GT"

    def value(self, p):
        return L.relative_loss(p.R, p.t, p.R_gt, p.t_gt, p.across, p.reduction)
