"""Running a sweep's cells: one cell is data (generate or reuse), the method's fit on the training
view, its localization of the query view, and the judgement of its poses (``judge.py``).

Every run goes through the execution seam: the driver generates the cells' datasets through the
engine, then maps groups of cells (those that share a run: it fits once) over the engine's
workers. On the local engine that is this process, cell after cell; on Ray each group is a task
holding the CPUs (and GPU) its method asks for. A crashed cell is recorded in its error.txt and
the sweep goes on; Ray re-runs a task whose worker died, and a cell is done only when its
metrics.json exists, so a re-run redoes exactly the unfinished cells.
"""

from __future__ import annotations

import traceback
from pathlib import Path

from tqdm import tqdm

from simscenes.engines import Workers, make_engine
from simscenes.errors import SweepError
from simscenes.generate import generate
from simscenes.hashing import digest
from simscenes.io import files
from simscenes.io.formats.simscenes.layout import is_complete

from ..judge import judge
from ..methods.views import query_view, read_queries, training_view
from .plan import Captured, Cell, Plan

VIEWS = "views"  # cache of the methods' views and exports, in the sweep folder
FIT_DONE = "fit.done"  # the bench's marker of a finished fit in its run folder (written durably, once)


def dataset(plan: Plan, cfg, engine="local") -> Path:
    """The sweep's folder of dataset ``cfg``, generated (or resumed) on first use; a dataset folder
    given as the sweep's data (``Captured``) is imported into the simscenes layout once."""
    path = plan.dataset_dir(cfg)
    meta = path / "dataset.json"
    if isinstance(cfg, Captured):
        if not meta.is_file():
            _export(cfg.path, "simscenes", path)
    elif not meta.is_file() or not is_complete(files.read_json(meta)):
        generate(cfg, path, progress=False, engine=engine, wait=True)  # another sweep process may be at it
    return path


def _export(src: Path, layout: str, out: Path, **kw) -> Path:
    from simscenes.export import export

    with files.exclusive(out.parent, "a sweep exporting a method's view", wait=True):  # as views.training_view
        if not out.is_dir():
            export(src, layout, out, **kw)
    return out


def run_cell(plan: Plan, cell: Cell, cpus: int = 1) -> Path:
    """Compute one cell (skipped when finished); returns its folder."""
    out = plan.cell_dir(cell)
    if (out / "metrics.json").is_file():
        return out
    ds_cfg, ev_cfg, _ = plan.configs(cell)
    method = plan.method(cell, cpus)
    views = plan.out / VIEWS
    train_data, eval_data = dataset(plan, ds_cfg), dataset(plan, ev_cfg)
    fit_data = training_view(train_data, views)
    if method.layout not in (None, "simscenes"):
        opts = method.export_options()
        key = f"{fit_data.name}-{method.layout}-{digest(opts, 8)}"
        fit_data = _export(fit_data, method.layout, views / key, splits=("train",), **opts)
    run = plan.run_dir(cell)
    with files.exclusive(run, "a sweep fitting a method", wait=True):  # another sweep process's fit: reused
        if not (run / FIT_DONE).is_file():
            method.fit(fit_data, run, cell.seed)
            files.atomic_write_text(run / FIT_DONE, "ok\n", durable=True)
    split = plan.cfg.split
    qv = query_view(eval_data, split, views)
    loc_data = qv
    if method.layout not in (None, "simscenes"):
        opts = {k: v for k, v in method.export_options().items() if k not in ("labels", "init")}
        key = f"{qv.name}-{method.layout}-{digest(opts, 8)}"
        loc_data = _export(eval_data, method.layout, views / key, splits=(split,), queries=True, **opts)
    poses = method.localize(read_queries(qv), run, out, data=loc_data)
    files.atomic_write_text(out / "run.txt", f"{run}\n{train_data}\n{eval_data}\n", durable=True)
    judge(poses, eval_data, split, out, overlays=4 if plan.occluded(cell) else 0)  # metrics.json last
    return out


def run_recorded(plan: Plan, cell: Cell, cpus: int = 1) -> str:
    """``run_cell``, with a crash recorded in the cell's error.txt (the sweep goes on)."""
    out = plan.cell_dir(cell)
    try:
        run_cell(plan, cell, cpus)
        (out / "error.txt").unlink(missing_ok=True)
        return "ok"
    except Exception:  # a crashed cell is recorded; the sweep goes on
        out.mkdir(parents=True, exist_ok=True)
        files.atomic_write_text(out / "error.txt", traceback.format_exc())
        return "crashed"


class CellWorker:
    """The engine worker of a sweep: the plan made again in its process, running groups of cells."""

    def __init__(self, args: dict, cpus: int, threads=None):
        import torch

        if threads:
            torch.set_num_threads(threads)
        self.plan, self.cpus = Plan(**args), cpus

    def run_group(self, keys: list[tuple]) -> list[str]:
        return [run_recorded(self.plan, self.plan.cell(k), self.cpus) for k in keys]


def run_cells(plan: Plan, cells: list[Cell], engine: str = "local", address: str | None = None,
              cell_cpus: int = 1, progress: bool = True) -> None:  # fmt: skip
    """Compute ``cells`` (finished ones are skipped) on ``engine``."""
    if cell_cpus < 1:
        raise SweepError(f"--cell-cpus must be >= 1, got {cell_cpus}")
    todo = [c for c in cells if not (plan.cell_dir(c) / "metrics.json").is_file()]
    if not todo:
        return
    with make_engine(engine, address) as eng:
        have_gpus = eng.resources()["GPU"]
        groups: dict = {}
        for c in todo:
            groups.setdefault(plan.run_dir(c), []).append(c)
        gpus, cpus = {}, {}
        for run, group in groups.items():  # checked before anything is generated or trained
            m = plan.method(group[0], cell_cpus)
            wants = m.wants_gpu(have_gpus)
            gpus[run], cpus[run] = int(bool(wants)), m.cpus
            if m.gpus and not have_gpus:
                raise SweepError(
                    f"cell {group[0].name} asks for a GPU (device cuda), but the {engine} engine has no GPU"
                )
        for c in todo:  # every dataset once, through the engine, before any cell
            for cfg in plan.configs(c)[:2]:
                dataset(plan, cfg, engine=eng)
        args = {"path": str(plan.path.resolve()), "out": str(plan.out.resolve()), "size": plan.size_name,
                "seeds": plan.seeds, "regime": plan.regime, "methods": plan.method_args,
                "train": plan.train_preset, "data": None if plan.data_arg is None else str(plan.data_arg)}  # fmt: skip
        bar = tqdm(total=len(todo), desc=f"ablate {plan.cfg.name}", disable=not progress)
        for need in sorted({(gpus[r], cpus[r]) for r in groups}):
            tasks = [([c.key for c in g],) for r, g in groups.items() if (gpus[r], cpus[r]) == need]
            spec = Workers(CellWorker, (args, need[1]), method="run_group", cpus=need[1], gpus=need[0])
            for done in eng.map(spec, tasks):
                bar.update(len(done))
        bar.close()
