"""``scr-paper``: our implementation of the paper's network (every preset, encoder regime and
estimator). ``fit`` trains it (``trainer.py``) on the training view; ``localize`` predicts the
three maps of each query once and runs every asked estimator on them (``estimators.py``), one
poses file each, and leaves the weight maps for the evaluator's weight-head diagnostics.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from simscenes.bench.judge import WEIGHTS_FILE, save_weights
from simscenes.bench.methods.base import CellSpec, Method
from simscenes.bench.poses import write_poses
from simscenes.errors import ConfigError
from simscenes.io import files

from .config import TrainConfig
from .data import InputGrid
from .estimators import ESTIMATORS
from .localize import Localizer


class ScrPaper(Method):
    name = "scr-paper"
    uses_labels, uses_variants = True, True
    default = True  # the method the shipped sweeps study
    estimator_choices = tuple(ESTIMATORS)

    @classmethod
    def from_cell(cls, cell: CellSpec) -> ScrPaper:
        return cls(TrainConfig.parse(cell.train, cell.where), cell.estimators, cell.cpus)

    @classmethod
    def row_names(cls, name: str, variant_estimators: tuple[str, ...]) -> list[str]:
        return list(variant_estimators)

    @classmethod
    def cell_folder(cls, name: str, seed: int) -> str:
        return f"seed{seed}"  # the folders its cells had before sweeps ran other methods

    def wants_gpu(self, have_gpus: int) -> bool:
        return bool(self.gpus) or (self.cfg.device == "auto" and have_gpus > 0)

    def __init__(self, cfg: TrainConfig, estimators=("kabsch-weighted",), cpus: int = 1, device: str | None = None):
        bad = [e for e in estimators if e not in ESTIMATORS]
        if bad:
            raise ConfigError(f"unknown estimators {bad}; choose from {sorted(ESTIMATORS)}")
        # a method sees no test data while it fits: no test-split learning curve (a runtime field)
        self.cfg = cfg.model_copy(update={"eval_every": 0})
        self.estimators, self.cpus = tuple(estimators), cpus
        self.gpus = 1 if cfg.device == "cuda" else 0
        self.device = device or cfg.device  # "auto": a GPU when there is one

    def identity(self) -> dict:
        return self.cfg.result_fields(with_steps=True)

    def fit(self, train_view: Path, run: Path, seed: int) -> None:
        from .trainer import Trainer

        if (run / "done").is_file():
            return
        Trainer(self.cfg, train_view, run, progress=False).train()
        files.atomic_write_text(run / "done", "ok\n")

    def localize(self, queries, run: Path, out: Path, data: Path | None = None) -> dict[str, Path]:
        loc = Localizer(run, self.device)
        if not queries:
            raise ConfigError("no frames to localize")
        rows = {e: [] for e in self.estimators}
        keys, maps = [], []
        grid = None
        for q in queries:
            rgb = q.rgb()
            if grid is None:
                grid = InputGrid.of(*rgb.shape[:2], loc.cfg.image_height)
            t0 = time.perf_counter()
            img = torch.from_numpy(grid.image(rgb))[None]
            c, d, w = loc.predict({"image": img})
            net_ms = 1000 * (time.perf_counter() - t0)
            c, d, w = (
                c[0].cpu().numpy().astype(np.float64),
                d[0, 0].cpu().numpy().astype(np.float64),
                w[0, 0].cpu().numpy(),
            )
            uv, K = grid.uv.astype(np.float64), grid.K(q.K)
            for e in self.estimators:
                t1 = time.perf_counter()
                T = ESTIMATORS[e](c, d, w, uv, K)
                if T is not None and not np.all(np.isfinite(T)):
                    T = None  # a solver that returns NaN failed: the frame counts as not localized
                rows[e].append((q.key, T, net_ms + 1000 * (time.perf_counter() - t1)))
            keys.append(q.key)
            maps.append(w)
        out.mkdir(parents=True, exist_ok=True)
        save_weights(out / WEIGHTS_FILE, keys, np.stack(maps), grid.rows, grid.cols)
        return {e: write_poses(out / "poses" / f"{e}.txt", r) for e, r in rows.items()}
