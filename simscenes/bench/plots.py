"""Pictures of a judged split: where the estimates fall (``trajectories.png``) and how the error
runs along each test sequence (``errors.png``).

The top view is the world's x-y plane where the dataset says z is up (simscenes folders), else
the plane of the two main axes of the camera centres (their principal components). The room's
outline is the scene mesh cut at the cameras' mean height, where the dataset has a mesh.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import files

FAIL_COLOUR = "black"
ERROR_CAP_M = 0.5  # the colour scale's top: every error beyond it has its colour


def top_view_axes(ds, centres_N3: np.ndarray) -> tuple[np.ndarray, tuple[str, str]]:
    """A (2, 3) projection onto the top view and its axis labels."""
    if ds.z_up:
        return np.eye(3)[:2], ("x (m)", "y (m)")
    c = centres_N3 - centres_N3.mean(0)
    _, _, Vt = np.linalg.svd(c, full_matrices=False)
    return Vt[:2], ("first main axis of the cameras (m)", "second main axis (m)")


def outline_segments(ds, height: float) -> np.ndarray | None:
    """(S, 2, 3) segments of the scene mesh cut by the plane z = ``height``; None without a mesh."""
    mesh_path = ds.scene_mesh()
    if mesh_path is None or not ds.z_up:
        return None
    import trimesh

    mesh = trimesh.load(mesh_path, force="mesh", process=False)
    seg = trimesh.intersections.mesh_plane(mesh, plane_normal=[0, 0, 1], plane_origin=[0, 0, height])
    return np.asarray(seg, dtype=np.float64).reshape(-1, 2, 3)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, plt, out_png: Path) -> None:
    with files.atomic_path(out_png) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)


def trajectories_png(
    ds, T_map_N44: np.ndarray, T_true_M44: np.ndarray, estimates: dict, t_err: dict, out_png: Path
) -> None:
    """One top view per estimator: the mapping cameras (grey), the true test path (a line), each
    estimate as a dot coloured by its translation error (capped at ``ERROR_CAP_M``) and each
    failure as a black cross at its true position. ``estimates`` maps an estimator to its (M, 4, 4)
    poses (NaN where it failed), ``t_err`` to its (M,) errors."""
    plt = _pyplot()
    from matplotlib.collections import LineCollection

    centres = np.concatenate([T_map_N44[:, :3, 3], T_true_M44[:, :3, 3]])
    P, labels = top_view_axes(ds, centres)
    seg = outline_segments(ds, float(centres[:, 2].mean()))
    n = max(len(estimates), 1)
    fig, axes = plt.subplots(1, n, figsize=(4.6 * n, 4.4), squeeze=False)
    true_2d = T_true_M44[:, :3, 3] @ P.T
    for ax, (name, T_est) in zip(axes[0], estimates.items()):
        if seg is not None and len(seg):
            ax.add_collection(LineCollection(seg @ P.T, colors="0.55", linewidths=0.8, label="scene at eye height"))
        m2d = T_map_N44[:, :3, 3] @ P.T
        ax.scatter(m2d[:, 0], m2d[:, 1], s=3, c="0.75", label="mapping cameras")
        ax.plot(true_2d[:, 0], true_2d[:, 1], "-", color="tab:blue", lw=0.8, label="true test path")
        err = np.asarray(t_err[name], dtype=np.float64)
        ok = np.isfinite(err) & np.isfinite(T_est[:, 0, 0])
        e2d = T_est[ok, :3, 3] @ P.T
        sc = ax.scatter(e2d[:, 0], e2d[:, 1], s=9, c=np.minimum(err[ok], ERROR_CAP_M), cmap="viridis", vmin=0,
                        vmax=ERROR_CAP_M, label="estimates")  # fmt: skip
        if (~ok).any():
            ax.scatter(true_2d[~ok, 0], true_2d[~ok, 1], marker="x", s=18, c=FAIL_COLOUR, label="failed (true pose)")
        ax.set_title(f"{name}: {int((~ok).sum())} failed of {len(err)}", fontsize=9)
        ax.set_xlabel(labels[0], fontsize=8)
        ax.set_ylabel(labels[1], fontsize=8)
        ax.set_aspect("equal", adjustable="datalim")
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6, loc="best")
        fig.colorbar(sc, ax=ax, fraction=0.046, label=f"translation error (m, capped at {ERROR_CAP_M})")
    fig.tight_layout()
    _save(fig, plt, out_png)


def errors_png(keys: list, t_err: dict, r_err: dict, coverage: dict | None, out_png: Path) -> None:
    """Translation and rotation error along each test sequence (one column a sequence, one line
    an estimator; failures as crosses on the top edge), with each frame's occluder coverage beside
    it where the sequence has occluders (``coverage``: key -> fraction of the image)."""
    plt = _pyplot()
    seqs = sorted({k[1] for k in keys})
    fig, axes = plt.subplots(2, len(seqs), figsize=(4.4 * len(seqs), 5.0), squeeze=False, sharex="col")
    for j, q in enumerate(seqs):
        idx = [n for n, k in enumerate(keys) if k[1] == q]
        frame = np.array([keys[n][2] for n in idx])
        for row, (errs, unit) in enumerate(((t_err, "translation error (m)"), (r_err, "rotation error (deg)"))):
            ax = axes[row, j]
            top = 0.0
            for name, e in errs.items():
                e = np.asarray(e, dtype=np.float64)[idx]
                finite = np.isfinite(e)
                (line,) = ax.plot(frame[finite], e[finite], ".-", ms=3, lw=0.8, label=name)
                top = max(top, float(e[finite].max()) if finite.any() else 0.0)
                if (~finite).any():
                    ax.scatter(frame[~finite], np.ones((~finite).sum()), marker="x", color=line.get_color(), s=14,
                               transform=ax.get_xaxis_transform(), clip_on=False)  # fmt: skip
            ax.set_ylim(0, top * 1.05 or 1.0)
            ax.set_ylabel(unit, fontsize=8)
            ax.tick_params(labelsize=7)
            if coverage is not None and all(keys[n] in coverage for n in idx):
                cov = ax.twinx()
                cov.fill_between(frame, [coverage[keys[n]] for n in idx], color="tab:red", alpha=0.15, step="mid")
                cov.set_ylim(0, 1)
                cov.set_ylabel("occluder coverage", fontsize=7, color="tab:red")
                cov.tick_params(labelsize=6, colors="tab:red")
            if row == 0:
                ax.set_title(f"{keys[idx[0]][0]}/{q} (x on the top edge: failed)", fontsize=9)
                ax.legend(fontsize=6, loc="upper left")
        axes[1, j].set_xlabel("frame", fontsize=8)
    fig.tight_layout()
    _save(fig, plt, out_png)
