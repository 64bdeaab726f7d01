"""Lpose (paper Sec. III-C): each frame's weighted-Kabsch pose against its GT pose."""

from __future__ import annotations

from .. import losses as L
from .base import Term


class Pose(Term):
    name, kind, help = "pose", "poses", "per frame: camera-centre distance + geodesic angle of the Kabsch pose to GT"

    def value(self, p):
        tr, rot = L.pose_terms(p.R, p.t, p.R_gt, p.t_gt)
        return (tr + rot).mean()
