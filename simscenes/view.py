"""``simscenes view``: a dataset, and an evaluation's estimates, as a rerun recording.

Any dataset a reader opens (simscenes, the field's layouts, a COLMAP model) is logged as:

    world/scene                              the static scene mesh (Mesh3D); without a mesh, the
                                             scene coordinates of every 10th mapping frame (Points3D)
    world/SPLIT/SEQ/path                     the camera centres of the sequence (LineStrips3D)
    world/SPLIT/SEQ/camera                   each frame's T_wc (Transform3D, timeline ``frame``)
    world/SPLIT/SEQ/camera/image             its Pinhole (K, image size, OpenCV axes): the frustum
    .../image/rgb                            RGB (JPEG, quality ``JPEG_QUALITY``)
    .../image/depth                          depth in metres (DepthImage, float32, 0 = none)
    .../image/instances                      instance ids (SegmentationImage: 0 static, 1..n occluders)
    .../image/occluders                      1 where an occluder is (SegmentationImage)
    .../image/labels                         1 at the labelled pixels under the chosen sparsity
    world/SPLIT/SEQ/coords                   the frame's scene coordinates (Points3D, world frame,
                                             coloured by RGB, every ``COORD_STRIDE``-th pixel)
    world/SPLIT/SEQ/estimates/EST            with ``eval_dir``: each estimate's pose (Transform3D +
                                             Pinhole), cleared where the estimator failed
    world/SPLIT/SEQ/estimates/EST/path       the estimated path (LineStrips3D)

The frame index within its sequence is the ``frame`` timeline, so scrubbing it shows frame i of
every sequence. rerun is an optional extra (``pip install 'simscenes[view]'``); nothing else
imports it.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .errors import ConfigError, DataError
from .io import files, gate
from .io.formats import load_dataset

JPEG_QUALITY = 90
COORD_STRIDE = 4  # scene-coordinate points: every 4th pixel in each direction
MAP_EVERY = 10  # without a mesh: the scene coordinates of every 10th mapping frame form the map


def _rerun():
    try:
        import rerun as rr
    except ImportError:
        raise ConfigError("`simscenes view` needs the rerun SDK: pip install 'simscenes[view]'") from None
    return rr


def read_estimates(eval_dir: Path) -> dict[str, dict]:
    """``{estimator: {key: T_wc or None}}`` from an evaluation's ``poses/*.txt``."""
    from .bench.poses import read_poses

    folder = Path(eval_dir) / "poses"
    found = sorted(folder.glob("*.txt")) if folder.is_dir() else []
    if not found:
        raise DataError(f"{eval_dir}: no poses/*.txt here; give the --out folder of `simscenes evaluate RUN`")
    return {p.stem: {k: T for k, (T, _) in read_poses(p).items()} for p in found}


def view(
    data, eval_dir=None, out=None, splits=None, every: int = 1, sparsity: str = "dense", spawn=None, overwrite=False
) -> dict:
    """Log ``data`` (and ``eval_dir``'s estimates) to ``out`` (a new ``.rrd`` file, or ``overwrite``,
    outside ``data``; written atomically),
    or, without ``out``, to a viewer spawned here (``spawn``: rerun's, by default). Returns what
    was logged: frames per sequence and the estimators."""
    if every < 1:
        raise ConfigError(f"--every must be >= 1, got {every}")
    if out is not None and Path(out).suffix != ".rrd":
        raise ConfigError(f"--out {out}: a rerun recording ends in .rrd")
    if out is not None:
        gate.output_file(out, [data], overwrite)
    if out is None and spawn is None and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ConfigError("no display here to open the rerun viewer; write a recording with --out FILE.rrd")
    rr = _rerun()
    ds = load_dataset(data, sparsity=sparsity)
    estimates = read_estimates(eval_dir) if eval_dir is not None else {}
    splits = list(splits or ds.splits())
    for s in splits:
        if s not in ds.splits():
            raise DataError(f"{data}: no split {s!r}; have {ds.splits()}")
    rec = rr.RecordingStream("simscenes", recording_id=f"simscenes-{ds.identity()}")
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    if out is None:
        (spawn or rec.spawn)(default_blueprint=blueprint(ds, splits))
        return _log(rr, rec, ds, splits, every, estimates)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with files.atomic_path(out) as tmp:
        rec.save(tmp, default_blueprint=blueprint(ds, splits))
        logged = _log(rr, rec, ds, splits, every, estimates)
        rec.flush()
        rec.disconnect()
    return logged


def blueprint(ds, splits, tooltips: bool = True):
    """The viewer's layout: the 3D world seen from above the scene's cameras, beside the images of
    the first sequence of each split."""
    import rerun.blueprint as rrb

    T = np.concatenate([ds.poses(s, q)[:, :3, 3] for s in splits for q in ds.sequences(s)])
    centre, span = T.mean(0), float(np.ptp(T, axis=0).max()) + 1.0
    up = np.array([0.0, 0.0, 1.0]) if ds.z_up else np.array([0.0, -1.0, 0.0])
    eye = rrb.EyeControls3D(position=centre + up * 1.2 * span - np.array([0.3, 0.6, 0.0]) * span,
                            look_target=centre, eye_up=up)  # fmt: skip
    images = [rrb.Spatial2DView(origin=f"world/{s}/{ds.sequences(s)[0]}/camera/image", name=f"{s} camera",
                                tooltips=tooltips) for s in splits]  # fmt: skip
    world = rrb.Spatial3DView(origin="world", eye_controls=eye, tooltips=tooltips)
    return rrb.Blueprint(rrb.Horizontal(world, rrb.Vertical(*images)), collapse_panels=True)


def _log(rr, rec, ds, splits, every: int, estimates: dict) -> dict:
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP if ds.z_up else rr.ViewCoordinates.RDF, static=True)
    _log_scene(rr, rec, ds)
    H, W = ds.image_size
    logged = {"frames": {}, "estimators": sorted(estimates)}
    for s in splits:
        for q in ds.sequences(s):
            base = f"world/{s}/{q}"
            T_N44 = ds.poses(s, q)
            rec.log(f"{base}/path", rr.LineStrips3D([T_N44[:, :3, 3]]), static=True)
            idx = range(0, len(T_N44), every)
            for i in idx:
                rec.set_time("frame", sequence=i)
                f = ds.frame(s, q, i)
                rec.log(f"{base}/camera", rr.Transform3D(translation=f.T_wc[:3, 3], mat3x3=f.T_wc[:3, :3]))
                rec.log(f"{base}/camera/image", rr.Pinhole(image_from_camera=f.K, width=W, height=H))
                rec.log(f"{base}/camera/image/rgb", rr.Image(f.rgb).compress(jpeg_quality=JPEG_QUALITY))
                rec.log(f"{base}/camera/image/depth", rr.DepthImage(f.observed_depth.astype(np.float32), meter=1.0))
                rec.log(f"{base}/camera/image/instances", rr.SegmentationImage(f.instance))
                rec.log(f"{base}/camera/image/occluders", rr.SegmentationImage(f.occluder_mask.astype(np.uint8)))
                rec.log(f"{base}/camera/image/labels", rr.SegmentationImage(f.label_mask.astype(np.uint8)))
                xyz = f.observed_coords[::COORD_STRIDE, ::COORD_STRIDE].reshape(-1, 3)
                rgb = f.rgb[::COORD_STRIDE, ::COORD_STRIDE].reshape(-1, 3)
                ok = np.isfinite(xyz).all(1)
                rec.log(f"{base}/coords", rr.Points3D(xyz[ok], colors=rgb[ok], radii=0.01))
            logged["frames"][f"{s}/{q}"] = len(idx)
            for name, got in estimates.items():
                rows = [(i, got.get((s, q, i)), ds.frame_K(s, q, i)) for i in idx]
                _log_estimates(rr, rec, f"{base}/estimates/{name}", rows, (W, H))
    return logged


def _log_estimates(rr, rec, entity: str, rows: list, size_wh) -> None:
    """Each estimate's pose (cleared where the estimator failed) and its path; ``rows``: (frame
    index, T_wc or None, the frame's K)."""
    W, H = size_wh
    path = []
    for i, T, K in rows:
        rec.set_time("frame", sequence=i)
        if T is None:
            rec.log(entity, rr.Clear(recursive=False))
            rec.log(f"{entity}/image", rr.Clear(recursive=False))
            continue
        path.append(T[:3, 3])
        rec.log(entity, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
        rec.log(f"{entity}/image", rr.Pinhole(image_from_camera=K, width=W, height=H, image_plane_distance=0.2))
    if path:
        rec.log(f"{entity}/path", rr.LineStrips3D([np.array(path)]), static=True)


def _log_scene(rr, rec, ds) -> None:
    mesh_path = ds.scene_mesh()
    if mesh_path is not None:
        import trimesh

        m = trimesh.load(mesh_path, force="mesh", process=False)
        colours = m.visual.vertex_colors[:, :3] if m.visual.kind == "vertex" else None
        rec.log("world/scene", rr.Mesh3D(vertex_positions=m.vertices, triangle_indices=m.faces, vertex_colors=colours,
                                         face_rendering="Front"), static=True)  # fmt: skip
        return
    if "train" not in ds.splits():
        return
    pts, cols = [], []
    for q in ds.sequences("train"):
        for i in range(0, ds.num_frames("train", q), MAP_EVERY):
            f = ds.raw("train", q, i)
            xyz = f.coords[::8, ::8].reshape(-1, 3)
            ok = np.isfinite(xyz).all(1)
            pts.append(xyz[ok])
            cols.append(f.rgb[::8, ::8].reshape(-1, 3)[ok])
    if pts:
        rec.log("world/scene", rr.Points3D(np.concatenate(pts), colors=np.concatenate(cols), radii=0.01), static=True)
