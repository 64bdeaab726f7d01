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
from .io import files, gate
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
                p.unlink()  # a link itself, never what it leads to
        _remove_temporaries(out, [])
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
    sealed = _sealed_digest(out)
    if _remove_temporaries(out, plans):
        log.info("%s: removed temporary files of an interrupted run", out)
    objects = [m.name for m in scene.static] if scene.objects else None
    files.write_json(  # first: a folder killed after it is this dataset's, and resumes
        gate.check_inside(out, out / layout.DATASET_FILE),
        writer.dataset_json(cfg, K, plans, "in_progress", objects=objects),
    )
    for sp in plans:  # every folder of the layout made (or found) real and inside `out` before a write
        gate.folder(out, sp.split, sp.name)
    scene_dir = gate.folder(out, layout.SCENE_DIR)
    verts, faces = scene.static_merged()
    files.atomic_write_bytes(
        gate.check_inside(out, scene_dir / layout.SCENE_MESH),
        trimesh.Trimesh(verts, faces, process=False).export(file_type="ply"),
    )
    tasks = []
    for sp in plans:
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
    if (
        sealed is not None
        and not n_todo
        and manifest.manifest_digest(out, writer.dataset_json(cfg, K, plans, "x")) != sealed
    ):
        raise GenerationError(
            f"{out}: every frame checks against its meta.json, but those files differ from the manifest digest the "
            "finished dataset recorded (edited by hand?); which frame changed cannot be told: generate the dataset "
            "again in a new folder"
        )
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
    if _remove_temporaries(out, plans):  # writers killed mid-file (their chunks were retried)
        log.info("%s: removed temporary files of workers that died", out)
    stats = writer.stats(out, plans, K)
    info = writer.seal(out, writer.dataset_json(cfg, K, plans, layout.COMPLETE, stats, objects))
    files.write_json(out / layout.DATASET_FILE, info, durable=True)  # the dataset's completion marker
    return out


def _remove_temporaries(out: Path, plans) -> int:
    """Killed writers' temporaries in the layout's own folders, under the layout's own names."""
    folders = [out, out / layout.SCENE_DIR, *(out / sp.split / sp.name for sp in plans)]
    return gate.remove_stale_temporaries(folders, layout.is_layout_file)


def _sealed_digest(out: Path) -> str | None:
    """The manifest digest a finished dataset in ``out`` recorded (None: none there)."""
    meta = out / layout.DATASET_FILE
    info = files.read_json(meta) if meta.is_file() else {}
    return info.get("manifest_digest") if layout.is_complete(info) else None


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
