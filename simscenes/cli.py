"""``simscenes <verb>``: generate, info, preview, export, train, localize, evaluate, ablate."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional

import numpy as np
import typer

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Synthetic scenes with exact ground truth for camera relocalization.")

USER_ERRORS = (ValueError, KeyError, FileNotFoundError, RuntimeError)


def _fail(err: Exception) -> None:
    typer.secho(f"error: {err}", fg=typer.colors.RED, err=True)
    raise typer.Exit(2)


@app.command()
def generate(
    config: Path = typer.Argument(..., help="Dataset YAML (see configs/scenes/)."),
    out: Path = typer.Option(..., "--out", help="Target folder (created; resumed if it holds this dataset)."),
    seed: Optional[int] = typer.Option(None, help="Override the config's seed."),
    workers: int = typer.Option(1, help="Render worker processes (parallel across frame chunks)."),
    overwrite: bool = typer.Option(False, help="Delete an existing dataset in --out first."),
    set_: List[str] = typer.Option([], "--set", help="Override a config field: key.path=value (YAML value)."),
    quiet: bool = typer.Option(False, help="No progress bar."),
):
    """Render a dataset from CONFIG into --out."""
    from .config import load_config
    from .generate import generate as run

    try:
        cfg = load_config(config, set_, seed)
        path = run(cfg, out, workers=workers, overwrite=overwrite, progress=not quiet)
    except USER_ERRORS as err:
        _fail(err)
    typer.echo(f"wrote {path}")


@app.command()
def info(
    path: Path = typer.Argument(..., help="Dataset folder (simscenes, 7Scenes, 12Scenes, Cambridge or DSAC* layout)."),
    sparsity: str = typer.Option("dense", help="Sparsity spec: dense, fraction:F, count:N, stride:S, keypoints:orb, tracks:orb[:MIN_VIEWS]."),
    labels: str = typer.Option("observed", help="Label policy: observed, exclude, static_map."),
    label_stride: int = typer.Option(1, help="Apply the spec on the grid of stride-S cell centres."),
    format: str = typer.Option("auto", "--format", help="Dataset format (auto-detected by default)."),
):
    """Frames per split, image size, depth range, labelled fraction, occluder coverage."""
    from .io.dataset import load_dataset

    try:
        ds = load_dataset(path, format=format, sparsity=sparsity, labels=labels, label_stride=label_stride)
        H, W = ds.image_size
        st = ds.meta.get("stats")
        head = f"format v{ds.meta['format_version']}, seed {ds.meta['seed']}" if ds.format == "simscenes" else ds.format
        typer.echo(f"dataset     {ds.name}  ({head})")
        typer.echo(f"scene       {ds.scene_kind}; image {W}x{H}; "
                   f"fx {ds.K[0, 0]:.2f} fy {ds.K[1, 1]:.2f} cx {ds.K[0, 2]:.2f} cy {ds.K[1, 2]:.2f} (first frame)")
        if st:
            typer.echo(f"depth range {st['depth_range'][0]:.3f} .. {st['depth_range'][1]:.3f} m")
        for split in ds.splits():
            seqs = ds.sequences(split)
            if not seqs:
                continue
            frac, per = ds.labelled_fraction(split)
            line = (f"{split:<6} {len(seqs)} sequences, {len(per)} frames; labelled [{sparsity}, {labels}, "
                    f"stride {label_stride}] mean {frac:.5f} (min {min(per):.5f}, max {max(per):.5f})")
            if st:
                cov = [c for q in seqs for c in st["per_sequence"][f"{split}/{q}"]["occluder_coverage"]]
                line += (f"; surface pixels {st['labelled_fraction'][split]:.4f}; occluder coverage mean "
                         f"{np.mean(cov):.4f} (min {min(cov):.4f}, max {max(cov):.4f})")
            typer.echo(line)
    except USER_ERRORS as err:
        _fail(err)


@app.command()
def export(
    path: Path = typer.Argument(..., help="Dataset folder to export (any readable format)."),
    format: str = typer.Option(..., "--format", help="Target layout: 7scenes or dsac (DSAC*/ACE/GLACE)."),
    out: Path = typer.Option(..., "--out", help="Target folder (written as OUT.partial, then renamed)."),
    overwrite: bool = typer.Option(False, help="Replace an existing --out."),
    quiet: bool = typer.Option(False, help="No progress bar."),
):
    """Write a dataset in the 7Scenes or DSAC*/ACE layout (uint16 mm depth, 4x4 poses, calibration)."""
    from .io.export import export as run

    try:
        typer.echo(f"wrote {run(path, format, out, overwrite=overwrite, progress=not quiet)}")
    except (*USER_ERRORS, FileExistsError) as err:
        _fail(err)


@app.command()
def preview(
    path: Path = typer.Argument(..., help="Dataset folder."),
    out: Path = typer.Option(..., "--out", help="PNG to write."),
    split: str = typer.Option("train", help="Split to show."),
    frames: int = typer.Option(4, help="Number of frames (rows)."),
    sparsity: str = typer.Option("dense", help="Draw the labelled points of this sparsity spec."),
    labels: str = typer.Option("observed", help="Label policy."),
    label_stride: int = typer.Option(1, help="Label grid stride."),
    backends: Optional[str] = typer.Option(None, help="SEQ/INDEX: show that frame of --split rendered by the "
                                                       "raster and the path-traced backend side by side."),
    spp: int = typer.Option(64, help="Samples per pixel of the path-traced image (with --backends)."),
):
    """Contact sheet: RGB with occluders and labelled points, depth, coordinates, instances."""
    from .io.dataset import load_dataset
    from .preview import backend_comparison, contact_sheet

    try:
        ds = load_dataset(path, sparsity=sparsity, labels=labels, label_stride=label_stride)
        if backends:
            seq, _, idx = backends.partition("/")
            if not idx.isdigit():
                raise ValueError(f"--backends expects SEQ/INDEX, e.g. seq-00/3, got {backends!r}")
            typer.echo(f"wrote {backend_comparison(ds, out, split, seq, int(idx), spp)}")
        else:
            typer.echo(f"wrote {contact_sheet(ds, out, split, frames)}")
    except USER_ERRORS as err:
        _fail(err)


@app.command()
def train(
    config: Path = typer.Argument(..., help="Training YAML (see configs/train/)."),
    data: Path = typer.Option(..., "--data", help="Dataset folder (its train split is used)."),
    out: Path = typer.Option(..., "--out", help="Run folder: checkpoint.pt, losses.csv (resumed if present)."),
    set_: List[str] = typer.Option([], "--set", help="Override a training field: key.path=value."),
    quiet: bool = typer.Option(False, help="No progress bar."),
):
    """Train the method (resumes from --out/checkpoint.pt when it exists)."""
    from train.config import load_train_config
    from train.trainer import Trainer

    try:
        ckpt = Trainer(load_train_config(config, set_), data, out, progress=not quiet).train()
    except USER_ERRORS as err:
        _fail(err)
    typer.echo(f"wrote {ckpt}")


@app.command()
def localize(
    run: Path = typer.Argument(..., help="Run folder with checkpoint.pt."),
    data: Path = typer.Option(..., "--data", help="Dataset folder."),
    split: str = typer.Option("test", help="Split to localize."),
    out: Path = typer.Option(..., "--out", help="Pose file: split seq index T_wc(16, row-major) ms."),
    device: str = typer.Option("auto", help="auto, cpu or cuda."),
):
    """Per-frame poses by weighted Kabsch on the predicted maps; prints median errors."""
    from train.localize import localize as run_localize

    try:
        r = run_localize(run, data, split, out, device)
    except USER_ERRORS as err:
        _fail(err)
    typer.echo(f"wrote {out}: {r['frames']} frames, median {r['median_t_m']:.3f} m, {r['median_r_deg']:.2f} deg")


@app.command()
def evaluate(
    run: Path = typer.Argument(..., help="Run folder with checkpoint.pt."),
    data: Path = typer.Option(..., "--data", help="Dataset folder."),
    split: str = typer.Option("test", help="Split to evaluate."),
    out: Path = typer.Option(..., "--out", help="Folder for metrics.json and frames.csv."),
    estimator: List[str] = typer.Option([], "--estimator", help="Estimators (default: all): kabsch-weighted, kabsch-uniform, pnp-ransac."),
    device: str = typer.Option("auto", help="auto, cpu or cuda."),
    overlays: int = typer.Option(0, help="Also write weights.png: weight heat maps over RGB for this many frames."),
):
    """Median/mean errors, recalls, failures and ms/frame for each pose estimator."""
    from train.estimators import ESTIMATORS
    from train.evaluate import evaluate as run_eval

    try:
        m = run_eval(run, data, split, out, tuple(estimator) or tuple(ESTIMATORS), device, overlays=overlays)
    except USER_ERRORS as err:
        _fail(err)
    for name, v in m["estimators"].items():
        typer.echo(f"{name:<16} median {v['median_t_m']:.3f} m {v['median_r_deg']:.2f} deg  failures {v['failures']}  "
                   f"{v['ms_per_frame']:.1f} ms/frame  recall {v['recall']}")


@app.command()
def ablate(
    config: Path = typer.Argument(..., help="Sweep YAML (see configs/ablations/)."),
    out: Path = typer.Option(..., "--out", help="Sweep folder (finished cells are skipped on re-run)."),
    quick: bool = typer.Option(False, "--quick", help="The sweep's CI smoke size (same as --size quick)."),
    size: Optional[str] = typer.Option(None, help="A size from the sweep's `sizes` (quick, cpu, paper)."),
    seed: List[int] = typer.Option([], "--seed", help="Run only these seeds (repeatable; default: the sweep's; the report covers all seeds run)."),
    setting: List[str] = typer.Option([], "--setting", help="Run only these settings (repeatable; the report lists all)."),
    variant: List[str] = typer.Option([], "--variant", help="Run only these variants (repeatable; the report lists all)."),
    quiet: bool = typer.Option(False, help="No progress bar."),
):
    """Train and evaluate every setting x variant x seed; write results.csv, results.md, plots.png."""
    from train.ablate import Sweep

    if quick and size not in (None, "quick"):
        _fail(ValueError("--quick and --size are exclusive"))
    try:
        rep = Sweep(config, out, "quick" if quick else size, progress=not quiet, seeds=seed or None,
                    settings=setting or None, variants=variant or None).run()
    except USER_ERRORS as err:
        _fail(err)
    typer.echo(rep["markdown"])
    cells = {st: {(r["setting"], r["variant"], r["seed"]) for r in rep["rows"] if r["status"] == st}
             for st in ("crashed", "missing")}
    if cells["crashed"]:
        typer.secho(f"{len(cells['crashed'])} cell(s) crashed; see error.txt under {out}/cells", fg=typer.colors.YELLOW)
    if cells["missing"]:
        typer.echo(f"{len(cells['missing'])} cell(s) not run yet (left out by --seed/--setting/--variant or interrupted)")


def main() -> None:
    app()


if __name__ == "__main__":
    sys.exit(main())
