"""Checking a dataset folder against what it says of itself: ``verify`` and the resume check.

Each frame's ``meta.json`` records the size and sha256 of every other file of the frame
(format version 2; older datasets have no records and are checked for presence and
readability only); ``dataset.json`` records a manifest digest over all frames' records.
``check_frame`` finds what is wrong with one frame, as a list of problems (empty: sound);
``verify`` checks a whole folder, optionally in worker processes, optionally ``deep`` (label
invariants), and ``repair`` re-renders exactly the damaged frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .engines import Workers, make_engine
from .errors import DatasetFileError, SimscenesError
from .io import files, gate
from .io.formats import detect_format, load_dataset
from .io.formats.simscenes import layout, manifest


@dataclass
class Report:
    """What ``verify`` found: frames checked, and the problems of each damaged frame."""

    root: Path
    frames: int = 0
    damaged: dict = field(default_factory=dict)  # (split, seq, index) -> [problems]
    dataset: list = field(default_factory=list)  # problems of the folder itself
    notes: list = field(default_factory=list)  # what is sound but worth saying
    repairable: bool = True  # a generated dataset, which `repair` can render again

    @property
    def ok(self) -> bool:
        return not self.damaged and not self.dataset

    def summary(self) -> str:
        lines = [f"{self.root}: {self.frames} frames checked, {len(self.damaged)} damaged"]
        lines += [f"  dataset: {x}" for x in self.dataset] + [f"  note: {x}" for x in self.notes]
        for (s, q, i), probs in sorted(self.damaged.items()):
            lines += [f"  {s}/{q}/{i:06d}: {x}" for x in probs]
        return "\n".join(lines)


class FrameChecker:
    """The per-process worker of ``verify``: checks a batch of frames (``check_frame``)."""

    def __init__(self, deep: bool, threads: int | None = None):
        self.deep = deep

    def check(self, jobs: list) -> list:
        return [(job[1:4], manifest.check_frame(*job, deep=self.deep)) for job in jobs]


CHECK_CHUNK = 16  # frames per verify task


def read_all(root: str | Path) -> Report:
    """A dataset of another format (7Scenes, COLMAP, ...), which records no checksums: every frame
    read through its reader (images decoded, poses and intrinsics checked), each failure a problem."""
    ds = load_dataset(root)
    rep = Report(Path(root), repairable=False)
    for split in ds.splits():
        for q in ds.sequences(split):
            for i in range(ds.num_frames(split, q)):
                rep.frames += 1
                try:
                    ds.raw(split, q, i)
                except SimscenesError as err:
                    rep.damaged[(split, q, i)] = [str(err)]
    rep.notes.append(f"the {ds.format} format records no checksums: every frame was read and checked, nothing more")
    return rep


def verify(
    root: str | Path, deep: bool = False, workers: int = 1, engine: str = "local", address: str | None = None
) -> Report:
    """Check every frame of a simscenes dataset folder (see ``check_frame``) and its manifest,
    in ``workers`` processes of the execution engine ``engine``; a folder of another format is
    read whole (``read_all``)."""
    root = Path(root)
    if detect_format(root) != "simscenes":
        return read_all(root)
    info = manifest.read_dataset_json(root)
    rep = Report(root, repairable="imported_from" not in info)  # an imported capture: nothing renders it again
    jobs = list(manifest.frame_jobs(root, info))
    tasks = [(jobs[k : k + CHECK_CHUNK],) for k in range(0, len(jobs), CHECK_CHUNK)]
    with make_engine(engine, address) as eng:
        for results in eng.map(Workers(FrameChecker, (deep,), method="check"), tasks, workers):
            rep.frames += len(results)
            for key, probs in results:
                if probs:
                    rep.damaged[tuple(key)] = probs
    rep.dataset += manifest.check_files(root, info)
    if deep:
        rep.dataset += manifest.cross_check(root, info)
    if not layout.is_complete(info):
        rep.dataset.append(f"status is {info.get('status')!r}, not 'complete' (generation did not finish)")
    elif "files" not in info:
        rep.notes.append(
            "dataset.json records no checksums of sequence.json and the scene mesh (written before it recorded them); "
            "readers take the poses from the frames' checksummed pose.txt instead"
        )
    if (
        layout.is_complete(info)
        and "manifest_digest" in info
        and not rep.damaged
        and manifest.manifest_digest(root, info) != info["manifest_digest"]
    ):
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
    info = manifest.read_dataset_json(root)
    if info.get("format_version") != layout.FORMAT_VERSION:
        raise DatasetFileError(
            f"{root}: repair renders frames in format version {layout.FORMAT_VERSION}, but this dataset is version "
            f"{info.get('format_version')}; generate it again in a new folder"
        )
    with files.exclusive(root, "simscenes verify --repair"):
        for split, seqs in info["splits"].items():  # nothing is removed or written through a link out
            for seq in seqs:
                gate.folder(root, split, seq)
        gate.folder(root, layout.SCENE_DIR)
        if not report.damaged and any("manifest_digest" in x for x in report.dataset):
            raise DatasetFileError(
                f"{root}: every frame checks against its meta.json, but those files differ from the manifest digest "
                "the finished dataset recorded (edited by hand?); which frame changed cannot be told, so --repair "
                "does not seal it again: generate the dataset again in a new folder"
            )
        for split, seq, i in report.damaged:
            for kind in (*layout.frame_files(True, info["format_version"]), *layout.OPTIONAL_FILES):
                layout.frame_path(root, split, seq, i, kind).unlink(missing_ok=True)
        cfg = DatasetConfig.model_validate(info["config"])
        generate(cfg, root, workers=workers, progress=progress, engine=engine, address=address)
    return verify(root, workers=workers, engine=engine, address=address)
