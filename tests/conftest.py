"""Shared fixtures: tiny datasets generated once per test session."""
from __future__ import annotations

from pathlib import Path

import pytest

from simscenes.config import load_config
from simscenes.generate import generate

REPO = Path(__file__).resolve().parents[1]
TINY = REPO / "configs/scenes/tiny.yaml"


def tiny_config(*overrides, seed=None):
    return load_config(TINY, list(overrides), seed)


def occluded_config():
    return tiny_config("occluders.count=2", "occluders.splits=both", "occluders.size_range=[0.8,1.4]",
                       "occluders.coverage_target=0.2", "camera.width=80", "camera.height=64",
                       "trajectory.test.frames=6")


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny") / "ds"
    generate(tiny_config(), out, progress=False)
    return out


@pytest.fixture(scope="session")
def occluded_dataset(tmp_path_factory):
    """Tiny dataset with 2 occluders in both splits, test frames steered to 20% coverage."""
    out = tmp_path_factory.mktemp("occ") / "ds"
    cfg = occluded_config()
    generate(cfg, out, progress=False)
    return out
