"""The plug-in seams: an RGB backend or a reader is one class plus one registry entry, and the
CLI tells user errors (exit 2, one line) from bugs (traceback)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import TINY, tiny_config
from typer.testing import CliRunner

import simscenes
from simscenes.cli import app
from simscenes.errors import ConfigError, DatasetFileError, SimscenesError
from simscenes.generate import generate
from simscenes.io import files
from simscenes.io.formats import READERS, detect_format
from simscenes.io.formats.simscenes.layout import frame_path
from simscenes.renderers import registry


class FlatBackend:
    """A test backend: every pixel shows the colour of the sequence's time of day."""

    linear, spp, exposure_ev = False, 1, 0.0

    def __init__(self, size_hw):
        self.size, self.tod = size_hw, 0.0

    @classmethod
    def from_config(cls, scene, K, size_hw, cfg):
        return cls(size_hw)

    def set_dynamic(self, objects):
        self.objects = list(objects)

    def set_lighting(self, lighting):
        self.tod = lighting.time_of_day

    def render(self, T_wc, t, spp, seed):
        return np.full((*self.size, 3), int(255 * self.tod), np.uint8)

    def close(self):
        pass


def test_a_registered_backend_is_used_by_generate_and_labels_do_not_change(tiny_dataset, tmp_path, monkeypatch):
    monkeypatch.setitem(registry.RGB_BACKENDS, "flat", FlatBackend)
    out = generate(tiny_config("render.renderer=flat"), tmp_path / "flat", progress=False)
    ds = simscenes.load_dataset(out)
    for seq in ds.sequences("train"):
        tod = ds.meta["splits"]["train"][seq]["time_of_day"]
        rgb = files.read_png(frame_path(out, "train", seq, 1, "color.png"), 3, np.uint8)
        assert (rgb == int(255 * tod)).all()
    for kind in ("depth.exr", "instance.png", "pose.txt"):
        a = frame_path(tiny_dataset, "test", "seq-00", 2, kind).read_bytes()
        assert a == frame_path(out, "test", "seq-00", 2, kind).read_bytes(), kind


def test_an_unregistered_renderer_is_a_config_error_naming_the_choices():
    with pytest.raises(ConfigError, match=r"render\.renderer.*unknown renderer 'flat'.*\['path', 'raster'\]"):
        tiny_config("render.renderer=flat")


def test_format_detection_follows_the_registry(tmp_path, tiny_dataset):
    assert detect_format(tiny_dataset) == "simscenes"
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetFileError) as err:
        detect_format(tmp_path / "empty")
    for name, reader in READERS.items():
        assert f"{name}: {reader.signature}" in str(err.value)
    (tmp_path / "seven").mkdir()
    (tmp_path / "seven" / "TrainSplit.txt").write_text("sequence1\n")
    assert detect_format(tmp_path / "seven") == "7scenes"


def test_cli_user_errors_exit_2_in_one_line_and_bugs_keep_their_traceback(tmp_path, monkeypatch):
    r = CliRunner().invoke(app, ["info", str(tmp_path / "nowhere")])
    assert r.exit_code == 2 and "error: dataset folder not found" in r.output and "Traceback" not in r.output
    r = CliRunner().invoke(app, ["info", str(tmp_path), "--labels", "everything"])
    assert r.exit_code == 2 and "observed" in r.output and "static_map" in r.output  # typer lists the choices

    def bug(*a, **k):
        raise KeyError("a bug, not a user error")

    monkeypatch.setattr("simscenes.generate.generate", bug)
    r = CliRunner().invoke(app, ["generate", str(TINY), "--out", str(tmp_path / "x")])
    assert r.exit_code == 1 and isinstance(r.exception, KeyError)


def test_every_user_error_class_derives_from_the_one_base():
    import simscenes.errors as errors

    classes = [c for c in vars(errors).values() if isinstance(c, type) and issubclass(c, Exception)]
    assert len(classes) >= 10 and all(issubclass(c, SimscenesError) for c in classes)
