"""Losses of the paper (Sec. III): L3D, LD, Lpose and the relative-pose constraint network.

Batches are sequence-major: frame (k, i) of K sequences x N frames sits at row k*N + i.
"""

from __future__ import annotations

import torch

from .kabsch import weighted_kabsch

ACOS_EPS = 1e-7


def backproject(depth_B1hw: torch.Tensor, uv_B2hw: torch.Tensor, K_B33: torch.Tensor) -> torch.Tensor:
    """Camera-frame points (B, h*w, 3): y = d K^-1 [u, v, 1]^T at each cell's pixel centre."""
    B = depth_B1hw.shape[0]
    uv1 = torch.cat([uv_B2hw, torch.ones_like(uv_B2hw[:, :1])], 1).reshape(B, 3, -1).to(K_B33.dtype)
    rays = torch.linalg.solve(K_B33, uv1)  # (B,3,N), z component 1
    return (rays * depth_B1hw.reshape(B, 1, -1).to(rays.dtype)).transpose(1, 2)


def predicted_pose(coords_B3hw, depth_B1hw, weights_B1hw, uv_B2hw, K_B33, uniform: bool = False):
    """Camera-to-world (R (B,3,3), t (B,3)) from the predicted maps by weighted Kabsch."""
    B = coords_B3hw.shape[0]
    x = coords_B3hw.reshape(B, 3, -1).transpose(1, 2).double()
    y = backproject(depth_B1hw, uv_B2hw, K_B33.double())
    w = torch.ones_like(x[..., 0]) if uniform else weights_B1hw.reshape(B, -1).double()
    return weighted_kabsch(y, x, w)


def rotation_geodesic(R_a: torch.Tensor, R_b: torch.Tensor) -> torch.Tensor:
    """acos((tr(R_a R_b^T) - 1) / 2) in radians, argument clamped (finite gradients)."""
    cos = (torch.einsum("bij,bij->b", R_a, R_b) - 1.0) / 2.0
    return torch.acos(cos.clamp(-1.0 + ACOS_EPS, 1.0 - ACOS_EPS))


def pose_terms(R_hat, t_hat, R_gt, t_gt):
    """Per-element (L2 translation, geodesic rotation) for poses (B,3,3), (B,3)."""
    return torch.linalg.norm(t_hat - t_gt, dim=-1), rotation_geodesic(R_hat, R_gt)


def relative(R, t, i, j):
    """Relative pose iT_j = T_i^-1 T_j for index tensors i, j."""
    Ri_t = R[i].transpose(-1, -2)
    return Ri_t @ R[j], (Ri_t @ (t[j] - t[i])[..., None])[..., 0]


def pair_indices(K: int, N: int, device=None):
    """Along-sequence pairs (k*N+i, k*N+i+1) and across pairs (k*N+i, (k+1)*N+i)."""
    along = [(k * N + i, k * N + i + 1) for k in range(K) for i in range(N - 1)]
    across = [(k * N + i, (k + 1) * N + i) for i in range(N) for k in range(K - 1)]

    def t(p):
        return torch.tensor(p, dtype=torch.long, device=device).reshape(-1, 2).T

    return t(along), t(across)


def l3d_parts(pred_B3hw, gt_B3hw):
    """(sum, count) of L2 distances over labelled cells (gt not NaN); L3D = sum / count."""
    valid = torch.isfinite(gt_B3hw[:, 0])
    d = (pred_B3hw - torch.nan_to_num(gt_B3hw)).norm(dim=1)
    return d[valid].sum(), valid.sum()


def ld_parts(pred_B1hw, gt_Bhw):
    """(sum, count) of L1 depth errors over labelled cells (gt > 0); LD = sum / count."""
    valid = gt_Bhw > 0
    return (pred_B1hw[:, 0] - gt_Bhw).abs()[valid].sum(), valid.sum()


def relative_loss(R, t, R_gt, t_gt, pairs, reduction: str):
    """Sum (paper) or mean over pairs of L_tr + L_rot between predicted and GT relative poses."""
    if pairs.shape[1] == 0:
        return R.new_zeros(())
    i, j = pairs
    Rp, tp = relative(R, t, i, j)
    Rg, tg = relative(R_gt, t_gt, i, j)
    tr, rot = pose_terms(Rp, tp, Rg, tg)
    total = tr + rot
    return total.sum() if reduction == "sum" else total.mean()
