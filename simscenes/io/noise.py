"""Label noise as a controlled variable, applied on load after sparsity (deterministic in
(seed, split, sequence, frame)): ``LabelNoise(depth_sigma, relative_sigma, outlier_fraction,
outlier_range)``.

Each labelled pixel's depth d becomes d + N(0, depth_sigma) + d N(0, relative_sigma); then
exactly round(outlier_fraction x labelled pixels) of them, drawn without replacement, get a
depth uniform in ``outlier_range`` instead. The label's world point moves along its pixel's ray
with its depth (c' = o + (c - o) d' / d, o the camera centre), so depth and coordinates stay
one consistent label. Depths are kept >= ``MIN_DEPTH_M``. The observed (exact) depth and
coordinates of a frame are left as they are, so the label error can be measured against them.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..streams import name_key

MIN_DEPTH_M = 1e-3


class LabelNoise(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    depth_sigma: float = Field(0.0, ge=0.0)  # metres
    relative_sigma: float = Field(0.0, ge=0.0)  # fraction of the depth
    outlier_fraction: float = Field(0.0, ge=0.0, le=1.0)
    outlier_range: tuple[float, float] = (0.5, 10.0)  # metres, for the outliers' depths

    @model_validator(mode="after")
    def _range(self):
        lo, hi = self.outlier_range
        if not 0 < lo <= hi:
            raise ValueError(f"label_noise.outlier_range: need 0 < min <= max, got {self.outlier_range}")
        return self

    @property
    def active(self) -> bool:
        return self.depth_sigma > 0 or self.relative_sigma > 0 or self.outlier_fraction > 0


def noise_rng(seed: int, split: str, seq: str, index: int) -> np.random.Generator:
    """The noise stream of one frame (independent of the sparsity stream)."""
    return np.random.default_rng([seed, name_key(f"{split}/{seq}"), index, name_key("label_noise")])


def apply_label_noise(depth_HW, coords_HW3, mask_HW, T_wc, noise: LabelNoise, rng: np.random.Generator):
    """Noisy (depth, coordinates) labels; pixels outside ``mask_HW`` are returned unchanged."""
    idx = np.flatnonzero(mask_HW)
    d = depth_HW.ravel()[idx].astype(np.float64)
    new = d + rng.normal(0.0, 1.0, d.size) * noise.depth_sigma + d * rng.normal(0.0, 1.0, d.size) * noise.relative_sigma
    k = int(round(noise.outlier_fraction * d.size))
    out = rng.choice(d.size, size=k, replace=False) if k else np.zeros(0, int)
    new[out] = rng.uniform(*noise.outlier_range, size=k)
    new = np.maximum(new, MIN_DEPTH_M)
    depth = depth_HW.copy()
    depth.ravel()[idx] = new
    o = T_wc[:3, 3]
    c = coords_HW3.reshape(-1, 3).astype(np.float64)
    coords = coords_HW3.copy().reshape(-1, 3)
    coords[idx] = o + (c[idx] - o) * (new / d)[:, None]
    return depth, coords.reshape(coords_HW3.shape)
