"""Shared fixtures: tiny datasets generated once per test session."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

from simscenes.config import load_config
from simscenes.generate import generate

# Property-based tests run derandomized by default (the same examples on every run and machine,
# no example database written): a failure in CI is reproducible. HYPOTHESIS_PROFILE=explore
# draws fresh examples and keeps a database in .hypothesis/ (ignored by git).
settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

REPO = Path(__file__).resolve().parents[1]
TINY = REPO / "configs/scenes/tiny.yaml"


def tiny_config(*overrides, seed=None):
    return load_config(TINY, list(overrides), seed)


def occluded_config():
    return tiny_config(
        "occluders.count=2",
        "occluders.splits=both",
        "occluders.size_range=[0.8,1.4]",
        "occluders.coverage_target=0.2",
        "camera.width=80",
        "camera.height=64",
        "trajectory.test.frames=6",
    )


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny") / "ds"
    generate(tiny_config(), out, progress=False)
    return out


@pytest.fixture(scope="session")
def textured_dataset(tmp_path_factory):
    """The tiny room at 160x120, 2 x 8 training frames: frames SIFT can match (40x32 cannot)."""
    out = tmp_path_factory.mktemp("textured") / "ds"
    cfg = tiny_config("camera.width=160", "camera.height=120", "trajectory.train.frames=8", "trajectory.test.frames=2")
    generate(cfg, out, progress=False)
    return out


@pytest.fixture(scope="session")
def occluded_dataset(tmp_path_factory):
    """Tiny dataset with 2 occluders in both splits, test frames steered to 20% coverage."""
    out = tmp_path_factory.mktemp("occ") / "ds"
    cfg = occluded_config()
    generate(cfg, out, progress=False)
    return out


#: Poses planned on another machine differ in the last bits (numpy's SIMD paths differ by CPU:
#: 1.1e-16 to 3.3e-16 seen on entries of magnitude <= 8): allow a few ulp of each entry.
POSE_ULPS = 4


def assert_poses_close(a, b, ulps: int = POSE_ULPS) -> None:
    """Two stacks of 4x4 poses equal to ``ulps`` units in the last place of each entry."""
    import numpy as np

    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    tol = ulps * np.spacing(np.maximum(np.abs(a), np.abs(b)))
    bad = np.abs(a - b) > tol
    assert not bad.any(), f"{int(bad.sum())} entries differ by more than {ulps} ulp (max {np.abs(a - b).max():.2e})"


def assert_figure_png(path, size_in, dpi, min_colours=50):
    """A matplotlib figure written as PNG: decodes, has the figure's pixel size, and shows
    something (many distinct colours), not a blank canvas."""
    import cv2
    import numpy as np

    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert img is not None, f"{path} is not a readable PNG"
    want = np.array(size_in[::-1]) * dpi  # (rows, cols); matplotlib or numpy releases floor or round 459.99999
    assert np.all(np.abs(np.array(img.shape[:2]) - want) < 1), (img.shape, size_in, dpi)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) >= min_colours, f"{path} looks blank"


@pytest.fixture(scope="session")
def seven_dataset(tmp_path_factory):
    """The tiny room seen by the 7-Scenes camera (640x480, f = 525), few frames, with occluders."""
    out = tmp_path_factory.mktemp("seven") / "ds"
    cfg = tiny_config(
        "camera.preset=7scenes",
        "trajectory.train.frames=3",
        "trajectory.test.frames=2",
        "occluders.count=1",
        "occluders.splits=both",
    )
    generate(cfg, out, progress=False)
    return out


def same_tree(a: Path, b: Path) -> None:
    """Every file of ``a`` is in ``b`` with the same bytes, and ``b`` holds nothing else."""
    fa = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    fb = sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    assert fa == fb, set(fa) ^ set(fb)
    import filecmp

    _, mismatch, errors = filecmp.cmpfiles(a, b, [str(p) for p in fa], shallow=False)
    assert not mismatch and not errors, (mismatch, errors)


def wait_until(cond, what: str, timeout_s: float = 120.0) -> None:
    """Wait for ``cond()`` to hold (a file appears, a process ends, a lock is waited on); fails
    naming ``what`` after ``timeout_s``. A wait on a condition, never a sleep of a guessed length."""
    import time

    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, f"{what}: not after {timeout_s:g} s"
        time.sleep(0.02)


def process_ended(pid: int) -> bool:
    """Gone, or a zombie not reaped yet (it runs no more)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except (FileNotFoundError, ProcessLookupError):
        return True


def lock_waited_on(path: Path) -> bool:
    """Whether some process is blocked waiting for the ``flock`` on ``path`` (``/proc/locks``
    lists a blocked waiter with ``->``): a second writer is really waiting, not merely slow."""
    ino = os.stat(path).st_ino
    for line in Path("/proc/locks").read_text().splitlines():
        f = line.split()
        if "->" in f and f[f.index("->") + 1] == "FLOCK" and int(f[-3].rsplit(":", 1)[1]) == ino:
            return True
    return False
