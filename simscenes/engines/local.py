"""The local engine (the embedded default): this process, or a pool of worker processes."""

from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager

from ..errors import ConfigError, GenerationError
from ..writer import ChunkWorker

_WORKER: ChunkWorker | None = None  # this process's worker (the pool initializer builds it)


def _init(*args) -> None:
    global _WORKER
    _WORKER = ChunkWorker(*args)


def _render(task):
    return _WORKER.render(*task)


@contextmanager
def _thread_env(threads: int):
    """Environment for worker processes started inside the block: every thread pool (llvmpipe,
    OpenBLAS, OpenMP) sized to ``threads``. Measured: with N workers on N cores, idle BLAS
    threads spinning after numpy calls doubled each worker's CPU time (docs/RESULTS.md)."""
    names = ("LP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")
    old = {k: os.environ.get(k) for k in names}
    os.environ.update({k: str(threads) for k in names})
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class LocalEngine:
    """``workers`` = 1: render in this process; more: a spawn pool, one renderer per worker. A
    worker that dies stops the run with a clear error (its finished frames are kept)."""

    name = "local"

    def __init__(self, address: str | None = None):
        if address is not None:
            raise ConfigError("--address applies to --engine ray only")

    def run(self, tasks: list, init_args: tuple, workers: int, on_done) -> None:
        """Render every task ``(root, sequence plan, frame indices)``; ``on_done(n)`` per chunk."""
        if workers == 1 or len(tasks) <= 1:
            w = ChunkWorker(*init_args)
            try:
                for t in tasks:
                    on_done(len(w.render(*t)))
            finally:
                w.close()
            return
        n = min(workers, len(tasks))
        threads = max(1, (os.cpu_count() or 1) // n)
        ctx = mp.get_context("spawn")
        # the executor starts its processes when tasks are submitted: keep the environment set
        with (
            _thread_env(threads),
            ProcessPoolExecutor(n, mp_context=ctx, initializer=_init, initargs=(*init_args, threads)) as pool,
        ):
            try:
                for fut in as_completed([pool.submit(_render, t) for t in tasks]):
                    on_done(len(fut.result()))
            except BrokenProcessPool:
                raise GenerationError(
                    "a worker process died (killed, or out of memory); every frame it finished is complete "
                    "and kept: run the same command again to resume, or use --engine ray, which restarts "
                    "dead workers"
                ) from None
