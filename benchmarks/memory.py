"""In-memory rendering speed (``simscenes.render``): frames/s at a size, raster backend.

Usage: python benchmarks/memory.py [--size 160x120] [--frames 100]
Writes benchmarks/results/memory.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

import simscenes
from simscenes import geometry as geo

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--size", default="160x120")
    ap.add_argument("--frames", type=int, default=100)
    args = ap.parse_args()
    w, h = map(int, args.size.split("x"))
    t0 = time.perf_counter()
    scene = simscenes.build_scene(ROOT / "configs/scenes/indoor.yaml")
    build_s = time.perf_counter() - t0
    poses = np.concatenate([p.poses for p in scene.plans])[: args.frames]
    K = geo.intrinsics_from_fov(w, h, 60.0)
    simscenes.render(scene, poses[:1], K, (h, w))  # renderers built, kernels compiled
    t0 = time.perf_counter()
    frames = simscenes.render(scene, poses, K, (h, w))
    fps = len(frames) / (time.perf_counter() - t0)
    out = {
        "machine": f"{platform.node()} {platform.machine()} {os.cpu_count()} cores",
        "date": time.strftime("%Y-%m-%d"),
        "command": f"python benchmarks/memory.py --size {args.size} --frames {args.frames}",
        "scene": "configs/scenes/indoor.yaml",
        "build_scene_s": build_s,
        "frames": len(frames),
        "fps": fps,
    }
    print(json.dumps(out))
    (ROOT / "benchmarks/results/memory.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
