"""Label policies and GT sparsity, applied when loading (deterministic in seed and frame).

Spellings (CLI, configs, Python): sparsity ``dense``, ``fraction:0.01``, ``count:15``,
``stride:8``, ``keypoints:orb`` / ``keypoints:fast``; label policies ``observed``,
``exclude``, ``static_map``. A spec is applied on the grid of stride-``label_stride``
cell-centre pixels (``geometry.label_grid_indices``); label values are never changed.
"""
from __future__ import annotations

import zlib
from dataclasses import dataclass

import cv2
import numpy as np

from .. import geometry as geo

LABEL_POLICIES = ("observed", "exclude", "static_map")
KEYPOINT_DETECTORS = ("orb", "fast")


@dataclass(frozen=True)
class Sparsity:
    mode: str  # dense | fraction | count | stride | keypoints
    value: float | int | str | None = None

    def __str__(self) -> str:
        return self.mode if self.value is None else f"{self.mode}:{self.value}"


def parse_sparsity(spec: str | Sparsity) -> Sparsity:
    """Parse a sparsity spec string; ValueError names the bad part."""
    if isinstance(spec, Sparsity):
        return spec
    mode, _, arg = str(spec).strip().partition(":")
    if mode == "dense" and not arg:
        return Sparsity("dense")
    try:
        if mode == "fraction":
            f = float(arg)
            if not 0.0 < f <= 1.0:
                raise ValueError
            return Sparsity("fraction", f)
        if mode in ("count", "stride"):
            n = int(arg)
            if n < 1:
                raise ValueError
            return Sparsity(mode, n)
    except ValueError:
        raise ValueError(f"sparsity {spec!r}: {mode} needs a {'fraction in (0, 1]' if mode == 'fraction' else 'positive integer'}") from None
    if mode == "keypoints":
        if arg not in KEYPOINT_DETECTORS:
            raise ValueError(f"sparsity {spec!r}: keypoint detector must be one of {KEYPOINT_DETECTORS}")
        return Sparsity("keypoints", arg)
    raise ValueError(f"unknown sparsity mode {spec!r}; use dense, fraction:F, count:N, stride:S or keypoints:orb|fast")


def check_policy(policy: str) -> str:
    if policy not in LABEL_POLICIES:
        raise ValueError(f"unknown label policy {policy!r}; use one of {LABEL_POLICIES}")
    return policy


def frame_rng(seed: int, split: str, seq: str, index: int) -> np.random.Generator:
    """Generator fixed by (seed, split, sequence, frame): the same labels in every run."""
    return np.random.default_rng([seed, zlib.crc32(f"{split}/{seq}".encode()), index])


def keypoints(rgb: np.ndarray, detector: str, n: int = 500) -> np.ndarray:
    """Keypoint positions (N, 2) as continuous (u, v) on an RGB image."""
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    if detector == "orb":
        kps = cv2.ORB_create(nfeatures=n, edgeThreshold=8, patchSize=15).detect(gray, None)
    else:
        kps = cv2.FastFeatureDetector_create(threshold=20).detect(gray, None)
    return np.array([k.pt for k in kps], dtype=np.float64).reshape(-1, 2)


def sparsity_mask(valid_HW: np.ndarray, spec: Sparsity, stride: int, rng: np.random.Generator,
                  rgb: np.ndarray | None = None) -> np.ndarray:
    """Full-resolution bool mask of labelled pixels (only stride-cell centres can be True)."""
    H, W = valid_HW.shape
    rows, cols = geo.label_grid_indices(H, W, stride)
    grid_valid = valid_HW[np.ix_(rows, cols)]
    h, w = grid_valid.shape
    if spec.mode == "dense":
        chosen = grid_valid.copy()
    elif spec.mode == "stride":
        r, c = geo.label_grid_indices(h, w, spec.value)
        chosen = np.zeros_like(grid_valid)
        chosen[np.ix_(r, c)] = True
        chosen &= grid_valid
    elif spec.mode in ("fraction", "count"):
        if spec.mode == "count" and spec.value > h * w:
            raise ValueError(f"sparsity count:{spec.value} exceeds the {h * w} cells of the stride-{stride} grid")
        idx = np.flatnonzero(grid_valid)
        n = int(round(spec.value * h * w)) if spec.mode == "fraction" else int(spec.value)
        pick = rng.permutation(idx)[: min(n, len(idx))]
        chosen = np.zeros(h * w, dtype=bool)
        chosen[pick] = True
        chosen = chosen.reshape(h, w)
    elif spec.mode == "keypoints":
        if rgb is None:
            raise ValueError("keypoint sparsity needs the RGB image")
        uv = keypoints(rgb, spec.value)
        chosen = np.zeros_like(grid_valid)
        if len(uv):
            ci = np.clip(np.floor(uv[:, 1]).astype(int) // stride, 0, h - 1)
            cj = np.clip(np.floor(uv[:, 0]).astype(int) // stride, 0, w - 1)
            chosen[ci, cj] = True
        chosen &= grid_valid
    else:
        raise ValueError(f"unknown sparsity mode {spec.mode}")
    mask = np.zeros((H, W), dtype=bool)
    mask[np.ix_(rows, cols)] = chosen
    return mask
