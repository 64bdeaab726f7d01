"""``simscenes evaluate RUN``: our network's run localized by every estimator on the same
predictions (``method.py``), each judged by its poses (``simscenes.bench.judge``).
``simscenes localize``: the same prediction path for one estimator, its poses file alone."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from simscenes.bench.judge import judge
from simscenes.bench.methods.views import dataset_queries
from simscenes.bench.poses import read_poses
from simscenes.errors import ConfigError
from simscenes.io import files, gate
from simscenes.io.formats import load_dataset

from .config import TrainConfig
from .estimators import ESTIMATORS
from .method import ScrPaper
from .trainer import load_checkpoint


def evaluate(
    run, data, split: str, out, estimators=tuple(ESTIMATORS), device: str = "auto", thresholds=None, overlays: int = 0
) -> dict:
    """Write ``out/metrics.json``, ``out/frames.csv``, ``out/poses/ESTIMATOR.txt`` and
    ``out/weights.npz`` (and ``out/weights.png`` with ``overlays`` frames, occluded ones first);
    return the metrics dict."""
    unknown = [e for e in estimators if e not in ESTIMATORS]
    if unknown:
        raise ConfigError(f"unknown estimators {unknown}; choose from {sorted(ESTIMATORS)}")
    cfg = TrainConfig.parse(load_checkpoint(Path(run) / "checkpoint.pt")["config"], f"{run}/checkpoint.pt")
    method = ScrPaper(cfg, estimators, device=device)
    poses = method.localize(dataset_queries(load_dataset(data), split), Path(run), Path(out))
    return judge(poses, data, split, out, thresholds, overlays)


def localize(
    run, data, split: str, out, device: str = "auto", estimator: str = "kabsch-weighted", overwrite: bool = False
) -> dict:
    """Write ``estimator``'s poses file of ``split`` (``simscenes.bench.poses``) to ``out`` (a new
    file outside ``data``, or ``overwrite``); return the frame count and the median
    errors against the dataset's poses."""
    import shutil
    import tempfile

    from simscenes import geometry as geo

    gate.output_file(out, [data], overwrite)
    cfg = TrainConfig.parse(load_checkpoint(Path(run) / "checkpoint.pt")["config"], f"{run}/checkpoint.pt")
    ds = load_dataset(data)
    with tempfile.TemporaryDirectory(prefix="simscenes-localize-") as tmp:
        got = ScrPaper(cfg, (estimator,), device=device).localize(dataset_queries(ds, split), Path(run), Path(tmp))
        with files.atomic_path(out) as part:
            shutil.copyfile(got[estimator], part)
    truth = {q: ds.poses(split, q) for q in ds.sequences(split)}  # each sequence's poses read once
    errs = []
    for (_, q, i), (T, _) in read_poses(out).items():
        errs.append((float("inf"), float("inf")) if T is None else geo.pose_errors(T, truth[q][i]))
    e = np.array(errs)
    return {"frames": len(e), "median_t_m": float(np.median(e[:, 0])), "median_r_deg": float(np.median(e[:, 1]))}
