"""Localize frames with a trained run: per frame the weighted-Kabsch pose of the predicted maps."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from simscenes import geometry as geo
from simscenes.bench.poses import write_poses

from . import losses as L
from .config import TrainConfig
from .data import FrameSource, collate
from .distributed import resolve_device
from .trainer import build_model, load_checkpoint, network_maps


class Localizer:
    """Loads a checkpoint once; ``predict`` returns the maps, ``pose`` the Kabsch pose."""

    def __init__(self, run: str | Path, device: str = "auto"):
        ck = load_checkpoint(Path(run) / "checkpoint.pt")
        self.cfg = TrainConfig.model_validate(ck["config"])
        self.device = torch.device(resolve_device(device))
        self.model = build_model(self.cfg, 1.0)
        self.model.load_state_dict(ck.get("eval_model", ck["model"]))  # the EMA weights when trained with one
        self.model.to(self.device).eval()
        self.mean = torch.tensor(ck["scene_mean"], dtype=torch.float32, device=self.device)

    @torch.no_grad()
    def predict(self, batch):
        c, d, w = network_maps(self.model, batch["image"].to(self.device), self.cfg.amp)
        return c + self.mean[None, :, None, None], d, w

    @torch.no_grad()
    def pose(self, batch, uniform: bool = False) -> np.ndarray:
        c, d, w = self.predict(batch)
        R, t = L.predicted_pose(
            c,
            d,
            w,
            batch["uv"].to(self.device),
            batch["K"].to(self.device),
            uniform=uniform or self.cfg.weights_head == "uniform",
        )
        return geo.make_pose(R.cpu().numpy(), t.cpu().numpy())


def localize(run, data, split: str, out: str | Path, device: str = "auto") -> dict:
    """Write the poses file of ``split`` (``simscenes.bench.poses``: one line per frame) to ``out``; return the
    median errors against the dataset's poses."""
    loc = Localizer(run, device)
    src = FrameSource(data, split, loc.cfg.image_height, "dense", "observed", loc.cfg.seed)
    rows, errs = [], []
    for q, i in src.frames():
        s = src.load(q, i)
        t0 = time.perf_counter()
        T = loc.pose(collate([s]))[0]
        rows.append(((split, q, i), T, 1000 * (time.perf_counter() - t0)))
        errs.append(geo.pose_errors(T, s.T_wc))
    write_poses(out, rows)
    e = np.array(errs)
    return {"frames": len(e), "median_t_m": float(np.median(e[:, 0])), "median_r_deg": float(np.median(e[:, 1]))}
