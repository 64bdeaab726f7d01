"""Training data: simscenes frames -> tensors, the K x N sequence sampler, augmentation.

Labels are the dataset's exact pixel-centre labels at the cell-centre pixels of the output
grid (stride 8 in network-input pixels = ``label_stride = 8 * factor`` in dataset pixels),
loaded through ``simscenes.load_dataset`` so sparsity and label policy are the same code as
``simscenes info``. The input image is downscaled by the integer ``factor``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np
import torch

import simscenes
from simscenes import geometry as geo
from simscenes.errors import DataError
from simscenes.torch import FrameDataset

from .network import OUTPUT_STRIDE

IMAGE_MEAN = np.array([0.485, 0.456, 0.406], np.float32)
IMAGE_STD = np.array([0.229, 0.224, 0.225], np.float32)


@dataclass
class Sample:
    """One frame ready for the network (numpy; collated to torch by ``collate``)."""

    image: np.ndarray  # (3, h_in, w_in) float32, normalised
    coords: np.ndarray  # (3, h, w) world coords at cells, NaN = no label
    depth: np.ndarray  # (h, w) z-depth at cells, 0 = no label
    uv: np.ndarray  # (2, h, w) continuous pixel coords (network-input image) of each cell's ray
    K: np.ndarray  # (3, 3) intrinsics of the network-input image
    T_wc: np.ndarray  # (4, 4)
    # exact augmentation: the labels at every dataset pixel, coords (3, H, W) and depth (H, W),
    # and the dataset-to-input downscale factor (None: augmented labels move by nearest cell)
    full: tuple | None = None


@dataclass(frozen=True)
class InputGrid:
    """How a dataset image of size (H, W) becomes the network input of height ``image_height``: the
    integer downscale ``factor``, the input size, the label grid (stride ``8 * factor`` in dataset
    pixels: ``rows``, ``cols`` of its cell-centre pixels) and each cell's ray, the exact centre of
    its label pixel in input pixel units (``uv`` (2, h, w))."""

    factor: int
    in_hw: tuple[int, int]
    rows: np.ndarray
    cols: np.ndarray
    uv: np.ndarray

    @classmethod
    def of(cls, H: int, W: int, image_height: int) -> InputGrid:
        if H % image_height:
            raise DataError(f"dataset height {H} is not an integer multiple of image_height {image_height}")
        f = H // image_height
        if W % f or (W // f) % OUTPUT_STRIDE or image_height % OUTPUT_STRIDE:
            raise DataError(f"input size {W // f}x{image_height} must be a multiple of {OUTPUT_STRIDE}")
        rows, cols = geo.label_grid_indices(H, W, OUTPUT_STRIDE * f)
        uv = (geo.pixel_centres(H, W, OUTPUT_STRIDE * f) / f).transpose(2, 0, 1).astype(np.float32)
        return cls(f, (image_height, W // f), rows, cols, uv)

    def image(self, rgb_HW3: np.ndarray) -> np.ndarray:
        """The network input (3, h, w) float32, normalised, from an RGB image of the dataset's size."""
        img = rgb_HW3
        if self.factor > 1:
            img = cv2.resize(img, (self.in_hw[1], self.in_hw[0]), interpolation=cv2.INTER_AREA)
        return np.ascontiguousarray(((img.astype(np.float32) / 255.0 - IMAGE_MEAN) / IMAGE_STD).transpose(2, 0, 1))

    def K(self, K_dataset: np.ndarray) -> np.ndarray:
        """Intrinsics of the network-input image."""
        return geo.scale_intrinsics(K_dataset, 1.0 / self.factor, 1.0 / self.factor)


class FrameSource:
    """Frames of one split at the network's input size, labels on the output grid."""

    def __init__(
        self,
        root,
        split: str,
        image_height: int,
        sparsity="dense",
        labels="observed",
        seed=0,
        label_noise=None,
        exact_augmentation: bool = False,
    ):
        # one reader: its image size gives the label grid, whose stride it then applies (set before
        # any frame is read); the frames come through the public torch Dataset over that reader
        self.ds = simscenes.load_dataset(root, sparsity=sparsity, labels=labels, seed=seed, label_noise=label_noise)
        self.grid = InputGrid.of(*self.ds.image_size, image_height)
        self.factor = self.grid.factor
        self.stride = OUTPUT_STRIDE * self.factor  # label grid stride in dataset pixels
        self.ds.label_stride = self.stride
        self.frame_ds = FrameDataset(self.ds, split)
        # exact augmentation reads the labels at every pixel: with dense noise-free labels a second
        # reader at stride 1 (same policy); otherwise the grid's own labelled pixels
        self.full_ds = None
        if exact_augmentation:
            every_pixel = str(sparsity) == "dense" and not label_noise
            self.full_ds = (
                simscenes.load_dataset(root, labels=labels, label_stride=1, seed=seed) if every_pixel else self.ds
            )
        self.split = split
        self.seqs = self.ds.sequences(split)
        if not self.seqs:
            raise DataError(f"{root}: split {split!r} has no sequences")
        self.lengths = {q: self.ds.num_frames(split, q) for q in self.seqs}
        self.K = self.grid.K(self.ds.K)  # first frame's; Sample.K is per frame
        self.in_hw, self.rows, self.cols, self.uv = self.grid.in_hw, self.grid.rows, self.grid.cols, self.grid.uv

    def frames(self):
        return list(self.frame_ds.index)

    def load(self, seq: str, index: int) -> Sample:
        f = self.ds.frame(self.split, seq, index)
        img = self.grid.image(f.rgb)
        sub = np.ix_(self.rows, self.cols)
        K = self.grid.K(f.K)  # per frame (Cambridge focal)
        full = None
        if self.full_ds is not None:
            g = f if self.full_ds is self.ds else self.full_ds.frame(self.split, seq, index)
            full = (np.ascontiguousarray(g.coords.transpose(2, 0, 1)), g.depth.copy(), self.factor)
        return Sample(
            img,
            f.coords[sub].transpose(2, 0, 1).copy(),
            f.depth[sub].copy(),
            self.uv.copy(),
            K,
            f.T_wc,
            full,
        )


def scene_mean(samples) -> np.ndarray:
    """Mean of all labelled world coordinates of the training samples (subtracted from targets)."""
    acc, n = np.zeros(3), 0
    for s in samples:
        c = s.coords.reshape(3, -1)
        v = np.isfinite(c[0])
        acc += c[:, v].sum(1)
        n += int(v.sum())
    if n == 0:
        raise DataError("no labelled coordinates in the training split (labels missing everywhere)")
    return acc / n


class SequenceSampler:
    """Each step: K distinct sequences at random, N consecutive frames (``frame_step`` apart) from
    each; batch order is sequence-major. Deterministic in (seed, step)."""

    def __init__(self, lengths: dict[str, int], K: int, N: int, frame_step: int = 1, seed: int = 0):
        span = (N - 1) * frame_step + 1
        self.eligible = [q for q, n in sorted(lengths.items()) if n >= span]
        if K < 1 or N < 1 or frame_step < 1:
            raise DataError(f"need K, N, frame_step >= 1 (got {K}, {N}, {frame_step})")
        if K > len(lengths):
            raise DataError(f"K = {K} sequences per batch, but the split has only {len(lengths)}")
        if len(self.eligible) < K:
            raise DataError(
                f"only {len(self.eligible)} sequences have the {span} frames that N = {N} "
                f"with frame_step {frame_step} needs; K = {K}"
            )
        self.lengths, self.K, self.N, self.step, self.seed = lengths, K, N, frame_step, seed

    def batch(self, step: int) -> list[tuple[str, int]]:
        g = torch.Generator().manual_seed(self.seed * 1_000_003 + step)
        order = torch.randperm(len(self.eligible), generator=g)[: self.K].tolist()
        out = []
        for k in order:
            q = self.eligible[k]
            last = self.lengths[q] - (self.N - 1) * self.step
            start = int(torch.randint(0, last, (1,), generator=g))
            out += [(q, start + j * self.step) for j in range(self.N)]
        return out


def _source_pixels(full, src_2N: np.ndarray):
    """The full-resolution dataset pixels that rays from input positions ``src_2N`` come from:
    ``(row, col, labelled)``, ``labelled`` where the pixel is inside the image and has a label."""
    full_d, f = full[1], full[2]
    H, W = full_d.shape
    col, row = np.floor(src_2N[0] * f).astype(int), np.floor(src_2N[1] * f).astype(int)
    labelled = (row >= 0) & (row < H) & (col >= 0) & (col < W)
    labelled[labelled] &= full_d[row[labelled], col[labelled]] > 0
    return row, col, labelled


def rotate_sample(s: Sample, angle_deg: float) -> Sample:
    """In-plane rotation by ``angle_deg`` about the optical axis: T' = T Rz, image warped by the
    exact induced affine map A = K Rz^T K^-1. Labels: with ``s.full`` (exact augmentation) each
    cell takes the label of the dataset pixel its ray comes from (nearest to A^-1 of its centre,
    unlabelled if that pixel is), and its ray ``uv`` becomes that pixel's centre mapped by A, so
    label and ray agree exactly; without, each cell takes the label of the nearest source cell
    (up to half a cell off its ray; measured 6.8 cm median at +-10 deg, docs/RESULTS.md)."""
    a = np.radians(angle_deg)
    Rz = geo.rot_z(a)
    A = s.K @ Rz.T @ np.linalg.inv(s.K)  # input pixel (homog.) -> rotated pixel
    h_in, w_in = s.image.shape[1:]
    img = cv2.warpAffine(
        s.image.transpose(1, 2, 0),
        A[:2],
        (w_in, h_in),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0.0,
    ).transpose(2, 0, 1)
    Ainv = np.linalg.inv(A)
    uv = s.uv.reshape(2, -1)
    src = Ainv[:2, :2] @ uv + Ainv[:2, 2:3]  # where each output cell's ray comes from (input pixels)
    h, w = s.depth.shape
    depth = np.zeros(h * w, np.float32)
    coords = np.full((3, h * w), np.nan, np.float32)
    new_uv = uv.astype(np.float64).copy()
    if s.full is not None:
        full_c, full_d, f = s.full
        row, col, inside = _source_pixels(s.full, src)
        depth[inside] = full_d[row[inside], col[inside]]
        coords[:, inside] = full_c[:, row[inside], col[inside]]
        centre = np.stack([(col + 0.5) / f, (row + 0.5) / f])  # the source pixel's centre, input units
        new_uv[:, inside] = (A[:2, :2] @ centre + A[:2, 2:3])[:, inside]
    else:  # each output cell takes the label of the source cell nearest to A^-1 (its centre)
        stride = (s.uv[0, 0, 1] - s.uv[0, 0, 0]) if w > 1 else OUTPUT_STRIDE
        j = np.round((src[0] - s.uv[0, 0, 0]) / stride).astype(int)
        i = np.round((src[1] - s.uv[1, 0, 0]) / stride).astype(int)
        inside = (i >= 0) & (i < h) & (j >= 0) & (j < w)
        depth[inside] = s.depth[i[inside], j[inside]]
        coords[:, inside] = s.coords[:, i[inside], j[inside]]
    T = s.T_wc @ geo.make_pose(Rz, np.zeros(3))
    return Sample(
        np.ascontiguousarray(img, dtype=np.float32),
        coords.reshape(3, h, w),
        depth.reshape(h, w),
        new_uv.reshape(2, h, w).astype(np.float32),
        s.K.copy(),
        T,
        s.full,
    )


def augment(s: Sample, angle: float, cfg) -> Sample:
    """A sample's rotation augmentation (roll about the optical axis, ``rotate_sample``)."""
    return rotate_sample(s, angle) if cfg.rotation_deg > 0 else s


def colour_jitter_draw(rng: np.random.Generator, strength: float):
    """Per-channel (gain, bias) of a random brightness/contrast change; None if ``strength`` is 0."""
    if strength <= 0:
        return None
    gain = 1.0 + rng.uniform(-strength, strength, (3, 1, 1)).astype(np.float32)
    bias = rng.uniform(-strength, strength, (3, 1, 1)).astype(np.float32)
    return gain, bias


def lighting_draw(rng: np.random.Generator, log_gain: float):
    """(gain, bias) on the normalised image of a global brightness change of the scene's light,
    a pixel gain ``exp(U(-log_gain, log_gain))`` (clipping aside); None if ``log_gain`` is 0."""
    if log_gain <= 0:
        return None
    g = np.float32(np.exp(rng.uniform(-log_gain, log_gain)))
    return np.full((3, 1, 1), g, np.float32), ((g - 1) * IMAGE_MEAN / IMAGE_STD).reshape(3, 1, 1)


def photometric(s: Sample, light, jitter) -> Sample:
    """The sample under a lighting change, then a colour jitter (either may be None)."""
    for change in (light, jitter):
        if change is not None:
            s = colour_jitter(s, *change)
    return s


def colour_jitter(s: Sample, gain: np.ndarray, bias: np.ndarray) -> Sample:
    """The sample with its normalised image scaled by ``gain`` and shifted by ``bias``."""
    return replace(s, image=s.image * gain + bias)


def collate(samples: list[Sample]) -> dict[str, torch.Tensor]:
    return {
        "image": torch.from_numpy(np.stack([s.image for s in samples])),
        "coords": torch.from_numpy(np.stack([s.coords for s in samples])),
        "depth": torch.from_numpy(np.stack([s.depth for s in samples])),
        "uv": torch.from_numpy(np.stack([s.uv for s in samples])),
        "K": torch.from_numpy(np.stack([s.K for s in samples])),
        "T_wc": torch.from_numpy(np.stack([s.T_wc for s in samples])),
    }
