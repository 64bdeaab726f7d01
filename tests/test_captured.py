"""A dataset of another format as simscenes data: ``export --format simscenes`` (checksummed,
frame for frame what the source's reader gives) and a sweep run on it (``ablate --data``)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

import simscenes
from simscenes import integrity
from simscenes.bench.ablate import Sweep
from simscenes.cli import app
from simscenes.errors import ExportError, SweepError
from simscenes.export import export


@pytest.fixture(scope="module")
def dsac96(tmp_path_factory):
    """The tiny room at the quick sweeps' 96x80, exported to the DSAC*/ACE layout (3x3 calibration):
    a dataset of another format with both splits and poses, as a user's capture would be."""
    from conftest import tiny_config

    from simscenes.generate import generate

    root = tmp_path_factory.mktemp("captured")
    generate(tiny_config("camera.width=96", "camera.height=80"), root / "ds", progress=False)
    return export(root / "ds", "dsac", root / "dsac", calibration="matrix")


def test_a_capture_in_the_simscenes_layout_is_frame_for_frame_what_its_reader_gives(dsac96, tmp_path):
    out = export(dsac96, "simscenes", tmp_path / "native")
    src, got = simscenes.load_dataset(dsac96), simscenes.load_dataset(out)
    assert got.format == "simscenes" and src.format == "dsac"
    assert got.splits() == src.splits() and np.array_equal(got.K, src.K)
    for split in src.splits():
        assert got.sequences(split) == src.sequences(split)
        for q in src.sequences(split):
            np.testing.assert_array_equal(got.poses(split, q), src.poses(split, q))
            for i in range(src.num_frames(split, q)):
                a, b = src.frame(split, q, i), got.frame(split, q, i)
                assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth, b.depth)
                np.testing.assert_allclose(b.coords, a.coords, rtol=0, atol=1e-5, equal_nan=True)
    info = json.loads((out / "dataset.json").read_text())
    assert info["imported_from"]["format"] == "dsac" and "scene_mesh" not in info
    assert integrity.verify(out, deep=True).ok
    # damage is found, and --repair refuses: nothing can render an imported capture again
    pose = next(out.glob("test/*/frame-000000.pose.txt"))
    pose.write_text(pose.read_text().replace("1", "2", 1))
    r = CliRunner().invoke(app, ["verify", str(out), "--repair"])
    assert r.exit_code == 2 and "re-renders generated datasets only" in r.output


def test_the_simscenes_layout_refuses_what_it_cannot_hold(dsac96, occluded_dataset, tmp_path):
    with pytest.raises(ExportError, match="simscenes dataset already"):
        export(occluded_dataset, "simscenes", tmp_path / "a")
    assert not (tmp_path / "a").exists() and not (tmp_path / "a.partial").exists()


@pytest.mark.sweep
def test_a_sweep_runs_on_a_capture_and_refuses_axes_that_change_the_scene(dsac96, tmp_path):
    """The quick sparsity sweep on the capture: the data imported once, the label settings applied
    to it, each cell judged on its test split; a sweep whose settings change the scene is refused
    by name before it writes anything."""
    rep = Sweep("sparsity", tmp_path / "sw", "quick", progress=False, settings=["dense", "count15"],
                variants=["full"], data=dsac96).run()  # fmt: skip
    ok = [r for r in rep["rows"] if r["status"] == "ok"]
    assert {r["setting"] for r in ok} == {"dense", "count15"} and all(np.isfinite(r["median_t_m"]) for r in ok)
    assert len(list((tmp_path / "sw" / "datasets").iterdir())) == 1  # imported once, for every cell
    imported = next((tmp_path / "sw" / "datasets").iterdir())
    assert json.loads((imported / "dataset.json").read_text())["imported_from"]["format"] == "dsac"
    with pytest.raises(SweepError, match="setting cov00.*change the generated scene"):
        Sweep("occlusion", tmp_path / "occ", "quick", progress=False, data=dsac96)
    assert not (tmp_path / "occ").exists()
    with pytest.raises(SweepError, match="different sweep"):  # the data is part of the sweep's identity
        Sweep("sparsity", tmp_path / "sw", "quick", progress=False)
