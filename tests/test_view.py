"""Results you can look at: the judge's trajectory and error pictures, and the rerun viewer's
recording read back with rerun's own API."""

import json

import numpy as np
import pytest
from conftest import assert_figure_png
from typer.testing import CliRunner

import simscenes
from simscenes.bench import plots
from simscenes.bench.poses import write_poses
from simscenes.cli import app


def _poses(ds, tmp_path, name, offset_m=0.0, fail_every=0):
    """The test split's true poses, shifted by ``offset_m`` along x, every ``fail_every``-th missing."""
    rows = []
    for q in ds.sequences("test"):
        for i, T in enumerate(ds.poses("test", q)):
            T = T.copy()
            T[0, 3] += offset_m
            rows.append((("test", q, i), None if fail_every and i % fail_every == 0 else T, 1.0))
    return write_poses(tmp_path / f"{name}.txt", rows)


def _reddish(path) -> int:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_COLOR).astype(int)  # BGR
    b, g, r = img[..., 0], img[..., 1], img[..., 2]
    return int(((r > g + 15) & (r > b + 15)).sum())


def test_evaluate_draws_trajectories_and_errors_with_occluder_coverage(occluded_dataset, tiny_dataset, tmp_path):
    """Both pictures have the figure's size for the estimators and sequences judged; the occluder
    coverage is drawn (red) exactly where the test sequences have occluders."""
    for data, occluded in ((occluded_dataset, True), (tiny_dataset, False)):
        ds = simscenes.load_dataset(data)
        p = _poses(ds, tmp_path, "shifted", offset_m=0.05, fail_every=2)
        out = tmp_path / f"ev-{occluded}"
        r = CliRunner().invoke(app, ["evaluate", "--poses", str(p), "--data", str(data), "--out", str(out)])
        assert r.exit_code == 0, r.output
        assert_figure_png(out / "trajectories.png", (4.6, 4.4), 100)
        assert_figure_png(out / "errors.png", (4.4 * len(ds.sequences("test")), 5.0), 100)
        assert (_reddish(out / "errors.png") > 50) is occluded
        assert (out / "poses/shifted.txt").read_bytes() == p.read_bytes()  # kept for `view --eval`


def test_top_view_of_a_z_up_room_is_x_y_and_its_outline_is_the_mesh_at_eye_height(tiny_dataset):
    """The outline's segments lie in the plane z = h and span the room's walls (the mesh's x-y
    extent); a dataset without z up gets the cameras' two main axes instead."""
    import trimesh

    ds = simscenes.load_dataset(tiny_dataset)
    P, labels = plots.top_view_axes(ds, np.zeros((3, 3)))
    assert np.array_equal(P, np.eye(3)[:2]) and labels[0].startswith("x")
    seg = plots.outline_segments(ds, 1.5)
    assert seg.shape[1:] == (2, 3) and len(seg) >= 4 and np.allclose(seg[..., 2], 1.5)
    mesh = trimesh.load(ds.scene_mesh(), force="mesh", process=False)
    np.testing.assert_allclose(seg[..., :2].reshape(-1, 2).min(0), mesh.vertices[:, :2].min(0), atol=1e-9)
    np.testing.assert_allclose(seg[..., :2].reshape(-1, 2).max(0), mesh.vertices[:, :2].max(0), atol=1e-9)

    class Flat:  # cameras spread along a tilted plane, no known up axis
        z_up = False

    rng = np.random.default_rng(0)
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("zx", [0.3, 0.5]).as_matrix()
    c = (rng.normal(size=(200, 3)) * [5.0, 2.0, 0.01]) @ R.T
    P, _ = plots.top_view_axes(Flat(), c)
    assert abs(P[0] @ R[:, 0]) > 0.999 and abs(P[1] @ R[:, 1]) > 0.999


def _store(path):
    from rerun.chunk import RrdReader

    chunks = {}
    for ch in RrdReader(path).store().stream():
        chunks.setdefault(ch.entity_path, []).append(ch)
    return chunks


def _column(chunks, entity, name):
    out = []
    for ch in chunks[entity]:
        rb = ch.to_record_batch()
        col = next((c for c in rb.schema.names if c.endswith(name)), None)
        if col is not None:
            frames = rb.column(rb.schema.names.index("frame")).to_pylist() if "frame" in rb.schema.names else None
            out += list(zip(frames or [None] * rb.num_rows, rb.column(rb.schema.names.index(col)).to_pylist()))
    return sorted(out, key=lambda x: (x[0] is None, x[0]))


def test_view_logs_every_frame_and_pose_and_the_estimates(occluded_dataset, tmp_path):
    """The recording, read back by rerun: an entity per sequence with one transform per frame
    equal to the dataset's T_wc, the pinhole's K, every image kind, the scene mesh, and each
    estimate with failures cleared."""
    pytest.importorskip("rerun")
    ds = simscenes.load_dataset(occluded_dataset)
    ev = tmp_path / "ev"
    p = _poses(ds, tmp_path, "shifted", offset_m=0.25, fail_every=3)
    assert CliRunner().invoke(app, ["evaluate", "--poses", str(p), "--data", str(occluded_dataset),
                                    "--out", str(ev)]).exit_code == 0  # fmt: skip
    rrd = tmp_path / "v.rrd"
    r = CliRunner().invoke(app, ["view", str(occluded_dataset), "--eval", str(ev), "--out", str(rrd)])
    assert r.exit_code == 0, r.output
    n = sum(ds.num_frames(s, q) for s in ds.splits() for q in ds.sequences(s))
    assert f"{n} frames" in r.output and "estimates of shifted" in r.output
    chunks = _store(rrd)
    assert "/world/scene" in chunks
    for s in ds.splits():
        for q in ds.sequences(s):
            base = f"/world/{s}/{q}/camera"
            t = _column(chunks, base, "translation")
            R = _column(chunks, base, "mat3x3")
            T = ds.poses(s, q)
            assert [f for f, _ in t] == list(range(len(T)))
            np.testing.assert_allclose([v[0] for _, v in t], T[:, :3, 3], rtol=0, atol=1e-6)  # float32 in rerun
            np.testing.assert_allclose(  # rerun stores a 3x3 column-major
                [np.reshape(v[0], (3, 3)).T for _, v in R], T[:, :3, :3], atol=1e-6
            )
            K = _column(chunks, base + "/image", "image_from_camera")[0][1][0]
            np.testing.assert_allclose(np.reshape(K, (3, 3)).T, ds.frame_K(s, q, 0), atol=1e-4)
            for kind in ("rgb", "depth", "instances", "occluders", "labels"):
                assert sum(c.num_rows for c in chunks[f"{base}/image/{kind}"]) == len(T), kind
            assert f"/world/{s}/{q}/coords" in chunks and f"/world/{s}/{q}/path" in chunks
    q = ds.sequences("test")[0]
    est = f"/world/test/{q}/estimates/shifted"
    t = _column(chunks, est, "translation")
    want = [i for i in range(ds.num_frames("test", q)) if i % 3]
    assert [f for f, _ in t] == want
    np.testing.assert_allclose([v[0][0] for _, v in t], ds.poses("test", q)[want, 0, 3] + 0.25, atol=1e-6)
    assert json.loads((ev / "metrics.json").read_text())["estimators"]["shifted"]["failures"] > 0


def test_view_refuses_what_it_cannot_do(tiny_dataset, tmp_path, monkeypatch):
    """One-line errors: an output that is not .rrd, no display to open a viewer on, an --eval folder
    without poses, a bad --every; nothing is written."""
    pytest.importorskip("rerun")  # the [view] extra (without it: test_package's one-line error)
    cases = [
        (["--out", str(tmp_path / "v.png")], "ends in .rrd"),
        (["--eval", str(tmp_path), "--out", str(tmp_path / "v.rrd")], "no poses"),
        (["--every", "0", "--out", str(tmp_path / "v.rrd")], "--every must be >= 1"),
    ]
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    cases.append(([], "no display"))
    for args, msg in cases:
        r = CliRunner().invoke(app, ["view", str(tiny_dataset), *args])
        assert r.exit_code == 2 and msg in r.output, (args, r.output)
    assert not list(tmp_path.glob("*.rrd")) and not list(tmp_path.glob(".*"))
