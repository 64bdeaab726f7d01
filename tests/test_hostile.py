"""Nothing lost, nothing silently wrong, second round (issue 56): the 20 ways a hostile user's
folder or input reached their files or gave a wrong answer with exit 0, each refused with one line
or handled, with the user's files compared byte for byte. The write gate is ``simscenes/io/gate.py``,
the validation gate ``simscenes/io/validate.py``."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, tiny_config, wait_until
from test_safety import cli, export, one_line_error, tree

import simscenes
from simscenes import integrity
from simscenes.bench.judge import judge_file
from simscenes.bench.poses import write_poses
from simscenes.cli import INTERRUPTED
from simscenes.errors import ConfigError, DatasetFileError, SweepError
from simscenes.io.formats.simscenes.layout import frame_path


@pytest.fixture
def ds(tiny_dataset, tmp_path) -> Path:
    out = tmp_path / "ds"
    shutil.copytree(tiny_dataset, out)
    return out


def _victim(tmp_path: Path) -> Path:
    """A user's folder with a file of the name the layout writes, and one of their own."""
    v = tmp_path / "victim"
    v.mkdir(exist_ok=True)
    (v / "static.ply").write_text("my own mesh, years of work")
    (v / "thesis.tex").write_text("do not touch")
    return v


def refused(code: int, out: str, *words: str) -> None:
    """Exit 2, no traceback, and one ``error:`` line naming ``words`` (after a report, for ``verify``)."""
    errors = [ln for ln in out.splitlines() if ln.startswith("error:")]
    assert code == 2 and len(errors) == 1 and "Traceback" not in out, out
    for w in words:
        assert w in errors[0], (w, out)


def _config_file(tmp_path: Path, ds: Path) -> Path:
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(json.dumps(json.loads((ds / "dataset.json").read_text())["config"]))
    return cfg


# ---------------------------------------------------------------- 1-6: writes that reached a user's files
@pytest.mark.parametrize("verb", ["verify --repair", "generate resume"])
def test_1_a_scene_folder_linked_to_a_users_folder_is_never_written_through(ds, tmp_path, verb):
    victim = _victim(tmp_path)
    before = tree(victim)
    shutil.rmtree(ds / "scene")
    (ds / "scene").symlink_to(victim, target_is_directory=True)
    frame_path(ds, "train", "seq-00", 0, "color.png").unlink()  # damage, so both verbs write
    if verb == "verify --repair":
        code, out = cli("verify", ds, "--repair")
    else:
        code, out = cli("generate", _config_file(tmp_path, ds), "--out", ds, "--quiet")
    refused(code, out, "symbolic link")
    assert tree(victim) == before


def test_2_export_never_empties_or_fills_a_users_partial_folder(ds, tmp_path):
    victim = _victim(tmp_path)
    before = tree(victim)
    mine = tmp_path / "out.partial"  # a user's folder of the staging folder's name
    shutil.copytree(victim, mine)
    code, out = export(ds, tmp_path / "out")
    one_line_error(code, out, "did not write")
    assert tree(mine) == before and not (tmp_path / "out").exists()
    shutil.rmtree(mine)
    mine.symlink_to(victim, target_is_directory=True)  # a link to a user's folder
    code, out = export(ds, tmp_path / "out")
    one_line_error(code, out, "is not a folder")
    assert tree(victim) == before and not (tmp_path / "out").exists()
    mine.unlink()
    assert export(ds, tmp_path / "out")[0] == 0 and not mine.exists()  # the verb's own staging folder goes


def test_3_a_resume_removes_only_the_layouts_own_temporaries(ds, tmp_path):
    (ds / ".paper.tmp.txt").write_text("mine")
    (ds / "notes").mkdir()
    (ds / "notes" / ".todo.tmp").write_text("mine too")
    (ds / "notes" / ".frame-000000.color.tmp123.png").write_text("a user's file of a temporary's name")
    stale = frame_path(ds, "train", "seq-00", 0, "color.png").with_name(".frame-000000.color.tmp999.png")
    stale.write_bytes(b"a killed writer's")
    frame_path(ds, "train", "seq-00", 1, "meta.json").unlink()
    assert cli("generate", _config_file(tmp_path, ds), "--out", ds, "--quiet")[0] == 0
    assert not stale.exists()  # the layout's own temporary went
    assert (ds / ".paper.tmp.txt").read_text() == "mine" and (ds / "notes" / ".todo.tmp").read_text() == "mine too"
    assert (ds / "notes" / ".frame-000000.color.tmp123.png").exists()
    frame_path(ds, "train", "seq-00", 1, "meta.json").unlink()
    assert cli("verify", ds, "--repair")[0] == 0
    assert cli("generate", _config_file(tmp_path, ds), "--out", ds, "--quiet", "--overwrite")[0] == 0
    assert (ds / ".paper.tmp.txt").read_text() == "mine" and (ds / "notes" / ".todo.tmp").read_text() == "mine too"


def test_4_an_out_file_never_replaces_a_datasets_file_or_an_existing_one(ds, tmp_path):
    before = tree(ds)
    run = tmp_path / "run"
    run.mkdir()
    code, out = cli("localize", run, "--data", ds, "--out", ds / "dataset.json")
    one_line_error(code, out, "which this command reads")
    mine = tmp_path / "poses.txt"
    mine.write_text("my poses")
    code, out = cli("localize", run, "--data", ds, "--out", mine)
    one_line_error(code, out, "exists; pass --overwrite")
    frame = frame_path(ds, "train", "seq-00", 0, "color.png")
    code, out = cli("preview", ds, "--out", frame)
    one_line_error(code, out, "which this command reads")
    sheet = tmp_path / "sheet.png"
    sheet.write_text("my picture")
    one_line_error(*cli("preview", ds, "--out", sheet), "exists; pass --overwrite")
    assert cli("preview", ds, "--out", sheet, "--overwrite")[0] == 0 and sheet.read_bytes()[:4] == b"\x89PNG"
    one_line_error(*cli("convert-poses", mine, "--data", ds, "--out", mine), "exists")
    assert tree(ds) == before and mine.read_text() == "my poses" and integrity.verify(ds).ok


def _sweep(tmp_path: Path, settings: list, name="s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(
        json.dumps(
            {
                "name": "hostile",
                "scene": str(REPO / "configs/scenes/tiny.yaml"),
                "train": str(REPO / "configs/train/tiny.yaml"),
                "settings": settings,
                "variants": [{"name": "base"}],
                "methods": ["sift-pnp"],
            }
        )
    )
    return p


@pytest.mark.parametrize("bad", ["..", "a\0b", ".hidden", "a/b"])
def test_5_sweep_names_are_plain_names_and_a_sweep_is_checked_whole_first(tmp_path, bad):
    out = tmp_path / "sweeps" / "out"
    code, msg = cli("ablate", _sweep(tmp_path, [{"name": bad, "value": 1}]), "--out", out)
    one_line_error(code, msg, "not a plain setting name")
    assert not (tmp_path / "sweeps").exists()
    typo = _sweep(tmp_path, [{"name": "x", "value": 1, "dataset": {"camera": {"widht": 3}}}])
    one_line_error(*cli("ablate", typo, "--out", out), "widht")
    assert not out.exists()  # refused before sweep.json: the corrected sweep may use the same --out
    from simscenes.bench.ablate.plan import Plan

    Plan(_sweep(tmp_path, [{"name": "x", "value": 1}]), out)
    assert (out / "sweep.json").is_file()
    with pytest.raises(SweepError, match="two settings are named"):
        Plan(_sweep(tmp_path, [{"name": "x", "value": 1}, {"name": "x", "value": 2}], "t.yaml"), tmp_path / "o2")


# test 6 (the SfM cache outside the dataset, checksummed) is tests/test_sfm.py's
# test_sfm_is_deterministic_and_cached_outside_the_dataset.


# ---------------------------------------------------------------- 7-11: wrong answers with exit 0
def test_7_an_edit_whose_record_was_deleted_is_damage_and_repair_restores_it(ds):
    pose = frame_path(ds, "test", "seq-00", 1, "pose.txt")
    truth = pose.read_bytes()
    T = np.loadtxt(pose)
    T[0, 3] += 1.0
    np.savetxt(pose, T)
    meta = frame_path(ds, "test", "seq-00", 1, "meta.json")
    m = json.loads(meta.read_text())
    del m["files"]["pose.txt"]
    meta.write_text(json.dumps(m))
    with pytest.raises(DatasetFileError, match="not recorded"):
        simscenes.load_dataset(ds).frame("test", "seq-00", 1)
    rep = integrity.verify(ds)
    assert any("not recorded" in p for p in rep.damaged[("test", "seq-00", 1)])
    assert cli("verify", ds, "--repair")[0] == 0
    assert pose.read_bytes() == truth and integrity.verify(ds).ok  # restored, never sealed around the edit


def test_7b_repair_never_seals_the_manifest_around_an_edit(ds):
    meta = frame_path(ds, "test", "seq-00", 1, "meta.json")
    m = json.loads(meta.read_text())
    m["timestamp"] = m["timestamp"] + 1.0  # an edit every file record still agrees with
    meta.write_text(json.dumps(m))
    assert not integrity.verify(ds).ok
    refused(*cli("verify", ds, "--repair"), "does not seal it again")
    assert json.loads(meta.read_text()) == m and not integrity.verify(ds).ok


def test_8_a_dataset_json_without_its_digest_is_refused(ds):
    info = json.loads((ds / "dataset.json").read_text())
    del info["dataset_sha256"]
    info["K"] = (np.array(info["K"]) * 1.01).tolist()
    (ds / "dataset.json").write_text(json.dumps(info))
    with pytest.raises(DatasetFileError, match="not its own dataset_sha256"):
        simscenes.load_dataset(ds)
    one_line_error(*cli("info", ds), "dataset_sha256")
    one_line_error(*cli("verify", ds, "--deep"), "dataset_sha256")


@pytest.mark.parametrize(
    "setting, word",
    [
        ("camera.cx=.nan", "finite number"),
        ("camera.cx=1e308", "principal point"),
        ("camera.fx=.inf", "finite number"),
        ("camera.znear=.nan", "finite number"),
    ],
)
def test_9_a_camera_that_is_not_finite_or_looks_off_the_image_is_refused(tmp_path, setting, word):
    others = {"cx": ["camera.fx=50", "camera.fy=50", "camera.cy=16"], "fx": ["camera.fy=50", "camera.cx=20",
              "camera.cy=16"]}  # fmt: skip
    extra = others.get(setting.split(".")[1].split("=")[0], [])
    sets = [a for s in [setting, *extra] for a in ("--set", s)]
    code, out = cli("generate", REPO / "configs/scenes/tiny.yaml", "--out", tmp_path / "d", *sets, "--quiet")
    one_line_error(code, out, word)
    assert not (tmp_path / "d").exists()


def test_9b_a_dsac_calibration_with_nan_is_refused(ds, tmp_path):
    exp = tmp_path / "dsac"
    assert export(ds, exp)[0] == 0
    calib = sorted((exp / "test" / "calibration").iterdir())[1]
    calib.write_text("62.3 0 nan\n0 62.3 16\n0 0 1\n")
    d = simscenes.load_dataset(exp)
    with pytest.raises(DatasetFileError, match="finite 3x3"):
        d.frame("test", d.sequences("test")[0], 1)
    first = sorted((exp / "train" / "calibration").iterdir())[0]
    first.write_text("nan\n")
    with pytest.raises(DatasetFileError, match="finite 3x3"):
        simscenes.load_dataset(exp)
    code, out = cli("info", exp)
    one_line_error(code, out, "finite 3x3")


def _colmap(ds: Path, tmp_path: Path) -> Path:
    out = tmp_path / "colmap"
    code, msg = cli("export", ds, "--format", "colmap", "--text", "--out", out, "--quiet")
    assert code == 0, msg
    return out


def _model_lines(model: Path, name: str) -> tuple[Path, list[str], list[int]]:
    p = next((model / "sparse").rglob(name))
    lines = p.read_text().splitlines()
    return p, lines, [i for i, ln in enumerate(lines) if ln and not ln.startswith("#")]


@pytest.mark.parametrize(
    "case, word",
    [("one name twice", "two frames are named"), ("QW = 5", "quaternion has norm"), ("TX = 1e308", "beyond")],
)
def test_10_colmap_models_pass_the_pose_checks(ds, tmp_path, case, word):
    model = _colmap(ds, tmp_path)
    if case == "one name twice":  # images.txt: an image line, then its points line
        p, lines, body = _model_lines(model, "images.txt")
        f = lines[body[2]].split()
        f[9] = lines[body[0]].split()[9]
        lines[body[2]] = " ".join(f)
    else:  # frames.txt holds the poses (COLMAP 3.12's rigs and frames; pycolmap reads them from there)
        p, lines, body = _model_lines(model, "frames.txt")
        f = lines[body[1]].split()
        f[2 if case == "QW = 5" else 6] = "5" if case == "QW = 5" else "1e308"
        lines[body[1]] = " ".join(f)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(DatasetFileError, match=word):
        d = simscenes.load_dataset(model)
        for s in d.splits():
            for q in d.sequences(s):
                d.poses(s, q)
    one_line_error(*cli("info", model), word)


def test_11_links_out_of_other_layouts_and_a_linked_dataset_json_are_refused(ds, seven_export, tmp_path):
    victim = tmp_path / "victim"
    seven = tmp_path / "seven"
    shutil.copytree(seven_export, seven)
    seq = sorted(p for p in seven.iterdir() if p.is_dir())[0]
    shutil.move(seq, victim)
    seq.symlink_to(victim, target_is_directory=True)
    with pytest.raises(DatasetFileError, match="leads outside"):
        simscenes.load_dataset(seven)

    dsac = tmp_path / "dsac"
    assert export(ds, dsac)[0] == 0
    shutil.move(dsac / "train" / "poses", tmp_path / "poses")
    (dsac / "train" / "poses").symlink_to(tmp_path / "poses", target_is_directory=True)
    with pytest.raises(DatasetFileError, match="leads outside"):
        simscenes.load_dataset(dsac)

    shutil.move(ds / "dataset.json", tmp_path / "dataset.json")
    (ds / "dataset.json").symlink_to(tmp_path / "dataset.json")
    with pytest.raises(DatasetFileError, match="leads outside"):
        simscenes.load_dataset(ds)
    one_line_error(*cli("verify", ds), "leads outside")


# ---------------------------------------------------------------- 12: tracebacks
@pytest.mark.parametrize("where", ["scene", "train", "--set"])
def test_12_a_deep_yaml_is_a_one_line_error(tmp_path, where):
    deep = "a: " + "[" * 1000 + "]" * 1000 + "\n"
    bad = tmp_path / "deep.yaml"
    bad.write_text(deep)
    if where == "scene":
        code, out = cli("generate", bad, "--out", tmp_path / "d")
    elif where == "train":
        code, out = cli("train", bad, "--data", tmp_path, "--out", tmp_path / "r")
    else:
        code, out = cli("generate", "tiny", "--out", tmp_path / "d", "--set", "seed=" + "[" * 1000 + "]" * 1000)
    one_line_error(code, out, "nested deeper than 32 levels")


def test_12b_an_alias_bomb_is_refused_before_it_is_expanded(tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 10)]
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text("\n".join(lines) + "\n")
    t0 = time.monotonic()
    with pytest.raises(ConfigError, match="more than 100000 values once its aliases are expanded"):
        simscenes.config.read_yaml(bomb)
    assert time.monotonic() - t0 < 5  # counted on the node graph, never expanded (9^10 values)


@pytest.fixture(scope="module")
def seven_export(seven_dataset, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("seven-export") / "seven"
    assert cli("export", seven_dataset, "--format", "7scenes", "--out", out, "--quiet")[0] == 0
    return out


@pytest.mark.parametrize(
    "sidecar, word",
    [({"K": "abc"}, "K"), ([], "top level"), ({"K": [[1, 0], [0, 1]]}, "K"), ({"depth_camera": 5}, "depth_camera")],
)
def test_12c_a_malformed_sidecar_is_refused_by_name(seven_export, tmp_path, sidecar, word):
    seven = tmp_path / "seven"
    shutil.copytree(seven_export, seven)
    (seven / "simscenes.json").write_text(json.dumps(sidecar))
    with pytest.raises(DatasetFileError, match=word):
        simscenes.load_dataset(seven)
    one_line_error(*cli("info", seven), "simscenes.json")


def test_12d_ctrl_c_with_workers_is_one_line(tmp_path):
    out = tmp_path / "d"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "simscenes.cli", "generate", "tiny", "--out", str(out), "--workers", "2", "--quiet",
           "--set", "trajectory.train.frames=60"]  # fmt: skip
    # a terminal's process: SIGINT at its default (a background shell's children inherit it ignored)
    default_sigint = lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)  # noqa: E731
    p = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env,
                         start_new_session=True, preexec_fn=default_sigint)  # fmt: skip
    wait_until(lambda: any(out.rglob("frame-*.meta.json")) or p.poll() is not None, "a first frame")
    os.killpg(p.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole foreground group
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130 and "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert [ln for ln in err.splitlines() if ln.strip()] == [INTERRUPTED], err
    assert cli("generate", "tiny", "--out", out, "--quiet", "--set", "trajectory.train.frames=60")[0] == 0


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # the mean of the times is infinite
def test_12e_metrics_json_is_json_even_for_impossible_times(ds, tmp_path):
    d = simscenes.load_dataset(ds)
    rows = [(("test", q, i), T, 1e308) for q in d.sequences("test") for i, T in enumerate(d.poses("test", q))]
    poses = write_poses(tmp_path / "p.txt", rows)
    judge_file(poses, ds, "test", tmp_path / "eval")

    def refuse(c):
        raise AssertionError(f"{c} in metrics.json")

    m = json.loads((tmp_path / "eval" / "metrics.json").read_text(), parse_constant=refuse)
    assert m["estimators"]["p"]["median_t_m"] == 0.0


def test_the_configs_hold_no_nan_through_a_file_either(tmp_path):
    bad = tmp_path / "nan.yaml"
    bad.write_text("camera: {znear: .nan}\n")
    with pytest.raises(ConfigError, match="finite number"):
        simscenes.config.load_config(bad)
    assert tiny_config().camera.znear > 0
