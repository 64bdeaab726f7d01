"""A deliberately simple relocalizer run through simscenes' command interface: each query gets the
pose of the training image it looks most like (thumbnails compared by normalised correlation).
It reads only what the documented layouts hold, so it is a template for your own method.

    python nearest_frame.py fit --data TRAINING_VIEW --run RUN
    python nearest_frame.py localize --data QUERY_VIEW --run RUN --out POSES

fit reads the training view (a simscenes dataset holding the training split) with
``simscenes.load_dataset``; localize reads the query view (``queries.json``: per frame its
sequence, index, K and image file) and writes a simscenes poses file: one line per frame,
``split seq index`` then the 16 entries of T_wc (camera-to-world, row-major), then ms.
"""

import argparse
import json
import time
from pathlib import Path

import cv2
import numpy as np

THUMB = (16, 12)  # (width, height) of the thumbnails compared


def thumb(rgb: np.ndarray) -> np.ndarray:
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    g = cv2.resize(grey, THUMB, interpolation=cv2.INTER_AREA).astype(np.float64).ravel()
    g -= g.mean()
    return g / max(np.linalg.norm(g), 1e-9)


def fit(data: Path, run: Path) -> None:
    import simscenes

    ds = simscenes.load_dataset(data)  # labels are not used by this method
    thumbs, poses = [], []
    for seq in ds.sequences("train"):
        for i, T in enumerate(ds.poses("train", seq)):
            thumbs.append(thumb(ds.frame("train", seq, i).rgb))
            poses.append(T)
    run.mkdir(parents=True, exist_ok=True)
    np.savez(run / "nearest.npz", thumbs=np.array(thumbs), poses=np.array(poses))


def localize(data: Path, run: Path, out: Path) -> None:
    m = np.load(run / "nearest.npz")
    q = json.loads((data / "queries.json").read_text())
    lines = ["# poses of nearest_frame.py"]
    for f in q["frames"]:
        t0 = time.perf_counter()
        bgr = cv2.imread(str(data / f["image"]), cv2.IMREAD_COLOR)
        best = int(np.argmax(m["thumbs"] @ thumb(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))))
        ms = 1000 * (time.perf_counter() - t0)
        pose = " ".join(f"{v:.17g}" for v in m["poses"][best].ravel())
        lines.append(f"{q['split']} {f['seq']} {f['index']} {pose} {ms:.3f}")
    out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("step", choices=["fit", "localize"])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--run", type=Path, required=True)
    ap.add_argument("--out", type=Path)
    a = ap.parse_args()
    fit(a.data, a.run) if a.step == "fit" else localize(a.data, a.run, a.out)
