"""External methods by command: a YAML stanza names a fit and a localize command, the dataset
layout they read, their environment and a timeout; simscenes runs them on the cell's data.

    name: my-relocalizer
    layout: dsac                    # simscenes | dsac | 7scenes: what {data} holds
    fit: "{python} fit.py --data {data} --out {run}"
    localize: "{python} localize.py --data {data} --run {run} --split {split} --out {poses}"
    python: ../venvs/mine/bin/python   # or venv: ../venvs/mine (bin/ first on PATH); default: this Python
    cwd: ../my-method               # default: the run folder
    env: {OMP_NUM_THREADS: "2"}
    gpu: false                      # a Ray cell asks for one GPU
    cpus: 1                         # ... and this many CPUs
    timeout_s: 3600                 # per command
    uses_labels: true               # sparsity, label policy and noise apply (false: shared fits)

Placeholders: ``{data}`` (fit: the training split in the layout, with labels under the cell's
spec for ``dsac`` and ``colmap`` (its points3D from labelled pixels); localize: the frames to
localize, images and intrinsics only), ``{data_name}`` (its folder's name), ``{run}`` (the
method's run folder), ``{split}``, ``{poses}`` (the poses file ``localize`` must write,
``simscenes.bench.poses``; ``simscenes convert-poses`` turns DSAC*'s, ACE's and hloc's pose logs
into it), ``{python}``, ``{simscenes}`` (this simscenes' CLI, whatever environment the
command runs in), and the cell's label spec ``{sparsity}``, ``{label_policy}``,
``{label_noise}`` (JSON) and ``{seed}``, also in the environment as ``SIMSCENES_SPARSITY``,
``SIMSCENES_LABEL_POLICY``, ``SIMSCENES_LABEL_NOISE``, ``SIMSCENES_SEED`` (with the simscenes
layout a method applies them itself through ``load_dataset``).
A command that fails, runs past its timeout or writes a malformed poses file is a
``MethodError`` with its last lines; the sweep records the cell as crashed and goes on.
"""

from __future__ import annotations

import contextlib
import json
import os
import shlex
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Optional

from pydantic import Field, field_validator, model_validator

from simscenes.bench.poses import read_poses
from simscenes.config import Strict
from simscenes.errors import MethodError
from simscenes.export import CALIBRATIONS, COLMAP_POINTS, EXPORT_FORMATS
from simscenes.io import files

from .base import Method

TAIL_LINES = 20
GRACE_S = 5.0  # between SIGTERM and SIGKILL to a command's process group
LAYOUTS = ("simscenes", *EXPORT_FORMATS)  # simscenes: the view itself; the others: exported on demand


def run_tree(cmd: str, cwd, env: dict, out, timeout_s: float) -> str | None:
    """Run shell command ``cmd`` in a process group of its own (output to file ``out``); None when
    it exits 0, else why it failed. Whatever way this ends (exit, timeout, an exception or a signal
    that stops the sweep), every process left in the group gets SIGTERM, then SIGKILL after
    ``GRACE_S``: nothing the command started outlives the cell (except a process that leaves the
    group itself, as a daemon does with setsid)."""
    main = threading.current_thread() is threading.main_thread()
    prev = signal.signal(signal.SIGTERM, _exit_on_term) if main else None  # a stopped sweep ends its commands
    try:
        proc = subprocess.Popen(cmd, shell=True, cwd=cwd, env=env, stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)  # fmt: skip
        try:
            code = proc.wait(timeout=timeout_s)
            return f"exited with code {code}" if code else None
        except subprocess.TimeoutExpired:
            return f"ran past its timeout of {timeout_s:g} s (its process group killed)"
        finally:
            _end_group(proc)
    finally:
        if prev is not None:
            signal.signal(signal.SIGTERM, prev)


def _exit_on_term(signum, frame) -> None:
    raise SystemExit(128 + signum)


def _end_group(proc: subprocess.Popen) -> None:
    """SIGTERM to the process group of ``proc`` (its session leader), then SIGKILL to what is left."""
    pgid = proc.pid
    with contextlib.suppress(ProcessLookupError):
        os.killpg(pgid, signal.SIGTERM)
    deadline = time.monotonic() + GRACE_S
    while _group_alive(proc, pgid) and time.monotonic() < deadline:
        time.sleep(0.02)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(pgid, signal.SIGKILL)
    proc.wait()


def _group_alive(proc: subprocess.Popen, pgid: int) -> bool:
    """Whether a process of group ``pgid`` still runs (zombies do not: orphans wait for init)."""
    proc.poll()  # reaps the leader once it has exited
    if not os.path.isdir("/proc"):
        try:
            os.killpg(pgid, 0)
            return True
        except ProcessLookupError:
            return False
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue  # ended meanwhile
        if fields[0] != "Z" and int(fields[2]) == pgid:
            return True
    return False


class CommandStanza(Strict):
    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$")
    fit: str
    localize: str
    layout: str = "simscenes"
    python: Optional[str] = None
    venv: Optional[str] = None
    cwd: Optional[str] = None
    env: dict[str, str] = {}
    gpu: bool = False
    cpus: int = Field(1, ge=1)
    timeout_s: float = Field(3600.0, gt=0)
    uses_labels: bool = True
    label_stride: int = Field(8, ge=1)  # dsac layout: the grid the label spec is applied on (dataset pixels)
    resample: bool = False  # dsac / 7scenes: render the frames again at a camera those tools describe
    calibration: str = "focal"  # dsac: one focal length, or the 3x3 K
    init: bool = False  # dsac: also write init/ (DSAC*'s scene-coordinate targets at stride 8) under the label spec
    points: str = "depth"  # colmap: points3D from the exact depth at corners, or a pycolmap SfM (export --points)

    @field_validator("layout", "calibration", "points")
    @classmethod
    def _one_of(cls, v: str, info) -> str:
        choices = {"layout": LAYOUTS, "calibration": CALIBRATIONS, "points": COLMAP_POINTS}[info.field_name]
        if v not in choices:
            raise ValueError(f"unknown {info.field_name} {v!r}; use one of {choices}")
        return v

    @model_validator(mode="after")
    def _points_need_colmap(self) -> CommandStanza:
        if self.points != "depth" and self.layout != "colmap":
            raise ValueError(f"points: {self.points} applies to layout: colmap only")
        return self

    def resolved(self, base: Path) -> CommandStanza:
        """Paths (python, venv, cwd) relative to the folder of the file that holds the stanza."""
        fix = lambda p: None if p is None else str((base / p).resolve()) if not Path(p).is_absolute() else p  # noqa: E731
        return self.model_copy(update={k: fix(getattr(self, k)) for k in ("python", "venv", "cwd")})


class CommandMethod(Method):
    uses_variants = False

    def __init__(self, stanza: CommandStanza, labels: dict):
        self.stanza, self.labels = stanza, labels
        self.name, self.layout = stanza.name, stanza.layout
        self.uses_labels, self.cpus, self.gpus = stanza.uses_labels, stanza.cpus, int(stanza.gpu)

    def identity(self) -> dict:
        later = {k for k, v in (("points", "depth"),) if getattr(self.stanza, k) == v}  # keys older runs lack
        ident = {"method": "command", **self.stanza.model_dump(mode="json", exclude={"timeout_s", "cpus", *later})}
        if self.uses_labels:
            ident["labels"] = self.labels
        return ident

    def export_options(self) -> dict:
        """How the runner exports the training view for ``fit`` (layouts other than simscenes)."""
        s = self.stanza
        spec = {**self.labels, "label_stride": s.label_stride} if self.uses_labels else None
        opts = {"labels": spec, "resample": s.resample, "calibration": s.calibration, "init": s.init}
        return {**opts, "points": s.points} if s.points != "depth" else opts  # older views' keys stay valid

    def _python(self) -> str:
        s = self.stanza
        if s.venv:
            return str(Path(s.venv) / "bin" / "python")
        return s.python or sys.executable

    def _run(self, which: str, values: dict, log: Path) -> None:
        s = self.stanza
        quote = {k: v if k == "simscenes" else shlex.quote(str(v)) for k, v in values.items()}
        try:
            cmd = getattr(s, which).format(**quote)
        except (KeyError, IndexError) as err:
            raise MethodError(f"method {s.name}: its {which} command names an unknown placeholder {err}") from None
        env = {**os.environ, **s.env}
        env.update(
            {f"SIMSCENES_{k.upper()}": str(values[k]) for k in ("sparsity", "label_policy", "label_noise", "seed")}
        )
        if s.venv:
            env["PATH"] = f"{Path(s.venv) / 'bin'}{os.pathsep}{env.get('PATH', '')}"
            env["VIRTUAL_ENV"] = s.venv
        log.parent.mkdir(parents=True, exist_ok=True)
        with open(log, "w") as f:
            failed = run_tree(cmd, s.cwd or values["run"], env, f, s.timeout_s)
        if failed:
            tail = "\n".join(log.read_text(errors="replace").splitlines()[-TAIL_LINES:])
            raise MethodError(f"method {s.name}: its {which} command {failed}: {cmd}\n--- last lines ({log}):\n{tail}")

    def _values(self, data: Path, run: Path, split: str, poses: Path, seed: int) -> dict:
        lab = self.labels
        return {
            "data": data, "data_name": Path(data).name, "run": run, "split": split, "poses": poses,
            "python": self._python(), "simscenes": f"{shlex.quote(sys.executable)} -m simscenes.cli",
            "sparsity": lab.get("sparsity", "dense"),
            "label_policy": lab.get("labels", "observed"), "label_noise": json.dumps(lab.get("label_noise") or {}),
            "seed": seed,
        }  # fmt: skip

    def fit(self, train_data: Path, run: Path, seed: int) -> None:
        if (run / "done").is_file():
            return
        run.mkdir(parents=True, exist_ok=True)
        self._run("fit", self._values(train_data, run, "train", run / "unused", seed), run / "fit.log")
        files.atomic_write_text(run / "done", "ok\n", durable=True)

    def localize(self, queries, run: Path, out: Path, data: Path | None = None) -> dict[str, Path]:
        out.mkdir(parents=True, exist_ok=True)
        poses = out / "poses" / f"{self.name}.txt"
        poses.parent.mkdir(parents=True, exist_ok=True)
        poses.unlink(missing_ok=True)
        split = queries[0].split if queries else "test"
        seed = int(self.labels.get("seed", 0))
        self._run("localize", self._values(data, run, split, poses, seed), out / "localize.log")
        try:
            read_poses(poses, expect=[q.key for q in queries])
        except Exception as err:  # a malformed poses file is the method's failure, recorded as such
            raise MethodError(f"method {self.name}: its localize command wrote no valid poses file: {err}") from None
        return {self.name: poses}
