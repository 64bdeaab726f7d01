"""Turn a DatasetConfig into a dataset folder: plan scene, paths and occluders, then render.

Planning (scene, trajectories, occluders) runs in the main process and is deterministic in
the seed; rendering runs in worker processes, one chunk of frames per task. A frame is
complete iff its ``meta.json`` exists (written last, every file atomic), so re-running on a
partly written folder renders only the missing frames.
"""

from __future__ import annotations

import errno
import logging
import shutil
from pathlib import Path

import numpy as np
from tqdm import tqdm

from . import geometry as geo
from .config import DatasetConfig
from .engines import Engine, Workers, make_engine
from .errors import GenerationError
from .integrity import check_frame, manifest_digest
from .io import files, layout
from .planning import plan
from .writer import ChunkWorker

CHUNK = 8  # frames per worker task
log = logging.getLogger(__name__)


# ------------------------------------------------------------------ driver
def _check_target(out: Path, cfg: DatasetConfig, overwrite: bool) -> None:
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
        if info.get("config_digest") != cfg.digest():
            raise GenerationError(
                f"{out} holds another dataset (config digest {info.get('config_digest')} != {cfg.digest()}); "
                "choose another --out or pass --overwrite"
            )
        have = (info.get("format_version"), info.get("config", {}).get("output", {}))
        want = (layout.FORMAT_VERSION, cfg.output.model_dump(mode="json"))
        if have != want:
            raise GenerationError(
                f"{out} holds this dataset in format version {have[0]} with encoding {have[1]}, but this run "
                f"writes version {want[0]} with {want[1]}; resume with the same settings or pass --overwrite"
            )
    elif any(p for p in out.iterdir() if not p.name.startswith(".")):
        raise GenerationError(f"{out} exists, is not empty and holds no dataset.json; choose an empty folder")


def _dataset_json(cfg, K, plans, status, stats=None, objects=None) -> dict:
    splits: dict = {s: {} for s in layout.SPLITS}
    for sp in plans:
        splits[sp.split][sp.name] = {
            "frames": len(sp.poses),
            "time_of_day": sp.time_of_day,
            "source_plan": sp.source_plan,
            "occluders": [{"instance_id": o.instance_id, "kind": o.kind} for o in sp.occluders],
            "lighting": sp.lighting.as_dict(),
            "fps": cfg.trajectory.fps / cfg.trajectory.frame_step,
        }
    d = {
        "format": layout.FORMAT_NAME,
        "format_version": layout.FORMAT_VERSION,
        "status": status,
        "conventions": geo.CONVENTIONS,
        "name": cfg.name,
        "seed": cfg.seed,
        "config_digest": cfg.digest(),
        "config": cfg.model_dump(mode="json"),
        "K": np.asarray(K).tolist(),
        "image_size": {"height": cfg.camera.height, "width": cfg.camera.width},
        "instance_ids": {"static": 0, "occluders": "1..count per sequence", "no_surface": 65535},
        "scene_mesh": "scene/static.ply",
        "splits": splits,
    }
    if objects:  # object.png value k + 1 is the k-th name
        d["objects"] = objects
    if stats is not None:
        d["stats"] = stats
    return d


def generate(
    cfg: DatasetConfig,
    out: str | Path,
    workers: int | None = None,
    overwrite: bool = False,
    progress: bool = True,
    engine: str | Engine = "local",
    address: str | None = None,
) -> Path:
    """Generate (or resume) the dataset for ``cfg`` in ``out``; returns the folder. ``engine``:
    a name, ``local`` (``workers`` processes, default 1) or ``ray`` (``workers`` actors, default
    one per cluster CPU; ``address``: the cluster to join, default a Ray instance on this
    machine), or an engine already entered (a sweep's)."""
    if workers is not None and workers < 1:
        raise GenerationError(f"--workers must be >= 1, got {workers}")
    if isinstance(engine, str):
        with make_engine(engine, address) as eng:  # connects (or refuses) before anything is written
            return _generate(cfg, Path(out), workers, overwrite, progress, eng)
    return _generate(cfg, Path(out), workers, overwrite, progress, engine)


def _generate(cfg: DatasetConfig, out: Path, workers, overwrite: bool, progress: bool, eng: Engine) -> Path:
    import trimesh

    _check_target(out, cfg, overwrite)
    scene, K, plans = plan(cfg)
    out.mkdir(parents=True, exist_ok=True)
    if files.remove_stale_temporaries(out):
        log.info("%s: removed temporary files of an interrupted run", out)
    objects = [m.name for m in scene.static] if scene.objects else None
    files.write_json(out / "dataset.json", _dataset_json(cfg, K, plans, "in_progress", objects=objects))
    (out / "scene").mkdir(exist_ok=True)
    verts, faces = scene.static_merged()
    files.atomic_write_bytes(
        out / "scene" / "static.ply", trimesh.Trimesh(verts, faces, process=False).export(file_type="ply")
    )
    tasks = []
    for sp in plans:
        seq_dir = out / sp.split / sp.name
        seq_dir.mkdir(parents=True, exist_ok=True)
        files.write_json(
            seq_dir / "sequence.json",
            {"poses": sp.poses.tolist(), "timestamps": sp.timestamps.tolist(), "time_of_day": sp.time_of_day},
        )
        occ = [o.instance_id for o in sp.occluders]
        size = (cfg.camera.height, cfg.camera.width)
        # a frame counts as done only if all its files are there and match meta.json's records
        todo = [
            i for i in range(len(sp.poses)) if check_frame(out, sp.split, sp.name, i, layout.FORMAT_VERSION, occ, size)
        ]
        tasks += [(str(out), sp, todo[k : k + CHUNK]) for k in range(0, len(todo), CHUNK)]
    n_todo = sum(len(t[2]) for t in tasks)
    n_all = sum(len(sp.poses) for sp in plans)
    log.info("%s: %d sequences, %d frames; %d to render (%d already complete)", out, len(plans), n_all, n_todo,
             n_all - n_todo)  # fmt: skip
    if tasks:
        eng.check_shared(out)
    bar = tqdm(total=n_todo, desc="render", unit="frame", disable=not progress)
    spec = Workers(ChunkWorker, (scene, K, cfg.model_dump(mode="json")), method="render")
    try:
        for done in eng.map(spec, tasks, workers):
            bar.update(len(done))
    except OSError as err:
        if err.errno != errno.ENOSPC:
            raise
        raise GenerationError(
            f"no space left on the device of {out} (writing {err.filename}); the frames written so far are "
            "complete and kept: free space and run the same command again to resume"
        ) from None
    finally:
        bar.close()
    if files.remove_stale_temporaries(out):  # writers killed mid-file (their chunks were retried)
        log.info("%s: removed temporary files of workers that died", out)
    stats = _stats(out, plans)
    info = _dataset_json(cfg, K, plans, "complete", stats, objects)
    info["manifest_digest"] = manifest_digest(out, info)
    files.write_json(out / "dataset.json", info)
    return out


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
