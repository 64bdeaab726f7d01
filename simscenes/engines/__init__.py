"""Execution engines, by name: ``local`` (this machine's processes, the embedded default) and
``ray`` (a Ray cluster). Every fan-out (generation, ``verify``, sweep cells) is one
``Engine.map`` (``engines/base.py``), and planning stays in the caller, so the bytes written do
not depend on the engine or the worker count. A new engine is one module with a class that
implements ``base.Engine`` plus one entry in ``ENGINES``.
"""

from __future__ import annotations

from ..errors import ConfigError
from .base import Engine, Workers
from .local import LocalEngine
from .ray_engine import RayEngine

ENGINES = {"local": LocalEngine, "ray": RayEngine}


def make_engine(name: str, address: str | None = None) -> Engine:
    """The engine ``name`` (``address``: the Ray cluster to join, for ``ray``); use it as a
    context manager: ``with make_engine("ray", "auto") as eng: eng.map(...)``."""
    if name not in ENGINES:
        raise ConfigError(f"unknown engine {name!r}; use one of {sorted(ENGINES)}")
    return ENGINES[name](address)


__all__ = ["ENGINES", "Engine", "Workers", "make_engine"]
