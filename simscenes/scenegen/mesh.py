"""Scenes from mesh files (GLB/glTF, OBJ, PLY, ...) loaded with trimesh, and their free space.

The file's geometry becomes the static map as it is (no remeshing), each geometry node one
``Mesh`` with its texture: a base-colour texture with its UVs, a flat material colour, or vertex
or face colours (rendered as one flat colour per face, the mean of its vertices'). The scene is
turned z-up (``up_axis``), scaled to metres and shifted so the floor is z = 0, the convention of
the procedural scenes, so trajectories, occluders and coverage steering work unchanged.

Free space comes from ray casts against the mesh on a ground-plane grid (``cell_m``): a cell is
free if the first surface seen looking down from the highest camera position plus 0.2 m lies
within 0.3 m of z = 0 (a walkable floor) and nothing lies above it up to that height;
neighbouring cells are joined unless a horizontal ray between their centres hits geometry (thin
walls); cameras move in the largest joined area. ``FreeGrid`` stores each
free cell's distance to the nearest other cell, which the planner compares with its clearance.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import GeometryError
from ..scene import Box2D, FreeGrid, Light, Mesh, Scene

Y_UP_TO_Z_UP = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # glTF (y up) -> ours (z up)
FLOOR_PROBE_M = 0.1  # free-space rays start this far above the floor
HEAD_ROOM_M = 0.2  # and must see nothing up to the highest camera plus this
STEP_M = 0.3  # a floor within this of z = 0 is walkable (kerbs, thresholds, rugs)
MAX_TEXTURE = 4096
GREY = (170, 170, 170)


def frame_transform(mcfg) -> np.ndarray:
    """The 4x4 similarity from the file's frame to the scene's: up axis, scale (floor shift is
    added by ``load_mesh_scene``, which knows the geometry)."""
    S = np.eye(4)
    S[:3, :3] = mcfg.scale * (Y_UP_TO_Z_UP if mcfg.up_axis == "y" else np.eye(3))
    return S


def _image(img) -> np.ndarray | None:
    if img is None:
        return None
    arr = np.array(img.convert("RGB"), dtype=np.uint8)  # a writeable copy (mitsuba refuses read-only arrays)
    if max(arr.shape[:2]) > MAX_TEXTURE:
        import cv2

        f = MAX_TEXTURE / max(arr.shape[:2])
        arr = cv2.resize(arr, (int(arr.shape[1] * f), int(arr.shape[0] * f)), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(arr)


def _flat(colour) -> np.ndarray:
    c = np.asarray(colour if colour is not None else GREY, dtype=np.float64).ravel()[:3]
    c = c * 255 if c.max() <= 1.0 else c
    return np.full((4, 4, 3), np.clip(np.round(c), 0, 255), np.uint8)


def _palette(name: str, verts: np.ndarray, faces: np.ndarray, face_rgb: np.ndarray) -> Mesh:
    """One flat colour per face: faces unwelded, each face's UVs at the centre of a 4x4 block
    of its colour in a palette texture (exact under bilinear filtering)."""
    colours, index = np.unique(face_rgb, axis=0, return_inverse=True)
    per_row = int(np.ceil(np.sqrt(len(colours))))
    rows = int(np.ceil(len(colours) / per_row))
    tex = np.zeros((4 * rows, 4 * per_row, 3), np.uint8)
    by, bx = np.divmod(np.arange(len(colours)), per_row)
    for k, (y, x) in enumerate(zip(by, bx)):
        tex[4 * y : 4 * y + 4, 4 * x : 4 * x + 4] = colours[k]
    uv_face = np.stack([(4 * bx[index] + 2) / tex.shape[1], (4 * by[index] + 2) / tex.shape[0]], 1)
    return Mesh(
        name,
        verts[faces].reshape(-1, 3),
        np.arange(3 * len(faces), dtype=np.int32).reshape(-1, 3),
        np.repeat(uv_face, 3, axis=0),
        tex,
    )


def _to_mesh(name: str, tm) -> Mesh:
    """A trimesh geometry (world frame) as our textured Mesh."""
    import trimesh

    verts, faces = np.asarray(tm.vertices, np.float64), np.asarray(tm.faces, np.int64)
    vis = tm.visual
    if isinstance(vis, trimesh.visual.TextureVisuals):
        mat = vis.material
        img = getattr(mat, "baseColorTexture", None) or getattr(mat, "image", None)
        if vis.uv is not None and img is not None:
            uv = np.asarray(vis.uv, np.float64)
            return Mesh(name, verts, faces, np.stack([uv[:, 0], 1.0 - uv[:, 1]], 1), _image(img))
        colour = getattr(mat, "baseColorFactor", None)
        colour = colour if colour is not None else getattr(mat, "main_color", None)
        return Mesh(name, verts, faces, np.full((len(verts), 2), 0.5), _flat(colour))
    if isinstance(vis, trimesh.visual.ColorVisuals) and vis.defined:
        face_rgb = np.asarray(vis.face_colors, np.uint8)[:, :3]  # trimesh averages vertex colours per face
        return _palette(name, verts, faces, face_rgb)
    return Mesh(name, verts, faces, np.full((len(verts), 2), 0.5), _flat(None))


def read_meshes(mcfg) -> list[Mesh]:
    """The file's geometry nodes as Meshes in the scene frame (before the floor shift)."""
    import trimesh

    path = Path(mcfg.path)
    try:
        loaded = trimesh.load(path, force="scene", process=False)
    except Exception as err:  # trimesh raises many types for a damaged or foreign file
        raise GeometryError(f"cannot read mesh file {path}: {type(err).__name__}: {err}") from None
    S = frame_transform(mcfg)
    out, n_faces = [], 0
    for k, node in enumerate(sorted(loaded.graph.nodes_geometry)):
        T, geom = loaded.graph[node]
        tm = loaded.geometry[geom]
        if not isinstance(tm, trimesh.Trimesh) or len(tm.faces) == 0:
            continue  # points, lines or empty nodes: nothing to render
        tm = tm.copy()
        tm.apply_transform(S @ T)
        n_faces += len(tm.faces)
        if n_faces > mcfg.max_faces:
            raise GeometryError(
                f"mesh file {path} has more than scene.mesh.max_faces = {mcfg.max_faces} faces: too large for "
                "memory here (raise the limit if the machine has room, or decimate the mesh)"
            )
        if not np.all(np.isfinite(tm.vertices)):
            raise GeometryError(f"mesh file {path}, node {node!r}: vertices contain NaN or Inf")
        area = tm.area_faces
        bad = area < 1e-12
        if bad.any():
            if not mcfg.drop_degenerate:
                raise GeometryError(
                    f"mesh file {path}, node {node!r}: {int(bad.sum())} of {len(bad)} faces are degenerate (zero "
                    "area); clean the mesh or set scene.mesh.drop_degenerate: true"
                )
            tm.update_faces(~bad)
            tm.remove_unreferenced_vertices()
            if len(tm.faces) == 0:
                continue
        out.append(_to_mesh(f"obj{k:03d}_{node}", tm))
    if not out:
        raise GeometryError(f"mesh file {path} holds no triangles")
    return out


def _fibonacci_dirs(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(1 - z**2)
    phi = np.pi * (1 + 5**0.5) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], 1)


def free_space(meshes: list[Mesh], mcfg, height_max: float, variant: str) -> tuple[FreeGrid, float | None]:
    """The free-space grid and the ceiling height (None when not enclosed) of z-up meshes whose
    floor is at z = 0."""
    from scipy import ndimage
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from ..renderers.gt import GroundTruthCaster

    caster = GroundTruthCaster(Scene("mesh", meshes, [], [], [], None), variant)
    lo = np.min([m.vertices.min(0) for m in meshes], 0)
    hi = np.max([m.vertices.max(0) for m in meshes], 0)
    c = mcfg.cell_m
    cols, rows = max(1, int(np.ceil((hi[0] - lo[0]) / c))), max(1, int(np.ceil((hi[1] - lo[1]) / c)))
    if rows * cols > 4_000_000:
        raise GeometryError(f"mesh scene is {hi[0] - lo[0]:.0f} x {hi[1] - lo[1]:.0f} m: too large for a {c} m grid")
    jj, ii = np.meshgrid(np.arange(cols), np.arange(rows))
    xy = np.stack([lo[0] + (jj.ravel() + 0.5) * c, lo[1] + (ii.ravel() + 0.5) * c], 1)
    n = len(xy)

    def cast(z: float, d) -> np.ndarray:
        o = np.column_stack([xy, np.full(n, z)])
        return caster.static_hits(o, np.broadcast_to(np.asarray(d, np.float64), (n, 3)))

    top = height_max + HEAD_ROOM_M
    floor = top - cast(top, (0, 0, -1))  # first surface below the highest camera: the walkable floor
    walkable = np.abs(floor) <= STEP_M
    z_up = np.where(walkable, floor, 0.0) + FLOOR_PROBE_M
    o = np.column_stack([xy, z_up])
    up = caster.static_hits(o, np.broadcast_to([0.0, 0.0, 1.0], (n, 3)))
    candidate = walkable & (up > top - z_up)
    if not candidate.any():
        raise GeometryError(
            f"mesh scene {mcfg.path}: no floor with free space above it (floor_z = {mcfg.floor_z}, up_axis = "
            f"{mcfg.up_axis}): no point has a surface within {STEP_M} m of the floor height seen from "
            f"{top:.1f} m above it, with nothing overhead; check up_axis, scale and floor_z"
        )
    blocked = np.zeros((2, n), bool)  # edge to the +x / +y neighbour blocked by geometry
    for z in (0.5, 0.5 * (height_max + FLOOR_PROBE_M)):
        blocked[0] |= cast(z, (1, 0, 0)) < c
        blocked[1] |= cast(z, (0, 1, 0)) < c
    idx = np.arange(n).reshape(rows, cols)
    edges = []
    for axis, (a, b) in enumerate(((idx[:, :-1], idx[:, 1:]), (idx[:-1, :], idx[1:, :]))):
        a, b = a.ravel(), b.ravel()
        ok = candidate[a] & candidate[b] & ~blocked[axis, a]
        edges.append((a[ok], b[ok]))
    ea = np.concatenate([e[0] for e in edges])
    eb = np.concatenate([e[1] for e in edges])
    graph = coo_matrix((np.ones(len(ea)), (ea, eb)), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    label = np.where(candidate, label, -1)
    biggest = np.bincount(label[candidate]).argmax()
    free = (label == biggest).reshape(rows, cols)
    clear = ((ndimage.distance_transform_edt(free) - 0.5) * c).clip(min=0).astype(np.float32)
    ceiling = None
    if mcfg.enclosed:
        cells = np.flatnonzero(free.ravel())
        pick = cells[np.linspace(0, len(cells) - 1, min(64, len(cells))).astype(int)]
        dirs = _fibonacci_dirs(48)
        o = np.repeat(np.column_stack([xy[pick], np.full(len(pick), 0.5 * (height_max + FLOOR_PROBE_M))]), 48, 0)
        escaped = float(np.mean(~np.isfinite(caster.static_hits(o, np.tile(dirs, (len(pick), 1))))))
        if escaped > mcfg.max_escaping:
            raise GeometryError(
                f"mesh scene {mcfg.path} is not watertight enough to plan in: {100 * escaped:.1f}% of rays from its "
                f"free space escape (allowed {100 * mcfg.max_escaping:.1f}%); close the holes, or set "
                "scene.mesh.enclosed: false for an open (outdoor) scene"
            )
        ceiling = float(np.median((z_up + up)[free.ravel()]))  # door lintels and beams lie lower
    return FreeGrid(float(lo[0]), float(lo[1]), c, clear), ceiling


def load_mesh_scene(cfg) -> Scene:
    """The Scene of a ``scene.kind: mesh`` config: meshes, free space, default lights."""
    mcfg = cfg.scene.mesh
    meshes = read_meshes(mcfg)
    floor = mcfg.floor_z if mcfg.floor_z is not None else min(float(m.vertices[:, 2].min()) for m in meshes)
    meshes = [Mesh(m.name, m.vertices - [0, 0, floor], m.faces, m.uv, m.texture) for m in meshes]
    grid, ceiling = free_space(meshes, mcfg, cfg.trajectory.height_range[1], cfg.render.mitsuba_variant)
    ii, jj = np.nonzero(grid.clear_m > 0)
    region = Box2D(grid.x0 + jj.min() * grid.cell, grid.y0 + ii.min() * grid.cell,
                   grid.x0 + (jj.max() + 1) * grid.cell, grid.y0 + (ii.max() + 1) * grid.cell)  # fmt: skip
    i, j = np.unravel_index(np.argmax(grid.clear_m), grid.clear_m.shape)  # the most open spot
    cx, cy = grid.x0 + (j + 0.5) * grid.cell, grid.y0 + (i + 0.5) * grid.cell
    lights = [Light("directional", direction=(0.3, 0.5, -1.0), intensity=1.5 if ceiling else 4.0)]
    if ceiling is not None:
        lights.append(Light("point", position=(cx, cy, ceiling - 0.3), intensity=6.0))
        lights.append(Light("lamp", position=(cx, cy, ceiling - 0.05), direction=(0, 0, -1), size=(0.8, 0.8)))
    return Scene(
        "indoor" if ceiling is not None else "outdoor",
        meshes,
        lights,
        [region],
        [],
        ceiling,
        sky_color=tuple(mcfg.sky_color),
        free=grid,
        objects=True,
        from_file=_shift_z(-floor) @ frame_transform(mcfg),
    )


def _shift_z(dz: float) -> np.ndarray:
    T = np.eye(4)
    T[2, 3] = dz
    return T
