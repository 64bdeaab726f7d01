"""Training configuration (YAML, validated like the dataset config)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal, Optional

from pydantic import Field, create_model, model_validator

from simscenes.config import Strict, apply_overrides, file_sha256, parse_config, read_yaml
from simscenes.hashing import digest
from simscenes.io.labels import check_policy
from simscenes.io.noise import LabelNoise
from simscenes.io.sparsity import parse_sparsity
from simscenes.resources import config_path

from .terms import TERMS


class _LossOptions(Strict):
    relative_reduction: Literal["sum", "mean"] = "sum"  # the along / across terms over their pairs
    pose_warmup_steps: int = Field(0, ge=0)  # pose terms' weights ramp linearly from 0
    # what the pose terms train: all (the paper: coordinates, depth and weights through Kabsch) |
    # weights (coordinates and depth enter Kabsch detached: the label terms alone fit them)
    pose_grad: Literal["all", "weights"] = "all"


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

#: Fields added after runs were published, left out of the digest at these (their default)
#: values so that older run folders and sweep caches keep their digests.
LATER_FIELDS = {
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
}

#: The same for the fields of ``losses:``.
LATER_LOSS_FIELDS = {"pose_grad": "all"}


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
    block_kernel: Literal[1, 3] = 3  # kernel of the residual blocks' convs (3: the paper's; 1: local cells)
    coords_hidden: int = Field(0, ge=0, le=2048)  # hidden channels of the coordinate head (0: the features')
    coords_layers: int = Field(2, ge=0, le=8)  # its hidden 1x1 layers
    norm: Literal["none", "batch", "group"] = "none"
    # scratch (the paper) | pretrained: a frozen encoder from `simscenes pretrain`, heads trained on
    # buffered features | pretrained-finetune: all trained, starting from it (simscenes_train/encoder.py)
    encoder: Literal["scratch", "pretrained", "pretrained-finetune"] = "scratch"
    encoder_path: Optional[str] = None  # None: the shipped assets/encoder/simscenes-enc-v1.pt
    buffer_augmentations: int = Field(4, ge=1, le=64)  # frozen encoder: augmented copies buffered per frame
    # frozen encoder: its last so many residual blocks train with the heads (buffered features are
    # taken before them); 0: all frozen, as in ACE
    adapt_blocks: int = Field(0, ge=0, le=3)
    # frozen encoder whose trained part is per cell (heads only, or 1x1 blocks): this many cells per
    # step drawn across all buffered frames and augmentations join the L3D / LD terms (ACE's sampling)
    cell_batch: int = Field(0, ge=0)
    weights_head: Literal["learned", "uniform"] = "learned"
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
    # pan and tilt augmentation: the camera turned about its centre by up to this many degrees about
    # its y and x axes (an exact homography: labels stay exact); needs augment_labels: exact
    tilt_deg: float = Field(0.0, ge=0.0, le=45.0)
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
        if self.coords_hidden and self.coords_layers == 0:
            raise ValueError("coords_hidden needs coords_layers >= 1 (a head without hidden layers has no width)")
        if self.tilt_deg > 0 and self.augment_labels != "exact":
            raise ValueError("tilt_deg needs augment_labels: exact (a turned view's labels come from every pixel)")
        per_cell = self.adapt_blocks == 0 or self.block_kernel == 1
        if self.cell_batch and not (self.encoder == "pretrained" and per_cell):
            raise ValueError(
                "cell_batch needs a frozen encoder (encoder: pretrained) whose trained part is per cell: "
                "adapt_blocks: 0, or block_kernel: 1"
            )
        if self.block_kernel != 3 and self.encoder == "pretrained" and self.adapt_blocks != 3:
            raise ValueError(
                "block_kernel 1: the pretrained encoder has no 1x1 blocks to freeze; set adapt_blocks: 3 "
                "(the blocks then train on the frozen stem's features)"
            )
        return self

    def result_fields(self, with_steps: bool) -> dict:
        """The fields that change what training computes: all but ``RUNTIME_FIELDS`` (and
        ``steps`` unless ``with_steps``: a resumed run may be extended); a pretrained encoder
        counts by its file's sha256, not its path."""
        out = self.model_dump(mode="json", exclude=set(RUNTIME_FIELDS) | (set() if with_steps else {"steps"}))
        out = {k: v for k, v in out.items() if LATER_FIELDS.get(k, object()) != v}
        out["losses"] = {k: v for k, v in out["losses"].items() if LATER_LOSS_FIELDS.get(k, object()) != v}
        if self.encoder != "scratch":
            from .encoder import DEFAULT_ENCODER

            out.pop("encoder_path", None)
            path = Path(self.encoder_path) if self.encoder_path else DEFAULT_ENCODER
            out["encoder_sha256"] = file_sha256(path) if path.is_file() else f"missing:{path}"
        return out

    def digest(self) -> str:
        """Identifies a run folder's training for resume (``steps`` left out)."""
        return digest(self.result_fields(with_steps=False))


def load_train_config(path, overrides=()) -> TrainConfig:
    """A training config file or shipped preset (``cpu-frozen``), with ``--set`` overrides."""
    if path is not None:
        path = config_path(path, "train")
    data = read_yaml(path) if path is not None else {}
    return parse_config(TrainConfig, apply_overrides(data, list(overrides)), str(path or "defaults"))
