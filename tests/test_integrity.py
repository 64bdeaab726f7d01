"""Data integrity: checksums, `verify --repair`, real kills and full disks, untrusted files."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, TINY, lock_waited_on, same_tree, wait_until
from typer.testing import CliRunner

import simscenes
from simscenes import integrity
from simscenes.cli import app
from simscenes.errors import DatasetFileError, TrainingError
from simscenes.io import files
from simscenes.io.formats.simscenes.layout import frame_path

SIM = [sys.executable, "-m", "simscenes.cli"]
TRAIN_TINY = REPO / "configs/train/tiny.yaml"


def _damage(root: Path) -> dict:
    """The issue's three damages plus a silent one and a lost file; returns frame -> file."""
    p = lambda s, q, i, k: frame_path(root, s, q, i, k)  # noqa: E731
    d = p("train", "seq-00", 1, "depth.exr")
    d.write_bytes(d.read_bytes()[: d.stat().st_size // 2])  # truncated EXR
    p("train", "seq-01", 2, "color.png").write_text("not a png")  # colour replaced with text
    pose = p("test", "seq-00", 0, "pose.txt")
    pose.write_text(pose.read_text().replace(pose.read_text().split()[3], "nan", 1))  # a NaN in the pose
    inst = p("test", "seq-00", 3, "instance.png")
    raw = bytearray(inst.read_bytes())
    raw[-20] ^= 0x01  # one flipped bit: a PNG decoder may still read it
    inst.write_bytes(bytes(raw))
    p("train", "seq-01", 5, "depth.exr").unlink()  # a lost file
    return {
        ("train", "seq-00", 1): "depth.exr",
        ("train", "seq-01", 2): "color.png",
        ("test", "seq-00", 0): "pose.txt",
        ("test", "seq-00", 3): "instance.png",
        ("train", "seq-01", 5): "depth.exr",
    }


def test_a_sound_dataset_verifies_and_records_every_file(tiny_dataset):
    rep = integrity.verify(tiny_dataset, deep=True)
    assert rep.ok and rep.frames == 16, rep.summary()
    meta = files.read_json(frame_path(tiny_dataset, "train", "seq-00", 0, "meta.json"))
    assert set(meta["files"]) == {"color.png", "depth.exr", "instance.png", "pose.txt"}
    rec = meta["files"]["depth.exr"]
    assert rec["size"] == frame_path(tiny_dataset, "train", "seq-00", 0, "depth.exr").stat().st_size
    assert len(files.read_json(tiny_dataset / "dataset.json")["manifest_digest"]) == 32


def test_damage_is_found_named_and_repaired_to_the_exact_bytes(tiny_dataset, tmp_path):
    work = tmp_path / "d"
    shutil.copytree(tiny_dataset, work)
    damaged = _damage(work)
    r = CliRunner().invoke(app, ["verify", str(work), "--workers", "2"])
    assert r.exit_code == 1
    for (s, q, i), name in damaged.items():
        assert f"{s}/{q}/{i:06d}: frame-{i:06d}.{name}" in r.output, r.output
    assert f"{len(damaged)} damaged" in r.output
    with pytest.raises(DatasetFileError, match=r"instance.png: damaged"):  # the reader refuses it too
        simscenes.load_dataset(work).frame("test", "seq-00", 3)
    r = CliRunner().invoke(app, ["verify", str(work), "--repair"])
    assert r.exit_code == 0 and "after repair" in r.output, r.output
    same_tree(tiny_dataset, work)


def test_generate_resume_re_renders_frames_that_do_not_match_their_records(tiny_dataset, tmp_path):
    from conftest import tiny_config

    from simscenes.generate import generate

    work = tmp_path / "d"
    shutil.copytree(tiny_dataset, work)
    _damage(work)
    generate(tiny_config(), work, progress=False)
    same_tree(tiny_dataset, work)


def _generate_cmd(out: Path) -> list[str]:
    return [*SIM, "generate", str(TINY), "--out", str(out), "--quiet"]


@pytest.mark.slow
def test_kill_9_at_any_write_then_resume_gives_the_same_bytes(tiny_dataset, tmp_path):
    """A real SIGKILL at chosen writes (after the data, before the rename): the first file, random
    ones and the last one, the final dataset.json update; the resumed folder is byte-identical."""
    n_frames = sum(
        simscenes.load_dataset(tiny_dataset).num_frames(s, q)
        for s in ("train", "test")
        for q in simscenes.load_dataset(tiny_dataset).sequences(s)
    )
    writes = 1 + 1 + 3 + n_frames * 5 + 1  # dataset.json, static.ply, sequence.json x3, 5 per frame, dataset.json
    rng = np.random.default_rng(17)
    points = sorted({1, writes, *rng.integers(2, writes, 3).tolist()})
    for n in points:
        out = tmp_path / f"k{n}"
        r = subprocess.run(
            _generate_cmd(out),
            env={**os.environ, "SIMSCENES_FAULT": f"write:{n}:kill"},
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert r.returncode == -9, (n, r.stderr[-2000:])
        assert list(out.rglob(".*.tmp*")), n  # killed between writing and renaming
        if n == writes:
            assert files.read_json(out / "dataset.json")["status"] == "in_progress"
            assert not integrity.verify(out).ok
        r = subprocess.run(_generate_cmd(out), capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr[-2000:]
        same_tree(tiny_dataset, out)


@pytest.mark.slow
def test_a_full_disk_is_a_clear_error_and_the_run_finishes_once_there_is_space(tiny_dataset, tmp_path):
    out = tmp_path / "full"
    r = subprocess.run(
        _generate_cmd(out),
        env={**os.environ, "SIMSCENES_FAULT": "write:40:enospc"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 2 and "no space left" in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert not list(out.rglob(".*.tmp*"))  # the failed write left nothing behind
    rep = integrity.verify(out)
    assert not rep.ok and "not 'complete'" in rep.summary() and rep.damaged
    r = subprocess.run(_generate_cmd(out), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    same_tree(tiny_dataset, out)


@pytest.mark.slow
def test_kill_9_during_training_resumes_with_identical_losses(tiny_dataset, tmp_path):
    cmd = lambda run: [*SIM, "train", str(TRAIN_TINY), "--data", str(tiny_dataset), "--out", str(run), "--quiet"]  # noqa: E731
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    assert subprocess.run(cmd(ref), capture_output=True, timeout=600).returncode == 0
    # the 2nd checkpoint write (step 100 of 150) is killed between writing and renaming it
    r = subprocess.run(
        cmd(cut), env={**os.environ, "SIMSCENES_FAULT": "write:2:kill:checkpoint.pt"}, capture_output=True, timeout=600
    )
    assert r.returncode == -9
    assert subprocess.run(cmd(cut), capture_output=True, timeout=600).returncode == 0
    strip = lambda p: [line.rsplit(",", 1)[0] for line in (p / "losses.csv").read_text().splitlines()]  # noqa: E731
    assert strip(ref) == strip(cut) and len(strip(ref)) == 151  # header + 150 steps, seconds column aside


def test_a_full_disk_while_training_is_a_clear_error_and_frees_the_model_before_its_group(
    tiny_dataset, tmp_path, monkeypatch
):
    """The 2nd checkpoint write fails with ENOSPC: a clear error, the 1st checkpoint kept, and the
    trainer (under torchrun: the DDP model) freed before the process group is left; a re-run
    resumes from the kept checkpoint."""
    import gc
    import weakref

    from simscenes import faults
    from simscenes_train import distributed
    from simscenes_train.trainer import Trainer, load_checkpoint

    seen, real_train, real_finish = {}, Trainer.train, distributed.finish

    def train(self, *args, **kwargs):
        seen["trainer"] = weakref.ref(self)
        return real_train(self, *args, **kwargs)

    def finish(group):
        gc.collect()
        seen["alive_at_finish"] = seen["trainer"]() is not None
        real_finish(group)

    monkeypatch.setattr(Trainer, "train", train)
    monkeypatch.setattr(distributed, "finish", finish)
    monkeypatch.setattr(faults, "_writes", 0)
    monkeypatch.setenv("SIMSCENES_FAULT", "write:2:enospc:checkpoint.pt")
    run = tmp_path / "run"
    cmd = ["train", str(TRAIN_TINY), "--data", str(tiny_dataset), "--out", str(run), "--quiet"]
    cmd += ["--set", "steps=4", "--set", "ckpt_every=2"]
    r = CliRunner().invoke(app, cmd)
    assert r.exit_code == 2 and "no space left" in r.output and "step 4" in r.output, r.output
    assert seen["alive_at_finish"] is False
    assert load_checkpoint(run / "checkpoint.pt")["step"] == 2 and not list(run.glob(".*.tmp*"))
    monkeypatch.delenv("SIMSCENES_FAULT")
    assert CliRunner().invoke(app, cmd).exit_code == 0
    assert load_checkpoint(run / "checkpoint.pt")["step"] == 4
    assert [line.split(",")[0] for line in (run / "losses.csv").read_text().splitlines()[1:]] == ["1", "2", "3", "4"]


def test_a_crafted_checkpoint_cannot_run_code(tmp_path):
    import torch

    from simscenes_train.trainer import load_checkpoint

    target = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (Path.touch, (target,))

    torch.save({"model": Evil(), "config": {}, "scene_mean": [0, 0, 0], "step": 0}, tmp_path / "checkpoint.pt")
    with pytest.raises(TrainingError, match="refused; nothing in it was run"):
        load_checkpoint(tmp_path / "checkpoint.pt")
    assert not target.exists()


@pytest.mark.slow
def test_kill_9_during_a_sweep_cell_redoes_the_cell_and_reports_the_same_numbers(tmp_path):
    """`ablate` is killed (SIGKILL) while its first cell trains; the re-run redoes that cell
    (never reporting from its partial files) and gives the uninterrupted run's numbers."""
    import csv
    import signal
    import time

    sweep = REPO / "configs/ablations/sparsity.yaml"
    cmd = lambda out: [
        *SIM,
        "ablate",
        str(sweep),
        "--out",
        str(out),
        "--quick",
        "--quiet",  # noqa: E731
        "--setting",
        "dense",
        "--variant",
        "full",
    ]
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    assert subprocess.run(cmd(ref), capture_output=True, timeout=600).returncode == 0
    p = subprocess.Popen(cmd(cut), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while not list(cut.glob("runs/*/losses.csv")) and time.time() < deadline and p.poll() is None:
        time.sleep(0.05)
    assert p.poll() is None, "the sweep ended before it could be killed"
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert not list(cut.glob("cells/*/*/seed*/metrics.json"))  # killed inside the cell
    assert subprocess.run(cmd(cut), capture_output=True, timeout=600).returncode == 0
    rows = lambda out: [
        {k: v for k, v in r.items() if "ms" not in k}  # noqa: E731
        for r in csv.DictReader(open(out / "results.csv"))
    ]
    done = [r for r in rows(ref) if (r["setting"], r["variant"]) == ("dense", "full")]
    assert rows(cut) == rows(ref) and done and all(r["status"] == "ok" for r in done)


@pytest.mark.slow
def test_a_local_worker_that_dies_stops_the_run_clearly_and_the_rerun_completes(tiny_dataset, tmp_path):
    """With 2 local workers, one is SIGKILLed at its 6th write: the run ends (no hang) with a
    one-line error, and the plain re-run gives the same bytes."""
    out = tmp_path / "w"
    cmd = [*_generate_cmd(out), "--workers", "2"]
    r = subprocess.run(
        cmd, env={**os.environ, "SIMSCENES_FAULT": "write:6:kill"}, capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 2 and "a worker process died" in r.stderr, r.stderr[-2000:]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    same_tree(tiny_dataset, out)


def _hang_until_temporary(cmd: list[str], folder: Path, fault: str) -> subprocess.Popen:
    """Start ``cmd`` with ``SIMSCENES_FAULT=fault`` (a ``hang``) and return once it hangs at that
    write (the fault says so through ``SIMSCENES_FAULT_REACHED``), holding ``folder`` (its
    temporary file is there, not yet renamed)."""
    reached = folder.with_name(folder.name + ".hang-reached")
    env = {**os.environ, "SIMSCENES_FAULT": fault, "SIMSCENES_FAULT_REACHED": str(reached)}
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wait_until(lambda: reached.exists() or p.poll() is not None, "the first writer reaching its hang", 300)
    assert p.poll() is None and list(folder.rglob(".*.tmp*")), "the first writer did not reach its hang"
    return p


@pytest.mark.slow
def test_a_second_generation_into_a_folder_being_written_is_refused_or_waits(tiny_dataset, tmp_path):
    """While one `generate` writes a folder (frozen at its 6th write), a second one into the same
    folder is a clear error and touches nothing (the first one's temporary file is still there),
    so is `verify --repair`; with ``wait`` (the sweeps' datasets) a second generation waits for
    the first to end, then finishes the dataset byte-identical to an undisturbed one."""
    import threading

    from conftest import tiny_config

    from simscenes.generate import generate

    out = tmp_path / "d"
    first = _hang_until_temporary(_generate_cmd(out), out, "write:6:hang")
    try:
        pending = sorted(out.rglob(".*.tmp*"))
        for cmd in (_generate_cmd(out), [*SIM, "verify", str(out), "--repair"]):
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
            assert r.returncode == 2, r.stderr[-2000:]
            assert f"{out} is being written by another process" in r.stderr and "Traceback" not in r.stderr
        assert sorted(out.rglob(".*.tmp*")) == pending  # the refused runs removed nothing of the first one's
        waiter = threading.Thread(target=generate, args=(tiny_config(), out), kwargs={"progress": False, "wait": True})
        waiter.start()
        wait_until(lambda: lock_waited_on(out), "the second generation waiting for the folder")
        assert waiter.is_alive()  # waits while the first one holds the folder
    finally:
        first.kill()
        first.wait()
    waiter.join(300)
    assert not waiter.is_alive()
    same_tree(tiny_dataset, out)


@pytest.mark.slow
def test_a_second_training_into_a_run_being_trained_is_refused(tiny_dataset, tmp_path):
    """A training frozen while writing its first checkpoint holds its run folder: a second
    `train --out` there is a clear error before it reads anything; once the first is gone
    (killed), the same command resumes and completes the run."""
    run = tmp_path / "run"
    cmd = [*SIM, "train", str(TRAIN_TINY), "--data", str(tiny_dataset), "--out", str(run), "--quiet"]
    cmd += ["--set", "steps=4", "--set", "ckpt_every=2"]
    first = _hang_until_temporary(cmd, run, "write:1:hang:checkpoint.pt")
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        assert r.returncode == 2, r.stderr[-2000:]
        assert f"{run} is being written by another process (simscenes train)" in r.stderr
        assert "Traceback" not in r.stderr and list(run.glob(".checkpoint.tmp*"))
    finally:
        first.kill()
        first.wait()
    assert subprocess.run(cmd, capture_output=True, timeout=600).returncode == 0
    assert len((run / "losses.csv").read_text().splitlines()) == 5  # header + 4 steps, once each


@pytest.mark.slow
def test_a_second_export_into_the_same_out_is_refused_and_a_killed_one_starts_again(tiny_dataset, tmp_path):
    """While one `export` is frozen at a write, a second one into the same --out (even with
    --overwrite) is a clear error that removes nothing of the first one's; once the first is
    killed, the same command starts again and writes what an undisturbed export writes."""
    from simscenes.export import export

    out, part = tmp_path / "dsac", tmp_path / "dsac.partial"
    cmd = [*SIM, "export", str(tiny_dataset), "--format", "dsac", "--calibration", "matrix", "--out", str(out)]
    cmd.append("--quiet")
    first = _hang_until_temporary(cmd, part, "write:3:hang")
    try:
        pending = sorted(part.rglob("*"))
        r = subprocess.run([*cmd, "--overwrite"], capture_output=True, text=True, timeout=300)
        assert r.returncode == 2, r.stderr[-2000:]
        assert f"{part} is being written by another process (simscenes export)" in r.stderr
        assert "Traceback" not in r.stderr and sorted(part.rglob("*")) == pending and not out.exists()
    finally:
        first.kill()
        first.wait()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert not part.exists()
    same_tree(export(tiny_dataset, "dsac", tmp_path / "undisturbed", calibration="matrix"), out)
