"""The Ray engine: workers are Ray actors on a cluster, restarted by Ray when they die.

Each actor builds one worker (``Workers.factory``) and is given task after task
(``ray.util.ActorPool``); Ray restarts a dead actor (``max_restarts=-1``) and re-runs its task
(``max_task_retries``: ``Workers.retries`` times), so tasks must be safe to run twice (atomic,
deterministic writes). A task whose worker dies every time (a frame that runs a node out of
memory, a crash in a native library) ends the map with an ``EngineError`` after those retries.

Ray clusters use token authentication (Ray's default): every node and client needs the
cluster's token, in ``~/.ray/auth_token`` or the file ``RAY_AUTH_TOKEN_PATH`` names. A client
without it (or with another one) is refused when the engine is entered, before the caller
writes anything. Without an address the engine starts a Ray instance of this machine alone
(loopback only); Ray then creates ``~/.ray/auth_token`` if no token exists yet.
"""

from __future__ import annotations

import importlib.util
import logging
import os
import socket
import uuid
from collections.abc import Iterator, Sequence
from pathlib import Path

from ..errors import EngineError
from .base import THREAD_ENV, Workers, build_worker, call

log = logging.getLogger(__name__)

FAULT_ENV = ("SIMSCENES_FAULT", "SIMSCENES_FAULT_ONCE")
TOKEN_HELP = (
    "copy the cluster's token (`ray get-auth-token` on its head node) to ~/.ray/auth_token on this machine, "
    "or point RAY_AUTH_TOKEN_PATH at a file holding it"
)


def _host_port(address: str) -> tuple[str, int]:
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit():
        raise EngineError(f"--address must be auto or HOST:PORT, got {address!r}")
    return host, int(port)


def _probe(address: str, timeout_s: float = 5.0) -> None:
    """Fail fast, with a clear error, when nothing listens at ``HOST:PORT`` (Ray itself retries
    for minutes before giving up)."""
    host, port = _host_port(address)
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
    except OSError as err:
        raise EngineError(f"no Ray cluster answers at --address {address}: {err.strerror or err}") from None


class _Actor:
    """What each Ray actor holds: the worker built from a ``Workers`` spec."""

    def __init__(self, spec: Workers):
        self.spec = spec
        self.worker = build_worker(spec, spec.cpus)

    def run(self, task: tuple):
        return call(self.worker, self.spec, task)


def _sees(path: str) -> bool:
    return Path(path).is_file()


class RayEngine:
    """``address``: ``None`` starts a new Ray instance on this machine (loopback only, even when
    a cluster runs here: join that one with ``auto``); ``auto`` or ``HOST:PORT`` joins a running
    cluster. ``map``'s ``workers``: actors (default: as many as the cluster's CPUs hold)."""

    name = "ray"

    def __init__(self, address: str | None = None):
        if address not in (None, "auto"):
            _host_port(address)  # a malformed address first: it is the user's to fix either way
        if importlib.util.find_spec("ray") is None:
            raise EngineError("the ray engine needs Ray, an optional extra: pip install 'simscenes[ray]'")
        self.address = address
        if address not in (None, "auto"):
            _probe(address)
        self.ray = None

    def __enter__(self) -> RayEngine:
        import ray
        from ray.exceptions import AuthenticationError

        try:
            if self.address is None:  # a new Ray instance of this machine alone, on loopback only
                ray.init(
                    address="local",
                    include_dashboard=False,
                    logging_level=logging.WARNING,
                    log_to_driver=False,
                    _node_ip_address="127.0.0.1",
                )
            else:
                ray.init(address=self.address, logging_level=logging.WARNING, log_to_driver=False)
        except AuthenticationError as err:
            why = str(err).split(". ")[0]
            raise EngineError(f"the Ray cluster at {self.address} refused this client ({why}): {TOKEN_HELP}") from None
        except (ConnectionError, RuntimeError, ValueError) as err:
            raise EngineError(f"no Ray cluster answers at --address {self.address}: {err}") from None
        self.ray = ray
        return self

    def __exit__(self, *exc) -> None:
        if self.ray is not None:
            self.ray.shutdown()
            self.ray = None

    def _need(self):
        if self.ray is None:
            raise RuntimeError("RayEngine used outside its `with` block")
        return self.ray

    def resources(self) -> dict[str, float]:
        res = self._need().cluster_resources()
        return {"CPU": float(res.get("CPU", 0)), "GPU": float(res.get("GPU", 0))}

    def check_shared(self, folder: Path) -> None:
        """A probe file written here must be visible from every alive node of the cluster."""
        ray = self._need()
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        probe = Path(folder) / f".simscenes-probe-{uuid.uuid4().hex}"
        probe.write_text(str(os.getpid()))
        try:
            sees = ray.remote(num_cpus=0)(_sees)
            nodes = [n["NodeID"] for n in ray.nodes() if n["Alive"]]
            seen = ray.get(
                [sees.options(scheduling_strategy=NodeAffinitySchedulingStrategy(n, soft=False)).remote(str(probe))
                 for n in nodes]
            )  # fmt: skip
        finally:
            probe.unlink(missing_ok=True)
        if not all(seen):
            raise EngineError(
                f"{folder} is not visible to {seen.count(False)} of {len(seen)} Ray nodes: the output folder must "
                "be on a file system every node mounts at the same path (NFS, a cluster file system)"
            )

    def map(self, spec: Workers, tasks: Sequence[tuple], workers: int | None = None) -> Iterator:
        if not tasks:
            return
        ray = self._need()
        res = self.resources()
        fits = int(res["CPU"] // max(spec.cpus, 1)) if spec.cpus else len(tasks)
        n = max(1, min(workers or fits or 1, len(tasks)))
        env = {k: str(max(spec.cpus, 1)) for k in THREAD_ENV}
        env.update({k: os.environ[k] for k in FAULT_ENV if k in os.environ})  # faults.py reaches the workers
        Actor = ray.remote(
            num_cpus=spec.cpus, num_gpus=spec.gpus, max_restarts=-1, max_task_retries=spec.retries
        )(_Actor)  # fmt: skip
        spec_ref = ray.put(spec)  # one copy in the object store, whatever the number of actors
        actors = [Actor.options(runtime_env={"env_vars": env}).remote(spec_ref) for _ in range(n)]
        log.info("ray: %d actors (%d CPU, %d GPU each), %d tasks", n, spec.cpus, spec.gpus, len(tasks))
        try:
            yield from ray.util.ActorPool(actors).map_unordered(lambda a, t: a.run.remote(t), list(tasks))
        except ray.exceptions.RayActorError:
            raise EngineError(
                f"a Ray worker died {spec.retries + 1} times running the same task (killed, out of memory, or a crash "
                "its task causes: see the Ray logs of its node); the work finished so far is complete and kept: "
                "run the same command again to resume"
            ) from None
        finally:
            for a in actors:
                ray.kill(a)
