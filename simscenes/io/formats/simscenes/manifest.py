"""The simscenes format's frame manifest: what each frame's ``meta.json`` records (the size and
sha256 of every other file of the frame, format version 2), the checks of one frame against it,
and the manifest digest over all frames that ``dataset.json`` records when complete. Generation
(the resume check) and ``verify`` both use these, so a frame is "complete" in one sense only.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from .... import geometry as geo
from ....errors import DatasetFileError, SimscenesError
from ....hashing import digest
from ....scene import NO_SURFACE, STATIC_ID
from ... import files
from . import layout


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


def frame_jobs(root: Path, info: dict):
    version = info.get("format_version")
    H, W = info["image_size"]["height"], info["image_size"]["width"]
    for split, seqs in info["splits"].items():
        for seq, s in seqs.items():
            occ = [o["instance_id"] for o in s["occluders"]]
            for i in range(int(s["frames"])):
                yield (root, split, seq, i, version, occ, (H, W))


def manifest_digest(root: Path, info: dict) -> str:
    """Digest over every frame's whole ``meta.json`` (its file records and values), which
    ``dataset.json`` stores when complete: a change to any frame's metadata shows."""
    metas = {}
    for root_, split, seq, i, *_ in frame_jobs(root, info):
        metas[f"{split}/{seq}/{i}"] = files.read_json(layout.frame_path(root_, split, seq, i, layout.META_FILE))
    return digest(metas, 32)
