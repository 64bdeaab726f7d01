"""The simscenes dataset layout (format version 2; version 1 is still read); see docs/FORMAT.md."""

from __future__ import annotations

import functools
import operator
import os
import re
from pathlib import Path

from ... import files

FORMAT_NAME = "simscenes"
FORMAT_VERSION = 2
COMPLETE = "complete"  # dataset.json's status once generation has finished (else "in_progress")
READABLE_VERSIONS = (1, 2)
SPLITS = ("train", "test")
DATASET_FILE = "dataset.json"
SEQUENCE_FILE = "sequence.json"
SCENE_DIR, SCENE_MESH = "scene", "static.ply"  # the static scene mesh, scene/static.ply
#: What generate writes at a dataset's top level: all that ``generate --overwrite`` removes.
OWNED = (DATASET_FILE, SCENE_DIR, *SPLITS)
META_FILE = "meta.json"  # written last: a frame is complete iff it exists
#: Files of a frame per format version: (always, only in sequences with occluders). Version 2
#: stores no coordinates (they are the depth back-projected through the pose, derived on load)
#: and the static-map depth only at occluder pixels.
FILES = {
    1: (
        ("color.png", "depth.exr", "coords.exr", "instance.png", "pose.txt"),
        ("static_depth.exr", "static_coords.exr"),
    ),
    2: (("color.png", "depth.exr", "instance.png", "pose.txt"), ("static_depth.exr",)),
}


#: Files only some datasets have, each recorded in the frame's meta.json when written.
OPTIONAL_FILES = ("object.png",)  # mesh scenes: static object id per pixel


#: Every name a frame's file may have (what meta.json may record): nothing else is ever opened.
KINDS = frozenset(k for base, occ in FILES.values() for k in (*base, *occ)) | {META_FILE, *OPTIONAL_FILES}
MAX_FRAMES = 10_000_000  # per sequence: a declared count beyond it is a hostile or corrupt dataset.json


def is_complete(info) -> bool:
    """Whether a dataset.json mapping says its generation finished (the one test of it)."""
    return isinstance(info, dict) and info.get("status") == COMPLETE


def frame_path(root: Path, split: str, seq: str, index: int, kind: str) -> Path:
    """A frame's file; ``DatasetFileError`` for a split, sequence or file name (from a dataset's own
    files) that is not one of the layout's or that, links followed, would leave ``root``."""
    try:
        index = operator.index(index)  # numpy integers too
    except TypeError:
        index = -1
    if kind not in KINDS or not 0 <= index < MAX_FRAMES:
        raise files.DatasetFileError(f"{root}: no frame file {split!r}/{seq!r}/{index!r}.{kind!r} in this layout")
    path = _sequence_dir(root, split, seq) / f"frame-{index:06d}.{kind}"
    return files.contained(root, path) if os.path.islink(path) else path


def sequence_file(root: Path, split: str, seq: str) -> Path:
    """A sequence's ``sequence.json`` (its poses and timestamps), checked as ``frame_path``."""
    path = _sequence_dir(root, split, seq) / SEQUENCE_FILE
    return files.contained(root, path) if os.path.islink(path) else path


def _sequence_dir(root: Path, split: str, seq: str) -> Path:
    if split not in SPLITS:
        raise files.DatasetFileError(f"{root}/{DATASET_FILE}: unknown split {split!r}")
    _contained_dir(str(root), split, files.safe_name(seq, f"{root}/{DATASET_FILE}"))
    return Path(root) / split / seq


@functools.lru_cache(maxsize=1024)
def _contained_dir(root: str, split: str, seq: str) -> None:
    """A sequence folder that, links followed, stays inside ``root`` (checked once a process: a
    frame's file is then checked only when it is a link itself)."""
    files.contained(root, Path(root) / split / seq)


_FRAME_FILE = re.compile(r"^frame-\d{6}\.(?P<kind>.+)$")


def is_layout_file(name: str) -> bool:
    """Whether ``name`` is a file name the layout writes (a frame's file, ``sequence.json``,
    ``dataset.json``, the scene mesh): what a killed writer's temporary may stand for."""
    m = _FRAME_FILE.match(name)
    return name in (DATASET_FILE, SEQUENCE_FILE, SCENE_MESH) or bool(m and m["kind"] in KINDS)


def frame_files(has_occluders: bool, version: int = FORMAT_VERSION) -> tuple[str, ...]:
    base, static = FILES[version]
    return base + (static if has_occluders else ()) + (META_FILE,)
