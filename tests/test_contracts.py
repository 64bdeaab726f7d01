"""Contract tests over every registry (mitsuba 3's variant fixtures): a plug-in is tested the moment
it is registered, and a registered plug-in without a case here fails the suite.

- every RGB backend renders the same labels (they come from the one caster) and an image;
- every dataset reader yields frames that keep the label conventions;
- every pose estimator recovers a known pose from exact correspondences;
- every sparsity mode yields a mask of the size it promises;
- every loss term is zero at the truth, grows off it, and has its weight in ``losses:``.
(Engines: ``test_engines.py``; methods: ``test_methods.py`` and the sweep tests.)
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import REPO, tiny_config
from test_formats import write_7scenes, write_12scenes, write_cambridge

import simscenes
from simscenes import geometry as geo
from simscenes.generate import generate
from simscenes.io.formats import READERS
from simscenes.io.sparsity import MODES
from simscenes.renderers.registry import RGB_BACKENDS
from simscenes_train import losses as L
from simscenes_train.config import LossConfig
from simscenes_train.data import FrameSource, collate
from simscenes_train.estimators import ESTIMATORS
from simscenes_train.terms import TERMS, Maps, Poses


# ----------------------------------------------------------------------------- RGB backends
@pytest.mark.parametrize("name", sorted(RGB_BACKENDS))
def test_every_rgb_backend_renders_the_same_labels(name, simscenes_scene):
    T = simscenes_scene.plans[0].poses[:2]
    ref = simscenes.render(simscenes_scene, T, renderer="raster")
    got = simscenes.render(simscenes_scene, T, renderer=name)
    for a, b in zip(ref, got):
        for label in ("depth", "coords", "instance", "label_mask"):
            np.testing.assert_array_equal(getattr(a, label), getattr(b, label), err_msg=f"{name}: {label}")
        assert b.rgb.shape == a.rgb.shape and b.rgb.dtype == np.uint8 and b.rgb.std() > 5  # an image, not a blank


# ----------------------------------------------------------------------------- readers
def _reader_dataset(fmt: str, tiny_dataset, tmp_path):
    from simscenes.export import export

    if fmt == "simscenes":
        return tiny_dataset
    root = tmp_path / fmt
    {
        "7scenes": write_7scenes,
        "12scenes": write_12scenes,
        "cambridge": write_cambridge,
        "colmap": lambda r: export(tiny_dataset, "colmap", r),
    }.get(fmt, lambda r: export(tiny_dataset, "dsac", r, calibration="matrix"))(root)
    return root


@pytest.mark.parametrize("fmt", list(READERS))
def test_every_reader_yields_frames_that_keep_the_label_conventions(fmt, tiny_dataset, tmp_path):
    """Camera-to-world rigid poses, a pinhole K; every label's world point lies in front of the
    camera at z = its depth, and projects into its pixel (within half a pixel of the centre)."""
    assert {"simscenes", "7scenes", "12scenes", "cambridge", "dsac", "colmap"} >= set(READERS), (
        "a reader without a case"
    )
    ds = simscenes.load_dataset(_reader_dataset(fmt, tiny_dataset, tmp_path))
    assert ds.format == fmt
    seen = 0
    for s in ds.splits():
        for q in ds.sequences(s):
            for i in range(ds.num_frames(s, q)):
                f = ds.frame(s, q, i)
                geo.check_pose(f.T_wc, 1e-6, f"{fmt} {s}/{q}/{i}")
                assert f.K[0, 0] > 0 and f.K[1, 1] > 0 and np.allclose(f.K[2], [0, 0, 1])
                v = f.label_mask
                assert (
                    np.array_equal(v, f.depth > 0) and np.isfinite(f.coords[v]).all() and np.isnan(f.coords[~v]).all()
                )
                if not v.any():
                    continue
                uv, z = geo.project(f.K, f.T_wc, f.coords[v].astype(np.float64))
                np.testing.assert_allclose(z, f.depth[v], rtol=1e-5, atol=1e-5)
                r, c = np.nonzero(v)
                assert np.abs(uv - np.stack([c + 0.5, r + 0.5], 1)).max() <= 0.5 + 1e-3, f"{fmt} {s}/{q}/{i}"
                seen += int(v.sum())
    assert seen > 0


# ----------------------------------------------------------------------------- estimators
@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_every_estimator_recovers_a_known_pose_from_exact_correspondences(name, tiny_dataset):
    src = FrameSource(tiny_dataset, "train", 32)
    s = src.load("seq-01", 3)
    T = ESTIMATORS[name](s.coords.astype(np.float64), s.depth.astype(np.float64), np.ones(s.depth.shape),
                         s.uv.astype(np.float64), s.K)  # fmt: skip
    t_err, r_err = geo.pose_errors(T, s.T_wc)
    assert t_err < 1e-4 and r_err < 1e-3, (name, t_err, r_err)


# ----------------------------------------------------------------------------- sparsity modes
SPARSITY_CASES = {  # mode -> (spec, the number of grid cells its mask must hold)
    "dense": ("dense", lambda ctx: ctx["valid"]),
    "fraction": ("fraction:0.25", lambda ctx: min(round(0.25 * ctx["cells"]), ctx["valid"])),
    "count": ("count:3", lambda ctx: 3),
    "stride": ("stride:2", lambda ctx: ctx["stride2"]),
    "keypoints": ("keypoints:fast", lambda ctx: ctx["kp_cells"]),
    "tracks": ("tracks:fast", lambda ctx: ctx["track_cells"]),
    "sfm": ("sfm", lambda ctx: ctx["sfm_cells"]),
    "sfm-exact": ("sfm-exact", lambda ctx: ctx["sfm_cells"]),
}


@pytest.fixture(scope="module")
def sparse_dataset(tmp_path_factory):
    """A small textured room at 160x120 (enough features for keypoints and SfM)."""
    sets = ["camera.width=160", "camera.height=120", "scene.textures.px_per_m=64", "scene.textures.max_size=512"]
    cfg = tiny_config(*sets, "trajectory.train.frames=10")
    return generate(cfg, tmp_path_factory.mktemp("sparse") / "ds", progress=False)


@pytest.mark.parametrize("mode", list(MODES))
def test_every_sparsity_mode_yields_a_mask_of_the_promised_size(mode, sparse_dataset):
    from simscenes.io.sparsity import sfm as sfm_mode
    from simscenes.io.sparsity.keypoints import keypoints

    assert set(SPARSITY_CASES) == set(MODES), "a sparsity mode without a contract case"
    spec, expect = SPARSITY_CASES[mode]
    stride = 8
    ds = simscenes.load_dataset(sparse_dataset, sparsity=spec, label_stride=stride)
    full = simscenes.load_dataset(sparse_dataset, label_stride=stride)
    H, W = ds.image_size
    rows, cols = geo.label_grid_indices(H, W, stride)
    grid = np.ix_(rows, cols)
    f, g = ds.frame("train", "seq-00", 4), full.frame("train", "seq-00", 4)
    valid = g.label_mask[grid]
    kp = keypoints(g.rgb, "fast")
    kp_cells = np.zeros_like(valid)
    kp_cells[
        np.clip(kp[:, 1].astype(int) // stride, 0, len(rows) - 1),
        np.clip(kp[:, 0].astype(int) // stride, 0, len(cols) - 1),
    ] = True
    ctx = {"valid": int(valid.sum()), "cells": valid.size, "kp_cells": int((kp_cells & valid).sum())}
    r2, c2 = geo.label_grid_indices(len(rows), len(cols), 2)
    ctx["stride2"] = int(valid[np.ix_(r2, c2)].sum())
    chosen = f.label_mask[grid]
    assert not (
        f.label_mask & ~np.isin(np.arange(H)[:, None], rows) | f.label_mask & ~np.isin(np.arange(W)[None], cols)
    ).any()
    if mode == "tracks":  # a subset of the keypoint cells, the keypoints seen in >= 2 training frames
        assert (chosen <= (kp_cells & valid)).all() and 0 < chosen.sum() <= ctx["kp_cells"]
        return
    if mode in ("sfm", "sfm-exact"):
        model = sfm_mode.model(ds)
        pts = model.points[model.seen[("seq-00", 4)]]
        uv, z = geo.project(g.K, g.T_wc, pts)
        ok = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 1] >= 0) & (uv[:, 0] < W) & (uv[:, 1] < H)
        cells = np.zeros_like(valid)
        cells[(uv[ok, 1] // stride).astype(int), (uv[ok, 0] // stride).astype(int)] = True
        ctx["sfm_cells"] = int(cells.sum())
        assert ctx["sfm_cells"] > 0
    assert int(chosen.sum()) == expect(ctx), (mode, int(chosen.sum()), ctx)


# ----------------------------------------------------------------------------- loss terms
def test_every_loss_term_has_its_weight_in_the_config():
    cfg = LossConfig()
    for name, term in TERMS.items():
        assert getattr(cfg, name) == term.default_weight, name
    assert set(LossConfig.model_fields) == set(TERMS) | {"relative_reduction", "pose_warmup_steps"}


@pytest.mark.parametrize("name", list(TERMS))
def test_every_loss_term_is_zero_at_the_truth_and_grows_off_it(name, tiny_dataset):
    src = FrameSource(tiny_dataset, "train", 32)
    b = collate([src.load(q, i) for q in ("seq-00", "seq-01") for i in (0, 2)])
    coords, depth = torch.nan_to_num(b["coords"]), b["depth"][:, None]
    R_gt, t_gt = b["T_wc"][:, :3, :3], b["T_wc"][:, :3, 3]
    along, across = L.pair_indices(2, 2)
    term = TERMS[name]

    def value(c, d, shift=0.0):
        if term.kind == "labels":
            s, n = term.parts(Maps(c, d, torch.ones_like(d), b["coords"], b["depth"]))
            return float(s / n)
        R, t = L.predicted_pose(c, d, torch.ones_like(d), b["uv"], b["K"])
        t = t + shift * torch.arange(len(t), dtype=t.dtype)[:, None]  # each frame off by another amount
        return float(term.value(Poses(R, t, R_gt, t_gt, along, across, "mean")))

    assert value(coords, depth) < 2e-3  # (the acos clamp's floor: ~4.5e-4 rad per rotation)
    assert value(coords + 0.1, depth * 1.1, shift=0.2) > 0.05


# ----------------------------------------------------------------------------- docs and help from registries
def _between(path, marker: str) -> str:
    text = (REPO / path).read_text()
    return text.split(f"<!-- {marker} -->")[1].split(f"<!-- /{marker} -->")[0].strip()


def test_the_docs_tables_and_the_cli_help_are_made_from_the_registries():
    from simscenes import cli
    from simscenes.bench.methods import METHODS
    from simscenes.io import sparsity
    from simscenes_train import terms

    assert _between("docs/FORMAT.md", "sparsity-table") == sparsity.table()
    assert _between("docs/ARCHITECTURE.md", "terms-table") == terms.table()
    assert cli.SPARSITY_HELP == sparsity.spec_help() and all(m.syntax in cli.SPARSITY_HELP for m in MODES.values())
    assert set(cli.METHODS) == set(METHODS)


def test_the_where_new_pieces_go_table_names_registries_that_exist_where_it_says():
    """Each "one registry entry" cell of docs/ARCHITECTURE.md's table names a registry (`NAME` in
    `path`) that is a non-empty mapping of that module, or an entry-point group that has entries."""
    import importlib
    import re
    from importlib.metadata import entry_points

    text = (REPO / "docs/ARCHITECTURE.md").read_text().split("## Where new pieces go")[1].split("\n## ")[0]
    rows = [r.split("|")[1:-1] for r in text.splitlines() if r.startswith("| ") and not r.startswith("| new piece")]
    checked = 0
    for piece, _, registry, _ in rows:
        m = re.match(r"\s*`([A-Z_]+)` in `([\w/]+)\.py`", registry)
        if m:
            module = importlib.import_module(m[2].replace("/", ".").removesuffix(".__init__"))
            reg = getattr(module, m[1])
            assert isinstance(reg, dict) and reg, f"{piece.strip()}: {m[1]} in {m[2]}.py is not a non-empty registry"
            checked += 1
        for group in re.findall(r"entry point of the group `([\w.]+)`", registry):
            assert list(entry_points(group=group)), f"{piece.strip()}: the entry-point group {group} is empty"
            checked += 1
    assert checked >= 9, f"only {checked} registries named in the table"
