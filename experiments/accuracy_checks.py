"""Eval-only checks of a trained run on its dataset's test split (issue "accuracy, second round"):
what each suspected cause of a retrieval-level error does, without training again.

1. per-cell coordinate error against the cell's true depth (bins);
2. each test camera's error projected on the direction to its nearest mapping camera (a pull
   toward it, ratio near 1, is memorisation; 0 is none);
3. the test split with batch-norm statistics re-estimated on the mapping frames (every layer's,
   and the adapted block's alone);
4. the test frames under an image gain of 0.8 and 1.25 (the scenes' lighting spans 0.86-1.30);
5. PnP's inlier threshold scaled to the image size (10 px is DSAC*'s at 640 px; 2.5 px here).

    python experiments/accuracy_checks.py --run RUN --data DS --out experiments/results/checks_NAME.json

Prints a Markdown table; writes the numbers as JSON.
"""

from __future__ import annotations

import argparse
import copy
from pathlib import Path

import numpy as np
import torch

from simscenes import geometry as geo
from simscenes.io import files
from simscenes.io.formats import load_dataset
from simscenes_train import estimators as est
from simscenes_train.data import InputGrid
from simscenes_train.encoder import frozen_start
from simscenes_train.localize import Localizer

DEPTH_BINS = (0.0, 1.5, 3.0, 5.0, np.inf)


def _summary(errs) -> dict:
    e = np.array(errs, float)
    ok = (e[:, 0] <= 0.10) & (e[:, 1] <= 5.0)
    return {"median_t_m": float(np.median(e[:, 0])), "median_r_deg": float(np.median(e[:, 1])),
            "recall_10cm_5deg": float(ok.mean())}  # fmt: skip


def _frames(ds, split):
    return [(split, q, i) for q in ds.sequences(split) for i in range(ds.num_frames(split, q))]


def _predict(loc, grid, rgb):
    c, d, w = loc.predict({"image": torch.from_numpy(grid.image(rgb))[None]})
    return (c[0].cpu().numpy().astype(np.float64), d[0, 0].cpu().numpy().astype(np.float64),
            w[0, 0].cpu().numpy().astype(np.float64))  # fmt: skip


def _poses(loc, ds, grid, keys, gain=1.0, estimators=("kabsch-weighted",)) -> dict:
    out = {e: [] for e in estimators}
    for k in keys:
        f = ds.raw(*k)
        rgb = np.clip(f.rgb.astype(np.float64) * gain, 0, 255).astype(np.uint8) if gain != 1.0 else f.rgb
        c, d, w = _predict(loc, grid, rgb)
        for e in estimators:
            T = est.ESTIMATORS[e](c, d, w, grid.uv.astype(np.float64), grid.K(f.K))
            out[e].append(T)
    return out


def _errors(Ts, ds, keys):
    return [(np.inf, np.inf) if T is None else geo.pose_errors(T, ds.raw(*k).T_wc) for T, k in zip(Ts, keys)]


def recalibrated(loc, ds, grid, keys, adapted_only: bool = False) -> Localizer:
    """A copy of ``loc`` whose batch-norm statistics are the mapping frames' (cumulative average):
    every layer's, or (``adapted_only``) only those of the blocks trained with the heads, the frozen
    encoder's staying those its features were buffered with."""
    new = copy.copy(loc)
    new.model = copy.deepcopy(loc.model)
    start = frozen_start(new.model, loc.cfg.adapt_blocks) if loc.cfg.encoder == "pretrained" else 0
    skip = {id(m) for j in range(start) for m in new.model.blocks[j].modules()} if adapted_only else set()
    if adapted_only:  # the stem before the blocks is frozen too
        heads = ("blocks.", "coords", "depth", "weights")
        skip |= {id(m) for n, m in new.model.named_modules() if not n.startswith(heads)}
    bns = [m for m in new.model.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm) and id(m) not in skip]
    for m in bns:
        m.reset_running_stats()
        m.momentum = None
        m.train()
    with torch.no_grad():
        for n in range(0, len(keys), 16):
            img = np.stack([grid.image(ds.raw(*k).rgb) for k in keys[n : n + 16]])
            new.model(torch.from_numpy(img).to(loc.device))
    new.model.eval()
    return new


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    loc = Localizer(a.run, "cpu")
    ds = load_dataset(a.data)
    grid = InputGrid.of(*ds.image_size, loc.cfg.image_height)
    test, mapping = _frames(ds, "test"), _frames(ds, "train")
    res = {"run": a.run, "data": a.data, "frames": len(test)}

    # 1. per-cell coordinate error by true depth
    errs, depth = [], []
    for k in test:
        f = ds.frame(*k)
        c, _, _ = _predict(loc, grid, f.rgb)
        gt = f.observed_coords[np.ix_(grid.rows, grid.cols)].transpose(2, 0, 1).astype(np.float64)
        z = f.observed_depth[np.ix_(grid.rows, grid.cols)]
        ok = (z > 0) & np.isfinite(gt).all(0)
        errs.append(np.linalg.norm(c - np.nan_to_num(gt), axis=0)[ok])
        depth.append(z[ok])
    errs, depth = np.concatenate(errs), np.concatenate(depth)
    res["cell_error_by_depth"] = [
        {
            "depth_m": [lo, None if hi == np.inf else hi],
            "cells": int(m.sum()),
            "median_err_m": float(np.median(errs[m])) if m.any() else None,
            "median_err_per_m_depth": float(np.median(errs[m] / depth[m])) if m.any() else None,
        }  # fmt: skip
        for lo, hi in zip(DEPTH_BINS[:-1], DEPTH_BINS[1:])
        for m in [(depth >= lo) & (depth < hi)]
    ]

    # 2. the error's pull toward the nearest mapping camera
    base = _poses(loc, ds, grid, test, estimators=tuple(est.ESTIMATORS))
    C_map = np.stack([ds.raw(*k).T_wc[:3, 3] for k in mapping])
    pulls, lateral = [], []
    for T, k in zip(base["kabsch-weighted"], test):
        c_true = ds.raw(*k).T_wc[:3, 3]
        near = C_map[np.argmin(np.linalg.norm(C_map - c_true, axis=1))]
        dvec = near - c_true
        dist = np.linalg.norm(dvec)
        e = T[:3, 3] - c_true
        along = float(e @ dvec / dist)
        pulls.append(along / dist)
        lateral.append(float(np.linalg.norm(e - along * dvec / dist)))
    res["pull_to_nearest_mapping_camera"] = {
        "median_ratio": float(np.median(pulls)),  # error along the direction / distance to that camera
        "share_toward": float(np.mean(np.array(pulls) > 0)),
        "median_lateral_m": float(np.median(lateral)),
    }
    res["baseline"] = {e: _summary(_errors(Ts, ds, test)) for e, Ts in base.items()}

    # 3. batch statistics re-estimated on the mapping frames
    bn = recalibrated(loc, ds, grid, mapping)
    res["bn_recalibrated"] = _summary(_errors(_poses(bn, ds, grid, test)["kabsch-weighted"], ds, test))
    bn = recalibrated(loc, ds, grid, mapping, adapted_only=True)
    res["bn_recalibrated_adapted"] = _summary(_errors(_poses(bn, ds, grid, test)["kabsch-weighted"], ds, test))

    # 4. image gain
    res["gain"] = {str(g): _summary(_errors(_poses(loc, ds, grid, test, gain=g)["kabsch-weighted"], ds, test))
                   for g in (0.8, 1.25)}  # fmt: skip

    # 5. PnP threshold scaled to the image size
    scaled = est.PNP_THRESHOLD_PX * grid.in_hw[1] / 640.0
    res["pnp_threshold"] = {}
    for thr in (est.PNP_THRESHOLD_PX, scaled):
        est.PNP_THRESHOLD_PX = thr
        got = _poses(loc, ds, grid, test, estimators=("pnp-ransac", "pnp-poselib"))
        res["pnp_threshold"][f"{thr:g}px"] = {e: _summary(_errors(Ts, ds, test)) for e, Ts in got.items()}

    def cells(r: dict) -> str:
        return f"{r['median_t_m']:.3f} / {r['median_r_deg']:.2f} | {r['recall_10cm_5deg']:.0%}"

    print("| check | median t (m) / r (deg) | recall 10 cm / 5 deg |\n|---|---|---|")
    print(f"| as trained | {cells(res['baseline']['kabsch-weighted'])} |")
    print(f"| BN stats from mapping frames, every layer | {cells(res['bn_recalibrated'])} |")
    print(f"| BN stats from mapping frames, adapted block only | {cells(res['bn_recalibrated_adapted'])} |")
    for g, r in res["gain"].items():
        print(f"| image gain {g} | {cells(r)} |")
    for thr, rr in res["pnp_threshold"].items():
        for e, r in rr.items():
            print(f"| {e} at {thr} | {cells(r)} |")
    p = res["pull_to_nearest_mapping_camera"]
    print(f"pull toward the nearest mapping camera: median ratio {p['median_ratio']:.2f}, "
          f"{p['share_toward']:.0%} toward, lateral {p['median_lateral_m']:.3f} m")  # fmt: skip
    for row in res["cell_error_by_depth"]:
        print(f"cells at depth {row['depth_m']}: {row['cells']}, median error {row['median_err_m']}")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    files.write_json(out, res)


if __name__ == "__main__":
    main()
