"""DSAC*/ACE layout reader: ``<split>/{rgb,poses,calibration[,depth]}`` (split ``train`` or
``training``, and ``test``), files paired by name up to the first dot.

``poses/*.txt``: 4x4 camera-to-world. ``calibration/*.txt``: one focal length (principal point
at the image centre) or a 3x3 K, both with pixel centres at integer coordinates as those tools
and OpenCV use (converted to this package's j + 0.5 convention on read). ``depth/*.png``: uint16
millimetres registered to the RGB image (0 = invalid), e.g. the rendered 7Scenes depth that
ACE's setup script downloads. Frames are grouped into sequences by their name
(``seq-01-frame-000012`` -> ``seq-01``) and ordered by name.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ... import geometry as geo
from .. import files, validate
from ..dataset import Dataset, RawFrame, static_instance
from ..registration import depth_labels, no_labels
from .common import frame_key, read_rgb, read_sidecar, scene_kind_from_centres, sequence_of

SPLIT_DIRS = {"train": ("train", "training"), "test": ("test",)}


def _index(root: Path, folder: Path, required: bool) -> dict[str, Path]:
    """The files of one of a split's folders by frame name; a folder or file that is a link out of
    the dataset ``root`` is refused."""
    files.contained(root, folder)
    if not folder.is_dir():
        if required:
            raise files.DatasetFileError(f"missing folder: {folder}")
        return {}
    out: dict[str, Path] = {}
    for p in sorted(folder.iterdir()):
        if p.is_file() and not p.name.startswith("."):
            files.contained(root, p)
            k = frame_key(p.name)
            if k in out:
                raise files.DatasetFileError(f"{folder}: {out[k].name} and {p.name} share the frame name {k!r}")
            out[k] = p
    return out


def read_calibration(path: Path, hw: tuple[int, int]) -> np.ndarray:
    """One focal length or a 3x3 K (index convention) -> K in this package's convention, checked
    (``io/validate.py``)."""
    v = files.read_numbers(path).ravel()
    if not np.isfinite(v).all():
        raise files.DatasetFileError(f"{path}: intrinsics must be a finite 3x3 matrix or focal length: {v.tolist()}")
    if v.size == 1:
        if not v[0] > 0:
            raise files.DatasetFileError(f"{path}: the focal length must be positive, got {v[0]:g}")
        K = geo.intrinsics(v[0], v[0], hw[1] / 2.0, hw[0] / 2.0)
    elif v.size == 9:
        K = v.reshape(3, 3)
        if not (K[0, 0] > 0 and K[1, 1] > 0 and np.allclose(K[2], [0, 0, 1])):
            raise files.DatasetFileError(f"{path}: not a pinhole K (positive fx, fy and last row 0 0 1)")
    else:
        raise files.DatasetFileError(f"{path}: expected one focal length or 9 numbers (3x3 K), got {v.size}")
    return validate.intrinsics(geo.intrinsics_from_index_convention(K), hw, str(path))


class DsacDataset(Dataset):
    format = "dsac"
    signature = "DSAC*/ACE train/rgb or test/rgb"

    @staticmethod
    def detect(root: Path) -> bool:
        return any((root / d / "rgb").is_dir() for names in SPLIT_DIRS.values() for d in names)

    def __init__(self, root, **kw):
        super().__init__(**kw)
        self.root = Path(root)
        side = read_sidecar(self.root)
        self.name = side.get("name", self.root.name)
        self._frames: dict[tuple[str, str], list[tuple[Path, Path, Path, Path | None]]] = {}
        for split, names in SPLIT_DIRS.items():
            d = next((self.root / n for n in names if (self.root / n / "rgb").is_dir()), None)
            self._splits[split] = {}
            if d is None:
                continue
            rgb, poses = _index(self.root, d / "rgb", True), _index(self.root, d / "poses", True)
            calib, depth = _index(self.root, d / "calibration", True), _index(self.root, d / "depth", False)
            for k in rgb:
                for what, idx in (("pose", poses), ("calibration", calib)):
                    if k not in idx:
                        raise files.DatasetFileError(
                            f"{rgb[k]} has no {what} file {k}.* in {d / (what + 's' if what == 'pose' else what)}"
                        )
            for what, idx in (("poses", poses), ("calibration", calib), ("depth", depth)):
                extra = sorted(set(idx) - set(rgb))
                if extra:
                    raise files.DatasetFileError(
                        f"{d / what}/{idx[extra[0]].name} has no image in {d / 'rgb'} ({len(extra)} unpaired)"
                    )
            groups: dict[str, list] = {}
            for k in rgb:
                groups.setdefault(sequence_of(k), []).append((rgb[k], poses[k], calib[k], depth.get(k)))
            for q, items in groups.items():
                self._frames[(split, q)] = items
                self._splits[split][q] = len(items)
        if not self._frames:
            raise files.DatasetFileError(f"{self.root}: no train/, training/ or test/ folder with rgb/")
        first = next(iter(self._frames.values()))[0]
        self.image_size = read_rgb(first[0]).shape[:2]
        self.K = read_calibration(first[2], self.image_size)
        centres = [
            files.read_pose(it[1], tol=1e-3)[:3, 3] for (s, _), v in self._frames.items() if s == "train" for it in v
        ]
        self.scene_kind = side.get("scene_kind", scene_kind_from_centres(np.array(centres)))
        self.meta = {"format": self.format, "name": self.name, "sidecar": side}

    def _pose(self, split: str, seq: str, index: int) -> np.ndarray:
        return files.read_pose(self._frames[(split, seq)][index][1], tol=1e-3, repair=True)

    def _frame_K(self, split: str, seq: str, index: int) -> np.ndarray:
        return read_calibration(self._frames[(split, seq)][index][2], self.image_size)

    def _read(self, split: str, seq: str, index: int) -> RawFrame:
        img, _, calib, dpath = self._frames[(split, seq)][index]
        rgb = read_rgb(img)
        T = self._pose(split, seq, index)
        K = read_calibration(calib, rgb.shape[:2])
        if dpath is None:
            depth, coords = no_labels(self.image_size)
        else:
            d = files.read_depth_png(dpath)
            if d.shape != rgb.shape[:2]:
                raise files.DatasetFileError(
                    f"{dpath}: depth size {d.shape} != image size {rgb.shape[:2]} "
                    f"(depth must be registered to the RGB image)"
                )
            depth, coords = depth_labels(d, K, T)
        return RawFrame(rgb, depth, coords, static_instance(depth), T, K, meta={"file": str(img)})
