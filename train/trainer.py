"""Training loop: K x N batches, all loss terms, atomic checkpoints, exact resume.

The batch and the augmentation of step s depend only on (seed, s), and the model is
initialised from the seed, so a run killed and resumed from its last checkpoint computes the
same losses as an uninterrupted run (CPU; float tolerance). Per-step losses go to
``RUN/losses.csv``; the checkpoint is ``RUN/checkpoint.pt`` (written to a temp name, renamed).
"""

from __future__ import annotations

import csv
import json
import math
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from simscenes.errors import TrainingError
from simscenes.io import files

from . import losses as L
from .config import TrainConfig
from .data import FrameSource, SequenceSampler, collate, colour_jitter, rotate_sample, scene_mean
from .network import RelocNet

TERMS = ("l3d", "ld", "pose", "along", "across")


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise TrainingError("device 'cuda' requested but no GPU is available")
    return torch.device(name)


def load_checkpoint(path: Path) -> dict:
    """A training checkpoint, read with ``weights_only=True``: tensors, numbers, strings, lists
    and dicts only, so a crafted file cannot run code when a shared run folder is opened."""
    if not path.is_file():
        raise TrainingError(f"no checkpoint at {path}")
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # truncated, not a torch file, or objects beyond tensors (refused, not run)
        why = str(err).strip().splitlines()[-1] if str(err).strip() else type(err).__name__
        raise TrainingError(
            f"corrupt checkpoint {path}, or one that holds objects beyond tensors, numbers, strings, lists and "
            f"dicts (refused; nothing in it was run): {why}"
        ) from None
    for key in ("model", "config", "scene_mean", "step"):
        if not isinstance(ck, dict) or key not in ck:
            raise TrainingError(f"checkpoint {path} lacks {key!r}; not a simscenes training checkpoint")
    return ck


def build_model(cfg: TrainConfig, depth_init: float) -> RelocNet:
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(cfg.seed)
        return RelocNet(cfg.width, depth_init, cfg.norm)


def forward_losses(model, batch, cfg: TrainConfig, mean: torch.Tensor, pairs, weight_pose: float):
    """All loss terms (dict of scalars) and the total for one batch on the model's device."""
    coords_off, depth, weights = model(batch["image"])
    for name, out in (("coordinates", coords_off), ("depth", depth), ("weights", weights)):
        if not torch.isfinite(out).all():
            raise TrainingError(f"network output of the {name} head is not finite (NaN/Inf)")
    gt_c = batch["coords"] - mean[None, :, None, None]
    terms = {"l3d": L.l3d(coords_off, gt_c), "ld": L.ld(depth, batch["depth"])}
    if terms["l3d"] is None and terms["ld"] is None:
        raise TrainingError(
            "a batch has no labelled cell at all (labels missing everywhere); "
            "use a denser sparsity spec or another label policy"
        )
    zero = coords_off.new_zeros(())
    terms = {k: (v if v is not None else zero) for k, v in terms.items()}
    need_pose = any(getattr(cfg.losses, k) > 0 for k in ("pose", "along", "across"))
    if need_pose:
        R, t = L.predicted_pose(
            coords_off + mean[None, :, None, None],
            depth,
            weights,
            batch["uv"],
            batch["K"],
            uniform=cfg.weights_head == "uniform",
        )
        R_gt, t_gt = batch["T_wc"][:, :3, :3].double(), batch["T_wc"][:, :3, 3].double()
        tr, rot = L.pose_terms(R, t, R_gt, t_gt)
        terms["pose"] = (tr + rot).mean().float()
        terms["along"] = L.relative_loss(R, t, R_gt, t_gt, pairs[0], cfg.losses.relative_reduction).float()
        terms["across"] = L.relative_loss(R, t, R_gt, t_gt, pairs[1], cfg.losses.relative_reduction).float()
    else:
        terms.update(pose=zero, along=zero, across=zero)
    total = zero
    for k in TERMS:
        w = getattr(cfg.losses, k) * (weight_pose if k in ("pose", "along", "across") else 1.0)
        if w > 0:
            total = total + w * terms[k]
    return total, terms


class Trainer:
    """Owns the data, model, optimiser and run folder of one training run."""

    def __init__(self, cfg: TrainConfig, data: str | Path, run: str | Path, progress: bool = True):
        self.cfg, self.run, self.progress = cfg, Path(run), progress
        self.device = pick_device(cfg.device)
        self.source = FrameSource(data, "train", cfg.image_height, cfg.sparsity, cfg.labels, cfg.seed)
        self.sampler = SequenceSampler(
            self.source.lengths, cfg.sequences_per_batch, cfg.frames_per_sequence, cfg.frame_step, cfg.seed
        )
        self.cache: dict = {}
        self.test_source = None
        self.pairs = L.pair_indices(cfg.sequences_per_batch, cfg.frames_per_sequence, self.device)
        self.ckpt_path = self.run / "checkpoint.pt"
        ck = load_checkpoint(self.ckpt_path) if self.ckpt_path.exists() else None
        if ck is not None:
            if ck.get("config_digest") != cfg.digest():
                raise TrainingError(
                    f"{self.ckpt_path} was trained with another config "
                    f"(digest {ck.get('config_digest')} != {cfg.digest()}); use another --out"
                )
            self.mean, self.step = np.asarray(ck["scene_mean"]), int(ck["step"])
            self.model = build_model(cfg, 1.0)
            self.model.load_state_dict(ck["model"])
        else:
            samples = [self._sample(q, i) for q, i in self.source.frames()]
            self.mean, self.step = scene_mean(samples), 0
            d = np.concatenate([s.depth[s.depth > 0] for s in samples])
            self.model = build_model(cfg, float(np.median(d)) if d.size else 2.0)
        self.model.to(self.device)
        self.ema = None
        if cfg.ema_decay > 0:  # weights (and BN statistics) averaged over ~1 / (1 - decay) steps
            self.ema = torch.optim.swa_utils.AveragedModel(
                self.model, multi_avg_fn=torch.optim.swa_utils.get_ema_multi_avg_fn(cfg.ema_decay), use_buffers=True
            )
            if ck is not None:
                self.ema.load_state_dict(ck["ema"])
        self.opt = torch.optim.Adam(
            self.model.parameters(), lr=cfg.lr, betas=cfg.betas, eps=cfg.eps, weight_decay=cfg.weight_decay
        )
        if ck is not None:
            self.opt.load_state_dict(ck["optim"])
        self.mean_t = torch.tensor(self.mean, dtype=torch.float32, device=self.device)

    def _sample(self, q, i):
        if (q, i) not in self.cache:
            self.cache[(q, i)] = self.source.load(q, i)
        return self.cache[(q, i)]

    def batch(self, step: int) -> dict:
        rng = np.random.default_rng([self.cfg.seed, step])
        samples = []
        for q, i in self.sampler.batch(step):
            s = self._sample(q, i)
            if self.cfg.rotation_deg > 0:
                s = rotate_sample(s, rng.uniform(-self.cfg.rotation_deg, self.cfg.rotation_deg))
            samples.append(colour_jitter(s, rng, self.cfg.colour_jitter))
        return {k: v.to(self.device) for k, v in collate(samples).items()}

    def _lr(self, step: int) -> float:
        if self.cfg.lr_schedule == "cosine":
            return self.cfg.lr * 0.5 * (1 + math.cos(math.pi * step / self.cfg.steps))
        return self.cfg.lr

    def _weight_pose(self, step: int) -> float:
        w = self.cfg.losses.pose_warmup_steps
        return 1.0 if w == 0 else min(1.0, step / w)

    def save(self) -> None:
        self.run.mkdir(parents=True, exist_ok=True)
        extra = {} if self.ema is None else {"ema": self.ema.state_dict(), "eval_model": self.ema.module.state_dict()}
        with files.atomic_path(self.ckpt_path) as tmp:
            torch.save(
                {
                    "model": self.model.state_dict(),
                    "optim": self.opt.state_dict(),
                    "step": self.step,
                    **extra,
                    "config": self.cfg.model_dump(mode="json"),
                    "config_digest": self.cfg.digest(),
                    "scene_mean": self.mean.tolist(),
                    "K": self.source.K.tolist(),
                    "image_height": self.cfg.image_height,
                },
                tmp,
            )

    def _open_log(self):
        path = self.run / "losses.csv"
        rows = []
        if path.exists() and self.step > 0:  # drop rows past the checkpoint (they will be redone)
            with open(path) as f:
                rows = [r for r in csv.DictReader(f) if int(r["step"]) <= self.step]
        f = open(path, "w", newline="")
        w = csv.DictWriter(f, fieldnames=["step", "total", *TERMS, "seconds"])
        w.writeheader()
        w.writerows(rows)
        return f, w

    def _evaluate(self, train_seconds: float) -> None:
        """Median pose error on the test split (weighted Kabsch), appended to eval.csv."""
        from simscenes import geometry as geo

        if self.test_source is None:
            self.test_source = FrameSource(self.source.ds.root, "test", self.cfg.image_height, seed=self.cfg.seed)
            self.test_samples = [self.test_source.load(q, i) for q, i in self.test_source.frames()]
        model = self.model if self.ema is None else self.ema.module
        model.eval()
        errs = []
        with torch.no_grad():
            for k in range(0, len(self.test_samples), 16):
                chunk = self.test_samples[k : k + 16]
                b = {n: v.to(self.device) for n, v in collate(chunk).items()}
                c, d, w = model(b["image"])
                R, t = L.predicted_pose(
                    c + self.mean_t[None, :, None, None],
                    d,
                    w,
                    b["uv"],
                    b["K"],
                    uniform=self.cfg.weights_head == "uniform",
                )
                T = geo.make_pose(R.cpu().numpy(), t.cpu().numpy())
                errs += [geo.pose_errors(Ti, s.T_wc) for Ti, s in zip(T, chunk)]
        self.model.train()
        e = np.array(errs)
        path = self.run / "eval.csv"
        new = not path.exists()
        with open(path, "a") as f:
            if new:
                f.write("step,train_seconds,median_t_m,median_r_deg\n")
            f.write(f"{self.step},{train_seconds:.1f},{np.median(e[:, 0]):.4f},{np.median(e[:, 1]):.3f}\n")

    def train(self, stop_after: int | None = None) -> Path:
        """Run until cfg.steps (or ``stop_after`` more steps, for tests of resume)."""
        self.run.mkdir(parents=True, exist_ok=True)
        (self.run / "train_config.json").write_text(json.dumps(self.cfg.model_dump(mode="json"), indent=1))
        f, log = self._open_log()
        end = self.cfg.steps if stop_after is None else min(self.cfg.steps, self.step + stop_after)
        bar = tqdm(total=end, initial=self.step, desc="train", disable=not self.progress)
        self.model.train()
        t0 = time.perf_counter()
        try:
            while self.step < end:
                batch = self.batch(self.step)
                for g in self.opt.param_groups:
                    g["lr"] = self._lr(self.step)
                total, terms = forward_losses(
                    self.model, batch, self.cfg, self.mean_t, self.pairs, self._weight_pose(self.step)
                )
                for k, v in [("total", total), *terms.items()]:
                    if not torch.isfinite(v):
                        raise TrainingError(f"step {self.step}: loss term {k!r} is {v.item()} (not finite)")
                self.opt.zero_grad(set_to_none=True)
                total.backward()
                self.opt.step()
                if self.ema is not None:
                    self.ema.update_parameters(self.model)
                self.step += 1
                log.writerow(
                    {
                        "step": self.step,
                        "total": f"{total.item():.6g}",
                        **{k: f"{v.item():.6g}" for k, v in terms.items()},
                        "seconds": f"{time.perf_counter() - t0:.3f}",
                    }
                )
                if self.step % self.cfg.log_every == 0:
                    bar.set_postfix({k: f"{v.item():.3f}" for k, v in terms.items()})
                    f.flush()
                if self.cfg.eval_every and self.step % self.cfg.eval_every == 0:
                    self._evaluate(time.perf_counter() - t0)
                if self.step % self.cfg.ckpt_every == 0 or self.step == end:
                    f.flush()
                    self.save()
                bar.update(1)
        finally:
            f.close()
            bar.close()
        return self.ckpt_path
