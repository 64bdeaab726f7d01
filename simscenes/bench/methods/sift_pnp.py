"""``sift-pnp``: a classical structure-based relocalizer built on pycolmap, the practitioner's
reference. It uses no labels (sparsity, label policy and label noise do not apply to it).

Mapping (``fit``), on the training view: SIFT on every training frame, matching of each frame
with its 20 nearest training frames in pose (hloc's pairs from poses) and triangulation **with
the known training poses**
(``simscenes.io.sfm.reconstruct``, the same pipeline as the ``sfm`` labels); then a VLAD
vocabulary (k-means of the map's RootSIFT descriptors) and one VLAD vector per training frame
for retrieval.

Localization of each query, as hloc's structure-based pipeline does it with classical parts:
SIFT on the query; retrieval of the ``retrieval_k`` training frames of highest VLAD similarity
(hloc retrieves the top 10 on 7-Scenes; pycolmap's ``VisualIndex.query`` returns its ranking into
an argument Python cannot read back, so the VLAD stays ours); 2D-3D matches by pycolmap's SIFT
matcher (``FeatureMatcher``: Lowe's ratio test at 0.8, COLMAP's distance bound, cross-check),
from every retrieved frame's triangulated keypoints; pose by pycolmap's LO-RANSAC P3P with non-linear refinement
(``estimate_and_refine_absolute_pose``), inlier threshold hloc's 12 px at 640 px width scaled
to the image width (3 px at 160 x 120). Too few matches or a failed RANSAC: not localized.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from simscenes import geometry as geo
from simscenes.bench.poses import write_poses
from simscenes.errors import DataError, SweepError
from simscenes.io import files
from simscenes.io.formats import load_dataset
from simscenes.io.sfm import SfmOptions, extraction_options, reconstruct

from .base import CellSpec, Method

MAP_FILE = "map.npz"


@dataclass(frozen=True)
class SiftPnpOptions:
    max_features: int = 2048  # SIFT features per image (COLMAP's extraction)
    peak_threshold: float = 0.001  # SIFT contrast threshold (COLMAP: 0.0067; measured: too few features here)
    retrieval_k: int = 10  # training frames matched per query
    vocabulary: int = 64  # VLAD clusters
    ratio: float = 0.8  # Lowe's ratio test (distance to the nearest / to the second nearest)
    ransac_px_at_640: float = 12.0  # RANSAC inlier threshold at 640 px width, scaled to the image
    min_matches: int = 6  # fewer 2D-3D matches: not localized
    threads: int = 1  # pycolmap threads (1: deterministic)


def _rootsift(desc_u8: np.ndarray) -> np.ndarray:
    """COLMAP's uint8 RootSIFT descriptors as unit float vectors."""
    d = desc_u8.astype(np.float32)
    return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)


def _vlad(desc_N128: np.ndarray, centres_K128: np.ndarray) -> np.ndarray:
    """VLAD of a frame's descriptors: residuals summed per nearest centre, intra- and power-
    normalised, unit length (K * 128,)."""
    k = len(centres_K128)
    v = np.zeros((k, desc_N128.shape[1]), np.float32)
    if len(desc_N128):
        nearest = np.argmax(desc_N128 @ centres_K128.T, axis=1)
        np.add.at(v, nearest, desc_N128 - centres_K128[nearest])
    v /= np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
    v = np.sign(v) * np.sqrt(np.abs(v))
    v = v.ravel()
    return v / max(float(np.linalg.norm(v)), 1e-12)


def _vocabulary(desc: np.ndarray, k: int, seed: int) -> np.ndarray:
    import cv2

    rng = np.random.default_rng(seed)
    sample = desc[rng.permutation(len(desc))[: min(len(desc), 50_000)]]
    if len(sample) < k:
        raise DataError(f"sift-pnp: {len(sample)} descriptors in the map, fewer than the {k} VLAD clusters")
    cv2.setRNGSeed(seed)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-4)
    _, _, centres = cv2.kmeans(sample, k, None, crit, 1, cv2.KMEANS_PP_CENTERS)
    return centres / np.maximum(np.linalg.norm(centres, axis=1, keepdims=True), 1e-12)


class SiftPnp(Method):
    name = "sift-pnp"
    uses_labels, uses_variants = False, False

    def __init__(self, options: SiftPnpOptions = SiftPnpOptions(), cpus: int = 1):
        self.opts, self.cpus = options, cpus

    @classmethod
    def from_cell(cls, cell: CellSpec) -> SiftPnp:
        try:
            return cls(SiftPnpOptions(**cell.options), cell.cpus)
        except TypeError as err:
            raise SweepError(f"method {cls.name}: bad options {cell.options}: {err}") from None

    def identity(self) -> dict:
        return {"method": self.name, **asdict(self.opts)}

    def _sfm_options(self, seed: int) -> SfmOptions:
        o = self.opts
        return SfmOptions(o.max_features, o.threads, seed, pairing="poses", peak_threshold=o.peak_threshold)

    def fit(self, train_view: Path, run: Path, seed: int) -> None:
        if (run / MAP_FILE).is_file():
            return
        t0 = time.perf_counter()
        ds = load_dataset(train_view)
        sfm_opts = self._sfm_options(seed)
        model, stats, feats = reconstruct(ds, sfm_opts, features=True)
        keys = sorted(feats)
        descs = [_rootsift(feats[k].descriptors) for k in keys]
        centres = _vocabulary(np.concatenate(descs), self.opts.vocabulary, seed)
        vlad = np.stack([_vlad(d, centres) for d in descs])
        offsets = np.cumsum([0] + [len(feats[k].uv) for k in keys])
        run.mkdir(parents=True, exist_ok=True)
        with files.atomic_path(run / MAP_FILE) as tmp, open(tmp, "wb") as f:
            np.savez_compressed(
                f, points=model.points, keys=np.array([f"{q}/{i}" for q, i in keys]), offsets=offsets,
                uv=np.concatenate([feats[k].uv for k in keys]),
                descriptors=np.concatenate([feats[k].descriptors for k in keys]),
                point=np.concatenate([feats[k].point for k in keys]), centres=centres, vlad=vlad,
            )  # fmt: skip
        files.write_json(
            run / "map.json", {**stats, "mapping_seconds": round(time.perf_counter() - t0, 1), **self.identity()}
        )

    def localize(self, queries, run: Path, out: Path, data: Path | None = None) -> dict[str, Path]:
        import pycolmap

        with np.load(run / MAP_FILE) as z:
            m = {k: z[k] for k in z.files}
        off, points = m["offsets"], m["points"]
        per_frame = []
        sift = pycolmap.FeatureExtractorType.SIFT
        for n in range(len(off) - 1):  # each training frame's triangulated keypoints and their descriptors
            sl = slice(off[n], off[n + 1])
            has = m["point"][sl] >= 0
            per_frame.append((pycolmap.FeatureDescriptors(sift, m["descriptors"][sl][has]), m["point"][sl][has]))
        pycolmap.logging.minloglevel = 2
        extractor = pycolmap.FeatureExtractor.create(extraction_options(self._sfm_options(0)), pycolmap.Device.cpu)
        opts = pycolmap.FeatureMatchingOptions()
        opts.num_threads, opts.sift.max_ratio, opts.sift.cross_check = self.opts.threads, self.opts.ratio, True
        matcher = pycolmap.FeatureMatcher.create(opts, pycolmap.Device.cpu)
        rows = []
        for q in queries:
            rgb = q.rgb()
            t0 = time.perf_counter()
            T = self._one(q, rgb, extractor, matcher, per_frame, m, points)
            rows.append((q.key, T, 1000 * (time.perf_counter() - t0)))
        return {self.name: write_poses(Path(out) / "poses" / f"{self.name}.txt", rows)}

    def _one(self, q, rgb, extractor, matcher, per_frame, m, points):
        import pycolmap

        grey = pycolmap.Bitmap.from_array(np.ascontiguousarray(rgb)).clone_as_grey()  # as COLMAP's mapping reads it
        kp, desc = extractor.extract(grey)
        uv = np.array([[k.x, k.y] for k in kp], np.float64).reshape(-1, 2)
        if len(uv) < self.opts.min_matches:
            return None
        qd = _rootsift(np.asarray(desc.data, np.uint8))
        top = np.argsort(-(m["vlad"] @ _vlad(qd, m["centres"])), kind="stable")[: self.opts.retrieval_k]
        pairs = set()
        for n in top:
            d, pts = per_frame[n]
            if d.data.shape[0] < 2:
                continue
            ij = matcher.match(None, desc, None, d)  # COLMAP's SIFT matcher: ratio test, mutual (cross-check)
            pairs.update(zip(ij[:, 0].tolist(), pts[ij[:, 1]].tolist()))
        if len(pairs) < self.opts.min_matches:
            return None
        i, p = (np.array(x) for x in zip(*sorted(pairs)))
        H, W = rgb.shape[:2]
        K = q.K
        camera = pycolmap.Camera(model="PINHOLE", width=W, height=H, params=[K[0, 0], K[1, 1], K[0, 2], K[1, 2]])
        est = pycolmap.AbsolutePoseEstimationOptions()
        est.ransac.max_error = self.opts.ransac_px_at_640 * W / 640.0
        pycolmap.set_random_seed(0)
        res = pycolmap.estimate_and_refine_absolute_pose(uv[i], points[p], camera, est)
        if res is None or res["num_inliers"] < 4:
            return None
        T_cw = np.vstack([res["cam_from_world"].matrix(), [0.0, 0.0, 0.0, 1.0]])
        return geo.invert_pose(T_cw) if np.isfinite(T_cw).all() else None
