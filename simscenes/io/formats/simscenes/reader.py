"""The simscenes dataset folder, format versions 1 and 2 (see docs/FORMAT.md for the layout)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .... import geometry as geo
from ....scene import occluder_mask
from ... import files
from ...dataset import Dataset, RawFrame
from . import layout, manifest


class SimscenesDataset(Dataset):
    """A generated simscenes dataset folder. See docs/FORMAT.md for the layout."""

    format = "simscenes"
    signature = "dataset.json"
    z_up = True  # scenes are built z-up, floor at z = 0 (docs/FORMAT.md)

    @staticmethod
    def detect(root: Path) -> bool:
        return (root / "dataset.json").is_file()

    def __init__(self, root: str | Path, **kw):
        super().__init__(**kw)
        self.root = Path(root)
        if not self.root.is_dir():
            raise files.DatasetFileError(f"dataset folder not found: {self.root}")
        self.meta = manifest.read_dataset_json(self.root)
        self.version = self.meta.get("format_version")
        if self.version not in layout.READABLE_VERSIONS:
            raise files.DatasetFileError(
                f"{self.root}: format version {self.version} is not supported (this simscenes reads "
                f"{layout.READABLE_VERSIONS})"
            )
        if not layout.is_complete(self.meta):
            raise files.DatasetFileError(
                f"{self.root}: generation did not finish (status "
                f"{self.meta.get('status')!r}); re-run `simscenes generate` to resume"
            )
        try:
            self.name = str(self.meta["name"])
            scene = self.meta["config"]["scene"]
            self.scene_kind = scene["kind"]
            if self.scene_kind == "mesh":  # a mesh room is indoor; an open mesh scene outdoor
                self.scene_kind = "indoor" if scene["mesh"]["enclosed"] else "outdoor"
            self.K = np.array(self.meta["K"], dtype=np.float64)
            self.z_up = bool(self.meta.get("z_up", True))  # an imported capture says (export --format simscenes)
            self.image_size = (int(self.meta["image_size"]["height"]), int(self.meta["image_size"]["width"]))
            if self.K.shape != (3, 3) or not np.isfinite(self.K).all() or min(self.K[0, 0], self.K[1, 1]) <= 0:
                raise ValueError(f"K must be a finite 3x3 matrix with positive focal lengths, got {self.meta['K']}")
            if not all(1 <= n <= 65535 for n in self.image_size):
                raise ValueError(f"image size {self.image_size} is not 1..65535 pixels a side")
        except (KeyError, TypeError, ValueError, IndexError) as err:
            raise files.DatasetFileError(
                f"{self.root}/{layout.DATASET_FILE}: malformed ({type(err).__name__}: {err})"
            ) from None
        self._splits = {s: {q: v["frames"] for q, v in seqs.items()} for s, seqs in self.meta["splits"].items()}

    def identity(self) -> str:
        """The manifest digest over every frame's records (a dataset still being written has none)."""
        return self.meta.get("manifest_digest") or super().identity()

    def has_occluders(self, split: str, seq: str) -> bool:
        self._check_seq(split, seq)
        return bool(self.meta["splits"][split][seq]["occluders"])

    def scene_mesh(self):
        """``scene/static.ply``, checked against its record in dataset.json; None where absent."""
        name = self.meta.get("scene_mesh")
        if not name:
            return None
        path = files.contained(self.root, files.inside(self.root, name, f"{self.root}/{layout.DATASET_FILE}"))
        if not path.is_file():
            return None
        if "files" in self.meta:  # a dataset written before the records has none to check
            files.check_record(path, self.meta["files"].get(name))
        return path

    def _poses(self, split: str, seq: str) -> np.ndarray:
        """A sequence's T_wc (N, 4, 4): its sequence.json, checked against dataset.json's record of it;
        a dataset written before those records takes them from its frames' pose.txt (each checked
        against its meta.json) instead, so the poses the judge reads are always checksummed."""
        self._check_seq(split, seq)
        path = layout.sequence_file(self.root, split, seq)
        records = self.meta.get("files")
        if records is None:
            return np.stack([self._checked_pose(split, seq, i) for i in range(self.num_frames(split, seq))])
        files.check_record(path, records.get(f"{split}/{seq}/{layout.SEQUENCE_FILE}") or {"size": -1, "sha256": ""})
        T = np.array(files.read_json(path)["poses"], dtype=np.float64)
        if T.shape != (self.num_frames(split, seq), 4, 4):
            raise files.DatasetFileError(f"{path}: {T.shape} poses for {self.num_frames(split, seq)} frames")
        return T

    def _checked_pose(self, split: str, seq: str, index: int) -> np.ndarray:
        p = layout.frame_path(self.root, split, seq, index, "pose.txt")
        meta = files.read_json(layout.frame_path(self.root, split, seq, index, layout.META_FILE))
        if not isinstance(meta, dict) or not isinstance(meta.get("files", {}), dict):
            raise files.DatasetFileError(f"{p.with_name(layout.META_FILE)}: not a frame's metadata mapping")
        if self.version != 1:  # version 1 records no file
            files.check_record(p, meta.get("files", {}).get("pose.txt"))
        return files.read_pose(p)

    def _pose(self, split: str, seq: str, index: int) -> np.ndarray:
        return files.read_pose(layout.frame_path(self.root, split, seq, index, "pose.txt"))

    def _read(self, split: str, seq: str, index: int) -> RawFrame:
        p = lambda kind: layout.frame_path(self.root, split, seq, index, kind)  # noqa: E731
        meta = files.read_json(p(layout.META_FILE))
        if not isinstance(meta, dict) or not isinstance(meta.get("files", {}), dict):
            raise files.DatasetFileError(f"{p(layout.META_FILE)}: not a frame's metadata mapping")
        records = meta.get("files", {})
        if self.version != 1:  # version 2 records every file: one without its record is damage
            for kind in layout.frame_files(self.has_occluders(split, seq), self.version)[:-1]:
                files.check_record(p(kind), records.get(kind))
        for kind, rec in records.items():
            files.check_record(p(kind), rec)
        rgb = files.read_png(p("color.png"), 3, np.uint8)
        depth = files.read_exr(p("depth.exr"), ("Z",))
        instance = files.read_png(p("instance.png"), 1, np.uint16)
        T = self._pose(split, seq, index)
        occluded = self.has_occluders(split, seq)
        sd = sc = None
        if self.version == 1:  # coordinates stored; static-map labels stored whole
            coords = files.read_exr(p("coords.exr"), ("X", "Y", "Z"))
            if occluded:
                sd = files.read_exr(p("static_depth.exr"), ("Z",))
                sc = files.read_exr(p("static_coords.exr"), ("X", "Y", "Z"))
        else:  # coordinates are the depth back-projected; the static depth is stored behind occluders
            coords = geo.coords_from_depth(depth, self.K, T)
            if occluded:
                sd = np.where(occluder_mask(instance), files.read_exr(p("static_depth.exr"), ("Z",)), depth)
                sc = geo.coords_from_depth(sd, self.K, T)
        obj = files.read_png(p("object.png"), 1, np.uint16) if "object.png" in meta.get("files", {}) else None
        return RawFrame(rgb, depth, coords, instance, T, self.K.copy(), sd, sc, meta, obj)
