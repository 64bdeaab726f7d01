"""The execution seam: every fan-out of work over processes or nodes goes through ``Engine.map``.

Generation's render chunks, ``verify``'s frame checks and a sweep's training runs are each
``engine.map(Workers(...), tasks)``. A worker is built once per process (a renderer costs a GL
context, a mitsuba scene and compiled kernels; a training worker its torch threads) and is
then given task after task. Failure semantics are the engine's: the local engine stops with a
clear ``EngineError`` when a worker process dies (the work finished so far is kept); Ray
restarts a dead worker and retries its task, a bounded number of times (a task that kills its
worker every time ends the run with an ``EngineError`` too). Every task must therefore be safe
to run twice (atomic, deterministic writes).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

THREAD_ENV = ("LP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")


@dataclass(frozen=True)
class Workers:
    """How ``map`` builds the worker of each process and calls it.

    ``factory(*args, threads=T)`` runs once per worker process (``T``: the CPU threads it may
    use; ``None`` when the work runs in the calling process, whose settings stay as they are);
    each task ``t`` is then ``getattr(worker, method)(*t)``. ``cpus`` and ``gpus`` are what one
    worker holds (Ray schedules by them); ``retries``: how often Ray re-runs a task whose
    worker died before the run stops with an ``EngineError``."""

    factory: Callable[..., Any]
    args: tuple = ()
    method: str = "__call__"
    cpus: int = 1
    gpus: int = 0
    retries: int = 3


class Engine(Protocol):
    """A context manager (``__enter__`` connects: errors such as a cluster that does not answer
    or refuses this client come there, before the caller writes anything)."""

    name: str

    def __enter__(self) -> Engine: ...

    def __exit__(self, *exc) -> None: ...

    def resources(self) -> dict[str, float]:
        """``{"CPU": n, "GPU": m}`` of the machine or cluster."""
        ...

    def map(self, spec: Workers, tasks: Sequence[tuple], workers: int | None = None) -> Iterator[Any]:
        """Each task's result, in the order tasks finish; ``workers``: worker processes
        (``None``: the engine's default)."""
        ...

    def check_shared(self, folder: Path) -> None:
        """Raise ``EngineError`` unless every worker sees ``folder`` (a shared file system)."""
        ...


def build_worker(spec: Workers, threads: int | None):
    return spec.factory(*spec.args, threads=threads)


def call(worker, spec: Workers, task: tuple):
    return getattr(worker, spec.method)(*task)


def close(worker) -> None:
    closer = getattr(worker, "close", None)
    if callable(closer):
        closer()


@contextmanager
def thread_env(threads: int):
    """Environment for worker processes started inside the block: every thread pool (llvmpipe,
    OpenBLAS, OpenMP) sized to ``threads``. Measured: with N workers on N cores, idle BLAS
    threads spinning after numpy calls doubled each worker's CPU time (docs/RESULTS.md)."""
    old = {k: os.environ.get(k) for k in THREAD_ENV}
    os.environ.update({k: str(threads) for k in THREAD_ENV})
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
