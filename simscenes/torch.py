"""``FrameDataset``: a ``torch.utils.data.Dataset`` over the frames of one split, for users'
own training code, on simscenes datasets and every real format the readers know.

Each item is a dict of tensors (shapes for an H x W dataset; conventions in docs/FORMAT.md)::

    image    (3, H, W) float32 RGB in [0, 1]
    depth    (1, H, W) float32 z-depth labels (m), 0 = no label
    coords   (3, H, W) float32 world coordinates (m), NaN = no label
    mask     (1, H, W) bool: labelled pixels (the label policy and sparsity applied)
    occluder (1, H, W) bool: pixels showing a dynamic occluder
    K        (3, 3) float64 intrinsics (pixel centres at j + 0.5, i + 0.5)
    T_wc     (4, 4) float64 camera-to-world pose (OpenCV camera)
    seq, index: the frame's sequence name and index in it

It holds only the dataset's path and options, and opens the reader lazily in each process,
so it pickles and works with ``DataLoader(num_workers > 0)`` (no GL context is ever made:
reading needs no renderer). ``transforms``: a callable applied to each item dict.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from .errors import DataError
from .io.dataset import Dataset
from .io.formats import load_dataset


class FrameDataset(torch.utils.data.Dataset):
    """Frames of ``split`` of a dataset folder (any format) or of an open ``Dataset``."""

    def __init__(
        self,
        path_or_dataset: str | Path | Dataset,
        split: str = "train",
        transforms: Callable[[dict], dict] | None = None,
        label_stride: int = 1,
        sparsity: str = "dense",
        labels: str = "observed",
        seed: int = 0,
        format: str = "auto",
        label_noise: dict | None = None,
    ):
        given = path_or_dataset if isinstance(path_or_dataset, Dataset) else None
        if given is not None:  # this reader is used here; DataLoader workers open their own
            ds = given
            self.root, format = ds.root, ds.format
            sparsity, labels, label_stride, seed = str(ds.sparsity), ds.labels, ds.label_stride, ds.seed
            label_noise = None if ds.label_noise is None else ds.label_noise.model_dump()
        else:
            self.root = Path(path_or_dataset)
        self.options = {
            "format": format,
            "sparsity": sparsity,
            "labels": labels,
            "label_stride": label_stride,
            "seed": seed,
            "label_noise": label_noise,
        }
        self.split, self.transforms = split, transforms
        self._ds = given
        ds = self.dataset
        if split not in ds.splits():
            raise DataError(f"{self.root}: no split {split!r}; has {ds.splits()}")
        self.index = [(q, i) for q in ds.sequences(split) for i in range(ds.num_frames(split, q))]

    @property
    def dataset(self) -> Dataset:
        """The reader (opened on first use in each process)."""
        if self._ds is None:
            self._ds = load_dataset(self.root, **self.options)
        return self._ds

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_ds": None}  # workers open their own reader

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, k: int) -> dict:
        seq, i = self.index[k]
        f = self.dataset.frame(self.split, seq, i)
        item = {
            "image": torch.from_numpy(np.ascontiguousarray(f.rgb.transpose(2, 0, 1))).float().div_(255.0),
            "depth": torch.from_numpy(f.depth[None].copy()),
            "coords": torch.from_numpy(np.ascontiguousarray(f.coords.transpose(2, 0, 1))),
            "mask": torch.from_numpy(f.label_mask[None].copy()),
            "occluder": torch.from_numpy(f.occluder_mask[None].copy()),
            "K": torch.from_numpy(np.asarray(f.K, dtype=np.float64).copy()),
            "T_wc": torch.from_numpy(np.asarray(f.T_wc, dtype=np.float64).copy()),
            "seq": seq,
            "index": i,
        }
        return self.transforms(item) if self.transforms else item
