"""pytest plugin (entry point ``pytest11: simscenes``): scenes, frames and datasets with known
poses as fixtures, for users' own test suites. ``pip install simscenes`` makes it available.

Fixtures:

* ``simscenes_scene``: the tiny room (``configs/scenes/tiny.yaml`` defaults), planned once per
  session (a ``KnownScene`` for ``simscenes.render``).
* ``simscenes_frames``: four frames of it at the poses of its first training sequence, rendered
  in memory (``list[Frame]``: exact depth, coordinates, instances, ``T_wc``, ``K``).
* ``simscenes_dataset``: a factory, ``simscenes_dataset(config=None, **overrides)`` -> path of a
  generated dataset (``config``: a YAML path or ``DatasetConfig``, default the tiny room;
  overrides as in ``--set``, with ``__`` for dots: ``camera__width=80``). Datasets are written
  once into pytest's cache directory, keyed by the config digest and the simscenes source, and
  reused by later runs (``pytest --cache-clear`` drops them; without the cache plugin, by this session only).

Options: ``--simscenes-renderer raster|path`` (the RGB backend of every fixture; per test:
``@pytest.mark.simscenes_renderer("path")``).
"""

from __future__ import annotations

import functools
from pathlib import Path

import pytest

TINY = {
    "name": "tiny",
    "scene": {
        "kind": "indoor",
        "indoor": {"rooms": 1, "size_min": [4.0, 3.5, 2.5], "size_max": [4.5, 4.0, 2.6], "furniture_per_room": 4},
        "textures": {"px_per_m": 32, "max_size": 256},
    },
    "camera": {"width": 40, "height": 32, "fov_y_deg": 60},
    "trajectory": {"train": {"sequences": 2, "frames": 6}, "test": {"sequences": 1, "frames": 4}, "speed_mps": 0.4},
}


def pytest_addoption(parser):
    parser.addoption("--simscenes-renderer", default="raster", help="RGB backend of the simscenes fixtures")


def pytest_configure(config):
    config.addinivalue_line("markers", "simscenes_renderer(name): RGB backend of the simscenes fixtures of a test")


def _renderer(request) -> str:
    mark = request.node.get_closest_marker("simscenes_renderer")
    return mark.args[0] if mark else request.config.getoption("--simscenes-renderer")


@functools.lru_cache(maxsize=1)
def _source_digest() -> str:
    """Digest of the installed simscenes source: a cached dataset is reused only by the same code."""
    import simscenes
    from simscenes.hashing import digest

    root = Path(simscenes.__file__).parent
    return digest({str(p.relative_to(root)): p.read_bytes().hex() for p in sorted(root.rglob("*.py"))}, 12)


@pytest.fixture(scope="session")
def simscenes_scene():
    from simscenes.in_memory import build_scene

    with build_scene(TINY) as scene:
        yield scene


@pytest.fixture
def simscenes_frames(simscenes_scene, request):
    from simscenes.in_memory import render

    poses = simscenes_scene.plans[0].poses[:4]
    return render(simscenes_scene, poses, renderer=_renderer(request))


@pytest.fixture
def simscenes_dataset(request, tmp_path_factory):
    import copy

    from simscenes.config import DatasetConfig, parse_config, read_yaml
    from simscenes.generate import generate
    from simscenes.io import files
    from simscenes.io.formats.simscenes import layout

    def make(config=None, **overrides) -> Path:
        if isinstance(config, DatasetConfig):
            data = config.model_dump(mode="json")
        else:
            data = copy.deepcopy(TINY) if config is None else read_yaml(config)
        for key, value in {**overrides, "render__renderer": _renderer(request)}.items():
            *path, leaf = key.split("__")
            node = data
            for part in path:
                node = node.setdefault(part, {})
            node[leaf] = value
        cfg = parse_config(DatasetConfig, data, f"simscenes_dataset({config or 'tiny'})")
        cache = getattr(request.config, "cache", None)  # None under -p no:cacheprovider: this session only
        where = Path(cache.mkdir("simscenes")) if cache is not None else tmp_path_factory.getbasetemp() / "simscenes"
        out = where / f"{cfg.digest()}-{_source_digest()}"
        meta = out / "dataset.json"
        if meta.is_file() and layout.is_complete(files.read_json(meta)):
            return out
        return generate(cfg, out, progress=False)  # a partly written one resumes

    return make


def pytest_report_header(config):
    return f"simscenes fixtures: renderer {config.getoption('--simscenes-renderer')}"
