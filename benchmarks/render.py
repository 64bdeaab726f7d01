"""Render throughput: whole frame (RGB + labels, written to disk as `generate` writes them) vs
the raw backend calls (pyrender render + mitsuba ray_intersect) for the same frames, in one run,
and the bytes per frame on disk.

Usage: python benchmarks/render.py [--frames 200] [--sizes 160x120 640x480] [--workers 2]
       [--exr none|rle|zips|zip|piz] [--occluders N] [--renderer path --spp 16] [--engine ray]
       [--looks version=1 version=2]  (one row per override, measured side by side)
Writes benchmarks/results/render.json.

Path tracing: python benchmarks/render.py --path [--spp 4 16 64] [--variant llvm_ad_rgb|scalar_rgb]
times ``PathRenderer`` frames (sensor and vertex updates, render, tonemap to 8-bit sRGB) beside
raw ``mi.render`` calls on the same prepared scene and frames, and writes
benchmarks/results/render_path_<variant>.json (one variant per process: mitsuba's rule).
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

from simscenes import geometry as geo
from simscenes.config import load_config
from simscenes.generate import generate
from simscenes.planning import plan

ROOT = Path(__file__).resolve().parents[1]


def raw_calls(cfg, n):
    """Seconds per frame for the bare backend calls on the same frames: one pyrender colour +
    depth render and one mitsuba ``ray_intersect`` over all pixel centres (evaluated), with the
    mitsuba scene and rays built here from the public scene, not by our caster."""
    import drjit as dr
    import mitsuba as mi

    from simscenes.renderers import PathRenderer, RasterRenderer
    from simscenes.renderers.gt import mi_mesh
    from simscenes.renderers.mitsuba_variant import use_variant

    scene, K, plans = plan(cfg)
    use_variant(cfg.render.mitsuba_variant)
    verts, faces = scene.static_merged()
    mscene = mi.load_dict({"type": "scene", "static": mi_mesh(mi, dr, "static", verts, faces)})
    H, W = cfg.camera.height, cfg.camera.width
    if cfg.render.renderer == "path":  # its render() measured 0.9-1.1x bare mi.render (--path)
        rr = PathRenderer.from_config(scene, K, (H, W), cfg)
        rgb = lambda T: rr.render(T, 0.0, cfg.render.path.spp, 0)  # noqa: E731
    else:
        rr = RasterRenderer(scene, K, W, H, cfg.camera.znear, cfg.camera.zfar, cfg.render.ambient)
        rgb = rr.render_rgbd
    poses = np.concatenate([p.poses for p in plans])[:n]

    def cast(T):
        o, d = geo.camera_rays(K, T, H, W)
        ray = mi.Ray3f(
            mi.Point3f(np.repeat(o[:, None].astype(np.float32), len(d), 1)),
            mi.Vector3f(np.ascontiguousarray(d.T, dtype=np.float32)),
        )
        si = mscene.ray_intersect(ray)
        dr.eval(si.t, si.is_valid())
        return np.array(si.t)

    try:
        cast(poses[0])  # warm-up (kernel compile)
        rgb(poses[0])
        t0 = time.perf_counter()
        for T in poses:
            rgb(T)
            cast(T)
        return (time.perf_counter() - t0) / len(poses), len(poses)
    finally:
        rr.close()


def whole(cfg, workers, engine="local"):
    """Seconds per frame for `generate` rendering + writing (planning excluded, worker start-up
    included), frames, and bytes per frame on disk (every file of the dataset folder)."""
    with tempfile.TemporaryDirectory() as d:
        scene, K, plans = plan(cfg)
        t0 = time.perf_counter()
        out = generate(cfg, Path(d) / "ds", workers=workers, progress=False, engine=engine)
        total = time.perf_counter() - t0
        n = sum(len(p.poses) for p in plans)
        size = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
        # generate() plans again internally; subtract one planning pass measured here
        t1 = time.perf_counter()
        plan(cfg)
        plan_s = time.perf_counter() - t1
    return (total - plan_s) / n, n, size / n


def indoor_config(size: str, train: tuple[int, int], test: tuple[int, int], *extra: str):
    """indoor.yaml at ``size`` (WxH) with (sequences, frames) per split."""
    w, h = map(int, size.split("x"))
    return load_config(
        ROOT / "configs/scenes/indoor.yaml",
        [
            f"camera.width={w}",
            f"camera.height={h}",
            f"trajectory.train.sequences={train[0]}",
            f"trajectory.train.frames={train[1]}",
            f"trajectory.test.sequences={test[0]}",
            f"trajectory.test.frames={test[1]}",
            *extra,
        ],
    )


def path_rows(args) -> list[dict]:
    """PathRenderer frames vs raw mi.render on the same scene and frames, per size and spp."""
    import mitsuba as mi

    from simscenes.renderers import PathRenderer
    from simscenes.renderers.sensor import linear_to_srgb8

    rows = []
    for size in args.sizes:
        w, h = map(int, size.split("x"))
        cfg = indoor_config(size, (1, args.frames), (1, 2), f"render.mitsuba_variant={args.variant}")
        scene, K, plans = plan(cfg)
        poses = plans[0].poses[: args.frames]
        pr = PathRenderer(scene, K, w, h, cfg.render.path, args.variant)
        pr.set_lighting(plans[0].lighting)
        for spp in args.spp:
            linear_to_srgb8(pr.render(poses[0], 0.0, spp, 0))  # warm-up: kernel compile
            t0 = time.perf_counter()
            for k, T in enumerate(poses):
                linear_to_srgb8(pr.render(T, 0.0, spp, k))
            ours = (time.perf_counter() - t0) / len(poses)
            raw = 0.0
            for k, T in enumerate(poses):  # the bare call: sensor pose set, then mi.render
                pr._params["sensor.to_world"] = mi.ScalarTransform4f(geo.opencv_to_mitsuba(T).tolist())
                pr._params.update()
                t1 = time.perf_counter()
                np.array(mi.render(pr.mitsuba_scene, spp=spp, seed=k))
                raw += time.perf_counter() - t1
            raw /= len(poses)
            row = {
                "variant": pr.variant,
                "size": size,
                "spp": spp,
                "frames": len(poses),
                "path_fps": 1.0 / ours,
                "raw_mi_render_fps": 1.0 / raw,
                "overhead_ratio": ours / raw,
            }
            rows.append(row)
            print(json.dumps(row))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=200, help="frames per size (train split; as many again in test)")
    ap.add_argument("--exr", default=None, help="output.exr_compression (default: the config default)")
    ap.add_argument("--occluders", type=int, default=0, help="occluders per sequence (static-map labels written)")
    ap.add_argument("--sizes", nargs="+", default=["160x120", "640x480"], help="WxH image sizes")
    ap.add_argument("--workers", type=int, default=2, help="worker processes for the whole-frame run")
    ap.add_argument("--path", action="store_true", help="benchmark the path-traced backend instead")
    ap.add_argument("--renderer", default="raster", help="whole-frame rows: raster, or path at the first --spp")
    ap.add_argument("--engine", default="local", help="local, or ray (a Ray instance on this machine, loopback)")
    ap.add_argument("--spp", nargs="+", type=int, default=[4, 16, 64], help="samples per pixel (--path)")
    ap.add_argument("--variant", default="llvm_ad_rgb", help="mitsuba variant (--path)")
    ap.add_argument("--looks", nargs="+", default=None, help="raster rows: one per override (version=1 version=2)")
    ap.add_argument("--out", default=None, help="result JSON (default under benchmarks/results/)")
    args = ap.parse_args()
    if args.path:
        rows = path_rows(args)
        out_path = args.out or str(ROOT / f"benchmarks/results/render_path_{args.variant}.json")
    else:
        rows = raster_rows(args)
        out_path = args.out or str(ROOT / "benchmarks/results/render.json")
    out = {
        "machine": f"{platform.node()} {platform.processor() or platform.machine()} {os.cpu_count()} cores",
        "date": time.strftime("%Y-%m-%d"),
        "command": "python benchmarks/render.py "
        + " ".join(
            f"--{k}" if v is True else f"--{k} {' '.join(map(str, v)) if isinstance(v, list) else v}"
            for k, v in vars(args).items()
            if k != "out" and v not in (None, False)
        ),
        "rows": rows,
    }
    Path(out_path).parent.mkdir(parents=True, exist_ok=True)
    Path(out_path).write_text(json.dumps(out, indent=1) + "\n")


def raster_rows(args) -> list[dict]:
    """Raster + label cast: whole frames (1 and N workers) vs the raw backend calls, per size."""
    rows = []
    for size, look in [(size, look) for size in args.sizes for look in args.looks or [None]]:
        extra = [f"output.exr_compression={args.exr}"] if args.exr else []
        extra += [look] if look else []
        if args.renderer == "path":
            extra += ["render.renderer=path", f"render.path.spp={args.spp[0]}"]
        if args.occluders:
            extra += [f"occluders.count={args.occluders}", "occluders.splits=both"]
        cfg = indoor_config(size, (2, args.frames // 2), (1, args.frames // 2), *extra)
        raw_s, n_raw = raw_calls(cfg, args.frames)
        one_s, n, _ = whole(cfg, 1, args.engine)
        par_s, _, bytes_per_frame = whole(cfg, args.workers, args.engine)
        row = {
            "size": size,
            "look": look,
            "frames": n,
            "engine": args.engine,
            "renderer": cfg.render.renderer,
            "spp": cfg.render.path.spp if cfg.render.renderer == "path" else None,
            "occluders": args.occluders,
            "exr_compression": cfg.output.exr_compression,
            "png_compression": cfg.output.png_compression,
            "raw_s_per_frame": raw_s,
            "whole_s_per_frame_1worker": one_s,
            "overhead_ratio_1worker": one_s / raw_s,
            f"whole_fps_{args.workers}workers": 1.0 / par_s,
            "bytes_per_frame": bytes_per_frame,
        }
        rows.append(row)
        print(json.dumps(row))
    return rows


if __name__ == "__main__":
    main()
