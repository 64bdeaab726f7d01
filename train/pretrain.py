"""``simscenes pretrain``: the FCN's encoder trained jointly on many procedural scenes, one light
coordinate/depth head per scene, with the paper's L3D + LD losses (the pose terms need no
pretraining: the per-scene heads learn them later, on buffered features).

The scenes are indoor and outdoor builds of the shipped scene configs with seeds from
``seed_base`` on (disjoint from every shipped config and sweep, whose seeds are below 1000),
texture styles and lighting varied per scene. Their datasets are generated into ``OUT/scenes/``
(resumable like any ``generate``); the run checkpoints to ``OUT/checkpoint.pt`` and resumes
exactly (the batch and augmentation of step s depend only on (seed, s)); at the end it writes
``OUT/encoder.pt`` and its record ``OUT/encoder.json`` (``simscenes_train/encoder.py``).
"""

from __future__ import annotations

import math
import time
from contextlib import ExitStack
from pathlib import Path
from typing import Literal

import numpy as np
import torch
from pydantic import Field
from tqdm import tqdm

from simscenes.config import Strict, apply_overrides, load_config, parse_config, read_yaml
from simscenes.errors import TrainingError
from simscenes.generate import generate
from simscenes.hashing import digest
from simscenes.io import files
from simscenes.resources import config_label, config_path

from .data import FrameSource, collate, colour_jitter_draw, lighting_draw, photometric, rotate_sample, scene_mean
from .distributed import resolve_device
from .encoder import save_encoder
from .network import Head, RelocNet, encoder_state
from .terms import TERMS, Maps
from .trainer import load_checkpoint, lr_schedule, run_steps, save_checkpoint

STYLES = ("rich", "rich", "repeated", "plain")  # texture styles, cycled over the scenes


class SceneUniverse(Strict):
    indoor: int = Field(8, ge=0)
    outdoor: int = Field(4, ge=0)
    seed_base: int = Field(1_000_000, ge=1000)  # shipped configs and sweeps use seeds < 1000
    sequences: int = Field(2, ge=1)
    frames: int = Field(40, ge=2)
    width: int = Field(160, ge=16)
    height: int = Field(120, ge=16)


class PretrainConfig(Strict):
    seed: int = Field(0, ge=0)
    scenes: SceneUniverse = SceneUniverse()
    width: int = Field(16, ge=4, le=512)
    norm: Literal["none", "batch", "group"] = "batch"
    steps: int = Field(4000, ge=1)
    image_height: int = Field(120, ge=8)
    scenes_per_batch: int = Field(4, ge=1)
    frames_per_scene: int = Field(4, ge=1)
    lr: float = Field(1e-3, gt=0)
    rotation_deg: float = Field(10.0, ge=0.0, le=180.0)
    colour_jitter: float = Field(0.2, ge=0.0, le=1.0)
    # a global lighting change per sampled frame, as training's ``lighting_gain`` (pixel gain
    # exp(U(-x, x)); 0: none, as the shipped encoder was pretrained)
    lighting_gain: float = Field(0.0, ge=0.0, le=1.0)
    ckpt_every: int = Field(200, ge=1)
    device: Literal["auto", "cpu", "cuda"] = "cpu"  # where it trains (a runtime field, as ckpt_every)

    def record(self) -> dict:
        """What it computes, as an encoder's record states it: every field but ``device``, the
        fields added since the shipped encoder (``ADDED``) only where they differ from the value
        that reproduces it, so older records and checkpoints keep their identity."""
        out = self.model_dump(mode="json", exclude={"device"})
        return {k: v for k, v in out.items() if ADDED.get(k, object()) != v}

    def digest(self) -> str:
        return digest({k: v for k, v in self.record().items() if k not in ("ckpt_every", "steps")})


#: fields added after the shipped encoder was pretrained, at the value that reproduces it
ADDED = {"lighting_gain": 0.0}


def load_pretrain_config(path, overrides=()) -> PretrainConfig:
    """A pretraining config file or shipped preset (``default``), with ``--set`` overrides."""
    if path is not None:
        path = config_path(path, "pretrain")
    data = read_yaml(path) if path is not None else {}
    return parse_config(PretrainConfig, apply_overrides(data, list(overrides)), config_label(path), overrides)


def universe(cfg: PretrainConfig) -> list[tuple[str, object]]:
    """(name, DatasetConfig) of every pretraining scene."""
    u, out = cfg.scenes, []
    for kind, n in (("indoor", u.indoor), ("outdoor", u.outdoor)):
        for k in range(n):
            seed = u.seed_base + len(out)
            sets = [
                f"camera.width={u.width}", f"camera.height={u.height}", f"trajectory.train.sequences={u.sequences}",
                f"trajectory.train.frames={u.frames}", "trajectory.test.sequences=1", "trajectory.test.frames=2",
                f"scene.textures.style={STYLES[k % len(STYLES)]}",
            ]  # fmt: skip
            out.append((f"{kind}-{seed}", load_config(f"scenes/{kind}", sets, seed)))
    if not out:
        raise TrainingError("pretraining needs at least one scene (scenes.indoor + scenes.outdoor >= 1)")
    return out


class PretrainNet(torch.nn.Module):
    """The FCN's encoder with one coordinate head and one depth head per scene."""

    def __init__(self, width: int, norm: str, depth_init: list[float]):
        super().__init__()
        self.net = RelocNet(width, 2.0, norm)
        c = 8 * width
        self.coords = torch.nn.ModuleList([Head(c, 3) for _ in depth_init])
        self.depth = torch.nn.ModuleList([Head(c, 1) for _ in depth_init])
        with torch.no_grad():
            for head, d in zip(self.depth, depth_init):
                head.body[-1].bias.fill_(float(math.log(math.expm1(d))))
                head.body[-1].weight.mul_(0.1)
            for head in self.coords:
                head.body[-1].weight.mul_(0.1)

    def forward(self, img_B3HW, scene: int):
        f = self.net.encode(img_B3HW)
        return self.coords[scene](f), torch.nn.functional.softplus(self.depth[scene](f)) + 1e-3


class Pretrainer:
    def __init__(self, cfg: PretrainConfig, out: str | Path, progress: bool = True, workers: int = 2):
        self.cfg, self.out, self.progress = cfg, Path(out), progress
        self._hold = ExitStack()  # the folder, held from here to the end of run()
        self._hold.enter_context(files.exclusive(self.out, "simscenes pretrain"))
        try:
            self._setup(workers)
        except BaseException:
            self._hold.close()
            raise

    def _setup(self, workers: int) -> None:
        cfg = self.cfg
        self.scenes = universe(cfg)
        self.sources = []
        for name, dcfg in self.scenes:
            root = self.out / "scenes" / name
            generate(dcfg, root, workers=workers, progress=False)
            self.sources.append(FrameSource(root, "train", cfg.image_height))
        self.samples = [{(q, i): s.load(q, i) for q, i in s.frames()} for s in self.sources]
        self.means = [scene_mean(list(s.values())) for s in self.samples]
        depth = [float(np.median(np.concatenate([x.depth[x.depth > 0] for x in s.values()]))) for s in self.samples]
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(cfg.seed)
            self.model = PretrainNet(cfg.width, cfg.norm, depth)
        self.device = torch.device(resolve_device(cfg.device))
        self.model.to(self.device)
        self.opt = torch.optim.Adam(self.model.parameters(), lr=cfg.lr)
        self.step = 0
        self.ckpt = self.out / "checkpoint.pt"
        if self.ckpt.exists():
            ck = load_checkpoint(self.ckpt)  # on the CPU: load_state_dict copies onto the device
            if ck["config_digest"] != cfg.digest():
                raise TrainingError(f"{self.ckpt} was pretrained with another config; use another --out")
            self.model.load_state_dict(ck["model"])
            self.opt.load_state_dict(ck["optim"])
            self.step = int(ck["step"])
        self.sched = lr_schedule(self.opt, cfg.lr, cfg.steps, "cosine", self.step)

    def batch(self, step: int):
        """(scene index, collated batch) pairs of step ``step``: deterministic in (seed, step)."""
        cfg = self.cfg
        rng = np.random.default_rng([cfg.seed, step])
        picks = rng.permutation(len(self.scenes))[: cfg.scenes_per_batch]
        out = []
        for k in picks:
            keys = list(self.samples[k])
            rows = []
            for j in rng.choice(len(keys), size=min(cfg.frames_per_scene, len(keys)), replace=False):
                s = self.samples[k][keys[j]]
                if cfg.rotation_deg > 0:
                    s = rotate_sample(s, rng.uniform(-cfg.rotation_deg, cfg.rotation_deg))
                jitter = colour_jitter_draw(rng, cfg.colour_jitter)
                light = lighting_draw(rng, cfg.lighting_gain)  # drawn last: older runs' draws stay
                rows.append(photometric(s, light, jitter))
            out.append((int(k), collate(rows)))
        return out

    def losses(self, step: int):
        terms = []
        for k, b in self.batch(step):
            c, d = self.model(b["image"].to(self.device), k)
            mean = torch.tensor(self.means[k], dtype=torch.float32, device=self.device)
            gt = b["coords"].to(self.device) - mean[None, :, None, None]
            maps = Maps(c, d, None, gt, b["depth"].to(self.device))  # no weights head: the label terms alone
            (s3, n3), (sd, nd) = TERMS["l3d"].parts(maps), TERMS["ld"].parts(maps)
            terms.append((s3 / n3.clamp(min=1), sd / nd.clamp(min=1)))
        l3d = torch.stack([t[0] for t in terms]).mean()
        ld = torch.stack([t[1] for t in terms]).mean()
        return l3d + ld, l3d, ld

    def step_once(self, step: int) -> dict:
        """One optimiser step on the batch of ``step`` (the same step loop as training's)."""
        total, l3d, ld = self.losses(step)
        if not torch.isfinite(total):
            raise TrainingError(f"pretraining step {step}: loss is {total.item()} (not finite)")
        self.opt.zero_grad(set_to_none=True)
        total.backward()
        self.opt.step()
        self.sched.step()
        self.step += 1
        return {"total": total, "l3d": l3d, "ld": ld}

    def save(self) -> None:
        save_checkpoint(self.ckpt, self.model, self.opt, self.step, self.cfg, scene_mean=[0.0, 0.0, 0.0])

    def run(self, stop_after: int | None = None) -> Path | None:
        """Pretrain to ``steps`` and write the encoder (``stop_after``: stop sooner, for tests of
        resume; then nothing is written but the checkpoint); the folder is released at the end."""
        try:
            return self._run(stop_after)
        finally:
            self._hold.close()

    def _run(self, stop_after: int | None) -> Path | None:
        self.out.mkdir(parents=True, exist_ok=True)
        end = self.cfg.steps if stop_after is None else min(self.cfg.steps, self.step + stop_after)
        t0, started = time.perf_counter(), self.step
        f, log = files.resume_csv(self.out / "losses.csv", ["step", "total", "l3d", "ld", "seconds"], self.step)
        with f:
            bar = tqdm(total=self.cfg.steps, initial=self.step, desc="pretrain", disable=not self.progress)
            self.model.train()
            run_steps(self, range(self.step, end), self.step_once, end, self.cfg.ckpt_every, log, f, bar)
            bar.close()
        if self.step < self.cfg.steps:
            return None
        meta = {
            "pretrain_config": self.cfg.record(),  # what it computed
            "scenes": [name for name, _ in self.scenes],
            "steps": self.step,
            "seconds_this_run": round(time.perf_counter() - t0, 1),
            "steps_this_run": self.step - started,
        }
        state = {k: v.cpu() for k, v in encoder_state(self.model.net).items()}
        return save_encoder(self.out / "encoder.pt", state, self.cfg.width, self.cfg.norm, meta)
