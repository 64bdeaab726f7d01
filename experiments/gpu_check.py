"""One-command GPU check of the `paper` preset (issue 15): s/step at 480x640, inference ms per
image beside the paper's 20.5 ms (GTX Titan X), and a short loss curve.

Usage: python experiments/gpu_check.py [--steps 300] [--out experiments/results/gpu_check.json]
Without a CUDA device it prints that it skipped and exits 0. ``--device cpu --size 80x64
--steps 3`` runs the same code path on a CPU (a smoke test; its timings mean nothing).

It generates the indoor room at the dataset size (2 training sequences, 1 test sequence) with
the local engine in a temporary folder, trains the paper preset (its AMP, channels-last and
DataLoader settings) with `simscenes_train`, and times the network and the weighted Kabsch of
one image. Writes the JSON, the loss curve as CSV and PNG beside it. Under 10 minutes on one
GPU with the defaults (the generation takes about a minute on 16 cores).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
PAPER_MS = 20.5  # the paper's inference time per image (GTX Titan X)


def _dataset(tmp: Path, w: int, h: int, frames: int) -> Path:
    from simscenes.config import load_config
    from simscenes.generate import generate

    cfg = load_config(
        ROOT / "configs/scenes/indoor.yaml",
        [
            f"camera.width={w}",
            f"camera.height={h}",
            "trajectory.train.sequences=2",
            f"trajectory.train.frames={frames}",
            "trajectory.test.sequences=1",
            f"trajectory.test.frames={max(4, frames // 4)}",
        ],
    )
    out = tmp / "ds"
    generate(cfg, out, workers=min(8, os.cpu_count() or 1), progress=False)
    return out


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _inference_ms(tr, repeats: int) -> dict:
    """Median ms for one image: the network alone, and network + weighted Kabsch."""
    from simscenes_train import losses as L
    from simscenes_train.data import collate
    from simscenes_train.trainer import network_maps

    b = tr._to_device(collate([tr.batches.sample(*tr.source.frames()[0])]))
    tr.model.eval()
    net, full = [], []
    with torch.no_grad():
        for k in range(repeats + 5):
            _sync(tr.device)
            t0 = time.perf_counter()
            c, d, w = network_maps(tr.model, b["image"], tr.cfg.amp)
            _sync(tr.device)
            t1 = time.perf_counter()
            L.predicted_pose(c + tr.mean_t[None, :, None, None], d, w, b["uv"], b["K"])
            _sync(tr.device)
            t2 = time.perf_counter()
            if k >= 5:  # warm-up: kernels chosen, allocator filled
                net.append(t1 - t0)
                full.append(t2 - t0)
    return {"network_ms": 1e3 * float(np.median(net)), "network_and_kabsch_ms": 1e3 * float(np.median(full))}


def _plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    steps = [int(r["step"]) for r in rows]
    for k in ("total", "l3d", "ld", "pose", "along", "across"):
        ax.plot(steps, [float(r[k]) for r in rows], label=k)
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("loss")
    ax.legend(fontsize=7, ncol=3)
    ax.set_title("paper preset, 480x640 (gpu_check)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--frames", type=int, default=40, help="frames per training sequence")
    ap.add_argument("--size", default="640x480", help="dataset (and network input) size WxH")
    ap.add_argument("--device", default="cuda", choices=["cuda", "cpu"])
    ap.add_argument("--out", type=Path, default=ROOT / "experiments/results/gpu_check.json")
    args = ap.parse_args(argv)
    if args.device == "cuda" and not torch.cuda.is_available():
        print("gpu_check: no CUDA device visible; skipped (nothing written)")
        return 0
    from simscenes_train.config import load_train_config
    from simscenes_train.trainer import Trainer

    w, h = map(int, args.size.split("x"))
    tmp = Path(tempfile.mkdtemp(prefix="gpu_check-"))
    try:
        t0 = time.perf_counter()
        data = _dataset(tmp, w, h, args.frames)
        gen_s = time.perf_counter() - t0
        sets = [f"steps={args.steps}", f"image_height={h}", f"device={args.device}", "eval_every=0", "log_every=10"]
        cfg = load_train_config(ROOT / "configs/train/paper.yaml", [*sets, f"ckpt_every={args.steps}"])
        tr = Trainer(cfg, data, tmp / "run", progress=False)
        t0 = time.perf_counter()
        tr.train()
        train_s = time.perf_counter() - t0
        with open(tmp / "run/losses.csv") as f:
            rows = list(csv.DictReader(f))
        secs = np.diff([float(r["seconds"]) for r in rows])
        warm = min(10, len(secs) // 2)
        infer = _inference_ms(tr, repeats=50 if args.device == "cuda" else 3)
        device = torch.cuda.get_device_name() if args.device == "cuda" else platform.processor() or "cpu"
        result = {
            "device": device,
            "date": time.strftime("%Y-%m-%d"),
            "command": "python experiments/gpu_check.py " + " ".join(argv if argv is not None else sys.argv[1:]),
            "torch": torch.__version__,
            "cuda": torch.version.cuda,
            "input": f"{h}x{w}",
            "batch": f"{cfg.sequences_per_batch} x {cfg.frames_per_sequence}",
            "amp": cfg.amp,
            "channels_last": cfg.channels_last,
            "loader_workers": cfg.loader_workers,
            "generation_s": round(gen_s, 1),
            "train_s": round(train_s, 1),
            "s_per_step_median": float(np.median(secs[warm:])) if len(secs) > warm else None,
            **infer,
            "paper_inference_ms": PAPER_MS,
            "loss_first": {k: float(rows[0][k]) for k in ("total", "l3d", "ld", "pose")},
            "loss_last": {k: float(rows[-1][k]) for k in ("total", "l3d", "ld", "pose")},
        }
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1) + "\n")
        shutil.copy(tmp / "run/losses.csv", args.out.with_suffix(".losses.csv"))
        _plot(rows, args.out.with_suffix(".png"))
        print(json.dumps(result, indent=1))
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main())
