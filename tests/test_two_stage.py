"""The two-stage fit (``train/two_stage.py``): stage A fits the trunk on cells drawn across the
buffer with the label terms alone; stage B trains the weight head with the joint objective, the
trunk frozen at ``stage_b_trunk_lr: 0``; a run cut inside stage A and resumed past the boundary
gives the uninterrupted run's losses; what the config refuses."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import torch
from conftest import REPO

from simscenes.errors import ConfigError
from simscenes_train.config import load_train_config
from simscenes_train.localize import Localizer
from simscenes_train.trainer import Trainer, load_checkpoint

TINY = REPO / "configs/train/tiny.yaml"
TWO_STAGE = ["encoder=pretrained", "width=16", "norm=batch", "buffer_augmentations=2", "trunk_width=64",
             "stage_a_steps=24", "stage_a_cells=256", "steps=30", "ckpt_every=6", "stage_b_trunk_lr=0"]  # fmt: skip


def _rows(run):
    return list(csv.DictReader(open(run / "losses.csv")))


def test_stage_a_fits_the_trunk_on_labels_then_stage_b_trains_only_the_weights(tiny_dataset, tmp_path):
    cfg = load_train_config(TINY, TWO_STAGE)
    t = Trainer(cfg, tiny_dataset, tmp_path / "run", progress=False)
    t.train(stop_after=24)
    after_a = {k: v.clone() for k, v in t.model.state_dict().items()}
    rows = _rows(tmp_path / "run")
    l3d = np.array([float(r["l3d"]) for r in rows])
    assert all(float(r["pose"]) == 0 and float(r["along"]) == 0 for r in rows)  # labels alone in stage A
    assert l3d[-5:].mean() < 0.6 * l3d[:5].mean(), l3d  # the trunk fits the training cells
    Trainer(cfg, tiny_dataset, tmp_path / "run", progress=False).train()  # resumed into stage B
    end = load_checkpoint(tmp_path / "run/checkpoint.pt")["model"]
    rows = _rows(tmp_path / "run")
    assert len(rows) == 30 and any(float(r["pose"]) > 0 for r in rows[24:])
    for k, v in end.items():
        if k.startswith("trunk."):
            torch.testing.assert_close(v, after_a[k], rtol=0, atol=0)  # frozen in stage B
    assert any(not torch.equal(v, after_a[k]) for k, v in end.items() if k.startswith("weights."))
    loc = Localizer(tmp_path / "run", "cpu")  # the run localizes like any other
    assert hasattr(loc.model, "trunk") and not hasattr(loc.model, "coords")


def test_a_run_cut_in_stage_a_resumes_to_the_same_losses(tiny_dataset, tmp_path):
    cfg = load_train_config(TINY, [*TWO_STAGE, "stage_b_trunk_lr=0.1"])
    Trainer(cfg, tiny_dataset, tmp_path / "whole", progress=False).train()
    Trainer(cfg, tiny_dataset, tmp_path / "cut", progress=False).train(stop_after=12)
    Trainer(cfg, tiny_dataset, tmp_path / "cut", progress=False).train()
    a, b = _rows(tmp_path / "whole"), _rows(tmp_path / "cut")
    np.testing.assert_allclose([float(r["total"]) for r in a], [float(r["total"]) for r in b], rtol=1e-5)


@pytest.mark.parametrize(
    "extra, word",
    [
        (["encoder=scratch"], "needs encoder: pretrained"),
        (["trunk_width=0"], "needs encoder: pretrained, adapt_blocks: 0 and a trunk_width"),
        (["adapt_blocks=1"], "adapt_blocks: 0"),
        (["stage_a_steps=30"], "must be below steps"),
    ],
)
def test_what_the_two_stage_config_refuses(extra, word):
    with pytest.raises(ConfigError, match=word):
        load_train_config(TINY, [*TWO_STAGE, *extra])


def test_the_paper_configs_keep_their_digests():
    """The new fields at their defaults stay out of the digest (older run folders resume)."""
    cfg = load_train_config(TINY)
    assert not {"trunk_width", "stage_a_steps", "stage_b_trunk_lr"} & set(cfg.result_fields(True))
