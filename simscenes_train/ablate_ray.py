"""Sweep cells on a Ray cluster: datasets first (through the Ray generation engine), then one
Ray task per training run, which trains once and evaluates every cell that shares the run.

A task records a crashed cell in its error.txt exactly as the local engine does, so the report
(written by the driver from the cell folders) is the same. Ray retries a task whose worker dies
(``max_retries``); a cell is done only when its metrics.json exists, so a retried task redoes
exactly the unfinished cells. Needs the sweep folder on a file system every node mounts.
"""

from __future__ import annotations

from simscenes.engines import Workers, make_engine
from simscenes.errors import SweepError


class CellWorker:
    """One engine worker of a sweep: the sweep re-planned in its process, running groups of cells."""

    def __init__(self, path: str, out: str, size: str | None, seeds: list[int], encoder: str, threads=None):
        import torch

        from .ablate import Sweep

        if threads:
            torch.set_num_threads(threads)
        self.sweep = Sweep(path, out, size, progress=False, seeds=seeds, encoder=encoder)
        self.by = {(s.name, v.name, seed): (s, v, seed) for s, v, seed in self.sweep.cells(seeds)}

    def run_group(self, names: list[tuple]) -> list:
        return [self.sweep.run_cell_recorded(*self.by[tuple(n)]) for n in names]


def run_on_ray(sw, cells: list, address: str | None, cell_cpus: int) -> None:
    """Run ``cells`` of Sweep ``sw`` on the cluster at ``address`` (None: a new local instance)."""
    if cell_cpus < 1:
        raise SweepError(f"--cell-cpus must be >= 1, got {cell_cpus}")
    todo = [c for c in cells if not (sw.cell_dir(*c) / "metrics.json").is_file()]
    if not todo:
        return
    with make_engine("ray", address) as eng:
        have_gpus = eng.resources()["GPU"]
        groups: dict = {}
        for s, v, seed in todo:
            groups.setdefault(sw.run_dir(s, v, seed), []).append((s, v, seed))
        gpus = {}
        for run, group in groups.items():  # checked before anything is generated or trained
            s, v, seed = group[0]
            device = sw.configs(s, v, seed)[2].device
            gpus[run] = 1 if device == "cuda" or (device == "auto" and have_gpus) else 0
            if gpus[run] and not have_gpus:
                raise SweepError(
                    f"cell {s.name}/{v.name}/seed{seed} asks for device cuda, but the Ray cluster has no GPU"
                )
        datasets = {}
        for s, v, seed in todo:
            ds_cfg, ev_cfg, _ = sw.configs(s, v, seed)
            datasets.update({c.digest(): c for c in (ds_cfg, ev_cfg)})
        for cfg in datasets.values():  # generated once, by the Ray engine, before any cell
            sw.dataset(cfg, engine=eng)
        args = (str(sw.path.resolve()), str(sw.out.resolve()), sw.size_name, sw.seeds, sw.encoder)
        for need in sorted(set(gpus.values())):
            tasks = [([(a.name, b.name, c) for a, b, c in g],) for run, g in groups.items() if gpus[run] == need]
            spec = Workers(CellWorker, args, method="run_group", cpus=cell_cpus, gpus=need, retries=3)
            for _ in eng.map(spec, tasks):
                pass
