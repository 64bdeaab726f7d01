"""Execution engines for ``generate``, by name: ``local`` (multiprocessing, the embedded
default) and ``ray`` (a Ray cluster). Planning stays in the driver and every engine runs the
same ``writer.ChunkWorker``, so the bytes written do not depend on the engine or the worker
count. A new engine is one module with a class (``name``, ``__init__(address)``,
``run(tasks, init_args, workers, on_done)``) plus one entry here.
"""

from __future__ import annotations

from ..errors import ConfigError
from .local import LocalEngine
from .ray_engine import RayEngine

ENGINES = {"local": LocalEngine, "ray": RayEngine}


def make_engine(name: str, address: str | None = None):
    """The engine ``name`` (``address``: the Ray cluster to join, for ``ray``)."""
    if name not in ENGINES:
        raise ConfigError(f"unknown engine {name!r}; use one of {sorted(ENGINES)}")
    return ENGINES[name](address)
