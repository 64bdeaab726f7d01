"""Path-traced RGB (mitsuba): camera mapping, geometry shared with the ground truth, silhouettes,
time of day, determinism, sensor knobs, variant fallback, bad input and resume."""

import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO, tiny_config

from simscenes import geometry as geo
from simscenes.config import ConfigError, load_config
from simscenes.generate import generate
from simscenes.io import files
from simscenes.io.formats.simscenes.layout import frame_path
from simscenes.planning import SequencePlan, plan
from simscenes.renderers import FrameRenderer, GroundTruthCaster, PathRenderer
from simscenes.renderers.frame import shutter_samples
from simscenes.renderers.lighting import SequenceLighting, sky_colour
from simscenes.renderers.sensor import linear_to_srgb8, srgb_to_linear

PATH = ("render.renderer=path", "render.path.spp=4")


@pytest.fixture(scope="module")
def outdoor():
    cfg = load_config(
        REPO / "configs/scenes/outdoor.yaml",
        ["camera.width=80", "camera.height=60", "trajectory.train.frames=4", "trajectory.test.frames=4"],
    )
    scene, K, plans = plan(cfg)
    return cfg, scene, K, plans, PathRenderer(scene, K, 80, 60, cfg.render.path)


@pytest.fixture(scope="module")
def path_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("path") / "ds"
    generate(tiny_config(*PATH), out, progress=False)
    return out


def test_sensor_rays_are_the_pixel_centre_rays_of_K():
    """mitsuba's sensor (fov + principal-point offset) reproduces geometry.camera_rays exactly."""
    import mitsuba as mi

    cfg = tiny_config("camera.fx=30", "camera.fy=30", "camera.cx=22.5", "camera.cy=14.0")
    scene, K, _ = plan(cfg)
    pr = PathRenderer(scene, K, 40, 32, cfg.render.path)
    T = geo.look_at(np.array([1.0, 1.0, 1.4]), np.array([3.0, 2.0, 1.0]))
    pr._place(T, 0.0)
    sensor = pr.mitsuba_scene.sensors()[0]
    _, d = geo.camera_rays(K, T, 32, 40)
    for i, j in [(0, 0), (0, 39), (16, 20), (31, 3), (31, 39)]:
        ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f((j + 0.5) / 40, (i + 0.5) / 32), mi.Point2f(0.5, 0.5))
        np.testing.assert_allclose(np.array(ray.d).ravel(), d[i * 40 + j], atol=1e-5)
        off = np.array(ray.o).ravel() - T[:3, 3]  # mitsuba starts rays on the near-clip plane
        np.testing.assert_allclose(off, d[i * 40 + j] * np.linalg.norm(off), atol=1e-5)


def test_path_scene_geometry_equals_ground_truth():
    """Pixel-centre rays through the mitsuba scene that is path traced hit what the caster hits:
    same z-depth (median <= 1e-4 m, > 1 cm off on <= 0.5% of pixels) and same instances."""
    import drjit as dr
    import mitsuba as mi
    from conftest import occluded_config

    cfg = occluded_config()
    scene, K, plans = plan(cfg)
    sp = next(p for p in plans if p.occluders)
    H, W = cfg.camera.height, cfg.camera.width
    pr, gt = PathRenderer(scene, K, W, H, cfg.render.path), GroundTruthCaster(scene)
    pr.set_dynamic(sp.occluders)
    gt.set_dynamic(sp.occluders)
    ids = {s.id(): int(s.id()[3:]) if s.id().startswith("occ") else 0 for s in pr.mitsuba_scene.shapes()}
    reg = {
        int(np.array(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(s)))[0]): ids[s.id()]
        for s in pr.mitsuba_scene.shapes()
    }
    seen = 0
    for i in (0, 3, 5):
        T, t = sp.poses[i], float(sp.timestamps[i])
        pr._place(T, t)
        o, d = geo.camera_rays(K, T, H, W)
        si = pr.mitsuba_scene.ray_intersect(
            mi.Ray3f(mi.Point3f(np.repeat(o[:, None], len(d), 1)), mi.Vector3f(np.ascontiguousarray(d.T)))
        )
        p = np.array(si.p).T
        valid = np.array(si.is_valid())
        z = np.where(valid, geo.world_to_zdepth(T, p), 0.0).reshape(H, W)
        inst = np.where(
            valid, [reg.get(int(k), -1) for k in np.array(dr.reinterpret_array(mi.UInt32, si.shape))], 65535
        ).reshape(H, W)
        g = gt.cast(K, T, H, W, t)
        dz = np.abs(z - g.depth)
        assert np.median(dz) <= 1e-4 and (dz > 0.01).mean() <= 0.005
        assert (inst != g.instance).mean() <= 0.005
        seen += int(((g.instance > 0) & (g.instance < 65535)).sum())
    assert seen > 0  # the occluders were in view, so their ids were compared too


def test_rgb_silhouettes_match_the_labels(outdoor):
    """Sky pixels of the path-traced image (every sample escaped: exactly the sky radiance) are the
    pixels whose footprint holds no surface: checked against 8x8 exact sub-pixel casts, so only
    pixels that straddle a silhouette may go either way (and they are few)."""
    cfg, scene, K, plans, pr = outdoor
    pr.set_lighting(SequenceLighting(0.5))
    sky = sky_colour(scene.sky_color, 0.5) * cfg.render.path.sky_intensity  # what an escaped sample sees
    caster = GroundTruthCaster(scene)
    for T in plans[0].poses[:2]:
        path_sky = np.all(np.abs(pr.render(T, 0.0, 16, 1) - sky) < 1e-6, -1)
        fine = caster.cast(geo.scale_intrinsics(K, 8, 8), T, 480, 640).depth.reshape(60, 8, 80, 8) == 0
        all_sky, no_sky = fine.all(axis=(1, 3)), ~fine.any(axis=(1, 3))
        assert 0.05 < all_sky.mean() < 0.95
        # (thin poles can hide between the 8x8 sub-rays: allow 0.1% of pixels)
        assert (~path_sky[all_sky]).sum() + path_sky[no_sky].sum() <= 0.001 * path_sky.size
        assert (~all_sky & ~no_sky).mean() < 0.05  # straddling pixels
        # pixel-centre labels: sky exactly where the centre ray misses
        centre = caster.cast(K, T, 60, 80).depth == 0
        assert not (centre & no_sky).any() and not (~centre & all_sky).any()


def test_time_of_day_changes_rgb_not_labels(outdoor, path_dataset, tiny_dataset):
    cfg, scene, K, plans, pr = outdoor
    T = plans[0].poses[1]
    imgs = []
    for tod in (0.05, 0.5, 0.95):
        pr.set_lighting(SequenceLighting(tod))
        imgs.append(linear_to_srgb8(pr.render(T, 0.0, 8, 3)).astype(float))
    assert np.abs(imgs[0] - imgs[1]).mean() > 5 and np.abs(imgs[2] - imgs[1]).mean() > 5
    assert np.abs(imgs[0] - imgs[2]).mean() > 2  # morning and evening sun from opposite sides
    # a path-traced dataset has byte-identical labels to the raster one; only RGB differs
    for name in ("depth.exr", "instance.png", "pose.txt"):
        for q, n in (("seq-00", 6), ("seq-01", 6)):
            for i in range(n):
                a, b = (frame_path(r, "train", q, i, name).read_bytes() for r in (tiny_dataset, path_dataset))
                assert a == b, (q, i, name)
    a = files.read_png(frame_path(tiny_dataset, "train", "seq-00", 2, "color.png"), 3, np.uint8)
    b = files.read_png(frame_path(path_dataset, "train", "seq-00", 2, "color.png"), 3, np.uint8)
    assert np.abs(a.astype(int) - b).mean() > 3


def test_indoor_lamps_dim_per_sequence():
    cfg = tiny_config(
        *PATH,
        "render.path.lamp_dimming=[0.2,1.0]",
        "render.path.lamps_off_probability=0.3",
        "trajectory.train.sequences=4",
    )
    scene, K, plans = plan(cfg)
    lamps = [p.lighting.lamp_factor for p in plans]
    assert len(set(lamps)) > 1 and all(0.0 <= v <= 1.0 for v in lamps)
    assert [p.lighting for p in plan(cfg)[2]] == [p.lighting for p in plans]  # drawn from the seed
    pr = PathRenderer(scene, K, 40, 32, cfg.render.path)
    T = plans[0].poses[0]
    pr.set_lighting(SequenceLighting(0.5, 1.0))
    bright = np.median(pr.render(T, 0.0, 8, 1))  # median: the window itself may be in view
    pr.set_lighting(SequenceLighting(0.5, 0.0))
    dark = np.median(pr.render(T, 0.0, 8, 1))
    assert dark < 0.8 * bright  # the window still lights the room


def test_path_dataset_is_deterministic_across_workers(path_dataset, tmp_path):
    """Same config and seed: the same bytes with 1 or 2 worker processes (fixed per-frame seeds)."""
    again = tmp_path / "again"
    generate(tiny_config(*PATH), again, workers=2, progress=False)
    for p in sorted(path_dataset.rglob("frame-*.color.png")):
        assert p.read_bytes() == (again / p.relative_to(path_dataset)).read_bytes(), p


@pytest.mark.slow
def test_sensor_knobs_touch_rgb_only_and_are_deterministic(tiny_dataset, tmp_path):
    knobs = (
        "render.sensor.noise_std=0.02",
        "render.sensor.exposure_jitter_ev=0.5",
        "render.sensor.motion_blur=0.8",
        "render.sensor.motion_blur_samples=3",
    )
    a, b = tmp_path / "a", tmp_path / "b"
    generate(tiny_config(*knobs), a, progress=False)
    generate(tiny_config(*knobs), b, workers=2, progress=False)
    for p in sorted(a.rglob("frame-*")):
        assert p.read_bytes() == (b / p.relative_to(a)).read_bytes(), p
        if p.name.endswith("meta.json"):  # the same, but for the RGB file's record
            ma, mt = files.read_json(p), files.read_json(tiny_dataset / p.relative_to(a))
            assert ma["files"].pop("color.png") != mt["files"].pop("color.png") and ma == mt, p
        elif not p.name.endswith("color.png"):
            assert p.read_bytes() == (tiny_dataset / p.relative_to(a)).read_bytes(), p
    x = files.read_png(frame_path(a, "train", "seq-00", 2, "color.png"), 3, np.uint8).astype(int)
    y = files.read_png(frame_path(tiny_dataset, "train", "seq-00", 2, "color.png"), 3, np.uint8).astype(int)
    assert np.abs(x - y).mean() > 2


def test_motion_blur_of_a_still_camera_changes_nothing_and_blurs_a_moving_one():
    lut = np.arange(256, dtype=np.uint8)
    assert np.array_equal(linear_to_srgb8(srgb_to_linear(lut)), lut)  # the linear round trip is exact
    cfg = tiny_config("render.sensor.motion_blur=1.0", "render.sensor.motion_blur_samples=4")
    scene, K, plans = plan(cfg)
    sp = plans[0]
    with FrameRenderer(scene, K, cfg) as fr:
        still = SequencePlan(
            sp.split, sp.name, np.repeat(sp.poses[2:3], 3, 0), sp.timestamps[:3], sp.time_of_day, 0, [], sp.lighting
        )
        fr.use_sequence(still)
        sharp = fr.rgb.render(still.poses[1], float(still.timestamps[1]), 1, 0)
        assert np.array_equal(fr.render_rgb(still, 1), sharp)
        subs = shutter_samples(sp, 2, 1.0, 4)
        assert len(subs) == 4 and not np.allclose(subs[0][0], subs[-1][0])
        np.testing.assert_allclose(np.mean([T[:3, 3] for T, _ in subs], 0), sp.poses[2][:3, 3], atol=0.02)
        blurred = fr.render_rgb(sp, 2).astype(float)
        plain = fr.rgb.render(sp.poses[2], float(sp.timestamps[2]), 1, 0).astype(float)
        grad = lambda im: np.abs(np.diff(im, axis=1)).mean()  # noqa: E731
        assert grad(blurred) < grad(plain)


def test_bad_render_config_named():
    for bad, field in (
        ("render.path.spp=0", "render.path.spp"),
        ("render.mitsuba_variant=llvm", "render.mitsuba_variant"),
        ("render.path.lamp_dimming=[0.8,0.2]", "lamp_dimming"),
        ("render.path.sun_intensity=-1", "sun_intensity"),
        ("render.sensor.motion_blur=2", "motion_blur"),
        ("render.renderer=mitsuba", "render.renderer"),
    ):
        with pytest.raises(ConfigError, match=field):
            tiny_config(bad)
    from simscenes.renderers.mitsuba_variant import use_variant

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SIMSCENES_MITSUBA_VARIANT", "llvm_rgb")
        with pytest.raises(ValueError, match="unknown mitsuba variant 'llvm_rgb'.*SIMSCENES_MITSUBA_VARIANT"):
            use_variant("auto")
    scene, K, _ = plan(tiny_config())
    with pytest.raises(ValueError, match="square pixels"):
        PathRenderer(scene, geo.intrinsics(30, 40, 20, 16), 40, 32, tiny_config().render.path)


@pytest.mark.slow
def test_variant_fallback_and_forced_llvm_error_without_libllvm(tmp_path):
    """Without libLLVM: `auto` warns once and uses scalar_rgb (ground truth bit-equal to llvm's on
    this frame, path RGB renders); a forced llvm variant fails with a message naming libllvm19."""
    code = f"""
import sys, warnings, numpy as np
sys.path.insert(0, {str(REPO / "tests")!r})
from conftest import tiny_config
from simscenes.planning import plan
from simscenes.renderers import GroundTruthCaster, PathRenderer
with warnings.catch_warnings(record=True) as w:
    warnings.simplefilter("always")
    cfg = tiny_config("render.mitsuba_variant=" + sys.argv[1])
    scene, K, plans = plan(cfg)
    print("warnings", sum("falling back to scalar_rgb" in str(x.message) for x in w))
g = GroundTruthCaster(scene, sys.argv[1]).cast(K, plans[0].poses[1], 32, 40)
img = PathRenderer(scene, K, 40, 32, cfg.render.path, sys.argv[1]).render(plans[0].poses[1], 0.0, 2, 1)
np.save(sys.argv[2], g.depth)
print("variant", GroundTruthCaster(scene).variant, "rgb", float(img.mean()) > 0)
"""
    script = tmp_path / "fallback.py"
    script.write_text(code)
    env = dict(os.environ, DRJIT_LIBLLVM_PATH="/nonexistent/libLLVM.so")
    env.pop("SIMSCENES_MITSUBA_VARIANT", None)

    def run(variant, out):
        return subprocess.run(
            [sys.executable, str(script), variant, str(out)], env=env, capture_output=True, text=True, timeout=300
        )

    r = run("auto", tmp_path / "s.npy")
    assert r.returncode == 0, r.stderr
    assert "warnings 1" in r.stdout and "variant scalar_rgb rgb True" in r.stdout
    scene, K, plans = plan(tiny_config())
    ref = GroundTruthCaster(scene).cast(K, plans[0].poses[1], 32, 40).depth
    np.testing.assert_allclose(np.load(tmp_path / "s.npy"), ref, atol=1e-5)
    r = run("llvm_ad_rgb", tmp_path / "x.npy")
    assert r.returncode != 0 and "libllvm19" in r.stderr


def test_failed_path_render_leaves_no_partial_frame_and_resumes(path_dataset, tmp_path, monkeypatch):
    calls = {"n": 0}
    real = PathRenderer.render

    def flaky(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 5:
            raise RuntimeError("simulated crash in the path tracer")
        return real(self, *a, **k)

    out = tmp_path / "cut"
    monkeypatch.setattr(PathRenderer, "render", flaky)
    with pytest.raises(RuntimeError, match="simulated"):
        generate(tiny_config(*PATH), out, progress=False)
    assert frame_path(out, "train", "seq-00", 3, "meta.json").is_file()
    assert not any(frame_path(out, "train", "seq-00", 4, k).exists() for k in ("color.png", "depth.exr", "meta.json"))
    assert not list(out.rglob(".*.tmp*"))
    monkeypatch.setattr(PathRenderer, "render", real)
    generate(tiny_config(*PATH), out, progress=False)
    for p in sorted(path_dataset.rglob("frame-*")):
        assert p.read_bytes() == (out / p.relative_to(path_dataset)).read_bytes(), p


def test_a_new_frame_reuses_the_compiled_kernels():
    """Per frame only parameters change (pose, occluder vertices, lights): every JIT kernel of the
    second frame is a cache hit, so nothing is reloaded or re-traced."""
    import drjit as dr
    from conftest import occluded_config

    cfg = occluded_config()
    scene, K, plans = plan(cfg)
    sp = next(p for p in plans if p.occluders)
    pr = PathRenderer(scene, K, cfg.camera.width, cfg.camera.height, cfg.render.path)
    pr.set_dynamic(sp.occluders)
    pr.render(sp.poses[0], float(sp.timestamps[0]), 4, 0)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()  # clear
        pr.set_lighting(SequenceLighting(0.8, 0.3))
        pr.render(sp.poses[3], float(sp.timestamps[3]), 4, 9)
        jit = [k for k in dr.kernel_history() if k.get("type") == dr.KernelType.JIT]
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert jit and all(k.get("cache_hit") for k in jit)
