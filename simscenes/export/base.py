"""What every layout writer of ``export`` shares (``sevenscenes.py``, ``dsac.py``, ``colmap.py``;
registered in ``registry.py``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import files
from ..io.formats.common import SIDECAR

WRITTEN_BY = "simscenes export"


class Writer:
    """What every layout writer shares: the dataset, the exported sequences' names, the options;
    ``frame`` writes one frame into the partial folder, ``finish`` the rest and the sidecar."""

    format = "?"  # its --format name (the registry's key)
    #: the options of ``export`` beyond the common ones it takes (resample, init, calibration, text, points)
    options: frozenset = frozenset()
    #: the values each of its options may take
    choices: dict = {}

    @classmethod
    def check_labels(cls, labels: dict | None) -> None:
        """Refuse (ConfigError) a label spec the layout cannot hold (default: any)."""

    @classmethod
    def sequence_names(cls, ds, splits) -> dict:
        """``{(split, seq): exported name}`` of the exported splits (default: the names as they are)."""
        return {(s, q): q for s in ("train", "test") if s in ds.splits() and s in splits for q in ds.sequences(s)}

    def __init__(self, ds, names, resample, calibration, init, depth_camera, queries=False, text=False, points="depth"):
        self.ds, self.names, self.resample, self.queries, self.text = ds, names, resample, queries, text
        self.points = points
        self.calibration, self.init, self.depth_camera = calibration, init, depth_camera
        self.rerender = None
        self.sidecar_extra: dict = {}
        self._poses: dict = {}

    def pose(self, s: str, q: str, i: int) -> np.ndarray:
        """T_wc of a frame (a sequence's poses read once)."""
        if (s, q) not in self._poses:
            self._poses[(s, q)] = self.ds.poses(s, q)
        return self._poses[(s, q)][i]

    def _rerenderer(self):
        from .rerender import Rerenderer

        if self.rerender is None:
            self.rerender = Rerenderer(self.ds)
        return self.rerender

    def finish(self, part: Path, src: Path) -> None:
        side = {
            "written_by": WRITTEN_BY,  # what --overwrite may remove: an export, never a user's folder
            "name": self.ds.name,
            "scene_kind": self.ds.scene_kind,
            **({} if self.queries else {"exported_from": str(src.resolve())}),  # queries: no path to the truth
            "source_format": self.ds.format,
            **(
                {"queries": "frames to localize: images and calibration only; poses are identity placeholders"}
                if self.queries
                else {}
            ),
            "K": self.K0.tolist(),
            "K_convention": "pixel centre at (j + 0.5, i + 0.5) (simscenes); calibration files use integer centres",
            "sequences": {f"{s}/{v}": f"{s}/{q}" for (s, q), v in self.names.items()},
            **self.sidecar_extra,
        }
        files.write_json(part / SIDECAR, side)

    def close(self) -> None:
        if self.rerender is not None:
            self.rerender.close()
