"""A sweep's report, from its cell folders: ``results.csv`` (one row per method x setting x
variant x estimator x seed), ``results.md`` (mean ± population std over seeds, per test sequence,
weight-head diagnostics, achieved occluder coverage) and ``plots.png``.

A row's method tells which axes apply to it: a method that uses no labels (``sift-pnp``) shows
the label settings (sparsity, label policy, noise) as not applicable, and a variant's training
overrides and estimators are our network's alone; its dataset overrides apply to every method.
"""

from __future__ import annotations

import csv
import json
from dataclasses import replace

import numpy as np

from simscenes.io import files

from ..judge import SATURATED, WEIGHTS_FILE, saturated_fraction
from ..metrics import DEG_PER_M, REFERENCES
from .plan import Cell, Plan

KEY_COLUMNS = ("method", "setting", "value", "variant", "estimator", "seed", "status")


def methods_reported(plan: Plan) -> list[str]:
    """The plan's methods and every other method with a cell folder in the sweep (``seedN-NAME``)."""
    found = {c.name.split("-", 1)[1] for c in (plan.out / "cells").glob("*/*/seed*-*")}
    return list(plan.methods) + sorted(found - set(plan.methods))


def _uses_labels(plan: Plan, method: str) -> bool | None:
    spec = plan.methods.get(method)
    return None if spec is None else spec.uses_labels


def rows(plan: Plan) -> list[dict]:
    out, refs = [], {}
    for c in plan.cells(plan.report_seeds, methods_reported(plan)):
        cell = plan.cell_dir(c)
        base = {"method": c.method, "setting": c.setting.name, "value": c.setting.value, "variant": c.variant.name,
                "seed": c.seed, "uses_labels": _uses_labels(plan, c.method)}  # fmt: skip
        if (cell / "metrics.json").is_file():
            m = json.loads((cell / "metrics.json").read_text(), object_hook=files.nulls_as_nan)
            cov = plan.eval_stats(c).get("occluder_coverage_mean", {}).get(plan.cfg.split)
            diag = (
                {k: m["weights"][k] for k in ("auc_occluder", "mean_weight_occluder", "mean_weight_static")}
                if "weights" in m
                else {}
            )
            sat = m.get("weight_spread", {}).get("saturated_fraction")
            if sat is None and (cell / WEIGHTS_FILE).is_file():  # a cell judged before metrics.json recorded it
                with np.load(cell / WEIGHTS_FILE) as z:
                    sat = saturated_fraction(z["w"])
            if sat is not None:
                diag["weights_saturated"] = sat
            for e, r in m["estimators"].items():
                out.append({**base, "estimator": e, **_numbers(r), "test_coverage": cov, **diag})
            variant = _reference_variant(plan, c)
            for name, r in m.get("references", {}).items():  # one row per evaluation dataset, whichever cell
                ref = {**base, "method": name, "variant": variant, "uses_labels": False, "estimator": "reference"}
                refs.setdefault((name, c.setting.name, variant, c.seed), {**ref, **_numbers(r)})
        else:
            status = "crashed" if (cell / "error.txt").is_file() else "missing"
            out += [{**base, "estimator": e, "status": status} for e in plan.estimators(c)]
    return out + list(refs.values())


def _reference_variant(plan: Plan, c: Cell) -> str:
    """The variant a reference row stands under: ``-`` where every variant of the setting is
    judged on the same evaluation dataset (the references depend on it alone), else its own."""
    digests = {plan.configs(replace(c, variant=v))[1].digest() for v in plan.cfg.variants}
    return "-" if len(digests) == 1 else c.variant.name


def _numbers(r: dict) -> dict:
    """A row's numbers from a metrics.json entry (an estimator's or a reference's)."""
    keys = ("median_t_m", "median_r_deg", "mean_t_m", "mean_r_deg", "failures")
    return {"status": "ok", **{k: r[k] for k in keys}, **{f"recall_{k}": x for k, x in r["recall"].items()}}


def write(plan: Plan) -> dict:
    """Write results.csv, results.md and plots.png; return the rows and the Markdown."""
    rs = rows(plan)
    keys = sorted({k for r in rs for k in r}, key=lambda k: (k not in KEY_COLUMNS, k))
    files.write_csv(plan.out / "results.csv", rs, keys)
    md = markdown(plan, rs) + per_sequence_markdown(plan) + pictures_markdown(plan)
    files.atomic_write_text(plan.out / "results.md", md)
    plots(plan, rs)
    return {"rows": rs, "markdown": md}


def mean_std(t, a) -> str:
    """'t / r' for one seed, 't ± sd / r ± sd' over several."""
    t, a = np.asarray(t, float), np.asarray(a, float)
    if len(t) == 1:
        return f"{t[0]:.3f} / {a[0]:.2f}"
    return f"{t.mean():.3f} ± {t.std():.3f} / {a.mean():.2f} ± {a.std():.2f}"


def _lines(plan: Plan, rs) -> list[tuple[str, str, str]]:
    """(method, variant, estimator) of every table line, in order."""
    seen = {}
    for r in rs:
        seen.setdefault((r["method"], r["variant"], r["estimator"]), None)
    return list(seen)


def _method_label(plan: Plan, m: str) -> str:
    if m in REFERENCES:
        return f"{m} ²"
    return m if _uses_labels(plan, m) is not False else f"{m} ¹"


def table(plan: Plan, rs, value) -> list[str]:
    """Markdown table, one line per method x variant x estimator, settings as columns."""
    names = [s.name for s in plan.cfg.settings]
    lines = ["| method | variant | estimator | " + " | ".join(names) + " |", "|---|---|---|" + "---|" * len(names)]
    for m, v, e in _lines(plan, rs):
        cells = " | ".join(value(m, v, e, s) for s in plan.cfg.settings)
        lines.append(f"| {_method_label(plan, m)} | {v} | {e} | {cells} |")
    return lines


def _footnote(plan: Plan, rs) -> list[str]:
    out = []
    if any(_uses_labels(plan, r["method"]) is False for r in rs if r["method"] not in REFERENCES):
        out += [
            "",
            "¹ uses no labels: the settings' sparsity, label policy and label noise do not apply to it (one map "
            "per training dataset); a variant's training overrides and estimators are our network's alone.",
        ]
    if any(r["method"] in REFERENCES for r in rs):
        out += [
            "",
            "² a reference, not a method: the known pose of the mapping camera nearest to each test camera by "
            f"position, or in pose (position + 1 m per {DEG_PER_M:g} deg), what image retrieval could at best "
            "return without refinement. A method that does not beat nearest-position localizes no better than "
            "retrieval: it does not localize from scene structure.",
        ]
    return out


def markdown(plan: Plan, rs) -> str:
    def value(m, v, e, s):
        got = [r for r in rs if (r["method"], r["variant"], r["estimator"], r["setting"]) == (m, v, e, s.name)]
        ok = [r for r in got if r["status"] == "ok"]
        if not ok:
            return got[0]["status"] if got else "-"
        gaps = [f"{n} {st}" for st in ("crashed", "missing") if (n := sum(r["status"] == st for r in got))]
        seeds = f" ({', '.join(gaps)} of {len(got)} seeds)" if gaps else ""
        return mean_std([r["median_t_m"] for r in ok], [r["median_r_deg"] for r in ok]) + seeds

    head = f"# {plan.cfg.name}: median translation (m) / rotation (deg), mean ± std over seeds {plan.report_seeds}"
    lines = [head, ""] + table(plan, rs, value) + _footnote(plan, rs)
    diag = [r for r in rs if r.get("auc_occluder") is not None]
    if diag:
        variants = [v.name for v in plan.cfg.variants]

        def weights(v, st):  # one row per (seed, estimator) holds the cell's diagnostics: one per seed
            got = list({r["seed"]: r for r in diag if r["variant"] == v and r["setting"] == st.name}.values())
            if not got:
                return "-"
            wo, ws, auc = (
                np.array([r[k] for r in got]) for k in ("mean_weight_occluder", "mean_weight_static", "auc_occluder")
            )
            sd = f" ± {auc.std():.3f}" if len(got) > 1 else ""
            return f"{wo.mean():.3f} / {ws.mean():.3f}, AUC {auc.mean():.3f}{sd}"

        lines += ["", "## weight head on occluded test frames (methods that leave weight maps): mean weight on "
                  "occluder / static cells, ROC-AUC of (1 - w) for occluder cells (0.5 = chance), mean ± std over "
                  "seeds", ""]  # fmt: skip
        lines += _variant_table(plan, variants, weights)
    sat = [r for r in rs if r.get("weights_saturated") is not None]
    if any(r["weights_saturated"] >= SATURATED for r in sat):

        def saturated(v, st):  # one value per seed, as above
            got = [
                r["weights_saturated"]
                for r in {r["seed"]: r for r in sat if r["variant"] == v and r["setting"] == st.name}.values()
            ]
            if not got:
                return "-"
            return f"{np.mean(got):.0%} ({sum(x >= SATURATED for x in got)} of {len(got)} seeds saturated)"

        head = ("## weight head saturation (methods that leave weight maps): share of test cells whose weight is "
                "exactly 1.0, mean over seeds; a saturated head passes no gradient, and its kabsch-weighted is "
                "kabsch-uniform")  # fmt: skip
        lines += ["", head, ""]
        lines += _variant_table(plan, [v.name for v in plan.cfg.variants], saturated)
    return "\n".join(lines) + "\n"


def _variant_table(plan: Plan, variants, value) -> list[str]:
    lines = [
        "| variant | " + " | ".join(s.name for s in plan.cfg.settings) + " |",
        "|---|" + "---|" * len(plan.cfg.settings),
    ]
    return lines + [f"| {v} | " + " | ".join(value(v, s) for s in plan.cfg.settings) + " |" for v in variants]


def per_sequence_markdown(plan: Plan) -> str:
    """The same table per test sequence, plus the achieved occluder coverage of each sequence
    (steering may reach its target in one sequence and not in another)."""
    per, cov, rs = {}, {}, []
    for c in plan.cells(plan.report_seeds, methods_reported(plan)):
        cell = plan.cell_dir(c)
        if not (cell / "metrics.json").is_file():
            continue
        m = json.loads((cell / "metrics.json").read_text(), object_hook=files.nulls_as_nan)
        for e, seqs in m["per_sequence"].items():
            rs.append({"method": c.method, "variant": c.variant.name, "estimator": e})
            for q, r in seqs.items():
                per.setdefault((q, c.method, c.variant.name, e, c.setting.name), []).append(
                    (r["median_t_m"], r["median_r_deg"])
                )
        for q, st in plan.eval_stats(c).get("per_sequence", {}).items():
            split, _, name = q.partition("/")
            if split == plan.cfg.split:
                cov[(c.variant.name, c.setting.name, name)] = float(np.mean(st["occluder_coverage"]))
    names = sorted({k[0] for k in per})
    if len(names) < 2:
        return ""
    lines = []
    for q in names:

        def value(m, v, e, s, q=q):
            got = per.get((q, m, v, e, s.name))
            return mean_std(*zip(*got)) if got else "-"

        lines += ["", f"## test sequence {q}", ""] + table(plan, rs, value)
    if any(x > 0 for x in cov.values()):

        def coverage(v, s):
            got = [f"{q} {100 * cov[(v, s.name, q)]:.1f}%" for q in names if (v, s.name, q) in cov]
            return ", ".join(got) or "-"

        lines += ["", "## achieved occluder coverage of the test split, per sequence (mean over frames)", ""]
        lines += _variant_table(plan, [v.name for v in plan.cfg.variants], coverage)
    return "\n".join(lines) + "\n"


def pictures_markdown(plan: Plan) -> str:
    """Links to each judged cell's ``trajectories.png`` (t) and ``errors.png`` (e), one entry per
    seed, in a table per method."""
    lines = []
    for m in methods_reported(plan):
        links = {}
        for c in plan.cells(plan.report_seeds, [m]):
            cell = plan.cell_dir(c)
            if (cell / "trajectories.png").is_file():
                rel = cell.relative_to(plan.out).as_posix()
                links.setdefault((c.variant.name, c.setting.name), []).append(
                    f"seed {c.seed}: [t]({rel}/trajectories.png) [e]({rel}/errors.png)"
                )
        if links:
            lines += ["", f"## {m}: each cell's trajectories (t) and errors along the test sequences (e)", ""]
            lines += _variant_table(plan, [v.name for v in plan.cfg.variants],
                                    lambda v, s, links=links: ", ".join(links.get((v, s.name), [])) or "-")  # fmt: skip
    return "\n".join(lines) + "\n" if lines else ""


def _line_label(method: str, variant: str, estimator: str) -> str:
    return f"{method}: {variant}" + (f" [{estimator}]" if estimator != method else "")


def plots(plan: Plan, rs) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for m, v, e in _lines(plan, rs):
        xs, ts, tsd, rs_, rsd = [], [], [], [], []
        for s in plan.cfg.settings:
            ok = [
                r
                for r in rs
                if (r["method"], r["variant"], r["estimator"], r["setting"], r["status"]) == (m, v, e, s.name, "ok")
            ]
            if ok:
                t, a = np.array([r["median_t_m"] for r in ok]), np.array([r["median_r_deg"] for r in ok])
                xs.append(s.value)
                ts.append(t.mean())
                tsd.append(t.std())
                rs_.append(a.mean())
                rsd.append(a.std())
        if xs:
            label = _line_label(m, v, e)
            order = np.argsort(xs)  # settings need not be listed in axis order
            xs, ts, tsd, rs_, rsd = (np.asarray(a)[order] for a in (xs, ts, tsd, rs_, rsd))
            axes[0].errorbar(xs, ts, yerr=tsd, marker="o", capsize=3, label=label)
            axes[1].errorbar(xs, rs_, yerr=rsd, marker="o", capsize=3, label=label)
    values = np.array([s.value for s in plan.cfg.settings])
    log_x = values.min() > 0 and values.max() / values.min() >= 10  # e.g. labelled % 100 .. 0.5
    for ax, yl in zip(axes[:2], ("median translation error (m)", "median rotation error (deg)")):
        ax.set_xscale("log" if log_x else "linear")
        ax.set_xlabel(plan.cfg.axis_label)
        ax.set_ylabel(yl)
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    last = plan.cfg.settings[-1]
    for m, v, e in _lines(plan, rs):
        if m in REFERENCES:  # no frames of their own
            continue
        errs = []
        for seed in plan.report_seeds:
            variant = next(x for x in plan.cfg.variants if x.name == v)
            fcsv = plan.cell_dir(Cell(m, last, variant, seed)) / "frames.csv"
            if fcsv.is_file():
                with open(fcsv) as f:
                    errs += [float(r["t_err_m"]) for r in csv.DictReader(f) if r["estimator"] == e]
        if errs:
            x = np.sort(np.array(errs))
            axes[2].plot(x, np.arange(1, len(x) + 1) / len(x), label=_line_label(m, v, e))
    axes[2].set_xscale("log")
    axes[2].set_xlabel(f"translation error (m), setting {last.name}")
    axes[2].set_ylabel("fraction of frames (CDF)")
    axes[2].grid(alpha=0.3)
    fig.tight_layout()
    with files.atomic_path(plan.out / "plots.png") as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)
