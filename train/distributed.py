"""One training run over N processes with torch.distributed (DDP); launched by torchrun.

The global batch of K sequences x N frames is split by sequence: rank r of W takes sequences
r*K/W .. (r+1)*K/W - 1 (K must be a multiple of W). Each rank predicts its frames' poses; the
poses are gathered across ranks with the autograd-aware ``all_gather`` so the pose, along- and
across-sequence terms see the whole K x N batch on every rank. With DDP's gradient average
(divide by W) and the gather's backward (sum over ranks), the gradient equals the one-process
gradient when each rank's L3D/LD share is scaled by W (see ``Trainer.losses``).

``simscenes train --nproc N`` is torchrun on this machine (``launch``); on a cluster, call
torchrun yourself (docs/CLUSTER.md). gloo on CPU, nccl on GPU.
"""

from __future__ import annotations

import gc
import os
import sys
import uuid
import warnings
from dataclasses import dataclass

import torch
import torch.distributed as dist
from torch.distributed.nn.functional import all_gather

from simscenes.errors import TrainingError

from .config import TrainConfig


@dataclass(frozen=True)
class Group:
    """Where this process sits: rank of world, and its device."""

    rank: int = 0
    world: int = 1
    device: torch.device = torch.device("cpu")

    @property
    def main(self) -> bool:
        return self.rank == 0

    def gather(self, x_BD: torch.Tensor) -> torch.Tensor:
        """Rows of every rank, rank-major, differentiable (identity for one process)."""
        if self.world == 1:
            return x_BD
        with warnings.catch_warnings():  # deprecated for a private successor; still the public API
            warnings.simplefilter("ignore", FutureWarning)
            return torch.cat(all_gather(x_BD), 0)

    def total(self, x: torch.Tensor) -> torch.Tensor:
        """Sum over ranks of a detached tensor (counts, logged sums)."""
        if self.world == 1:
            return x
        x = x.detach().clone()
        dist.all_reduce(x)
        return x

    def shard(self, rows):
        """This rank's contiguous share of a sequence-major batch: whole sequences when the
        batch's K sequences are a multiple of the world size (``check_split``)."""
        per = len(rows) // self.world
        return rows[self.rank * per : (self.rank + 1) * per]


def check_split(cfg: TrainConfig, world: int, device: str) -> None:
    """Refuse a process count the batch cannot be split over (before anything is written)."""
    K = cfg.sequences_per_batch
    if world < 1:
        raise TrainingError(f"--nproc must be >= 1, got {world}")
    if world > K:
        raise TrainingError(
            f"--nproc {world} is larger than the batch's {K} sequences (sequences_per_batch): "
            "each process trains whole sequences"
        )
    if K % world:
        raise TrainingError(f"sequences_per_batch = {K} cannot be split evenly over {world} processes")
    if world > 1 and cfg.norm == "batch" and device == "cpu":
        raise TrainingError(
            "norm: batch over several processes needs SyncBatchNorm, which torch runs on GPUs only; "
            "on CPU use one process, or norm: group / none"
        )
    if device == "cuda" and world > torch.cuda.device_count():
        raise TrainingError(f"--nproc {world} processes need {world} GPUs; {torch.cuda.device_count()} visible")


def resolve_device(name: str) -> str:
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise TrainingError("device 'cuda' requested but no GPU is available")
    return name


def from_env(cfg: TrainConfig) -> Group:
    """The process group torchrun describes in the environment (one process when it does not)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    kind = resolve_device(cfg.device)
    if world == 1:
        return Group(0, 1, torch.device(kind))
    check_split(cfg, world, kind)
    local = int(os.environ.get("LOCAL_RANK", "0"))
    device = torch.device("cuda", local) if kind == "cuda" else torch.device("cpu")
    if kind == "cuda":
        torch.cuda.set_device(device)
    if not dist.is_initialized():
        dist.init_process_group("nccl" if kind == "cuda" else "gloo")
    return Group(dist.get_rank(), dist.get_world_size(), device)


def finish(group: Group) -> None:
    """Leave the process group (after the last checkpoint). Garbage is collected first, so that
    a DDP model kept alive only by a reference cycle does not outlive the group: its reducer
    would then free the gloo group with the GIL held and hang joining gloo's threads."""
    if group.world > 1 and dist.is_initialized():
        gc.collect()
        dist.destroy_process_group()


def wrap(model: torch.nn.Module, group: Group) -> torch.nn.Module:
    """DDP over the group (SyncBatchNorm for BatchNorm layers); the model itself for one process."""
    if group.world == 1:
        return model
    model = torch.nn.SyncBatchNorm.convert_sync_batchnorm(model)
    ids = [group.device.index] if group.device.type == "cuda" else None
    # find_unused_parameters: the weight head gets no gradient while the pose terms are off
    return torch.nn.parallel.DistributedDataParallel(model, device_ids=ids, find_unused_parameters=True)


def launch(nproc: int, cli_args: list[str]) -> None:
    """``torchrun --standalone --nproc-per-node nproc -m simscenes.cli train ARGS`` on this
    machine; raises TrainingError naming the failed ranks (their own errors are printed above)."""
    from torch.distributed.elastic.multiprocessing.errors import ChildFailedError
    from torch.distributed.launcher.api import LaunchConfig, elastic_launch

    config = LaunchConfig(
        min_nodes=1,
        max_nodes=1,
        nproc_per_node=nproc,
        run_id=str(uuid.uuid4()),
        rdzv_backend="c10d",
        rdzv_endpoint="127.0.0.1:0",
        local_addr="127.0.0.1",
        max_restarts=0,
    )
    # torchrun's rule: without OMP_NUM_THREADS each process would take every core (oversubscribed)
    os.environ.setdefault("OMP_NUM_THREADS", str(max(1, (os.cpu_count() or 1) // nproc)))
    try:
        elastic_launch(config, sys.executable)("-m", "simscenes.cli", "train", *cli_args)
    except ChildFailedError as err:
        ranks = ", ".join(f"rank {r} (exit {f.exitcode})" for r, f in sorted(err.failures.items()))
        raise TrainingError(f"distributed training failed: {ranks}; see the error printed above") from None
