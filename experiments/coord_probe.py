"""Can a wide per-cell regressor on the frozen features fit a room, and what pose does its map give?

The accuracy issue's experiment 1b: the shipped encoder's last-block features (128 channels a
cell) of every training frame (the frame and one exact-label roll of up to +-10 deg) and every
test frame are buffered once (``head_capacity.encoder_levels``); an MLP of Linear layers
(128 -> 512 -> 512 -> 512 -> 4: world xyz and z-depth, ACE's flattened 1x1 form) is fitted on
labels alone (L3D + LD: Euclidean error of xyz plus absolute depth error), on ``--cells`` cells a
step drawn across the whole buffer, AdamW with a one-cycle schedule, for ``--minutes`` of wall
clock (the step count is set from the first 30 steps' speed). Reported on every test frame and on
every 20th training frame: per-cell coordinate and depth errors, and the pose from the predicted
map by Kabsch with uniform weights, with oracle weights (1 / max(r, 1 cm)^2 for each cell's
residual r at the true pose, as ``diagnose.py``), with oracle weights and the exact depth, and by
poselib's LO-RANSAC PnP at 3 and 10 px.

    python experiments/coord_probe.py --data DS --minutes 12 --out experiments/results/coord_probe_9191.json
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from diagnose import ORACLE_FLOOR_M, _cam_points, _pose_row
from head_capacity import encoder_levels

from simscenes import geometry as geo
from simscenes.io import files
from simscenes_train import estimators
from simscenes_train.data import scene_mean


def mlp(c_in: int, width: int, layers: int) -> torch.nn.Sequential:
    dims = [c_in] + [width] * layers
    mods = [m for a, b in zip(dims, dims[1:]) for m in (torch.nn.Linear(a, b), torch.nn.ReLU())]
    return torch.nn.Sequential(*mods, torch.nn.Linear(width, 4))


def cells(F: torch.Tensor, samples, mean: np.ndarray):
    """Every labelled cell: features (M, C) float16, targets (M, 4) (xyz - mean, depth)."""
    X = F.permute(0, 2, 3, 1).reshape(-1, F.shape[1])
    C = np.stack([s.coords for s in samples]).transpose(0, 2, 3, 1).reshape(-1, 3) - mean
    D = np.stack([s.depth for s in samples]).reshape(-1, 1)
    ok = np.isfinite(C[:, 0]) & (D[:, 0] > 0)
    return X[torch.from_numpy(ok)], torch.from_numpy(np.concatenate([C, D], 1)[ok]).float()


def fit(X, Y, width: int, layers: int, n_cells: int, minutes: float, lr: float, seed: int = 0):
    """The MLP fitted for about ``minutes``; returns it and the steps and cells per second it ran."""
    torch.manual_seed(seed)
    net = mlp(X.shape[1], width, layers)
    g = torch.Generator().manual_seed(seed)

    def step(opt, sched):
        idx = torch.randint(len(X), (n_cells,), generator=g)
        out = net(X[idx].float())
        y = Y[idx]
        loss = (out[:, :3] - y[:, :3]).norm(dim=1).mean() + (out[:, 3] - y[:, 3]).abs().mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        if sched is not None:
            sched.step()
        return loss.item()

    probe = torch.optim.AdamW(net.parameters(), lr=lr / 25)
    t0 = time.perf_counter()
    for _ in range(30):  # calibrate the step rate (the one-cycle schedule needs its length)
        step(probe, None)
    per_step = (time.perf_counter() - t0) / 30
    steps = max(100, int(minutes * 60 / per_step))
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.04)
    t0 = time.perf_counter()
    for k in range(steps):
        loss = step(opt, sched)
        if k % 2000 == 0:
            print(f"step {k}/{steps} loss {loss:.4f}", flush=True)
    secs = time.perf_counter() - t0
    return net, {"steps": steps, "seconds": round(secs, 1), "cells_per_second": round(steps * n_cells / secs)}


def judge(net, F, samples, mean) -> dict:
    """Per-cell errors and the poses of each estimator on these frames."""
    with torch.no_grad():
        out = [net(f.permute(1, 2, 0).reshape(-1, f.shape[0]).float()).numpy() for f in F]
    c_err, d_err, poses = [], [], {k: [] for k in ("uniform", "oracle", "oracle exact-depth", "pnp 3px", "pnp 10px")}
    for o, s in zip(out, samples):
        h, w = s.depth.shape
        c = (o[:, :3] + mean).T.reshape(3, h, w)
        d = np.maximum(o[:, 3].reshape(h, w), 1e-3)
        valid = np.isfinite(s.coords[0]) & (s.depth > 0)
        c_err.append(np.linalg.norm(c - s.coords, axis=0)[valid])
        d_err.append(np.abs(d - s.depth)[valid])
        K, uv = s.K, s.uv
        poses["uniform"].append(geo.pose_errors(estimators.kabsch(c, d, np.ones_like(d), uv, K, uniform=True), s.T_wc))
        for name, dd in (("oracle", d), ("oracle exact-depth", np.where(valid, s.depth, d))):
            y = _cam_points(dd, uv, K)
            r = np.linalg.norm(c.reshape(3, -1).T - (y @ s.T_wc[:3, :3].T + s.T_wc[:3, 3]), axis=1)
            w_or = (1.0 / np.maximum(r, ORACLE_FLOOR_M) ** 2).reshape(h, w)
            poses[name].append(geo.pose_errors(estimators.kabsch(c, dd, w_or, uv, K), s.T_wc))
        for px in (3.0, 10.0):
            estimators.PNP_THRESHOLD_PX = px
            T = estimators.pnp_poselib(c, d, None, uv, K)
            poses[f"pnp {px:.0f}px"].append((np.inf, np.inf) if T is None else geo.pose_errors(T, s.T_wc))
    estimators.PNP_THRESHOLD_PX = 10.0
    ce, de = np.concatenate(c_err), np.concatenate(d_err)
    return {
        "frames": len(samples),
        "coord_median_m": float(np.median(ce)),
        "coord_p90_m": float(np.percentile(ce, 90)),
        "depth_median_m": float(np.median(de)),
        "poses": {k: _pose_row(v) for k, v in poses.items()},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True)
    ap.add_argument("--minutes", type=float, default=12.0)
    ap.add_argument("--width", type=int, default=512)
    ap.add_argument("--layers", type=int, default=3)
    ap.add_argument("--cells", type=int, default=5120)
    ap.add_argument("--lr", type=float, default=5e-3)
    ap.add_argument("--image-height", type=int, default=120)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    t0 = time.perf_counter()
    feats = encoder_levels(a.data, a.image_height)
    (F_tr, S_tr), (F_te, S_te) = feats["train"], feats["test"]
    F_tr, F_te = F_tr[3], F_te[3]  # after the last block
    mean = scene_mean(S_tr)
    X, Y = cells(F_tr, S_tr, mean)
    buffered = time.perf_counter() - t0
    print(f"{len(X)} labelled cells of {len(S_tr)} training frames buffered in {buffered:.0f} s", flush=True)
    net, run = fit(X, Y, a.width, a.layers, a.cells, a.minutes, a.lr)
    row = {
        "data": a.data,
        "image_height": a.image_height,
        "head": f"{X.shape[1]} -> " + " -> ".join([str(a.width)] * a.layers) + " -> 4 (Linear, ReLU)",
        "params": sum(p.numel() for p in net.parameters()),
        "cells_per_step": a.cells,
        "buffer_seconds": round(buffered, 1),
        **run,
        "train_every_20th": judge(net, F_tr[::20], S_tr[::20], mean),
        "test": judge(net, F_te, S_te, mean),
    }
    print(json.dumps(row, indent=1), flush=True)
    files.write_json(a.out, row)


if __name__ == "__main__":
    main()
