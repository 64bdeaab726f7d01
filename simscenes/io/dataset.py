"""The dataset interface: ``Frame``, ``RawFrame`` and the ``Dataset`` base of every reader.

``Dataset`` is the one interface the method sees. It owns the label policy and the GT sparsity
(applied on load); a reader subclass only says which frames exist (``_splits``) and reads one
frame's raw arrays (``_read``). The readers (simscenes, 7Scenes, 12Scenes, Cambridge Landmarks,
the DSAC*/ACE layout) and ``load_dataset`` live in ``simscenes.io.formats``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError, DataError
from ..hashing import digest
from ..scene import NO_SURFACE, STATIC_ID, occluder_mask
from . import files, validate
from .labels import check_policy
from .noise import LabelNoise, apply_label_noise, noise_rng
from .sparsity import MODES, FrameContext, frame_rng, parse_sparsity, sparsity_mask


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
    K: np.ndarray  # (3, 3) float64, this frame's intrinsics
    label_mask: np.ndarray  # (H, W) bool
    observed_depth: np.ndarray
    observed_coords: np.ndarray
    static_depth: np.ndarray | None = None  # static-map labels (sequences with occluders)
    static_coords: np.ndarray | None = None
    meta: dict = field(default_factory=dict)
    object: np.ndarray | None = None  # (H, W) uint16 static object k + 1 at the pixel, 0 = none (mesh scenes)

    @property
    def occluder_mask(self) -> np.ndarray:
        return occluder_mask(self.instance)


@dataclass
class RawFrame:
    """What a reader returns for one frame, before label policy and sparsity."""

    rgb: np.ndarray
    depth: np.ndarray  # (H, W) float32 z-depth, 0 = none
    coords: np.ndarray  # (H, W, 3) float32 world XYZ, NaN = none
    instance: np.ndarray  # (H, W) uint16
    T_wc: np.ndarray
    K: np.ndarray
    static_depth: np.ndarray | None = None
    static_coords: np.ndarray | None = None
    meta: dict = field(default_factory=dict)
    object: np.ndarray | None = None


def static_instance(depth_HW: np.ndarray) -> np.ndarray:
    """Instance image of a frame without occluders: static where there is depth, else no surface."""
    return np.where(depth_HW > 0, STATIC_ID, NO_SURFACE).astype(np.uint16)


class Dataset:
    """Base of all readers: splits -> sequences -> frames, with labels applied on load.

    Subclasses set ``root``, ``format``, ``name``, ``scene_kind`` (indoor/outdoor: picks the
    recall thresholds), ``K`` (the intrinsics of the first frame; ``Frame.K`` is per frame),
    ``image_size`` (H, W; the same for every frame), ``meta`` and ``_splits``
    (``{split: {seq: n_frames}}``), and implement ``_read`` and ``_pose`` (the pose alone,
    without reading images). A reader that knows the world's z axis is up sets ``z_up``; one whose
    dataset has a static scene mesh gives its checked path as ``scene_mesh()`` (the bench draws
    the room's outline from it).
    """

    format = "?"
    z_up = False

    def __init__(self, sparsity: str = "dense", labels: str = "observed", label_stride: int = 1, seed: int = 0):
        if label_stride < 1:
            raise ConfigError(f"label_stride must be >= 1, got {label_stride}")
        self.sparsity = parse_sparsity(sparsity)
        self.labels = check_policy(labels)
        self.label_stride = int(label_stride)
        self.seed = int(seed)
        self.label_noise: LabelNoise | None = None  # set by load_dataset
        self.sparsity_state: dict = {}  # what a sparsity mode keeps across frames (io/sparsity/)
        self.meta: dict = {}
        self._splits: dict[str, dict[str, int]] = {}

    def splits(self) -> list[str]:
        return sorted(self._splits)

    def sequences(self, split: str) -> list[str]:
        if split not in self._splits:
            raise DataError(f"unknown split {split!r}; have {self.splits()}")
        return sorted(self._splits[split])

    def _check_seq(self, split: str, seq: str) -> None:
        if seq not in self.sequences(split):
            raise DataError(f"unknown sequence {split}/{seq}; have {self.sequences(split)}")

    def num_frames(self, split: str, seq: str) -> int:
        self._check_seq(split, seq)
        return int(self._splits[split][seq])

    def has_occluders(self, split: str, seq: str) -> bool:
        self._check_seq(split, seq)
        return False

    def scene_mesh(self):
        """The path of the dataset's static scene mesh (a file trimesh reads), or None."""
        return None

    def poses(self, split: str, seq: str) -> np.ndarray:
        """All camera-to-world poses (N, 4, 4) of a sequence, each a checked rigid transform."""
        T = self._poses(split, seq)
        for i, Ti in enumerate(T):
            validate.pose(Ti, f"{self.root} {split}/{seq}/{i}")
        return T

    def _poses(self, split: str, seq: str) -> np.ndarray:
        return np.stack([self._pose(split, seq, i) for i in range(self.num_frames(split, seq))])

    def check(self) -> None:
        """The validation gate on what the reader declares (``load_dataset`` runs it): image size, K."""
        self.image_size = validate.image_size(self.image_size, f"{self.root}")
        self.K = validate.intrinsics(self.K, self.image_size, f"{self.root}")

    def identity(self) -> str:
        """What identifies this dataset's content for a run trained on it (a resume on other data
        is refused): its format, splits, frame counts, K, image size and each sequence's first and
        last pose. The simscenes reader returns its manifest digest instead."""
        seqs = {
            f"{s}/{q}": [
                self.num_frames(s, q),
                *(self._pose(s, q, i).tolist() for i in sorted({0, self.num_frames(s, q) - 1})),
            ]
            for s in self.splits()
            for q in self.sequences(s)
            if self.num_frames(s, q)
        }
        return digest({"format": self.format, "K": self.K.tolist(), "size": list(self.image_size), "seqs": seqs}, 32)

    def frame_K(self, split: str, seq: str, index: int) -> np.ndarray:
        """Intrinsics (3, 3) of one frame, without reading its images, checked (``io/validate.py``)."""
        self._check_seq(split, seq)
        return validate.intrinsics(
            self._frame_K(split, seq, index), self.image_size, f"{self.root} {split}/{seq}/{index}"
        )

    def _frame_K(self, split: str, seq: str, index: int) -> np.ndarray:
        """One frame's K (readers whose frames have their own K override this)."""
        return self.K.copy()

    def raw(self, split: str, seq: str, index: int) -> RawFrame:
        """One frame's raw arrays as its files hold them: no label policy, sparsity or noise; its
        pose and K checked (``io/validate.py``)."""
        r = self._read(split, seq, index)
        where = f"{self.root} {split}/{seq}/{index}"
        validate.pose(r.T_wc, where)
        validate.intrinsics(r.K, self.image_size, where)
        return r

    def _read(self, split: str, seq: str, index: int) -> RawFrame:
        raise NotImplementedError

    def _pose(self, split: str, seq: str, index: int) -> np.ndarray:
        raise NotImplementedError

    def frame(self, split: str, seq: str, index: int) -> Frame:
        n = self.num_frames(split, seq)
        if not 0 <= index < n:
            raise DataError(f"{split}/{seq} has {n} frames; index {index} out of range")
        r = self.raw(split, seq, index)
        for name, a in (("rgb", r.rgb), ("depth", r.depth), ("coords", r.coords), ("instance", r.instance)):
            if a.shape[:2] != self.image_size:
                raise files.DatasetFileError(
                    f"{self.root} {split}/{seq}/{index}: {name} size {a.shape[:2]} != dataset {self.image_size}"
                )
        occ = occluder_mask(r.instance)
        lab_d, lab_c = r.depth, r.coords
        if self.labels == "static_map" and r.static_depth is not None:
            lab_d, lab_c = r.static_depth, r.static_coords
        rng = frame_rng(self.seed, split, seq, index)
        ctx = FrameContext(self, split, seq, index, r, self.sparsity.value, self.label_stride, rng)
        lab_d, lab_c = MODES[self.sparsity.mode].labels(ctx, lab_d, lab_c)  # sfm: the SfM points' values
        valid = lab_d > 0
        if self.labels == "exclude":
            valid &= ~occ
        mask = sparsity_mask(ctx, valid)
        out_d = np.where(mask, lab_d, 0.0).astype(np.float32)
        out_c = np.where(mask[..., None], lab_c, np.nan).astype(np.float32)
        if self.label_noise is not None and self.label_noise.active:
            rng = noise_rng(self.seed, split, seq, index)
            out_d, out_c = apply_label_noise(out_d, out_c, mask, r.T_wc, self.label_noise, rng)
        return Frame(
            r.rgb,
            out_d,
            out_c,
            r.instance,
            r.T_wc,
            r.K,
            mask,
            r.depth,
            r.coords,
            r.static_depth,
            r.static_coords,
            r.meta,
            r.object,
        )

    def labelled_fraction(self, split: str) -> tuple[float, list[float]]:
        """Mean and per-frame share of label-grid cells that carry a label under this loader."""
        s = self.label_stride
        cells = (self.image_size[0] // s) * (self.image_size[1] // s)
        per = [
            float(self.frame(split, q, i).label_mask.sum()) / cells
            for q in self.sequences(split)
            for i in range(self.num_frames(split, q))
        ]
        return (float(np.mean(per)) if per else 0.0), per
