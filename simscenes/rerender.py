"""Render frames of a generated dataset again, from other cameras of the same rig.

A simscenes dataset is defined by its config and seed, so any of its frames can be rendered
again exactly, from another camera at the same instant (a depth sensor beside the RGB camera,
or the same camera with other intrinsics). Exports use this to simulate the Kinect rig of
7-Scenes and to resample a camera to one that other tools can describe.
"""

from __future__ import annotations

import numpy as np

from .config import DatasetConfig
from .errors import ExportError
from .planning import plan
from .renderers import FrameRenderer
from .renderers.gt import GroundTruth


class Rerenderer:
    """Re-plans a generated dataset from its stored config and renders its frames at any
    camera (K, size) and pose; checks first that the re-planned poses are the dataset's."""

    def __init__(self, ds):
        if ds.format != "simscenes":
            raise ExportError(
                f"{ds.root}: rendering other cameras needs a generated simscenes dataset (its config re-plans "
                f"the scene), not a {ds.format} folder"
            )
        self.cfg = DatasetConfig.model_validate(ds.meta["config"])
        self.scene, self.K, plans = plan(self.cfg)
        self.plans = {(p.split, p.name): p for p in plans}
        for (split, seq), sp in self.plans.items():
            if not np.array_equal(sp.poses, ds.poses(split, seq)):
                raise ExportError(
                    f"{ds.root}: re-planning its config gives other poses than {split}/{seq} holds; the dataset "
                    "was made by another version of simscenes, so its frames cannot be rendered again"
                )
        self._renderers: dict = {}

    def _renderer(self, K: np.ndarray, size_hw: tuple[int, int], rgb: bool) -> FrameRenderer:
        key = (np.asarray(K, dtype=np.float64).tobytes(), tuple(size_hw), rgb)
        if key not in self._renderers:
            self._renderers[key] = FrameRenderer(self.scene, K, self.cfg, size_hw=size_hw, rgb=rgb)
        return self._renderers[key]

    def rgb(self, split: str, seq: str, i: int, K: np.ndarray, size_hw: tuple[int, int], T_wc: np.ndarray):
        """8-bit RGB of frame i seen by camera (K, size) at pose ``T_wc``, with the dataset's
        backend and sensor settings."""
        return self._renderer(K, size_hw, True).render_rgb(self.plans[(split, seq)], i, T_wc)

    def labels(
        self, split: str, seq: str, i: int, K: np.ndarray, size_hw: tuple[int, int], T_wc: np.ndarray
    ) -> GroundTruth:
        """Exact labels of frame i (occluders at its instant) for camera (K, size) at ``T_wc``."""
        return self._renderer(K, size_hw, False).render_labels(self.plans[(split, seq)], i, T_wc)

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def __enter__(self) -> Rerenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
