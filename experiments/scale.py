"""Scale-out costs, each side by side in one run.

generate: local (2 worker processes) vs Ray on the same cores (one node, 2 CPUs) vs Ray on two
loopback nodes (1 CPU each). Each figure is the wall time of the whole `simscenes generate`
command (imports, planning, worker start-up included; cluster start-up excluded), on the same
indoor.yaml frames, and every output is checked byte-identical to the local one.

ddp: s/step of one training run with 1 vs 2 processes (`simscenes train --nproc`, gloo) on the
same global batch (cpu-small preset, 2 x 8 frames at 120x160, norm group: torch's SyncBatchNorm
runs on GPUs only), median over the steps after the first 5.

Usage (root: the clusters run in a loopback-only network namespace, as in the tests):
    python experiments/scale.py [--part generate|ddp|all] [--size 640x480] [--frames 100]
Writes (merges into) experiments/results/scale.json.
"""

from __future__ import annotations

import argparse
import filecmp
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent

SCRIPT = """
set -e
ip link set lo up
export RAY_USAGE_STATS_ENABLED=0
t() {{ s=$(date +%s%N); "$@" > /dev/null 2>&1; e=$(date +%s%N); echo $(( (e - s) / 1000000 )); }}
echo local $(t {sim} --out {w}/local --engine local --workers 2)
{bin}/ray start --head --node-ip-address=127.0.0.1 --port=6390 --num-cpus=2 --temp-dir={w}/r \\
  --include-dashboard=false > /dev/null 2>&1
echo ray1 $(t {sim} --out {w}/ray1 --engine ray --address 127.0.0.1:6390)
{bin}/ray stop --force > /dev/null 2>&1
{bin}/ray start --head --node-ip-address=127.0.0.1 --port=6391 --num-cpus=1 --temp-dir={w}/r \\
  --include-dashboard=false > /dev/null 2>&1
{bin}/ray start --address=127.0.0.1:6391 --node-ip-address=127.0.0.1 --num-cpus=1 --temp-dir={w}/r > /dev/null 2>&1
echo ray2 $(t {sim} --out {w}/ray2 --engine ray --address 127.0.0.1:6391)
"""


def ddp(steps: int) -> dict:
    """s/step with 1 and 2 processes on one global batch; the two runs' losses agree."""
    import csv

    import numpy as np

    with tempfile.TemporaryDirectory() as d:
        sim = [str(BIN / "simscenes")]
        sets = ["--set", "trajectory.train.frames=24", "--set", "trajectory.test.frames=8"]
        data = f"{d}/ds"
        subprocess.run(
            [*sim, "generate", f"{ROOT}/configs/scenes/indoor.yaml", "--out", data, "--quiet", *sets], check=True
        )
        train = [*sim, "train", f"{ROOT}/configs/train/cpu-small.yaml", "--data", data, "--quiet"]
        train += [a for v in (f"steps={steps}", "norm=group", "eval_every=0", "device=cpu") for a in ("--set", v)]
        out = {}
        for n in (1, 2):
            subprocess.run([*train, "--out", f"{d}/run{n}", "--nproc", str(n)], check=True, capture_output=True)
            with open(f"{d}/run{n}/losses.csv") as f:
                rows = list(csv.DictReader(f))
            out[n] = (np.diff([float(r["seconds"]) for r in rows])[5:], [float(r["total"]) for r in rows])
    return {
        "command_preset": "cpu-small, norm group, 2 x 8 at 120x160",
        "steps": steps,
        "s_per_step": {f"{n}_proc": float(np.median(out[n][0])) for n in out},
        "two_over_one": float(np.median(out[2][0]) / np.median(out[1][0])),
        "first_total_loss_rel_diff": abs(out[2][1][0] - out[1][1][0]) / out[1][1][0],
    }


def generation(args) -> dict:
    w, h = map(int, args.size.split("x"))
    sets = (
        f"--set camera.width={w} --set camera.height={h} --set trajectory.train.sequences=2 "
        f"--set trajectory.train.frames={args.frames} --set trajectory.test.sequences=1 "
        f"--set trajectory.test.frames={args.frames}"
    )
    n = 3 * args.frames
    with tempfile.TemporaryDirectory() as d:
        sim = f"{BIN}/simscenes generate {ROOT}/configs/scenes/indoor.yaml --quiet {sets}"
        script = Path(d) / "run.sh"
        script.write_text(SCRIPT.format(bin=BIN, sim=sim, w=d))
        r = subprocess.run(
            ["unshare", "--net", "--pid", "--fork", "--mount-proc", "bash", str(script)],
            capture_output=True,
            text=True,
            timeout=3600,
        )
        if r.returncode != 0:
            raise SystemExit(r.stdout + r.stderr)
        secs = {k: int(ms) / 1000 for k, ms in (line.split() for line in r.stdout.splitlines() if line.strip())}
        for k in ("ray1", "ray2"):
            files = [str(p.relative_to(Path(d) / "local")) for p in (Path(d) / "local").rglob("*") if p.is_file()]
            _, bad, err = filecmp.cmpfiles(Path(d) / "local", Path(d) / k, files, shallow=False)
            assert not bad and not err, (k, bad[:3], err[:3])
    return {
        "command": f"python experiments/scale.py --part generate --size {args.size} --frames {args.frames}",
        "frames": n,
        "seconds": secs,
        "fps": {k: n / v for k, v in secs.items()},
        "ray_over_local": {k: secs[k] / secs["local"] for k in ("ray1", "ray2")},
        "bytes_identical": True,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--part", choices=["generate", "ddp", "all"], default="all")
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--frames", type=int, default=100, help="frames per sequence (2 train + 1 test)")
    ap.add_argument("--steps", type=int, default=40, help="training steps per DDP run")
    args = ap.parse_args()
    path = ROOT / "experiments/results/scale.json"
    res = json.loads(path.read_text()) if path.exists() else {}
    res = res if "generate" in res else {"generate": res} if res else {}
    machine = {
        "machine": f"{platform.node()} {platform.machine()} {os.cpu_count()} cores",
        "date": time.strftime("%Y-%m-%d"),
    }
    if args.part in ("generate", "all"):
        res["generate"] = {**machine, **generation(args)}
    if args.part in ("ddp", "all"):
        res["ddp"] = {
            **machine,
            "command": f"python experiments/scale.py --part ddp --steps {args.steps}",
            **ddp(args.steps),
        }
    print(json.dumps(res, indent=1))
    path.write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
