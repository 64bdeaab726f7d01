"""Metrics, estimators and weight diagnostics against known truth; evaluate end to end."""

import json

import numpy as np
import pytest
import torch
from conftest import REPO, assert_figure_png

from simscenes import geometry as geo
from simscenes.bench.metrics import INDOOR_THRESHOLDS, effective_cells, roc_auc, summarize, weight_diagnostics
from simscenes_train.data import FrameSource
from simscenes_train.estimators import ESTIMATORS, pnp_ransac


def test_summary_by_hand_with_failures():
    t = np.array([0.01, 0.03, 0.2, np.inf])
    r = np.array([1.0, 4.0, 1.0, np.inf])
    s = summarize(t, r, INDOOR_THRESHOLDS)
    assert s["frames"] == 4 and s["failures"] == 1
    assert s["median_t_m"] == pytest.approx((0.03 + 0.2) / 2) and s["median_r_deg"] == pytest.approx(2.5)
    assert s["mean_t_m"] == np.inf  # failures are never dropped
    assert s["recall"] == {"2cm_2deg": 0.25, "5cm_5deg": 0.5, "10cm_5deg": 0.5}


def test_quaternion_and_matrix_conventions_agree():
    """An error computed from Cambridge-style world-to-camera quaternions equals the matrix one."""
    from scipy.spatial.transform import Rotation

    T_gt = geo.make_pose(Rotation.from_euler("xyz", [10, 20, 30], degrees=True).as_matrix(), [1, 2, 3])
    T_est = T_gt @ geo.make_pose(geo.rot_z(np.radians(7.0)), [0.3, 0.4, 0.0])
    q_cw = geo.R_to_quat_wxyz(geo.invert_pose(T_est)[:3, :3])  # world-to-camera rotation
    R_wc = geo.quat_wxyz_to_R(q_cw).T
    te, re = geo.pose_errors(T_est, T_gt)
    assert re == pytest.approx(7.0) and te == pytest.approx(0.5)
    assert geo.rotation_error_deg(R_wc, T_gt[:3, :3]) == pytest.approx(7.0)


def _gt_maps(tiny_dataset):
    src = FrameSource(tiny_dataset, "train", 32)
    s = src.load("seq-01", 3)
    return s, s.coords.astype(np.float64), s.depth.astype(np.float64), np.ones_like(s.depth), s.uv.astype(np.float64)


def test_each_estimator_recovers_exact_pose_and_pnp_equals_kabsch(tiny_dataset):
    s, c, d, w, uv = _gt_maps(tiny_dataset)
    poses = {name: est(c, d, w, uv, s.K) for name, est in ESTIMATORS.items()}
    for name, T in poses.items():
        te, re = geo.pose_errors(T, s.T_wc)
        assert te < 1e-4 and re < 1e-3, (name, te, re)
    te, re = geo.pose_errors(poses["pnp-ransac"], poses["kabsch-weighted"])
    assert te < 1e-4 and re < 1e-3


def test_pnp_failure_is_reported_as_none(tiny_dataset):
    s, c, d, w, uv = _gt_maps(tiny_dataset)
    c[:] = np.nan
    c[:, 0, :3] = 1.0  # three points: not enough
    assert pnp_ransac(c, d, w, uv, s.K) is None


def test_effective_cells_of_known_weight_maps():
    assert effective_cells(np.full((15, 20), 0.3)) == pytest.approx(300)
    one = np.zeros((15, 20))
    one[3, 4] = 0.9
    assert effective_cells(one) == pytest.approx(1)
    half = np.zeros(300)
    half[:75] = 1.0
    assert effective_cells(half) == pytest.approx(75)
    assert effective_cells(np.zeros(10)) == 0.0


def test_weight_diagnostics_known_auc():
    occ = np.zeros((10, 10), bool)
    occ[:3] = True
    w = np.where(occ, 0.1, 0.9)
    d = weight_diagnostics(w, occ)
    assert d["auc_occluder"] == 1.0 and d["mean_weight_occluder"] == pytest.approx(0.1)
    assert weight_diagnostics(1 - w, occ)["auc_occluder"] == 0.0
    assert weight_diagnostics(np.full((10, 10), 0.5), occ)["auc_occluder"] == 0.5  # ties count 1/2
    # known partial case: positives {0.2, 0.6}, negatives {0.4, 0.8} on (1 - w)
    assert roc_auc(np.array([0.8, 0.4, 0.6, 0.2]), np.array([True, True, False, False])) == pytest.approx(0.75)


def test_evaluate_end_to_end(tiny_dataset, tmp_path):
    from typer.testing import CliRunner

    from simscenes.cli import app
    from simscenes_train.config import load_train_config
    from simscenes_train.trainer import Trainer

    Trainer(
        load_train_config(REPO / "configs/train/tiny.yaml", ["steps=5"]), tiny_dataset, tmp_path / "run", progress=False
    ).train()
    r = CliRunner().invoke(
        app,
        [
            "evaluate",
            str(tmp_path / "run"),
            "--data",
            str(tiny_dataset),
            "--split",
            "test",
            "--out",
            str(tmp_path / "ev"),
            "--overlays",
            "2",
        ],
    )
    assert r.exit_code == 0, r.output
    m = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    assert set(m["estimators"]) == set(ESTIMATORS)
    for v in m["estimators"].values():
        assert {"median_t_m", "median_r_deg", "mean_t_m", "mean_r_deg", "recall", "failures", "ms_per_frame"} <= set(v)
        assert v["frames"] == 4
    spread = m["weight_spread"]
    assert 1 <= spread["effective_cells_p10"] <= spread["effective_cells_median"] <= spread["cells"]
    assert spread["saturated_fraction"] < 0.5 and "saturated" not in r.output  # 5 steps from weights at 0.5
    rows = (tmp_path / "ev" / "frames.csv").read_text().splitlines()
    assert len(rows) == 1 + 4 * len(ESTIMATORS)
    assert_figure_png(tmp_path / "ev" / "weights.png", (7, 2.6 * 2), 100)  # --overlays 2

    # the same run with its weight head saturated (output bias +100: every sigmoid at 1.0 in float32)
    ck_path = tmp_path / "run" / "checkpoint.pt"
    ck = torch.load(ck_path, weights_only=True)
    for state in [ck[k] for k in ("model", "eval_model") if k in ck]:
        bias = sorted(k for k in state if k.startswith("weights.") and k.endswith(".bias"))[-1]
        state[bias] = torch.full_like(state[bias], 100.0)
    torch.save(ck, ck_path)
    r = CliRunner().invoke(app, ["evaluate", str(tmp_path / "run"), "--data", str(tiny_dataset), "--out",
                                 str(tmp_path / "ev-sat"), "--split", "test"])  # fmt: skip
    assert r.exit_code == 0, r.output
    m = json.loads((tmp_path / "ev-sat" / "metrics.json").read_text())
    assert m["weight_spread"]["saturated_fraction"] == 1.0
    assert m["weight_spread"]["effective_cells_median"] == pytest.approx(m["weight_spread"]["cells"])
    w, u = m["estimators"]["kabsch-weighted"], m["estimators"]["kabsch-uniform"]
    assert (w["median_t_m"], w["median_r_deg"]) == (u["median_t_m"], u["median_r_deg"])
    assert "100% at exactly 1.0" in r.output and "the weight head is saturated" in r.output


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_poselib_recovers_a_known_pose_from_exact_correspondences(seed):
    from simscenes.testing import random_case
    from simscenes_train.estimators import pnp_poselib

    # an off-centre principal point and fx != fy: poselib must use our pixel-centre convention
    K = np.array([[520.0, 0, 330.3], [0, 515.0, 236.9], [0, 0, 1]])
    c = random_case(200, K=K, seed=seed)
    coords = c.pts_world_N3.T.reshape(3, 1, -1)
    uv = c.uv_N2.T.reshape(2, 1, -1)
    ones = np.ones(coords.shape[1:])
    T = pnp_poselib(coords, ones, ones, uv, c.K)
    te, re = geo.pose_errors(T, c.T_wc)
    assert te < 1e-6 and re < 1e-6


def test_poselib_rejects_outliers_like_opencv():
    from simscenes.testing import random_case
    from simscenes_train.estimators import pnp_poselib

    c = random_case(300, pixel_noise=0.5, outlier_fraction=0.4, seed=5)
    coords, uv = c.pts_world_N3.T.reshape(3, 1, -1), c.uv_N2.T.reshape(2, 1, -1)
    ones = np.ones(coords.shape[1:])
    for est in (pnp_poselib, pnp_ransac):
        te, re = geo.pose_errors(est(coords, ones, ones, uv, c.K), c.T_wc)
        assert te < 0.05 and re < 0.5, (est.__name__, te, re)


def test_retrieval_references_pick_the_nearest_mapping_camera_by_position_and_in_pose():
    from simscenes.bench.metrics import retrieval_references

    yaw = lambda deg, x: geo.make_pose(geo.rot_z(np.radians(deg)), np.array([x, 0.0, 0.0]))  # noqa: E731
    T_map = np.stack([yaw(0, 0.0), yaw(90, 1.0), yaw(0, 2.0)])
    refs = retrieval_references(T_map, np.stack([yaw(0, 0.9)]))
    t, r = refs["nearest-position"]  # camera 1: 0.1 m away, but turned 90 deg
    np.testing.assert_allclose([t[0], r[0]], [0.1, 90.0], atol=1e-9)
    t, r = refs["nearest-pose"]  # camera 0: 0.9 m + 0 deg beats 0.1 m + 90 deg / 30
    np.testing.assert_allclose([t[0], r[0]], [0.9, 0.0], atol=1e-9)


def test_every_judgement_reports_the_retrieval_references_and_whether_a_method_beats_them(tiny_dataset, tmp_path):
    """The truth beats the nearest mapping camera; returning that camera's pose does not, and the
    CLI says so."""
    from typer.testing import CliRunner

    import simscenes
    from simscenes.bench.metrics import retrieval_references
    from simscenes.bench.poses import write_poses
    from simscenes.cli import app

    ds = simscenes.load_dataset(tiny_dataset)
    T_map = np.concatenate([ds.poses("train", q) for q in ds.sequences("train")])
    keys = [("test", q, i) for q in ds.sequences("test") for i in range(ds.num_frames("test", q))]
    T_test = np.stack([ds.poses("test", q)[i] for _, q, i in keys])
    truth = write_poses(tmp_path / "truth.txt", [(k, T, 1.0) for k, T in zip(keys, T_test)])
    t, _ = geo.pose_errors(T_map[None], T_test[:, None])
    nearest = T_map[np.argmin(t, axis=1)]
    retrieved = write_poses(tmp_path / "nearest.txt", [(k, T, 1.0) for k, T in zip(keys, nearest)])
    r = CliRunner().invoke(
        app, ["evaluate", "--poses", str(truth), "--data", str(tiny_dataset), "--out", str(tmp_path / "a")]
    )
    assert r.exit_code == 0 and "nearest-position" in r.output and "note: no estimator" not in r.output, r.output
    m = json.loads((tmp_path / "a" / "metrics.json").read_text())
    want = np.median(retrieval_references(T_map, T_test)["nearest-position"][0])
    assert m["references"]["nearest-position"]["median_t_m"] == pytest.approx(want) and want > 0.01
    assert m["estimators"]["truth"]["beats_nearest_position"] is True
    r = CliRunner().invoke(
        app, ["evaluate", "--poses", str(retrieved), "--data", str(tiny_dataset), "--out", str(tmp_path / "b")]
    )
    assert r.exit_code == 0 and "note: no estimator beats the pose of the nearest mapping camera" in r.output, r.output
    m = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert m["estimators"]["nearest"]["median_t_m"] == pytest.approx(want)
    assert m["estimators"]["nearest"]["beats_nearest_position"] is False
