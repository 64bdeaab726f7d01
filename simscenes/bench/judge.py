"""Judging poses: every method is judged by its poses files alone, against the dataset's poses.

``judge`` reads one poses file per estimator (``simscenes.bench.poses``; each must cover every frame of the
split once), computes per-frame camera-centre and rotation errors (a frame without a pose
counts as infinite error), and writes ``metrics.json`` (medians, means, recalls, failures,
ms/frame, per sequence) and ``frames.csv``. When the method left its weight maps
(``weights.npz``: our network's weight head), the evaluator adds what only it can know: how the
weights sit on the occluders of the test frames (``weights`` in metrics.json), the weights'
spread and saturation (``weight_spread``), and optional overlays (``weights.png``). It draws
``trajectories.png`` (a top view of the mapping cameras, the test path and each estimate by its
error) and ``errors.png`` (the error along each sequence, occluder coverage beside it;
``simscenes.bench.plots``). Beside the
estimators, ``references`` holds what retrieval could at best return (the pose of the mapping
camera nearest to each test camera, by position and in pose; ``metrics.retrieval_references``),
and each estimator says whether it ``beats_nearest_position``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from simscenes import geometry as geo
from simscenes.bench import plots
from simscenes.bench.poses import read_poses
from simscenes.io import files, gate
from simscenes.io.formats import load_dataset
from simscenes.scene import occluder_coverage

from .metrics import effective_cells, retrieval_references, summarize, thresholds_for, weight_diagnostics

WEIGHTS_FILE = "weights.npz"
SATURATED = 0.99  # share of cells at exactly 1.0 from which the weight head is reported saturated


def save_weights(path: Path, keys: list[tuple[str, str, int]], w_Nhw: np.ndarray, rows, cols) -> None:
    """A method's weight maps (N, h, w) on its label grid (cell-centre pixel ``rows``, ``cols`` of
    the dataset image), for the evaluator's weight diagnostics."""
    with files.atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(
            f, keys=np.array(["/".join(map(str, k)) for k in keys]), w=w_Nhw.astype(np.float32), rows=rows, cols=cols
        )


def _weights(path: Path):
    with np.load(path) as z:
        keys = [tuple(k.rsplit("/", 2)) for k in z["keys"]]
        return {(s, q, int(i)): w for (s, q, i), w in zip(keys, z["w"])}, z["rows"], z["cols"]


def saturated_fraction(w: np.ndarray) -> float:
    """Share of the cells of weight maps ``w`` whose weight is exactly 1.0 in float32: a sigmoid
    head passes no gradient there, and where every cell is at 1.0 weighted Kabsch is uniform Kabsch."""
    return float((np.asarray(w) == 1.0).mean())


def judge(
    poses: dict[str, Path], data, split: str, out, thresholds=None, overlays: int = 0, keep: bool = False
) -> dict:
    """Write ``out/metrics.json`` and ``out/frames.csv`` for the poses files ``{estimator: path}``
    of the frames of ``split`` of ``data``; return the metrics. ``keep``: also copy each poses file
    to ``out/poses/ESTIMATOR.txt`` once it has been judged (``simscenes view --eval`` reads them)."""
    out = gate.output_folder(out, [data])  # never written into the dataset judged against
    ds = load_dataset(data)
    kind = ds.scene_kind
    thresholds = thresholds or thresholds_for(kind)
    keys = [(split, q, i) for q in ds.sequences(split) for i in range(ds.num_frames(split, q))]
    truth = {(split, q, i): T for q in ds.sequences(split) for i, T in enumerate(ds.poses(split, q))}
    metrics = {"split": split, "scene_kind": kind, "thresholds": [list(t) for t in thresholds], "estimators": {},
               "per_sequence": {}}  # fmt: skip
    rows, estimates, t_err, r_err = [], {}, {}, {}
    for e, path in poses.items():
        got = read_poses(path, expect=keys)
        errs, per_seq, ms = [], {}, []
        estimates[e] = np.stack([np.full((4, 4), np.nan) if got[k][0] is None else got[k][0] for k in keys])
        for key in keys:
            T, t_ms = got[key]
            te, re = (np.inf, np.inf) if T is None else (float(v) for v in geo.pose_errors(T, truth[key]))
            errs.append((te, re))
            ms.append(t_ms)
            per_seq.setdefault(key[1], []).append((te, re))
            rows.append({"estimator": e, "split": key[0], "seq": key[1], "index": key[2], "t_err_m": te,
                         "r_err_deg": re, "ms": round(t_ms, 3)})  # fmt: skip
        a = np.array(errs)
        t_err[e], r_err[e] = a[:, 0], a[:, 1]
        timed = np.array(ms)[~np.isnan(ms)]
        metrics["estimators"][e] = {**summarize(a[:, 0], a[:, 1], thresholds),
                                    "ms_per_frame": float(np.median(timed)) if timed.size else float("nan"),
                                    "untimed_frames": int(len(ms) - timed.size)}  # fmt: skip
        metrics["per_sequence"][e] = {
            q: summarize(np.array(v)[:, 0], np.array(v)[:, 1], thresholds) for q, v in per_seq.items()
        }
    refs = _references(ds, split, keys, truth, thresholds)
    if refs:
        metrics["references"] = refs
        for r in metrics["estimators"].values():  # below the nearest mapping camera's error, or retrieval-level
            r["beats_nearest_position"] = r["median_t_m"] < refs["nearest-position"]["median_t_m"]
    weights = out / WEIGHTS_FILE
    if weights.is_file():
        metrics.update(_weight_metrics(ds, keys, weights, out, overlays))
    out.mkdir(parents=True, exist_ok=True)
    for e, path in poses.items() if keep else ():
        kept = out / "poses" / f"{e}.txt"
        if not kept.exists() or not kept.samefile(path):
            kept.parent.mkdir(exist_ok=True)
            files.atomic_write_text(kept, files.read_text(path))
    _plots(ds, split, keys, truth, estimates, t_err, r_err, out)
    files.write_csv(out / "frames.csv", rows, list(rows[0]), durable=True)
    files.write_json(out / "metrics.json", metrics, sort_keys=False, durable=True)  # last: a cell's "finished" marker
    return metrics


def judge_file(poses: Path, data, split: str, out, name: str | None = None) -> dict:
    """Judge one poses file (any method's, e.g. a tool's log turned by ``convert-poses``) against
    ``data``'s ``split``; once judged, a copy of it is kept as ``out/poses/NAME.txt``, as a run's
    judgement keeps its estimators'. Errors name the file the user gave; a refused file leaves no copy."""
    return judge({name or Path(poses).stem: Path(poses)}, data, split, out, keep=True)


def _plots(ds, split: str, keys, truth, estimates, t_err, r_err, out: Path) -> None:
    """``trajectories.png`` and ``errors.png`` of the judged frames."""
    T_true = np.stack([truth[k] for k in keys])
    mapping = "train" if "train" in ds.splits() else split  # the mapping cameras, where there are any
    T_map = np.concatenate([ds.poses(mapping, q) for q in ds.sequences(mapping)])
    plots.trajectories_png(ds, T_map, T_true, estimates, t_err, out / "trajectories.png")
    occluded = {q for q in ds.sequences(split) if ds.has_occluders(split, q)}
    coverage = {k: occluder_coverage(ds.raw(*k).instance) for k in keys if k[1] in occluded} if occluded else None
    plots.errors_png(keys, t_err, r_err, coverage, out / "errors.png")


def _references(ds, split: str, keys, truth, thresholds) -> dict:
    """The retrieval references (``metrics.retrieval_references``) of the judged frames against the
    dataset's training split, the mapping cameras; none when the judged split is that split."""
    if split == "train" or "train" not in ds.splits():
        return {}
    T_map = np.concatenate([ds.poses("train", q) for q in ds.sequences("train")])
    refs = retrieval_references(T_map, np.stack([truth[k] for k in keys]))
    return {name: summarize(t, r, thresholds) for name, (t, r) in refs.items()}


def _weight_metrics(ds, keys, path: Path, out: Path, overlays: int) -> dict:
    maps, rows, cols = _weights(path)
    n_eff, diag_w, diag_occ, shown = [], [], [], []
    for key in keys:
        w = maps[key]
        n_eff.append(effective_cells(w))
        s, q, i = key
        occ_full = None
        if ds.has_occluders(s, q):
            occ_full = ds.frame(s, q, i).occluder_mask
            diag_w.append(w.ravel())
            diag_occ.append(occ_full[np.ix_(rows, cols)].ravel())
        if overlays:
            shown.append((ds.raw(s, q, i).rgb, w, occ_full, f"{s}/{q}/{i}"))
    m = {"weight_spread": {"cells": int(maps[keys[0]].size), "effective_cells_median": float(np.median(n_eff)),
                           "effective_cells_p10": float(np.percentile(n_eff, 10)),
                           "saturated_fraction": saturated_fraction(np.stack([maps[k] for k in keys]))}}  # fmt: skip
    if diag_w:
        m["weights"] = weight_diagnostics(np.concatenate(diag_w), np.concatenate(diag_occ))
    if overlays:
        shown.sort(key=lambda x: x[2] is None)  # frames with occluders first
        weight_overlays(shown[:overlays], out / "weights.png")
    return m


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
