"""``--format simscenes``: any readable dataset (a COLMAP capture, a 7-Scenes scene, ...) in
simscenes' own layout, every frame checksummed: what a sweep's ``data:`` runs on.

Each frame keeps the reader's RGB, z-depth (0 where the source has none), instance ids and pose;
the scene coordinates are that depth back-projected through the pose, as for a generated dataset.
``dataset.json`` says where the data came from (``imported_from``: the source's format, name and
identity, which key the sweep's views) instead of a generator config: its ``config`` holds the
scene kind and the camera only, ``verify`` checks it like any dataset and ``--repair`` refuses it
(nothing can render it again). The layout holds one camera: frames with another K are refused;
so is a source with occluders (a simscenes dataset is in this layout already).
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np

from .. import geometry as geo
from ..config import DatasetConfig, OutputConfig, parse_config
from ..errors import ExportError
from ..hashing import digest
from ..io import files
from ..io.formats.simscenes import layout, writer
from ..renderers.lighting import SequenceLighting
from ..scene import NO_SURFACE, STATIC_ID
from .base import Writer

FPS = 30.0  # the timestamps of frames whose source states none: frame index / FPS


class NativeWriter(Writer):
    """``<split>/<seq>/frame-NNNNNN.{color.png,depth.exr,instance.png,pose.txt,meta.json}``,
    ``sequence.json`` per sequence and a sealed ``dataset.json``."""

    format = "simscenes"

    def __init__(self, *a):
        super().__init__(*a)
        if self.ds.format == layout.FORMAT_NAME:
            raise ExportError(f"{self.ds.name} is a simscenes dataset already: use its folder as it is")
        self.K0 = self.ds.K
        self._stamps: dict = {}

    def frame(self, part: Path, s: str, q: str, i: int) -> None:
        raw = self.ds.raw(s, q, i)
        if not np.allclose(raw.K, self.K0, rtol=0, atol=1e-9):
            raise ExportError(
                f"frame {s}/{q}/{i} has another camera than the first ({raw.K.tolist()} against "
                f"{self.K0.tolist()}); the simscenes layout holds one camera"
            )
        name = self.names[(s, q)]
        stamp = float(raw.meta.get("timestamp", i / FPS))
        self._stamps.setdefault((s, name), []).append(stamp)
        if not np.isin(raw.instance, (STATIC_ID, NO_SURFACE)).all():
            raise ExportError(f"frame {s}/{q}/{i} shows occluders; --format simscenes takes captures of static scenes")
        sp = SimpleNamespace(split=s, name=name, poses={i: self.pose(s, q, i)}, timestamps={i: stamp}, occluders=[])
        gt = SimpleNamespace(depth=raw.depth, instance=raw.instance, object=raw.object, static_depth=None)
        layout.sequence_file(part, s, name).parent.mkdir(parents=True, exist_ok=True)
        writer.write_frame(part, sp, i, raw.rgb, gt, OutputConfig())

    def finish(self, part: Path, src: Path) -> None:
        H, W = self.ds.image_size
        K = self.K0
        cfg = parse_config(
            DatasetConfig,
            {
                "name": self.ds.name,
                "scene": {"kind": self.ds.scene_kind},
                "camera": {"width": W, "height": H, "fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]},
            },
            f"{src} in the simscenes layout",
        )
        plans, splits = [], {s: {} for s in layout.SPLITS}
        for (s, q), name in self.names.items():
            poses = self.ds.poses(s, q)
            stamps = self._stamps.get((s, name), [])
            files.write_json(
                layout.sequence_file(part, s, name),
                {"poses": poses.tolist(), "timestamps": stamps, "time_of_day": 0.5},
            )
            splits[s][name] = {
                "frames": len(poses),
                "time_of_day": 0.5,
                "source_plan": -1,
                "occluders": [],
                "lighting": SequenceLighting(0.5).as_dict(),
                "fps": FPS,
            }
            plans.append(SimpleNamespace(split=s, name=name, poses=poses))
        source = {"format": self.ds.format, "name": self.ds.name, "identity": self.ds.identity(), "path": str(src)}
        info = {
            "format": layout.FORMAT_NAME,
            "format_version": layout.FORMAT_VERSION,
            "status": layout.COMPLETE,
            "conventions": geo.CONVENTIONS,
            "name": self.ds.name,
            "seed": 0,
            "config_digest": digest({"imported_from": {k: source[k] for k in ("format", "identity")}}),
            "config": cfg.model_dump(mode="json"),
            "K": K.tolist(),
            "image_size": {"height": H, "width": W},
            "instance_ids": {"static": STATIC_ID, "occluders": "none (a static scene)", "no_surface": NO_SURFACE},
            "z_up": bool(self.ds.z_up),
            "imported_from": source,
            "splits": splits,
            "stats": writer.stats(part, plans),
        }
        files.write_json(part / layout.DATASET_FILE, writer.seal(part, info))
        super().finish(part, src)
