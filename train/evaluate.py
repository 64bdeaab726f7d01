"""``simscenes evaluate``: every estimator on the same predictions, per frame and summarized."""
from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np

from simscenes import geometry as geo

from .data import FrameSource, collate
from .estimators import ESTIMATORS
from .localize import Localizer
from .metrics import summarize, thresholds_for, weight_diagnostics


def evaluate(run, data, split: str, out, estimators=tuple(ESTIMATORS), device: str = "auto",
             thresholds=None) -> dict:
    """Write ``out/metrics.json`` and ``out/frames.csv``; return the metrics dict."""
    unknown = [e for e in estimators if e not in ESTIMATORS]
    if unknown:
        raise ValueError(f"unknown estimators {unknown}; choose from {sorted(ESTIMATORS)}")
    loc = Localizer(run, device)
    src = FrameSource(data, split, loc.cfg.image_height, "dense", "observed", loc.cfg.seed)
    kind = src.ds.meta["config"]["scene"]["kind"]
    thresholds = thresholds or thresholds_for(kind)
    rows, diag_w, diag_occ = [], [], []
    errs = {e: [] for e in estimators}
    times = {e: [] for e in estimators}
    per_seq: dict = {}
    for q, i in src.frames():
        s = src.load(q, i)
        t0 = time.perf_counter()
        c, d, w = loc.predict(collate([s]))
        net_ms = 1000 * (time.perf_counter() - t0)
        c, d, w = c[0].cpu().numpy().astype(np.float64), d[0, 0].cpu().numpy().astype(np.float64), w[0, 0].cpu().numpy()
        if src.ds.has_occluders(split, q):
            f = src.ds.frame(split, q, i)
            diag_w.append(w.ravel())
            diag_occ.append(f.occluder_mask[np.ix_(src.rows, src.cols)].ravel())
        for e in estimators:
            t1 = time.perf_counter()
            T = ESTIMATORS[e](c, d, w, s.uv.astype(np.float64), s.K)
            ms = net_ms + 1000 * (time.perf_counter() - t1)
            te, re = (np.inf, np.inf) if T is None else (float(v) for v in geo.pose_errors(T, s.T_wc))
            errs[e].append((te, re))
            times[e].append(ms)
            per_seq.setdefault(e, {}).setdefault(q, []).append((te, re))
            rows.append({"estimator": e, "split": split, "seq": q, "index": i, "t_err_m": te, "r_err_deg": re,
                         "ms": round(ms, 3)})
    metrics = {"split": split, "scene_kind": kind, "thresholds": [list(t) for t in thresholds], "estimators": {},
               "per_sequence": {}}
    for e in estimators:
        a = np.array(errs[e])
        metrics["estimators"][e] = {**summarize(a[:, 0], a[:, 1], thresholds), "ms_per_frame": float(np.mean(times[e]))}
        metrics["per_sequence"][e] = {q: summarize(np.array(v)[:, 0], np.array(v)[:, 1], thresholds)
                                      for q, v in per_seq[e].items()}
    if diag_w:
        metrics["weights"] = weight_diagnostics(np.concatenate(diag_w), np.concatenate(diag_occ))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / ".metrics.json.tmp"
    tmp.write_text(json.dumps(metrics, indent=1, default=float) + "\n")
    tmp.replace(out / "metrics.json")
    with open(out / ".frames.csv.tmp", "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=list(rows[0]))
        wr.writeheader()
        wr.writerows(rows)
    (out / ".frames.csv.tmp").replace(out / "frames.csv")
    return metrics
