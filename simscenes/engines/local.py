"""The local engine (the embedded default): this process, or a pool of worker processes."""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import threading
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from pathlib import Path

from ..errors import ConfigError, EngineError
from .base import Workers, build_worker, call, close, thread_env

_WORKER = None  # this process's worker (the pool initializer builds it)
_SPEC: Workers | None = None


def _init(spec: Workers, threads: int) -> None:
    global _WORKER, _SPEC
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle: it ends the workers
    _SPEC, _WORKER = spec, build_worker(spec, threads)


def _run(task):
    return call(_WORKER, _SPEC, task)


@contextmanager
def _sigint_ignored():
    """SIGINT ignored in this (main) thread while the block runs: processes started in it inherit
    that, so a Ctrl-C while a worker still imports cannot print its traceback; elsewhere a no-op."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


class LocalEngine:
    """``workers`` = 1 (the default): every task in this process, in order; more: a spawn pool,
    one worker per process, each process's thread pools sized cores / workers. A worker process
    that dies stops the run with a clear error (what finished is kept)."""

    name = "local"

    def __init__(self, address: str | None = None):
        if address is not None:
            raise ConfigError("--address applies to --engine ray only")

    def __enter__(self) -> LocalEngine:
        return self

    def __exit__(self, *exc) -> None:
        return None

    def resources(self) -> dict[str, float]:
        import torch

        return {"CPU": float(os.cpu_count() or 1), "GPU": float(torch.cuda.device_count())}

    def check_shared(self, folder: Path) -> None:
        return None  # one machine: every worker sees this machine's files

    def map(self, spec: Workers, tasks: Sequence[tuple], workers: int | None = None) -> Iterator:
        if not tasks:
            return
        n = min(workers or 1, len(tasks))
        if n == 1:
            w = build_worker(spec, None)
            try:
                for t in tasks:
                    yield call(w, spec, t)
            finally:
                close(w)
            return
        threads = max(1, (os.cpu_count() or 1) // n)
        before = set(mp.active_children())
        # the executor starts its processes when tasks are submitted: keep the environment set
        with (
            thread_env(threads),
            ProcessPoolExecutor(
                n, mp_context=mp.get_context("spawn"), initializer=_init, initargs=(spec, threads)
            ) as pool,
        ):
            futures, interrupted = [], False
            try:  # a worker can die while tasks are still being submitted: submit raises then
                with _sigint_ignored():  # the workers start (on the first submit) with Ctrl-C ignored
                    futures.extend(pool.submit(_run, t) for t in tasks)
                for fut in as_completed(futures):
                    yield fut.result()
            except KeyboardInterrupt:  # Ctrl-C: the workers (which ignore it) end now, mid-task
                interrupted = True  # the pool marks its futures broken itself (cancelling them too races it)
                for p in set(mp.active_children()) - before:
                    p.terminate()
                raise
            except BrokenProcessPool:
                raise EngineError(
                    "a worker process died (killed, or out of memory); the work it and the others finished is "
                    "complete and kept: run the same command again to resume, or use --engine ray, which "
                    "restarts dead workers"
                ) from None
            finally:
                for fut in futures if not interrupted else ():
                    fut.cancel()
