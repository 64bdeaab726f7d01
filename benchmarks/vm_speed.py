"""This VM's raw speed, to state beside training times (VMs of one kind differ 1.6x): torch's
float32 matmul and 3x3 convolution throughput with the process's threads, and the median step
time of the network at the presets' sizes (forward + backward of the FCN alone, no data).

    python benchmarks/vm_speed.py [--out FILE]   # default benchmarks/results/vm_speed_<date>T<time>.json

An earlier reading is evidence that docs cite: an existing ``--out`` is refused, never overwritten.
"""

from __future__ import annotations

import argparse
import datetime
import platform
import time
from pathlib import Path

import torch

from simscenes.io import files
from simscenes_train.network import RelocNet


def _median_s(fn, reps: int) -> float:
    """Median wall time of ``fn`` over ``reps`` calls, after one warm-up call."""
    fn()
    t = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        t.append(time.perf_counter() - t0)
    return sorted(t)[len(t) // 2]


def _rate(fn, flops: float, reps: int = 10) -> float:
    return flops / _median_s(fn, reps) / 1e9


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    stamp = f"{datetime.datetime.now():%Y-%m-%dT%H%M%S}"
    ap.add_argument("--out", type=Path, default=Path(f"benchmarks/results/vm_speed_{stamp}.json"))
    a = ap.parse_args()
    if a.out.exists():
        raise SystemExit(f"vm_speed: {a.out} exists (an earlier reading that docs may cite); name another --out")
    torch.manual_seed(0)
    n = 1024
    x, y = torch.randn(n, n), torch.randn(n, n)
    matmul = _rate(lambda: x @ y, 2 * n**3)
    img = torch.randn(16, 64, 60, 80)
    conv = torch.nn.Conv2d(64, 64, 3, padding=1)
    with torch.no_grad():
        conv_rate = _rate(lambda: conv(img), 2 * 16 * 60 * 80 * 64 * 64 * 9)
    steps = {}
    for name, width in (("width 12 (cpu-small)", 12), ("width 16 (cpu-frozen's encoder)", 16)):
        net = RelocNet(width, 2.0, "batch")
        batch = torch.randn(16, 3, 120, 160)

        def step(net=net, batch=batch):
            c, d, w = net(batch)
            (c.square().mean() + d.mean() + w.mean()).backward()

        steps[name] = round(_median_s(step, 5), 3)
    out = {
        "cpu": platform.processor() or platform.machine(),
        "torch_threads": torch.get_num_threads(),
        "matmul_gflops": round(matmul, 1),
        "conv3x3_gflops": round(conv_rate, 1),
        "fcn_fwd_bwd_s_per_16x120x160": steps,
    }
    print(out)
    files.write_json(a.out, out)


if __name__ == "__main__":
    main()
