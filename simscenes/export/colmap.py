"""A dataset as a COLMAP model, the format hloc, COLMAP, GLOMAP, nerfstudio and gsplat read:

    images/<split>/<seq>/frame-NNNNNN.png    every exported frame's RGB
    sparse/0/{cameras,images,points3D,rigs,frames}.bin   (``--text``: .txt) the training split:
        one PINHOLE camera per distinct K (COLMAP's pixel convention is ours: the centre of the
        top-left pixel at (0.5, 0.5), so K is written as it is), each image's exact pose
        (cam_from_world = T_wc^-1), and points3D with their tracks
    queries_with_intrinsics.txt              the test split as hloc's query list:
                                             ``NAME PINHOLE W H fx fy cx cy``

points3D (``points``):

- ``depth`` (default): from the exact depth, at up to ``KEYPOINTS`` corners (Shi-Tomasi) per
  training image among its labelled static pixels (every pixel without a label spec; never an
  occluder), snapped to their pixel's centre and back-projected through the pose; each point is
  then observed in every other training image whose camera sees it unoccluded (its projection
  lands on a pixel whose depth agrees within ``DEPTH_TOL``), at its exact projection, so a track
  reprojects into each of its images to float rounding.
- ``sfm``: a real pycolmap structure from motion of the training images (SIFT, matching with
  each image's nearest views by the known poses, triangulation with the poses fixed;
  ``simscenes.io.sfm``): its points, tracks and keypoints as COLMAP made them, so they carry
  real SfM error (the export's sidecar states their mean reprojection error).

With ``queries`` (a command method's frames to localize) only the images and the query list are
written: no poses, no model.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from .. import geometry as geo
from ..errors import ExportError
from ..io import files
from ..scene import STATIC_ID
from .base import Writer

POINTS = ("depth", "sfm")
KEYPOINTS = 256  # per training image
DEPTH_TOL = 0.01  # relative depth agreement for an observation in another image
QUERY_LIST = "queries_with_intrinsics.txt"


class ColmapWriter(Writer):
    format = "colmap"
    options = frozenset({"text", "points"})
    choices = {"points": POINTS}

    def __init__(self, *a):
        super().__init__(*a)
        if self.ds.format != "simscenes" and not self.queries:
            raise ExportError("--format colmap needs a simscenes dataset (its exact depth makes the points)")
        self.K0 = self.ds.K
        self._train: list[tuple] = []  # per training image: name, K, T_wc, then its points (see frame)
        self._queries: list[str] = []
        self._sfm = None
        how = {
            "depth": f"exact depth at up to {KEYPOINTS} Shi-Tomasi corners per training image, tracks by visibility",
            "sfm": "pycolmap SfM of the training images (SIFT, pairs by the known poses, triangulation, poses fixed)",
        }
        self.sidecar_extra = {
            "model": "sparse/0: " + ("text" if self.text else "binary") + " COLMAP model of the training split",
            "points3D": how[self.points],
            "queries": QUERY_LIST,
        }
        if self.points == "sfm" and not self.queries and "train" in {s for s, _ in self.names}:
            from ..io.sfm import SfmOptions, reconstruct

            model, stats, feats = reconstruct(self.ds, SfmOptions(pairing="poses"), features=True)
            self._sfm = (model, feats)
            self.sidecar_extra["sfm"] = {**stats, "mean_reprojection_error_px": float(model.error_px.mean())}

    def frame(self, part: Path, s: str, q: str, i: int) -> None:
        name = f"{s}/{self.names[(s, q)]}/frame-{i:06d}.png"
        f = self.ds.frame(s, q, i)
        (part / "images" / name).parent.mkdir(parents=True, exist_ok=True)
        files.write_png(part / "images" / name, f.rgb)
        if s != "train" or self.queries:
            self._queries.append(name)
            return
        if self._sfm is not None:  # the SfM's keypoints that have a point, and those points' ids
            model, feats = self._sfm
            kp = feats.get((q, i))
            has = np.zeros(0, bool) if kp is None else kp.point >= 0
            uv = np.zeros((0, 2)) if kp is None else kp.uv[has]
            self._train.append((name, f.K, f.T_wc, uv, np.zeros(0, np.int64) if kp is None else kp.point[has]))
            return
        H, W = f.observed_depth.shape
        static = (f.observed_depth > 0) & (f.instance == STATIC_ID) & f.label_mask
        gray = cv2.cvtColor(f.rgb, cv2.COLOR_RGB2GRAY)
        corners = cv2.goodFeaturesToTrack(gray, KEYPOINTS, 0.01, 2, mask=static.astype(np.uint8))
        xy = np.zeros((0, 2)) if corners is None else corners.reshape(-1, 2)  # OpenCV: pixel centres at integers
        ij = {(min(int(y + 0.5), H - 1), min(int(x + 0.5), W - 1)) for x, y in xy}
        ij = np.array(sorted(p for p in ij if static[p]), dtype=np.int64).reshape(-1, 2)
        uv = ij[:, ::-1] + 0.5  # our convention, and COLMAP's
        xyz = f.observed_coords[ij[:, 0], ij[:, 1]].astype(np.float64)
        rgb = f.rgb[ij[:, 0], ij[:, 1]]
        visible = (f.observed_depth > 0) & (f.instance == STATIC_ID)
        self._train.append((name, f.K, f.T_wc, uv, xyz, rgb, np.where(visible, f.observed_depth, 0).astype(np.float32)))

    def finish(self, part: Path, src: Path) -> None:
        if not self.queries:
            self._model(part / "sparse" / "0")
        lines = []
        for name in self._queries:
            s, q, stem = name.split("/")
            K = self.ds.frame_K(s, self._source_seq(s, q), int(stem[6:12]))
            H, W = self.ds.image_size
            lines.append(f"{name} PINHOLE {W} {H} " + " ".join(repr(float(v)) for v in _pinhole(K)))
        files.atomic_write_text(part / QUERY_LIST, "".join(f"{line}\n" for line in lines))
        super().finish(part, src)

    def _source_seq(self, s: str, exported: str) -> str:
        return next(q for (s2, q), v in self.names.items() if s2 == s and v == exported)

    def _model(self, folder: Path) -> None:
        """The training split as a pycolmap Reconstruction, written binary (or text)."""
        points, colours, obs = self._sfm_points() if self._sfm is not None else self._depth_points()
        self._write(folder, points, colours, obs)

    def _sfm_points(self):
        model, _ = self._sfm
        obs = [[(p_uv, int(pid)) for p_uv, pid in zip(uv, ids)] for (_, _, _, uv, ids) in self._train]
        colours = np.zeros((len(model.points), 3), np.uint8)
        for (name, *_), o in zip(self._train, obs):  # a point's colour: its first observation's pixel
            s, q, stem = name.split("/")
            rgb = self.ds.raw(s, self._source_seq(s, q), int(stem[6:12])).rgb
            H, W = rgb.shape[:2]
            for p_uv, pid in o:
                if not colours[pid].any():
                    colours[pid] = rgb[min(int(p_uv[1]), H - 1), min(int(p_uv[0]), W - 1)]
        return list(model.points), list(colours), obs

    def _depth_points(self):
        H, W = self.ds.image_size
        obs: list[list[tuple[np.ndarray, int]]] = [[] for _ in self._train]  # per image: (uv, point id)
        points, colours = [], []
        for a, (_, _, _, uv, xyz, rgb, _) in enumerate(self._train):
            for k in range(len(xyz)):
                points.append(xyz[k])
                colours.append(rgb[k])
                obs[a].append((uv[k], len(points) - 1))
        P_N3 = np.array(points, dtype=np.float64).reshape(-1, 3)
        for b, (_, K, T_wc, _, _, _, depth) in enumerate(self._train):  # observations in the other images
            seen_uv, z = geo.project(K, T_wc, P_N3)
            ok = (z > 0) & (seen_uv[:, 0] >= 0) & (seen_uv[:, 0] < W) & (seen_uv[:, 1] >= 0) & (seen_uv[:, 1] < H)
            px = np.floor(seen_uv[ok]).astype(np.int64)
            d = depth[px[:, 1], px[:, 0]]
            agree = (d > 0) & (np.abs(d - z[ok]) <= DEPTH_TOL * z[ok])
            own = {pid for _, pid in obs[b]}
            for pid, p_uv in zip(np.flatnonzero(ok)[agree], seen_uv[ok][agree]):
                if pid not in own:
                    obs[b].append((p_uv, int(pid)))
        return points, colours, obs

    def _write(self, folder: Path, points, colours, obs) -> None:
        import pycolmap

        H, W = self.ds.image_size
        rec, cams = pycolmap.Reconstruction(), {}
        tracks = [pycolmap.Track() for _ in points]
        for b, (name, K, T_wc, *_) in enumerate(self._train):
            key = tuple(np.round(_pinhole(K), 12))
            if key not in cams:
                cams[key] = pycolmap.Camera(
                    model="PINHOLE", width=W, height=H, params=list(key), camera_id=len(cams) + 1
                )
                rec.add_camera_with_trivial_rig(cams[key])
            image = pycolmap.Image(name=name, camera_id=cams[key].camera_id, image_id=b + 1)
            image.points2D = [pycolmap.Point2D(np.asarray(p, np.float64)) for p, _ in obs[b]]
            T_cw = geo.invert_pose(T_wc)
            rec.add_image_with_trivial_frame(image, pycolmap.Rigid3d(pycolmap.Rotation3d(T_cw[:3, :3]), T_cw[:3, 3]))
            for k, (_, pid) in enumerate(obs[b]):
                tracks[pid].add_element(b + 1, k)
        for xyz, rgb, track in zip(points, colours, tracks):
            if track.length() == 0:
                continue  # a point no exported image observes
            rec.add_point3D(np.asarray(xyz, np.float64), track, np.asarray(rgb, np.uint8))
        folder.mkdir(parents=True, exist_ok=True)
        (rec.write_text if self.text else rec.write)(str(folder))


def _pinhole(K: np.ndarray) -> tuple[float, float, float, float]:
    """COLMAP PINHOLE params (fx, fy, cx, cy) of K; a skewed K has no PINHOLE form."""
    if abs(K[0, 1]) > 1e-12:
        raise ExportError(f"K has skew {K[0, 1]:g}: COLMAP's PINHOLE camera cannot hold it")
    return float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])
