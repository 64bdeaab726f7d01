"""``simscenes export-scene``: a scene frozen as GLB, with its trajectories and a config that
regenerates a dataset from the frozen files alone.

The GLB is y-up in metres (glTF's convention, what Blender and MeshLab expect), one node per
static mesh named by the mesh (``room0_floor``, ...), each with its texture as PNG. Loading it
back with ``scene.kind: mesh``, ``up_axis: y``, ``floor_z: 0`` gives the scene's geometry again
(float32 vertices: depth within 1e-4 m, tested). Trajectories are TUM files in the GLB's frame.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import yaml

from ..config import DatasetConfig
from ..errors import ExportError
from ..io import files, gate
from ..scene import Scene
from ..scenegen.mesh import Y_UP_TO_Z_UP
from ..trajectory import apply_similarity
from ..trajectory_files import write_tum

#: scene frame (z up) -> GLB frame (y up)
TO_GLB = np.eye(4)
TO_GLB[:3, :3] = Y_UP_TO_Z_UP.T


def write_glb(scene: Scene, out: Path) -> Path:
    """The scene's static meshes as one GLB (y-up), written atomically."""
    import trimesh
    from PIL import Image

    glb = trimesh.Scene()
    for m in scene.static:
        visual = trimesh.visual.TextureVisuals(
            uv=np.stack([m.uv[:, 0], 1.0 - m.uv[:, 1]], 1),  # trimesh keeps v = 0 at the image's last row
            image=Image.fromarray(m.texture),
        )
        tm = trimesh.Trimesh(m.vertices @ TO_GLB[:3, :3].T, m.faces, visual=visual, process=False)
        glb.add_geometry(tm, node_name=m.name, geom_name=m.name)
    out.parent.mkdir(parents=True, exist_ok=True)
    with files.atomic_path(out) as tmp:
        tmp.write_bytes(glb.export(file_type="glb"))
    return out


def export_scene(
    cfg: DatasetConfig,
    out: Path,
    trajectories: Path | None = None,
    config_out: Path | None = None,
    overwrite: bool = False,
    reads=(),
):
    """Write ``out`` (GLB); with ``trajectories``, the planned sequences as TUM files there; with
    ``config_out``, a dataset config that renders the frozen scene and trajectories. Every file is
    new (or ``overwrite``) and outside the folders of ``reads`` (the dataset it came from)."""
    from ..planning import plan

    if out.suffix.lower() != ".glb":
        raise ExportError(f"export-scene writes GLB: --out must end in .glb, got {out}")
    if config_out is not None and trajectories is None:
        raise ExportError("--config-out needs --trajectories (the frozen config replays those files)")
    scene, _, plans = plan(cfg)
    targets = [out, *([config_out] if config_out else [])]
    targets += [trajectories / sp.split / f"{sp.name}.tum" for sp in plans] if trajectories is not None else []
    for path in targets:  # all checked before any is written
        gate.output_file(path, reads, overwrite)
    written = [write_glb(scene, out)]
    given = {"train": [], "test": []}
    if trajectories is not None:
        to_file = TO_GLB @ (np.linalg.inv(scene.from_file) if scene.from_file is not None else np.eye(4))
        for sp in plans:
            path = trajectories / sp.split / f"{sp.name}.tum"
            with files.atomic_path(path) as tmp:
                write_tum(tmp, apply_similarity(to_file, sp.poses), sp.timestamps)
            given[sp.split].append(path)
            written.append(path)
    if config_out is not None:
        written.append(_frozen_config(cfg, scene, out, given, config_out))
    return written


def _frozen_config(cfg: DatasetConfig, scene: Scene, glb: Path, given: dict, path: Path) -> Path:
    rel = lambda p: os.path.relpath(p.resolve(), path.resolve().parent)  # noqa: E731
    from ..config import file_sha256
    from ..trajectory_files import source_sha256

    d = cfg.model_dump(mode="json", exclude={"output"})
    mesh = {"path": rel(glb), "sha256": file_sha256(glb), "up_axis": "y", "floor_z": 0.0}
    d["scene"] = {
        "kind": "mesh",
        "mesh": {**mesh, "enclosed": scene.ceiling is not None},
        "textures": d["scene"]["textures"],
    }
    traj = {k: v for k, v in d["trajectory"].items() if k not in ("from_", "train", "test")}
    traj["from"] = {split: [rel(p) for p in given[split]] for split in ("train", "test")}
    for split in ("train", "test"):
        traj["from"][f"{split}_sha256"] = [source_sha256(p) for p in given[split]]
    d["trajectory"] = traj
    d["name"] = f"{cfg.name}-frozen"
    head = f"# Frozen from config '{cfg.name}' (digest {cfg.digest()[:12]}) by `simscenes export-scene`.\n"
    with files.atomic_path(path) as tmp:
        tmp.write_text(head + yaml.safe_dump(d, sort_keys=False))
    return path
