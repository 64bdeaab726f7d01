"""A trained run, loaded once: ``Localizer.predict`` gives the network's three maps of a batch
(the poses come from them through ``estimators.ESTIMATORS``, the one pose path of training's
evaluation, the ``scr-paper`` method and the ``localize`` verb)."""

from __future__ import annotations

from pathlib import Path

import torch

from .config import TrainConfig
from .distributed import resolve_device
from .trainer import build_model, load_checkpoint, network_maps


class Localizer:
    """Loads a checkpoint once; ``predict`` returns the maps (world coordinates, depth, weights)."""

    def __init__(self, run: str | Path, device: str = "auto"):
        ck = load_checkpoint(Path(run) / "checkpoint.pt")
        self.cfg = TrainConfig.parse(ck["config"], f"{run}/checkpoint.pt")
        self.device = torch.device(resolve_device(device))
        self.model = build_model(self.cfg, 1.0)
        self.model.load_state_dict(ck.get("eval_model", ck["model"]))  # the EMA weights when trained with one
        self.model.to(self.device).eval()
        self.mean = torch.tensor(ck["scene_mean"], dtype=torch.float32, device=self.device)

    @torch.no_grad()
    def predict(self, batch):
        c, d, w = network_maps(self.model, batch["image"].to(self.device), self.cfg.amp)
        return c + self.mean[None, :, None, None], d, w
