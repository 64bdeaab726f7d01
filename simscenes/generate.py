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

from .config import DatasetConfig
from .engines import Engine, Workers, make_engine
from .errors import GenerationError
from .io import files
from .io.formats.simscenes import layout, manifest, writer
from .planning import plan
from .renderers import FrameRenderer

CHUNK = 8  # frames per worker task
log = logging.getLogger(__name__)


# ------------------------------------------------------------------ driver
def _check_target(out: Path, cfg: DatasetConfig, overwrite: bool) -> None:
    meta = out / "dataset.json"
    if overwrite and meta.is_file():
        for name in layout.OWNED:  # what generate writes; a user's own files beside them stay
            p = out / name
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            elif p.exists() or p.is_symlink():
                p.unlink()
        files.remove_stale_temporaries(out)
        return
    if meta.is_file():
        info = files.read_json(meta)
        if not isinstance(info, dict) or info.get("format") != layout.FORMAT_NAME:
            raise GenerationError(f"{meta} is not a simscenes dataset's; choose another --out")
        if info.get("config_digest") != cfg.digest():
            raise GenerationError(
                f"{out} holds another dataset (config digest {info.get('config_digest')} != {cfg.digest()}); "
                "choose another --out or pass --overwrite"
            )
        have = (info.get("format_version"), (info.get("config") or {}).get("output", {}))
        want = (layout.FORMAT_VERSION, cfg.output.model_dump(mode="json"))
        if have != want:
            raise GenerationError(
                f"{out} holds this dataset in format version {have[0]} with encoding {have[1]}, but this run "
                f"writes version {want[0]} with {want[1]}; resume with the same settings or pass --overwrite"
            )
    elif any(p for p in out.iterdir() if not p.name.startswith(".")):
        why = "refusing to --overwrite a folder no simscenes generate made" if overwrite else "choose an empty folder"
        raise GenerationError(f"{out} exists, is not empty and holds no dataset.json; {why}")


def generate(
    cfg: DatasetConfig,
    out: str | Path,
    workers: int | None = None,
    overwrite: bool = False,
    progress: bool = True,
    engine: str | Engine = "local",
    address: str | None = None,
    wait: bool = False,
) -> Path:
    """Generate (or resume) the dataset for ``cfg`` in ``out``; returns the folder. ``engine``:
    a name, ``local`` (``workers`` processes, default 1) or ``ray`` (``workers`` actors, default
    one per cluster CPU; ``address``: the cluster to join, default a Ray instance on this
    machine), or an engine already entered (a sweep's). One process writes ``out`` at a time:
    another one generating there is a ``FolderBusyError``, or with ``wait`` waited for."""
    if workers is not None and workers < 1:
        raise GenerationError(f"--workers must be >= 1, got {workers}")
    if isinstance(engine, str):
        with make_engine(engine, address) as eng:  # connects (or refuses) before anything is written
            return _generate(cfg, Path(out), workers, overwrite, progress, eng, wait)
    return _generate(cfg, Path(out), workers, overwrite, progress, engine, wait)


def _generate(cfg: DatasetConfig, out: Path, workers, overwrite: bool, progress: bool, eng: Engine, wait) -> Path:
    with files.exclusive(out, "simscenes generate", wait):  # held before --overwrite or a resume reads it
        return _write(cfg, out, workers, overwrite, progress, eng)


def _write(cfg: DatasetConfig, out: Path, workers, overwrite: bool, progress: bool, eng: Engine) -> Path:
    import trimesh

    _check_target(out, cfg, overwrite)
    scene, K, plans = plan(cfg)
    if files.remove_stale_temporaries(out):
        log.info("%s: removed temporary files of an interrupted run", out)
    objects = [m.name for m in scene.static] if scene.objects else None
    files.write_json(out / "dataset.json", writer.dataset_json(cfg, K, plans, "in_progress", objects=objects))
    (out / "scene").mkdir(exist_ok=True)
    verts, faces = scene.static_merged()
    files.atomic_write_bytes(
        out / "scene" / "static.ply", trimesh.Trimesh(verts, faces, process=False).export(file_type="ply")
    )
    tasks = []
    for sp in plans:
        (out / sp.split / sp.name).mkdir(parents=True, exist_ok=True)
        writer.write_sequence(out, sp)
        occ = [o.instance_id for o in sp.occluders]
        size = (cfg.camera.height, cfg.camera.width)
        # a frame counts as done only if all its files are there and match meta.json's records
        todo = [
            i
            for i in range(len(sp.poses))
            if manifest.check_frame(out, sp.split, sp.name, i, layout.FORMAT_VERSION, occ, size)
        ]
        tasks += [(str(out), sp, todo[k : k + CHUNK]) for k in range(0, len(todo), CHUNK)]
    n_todo = sum(len(t[2]) for t in tasks)
    n_all = sum(len(sp.poses) for sp in plans)
    log.info("%s: %d sequences, %d frames; %d to render (%d already complete)", out, len(plans), n_all, n_todo,
             n_all - n_todo)  # fmt: skip
    if tasks:
        eng.check_shared(out)
    if progress and not n_todo:
        tqdm.write(f"{out}: all {n_all} frames already complete, nothing to render")
    bar = tqdm(total=n_todo, desc="render", unit="frame", disable=not progress or not n_todo)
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
    stats = writer.stats(out, plans)
    info = writer.seal(out, writer.dataset_json(cfg, K, plans, "complete", stats, objects))
    files.write_json(out / layout.DATASET_FILE, info, durable=True)  # the dataset's completion marker
    return out


class ChunkWorker:
    """One renderer per process (GL context, mitsuba scenes, compiled kernels), reused for every
    chunk it is given; ``threads``: the ray caster's thread count (results do not depend on it)."""

    def __init__(self, scene, K: np.ndarray, cfg_json: dict, threads: int | None = None):
        self.renderer = FrameRenderer(scene, K, DatasetConfig.model_validate(cfg_json))
        if threads:
            import drjit as dr

            dr.set_thread_count(threads)

    def render(self, root: str, sp, indices: list[int]) -> list[int]:
        """Render and write frames ``indices`` of sequence ``sp`` into dataset folder ``root``."""
        for i in indices:
            rgb, gt = self.renderer.render(sp, i)
            writer.write_frame(Path(root), sp, i, rgb, gt, self.renderer.cfg.output)
        return indices

    def sees(self, path: str) -> bool:
        """Whether this process sees ``path`` (checks that the output folder is shared)."""
        return Path(path).is_file()

    def close(self) -> None:
        self.renderer.close()
