"""The sweep file: settings x variants x seeds (x methods), sizes, validated like every config."""

from __future__ import annotations

import copy
from typing import Literal, Optional, Union

from pydantic import Field, model_validator

from simscenes.config import Strict, parse_config, read_yaml
from simscenes.errors import DatasetFileError, SweepError
from simscenes.io import files

from ..methods.command import CommandStanza


class Setting(Strict):
    name: str
    value: float  # x-axis position in plots
    dataset: dict = {}  # overrides of the training (and evaluation) dataset config
    eval_dataset: dict = {}  # overrides applied to the evaluation dataset only
    train: dict = {}


class Variant(Strict):
    """An ablation: its dataset overrides apply to every method, its training overrides and
    estimators to the methods that take variants (``Method.uses_variants``; the plan checks the
    estimators against each such method's ``estimator_choices``)."""

    name: str
    dataset: dict = {}
    train: dict = {}
    estimators: list[str] = ["kabsch-weighted"]


class Size(Strict):
    dataset: dict = {}
    train: dict = {}
    seeds: Optional[list[int]] = None


class MethodEntry(Strict):
    """A built-in method by name with its options (``sift-pnp``: ``SiftPnpOptions`` fields)."""

    name: str
    options: dict = {}


class SweepConfig(Strict):
    name: str
    scene: Optional[str] = None  # dataset YAML, relative to the sweep file
    data: Optional[str] = None  # or a dataset folder in any readable format (a COLMAP capture), relative to it
    train: str  # training YAML, relative to the sweep file
    axis_label: str = "setting"
    seeds: list[int] = [0]
    split: Literal["test"] = "test"
    settings: list[Setting] = Field(min_length=1)
    variants: list[Variant] = Field(min_length=1)
    sizes: dict[str, Size] = {}
    # the methods a run computes by default (names of registered methods, registered methods with
    # options, or command stanzas; none given: those registered with ``Method.default = True``);
    # not part of the sweep's identity: methods can be added to a folder later
    methods: Optional[list[Union[str, MethodEntry, CommandStanza]]] = None

    @model_validator(mode="after")
    def _one_source(self):
        if (self.scene is None) == (self.data is None):
            raise ValueError("give the sweep's data as `scene:` (a scene config) or `data:` (a dataset folder), one")
        return self

    def synthetic_axes(self) -> list[str]:
        """The settings and variants that change the generated scene (``dataset``, ``eval_dataset``):
        what a sweep on real data cannot vary."""
        return [f"setting {s.name}" for s in self.settings if s.dataset or s.eval_dataset] + [
            f"variant {v.name}" for v in self.variants if v.dataset
        ]


def deep_merge(base: dict, *over: dict) -> dict:
    out = copy.deepcopy(base)
    for o in over:
        for k, v in o.items():
            out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def load_sweep(path) -> SweepConfig:
    """A sweep file; its setting and variant names are folder names, so each is a plain name
    (``files.safe_name``: no separator, ``..``, leading dot, NUL or newline) and unique."""
    cfg = parse_config(SweepConfig, read_yaml(path), str(path))
    for kind, names in (("setting", [s.name for s in cfg.settings]), ("variant", [v.name for v in cfg.variants])):
        for n in names:
            try:
                files.safe_name(n, f"{path}: {kind}")
            except DatasetFileError as err:
                raise SweepError(str(err).replace("file or folder name", f"{kind} name (it names a folder)")) from None
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise SweepError(f"{path}: two {kind}s are named {twice[0]!r}; each names its own folder")
    return cfg
