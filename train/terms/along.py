"""The along-sequence constraints (paper Sec. III-D): relative poses of consecutive frames."""

from __future__ import annotations

from .. import losses as L
from .base import Term


class Along(Term):
    name, kind, help = "along", "poses", "relative poses of consecutive frames of a sequence against GT"

    def value(self, p):
        return L.relative_loss(p.R, p.t, p.R_gt, p.t_gt, p.along, p.reduction)
