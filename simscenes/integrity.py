"""Checking a dataset folder against what it says of itself: ``verify`` and the resume check.

Each frame's ``meta.json`` records the size and sha256 of every other file of the frame
(format version 2; older datasets have no records and are checked for presence and
readability only); ``dataset.json`` records a manifest digest over all frames' records.
``check_frame`` finds what is wrong with one frame, as a list of problems (empty: sound);
``verify`` checks a whole folder, optionally in worker processes, optionally ``deep`` (label
invariants), and ``repair`` re-renders exactly the damaged frames.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import geometry as geo
from .engines import Workers, make_engine
from .errors import DatasetFileError, SimscenesError
from .hashing import digest
from .io import files, layout
from .scene import NO_SURFACE, STATIC_ID


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def check_frame(
    root: Path, split: str, seq: str, index: int, version: int, occluders: list[int], size_hw, deep: bool = False
) -> list[str]:
    """Problems of one frame ("FILE: what"); ``occluders``: the instance ids its sequence may show."""
    p = lambda kind: layout.frame_path(root, split, seq, index, kind)  # noqa: E731
    meta_path = p(layout.META_FILE)
    if not meta_path.is_file():
        return [f"{meta_path.name}: missing (frame not complete)"]
    try:
        meta = files.read_json(meta_path)
    except DatasetFileError as err:
        return [f"{meta_path.name}: {err}"]
    problems, records = [], meta.get("files", {})
    expected = layout.frame_files(bool(occluders), version)
    for kind in (*expected, *(k for k in records if k not in expected)):  # and any file meta.json records
        if kind == layout.META_FILE:
            continue
        path = p(kind)
        if not path.is_file():
            problems.append(f"{path.name}: missing")
            continue
        rec = records.get(kind)
        if rec and (path.stat().st_size != rec["size"] or _sha256(path) != rec["sha256"]):
            problems.append(f"{path.name}: size or sha256 differs from meta.json")
    if problems or not deep:
        return problems
    return _deep(root, split, seq, index, version, occluders, size_hw, p)


def _deep(root, split, seq, index, version, occluders, size_hw, p) -> list[str]:
    """Readable shapes and dtypes, a finite rigid pose, and the label invariants."""
    try:
        rgb = files.read_png(p("color.png"), 3, np.uint8)
        depth = files.read_exr(p("depth.exr"), ("Z",))
        inst = files.read_png(p("instance.png"), 1, np.uint16)
        T = files.read_pose(p("pose.txt"))
    except (DatasetFileError, SimscenesError) as err:
        return [str(err)]
    out = []
    for name, a in (("color.png", rgb), ("depth.exr", depth), ("instance.png", inst)):
        if a.shape[:2] != tuple(size_hw):
            out.append(f"{p(name).name}: size {a.shape[:2]} != dataset {tuple(size_hw)}")
    if out:
        return out
    if not np.isfinite(depth).all() or (depth < 0).any():
        out.append(f"{p('depth.exr').name}: depth must be finite and >= 0")
    allowed = np.array([STATIC_ID, NO_SURFACE, *occluders], np.uint16)
    if not np.isin(inst, allowed).all():
        out.append(
            f"{p('instance.png').name}: ids {sorted(set(np.unique(inst)) - set(allowed))} not in {list(allowed)}"
        )
    if ((inst == NO_SURFACE) != (depth == 0)).any():
        out.append(f"{p('instance.png').name}: 'no surface' ids disagree with zero depth")
    if version == 1:
        K = np.array(files.read_json(Path(root) / "dataset.json")["K"])
        coords = files.read_exr(p("coords.exr"), ("X", "Y", "Z"))
        v = depth > 0
        if np.abs(geo.coords_from_depth(depth, K, T)[v] - coords[v]).max(initial=0.0) > 1e-4:
            out.append(f"{p('coords.exr').name}: coordinates are not the depth back-projected through the pose")
    return out


@dataclass
class Report:
    """What ``verify`` found: frames checked, and the problems of each damaged frame."""

    root: Path
    frames: int = 0
    damaged: dict = field(default_factory=dict)  # (split, seq, index) -> [problems]
    dataset: list = field(default_factory=list)  # problems of the folder itself

    @property
    def ok(self) -> bool:
        return not self.damaged and not self.dataset

    def summary(self) -> str:
        lines = [f"{self.root}: {self.frames} frames checked, {len(self.damaged)} damaged"]
        lines += [f"  dataset: {x}" for x in self.dataset]
        for (s, q, i), probs in sorted(self.damaged.items()):
            lines += [f"  {s}/{q}/{i:06d}: {x}" for x in probs]
        return "\n".join(lines)


def _frame_jobs(root: Path, info: dict):
    version = info.get("format_version")
    H, W = info["image_size"]["height"], info["image_size"]["width"]
    for split, seqs in info["splits"].items():
        for seq, s in seqs.items():
            occ = [o["instance_id"] for o in s["occluders"]]
            for i in range(int(s["frames"])):
                yield (root, split, seq, i, version, occ, (H, W))


class FrameChecker:
    """The per-process worker of ``verify``: checks a batch of frames (``check_frame``)."""

    def __init__(self, deep: bool, threads: int | None = None):
        self.deep = deep

    def check(self, jobs: list) -> list:
        return [(job[1:4], check_frame(*job, deep=self.deep)) for job in jobs]


def manifest_digest(root: Path, info: dict) -> str:
    """Digest over every frame's whole ``meta.json`` (its file records and values), which
    ``dataset.json`` stores when complete: a change to any frame's metadata shows."""
    metas = {}
    for root_, split, seq, i, *_ in _frame_jobs(root, info):
        metas[f"{split}/{seq}/{i}"] = files.read_json(layout.frame_path(root_, split, seq, i, layout.META_FILE))
    return digest(metas, 32)


CHECK_CHUNK = 16  # frames per verify task


def verify(
    root: str | Path, deep: bool = False, workers: int = 1, engine: str = "local", address: str | None = None
) -> Report:
    """Check every frame of a simscenes dataset folder (see ``check_frame``) and its manifest,
    in ``workers`` processes of the execution engine ``engine``."""
    root = Path(root)
    info = files.read_json(root / "dataset.json")
    if info.get("format") != layout.FORMAT_NAME:
        raise DatasetFileError(f"{root}/dataset.json: not a simscenes dataset")
    rep = Report(root)
    jobs = list(_frame_jobs(root, info))
    tasks = [(jobs[k : k + CHECK_CHUNK],) for k in range(0, len(jobs), CHECK_CHUNK)]
    with make_engine(engine, address) as eng:
        for results in eng.map(Workers(FrameChecker, (deep,), method="check"), tasks, workers):
            rep.frames += len(results)
            for key, probs in results:
                if probs:
                    rep.damaged[tuple(key)] = probs
    if info.get("status") != "complete":
        rep.dataset.append(f"status is {info.get('status')!r}, not 'complete' (generation did not finish)")
    elif "manifest_digest" in info and not rep.damaged and manifest_digest(root, info) != info["manifest_digest"]:
        rep.dataset.append("the frames' meta.json files do not match dataset.json's manifest_digest")
    return rep


def repair(
    root: str | Path,
    report: Report | None = None,
    workers: int = 1,
    progress: bool = False,
    engine: str = "local",
    address: str | None = None,
) -> Report:
    """Re-render exactly the damaged frames (their files are removed first), then verify again.
    Rendering is deterministic, so the folder becomes byte-identical to an undamaged one."""
    from .config import DatasetConfig
    from .generate import generate

    root = Path(root)
    report = report or verify(root)
    info = files.read_json(root / "dataset.json")
    if info.get("format_version") != layout.FORMAT_VERSION:
        raise DatasetFileError(
            f"{root}: repair renders frames in format version {layout.FORMAT_VERSION}, but this dataset is version "
            f"{info.get('format_version')}; generate it again in a new folder"
        )
    for split, seq, i in report.damaged:
        for kind in (*layout.frame_files(True, info["format_version"]), *layout.OPTIONAL_FILES):
            layout.frame_path(root, split, seq, i, kind).unlink(missing_ok=True)
    cfg = DatasetConfig.model_validate(info["config"])
    generate(cfg, root, workers=workers, progress=progress, engine=engine, address=address)
    return verify(root, workers=workers, engine=engine, address=address)
