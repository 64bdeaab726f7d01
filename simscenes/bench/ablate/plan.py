"""A sweep's plan: its identity (digest, folder claim), its cells (method x setting x variant x
seed), each cell's configs, method, run folder and cell folder, and what is finished.

Datasets and runs are keyed by content digests, so cells that differ only in their evaluation
data share one training run, and a method that uses no labels (``sift-pnp``) maps once for
every sparsity setting. A cell is finished iff its ``metrics.json`` exists.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from simscenes.config import DatasetConfig, parse_config, read_yaml
from simscenes.errors import SweepError
from simscenes.hashing import digest
from simscenes.io import files
from simscenes.resources import config_path

from ..methods import Method, MethodSpec, default_methods, resolve
from .config import Setting, Size, Variant, deep_merge, load_sweep


@dataclass(frozen=True)
class Captured:
    """A sweep's data given as a dataset folder (``data:``, ``ablate --data``): the training and the
    evaluation data of every cell, imported once into the sweep folder in the simscenes layout."""

    path: Path
    identity: str  # the reader's identity of the folder's content

    def digest(self) -> str:
        return _digest({"captured": self.identity})


@dataclass(frozen=True)
class Cell:
    method: str
    setting: Setting
    variant: Variant
    seed: int

    @property
    def name(self) -> str:
        return f"{self.method}/{self.setting.name}/{self.variant.name}/seed{self.seed}"

    @property
    def key(self) -> tuple[str, str, str, int]:
        return (self.method, self.setting.name, self.variant.name, self.seed)


def _digest(obj) -> str:
    return digest(obj, 12)


class Plan:
    """The plan of sweep ``path`` in folder ``out`` at ``size``. ``settings`` / ``variants`` /
    ``methods`` (names) restrict which cells are run, e.g. to split a sweep across sessions in
    order of interest; reports cover every cell, over the requested seeds and every seed already
    run in ``out`` (``report_seeds``)."""

    def __init__(
        self,
        path,
        out,
        size: str | None = None,
        seeds: list[int] | None = None,
        settings: list[str] | None = None,
        variants: list[str] | None = None,
        regime: dict | None = None,
        methods: list[str] | None = None,
        train: str | None = None,
        data: str | Path | None = None,
    ):
        self.path, self.out = config_path(path, "ablations"), Path(out)
        self.data_arg = data  # a dataset folder in place of the sweep's scene or data
        self.train_preset = train  # another training preset than the sweep's (its regime, no copied sweep file)
        # training overrides applied to every cell after its variant (e.g. the encoder regime of
        # ``ablate --encoder``); part of the sweep's identity when given
        self.regime = dict(regime or {})
        self.cfg = load_sweep(self.path)
        if size is not None and size not in self.cfg.sizes:
            raise SweepError(f"{path}: no size {size!r}; has {sorted(self.cfg.sizes)}")
        self.method_args = list(methods) if methods else None  # as given (names or stanza files)
        self.methods: dict[str, MethodSpec] = resolve(
            default_methods() if self.cfg.methods is None else self.cfg.methods, self.path.parent, methods
        )
        for spec in self.methods.values():  # the variants' estimators, by the methods they apply to
            choices = spec.cls.estimator_choices
            for v in self.cfg.variants if spec.uses_variants else ():
                bad = [e for e in v.estimators if e not in choices]
                if bad:
                    raise SweepError(f"{path}: variant {v.name}: {spec.name} has no estimators {bad}; "
                                     f"choose from {list(choices)}")  # fmt: skip
        self.only = {}
        for kind, names, have in (("setting", settings, self.cfg.settings), ("variant", variants, self.cfg.variants)):
            known = [x.name for x in have]
            bad = [n for n in names or () if n not in known]
            if bad:
                raise SweepError(f"{path}: unknown {kind}(s) {bad}; the sweep has {known}")
            self.only[kind] = set(names) if names else set(known)
        self.size = self.cfg.sizes.get(size, Size()) if size else Size()
        self.size_name = size
        self.seeds = list(seeds) if seeds else (self.size.seeds or self.cfg.seeds)  # not in the digest:
        # a later run with more seeds reuses the finished cells
        base = self.path.parent
        folder = Path(data) if data is not None else (base / self.cfg.data) if self.cfg.data else None
        self.captured, self.scene_raw = None, None
        if folder is not None:
            synthetic = self.cfg.synthetic_axes()
            if synthetic:
                raise SweepError(
                    f"{path}: {', '.join(synthetic)} change the generated scene (`dataset:`), which a dataset folder "
                    "cannot; a sweep on your data varies the label settings (sparsity, label noise) and the methods"
                )
            from simscenes.io.formats import load_dataset

            ds = load_dataset(folder)
            if not {"train", "test"} <= set(ds.splits()):
                raise SweepError(f"{folder}: a sweep's data needs a train and a test split, it has {ds.splits()}")
            self.captured = Captured(folder.resolve(), f"{ds.format}:{ds.identity()}")
        else:
            self.scene_raw = read_yaml((base / self.cfg.scene).resolve())
        self.train_raw = read_yaml(config_path(train, "train") if train else (base / self.cfg.train).resolve())
        source = {"data"} if self.captured is None else {"scene", "data"}  # the data's content stands for it
        ident = {  # the methods are not part of it: a folder's methods can grow
            "sweep": self.cfg.model_dump(mode="json", exclude={"methods"} | source),
            "size": size,
            "train": self.train_raw,
        }
        if self.captured is None:
            ident["scene"] = self.scene_raw
        else:
            ident["data"] = self.captured.identity
        if self.regime:  # a sweep without one keeps the digest it had before regimes
            ident["regime"] = self.regime
        self.digest = _digest(ident)
        for cell in self.cells(self.seeds[:1]):  # the whole sweep is valid before sweep.json is written
            self.method(cell)  # its training options, read by the method, and so its datasets' configs
            self.configs(cell)
        self._claim()

    def _claim(self) -> None:
        meta = self.out / "sweep.json"
        if meta.is_file():
            have = json.loads(meta.read_text()).get("digest")
            if have != self.digest:
                raise SweepError(
                    f"{self.out} holds a different sweep (digest {have} != {self.digest}); use another --out"
                )
        elif self.out.exists() and any(self.out.iterdir()):
            raise SweepError(f"{self.out} is not empty and holds no sweep.json")
        self.out.mkdir(parents=True, exist_ok=True)
        files.atomic_write_text(meta, json.dumps({"digest": self.digest, "name": self.cfg.name}) + "\n")

    def cells(self, seeds: list[int] | None = None, methods=None) -> list[Cell]:
        """Every cell of the plan's methods (or ``methods``) over ``seeds`` (default: the run's)."""
        return [
            Cell(m, s, v, seed)
            for m in (methods or self.methods)
            for s in self.cfg.settings
            for v in self.cfg.variants
            for seed in (self.seeds if seeds is None else seeds)
        ]

    def selected(self) -> list[Cell]:
        """The cells this run computes (the ``--setting`` / ``--variant`` filters applied)."""
        return [
            c for c in self.cells() if c.setting.name in self.only["setting"] and c.variant.name in self.only["variant"]
        ]

    def cell(self, key) -> Cell:
        m, s, v, seed = key
        for c in self.cells([int(seed)], [m]):
            if c.key == (m, s, v, int(seed)):
                return c
        raise SweepError(f"no cell {key} in {self.path}")

    @property
    def report_seeds(self) -> list[int]:
        """The seeds this run asked for and every seed with a finished or crashed cell in the
        folder, so a run that adds seeds reports over all of them."""
        done = set()
        for c in (self.out / "cells").glob("*/*/seed*"):
            n = c.name[4:].split("-", 1)[0]
            if n.isdigit() and ((c / "metrics.json").is_file() or (c / "error.txt").is_file()):
                done.add(int(n))
        return sorted(set(self.seeds) | done)

    def configs(self, cell: Cell):
        """(training dataset, evaluation dataset, training options) of a cell: the options are the
        sweep's ``train:`` under the cell's size, setting, variant and regime, with its seed; the
        bench reads the label spec from them (``LabelSpec.of``), the method the rest."""
        s, v = cell.setting, cell.variant
        tcfg = deep_merge(self.train_raw, self.size.train, s.train, v.train, self.regime, {"seed": cell.seed})
        if self.captured is not None:  # the data as it is: a size's dataset part does not apply
            return self.captured, self.captured, tcfg
        train_ds = deep_merge(self.scene_raw, self.size.dataset, v.dataset, s.dataset)
        eval_ds = deep_merge(train_ds, s.eval_dataset)
        return (
            parse_config(DatasetConfig, train_ds, f"{self.path} [{s.name}/{v.name}] dataset"),
            parse_config(DatasetConfig, eval_ds, f"{self.path} [{s.name}/{v.name}] eval dataset"),
            tcfg,
        )

    def method(self, cell: Cell, cpus: int = 1):
        spec = self.methods.get(cell.method)
        if spec is None:
            raise SweepError(f"the sweep runs no method {cell.method!r} (it runs {sorted(self.methods)})")
        where = f"{self.path} [{cell.setting.name}/{cell.variant.name}] train"
        return spec.make(self.configs(cell)[2], tuple(cell.variant.estimators), cpus, where)

    def estimators(self, cell: Cell) -> list[str]:
        """The names a cell's rows carry (the method says: our network's are the variant's estimators)."""
        spec = self.methods.get(cell.method)
        return spec.row_names(cell.variant.estimators) if spec else Method.row_names(cell.method, ())

    def run_dir(self, cell: Cell) -> Path:
        """The method's run a cell uses (cells that differ only in evaluation share it; a method
        that uses no labels shares it across label settings): keyed by the training data, the
        method's identity and the seed."""
        ds_cfg = self.configs(cell)[0]
        return self.out / "runs" / _digest([ds_cfg.digest(), self.method(cell).identity(), cell.seed])

    def cell_dir(self, cell: Cell) -> Path:
        spec = self.methods.get(cell.method)  # a method found only by its folders: the default name
        name = spec.cell_folder(cell.seed) if spec else Method.cell_folder(cell.method, cell.seed)
        return self.out / "cells" / cell.setting.name / cell.variant.name / name

    def dataset_dir(self, cfg: DatasetConfig | Captured) -> Path:
        return self.out / "datasets" / cfg.digest()

    def occluded(self, cell: Cell) -> bool:
        """Whether the cell's evaluation data has occluders (the judge then draws weight overlays)."""
        ev = self.configs(cell)[1]
        return isinstance(ev, DatasetConfig) and ev.occluders.count > 0

    def eval_stats(self, cell: Cell) -> dict:
        """``stats`` of the cell's evaluation dataset (occluder coverage per split and sequence)."""
        path = self.dataset_dir(self.configs(cell)[1]) / "dataset.json"
        return json.loads(path.read_text())["stats"] if path.is_file() else {}
