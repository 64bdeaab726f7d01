"""``simscenes ablate``: a resumable sweep of settings x variants x seeds -> tables and plots.

A cell (setting, variant, seed) is: generate (or reuse) its training dataset, train (or reuse
an identical run), generate (or reuse) its evaluation dataset, evaluate its estimators.
Datasets and runs are keyed by content digests, so settings that only change the evaluation
data (e.g. test-time occlusion) share one training run. A cell is done iff its metrics.json
exists; a crashed cell is recorded (error.txt) and the sweep goes on.
"""

from __future__ import annotations

import copy
import csv
import json
import traceback
from pathlib import Path
from typing import Literal, Optional

import numpy as np
from pydantic import Field, model_validator
from tqdm import tqdm

from simscenes.config import DatasetConfig, Strict, parse_config, read_yaml
from simscenes.errors import SweepError
from simscenes.hashing import digest
from simscenes.io import files
from simscenes.resources import config_path

from .config import TrainConfig
from .estimators import ESTIMATORS


class Setting(Strict):
    name: str
    value: float  # x-axis position in plots
    dataset: dict = {}  # overrides of the training (and evaluation) dataset config
    eval_dataset: dict = {}  # overrides applied to the evaluation dataset only
    train: dict = {}


class Variant(Strict):
    name: str
    dataset: dict = {}
    train: dict = {}
    estimators: list[str] = ["kabsch-weighted"]

    @model_validator(mode="after")
    def _known(self):
        bad = [e for e in self.estimators if e not in ESTIMATORS]
        if bad:
            raise ValueError(f"variant {self.name}: unknown estimators {bad}; choose from {sorted(ESTIMATORS)}")
        return self


class Size(Strict):
    dataset: dict = {}
    train: dict = {}
    seeds: Optional[list[int]] = None


class SweepConfig(Strict):
    name: str
    scene: str  # dataset YAML, relative to the sweep file
    train: str  # training YAML, relative to the sweep file
    axis_label: str = "setting"
    seeds: list[int] = [0]
    split: Literal["test"] = "test"
    settings: list[Setting] = Field(min_length=1)
    variants: list[Variant] = Field(min_length=1)
    sizes: dict[str, Size] = {}


def deep_merge(base: dict, *over: dict) -> dict:
    out = copy.deepcopy(base)
    for o in over:
        for k, v in o.items():
            out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def _digest(obj) -> str:
    return digest(obj, 12)


def load_sweep(path) -> SweepConfig:
    """A sweep file (its own path, or a shipped sweep's name: ``occlusion``)."""
    cfg = parse_config(SweepConfig, read_yaml(path), str(path))
    for n in [s.name for s in cfg.settings] + [v.name for v in cfg.variants]:
        if "/" in n:
            raise SweepError(f"{path}: names must not contain '/': {n!r}")
    return cfg


class Sweep:
    """Plans and runs one sweep in ``out``; ``size`` picks an entry of the config's sizes.

    ``settings`` / ``variants`` (names) restrict which cells ``run`` computes, e.g. to split a
    sweep across sessions in order of interest; the report still lists every cell, over the
    requested seeds and every seed already run in ``out`` (``report_seeds``).
    """

    def __init__(
        self,
        path,
        out,
        size: str | None = None,
        progress: bool = True,
        seeds: list[int] | None = None,
        settings: list[str] | None = None,
        variants: list[str] | None = None,
        encoder: str = "scratch",
    ):
        self.path, self.out, self.progress, self.encoder = config_path(path, "ablations"), Path(out), progress, encoder
        self.regime = {}  # the encoder regime, applied to every cell's training (after its variant)
        if encoder != "scratch":
            from .encoder import load_encoder

            enc = load_encoder(None)
            self.regime = {"encoder": encoder, "width": enc["width"], "norm": enc["norm"]}
        self.cfg = load_sweep(self.path)
        if size is not None and size not in self.cfg.sizes:
            raise SweepError(f"{path}: no size {size!r}; has {sorted(self.cfg.sizes)}")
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
        self.scene_raw = read_yaml((base / self.cfg.scene).resolve())
        self.train_raw = read_yaml((base / self.cfg.train).resolve())
        ident = {
            "sweep": self.cfg.model_dump(mode="json"),
            "size": size,
            "scene": self.scene_raw,
            "train": self.train_raw,
        }
        if self.regime:  # a scratch sweep keeps the digest it had before the encoder axis
            ident["regime"] = self.regime
        self.digest = _digest(ident)
        self._claim()

    def _claim(self):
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

    def cells(self, seeds: list[int] | None = None):
        for s in self.cfg.settings:
            for v in self.cfg.variants:
                for seed in self.seeds if seeds is None else seeds:
                    yield s, v, seed

    @property
    def report_seeds(self) -> list[int]:
        """The seeds this run asked for and every seed with a finished or crashed cell in the
        folder, so a run that adds seeds reports over all of them."""
        done = {
            int(c.name[4:])
            for c in (self.out / "cells").glob("*/*/seed*")
            if c.name[4:].isdigit() and ((c / "metrics.json").is_file() or (c / "error.txt").is_file())
        }
        return sorted(set(self.seeds) | done)

    def configs(self, s: Setting, v: Variant, seed: int):
        train_ds = deep_merge(self.scene_raw, self.size.dataset, v.dataset, s.dataset)
        eval_ds = deep_merge(train_ds, s.eval_dataset)
        tcfg = deep_merge(self.train_raw, self.size.train, s.train, v.train, self.regime, {"seed": seed})
        return (
            parse_config(DatasetConfig, train_ds, f"{self.path} [{s.name}/{v.name}] dataset"),
            parse_config(DatasetConfig, eval_ds, f"{self.path} [{s.name}/{v.name}] eval dataset"),
            parse_config(TrainConfig, tcfg, f"{self.path} [{s.name}/{v.name}] train"),
        )

    def dataset(self, cfg: DatasetConfig, engine="local") -> Path:
        """The sweep's folder of the dataset ``cfg`` (generated, or resumed, on first use)."""
        from simscenes.generate import generate

        path = self.out / "datasets" / cfg.digest()
        if (
            not (path / "dataset.json").is_file()
            or json.loads((path / "dataset.json").read_text())["status"] != "complete"
        ):
            generate(cfg, path, progress=False, engine=engine)
        return path

    def run_cell(self, s: Setting, v: Variant, seed: int) -> Path:
        from .evaluate import evaluate
        from .trainer import Trainer

        cell = self.cell_dir(s, v, seed)
        if (cell / "metrics.json").is_file():
            return cell
        ds_cfg, ev_cfg, tcfg = self.configs(s, v, seed)
        train_data = self.dataset(ds_cfg)
        # keyed on every field that changes the result (TrainConfig.digest leaves out `steps`
        # so that a resumed run may be extended; here a different step count is another run)
        run = self.run_dir(s, v, seed)
        if not (run / "done").is_file():
            Trainer(tcfg, train_data, run, progress=False).train()
            files.atomic_write_text(run / "done", "ok\n")
        eval_data = self.dataset(ev_cfg)
        evaluate(run, eval_data, self.cfg.split, cell, tuple(v.estimators), overlays=4 if ev_cfg.occluders.count else 0)
        files.atomic_write_text(cell / "run.txt", f"{run}\n{train_data}\n{eval_data}\n")
        return cell

    def run(self, engine: str = "local", address: str | None = None, cell_cpus: int = 1) -> dict:
        """Run every unfinished cell, then write results.csv, results.md and plots. ``engine``:
        ``local`` (cells one after another here) or ``ray`` (datasets generated first through the
        Ray engine, then one Ray task per training run, running the cells that share it, with
        ``cell_cpus`` CPUs and a GPU where the training config asks for cuda)."""
        cells = [
            (s, v, seed)
            for s, v, seed in self.cells()
            if s.name in self.only["setting"] and v.name in self.only["variant"]
        ]
        if engine == "ray":
            from .ablate_ray import run_on_ray

            run_on_ray(self, cells, address, cell_cpus)
            return self.report()
        if engine != "local":
            raise SweepError(f"unknown engine {engine!r}; use local or ray")
        bar = tqdm(cells, desc=f"ablate {self.cfg.name}", disable=not self.progress)
        for s, v, seed in bar:
            bar.set_postfix_str(f"{s.name} / {v.name} / seed {seed}")
            self.run_cell_recorded(s, v, seed)
        return self.report()

    def run_cell_recorded(self, s: Setting, v: Variant, seed: int) -> str:
        """``run_cell``, with a crash recorded in the cell's error.txt (the sweep goes on)."""
        cell = self.cell_dir(s, v, seed)
        try:
            self.run_cell(s, v, seed)
            (cell / "error.txt").unlink(missing_ok=True)
            return "ok"
        except Exception:  # a crashed cell is recorded; the sweep goes on
            cell.mkdir(parents=True, exist_ok=True)
            files.atomic_write_text(cell / "error.txt", traceback.format_exc())
            return "crashed"

    def run_dir(self, s: Setting, v: Variant, seed: int) -> Path:
        """The training run a cell uses (cells that differ only in evaluation share it)."""
        ds_cfg, _, tcfg = self.configs(s, v, seed)
        return self.out / "runs" / _digest([ds_cfg.digest(), tcfg.result_fields(with_steps=True), seed])

    def cell_dir(self, s: Setting, v: Variant, seed: int) -> Path:
        return self.out / "cells" / s.name / v.name / f"seed{seed}"

    def _eval_stats(self, s: Setting, v: Variant, seed: int) -> dict:
        """``stats`` of the cell's evaluation dataset (occluder coverage per split and sequence)."""
        path = self.out / "datasets" / self.configs(s, v, seed)[1].digest() / "dataset.json"
        return json.loads(path.read_text())["stats"] if path.is_file() else {}

    def rows(self) -> list[dict]:
        rows = []
        for s, v, seed in self.cells(self.report_seeds):
            cell = self.cell_dir(s, v, seed)
            base = {"setting": s.name, "value": s.value, "variant": v.name, "seed": seed}
            if (cell / "metrics.json").is_file():
                m = json.loads((cell / "metrics.json").read_text())
                cov = self._eval_stats(s, v, seed).get("occluder_coverage_mean", {}).get(self.cfg.split)
                for e in v.estimators:
                    r = m["estimators"][e]
                    rows.append(
                        {
                            **base,
                            "estimator": e,
                            "status": "ok",
                            "median_t_m": r["median_t_m"],
                            "median_r_deg": r["median_r_deg"],
                            "mean_t_m": r["mean_t_m"],
                            "mean_r_deg": r["mean_r_deg"],
                            "failures": r["failures"],
                            "test_coverage": cov,
                            **{f"recall_{k}": x for k, x in r["recall"].items()},
                            **(
                                {
                                    k: m["weights"][k]
                                    for k in ("auc_occluder", "mean_weight_occluder", "mean_weight_static")
                                }
                                if "weights" in m
                                else {}
                            ),
                        }
                    )
            else:
                status = "crashed" if (cell / "error.txt").is_file() else "missing"
                rows += [{**base, "estimator": e, "status": status} for e in v.estimators]
        return rows

    def report(self) -> dict:
        rows = self.rows()
        keys = sorted(
            {k for r in rows for k in r},
            key=lambda k: (k not in ("setting", "value", "variant", "estimator", "seed", "status"), k),
        )
        files.write_csv(self.out / "results.csv", rows, keys)
        md = self._markdown(rows) + self._per_sequence_markdown()
        files.atomic_write_text(self.out / "results.md", md)
        self._plots(rows)
        return {"rows": rows, "markdown": md}

    @staticmethod
    def _mean_std(t, a) -> str:
        """'t / r' for one seed, 't ± sd / r ± sd' over several."""
        t, a = np.asarray(t, float), np.asarray(a, float)
        if len(t) == 1:
            return f"{t[0]:.3f} / {a[0]:.2f}"
        return f"{t.mean():.3f} ± {t.std():.3f} / {a.mean():.2f} ± {a.std():.2f}"

    def _table(self, value) -> list[str]:
        """Markdown table, variant x estimator rows by setting columns; ``value(v, e, s)`` gives a cell."""
        names = [s.name for s in self.cfg.settings]
        lines = ["| variant | estimator | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
        for v in self.cfg.variants:
            for e in v.estimators:
                lines.append(f"| {v.name} | {e} | " + " | ".join(value(v, e, s) for s in self.cfg.settings) + " |")
        return lines

    def _variant_table(self, value) -> list[str]:
        """Markdown table, one row per variant by setting columns; ``value(v, s)`` gives a cell."""
        lines = [
            "| variant | " + " | ".join(s.name for s in self.cfg.settings) + " |",
            "|---|" + "---|" * len(self.cfg.settings),
        ]
        return lines + [
            f"| {v.name} | " + " | ".join(value(v, s) for s in self.cfg.settings) + " |" for v in self.cfg.variants
        ]

    def _markdown(self, rows) -> str:
        def value(v, e, s):
            rs = [r for r in rows if r["variant"] == v.name and r["estimator"] == e and r["setting"] == s.name]
            ok = [r for r in rs if r["status"] == "ok"]
            if not ok:
                return rs[0]["status"] if rs else "-"
            gaps = [f"{n} {st}" for st in ("crashed", "missing") if (n := sum(r["status"] == st for r in rs))]
            seeds = f" ({', '.join(gaps)} of {len(rs)} seeds)" if gaps else ""
            return self._mean_std([r["median_t_m"] for r in ok], [r["median_r_deg"] for r in ok]) + seeds

        head = f"# {self.cfg.name}: median translation (m) / rotation (deg), mean ± std over seeds {self.report_seeds}"
        lines = [head, ""] + self._table(value)
        diag = [r for r in rows if r.get("auc_occluder") is not None]
        if diag:

            def weights(v, st):
                # one row per (seed, estimator) holds the cell's diagnostics: keep one per seed
                rs = list({r["seed"]: r for r in diag if r["variant"] == v.name and r["setting"] == st.name}.values())
                if not rs:
                    return "-"
                wo, ws, auc = (
                    np.array([r[k] for r in rs]) for k in ("mean_weight_occluder", "mean_weight_static", "auc_occluder")
                )
                sd = f" ± {auc.std():.3f}" if len(rs) > 1 else ""
                return f"{wo.mean():.3f} / {ws.mean():.3f}, AUC {auc.mean():.3f}{sd}"

            lines += [
                "",
                "## weight head on occluded test frames: mean weight on occluder / static cells, "
                "ROC-AUC of (1 - w) for occluder cells (0.5 = chance), mean ± std over seeds",
                "",
            ]
            lines += self._variant_table(weights)
        return "\n".join(lines) + "\n"

    def _per_sequence_markdown(self) -> str:
        """The same table per test sequence, plus the achieved occluder coverage of each sequence
        (steering may reach its target in one sequence and not in another)."""
        per, cov = {}, {}
        for s, v, seed in self.cells(self.report_seeds):
            cell = self.cell_dir(s, v, seed)
            if not (cell / "metrics.json").is_file():
                continue
            m = json.loads((cell / "metrics.json").read_text())
            for e in v.estimators:
                for q, r in m["per_sequence"][e].items():
                    per.setdefault((q, v.name, e, s.name), []).append((r["median_t_m"], r["median_r_deg"]))
            seqs = self._eval_stats(s, v, seed).get("per_sequence", {})
            for q, st in seqs.items():
                split, _, name = q.partition("/")
                if split == self.cfg.split:
                    cov[(v.name, s.name, name)] = float(np.mean(st["occluder_coverage"]))
        names = sorted({k[0] for k in per})
        if len(names) < 2:
            return ""
        lines = []
        for q in names:

            def value(v, e, s, q=q):
                got = per.get((q, v.name, e, s.name))
                return self._mean_std(*zip(*got)) if got else "-"

            lines += ["", f"## test sequence {q}", ""] + self._table(value)
        if any(c > 0 for c in cov.values()):

            def coverage(v, s):
                return (
                    ", ".join(f"{q} {100 * cov[(v.name, s.name, q)]:.1f}%" for q in names if (v.name, s.name, q) in cov)
                    or "-"
                )

            lines += ["", "## achieved occluder coverage of the test split, per sequence (mean over frames)", ""]
            lines += self._variant_table(coverage)
        return "\n".join(lines) + "\n"

    def _plots(self, rows) -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 3, figsize=(15, 4))
        for v in self.cfg.variants:
            for e in v.estimators:
                xs, ts, tsd, rs_, rsd = [], [], [], [], []
                for s in self.cfg.settings:
                    ok = [
                        r
                        for r in rows
                        if r["variant"] == v.name
                        and r["estimator"] == e
                        and r["setting"] == s.name
                        and r["status"] == "ok"
                    ]
                    if ok:
                        t = np.array([r["median_t_m"] for r in ok])
                        a = np.array([r["median_r_deg"] for r in ok])
                        xs.append(s.value)
                        ts.append(t.mean())
                        tsd.append(t.std())
                        rs_.append(a.mean())
                        rsd.append(a.std())
                if xs:
                    label = f"{v.name} [{e}]"
                    order = np.argsort(xs)  # settings need not be listed in axis order
                    xs, ts, tsd, rs_, rsd = (np.asarray(a)[order] for a in (xs, ts, tsd, rs_, rsd))
                    axes[0].errorbar(xs, ts, yerr=tsd, marker="o", capsize=3, label=label)
                    axes[1].errorbar(xs, rs_, yerr=rsd, marker="o", capsize=3, label=label)
        values = np.array([s.value for s in self.cfg.settings])
        log_x = values.min() > 0 and values.max() / values.min() >= 10  # e.g. labelled % 100 .. 0.5
        for ax, yl in zip(axes[:2], ("median translation error (m)", "median rotation error (deg)")):
            ax.set_xscale("log" if log_x else "linear")
            ax.set_xlabel(self.cfg.axis_label)
            ax.set_ylabel(yl)
            ax.set_yscale("log")
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=7)
        last = self.cfg.settings[-1]
        for v in self.cfg.variants:
            for e in v.estimators:
                errs = []
                for seed in self.report_seeds:
                    fcsv = self.cell_dir(last, v, seed) / "frames.csv"
                    if fcsv.is_file():
                        with open(fcsv) as f:
                            errs += [float(r["t_err_m"]) for r in csv.DictReader(f) if r["estimator"] == e]
                if errs:
                    x = np.sort(np.array(errs))
                    axes[2].plot(x, np.arange(1, len(x) + 1) / len(x), label=f"{v.name} [{e}]")
        axes[2].set_xscale("log")
        axes[2].set_xlabel(f"translation error (m), setting {last.name}")
        axes[2].set_ylabel("fraction of frames (CDF)")
        axes[2].grid(alpha=0.3)
        fig.tight_layout()
        with files.atomic_path(self.out / "plots.png") as tmp:
            fig.savefig(tmp, dpi=100)
        plt.close(fig)
