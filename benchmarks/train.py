"""Training and inference cost: s/step with the real data pipeline vs the same steps on
pre-loaded tensors, inference latency, and weighted Kabsch vs OpenCV solvePnPRansac
(2000 iterations) on the same predicted correspondences.

Usage: python benchmarks/train.py [--steps 6] [--presets cpu-small paper]
Writes benchmarks/results/train.json. Generates small datasets in a temporary folder.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from simscenes.config import load_config
from simscenes.generate import generate
from simscenes_train import estimators
from simscenes_train.config import load_train_config
from simscenes_train.trainer import Trainer, forward_losses

ROOT = Path(__file__).resolve().parents[1]
PRESET_SIZE = {"cpu-small": (160, 120), "paper": (640, 480)}


def _dataset(tmp: Path, w: int, h: int) -> Path:
    cfg = load_config(
        ROOT / "configs/scenes/indoor.yaml",
        [
            f"camera.width={w}",
            f"camera.height={h}",
            "trajectory.train.frames=24",
            "trajectory.test.frames=8",
            "trajectory.train.sequences=2",
            "trajectory.test.sequences=1",
        ],
    )
    out = tmp / f"ds{w}x{h}"
    generate(cfg, out, workers=2, progress=False)
    return out


def step_costs(preset: str, data: Path, steps: int, tmp: Path) -> dict:
    cfg = load_train_config(ROOT / f"configs/train/{preset}.yaml", ["eval_every=0", f"steps={steps + 1}"])
    tr = Trainer(cfg, data, tmp / f"run-{preset}", progress=False)
    tr.train(stop_after=1)  # warm-up (first batch, allocator)
    t0 = time.perf_counter()
    tr.train(stop_after=steps)
    pipeline = (time.perf_counter() - t0) / steps
    batch = tr.batch(0)
    t0 = time.perf_counter()
    for _ in range(steps):
        total, _ = forward_losses(tr.net, batch, cfg, tr.mean_t, tr.pairs, 1.0)
        tr.opt.zero_grad(set_to_none=True)
        total.backward()
        tr.opt.step()
    preloaded = (time.perf_counter() - t0) / steps
    tr.model.eval()
    img = batch["image"][:1]
    with torch.no_grad():
        tr.model(img)
        t0 = time.perf_counter()
        for _ in range(5):
            tr.model(img)
    infer_ms = 1000 * (time.perf_counter() - t0) / 5
    with torch.no_grad():
        c, d, w = tr.model(img)
    maps = (
        c[0].numpy().astype(np.float64) + tr.mean[:, None, None],
        d[0, 0].numpy().astype(np.float64),
        w[0, 0].numpy().astype(np.float64),
        batch["uv"][0].numpy().astype(np.float64),
        batch["K"][0].numpy(),
    )
    return {
        "preset": preset,
        "input": list(batch["image"].shape[-2:]),
        "params": sum(p.numel() for p in tr.model.parameters()),
        "batch": cfg.sequences_per_batch * cfg.frames_per_sequence,
        "s_per_step_pipeline": pipeline,
        "s_per_step_preloaded": preloaded,
        "pipeline_ratio": pipeline / preloaded,
        "inference_ms_per_image": infer_ms,
        "_maps": maps,
    }


def solver_costs(maps, reps: int = 20) -> dict:
    def timed(f):
        f()
        t0 = time.perf_counter()
        for _ in range(reps):
            f()
        return 1000 * (time.perf_counter() - t0) / reps

    kab = timed(lambda: estimators.kabsch(*maps))
    pnp = timed(lambda: estimators.pnp_ransac(*maps))
    return {"correspondences": int(maps[1].size), "kabsch_ms": kab, "pnp_ransac_2000_ms": pnp, "speedup": pnp / kab}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=6, help="timed steps per measurement")
    ap.add_argument("--presets", nargs="+", default=["cpu-small", "paper"])
    ap.add_argument("--out", default=str(ROOT / "benchmarks/results/train.json"))
    args = ap.parse_args()
    rows, solvers = [], []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for preset in args.presets:
            data = _dataset(tmp, *PRESET_SIZE[preset])
            row = step_costs(preset, data, args.steps, tmp)
            maps = row.pop("_maps")
            solvers.append({"preset": preset, **solver_costs(maps)})
            rows.append(row)
            print(json.dumps(row), json.dumps(solvers[-1]), flush=True)
    out = {
        "machine": f"{platform.node()} {platform.machine()} {os.cpu_count()} cores, torch {torch.__version__}, "
        f"{torch.get_num_threads()} threads",
        "date": time.strftime("%Y-%m-%d"),
        "command": f"python benchmarks/train.py --steps {args.steps} --presets {' '.join(args.presets)}",
        "steps": rows,
        "solvers": solvers,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
