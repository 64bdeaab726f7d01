"""``simscenes evaluate``: every estimator on the same predictions, per frame and summarized."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from simscenes import geometry as geo
from simscenes.errors import ConfigError
from simscenes.io import files

from .data import FrameSource, collate
from .estimators import ESTIMATORS
from .localize import Localizer
from .metrics import effective_cells, summarize, thresholds_for, weight_diagnostics


def weight_overlays(samples, out_png: Path) -> None:
    """RGB with the predicted weight map as a heat map and occluders outlined (one row a frame)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(samples), 2, figsize=(7, 2.6 * len(samples)), squeeze=False)
    for ax, (rgb, w, occ, title) in zip(axes, samples):
        H, W = rgb.shape[:2]
        ax[0].imshow(rgb)
        if occ is not None and occ.any():
            ax[0].contour(occ, levels=[0.5], colors="red", linewidths=0.8)
        ax[0].set_title(title, fontsize=8)
        ax[1].imshow(rgb)
        im = ax[1].imshow(w, cmap="magma", vmin=0, vmax=1, alpha=0.65, extent=(0, W, H, 0), interpolation="nearest")
        fig.colorbar(im, ax=ax[1], fraction=0.046, label="weight")
        ax[1].set_title("predicted weights", fontsize=8)
        for a in ax:
            a.axis("off")
    fig.tight_layout()
    with files.atomic_path(out_png) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)


def evaluate(
    run, data, split: str, out, estimators=tuple(ESTIMATORS), device: str = "auto", thresholds=None, overlays: int = 0
) -> dict:
    """Write ``out/metrics.json``, ``out/frames.csv`` (and ``out/weights.png`` with ``overlays``
    frames, occluded ones first); return the metrics dict."""
    unknown = [e for e in estimators if e not in ESTIMATORS]
    if unknown:
        raise ConfigError(f"unknown estimators {unknown}; choose from {sorted(ESTIMATORS)}")
    loc = Localizer(run, device)
    src = FrameSource(data, split, loc.cfg.image_height, "dense", "observed", loc.cfg.seed)
    kind = src.ds.scene_kind
    thresholds = thresholds or thresholds_for(kind)
    rows, diag_w, diag_occ, n_eff = [], [], [], []
    errs = {e: [] for e in estimators}
    times = {e: [] for e in estimators}
    per_seq: dict = {}
    shown: list = []
    for q, i in src.frames():
        s = src.load(q, i)
        t0 = time.perf_counter()
        c, d, w = loc.predict(collate([s]))
        net_ms = 1000 * (time.perf_counter() - t0)
        c, d, w = c[0].cpu().numpy().astype(np.float64), d[0, 0].cpu().numpy().astype(np.float64), w[0, 0].cpu().numpy()
        n_eff.append(effective_cells(w))
        occ_full = None
        if src.ds.has_occluders(split, q):
            f = src.ds.frame(split, q, i)
            occ_full = f.occluder_mask
            diag_w.append(w.ravel())
            diag_occ.append(occ_full[np.ix_(src.rows, src.cols)].ravel())
        if overlays:
            shown.append((src.ds.frame(split, q, i).rgb, w, occ_full, f"{split}/{q}/{i}"))
        for e in estimators:
            t1 = time.perf_counter()
            T = ESTIMATORS[e](c, d, w, s.uv.astype(np.float64), s.K)
            ms = net_ms + 1000 * (time.perf_counter() - t1)
            te, re = (np.inf, np.inf) if T is None else (float(v) for v in geo.pose_errors(T, s.T_wc))
            errs[e].append((te, re))
            times[e].append(ms)
            per_seq.setdefault(e, {}).setdefault(q, []).append((te, re))
            rows.append(
                {
                    "estimator": e,
                    "split": split,
                    "seq": q,
                    "index": i,
                    "t_err_m": te,
                    "r_err_deg": re,
                    "ms": round(ms, 3),
                }
            )
    metrics = {
        "split": split,
        "scene_kind": kind,
        "thresholds": [list(t) for t in thresholds],
        "estimators": {},
        "per_sequence": {},
    }
    for e in estimators:
        a = np.array(errs[e])
        metrics["estimators"][e] = {**summarize(a[:, 0], a[:, 1], thresholds), "ms_per_frame": float(np.mean(times[e]))}
        metrics["per_sequence"][e] = {
            q: summarize(np.array(v)[:, 0], np.array(v)[:, 1], thresholds) for q, v in per_seq[e].items()
        }
    metrics["weight_spread"] = {  # how many cells the weighted Kabsch effectively uses
        "cells": int(w.size),
        "effective_cells_median": float(np.median(n_eff)),
        "effective_cells_p10": float(np.percentile(n_eff, 10)),
    }
    if diag_w:
        metrics["weights"] = weight_diagnostics(np.concatenate(diag_w), np.concatenate(diag_occ))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files.write_json(out / "metrics.json", metrics, sort_keys=False)
    files.write_csv(out / "frames.csv", rows, list(rows[0]))
    if overlays:
        shown.sort(key=lambda x: x[2] is None)  # frames with occluders first
        weight_overlays(shown[:overlays], out / "weights.png")
    return metrics
