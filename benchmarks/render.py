"""Render throughput: whole frame (RGB + depth + coords + instances, written to disk) vs the
raw backend calls (pyrender render + mitsuba ray_intersect) for the same frames, in one run.

Usage: python benchmarks/render.py [--frames 40] [--sizes 160x120 640x480] [--workers 2]
Writes benchmarks/results/render.json.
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

from simscenes import generate as gen
from simscenes.config import load_config

ROOT = Path(__file__).resolve().parents[1]


def raw_calls(cfg, n):
    """Seconds per frame for the bare backend calls (no label post-processing, no I/O)."""
    scene, K, plans = gen.plan(cfg)
    gen._init_worker(scene, K, cfg.model_dump(mode="json"))
    try:
        gt, rr = gen._W["gt"], gen._W["raster"]
        poses = np.concatenate([p.poses for p in plans])[:n]
        H, W = cfg.camera.height, cfg.camera.width
        ray = gt._rays(K, poses[0], H, W)
        gt._static.ray_intersect(ray)  # warm-up (kernel compile)
        rr.render(poses[0])
        t0 = time.perf_counter()
        for T in poses:
            rr.render(T)
            si = gt._static.ray_intersect(gt._rays(K, T, H, W))
            np.array(si.p)
        return (time.perf_counter() - t0) / len(poses), len(poses)
    finally:
        gen._W.pop("raster").close()


def whole(cfg, workers):
    """Seconds per frame for `generate` rendering + writing (planning excluded), and frames."""
    with tempfile.TemporaryDirectory() as d:
        scene, K, plans = gen.plan(cfg)
        t0 = time.perf_counter()
        gen.generate(cfg, Path(d) / "ds", workers=workers, progress=False)
        total = time.perf_counter() - t0
        n = sum(len(p.poses) for p in plans)
        # generate() plans again internally; subtract one planning pass measured here
        t1 = time.perf_counter()
        gen.plan(cfg)
        plan_s = time.perf_counter() - t1
    return (total - plan_s) / n, n


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=40, help="frames per size (train split)")
    ap.add_argument("--sizes", nargs="+", default=["160x120", "640x480"], help="WxH image sizes")
    ap.add_argument("--workers", type=int, default=2, help="worker processes for the whole-frame run")
    ap.add_argument("--out", default=str(ROOT / "benchmarks/results/render.json"))
    args = ap.parse_args()
    rows = []
    for size in args.sizes:
        w, h = map(int, size.split("x"))
        cfg = load_config(ROOT / "configs/scenes/indoor.yaml", [
            f"camera.width={w}", f"camera.height={h}", f"trajectory.train.frames={args.frames // 2}",
            "trajectory.train.sequences=2", "trajectory.test.sequences=1", f"trajectory.test.frames={args.frames // 2}"])
        raw_s, n_raw = raw_calls(cfg, args.frames)
        one_s, n = whole(cfg, 1)
        par_s, _ = whole(cfg, args.workers)
        row = {"size": size, "frames": n, "raw_s_per_frame": raw_s, "whole_s_per_frame_1worker": one_s,
               "overhead_ratio_1worker": one_s / raw_s, f"whole_fps_{args.workers}workers": 1.0 / par_s}
        rows.append(row)
        print(json.dumps(row))
    out = {"machine": f"{platform.node()} {platform.processor() or platform.machine()} {os.cpu_count()} cores",
           "date": time.strftime("%Y-%m-%d"), "command": "python benchmarks/render.py " + " ".join(
               f"--{k} {' '.join(v) if isinstance(v, list) else v}" for k, v in vars(args).items() if k != "out"),
           "rows": rows}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
