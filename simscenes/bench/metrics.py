"""Evaluation conventions, stated once: per-frame camera-centre error (m) and geodesic rotation
error (deg); a frame whose estimator failed counts as infinite error (never dropped); medians
and means include those infinities; recall = share of frames under both thresholds."""

from __future__ import annotations

import numpy as np
from scipy.stats import rankdata

from simscenes import geometry as geo
from simscenes.errors import DataError

INDOOR_THRESHOLDS = ((0.02, 2.0), (0.05, 5.0), (0.10, 5.0))
OUTDOOR_THRESHOLDS = ((0.25, 2.0), (0.5, 5.0), (5.0, 10.0))


def thresholds_for(scene_kind: str):
    return OUTDOOR_THRESHOLDS if scene_kind == "outdoor" else INDOOR_THRESHOLDS


def recall_key(t_m: float, r_deg: float) -> str:
    return f"{t_m * 100:g}cm_{r_deg:g}deg" if t_m < 1 else f"{t_m:g}m_{r_deg:g}deg"


def summarize(t_err: np.ndarray, r_err: np.ndarray, thresholds) -> dict:
    """Median / mean errors (inf-aware), recalls at each (m, deg) threshold, failure count."""
    t_err, r_err = np.asarray(t_err, float), np.asarray(r_err, float)
    n = len(t_err)
    if n == 0:
        raise DataError("no frames to summarize")
    return {
        "frames": n,
        "median_t_m": float(np.median(t_err)),
        "median_r_deg": float(np.median(r_err)),
        "mean_t_m": float(np.mean(t_err)),
        "mean_r_deg": float(np.mean(r_err)),
        "recall": {recall_key(a, b): float(np.mean((t_err <= a) & (r_err <= b))) for a, b in thresholds},
        "failures": int(np.sum(~np.isfinite(t_err))),
    }


#: "Nearest in pose" weighs rotation against position as 1 m per this many degrees.
DEG_PER_M = 30.0
REFERENCES = ("nearest-position", "nearest-pose")


def retrieval_references(T_map_N44: np.ndarray, T_query_M44: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per query, the errors (m, deg) of what image retrieval could at best return without
    refinement: the known pose of the mapping camera nearest to it by position
    (``nearest-position``), and nearest in pose, position plus 1 m per ``DEG_PER_M`` degrees
    (``nearest-pose``). A relocalizer that does not beat them does not localize from scene
    structure (Sattler et al., CVPR 2019)."""
    if len(T_map_N44) == 0 or len(T_query_M44) == 0:
        raise DataError("the retrieval references need mapping and query cameras")
    t, r = geo.pose_errors(np.asarray(T_map_N44)[None], np.asarray(T_query_M44)[:, None])  # (M, N) each
    rows = np.arange(len(T_query_M44))
    out = {}
    for name, score in zip(REFERENCES, (t, t + r / DEG_PER_M)):
        j = np.argmin(score, axis=1)
        out[name] = (t[rows, j], r[rows, j])
    return out


def roc_auc(scores: np.ndarray, positive: np.ndarray) -> float:
    """Area under the ROC curve of ``scores`` for labels ``positive`` (Mann-Whitney U; ties 1/2)."""
    scores, positive = np.asarray(scores, float).ravel(), np.asarray(positive, bool).ravel()
    n_pos, n_neg = int(positive.sum()), int((~positive).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    ranks = rankdata(scores)
    return float((ranks[positive].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def effective_cells(weights: np.ndarray) -> float:
    """Kish's effective number of cells of a weight map, (sum w)^2 / sum w^2: every cell for
    uniform weights, 1 when one cell holds all the weight (0 for an all-zero map)."""
    w = np.asarray(weights, float).ravel()
    sq = float((w * w).sum())
    return float(w.sum() ** 2 / sq) if sq > 0 else 0.0


def weight_diagnostics(weights: np.ndarray, occluder: np.ndarray) -> dict:
    """Mean predicted weight on occluder vs static cells, and ROC-AUC of (1 - w) for occluders."""
    w, occ = np.asarray(weights, float).ravel(), np.asarray(occluder, bool).ravel()
    return {
        "mean_weight_occluder": float(w[occ].mean()) if occ.any() else float("nan"),
        "mean_weight_static": float(w[~occ].mean()) if (~occ).any() else float("nan"),
        "auc_occluder": roc_auc(1.0 - w, occ),
        "cells_occluder": int(occ.sum()),
        "cells_static": int((~occ).sum()),
    }
