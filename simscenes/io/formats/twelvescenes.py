"""12Scenes reader: ``info.txt``, ``split.txt`` and ``data/frame-NNNNNN.{color.jpg,depth.png,pose.txt}``.

``split.txt`` lists sequences as ``sequenceK [frames=N]  [start=A ; end=B]``; as in DSAC*'s
setup, the first line is the test sequence and the others are training sequences. Frames
whose pose file holds ``INF`` (tracking lost) are skipped. The colour image
(``m_colorWidth`` x ``m_colorHeight``, 1296 x 968) is resized to the depth size (640 x 480) with
K scaled per axis; the depth (``m_calibrationDepthIntrinsic``, ``m_depthShift``) is registered
into that colour camera through ``m_calibrationDepthExtrinsic`` (identity in the release) with
a z-buffer, so labels are real depth samples within half a pixel of each pixel centre.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ... import geometry as geo
from .. import files
from ..dataset import Dataset, RawFrame, static_instance
from ..registration import no_labels, points_to_labels, register_depth
from .common import read_rgb

_SPLIT = re.compile(r"^(sequence\d+)\s*\[frames=(\d+)\]\s*\[start=(\d+)\s*;\s*end=(\d+)\]")
INFO_KEYS = (
    "m_colorWidth",
    "m_colorHeight",
    "m_depthWidth",
    "m_depthHeight",
    "m_depthShift",
    "m_calibrationColorIntrinsic",
    "m_calibrationDepthIntrinsic",
)


def read_info(path: Path) -> dict[str, list[float]]:
    if not path.is_file():
        raise files.DatasetFileError(f"missing file: {path}")
    info = {}
    for line in files.read_text(path).splitlines():
        if "=" not in line:
            continue
        k, v = (s.strip() for s in line.split("=", 1))
        try:
            info[k] = [float(x) for x in v.split()]
        except ValueError:
            info[k] = v  # e.g. m_sensorName
    missing = [k for k in INFO_KEYS if k not in info]
    if missing:
        raise files.DatasetFileError(f"{path}: missing keys {missing}")
    bad = [k for k in INFO_KEYS if not isinstance(info[k], list) or not info[k]]
    if bad:
        raise files.DatasetFileError(f"{path}: keys {bad} need numeric values")
    for k in ("m_calibrationColorIntrinsic", "m_calibrationDepthIntrinsic"):
        if len(info[k]) != 16:
            raise files.DatasetFileError(f"{path}: {k} needs 16 numbers (a 4x4 matrix), got {len(info[k])}")
    return info


def read_split(path: Path) -> list[tuple[str, int, int]]:
    """(name, start, end) per line of split.txt; errors name the file and line."""
    if not path.is_file():
        raise files.DatasetFileError(f"missing split file: {path}")
    out = []
    for no, line in enumerate(files.read_text(path).splitlines(), 1):
        if not line.strip():
            continue
        m = _SPLIT.match(line.strip())
        if not m:
            raise files.DatasetFileError(
                f"{path} line {no}: expected 'sequenceK [frames=N] [start=A ; end=B]', got {line.strip()!r}"
            )
        name, n, a, b = m.group(1), int(m.group(2)), int(m.group(3)), int(m.group(4))
        if b - a + 1 != n:
            raise files.DatasetFileError(f"{path} line {no}: frames={n} but start..end covers {b - a + 1}")
        out.append((name, a, b))
    if not out:
        raise files.DatasetFileError(f"{path}: no sequences")
    return out


def _pose_ok(path: Path) -> bool:
    if not path.is_file():
        raise files.DatasetFileError(f"missing file: {path}")
    return "inf" not in files.read_text(path).lower()


class TwelveScenesDataset(Dataset):
    format = "12scenes"
    signature = "12Scenes info.txt + data/"

    @staticmethod
    def detect(root: Path) -> bool:
        return (root / "info.txt").is_file() and (root / "data").is_dir()

    def __init__(self, root, **kw):
        super().__init__(**kw)
        self.root = Path(root)
        self.name, self.scene_kind = self.root.name, "indoor"
        info = read_info(self.root / "info.txt")
        self.depth_shift = float(info["m_depthShift"][0])
        cw, ch = int(info["m_colorWidth"][0]), int(info["m_colorHeight"][0])
        dw, dh = int(info["m_depthWidth"][0]), int(info["m_depthHeight"][0])
        self.image_size = (dh, dw)
        Kc = np.array(info["m_calibrationColorIntrinsic"]).reshape(4, 4)[:3, :3]
        self.K = geo.scale_intrinsics(geo.intrinsics_from_index_convention(Kc), dw / cw, dh / ch)
        self.K_depth = geo.intrinsics_from_index_convention(
            np.array(info["m_calibrationDepthIntrinsic"]).reshape(4, 4)[:3, :3]
        )
        ext = info.get("m_calibrationDepthExtrinsic", np.eye(4).ravel().tolist())
        self.T_colour_depth = geo.check_pose(np.array(ext).reshape(4, 4), 1e-4, f"{self.root}/info.txt depth extrinsic")
        data = files.contained(self.root, self.root / "data")  # a link out of the dataset is refused
        seqs = read_split(self.root / "split.txt")
        self._frames: dict[tuple[str, str], list[int]] = {}
        self.skipped: list[str] = []
        for k, (name, a, b) in enumerate(seqs):
            split = "test" if k == 0 else "train"
            keep = []
            for i in range(a, b + 1):
                stem = data / f"frame-{i:06d}"
                if not Path(f"{stem}.color.jpg").is_file():
                    raise files.DatasetFileError(
                        f"{self.root}/split.txt: {name} covers frame {i}, but {stem}.color.jpg does not exist"
                    )
                if _pose_ok(Path(f"{stem}.pose.txt")):
                    keep.append(i)
                else:
                    self.skipped.append(f"{stem}.pose.txt")
            self._frames[(split, name)] = keep
            self._splits.setdefault(split, {})[name] = len(keep)
        self._splits.setdefault("train", {})
        self.meta = {"format": self.format, "name": self.name, "skipped_inf_poses": len(self.skipped)}

    def _stem(self, split: str, seq: str, index: int) -> Path:
        return self.root / "data" / f"frame-{self._frames[(split, seq)][index]:06d}"

    def _pose(self, split: str, seq: str, index: int) -> np.ndarray:
        return files.read_pose(Path(f"{self._stem(split, seq, index)}.pose.txt"), tol=1e-3, repair=True)

    def _read(self, split: str, seq: str, index: int) -> RawFrame:
        stem = self._stem(split, seq, index)
        rgb = read_rgb(Path(f"{stem}.color.jpg"), self.image_size)
        T = self._pose(split, seq, index)
        dpath = Path(f"{stem}.depth.png")
        if dpath.is_file():
            raw = files.read_depth_png(dpath, self.depth_shift)
            pts = register_depth(raw, self.K_depth, self.T_colour_depth, self.K, self.image_size)
            depth, coords = points_to_labels(pts, T)
        else:
            depth, coords = no_labels(self.image_size)
        return RawFrame(
            rgb, depth, coords, static_instance(depth), T, self.K.copy(), meta={"file": f"{stem}.color.jpg"}
        )
