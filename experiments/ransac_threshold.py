"""How ``kabsch-ransac``'s inlier threshold trades against the maps' per-cell error (issue
"accuracy, third round", item 3): a trained run's test maps predicted once, then weighted Kabsch
and RANSAC at several thresholds on the same maps, beside each frame's per-cell error.

    python experiments/ransac_threshold.py --run RUN --data DS --out experiments/results/ransac_NAME.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from simscenes import geometry as geo
from simscenes.io.formats import load_dataset
from simscenes_train import estimators as est
from simscenes_train.data import InputGrid
from simscenes_train.kabsch_ransac import camera_points, kabsch_ransac
from simscenes_train.localize import Localizer

THRESHOLDS_M = (0.1, 0.2, 0.3, 0.5, 1.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    loc, ds = Localizer(a.run, "cpu"), load_dataset(a.data)
    errs = {"kabsch-weighted": [], **{f"ransac-{t:g}m": [] for t in THRESHOLDS_M}}
    cell_err = []
    for q in ds.sequences("test"):
        T_all = ds.poses("test", q)
        for i in range(ds.num_frames("test", q)):
            f = ds.frame("test", q, i)
            grid = InputGrid.of(*f.rgb.shape[:2], loc.cfg.image_height)
            c, d, w = loc.predict({"image": torch.from_numpy(grid.image(f.rgb))[None]})
            c, d, w = c[0].numpy().astype(np.float64), d[0, 0].numpy().astype(np.float64), w[0, 0].numpy()
            uv, K = grid.uv.astype(np.float64), grid.K(f.K)
            T = T_all[i]
            errs["kabsch-weighted"].append(geo.pose_errors(est.ESTIMATORS["kabsch-weighted"](c, d, w, uv, K), T))
            for t in THRESHOLDS_M:
                Tr = kabsch_ransac(c, d, w, uv, K, inlier_m=t)
                errs[f"ransac-{t:g}m"].append((np.inf, np.inf) if Tr is None else geo.pose_errors(Tr, T))
            pred_world = camera_points(d, uv, K) @ T[:3, :3].T + T[:3, 3]  # predicted depth, true pose
            cell_err.append(float(np.median(np.linalg.norm(pred_world - c.reshape(3, -1).T, axis=1))))
    out = {"run": a.run, "data": a.data, "per_cell_consistency_m_median": float(np.median(cell_err)), "estimators": {}}
    for k, e in errs.items():
        e = np.array(e, float)
        out["estimators"][k] = {"median_t_m": float(np.median(e[:, 0])), "median_r_deg": float(np.median(e[:, 1])),
                                "recall_10cm_5deg": float(np.mean((e[:, 0] <= 0.1) & (e[:, 1] <= 5)))}  # fmt: skip
    Path(a.out).write_text(json.dumps(out, indent=1) + "\n")
    print(
        f"per cell, predicted depth under the true pose against predicted coords: median "
        f"{out['per_cell_consistency_m_median']:.3f} m"
    )
    for k, v in out["estimators"].items():
        print(f"{k:16s} {v['median_t_m']:.3f} m  {v['median_r_deg']:.2f} deg  recall {v['recall_10cm_5deg']:.0%}")


if __name__ == "__main__":
    main()
