"""The Ray engine: render chunks on a Ray cluster, one renderer per actor, retried by Ray.

Planning stays in the driver (``generate``); each actor is a ``ChunkWorker`` (one renderer per
process, reused for every chunk it gets), restarted by Ray if its process or node dies
(``max_restarts=-1``) with its unfinished chunk retried (``max_task_retries=-1``): chunks write
their files atomically and deterministically, so a retry writes the same bytes. The output
folder must be visible to every node (a shared file system); that is checked before rendering.
"""

from __future__ import annotations

import logging
import os
import socket
import uuid
from pathlib import Path

from ..errors import GenerationError
from ..writer import ChunkWorker

log = logging.getLogger(__name__)


def _probe(address: str, timeout_s: float = 5.0) -> None:
    """Fail fast, with a clear error, when nothing listens at ``HOST:PORT`` (Ray itself retries
    for minutes before giving up)."""
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit():
        raise GenerationError(f"--address must be auto or HOST:PORT, got {address!r}")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as err:
        raise GenerationError(f"no Ray cluster answers at --address {address}: {err.strerror or err}") from None


class RayEngine:
    """``address``: ``None`` starts a new Ray instance on this machine (loopback only, even when
    a cluster runs here: join that one with ``auto``); ``auto`` or ``HOST:PORT`` joins a running
    cluster. ``workers``: actors (default: one per CPU of the cluster)."""

    name = "ray"

    def __init__(self, address: str | None = None):
        self.address = address
        if address not in (None, "auto"):
            _probe(address)  # before generate writes anything

    def _connect(self):
        import ray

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
        except (ConnectionError, RuntimeError, ValueError) as err:
            raise GenerationError(f"no Ray cluster answers at --address {self.address}: {err}") from None
        return ray

    def run(self, tasks: list, init_args: tuple, workers: int | None, on_done) -> None:
        """Render every task ``(root, sequence plan, frame indices)``; ``on_done(n)`` per chunk."""
        if not tasks:
            return
        ray = self._connect()
        try:
            cpus = int(ray.cluster_resources().get("CPU", 1))
            n = min(workers or cpus, len(tasks))
            env = {k: "1" for k in ("LP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
            Worker = ray.remote(num_cpus=1, max_restarts=-1, max_task_retries=-1)(ChunkWorker)
            scene_ref = ray.put(init_args[0])
            actors = [
                Worker.options(runtime_env={"env_vars": env}).remote(scene_ref, *init_args[1:], 1) for _ in range(n)
            ]
            self._check_shared(ray, actors, Path(tasks[0][0]))
            log.info("ray: %d actors on a cluster of %d CPUs, %d chunks", n, cpus, len(tasks))
            pool = ray.util.ActorPool(actors)
            for done in pool.map_unordered(lambda a, t: a.render.remote(*t), tasks):
                on_done(len(done))
        finally:
            ray.shutdown()

    @staticmethod
    def _check_shared(ray, actors, root: Path) -> None:
        probe = root / f".simscenes-probe-{uuid.uuid4().hex}"
        probe.write_text(str(os.getpid()))
        try:
            seen = ray.get([a.sees.remote(str(probe)) for a in actors])
        finally:
            probe.unlink(missing_ok=True)
        if not all(seen):
            raise GenerationError(
                f"{root} is not visible to {seen.count(False)} of {len(seen)} Ray workers: the output folder must "
                "be on a file system every node mounts at the same path (NFS, a cluster file system)"
            )
