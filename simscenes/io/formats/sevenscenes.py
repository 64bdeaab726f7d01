"""7Scenes reader: ``seq-XX/frame-NNNNNN.{color.png,depth.png,pose.txt}`` with
``TrainSplit.txt`` / ``TestSplit.txt`` (lines ``sequence1``, ...).

The raw Kinect depth is *not* registered to the RGB camera (depth f = 585, RGB f = 525, and a
few cm apart), and ``pose.txt`` is the depth camera's pose. This reader registers the depth with
the depth-to-RGB calibration that ACE's ``setup_7scenes.py`` uses (LIRIS Kinect calibration, not
the dataset authors') and, for a consistent geometry, moves the poses to the RGB camera
(``T_rgb = T_file @ inv(D2RGB)``, ACE's "calibrated" poses): labels are real depth samples
within half a pixel of each pixel centre. For the pre-rendered depth that DSAC*/ACE use (and
the original poses, for numbers comparable to the literature), read their prepared
``train/test/{rgb,poses,calibration,depth}`` layout with the ``dsac`` reader instead.

A folder written by ``simscenes export --format 7scenes`` is the same raw layout from a
simulated rig; its ``simscenes.json`` sidecar states the RGB K and the depth camera (K, size,
``T_rgb_depth``), which are used instead of the Kinect defaults. (Sidecars of exports made
before the rig was simulated have no ``depth_camera``: their depth is already registered to
the RGB image and their poses are the RGB camera's.)
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ... import geometry as geo
from .. import files
from ..dataset import Dataset, RawFrame, static_instance
from ..registration import depth_labels, no_labels, points_to_labels, register_depth
from .common import read_rgb, read_sidecar

RGB_F, DEPTH_F = 525.0, 585.0
# depth sensor -> RGB sensor (points), as in ACE datasets/setup_7scenes.py
D2RGB = np.array(
    [
        [9.9996518012567637e-01, 2.6765126468950343e-03, -7.9041012313000904e-03, -2.5558943178152542e-02],
        [-2.7409311281316700e-03, 9.9996302803027592e-01, -8.1504520778013286e-03, 1.0109636268061706e-04],
        [7.8819942130445332e-03, 8.1718328771890631e-03, 9.9993554558014031e-01, 2.0318321729487039e-03],
        [0.0, 0.0, 0.0, 1.0],
    ]
)
SPLIT_FILES = {"train": "TrainSplit.txt", "test": "TestSplit.txt"}
_LINE = re.compile(r"^sequence(\d+)$")


def read_split_file(path: Path) -> list[str]:
    """``sequence3`` lines -> ``seq-03`` folder names; errors name the file and line."""
    if not path.is_file():
        raise files.DatasetFileError(f"missing split file: {path}")
    out = []
    for no, line in enumerate(files.read_text(path).splitlines(), 1):
        s = line.strip()
        if not s:
            continue
        m = _LINE.match(s)
        if not m:
            raise files.DatasetFileError(f"{path} line {no}: expected 'sequenceN', got {s!r}")
        out.append(f"seq-{int(m.group(1)):02d}")
    return out


class SevenScenesDataset(Dataset):
    format = "7scenes"
    signature = "7Scenes TrainSplit.txt/TestSplit.txt"

    @staticmethod
    def detect(root: Path) -> bool:
        return (root / "TrainSplit.txt").is_file() or (root / "TestSplit.txt").is_file()

    def __init__(self, root, **kw):
        super().__init__(**kw)
        self.root = Path(root)
        side = read_sidecar(self.root)
        self.name = side.get("name", self.root.name)
        self.scene_kind = side.get("scene_kind", "indoor")
        self._frames: dict[tuple[str, str], list[Path]] = {}
        for split, fname in SPLIT_FILES.items():
            seqs = read_split_file(self.root / fname)
            self._splits[split] = {}
            for q in seqs:
                d = files.contained(self.root, self.root / q)  # a link out of the dataset is refused
                if not d.is_dir():
                    raise files.DatasetFileError(f"{self.root / fname} names {q}, but {d} does not exist")
                colour = [files.contained(self.root, c) for c in sorted(d.glob("frame-*.color.png"))]
                if not colour:
                    raise files.DatasetFileError(f"{d}: no frame-*.color.png images")
                for c in colour:
                    pose = c.with_name(c.name.replace(".color.png", ".pose.txt"))
                    if not pose.is_file():
                        raise files.DatasetFileError(f"{c} has no pose file {pose.name}")
                self._frames[(split, q)] = colour
                self._splits[split][q] = len(colour)
        first = next(iter(self._frames.values()))[0]
        H, W = read_rgb(first).shape[:2]
        self.image_size = (H, W)
        self.K = np.array(side["K"], dtype=np.float64) if side else geo.intrinsics_single_focal(RGB_F, W, H)
        rig = side.get("depth_camera")
        self.registered = bool(side) and rig is None  # an export from before the rig was simulated
        if rig is not None:
            self.K_depth = np.array(rig["K"], dtype=np.float64)
            self.T_rgb_depth = np.array(rig["T_rgb_depth"], dtype=np.float64)
        else:
            self.K_depth, self.T_rgb_depth = None, D2RGB  # raw 7-Scenes: K_depth from the depth image size
        self.meta = {"format": self.format, "name": self.name, "sidecar": side}

    def _pose(self, split: str, seq: str, index: int) -> np.ndarray:
        """The RGB camera's pose (the files hold the depth camera's)."""
        c = self._frames[(split, seq)][index]
        T = files.read_pose(c.with_name(c.name.replace(".color.png", ".pose.txt")), tol=1e-3, repair=True)
        return T if self.registered else T @ geo.invert_pose(self.T_rgb_depth)

    def _read(self, split: str, seq: str, index: int) -> RawFrame:
        c = self._frames[(split, seq)][index]
        rgb = read_rgb(c)
        T = self._pose(split, seq, index)
        dpath = c.with_name(c.name.replace(".color.png", ".depth.png"))
        if not dpath.is_file():
            depth, coords = no_labels(self.image_size)
        elif self.registered:
            depth, coords = depth_labels(files.read_depth_png(dpath), self.K, T)
        else:
            raw = files.read_depth_png(dpath)
            K_d = self.K_depth if self.K_depth is not None else geo.intrinsics_single_focal(DEPTH_F, *raw.shape[::-1])
            pts = register_depth(raw, K_d, self.T_rgb_depth, self.K, self.image_size)
            depth, coords = points_to_labels(pts, T)
        return RawFrame(rgb, depth, coords, static_instance(depth), T, self.K.copy(), meta={"file": str(c)})
