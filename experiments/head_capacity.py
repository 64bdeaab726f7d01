"""How well can a per-cell coordinate head fit and generalise a scene, by its width and depth?

A probe of the frozen-encoder regime's coordinate regressor alone (issue 32): the shipped
pretrained encoder's features after LEVEL residual blocks (0: the stem's) are computed
once for every training frame (the frame itself and one roll of up to +-10 deg with exact labels)
and every test frame; a head of 1x1 layers (``--width`` hidden channels, ``--layers`` of them)
is trained on world coordinates only (L3D, Adam, cosine lr), on 4096 cells per step drawn across
all frames. Reported on every 20th training frame and every test frame: the per-cell coordinate
error (median, p90) and the pose poselib's PnP finds from the predicted coordinates alone.

    python experiments/head_capacity.py --data DS --heads 3:128:2 3:512:3 --steps 3000 \
        --out experiments/results/head_capacity.json

Each ``--heads`` entry is LEVEL:WIDTH:LAYERS; LEVEL may join levels with ``+`` (``0+3``: the
stem's and the last block's features concatenated, a hypercolumn). ``--features`` picks what the
head reads: the encoder's features (``encoder``), dense RootSIFT descriptors (OpenCV, upright, one
per ``--sift-sizes`` keypoint diameter in input pixels) at every cell's ray (``sift``; LEVEL
ignored), or both concatenated (``both``). Writes the rows as JSON after each head.
"""

from __future__ import annotations

import argparse
import json
import time

import cv2
import numpy as np
import torch

from simscenes import geometry as geo
from simscenes.io import files
from simscenes_train.config import load_train_config
from simscenes_train.data import IMAGE_MEAN, IMAGE_STD, FrameSource, augment, scene_mean
from simscenes_train.encoder import load_encoder
from simscenes_train.estimators import pnp_poselib
from simscenes_train.network import Head
from simscenes_train.trainer import build_model

CELLS_PER_STEP = 4096
ROLL_DEG = 10.0


def encoder_levels(data: str, image_height: int, seed: int = 0):
    """Features of every level (0 = stem, k = after k blocks; (F, 128, h, w) float16), labels and
    samples: training frames with one exact-label roll each, then the test frames."""
    cfg = load_train_config("cpu-accurate", [f"image_height={image_height}"])
    model = build_model(cfg, 2.0)
    own = model.state_dict()
    enc = load_encoder(None)["encoder"]
    model.load_state_dict({k: v for k, v in enc.items() if own[k].shape == v.shape}, strict=False)
    model.eval()
    rng = np.random.default_rng(seed)
    out = {}
    for split, rolls in (("train", 2), ("test", 1)):
        src = FrameSource(data, split, image_height, exact_augmentation=split == "train")
        levels, samples = [[] for _ in range(4)], []
        for q, i in src.frames():
            base = src.load(q, i)
            for k in range(rolls):
                s = augment(base, rng.uniform(-ROLL_DEG, ROLL_DEG), cfg) if k else base
                with torch.no_grad():
                    f = model.stem(torch.from_numpy(s.image[None]))
                    levels[0].append(f[0].half())
                    for j, block in enumerate(model.blocks):
                        f = block(f)
                        levels[j + 1].append(f[0].half())
                samples.append(s)
        out[split] = ([torch.stack(v) for v in levels], samples)
    return out


def sift_features(samples, sizes: list[float]) -> torch.Tensor:
    """Dense RootSIFT at every cell's ray, one 128-vector per keypoint size: (F, 128 * len(sizes),
    h, w) float16; a cell OpenCV gives no descriptor for stays zero."""
    sift = cv2.SIFT_create()
    out = []
    for s in samples:
        rgb = ((s.image.transpose(1, 2, 0) * IMAGE_STD + IMAGE_MEAN) * 255).clip(0, 255).astype(np.uint8)
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        h, w = s.uv.shape[1:]
        u, v = s.uv.reshape(2, -1)
        per_size = []
        for size in sizes:
            kps = [cv2.KeyPoint(float(x), float(y), size, 0.0, 0, 0, i) for i, (x, y) in enumerate(zip(u, v))]
            kept, desc = sift.compute(gray, kps)
            D = np.zeros((h * w, 128), np.float32)
            D[[k.class_id for k in kept]] = desc
            per_size.append(np.sqrt(D / np.maximum(D.sum(1, keepdims=True), 1e-6)))
        out.append(torch.from_numpy(np.concatenate(per_size, 1).T.reshape(-1, h, w).copy()).half())
    return torch.stack(out)


def fit_head(F_train, samples, mean, width: int, layers: int, steps: int, lr: float) -> torch.nn.Module:
    """A 1x1 head trained on coordinates alone (mean L2), cells drawn across all frames."""
    torch.manual_seed(0)
    head = Head(F_train.shape[1], 3, width, layers)  # the network's own coordinate head
    X = F_train.permute(0, 2, 3, 1).reshape(-1, F_train.shape[1])
    Y = torch.from_numpy(np.stack([s.coords for s in samples]).transpose(0, 2, 3, 1).reshape(-1, 3) - mean).float()
    ok = torch.isfinite(Y[:, 0])
    X, Y = X[ok], Y[ok]
    opt = torch.optim.Adam(head.parameters(), lr=lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    g = torch.Generator().manual_seed(0)
    for _ in range(steps):
        idx = torch.randint(len(X), (CELLS_PER_STEP,), generator=g)
        loss = (head(X[idx].float()[:, :, None, None])[:, :, 0, 0] - Y[idx]).norm(dim=1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
    return head


def judge(head, F, samples, mean) -> dict:
    """Per-cell coordinate error and the PnP pose (poselib) from the predicted coordinates."""
    with torch.no_grad():
        P = head(F.float()).numpy() + mean[None, :, None, None]
    C = np.stack([s.coords for s in samples])
    err = np.linalg.norm(P - C, axis=1)
    err = err[np.isfinite(err)]
    poses = []
    for p, s in zip(P, samples):
        T = pnp_poselib(p, None, None, s.uv, s.K)
        poses.append(tuple(map(float, geo.pose_errors(T, s.T_wc))) if T is not None else (np.inf, np.inf))
    poses = np.array(poses, float)
    return {
        "coord_median_m": float(np.median(err)),
        "coord_p90_m": float(np.percentile(err, 90)),
        "pnp_median_t_m": float(np.median(poses[:, 0])),
        "pnp_median_r_deg": float(np.median(poses[:, 1])),
        "pnp_recall_10cm_5deg": float(np.mean((poses[:, 0] <= 0.10) & (poses[:, 1] <= 5.0))),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True)
    ap.add_argument("--heads", nargs="+", default=["3:128:2", "3:512:3"], help="LEVEL:WIDTH:LAYERS")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--features", nargs="+", default=["encoder"], choices=["encoder", "sift", "both"])
    ap.add_argument("--sift-sizes", type=float, nargs="+", default=[16.0, 32.0])
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--image-height", type=int, default=120)
    ap.add_argument("--out", default="experiments/results/head_capacity.json")
    a = ap.parse_args()
    try:
        heads = [(tuple(int(v) for v in lv.split("+")), int(w), int(n)) for lv, w, n in (h.split(":") for h in a.heads)]
    except ValueError:
        heads = None
    if heads is None or any(not all(0 <= v <= 3 for v in h[0]) for h in heads):
        raise SystemExit(f"--heads entries are LEVEL:WIDTH:LAYERS with LEVEL 0..3 or levels joined by +, got {a.heads}")
    t0 = time.perf_counter()
    feats = encoder_levels(a.data, a.image_height)
    (F_tr, S_tr), (F_te, S_te) = feats["train"], feats["test"]
    mean = scene_mean(S_tr)
    rows = []
    print(f"features of {len(S_tr)} training and {len(S_te)} test frames in {time.perf_counter() - t0:.0f} s")
    if {"sift", "both"} & set(a.features):
        t0 = time.perf_counter()
        G_tr, G_te = sift_features(S_tr, a.sift_sizes), sift_features(S_te, a.sift_sizes)
        print(f"dense SIFT of every frame in {time.perf_counter() - t0:.0f} s")
    for features in a.features:
        for level, width, layers in heads:
            enc = torch.cat([F_tr[v] for v in level], 1), torch.cat([F_te[v] for v in level], 1)
            if features == "encoder":
                Fs = enc
            elif features == "sift":
                Fs = G_tr, G_te
            else:
                Fs = torch.cat([G_tr, enc[0]], 1), torch.cat([G_te, enc[1]], 1)
            t1 = time.perf_counter()
            head = fit_head(Fs[0], S_tr, mean, width, layers, a.steps, a.lr)
            row = {
                "features": features,
                "sift_sizes": a.sift_sizes if features != "encoder" else None,
                "level": "+".join(map(str, level)) if features != "sift" else None,
                "width": width,
                "layers": layers,
                "steps": a.steps,
                "params": sum(p.numel() for p in head.parameters()),
                "fit_seconds": round(time.perf_counter() - t1, 1),
                "train": judge(head, Fs[0][::20], S_tr[::20], mean),
                "test": judge(head, Fs[1], S_te, mean),
            }
            rows.append(row)
            print(json.dumps(row), flush=True)
            files.write_json(a.out, {"data": a.data, "image_height": a.image_height, "rows": rows})


if __name__ == "__main__":
    main()
