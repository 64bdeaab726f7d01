"""What limits a trained run's pose: per-cell errors and what each error source costs the pose.

For each split (train and test frames of the dataset) and each run:
- per-cell coordinate error (m) and depth error (m and relative), median and p90, over the
  labelled cells (exact labels at the stride-8 cell centres);
- the weights' effective number of cells (Kish), median;
- the pose error of every estimator on the predicted maps;
- the pose of weighted Kabsch with one source replaced by the truth: exact depth (predicted
  coordinates), exact coordinates (predicted depth), and oracle weights (each cell weighted by
  1 / max(r, 1 cm)^2, r its residual under the true pose: the best a weight head could do with
  these maps).

    python experiments/diagnose.py --data DS --runs RUN [RUN ...] --out experiments/results/diagnose.json

Prints one Markdown row per run and split; writes the numbers as JSON.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from simscenes import geometry as geo
from simscenes.bench.metrics import effective_cells
from simscenes.io import files
from simscenes_train.data import FrameSource, collate
from simscenes_train.estimators import ESTIMATORS, kabsch
from simscenes_train.kabsch import weighted_kabsch
from simscenes_train.localize import Localizer
from simscenes_train.losses import backproject

ORACLE_FLOOR_M = 0.01


def _pose_row(errs: list) -> dict:
    e = np.array(errs, float)
    ok = (e[:, 0] <= 0.10) & (e[:, 1] <= 5.0)
    return {
        "median_t_m": float(np.median(e[:, 0])),
        "median_r_deg": float(np.median(e[:, 1])),
        "recall_10cm_5deg": float(ok.mean()),
    }


def _cam_points(depth_hw, uv_2hw, K) -> np.ndarray:
    return backproject(
        torch.from_numpy(depth_hw[None, None]), torch.from_numpy(uv_2hw[None]), torch.from_numpy(K[None])
    )[0].numpy()


def diagnose_split(loc: Localizer, data, split: str, max_frames: int | None) -> dict:
    src = FrameSource(data, split, loc.cfg.image_height, "dense", "observed", loc.cfg.seed)
    frames = src.frames()
    if max_frames and len(frames) > max_frames:
        frames = [frames[k] for k in np.linspace(0, len(frames) - 1, max_frames).round().astype(int)]
    c_err, d_err, d_rel, n_eff, rigid, local = [], [], [], [], [], []
    subs = ["exact-depth", "exact-coords", "oracle-weights"]
    subs += ["oracle-weights exact-depth", "oracle-weights exact-coords"]
    poses = {k: [] for k in [*ESTIMATORS, *subs]}
    for q, i in frames:
        s = src.load(q, i)
        c, d, w = loc.predict(collate([s]))
        c = c[0].cpu().numpy().astype(np.float64)
        d = d[0, 0].cpu().numpy().astype(np.float64)
        w = w[0, 0].cpu().numpy().astype(np.float64)
        uv, K = s.uv.astype(np.float64), s.K
        valid = (s.depth > 0) & np.isfinite(s.coords[0])
        gt_c, gt_d = s.coords.astype(np.float64), s.depth.astype(np.float64)
        c_err.append(np.linalg.norm(c - np.nan_to_num(gt_c), axis=0)[valid])
        # the rigid motion that best maps the true coordinates onto the predicted ones (coherent
        # error of the frame's map) and what is left around it (per-cell noise)
        g, x = gt_c.reshape(3, -1).T[valid.ravel()], c.reshape(3, -1).T[valid.ravel()]
        R, t = weighted_kabsch(
            torch.from_numpy(g[None]), torch.from_numpy(x[None]), torch.ones(1, len(g), dtype=torch.float64)
        )
        fit = g @ R[0].numpy().T + t[0].numpy()
        rigid.append(float(np.median(np.linalg.norm(fit - g, axis=1))))
        local.append(float(np.median(np.linalg.norm(x - fit, axis=1))))
        d_err.append(np.abs(d - gt_d)[valid])
        d_rel.append((np.abs(d - gt_d) / np.maximum(gt_d, 1e-6))[valid])
        n_eff.append(effective_cells(w))
        for name, fn in ESTIMATORS.items():
            T = fn(c, d, w, uv, K)
            poses[name].append((np.inf, np.inf) if T is None else geo.pose_errors(T, s.T_wc))
        # one error source replaced by the truth (cells without a label keep the prediction)
        d_exact = np.where(valid, gt_d, d)
        c_exact = np.where(valid[None], np.nan_to_num(gt_c), c)
        both = kabsch(c_exact, d_exact, np.where(valid, 1.0, 1e-9), uv, K)
        assert geo.pose_errors(both, s.T_wc)[0] < 1e-3, "exact maps must give the exact pose"
        for name, cc, dd in (("", c, d), ("exact-depth", c, d_exact), ("exact-coords", c_exact, d)):
            if name:  # the predicted weights, then each pair's own oracle weights
                poses[name].append(geo.pose_errors(kabsch(cc, dd, w, uv, K), s.T_wc))
            y = _cam_points(dd, uv, K)  # (N,3) camera points of this depth
            x_true = y @ s.T_wc[:3, :3].T + s.T_wc[:3, 3]
            r = np.linalg.norm(cc.reshape(3, -1).T - x_true, axis=1)  # each cell's residual at the true pose
            w_or = (1.0 / np.maximum(r, ORACLE_FLOOR_M) ** 2).reshape(w.shape)
            poses["oracle-weights" + (f" {name}" if name else "")].append(
                geo.pose_errors(kabsch(cc, dd, w_or, uv, K), s.T_wc)
            )
    ce, de, dr = np.concatenate(c_err), np.concatenate(d_err), np.concatenate(d_rel)
    return {
        "frames": len(frames),
        "coord_err_m": {"median": float(np.median(ce)), "p90": float(np.percentile(ce, 90))},
        "depth_err_m": {"median": float(np.median(de)), "p90": float(np.percentile(de, 90))},
        "depth_rel": {"median": float(np.median(dr)), "p90": float(np.percentile(dr, 90))},
        "effective_cells_median": float(np.median(n_eff)),
        "coherent_m": float(np.median(rigid)),  # median over frames of the best rigid motion's displacement
        "per_cell_noise_m": float(np.median(local)),  # median over frames of the error left around it
        "cells": int(w.size),
        "poses": {k: _pose_row(v) for k, v in poses.items()},
    }


def row(name: str, split: str, r: dict) -> str:
    p = r["poses"]

    def tr(k):
        return f"{p[k]['median_t_m']:.3f} / {p[k]['median_r_deg']:.2f}"

    return (
        f"| {name} | {split} | {r['coord_err_m']['median']:.3f} / {r['coord_err_m']['p90']:.3f} | "
        f"{r['depth_err_m']['median']:.3f} / {r['depth_err_m']['p90']:.3f} ({100 * r['depth_rel']['median']:.1f}%) | "
        f"{r['effective_cells_median']:.0f} of {r['cells']} | {r['coherent_m']:.3f} / {r['per_cell_noise_m']:.3f} | "
        f"{tr('kabsch-weighted')} | {tr('kabsch-uniform')} | "
        f"{tr('pnp-poselib')} | {tr('exact-depth')} | {tr('exact-coords')} | {tr('oracle-weights')} | "
        f"{tr('oracle-weights exact-depth')} | {tr('oracle-weights exact-coords')} |"
    )


HEADER = (
    "| run | split | coord err m (median / p90) | depth err m (median / p90, rel.) | effective cells | "
    "coherent / per-cell m | "
    "weighted Kabsch t / r | uniform | poselib | exact depth | exact coords | oracle weights | "
    "oracle w., exact depth | oracle w., exact coords |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True)
    ap.add_argument("--runs", nargs="+", required=True)
    ap.add_argument("--splits", nargs="+", default=["train", "test"])
    ap.add_argument("--max-frames", type=int, default=100, help="frames per split, evenly spaced (default 100)")
    ap.add_argument("--out", default="experiments/results/diagnose.json")
    a = ap.parse_args()
    results = {"data": str(a.data), "runs": {}}
    print(HEADER)
    for run in a.runs:
        loc = Localizer(run, "cpu")
        name = Path(run).name
        results["runs"][name] = {"run": str(run)}
        for split in a.splits:
            r = diagnose_split(loc, a.data, split, a.max_frames)
            results["runs"][name][split] = r
            print(row(name, split, r), flush=True)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    files.write_json(out, results)


if __name__ == "__main__":
    main()
