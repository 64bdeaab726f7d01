"""Turn a DatasetConfig into a dataset folder: plan scene, paths and occluders, then render.

Planning (scene, trajectories, occluders) runs in the main process and is deterministic in
the seed; rendering runs in worker processes, one chunk of frames per task. A frame is
complete iff its ``meta.json`` exists (written last, every file atomic), so re-running on a
partly written folder renders only the missing frames.
"""
from __future__ import annotations

import multiprocessing as mp
import shutil
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from . import geometry as geo
from .build import build_scene, make_occluders
from .build.occluders import occluder_coverage
from .config import DatasetConfig
from .io import files, layout
from .render.lighting import SequenceLighting, draw_lighting
from .scene import Scene
from .trajectory import make_sequences

CHUNK = 8  # frames per worker task


class GenerationError(ValueError):
    """The target folder or the request cannot be used (message says why)."""


def camera_K(cfg: DatasetConfig) -> np.ndarray:
    c = cfg.camera
    if c.fx is not None:
        return geo.intrinsics(c.fx, c.fy, c.cx, c.cy)
    return geo.intrinsics_from_fov(c.width, c.height, c.fov_y_deg)


@dataclass
class SequencePlan:
    split: str
    name: str
    poses: np.ndarray
    timestamps: np.ndarray
    time_of_day: float
    source_plan: int
    occluders: list
    lighting: SequenceLighting


def plan(cfg: DatasetConfig) -> tuple[Scene, np.ndarray, list[SequencePlan]]:
    """Scene, K and every sequence (with its occluders), deterministic in cfg.seed."""
    from .render import GroundTruthCaster

    scene = build_scene(cfg)
    K = camera_K(cfg)
    caster = GroundTruthCaster(scene, cfg.render.mitsuba_variant)
    tcfg = cfg.trajectory
    h, w = 12, 16
    K_low = geo.scale_intrinsics(K, w / cfg.camera.width, h / cfg.camera.height)

    def view_ok(poses):
        for T in poses:
            d = caster.cast(K_low, T, h, w, with_dynamic=False).depth
            if np.mean((d > 0) & (d < tcfg.min_view_depth_m)) > 0.1:
                return False
        return True

    seqs = make_sequences(scene, tcfg, cfg.seed, view_check=view_ok)
    occ_splits = {"train": ("train",), "test": ("test",), "both": ("train", "test")}[cfg.occluders.splits]
    plans = []
    for i, s in enumerate(seqs):
        occ = []
        if s.split in occ_splits and cfg.occluders.count > 0:
            rng = np.random.default_rng([cfg.seed, 4, i])
            ocfg = cfg.occluders if s.split == "test" else cfg.occluders.model_copy(update={"coverage_target": None})
            occ = make_occluders(scene, s.poses, s.timestamps, K, (cfg.camera.height, cfg.camera.width),
                                 ocfg, cfg.scene.textures, rng, caster)
        light = draw_lighting(s.time_of_day, cfg.render, np.random.default_rng([cfg.seed, 5, i]))
        plans.append(SequencePlan(s.split, s.name, s.poses, s.timestamps, s.time_of_day, s.source_plan, occ, light))
    return scene, K, plans


# ------------------------------------------------------------------ workers
_W: dict = {}


def _init_worker(scene: Scene, K: np.ndarray, cfg_json: dict) -> None:
    from .render import GroundTruthCaster, PathRenderer, RasterRenderer

    cfg = DatasetConfig.model_validate(cfg_json)
    c, r = cfg.camera, cfg.render
    if r.renderer == "path":
        rgb = PathRenderer(scene, K, c.width, c.height, r.path, r.mitsuba_variant)
    else:
        rgb = RasterRenderer(scene, K, c.width, c.height, c.znear, c.zfar, r.ambient)
    _W.update(K=K, cfg=cfg, gt=GroundTruthCaster(scene, r.mitsuba_variant), rgb=rgb, dyn_key=None)


def _frame_seed(cfg: DatasetConfig, sp: SequencePlan, i: int, k: int = 0) -> int:
    return zlib.crc32(f"{cfg.seed}/{sp.split}/{sp.name}/{i}/{k}".encode())


def shutter_samples(sp: SequencePlan, i: int, shutter: float, n: int) -> list[tuple[np.ndarray, float]]:
    """(pose, time) of ``n`` sub-frames spread over ``shutter`` frame intervals centred on frame i
    (poses interpolated between neighbouring frames, clamped at the sequence ends)."""
    last = len(sp.poses) - 1
    out = []
    for k in range(n):
        f = float(np.clip(i + ((k + 0.5) / n - 0.5) * shutter, 0, last))
        j = min(int(np.floor(f)), max(last - 1, 0))
        a = f - j if last > 0 else 0.0
        T = geo.interpolate_pose(sp.poses[j], sp.poses[min(j + 1, last)], a)
        out.append((T, float((1 - a) * sp.timestamps[j] + a * sp.timestamps[min(j + 1, last)])))
    return out


def render_rgb(sp: SequencePlan, i: int) -> np.ndarray:
    """8-bit RGB of frame i of a sequence with the current worker's backend and sensor knobs."""
    from .render.sensor import expose, linear_to_srgb8, srgb_to_linear

    cfg = _W["cfg"]
    sens, path = cfg.render.sensor, cfg.render.renderer == "path"
    subs = [(sp.poses[i], float(sp.timestamps[i]))]
    if sens.motion_blur > 0:
        subs = shutter_samples(sp, i, sens.motion_blur, sens.motion_blur_samples)
    ev = sp.lighting.exposure_ev + (cfg.render.path.exposure_ev if path else 0.0)
    if not path and len(subs) == 1 and ev == 0 and sens.noise_std == 0:
        return _W["rgb"].render(subs[0][0], subs[0][1], sp.time_of_day)[0]  # the plain raster image
    if path:
        spp = max(1, cfg.render.path.spp // len(subs))
        lin = [_W["rgb"].render_linear(T, t, spp, _frame_seed(cfg, sp, i, k)) for k, (T, t) in enumerate(subs)]
    else:
        lin = [srgb_to_linear(_W["rgb"].render(T, t, sp.time_of_day)[0]) for T, t in subs]
    rng = np.random.default_rng([cfg.seed, 6, zlib.crc32(f"{sp.split}/{sp.name}".encode()), i])
    return linear_to_srgb8(expose(np.mean(lin, axis=0), ev, sens.noise_std, rng))


def render_frame(sp: SequencePlan, i: int):
    """(rgb, GroundTruth) of frame i for the current worker state."""
    cfg = _W["cfg"]
    rgb = render_rgb(sp, i)
    gt = _W["gt"].cast(_W["K"], sp.poses[i], cfg.camera.height, cfg.camera.width, float(sp.timestamps[i]))
    return rgb, gt


def _write_frame(root: Path, sp: SequencePlan, i: int, rgb, gt) -> None:
    """All files of one frame, each atomic; meta.json (the completion marker) last."""
    p = lambda kind: layout.frame_path(root, sp.split, sp.name, i, kind)  # noqa: E731
    files.write_png(p("color.png"), rgb)
    files.write_exr(p("depth.exr"), {"Z": gt.depth})
    files.write_exr(p("coords.exr"), {"X": gt.coords[..., 0], "Y": gt.coords[..., 1], "Z": gt.coords[..., 2]})
    files.write_png(p("instance.png"), gt.instance)
    if sp.occluders:
        files.write_exr(p("static_depth.exr"), {"Z": gt.static_depth})
        files.write_exr(p("static_coords.exr"), {"X": gt.static_coords[..., 0], "Y": gt.static_coords[..., 1],
                                                  "Z": gt.static_coords[..., 2]})
    files.write_pose(p("pose.txt"), sp.poses[i])
    valid = gt.depth > 0
    files.write_json(p(layout.META_FILE), {
        "timestamp": float(sp.timestamps[i]),
        "occluder_coverage": occluder_coverage(gt.instance),
        "valid_fraction": float(valid.mean()),
        "depth_min": float(gt.depth[valid].min()) if valid.any() else 0.0,
        "depth_max": float(gt.depth[valid].max()) if valid.any() else 0.0,
    })


def _render_chunk(root: str, sp: SequencePlan, indices: list[int]) -> list[int]:
    key = (sp.split, sp.name)
    if _W["dyn_key"] != key:
        _W["gt"].set_dynamic(sp.occluders)
        _W["rgb"].set_dynamic(sp.occluders)
        if hasattr(_W["rgb"], "set_lighting"):
            _W["rgb"].set_lighting(sp.lighting)
        _W["dyn_key"] = key
    for i in indices:
        rgb, gt = render_frame(sp, i)
        _write_frame(Path(root), sp, i, rgb, gt)
    return indices


# ------------------------------------------------------------------ driver
def _check_target(out: Path, digest: str, overwrite: bool) -> None:
    meta = out / "dataset.json"
    if overwrite and out.exists():
        if meta.is_file() or not any(out.iterdir()):
            shutil.rmtree(out)
        else:
            raise GenerationError(f"{out} is not empty and is not a simscenes dataset; refusing to --overwrite it")
    if not out.exists():
        return
    if meta.is_file():
        info = files.read_json(meta)
        if info.get("config_digest") != digest:
            raise GenerationError(f"{out} holds another dataset (config digest {info.get('config_digest')} != {digest}); "
                                  "choose another --out or pass --overwrite")
    elif any(p for p in out.iterdir() if not p.name.startswith(".")):
        raise GenerationError(f"{out} exists, is not empty and holds no dataset.json; choose an empty folder")


def _dataset_json(cfg, K, plans, status, stats=None) -> dict:
    splits: dict = {s: {} for s in layout.SPLITS}
    for sp in plans:
        splits[sp.split][sp.name] = {
            "frames": len(sp.poses), "time_of_day": sp.time_of_day, "source_plan": sp.source_plan,
            "occluders": [{"instance_id": o.instance_id, "kind": o.kind} for o in sp.occluders],
            "lighting": sp.lighting.as_dict(),
            "fps": cfg.trajectory.fps / cfg.trajectory.frame_step,
        }
    d = {
        "format": layout.FORMAT_NAME, "format_version": layout.FORMAT_VERSION, "status": status,
        "conventions": geo.CONVENTIONS, "name": cfg.name, "seed": cfg.seed, "config_digest": cfg.digest(),
        "config": cfg.model_dump(mode="json"), "K": np.asarray(K).tolist(),
        "image_size": {"height": cfg.camera.height, "width": cfg.camera.width},
        "instance_ids": {"static": 0, "occluders": "1..count per sequence", "no_surface": 65535},
        "scene_mesh": "scene/static.ply", "splits": splits,
    }
    if stats is not None:
        d["stats"] = stats
    return d


def generate(cfg: DatasetConfig, out: str | Path, workers: int = 1, overwrite: bool = False,
             progress: bool = True) -> Path:
    """Generate (or resume) the dataset for ``cfg`` in ``out``; returns the folder."""
    import trimesh

    if workers < 1:
        raise GenerationError(f"--workers must be >= 1, got {workers}")
    out = Path(out)
    _check_target(out, cfg.digest(), overwrite)
    scene, K, plans = plan(cfg)
    out.mkdir(parents=True, exist_ok=True)
    files.write_json(out / "dataset.json", _dataset_json(cfg, K, plans, "in_progress"))
    (out / "scene").mkdir(exist_ok=True)
    verts, faces = scene.static_merged()
    files.atomic_write_bytes(out / "scene" / "static.ply", trimesh.Trimesh(verts, faces, process=False).export(file_type="ply"))
    tasks = []
    for sp in plans:
        seq_dir = out / sp.split / sp.name
        seq_dir.mkdir(parents=True, exist_ok=True)
        files.write_json(seq_dir / "sequence.json", {
            "poses": sp.poses.tolist(), "timestamps": sp.timestamps.tolist(), "time_of_day": sp.time_of_day})
        todo = [i for i in range(len(sp.poses)) if not layout.frame_path(out, sp.split, sp.name, i, layout.META_FILE).is_file()]
        tasks += [(str(out), sp, todo[k:k + CHUNK]) for k in range(0, len(todo), CHUNK)]
    n_todo = sum(len(t[2]) for t in tasks)
    bar = tqdm(total=n_todo, desc="render", unit="frame", disable=not progress)
    init_args = (scene, K, cfg.model_dump(mode="json"))
    if workers == 1 or len(tasks) <= 1:
        _init_worker(*init_args)
        try:
            for t in tasks:
                bar.update(len(_render_chunk(*t)))
        finally:
            rgb = _W.pop("rgb")
            if hasattr(rgb, "close"):
                rgb.close()
    else:
        ctx = mp.get_context("spawn")
        with ctx.Pool(min(workers, len(tasks)), initializer=_init_worker, initargs=init_args) as pool:
            for done in pool.imap_unordered(_star_render, tasks):
                bar.update(len(done))
    bar.close()
    files.write_json(out / "dataset.json", _dataset_json(cfg, K, plans, "complete", _stats(out, plans)))
    return out


def _star_render(args):
    return _render_chunk(*args)


def _stats(out: Path, plans) -> dict:
    cov, valid, dmin, dmax = {s: [] for s in layout.SPLITS}, {s: [] for s in layout.SPLITS}, [], []
    per_seq = {}
    for sp in plans:
        c = []
        for i in range(len(sp.poses)):
            m = files.read_json(layout.frame_path(out, sp.split, sp.name, i, layout.META_FILE))
            c.append(m["occluder_coverage"])
            valid[sp.split].append(m["valid_fraction"])
            if m["valid_fraction"] > 0:
                dmin.append(m["depth_min"])
                dmax.append(m["depth_max"])
        cov[sp.split] += c
        per_seq[f"{sp.split}/{sp.name}"] = {"occluder_coverage": c}
    return {
        "frames": {s: len(valid[s]) for s in layout.SPLITS},
        "labelled_fraction": {s: float(np.mean(v)) if v else 0.0 for s, v in valid.items()},
        "occluder_coverage_mean": {s: float(np.mean(v)) if v else 0.0 for s, v in cov.items()},
        "depth_range": [float(min(dmin)) if dmin else 0.0, float(max(dmax)) if dmax else 0.0],
        "per_sequence": per_seq,
    }
