"""Render frames of a generated dataset again, from other cameras of the same rig.

A simscenes dataset is defined by its config and seed, so any of its frames can be rendered
again exactly, from another camera at the same instant (a depth sensor beside the RGB camera,
or the same camera with other intrinsics). Exports use this to simulate the Kinect rig of
7-Scenes and to resample a camera to one that other tools can describe.
"""

from __future__ import annotations

import numpy as np

from ..config import DatasetConfig
from ..errors import ExportError
from ..in_memory import KnownScene
from ..renderers.gt import GroundTruth


class Rerenderer(KnownScene):
    """Re-plans a generated dataset from its stored config and renders its frames at any
    camera (K, size) and pose; checks first that the re-planned poses are the dataset's."""

    def __init__(self, ds):
        if ds.format != "simscenes":
            raise ExportError(
                f"{ds.root}: rendering other cameras needs a generated simscenes dataset (its config re-plans "
                f"the scene), not a {ds.format} folder"
            )
        super().__init__(DatasetConfig.model_validate(ds.meta["config"]))
        self.by_name = {(p.split, p.name): p for p in self.plans}
        for (split, seq), sp in self.by_name.items():
            if not np.array_equal(sp.poses, ds.poses(split, seq)):
                raise ExportError(
                    f"{ds.root}: re-planning its config gives other poses than {split}/{seq} holds; the dataset "
                    "was made by another version of simscenes, so its frames cannot be rendered again"
                )

    def rgb(self, split: str, seq: str, i: int, K: np.ndarray, size_hw: tuple[int, int], T_wc: np.ndarray):
        """8-bit RGB of frame i seen by camera (K, size) at pose ``T_wc``, with the dataset's
        backend and sensor settings."""
        fr = self.renderer(self.cfg.render.renderer, K, size_hw)
        return fr.render_rgb(self.by_name[(split, seq)], i, T_wc)

    def labels(
        self, split: str, seq: str, i: int, K: np.ndarray, size_hw: tuple[int, int], T_wc: np.ndarray
    ) -> GroundTruth:
        """Exact labels of frame i (occluders at its instant) for camera (K, size) at ``T_wc``."""
        fr = self.renderer(self.cfg.render.renderer, K, size_hw, rgb=False)
        return fr.render_labels(self.by_name[(split, seq)], i, T_wc)
