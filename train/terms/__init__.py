"""The paper's loss terms, by name: each is one file here and one entry in ``TERMS``; its weight is
the field of the same name in ``losses:`` of a training config (``config.LossConfig`` is made
from this registry), and the trainer sums ``weight * term`` over the registry. The docs table is
``python -m simscenes_train.terms``.
"""

from __future__ import annotations

from .across import Across
from .along import Along
from .base import Maps, Poses, Term
from .l3d import L3D
from .ld import LD
from .pose import Pose

TERMS: dict[str, Term] = {t.name: t for t in (L3D(), LD(), Pose(), Along(), Across())}


def table() -> str:
    """The terms as a Markdown table (docs/ARCHITECTURE.md holds it; a test keeps the two equal)."""
    lines = ["| term | kind | default weight | what |", "|---|---|---|---|"]
    return "\n".join(lines + [f"| `{t.name}` | {t.kind} | {t.default_weight:g} | {t.help} |" for t in TERMS.values()])


__all__ = ["TERMS", "Maps", "Poses", "Term"]
