"""The shipped pretrained encoder on scenes it never saw: per-scene heads (`cpu-frozen`, frozen
encoder, buffered features) on the frozen bench scenes, one texture style / scale each.

Usage: python experiments/encoder.py [--steps 3000] [--scenes room-rich room-plain room-repeated street]
Writes experiments/results/encoder.json: per scene the whole `train` wall time (buffer included),
the test-split median errors of weighted / uniform Kabsch, and the recall at 10 cm / 5 deg.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SIM = [sys.executable, "-m", "simscenes.cli"]


def run(scene: str, steps: int, tmp: Path) -> dict:
    data, runs = tmp / f"{scene}-data", tmp / f"{scene}-run"
    subprocess.run([*SIM, "generate", str(ROOT / f"configs/bench/{scene}.yaml"), "--out", str(data), "--quiet",
                    "--workers", "2"], check=True)  # fmt: skip
    t0 = time.perf_counter()
    subprocess.run([*SIM, "train", str(ROOT / "configs/train/cpu-frozen.yaml"), "--data", str(data), "--out", str(runs),
                    "--quiet", "--set", f"steps={steps}", "--set", "eval_every=0"], check=True)  # fmt: skip
    train_s = time.perf_counter() - t0
    ev = tmp / f"{scene}-eval"
    est = ["--estimator", "kabsch-weighted", "--estimator", "kabsch-uniform"]
    subprocess.run(
        [*SIM, "evaluate", str(runs), "--data", str(data), "--out", str(ev), *est], check=True, capture_output=True
    )
    m = json.loads((ev / "metrics.json").read_text())["estimators"]
    return {
        "train_seconds": round(train_s, 1),
        **{f"{k}_median": [round(v["median_t_m"], 3), round(v["median_r_deg"], 2)] for k, v in m.items()},
        "recall": m["kabsch-weighted"]["recall"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--scenes", nargs="+", default=["room-rich", "room-plain", "room-repeated", "street"])
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        res = {s: run(s, args.steps, Path(d)) for s in args.scenes}
    out = {
        "machine": f"{platform.node()} {platform.machine()} {os.cpu_count()} cores",
        "date": time.strftime("%Y-%m-%d"),
        "command": f"python experiments/encoder.py --steps {args.steps} --scenes {' '.join(args.scenes)}",
        "scenes": res,
    }
    print(json.dumps(out, indent=1))
    (ROOT / "experiments/results/encoder.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
