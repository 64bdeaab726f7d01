"""The Ray engine on a real two-node cluster, on loopback only, with token authentication on.

Each test runs one shell script inside new network and PID namespaces (``unshare --net --pid
--fork --mount-proc``): the only interface is loopback, so every socket of the cluster is on
127.0.0.1 (checked), and when the script ends the kernel ends every process it started (the
head, the second node, the workers), so nothing outlives the test. The cluster uses Ray's
token authentication with a token of the test session's own (``RAY_AUTH_TOKEN_PATH`` in a
temporary folder; HOME is an empty temporary folder too, so nothing reads or writes the user's
``~/.ray``), and no GPU (``--num-gpus=0``), so a GPU host tests the same thing. Faults are
injected at chosen writes (``SIMSCENES_FAULT``), not raced against timers.
"""

from __future__ import annotations

import os
import secrets
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import pytest
from conftest import REPO, TINY, same_tree, tiny_config

from simscenes.errors import EngineError
from simscenes.generate import generate

BIN = Path(sys.executable).parent
CAN_UNSHARE = (
    shutil.which("unshare")
    and subprocess.run(["unshare", "--net", "--pid", "--fork", "--mount-proc", "true"], capture_output=True).returncode
    == 0
)
pytestmark = [
    pytest.mark.ray,
    pytest.mark.skipif(not CAN_UNSHARE, reason="needs root for network and PID namespaces (unshare)"),
]

PRELUDE = """
set -e
ip link set lo up
export RAY_USAGE_STATS_ENABLED=0
wait_nodes() {{  # N PORT: until N nodes of the cluster at PORT are alive (60 s at most)
  {bin}/python - "$1" "$2" <<'PY'
import logging, sys, time
import ray
ray.init(address=f"127.0.0.1:{{sys.argv[2]}}", logging_level=logging.ERROR)
for _ in range(600):
    alive = sum(n["Alive"] for n in ray.nodes())
    if alive >= int(sys.argv[1]):
        print("NODES", alive)
        sys.exit(0)
    time.sleep(0.1)
sys.exit(f"only {{alive}} of {{sys.argv[1]}} nodes joined in 60 s")
PY
}}
"""
START = """
{bin}/ray start --head --node-ip-address=127.0.0.1 --port=6380 --num-cpus=1 --num-gpus=0 --temp-dir={tmp} \
  --include-dashboard=false > {log}/head.log 2>&1
{bin}/ray start --address=127.0.0.1:6380 --node-ip-address=127.0.0.1 --num-cpus=1 --num-gpus=0 --temp-dir={tmp} \
  > {log}/node2.log 2>&1
wait_nodes 2 6380
"""


@pytest.fixture(scope="module")
def auth(tmp_path_factory):
    """A cluster token of this module's own and an empty HOME (the user's ~/.ray is never used)."""
    d = tmp_path_factory.mktemp("ray-auth")
    (d / "token").write_text(secrets.token_hex(32))
    (d / "home").mkdir()
    return d


def _in_loopback_namespace(
    script: str, tmp_path: Path, auth: Path, timeout: int = 600, start: bool = True
) -> subprocess.CompletedProcess:
    """Run the cluster set-up (unless ``start`` is False) and ``script`` in new network and PID
    namespaces; Ray's files go to a temporary folder of the test's own (short: Ray's socket
    paths have a length limit). ``{tmp}`` in ``script`` names that folder."""
    tmp = tempfile.mkdtemp(prefix="ray", dir="/tmp")
    body = PRELUDE.format(bin=BIN) + (START.format(bin=BIN, log=tmp_path, tmp=tmp) if start else "")
    body += textwrap.dedent(script).replace("{tmp}", tmp) + f"\nss -ltnH > {tmp_path}/sockets.txt\n"
    path = tmp_path / "run.sh"
    path.write_text(body)
    env = {**os.environ, "HOME": str(auth / "home"), "RAY_AUTH_TOKEN_PATH": str(auth / "token")}
    env.pop("RAY_AUTH_MODE", None)
    try:
        return subprocess.run(
            ["unshare", "--net", "--pid", "--fork", "--mount-proc", "bash", str(path)],
            capture_output=True,
            text=True,
            timeout=timeout,
            env=env,
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _assert_loopback_only(tmp_path: Path) -> None:
    sockets = (tmp_path / "sockets.txt").read_text().split("\n")
    local = [line.split()[3] for line in sockets if line.strip()]
    assert local, "the cluster listened on nothing?"
    outside = [a for a in local if not (a.startswith("127.") or a.startswith("[::ffff:127.") or a.startswith("[::1]"))]
    assert not outside, f"cluster sockets outside 127.0.0.0/8: {outside}"


def test_a_two_node_cluster_writes_the_same_bytes_as_local(tiny_dataset, tmp_path, auth):
    out = tmp_path / "ray"
    r = _in_loopback_namespace(
        f"{BIN}/simscenes generate {TINY} --out {out} --engine ray --address 127.0.0.1:6380 --quiet\n", tmp_path, auth
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "NODES 2" in r.stdout
    _assert_loopback_only(tmp_path)
    same_tree(tiny_dataset, out)
    assert not (auth / "home" / ".ray").exists(), "Ray wrote into HOME"


def test_a_client_without_the_clusters_token_is_refused_before_anything_is_written(tmp_path, auth):
    """No token (an empty HOME, no RAY_AUTH_TOKEN_PATH), then another cluster's token: both are
    our one-line error naming the fix, exit code 2, and no output folder."""
    out = tmp_path / "refused"
    wrong = tmp_path / "wrong-token"
    wrong.write_text(secrets.token_hex(32))
    gen = f"{BIN}/simscenes generate {TINY} --out {out} --engine ray --address 127.0.0.1:6380 --quiet"
    script = f"""
    mkdir -p {tmp_path}/nohome
    env -u RAY_AUTH_TOKEN_PATH HOME={tmp_path}/nohome {gen} 2> {tmp_path}/none.err || echo NONE_EXIT=$?
    RAY_AUTH_TOKEN_PATH={wrong} {gen} 2> {tmp_path}/wrong.err || echo WRONG_EXIT=$?
    """
    r = _in_loopback_namespace(script, tmp_path, auth)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "NONE_EXIT=2" in r.stdout and "WRONG_EXIT=2" in r.stdout, r.stdout
    for name in ("none.err", "wrong.err"):
        # (Ray's C++ core may log a line first: the namespace has no route out to find its IP)
        ours = [line for line in (tmp_path / name).read_text().splitlines() if line.startswith("error:")]
        assert len(ours) == 1 and ours[0].startswith("error: the Ray cluster at 127.0.0.1:6380 refused this client")
        assert "ray get-auth-token" in ours[0] and "RAY_AUTH_TOKEN_PATH" in ours[0], ours
    assert not out.exists()


def test_a_killed_ray_worker_is_retried_and_the_dataset_is_complete_and_identical(tmp_path, auth):
    """A render worker kills itself at its 12th write (once in the cluster: Ray restarts it with
    the same environment); Ray retries its chunk and the dataset is the local one."""
    sets = "--set trajectory.train.frames=40 --set trajectory.test.frames=16"
    ref = generate_ref(tmp_path, sets)
    out = tmp_path / "ray"
    fired = tmp_path / "fault-fired"
    script = f"""
    SIMSCENES_FAULT=write:12:kill SIMSCENES_FAULT_ONCE={fired} \\
      {BIN}/simscenes generate {TINY} --out {out} --engine ray --address 127.0.0.1:6380 --quiet {sets}
    """
    r = _in_loopback_namespace(script, tmp_path, auth)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert fired.is_file(), "no worker was killed"
    same_tree(ref, out)


def test_a_chunk_that_kills_its_worker_every_time_stops_with_a_clear_error_and_resumes(tmp_path, auth):
    """Every render worker kills itself at its 2nd colour image, so every retry of a chunk dies
    too: the run stops after Ray's retries with our one-line error (it looped forever before),
    and the same command without the fault completes the dataset, identical to the local one."""
    ref = generate_ref(tmp_path, "")
    out = tmp_path / "ray"
    gen = f"{BIN}/simscenes generate {TINY} --out {out} --engine ray --address 127.0.0.1:6380 --quiet"
    script = f"""
    SIMSCENES_FAULT='write:2:kill:*.color.png' timeout 300 {gen} 2> {tmp_path}/poison.err || echo POISON_EXIT=$?
    {gen}
    """
    r = _in_loopback_namespace(script, tmp_path, auth)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "POISON_EXIT=2" in r.stdout, r.stdout[-2000:]  # 124: still looping when timeout stopped it
    ours = [line for line in (tmp_path / "poison.err").read_text().splitlines() if line.startswith("error:")]
    assert len(ours) == 1 and ours[0].startswith("error: a Ray worker died 4 times running the same task"), ours
    assert "run the same command again to resume" in ours[0]
    same_tree(ref, out)


def generate_ref(tmp_path: Path, sets: str) -> Path:
    overrides = [s for s in sets.replace("--set ", "").split()]
    return generate(tiny_config(*overrides), tmp_path / "local", progress=False)


def test_an_output_folder_the_nodes_do_not_share_is_refused(tmp_path, auth):
    """A second node that mounts another file system at the output path (here: its own tmpfs on
    the same path, through a mount namespace) is detected before any frame is rendered."""
    out = tmp_path / "out"
    out.mkdir()
    script = f"""
    {BIN}/ray start --head --node-ip-address=127.0.0.1 --port=6381 --num-cpus=1 --num-gpus=0 --temp-dir={{tmp}} \\
      --include-dashboard=false > /dev/null 2>&1
    unshare --mount bash -c "mount -t tmpfs tmpfs {out} && {BIN}/ray start --address=127.0.0.1:6381 \\
      --node-ip-address=127.0.0.1 --num-cpus=1 --num-gpus=0 --temp-dir={{tmp}} --block" > /dev/null 2>&1 &
    wait_nodes 2 6381
    {BIN}/simscenes generate {TINY} --out {out}/ds --engine ray --address 127.0.0.1:6381 --workers 2 --quiet \\
      && echo UNEXPECTED_SUCCESS || echo EXIT=$?
    """
    r = _in_loopback_namespace(script, tmp_path, auth, start=False)
    assert "NODES 2" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
    assert "EXIT=2" in r.stdout and "not visible to 1 of 2 Ray nodes" in r.stderr, r.stdout[-2000:] + r.stderr[-2000:]
    assert not list((out / "ds").rglob("*.meta.json"))


def test_an_address_nothing_answers_at_is_a_clear_error_and_writes_nothing(tmp_path):
    with pytest.raises(EngineError, match="no Ray cluster answers at --address 127.0.0.1:9"):
        generate(tiny_config(), tmp_path / "x", engine="ray", address="127.0.0.1:9", progress=False)
    assert not (tmp_path / "x").exists()


def test_a_run_resumes_across_engines_both_ways(tiny_dataset, tmp_path, auth):
    """Started locally and killed, finished on Ray; started on Ray and frozen mid-way (a worker
    hangs at its 12th write, once), then killed, and finished locally."""
    a, b = tmp_path / "local-then-ray", tmp_path / "ray-then-local"
    hung = tmp_path / "hung"
    ray_gen = f"{BIN}/simscenes generate {TINY} --engine ray --address 127.0.0.1:6380 --quiet --out"
    script = f"""
    SIMSCENES_FAULT=write:40:kill {BIN}/simscenes generate {TINY} --out {a} --quiet || echo LOCAL_KILLED
    {ray_gen} {a}
    SIMSCENES_FAULT=write:12:hang SIMSCENES_FAULT_ONCE={hung} {ray_gen} {b} &
    gen=$!
    for k in $(seq 1200); do [ -f {hung} ] && break; sleep 0.05; done
    [ -f {hung} ] && kill -9 $gen && echo RAY_KILLED
    wait $gen || true
    """
    r = _in_loopback_namespace(script, tmp_path, auth)
    assert r.returncode == 0 and "LOCAL_KILLED" in r.stdout and "RAY_KILLED" in r.stdout, r.stdout + r.stderr[-2000:]
    assert files_complete(b) is False
    generate(tiny_config(), b, progress=False)  # finished by the local engine
    same_tree(tiny_dataset, a)
    same_tree(tiny_dataset, b)


def files_complete(root: Path) -> bool:
    from simscenes.io import files

    return files.read_json(root / "dataset.json")["status"] == "complete"


def _rows(folder: Path) -> list[dict]:
    import csv

    with open(folder / "results.csv") as f:
        return [{k: v for k, v in row.items() if "ms" not in k} for row in csv.DictReader(f)]


def test_a_quick_sweep_on_ray_reports_the_same_numbers_as_local(tmp_path, auth):
    """Two cells that share one training run (occlusion settings differ only at evaluation), a
    second variant and an external command method: datasets through the Ray engine, one Ray task
    per run, 2 CPUs and 2 torch threads per cell as the local run is given here (float paths
    depend on the thread count); results.csv equal, timings aside."""
    import torch

    from simscenes.bench.ablate import Sweep

    sweep = REPO / "configs/ablations/occlusion.yaml"
    example = REPO / "examples/command_method/nearest-frame.yaml"  # an external command method, too
    pick = ["--setting", "cov00", "--setting", "cov20", "--methods", f"scr-paper,{example}"]
    local = tmp_path / "local"
    threads = torch.get_num_threads()
    torch.set_num_threads(2)  # what each Ray cell gets (--cell-cpus 2), whatever this machine's cores
    try:
        methods = ["scr-paper", str(example)]
        Sweep(sweep, local, "quick", progress=False, settings=["cov00", "cov20"], methods=methods).run()
    finally:
        torch.set_num_threads(threads)
    out = tmp_path / "ray"
    script = f"""
    {BIN}/ray start --head --node-ip-address=127.0.0.1 --port=6382 --num-cpus=2 --num-gpus=0 --temp-dir={{tmp}} \\
      --include-dashboard=false > /dev/null 2>&1
    {BIN}/simscenes ablate {sweep} --out {out} --quick --quiet {" ".join(pick)} --engine ray \\
      --address 127.0.0.1:6382 --cell-cpus 2 > /dev/null
    """
    r = _in_loopback_namespace(script, tmp_path, auth, timeout=900, start=False)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    ok = [row for row in _rows(local) if row["status"] == "ok"]
    assert ok and _rows(out) == _rows(local)
    assert {row["method"] for row in ok} == {"scr-paper", "nearest-frame", "nearest-position", "nearest-pose"}
    assert len(list((out / "runs").iterdir())) == len(list((local / "runs").iterdir()))  # shared runs trained once


def test_a_sweep_asking_for_a_gpu_the_cluster_lacks_is_refused(tmp_path, auth):
    import yaml

    cfg = yaml.safe_load((REPO / "configs/ablations/occlusion.yaml").read_text())
    for v in cfg["variants"]:
        v.setdefault("train", {})["device"] = "cuda"
    cfg.update(
        scene=str(REPO / "configs/scenes" / Path(cfg["scene"]).name),
        train=str(REPO / "configs/train" / Path(cfg["train"]).name),
    )
    sweep = tmp_path / "gpu.yaml"
    sweep.write_text(yaml.safe_dump(cfg))
    out = tmp_path / "out"
    r = _in_loopback_namespace(
        f"{BIN}/simscenes ablate {sweep} --out {out} --quick --quiet --setting cov00 --engine ray "
        "--address 127.0.0.1:6380 || echo EXIT=$?\n",
        tmp_path,
        auth,
    )
    assert "EXIT=2" in r.stdout and "has no GPU" in r.stderr, r.stdout[-2000:] + r.stderr[-2000:]
    assert not list(out.glob("runs/*/checkpoint.pt")) and not list(out.glob("datasets/*/*/*/*.meta.json"))


def test_a_frozen_encoder_sweep_on_ray_trains_the_frozen_regime_as_local_does(tmp_path, auth):
    """``--encoder pretrained`` reaches the Ray tasks: the cell trains heads on the shipped
    encoder, with the numbers of a local run at the same one torch thread per cell."""
    import json

    import torch

    from simscenes.bench.ablate import Sweep
    from simscenes_train.encoder import regime

    sweep = REPO / "configs/ablations/sparsity.yaml"
    local = tmp_path / "local"
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        Sweep(
            sweep, local, "quick", progress=False, settings=["dense"], variants=["full"], regime=regime("pretrained")
        ).run()
    finally:
        torch.set_num_threads(threads)
    out = tmp_path / "ray"
    r = _in_loopback_namespace(
        f"{BIN}/simscenes ablate {sweep} --out {out} --quick --quiet --setting dense --variant full "
        "--encoder pretrained --engine ray --address 127.0.0.1:6380 --cell-cpus 1 > /dev/null\n",
        tmp_path,
        auth,
    )
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    rows = _rows(out)
    assert [row["status"] for row in rows if row["setting"] == "dense" and row["variant"] == "full"] == ["ok"]
    assert rows == _rows(local)
    (cfg,) = [json.loads(p.read_text()) for p in (out / "runs").glob("*/train_config.json")]
    assert cfg["encoder"] == "pretrained"
