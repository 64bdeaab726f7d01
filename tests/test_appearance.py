"""Config version 2's appearance: surfaces without a hidden lattice, clutter as labelled objects,
knobs that change only what they name, and the distinctiveness figure against known truth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.ndimage import maximum_filter

from simscenes.config import load_config
from simscenes.errors import ConfigError
from simscenes.io import distinctiveness as dd
from simscenes.io.formats import load_dataset
from simscenes.scenegen import build_scene
from simscenes.scenegen.surfaces import surface

PPM = 32.0


def _secondary_peak(img: np.ndarray, exclude_px: int) -> float:
    """The highest local maximum of the grey image's normalised autocorrelation outside a radius
    around zero lag (1: an exact period; a grain that only decays slowly has none there)."""
    g = img.astype(np.float64).mean(-1)
    g -= g.mean()
    f = np.fft.fft2(g, s=(2 * g.shape[0], 2 * g.shape[1]))  # zero-padded: a linear, not circular, correlation
    ac = np.real(np.fft.ifft2(np.abs(f) ** 2))
    n = np.fft.ifft2(np.abs(np.fft.fft2(np.ones_like(g), s=ac.shape)) ** 2).real  # overlap counts per lag
    ac = ac / np.maximum(n, 1) / (g.var() + 1e-12)
    h, w = g.shape
    lags = np.stack(np.meshgrid(np.fft.fftfreq(2 * h) * 2 * h, np.fft.fftfreq(2 * w) * 2 * w, indexing="ij"), -1)
    r = np.linalg.norm(lags, axis=-1)
    valid = (r > exclude_px) & (np.abs(lags[..., 0]) < h / 2) & (np.abs(lags[..., 1]) < w / 2)
    peak = ac == maximum_filter(ac, size=5, mode="wrap")
    return float(ac[valid & peak].max(initial=0.0))


@pytest.mark.parametrize("kind", ["tiles", "bricks", "wood", "plaster", "noise"])
def test_a_unique_surface_has_no_period_and_a_tiled_one_has_its_own(kind):
    """repetition 0: no secondary autocorrelation peak above 0.5 beyond 0.3 m (version 1's tiles,
    a 5-tile lattice, and any exact tiling reach 0.9 and more); repetition 1: the lattice's peak."""
    exclude = int(0.3 * PPM)
    unique = surface(np.random.default_rng(3), kind, 256, 256, PPM, 0.0)
    assert _secondary_peak(unique, exclude) < 0.5, kind
    tiled = surface(np.random.default_rng(3), kind, 256, 256, PPM, 1.0)
    assert _secondary_peak(tiled, exclude) > 0.8, kind


def test_version_1_keeps_its_digest_and_version_2_fills_its_appearance():
    v1 = load_config("indoor-v1")
    assert v1.version == 1 and v1.scene.appearance is None
    assert v1.digest() == load_config("indoor-v1", ["version=1"]).digest()
    v2 = load_config("indoor")
    assert v2.version == 2 and v2.scene.appearance.repetition == 0.0
    assert v2.digest() != load_config("indoor", ["scene.appearance.clutter=0"]).digest()
    with pytest.raises(ConfigError, match="scene.appearance needs version: 2"):
        load_config("indoor-v1", ["scene.appearance.clutter=2"])


SMALL = ["scene.textures.px_per_m=32", "scene.textures.max_size=256"]  # quicker to build, the same objects


def _rooms(*sets):
    return build_scene(load_config("indoor", ["seed=11", *SMALL, *sets]))


def test_appearance_knobs_change_only_what_they_name():
    base = _rooms()
    names = [m.name for m in base.static]
    assert any(n.endswith("_picture") for n in names) and any("_door" in n for n in names)
    assert base.objects  # every piece and object is labelled (object.png)
    geometry = {m.name: m.vertices for m in base.static}
    for sets in (["scene.appearance.repetition=1"], ["scene.appearance.textureless=1"]):
        other = _rooms(*sets)
        assert [m.name for m in other.static] == names
        assert all(np.array_equal(m.vertices, geometry[m.name]) for m in other.static)
        assert other.obstacles == base.obstacles
    plain = _rooms("scene.appearance.textureless=1")
    flat = [m for m in plain.static if "wall" in m.name]
    assert all(np.ptp(m.texture.reshape(-1, 3).astype(int), axis=0).max() < 40 for m in flat)
    assert any(np.ptp(m.texture.reshape(-1, 3).astype(int), axis=0).max() > 60 for m in base.static if "wall" in m.name)


def test_more_clutter_adds_objects_and_keeps_the_others():
    one, three = _rooms("scene.appearance.clutter=1"), _rooms("scene.appearance.clutter=3")
    none = _rooms("scene.appearance.clutter=0")
    small = lambda s: {m.name: m for m in s.static if "_clutter" in m.name}  # noqa: E731
    assert not small(none) and len(small(three)) > len(small(one)) > 0
    for name, m in small(one).items():
        assert name in small(three)
        assert np.array_equal(m.vertices, small(three)[name].vertices)
        assert np.array_equal(m.texture, small(three)[name].texture)


def test_the_raster_lights_of_version_2_vary_in_colour_and_place():
    lights = [
        lt
        for s in (1, 2, 3)
        for lt in build_scene(load_config("indoor", [f"seed={s}", *SMALL])).lights
        if lt.kind == "point"
    ]
    assert len({lt.color for lt in lights}) > 1 and len({lt.position for lt in lights}) == len(lights)
    plain = build_scene(load_config("indoor", ["seed=1", *SMALL, "scene.appearance.light_variety=0"]))
    assert {lt.color for lt in plain.lights if lt.kind == "point"} == {(1.0, 1.0, 1.0)}


def _frames(rng, n=9, shift_m=0.0):
    """n frames of one textured plane z = 2 seen head-on: frame k is frame 0 moved 4k pixels
    right; ``shift_m`` moves frame 4's coordinates (a wrong map: both pairs, (0, 4) and (4, 8), wrong)."""
    H, W = 120, 160
    big = (rng.random((H // 4, (W + 4 * n) // 4)) * 255).astype(np.uint8)

    tex = cv2.resize(big, (W + 4 * n, H), interpolation=cv2.INTER_CUBIC)
    out = {}
    for k in range(n):
        x = np.arange(W)[None, :] + 4 * k + np.zeros((H, 1))
        y = np.arange(H)[:, None] + np.zeros((1, W))
        coords = np.stack([x * 0.01 + (shift_m if k == 4 else 0.0), y * 0.01, np.full((H, W), 2.0)], -1)
        rgb = np.repeat(tex[:, 4 * k : 4 * k + W, None], 3, axis=2)
        out[k] = (np.ascontiguousarray(rgb), np.full((H, W), 2.0, np.float32), coords.astype(np.float32))
    return out


def test_the_distinctiveness_figure_counts_wrong_places_exactly():
    frames = _frames(np.random.default_rng(0))
    poses = {"seq": np.stack([np.eye(4)] * 9)}
    right = dd.measure(lambda q, i: frames[i], poses, limit=4)
    assert right is not None and right["wrong_ratio_matches"] < 0.02 and right["wrong_nearest"] < 0.05
    moved = _frames(np.random.default_rng(0), shift_m=5.0)  # frame 4's points 5 m off: no correspondent
    wrong = dd.measure(lambda q, i: moved[i], poses, limit=4)
    assert wrong["wrong_ratio_matches"] > 0.98 and wrong["wrong_without_correspondent"] == 1.0
    assert wrong["wrong_nearest"] is None and "no keypoint with a correspondent" in dd.describe(wrong)
    flat = {k: (np.full_like(v[0], 128), v[1], v[2]) for k, v in frames.items()}
    assert dd.measure(lambda q, i: flat[i], poses, limit=4) is None  # nothing to match: no figure


def _wall(kind: str, rep: float, seed: int, step: int = 20, n: int = 9):
    """n head-on frames (160x120, 1 px = 1 texel) sliding ``step`` px along a wall of ``kind``."""
    H, W, ppm = 120, 160, 64.0
    tex = surface(np.random.default_rng(seed), kind, H, W + step * (n - 1), ppm, rep)
    out = {}
    for k in range(n):
        x = (np.arange(W)[None, :] + step * k) / ppm + np.zeros((H, 1))
        y = np.arange(H)[:, None] / ppm + np.zeros((1, W))
        coords = np.stack([x, y, np.full((H, W), 2.0)], -1).astype(np.float32)
        out[k] = (np.ascontiguousarray(tex[:, step * k : step * k + W]), np.full((H, W), 2.0, np.float32), coords)
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_distinctiveness_improves_from_a_lattice_to_unique_surfaces(seed):
    """A brick wall at repetition 1, 0.5 and 0: wrong nearest descriptors fall (to under half),
    and so do wrong ratio matches from the lattice to unique bricks."""
    poses = {"wall": np.stack([np.eye(4)] * 9)}
    fig = {}
    for rep in (1.0, 0.5, 0.0):
        frames = _wall("bricks", rep, seed)
        fig[rep] = dd.measure(lambda q, i, frames=frames: frames[i], poses, limit=4)
    assert fig[0.0]["wrong_nearest"] < 0.5 * fig[1.0]["wrong_nearest"], fig
    assert fig[0.5]["wrong_nearest"] < fig[1.0]["wrong_nearest"], fig
    assert fig[0.0]["wrong_ratio_matches"] < fig[1.0]["wrong_ratio_matches"], fig


def test_generate_records_the_figure_that_the_reader_measures(textured_dataset):
    """dataset.json's figure, from the frames as generate wrote them, equals the one measured
    through the reader (its coordinates back-projected by the reader's own code)."""
    ds = load_dataset(textured_dataset)
    assert ds.meta["stats"]["distinctiveness"] is not None
    assert ds.meta["stats"]["distinctiveness"] == dd.of_dataset(ds, limit=dd.GENERATION_PAIRS)


def test_a_group_drawn_as_one_mesh_gives_the_pixels_of_its_meshes_drawn_one_by_one():
    """The raster backend packs a room's clutter into one mesh and atlas; the frames stay those
    of the meshes drawn one by one (the golden frames' RGB tolerances)."""
    import dataclasses

    from simscenes import golden
    from simscenes.planning import plan
    from simscenes.renderers import RasterRenderer

    cfg = load_config("indoor", ["seed=4", "camera.width=160", "camera.height=120", "trajectory.train.sequences=2",
                                 "trajectory.train.frames=40", "trajectory.test.frames=4"])  # fmt: skip
    scene, K, plans = plan(cfg)
    assert sum(m.group is not None for m in scene.static) > 10
    apart = dataclasses.replace(scene, static=[dataclasses.replace(m, group=None) for m in scene.static])
    poses = np.concatenate([p.poses for p in plans])[::10]
    got = {}
    for name, sc in (("one", scene), ("apart", apart)):
        rr = RasterRenderer(sc, K, 160, 120)
        try:
            got[name] = np.stack([rr.render(T) for T in poses])
        finally:
            rr.close()
    assert golden.rgb_differences(got["one"], got["apart"], "raster") == []
    assert np.abs(got["one"].astype(int) - got["apart"].astype(int)).mean() < 0.5
