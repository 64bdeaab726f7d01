"""Generation on the engines, side by side in one run: local (2 worker processes) vs Ray on the
same cores (one node, 2 CPUs) vs Ray on two loopback nodes (1 CPU each).

Usage (root: the clusters run in a loopback-only network namespace, as in the tests):
    python benchmarks/scale.py [--size 640x480] [--frames 60]
Writes benchmarks/results/scale.json. Each figure is the wall time of the whole `simscenes
generate` command (imports, planning, worker start-up included; cluster start-up excluded),
on the same indoor.yaml frames, and every output is checked byte-identical to the local one.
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--frames", type=int, default=100, help="frames per sequence (2 train + 1 test)")
    args = ap.parse_args()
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
    out = {
        "machine": f"{platform.node()} {platform.machine()} {os.cpu_count()} cores",
        "date": time.strftime("%Y-%m-%d"),
        "command": f"python benchmarks/scale.py --size {args.size} --frames {args.frames}",
        "frames": n,
        "seconds": secs,
        "fps": {k: n / v for k, v in secs.items()},
        "ray_over_local": {k: secs[k] / secs["local"] for k in ("ray1", "ray2")},
        "bytes_identical": True,
    }
    print(json.dumps(out, indent=1))
    (ROOT / "benchmarks/results/scale.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
