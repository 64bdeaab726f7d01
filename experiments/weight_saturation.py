"""Does the weight head saturate? Its logits over the first steps of a training (issue 32).

Trains CONFIG (``--set`` overrides as ``simscenes train``'s) on DS's training frames in chunks of
``--every`` steps (``Trainer.train(stop_after=...)``: the steps ``simscenes train`` takes) and,
after each chunk, records the weight head's outputs before the sigmoid on 8 training and 8 test
frames (evenly spread): their 5 / 50 / 95 percentiles, the fraction of cells whose sigmoid is
1.0 in float32 (where no gradient reaches the head any more), the spread of the normalised
weights Kabsch sees (std of w_i / mean w), and the median translation error of weighted and
uniform Kabsch on those frames. The network's own parameters, not its EMA average.

    python experiments/weight_saturation.py --data DS --config cpu-accurate \
        --set sparsity=count:15 --set augment_labels=nearest-cell --steps 600 --every 50 \
        --out experiments/results/weight_saturation_count15.json

``--run`` keeps the run folder (a re-run resumes it); without it a temporary one is used.
Writes the rows as JSON after each chunk.
"""

from __future__ import annotations

import argparse
import tempfile
from contextlib import ExitStack
from pathlib import Path

import numpy as np
import torch

from simscenes import geometry as geo
from simscenes.bench.judge import saturated_fraction
from simscenes.io import files
from simscenes_train import losses as L
from simscenes_train.config import load_train_config
from simscenes_train.data import FrameSource, collate
from simscenes_train.trainer import Trainer

FRAMES = 8


def probe_frames(data: str, split: str, image_height: int) -> list:
    """FRAMES samples of ``split``, evenly spread over its frames."""
    src = FrameSource(data, split, image_height)
    frames = src.frames()
    return [src.load(*frames[k]) for k in np.linspace(0, len(frames) - 1, FRAMES).astype(int)]


@torch.no_grad()
def head_stats(trainer: Trainer, samples: list) -> dict:
    """The weight head's logits and the two Kabsch poses on ``samples`` (eval mode)."""
    model = trainer.model
    model.eval()
    batch = collate(samples)
    image = batch["image"].to(trainer.device)
    f = model.encode(image)
    logits = model.weights(f).flatten(1).double().cpu()
    coords, depth, w = model.decode(f)
    coords = coords + trainer.mean_t[None, :, None, None]
    uv, K = batch["uv"].to(trainer.device), batch["K"].to(trainer.device)
    t_err = {}
    for name, uniform in (("weighted", False), ("uniform", True)):
        R, t = L.predicted_pose(coords, depth, w, uv, K, uniform=uniform)
        T = geo.make_pose(R.cpu().numpy(), t.cpu().numpy())
        t_err[name] = float(np.median([geo.pose_errors(T[k], s.T_wc)[0] for k, s in enumerate(samples)]))
    w_BN = w.flatten(1).cpu()  # the network's own sigmoid of those logits (float32)
    rel = w_BN / w_BN.mean(dim=1, keepdim=True)
    p5, p50, p95 = np.percentile(logits.numpy(), [5, 50, 95])
    return {
        "logit_p5": float(p5),
        "logit_p50": float(p50),
        "logit_p95": float(p95),
        "saturated": saturated_fraction(w_BN.numpy()),
        "relative_weight_std": float(rel.std()),
        "t_weighted_m": t_err["weighted"],
        "t_uniform_m": t_err["uniform"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True, help="dataset folder (train and test splits)")
    ap.add_argument("--config", default="cpu-accurate", help="training preset or YAML")
    ap.add_argument("--set", action="append", default=[], help="override a training field: key.path=value")
    ap.add_argument("--steps", type=int, default=600, help="steps to train")
    ap.add_argument("--every", type=int, default=50, help="steps between two records")
    ap.add_argument("--run", default=None, help="run folder to keep (resumed); default a temporary one")
    ap.add_argument("--threads", type=int, default=1, help="torch threads")
    ap.add_argument("--out", required=True, help="JSON file of the rows")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    cfg = load_train_config(a.config, a.set)
    with tempfile.TemporaryDirectory() as tmp, ExitStack() as stack:
        run = a.run or Path(tmp) / "run"
        stack.enter_context(files.exclusive(run, "experiments/weight_saturation.py"))  # held between chunks
        trainer = Trainer(cfg, a.data, run, progress=False)
        frames = {split: probe_frames(a.data, split, cfg.image_height) for split in ("train", "test")}
        rows = []
        while trainer.step < min(a.steps, cfg.steps):
            trainer.train(stop_after=a.every)
            row = {"step": trainer.step}
            for split, samples in frames.items():
                row |= {f"{split}_{k}": v for k, v in head_stats(trainer, samples).items()}
            rows.append(row)
            print(
                f"step {row['step']:5d}  test logits p5/50/95 {row['test_logit_p5']:7.1f} {row['test_logit_p50']:7.1f} "
                f"{row['test_logit_p95']:7.1f}  saturated {row['test_saturated']:.2f}  "
                f"t weighted {row['test_t_weighted_m']:.3f} uniform {row['test_t_uniform_m']:.3f} m",
                flush=True,
            )
            files.write_json(
                a.out, {"config": a.config, "set": a.set, "data": str(a.data), "rows": rows}, sort_keys=False
            )


if __name__ == "__main__":
    main()
