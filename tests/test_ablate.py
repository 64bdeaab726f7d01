"""Ablation runner: a --quick sweep end to end, resume, shared runs, crashed cells, bad input."""

import csv
import json

import numpy as np
import pytest
import yaml
from conftest import REPO, assert_figure_png

from simscenes.bench.ablate import Cell, Sweep, SweepError
from simscenes.bench.judge import save_weights
from simscenes.config import ConfigError

pytestmark = pytest.mark.sweep

SWEEPS = REPO / "configs/ablations"


@pytest.fixture(scope="module")
def sparsity_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("abl") / "sparsity"
    rep = Sweep(SWEEPS / "sparsity.yaml", out, "quick", progress=False).run()
    return out, rep


def test_quick_sparsity_sweep_has_every_cell(sparsity_sweep):
    out, rep = sparsity_sweep
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert all(r["status"] == "ok" for r in rows), [r for r in rows if r["status"] != "ok"]
    refs = [r for r in rows if r["estimator"] == "reference"]
    assert len(rows) - len(refs) == 4 * 5  # every cell; the variants share one evaluation dataset per setting:
    assert sorted((r["method"], r["setting"], r["variant"]) for r in refs) == sorted(
        (m, s, "-") for m in ("nearest-position", "nearest-pose") for s in ("dense", "10pct", "1pct", "count15")
    )  # one reference row each
    md = (out / "results.md").read_text()
    for name in (
        "dense",
        "10pct",
        "1pct",
        "count15",
        "baseline-pnp",
        "baseline-rigid",
        "plus-pose",
        "plus-along",
        "full",
    ):
        assert name in md
    assert "missing" not in md and "crashed" not in md
    assert "weight head saturation" not in md  # 6 steps leave every weight head short of 1.0
    assert all(0 <= float(r["weights_saturated"]) < 0.5 for r in rows if r["method"] == "scr-paper")
    assert_figure_png(out / "plots.png", (15, 4), 100)
    import re

    linked = re.findall(r"\]\((cells/[^)]+\.png)\)", md)  # every judged cell's two pictures, linked
    assert len(linked) == 2 * 4 * 5 and all((out / p).is_file() for p in linked), linked[:4]
    assert "cells/count15/full/seed0/trajectories.png" in linked
    # the count15 cell really trained on 15 labelled cells per frame (same code as simscenes info)
    m = json.loads((out / "cells/count15/full/seed0/metrics.json").read_text())
    assert m["estimators"]["kabsch-weighted"]["frames"] == 4


def test_sweep_resumes_without_redoing(sparsity_sweep):
    out, _ = sparsity_sweep
    runs = sorted((out / "runs").iterdir())
    stamp = {p: (p / "checkpoint.pt").stat().st_mtime_ns for p in runs}
    metrics = out / "cells/dense/full/seed0/metrics.json"
    m0 = metrics.stat().st_mtime_ns
    assert all((p / "fit.done").read_text() == "ok\n" for p in runs)  # the bench's marker, whatever the method
    Sweep(SWEEPS / "sparsity.yaml", out, "quick", progress=False).run()
    assert sorted((out / "runs").iterdir()) == runs
    assert all((p / "checkpoint.pt").stat().st_mtime_ns == t for p, t in stamp.items())
    assert metrics.stat().st_mtime_ns == m0


@pytest.mark.parametrize(
    "sweep",
    ["constraints.yaml", "sparsity-headline.yaml", "occlusion-accurate.yaml", "sparsity-headline-accurate.yaml"],
)
def test_other_shipped_quick_sweeps_run(sweep, tmp_path):
    rep = Sweep(SWEEPS / sweep, tmp_path / "s", "quick", progress=False).run()
    assert rep["rows"] and all(r["status"] == "ok" for r in rep["rows"]), [
        r for r in rep["rows"] if r["status"] != "ok"
    ]


def test_other_sweep_in_same_folder_refused(sparsity_sweep):
    out, _ = sparsity_sweep
    with pytest.raises(SweepError, match="different sweep"):
        Sweep(SWEEPS / "constraints.yaml", out, "quick", progress=False)


def test_occlusion_settings_share_training_and_report_weights(tmp_path):
    out = tmp_path / "occ"
    rep = Sweep(SWEEPS / "occlusion.yaml", out, "quick", progress=False).run()
    assert all(r["status"] == "ok" for r in rep["rows"])
    assert len(list((out / "runs").iterdir())) == 2  # one training per variant (x 1 seed), 4 eval settings
    m = json.loads((out / "cells/cov20/train-clean/seed0/metrics.json").read_text())
    # the weight-head AUC equals an independent Mann-Whitney U over the same cells
    from scipy.stats import mannwhitneyu

    from simscenes_train.data import FrameSource, collate
    from simscenes_train.localize import Localizer

    run, _, eval_data = (out / "cells/cov20/train-clean/seed0/run.txt").read_text().split()
    loc = Localizer(run, "cpu")
    src = FrameSource(eval_data, "test", loc.cfg.image_height, "dense", "observed", loc.cfg.seed)
    w_occ, w_static = [], []
    for q, i in (f for f in src.frames() if src.ds.has_occluders("test", f[0])):
        occ = src.ds.frame("test", q, i).occluder_mask[np.ix_(src.rows, src.cols)]
        w = loc.predict(collate([src.load(q, i)]))[2][0, 0].numpy()
        w_occ.append(w[occ])
        w_static.append(w[~occ])
    w_occ, w_static = np.concatenate(w_occ), np.concatenate(w_static)
    assert m["weights"]["cells_occluder"] == len(w_occ) > 0 and m["weights"]["cells_static"] == len(w_static)
    u = mannwhitneyu(1.0 - w_occ, 1.0 - w_static).statistic
    assert m["weights"]["auc_occluder"] == pytest.approx(u / (len(w_occ) * len(w_static)), abs=1e-9)
    assert "weights" not in json.loads((out / "cells/cov00/train-clean/seed0/metrics.json").read_text())
    assert (out / "cells/cov20/train-clean/seed0/weights.png").is_file()


def _blocked_on_a_lock(pid: int) -> bool:
    """Whether process ``pid`` waits for a file lock (Linux: a ``->`` line of /proc/locks)."""
    return any(line.split()[1:2] == ["->"] and line.split()[5] == str(pid) for line in open("/proc/locks"))


def test_two_processes_on_one_folder_share_its_training(tmp_path):
    """Two `ablate` processes on one folder, on settings that share a dataset and a training run:
    while the first one trains (frozen at its first checkpoint), the second waits for the run
    instead of training it beside it; once the first is gone it trains the run, the first one's
    re-run reuses it, and the folder reports what one process computing both cells reports."""
    import os
    import subprocess
    import sys
    import time

    sweep = SWEEPS / "occlusion.yaml"
    both, one = tmp_path / "both", tmp_path / "one"
    cmd = lambda s: [sys.executable, "-m", "simscenes.cli", "ablate", str(sweep), "--out", str(both), "--quick",
                     "--quiet", "--variant", "train-clean", "--setting", s]  # fmt: skip  # noqa: E731
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.PIPE, "text": True}
    first = subprocess.Popen(cmd("cov00"), env={**os.environ, "SIMSCENES_FAULT": "write:1:hang:checkpoint.pt"}, **quiet)
    second = None
    try:
        deadline = time.time() + 300
        while not list(both.glob("runs/*/.checkpoint.tmp*")) and time.time() < deadline and first.poll() is None:
            time.sleep(0.05)
        (run,) = (both / "runs").iterdir()
        losses = (run / "losses.csv").read_bytes()
        second = subprocess.Popen(cmd("cov20"), **quiet)
        while not _blocked_on_a_lock(second.pid) and time.time() < deadline and second.poll() is None:
            time.sleep(0.05)
        assert _blocked_on_a_lock(second.pid), "the second process did not wait for the run"
        assert (run / "losses.csv").read_bytes() == losses  # nothing trained beside the first one
    finally:
        first.kill()
        first.wait()
    assert second.wait(timeout=600) == 0, second.stderr.read()[-2000:]
    r = subprocess.run(cmd("cov00"), **quiet, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    Sweep(sweep, one, "quick", progress=False, settings=["cov00", "cov20"], variants=["train-clean"]).run()

    def rows(out):
        with open(out / "results.csv") as f:
            return [{k: v for k, v in r.items() if "ms" not in k} for r in csv.DictReader(f)]

    picked = [r for r in rows(one) if r["variant"] == "train-clean" and r["setting"] in ("cov00", "cov20")]
    assert rows(both) == rows(one) and picked and all(r["status"] == "ok" for r in picked)
    steps = json.loads((run / "train_config.json").read_text())["steps"]
    assert len((run / "losses.csv").read_text().splitlines()) == steps + 1  # trained once: no row twice


def _write_sweep(tmp_path, **changes):
    cfg = yaml.safe_load((SWEEPS / "sparsity.yaml").read_text())
    cfg.update(scene=str(REPO / "configs/scenes/indoor.yaml"), train=str(REPO / "configs/train/cpu-small.yaml"))
    cfg.update(changes)
    p = tmp_path / "sweep.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


def test_crashed_cell_is_recorded_and_sweep_goes_on(tmp_path):
    p = _write_sweep(
        tmp_path,
        settings=[{"name": "dense", "value": 100}],
        variants=[
            {"name": "ok", "estimators": ["kabsch-weighted"]},
            {"name": "too-many-seqs", "train": {"sequences_per_batch": 5}},
        ],
    )
    rep = Sweep(p, tmp_path / "out", "quick", progress=False).run()
    status = {r["variant"]: r["status"] for r in rep["rows"] if r["estimator"] != "reference"}
    assert status == {"ok": "ok", "too-many-seqs": "crashed"}
    err = (tmp_path / "out/cells/dense/too-many-seqs/seed0/error.txt").read_text()
    assert "only 2" in err
    assert "crashed" in (tmp_path / "out/results.md").read_text()


def test_setting_and_variant_filters_run_only_those_cells(tmp_path):
    p = _write_sweep(
        tmp_path,
        settings=[
            {"name": "dense", "value": 100},
            {"name": "1pct", "value": 1, "train": {"sparsity": "fraction:0.01"}},
        ],
        variants=[{"name": "a", "estimators": ["kabsch-uniform"]}, {"name": "b"}],
    )
    from typer.testing import CliRunner

    from simscenes.cli import app

    r = CliRunner().invoke(
        app,
        ["ablate", str(p), "--out", str(tmp_path / "out"), "--quick", "--quiet", "--setting", "1pct", "--variant", "b"],
    )
    assert r.exit_code == 0, r.output
    assert "3 cell(s) not run yet" in r.output and "crashed" not in r.output
    rows = list(csv.DictReader(open(tmp_path / "out/results.csv")))
    status = {(r["setting"], r["variant"]): r["status"] for r in rows if r["estimator"] != "reference"}
    assert status == {
        ("dense", "a"): "missing",
        ("dense", "b"): "missing",
        ("1pct", "a"): "missing",
        ("1pct", "b"): "ok",
    }
    rep = Sweep(p, tmp_path / "out", "quick", progress=False).run()  # the rest, same folder
    assert all(r["status"] == "ok" for r in rep["rows"])
    with pytest.raises(SweepError, match=r"unknown setting\(s\) \['10pct'\]"):
        Sweep(p, tmp_path / "out", "quick", settings=["10pct"])
    with pytest.raises(SweepError, match=r"unknown variant\(s\) \['full'\]"):
        Sweep(p, tmp_path / "out", "quick", variants=["full"])


def test_report_tables_from_known_cells(tmp_path):
    """results.md from hand-made cells: mean ± std over seeds, per sequence, coverage, weights."""
    p = _write_sweep(
        tmp_path, settings=[{"name": "cov20", "value": 20}], variants=[{"name": "v", "estimators": ["kabsch-weighted"]}]
    )
    sw = Sweep(p, tmp_path / "out", "quick", progress=False, seeds=[0, 1, 2])  # seed 2 never ran
    per_seed = {0: {"seq-00": (1.0, 10.0), "seq-01": (0.2, 2.0)}, 1: {"seq-00": (3.0, 30.0), "seq-01": (0.4, 4.0)}}
    for seed, seqs in per_seed.items():
        cell = tmp_path / f"out/cells/cov20/v/seed{seed}"
        cell.mkdir(parents=True)
        r = {
            "median_t_m": 0.5 + seed,
            "median_r_deg": 5.0 + seed,
            "mean_t_m": 1,
            "mean_r_deg": 1,
            "failures": 0,
            "recall": {},
        }
        per = {q: {"median_t_m": t, "median_r_deg": a} for q, (t, a) in seqs.items()}
        w = {"mean_weight_occluder": 0.1 * (seed + 1), "mean_weight_static": 0.5, "auc_occluder": 0.6 + 0.2 * seed}
        m = {"estimators": {"kabsch-weighted": r}, "per_sequence": {"kabsch-weighted": per}, "weights": w}
        if seed == 0:  # a saturated head, as metrics.json records it
            m["weight_spread"] = {"cells": 4, "effective_cells_median": 4.0, "saturated_fraction": 1.0}
        else:  # a cell judged before metrics.json recorded saturation: read from its weights.npz (1 of 5 at 1.0)
            save_weights(
                cell / "weights.npz",
                [("test", "seq-00", 0)],
                np.array([[[1.0, 0.5, 0.2, 0.99, 0.3]]]),
                [4],
                [4, 12, 20, 28, 36],
            )
        (cell / "metrics.json").write_text(json.dumps(m))
    cell = Cell("scr-paper", sw.cfg.settings[0], sw.cfg.variants[0], 0)
    eval_ds = tmp_path / "out/datasets" / sw.configs(cell)[1].digest()
    eval_ds.mkdir(parents=True)
    stats = {
        "occluder_coverage_mean": {"test": 0.11},
        "per_sequence": {
            "test/seq-00": {"occluder_coverage": [0.1, 0.3]},
            "test/seq-01": {"occluder_coverage": [0.02, 0.0]},
        },
    }
    (eval_ds / "dataset.json").write_text(json.dumps({"stats": stats}))
    md = sw.report()["markdown"]
    assert (
        "| scr-paper | v | kabsch-weighted | 1.000 ± 0.500 / 5.50 ± 0.50 (1 missing of 3 seeds) |" in md
    )  # 0.5, 1.5 / 5, 6
    seq0, seq1 = md.split("## test sequence seq-00")[1].split("## test sequence seq-01")
    assert "| scr-paper | v | kabsch-weighted | 2.000 ± 1.000 / 20.00 ± 10.00 |" in seq0
    assert "| scr-paper | v | kabsch-weighted | 0.300 ± 0.100 / 3.00 ± 1.00 |" in seq1
    assert "| v | seq-00 20.0%, seq-01 1.0% |" in md
    assert "| v | 0.150 / 0.500, AUC 0.700 ± 0.100 |" in md
    assert "## weight head saturation" in md and "| v | 60% (1 of 2 seeds saturated) |" in md
    rows = list(csv.DictReader(open(tmp_path / "out/results.csv")))
    assert [r["test_coverage"] for r in rows] == ["0.11", "0.11", ""] and rows[2]["status"] == "missing"
    # a later run asking for seed 2 alone still reports the seeds finished before
    md = Sweep(p, tmp_path / "out", "quick", progress=False, seeds=[2]).report()["markdown"]
    assert "mean ± std over seeds [0, 1, 2]" in md and "1.000 ± 0.500 / 5.50 ± 0.50 (1 missing of 3 seeds)" in md


def test_bad_sweep_configs(tmp_path):
    with pytest.raises(SweepError, match=r"scr-paper has no estimators \['dsac'\]"):
        Sweep(_write_sweep(tmp_path, variants=[{"name": "x", "estimators": ["dsac"]}]), tmp_path / "a", "quick")
    with pytest.raises(ConfigError, match="settings.0.colour"):
        Sweep(_write_sweep(tmp_path, settings=[{"name": "x", "value": 1, "colour": 3}]), tmp_path / "b", "quick")
    with pytest.raises(SweepError, match="no size 'huge'"):
        Sweep(_write_sweep(tmp_path), tmp_path / "c", "huge")
    # a method that reads only the label spec (no training config of its own) still has it checked,
    # when the sweep is opened: before its sweep.json is written
    bad = _write_sweep(tmp_path, settings=[{"name": "x", "value": 1, "train": {"sparsity": "every:3"}}],
                       methods=["sift-pnp"])  # fmt: skip
    with pytest.raises(SweepError, match=r"\[x/.*\] train: .*every:3"):
        Sweep(bad, tmp_path / "d", "quick")
    assert not (tmp_path / "d").exists()
    noisy = _write_sweep(tmp_path, settings=[{"name": "n", "value": 1, "train": {"label_noise": {"depth_sigma": -1}}}],
                         methods=["sift-pnp"])  # fmt: skip
    with pytest.raises(SweepError, match=r"\] train: label_noise.depth_sigma: .*greater than or equal to 0"):
        Sweep(noisy, tmp_path / "e", "quick")


@pytest.mark.parametrize("sweep", ["sparsity.yaml", "occlusion.yaml", "constraints.yaml"])
def test_paper_sizes_are_faithful_to_the_paper_preset(sweep, tmp_path):
    from simscenes_train.config import load_train_config

    paper = load_train_config(REPO / "configs/train/paper.yaml")
    sw = Sweep(SWEEPS / sweep, tmp_path / "p", "paper", progress=False)
    t = sw.method(sw.cells()[0]).cfg
    for k in (
        "norm",
        "frame_step",
        "lr",
        "betas",
        "eps",
        "weight_decay",
        "rotation_deg",
        "lr_schedule",
        "image_height",
        "colour_jitter",
        "sequences_per_batch",
        "frames_per_sequence",
    ):
        if not (sweep == "constraints.yaml" and k in ("sequences_per_batch", "frames_per_sequence")):
            assert getattr(t, k) == getattr(paper, k), k
    assert t.losses.relative_reduction == "sum" and t.losses.pose_warmup_steps == 0


def test_runs_differing_only_in_steps_are_not_shared(tmp_path):
    p = _write_sweep(
        tmp_path,
        settings=[
            {"name": "short", "value": 1, "train": {"steps": 2}},
            {"name": "long", "value": 2, "train": {"steps": 4}},
        ],
        variants=[{"name": "full", "estimators": ["kabsch-weighted"]}],
    )
    Sweep(p, tmp_path / "out", "quick", progress=False).run()
    runs = list((tmp_path / "out/runs").iterdir())
    assert len(runs) == 2
    steps = sorted(len((r / "losses.csv").read_text().splitlines()) - 1 for r in runs)
    assert steps == [2, 4]


def test_a_sweep_runs_in_another_training_presets_regime_without_a_copied_sweep_file(tmp_path):
    """``--train PRESET``: every cell's training config is that preset's, with the sweep's size,
    setting and variant overrides on top; the plan is another sweep (its own digest and folder)."""
    import yaml as _yaml

    from simscenes.resources import config_path

    own = Sweep(SWEEPS / "occlusion.yaml", tmp_path / "own", "quick", progress=False)
    other = Sweep(SWEEPS / "occlusion.yaml", tmp_path / "other", "quick", progress=False, train="cpu-accurate")
    assert own.plan.digest != other.plan.digest
    preset = _yaml.safe_load(config_path("cpu-accurate", "train").read_text())
    cell = other.plan.selected()[0]
    tcfg = other.plan.method(cell).cfg
    quick = other.plan.size.train
    for key, value in preset.items():
        if key not in quick and key not in cell.setting.train and key not in cell.variant.train and key != "losses":
            assert getattr(tcfg, key) == value, key
    assert all(getattr(tcfg, k) == v for k, v in quick.items() if k != "losses")  # the size still applies
    with pytest.raises(ConfigError, match="nowhere"):
        Sweep(SWEEPS / "occlusion.yaml", tmp_path / "x", "quick", progress=False, train="nowhere")
