"""How far a trained run's cells look: the effective receptive field (Luo et al., NeurIPS 2016)
of the coordinate head on the test frames, beside the same network at its initialisation.

For each sampled cell, the gradient of its three predicted world coordinates with respect to the
input pixels (|dc_x/dI| + |dc_y/dI| + |dc_z/dI|, summed over RGB) is the weight each pixel has in
that cell's prediction. Reported: the radius around the cell's centre pixel that holds 50% and 90%
of that mass (Chebyshev distance in input pixels: the field is square), the share of the mass
beyond 16 and 32 px, and the theoretical field (113 px for the 3x3 blocks). A field whose mass
spreads over the whole image lets every cell recognise the view rather than its surface point;
a compact one says the cells are local and the retrieval-level error has another cause.

    python experiments/receptive_field.py --run RUN --data DS --out experiments/results/rf_NAME.json

Prints a Markdown table; writes the numbers as JSON.
"""

from __future__ import annotations

import argparse
import copy
from pathlib import Path

import numpy as np
import torch

from simscenes.io import files
from simscenes.io.formats import load_dataset
from simscenes_train.data import InputGrid
from simscenes_train.localize import Localizer
from simscenes_train.trainer import build_model

THEORETICAL_PX = 113  # 3 stride-2 convs and 3 residual blocks of 3x3 convs (network.py)


def cell_masses(model, img_3HW: torch.Tensor, cells: list[tuple[int, int]]) -> list[np.ndarray]:
    """Per sampled cell (i, j): |d coords / d input| summed over the 3 coordinates and RGB, (H, W)."""
    x = img_3HW[None].clone().requires_grad_(True)
    coords = model(x)[0][0]  # (3, h, w)
    out = []
    for i, j in cells:
        g = torch.zeros_like(x)
        for k in range(3):
            (gk,) = torch.autograd.grad(coords[k, i, j], x, retain_graph=True)
            g = g + gk.abs()
        out.append(g[0].sum(0).numpy())
    return out


def field_stats(mass_HW: np.ndarray, centre_rc: tuple[float, float]) -> dict:
    """Radii (Chebyshev, input pixels) holding 50% / 90% of the mass, and the share beyond 16 / 32 px."""
    H, W = mass_HW.shape
    r, c = np.mgrid[0:H, 0:W]
    dist = np.maximum(np.abs(r + 0.5 - centre_rc[0]), np.abs(c + 0.5 - centre_rc[1])).ravel()
    m = mass_HW.ravel()
    order = np.argsort(dist, kind="stable")
    cum = np.cumsum(m[order]) / max(m.sum(), 1e-30)
    radius = lambda q: float(dist[order][np.searchsorted(cum, q)])  # noqa: E731
    total = max(m.sum(), 1e-30)
    return {"r50_px": radius(0.5), "r90_px": radius(0.9), "beyond_16px": float(m[dist > 16].sum() / total),
            "beyond_32px": float(m[dist > 32].sum() / total)}  # fmt: skip


def measure(model, ds, grid, keys, rng, per_frame: int) -> dict:
    rows = []
    h, w = grid.uv.shape[1:]
    inner = [(i, j) for i in range(1, h - 1) for j in range(1, w - 1)]  # not the border cells
    for k in keys:
        img = torch.from_numpy(grid.image(ds.raw(*k).rgb))
        cells = [inner[t] for t in rng.choice(len(inner), size=per_frame, replace=False)]
        for (i, j), mass in zip(cells, cell_masses(model, img, cells)):
            u, v = grid.uv[:, i, j]
            rows.append(field_stats(mass, (float(v), float(u))))
    return {key: float(np.median([r[key] for r in rows])) for key in rows[0]} | {"cells": len(rows)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--frames", type=int, default=12, help="test frames sampled")
    ap.add_argument("--cells", type=int, default=8, help="cells sampled per frame")
    args = ap.parse_args()
    torch.set_grad_enabled(True)
    ds = load_dataset(args.data)
    loc = Localizer(args.run, "cpu")
    keys = [("test", q, i) for q in ds.sequences("test") for i in range(ds.num_frames("test", q))]
    keys = [keys[t] for t in np.linspace(0, len(keys) - 1, args.frames).astype(int)]
    f0 = ds.raw(*keys[0])
    grid = InputGrid.of(*f0.rgb.shape[:2], loc.cfg.image_height)
    trained = loc.model.eval()
    for p in trained.parameters():
        p.requires_grad_(False)
    init = build_model(loc.cfg, 1.0).eval()
    if loc.cfg.encoder != "scratch":  # its encoder at the start of training: the pretrained one
        from simscenes_train.encoder import load_encoder

        init.load_state_dict(load_encoder(loc.cfg.encoder_path)["encoder"], strict=False)
    for p in init.parameters():
        p.requires_grad_(False)
    result = {
        "run": str(args.run),
        "data": str(args.data),
        "input_hw": list(grid.in_hw),
        "theoretical_px": THEORETICAL_PX,
        "trained": measure(trained, ds, grid, keys, np.random.default_rng(0), args.cells),
        "at_start": measure(copy.deepcopy(init), ds, grid, keys, np.random.default_rng(0), args.cells),
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    files.write_json(out, result)
    H = grid.in_hw[0]
    print(f"input {grid.in_hw[1]}x{H}, theoretical field {THEORETICAL_PX} px ({THEORETICAL_PX / H:.0%} of the height)")
    print("| network | r50 (px) | r90 (px) | mass beyond 16 px | beyond 32 px | cells |")
    print("|---|---|---|---|---|---|")
    for name in ("trained", "at_start"):
        m = result[name]
        print(f"| {name} | {m['r50_px']:.1f} | {m['r90_px']:.1f} | {m['beyond_16px']:.0%} | {m['beyond_32px']:.0%} "
              f"| {m['cells']} |")  # fmt: skip


if __name__ == "__main__":
    main()
