"""Planning a dataset: scene, K, and every sequence with its occluders and lighting.

Planning runs in the driver and is deterministic in ``cfg.seed``; rendering (any engine, any
worker count) only reads the plans, so the same config gives the same frames everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import geometry as geo
from . import streams
from .config import DatasetConfig
from .renderers.lighting import SequenceLighting, draw_lighting
from .scene import Scene
from .scenegen import build_scene, make_occluders
from .trajectory import given_sequences, make_sequences


def camera_K(cfg: DatasetConfig) -> np.ndarray:
    """The (3, 3) intrinsics of the dataset camera (pixel centres at j + 0.5, i + 0.5)."""
    c = cfg.camera
    if c.fx is not None:
        return geo.intrinsics(c.fx, c.fy, c.cx, c.cy)
    return geo.intrinsics_from_fov(c.width, c.height, c.fov_y_deg)


@dataclass
class SequencePlan:
    """One sequence as planned: camera path, timestamps, its occluders and lighting."""

    split: str
    name: str
    poses: np.ndarray  # (N, 4, 4) T_wc
    timestamps: np.ndarray  # (N,) seconds
    time_of_day: float
    source_plan: int
    occluders: list
    lighting: SequenceLighting


def plan(cfg: DatasetConfig) -> tuple[Scene, np.ndarray, list[SequencePlan]]:
    """Scene, K and every sequence (with its occluders), deterministic in cfg.seed."""
    from .renderers import GroundTruthCaster

    scene = build_scene(cfg)
    K = camera_K(cfg)
    caster = GroundTruthCaster(scene, cfg.render.mitsuba_variant)
    tcfg = cfg.trajectory
    h, w = 12, 16
    K_low = geo.scale_intrinsics(K, w / cfg.camera.width, h / cfg.camera.height)

    def view_ok(poses):
        for T in poses:
            d = caster.cast(K_low, T, h, w, with_dynamic=False).depth
            if np.mean((d > 0) & (d < tcfg.min_view_depth_m)) > 0.1:
                return False
        return True

    if tcfg.from_ is not None:
        seqs = given_sequences(scene, tcfg, cfg.seed)
    else:
        seqs = make_sequences(scene, tcfg, cfg.seed, view_check=view_ok)
    occ_splits = {"train": ("train",), "test": ("test",), "both": ("train", "test")}[cfg.occluders.splits]
    plans = []
    for i, s in enumerate(seqs):
        occ = []
        if s.split in occ_splits and cfg.occluders.count > 0:
            rng = streams.rng(cfg.seed, streams.OCCLUDERS, i)
            ocfg = cfg.occluders if s.split == "test" else cfg.occluders.model_copy(update={"coverage_target": None})
            occ = make_occluders(
                scene,
                s.poses,
                s.timestamps,
                K,
                (cfg.camera.height, cfg.camera.width),
                ocfg,
                cfg.scene.textures,
                rng,
                caster,
            )
        light = draw_lighting(s.time_of_day, cfg.render, streams.rng(cfg.seed, streams.LIGHTING, i))
        plans.append(SequencePlan(s.split, s.name, s.poses, s.timestamps, s.time_of_day, s.source_plan, occ, light))
    return scene, K, plans
