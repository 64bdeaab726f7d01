"""Distinctiveness of indoor rooms, config version 1 against version 2 (issue: rooms that look like
rooms): the shares of SIFT ratio matches joining wrong places and of wrong nearest descriptors
(``simscenes.io.distinctiveness``), on rooms no config uses, at 320x240.

    python experiments/distinctiveness.py --seeds 4242 5151 6262 --out experiments/results/distinctiveness.json
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SETS = [
    "camera.width=320",
    "camera.height=240",
    "trajectory.train.sequences=4",
    "trajectory.train.frames=48",
    "trajectory.test.frames=4",
]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", required=True)
    ap.add_argument("--looks", nargs="+", default=["version=1", "version=2"], help="--set lists, ';'-separated")
    ap.add_argument("--pairs", type=int, default=48)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--keep", type=Path, help="keep the datasets under this folder")
    a = ap.parse_args()
    from simscenes.io import distinctiveness as dd
    from simscenes.io.formats import load_dataset

    rows = []
    root = a.keep or Path(tempfile.mkdtemp())
    for seed in a.seeds:
        for look in a.looks:
            extra = [s for s in look.split(";") if s]
            out = root / f"s{seed}_{'_'.join(extra).replace('=', '')}"
            if not (out / "dataset.json").is_file():
                cmd = [
                    str(Path(sys.executable).with_name("simscenes")),
                    "generate",
                    "indoor",
                    "--seed",
                    str(seed),
                    "--out",
                    str(out),
                    "--quiet",
                ]
                for s in SETS + extra:
                    cmd += ["--set", s]
                subprocess.run(cmd, check=True)
            t = time.time()
            fig = dd.of_dataset(load_dataset(out), limit=a.pairs)
            rows.append({"seed": seed, "look": look, **(fig or {}), "seconds": round(time.time() - t, 2)})
            print(json.dumps(rows[-1]), flush=True)
    a.out.write_text(json.dumps({"sets": SETS, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
