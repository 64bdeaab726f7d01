"""COLMAP model reader: a folder with ``images/`` and a model in ``sparse/0/`` (or ``sparse/``),
binary or text, read by pycolmap; what COLMAP, GLOMAP or a capture app made of a user's own
images, or ``simscenes export --format colmap``.

Every registered image of the model is a frame: its pose is ``T_wc = cam_from_world^-1``; its
K comes from its camera (``PINHOLE``, or ``SIMPLE_PINHOLE`` with fx = fy; COLMAP's pixel
convention is this package's, so K is read as it is); any other camera model, which has lens
distortion, is refused naming it (``simscenes undistort`` makes a PINHOLE copy through pycolmap's
undistorter). Labels
are SfM-like: the points3D the image observes, each at the stride cell its keypoint falls in
(the nearest per cell), depth the point's z in the camera. Splits: the images named in
``test_list.txt`` (one name a line), else those whose name starts with ``test/``, are the test
split, the others train; sequences are the folders of the image names (``train/seq-00/...`` ->
``seq-00``, a name without a folder -> ``images``), frames ordered by name.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ... import geometry as geo
from .. import files, validate
from ..dataset import Dataset, RawFrame, static_instance
from ..registration import sparse_labels
from .common import read_rgb, read_sidecar, scene_kind_from_centres

MODELS = ("sparse/0", "sparse")
TEST_LIST = "test_list.txt"
PINHOLE_MODELS = ("PINHOLE", "SIMPLE_PINHOLE")


def model_folder(root: Path) -> Path | None:
    """The model's folder under ``root``: ``sparse/0`` or ``sparse`` holding cameras.bin / .txt."""
    for m in MODELS:
        if any((root / m / f"cameras.{ext}").is_file() for ext in ("bin", "txt")):
            return root / m
    return None


class ColmapDataset(Dataset):
    format = "colmap"
    signature = "COLMAP images/ + sparse/0/ (or sparse/) cameras, images, points3D"

    @staticmethod
    def detect(root: Path) -> bool:
        return (root / "images").is_dir() and model_folder(root) is not None

    def __init__(self, root, **kw):
        import pycolmap

        super().__init__(**kw)
        self.root = Path(root)
        folder = model_folder(self.root)
        if folder is None:
            raise files.DatasetFileError(f"{self.root}: no COLMAP model in {' or '.join(MODELS)}")
        try:
            rec = pycolmap.Reconstruction(str(folder))
        except Exception as err:  # pycolmap raises plain errors for truncated or foreign files
            raise files.DatasetFileError(f"{folder}: not a readable COLMAP model ({err})") from None
        side = read_sidecar(self.root)
        self.name = side.get("name", self.root.name)
        tests = self._test_names()
        groups: dict[tuple[str, str], list] = {}
        registered = [im for im in rec.images.values() if im.has_pose]
        validate.unique((im.name for im in registered), f"{folder} images")
        for im in registered:
            cam = rec.cameras[im.camera_id]
            model = cam.model.name
            if model not in PINHOLE_MODELS:
                raise files.DatasetFileError(
                    f"{folder}: image {im.name} has a {model} camera (lens distortion); this reader takes "
                    f"{' or '.join(PINHOLE_MODELS)}: undistort it first (simscenes undistort {self.root} --out NEW)"
                )
            p = cam.params
            K = geo.intrinsics(p[0], p[0], p[1], p[2]) if model == "SIMPLE_PINHOLE" else geo.intrinsics(*p[:4])
            T_cw = np.eye(4)
            T_cw[:3] = im.cam_from_world().matrix()
            q = np.asarray(im.cam_from_world().rotation.quat)
            if not abs(float(np.linalg.norm(q)) - 1.0) < validate.POSE_TOL:  # pycolmap does not normalize it
                norm = float(np.linalg.norm(q))
                raise files.DatasetFileError(f"{folder} image {im.name}: its quaternion has norm {norm:g}, not 1")
            validate.pose(geo.invert_pose(T_cw), f"{folder} image {im.name}")
            seen = np.array([rec.points3D[q.point3D_id].xyz for q in im.points2D if q.has_point3D()]).reshape(-1, 3)
            path = files.inside(self.root / "images", im.name, f"{folder} image {im.image_id}")
            split = "test" if (im.name in tests if tests is not None else im.name.startswith("test/")) else "train"
            seq = Path(im.name).parent.name or "images"
            files.safe_name(seq, f"{folder} image {im.name}")
            groups.setdefault((split, seq), []).append(
                (im.name, path, geo.invert_pose(T_cw), K, (int(cam.height), int(cam.width)), seen)
            )
        if not groups:
            raise files.DatasetFileError(f"{folder}: the model has no registered image")
        self._frames = {k: sorted(v, key=lambda it: it[0]) for k, v in groups.items()}
        for (split, seq), items in self._frames.items():
            self._splits.setdefault(split, {})[seq] = len(items)
        sizes = {it[4] for items in self._frames.values() for it in items}
        if len(sizes) > 1:
            raise files.DatasetFileError(f"{folder}: cameras of different image sizes {sorted(sizes)}; one size only")
        self.image_size = sizes.pop()
        first = next(iter(self._frames.values()))[0]
        self.K = first[3].copy()
        centres = np.array([it[2][:3, 3] for items in self._frames.values() for it in items])
        self.scene_kind = side.get("scene_kind") or scene_kind_from_centres(centres)
        self.meta = {"format": self.format, "name": self.name, "model": str(folder), "points": len(rec.points3D)}

    def _test_names(self) -> set[str] | None:
        p = self.root / TEST_LIST
        if not p.is_file():
            return None
        return {ln.strip() for ln in files.read_text(p).splitlines() if ln.strip()}

    def _pose(self, split: str, seq: str, index: int) -> np.ndarray:
        return self._frames[(split, seq)][index][2].copy()

    def _frame_K(self, split: str, seq: str, index: int) -> np.ndarray:
        return self._frames[(split, seq)][index][3].copy()

    def _read(self, split: str, seq: str, index: int) -> RawFrame:
        name, path, T, K, hw, seen = self._frames[(split, seq)][index]
        rgb = read_rgb(path)
        if rgb.shape[:2] != hw:
            raise files.DatasetFileError(f"{path}: size {rgb.shape[:2]} differs from its camera's {hw}")
        depth, coords = sparse_labels(seen, K, T, hw, self.label_stride)
        return RawFrame(rgb, depth, coords, static_instance(depth), T.copy(), K.copy(), meta={"file": name})
