"""What durable (fsync'd) writes cost generation: the same dataset generated with no fsync at
all (before 2026-12-21), as shipped (only ``dataset.json``, the completion marker, is fsync'd),
with every frame's ``meta.json`` fsync'd too, and with every file fsync'd; rounds interleaved in
one run, so the ratios compare like with like on the same disk.

Usage: python experiments/fsync_cost.py [--config demo] [--rounds 3] [--set key=value ...]
Writes experiments/results/fsync_cost.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

from simscenes.config import load_config
from simscenes.generate import generate
from simscenes.io import files

ROOT = Path(__file__).resolve().parents[1]
MODES = ("none", "shipped", "frame-markers", "every-file")


def _run(cfg, mode: str, work: Path) -> float:
    """Seconds to generate ``cfg`` afresh with mode's fsync policy (one worker, this process)."""
    orig = files.atomic_path

    def patched(path, durable=False):
        if mode == "none":
            return orig(path, False)
        every = mode == "every-file" or (mode == "frame-markers" and Path(path).name.endswith(".meta.json"))
        return orig(path, durable or every)

    files.atomic_path = patched
    try:
        t0 = time.perf_counter()
        generate(cfg, work / mode, progress=False, overwrite=True)
        return time.perf_counter() - t0
    finally:
        files.atomic_path = orig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="demo")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    args = ap.parse_args()
    cfg = load_config(args.config, args.overrides)
    times = {m: [] for m in MODES}
    with tempfile.TemporaryDirectory(dir=ROOT) as tmp:  # the checkout's disk, as a user's --out
        _run(cfg, "none", Path(tmp))  # warm-up: kernels compiled, caches filled
        for _ in range(args.rounds):
            for m in MODES:
                times[m].append(_run(cfg, m, Path(tmp)))
        frames = json.loads((Path(tmp) / "shipped" / "dataset.json").read_text())["stats"]["frames"]
    med = {m: statistics.median(v) for m, v in times.items()}
    res = {
        "config": args.config,
        "overrides": args.overrides,
        "frames": frames,
        "seconds": times,
        "median_s": med,
        "cost_vs_none": {m: med[m] / med["none"] - 1 for m in MODES},
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "date": time.strftime("%Y-%m-%d"),
        "command": "python experiments/fsync_cost.py " + " ".join(f"--set {o}" for o in args.overrides),
    }
    out = ROOT / "experiments/results/fsync_cost.json"
    out.write_text(json.dumps(res, indent=1) + "\n")
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
