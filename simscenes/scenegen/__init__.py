"""Procedural scene builders (seeded)."""

from .. import streams
from .indoor import build_indoor
from .mesh import load_mesh_scene
from .occluders import make_occluders
from .outdoor import build_outdoor


def build_scene(cfg):
    """Build the static scene for a DatasetConfig (occluders are added separately)."""
    if cfg.scene.kind == "mesh":
        return load_mesh_scene(cfg)
    rng = streams.rng(cfg.seed, streams.SCENE)
    if cfg.scene.kind == "indoor":
        return build_indoor(cfg.scene.indoor, cfg.scene.textures, rng, cfg.scene.appearance)
    return build_outdoor(cfg.scene.outdoor, cfg.scene.textures, rng, cfg.scene.appearance)


__all__ = ["build_scene", "build_indoor", "build_outdoor", "load_mesh_scene", "make_occluders"]
