"""DDP training: 2 gloo processes vs 1 process on the same global batch, resume, bad input."""

from __future__ import annotations

import csv
import gc
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch
from conftest import REPO

SIM = [sys.executable, "-m", "simscenes.cli"]
TINY = REPO / "configs/train/tiny.yaml"
#: every term on from step 0 (no warm-up), augmentation on: rotation and colour jitter
ALL_TERMS = ["losses.pose_warmup_steps=0", "rotation_deg=10", "colour_jitter=0.1"]


def _grads(data, run, rank: int, world: int, store: str):
    from simscenes_train.config import load_train_config
    from simscenes_train.distributed import Group
    from simscenes_train.trainer import Trainer, forward_losses

    group = Group()
    if world > 1:
        torch.distributed.init_process_group("gloo", init_method=f"file://{store}", rank=rank, world_size=world)
        group = Group(rank, world)
    cfg = load_train_config(TINY, ALL_TERMS)
    tr = Trainer(cfg, data, run, progress=False, group=group)
    objective, terms = forward_losses(tr.net, tr.batch(3), cfg, tr.mean_t, tr.pairs, 1.0, group)
    objective.backward()
    grads = {n: p.grad for n, p in tr.model.named_parameters()}
    terms = {k: v.item() for k, v in terms.items()}
    if world > 1:
        # the DDP model goes first: were its reducer to hold the last reference to the gloo group,
        # freeing it would join gloo's threads with the GIL held while one of them waits for it
        del tr, objective
        gc.collect()
        torch.distributed.destroy_process_group()
    return grads, terms


def _rank(rank, data, tmp, store):
    grads, terms = _grads(data, tmp / f"rank{rank}", rank, 2, store)
    torch.save((grads, terms), tmp / f"grads{rank}.pt")


@pytest.mark.slow
def test_two_ranks_give_the_one_process_gradient_across_sequence_term_included(tiny_dataset, tmp_path):
    """Rank 0 holds sequence 0 of the batch, rank 1 sequence 1: the across-sequence pairs join
    frames of different ranks, so only the gathered poses give the one-process gradient."""
    torch.multiprocessing.spawn(_rank, args=(tiny_dataset, tmp_path, str(tmp_path / "store")), nprocs=2)
    g1, t1 = _grads(tiny_dataset, tmp_path / "one", 0, 1, "")
    assert t1["across"] > 0.1 and t1["along"] > 0.01 and t1["pose"] > 0.1
    for rank in (0, 1):
        g2, t2 = torch.load(tmp_path / f"grads{rank}.pt")
        assert t2 == pytest.approx(t1, rel=1e-5)  # every rank reports the whole batch's terms
        for name, g in g1.items():  # bias sums cancel: compare each parameter's gradient as a vector
            assert float((g2[name] - g).norm() / g.norm()) < 1e-3, name


def _train(tiny_dataset, out, *extra, env=None):
    cmd = [*SIM, "train", str(TINY), "--data", str(tiny_dataset), "--out", str(out), "--quiet"]
    # a small learning rate: Adam's normalised step turns float noise in near-zero gradients into
    # whole steps of lr, so a large one makes 1- and 2-process runs drift apart within a few steps
    sets = [a for s in [*ALL_TERMS, "steps=6", "ckpt_every=2", "lr=1e-4"] for a in ("--set", s)]
    return subprocess.run([*cmd, *sets, *extra], capture_output=True, text=True, timeout=600, env=env)


def _losses(run):
    with open(run / "losses.csv") as f:
        return np.array([[float(v) for k, v in r.items() if k != "seconds"] for r in csv.DictReader(f)])


@pytest.mark.slow
def test_two_processes_match_one_and_resume_after_rank_0_is_killed_with_any_process_count(tiny_dataset, tmp_path):
    from simscenes_train.trainer import load_checkpoint

    one, two = tmp_path / "one", tmp_path / "two"
    assert _train(tiny_dataset, one).returncode == 0
    # rank 0 is killed (SIGKILL) while writing its 2nd checkpoint (step 4); torchrun stops rank 1
    r = _train(tiny_dataset, two, "--nproc", "2", env={**os.environ, "SIMSCENES_FAULT": "write:2:kill:checkpoint.pt"})
    assert r.returncode == 2 and "rank 0" in r.stderr and "Traceback" not in r.stderr.splitlines()[-1], r.stderr
    assert load_checkpoint(two / "checkpoint.pt")["step"] == 2
    r = _train(tiny_dataset, two, "--set", "steps=4")  # resumed from step 2 by one process, to step 4
    assert r.returncode == 0, r.stderr[-3000:]
    r = _train(tiny_dataset, two, "--nproc", "2")  # and by two again, to step 6
    assert r.returncode == 0, r.stderr[-3000:]
    a, b = _losses(one), _losses(two)
    assert a.shape == b.shape == (6, 7) and (a[:, 0] == np.arange(1, 7)).all()
    # The first step's gradient is compared per parameter by the test above. The logged losses carry
    # the float noise of the training trajectory itself (reduction order, amplified by the relative
    # terms' small differences of nearly equal poses). Measured on the 2-core VM, 2026-12-17
    # (experiments/ddp_spread.py, 5 seeds x 1 and 2 threads): 1 vs 2 processes differ by up to 0.25%,
    # one process run with 1 vs 2 threads by up to 0.36% (the same noise without DDP); CI once saw
    # 0.30%. Bound: 1%, about 3x the largest spread seen.
    np.testing.assert_allclose(b, a, rtol=1e-2)
    flat = lambda sd: torch.cat([v.flatten().float() for v in sd.values()])  # noqa: E731
    p0 = flat(load_checkpoint(one / "checkpoint.pt")["model"])
    p1 = flat(load_checkpoint(two / "checkpoint.pt")["model"])
    moved, apart = float((p0 - flat(_init_params())).norm()), float((p1 - p0).norm())
    assert apart < 0.05 * moved, (apart, moved)  # the same parameters, up to float noise through Adam


def _init_params():
    from simscenes_train.config import load_train_config
    from simscenes_train.trainer import build_model

    return build_model(load_train_config(TINY, ALL_TERMS), 1.0).state_dict()


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--nproc", "3"], "larger than the batch's 2 sequences"),
        (["--nproc", "2", "--set", "sequences_per_batch=3"], "cannot be split evenly over 2 processes"),
        (["--nproc", "2", "--set", "norm=batch", "--set", "device=cpu"], "SyncBatchNorm"),
        (["--nproc", "0"], "--nproc must be >= 1"),
    ],
)
def test_bad_process_counts_are_refused_before_anything_is_written(tiny_dataset, tmp_path, extra, message):
    r = _train(tiny_dataset, tmp_path / "run", *extra)
    assert r.returncode == 2 and message in r.stderr, r.stderr
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_gpu_check_runs_its_code_path_on_cpu_and_skips_without_a_gpu(tmp_path):
    from conftest import assert_figure_png

    script = [sys.executable, str(REPO / "experiments/gpu_check.py")]
    out = tmp_path / "gc.json"
    small = ["--device", "cpu", "--size", "80x64", "--steps", "4", "--frames", "8", "--out", str(out)]
    r = subprocess.run([*script, *small], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    import json

    res = json.loads(out.read_text())
    assert res["input"] == "64x80" and res["batch"] == "2 x 8" and res["amp"] == "bf16" and res["channels_last"]
    assert res["network_ms"] > 0 and res["network_and_kabsch_ms"] >= res["network_ms"]
    assert len(out.with_suffix(".losses.csv").read_text().splitlines()) == 5  # header + 4 steps
    assert_figure_png(out.with_suffix(".png"), (6, 3.5), 100, min_colours=20)
    if not torch.cuda.is_available():
        r = subprocess.run([*script, "--out", str(tmp_path / "none.json")], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0 and "skipped" in r.stdout and not (tmp_path / "none.json").exists()


@pytest.mark.slow
def test_gpu_pretraining_fills_its_budget_and_its_encoder_trains_a_run(tiny_dataset, tmp_path):
    """The GPU pretraining script at toy size on a CPU: the calibration steps are kept, the
    encoder comes back in the shipped format with its report, and `train` starts from it; a second
    run on the same folder goes on from its checkpoint; without a GPU the default skips."""
    from simscenes_train.config import load_train_config
    from simscenes_train.trainer import Trainer

    script = [sys.executable, str(REPO / "experiments/gpu_pretrain.py")]
    out = tmp_path / "enc"
    r = subprocess.run([*script, "--out", str(out), "--device", "cpu", "--toy", "--workers", "1"],
                       capture_output=True, text=True, timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stderr[-3000:]
    rep = json.loads((out / "gpu_pretrain.json").read_text())
    assert rep["device"] == "cpu" and rep["steps"] == 6 and rep["s_per_step"] > 0
    assert rep["config"]["lighting_gain"] == 0.3  # the lighting invariance the unseen rooms asked for
    steps = [int(x.split(",")[0]) for x in (out / "losses.csv").read_text().splitlines()[1:]]
    assert steps == list(range(1, 7))  # the calibration steps, then the rest: one schedule, resumed
    cfg = load_train_config(REPO / "configs/train/tiny.yaml", ["steps=2", "encoder=pretrained",
                            f"encoder_path={out / 'encoder.pt'}", "width=8", "norm=batch", "eval_every=0"])  # fmt: skip
    Trainer(cfg, tiny_dataset, tmp_path / "run", progress=False).train()
    assert (tmp_path / "run" / "checkpoint.pt").is_file()
    if not torch.cuda.is_available():
        r = subprocess.run([*script, "--out", str(tmp_path / "none")], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0 and "skipped" in r.stdout and not (tmp_path / "none").exists()
