"""Training configuration (YAML, validated like the dataset config)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Optional

from pydantic import Field, create_model, model_validator

from simscenes.config import Strict, apply_overrides, file_sha256, parse_config, read_yaml
from simscenes.errors import ConfigError
from simscenes.hashing import digest
from simscenes.io.labels import check_policy
from simscenes.io.noise import LabelNoise
from simscenes.io.sparsity import parse_sparsity
from simscenes.resources import config_label, config_path

from .terms import TERMS


class _LossOptions(Strict):
    relative_reduction: Literal["sum", "mean"] = "sum"  # the along / across terms over their pairs
    pose_warmup_steps: int = Field(0, ge=0)  # pose terms' weights ramp linearly from 0


#: Weight of each term of ``terms.TERMS`` (0 switches it off; the paper uses 1 for all), plus
#: the options the terms share.
LossConfig = create_model(
    "LossConfig",
    __base__=_LossOptions,
    __doc__="Weight of each loss term (0 switches it off), the relative terms' reduction, the pose warm-up.",
    **{name: (float, Field(t.default_weight, ge=0.0)) for name, t in TERMS.items()},
)


#: Fields that change how a run is logged, checkpointed or placed, not what it computes.
RUNTIME_FIELDS = ("log_every", "ckpt_every", "eval_every", "device", "channels_last", "loader_workers")


@dataclass(frozen=True)
class Version:
    """One step of the training config's schema. ``added``: fields it introduced, each at the
    value that reproduces the runs made before it (a field at that value stays out of the
    digest, so older run folders and sweep caches keep theirs). ``removed``: fields it dropped,
    each with the one value a stored or older config may still hold for it (the behaviour that
    remains; dropped on reading), and why."""

    number: int
    what: str
    added: dict = field(default_factory=dict)
    added_losses: dict = field(default_factory=dict)
    removed: dict = field(default_factory=dict)
    removed_losses: dict = field(default_factory=dict)


#: The schema's history, oldest first; ``SCHEMA_VERSION`` is the last. A change to the config
#: appends a version here: nothing else keeps old digests or old files readable.
HISTORY = (
    Version(1, "the first published runs"),
    Version(
        2,
        "0.1.x, fields added after runs were published",
        added={
            "amp": "off",
            "label_noise": LabelNoise().model_dump(mode="json"),
            "encoder": "scratch",
            "encoder_path": None,
            "buffer_augmentations": 4,
            "adapt_blocks": 0,
            "augment_labels": "nearest-cell",
            "block_kernel": 3,
            "cell_batch": 0,
            "coords_hidden": 0,
            "coords_layers": 2,
            "tilt_deg": 0.0,
            "lighting_gain": 0.0,
        },  # fmt: skip
        added_losses={"pose_grad": "all"},
    ),
    Version(
        3,
        "0.2.0, knobs no preset used, each measured worse (docs/results/accuracy.md)",
        removed={"block_kernel": 3, "cell_batch": 0, "coords_hidden": 0, "coords_layers": 2, "tilt_deg": 0.0},
        removed_losses={"pose_grad": "all"},
    ),
    Version(
        4,
        "0.2.0, the two-stage fit (train/two_stage.py)",
        added={
            "trunk_width": 0,
            "trunk_layers": 3,
            "stage_a_steps": 0,
            "stage_a_cells": 4096,
            "stage_a_lr": 5e-3,
            "stage_b_trunk_lr": 1.0,
        },  # fmt: skip
    ),
)
SCHEMA_VERSION = HISTORY[-1].number
#: fields out of the digest at these values (``Version.added``, over the whole history)
_ADDED = {k: v for ver in HISTORY for k, v in ver.added.items()}
_ADDED_LOSSES = {k: v for ver in HISTORY for k, v in ver.added_losses.items()}


def migrate(data: dict, source: str) -> dict:
    """A training config of any earlier schema (a YAML, a sweep's training options, a stored
    run's config) in the current one: a removed field holding the value that remains is dropped;
    any other value of it is a ConfigError naming the field and the version that removed it."""
    data = dict(data)
    for ver in HISTORY:
        for where, removed in ((data, ver.removed), (data.get("losses"), ver.removed_losses)):
            if not isinstance(where, dict):
                continue
            for k, kept in removed.items():
                if k in where and where[k] != kept:
                    raise ConfigError(
                        f"invalid config ({source}): {k}: {where[k]!r} is no longer available (config schema "
                        f"{ver.number} removed it: {ver.what}); only {kept!r} remains"
                    )
                where.pop(k, None)
    return data


class TrainConfig(Strict):
    seed: int = Field(0, ge=0)
    steps: int = Field(1000, ge=1)
    image_height: int = Field(120, ge=8)
    sequences_per_batch: int = Field(2, ge=1)  # K
    frames_per_sequence: int = Field(8, ge=1)  # N
    frame_step: int = Field(1, ge=1)
    sparsity: str = "dense"
    labels: str = "observed"
    label_noise: LabelNoise = LabelNoise()  # noise on the training labels (simscenes/io/noise.py)
    width: int = Field(32, ge=4, le=512)
    norm: Literal["none", "batch", "group"] = "none"
    # scratch (the paper) | pretrained: a frozen encoder from `simscenes pretrain`, heads trained on
    # buffered features | pretrained-finetune: all trained, starting from it (simscenes_train/encoder.py)
    encoder: Literal["scratch", "pretrained", "pretrained-finetune"] = "scratch"
    encoder_path: Optional[str] = None  # None: the shipped assets/encoder/simscenes-enc-v1.pt
    buffer_augmentations: int = Field(4, ge=1, le=64)  # frozen encoder: augmented copies buffered per frame
    # frozen encoder: its last so many residual blocks train with the heads (buffered features are
    # taken before them); 0: all frozen, as in ACE
    adapt_blocks: int = Field(0, ge=0, le=3)
    weights_head: Literal["learned", "uniform"] = "learned"
    # > 0: coordinates and depth from one shared per-cell trunk of this many channels (1x1 layers),
    # ACE's head form, instead of the paper's two heads; 0: the paper's
    trunk_width: int = Field(0, ge=0, le=4096)
    trunk_layers: int = Field(3, ge=1, le=8)
    # the two-stage fit (train/two_stage.py): the first stage_a_steps steps fit the trunk on
    # stage_a_cells labelled cells drawn across the whole feature buffer (L3D + LD, one-cycle lr up
    # to stage_a_lr); the steps after are the joint K x N objective, the trunk at stage_b_trunk_lr
    # times lr (0: frozen, only the weight head learns)
    stage_a_steps: int = Field(0, ge=0)
    stage_a_cells: int = Field(4096, ge=16)
    stage_a_lr: float = Field(5e-3, gt=0.0)
    stage_b_trunk_lr: float = Field(1.0, ge=0.0)
    lr: float = Field(1e-4, gt=0.0)
    betas: tuple[float, float] = (0.9, 0.999)
    eps: float = Field(1e-8, gt=0.0)
    weight_decay: float = Field(5e-4, ge=0.0)
    lr_schedule: Literal["constant", "cosine"] = "constant"
    rotation_deg: float = Field(30.0, ge=0.0, le=180.0)
    # labels of rotated frames: nearest-cell (each cell takes the nearest source cell's label, up to
    # half a cell off its ray) | exact (the label of the dataset pixel the cell's ray comes from,
    # with that pixel's exact ray; dense labels keep every cell labelled)
    augment_labels: Literal["nearest-cell", "exact"] = "nearest-cell"
    colour_jitter: float = Field(0.1, ge=0.0, le=1.0)
    # a global lighting change per augmented frame: pixel gain exp(U(-x, x)) (0.3: 0.74-1.35, the
    # spread of the scenes' per-sequence lighting); 0: none
    lighting_gain: float = Field(0.0, ge=0.0, le=1.0)
    ema_decay: float = Field(0.0, ge=0.0, lt=1.0)  # > 0: evaluate and localize with an EMA of the weights
    losses: LossConfig = LossConfig()
    log_every: int = Field(10, ge=1)
    eval_every: int = Field(0, ge=0)  # > 0: median test-split error every so many steps -> eval.csv
    ckpt_every: int = Field(100, ge=1)
    device: Literal["auto", "cpu", "cuda"] = "auto"
    amp: Literal["off", "bf16", "fp16"] = "off"  # mixed precision of the network; Kabsch and poses stay float64
    channels_last: bool = False  # NHWC convolutions (faster on tensor-core GPUs)
    loader_workers: int = Field(0, ge=0)  # DataLoader processes preparing batches (pinned memory on GPU)

    @model_validator(mode="after")
    def _specs(self):
        parse_sparsity(self.sparsity)
        check_policy(self.labels)
        if self.image_height % 8:
            raise ValueError("image_height must be a multiple of 8 (output stride)")
        if self.adapt_blocks and self.encoder != "pretrained":
            raise ValueError("adapt_blocks applies to encoder: pretrained (a frozen encoder) only")
        if self.stage_a_steps:
            if self.encoder != "pretrained" or self.adapt_blocks or not self.trunk_width:
                raise ValueError(
                    "stage_a_steps (the two-stage fit) needs encoder: pretrained, adapt_blocks: 0 and a trunk_width"
                )
            if self.stage_a_steps >= self.steps:
                raise ValueError(f"stage_a_steps ({self.stage_a_steps}) must be below steps ({self.steps})")
        return self

    def result_fields(self, with_steps: bool) -> dict:
        """The fields that change what training computes: all but ``RUNTIME_FIELDS`` (and
        ``steps`` unless ``with_steps``: a resumed run may be extended); a pretrained encoder
        counts by its file's sha256, not its path."""
        out = self.model_dump(mode="json", exclude=set(RUNTIME_FIELDS) | (set() if with_steps else {"steps"}))
        out = {k: v for k, v in out.items() if _ADDED.get(k, object()) != v}
        out["losses"] = {k: v for k, v in out["losses"].items() if _ADDED_LOSSES.get(k, object()) != v}
        if self.encoder != "scratch":
            from .encoder import DEFAULT_ENCODER

            out.pop("encoder_path", None)
            path = Path(self.encoder_path) if self.encoder_path else DEFAULT_ENCODER
            out["encoder_sha256"] = file_sha256(path) if path.is_file() else f"missing:{path}"
        return out

    def digest(self) -> str:
        """Identifies a run folder's training for resume (``steps`` left out)."""
        return digest(self.result_fields(with_steps=False))

    @classmethod
    def parse(cls, data: dict, source: str, overrides=()) -> TrainConfig:
        """A config of any schema version (``migrate``), validated; errors name ``source``."""
        return parse_config(cls, migrate(data or {}, source), source, overrides)


def load_train_config(path, overrides=()) -> TrainConfig:
    """A training config file or shipped preset (``cpu-frozen``), with ``--set`` overrides."""
    if path is not None:
        path = config_path(path, "train")
    data = read_yaml(path) if path is not None else {}
    return TrainConfig.parse(apply_overrides(data, list(overrides)), config_label(path), overrides)
