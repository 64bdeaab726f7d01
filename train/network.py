"""Fully convolutional network, output stride 8, three heads (paper Sec. IV-B).

Stem of stride-2 convolutions to 1/8 resolution, three residual blocks (skip connections),
then three branches: world coordinates (3, offset from the scene mean), depth (1, positive
via softplus), weights (1, sigmoid). ReLU after every layer except the outputs.
``width`` scales every channel count so one architecture serves GPU and CPU presets;
``norm`` (none in the paper) optionally adds batch or group normalisation after each conv.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from simscenes.errors import ConfigError, DataError

OUTPUT_STRIDE = 8


NORMS = ("none", "batch", "group")


def _norm(kind: str, c: int) -> nn.Module:
    if kind == "batch":
        return nn.BatchNorm2d(c)
    if kind == "group":
        return nn.GroupNorm(math.gcd(8, c), c)
    return nn.Identity()


def _conv(cin, cout, k=3, s=1, norm="none"):
    return nn.Sequential(nn.Conv2d(cin, cout, k, s, k // 2), _norm(norm, cout), nn.ReLU(inplace=True))


class _Residual(nn.Module):
    def __init__(self, c, norm):
        super().__init__()
        self.body = nn.Sequential(_conv(c, c, 3, norm=norm), nn.Conv2d(c, c, 3, 1, 1), _norm(norm, c))
        self.act = nn.ReLU(inplace=True)

    def forward(self, x):
        return self.act(x + self.body(x))


class Head(nn.Module):
    """A per-cell head: ``layers`` 1x1 conv layers of ``hidden`` channels (default ``c``) with ReLU,
    then a linear 1x1 conv to ``cout`` channels."""

    def __init__(self, c, cout, hidden: int | None = None, layers: int = 2):
        super().__init__()
        h = hidden or c
        mids = [_conv(c if j == 0 else h, h, 1) for j in range(layers)]
        self.body = nn.Sequential(*mids, nn.Conv2d(h if layers else c, cout, 1))

    def forward(self, x):
        return self.body(x)


class RelocNet(nn.Module):
    """Image (B,3,H,W), normalised -> coords (B,3,H/8,W/8), depth (B,1,..), weights (B,1,..)."""

    def __init__(
        self, width: int = 32, depth_init: float = 2.0, norm: str = "none", trunk_width: int = 0, trunk_layers: int = 3
    ):
        super().__init__()
        if norm not in NORMS:
            raise ConfigError(f"norm must be one of {NORMS}, got {norm!r}")
        w = width
        self.stem = nn.Sequential(
            _conv(3, w, 3, norm=norm),
            _conv(w, 2 * w, 3, 2, norm),
            _conv(2 * w, 4 * w, 3, 2, norm),
            _conv(4 * w, 8 * w, 3, 2, norm),
        )
        # the paper's 3x3 blocks: each cell's receptive field is 113 input pixels
        self.blocks = nn.Sequential(*[_Residual(8 * w, norm) for _ in range(3)])
        self.weights = Head(8 * w, 1)
        depth_bias = float(torch.log(torch.expm1(torch.tensor(depth_init))))
        if trunk_width:  # one shared per-cell trunk: xyz offset and depth (ACE's head form)
            self.trunk = Head(8 * w, 4, hidden=trunk_width, layers=trunk_layers)
            with torch.no_grad():
                self.trunk.body[-1].weight.mul_(0.1)
                self.trunk.body[-1].bias[3] = depth_bias
        else:  # the paper's two heads
            self.coords = Head(8 * w, 3)
            self.depth = Head(8 * w, 1)
            with torch.no_grad():  # start depth near the scene's typical depth, weights at 0.5
                self.depth.body[-1].bias.fill_(depth_bias)
                self.depth.body[-1].weight.mul_(0.1)
                self.coords.body[-1].weight.mul_(0.1)

    def encode(self, img_B3HW: torch.Tensor, upto: int | None = None) -> torch.Tensor:
        """The encoder (stem and residual blocks; only the first ``upto`` blocks when given):
        features (B, 8 width, H/8, W/8)."""
        if img_B3HW.shape[-1] % OUTPUT_STRIDE or img_B3HW.shape[-2] % OUTPUT_STRIDE:
            raise DataError(f"input size {tuple(img_B3HW.shape[-2:])} must be a multiple of {OUTPUT_STRIDE}")
        return self.blocks[:upto](self.stem(img_B3HW))

    def decode(self, f_BChw: torch.Tensor, start: int | None = None):
        """The three heads on encoder features: coords, depth (> 0), weights (0..1). With
        ``start``, ``f_BChw`` is ``encode(img, start)`` and residual blocks ``start:`` run first."""
        if start is not None:
            f_BChw = self.blocks[start:](f_BChw)
        if hasattr(self, "trunk"):
            out = self.trunk(f_BChw)
            coords, depth = out[:, :3], out[:, 3:]
        else:
            coords, depth = self.coords(f_BChw), self.depth(f_BChw)
        return coords, nn.functional.softplus(depth) + 1e-3, torch.sigmoid(self.weights(f_BChw))

    def forward(self, img_B3HW: torch.Tensor):
        return self.decode(self.encode(img_B3HW))


ENCODER_PREFIXES = ("stem.", "blocks.")


def encoder_state(model: RelocNet) -> dict:
    """The encoder's part of a RelocNet state dict (what pretraining ships)."""
    return {k: v for k, v in model.state_dict().items() if k.startswith(ENCODER_PREFIXES)}
