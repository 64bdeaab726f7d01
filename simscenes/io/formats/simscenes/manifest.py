"""The simscenes format's frame manifest: what each frame's ``meta.json`` records (the size and
sha256 of every other file of the frame, format version 2), the checks of one frame against it,
and the manifest digest over all frames that ``dataset.json`` records when complete. Generation
(the resume check) and ``verify`` both use these, so a frame is "complete" in one sense only.
"""

from __future__ import annotations

import hashlib
import json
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
    """Problems of one frame ("FILE: what"); ``occluders``: the instance ids its sequence may show.
    A file that leads outside the dataset (a link out) is a problem, never opened."""
    try:
        return _check_frame(root, split, seq, index, version, occluders, size_hw, deep)
    except DatasetFileError as err:
        return [str(err)]


def _check_frame(root, split, seq, index, version, occluders, size_hw, deep) -> list[str]:
    p = lambda kind: layout.frame_path(root, split, seq, index, kind)  # noqa: E731
    meta_path = p(layout.META_FILE)
    if not meta_path.is_file():
        return [f"{meta_path.name}: missing (frame not complete)"]
    try:
        meta = files.read_json(meta_path)
    except DatasetFileError as err:
        return [f"{meta_path.name}: {err}"]
    if not isinstance(meta, dict):
        return [f"{meta_path.name}: not a mapping"]
    problems, records = [], meta.get("files", {})
    expected = layout.frame_files(bool(occluders), version)
    if not isinstance(records, dict):
        return [f"{meta_path.name}: 'files' is not a mapping of file names to records"]
    unknown = sorted(str(k) for k in records if k not in layout.KINDS)
    if unknown:  # a name the layout does not have is never opened
        return [f"{meta_path.name}: records files the layout does not have: {unknown}"]
    for kind in (*expected, *(k for k in records if k not in expected)):  # and any file meta.json records
        if kind == layout.META_FILE:
            continue
        path = p(kind)
        if not path.is_file():
            problems.append(f"{path.name}: missing")
            continue
        rec = records.get(kind)
        if rec is None and version != 1:  # version 2 records every file of its frames
            problems.append(f"{path.name}: not recorded in meta.json (damaged or edited)")
        elif rec and not (isinstance(rec, dict) and isinstance(rec.get("size"), int) and "sha256" in rec):
            problems.append(f"{path.name}: meta.json's record of it is malformed")
        elif rec and (path.stat().st_size != rec["size"] or _sha256(path) != rec["sha256"]):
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


def dataset_digest(info: dict) -> str:
    """The sha256 of a dataset.json's content without its own ``dataset_sha256`` (canonical JSON):
    an edit to the file (K, splits, frame counts, file records) shows. It detects damage and
    edits by hand, not a forger, who can compute it again."""
    body = files.json_safe({k: v for k, v in info.items() if k != "dataset_sha256"})  # as write_json writes it
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def read_dataset_json(root: Path) -> dict:
    """A simscenes dataset.json, checked: a mapping of this format whose splits name plain
    sequences of sane frame counts, matching its own digest when it records one (datasets
    of an older writer record none: see docs/FORMAT.md)."""
    path = files.contained(root, Path(root) / layout.DATASET_FILE)  # a link out of the folder is refused
    info = files.read_json(path)
    if not isinstance(info, dict) or info.get("format") != layout.FORMAT_NAME:
        raise DatasetFileError(f"{path}: not a simscenes dataset")
    if "dataset_sha256" in info and dataset_digest(info) != info["dataset_sha256"]:
        raise DatasetFileError(
            f"{path}: its content differs from its own dataset_sha256 (edited or damaged); generate the dataset "
            "again, or restore the file"
        )
    splits = info.get("splits")
    if not isinstance(splits, dict) or not all(isinstance(v, dict) for v in splits.values()):
        raise DatasetFileError(f"{path}: 'splits' must map each split to its sequences")
    for split, seqs in splits.items():
        if split not in layout.SPLITS:
            raise DatasetFileError(f"{path}: unknown split {split!r} (the layout has {layout.SPLITS})")
        for seq, s in seqs.items():
            files.safe_name(seq, f"{path} splits.{split}")
            n = s.get("frames") if isinstance(s, dict) else None
            if not isinstance(n, int) or isinstance(n, bool) or not 0 <= n <= layout.MAX_FRAMES:
                raise DatasetFileError(
                    f"{path}: {split}/{seq} declares {n!r} frames (a whole number from 0 to {layout.MAX_FRAMES})"
                )
    if "files" in info and not isinstance(info["files"], dict):
        raise DatasetFileError(f"{path}: 'files' must map file names to their records")
    if "files" in info and "dataset_sha256" not in info:  # every writer of the records writes the digest too
        raise DatasetFileError(
            f"{path}: records files but not its own dataset_sha256 (edited or damaged); generate the dataset again, "
            "or restore the file"
        )
    return info


def check_files(root: Path, info: dict) -> list[str]:
    """Problems of the files dataset.json records beside the frames (``sequence.json``, the mesh)."""
    out = []
    for rel, rec in (info.get("files") or {}).items():
        try:
            files.check_record(files.inside(root, rel, f"{root}/{layout.DATASET_FILE} files"), rec)
        except DatasetFileError as err:
            out.append(str(err))
    return out


def cross_check(root: Path, info: dict) -> list[str]:
    """``verify --deep``: each sequence.json against its frames' pose.txt and meta.json timestamps,
    the two records of a frame's pose and time."""
    out = []
    for split, seqs in info["splits"].items():
        for seq, s in seqs.items():
            try:
                sq = files.read_json(layout.sequence_file(root, split, seq))
                T = np.asarray(sq["poses"], np.float64)
                ts = np.asarray(sq["timestamps"], np.float64)
            except (DatasetFileError, KeyError, TypeError, ValueError) as err:
                out.append(f"{split}/{seq}/{layout.SEQUENCE_FILE}: unreadable ({err})")
                continue
            if T.shape != (s["frames"], 4, 4) or ts.shape != (s["frames"],):
                out.append(f"{split}/{seq}/{layout.SEQUENCE_FILE}: {T.shape[0]} poses for {s['frames']} frames")
                continue
            for i in range(s["frames"]):
                try:
                    Ti = files.read_pose(layout.frame_path(root, split, seq, i, "pose.txt"))
                    ti = files.read_json(layout.frame_path(root, split, seq, i, layout.META_FILE))["timestamp"]
                except (DatasetFileError, KeyError, TypeError) as err:
                    out.append(f"{split}/{seq}/{i:06d}: {err}")
                    continue
                if not np.array_equal(Ti, T[i]) or float(ti) != float(ts[i]):
                    out.append(
                        f"{split}/{seq}/{layout.SEQUENCE_FILE}: frame {i}'s pose or timestamp differs from its "
                        "pose.txt / meta.json"
                    )
                    break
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
