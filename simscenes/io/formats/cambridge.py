"""Cambridge Landmarks reader: ``dataset_train.txt`` / ``dataset_test.txt`` and ``reconstruction.nvm``.

List files: 3 header lines, then ``seqK/frameNNNNN.png X Y Z W P Q R`` per image: the camera
centre in the world and the world-to-camera rotation as a quaternion (w, x, y, z), converted
to ``T_wc`` by ``geometry.pose_from_centre_and_quat_cw``. The focal length of each image comes
from its camera in the NVM (VisualSFM) reconstruction, matched by path without extension (the
NVM names ``.jpg``, the lists ``.png``); the principal point is the image centre.

Images are resized to 480 px height and a width rounded to a multiple of 32 (so the method's
integer downscales keep stride-8 grids), K scaled per axis. Sparse GT as in the paper (and
DSAC*'s setup): the reconstruction's 3D points seen by the image are projected with the
image's pose and K; each stride-``label_stride`` cell keeps its nearest point (z-buffer),
stored at the cell-centre pixel. Points behind the camera, outside the image or beyond
1000 m (DSAC*'s outlier filter) are dropped.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ... import geometry as geo
from .. import files
from ..dataset import Dataset, RawFrame, static_instance
from ..registration import sparse_labels
from .common import read_rgb, resize_rgb

LIST_FILES = {"train": "dataset_train.txt", "test": "dataset_test.txt"}
NVM = "reconstruction.nvm"
TARGET_HEIGHT, WIDTH_MULTIPLE = 480, 32


def _stem(name: str) -> str:
    return name.rsplit(".", 1)[0]


def read_list(path: Path) -> list[tuple[str, np.ndarray, int]]:
    """(image path, T_wc, line number) per image line; errors name the file and line."""
    if not path.is_file():
        raise files.DatasetFileError(f"missing list file: {path}")
    out = []
    for no, line in enumerate(files.read_text(path).splitlines(), 1):
        if no <= 3 or not line.strip():
            continue
        parts = line.split()
        if len(parts) != 8:
            raise files.DatasetFileError(
                f"{path} line {no}: expected 'image X Y Z W P Q R' (8 fields), got {len(parts)}"
            )
        try:
            vals = np.array([float(x) for x in parts[1:]])
        except ValueError:
            raise files.DatasetFileError(f"{path} line {no}: non-numeric pose in {line.strip()!r}") from None
        n = np.linalg.norm(vals[3:])
        if not np.all(np.isfinite(vals)) or abs(n - 1.0) > 1e-2:
            raise files.DatasetFileError(f"{path} line {no}: quaternion norm {n:.4f} is not 1 (not a rotation)")
        out.append((parts[0], geo.pose_from_centre_and_quat_cw(vals[:3], vals[3:]), no))
    if not out:
        raise files.DatasetFileError(f"{path}: no image lines after the 3 header lines")
    return out


def read_nvm(path: Path) -> tuple[dict[str, tuple[int, float]], np.ndarray, list[np.ndarray]]:
    """{image stem: (camera index, focal)}, points (P, 3), and per camera the indices of the
    points it observes. Errors name the file and line."""
    if not path.is_file():
        raise files.DatasetFileError(f"missing reconstruction: {path}")
    lines = [(no, ln.split()) for no, ln in enumerate(files.read_text(path).splitlines(), 1) if ln.strip()]
    if not lines or lines[0][1][0] != "NVM_V3":
        raise files.DatasetFileError(f"{path} line 1: not an NVM_V3 file")

    def count(k: int) -> int:
        no, toks = lines[k]
        if len(toks) != 1 or not toks[0].isdigit():
            raise files.DatasetFileError(f"{path} line {no}: expected a count, got {' '.join(toks)!r}")
        return int(toks[0])

    n_cam = count(1)
    cams: dict[str, tuple[int, float]] = {}
    for c in range(n_cam):
        no, toks = lines[2 + c]
        try:
            f = float(toks[1])
        except (IndexError, ValueError):
            raise files.DatasetFileError(f"{path} line {no}: expected '<image> <focal> ...'") from None
        cams[_stem(toks[0])] = (c, f)
    k = 2 + n_cam
    n_pts = count(k) if k < len(lines) else 0
    pts = np.zeros((n_pts, 3))
    seen: list[list[int]] = [[] for _ in range(n_cam)]
    for p in range(n_pts):
        no, toks = lines[k + 1 + p]
        try:
            pts[p] = [float(x) for x in toks[:3]]
            m = int(toks[6])
            views = [int(toks[7 + 4 * v]) for v in range(m)]
        except (IndexError, ValueError):
            raise files.DatasetFileError(f"{path} line {no}: malformed point line") from None
        for c in views:
            if not 0 <= c < n_cam:
                raise files.DatasetFileError(
                    f"{path} line {no}: point seen by camera {c}, but the file has {n_cam} cameras (unknown camera)"
                )
            seen[c].append(p)
    return cams, pts, [np.array(s, dtype=np.int64) for s in seen]


def output_size(h0: int, w0: int) -> tuple[int, int]:
    w = int(round(w0 * TARGET_HEIGHT / h0 / WIDTH_MULTIPLE)) * WIDTH_MULTIPLE
    return TARGET_HEIGHT, max(w, WIDTH_MULTIPLE)


class CambridgeDataset(Dataset):
    format = "cambridge"
    signature = "Cambridge dataset_train.txt + reconstruction.nvm"

    @staticmethod
    def detect(root: Path) -> bool:
        return (root / "dataset_train.txt").is_file() or (root / NVM).is_file()

    def __init__(self, root, **kw):
        super().__init__(**kw)
        self.root = Path(root)
        self.name, self.scene_kind = self.root.name, "outdoor"
        cams, self.points, self.seen = read_nvm(self.root / NVM)
        self._frames: dict[tuple[str, str], list[tuple[Path, np.ndarray, int]]] = {}
        for split, fname in LIST_FILES.items():
            groups: dict[str, list] = {}
            for name, T, no in read_list(self.root / fname):
                img = files.inside(self.root, name, f"{self.root / fname} line {no}")
                if _stem(name) not in cams:
                    raise files.DatasetFileError(f"{self.root / fname} line {no}: {name} has no camera in {NVM}")
                if not img.is_file():
                    raise files.DatasetFileError(f"{self.root / fname} line {no}: image {img} does not exist")
                groups.setdefault(str(Path(name).parent), []).append((img, T, cams[_stem(name)]))
            self._splits[split] = {}
            for q, items in groups.items():
                self._frames[(split, q)] = sorted(items, key=lambda it: it[0].name)
                self._splits[split][q] = len(items)
        img0, _, (_, f0) = next(iter(self._frames.values()))[0]
        self.orig_size = read_rgb(img0).shape[:2]
        self.image_size = output_size(*self.orig_size)
        self.K = self._K(f0)
        self.meta = {"format": self.format, "name": self.name, "points": int(len(self.points))}

    def _K(self, focal: float) -> np.ndarray:
        h0, w0 = self.orig_size
        K0 = geo.intrinsics(focal, focal, w0 / 2.0, h0 / 2.0)
        return geo.scale_intrinsics(K0, self.image_size[1] / w0, self.image_size[0] / h0)

    def _pose(self, split: str, seq: str, index: int) -> np.ndarray:
        return self._frames[(split, seq)][index][1].copy()

    def _frame_K(self, split: str, seq: str, index: int) -> np.ndarray:
        return self._K(self._frames[(split, seq)][index][2][1])

    def _read(self, split: str, seq: str, index: int) -> RawFrame:
        img, T, (cam, focal) = self._frames[(split, seq)][index]
        rgb = read_rgb(img)
        if rgb.shape[:2] != self.orig_size:
            raise files.DatasetFileError(f"{img}: size {rgb.shape[:2]} differs from the first image's {self.orig_size}")
        rgb = resize_rgb(rgb, self.image_size)
        K = self._K(focal)
        depth, coords = sparse_labels(self.points[self.seen[cam]], K, T, self.image_size, self.label_stride)
        return RawFrame(rgb, depth, coords, static_instance(depth), T.copy(), K, meta={"file": str(img)})
