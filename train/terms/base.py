"""What a loss term is: its name, its default weight, and how it is computed.

Two kinds: ``labels`` terms are sums over the labelled cells of each rank's frames, returned as
(sum, count) so the trainer can total them over ranks (L3D, LD); ``poses`` terms are computed
from the whole batch's poses (predicted by weighted Kabsch and GT, gathered over ranks) and are
ramped in by ``pose_warmup_steps`` (Lpose, the along- and across-sequence constraints).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass
class Maps:
    """One rank's network outputs and labels: coordinates minus the scene mean (B,3,h,w), depth
    (B,1,h,w), weights (B,1,h,w); GT coordinates minus the mean (B,3,h,w, NaN: no label) and GT
    depth (B,h,w, 0: no label)."""

    coords_off: torch.Tensor
    depth: torch.Tensor
    weights: torch.Tensor
    gt_coords_off: torch.Tensor
    gt_depth: torch.Tensor


@dataclass
class Poses:
    """The whole batch's camera-to-world poses, predicted (R (B,3,3), t (B,3)) and GT, the
    along- and across-sequence pair indices (2, P) and the relative terms' reduction."""

    R: torch.Tensor
    t: torch.Tensor
    R_gt: torch.Tensor
    t_gt: torch.Tensor
    along: torch.Tensor
    across: torch.Tensor
    reduction: str


class Term:
    """Base of the loss terms (one file each, one entry in ``TERMS``)."""

    name = "?"
    kind = "labels"  # labels | poses
    default_weight = 1.0
    help = "?"

    def parts(self, m: Maps) -> tuple[torch.Tensor, torch.Tensor]:
        """labels terms: (sum, count) over this rank's labelled cells; the term is sum / count."""
        raise NotImplementedError

    def value(self, p: Poses) -> torch.Tensor:
        """poses terms: the term on the whole batch's poses."""
        raise NotImplementedError
