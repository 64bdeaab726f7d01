"""Differentiable weighted Kabsch (the paper's Sec. III-E), batched, with a safe backward.

Given camera-frame points y (B,N,3), world points x (B,N,3) and weights w (B,N) >= 0, find
(R, t) minimising sum_i w_i ||x_i - R y_i - t||^2, i.e. the camera-to-world pose with
x = R y + t. Algorithm (paper): weighted centroids, SVD of Y^T W X (centred), reflection fix
s = det(V U^T), R = V diag(1, 1, s) U^T, t = mu_x - R mu_y.

Backward: R is the special-orthogonal polar factor of M = sum w x y^T. Writing
M = U S V^T, W = V diag(1,1,d), signed singular values s' = (s1, s2, d s3), the exact
derivative is dL/dM = U [(B - B^T) / (s'_i + s'_j)] W^T with B = W^T R^T (dL/dR) W. The
denominators are sums of singular values (not the SVD's differences of squares), so equal
singular values (symmetric point sets) are harmless; they vanish only for rank-deficient M
(collinear or coincident points) or a near-reflection, where they are clamped to +-EPS_DENOM
(roma and DSAC* guard the same places). Forward and backward run in float64.
"""

from __future__ import annotations

import torch

from simscenes.errors import GeometryError

EPS_DENOM = 1e-6
EPS_WEIGHT = 1e-12


class _SpecialProcrustes(torch.autograd.Function):
    """R = argmax_{R in SO(3)} tr(R^T M) for M (B,3,3), with the stable backward above."""

    @staticmethod
    def forward(ctx, M):
        U, S, Vh = torch.linalg.svd(M)
        V = Vh.transpose(-1, -2)
        d = torch.sign(torch.det(U @ Vh))
        d = torch.where(d == 0, torch.ones_like(d), d)
        D = torch.ones_like(S)
        D[..., 2] = d
        W = V * D[..., None, :]  # V diag(1,1,d)
        R = U @ W.transpose(-1, -2)
        ctx.save_for_backward(U, S * D, W, R)
        return R

    @staticmethod
    def backward(ctx, grad_R):
        U, s, W, R = ctx.saved_tensors
        B = W.transpose(-1, -2) @ R.transpose(-1, -2) @ grad_R @ W
        denom = s[..., :, None] + s[..., None, :]
        sign = torch.where(denom >= 0, 1.0, -1.0).to(denom)
        denom = torch.where(denom.abs() < EPS_DENOM, sign * EPS_DENOM, denom)
        C = (B - B.transpose(-1, -2)) / denom
        return U @ C @ W.transpose(-1, -2)


def special_procrustes(M: torch.Tensor) -> torch.Tensor:
    """Closest rotation (B,3,3) to maximise tr(R^T M); differentiable and stable."""
    return _SpecialProcrustes.apply(M)


def weighted_kabsch(pts_cam: torch.Tensor, pts_world: torch.Tensor, weights: torch.Tensor):
    """Camera-to-world (R (B,3,3), t (B,3)) with pts_world ~ R pts_cam + t.

    pts_cam (B,N,3), pts_world (B,N,3), weights (B,N) >= 0 (normalised here). Raises
    ValueError on shape mismatch, non-finite input, or a batch element with zero total weight.
    """
    if pts_cam.shape != pts_world.shape or pts_cam.shape[-1] != 3 or pts_cam.dim() != 3:
        raise GeometryError(
            f"weighted_kabsch: need (B,N,3) point sets, got {tuple(pts_cam.shape)} and {tuple(pts_world.shape)}"
        )
    if weights.shape != pts_cam.shape[:2]:
        raise GeometryError(
            f"weighted_kabsch: weights must be (B,N) = {tuple(pts_cam.shape[:2])}, got {tuple(weights.shape)}"
        )
    dtype = pts_cam.dtype
    y, x, w = pts_cam.double(), pts_world.double(), weights.double()
    if not (torch.isfinite(y).all() and torch.isfinite(x).all() and torch.isfinite(w).all()):
        raise GeometryError("weighted_kabsch: NaN or Inf in points or weights")
    total = w.sum(dim=1, keepdim=True)
    if (total <= EPS_WEIGHT).any():
        raise GeometryError("weighted_kabsch: a batch element has zero total weight")
    w = w / total
    mu_y = (w[..., None] * y).sum(1)
    mu_x = (w[..., None] * x).sum(1)
    yc, xc = y - mu_y[:, None], x - mu_x[:, None]
    M = (w[..., None] * xc).transpose(1, 2) @ yc  # sum_i w_i x_i y_i^T  (B,3,3)
    R = special_procrustes(M)
    t = mu_x - (R @ mu_y[..., None])[..., 0]
    return R.to(dtype), t.to(dtype)
