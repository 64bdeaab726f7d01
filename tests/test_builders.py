"""Procedural builders: multi-room doors, texture styles, trajectory clearance and coverage."""

import numpy as np
import pytest
from conftest import tiny_config

from simscenes import geometry as geo
from simscenes.config import TextureConfig
from simscenes.renderers import GroundTruthCaster
from simscenes.scene import NO_SURFACE
from simscenes.scenegen import build_scene
from simscenes.scenegen.indoor import WALL_GAP
from simscenes.scenegen.primitives import mesh_from_quads, quad
from simscenes.trajectory import make_sequences


def test_rooms_are_joined_by_doors_you_can_see_through():
    cfg = tiny_config("scene.indoor.rooms=2", "scene.indoor.furniture_per_room=0")
    scene = build_scene(cfg)
    a, b = scene.regions
    assert b.x0 - a.x1 == pytest.approx(WALL_GAP)
    door = [m for m in scene.static if m.name == "door0"][0]
    dy = door.vertices[:, 1]
    d0, d1 = dy.min(), dy.max()
    eye = np.array([(a.x0 + a.x1) / 2, (d0 + d1) / 2, 1.0])
    T = geo.look_at(eye, eye + [1.0, 0.0, 0.0])
    gt = GroundTruthCaster(scene).cast(geo.intrinsics(20, 20, 20, 16), T, 32, 40)
    centre = gt.coords[16, 20]
    assert centre[0] > b.x0 + 0.5  # the centre ray passes the door and hits room 1's far wall
    assert (gt.instance != NO_SURFACE).all()


def test_texture_styles():
    plain = build_scene(tiny_config("scene.textures.style=plain"))
    for m in plain.static:
        assert (m.texture == m.texture[0, 0]).all()  # texture-less surfaces
    rich = build_scene(tiny_config("scene.textures.style=rich"))
    assert np.mean([m.texture.std() for m in rich.static]) > 10
    # repeated: a 2 m quad at 32 px/m with a 0.5 m tile -> one 64 px cell holding the 16 px tile 4 times
    tex = TextureConfig(style="repeated", px_per_m=32, repeat_tile_m=0.5)
    m = mesh_from_quads("w", [quad((0, 0, 0), (2, 0, 0), (0, 0, 2))], "bricks", np.random.default_rng(0), tex)
    assert m.texture.shape[:2] == (64, 64) and m.texture.std() > 5
    np.testing.assert_array_equal(m.texture[:, :16], m.texture[:, 16:32])
    np.testing.assert_array_equal(m.texture[:16], m.texture[48:])
    other = mesh_from_quads("v", [quad((0, 0, 0), (2, 0, 0), (0, 0, 2))], "bricks", np.random.default_rng(5), tex)
    np.testing.assert_array_equal(m.texture, other.texture)  # the same tile on every surface of a kind


def test_cameras_keep_clearance_and_tests_stay_near_training_paths():
    cfg = tiny_config()
    scene = build_scene(cfg)
    seqs = make_sequences(scene, cfg.trajectory, cfg.seed)
    for s in seqs:
        xy = s.poses[:, :2, 3]
        assert scene.is_free(xy, cfg.trajectory.min_clearance_m * 0.75).all()
        assert all(geo.is_rotation(T[:3, :3]) for T in s.poses)
    train = np.concatenate([s.poses[:, :3, 3] for s in seqs if s.split == "train"])
    for s in seqs:
        if s.split == "test":
            d = np.linalg.norm(s.poses[:, None, :3, 3] - train[None], axis=-1).min(1)
            assert d.max() < 0.5  # within the training coverage (stray 0.25 m)
    assert len({s.time_of_day for s in seqs}) == len(seqs)  # recorded at different times
