import pytest
from conftest import REPO, TINY

from simscenes.config import ConfigError, load_config


def test_unknown_key_named(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("camera: {widht: 10}\n")
    with pytest.raises(ConfigError, match="camera.widht"):
        load_config(p)


@pytest.mark.parametrize(
    "override, field",
    [
        ("camera.fov_y_deg=190", "camera.fov_y_deg"),
        ("camera.fov_y_deg=0", "camera.fov_y_deg"),
        ("trajectory.train.frames=0", "trajectory.train.frames"),
        ("scene.indoor.size_min=[-1,3,3]", "size_min"),
        ("occluders.coverage_target=1.0", "coverage_target"),
        ("occluders.size_range=[2,1]", "size_range"),
        ("scene.kind=cave", "scene.kind"),
    ],
)
def test_out_of_range_values_named(override, field):
    with pytest.raises(ConfigError, match=field.replace("[", r"\[")):
        load_config(TINY, [override])


def test_set_overrides_apply_and_change_digest():
    a = load_config(TINY)
    b = load_config(TINY, ["occluders.count=3", "camera.width=64"])
    assert b.occluders.count == 3 and b.camera.width == 64
    assert a.digest() != b.digest()
    assert load_config(TINY, seed=5).seed == 5


def test_bad_files(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "missing.yaml")
    p = tmp_path / "bad.yaml"
    p.write_text("camera: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(p)
    with pytest.raises(ConfigError, match="key.path=value"):
        load_config(TINY, ["camera.width"])


def _leaves(d, prefix=()):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, prefix + (k,))
        else:
            yield prefix + (k,), v


def _get(d, path):
    for k in path:
        d = d[k]
    return d


def _same(a, b):
    return list(a) == list(b) if isinstance(a, (list, tuple)) else a == b


def test_every_shipped_config_validates_with_its_values(tmp_path):
    """Each shipped YAML validates, and every value it states is the value the config holds."""
    import yaml

    from simscenes.bench.ablate import Sweep
    from simscenes_train.config import load_train_config

    loaders = {"scenes": load_config, "train": load_train_config}
    for kind, load in loaders.items():
        paths = sorted((REPO / "configs" / kind).glob("*.yaml"))
        assert paths
        for path in paths:
            dumped = load(path).model_dump(mode="json")
            for key, value in _leaves(yaml.safe_load(path.read_text())):
                assert _same(_get(dumped, key), value), (path.name, key)
    for path in sorted((REPO / "configs/ablations").glob("*.yaml")):
        sw = Sweep(path, tmp_path / path.stem, "cpu", progress=False)
        for cell in sw.cells():
            ds_cfg, ev_cfg, train = sw.configs(cell)
            assert train["seed"] == cell.seed and ev_cfg.seed == ds_cfg.seed, (path.name, cell.name)
            if cell.method == "scr-paper":  # our network parses its training options itself
                assert sw.method(cell).cfg.seed == cell.seed
