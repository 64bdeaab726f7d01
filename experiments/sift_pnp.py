"""The classical reference method (``sift-pnp``) on a dataset: mapping time, ms per query,
median errors and recalls, through the method interface (training view, query view, judge).

    python experiments/sift_pnp.py --data DS [DS2 ...] --out experiments/results/sift_pnp.json

Each dataset's map is built in a temporary folder (not cached), so the mapping time is measured.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import simscenes
from simscenes.bench.judge import judge
from simscenes.bench.methods.sift_pnp import SiftPnp
from simscenes.bench.methods.views import query_view, read_queries, training_view
from simscenes.io import files


def measure(data: Path) -> dict:
    ds = simscenes.load_dataset(data)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        m = SiftPnp()
        t0 = time.perf_counter()
        m.fit(training_view(data, tmp / "views"), tmp / "run", 0)
        mapping_s = time.perf_counter() - t0
        stats = files.read_json(tmp / "run" / "map.json")
        queries = read_queries(query_view(data, "test", tmp / "views"))
        t0 = time.perf_counter()
        poses = m.localize(queries, tmp / "run", tmp / "cell")
        wall = time.perf_counter() - t0
        r = judge(poses, data, "test", tmp / "cell")["estimators"][m.name]
    H, W = ds.image_size
    return {
        "data": str(data), "size": f"{W}x{H}", "train_frames": stats["frames"], "test_frames": r["frames"],
        "map_points": stats["points"], "mapping_s": round(mapping_s, 1), "ms_per_query": round(r["ms_per_frame"], 1),
        "localize_wall_s": round(wall, 1), "median_t_m": r["median_t_m"], "median_r_deg": r["median_r_deg"],
        "recall": r["recall"], "failures": r["failures"],
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", nargs="+", required=True)
    ap.add_argument("--out", default="experiments/results/sift_pnp.json")
    a = ap.parse_args()
    rows = []
    for d in a.data:
        rows.append(measure(Path(d)))
        print(rows[-1], flush=True)
    files.write_json(a.out, {"command": "python experiments/sift_pnp.py --data " + " ".join(a.data), "rows": rows})


if __name__ == "__main__":
    main()
