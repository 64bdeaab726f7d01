"""Run-to-run float spread of short training runs: 1 vs 2 DDP processes, and one process with 1 vs 2
torch threads (the same noise without DDP). The bound in tests/test_ddp.py is derived from it.

    python experiments/ddp_spread.py [--seeds 5] [--out experiments/results/ddp_spread.json]

Each run is 6 steps of configs/train/tiny.yaml (every loss term on, augmentation on, lr 1e-4) on
the tiny room; the result is the largest relative difference of any logged loss at each step.
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from simscenes.config import load_config
from simscenes.generate import generate
from simscenes.io import files

SETS = ["losses.pose_warmup_steps=0", "rotation_deg=10", "colour_jitter=0.1", "steps=6", "ckpt_every=2", "lr=1e-4"]


def train(data: Path, out: Path, seed: int, threads: int, *extra: str) -> np.ndarray:
    sets = [a for s in [*SETS, f"seed={seed}"] for a in ("--set", s)]
    cmd = [sys.executable, "-m", "simscenes.cli", "train", "tiny", "--data", str(data), "--out", str(out), "--quiet"]
    r = subprocess.run(
        [*cmd, *sets, *extra], capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": str(threads)}
    )
    if r.returncode:
        sys.exit(r.stderr[-2000:])
    with open(out / "losses.csv") as f:
        return np.array(
            [[float(v) for k, v in row.items() if k not in ("step", "seconds")] for row in csv.DictReader(f)]
        )


def spread(a: np.ndarray, b: np.ndarray) -> list[float]:
    return (np.abs(b - a) / np.maximum(np.abs(a), 1e-12)).max(1).tolist()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--out", default="experiments/results/ddp_spread.json")
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        data = generate(load_config("tiny"), tmp / "tiny", progress=False)
        for seed in range(a.seeds):
            one = {t: train(data, tmp / f"one-{seed}-{t}", seed, t) for t in (1, 2)}
            for t in (1, 2):
                two = train(data, tmp / f"two-{seed}-{t}", seed, t, "--nproc", "2")
                rows.append(
                    {"seed": seed, "compare": f"1 vs 2 processes, {t} thread(s)", "per_step": spread(one[t], two)}
                )
            rows.append({"seed": seed, "compare": "1 process, 1 vs 2 threads", "per_step": spread(one[1], one[2])})
            print(rows[-3:], flush=True)
    summary = {
        c: max(max(r["per_step"]) for r in rows if r["compare"].startswith(c))
        for c in ("1 vs 2 processes", "1 process")
    }
    summary["step_1_processes"] = max(r["per_step"][0] for r in rows if r["compare"].startswith("1 vs 2"))
    files.write_json(a.out, {"rows": rows, "max_relative": summary})
    print(summary)


if __name__ == "__main__":
    main()
