"""Reading simscenes datasets: ``load_dataset(path, sparsity=..., labels=..., label_stride=...)``."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..scene import NO_SURFACE, STATIC_ID
from . import files, layout
from .labels import check_policy, frame_rng, parse_sparsity, sparsity_mask


@dataclass
class Frame:
    """One frame. ``depth``/``coords`` are the *labels* after policy and sparsity
    (0 / NaN where unlabelled, ``label_mask`` marks the labelled pixels); the full
    observed arrays are ``observed_depth``/``observed_coords``."""

    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32
    coords: np.ndarray  # (H, W, 3) float32
    instance: np.ndarray  # (H, W) uint16
    T_wc: np.ndarray  # (4, 4) float64
    K: np.ndarray  # (3, 3) float64
    label_mask: np.ndarray  # (H, W) bool
    observed_depth: np.ndarray
    observed_coords: np.ndarray
    static_depth: np.ndarray | None = None  # static-map labels (sequences with occluders)
    static_coords: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    @property
    def occluder_mask(self) -> np.ndarray:
        return (self.instance != STATIC_ID) & (self.instance != NO_SURFACE)


class Dataset:
    """A generated dataset folder. See docs/FORMAT.md for the layout."""

    def __init__(self, root: str | Path, sparsity: str = "dense", labels: str = "observed",
                 label_stride: int = 1, seed: int = 0):
        self.root = Path(root)
        if not self.root.is_dir():
            raise files.DatasetFileError(f"dataset folder not found: {self.root}")
        self.meta = files.read_json(self.root / "dataset.json")
        if self.meta.get("format") != layout.FORMAT_NAME:
            raise files.DatasetFileError(f"{self.root}/dataset.json: not a simscenes dataset")
        if self.meta.get("format_version") != layout.FORMAT_VERSION:
            raise files.DatasetFileError(f"{self.root}: format version {self.meta.get('format_version')} "
                                         f"is not supported (expected {layout.FORMAT_VERSION})")
        if self.meta.get("status") != "complete":
            raise files.DatasetFileError(f"{self.root}: generation did not finish (status "
                                         f"{self.meta.get('status')!r}); re-run `simscenes generate` to resume")
        if label_stride < 1:
            raise ValueError(f"label_stride must be >= 1, got {label_stride}")
        self.sparsity = parse_sparsity(sparsity)
        self.labels = check_policy(labels)
        self.label_stride = int(label_stride)
        self.seed = int(seed)
        self.K = np.array(self.meta["K"], dtype=np.float64)
        self.image_size = (int(self.meta["image_size"]["height"]), int(self.meta["image_size"]["width"]))

    def sequences(self, split: str) -> list[str]:
        if split not in self.meta["splits"]:
            raise KeyError(f"unknown split {split!r}; have {sorted(self.meta['splits'])}")
        return sorted(self.meta["splits"][split])

    def _seq(self, split: str, seq: str) -> dict:
        if seq not in self.sequences(split):
            raise KeyError(f"unknown sequence {split}/{seq}; have {self.sequences(split)}")
        return self.meta["splits"][split][seq]

    def num_frames(self, split: str, seq: str) -> int:
        return int(self._seq(split, seq)["frames"])

    def has_occluders(self, split: str, seq: str) -> bool:
        return bool(self._seq(split, seq)["occluders"])

    def poses(self, split: str, seq: str) -> np.ndarray:
        """All camera-to-world poses (N, 4, 4) of a sequence."""
        self._seq(split, seq)
        return np.array(files.read_json(self.root / split / seq / "sequence.json")["poses"], dtype=np.float64)

    def frame(self, split: str, seq: str, index: int) -> Frame:
        n = self.num_frames(split, seq)
        if not 0 <= index < n:
            raise IndexError(f"{split}/{seq} has {n} frames; index {index} out of range")
        p = lambda kind: layout.frame_path(self.root, split, seq, index, kind)  # noqa: E731
        rgb = files.read_png(p("color.png"), 3, np.uint8)
        depth = files.read_exr(p("depth.exr"), ("Z",))
        coords = files.read_exr(p("coords.exr"), ("X", "Y", "Z"))
        instance = files.read_png(p("instance.png"), 1, np.uint16)
        T = files.read_pose(p("pose.txt"))
        for name, a in (("color.png", rgb), ("depth.exr", depth), ("coords.exr", coords), ("instance.png", instance)):
            if a.shape[:2] != self.image_size:
                raise files.DatasetFileError(f"{p(name)}: image size {a.shape[:2]} != dataset {self.image_size}")
        sd = sc = None
        if self.has_occluders(split, seq):
            sd = files.read_exr(p("static_depth.exr"), ("Z",))
            sc = files.read_exr(p("static_coords.exr"), ("X", "Y", "Z"))
        occ = (instance != STATIC_ID) & (instance != NO_SURFACE)
        lab_d, lab_c = depth, coords
        if self.labels == "static_map" and sd is not None:
            lab_d, lab_c = sd, sc
        valid = lab_d > 0
        if self.labels == "exclude":
            valid &= ~occ
        mask = sparsity_mask(valid, self.sparsity, self.label_stride,
                             frame_rng(self.seed, split, seq, index), rgb)
        out_d = np.where(mask, lab_d, 0.0).astype(np.float32)
        out_c = np.where(mask[..., None], lab_c, np.nan).astype(np.float32)
        return Frame(rgb, out_d, out_c, instance, T, self.K.copy(), mask, depth, coords, sd, sc,
                     files.read_json(p(layout.META_FILE)))

    def labelled_fraction(self, split: str) -> tuple[float, list[float]]:
        """Mean and per-frame share of label-grid cells that carry a label under this loader."""
        s = self.label_stride
        cells = (self.image_size[0] // s) * (self.image_size[1] // s)
        per = [float(self.frame(split, q, i).label_mask.sum()) / cells
               for q in self.sequences(split) for i in range(self.num_frames(split, q))]
        return (float(np.mean(per)) if per else 0.0), per


def load_dataset(path: str | Path, sparsity: str = "dense", labels: str = "observed",
                 label_stride: int = 1, seed: int = 0) -> Dataset:
    """Open a simscenes dataset (see ``Dataset``); sparsity and label policy apply on load."""
    return Dataset(path, sparsity=sparsity, labels=labels, label_stride=label_stride, seed=seed)
