"""What the package ships and reads at run time, found the same way in a checkout and in a wheel.

The shipped configs (``configs/``: scenes, train, pretrain, bench, ablations) and assets
(``assets/``: the pretrained encoder, golden frames, the frozen bench suite) are package data
of ``simscenes`` (in a checkout ``simscenes/configs`` and ``simscenes/assets`` link to the
top-level folders), read through ``importlib.resources``; nothing uses ``Path(__file__)``.

Wherever a config is asked for, a file path is taken as it is, and otherwise a preset name:
``indoor`` (of the command's kind: ``generate`` looks in ``scenes``), or ``KIND/NAME``
(``bench/room-rich``, ``train/cpu-frozen``), with or without ``.yaml``.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

from .errors import ConfigError

KINDS = ("scenes", "train", "pretrain", "bench", "ablations")


def shipped(*parts: str) -> Path:
    """The path of a file or folder the package ships, e.g. ``shipped("assets", "encoder")``
    (callers say what is missing when it is not there)."""
    return Path(os.fspath(resources.files("simscenes").joinpath(*parts)))


def presets(kind: str) -> list[str]:
    """Names of the shipped configs of ``kind`` (e.g. ``scenes``: demo, indoor, ...)."""
    return sorted(p.stem for p in shipped("configs", kind).glob("*.yaml"))


def config_path(arg: str | Path, kind: str) -> Path:
    """A config file: ``arg`` itself when it names a file, else the shipped preset it names
    (``NAME`` of ``kind``, or ``KIND/NAME``). Unknown names are a ``ConfigError`` listing the
    presets there are."""
    path = Path(arg)
    if path.is_file():
        return path
    name = str(arg).removesuffix(".yaml")
    want_kind, _, stem = name.rpartition("/")
    if want_kind and want_kind not in KINDS or "/" in stem or not stem:
        raise ConfigError(f"config file not found: {arg}")
    want_kind = want_kind or kind
    found = shipped("configs") / want_kind / f"{stem}.yaml"
    if found.is_file():
        return found
    raise ConfigError(
        f"config file not found: {arg} (nor a shipped {want_kind} preset of that name; "
        f"presets: {', '.join(presets(want_kind))})"
    )


def config_label(path: Path | None) -> str:
    """How errors name a config: ``KIND/NAME (a shipped preset)`` for a preset, else its path."""
    if path is None:
        return "defaults"
    try:
        rel = Path(path).resolve().relative_to(shipped("configs").resolve())
    except ValueError:
        return str(path)
    return f"{rel.with_suffix('').as_posix()} (a shipped preset)"
