"""Occluder coverage steering: achieved coverage per test sequence with distance/bearing steering
alone vs with size/kind steering (issue 20), on the occlusion sweep's `cpu` test sets.

Usage: python experiments/coverage.py [--targets 0.1 0.2 0.4]
Writes experiments/results/coverage.json. Coverage is measured with full-resolution exact casts
at every 5th frame (the steering itself casts at 1/4 resolution).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from simscenes.config import load_config
from simscenes.planning import plan
from simscenes.renderers import GroundTruthCaster
from simscenes.scene import occluder_mask
from simscenes.scenegen import occluders

ROOT = Path(__file__).resolve().parents[1]
COUNT = {0.1: 2, 0.2: 2, 0.4: 3}  # occluders per test sequence, as in configs/ablations/occlusion.yaml


def achieved(target: float, grow: bool) -> dict:
    cfg = load_config(
        ROOT / "configs/scenes/indoor.yaml",
        [
            "trajectory.train.sequences=4", "trajectory.train.frames=100", "trajectory.test.sequences=2",
            "trajectory.test.frames=50", f"occluders.count={COUNT.get(target, 2)}", "occluders.splits=test",
            f"occluders.coverage_target={target}",
        ],
    )  # fmt: skip
    keep = occluders._steer_size
    if not grow:
        occluders._steer_size = lambda scene, objects, *a: objects
    try:
        t0 = time.perf_counter()
        scene, K, plans = plan(cfg)
        secs = time.perf_counter() - t0
    finally:
        occluders._steer_size = keep
    caster = GroundTruthCaster(scene)
    out = {"plan_seconds": round(secs, 1)}
    for sp in (p for p in plans if p.split == "test"):
        caster.set_dynamic(sp.occluders)
        cov = [
            occluder_mask(caster.cast(K, T, 120, 160, t).instance).mean()
            for T, t in zip(sp.poses[::5], sp.timestamps[::5])
        ]
        out[sp.name] = {"mean": float(np.mean(cov)), "kinds": [o.kind for o in sp.occluders]}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--targets", type=float, nargs="+", default=[0.1, 0.2, 0.4])
    args = ap.parse_args()
    res = {
        "machine": f"{platform.node()} {platform.machine()} {os.cpu_count()} cores",
        "date": time.strftime("%Y-%m-%d"),
        "command": "python experiments/coverage.py --targets " + " ".join(map(str, args.targets)),
        "targets": {
            str(t): {"distance_only": achieved(t, False), "with_size": achieved(t, True)} for t in args.targets
        },
    }
    print(json.dumps(res, indent=1))
    (ROOT / "experiments/results/coverage.json").write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
