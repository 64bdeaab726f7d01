"""Training loop: K x N batches, all loss terms, atomic checkpoints, exact resume.

The batch and the augmentation of step s depend only on (seed, s), and the model is
initialised from the seed, so a run killed and resumed from its last checkpoint computes the
same losses as an uninterrupted run (CPU; float tolerance). Per-step losses go to
``RUN/losses.csv``; the checkpoint is ``RUN/checkpoint.pt`` (written to a temp name, renamed).
"""

from __future__ import annotations

import errno
import io
import math
import time
from contextlib import ExitStack
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from simscenes.errors import ConfigError, TrainingError
from simscenes.io import files, gate

from . import losses as L
from .config import SCHEMA_VERSION, TrainConfig
from .data import (
    FrameSource,
    SequenceSampler,
    augment,
    collate,
    colour_jitter_draw,
    lighting_draw,
    photometric,
    scene_mean,
)
from .distributed import Group, check_split, resolve_device, wrap
from .encoder import FeatureBuffer, frozen_params, frozen_start, load_encoder
from .estimators import ESTIMATORS
from .network import RelocNet
from .terms import TERMS, Maps, Poses
from .two_stage import CellBuffer, cell_losses, lr_factors, param_groups

EVAL_FIELDS = ["step", "train_seconds", "median_t_m", "median_r_deg"]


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


def save_checkpoint(path: Path, model, opt, step: int, cfg, **extra) -> None:
    """Weights, optimiser state, step and config (with its digest, the resume identity), atomically."""
    state = {"model": model.state_dict(), "optim": opt.state_dict(), "step": step, **extra}
    buf = io.BytesIO()  # serialised in memory, written by Python: a full disk is an OSError naming the file
    torch.save({**state, "config": cfg.model_dump(mode="json"), "config_digest": cfg.digest(),
                "config_schema": SCHEMA_VERSION}, buf)  # fmt: skip
    files.atomic_write_bytes(path, buf.getvalue(), durable=True)


def lr_schedule(opt, lr: float, steps: int, schedule: str, start: int):
    """torch's ``LambdaLR`` over ``opt``: ``constant``, or ``cosine`` decay to 0 over ``steps``
    (the trainer's and the pretrainer's schedule), at step ``start`` (a resumed run's)."""
    for g in opt.param_groups:
        g["initial_lr"] = lr
    factor = (lambda s: 0.5 * (1 + math.cos(math.pi * s / steps))) if schedule == "cosine" else (lambda s: 1.0)
    return torch.optim.lr_scheduler.LambdaLR(opt, factor, last_epoch=start - 1)


def run_steps(owner, inputs, step_once, end: int, ckpt_every: int, log=None, f=None, bar=None, after=None) -> None:
    """The one step loop of training and pretraining: for each of ``inputs``, ``step_once`` (an
    optimiser step that advances ``owner.step`` and returns the step's terms, ``total`` among
    them), its row in the CSV ``log`` (None: not this rank's to write), ``after(terms,
    seconds)``, and ``owner.save()`` every ``ckpt_every`` steps and at ``end`` (the CSV ``f``
    flushed first, so a resumed run's rows never run ahead of its checkpoint)."""
    t0 = time.perf_counter()
    for x in inputs:
        terms = step_once(x)
        seconds = time.perf_counter() - t0
        if log is not None:
            log.writerow({"step": owner.step, **{k: f"{v.item():.6g}" for k, v in terms.items()},
                          "seconds": f"{seconds:.3f}"})  # fmt: skip
        if after is not None:
            after(terms, seconds)
        if owner.step % ckpt_every == 0 or owner.step == end:
            if f is not None:
                f.flush()
            owner.save()
        if bar is not None:
            bar.update(1)


def _summary_writer():
    """TensorBoard's ``SummaryWriter`` (the optional extra ``simscenes[tensorboard]``)."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        raise ConfigError("--tensorboard needs TensorBoard: pip install 'simscenes[tensorboard]'") from None
    return SummaryWriter


def build_model(cfg: TrainConfig, depth_init: float) -> RelocNet:
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(cfg.seed)
        return RelocNet(cfg.width, depth_init, cfg.norm, cfg.trunk_width, cfg.trunk_layers)


def network_maps(model, image_B3HW: torch.Tensor, amp: str):
    """coords, depth, weights in float32; the network runs under autocast when ``amp`` asks."""
    if amp == "off":
        return model(image_B3HW)
    dtype = torch.bfloat16 if amp == "bf16" else torch.float16
    with torch.autocast(image_B3HW.device.type, dtype=dtype):
        out = model(image_B3HW)
    return tuple(x.float() for x in out)


def forward_losses(model, batch, cfg: TrainConfig, mean, pairs, weight_pose: float, group: Group = Group()):
    """(objective, terms) for this rank's share of a K x N batch: every term of ``TERMS``.

    ``terms`` are the loss terms of the whole batch (over all ranks). ``objective`` is what this
    rank back-propagates: its label-term sums over the batch's label counts, times the world size,
    plus the pose terms of the gathered poses; DDP's gradient average then gives the one-process
    gradient. For one process both are the same total.
    """
    if "features" in batch:  # a frozen encoder's buffered features: its adapted blocks and the heads
        coords_off, depth, weights = model.decode(batch["features"], frozen_start(model, cfg.adapt_blocks))
    else:
        coords_off, depth, weights = network_maps(model, batch["image"], cfg.amp)
    for name, out in (("coordinates", coords_off), ("depth", depth), ("weights", weights)):
        if not torch.isfinite(out).all():
            raise TrainingError(f"network output of the {name} head is not finite (NaN/Inf)")
    maps = Maps(coords_off, depth, weights, batch["coords"] - mean[None, :, None, None], batch["depth"])
    label_terms = [t for t in TERMS.values() if t.kind == "labels"]
    sums = torch.stack([x.to(coords_off.dtype) for t in label_terms for x in t.parts(maps)])
    totals = group.total(sums)  # whole-batch sums and label counts
    if not (totals[1::2] > 0).any():
        raise TrainingError(
            "a batch has no labelled cell at all (labels missing everywhere); "
            "use a denser sparsity spec or another label policy"
        )
    zero = coords_off.new_zeros(())
    local, terms = {}, {}
    for k, t in enumerate(label_terms):
        local[t.name] = sums[2 * k] / totals[2 * k + 1].clamp(min=1) * group.world  # whole-batch count
        terms[t.name] = totals[2 * k] / totals[2 * k + 1].clamp(min=1)
    if group.world == 1:
        terms = dict(local)
    pose_terms = [t for t in TERMS.values() if t.kind == "poses"]
    if any(getattr(cfg.losses, t.name) > 0 for t in pose_terms):
        R, t = L.predicted_pose(
            coords_off + mean[None, :, None, None],
            depth,
            weights,
            batch["uv"],
            batch["K"],
            uniform=cfg.weights_head == "uniform",
        )
        T_gt = batch["T_wc"].double()
        rows = group.gather(torch.cat([R.flatten(1), t, T_gt[:, :3, :3].flatten(1), T_gt[:, :3, 3]], 1))
        poses = Poses(
            rows[:, :9].reshape(-1, 3, 3), rows[:, 9:12], rows[:, 12:21].reshape(-1, 3, 3), rows[:, 21:],
            pairs[0], pairs[1], cfg.losses.relative_reduction,
        )  # fmt: skip
        for term in pose_terms:
            local[term.name] = terms[term.name] = term.value(poses).float()
    else:
        for term in pose_terms:
            local[term.name] = terms[term.name] = zero
    objective, total = zero, zero
    for name, term in TERMS.items():
        w = getattr(cfg.losses, name) * (weight_pose if term.kind == "poses" else 1.0)
        if w > 0:
            objective = objective + w * local[name]
            total = total + w * terms[name]
    return objective, {"total": total, **terms}


class Batches(torch.utils.data.Dataset):
    """Item ``step`` is this rank's share of step's K x N batch, augmented, as CPU tensors.

    Depends only on (seed, step): every rank draws the augmentation of the whole batch in the
    same order and keeps its own sequences, so batches are the same for any number of ranks or
    DataLoader workers.
    """

    def __init__(self, source: FrameSource, sampler: SequenceSampler, cfg: TrainConfig, group: Group):
        self.source, self.sampler, self.cfg, self.group = source, sampler, cfg, group
        self.cache: dict = {}
        self.buffer = None  # a FeatureBuffer (frozen encoder): batches of features, not images
        self.cells = None  # a CellBuffer (the two-stage fit): stage A's steps are batches of cells

    def sample(self, q, i):
        if (q, i) not in self.cache:
            self.cache[(q, i)] = self.source.load(q, i)
        return self.cache[(q, i)]

    def __len__(self) -> int:
        return self.cfg.steps

    def __getitem__(self, step: int) -> dict:
        if self.cells is not None and step < self.cfg.stage_a_steps:
            return self.cells.draw(step)
        rng = np.random.default_rng([self.cfg.seed, step])
        rows = self.sampler.batch(step)
        if self.buffer is not None:  # each frame as one of its buffered augmentations
            picks = rng.integers(self.cfg.buffer_augmentations, size=len(rows))
            b = collate([self.buffer.sample(q, i, int(k)) for (q, i), k in zip(rows, picks)])
            b["features"] = b.pop("image").float()
            return b
        mine = set(self.group.shard(range(len(rows))))
        samples = []
        for k, (q, i) in enumerate(rows):
            angle = rng.uniform(-self.cfg.rotation_deg, self.cfg.rotation_deg) if self.cfg.rotation_deg > 0 else 0.0
            jitter = colour_jitter_draw(rng, self.cfg.colour_jitter)
            light = lighting_draw(rng, self.cfg.lighting_gain)  # drawn last: older runs' draws stay
            if k in mine:
                samples.append(photometric(augment(self.sample(q, i), angle, self.cfg), light, jitter))
        return collate(samples)


class Trainer:
    """Owns the data, model, optimiser and run folder of one training run (one rank of a DDP
    run when ``group`` has several; rank 0 alone writes the run folder)."""

    def __init__(
        self,
        cfg: TrainConfig,
        data: str | Path,
        run: str | Path,
        progress: bool = True,
        group: Group | None = None,
        tensorboard: bool = False,
    ):
        self.group = group or Group(device=torch.device(resolve_device(cfg.device)))
        self._writer = _summary_writer() if tensorboard else None  # refused at once without the extra
        self.board = None
        check_split(cfg, self.group.world, self.group.device.type)
        self.cfg, self.run, self.progress = cfg, Path(run), progress and self.group.main
        self._hold = ExitStack()  # the run folder, held by rank 0 from here to the end of train()
        if self.group.main:
            gate.output_folder(self.run, [data])  # a run folder never lies in the dataset it reads
            self._hold.enter_context(files.exclusive(self.run, "simscenes train"))
        try:
            self.device = self.group.device
            self.frozen = cfg.encoder == "pretrained"
            self.encoder = self._pretrained_encoder()
            self._data(data)
            self.ckpt_path = self.run / "checkpoint.pt"
            ck = load_checkpoint(self.ckpt_path) if self.ckpt_path.exists() else None
            self._model(ck)
            self._optimiser(ck)
            self.mean_t = torch.tensor(self.mean, dtype=torch.float32, device=self.device)
        except BaseException:
            self._hold.close()
            raise

    def _pretrained_encoder(self) -> dict | None:
        """The encoder file of a pretrained regime, checked against the config (None: scratch)."""
        cfg = self.cfg
        if cfg.encoder == "scratch":
            return None
        enc = load_encoder(cfg.encoder_path)
        if (enc["width"], enc["norm"]) != (cfg.width, cfg.norm):
            raise TrainingError(
                f"encoder {enc['path']} has width {enc['width']} and norm {enc['norm']}; the training config "
                f"asks for width {cfg.width}, norm {cfg.norm}: set them to the encoder's"
            )
        if self.frozen and self.group.world > 1:
            raise TrainingError("encoder: pretrained (frozen, buffered features) trains in one process")
        return enc

    def _data(self, data) -> None:
        """The training frames, the K x N sampler and the batches of each step."""
        cfg = self.cfg
        noise = cfg.label_noise.model_dump() if cfg.label_noise.active else None
        self.source = FrameSource(
            data, "train", cfg.image_height, cfg.sparsity, cfg.labels, cfg.seed, noise, cfg.augment_labels == "exact"
        )
        self.sampler = SequenceSampler(
            self.source.lengths, cfg.sequences_per_batch, cfg.frames_per_sequence, cfg.frame_step, cfg.seed
        )
        self.batches = Batches(self.source, self.sampler, cfg, self.group)
        self.data_identity = self.source.ds.identity()  # recorded in the checkpoint: a resume on other data is refused
        self.test_source = None
        self.pairs = L.pair_indices(cfg.sequences_per_batch, cfg.frames_per_sequence, self.device)

    def _model(self, ck: dict | None) -> None:
        """The network: resumed from the checkpoint, or new (its depth bias at the training depths'
        median; a pretrained encoder's weights loaded), frozen parts buffered, wrapped for DDP."""
        cfg = self.cfg
        if ck is not None:
            if ck.get("config_digest") != cfg.digest():
                raise TrainingError(
                    f"{self.ckpt_path} was trained with another config "
                    f"(digest {ck.get('config_digest')} != {cfg.digest()}); use another --out"
                )
            have, want = ck.get("data_identity"), self.data_identity
            if have is not None and have != want:  # an older checkpoint may record none
                raise TrainingError(
                    f"{self.ckpt_path} was trained on another dataset (identity {have} != {want} of "
                    f"{self.source.ds.root}); resume with the --data it was trained on, or use another --out"
                )
            self.mean, self.step = np.asarray(ck["scene_mean"]), int(ck["step"])
            self.model = build_model(cfg, 1.0)
            self.model.load_state_dict(ck["model"])
        else:
            samples = [self.batches.sample(q, i) for q, i in self.source.frames()]
            self.mean, self.step = scene_mean(samples), 0
            d = np.concatenate([s.depth[s.depth > 0] for s in samples])
            self.model = build_model(cfg, float(np.median(d)) if d.size else 2.0)
            if self.encoder is not None:  # the pretrained encoder's weights (the heads start fresh)
                self.model.load_state_dict(self.encoder["encoder"], strict=False)
        self.model.to(self.device)
        if self.frozen:
            for p in frozen_params(self.model, cfg.adapt_blocks):
                p.requires_grad_(False)
            self.batches.buffer = FeatureBuffer(self.model, self.source, self.source.frames(), cfg, self.device)
            if cfg.stage_a_steps:
                self.batches.cells = CellBuffer(self.batches.buffer, self.mean, cfg.stage_a_cells, cfg.seed)
        if cfg.channels_last:
            self.model.to(memory_format=torch.channels_last)
        self.net = wrap(self.model, self.group)

    def _optimiser(self, ck: dict | None) -> None:
        """Adam over the trained parameters, the weight average and the fp16 scaler (resumed)."""
        cfg = self.cfg
        self.ema = None
        if cfg.ema_decay > 0:  # weights (and BN statistics) averaged over ~1 / (1 - decay) steps
            self.ema = torch.optim.swa_utils.AveragedModel(
                self.model, multi_avg_fn=torch.optim.swa_utils.get_ema_multi_avg_fn(cfg.ema_decay), use_buffers=True
            )
            if ck is not None:
                self.ema.load_state_dict(ck["ema"])
        trained = [p for p in self.model.parameters() if p.requires_grad]
        self.opt = torch.optim.Adam(
            param_groups(self.model) if cfg.stage_a_steps else trained,
            lr=cfg.lr,
            betas=cfg.betas,
            eps=cfg.eps,
            weight_decay=cfg.weight_decay,
        )
        self.scaler = torch.amp.GradScaler(self.device.type, enabled=cfg.amp == "fp16")
        if ck is not None:
            self.opt.load_state_dict(ck["optim"])
            if "scaler" in ck:
                self.scaler.load_state_dict(ck["scaler"])
        if cfg.stage_a_steps:  # per group and stage (two_stage.lr_factors)
            for g in self.opt.param_groups:
                g["initial_lr"] = cfg.lr
            self.sched = torch.optim.lr_scheduler.LambdaLR(self.opt, lr_factors(cfg), last_epoch=self.step - 1)
        else:
            self.sched = lr_schedule(self.opt, cfg.lr, cfg.steps, cfg.lr_schedule, self.step)

    def batch(self, step: int) -> dict:
        """This rank's share of step's batch on the training device."""
        return self._to_device(self.batches[step])

    def _to_device(self, b: dict) -> dict:
        out = {k: v.to(self.device, non_blocking=True) for k, v in b.items()}
        if self.cfg.channels_last:
            out["image"] = out["image"].contiguous(memory_format=torch.channels_last)
        return out

    def _loader(self, end: int):
        """Batches of steps self.step .. end - 1, prepared by ``loader_workers`` processes."""
        return torch.utils.data.DataLoader(
            self.batches,
            batch_size=None,
            sampler=range(self.step, end),
            num_workers=self.cfg.loader_workers,
            pin_memory=self.device.type == "cuda",
            prefetch_factor=4 if self.cfg.loader_workers else None,
        )

    def _weight_pose(self, step: int) -> float:
        """The pose terms' warm-up factor, counted from the joint objective's first step."""
        w = self.cfg.losses.pose_warmup_steps
        return 1.0 if w == 0 else min(1.0, (step - self.cfg.stage_a_steps) / w)

    def save(self) -> None:
        """The checkpoint (rank 0 only; every rank holds the same weights)."""
        if not self.group.main:
            return
        self.run.mkdir(parents=True, exist_ok=True)
        extra = {} if self.ema is None else {"ema": self.ema.state_dict(), "eval_model": self.ema.module.state_dict()}
        if self.scaler.is_enabled():
            extra["scaler"] = self.scaler.state_dict()
        save_checkpoint(
            self.ckpt_path, self.model, self.opt, self.step, self.cfg, scene_mean=self.mean.tolist(), **extra,
            K=self.source.K.tolist(), image_height=self.cfg.image_height, data_identity=self.data_identity,
        )  # fmt: skip

    def _evaluate(self, train_seconds: float) -> None:
        """Median pose error on the test split (weighted Kabsch), appended to eval.csv."""
        from simscenes import geometry as geo

        if self.test_source is None:
            self.test_source = FrameSource(self.source.ds.root, "test", self.cfg.image_height, seed=self.cfg.seed)
            self.test_samples = [self.test_source.load(q, i) for q, i in self.test_source.frames()]
        model = self.model if self.ema is None else self.ema.module
        model.eval()
        estimate = ESTIMATORS["kabsch-uniform" if self.cfg.weights_head == "uniform" else "kabsch-weighted"]
        errs = []
        with torch.no_grad():
            for k in range(0, len(self.test_samples), 16):
                chunk = self.test_samples[k : k + 16]
                b = self._to_device(collate(chunk))
                c, d, w = network_maps(model, b["image"], self.cfg.amp)
                c = c + self.mean_t[None, :, None, None]
                for j, s in enumerate(chunk):  # the pose path of every method and verb (estimators.py)
                    maps = (x[j].double().cpu().numpy() for x in (c, d[:, 0], w[:, 0]))
                    errs.append(geo.pose_errors(estimate(*maps, s.uv.astype(np.float64), s.K), s.T_wc))
        self._train_mode()
        e = np.array(errs)
        row = {"step": self.step, "train_seconds": f"{train_seconds:.1f}", "median_t_m": f"{np.median(e[:, 0]):.4f}",
               "median_r_deg": f"{np.median(e[:, 1]):.3f}"}  # fmt: skip
        self.eval_log[1].writerow(row)
        self.eval_log[0].flush()
        if self.board is not None:
            self.board.add_scalar("test/median_t_m", float(np.median(e[:, 0])), self.step)
            self.board.add_scalar("test/median_r_deg", float(np.median(e[:, 1])), self.step)

    def _train_mode(self) -> None:
        """Training mode; a frozen encoder stays in eval mode (its BatchNorm statistics fixed)."""
        self.model.train()
        if self.frozen:
            self.model.stem.eval()
            self.model.blocks[: frozen_start(self.model, self.cfg.adapt_blocks)].eval()

    def step_once(self, batch: dict) -> dict:
        """One optimiser step on this rank's batch; the whole batch's loss terms."""
        if "cell_features" in batch:  # stage A of the two-stage fit
            objective, terms = cell_losses(self.net, batch, self.cfg)
        else:
            objective, terms = forward_losses(
                self.net, batch, self.cfg, self.mean_t, self.pairs, self._weight_pose(self.step), self.group
            )
        for k, v in terms.items():
            if not torch.isfinite(v):
                raise TrainingError(f"step {self.step}: loss term {k!r} is {v.item()} (not finite)")
        self.opt.zero_grad(set_to_none=True)
        self.scaler.scale(objective).backward()
        self.scaler.step(self.opt)
        self.scaler.update()
        self.sched.step()
        if self.ema is not None:
            self.ema.update_parameters(self.model)
        self.step += 1
        return terms

    def train(self, stop_after: int | None = None) -> Path:
        """Run until cfg.steps (or ``stop_after`` more steps, for tests of resume). A full disk
        is a TrainingError; the checkpoints written before it are kept and a re-run resumes. The
        run folder is released at the end."""
        try:
            return self._run(stop_after)
        except OSError as err:
            if err.errno != errno.ENOSPC:
                raise
            writing = f", writing {err.filename}" if err.filename else ""
            raise TrainingError(
                f"no space left on the device of {self.run} (at step {self.step}{writing}); the "
                "checkpoint of an earlier step, if any, is kept: free space and run the same command again to resume"
            ) from None
        finally:
            self._hold.close()

    def _run(self, stop_after: int | None) -> Path:
        main = self.group.main
        if main:
            self.run.mkdir(parents=True, exist_ok=True)
            files.write_json(self.run / "train_config.json", self.cfg.model_dump(mode="json"), sort_keys=False)
            # rows past the checkpoint are dropped: the resumed run computes them again
            f, log = files.resume_csv(self.run / "losses.csv", ["step", "total", *TERMS, "seconds"], self.step)
            if self.cfg.eval_every:
                self.eval_log = files.resume_csv(self.run / "eval.csv", EVAL_FIELDS, self.step)
            if self._writer is not None:  # beside losses.csv: RUN/tensorboard (a resumed run appends)
                self.board = self._writer(str(self.run / "tensorboard"))
        end = self.cfg.steps if stop_after is None else min(self.cfg.steps, self.step + stop_after)
        bar = tqdm(total=end, initial=self.step, desc="train", disable=not self.progress)
        self._train_mode()

        def after(terms, seconds):
            if not main:
                return
            if self.step % self.cfg.log_every == 0:
                bar.set_postfix({k: f"{v.item():.3f}" for k, v in terms.items() if k != "total"})
                f.flush()
                if self.board is not None:
                    for k, v in terms.items():
                        self.board.add_scalar(f"loss/{k}", v.item(), self.step)
                    self.board.add_scalar("lr", self.sched.get_last_lr()[0], self.step)
            if self.cfg.eval_every and self.step % self.cfg.eval_every == 0:
                self._evaluate(seconds)

        try:
            run_steps(self, (self._to_device(b) for b in self._loader(end)), self.step_once, end, self.cfg.ckpt_every,
                      log if main else None, f if main else None, bar, after)  # fmt: skip
        finally:
            if main:
                f.close()
                if self.cfg.eval_every:
                    self.eval_log[0].close()
            if self.board is not None:
                self.board.close()
            bar.close()
        return self.ckpt_path
