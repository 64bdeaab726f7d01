"""The method interface: what a method may see, the built-in methods, external methods by
command (their failures recorded, never stopping a sweep), the poses file, and sweep folders
made before the methods axis."""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import REPO, lock_waited_on, wait_until

import simscenes
from simscenes import geometry as geo
from simscenes.bench.ablate import Sweep
from simscenes.bench.judge import judge
from simscenes.bench.methods.sift_pnp import SiftPnp
from simscenes.bench.methods.views import query_view, read_queries, training_view
from simscenes.bench.poses import from_dsac_log, read_poses, write_poses
from simscenes.errors import DataError
from simscenes.generate import generate

EXAMPLE = REPO / "examples/command_method/nearest-frame.yaml"
FIXTURE = REPO / "tests/fixtures/sweep-631cd6c"


def test_a_method_is_given_no_test_labels_or_poses(tiny_dataset, tmp_path):
    """The training view holds the training split alone; the query view images and intrinsics
    alone; an exported query folder (dsac layout) placeholder poses and no depth."""
    from simscenes.export import export

    tv = training_view(tiny_dataset, tmp_path / "views")
    ds, view = simscenes.load_dataset(tiny_dataset), simscenes.load_dataset(tv)
    assert view.splits() == ["train"] and not (tv / "test").exists()
    f, g = ds.frame("train", "seq-01", 3), view.frame("train", "seq-01", 3)
    assert np.array_equal(f.rgb, g.rgb) and np.array_equal(f.depth, g.depth) and np.array_equal(f.T_wc, g.T_wc)
    qv = query_view(tiny_dataset, "test", tmp_path / "views")
    q = json.loads((qv / "queries.json").read_text())
    assert set(q) == {"split", "image_size", "frames"} and all(
        set(x) == {"seq", "index", "K", "image"} for x in q["frames"]
    )
    assert {p.suffix for p in qv.rglob("*") if p.is_file()} == {".json", ".png"}
    queries = read_queries(qv)
    assert [x.key for x in queries] == [("test", "seq-00", i) for i in range(ds.num_frames("test", "seq-00"))]
    assert np.array_equal(queries[1].rgb(), ds.frame("test", "seq-00", 1).rgb) and np.allclose(queries[1].K, ds.K)
    out = export(tiny_dataset, "dsac", tmp_path / "q", splits=("test",), queries=True, calibration="matrix")
    assert not (out / "train").exists() and not (out / "test/depth").exists()
    for p in (out / "test/poses").iterdir():
        assert np.array_equal(np.loadtxt(p), np.eye(4))
    assert "exported_from" not in json.loads((out / "simscenes.json").read_text())


def test_a_view_wanted_while_another_process_makes_one_waits_for_it(tiny_dataset, tmp_path):
    """Two sweep processes on one folder may want the same view at once: while another process
    holds the cache folder (making a view), ``training_view`` waits, then makes its view whole."""
    import subprocess
    import sys
    import threading

    cache = tmp_path / "views"
    hold = f"from simscenes.io import files; import time\nwith files.exclusive({str(cache)!r}, 'a test'):\n"
    holder = subprocess.Popen([sys.executable, "-c", hold + "    print('held', flush=True); time.sleep(600)"],
                              stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        got = {}
        waiter = threading.Thread(target=lambda: got.update(view=training_view(tiny_dataset, cache)))
        waiter.start()
        wait_until(lambda: lock_waited_on(cache), "training_view waiting for the cache folder")
        assert waiter.is_alive() and not list(cache.iterdir())  # nothing built beside the holder
    finally:
        holder.kill()
        holder.wait()
    waiter.join(120)
    view = simscenes.load_dataset(got["view"])
    assert view.splits() == ["train"] and np.array_equal(
        view.frame("train", "seq-01", 3).rgb, simscenes.load_dataset(tiny_dataset).frame("train", "seq-01", 3).rgb
    )


@pytest.mark.slow
def test_sift_pnp_maps_with_the_known_poses_and_localizes_held_out_frames(tmp_path):
    data = generate(
        simscenes.config.load_config("demo", ["trajectory.train.frames=30", "trajectory.test.frames=8"]),
        tmp_path / "ds",
        progress=False,
    )
    m = SiftPnp()
    m.fit(training_view(data, tmp_path / "v"), tmp_path / "run", 0)
    poses = m.localize(read_queries(query_view(data, "test", tmp_path / "v")), tmp_path / "run", tmp_path / "cell")
    r = judge(poses, data, "test", tmp_path / "cell")["estimators"]["sift-pnp"]
    assert r["failures"] == 0 and r["median_t_m"] < 0.03 and r["recall"]["10cm_5deg"] == 1.0, r


def _stanza(tmp_path: Path, name: str, localize: str, **kw) -> Path:
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump({"name": name, "fit": "true", "localize": localize, **kw}))
    return p


@pytest.mark.slow
def test_command_methods_run_in_a_sweep_and_their_failures_are_recorded(tmp_path):
    """The example method's rows appear next to three that fail: a crash, a command past its
    timeout and a malformed poses file are crashed cells with the command's last lines; the
    sweep goes on and reports every method."""
    crash = _stanza(tmp_path, "crash", "echo broken-on-purpose && exit 3")
    slow = _stanza(tmp_path, "slow", "sleep 30", timeout_s=1)
    bad = _stanza(tmp_path, "malformed", "echo 'test seq-00 0 1 2 3' > {poses}")
    methods = [str(EXAMPLE), str(crash), str(slow), str(bad)]
    sweep = REPO / "configs/ablations/occlusion.yaml"
    out = tmp_path / "sweep"
    rep = Sweep(
        sweep, out, "quick", progress=False, settings=["cov00"], variants=["train-clean"], methods=methods
    ).run()
    rows = [r for r in rep["rows"] if r["setting"] == "cov00" and r["variant"] == "train-clean"]
    status = {r["method"]: r["status"] for r in rows}
    assert status == {"nearest-frame": "ok", "crash": "crashed", "slow": "crashed", "malformed": "crashed",
                      "nearest-position": "ok", "nearest-pose": "ok"}, status  # fmt: skip
    errors = {
        m: (out / f"cells/cov00/train-clean/seed0-{m}/error.txt").read_text() for m in ("crash", "slow", "malformed")
    }
    assert "exited with code 3" in errors["crash"] and "broken-on-purpose" in errors["crash"]
    assert "ran past its timeout of 1 s" in errors["slow"]
    assert "wrote no valid poses file" in errors["malformed"] and "expected 20 fields" in errors["malformed"]
    ok = next(r for r in rows if r["method"] == "nearest-frame")
    assert ok["median_t_m"] < 5 and ok["uses_labels"] is False
    assert (
        "| nearest-frame ¹ | train-clean | nearest-frame |" in rep["markdown"] and "¹ uses no labels" in rep["markdown"]
    )
    ref = next(r for r in rep["rows"] if r["method"] == "nearest-position" and r["setting"] == "cov00")
    assert "| nearest-position ² | train-clean | reference |" in rep["markdown"] and "² a reference" in rep["markdown"]
    assert 0 < ref["median_t_m"] < 1 and sum(r["method"] == "nearest-position" for r in rows) == 1


@pytest.mark.slow
def test_the_cli_runs_an_external_method_beside_ours_in_the_quick_sweep(tmp_path):
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "simscenes.cli", "ablate", "occlusion", "--quick", "--quiet", "--out", str(out),
           "--setting", "cov20", "--methods", f"scr-paper,{EXAMPLE}"]  # fmt: skip
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    with open(out / "results.csv") as f:
        rows = [row for row in csv.DictReader(f) if row["setting"] == "cov20"]
    got = {(row["method"], row["variant"], row["estimator"]): row["status"] for row in rows}
    assert got[("nearest-frame", "train-occluded-static-map", "nearest-frame")] == "ok"
    assert got[("scr-paper", "train-clean", "kabsch-weighted")] == "ok" and set(got.values()) == {"ok"}


def test_a_sweep_folder_made_before_the_methods_axis_resumes_without_recomputing(tmp_path):
    """The landed code's folder (commit 631cd6c: one finished cell) keeps its digests: nothing is
    trained or evaluated again, and the report's numbers are the cell's; judging the old run's
    poses again through the method interface gives the old metrics."""
    work = tmp_path / "old"
    shutil.copytree(FIXTURE, work)
    ckpt = next((work / "runs").glob("*/checkpoint.pt"))
    before = ckpt.read_bytes()
    with open(FIXTURE / "results.csv") as f:
        old = [r for r in csv.DictReader(f) if r["status"] == "ok"]
    rep = Sweep("occlusion", work, "quick", progress=False, settings=["cov00"], variants=["train-clean"]).run()
    assert ckpt.read_bytes() == before and len(list((work / "runs").iterdir())) == 1
    new = [r for r in rep["rows"] if r["status"] == "ok"]
    assert [(r["estimator"], r["median_t_m"]) for r in new] == [(r["estimator"], float(r["median_t_m"])) for r in old]
    from simscenes_train.evaluate import evaluate

    cell = work / "cells/cov00/train-clean/seed0"
    m_old = json.loads((cell / "metrics.json").read_text())
    data = work / "datasets" / (cell / "run.txt").read_text().split()[2].rsplit("/", 1)[1]
    m_new = evaluate(ckpt.parent, data, "test", tmp_path / "again", tuple(m_old["estimators"]))
    # The fixture was made on another CPU: the network's float path differs in the last digits, and
    # this 6-step model's poses (3 m, 150 deg off) amplify that, measured on a second VM kind
    # (2026-12-20), to 7e-7 relative for Kabsch and 2e-5 for PnP-RANSAC's rotation; with the declared
    # minimum OpenCV (4.8) PnP-RANSAC's translation moves 1.4e-5. The closest two estimators here,
    # weighted and uniform Kabsch, differ by 7e-5: the tolerances still tell them apart.
    rel = {"pnp-ransac": 1e-4}
    for e, r in m_old["estimators"].items():
        assert m_new["estimators"][e]["median_t_m"] == pytest.approx(r["median_t_m"], rel=rel.get(e, 1e-5)), e
        assert m_new["estimators"][e]["median_r_deg"] == pytest.approx(r["median_r_deg"], rel=rel.get(e, 1e-5)), e


def test_poses_files_round_trip_exactly_and_malformed_ones_name_the_line(tmp_path):
    rng = np.random.default_rng(0)
    from scipy.spatial.transform import Rotation

    T = geo.make_pose(Rotation.from_rotvec([0.4, -1.1, 0.2]).as_matrix(), rng.normal(size=3))
    keys = [("test", "seq-00", 0), ("test", "seq-00", 1)]
    write_poses(tmp_path / "p.txt", [(keys[0], T, 1.5), (keys[1], None, 2.0)])
    got = read_poses(tmp_path / "p.txt", expect=keys)
    assert np.array_equal(got[keys[0]][0], T) and got[keys[1]][0] is None  # a failure, counted as infinite error
    lines = (tmp_path / "p.txt").read_text().splitlines()
    cases = {
        "expected 20 fields": lines[:2] + ["test seq-00 1 1 2"],
        "not numbers": lines[:2] + [lines[2].replace("nan", "x", 1)],
        "not a rigid": lines[:2] + [" ".join(["test", "seq-00", "1", "2"] + lines[1].split()[4:])],
        "appears twice": lines + [lines[1]],
        "without a pose line": lines[:2],
    }
    for message, body in cases.items():
        (tmp_path / "bad.txt").write_text("\n".join(body) + "\n")
        with pytest.raises(DataError, match=message):
            read_poses(tmp_path / "bad.txt", expect=keys)
    with pytest.raises(DataError, match="not asked for"):
        read_poses(tmp_path / "p.txt", expect=keys[:1])


def test_dsac_and_ace_pose_logs_convert_to_the_poses_they_hold(tmp_path):
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(1)
    T_wc = [geo.make_pose(Rotation.random(random_state=k).as_matrix(), rng.normal(size=3)) for k in range(3)]
    lines = []
    for i, T in enumerate(T_wc):  # as test.py / test_ace.py write them: world-to-camera, quaternion w first
        T_cw = geo.invert_pose(T)
        x, y, z, w = Rotation.from_matrix(T_cw[:3, :3]).as_quat()
        t = T_cw[:3, 3]
        lines.append(f"seq-00-frame-{i:06d}.color.png {w:f} {x:f} {y:f} {z:f} {t[0]:f} {t[1]:f} {t[2]:f} 0.5 0.01 120")
    (tmp_path / "poses_scene_.txt").write_text("\n".join(lines) + "\n")
    (tmp_path / "data").mkdir()
    assert from_dsac_log(tmp_path / "poses_scene_.txt", tmp_path / "data", "test", tmp_path / "ours.txt") == 3
    got = read_poses(tmp_path / "ours.txt", expect=[("test", "seq-00", i) for i in range(3)])
    for i, T in enumerate(T_wc):
        t_err, r_err = geo.pose_errors(got[("test", "seq-00", i)][0], T)
        assert t_err < 1e-5 and r_err < 1e-3  # the logs' 6 decimals


@pytest.mark.slow
def test_a_command_method_reads_the_colmap_layout_as_it_reads_ours(tmp_path):
    """``layout: colmap``: the example method reading only the COLMAP model, images and hloc's
    query list returns the poses it returns from the simscenes view (same images, same poses to
    float rounding), each the pose of a mapping camera; an hloc pose log of those poses converts
    back to them."""
    from scipy.spatial.transform import Rotation

    from simscenes import geometry as geo

    colmap = EXAMPLE.with_name("nearest-frame-colmap.yaml")
    out = tmp_path / "sweep"
    sweep = REPO / "configs/ablations/occlusion.yaml"
    rep = Sweep(sweep, out, "quick", progress=False, settings=["cov00"], variants=["train-clean"],
                methods=[str(EXAMPLE), str(colmap)]).run()  # fmt: skip
    status = {r["method"]: r["status"] for r in rep["rows"] if (r["setting"], r["variant"]) == ("cov00", "train-clean")}
    assert status["nearest-frame"] == status["nearest-frame-colmap"] == "ok", status
    cells = out / "cells/cov00/train-clean"
    a = read_poses(cells / "seed0-nearest-frame/poses/nearest-frame.txt")
    b = read_poses(cells / "seed0-nearest-frame-colmap/poses/nearest-frame-colmap.txt")
    assert set(a) == set(b) and len(a) > 0
    train = simscenes.load_dataset(next((out / "datasets").iterdir()))
    T_map = np.concatenate([train.poses("train", q) for q in train.sequences("train")])
    for k in a:
        np.testing.assert_allclose(b[k][0], a[k][0], rtol=0, atol=1e-9)
        assert np.abs(T_map - a[k][0]).max(axis=(1, 2)).min() < 1e-9  # a mapping camera's pose
    log = tmp_path / "hloc_results.txt"  # localize_sfm --prepend_camera_name: NAME qw qx qy qz tx ty tz
    lines = []
    for (_, q, i), (T, _) in a.items():
        T_cw = geo.invert_pose(T)
        qx, qy, qz, qw = Rotation.from_matrix(T_cw[:3, :3]).as_quat()
        vals = [qw, qx, qy, qz, *T_cw[:3, 3]]
        lines.append(f"{q}/frame-{i:06d}.png " + " ".join(f"{v:.17g}" for v in vals))
    log.write_text("\n".join(lines) + "\n")
    view = next((out / "views").glob("*-test-queries-colmap-*"))  # the folder the colmap method localized
    assert from_dsac_log(log, view, "test", tmp_path / "back.txt") == len(a)
    back = read_poses(tmp_path / "back.txt")
    for k in a:
        np.testing.assert_allclose(back[k][0], a[k][0], rtol=0, atol=1e-9)


THIRD_PARTY = '''"""A third party's relocalizer: every query gets the pose of the first training frame."""
from pathlib import Path

import numpy as np

import simscenes
from simscenes.bench.poses import write_poses
from simscenes.bench.methods import Method


class FirstPose(Method):
    name = "first-pose"
    uses_labels = False

    def identity(self) -> dict:
        return {"method": self.name}

    def fit(self, train_view: Path, run: Path, seed: int) -> None:
        ds = simscenes.load_dataset(train_view)
        run.mkdir(parents=True, exist_ok=True)
        np.save(run / "pose.npy", ds.poses("train", ds.sequences("train")[0])[0])

    def localize(self, queries, run: Path, out: Path, data=None) -> dict:
        T = np.load(run / "pose.npy")
        rows = [(q.key, T, 0.0) for q in queries]
        return {self.name: write_poses(out / "poses" / f"{self.name}.txt", rows)}
'''


@pytest.mark.slow
@pytest.mark.sweep
def test_a_third_party_method_registers_by_entry_point_and_runs_in_a_sweep(tmp_path):
    """A package outside ours (a module and its dist-info, 30 lines) registers a method in the
    ``simscenes.methods`` entry-point group; the CLI lists it and a sweep runs it beside ours, no
    other file changed; its error is the known distance from each test camera to its answer."""
    site = tmp_path / "site"
    (site / "mymethod-0.1.dist-info").mkdir(parents=True)
    (site / "mymethod.py").write_text(THIRD_PARTY)
    (site / "mymethod-0.1.dist-info" / "METADATA").write_text("Metadata-Version: 2.1\nName: mymethod\nVersion: 0.1\n")
    (site / "mymethod-0.1.dist-info" / "entry_points.txt").write_text(
        "[simscenes.methods]\nfirst-pose = mymethod:FirstPose\n"
    )
    env = {**os.environ, "PYTHONPATH": str(site)}
    cli = [sys.executable, "-m", "simscenes.cli"]
    r = subprocess.run([*cli, "ablate", "--help"], capture_output=True, text=True, env=env, timeout=120)
    assert "first-pose" in r.stdout, r.stdout[-2000:]
    out = tmp_path / "sweep"
    cmd = [*cli, "ablate", "occlusion", "--quick", "--quiet", "--out", str(out), "--setting", "cov00",
           "--variant", "train-clean", "--methods", "first-pose"]  # fmt: skip
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    with open(out / "results.csv") as f:
        row = next(x for x in csv.DictReader(f) if x["method"] == "first-pose" and x["setting"] == "cov00")
    assert row["status"] == "ok" and row["uses_labels"] == "False"
    cell = out / "cells/cov00/train-clean/seed0-first-pose"
    data = [Path(p) for p in (cell / "run.txt").read_text().split()]
    train, test = simscenes.load_dataset(data[1]), simscenes.load_dataset(data[2])
    answer = train.poses("train", train.sequences("train")[0])[0][:3, 3]
    dist = [np.linalg.norm(T[:3, 3] - answer) for q in test.sequences("test") for T in test.poses("test", q)]
    assert float(row["median_t_m"]) == pytest.approx(np.median(dist), abs=1e-9)
