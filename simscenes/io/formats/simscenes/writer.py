"""Writing the simscenes format: one frame's files (format version 2, each atomic, ``meta.json``
with the size and sha256 of the others written last) and the dataset's ``dataset.json``
(conventions, config, K, per-sequence metadata, statistics). See docs/FORMAT.md.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .... import geometry as geo
from ....scene import occluder_coverage, occluder_mask
from ... import distinctiveness, files
from . import layout, manifest


def write_frame(root: Path, sp, i: int, rgb, gt, enc) -> None:
    """All files of one frame (format version 2), each atomic; meta.json (the completion
    marker) last. ``enc``: the config's ``output`` (lossless encoding choices)."""
    p = lambda kind: layout.frame_path(root, sp.split, sp.name, i, kind)  # noqa: E731
    rec = {
        "color.png": files.write_png(p("color.png"), rgb, enc.png_compression),
        "depth.exr": files.write_exr(p("depth.exr"), {"Z": gt.depth}, enc.exr_compression),
        "instance.png": files.write_png(p("instance.png"), gt.instance, enc.png_compression),
    }
    if gt.object is not None:  # mesh scenes: which static object each pixel shows
        rec["object.png"] = files.write_png(p("object.png"), gt.object, enc.png_compression)
    if sp.occluders:  # the static map behind the occluders; elsewhere it is the depth itself
        behind = np.where(occluder_mask(gt.instance), gt.static_depth, np.float32(0.0))
        rec["static_depth.exr"] = files.write_exr(p("static_depth.exr"), {"Z": behind}, enc.exr_compression)
    rec["pose.txt"] = files.write_pose(p("pose.txt"), sp.poses[i])
    valid = gt.depth > 0
    files.write_json(
        p(layout.META_FILE),
        {
            "timestamp": float(sp.timestamps[i]),
            "occluder_coverage": occluder_coverage(gt.instance),
            "valid_fraction": float(valid.mean()),
            "depth_min": float(gt.depth[valid].min()) if valid.any() else 0.0,
            "depth_max": float(gt.depth[valid].max()) if valid.any() else 0.0,
            "files": rec,  # size and sha256 of each file: verify, resume and the reader check them
        },
    )


def write_sequence(root: Path, sp) -> None:
    """A sequence's ``sequence.json``: every frame's pose and timestamp, and its time of day."""
    files.write_json(
        layout.sequence_file(root, sp.split, sp.name),
        {"poses": sp.poses.tolist(), "timestamps": sp.timestamps.tolist(), "time_of_day": sp.time_of_day},
    )


def seal(root: Path, info: dict) -> dict:
    """Complete ``info`` (a dataset.json being written as complete): the size and sha256 of every
    file beside the frames that a reader or the judge uses (each ``sequence.json``, the scene
    mesh), the manifest digest over the frames, and the digest of dataset.json itself."""
    root = Path(root)
    recs = {}
    for split, seqs in info["splits"].items():
        for seq in seqs:
            recs[f"{split}/{seq}/{layout.SEQUENCE_FILE}"] = files.record(
                layout.sequence_file(root, split, seq).read_bytes()
            )
    mesh = root / info.get("scene_mesh", "scene/static.ply")
    if mesh.is_file():
        recs[info.get("scene_mesh", "scene/static.ply")] = files.record(mesh.read_bytes())
    info["files"] = recs
    info["manifest_digest"] = manifest.manifest_digest(root, info)
    info["dataset_sha256"] = manifest.dataset_digest(info)
    return info


def dataset_json(cfg, K, plans, status, stats=None, objects=None) -> dict:
    splits: dict = {s: {} for s in layout.SPLITS}
    for sp in plans:
        splits[sp.split][sp.name] = {
            "frames": len(sp.poses),
            "time_of_day": sp.time_of_day,
            "source_plan": sp.source_plan,
            "occluders": [{"instance_id": o.instance_id, "kind": o.kind} for o in sp.occluders],
            "lighting": sp.lighting.as_dict(),
            "fps": cfg.trajectory.fps / cfg.trajectory.frame_step,
        }
    d = {
        "format": layout.FORMAT_NAME,
        "format_version": layout.FORMAT_VERSION,
        "status": status,
        "conventions": geo.CONVENTIONS,
        "name": cfg.name,
        "seed": cfg.seed,
        "config_digest": cfg.digest(),
        "config": cfg.model_dump(mode="json"),
        "K": np.asarray(K).tolist(),
        "image_size": {"height": cfg.camera.height, "width": cfg.camera.width},
        "instance_ids": {"static": 0, "occluders": "1..count per sequence", "no_surface": 65535},
        "scene_mesh": "scene/static.ply",
        "splits": splits,
    }
    if objects:  # object.png value k + 1 is the k-th name
        d["objects"] = objects
    if stats is not None:
        d["stats"] = stats
    return d


def stats(out: Path, plans, K=None) -> dict:
    """Per-split frame counts, labelled share, occluder coverage, depth range and, given ``K``,
    the training frames' distinctiveness (``io/distinctiveness.py``; None where too plain or small)."""
    cov, valid, dmin, dmax = {s: [] for s in layout.SPLITS}, {s: [] for s in layout.SPLITS}, [], []
    per_seq = {}
    for sp in plans:
        c = []
        for i in range(len(sp.poses)):
            m = files.read_json(layout.frame_path(out, sp.split, sp.name, i, layout.META_FILE))
            c.append(m["occluder_coverage"])
            valid[sp.split].append(m["valid_fraction"])
            if m["valid_fraction"] > 0:
                dmin.append(m["depth_min"])
                dmax.append(m["depth_max"])
        cov[sp.split] += c
        per_seq[f"{sp.split}/{sp.name}"] = {"occluder_coverage": c}
    return {
        "frames": {s: len(valid[s]) for s in layout.SPLITS},
        "labelled_fraction": {s: float(np.mean(v)) if v else 0.0 for s, v in valid.items()},
        "occluder_coverage_mean": {s: float(np.mean(v)) if v else 0.0 for s, v in cov.items()},
        "depth_range": [float(min(dmin)) if dmin else 0.0, float(max(dmax)) if dmax else 0.0],
        "per_sequence": per_seq,
        **({"distinctiveness": _distinctiveness(out, plans, K)} if K is not None else {}),
    }


def _distinctiveness(out: Path, plans, K) -> dict | None:
    train = {sp.name: sp.poses for sp in plans if sp.split == "train"}

    def read(seq, i):
        p = lambda kind: layout.frame_path(out, "train", seq, i, kind)  # noqa: E731
        depth = files.read_exr(p("depth.exr"), ("Z",))
        return files.read_png(p("color.png"), 3, np.uint8), depth, geo.coords_from_depth(depth, K, train[seq][i])

    return distinctiveness.measure(read, train, limit=distinctiveness.GENERATION_PAIRS)
