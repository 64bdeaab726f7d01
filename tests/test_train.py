"""The method: losses at ground truth, pair counts, sampler, augmentation, learning, resume."""

import csv
import json

import numpy as np
import pytest
import torch
from conftest import REPO

from simscenes import geometry as geo
from simscenes.errors import ConfigError
from simscenes_train import losses as L
from simscenes_train.config import load_train_config
from simscenes_train.data import DataError, FrameSource, SequenceSampler, collate, rotate_sample
from simscenes_train.evaluate import localize
from simscenes_train.trainer import Trainer, TrainingError, forward_losses

TINY = REPO / "configs/train/tiny.yaml"


def test_pair_counts_match_paper():
    along, across = L.pair_indices(2, 8)
    assert along.shape[1] == 14 and across.shape[1] == 8  # the paper's 2 x 8 batch
    assert along[:, 0].tolist() == [0, 1] and across[:, 0].tolist() == [0, 8]
    for K, N in [(1, 16), (4, 4), (16, 1)]:
        a, c = L.pair_indices(K, N)
        assert a.shape[1] == K * (N - 1) and c.shape[1] == N * (K - 1)


def _gt_batch(tiny_dataset, n=4):
    src = FrameSource(tiny_dataset, "train", 32)
    return src, collate([src.load("seq-00", i) for i in range(n)])


def test_losses_zero_at_ground_truth_and_positive_off_it(tiny_dataset):
    src, b = _gt_batch(tiny_dataset)
    coords = torch.nan_to_num(b["coords"])
    depth = b["depth"][:, None]
    assert (depth > 0).all()  # tiny room: every cell has a surface
    s3, n3 = L.l3d_parts(coords, b["coords"])
    sd, nd = L.ld_parts(depth, b["depth"])
    assert s3.item() == 0.0 and sd.item() == 0.0 and n3 == nd == depth.numel()
    R, t = L.predicted_pose(coords, depth, torch.ones_like(depth), b["uv"], b["K"])
    R_gt, t_gt = b["T_wc"][:, :3, :3], b["T_wc"][:, :3, 3]
    tr, rot = L.pose_terms(R, t, R_gt, t_gt)
    assert tr.max() < 1e-5 and rot.max() < 1e-3  # acos clamp floor is ~4.5e-4 rad
    along, across = L.pair_indices(2, 2)
    assert L.relative_loss(R, t, R_gt, t_gt, along, "sum") < 2e-3
    # off ground truth every term grows
    off3, offd = L.l3d_parts(coords + 0.1, b["coords"])[0], L.ld_parts(depth * 1.1, b["depth"])[0]
    assert off3 / n3 > 0.09 and offd / nd > 0.05
    R2, t2 = L.predicted_pose(coords, depth * 1.3, torch.ones_like(depth), b["uv"], b["K"])
    tr2, _ = L.pose_terms(R2, t2, R_gt, t_gt)
    assert tr2.min() > 0.05
    assert L.relative_loss(R2, t2 + torch.randn_like(t2), R_gt, t_gt, along, "sum") > 0.1


def test_sampler_structure_determinism_and_errors():
    s = SequenceSampler({"a": 10, "b": 10, "c": 3}, K=2, N=4, frame_step=2, seed=1)
    b = s.batch(7)
    assert b == s.batch(7) and b != s.batch(8)
    assert len(b) == 8 and len({q for q, _ in b[:4]}) == 1 and b[0][0] != b[4][0]
    assert [i for _, i in b[:4]] == [b[0][1] + 2 * j for j in range(4)] and b[3][1] < 10
    assert "c" not in {q for q, _ in b}  # too short for N=4, step 2
    with pytest.raises(DataError, match="only 3"):
        SequenceSampler({"a": 10, "b": 10, "c": 3}, K=4, N=2)
    with pytest.raises(DataError, match="frames that N"):
        SequenceSampler({"a": 5, "b": 5}, K=2, N=8)


def test_rotation_augmentation_keeps_labels_consistent(tiny_dataset):
    """GT coordinates projected with the rotated pose land on the rotated pixels."""
    src = FrameSource(tiny_dataset, "train", 32)
    s = src.load("seq-01", 2)
    r = rotate_sample(s, 25.0)
    A = s.K @ geo.rot_z(np.radians(25.0)).T @ np.linalg.inv(s.K)
    v = r.depth > 0
    assert v.sum() >= 8 and (~v).any()  # corners rotate out of the image
    uv, z = geo.project(r.K, r.T_wc, r.coords.reshape(3, -1).T[v.ravel()])
    np.testing.assert_allclose(z, r.depth[v], rtol=1e-5)  # z-depth unchanged by rotation about z
    # each label is the nearest source cell: it projects within half a cell diagonal of its cell centre
    centres = r.uv.reshape(2, -1).T[v.ravel()]
    assert np.abs(uv - centres).max() <= 8 * 0.5 * np.sqrt(2) + 1e-6
    # and exactly where the affine image warp moved the source pixel
    src_uv, _ = geo.project(s.K, s.T_wc, r.coords.reshape(3, -1).T[v.ravel()])
    np.testing.assert_allclose(uv, src_uv @ A[:2, :2].T + A[:2, 2], atol=1e-4)


def test_exact_rotation_augmentation_puts_every_label_on_its_cells_ray(tiny_dataset):
    """augment_labels: exact: each rotated cell's label is the 3D point of the dataset pixel its
    ray comes from, and its uv is that point's projection in the rotated camera (to float
    rounding), within a pixel's diagonal of the cell centre; dense labels keep every cell inside
    the image labelled. Nearest-cell labels are off by up to half a cell (the test above)."""
    src = FrameSource(tiny_dataset, "train", 32, exact_augmentation=True)
    s = src.load("seq-01", 2)
    r = rotate_sample(s, 25.0)
    v = r.depth > 0
    uv, z = geo.project(r.K, r.T_wc, r.coords.reshape(3, -1).T[v.ravel()])
    np.testing.assert_allclose(uv, r.uv.reshape(2, -1).T[v.ravel()], atol=2e-3)
    np.testing.assert_allclose(z, r.depth[v], rtol=1e-5)
    assert np.abs(r.uv - s.uv).max(axis=0)[v].max() <= np.sqrt(2) / 2 + 1e-4  # within half a pixel diagonal
    near = rotate_sample(FrameSource(tiny_dataset, "train", 32).load("seq-01", 2), 25.0)
    assert v.sum() >= (near.depth > 0).sum() - 2  # (borders differ by the sub-cell source position)
    uv_near, _ = geo.project(near.K, near.T_wc, near.coords.reshape(3, -1).T[(near.depth > 0).ravel()])
    assert np.abs(uv_near - near.uv.reshape(2, -1).T[(near.depth > 0).ravel()]).max() > 1.0  # the old error
    # a sparse spec: only the grid's labelled pixels exist at full resolution, so few survive
    sparse = FrameSource(tiny_dataset, "train", 32, sparsity="count:5", exact_augmentation=True).load("seq-01", 2)
    assert (rotate_sample(sparse, 25.0).depth > 0).sum() <= (sparse.depth > 0).sum()


def test_learning_reduces_training_error_5x(tiny_dataset, tmp_path):
    cfg = load_train_config(TINY)
    tr = Trainer(cfg, tiny_dataset, tmp_path / "run", progress=False)
    tr.save()
    before = localize(tmp_path / "run", tiny_dataset, "train", tmp_path / "p0.txt")
    tr.train()
    after = localize(tmp_path / "run", tiny_dataset, "train", tmp_path / "p1.txt")
    assert after["median_t_m"] * 5 <= before["median_t_m"], (before, after)
    assert after["median_r_deg"] * 5 <= before["median_r_deg"], (before, after)
    lines = (tmp_path / "p1.txt").read_text().splitlines()
    assert lines[0].startswith("# simscenes poses") and len(lines) == 13
    T = np.array(lines[1].split()[3:19], float).reshape(4, 4)
    assert geo.is_rotation(T[:3, :3], 1e-6)


def test_exact_resume(tiny_dataset, tmp_path):
    cfg = load_train_config(TINY, ["steps=30", "ckpt_every=10", "rotation_deg=20", "colour_jitter=0.1"])
    Trainer(cfg, tiny_dataset, tmp_path / "full", progress=False).train()
    Trainer(cfg, tiny_dataset, tmp_path / "cut", progress=False).train(stop_after=17)  # killed after step 17
    Trainer(cfg, tiny_dataset, tmp_path / "cut", progress=False).train()  # resumes from checkpoint 10

    def rows(p):
        with open(p / "losses.csv") as f:
            return [(int(r["step"]), float(r["total"])) for r in csv.DictReader(f)]

    a, b = rows(tmp_path / "full"), rows(tmp_path / "cut")
    assert [s for s, _ in b] == list(range(1, 31))
    np.testing.assert_allclose([v for _, v in b], [v for _, v in a], rtol=1e-5)


def test_resume_keeps_the_logs_up_to_the_checkpoint_and_drops_a_torn_line(tiny_dataset, tmp_path):
    """losses.csv and eval.csv are cut back to the checkpoint (atomically) and a line torn by a
    kill is dropped; the resumed run appends the rest, once each."""
    cfg = load_train_config(TINY, ["steps=12", "ckpt_every=4", "eval_every=3"])
    run = tmp_path / "run"
    Trainer(cfg, tiny_dataset, run, progress=False).train(stop_after=6)  # last checkpoint: step 6
    with open(run / "losses.csv", "a") as f:  # rows past the checkpoint, the last one torn by a kill
        f.write("7,9,9,9,9,9,9,1.0\n8,0.5,0.1")
    with open(run / "eval.csv", "a") as f:
        f.write("9,1.0,99.0,99.0\n")
    Trainer(cfg, tiny_dataset, run, progress=False).train()
    with open(run / "losses.csv") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["step"]) for r in rows] == list(range(1, 13)) and float(rows[6]["total"]) != 9
    with open(run / "eval.csv") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["step"]) for r in rows] == [3, 6, 9, 12] and float(rows[2]["median_t_m"]) != 99
    assert json.loads((run / "train_config.json").read_text())["steps"] == 12


def test_ema_weights_resume_exactly_and_are_what_localize_uses(tiny_dataset, tmp_path):
    cfg = load_train_config(TINY, ["steps=20", "ckpt_every=10", "ema_decay=0.9"])
    Trainer(cfg, tiny_dataset, tmp_path / "full", progress=False).train()
    Trainer(cfg, tiny_dataset, tmp_path / "cut", progress=False).train(stop_after=13)
    Trainer(cfg, tiny_dataset, tmp_path / "cut", progress=False).train()
    a, b = (torch.load(p / "checkpoint.pt", weights_only=False) for p in (tmp_path / "full", tmp_path / "cut"))
    for k, v in a["eval_model"].items():
        torch.testing.assert_close(b["eval_model"][k], v, rtol=1e-5, atol=1e-6)
    raw, ema = a["model"], a["eval_model"]
    assert any(not torch.allclose(raw[k].float(), ema[k].float()) for k in raw)  # an average, not a copy
    from simscenes_train.localize import Localizer

    loc = Localizer(tmp_path / "full")
    for k, v in loc.model.state_dict().items():
        torch.testing.assert_close(v.cpu(), ema[k])


def test_configs_of_earlier_schemas_migrate_with_their_digests(tiny_dataset, tmp_path):
    """A config written before schema 3 (its removed knobs at the values that remain) reads as
    today's with the same digest, so old run folders resume and old checkpoints load; a removed
    knob at any other value is refused, naming it and the version that removed it."""
    from simscenes_train.config import HISTORY, SCHEMA_VERSION, TrainConfig

    assert SCHEMA_VERSION == HISTORY[-1].number == 4
    now = load_train_config(TINY, ["steps=4", "ckpt_every=2"])
    old = now.model_dump(mode="json")
    old.update(block_kernel=3, cell_batch=0, coords_hidden=0, coords_layers=2, tilt_deg=0.0)
    old["losses"] = {**old["losses"], "pose_grad": "all"}
    assert TrainConfig.parse(old, "old run").digest() == now.digest()
    # a run folder whose checkpoint holds such a config trains on and localizes
    Trainer(now, tiny_dataset, tmp_path / "run", progress=False).train()
    ck = torch.load(tmp_path / "run/checkpoint.pt", weights_only=True)
    assert ck["config_schema"] == 4
    torch.save({**ck, "config": old}, tmp_path / "run/checkpoint.pt")
    more = load_train_config(TINY, ["steps=6", "ckpt_every=2"])
    Trainer(more, tiny_dataset, tmp_path / "run", progress=False).train()  # resumed: same digest
    assert len((tmp_path / "run/losses.csv").read_text().splitlines()) == 1 + 6
    assert np.isfinite(localize(tmp_path / "run", tiny_dataset, "train", tmp_path / "p.txt")["median_t_m"])
    for key, value in (("block_kernel", 1), ("tilt_deg", 8.0), ("cell_batch", 4096), ("losses.pose_grad", "weights")):
        with pytest.raises(ConfigError, match=rf"{key.split('.')[-1]}: .* \(config schema 3 removed it"):
            load_train_config(TINY, [f"{key}={value}"])


def test_bad_training_inputs(tiny_dataset, tmp_path):
    with pytest.raises(DataError, match="only 2"):
        Trainer(load_train_config(TINY, ["sequences_per_batch=3"]), tiny_dataset, tmp_path / "a", progress=False)
    with pytest.raises(DataError, match="frames that N"):
        Trainer(load_train_config(TINY, ["frames_per_sequence=7"]), tiny_dataset, tmp_path / "b", progress=False)
    with pytest.raises(DataError, match="multiple"):
        Trainer(load_train_config(TINY, ["image_height=24"]), tiny_dataset, tmp_path / "c", progress=False)
    run = tmp_path / "d"
    Trainer(load_train_config(TINY, ["steps=2"]), tiny_dataset, run, progress=False).train()
    with pytest.raises(TrainingError, match="another config"):
        Trainer(load_train_config(TINY, ["lr=0.5"]), tiny_dataset, run, progress=False)
    (run / "checkpoint.pt").write_bytes(b"garbage")
    with pytest.raises(TrainingError, match="corrupt checkpoint"):
        Trainer(load_train_config(TINY, ["steps=2"]), tiny_dataset, run, progress=False)


def test_nan_loss_is_named(tiny_dataset, tmp_path):
    tr = Trainer(load_train_config(TINY, ["steps=3"]), tiny_dataset, tmp_path / "n", progress=False)
    with torch.no_grad():
        tr.model.depth.body[-1].bias.fill_(float("nan"))
    with pytest.raises(TrainingError, match="depth head is not finite"):
        tr.train()


def test_no_labels_anywhere_errors(tiny_dataset):
    src, b = _gt_batch(tiny_dataset)
    b["coords"][:] = float("nan")
    b["depth"][:] = 0
    cfg = load_train_config(TINY)
    from simscenes_train.network import RelocNet

    with pytest.raises(TrainingError, match="labels missing everywhere"):
        forward_losses(RelocNet(8), b, cfg, torch.zeros(3), L.pair_indices(2, 2), 1.0)


def _loss_rows(run):
    with open(run / "losses.csv") as f:
        return np.array([[float(v) for k, v in r.items() if k != "seconds"] for r in csv.DictReader(f)])


def test_loader_workers_and_channels_last_change_nothing_but_speed(tiny_dataset, tmp_path):
    base = ["steps=12", "rotation_deg=10", "colour_jitter=0.1", "ckpt_every=100"]
    runs = {
        "plain": [],
        "workers": ["loader_workers=2"],
        "nhwc": ["channels_last=true"],
    }
    out = {}
    for name, extra in runs.items():
        cfg = load_train_config(TINY, base + extra)
        assert cfg.digest() == load_train_config(TINY, base).digest()  # runtime fields: same run
        Trainer(cfg, tiny_dataset, tmp_path / name, progress=False).train()
        out[name] = _loss_rows(tmp_path / name)
    assert (out["workers"] == out["plain"]).all()  # batches depend on (seed, step) only
    # NHWC kernels round differently; Adam amplifies that over steps, so compare the first two
    np.testing.assert_allclose(out["nhwc"][:2], out["plain"][:2], rtol=1e-3)


def test_mixed_precision_runs_the_network_in_bf16_and_kabsch_in_float64(tiny_dataset, tmp_path):
    from simscenes_train.trainer import network_maps

    cfg = load_train_config(TINY, ["steps=5", "amp=bf16", "losses.pose_warmup_steps=0"])
    assert cfg.digest() != load_train_config(TINY, ["losses.pose_warmup_steps=0"]).digest()
    tr = Trainer(cfg, tiny_dataset, tmp_path / "amp", progress=False)
    b = tr.batch(0)
    c16, d16, w16 = network_maps(tr.model, b["image"], "bf16")
    c32, d32, w32 = network_maps(tr.model, b["image"], "off")
    assert c16.dtype == d16.dtype == w16.dtype == torch.float32  # cast back before the losses
    assert not torch.equal(c16, c32) and torch.allclose(c16, c32, atol=0.05, rtol=0.05)  # it ran in bf16
    R, t = L.predicted_pose(c16, d16, w16, b["uv"], b["K"])
    assert R.dtype == t.dtype == torch.float64
    tr.train()
    rows = _loss_rows(tmp_path / "amp")
    assert rows.shape == (5, 7) and np.isfinite(rows).all()


def test_the_lighting_augmentation_is_a_pixel_gain_and_leaves_older_configs_as_they_were():
    """``lighting_gain``: the normalised image under the drawn (gain, bias) is the normalised image
    of the pixels times one gain within exp(+-x); at 0 nothing is drawn, and the digest is the one
    a config without the field had."""
    from simscenes_train.config import TrainConfig
    from simscenes_train.data import IMAGE_MEAN, IMAGE_STD, lighting_draw

    rng = np.random.default_rng(0)
    px = rng.uniform(0, 0.7, (3, 4, 5)).astype(np.float32)  # pixel values / 255, no clipping
    norm = lambda x: (x - IMAGE_MEAN[:, None, None]) / IMAGE_STD[:, None, None]  # noqa: E731
    for _ in range(20):
        gain, bias = lighting_draw(rng, 0.3)
        g = float(gain[0, 0, 0])
        assert np.exp(-0.3) <= g <= np.exp(0.3) and np.all(gain == g)
        np.testing.assert_allclose(norm(px) * gain + bias, norm(px * g), rtol=0, atol=1e-5)
    assert lighting_draw(rng, 0.0) is None
    assert TrainConfig().digest() == TrainConfig(lighting_gain=0.0).digest() != TrainConfig(lighting_gain=0.3).digest()
    assert "lighting_gain" not in TrainConfig().result_fields(with_steps=True)


def test_the_cosine_schedule_is_torchs_and_resumes_at_its_step(tiny_dataset, tmp_path):
    """The lr at every step is lr * (1 + cos(pi * step / steps)) / 2, also after a resume, and
    TensorBoard logs the loss terms and lr at every log step (the optional extra)."""
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    cfg = load_train_config(TINY, ["steps=12", "ckpt_every=4", "log_every=2", "lr_schedule=cosine", "lr=0.01"])
    run = tmp_path / "run"
    Trainer(cfg, tiny_dataset, run, progress=False, tensorboard=True).train(stop_after=5)  # checkpoint at 5
    t = Trainer(cfg, tiny_dataset, run, progress=False, tensorboard=True)
    assert t.step == 5 and t.sched.get_last_lr()[0] == pytest.approx(0.01 * (1 + np.cos(np.pi * 5 / 12)) / 2)
    t.train()
    acc = EventAccumulator(str(run / "tensorboard"), size_guidance={"scalars": 0})
    acc.Reload()
    lr = {e.step: e.value for e in acc.Scalars("lr")}
    for step in (2, 4, 6, 8, 10, 12):  # logged after the step: the lr of the next one
        assert lr[step] == pytest.approx(0.01 * (1 + np.cos(np.pi * step / 12)) / 2, rel=1e-6)
    assert {"loss/total", "loss/l3d", "loss/pose"} <= set(acc.Tags()["scalars"])
