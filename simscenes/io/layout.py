"""The simscenes dataset layout (format version 1); see docs/FORMAT.md."""

from __future__ import annotations

from pathlib import Path

FORMAT_NAME = "simscenes"
FORMAT_VERSION = 1
SPLITS = ("train", "test")
BASE_FILES = ("color.png", "depth.exr", "coords.exr", "instance.png", "pose.txt")
STATIC_FILES = ("static_depth.exr", "static_coords.exr")  # only in sequences with occluders
META_FILE = "meta.json"  # written last: a frame is complete iff it exists


def frame_path(root: Path, split: str, seq: str, index: int, kind: str) -> Path:
    return Path(root) / split / seq / f"frame-{index:06d}.{kind}"


def frame_files(has_occluders: bool) -> tuple[str, ...]:
    return BASE_FILES + (STATIC_FILES if has_occluders else ()) + (META_FILE,)
