"""README's appearance picture: the `indoor` preset's room in config version 1 and in version 2
(which draws its own room from the seed), raster and path-traced (docs/img/gallery_appearance.png).

    python scripts/gallery_appearance.py [--seed 3] [--out docs/img/gallery_appearance.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

import simscenes
from simscenes.config import load_config

ROOT = Path(__file__).resolve().parents[1]
HW = (240, 320)


def frames(version: int, renderer: str, seed: int, picks: int) -> list[np.ndarray]:
    cfg = load_config("indoor", [f"version={version}", f"seed={seed}", "render.path.spp=64"])
    with simscenes.build_scene(cfg) as ks:
        T = np.concatenate([sp.poses for sp in ks.plans if sp.split == "train"])
        T = T[np.linspace(0, len(T) - 1, picks + 2).round().astype(int)[1:-1]]
        K = ks.K.copy()
        K[:2] *= HW[1] / cfg.camera.width  # the preset's camera at the picture's size
        return [f.rgb for f in simscenes.render(ks, T, K, HW, renderer=renderer)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--picks", type=int, default=3)
    ap.add_argument("--out", type=Path, default=ROOT / "docs/img/gallery_appearance.png")
    a = ap.parse_args()
    rows = []
    for version, renderer, label in ((1, "raster", "version 1, raster"), (2, "raster", "version 2, raster"),
                                     (2, "path", "version 2, path-traced")):  # fmt: skip
        row = np.hstack(frames(version, renderer, a.seed, a.picks))
        cv2.putText(row, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
        rows.append(row)
    cv2.imwrite(str(a.out), cv2.cvtColor(np.vstack(rows), cv2.COLOR_RGB2BGR))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
