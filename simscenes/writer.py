"""Writing frames: the files of one frame (format version 2) and the per-process worker that
renders and writes chunks of frames. Every engine runs ``ChunkWorker``s; none writes otherwise.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .config import DatasetConfig
from .io import files, layout
from .renderers import FrameRenderer
from .scene import occluder_mask
from .scenegen.occluders import occluder_coverage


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


class ChunkWorker:
    """One renderer per process (GL context, mitsuba scenes, compiled kernels), reused for every
    chunk it is given; ``threads``: the ray caster's thread count (results do not depend on it)."""

    def __init__(self, scene, K: np.ndarray, cfg_json: dict, threads: int | None = None):
        self.renderer = FrameRenderer(scene, K, DatasetConfig.model_validate(cfg_json))
        if threads:
            import drjit as dr

            dr.set_thread_count(threads)

    def render(self, root: str, sp, indices: list[int]) -> list[int]:
        """Render and write frames ``indices`` of sequence ``sp`` into dataset folder ``root``."""
        for i in indices:
            rgb, gt = self.renderer.render(sp, i)
            write_frame(Path(root), sp, i, rgb, gt, self.renderer.cfg.output)
        return indices

    def sees(self, path: str) -> bool:
        """Whether this process sees ``path`` (checks that the output folder is shared)."""
        return Path(path).is_file()

    def close(self) -> None:
        self.renderer.close()
