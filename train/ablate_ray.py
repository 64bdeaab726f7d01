"""Sweep cells on a Ray cluster: datasets first (through the Ray generation engine), then one
Ray task per training run, which trains once and evaluates every cell that shares the run.

A task records a crashed cell in its error.txt exactly as the local engine does, so the report
(written by the driver from the cell folders) is the same. Ray retries a task whose worker dies
(``max_retries``); a cell is done only when its metrics.json exists, so a retried task redoes
exactly the unfinished cells. Needs the sweep folder on a file system every node mounts.
"""

from __future__ import annotations

from simscenes.errors import SweepError


def _run_group(
    path: str, out: str, size: str | None, seeds: list[int], encoder: str, names: list[tuple], threads: int
) -> list:
    import torch

    from .ablate import Sweep

    torch.set_num_threads(threads)
    sw = Sweep(path, out, size, progress=False, seeds=seeds, encoder=encoder)
    by = {(s.name, v.name, seed): (s, v, seed) for s, v, seed in sw.cells(seeds)}
    return [sw.run_cell_recorded(*by[tuple(n)]) for n in names]


def run_on_ray(sw, cells: list, address: str | None, cell_cpus: int) -> None:
    """Run ``cells`` of Sweep ``sw`` on the cluster at ``address`` (None: a new local instance)."""
    from simscenes.engines.ray_engine import RayEngine

    if cell_cpus < 1:
        raise SweepError(f"--cell-cpus must be >= 1, got {cell_cpus}")
    todo = [c for c in cells if not (sw._cell(*c) / "metrics.json").is_file()]
    if not todo:
        return
    engine = RayEngine(address)
    ray = engine._connect()
    try:
        have_gpus = ray.cluster_resources().get("GPU", 0)
    finally:
        ray.shutdown()
    groups: dict = {}
    for s, v, seed in todo:
        groups.setdefault(sw.run_dir(s, v, seed), []).append((s, v, seed))
    gpus = {}
    for run, group in groups.items():  # checked before anything is generated or trained
        s, v, seed = group[0]
        device = sw.configs(s, v, seed)[2].device
        gpus[run] = 1 if device == "cuda" or (device == "auto" and have_gpus) else 0
        if gpus[run] and not have_gpus:
            raise SweepError(f"cell {s.name}/{v.name}/seed{seed} asks for device cuda, but the Ray cluster has no GPU")
    datasets = {}
    for s, v, seed in todo:
        ds_cfg, ev_cfg, _ = sw.configs(s, v, seed)
        datasets.update({c.digest(): c for c in (ds_cfg, ev_cfg)})
    for cfg in datasets.values():  # generated once, by the Ray engine, before any cell
        sw.dataset(cfg, engine="ray", address=address)
    ray = engine._connect()
    try:
        task = ray.remote(max_retries=3)(_run_group)
        refs = [
            task.options(num_cpus=cell_cpus, num_gpus=gpus[run]).remote(
                str(sw.path.resolve()),
                str(sw.out.resolve()),
                sw.size_name,
                sw.seeds,
                sw.encoder,
                [(a.name, b.name, c) for a, b, c in group],
                cell_cpus,
            )
            for run, group in groups.items()
        ]
        ray.get(refs)
    finally:
        ray.shutdown()
