"""Weighted Kabsch: exact recovery, scipy agreement, reflections, safe gradients."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

import simscenes
from simscenes import geometry as geo
from simscenes_train.kabsch import special_procrustes, weighted_kabsch


def _random_pose(seed):
    rng = np.random.default_rng(seed)
    return Rotation.random(random_state=seed).as_matrix(), rng.normal(size=3) * 3


def test_recovers_pose_from_exact_simscenes_frame(tiny_dataset):
    """Depth back-projected with K (camera points) vs GT coordinates (world) -> the frame's T_wc."""
    ds = simscenes.load_dataset(tiny_dataset)
    for seq, i in [("seq-00", 0), ("seq-01", 4)]:
        f = ds.frame("train", seq, i)
        v = f.depth > 0
        y = geo.backproject_depth(f.depth, ds.K)[v]
        x = f.coords[v].astype(np.float64)
        R, t = weighted_kabsch(torch.tensor(y)[None], torch.tensor(x)[None], torch.ones(1, len(y), dtype=torch.float64))
        T = geo.make_pose(R[0].numpy(), t[0].numpy())
        te, re = geo.pose_errors(T, f.T_wc)
        assert te < 1e-5 and re < 1e-4


def test_matches_scipy_weighted_alignment():
    rng = np.random.default_rng(0)
    R_true, t_true = _random_pose(1)
    y = rng.normal(size=(50, 3))
    x = y @ R_true.T + t_true + rng.normal(scale=0.05, size=(50, 3))
    w = rng.uniform(0.01, 1.0, 50)
    R, t = weighted_kabsch(torch.tensor(y)[None], torch.tensor(x)[None], torch.tensor(w)[None])
    mu_x, mu_y = (w[:, None] * x).sum(0) / w.sum(), (w[:, None] * y).sum(0) / w.sum()
    R_sp, _ = Rotation.align_vectors(x - mu_x, y - mu_y, weights=w)
    np.testing.assert_allclose(R[0].numpy(), R_sp.as_matrix(), atol=1e-9)
    np.testing.assert_allclose(t[0].numpy(), mu_x - R_sp.as_matrix() @ mu_y, atol=1e-9)


def test_reflection_is_fixed():
    """Mirrored correspondences: plain SVD gives det -1; Kabsch must return a rotation."""
    rng = np.random.default_rng(2)
    y = rng.normal(size=(30, 3))
    x = y * np.array([1.0, 1.0, -1.0])
    R, _ = weighted_kabsch(torch.tensor(y)[None], torch.tensor(x)[None], torch.ones(1, 30, dtype=torch.float64))
    assert torch.det(R[0]).item() == pytest.approx(1.0)
    assert geo.is_rotation(R[0].numpy())


def test_batched_and_weights_ignore_outliers():
    rng = np.random.default_rng(3)
    Rs, ts = zip(*[_random_pose(s) for s in (4, 5)])
    y = rng.normal(size=(2, 40, 3))
    x = np.einsum("bij,bnj->bni", np.stack(Rs), y) + np.stack(ts)[:, None]
    x[:, :10] += rng.normal(scale=5.0, size=(2, 10, 3))  # outliers
    w = np.ones((2, 40))
    w[:, :10] = 0.0
    R, t = weighted_kabsch(torch.tensor(y), torch.tensor(x), torch.tensor(w))
    np.testing.assert_allclose(R.numpy(), np.stack(Rs), atol=1e-9)
    np.testing.assert_allclose(t.numpy(), np.stack(ts), atol=1e-9)


def test_gradcheck_well_conditioned():
    rng = np.random.default_rng(6)
    y = torch.tensor(rng.normal(size=(2, 12, 3)), requires_grad=True)
    x = torch.tensor(rng.normal(size=(2, 12, 3)), requires_grad=True)
    w = torch.tensor(rng.uniform(0.2, 1.0, (2, 12)), requires_grad=True)
    assert torch.autograd.gradcheck(lambda a, b, c: weighted_kabsch(a, b, c), (y, x, w), atol=1e-6)
    M = torch.tensor(rng.normal(size=(3, 3, 3)), requires_grad=True)
    assert torch.autograd.gradcheck(special_procrustes, (M,), atol=1e-6)


@pytest.mark.parametrize("case", ["equal_singular_values", "tiny_weights", "coplanar", "collinear", "coincident"])
def test_finite_gradients_on_degenerate_inputs(case):
    rng = np.random.default_rng(7)
    if case == "equal_singular_values":  # symmetric cube corners: M ~ identity
        y = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], float)
    elif case == "coplanar":
        y = np.c_[rng.normal(size=(20, 2)), np.zeros(20)]
    elif case == "collinear":
        y = np.outer(np.linspace(-1, 1, 20), [1.0, 2.0, 0.5])
    elif case == "coincident":
        y = np.ones((10, 3))
    else:
        y = rng.normal(size=(20, 3))
    x = y @ Rotation.random(random_state=8).as_matrix().T + 1.0
    w = np.full(len(y), 1e-9 if case == "tiny_weights" else 1.0)
    Y = torch.tensor(y[None], requires_grad=True)
    X = torch.tensor(x[None], requires_grad=True)
    Wt = torch.tensor(w[None], requires_grad=True)
    R, t = weighted_kabsch(Y, X, Wt)
    (R.sum() + t.sum()).backward()
    for g in (Y.grad, X.grad, Wt.grad):
        assert torch.isfinite(g).all()
    assert torch.isfinite(R).all() and geo.is_rotation(R[0].detach().numpy(), 1e-6)


def test_bad_inputs():
    with pytest.raises(ValueError, match="zero total weight"):
        weighted_kabsch(torch.ones(1, 4, 3), torch.ones(1, 4, 3), torch.zeros(1, 4))
    with pytest.raises(ValueError, match="NaN"):
        weighted_kabsch(torch.full((1, 4, 3), float("nan")), torch.ones(1, 4, 3), torch.ones(1, 4))
    with pytest.raises(ValueError, match=r"\(B,N\)"):
        weighted_kabsch(torch.ones(1, 4, 3), torch.ones(1, 4, 3), torch.ones(1, 5))
