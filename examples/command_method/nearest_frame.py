"""A deliberately simple relocalizer run through simscenes' command interface: each query gets the
pose of the training image it looks most like (thumbnails compared by normalised correlation).
It reads only what the documented layouts hold, so it is a template for your own method.

    python nearest_frame.py fit --data TRAINING_VIEW --run RUN [--layout colmap]
    python nearest_frame.py localize --data QUERY_VIEW --run RUN --out POSES [--layout colmap]

With the simscenes layout, fit reads the training view (a simscenes dataset holding the training
split) with ``simscenes.load_dataset`` and localize reads the query view (``queries.json``: per
frame its sequence, index, K and image file). With ``--layout colmap`` (the stanza's
``layout: colmap``) it reads only what any COLMAP tool would: fit the model in ``sparse/0`` with
pycolmap (T_wc = cam_from_world^-1) and ``images/``; localize ``queries_with_intrinsics.txt``
(hloc's query list: ``test/SEQ/frame-NNNNNN.png PINHOLE W H fx fy cx cy``). Either way it writes
a simscenes poses file: one line per frame, ``split seq index`` then the 16 entries of T_wc
(camera-to-world, row-major), then ms.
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


def _rgb(path: Path) -> np.ndarray:
    return cv2.cvtColor(cv2.imread(str(path), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def fit(data: Path, run: Path, layout: str) -> None:
    thumbs, poses = [], []
    if layout == "colmap":
        import pycolmap

        rec = pycolmap.Reconstruction(str(data / "sparse" / "0"))
        for im in sorted(rec.images.values(), key=lambda im: im.name):
            T_cw = np.vstack([im.cam_from_world().matrix(), [0, 0, 0, 1]])
            thumbs.append(thumb(_rgb(data / "images" / im.name)))
            poses.append(np.linalg.inv(T_cw))
    else:
        import simscenes

        ds = simscenes.load_dataset(data)  # labels are not used by this method
        for seq in ds.sequences("train"):
            for i, T in enumerate(ds.poses("train", seq)):
                thumbs.append(thumb(ds.frame("train", seq, i).rgb))
                poses.append(T)
    run.mkdir(parents=True, exist_ok=True)
    np.savez(run / "nearest.npz", thumbs=np.array(thumbs), poses=np.array(poses))


def queries(data: Path, layout: str) -> list[tuple[str, str, int, Path]]:
    """(split, seq, index, image path) of each frame to localize."""
    if layout == "colmap":
        names = [ln.split()[0] for ln in (data / "queries_with_intrinsics.txt").read_text().splitlines() if ln.strip()]
        return [(n.split("/")[0], n.split("/")[1], int(n.split("/")[2][6:12]), data / "images" / n) for n in names]
    q = json.loads((data / "queries.json").read_text())
    return [(q["split"], f["seq"], f["index"], data / f["image"]) for f in q["frames"]]


def localize(data: Path, run: Path, out: Path, layout: str) -> None:
    m = np.load(run / "nearest.npz")
    lines = ["# poses of nearest_frame.py"]
    for split, seq, index, image in queries(data, layout):
        t0 = time.perf_counter()
        best = int(np.argmax(m["thumbs"] @ thumb(_rgb(image))))
        ms = 1000 * (time.perf_counter() - t0)
        pose = " ".join(f"{v:.17g}" for v in m["poses"][best].ravel())
        lines.append(f"{split} {seq} {index} {pose} {ms:.3f}")
    out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("step", choices=["fit", "localize"])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--run", type=Path, required=True)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--layout", choices=["simscenes", "colmap"], default="simscenes")
    a = ap.parse_args()
    fit(a.data, a.run, a.layout) if a.step == "fit" else localize(a.data, a.run, a.out, a.layout)
