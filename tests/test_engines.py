"""The execution seam: every engine of the registry maps every task once, with one worker per
process, and a local worker that dies is a clear error, never a hang."""

from __future__ import annotations

import os
import secrets
import signal
from pathlib import Path

import pytest
from conftest import process_ended, wait_until

from simscenes.engines import ENGINES, Workers, make_engine
from simscenes.errors import ConfigError, EngineError


class Echo:
    """A worker that records the process it was built in and how often it was built there."""

    built = 0

    def __init__(self, offset: int, threads=None):
        Echo.built += 1
        self.offset, self.threads = offset, threads

    def __call__(self, x: int):
        return (x + self.offset, os.getpid(), Echo.built, self.threads)

    def die(self, x: int):
        if x == 3:
            os.kill(os.getpid(), signal.SIGKILL)
        return x

    def die_flagged(self, flag: str):
        Path(flag).write_text(f"{os.getpid()}\n")
        os.kill(os.getpid(), signal.SIGKILL)


class TasksAfterADeath:
    """Tasks whose first one kills its worker; the rest are handed out only once it has died, so
    the pool breaks while tasks are still being submitted."""

    def __init__(self, flag: Path, n: int):
        self.flag, self.n = flag, n

    def __len__(self):
        return self.n

    def __iter__(self):
        yield (str(self.flag),)
        wait_until(lambda: self.flag.is_file() and self.flag.read_text().endswith("\n"), "the first worker's task")
        wait_until(lambda: process_ended(int(self.flag.read_text())), "the first worker's death")
        yield from [(str(self.flag),)] * (self.n - 1)


ENGINE_CASES = [("local", 1), ("local", 2), ("ray", 2)]
assert {name for name, _ in ENGINE_CASES} == set(ENGINES), "a registered engine without a contract case"


@pytest.fixture
def ray_token(tmp_path, monkeypatch):
    """A Ray instance of this machine gets a token of the test's own, so Ray writes nothing into HOME."""
    token = tmp_path / "token"
    token.write_text(secrets.token_hex(32))
    monkeypatch.setenv("RAY_AUTH_TOKEN_PATH", str(token))
    monkeypatch.setenv("RAY_TMPDIR", "/tmp")  # Ray's socket paths have a length limit
    here = os.path.dirname(__file__)  # Ray's workers import this module's worker class
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [here, os.environ.get("PYTHONPATH")])))


@pytest.mark.slow
@pytest.mark.parametrize("name, workers", ENGINE_CASES)
def test_every_engine_maps_every_task_once_with_one_worker_per_process(name, workers, ray_token):
    tasks = [(k,) for k in range(12)]
    with make_engine(name) as eng:
        assert eng.resources()["CPU"] >= 1
        out = list(eng.map(Workers(Echo, (100,)), tasks, workers))
        assert list(eng.map(Workers(Echo, (0,)), [], workers)) == []
    assert sorted(r[0] for r in out) == [100 + k for k in range(12)]
    pids = {r[1] for r in out}
    assert all(r[2] == 1 for r in out), "a worker was built more than once in a process"
    if name == "local" and workers == 1:
        assert pids == {os.getpid()} and {r[3] for r in out} == {None}  # in this process, settings untouched
    else:
        assert os.getpid() not in pids and len(pids) <= workers and {r[3] for r in out} <= {1, 2}


def test_a_local_worker_that_dies_stops_the_map_with_a_clear_error():
    with make_engine("local") as eng:
        with pytest.raises(EngineError, match="a worker process died"):
            list(eng.map(Workers(Echo, (0,), method="die"), [(k,) for k in range(8)], 2))


def test_a_local_worker_that_dies_while_tasks_are_submitted_is_the_same_clear_error(tmp_path):
    """Regression: a worker that died before every task was submitted raised a bare
    BrokenProcessPool (seen on a loaded CI machine in `test_integrity`)."""
    with make_engine("local") as eng:
        with pytest.raises(EngineError, match="a worker process died"):
            list(eng.map(Workers(Echo, (0,), method="die_flagged"), TasksAfterADeath(tmp_path / "died", 4), 2))


def test_unknown_engines_and_misplaced_addresses_are_refused():
    with pytest.raises(ConfigError, match="unknown engine 'slurm'"):
        make_engine("slurm")
    with pytest.raises(ConfigError, match="--address applies to --engine ray only"):
        make_engine("local", "auto")
    with pytest.raises(EngineError, match="--address must be auto or HOST:PORT"):
        make_engine("ray", "nowhere")
