"""Contact sheet of a few frames: RGB (+ labelled points, occluder outline), depth, coords, instances;
and a side-by-side of the raster and path-traced RGB of one frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import DataError
from .io import files, gate
from .io.dataset import Dataset
from .scene import NO_SURFACE, occluder_mask


def _coords_rgb(coords: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    img = (coords - lo) / np.maximum(hi - lo, 1e-6)
    img = np.nan_to_num(np.clip(img, 0, 1), nan=0.0)
    return img


def _instance_rgb(inst: np.ndarray) -> np.ndarray:
    palette = np.random.default_rng(7).random((64, 3)) * 0.8 + 0.2
    img = np.full(inst.shape + (3,), 0.35)
    occ = occluder_mask(inst)
    img[occ] = palette[inst[occ] % 64]
    img[inst == NO_SURFACE] = 0.0
    return img


def contact_sheet(ds: Dataset, out: str | Path, split: str = "train", frames: int = 4, overwrite: bool = False) -> Path:
    """Write a PNG grid (one row per frame) and return its path (``overwrite``: replace a file there)."""
    _check_out(ds, out, overwrite)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    picks = []
    for seq in ds.sequences(split):
        n = ds.num_frames(split, seq)
        picks += [(seq, i) for i in np.linspace(0, n - 1, min(n, 2)).astype(int)]
    picks = picks[:frames] if picks else []
    if not picks:
        raise DataError(f"split {split!r} has no frames")
    b = np.array(ds.meta.get("stats", {}).get("depth_range", [0.0, 1.0]))
    fr = [ds.frame(split, s, i) for s, i in picks]
    allc = np.concatenate([f.observed_coords.reshape(-1, 3) for f in fr])
    lo, hi = np.nanpercentile(allc, 2, axis=0), np.nanpercentile(allc, 98, axis=0)
    fig, axes = plt.subplots(len(fr), 4, figsize=(12, 2.4 * len(fr)), squeeze=False)
    for row, ((seq, i), f) in enumerate(zip(picks, fr)):
        ax = axes[row]
        ax[0].imshow(f.rgb)
        if f.occluder_mask.any():
            ax[0].contour(f.occluder_mask, levels=[0.5], colors="red", linewidths=0.8)
        if ds.sparsity.mode != "dense":
            v, u = np.nonzero(f.label_mask)
            ax[0].scatter(u, v, s=4, c="yellow", edgecolors="black", linewidths=0.3)
        ax[0].set_title(f"{split}/{seq}/{i}  RGB", fontsize=8)
        d = np.where(f.observed_depth > 0, f.observed_depth, np.nan)
        im = ax[1].imshow(d, cmap="turbo", vmin=b[0], vmax=max(b[1], b[0] + 1e-3))
        fig.colorbar(im, ax=ax[1], fraction=0.046, label="z (m)")
        ax[1].set_title("depth", fontsize=8)
        ax[2].imshow(_coords_rgb(f.observed_coords, lo, hi))
        ax[2].set_title("scene coordinates (XYZ->RGB)", fontsize=8)
        ax[3].imshow(_instance_rgb(f.instance))
        ax[3].set_title("instances (grey static, colour occluders)", fontsize=8)
        for a in ax:
            a.axis("off")
    fig.tight_layout()
    return _save(fig, out)


IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".pdf", ".svg")


def _check_out(ds: Dataset, out, overwrite: bool) -> None:
    """The picture's name must say its format (matplotlib picks the writer by the ending); it is
    a new file (or ``overwrite``) outside the dataset shown (``gate.output_file``)."""
    if Path(out).suffix.lower() not in IMAGE_SUFFIXES:
        raise DataError(f"--out {out}: name the picture with one of the endings {', '.join(IMAGE_SUFFIXES)}")
    gate.output_file(out, [ds.root], overwrite)


def _save(fig, out) -> Path:
    import matplotlib.pyplot as plt

    out = Path(out)
    with files.atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=110, format=out.suffix[1:].lower())
    plt.close(fig)
    return out


def backend_comparison(
    ds: Dataset, out: str | Path, split: str, seq: str, index: int, spp: int = 64, overwrite: bool = False
) -> Path:
    """One frame rendered by every RGB backend from the dataset's own config (the scene is
    re-planned from its seed), beside its depth labels; RGB differences are appearance only."""
    _check_out(ds, out, overwrite)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .config import DatasetConfig
    from .planning import plan
    from .renderers import RGB_BACKENDS, FrameRenderer

    if ds.format != "simscenes":
        raise DataError(f"backend comparison needs a generated simscenes dataset, not {ds.format}")
    f = ds.frame(split, seq, index)
    cfg = DatasetConfig.model_validate(ds.meta["config"])
    cfg.render.path.spp = spp
    scene, K, plans = plan(cfg)
    sp = next(p for p in plans if p.split == split and p.name == seq)
    images = {}
    for backend in RGB_BACKENDS:
        with FrameRenderer(scene, K, cfg, renderer=backend) as fr:
            images[backend] = fr.render_rgb(sp, index)
    n = len(images)
    fig, ax = plt.subplots(1, n + 1, figsize=(4 * (n + 1), 3.4))
    for a, (backend, img) in zip(ax, images.items()):
        a.imshow(img)
        a.set_title(f"{backend}  {split}/{seq}/{index}  (time of day {sp.time_of_day:.2f})", fontsize=8)
    im = ax[n].imshow(np.where(f.observed_depth > 0, f.observed_depth, np.nan), cmap="turbo")
    fig.colorbar(im, ax=ax[n], fraction=0.046, label="z (m)")
    ax[n].set_title("depth labels (the same for every backend)", fontsize=8)
    for a in ax:
        a.axis("off")
    fig.tight_layout()
    return _save(fig, out)
