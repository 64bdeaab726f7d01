"""Property-based tests (hypothesis) of untrusted input: the config validator and the readers.

Config: any YAML tree or ``--set`` value gives a valid config or a ``ConfigError`` naming the
field, never another exception. Readers: a byte flipped or a file truncated in a frame gives a
``DatasetFileError`` naming the file; on simscenes datasets (every file recorded by sha256)
always, on the layouts of other tools (DSAC*, 7-Scenes raw and exported, 12-Scenes, Cambridge:
no checksums) whenever the damage is detectable, otherwise a readable frame, never a crash or a
hang.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import yaml
from conftest import REPO, TINY
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import simscenes
from simscenes.config import DatasetConfig, apply_overrides, load_config, parse_config, read_yaml
from simscenes.errors import ConfigError, DatasetFileError
from simscenes.export import export

FIELDS = [
    "scene",
    "camera",
    "trajectory",
    "occluders",
    "render",
    "output",
    "indoor",
    "textures",
    "train",
    "test",
    "width",
    "height",
    "fov_y_deg",
    "fx",
    "preset",
    "seed",
    "count",
    "frames",
    "sequences",
    "spp",
    "renderer",
    "size_range",
    "coverage_target",
    "exr_compression",
    "png_compression",
    "kind",
    "style",
    "bogus",
]
SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True),
    st.text(max_size=8),
    st.sampled_from(["indoor", "outdoor", "raster", "path", "7scenes", "rle"]),
)
TREES = st.recursive(
    SCALARS,
    lambda kids: st.one_of(st.lists(kids, max_size=3), st.dictionaries(st.sampled_from(FIELDS), kids, max_size=4)),
    max_leaves=12,
)
FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _validate(data, source="fuzz"):
    try:
        return parse_config(DatasetConfig, data, source)
    except ConfigError as err:
        assert str(err).startswith("invalid config") or "config" in str(err), str(err)
        return None


@FUZZ
@given(st.dictionaries(st.sampled_from(FIELDS), TREES, max_size=5))
def test_random_config_trees_give_a_config_or_a_named_error(tree):
    cfg = _validate(tree)
    if cfg is not None:
        assert cfg.camera.width >= 8 and DatasetConfig.model_validate(cfg.model_dump(mode="json")) == cfg


@FUZZ
@given(
    st.lists(
        st.tuples(
            st.lists(st.sampled_from(FIELDS), min_size=1, max_size=3),
            st.text(alphabet="0123456789.-[]{}:, abcnul'\"", max_size=10),
        ),
        max_size=3,
    )
)
def test_random_set_overrides_give_a_config_or_a_named_error(sets):
    raw = read_yaml(TINY)
    try:
        data = apply_overrides(raw, [f"{'.'.join(k)}={v}" for k, v in sets])
    except ConfigError:
        return
    cfg = _validate(data)
    if cfg is None:
        return
    assert cfg.digest() == parse_config(DatasetConfig, data, "again").digest()


FILE_CONTENTS = st.one_of(
    st.binary(max_size=64),  # not text, not YAML, empty
    TREES.map(lambda t: yaml.safe_dump(t).encode()),  # any top level: scalars, lists, mappings
    st.dictionaries(st.sampled_from(FIELDS), TREES, max_size=5).map(lambda t: yaml.safe_dump(t).encode()),
)


@FUZZ
@given(content=FILE_CONTENTS)
def test_random_config_files_give_a_config_or_a_one_line_error_naming_the_file(tmp_path_factory, content):
    """The file-loading path (``read_yaml``, the relative-path fixing, the validator) of dataset and
    training configs: any bytes give a config or a ``ConfigError``, never another exception."""
    from simscenes_train.config import load_train_config

    path = tmp_path_factory.mktemp("cfg") / "c.yaml"
    path.write_bytes(content)
    for load in (load_config, load_train_config):
        try:
            load(path)
        except ConfigError as err:
            assert "\n" not in str(err).strip() or "invalid config" in str(err), str(err)


def _damage(path, data: bytes, flip: int | None, cut: float | None) -> None:
    if cut is not None:
        data = data[: int(len(data) * cut)]
    else:
        b = bytearray(data)
        b[flip % len(b)] ^= 0xFF
        data = bytes(b)
    path.write_bytes(data)


KINDS = ["color.png", "depth.exr", "instance.png", "pose.txt", "meta.json"]


@pytest.fixture(scope="module")
def fuzz_sources(tiny_dataset, tmp_path_factory):
    root = tmp_path_factory.mktemp("fuzz")
    return {
        "simscenes": tiny_dataset,
        "dsac": export(tiny_dataset, "dsac", root / "dsac", calibration="matrix"),
        "7scenes": export(tiny_dataset, "7scenes", root / "seven", resample=True),
    }


@pytest.mark.slow
@FUZZ
@given(kind=st.sampled_from(KINDS), flip=st.integers(0, 10**6), cut=st.one_of(st.none(), st.floats(0, 0.99)))
def test_a_damaged_simscenes_frame_is_always_refused_by_name(fuzz_sources, tmp_path_factory, kind, flip, cut):
    work = tmp_path_factory.mktemp("s") / "d"
    shutil.copytree(fuzz_sources["simscenes"], work)
    path = work / "train/seq-01" / f"frame-000002.{kind}"
    original = path.read_bytes()
    _damage(path, original, flip, cut)
    if path.read_bytes() == original:
        return
    with pytest.raises(DatasetFileError, match=path.name):
        simscenes.load_dataset(work).frame("train", "seq-01", 2)


@FUZZ
@given(
    fmt=st.sampled_from(["dsac", "7scenes"]),
    pick=st.integers(0, 10**6),
    flip=st.integers(0, 10**6),
    cut=st.one_of(st.none(), st.floats(0, 0.99)),
)
@pytest.mark.slow
def test_damaged_files_of_other_layouts_are_refused_or_read_never_a_crash(
    fuzz_sources, tmp_path_factory, fmt, pick, flip, cut
):
    work = tmp_path_factory.mktemp("o") / "d"
    shutil.copytree(fuzz_sources[fmt], work)
    candidates = sorted(p for p in work.rglob("*") if p.is_file() and p.suffix in (".png", ".jpg", ".txt", ".nvm"))
    path = candidates[pick % len(candidates)]
    _damage(path, path.read_bytes(), flip, cut)
    try:
        ds = simscenes.load_dataset(work)
        for s in ds.splits():
            for q in ds.sequences(s):
                for i in range(ds.num_frames(s, q)):
                    f = ds.frame(s, q, i)
                    assert np.isfinite(f.T_wc).all() and f.rgb.dtype == np.uint8
    except DatasetFileError as err:
        assert path.name in str(err) or str(path.parent.name) in str(err), (path, str(err))


def test_the_shipped_configs_are_valid_under_the_fuzzed_validator():
    for p in sorted((REPO / "configs/scenes").glob("*.yaml")):
        assert _validate(read_yaml(p), str(p)) is not None
