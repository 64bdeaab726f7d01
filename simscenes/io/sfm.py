"""SfM labels (sparsity ``sfm`` / ``sfm:FRACTION``): a real structure-from-motion triangulation of
a dataset's training frames with pycolmap, used as sparse, noisy labels the way the paper builds
its Cambridge labels.

1. SIFT features of every training frame (pycolmap, CPU), one PINHOLE camera per frame size
   with the dataset's K;
2. matches: exhaustive up to ``EXHAUSTIVE_MAX`` frames, else sequential (each frame with the next
   ``SEQUENTIAL_OVERLAP`` of its sequence), geometric verification;
3. triangulation **with the known poses** (`pycolmap.triangulate_points`, frames fixed: no bundle
   adjustment of the poses), COLMAP's filters (track length >= 2, reprojection error, angle);
4. per frame, the points it observes are projected with its pose and z-buffered per stride cell
   (``registration.sparse_labels``, as the Cambridge reader does): depth and coordinates are the
   point's, not the exact surface's, so the labels carry real SfM error.

The model is cached in the user's cache folder, never in the dataset (``$SIMSCENES_CACHE``, else
``$XDG_CACHE_HOME/simscenes``, else ``~/.cache/simscenes``; ``sfm/KEY/``, KEY: the options and the
dataset's identity), with the sha256 of its arrays: a damaged or edited cache is made again.
pycolmap runs single-threaded by default: its multi-threaded matching and triangulation give
slightly different point sets from run to run (measured: 1057 vs 1058 points), the
single-threaded run the same points every time (tested). Test frames get no SfM labels.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import tempfile
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .. import geometry as geo
from ..errors import DataError
from ..hashing import digest
from . import files, gate
from .registration import sparse_labels

log = logging.getLogger(__name__)
CACHE_ENV = "SIMSCENES_CACHE"
MODEL_FILE, INFO_FILE = "model.npz", "sfm.json"

EXHAUSTIVE_MAX = 200
SEQUENTIAL_OVERLAP = 10
OUTLIER_M = 0.1  # label error above this counts as an outlier in the report


POSE_NEIGHBOURS = 20  # pairing "poses": each frame is matched with this many nearest training frames
POSE_MAX_AXIS_DEG = 60.0  # ... among those looking within this angle of its optical axis


@dataclass(frozen=True)
class SfmOptions:
    max_features: int = 2048
    threads: int = 1
    seed: int = 0
    # "auto": exhaustive matching up to EXHAUSTIVE_MAX frames, else sequential (the sfm labels);
    # "poses": each frame with its POSE_NEIGHBOURS nearest training frames by the known poses
    # (hloc's pairs from poses: tracks across sequences, as a map for localization wants)
    pairing: str = "auto"
    # SIFT's contrast threshold (None: COLMAP's, 0.02 / 3); small, soft rendered images need less
    peak_threshold: float | None = None

    def key(self) -> dict:
        """The options that identify a cached model (those added later only when not at their
        default, so caches made before they existed stay valid)."""
        d = asdict(self)
        for k, default in (("pairing", "auto"), ("peak_threshold", None)):
            if d[k] == default:
                d.pop(k)
        return d


@dataclass
class SfmModel:
    """Triangulated points (P, 3), their track lengths and reprojection errors (px), and the
    points each training frame observes (``seen[(seq, index)]``: point indices)."""

    points: np.ndarray
    track_length: np.ndarray
    error_px: np.ndarray
    seen: dict

    def save(self, folder: Path) -> None:
        keys = sorted(self.seen)
        with files.atomic_path(folder / MODEL_FILE) as tmp, open(tmp, "wb") as f:
            np.savez_compressed(
                f,
                points=self.points,
                track_length=self.track_length,
                error_px=self.error_px,
                frames=np.array([f"{q}/{i}" for q, i in keys]),
                offsets=np.cumsum([0] + [len(self.seen[k]) for k in keys]),
                seen=np.concatenate([self.seen[k] for k in keys]) if keys else np.zeros(0, np.int64),
            )

    @classmethod
    def load(cls, folder: Path) -> SfmModel:
        with np.load(folder / MODEL_FILE, allow_pickle=False) as z:
            off, seen = z["offsets"], z["seen"]
            frames = [(f.rsplit("/", 1)[0], int(f.rsplit("/", 1)[1])) for f in z["frames"]]
            per = {k: seen[off[n] : off[n + 1]] for n, k in enumerate(frames)}
            return cls(z["points"], z["track_length"], z["error_px"], per)


def cache_root() -> Path:
    """The user's cache folder for simscenes (``$SIMSCENES_CACHE``, ``$XDG_CACHE_HOME/simscenes``
    or ``~/.cache/simscenes``)."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "simscenes"


def _key(ds, opts: SfmOptions) -> str:
    ident = ds.identity() if ds.format == "simscenes" else [ds.format, ds.identity(), os.path.realpath(ds.root)]
    return digest({"dataset": ident, **opts.key()})


def _cached(folder: Path) -> SfmModel | None:
    """The model cached in ``folder`` when its sha256 matches the one recorded beside it, else None
    (nothing there, or damaged or edited: a warning, and it is made again)."""
    if not (folder / MODEL_FILE).is_file():
        return None
    try:
        info = files.read_json(folder / INFO_FILE)
        if hashlib.sha256((folder / MODEL_FILE).read_bytes()).hexdigest() != info.get("model_sha256"):
            raise files.DatasetFileError("its sha256 differs from the one recorded")
        return SfmModel.load(folder)
    except (files.DatasetFileError, OSError, ValueError, KeyError, TypeError, AttributeError, EOFError,
            zipfile.BadZipFile) as err:  # fmt: skip
        log.warning("%s: the cached SfM model is unusable (%s); reconstructing it", folder, err)
        return None


def model_for(ds, opts: SfmOptions = SfmOptions()) -> SfmModel:
    """The dataset's SfM model: loaded from the user's cache (``cache_root``), else reconstructed
    and cached there."""
    key = _key(ds, opts)
    cached = _cached(cache_root() / "sfm" / key)
    if cached is not None:
        return cached
    model, stats = reconstruct(ds, opts)
    root = cache_root()
    root.mkdir(parents=True, exist_ok=True)
    folder = gate.folder(root, "sfm", key)
    model.save(folder)
    sha = hashlib.sha256((folder / MODEL_FILE).read_bytes()).hexdigest()
    files.write_json(folder / INFO_FILE, {"options": asdict(opts), "model_sha256": sha, **stats})
    return model


def _frames(ds) -> list[tuple[str, int]]:
    return [(q, i) for q in ds.sequences("train") for i in range(ds.num_frames("train", q))]


@dataclass
class Features:
    """One training frame's SIFT features as COLMAP extracted them: keypoints (N, 2) in pixels
    (the top-left pixel's centre at (0.5, 0.5), this package's convention), descriptors (N, 128)
    uint8 (COLMAP's RootSIFT scaled by 512), and the triangulated point of each (N,) (index into
    ``SfmModel.points``, -1: none)."""

    uv: np.ndarray
    descriptors: np.ndarray
    point: np.ndarray


def extraction_options(opts: SfmOptions):
    import pycolmap

    extract = pycolmap.FeatureExtractionOptions()
    extract.num_threads, extract.use_gpu = opts.threads, False
    extract.sift.max_num_features = opts.max_features
    if opts.peak_threshold is not None:
        extract.sift.peak_threshold = opts.peak_threshold
    return extract


def _pose_pairs(ds, frames, name_of) -> list[tuple[str, str]]:
    """Each frame with its ``POSE_NEIGHBOURS`` nearest frames (camera centre) among those whose
    optical axis is within ``POSE_MAX_AXIS_DEG`` of its own; each unordered pair once."""
    names = {v: k for k, v in name_of.items()}
    T = np.stack([ds.poses("train", q)[i] for q, i in frames])
    centres, axes = T[:, :3, 3], T[:, :3, 2]
    near = axes @ axes.T >= np.cos(np.radians(POSE_MAX_AXIS_DEG))
    dist = np.linalg.norm(centres[:, None] - centres[None], axis=-1)
    dist[~near] = np.inf
    np.fill_diagonal(dist, np.inf)
    pairs = set()
    for a in range(len(frames)):
        for b in np.argsort(dist[a], kind="stable")[:POSE_NEIGHBOURS]:
            if np.isfinite(dist[a, b]):
                pairs.add((min(a, int(b)), max(a, int(b))))
    return [(names[frames[a]], names[frames[b]]) for a, b in sorted(pairs)]


def reconstruct(ds, opts: SfmOptions, features: bool = False) -> tuple[SfmModel, dict] | tuple[SfmModel, dict, dict]:
    """Run features, matching and triangulation with the known poses (see the module text); with
    ``features``, also every training frame's ``Features`` (``{(seq, index): Features}``)."""
    import pycolmap

    frames = _frames(ds)
    if not frames:
        raise DataError(f"SfM labels: {ds.root} has no training frames")
    pycolmap.logging.minloglevel = 2  # errors only: COLMAP logs every image otherwise
    work = Path(tempfile.mkdtemp(prefix="simscenes-sfm-"))
    try:
        image_dir = work / "images"
        image_dir.mkdir()
        name_of = {}
        for q, i in frames:  # the RGB of each frame as PNG (any reader's format), one flat folder
            name = f"{q}__{i:06d}.png"
            files.write_png(image_dir / name, ds.raw("train", q, i).rgb, 1)  # raw: no labels needed
            name_of[name] = (q, i)
        db = work / "database.db"
        pycolmap.set_random_seed(opts.seed)
        K = ds.K
        reader = pycolmap.ImageReaderOptions()
        reader.camera_model = "PINHOLE"
        reader.camera_params = ",".join(repr(float(v)) for v in (K[0, 0], K[1, 1], K[0, 2], K[1, 2]))
        extract = extraction_options(opts)
        cpu = pycolmap.Device.cpu
        pycolmap.extract_features(
            db, image_dir, sorted(name_of), camera_mode=pycolmap.CameraMode.SINGLE, reader_options=reader,
            extraction_options=extract, device=cpu,
        )  # fmt: skip
        match = pycolmap.FeatureMatchingOptions()
        match.num_threads, match.use_gpu = opts.threads, False
        if opts.pairing == "poses":
            pairs_file = work / "pairs.txt"
            pairs_file.write_text("".join(f"{a} {b}\n" for a, b in _pose_pairs(ds, frames, name_of)))
            pairing = pycolmap.ImportedPairingOptions()
            pairing.match_list_path = str(pairs_file)
            pycolmap.match_image_pairs(db, matching_options=match, pairing_options=pairing, device=cpu)
        elif len(frames) <= EXHAUSTIVE_MAX:
            pycolmap.match_exhaustive(db, matching_options=match, device=cpu)
        else:
            pairing = pycolmap.SequentialPairingOptions()
            pairing.overlap = SEQUENTIAL_OVERLAP
            pycolmap.match_sequential(db, matching_options=match, pairing_options=pairing, device=cpu)
        rec = pycolmap.Reconstruction()
        database = pycolmap.Database.open(db)
        try:
            for cam in database.read_all_cameras():
                rec.add_camera_with_trivial_rig(cam)
            for im in database.read_all_images():
                q, i = name_of[im.name]
                T_cw = geo.invert_pose(ds.poses("train", q)[i])
                image = pycolmap.Image(name=im.name, camera_id=im.camera_id, image_id=im.image_id)
                pose = pycolmap.Rigid3d(pycolmap.Rotation3d(T_cw[:3, :3]), T_cw[:3, 3])
                rec.add_image_with_trivial_frame(image, pose)
        finally:
            database.close()
        tri = pycolmap.IncrementalPipelineOptions()
        tri.fix_existing_frames, tri.num_threads, tri.random_seed = True, opts.threads, opts.seed
        (work / "sparse").mkdir()
        out = pycolmap.triangulate_points(rec, db, image_dir, work / "sparse", options=tri)
        ids = sorted(out.points3D)
        if not ids:
            raise DataError(
                f"SfM: triangulating the {len(frames)} training frames of {ds.root} gave 0 points (too little "
                "texture or too small images to match); SfM labels or points need frames it can match"
            )
        index = {pid: k for k, pid in enumerate(ids)}
        pts = np.array([out.points3D[p].xyz for p in ids], np.float64)
        track = np.array([out.points3D[p].track.length() for p in ids], np.int64)
        err = np.array([out.points3D[p].error for p in ids], np.float64)
        seen = {k: np.zeros(0, np.int64) for k in frames}
        feats = {}
        for im in out.images.values():
            obs = [index[p.point3D_id] for p in im.points2D if p.has_point3D()]
            seen[name_of[im.name]] = np.unique(np.array(obs, np.int64))
            if features:
                point = np.array([index[p.point3D_id] if p.has_point3D() else -1 for p in im.points2D], np.int64)
                feats[name_of[im.name]] = (im.image_id, point)
        if features:
            database = pycolmap.Database.open(db)
            try:
                for key, (image_id, point) in feats.items():
                    kp = np.asarray(database.read_keypoints(image_id))[:, :2].astype(np.float64)
                    desc = np.asarray(database.read_descriptors(image_id).data, np.uint8)
                    feats[key] = Features(kp, desc, point)
            finally:
                database.close()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    stats = {"frames": len(frames), "points": len(pts), "mean_track_length": float(track.mean())}
    return (SfmModel(pts, track, err, seen), stats) + ((feats,) if features else ())


def frame_labels(model: SfmModel, ds, seq: str, index: int, T_wc, K, stride: int):
    """(depth, coords) SfM labels of training frame (seq, index) on the stride grid."""
    return sparse_labels(model.points[model.seen.get((seq, index), np.zeros(0, np.int64))], K, T_wc,
                         ds.image_size, stride)  # fmt: skip


def report(ds, model: SfmModel, threshold_m: float = OUTLIER_M) -> dict:
    """Points, track lengths, labelled share per frame and the label error against the exact
    depth at each label's own pixel (median, 90th percentile, share above ``threshold_m``)."""
    s = ds.label_stride
    cells = (ds.image_size[0] // s) * (ds.image_size[1] // s)
    shares, errors = [], []
    for q, i in _frames(ds):
        f = ds.frame("train", q, i)
        shares.append(float(f.label_mask.sum()) / cells)
        pts = f.coords[f.label_mask].astype(np.float64)
        if len(pts):
            uv, z = geo.project(f.K, f.T_wc, pts)
            px = np.clip(np.floor(uv).astype(int), 0, [ds.image_size[1] - 1, ds.image_size[0] - 1])
            truth = f.observed_depth[px[:, 1], px[:, 0]]
            errors.append(np.where(truth > 0, np.abs(z - truth), np.inf))
    e = np.concatenate(errors) if errors else np.zeros(0)
    finite = e[np.isfinite(e)]
    return {
        "points": int(len(model.points)),
        "track_length": {"median": float(np.median(model.track_length)), "mean": float(model.track_length.mean())},
        "labelled_share": {"mean": float(np.mean(shares)), "min": float(np.min(shares)), "max": float(np.max(shares))},
        "label_error_m": {
            "median": float(np.median(finite)) if finite.size else None,
            "p90": float(np.percentile(finite, 90)) if finite.size else None,
            f"share_above_{threshold_m}": float(np.mean(e > threshold_m)) if e.size else None,
        },
    }


def describe(rep: dict) -> str:
    le = rep["label_error_m"]
    share = rep["labelled_share"]
    above = next(v for k, v in le.items() if k.startswith("share_above"))
    return (
        f"SfM        {rep['points']} points, track length median {rep['track_length']['median']:.0f} "
        f"(mean {rep['track_length']['mean']:.1f}); labelled cells per frame {100 * share['mean']:.2f}% "
        f"({100 * share['min']:.2f}-{100 * share['max']:.2f}%)\n"
        f"label err  median {le['median']:.3f} m, p90 {le['p90']:.3f} m, {100 * above:.1f}% above {OUTLIER_M} m "
        "(SfM point depth vs exact depth at its pixel)"
    )
