"""Dynamic occluders, static-map labels, label policies and GT sparsity (known truth)."""

import numpy as np
import pytest
from conftest import occluded_config, tiny_config

import simscenes
from simscenes import geometry as geo
from simscenes.io.sparsity import parse_sparsity
from simscenes.io.sparsity.keypoints import keypoints
from simscenes.io.sparsity.tracks import RADIUS_PX as TRACK_RADIUS_PX
from simscenes.io.sparsity.tracks import track_views
from simscenes.planning import plan
from simscenes.renderers import GroundTruthCaster
from simscenes.scene import NO_SURFACE, Scene, occluder_mask
from simscenes.scenegen.occluders import OccluderError


@pytest.fixture(scope="module")
def planned():
    cfg = occluded_config()
    return plan(cfg)


def _seq_plan(plans, split, name):
    return [p for p in plans if p.split == split and p.name == name][0]


def test_occluder_pixels_match_a_render_of_the_occluders_alone(occluded_dataset, planned):
    scene, K, plans = planned
    ds = simscenes.load_dataset(occluded_dataset)
    sp = _seq_plan(plans, "test", "seq-00")
    alone = GroundTruthCaster(Scene("indoor", [], [], [], [], None, dynamic=sp.occluders))
    static = GroundTruthCaster(scene)
    seen = 0
    for i in range(ds.num_frames("test", "seq-00")):
        f = ds.frame("test", "seq-00", i)
        t = float(sp.timestamps[i])
        occ = alone.cast(K, f.T_wc, *ds.image_size, t)
        st = static.cast(K, f.T_wc, *ds.image_size, t, with_dynamic=False)
        in_front = (occ.instance != NO_SURFACE) & ((st.depth == 0) | (occ.depth < st.depth))
        np.testing.assert_array_equal(f.occluder_mask, in_front)
        np.testing.assert_array_equal(f.instance[in_front], occ.instance[in_front])
        # static-map labels are exactly the frame rendered without occluders
        np.testing.assert_array_equal(f.static_depth, st.depth)
        np.testing.assert_array_equal(f.static_coords, st.coords)
        seen += in_front.sum()
    assert seen > 0


def test_coverage_target_reached_and_recorded(occluded_dataset):
    ds = simscenes.load_dataset(occluded_dataset)
    cfg = occluded_config().occluders
    cov = [ds.frame("test", "seq-00", i).occluder_mask.mean() for i in range(ds.num_frames("test", "seq-00"))]
    recorded = ds.meta["stats"]["per_sequence"]["test/seq-00"]["occluder_coverage"]
    np.testing.assert_allclose(cov, recorded)
    assert np.all(np.abs(np.array(cov) - cfg.coverage_target) <= cfg.coverage_tolerance), cov


def test_occluders_never_touch_camera_or_geometry(planned):
    scene, K, plans = planned
    for sp in plans:
        for o in sp.occluders:
            xy = o.path.positions[:, :2]
            assert np.all(np.linalg.norm(xy - sp.poses[:, :2, 3], axis=1) > o.radius)
            visible = np.linalg.norm(xy - sp.poses[:, :2, 3], axis=1) < 40  # parked-behind frames excluded
            assert scene.is_free(xy[visible], o.radius).all()


def test_occluder_plan_is_deterministic_per_seed():
    _, _, a = plan(occluded_config())
    _, _, b = plan(occluded_config())
    pa, pb = _seq_plan(a, "test", "seq-00"), _seq_plan(b, "test", "seq-00")
    for oa, ob in zip(pa.occluders, pb.occluders):
        np.testing.assert_array_equal(oa.path.positions, ob.path.positions)
        np.testing.assert_array_equal(oa.mesh.texture, ob.mesh.texture)


def test_label_policies_change_only_occluder_pixels(occluded_dataset):
    frames = {
        p: simscenes.load_dataset(occluded_dataset, labels=p).frame("test", "seq-00", 1)
        for p in ("observed", "exclude", "static_map")
    }
    occ = frames["observed"].occluder_mask
    assert occ.any()
    for p in ("exclude", "static_map"):
        a, b = frames["observed"], frames[p]
        np.testing.assert_array_equal(a.depth[~occ], b.depth[~occ])
        np.testing.assert_array_equal(a.label_mask[~occ], b.label_mask[~occ])
    assert not frames["exclude"].label_mask[occ].any()
    assert (frames["exclude"].depth[occ] == 0).all() and np.isnan(frames["exclude"].coords[occ]).all()
    np.testing.assert_array_equal(frames["static_map"].depth[occ], frames["static_map"].static_depth[occ])
    assert (frames["static_map"].depth[occ] > frames["observed"].depth[occ]).all()  # wall behind the occluder


def test_count_is_exact_deterministic_and_at_cell_centres(tiny_dataset):
    a = simscenes.load_dataset(tiny_dataset, sparsity="count:15", label_stride=8)
    b = simscenes.load_dataset(tiny_dataset, sparsity="count:15", label_stride=8)
    rows, cols = geo.label_grid_indices(32, 40, 8)
    for i in range(a.num_frames("train", "seq-00")):
        fa, fb = a.frame("train", "seq-00", i), b.frame("train", "seq-00", i)
        assert fa.label_mask.sum() == 15
        np.testing.assert_array_equal(fa.label_mask, fb.label_mask)
        r, c = np.nonzero(fa.label_mask)
        assert set(r) <= set(rows) and set(c) <= set(cols)
        np.testing.assert_array_equal(fa.depth[fa.label_mask], fa.observed_depth[fa.label_mask])  # exact values
        assert (fa.depth[~fa.label_mask] == 0).all() and np.isnan(fa.coords[~fa.label_mask]).all()
    other = simscenes.load_dataset(tiny_dataset, sparsity="count:15", label_stride=8, seed=1)
    assert not np.array_equal(other.frame("train", "seq-00", 0).label_mask, a.frame("train", "seq-00", 0).label_mask)


def test_fraction_and_stride(tiny_dataset):
    f = simscenes.load_dataset(tiny_dataset, sparsity="fraction:0.1").frame("train", "seq-00", 0)
    assert f.label_mask.sum() == round(0.1 * 32 * 40)
    s = simscenes.load_dataset(tiny_dataset, sparsity="stride:8").frame("train", "seq-00", 0)
    r, c = np.nonzero(s.label_mask)
    assert s.label_mask.sum() == 4 * 5 and set(r) == {4, 12, 20, 28} and set(c) == {4, 12, 20, 28, 36}


def test_keypoint_labels_sit_on_detected_keypoints(tiny_dataset):
    ds = simscenes.load_dataset(tiny_dataset, sparsity="keypoints:fast")
    f = ds.frame("train", "seq-00", 0)
    kp = np.floor(keypoints(f.rgb, "fast")).astype(int)
    assert len(kp) > 0
    expected = np.zeros_like(f.label_mask)
    expected[kp[:, 1], kp[:, 0]] = True
    np.testing.assert_array_equal(f.label_mask, expected & (f.observed_depth > 0))


def test_track_views_count_only_visible_detected_views():
    """Known geometry: cameras 3 m in front of the wall y = 3 (plane depth 3 m everywhere)."""
    K = geo.intrinsics(50.0, 50.0, 20.0, 16.0)
    T_a = geo.look_at(np.array([0.0, 0.0, 1.0]), np.array([0.0, 3.0, 1.0]))
    T_b = geo.look_at(np.array([0.2, 0.0, 1.0]), np.array([0.2, 3.0, 1.0]))
    pts = np.array(
        [
            [0.1, 3.0, 1.1],  # seen and detected by both views
            [-0.2, 3.0, 0.9],  # seen by both, detected only in view a
            [0.0, 3.0, 1.0],  # hidden in view b by something 1 m in front
            [0.0, -1.0, 1.0],
        ]
    )  # behind both cameras
    views = []
    for T, hide in ((T_a, False), (T_b, True)):
        uv, z = geo.project(K, T, pts)
        np.testing.assert_allclose(z[:3], 3.0)
        depth = np.full((32, 40), 3.0, np.float32)
        kp = [uv[0] + [1.0, -1.5], uv[2] + [0.5, 0.5]]
        if not hide:
            kp.append(uv[1] + [0.0, TRACK_RADIUS_PX - 0.1])
        else:
            kp.append(uv[1] + [0.0, TRACK_RADIUS_PX + 0.1])  # just too far from its projection
            depth[int(uv[2, 1]), int(uv[2, 0])] = 2.0
        views.append((T, K, depth, np.array(kp)))
    np.testing.assert_array_equal(track_views(pts, views), [2, 1, 1, 0])
    np.testing.assert_array_equal(track_views(pts, views[:1]), [1, 1, 1, 0])
    np.testing.assert_array_equal(track_views(pts, [(T_a, K, views[0][2], np.zeros((0, 2)))]), [0, 0, 0, 0])


def test_track_labels_are_keypoints_seen_in_enough_training_frames(tiny_dataset):
    def masks(spec):
        ds = simscenes.load_dataset(tiny_dataset, sparsity=spec)
        return [
            ds.frame(s, q, i).label_mask
            for s in ("train", "test")
            for q in ds.sequences(s)
            for i in range(ds.num_frames(s, q))
        ]

    kp, t2, t2b, t8 = masks("keypoints:orb"), masks("tracks:orb"), masks("tracks:orb"), masks("tracks:orb:8")
    for a, b, c, d in zip(kp, t2, t2b, t8):
        np.testing.assert_array_equal(b, c)  # deterministic
        assert not (b & ~a).any() and not (d & ~b).any()  # tracks within keypoints; longer tracks within shorter
    assert sum(m.sum() for m in t8) < sum(m.sum() for m in t2) <= sum(m.sum() for m in kp)
    assert sum(m.sum() for m in t2) > 0.5 * sum(m.sum() for m in kp)  # neighbouring video frames re-detect most


def test_bad_sparsity_and_occluder_inputs(tiny_dataset):
    for spec, msg in [
        ("count:0", "positive integer"),
        ("fraction:1.5", "fraction"),
        ("sift", "unknown sparsity"),
        ("keypoints:sift", "detector"),
        ("tracks:sift", "detector"),
        ("tracks:orb:1", r"\[2, 8\]"),
        ("tracks:orb:9", r"\[2, 8\]"),
        ("tracks:orb:x", "integer"),
    ]:
        with pytest.raises(ValueError, match=msg):
            parse_sparsity(spec)
    with pytest.raises(ValueError, match="exceeds"):
        simscenes.load_dataset(tiny_dataset, sparsity="count:100000").frame("train", "seq-00", 0)
    with pytest.raises(ValueError, match="label policy"):
        simscenes.load_dataset(tiny_dataset, labels="gt")
    with pytest.raises(OccluderError):
        plan(tiny_config("occluders.count=2", "occluders.size_range=[9,10]"))


@pytest.mark.slow
@pytest.mark.parametrize("sweep", ["occlusion", "occlusion-accurate"])
def test_wandering_occluders_dodge_the_camera(tmp_path, sweep):
    """Regression: 100-frame sequences once made a walker meet the camera (occlusion.yaml, cpu
    size, train-occluded variant); occluders now step out of the camera's way. And 16 of them
    (occlusion-accurate.yaml) once drew a walker's start beside the first camera."""
    from conftest import REPO

    from simscenes.bench.ablate import Sweep

    sw = Sweep(REPO / f"configs/ablations/{sweep}.yaml", tmp_path / "sweep", "cpu", progress=False, seeds=[0])
    ds, _, _ = sw.configs(sw.cells()[1 * len(sw.seeds)])  # setting 0, variant 1
    _, _, plans = plan(ds)
    occluded = [p for p in plans if p.occluders]
    assert occluded
    for sp in occluded:
        for o in sp.occluders:
            d = np.linalg.norm(o.path.positions[:, :2] - sp.poses[:, :2, 3], axis=1)
            assert (d > o.radius).all()


def test_size_steering_reaches_a_coverage_target_that_distance_alone_misses(monkeypatch):
    """Seed 1 draws a small person: steered by distance and bearing alone it covers 2% of the
    test frames against a 30% target; grown within size_range it reaches the target."""
    from simscenes.scenegen import occluders

    def coverage():
        cfg = tiny_config(
            "camera.width=80", "camera.height=64", "trajectory.test.frames=6", "occluders.count=1",
            "occluders.kinds=[person]", "occluders.size_range=[0.4,1.8]", "occluders.coverage_target=0.3", seed=1,
        )  # fmt: skip
        scene, K, plans = plan(cfg)
        sp = next(p for p in plans if p.split == "test")
        caster = GroundTruthCaster(scene)
        caster.set_dynamic(sp.occluders)
        return np.mean(
            [occluder_mask(caster.cast(K, T, 64, 80, t).instance).mean() for T, t in zip(sp.poses, sp.timestamps)]
        )

    with monkeypatch.context() as m:
        m.setattr(occluders, "_steer_size", lambda scene, objects, *a: objects)  # distance and bearing only
        assert coverage() < 0.1
    assert abs(coverage() - 0.3) <= 0.05
