"""The simscenes dataset layout (format version 2; version 1 is still read); see docs/FORMAT.md."""

from __future__ import annotations

from pathlib import Path

FORMAT_NAME = "simscenes"
FORMAT_VERSION = 2
READABLE_VERSIONS = (1, 2)
SPLITS = ("train", "test")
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


def frame_path(root: Path, split: str, seq: str, index: int, kind: str) -> Path:
    return Path(root) / split / seq / f"frame-{index:06d}.{kind}"


def frame_files(has_occluders: bool, version: int = FORMAT_VERSION) -> tuple[str, ...]:
    base, static = FILES[version]
    return base + (static if has_occluders else ()) + (META_FILE,)
