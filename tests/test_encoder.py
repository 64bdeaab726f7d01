"""Pretrained encoder and frozen-encoder training (issue 21)."""

from __future__ import annotations

import csv
import json
import shutil

import numpy as np
import pytest
import torch
from conftest import REPO

from simscenes.errors import ConfigError, TrainingError
from simscenes_train.config import load_train_config
from simscenes_train.encoder import DEFAULT_ENCODER, FeatureBuffer, frozen_params, load_encoder, regime
from simscenes_train.network import encoder_state
from simscenes_train.pretrain import Pretrainer, load_pretrain_config
from simscenes_train.trainer import Trainer, forward_losses

TINY_PRE = REPO / "configs/pretrain/tiny.yaml"
TINY = REPO / "configs/train/tiny.yaml"


@pytest.fixture(scope="module")
def encoder(tmp_path_factory):
    out = tmp_path_factory.mktemp("pretrain")
    path = Pretrainer(load_pretrain_config(TINY_PRE), out, progress=False, workers=1).run()
    return path


def _frozen(enc, *extra):
    return load_train_config(TINY, ["encoder=pretrained", f"encoder_path={enc}", "width=4", "norm=batch", *extra])


@pytest.mark.slow
def test_pretraining_resumes_exactly(tmp_path, encoder):
    cfg = load_pretrain_config(TINY_PRE)
    a = Pretrainer(cfg, tmp_path / "cut", progress=False, workers=1)
    assert a.run(stop_after=4) is None  # stopped: checkpoint at step 4, no encoder yet
    Pretrainer(cfg, tmp_path / "cut", progress=False, workers=1).run()
    rows = lambda p: [r["total"] for r in csv.DictReader(open(p / "losses.csv"))]  # noqa: E731
    np.testing.assert_allclose(
        np.array(rows(tmp_path / "cut"), float), np.array(rows(encoder.parent), float), rtol=1e-5
    )
    ref, new = load_encoder(encoder), load_encoder(tmp_path / "cut/encoder.pt")
    for k, v in ref["encoder"].items():
        torch.testing.assert_close(new["encoder"][k], v, rtol=1e-5, atol=1e-6)


def test_pretraining_lighting_is_one_gain_per_frame_and_leaves_older_encoders_as_they_were(tmp_path, encoder):
    """``lighting_gain``: each pretraining frame's pixels scaled by one gain (labels untouched);
    at 0 nothing is drawn, and the digest and the record are those of a config without the
    field (the shipped encoder's)."""
    from simscenes_train.data import IMAGE_MEAN, IMAGE_STD

    fixed = ["colour_jitter=0", "rotation_deg=0"]  # the gain is then the only difference
    base = load_pretrain_config(TINY_PRE, fixed)
    lit = load_pretrain_config(TINY_PRE, [*fixed, "lighting_gain=0.3"])
    assert "lighting_gain" not in base.record() and lit.record()["lighting_gain"] == 0.3
    assert base.digest() != lit.digest()
    a = Pretrainer(base, tmp_path / "a", progress=False, workers=1)
    b = Pretrainer(lit, tmp_path / "b", progress=False, workers=1)  # the same scenes, other augmentation
    gains = []
    for step in range(4):  # a step's first scene: its frames are chosen before any lighting draw
        (ka, xa), (kb, xb) = a.batch(step)[0], b.batch(step)[0]
        assert ka == kb
        torch.testing.assert_close(xa["coords"], xb["coords"], equal_nan=True)
        pix = lambda x: x["image"].numpy() * IMAGE_STD[None, :, None, None] + IMAGE_MEAN[None, :, None, None]  # noqa: E731
        pa, pb = pix(xa), pix(xb)
        for fa, fb in zip(pa, pb):
            g = fb.sum() / fa.sum()
            np.testing.assert_allclose(fb, g * fa, rtol=1e-4, atol=1e-4)
            gains.append(g)
    assert 0.74 <= min(gains) and max(gains) <= 1.35 and np.ptp(gains) > 0.01


def test_frozen_training_leaves_the_encoder_and_trains_the_heads(tiny_dataset, tmp_path, encoder):
    cfg = _frozen(encoder, "steps=5", "losses.pose_warmup_steps=0")
    tr = Trainer(cfg, tiny_dataset, tmp_path / "run", progress=False)
    heads0 = {k: v.clone() for k, v in tr.model.state_dict().items() if not k.startswith(("stem.", "blocks."))}
    tr.train()
    enc = load_encoder(encoder)["encoder"]
    for k, v in encoder_state(tr.model).items():
        assert torch.equal(v, enc[k]), k  # weights and BatchNorm statistics untouched
    after = tr.model.state_dict()
    assert any(not torch.equal(after[k], v) for k, v in heads0.items())


def test_adapted_blocks_train_from_the_pretrained_weights_on_features_buffered_before_them(
    tiny_dataset, tmp_path, encoder
):
    cfg = _frozen(encoder, "steps=5", "adapt_blocks=1", "losses.pose_warmup_steps=0")
    tr = Trainer(cfg, tiny_dataset, tmp_path / "run", progress=False)
    q, i = tr.source.frames()[0]
    s = FeatureBuffer._augmented(tr.source.load(q, i), cfg, q, i, 0)
    tr.model.eval()
    with torch.no_grad():
        f2 = tr.model.encode(torch.from_numpy(s.image[None]), 2)[0]
    got = torch.from_numpy(tr.batches.buffer.sample(q, i, 0).image.astype(np.float32))
    torch.testing.assert_close(got, f2, rtol=2e-3, atol=2e-3)  # the features before the last block
    tr.train()
    enc = load_encoder(encoder)["encoder"]
    after = encoder_state(tr.model)
    assert all(torch.equal(after[k], v) for k, v in enc.items() if not k.startswith("blocks.2."))
    assert any(not torch.equal(after[k], v) for k, v in enc.items() if k.startswith("blocks.2."))
    with pytest.raises(ConfigError, match="adapt_blocks applies to encoder: pretrained"):
        load_train_config(TINY, ["adapt_blocks=1"])


def test_buffered_features_are_the_encoders_output_on_the_augmented_image(tiny_dataset, tmp_path, encoder):
    cfg = _frozen(encoder, "rotation_deg=20", "colour_jitter=0.2", "buffer_augmentations=3")
    tr = Trainer(cfg, tiny_dataset, tmp_path / "run", progress=False)
    buf = tr.batches.buffer
    assert isinstance(buf, FeatureBuffer) and len(buf.entries) == 3 * len(tr.source.frames())
    tr.model.eval()
    for q, i, k in [("seq-00", 0, 0), ("seq-01", 4, 2)]:
        s = FeatureBuffer._augmented(tr.source.load(q, i), cfg, q, i, k)
        with torch.no_grad():
            f = tr.model.encode(torch.from_numpy(s.image[None]))[0]
        got = torch.from_numpy(buf.sample(q, i, k).image.astype(np.float32))
        torch.testing.assert_close(got, f, rtol=2e-3, atol=2e-3)  # stored as float16
        np.testing.assert_array_equal(buf.sample(q, i, k).depth, s.depth)  # labels moved with the image


def test_the_buffer_keeps_cell_labels_not_the_full_resolution_ones(tiny_dataset, tmp_path, encoder):
    cfg = _frozen(encoder, "augment_labels=exact", "rotation_deg=20", "buffer_augmentations=2")
    tr = Trainer(cfg, tiny_dataset, tmp_path / "run", progress=False)
    buf = tr.batches.buffer
    q, i = tr.source.frames()[3]
    s = FeatureBuffer._augmented(tr.source.load(q, i), cfg, q, i, 1)
    assert s.full is not None  # exact augmentation reads every pixel's label ...
    got = buf.sample(q, i, 1)
    np.testing.assert_array_equal(got.coords, s.coords)  # ... into the cells' labels, which the buffer keeps
    np.testing.assert_array_equal(got.depth, s.depth)
    cells = sum(e.image.nbytes + e.coords.nbytes + e.depth.nbytes + e.uv.nbytes for e in buf.entries.values())
    assert buf.nbytes() == cells  # no full-resolution labels held beside the features and cell labels


def test_the_pose_and_constraint_terms_send_gradients_into_the_heads(tiny_dataset, tmp_path, encoder):
    cfg = _frozen(encoder, "losses.l3d=0", "losses.ld=0", "losses.pose_warmup_steps=0")
    tr = Trainer(cfg, tiny_dataset, tmp_path / "run", progress=False)
    b = tr.batch(0)
    assert "features" in b and "image" not in b
    for term in ("pose", "along", "across"):
        only = cfg.model_copy(
            update={"losses": cfg.losses.model_copy(update={t: 0.0 for t in ("pose", "along", "across") if t != term})}
        )
        tr.opt.zero_grad(set_to_none=True)
        objective, terms = forward_losses(tr.model, b, only, tr.mean_t, tr.pairs, 1.0)
        objective.backward()
        for head in ("coords", "depth", "weights"):
            g = getattr(tr.model, head).body[0][0].weight.grad
            assert g is not None and g.abs().sum() > 0, (term, head)
        assert all(p.grad is None for p in frozen_params(tr.model))


def test_encoder_files_are_checked(tiny_dataset, tmp_path, encoder):
    with pytest.raises(TrainingError, match="no encoder file"):
        load_encoder(tmp_path / "none.pt")
    bad = tmp_path / "enc.pt"
    shutil.copy(encoder, bad)
    shutil.copy(encoder.with_suffix(".json"), bad.with_suffix(".json"))
    with open(bad, "ab") as f:
        f.write(b"\0")
    with pytest.raises(TrainingError, match="does not match its record"):
        load_encoder(bad)
    with pytest.raises(TrainingError, match="has width 4 and norm batch"):
        Trainer(
            load_train_config(TINY, ["encoder=pretrained", f"encoder_path={encoder}"]), tiny_dataset, tmp_path / "r"
        )
    assert _frozen(encoder).digest() != load_train_config(TINY, ["width=4", "norm=batch"]).digest()


def test_the_shipped_encoder_matches_its_record_and_config():
    from simscenes.config import file_sha256

    rec = json.loads(DEFAULT_ENCODER.with_suffix(".json").read_text())
    assert file_sha256(DEFAULT_ENCODER) == rec["sha256"]
    enc = load_encoder(None)
    assert enc["meta"] == {k: v for k, v in rec.items() if k not in ("sha256", "width", "norm")}
    shipped = load_pretrain_config(REPO / "configs/pretrain/default.yaml").record()
    assert rec["pretrain_config"] == shipped and rec["steps"] == shipped["steps"]
    assert all(int(name.split("-")[-1]) >= 1000 for name in rec["scenes"])  # seeds disjoint from shipped configs
    assert DEFAULT_ENCODER.stat().st_size < 2.5e6
    stored = torch.load(DEFAULT_ENCODER, weights_only=True)["encoder"]
    assert {v.dtype for v in stored.values() if v.is_floating_point()} == {torch.float16}  # half the file
    assert all(v.dtype == torch.float32 for v in enc["encoder"].values() if v.is_floating_point())


def test_a_sweep_runs_in_the_frozen_encoder_regime_in_its_own_folder(tmp_path):
    from simscenes.bench.ablate import Sweep
    from simscenes.errors import SweepError

    sweep = REPO / "configs/ablations/sparsity.yaml"
    only = {"settings": ["dense"], "variants": ["full"], "progress": False}
    rep = Sweep(sweep, tmp_path / "frozen", "quick", regime=regime("pretrained"), **only).run()
    done = [r for r in rep["rows"] if r["status"] == "ok" and r["estimator"] != "reference"]
    assert len(done) == 1 and np.isfinite(float(done[0]["median_t_m"]))
    (cfg,) = [json.loads(p.read_text()) for p in (tmp_path / "frozen/runs").glob("*/train_config.json")]
    enc = load_encoder(None)
    assert (cfg["encoder"], cfg["width"], cfg["norm"]) == ("pretrained", enc["width"], enc["norm"])
    with pytest.raises(SweepError, match="holds a different sweep"):
        Sweep(sweep, tmp_path / "frozen", "quick", **only)  # the scratch regime needs its own folder
