"""The two-stage fit (``stage_a_steps`` > 0; a departure from the paper's one joint objective).

Stage A fits the shared per-cell trunk (``trunk_width``) alone, on labels alone (L3D + LD), with
``stage_a_cells`` labelled cells a step drawn across the whole feature buffer (every frame and
augmentation: cells, not correlated frames, as ACE trains its head), the learning rate one-cycle
up to ``stage_a_lr``. Stage B is the joint K x N objective of the paper on whole frames from the
same buffer: the weight head learns where the fitted map can be trusted, the trunk goes on at
``stage_b_trunk_lr`` times the rate (0: frozen). Both stages are steps of one run, checkpointed
and resumed alike; the batches of each step depend on (seed, step) only.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from .terms import TERMS
from .terms.base import Maps

PCT_START = 0.04  # stage A's warm-up share of its steps (one-cycle, as the probe that fitted 6 cm a cell)


class CellBuffer:
    """Every labelled cell of a ``FeatureBuffer``: one float16 tensor of all features (E, C, h*w),
    the entries' arrays made views into it (no second copy), and the flat indices of the labelled
    cells; ``draw(step)`` is stage A's batch of that step."""

    def __init__(self, buffer, mean: np.ndarray, cells: int, seed: int):
        keys = sorted(buffer.entries)
        first = buffer.entries[keys[0]].image
        C, h, w = first.shape
        self.F = torch.empty((len(keys), C, h * w), dtype=torch.float16)
        coords = np.empty((len(keys), 3, h * w), np.float32)
        depth = np.empty((len(keys), h * w), np.float32)
        for e, k in enumerate(keys):
            s = buffer.entries[k]
            self.F[e] = torch.from_numpy(s.image.reshape(C, -1))
            s.image = self.F[e].numpy().reshape(C, h, w)  # a view: the buffer's memory is not doubled
            coords[e], depth[e] = s.coords.reshape(3, -1) - mean[:, None], s.depth.reshape(-1)
        valid = np.isfinite(coords[:, 0]) & (depth > 0)
        self.cells = np.flatnonzero(valid.reshape(-1))
        self.coords = torch.from_numpy(coords.transpose(0, 2, 1).reshape(-1, 3))
        self.depth = torch.from_numpy(depth.reshape(-1))
        self.hw, self.n, self.seed = h * w, cells, seed

    def draw(self, step: int) -> dict:
        """``n`` labelled cells drawn uniformly (with replacement) across the buffer, as a feature map
        (1, C, n, 1) with its labels (coordinates minus the scene mean (1, 3, n, 1), depth (1, n, 1))."""
        rng = np.random.default_rng([self.seed, 7, step])
        idx = torch.from_numpy(self.cells[rng.integers(len(self.cells), size=self.n)])
        X = self.F[idx // self.hw, :, idx % self.hw].float()  # (n, C)
        return {
            "cell_features": X.T[None, :, :, None].contiguous(),
            "cell_coords_off": self.coords[idx].T[None, :, :, None].contiguous(),
            "cell_depth": self.depth[idx][None, :, None],
        }


def cell_losses(model, batch: dict, cfg) -> tuple[torch.Tensor, dict]:
    """Stage A's objective on a cell batch: the label terms (L3D, LD at their weights), the pose
    terms recorded as 0."""
    coords_off, depth, weights = model.decode(batch["cell_features"])
    maps = Maps(coords_off, depth, weights, batch["cell_coords_off"], batch["cell_depth"])
    zero = coords_off.new_zeros(())
    terms, objective = {}, zero
    for name, term in TERMS.items():
        if term.kind != "labels":
            terms[name] = zero
            continue
        total, count = term.parts(maps)
        terms[name] = total / count.clamp(min=1)
        objective = objective + getattr(cfg.losses, name) * terms[name]
    return objective, {"total": objective.detach(), **terms}


def param_groups(model) -> list[dict]:
    """The trunk's trained parameters, then every other trained parameter (the weight head)."""
    trunk = [p for n, p in model.named_parameters() if n.startswith("trunk.") and p.requires_grad]
    rest = [p for n, p in model.named_parameters() if not n.startswith("trunk.") and p.requires_grad]
    return [{"params": trunk}, {"params": rest}]


def lr_factors(cfg) -> list:
    """Per-group learning-rate factors of ``cfg.lr`` by step (``LambdaLR``): stage A one-cycle on the
    trunk (the others still); stage B ``cfg.lr_schedule`` over its own steps, the trunk scaled."""
    a, b = cfg.stage_a_steps, cfg.steps - cfg.stage_a_steps
    peak = cfg.stage_a_lr / cfg.lr

    def one_cycle(s: int) -> float:
        up = max(1, int(PCT_START * a))
        if s < up:
            return peak * (0.04 + 0.96 * s / up)
        return peak * 0.5 * (1 + math.cos(math.pi * (s - up) / max(1, a - up)))

    def stage_b(s: int) -> float:
        return 0.5 * (1 + math.cos(math.pi * s / b)) if cfg.lr_schedule == "cosine" else 1.0

    trunk = lambda s: one_cycle(s) if s < a else cfg.stage_b_trunk_lr * stage_b(s - a)  # noqa: E731
    rest = lambda s: 0.0 if s < a else stage_b(s - a)  # noqa: E731
    return [trunk, rest]
