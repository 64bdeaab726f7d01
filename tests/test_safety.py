"""Nothing lost, nothing silently wrong: each probe of a user's bad input or a fault (issue 42's
table) gives a one-line error (exit 2) with nothing lost; untrusted folders cannot reach outside
themselves; a command method's whole process tree ends with its cell."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO
from typer.testing import CliRunner

import simscenes
from simscenes import integrity
from simscenes.cli import app
from simscenes.errors import DatasetFileError
from simscenes.io import files
from simscenes.io.formats.simscenes.layout import frame_path
from simscenes.io.formats.simscenes.manifest import dataset_digest

TRAIN_TINY = REPO / "configs/train/tiny.yaml"


def cli(*args) -> tuple[int, str]:
    r = CliRunner().invoke(app, [str(a) for a in args])
    return r.exit_code, r.output


def export(src, out, *more) -> tuple[int, str]:
    """``simscenes export SRC --format dsac`` with the 3x3 K (the tiny camera needs it), no progress bar."""
    return cli("export", src, "--format", "dsac", "--calibration", "matrix", "--out", out, "--quiet", *more)


def one_line_error(code: int, out: str, *words: str) -> None:
    """Exit 2, an ``error:`` line (a config's field list may follow it), no traceback, naming ``words``."""
    lines = [ln for ln in out.splitlines() if ln.strip() and not ln.startswith("WARNING")]
    assert code == 2 and len(lines) in (1, 2) and lines[0].startswith("error:") and "Traceback" not in out, out
    for w in words:
        assert w in out, (w, out)


def tree(root: Path) -> dict:
    """Every file below ``root`` with its bytes (links as their target)."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture
def ds(tiny_dataset, tmp_path) -> Path:
    """A copy of the tiny dataset the test may damage."""
    out = tmp_path / "ds"
    shutil.copytree(tiny_dataset, out)
    return out


# ---------------------------------------------------------------- a folder is removed only by its maker
def test_export_overwrite_removes_only_an_earlier_export(ds, tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("years of work")
    code, out = export(ds, mine, "--overwrite")
    one_line_error(code, out, str(mine), "not written by simscenes export")
    assert (mine / "thesis.tex").read_text() == "years of work"

    before = tree(ds)
    for target, word in ((ds, "is the source"), (ds / "train", "is inside the source"), (tmp_path, "holds the source")):
        code, out = export(ds, target, "--overwrite")
        one_line_error(code, out, word)
    assert tree(ds) == before and integrity.verify(ds).ok

    exp = tmp_path / "exp"
    assert export(ds, exp)[0] == 0
    (exp / "stale.txt").write_text("x")
    assert export(ds, exp, "--overwrite")[0] == 0  # its own: replaced
    assert not (exp / "stale.txt").exists() and (exp / "simscenes.json").is_file()


def test_generate_overwrite_keeps_a_users_own_files_beside_the_dataset(ds, tmp_path):
    (ds / "notes.txt").write_text("mine")
    (ds / "train" / "extra").mkdir()
    code, out = cli("generate", REPO / "configs/scenes/tiny.yaml", "--out", ds, "--overwrite", "--quiet")
    assert code == 0, out
    assert (ds / "notes.txt").read_text() == "mine" and integrity.verify(ds).ok
    assert not (ds / "train" / "extra").exists()  # inside what generate owns (train/): its to replace
    user = tmp_path / "user"
    user.mkdir()
    (user / "a.txt").write_text("a")
    code, out = cli("generate", REPO / "configs/scenes/tiny.yaml", "--out", user, "--overwrite", "--quiet")
    one_line_error(code, out, str(user), "no dataset.json")
    assert (user / "a.txt").read_text() == "a"


# ---------------------------------------------------------------- ground truth under the checksums
def _shift_sequence(ds: Path, split="test", seq="seq-00", dx=1.0) -> None:
    p = ds / split / seq / "sequence.json"
    sq = json.loads(p.read_text())
    for T in sq["poses"]:
        T[0][3] += dx
    p.write_text(json.dumps(sq))


def test_an_edited_sequence_json_is_found_and_never_judged(ds, tmp_path):
    _shift_sequence(ds)
    rep = integrity.verify(ds, deep=True)
    assert not rep.ok and any("test/seq-00/sequence.json" in x and "damaged or edited" in x for x in rep.dataset)
    with pytest.raises(DatasetFileError, match="sequence.json: damaged or edited"):
        simscenes.load_dataset(ds).poses("test", "seq-00")
    code, out = cli("verify", ds)
    assert code == 1 and "sequence.json" in out
    code, out = cli("verify", ds, "--repair")  # the file is rewritten from the config
    assert code == 0, out
    assert integrity.verify(ds, deep=True).ok


def test_a_dataset_written_before_the_records_takes_its_poses_from_the_checksummed_frames(ds):
    """Old format-2 folders (no ``files`` records in dataset.json) keep reading; the poses the judge
    reads come from each frame's pose.txt, which meta.json records, and ``verify --deep``
    cross-checks sequence.json against them."""
    truth = simscenes.load_dataset(ds).poses("test", "seq-00")
    info = json.loads((ds / "dataset.json").read_text())
    for k in ("files", "dataset_sha256"):
        info.pop(k)
    (ds / "dataset.json").write_text(json.dumps(info))
    _shift_sequence(ds)
    assert np.array_equal(simscenes.load_dataset(ds).poses("test", "seq-00"), truth)
    plain = integrity.verify(ds)
    assert plain.ok and any("records no checksums" in n for n in plain.notes)
    deep = integrity.verify(ds, deep=True)
    assert any("frame 0's pose or timestamp differs" in x for x in deep.dataset), deep.summary()


def test_an_edited_dataset_json_is_refused(ds):
    info = json.loads((ds / "dataset.json").read_text())
    info["K"][0][0] *= 1.01
    (ds / "dataset.json").write_text(json.dumps(info))
    with pytest.raises(DatasetFileError, match="differs from its own dataset_sha256"):
        simscenes.load_dataset(ds)


# ---------------------------------------------------------------- hostile folders reach nothing outside
def _victim(tmp_path: Path) -> Path:
    v = tmp_path / "victim"
    v.mkdir(exist_ok=True)
    for i in range(3):
        for kind in ("color.png", "meta.json", "pose.txt"):
            (v / f"frame-{i:06d}.{kind}").write_text("precious")
    return v


HOSTILE_NAMES = ["../../victim", "/abs/olute", "a/b", "..", ".hidden", "nul\0byte", "new\nline", "x" * 300, ""]


@pytest.mark.parametrize("name", HOSTILE_NAMES, ids=lambda n: repr(n)[:20])
def test_a_hostile_sequence_name_is_refused_by_every_verb_and_touches_nothing(ds, tmp_path, name):
    victim = _victim(tmp_path)
    before = tree(victim)
    info = json.loads((ds / "dataset.json").read_text())
    info["splits"]["train"][name] = info["splits"]["train"].pop("seq-00")
    info.pop("dataset_sha256")
    (ds / "dataset.json").write_text(json.dumps(info))
    for what in (lambda: integrity.repair(ds), lambda: simscenes.load_dataset(ds), lambda: integrity.verify(ds)):
        with pytest.raises(DatasetFileError, match="not a plain file or folder name"):
            what()
    code, out = cli("verify", ds, "--repair")
    one_line_error(code, out, "not a plain file or folder name")
    assert tree(victim) == before


def test_links_out_of_the_folder_and_hostile_records_are_refused(ds, tmp_path):
    victim = _victim(tmp_path)
    before = tree(victim)
    # a sequence folder that is a link out of the dataset
    seq = ds / "train" / "seq-01"
    shutil.rmtree(seq)
    seq.symlink_to(victim, target_is_directory=True)
    with pytest.raises(DatasetFileError, match="leads outside the dataset folder"):
        simscenes.load_dataset(ds).frame("train", "seq-01", 0)
    rep = integrity.verify(ds)
    assert any("leads outside the dataset folder" in p for p in rep.damaged[("train", "seq-01", 0)])
    code, out = cli("verify", ds, "--repair")
    assert tree(victim) == before, out  # repair never deleted or wrote through the link
    # a frame's meta.json recording a file name the layout does not have, and a huge declared size
    meta = frame_path(ds, "train", "seq-00", 0, "meta.json")
    m = json.loads(meta.read_text())
    m["files"]["../../../victim/frame-000000.pose.txt"] = {"size": 8, "sha256": "0" * 64}
    meta.write_text(json.dumps(m))
    m2 = json.loads(frame_path(ds, "train", "seq-00", 1, "meta.json").read_text())
    m2["files"]["color.png"]["size"] = 10**15
    frame_path(ds, "train", "seq-00", 1, "meta.json").write_text(json.dumps(m2))
    rep = integrity.verify(ds)
    assert any("layout does not have" in p for p in rep.damaged[("train", "seq-00", 0)])
    assert any("differs from meta.json" in p for p in rep.damaged[("train", "seq-00", 1)])
    # a declared frame count no folder could hold, and a files record pointing out
    info = json.loads((ds / "dataset.json").read_text())
    info["files"]["../victim/frame-000000.meta.json"] = {"size": 8, "sha256": "0" * 64}
    info["dataset_sha256"] = dataset_digest(info)  # a forger's dataset.json: its own digest matches
    (ds / "dataset.json").write_text(json.dumps(info))
    assert any("points outside the dataset folder" in p for p in integrity.verify(ds).dataset)
    info["splits"]["test"]["seq-00"]["frames"] = 10**12
    info["dataset_sha256"] = dataset_digest(info)
    (ds / "dataset.json").write_text(json.dumps(info))
    with pytest.raises(DatasetFileError, match="declares 1000000000000 frames"):
        integrity.verify(ds)
    assert tree(victim) == before


def _edit_dataset_json(edit):
    def mutate(ds: Path) -> None:
        info = json.loads((ds / "dataset.json").read_text())
        edit(info)
        info["dataset_sha256"] = dataset_digest(info)  # a hostile folder's own digest matches
        (ds / "dataset.json").write_text(json.dumps(info))

    return mutate


MALFORMED = {
    "dataset.json a list": (lambda ds: (ds / "dataset.json").write_text("[]"), "not a simscenes dataset"),
    "no config": (_edit_dataset_json(lambda i: i.pop("config")), "malformed (KeyError: 'config')"),
    "a 2x2 K": (_edit_dataset_json(lambda i: i.update(K=[[1, 2], [3, 4]])), "K must be a finite 3x3"),
    "a huge image": (_edit_dataset_json(lambda i: i.update(image_size={"height": 10**9, "width": 3})), "65535"),
    "splits a list": (_edit_dataset_json(lambda i: i.update(splits=[])), "'splits' must map"),
    "meta.json a list": (lambda ds: frame_path(ds, "train", "seq-00", 0, "meta.json").write_text("[]"), "metadata"),
    "meta files a number": (
        lambda ds: frame_path(ds, "train", "seq-00", 0, "meta.json").write_text('{"files": 5}'),
        "metadata",
    ),
}


@pytest.mark.parametrize("case", MALFORMED)
def test_malformed_metadata_is_refused_by_name(ds, case):
    mutate, word = MALFORMED[case]
    mutate(ds)
    with pytest.raises(DatasetFileError, match=re.escape(word)):
        d = simscenes.load_dataset(ds)
        d.frame("train", "seq-00", 0)


def test_a_hostile_queries_json_cannot_name_a_file_outside_its_view(tmp_path):
    from simscenes.bench.methods.views import read_queries
    from simscenes.errors import DataError

    secret = tmp_path / "secret.png"
    secret.write_bytes(b"\x89PNG secret")
    view = tmp_path / "view"
    view.mkdir()
    (view / "link.png").symlink_to(secret)
    for image, word in (("../secret.png", "points outside"), (str(secret), "points outside"),
                        ("link.png", "points outside"), ("a\0b", "not a usable path")):  # fmt: skip
        frames = [{"seq": "s", "index": 0, "K": np.eye(3).tolist(), "image": image}]
        (view / "queries.json").write_text(json.dumps({"split": "test", "image_size": [4, 4], "frames": frames}))
        with pytest.raises(DatasetFileError, match=word):
            read_queries(view)
    (view / "queries.json").write_text(json.dumps({"split": "test", "frames": [{"seq": "s"}]}))
    with pytest.raises(DataError, match="malformed"):
        read_queries(view)


# ---------------------------------------------------------------- a command's whole process tree ends
def _dead(pid: int) -> bool:
    """Gone, or a zombie nobody reaped yet (it runs no more)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def _wait_for(path: Path, timeout_s: float = 60) -> str:
    deadline = time.monotonic() + timeout_s
    while not (path.is_file() and path.read_text().endswith("\n")):
        assert time.monotonic() < deadline, f"{path} never appeared"
        time.sleep(0.02)
    return path.read_text()


def test_a_command_past_its_timeout_is_ended_with_every_process_it_started(tmp_path):
    from simscenes.bench.methods.command import run_tree

    pids, late = tmp_path / "child.pid", tmp_path / "late"
    cmd = f"(sleep 3; echo late > {late}) & echo $! > {pids}; sleep 60"
    with open(tmp_path / "log", "w") as f:
        why = run_tree(cmd, tmp_path, dict(os.environ), f, timeout_s=1)
    assert "ran past its timeout of 1 s" in why
    assert _dead(int(_wait_for(pids)))  # the child that would have written later is ended with the shell
    # a command that exits at once but leaves a child behind: the child is ended too
    with open(tmp_path / "log", "w") as f:
        assert run_tree(f"(sleep 60) & echo $! > {pids}.2", tmp_path, dict(os.environ), f, timeout_s=30) is None
    assert _dead(int(_wait_for(Path(f"{pids}.2"))))
    assert not late.exists()


@pytest.mark.slow
def test_a_sweep_stopped_with_sigterm_ends_its_commands(tmp_path):
    pids = tmp_path / "child.pid"
    code = (
        "import os, sys\nfrom simscenes.bench.methods.command import run_tree\n"
        f"run_tree('(sleep 60) & echo $! > {pids}; sleep 60', {str(tmp_path)!r}, dict(os.environ), sys.stdout, 120)\n"
    )
    sweep = subprocess.Popen([sys.executable, "-c", code])
    child = int(_wait_for(pids))
    sweep.send_signal(signal.SIGTERM)
    assert sweep.wait(timeout=60) == 128 + signal.SIGTERM
    assert _dead(child)


def test_the_fit_done_marker_is_written_atomically(tmp_path, monkeypatch):
    from simscenes import faults
    from simscenes.bench.methods.command import CommandMethod, CommandStanza

    m = CommandMethod(CommandStanza(name="m", fit="true", localize="true"), {})
    monkeypatch.setattr(faults, "_writes", 0)
    monkeypatch.setenv("SIMSCENES_FAULT", "write:1:enospc:done")
    with pytest.raises(OSError):
        m.fit(tmp_path, tmp_path / "run", 0)
    assert not (tmp_path / "run" / "done").exists() and not list((tmp_path / "run").glob(".*.tmp*"))
    monkeypatch.delenv("SIMSCENES_FAULT")
    m.fit(tmp_path, tmp_path / "run", 0)
    assert (tmp_path / "run" / "done").read_text() == "ok\n"


# ---------------------------------------------------------------- a run remembers its data
def test_a_resume_on_another_dataset_is_refused_and_runtime_settings_may_change(tiny_dataset, tmp_path):
    other = tmp_path / "other"
    assert cli("generate", REPO / "configs/scenes/tiny.yaml", "--out", other, "--seed", 5, "--quiet")[0] == 0
    run = tmp_path / "run"
    base = ["train", TRAIN_TINY, "--out", run, "--quiet", "--set", "steps=2"]
    assert cli(*base, "--data", tiny_dataset)[0] == 0
    code, out = cli(*base[:-1], "steps=3", "--data", other)
    one_line_error(code, out, "trained on another dataset", str(other))
    code, out = cli(*base[:-1], "steps=3", "--set", "log_every=1", "--data", tiny_dataset)
    assert code == 0, out  # more steps and a runtime setting: the same fit goes on


# ---------------------------------------------------------------- real I/O failures: one line each
def test_bad_output_paths_are_one_line_errors(tiny_dataset, tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    code, out = export(tiny_dataset, f / "sub")
    one_line_error(code, out, "a part of this path is a file")
    code, out = cli("ablate", REPO / "configs/ablations/occlusion.yaml", "--out", f, "--size", "quick")
    one_line_error(code, out, str(f))
    code, out = cli("preview", tiny_dataset, "--out", tmp_path / "noext")
    one_line_error(code, out, "name the picture with one of the endings")


@pytest.mark.parametrize(
    "content, word",
    [(b"", "is empty"), (b"- a\n- b\n", "top level must be a mapping"), (b"5\n", "top level must be a mapping"),
     (b"scene: 5\n", "scene"), (b"name: \xff\xfe\n", "not UTF-8"), (b"scene: [\n", "not valid YAML")],
)  # fmt: skip
def test_bad_config_files_are_one_line_errors(tmp_path, content, word):
    cfg = tmp_path / "c.yaml"
    cfg.write_bytes(content)
    code, out = cli("generate", cfg, "--out", tmp_path / "d", "--quiet")
    one_line_error(code, out, word)
    assert not (tmp_path / "d").exists()
    code, out = cli("train", cfg, "--data", tmp_path, "--out", tmp_path / "r")
    one_line_error(code, out, word)


UNSHARE = shutil.which("unshare")
FULL_DISK = r"""
import json, sys
from typer.testing import CliRunner
from simscenes.cli import app
full, ro, data, train = sys.argv[1:5]
out = {}
for name, args in {
    "train": ["train", train, "--data", data, "--out", f"{full}/run", "--quiet", "--set", "steps=2"],
    "export": ["export", data, "--format", "dsac", "--calibration", "matrix", "--out", f"{full}/exp", "--quiet"],
    "generate": ["generate", "tiny", "--out", f"{full}/gen", "--quiet"],
    "read-only": ["export", data, "--format", "dsac", "--calibration", "matrix", "--out", f"{ro}/exp", "--quiet"],
}.items():
    r = CliRunner().invoke(app, args)
    import os
    left = sorted(os.path.relpath(os.path.join(d, n), full) for d, _, ns in os.walk(full) for n in ns if ".tmp" in n)
    out[name] = [r.exit_code, r.output, left, sorted(os.listdir(full))]
print("RESULT" + json.dumps(out))
"""


@pytest.mark.slow
@pytest.mark.skipif(UNSHARE is None, reason="needs util-linux unshare for a private full and read-only disk")
def test_a_real_full_or_read_only_disk_is_a_one_line_error_with_nothing_half_written(tiny_dataset, tmp_path):
    """A tmpfs of 96 KiB (and a read-only one) mounted in a private mount namespace: the writes
    fail in the kernel, where they would on a user's full disk."""
    full, ro = tmp_path / "full", tmp_path / "ro"
    full.mkdir()
    ro.mkdir()
    script = tmp_path / "probe.py"
    script.write_text(FULL_DISK)
    sh = (f"mount -t tmpfs -o size=96k tmpfs {full} && mount -t tmpfs -o ro,size=16k tmpfs {ro} && "
          f"exec {sys.executable} {script} {full} {ro} {tiny_dataset} {TRAIN_TINY}")  # fmt: skip
    r = subprocess.run([UNSHARE, "-rm", "sh", "-c", sh], capture_output=True, text=True, timeout=600)
    if "RESULT" not in r.stdout and "mount" in r.stderr:
        pytest.skip(f"no private mount namespace here: {r.stderr.strip()[-200:]}")
    res = json.loads(r.stdout.split("RESULT", 1)[1])
    for name in ("train", "export", "generate"):
        code, output, temporaries, _ = res[name]
        one_line_error(code, output, "no space left on the device")
        assert temporaries == [], (name, temporaries)
    assert "exp.partial" not in res["export"][3] and "exp" not in res["export"][3]  # the export left nothing
    one_line_error(res["read-only"][0], res["read-only"][1], "read-only file system")


# ---------------------------------------------------------------- completion markers last and durable
def test_a_cell_killed_before_its_marker_is_not_finished(tiny_dataset, tmp_path):
    """``frames.csv`` and ``run.txt`` are written before ``metrics.json``, so a kill between them
    leaves a cell that is redone, never a finished one with missing files."""
    from simscenes.bench.judge import judge
    from simscenes.bench.poses import write_poses

    ds = simscenes.load_dataset(tiny_dataset)
    rows = [(("test", q, i), T, 1.0) for q in ds.sequences("test") for i, T in enumerate(ds.poses("test", q))]
    poses = write_poses(tmp_path / "p.txt", rows)
    code = (
        "import sys\nfrom pathlib import Path\nfrom simscenes.bench.judge import judge\n"
        f"judge({{'e': Path({str(poses)!r})}}, {str(tiny_dataset)!r}, 'test', {str(tmp_path / 'cell')!r})\n"
    )
    env = {**os.environ, "SIMSCENES_FAULT": "write:1:kill:frames.csv"}
    assert subprocess.run([sys.executable, "-c", code], env=env, timeout=120).returncode == -9
    assert not (tmp_path / "cell" / "metrics.json").exists()
    m = judge({"e": poses}, tiny_dataset, "test", tmp_path / "cell")
    assert m["estimators"]["e"]["median_t_m"] == 0 and (tmp_path / "cell" / "frames.csv").is_file()


def test_durable_writes_reach_the_disk_before_the_name_does(tmp_path, monkeypatch):
    synced = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(os.readlink(f"/proc/self/fd/{fd}")), real(fd)))
    files.write_json(tmp_path / "frame.json", {"a": 1})
    assert synced == []  # a frame's files: their checksums catch a loss, no fsync
    files.write_json(tmp_path / "metrics.json", {"a": 1}, durable=True)
    assert len(synced) == 2 and ".metrics.tmp" in synced[0] and synced[1] == str(tmp_path)


def test_poses_files_with_impossible_times_are_refused(tmp_path):
    from simscenes.bench.poses import read_poses, write_poses
    from simscenes.errors import DataError

    for ms in (-1.0, float("inf")):
        p = write_poses(tmp_path / "p.txt", [(("test", "s", 0), np.eye(4), ms)])
        with pytest.raises(DataError, match="a time is >= 0"):
            read_poses(p)
    p = write_poses(tmp_path / "p.txt", [(("test", "s", 0), np.eye(4), float("nan"))])
    assert np.isnan(read_poses(p)[("test", "s", 0)][1])  # nan: not measured (counted as untimed_frames)
