"""Pretrained encoders: the FCN's stem and residual blocks, trained by ``simscenes pretrain`` on
many procedural scenes, saved as ``NAME.pt`` (weights) beside ``NAME.json`` (its sha256, width,
normalisation, the pretraining config and the scene seeds it saw).

``train`` with ``encoder: pretrained`` freezes these weights and trains the three heads on
buffered features (``FeatureBuffer``); ``pretrained-finetune`` starts from them and trains all.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import torch

from simscenes.config import file_sha256
from simscenes.errors import TrainingError
from simscenes.io import files
from simscenes.resources import shipped

from .data import augment, collate, colour_jitter_draw, lighting_draw, photometric
from .network import ENCODER_PREFIXES

DEFAULT_ENCODER = shipped("assets", "encoder", "simscenes-enc-v1.pt")


def save_encoder(path: Path, state: dict, width: int, norm: str, meta: dict) -> Path:
    """``path`` (.pt, atomic) and its record ``path.json``: sha256, width, norm, ``meta``.
    Floating-point tensors are stored as float16 (half the file; ``load_encoder`` widens them)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    half = {k: v.half() if v.is_floating_point() else v for k, v in state.items()}
    buf = io.BytesIO()  # serialised in memory: a full disk is then Python's OSError naming the file
    torch.save({"encoder": half, "width": width, "norm": norm, "meta": meta}, buf)
    files.atomic_write_bytes(path, buf.getvalue(), durable=True)
    files.write_json(path.with_suffix(".json"), {"sha256": file_sha256(path), "width": width, "norm": norm, **meta})
    return path


def regime(mode: str) -> dict:
    """The training overrides of a sweep's encoder regime (``ablate --encoder``): none for
    ``scratch`` (the paper), else the shipped encoder, ``mode`` (``pretrained``: frozen, or
    ``pretrained-finetune``), its width and norm."""
    if mode == "scratch":
        return {}
    enc = load_encoder(None)
    return {"encoder": mode, "width": enc["width"], "norm": enc["norm"]}


def load_encoder(path: str | Path | None) -> dict:
    """An encoder file checked against its record (``None``: the shipped one). Returns the dict
    with ``encoder`` (state, float32), ``width``, ``norm``, ``meta`` and ``sha256``."""
    path = Path(path) if path is not None else DEFAULT_ENCODER
    record = path.with_suffix(".json")
    if not path.is_file():
        raise TrainingError(f"no encoder file at {path} (set encoder_path, or make one with `simscenes pretrain`)")
    if not record.is_file():
        raise TrainingError(f"encoder {path} has no record {record.name} beside it (written by `simscenes pretrain`)")
    rec = json.loads(record.read_text())
    sha = file_sha256(path)
    if rec.get("sha256") != sha:
        raise TrainingError(f"encoder {path} does not match its record {record.name} (sha256 {sha[:12]}... != "
                            f"{str(rec.get('sha256'))[:12]}...): the file was changed or replaced")  # fmt: skip
    try:
        enc = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # not a torch file, or objects beyond tensors: refused, never run
        raise TrainingError(f"encoder {path} is not a readable encoder file: {str(err).strip()[-200:]}") from None
    if not isinstance(enc, dict) or not {"encoder", "width", "norm"} <= set(enc):
        raise TrainingError(f"encoder {path} lacks its weights, width or norm")
    if not enc["encoder"] or not all(k.startswith(ENCODER_PREFIXES) for k in enc["encoder"]):
        raise TrainingError(f"encoder {path} holds weights that are not an encoder's ({ENCODER_PREFIXES})")
    state = {k: v.float() if v.is_floating_point() else v for k, v in enc["encoder"].items()}
    return {**enc, "encoder": state, "sha256": sha, "path": path}


def frozen_start(model, adapt_blocks: int) -> int:
    """Index of the first residual block that trains with the heads (``len(blocks)``: none)."""
    return len(model.blocks) - adapt_blocks


def frozen_params(model, adapt_blocks: int = 0) -> list[torch.nn.Parameter]:
    """The encoder's parameters but those of its last ``adapt_blocks`` residual blocks."""
    adapted = tuple(f"blocks.{j}." for j in range(frozen_start(model, adapt_blocks), len(model.blocks)))
    return [p for n, p in model.named_parameters() if n.startswith(ENCODER_PREFIXES) and not n.startswith(adapted)]


class FeatureBuffer:
    """Encoder features of every training frame under ``augmentations`` fixed augmentations
    each (rotation and colour jitter drawn from (seed, frame, k)), computed once, as ACE fills
    its buffer but per whole frame: the pose and relative terms need frames, not pixels.

    ``sample(q, i, k)`` is the augmented frame's labels (a ``Sample`` whose ``image`` is the
    feature map, float16 -> float32 on collate)."""

    def __init__(self, model, source, frames, cfg, device, batch: int = 16):
        self.entries: dict = {}
        keys = [(q, i, k) for q, i in frames for k in range(cfg.buffer_augmentations)]
        model.eval()
        with torch.no_grad():
            for start in range(0, len(keys), batch):
                chunk = keys[start : start + batch]
                samples = [self._augmented(source.load(q, i), cfg, q, i, k) for q, i, k in chunk]
                img = collate(samples)["image"].to(device)
                feats = model.encode(img, frozen_start(model, cfg.adapt_blocks)).to("cpu", torch.float16)
                for key, s, f in zip(chunk, samples, feats):
                    s.image = f.numpy()
                    s.full = None  # its cell labels are final; the full-resolution ones are 4x the features
                    self.entries[key] = s

    @staticmethod
    def _augmented(s, cfg, q: str, i: int, k: int):
        from simscenes.streams import name_key

        rng = np.random.default_rng([cfg.seed, name_key(f"buffer/{q}"), i, k])
        angle = rng.uniform(-cfg.rotation_deg, cfg.rotation_deg) if cfg.rotation_deg > 0 else 0.0
        jitter = colour_jitter_draw(rng, cfg.colour_jitter)
        light = lighting_draw(rng, cfg.lighting_gain)  # drawn last: older buffers' draws stay
        return photometric(augment(s, angle, cfg), light, jitter)

    def sample(self, q: str, i: int, k: int):
        return self.entries[(q, i, k)]

    def nbytes(self) -> int:
        """Bytes of the arrays the buffer holds (features, cell labels and rays, full-resolution labels)."""
        held = ((s.image, s.coords, s.depth, s.uv, *(s.full[:2] if s.full else ())) for s in self.entries.values())
        return sum(a.nbytes for arrays in held for a in arrays)
