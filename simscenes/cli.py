"""``simscenes <verb>``: generate, info, preview, view, export, undistort, train, localize, evaluate, ablate.

User errors (``SimscenesError``) are caught in one place, ``_Commands.invoke``: the message is
printed and the exit code is 2. Any other exception is a bug and keeps its traceback.
"""

from __future__ import annotations

import importlib
import json
import logging
import sys
import traceback
from enum import Enum
from importlib.metadata import entry_points
from pathlib import Path
from typing import List, Optional

import numpy as np
import typer
from typer.core import TyperGroup

from simscenes_train.estimators import ESTIMATORS

from .engines import ENGINES
from .errors import ConfigError, SimscenesError, os_error_message
from .export import CALIBRATIONS, COLMAP_POINTS, EXPORT_FORMATS
from .io.formats import FORMATS
from .io.labels import LABEL_POLICIES
from .io.sparsity import MODES, spec_help

# the registered methods' names, for --help, from the entry points (their code is not imported at start-up)
METHODS = tuple(sorted(entry_points(group="simscenes.methods").names))


# the click typer is built on (typer 0.29 vendors its own): its usage errors, whichever it is
_usage = importlib.import_module(TyperGroup.__mro__[1].__module__.rpartition(".")[0] + ".exceptions")


INTERRUPTED = "interrupted (Ctrl-C): what was complete is kept; run the same command again to resume"


class _Commands(TyperGroup):
    def main(self, *args, standalone_mode: bool = True, **kwargs):
        """Usage errors (a bad option, a bad choice) on one line, as user errors are."""
        try:
            code = super().main(*args, standalone_mode=False, **kwargs)
        except _usage.NoArgsIsHelpError as err:
            typer.echo(err.ctx.get_help())
            code = 2
        except _usage.UsageError as err:
            where = err.ctx.command_path if err.ctx is not None else "simscenes"
            msg = " ".join(err.format_message().split())
            typer.secho(f"error: {msg} (see '{where} --help')", fg=typer.colors.RED, err=True)
            code = 2
        except _usage.ClickException as err:
            typer.secho(f"error: {' '.join(err.format_message().split())}", fg=typer.colors.RED, err=True)
            code = err.exit_code
        except typer.Abort:
            code = 130
        if code == 130:  # Ctrl-C (typer makes it a silent exit 130, click an Abort)
            typer.secho(INTERRUPTED, fg=typer.colors.RED, err=True)
        code = code if isinstance(code, int) else 0
        if not standalone_mode:
            return code
        sys.exit(code)

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except SimscenesError as err:
            typer.secho(f"error: {err}", fg=typer.colors.RED, err=True)
            raise typer.Exit(2) from None
        except OSError as err:  # a full, read-only or forbidden disk, a path through a file: the user's to fix
            msg = os_error_message(err)
            if msg is None:
                raise
            typer.secho(f"error: {msg}", fg=typer.colors.RED, err=True)
            raise typer.Exit(2) from None


def _choices(name: str, values) -> type[Enum]:
    """A str Enum of ``values`` so that ``--help`` lists them and typer rejects others."""
    return Enum(name, {v.replace("-", "_"): v for v in values}, type=str)


DatasetFormat = _choices("DatasetFormat", FORMATS)
ExportFormat = _choices("ExportFormat", EXPORT_FORMATS)
Calibration = _choices("Calibration", CALIBRATIONS)
ColmapPoints = _choices("ColmapPoints", COLMAP_POINTS)
LabelPolicy = _choices("LabelPolicy", LABEL_POLICIES)
Split = _choices("Split", ("train", "test"))
Device = _choices("Device", ("auto", "cpu", "cuda"))
EncoderMode = _choices("EncoderMode", ("scratch", "pretrained", "pretrained-finetune"))
Estimator = _choices("Estimator", ESTIMATORS)
Engine = _choices("Engine", ENGINES)

app = typer.Typer(
    cls=_Commands,
    no_args_is_help=True,
    rich_markup_mode="rich",  # help text is rich markup: a literal bracket is written \\[
    help="Synthetic scenes with exact ground truth for camera relocalization.",
)

SPARSITY_HELP = spec_help()
READABLE = ", ".join(f for f in FORMATS if f != "auto")  # the reader registry's formats
DATA_HELP = f"Dataset folder in any readable format ({READABLE}; detected from its files)."


def _version(value: bool) -> None:
    if value:
        from importlib.metadata import version

        typer.echo(f"simscenes {version('simscenes')}")
        raise typer.Exit()


@app.callback()
def _main(
    verbose: bool = typer.Option(False, "--verbose", "-v", help="Log what each step does (INFO level)."),
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version."),
):
    logging.basicConfig(
        level=logging.INFO if verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s", force=True
    )
    for noisy in ("matplotlib", "PIL", "OpenGL", "trimesh"):
        logging.getLogger(noisy).setLevel(logging.WARNING)


@app.command()
def generate(
    config: Path = typer.Argument(..., help="Dataset YAML (see configs/scenes/)."),
    out: Path = typer.Option(..., "--out", help="Target folder (created; resumed if it holds this dataset)."),
    seed: Optional[int] = typer.Option(None, help="Override the config's seed."),
    workers: Optional[int] = typer.Option(
        None, help="Render workers: processes (local, default 1) or actors (ray, default one per cluster CPU)."
    ),
    engine: Engine = typer.Option("local", help="local: this machine's processes; ray: a Ray cluster."),
    address: Optional[str] = typer.Option(
        None, help="ray: the cluster to join (auto or HOST:PORT); default: start Ray on this machine."
    ),
    overwrite: bool = typer.Option(False, help="Delete an existing dataset in --out first."),
    set_: List[str] = typer.Option([], "--set", help="Override a config field: key.path=value (YAML value)."),
    quiet: bool = typer.Option(False, help="No progress bar."),
):
    """Render a dataset from CONFIG into --out (same bytes on every engine and worker count)."""
    from .config import load_config
    from .generate import generate as run

    path = run(
        load_config(config, set_, seed),
        out,
        workers=workers,
        overwrite=overwrite,
        progress=not quiet,
        engine=engine.value,
        address=address,
    )
    typer.echo(f"wrote {path}")


@app.command()
def info(
    path: Path = typer.Argument(..., help=DATA_HELP),
    sparsity: str = typer.Option("dense", help=SPARSITY_HELP),
    labels: LabelPolicy = typer.Option("observed", help="Label policy."),
    label_stride: int = typer.Option(1, help="Apply the spec on the grid of stride-S cell centres."),
    format: DatasetFormat = typer.Option("auto", "--format", help="Dataset format (auto-detected by default)."),
):
    """Frames per split, image size, depth range, labelled fraction, occluder coverage and
    distinctiveness (SIFT matches between training frames that join wrong places)."""
    from .io import distinctiveness
    from .io.formats import load_dataset

    ds = load_dataset(path, format=format.value, sparsity=sparsity, labels=labels.value, label_stride=label_stride)
    H, W = ds.image_size
    st = ds.meta.get("stats")
    head = f"format v{ds.meta['format_version']}, seed {ds.meta['seed']}" if ds.format == "simscenes" else ds.format
    typer.echo(f"dataset     {ds.name}  ({head})")
    typer.echo(
        f"scene       {ds.scene_kind}; image {W}x{H}; "
        f"fx {ds.K[0, 0]:.2f} fy {ds.K[1, 1]:.2f} cx {ds.K[0, 2]:.2f} cy {ds.K[1, 2]:.2f} (first frame)"
    )
    if st:
        typer.echo(f"depth range {st['depth_range'][0]:.3f} .. {st['depth_range'][1]:.3f} m")
    for split in ds.splits():
        seqs = ds.sequences(split)
        if not seqs:
            continue
        frac, per = ds.labelled_fraction(split)
        cells = (H // label_stride) * (W // label_stride)
        unit = "pixels" if label_stride == 1 else f"the {cells} stride-{label_stride} label cells of a frame"
        typer.echo(f"{split:<11} {len(seqs)} sequences, {len(per)} frames")
        typer.echo(
            f"{'':<11} labelled {100 * frac:.3f}% of {unit}, {frac * cells:.1f} a frame ({sparsity}, {labels.value}; "
            f"per frame {100 * min(per):.3f}-{100 * max(per):.3f}%)"
        )
        if st:
            cov = [c for q in seqs for c in st["per_sequence"][f"{split}/{q}"]["occluder_coverage"]]
            typer.echo(
                f"{'':<11} surface {100 * st['labelled_fraction'][split]:.1f}% of pixels; occluders "
                f"{100 * np.mean(cov):.1f}% (per frame {100 * min(cov):.1f}-{100 * max(cov):.1f}%)"
            )
    if "train" in ds.splits():
        fig = st["distinctiveness"] if st and "distinctiveness" in st else distinctiveness.of_dataset(ds)
        typer.echo(f"distinct    {distinctiveness.describe(fig)}")
    about = MODES[ds.sparsity.mode].describe(ds)  # a mode's state (sfm: the reconstruction)
    if about:
        typer.echo(about)


@app.command()
def verify(
    path: Path = typer.Argument(..., help=DATA_HELP),
    deep: bool = typer.Option(False, help="Also decode every file and check the label invariants."),
    repair: bool = typer.Option(False, help="Re-render exactly the damaged frames (byte-identical result)."),
    workers: int = typer.Option(1, help="Worker processes (local) or actors (ray) for checking and repairing."),
    engine: Engine = typer.Option("local", help="local: this machine's processes; ray: a Ray cluster."),
    address: Optional[str] = typer.Option(None, help="ray: the cluster to join (auto or HOST:PORT)."),
):
    """Check every file against its recorded size and sha256 (exit code 1 when anything is wrong);
    a dataset of another format, which records none, has every frame read and checked."""
    from . import integrity

    rep = integrity.verify(path, deep=deep, workers=workers, engine=engine.value, address=address)
    typer.echo(rep.summary())
    if not rep.ok and repair and not rep.repairable:
        raise ConfigError(f"{path}: --repair re-renders generated datasets only; this one was not generated here")
    if not rep.ok and repair:
        rep = integrity.repair(path, rep, workers=workers, engine=engine.value, address=address)
        typer.echo(f"after repair: {rep.summary()}")
    if not rep.ok:
        raise typer.Exit(1)


@app.command()
def export(
    path: Path = typer.Argument(..., help=DATA_HELP),
    format: ExportFormat = typer.Option(
        ...,
        "--format",
        help=f"Target layout: {', '.join(EXPORT_FORMATS)} (7scenes: raw Kinect; dsac: DSAC*/ACE; simscenes: "
        "a dataset of another format in this package's own, checksummed layout).",
    ),
    out: Path = typer.Option(..., "--out", help="Target folder (written as OUT.partial, then renamed)."),
    resample: bool = typer.Option(
        False,
        help="Render the frames again at a camera the target tools describe exactly (640x480 f=525 for "
        "7scenes; the same focal length with a centred principal point for dsac). Generated datasets only.",
    ),
    calibration: Calibration = typer.Option(
        "focal", help="dsac: one focal length (DSAC*, ACE) or the 3x3 K (ACE's RGB-only loader, simscenes)."
    ),
    init: bool = typer.Option(False, help="dsac: also write init/ scene-coordinate targets at stride 8."),
    depth_focal: float = typer.Option(585.0, help="7scenes: focal length of the simulated depth camera (640x480)."),
    depth_extrinsic: Optional[Path] = typer.Option(
        None,
        help="7scenes: 4x4 text, depth-camera points -> RGB-camera points (default: the setup scripts' LIRIS one).",
    ),
    text: bool = typer.Option(False, help="colmap: the model as text files (cameras.txt, ...) instead of binary."),
    points: ColmapPoints = typer.Option(
        "depth", help="colmap: points3D from the exact depth at corners, or from a pycolmap SfM of the images."
    ),
    overwrite: bool = typer.Option(False, help="Replace an earlier export in --out (never another folder)."),
    quiet: bool = typer.Option(False, help="No progress bar."),
):
    """Write a dataset in the 7Scenes, DSAC*/ACE or COLMAP layout, as those tools' own readers read it,
    or a dataset of another format in the simscenes layout."""
    from .export import DepthCamera
    from .export import export as run
    from .io import files

    T = None if depth_extrinsic is None else files.read_pose(depth_extrinsic, tol=1e-6)
    rig = DepthCamera.kinect(depth_focal, T)
    done = run(
        path,
        format.value,
        out,
        overwrite=overwrite,
        progress=not quiet,
        resample=resample,
        calibration=calibration.value,
        init=init,
        depth_camera=rig,
        text=text,
        points=points.value,
    )
    typer.echo(f"wrote {done}")


@app.command("export-scene")
def export_scene(
    source: Path = typer.Argument(..., help="Scene config YAML, or a generated dataset folder (its config)."),
    out: Path = typer.Option(..., "--out", help="GLB file to write (y-up, metres, one node per mesh)."),
    trajectories: Optional[Path] = typer.Option(
        None, help="Also write the planned sequences as TUM files here (SPLIT/seq-NN.tum, in the GLB's frame)."
    ),
    config_out: Optional[Path] = typer.Option(
        None, help="Also write a dataset config that renders the GLB along those trajectory files."
    ),
    set_: List[str] = typer.Option([], "--set", help="Override a config field: key.path=value."),
    overwrite: bool = typer.Option(False, help="Replace existing files at --out, --trajectories, --config-out."),
):
    """Freeze a scene: its geometry and textures as GLB (Blender, MeshLab, `scene.kind: mesh`)."""
    from .config import DatasetConfig, load_config, parse_config
    from .export import export_scene as run
    from .io.formats import load_dataset

    if source.is_dir():
        ds = load_dataset(source)
        if ds.format != "simscenes":
            raise ConfigError(f"{source} is a {ds.format} dataset; export-scene needs a generated one (or a config)")
        cfg = parse_config(DatasetConfig, ds.meta["config"], f"{source}/dataset.json")
    else:
        cfg = load_config(source, set_)
    for path in run(cfg, out, trajectories, config_out, overwrite, [source] if source.is_dir() else []):
        typer.echo(f"wrote {path}")


@app.command()
def preview(
    path: Path = typer.Argument(..., help=DATA_HELP),
    out: Path = typer.Option(..., "--out", help="PNG to write."),
    split: Split = typer.Option("train", help="Split to show."),
    frames: int = typer.Option(4, help="Number of frames (rows)."),
    sparsity: str = typer.Option("dense", help="Draw the labelled points of this sparsity spec."),
    labels: LabelPolicy = typer.Option("observed", help="Label policy."),
    label_stride: int = typer.Option(1, help="Label grid stride."),
    backends: Optional[str] = typer.Option(
        None, help="SEQ/INDEX: show that frame of --split rendered by every RGB backend side by side."
    ),
    spp: int = typer.Option(64, help="Samples per pixel of the path-traced image (with --backends)."),
    overwrite: bool = typer.Option(False, help="Replace an existing file at --out."),
):
    """Contact sheet: RGB with occluders and labelled points, depth, coordinates, instances."""
    from .io.formats import load_dataset
    from .preview import backend_comparison, contact_sheet

    ds = load_dataset(path, sparsity=sparsity, labels=labels.value, label_stride=label_stride)
    if backends:
        seq, _, idx = backends.partition("/")
        if not idx.isdigit():
            raise ConfigError(f"--backends expects SEQ/INDEX, e.g. seq-00/3, got {backends!r}")
        typer.echo(f"wrote {backend_comparison(ds, out, split.value, seq, int(idx), spp, overwrite)}")
    else:
        typer.echo(f"wrote {contact_sheet(ds, out, split.value, frames, overwrite)}")


@app.command()
def train(
    config: Path = typer.Argument(..., help="Training YAML (see configs/train/)."),
    data: Path = typer.Option(..., "--data", help=DATA_HELP + " Its train split is used."),
    out: Path = typer.Option(..., "--out", help="Run folder: checkpoint.pt, losses.csv (resumed if present)."),
    set_: List[str] = typer.Option([], "--set", help="Override a training field: key.path=value."),
    quiet: bool = typer.Option(False, help="No progress bar."),
    nproc: int = typer.Option(
        1, "--nproc", help="Processes of one DDP run on this machine (torchrun; gloo on CPU, nccl on GPU)."
    ),
    tensorboard: bool = typer.Option(
        False, help="Also write TensorBoard logs (losses, lr, test errors) to RUN/tensorboard (\\[tensorboard] extra)."
    ),
):
    """Train the method (resumes from --out/checkpoint.pt when it exists). Under torchrun, each
    process is one rank of a DDP run."""
    from simscenes_train import distributed
    from simscenes_train.config import load_train_config
    from simscenes_train.trainer import Trainer

    cfg = load_train_config(config, set_)
    if nproc != 1:
        distributed.check_split(cfg, nproc, distributed.resolve_device(cfg.device))
        sets = [a for s in set_ for a in ("--set", s)]
        board = ["--tensorboard"] if tensorboard else []
        distributed.launch(nproc, [str(config), "--data", str(data), "--out", str(out), *sets, *board, "--quiet"])
        typer.echo(f"wrote {out / 'checkpoint.pt'}")
        return
    group = distributed.from_env(cfg)
    try:
        ckpt = Trainer(cfg, data, out, progress=not quiet, group=group, tensorboard=tensorboard).train()
    except BaseException as err:
        # the tracebacks' frames hold the trainer, and so the DDP model: free it before its group
        chained = err
        while chained is not None:
            traceback.clear_frames(chained.__traceback__)
            chained = chained.__cause__ or chained.__context__
        raise
    finally:
        distributed.finish(group)
    if group.world == 1:  # under torchrun the launcher reports
        typer.echo(f"wrote {ckpt}")


@app.command()
def pretrain(
    config: Path = typer.Argument(..., help="Pretraining YAML (see configs/pretrain/)."),
    out: Path = typer.Option(..., "--out", help="Folder: scenes/, checkpoint.pt, losses.csv, encoder.pt (resumed)."),
    set_: List[str] = typer.Option([], "--set", help="Override a field: key.path=value."),
    workers: int = typer.Option(2, help="Worker processes generating the pretraining scenes."),
    quiet: bool = typer.Option(False, help="No progress bar."),
):
    """Pretrain the encoder on many procedural scenes (per-scene heads); writes OUT/encoder.pt."""
    from simscenes_train.pretrain import Pretrainer, load_pretrain_config

    path = Pretrainer(load_pretrain_config(config, set_), out, progress=not quiet, workers=workers).run()
    typer.echo(f"wrote {path}")


@app.command()
def localize(
    run: Path = typer.Argument(..., help="Run folder with checkpoint.pt."),
    data: Path = typer.Option(..., "--data", help=DATA_HELP),
    split: Split = typer.Option("test", help="Split to localize."),
    out: Path = typer.Option(..., "--out", help="Pose file: split seq index T_wc(16, row-major) ms."),
    device: Device = typer.Option("auto", help="Where the network runs."),
    overwrite: bool = typer.Option(False, help="Replace an existing file at --out."),
):
    """Per-frame poses by weighted Kabsch on the predicted maps; prints median errors."""
    from simscenes_train.evaluate import localize as run_localize

    r = run_localize(run, data, split.value, out, device.value, overwrite=overwrite)
    typer.echo(f"wrote {out}: {r['frames']} frames, median {r['median_t_m']:.3f} m, {r['median_r_deg']:.2f} deg")


@app.command()
def evaluate(
    run: Optional[Path] = typer.Argument(None, help="Run folder with checkpoint.pt (our network)."),
    data: Path = typer.Option(..., "--data", help=DATA_HELP),
    split: Split = typer.Option("test", help="Split to evaluate."),
    out: Path = typer.Option(..., "--out", help="Folder for metrics.json and frames.csv."),
    estimator: List[Estimator] = typer.Option([], "--estimator", help="Estimators (repeatable; default: all)."),
    poses: Optional[Path] = typer.Option(
        None, "--poses", help="Judge this poses file (any method's, see `localize`) instead of a run."
    ),
    device: Device = typer.Option("auto", help="Where the network runs."),
    overlays: int = typer.Option(0, help="Also write weights.png: weight heat maps over RGB for this many frames."),
    as_json: bool = typer.Option(False, "--json", help="Print metrics.json instead of the table."),
):
    """Median/mean errors, recalls, failures and ms/frame of each pose estimator on a run's
    predictions, or of any method's poses file (--poses)."""
    from .bench.judge import SATURATED, judge_file

    if (run is None) == (poses is None):
        raise ConfigError("give a run folder or --poses FILE (one of the two)")
    if poses is not None:
        m = judge_file(poses, data, split.value, out)
    else:
        from simscenes_train.evaluate import evaluate as run_eval

        m = run_eval(run, data, split.value, out, tuple(e.value for e in estimator) or tuple(ESTIMATORS),
                     device.value, overlays=overlays)  # fmt: skip
    if as_json:
        from .io.files import json_safe

        typer.echo(json.dumps(json_safe(m), indent=2, allow_nan=False))  # as metrics.json holds it
        return
    typer.echo(metrics_table(m))
    if "references" in m and not any(v["beats_nearest_position"] for v in m["estimators"].values()):
        typer.echo(
            "note: no estimator beats the pose of the nearest mapping camera: at this level a method retrieves a "
            "view, it does not localize from scene structure"
        )
    if "weight_spread" in m:
        ws = m["weight_spread"]
        typer.echo(
            f"weights          {ws['effective_cells_median']:.0f} of {ws['cells']} cells effective (median), "
            f"{ws['saturated_fraction']:.0%} at exactly 1.0"
        )
        if ws["saturated_fraction"] >= SATURATED:
            typer.echo(
                "note: the weight head is saturated (its sigmoid at 1.0, so no gradient reaches it): kabsch-weighted "
                "is kabsch-uniform here; docs/RESULTS.md names a cause (no weight decay at sparse labels)"
            )


@app.command()
def undistort(
    path: Path = typer.Argument(..., help="COLMAP folder (images/, sparse/0/) whose cameras have lens distortion."),
    out: Path = typer.Option(..., "--out", help="New folder: undistorted images/ and a PINHOLE sparse/ model."),
):
    """Make a COLMAP model with distorted cameras (OPENCV, RADIAL, ...) readable as a dataset:
    pycolmap's undistorter, same poses and points, PINHOLE cameras."""
    from .export.undistort import undistort as run

    typer.echo(f"wrote {run(path, out)}")


@app.command()
def view(
    data: Path = typer.Argument(..., help=DATA_HELP),
    eval_dir: Optional[Path] = typer.Option(
        None, "--eval", help="An evaluate --out folder: each estimator's poses beside the truth."
    ),
    out: Optional[Path] = typer.Option(
        None, "--out", help="Write a rerun recording (.rrd) instead of opening the viewer."
    ),
    split: List[Split] = typer.Option([], "--split", help="Splits to log (repeatable; default: all)."),
    every: int = typer.Option(1, help="Log every Nth frame of each sequence."),
    sparsity: str = typer.Option("dense", help="GT sparsity whose labelled pixels are shown. " + SPARSITY_HELP),
    overwrite: bool = typer.Option(False, help="Replace an existing recording at --out."),
):
    """RGB, depth, scene coordinates, instances, occluders, labels and camera frusta of every
    sequence, the static map and (--eval) the estimates, in rerun (pip install 'simscenes\\[view]')."""
    from .view import view as run_view

    got = run_view(data, eval_dir, out, [s.value for s in split] or None, every, sparsity, overwrite=overwrite)
    n = sum(got["frames"].values())
    where = f"wrote {out}" if out is not None else "sent to the viewer"
    est = f", estimates of {', '.join(got['estimators'])}" if got["estimators"] else ""
    typer.echo(f"{where}: {n} frames of {len(got['frames'])} sequences{est}")


def metrics_table(m: dict) -> str:
    """A judgement as a person reads it: one aligned row per estimator and reference, errors with
    units, recalls as percentages."""
    rows = [(n, v, "") for n, v in m["estimators"].items()]
    rows += [(n, v, "a mapping camera's pose") for n, v in m.get("references", {}).items()]
    recalls = list(rows[0][1]["recall"])
    head = ["", "median t", "median r", *(f"<= {k.replace('_', ', ').replace('cm', ' cm').replace('deg', ' deg')}"
                                          for k in recalls), "failures", "ms/frame", ""]  # fmt: skip
    body = [
        [n, f"{v['median_t_m']:.3f} m", f"{v['median_r_deg']:.2f} deg", *(f"{v['recall'][k]:.0%}" for k in recalls),
         f"{v['failures']} of {v['frames']}", "-" if note else f"{v['ms_per_frame']:.1f}", note]
        for n, v, note in rows
    ]  # fmt: skip
    widths = [max(len(r[j]) for r in [head, *body]) for j in range(len(head))]
    last = len(head) - 1
    lines = ["  ".join(c.ljust(w) if j in (0, last) else c.rjust(w) for j, (c, w) in enumerate(zip(r, widths)))
             for r in [head, *body]]  # fmt: skip
    return "\n".join(line.rstrip() for line in lines)


@app.command("convert-poses")
def convert_poses(
    log: Path = typer.Argument(
        ..., help="A pose log of DSAC*'s test.py, ACE's test_ace.py (poses_SCENE_SESSION.txt) or hloc's localize_sfm."
    ),
    data: Path = typer.Option(..., "--data", help="The exported folder the tool localized (dsac or 7scenes layout)."),
    out: Path = typer.Option(..., "--out", help="simscenes poses file to write."),
    split: Split = typer.Option("test", help="The split the log covers."),
    overwrite: bool = typer.Option(False, help="Replace an existing file at --out."),
):
    """Turn DSAC*'s, ACE's or hloc's pose log (file name, world-to-camera quaternion and
    translation) into a simscenes poses file, naming frames as the export did."""
    from simscenes.bench.poses import from_dsac_log

    rows = from_dsac_log(log, data, split.value, out, overwrite)
    typer.echo(f"wrote {out}: {rows} frames")


@app.command()
def ablate(
    config: Path = typer.Argument(..., help="Sweep YAML (see configs/ablations/)."),
    out: Path = typer.Option(..., "--out", help="Sweep folder (finished cells are skipped on re-run)."),
    quick: bool = typer.Option(False, "--quick", help="The sweep's CI smoke size (same as --size quick)."),
    size: Optional[str] = typer.Option(None, help="A size from the sweep's `sizes` (quick, cpu, paper)."),
    seed: List[int] = typer.Option(
        [], "--seed", help="Run only these seeds (repeatable; default: the sweep's; the report covers all seeds run)."
    ),
    setting: List[str] = typer.Option(
        [], "--setting", help="Run only these settings (repeatable; the report lists all)."
    ),
    variant: List[str] = typer.Option(
        [], "--variant", help="Run only these variants (repeatable; the report lists all)."
    ),
    engine: Engine = typer.Option("local", help="local: cells one after another here; ray: cells as Ray tasks."),
    address: Optional[str] = typer.Option(None, help="ray: the cluster to join (auto or HOST:PORT)."),
    cell_cpus: int = typer.Option(1, help="ray: CPUs (and torch threads) per cell."),
    encoder: EncoderMode = typer.Option(
        "scratch",
        help="Every cell's encoder: scratch (the paper), or the shipped pretrained one (frozen or finetuned).",
    ),
    train: Optional[str] = typer.Option(
        None,
        "--train",
        help="Run every cell in this training preset's regime (a name such as cpu-accurate, or a YAML) instead of "
        "the sweep's `train:`; the sweep's sizes, settings and variants apply on top (use its own --out).",
    ),
    methods: Optional[str] = typer.Option(
        None,
        help="Comma-separated methods (default: the sweep's `methods`, else the default ones): registered "
        f"({', '.join(METHODS)}), a stanza of the sweep, or a YAML file holding a command stanza.",
    ),
    data: Optional[Path] = typer.Option(
        None,
        "--data",
        help=f"Run on this dataset folder ({READABLE}: a COLMAP capture with a test_list.txt, a 7-Scenes scene) "
        "instead of the sweep's scene; only sweeps that vary labels and methods, not the scene, apply.",
    ),
    quiet: bool = typer.Option(False, help="No progress bar."),
):
    """Fit, localize and judge every method x setting x variant x seed; write results.csv, results.md, plots.png."""
    from simscenes_train.encoder import regime

    from .bench.ablate import Sweep

    if quick and size not in (None, "quick"):
        raise ConfigError("--quick and --size are exclusive")
    rep = Sweep(
        config,
        out,
        "quick" if quick else size,
        progress=not quiet,
        seeds=seed or None,
        settings=setting or None,
        variants=variant or None,
        regime=regime(encoder.value),
        methods=[m.strip() for m in methods.split(",") if m.strip()] if methods else None,
        train=train,
        data=data,
    ).run(engine=engine.value, address=address, cell_cpus=cell_cpus)
    typer.echo(rep["markdown"])
    cells = {
        st: {(r["method"], r["setting"], r["variant"], r["seed"]) for r in rep["rows"] if r["status"] == st}
        for st in ("crashed", "missing")
    }
    if cells["crashed"]:
        typer.secho(f"{len(cells['crashed'])} cell(s) crashed; see error.txt under {out}/cells", fg=typer.colors.YELLOW)
    if cells["missing"]:
        typer.echo(
            f"{len(cells['missing'])} cell(s) not run yet (left out by --seed/--setting/--variant/--methods or "
            "interrupted)"
        )


# each kind of config: where its presets live (resources.KINDS) and how a verb loads it
CONFIG_KINDS = {"scenes": ("scenes", "bench"), "train": ("train",), "pretrain": ("pretrain",), "sweep": ("ablations",)}


def _config_kinds() -> dict:
    """kind -> (its pydantic model, a loader ``(path or preset, --set items) -> config``)."""
    from simscenes_train.config import TrainConfig, load_train_config
    from simscenes_train.pretrain import PretrainConfig, load_pretrain_config

    from .bench.ablate.config import SweepConfig
    from .config import DatasetConfig, apply_overrides, load_config, parse_config, read_yaml
    from .resources import config_label, config_path

    def sweep(arg, sets):
        path = config_path(arg, "ablations")
        return parse_config(SweepConfig, apply_overrides(read_yaml(path), list(sets)), config_label(path), sets)

    return {
        "scenes": (DatasetConfig, load_config),
        "train": (TrainConfig, load_train_config),
        "pretrain": (PretrainConfig, load_pretrain_config),
        "sweep": (SweepConfig, sweep),
    }


def _load_any(preset: str, kind: str | None, sets: list[str]):
    """A config of ``kind``, or of the one kind whose presets hold the name ``preset``."""
    from .resources import presets

    head, _, name = preset.removesuffix(".yaml").rpartition("/")
    if kind is None and head:
        kind = next((k for k, dirs in CONFIG_KINDS.items() if head in dirs), None)
    if kind is None:
        if Path(preset).is_file():
            raise ConfigError(f"{preset} is a file: say which kind of config it is with --kind")
        kinds = [k for k, dirs in CONFIG_KINDS.items() if any(name in presets(d) for d in dirs)]
        if len(kinds) != 1:
            known = ", ".join(f"{d}/{n}" for ds in CONFIG_KINDS.values() for d in ds for n in presets(d))
            raise ConfigError(
                f"{preset!r} names presets of {', '.join(kinds)}: say --kind" if kinds
                else f"no shipped preset {preset!r}; presets: {known}"
            )  # fmt: skip
        kind = kinds[0]
    return _config_kinds()[kind][1](preset, sets)


config_app = typer.Typer(
    cls=_Commands, no_args_is_help=True, help="A config as the verbs resolve it, or the JSON Schema of a kind."
)
app.add_typer(config_app, name="config")
ConfigKind = _choices("ConfigKind", tuple(CONFIG_KINDS))


@config_app.command("show")
def config_show(
    preset: str = typer.Argument(..., help="A shipped preset (NAME or KIND/NAME, e.g. indoor, train/tiny) or a YAML."),
    kind: Optional[ConfigKind] = typer.Option(
        None, help="The config's kind (needed for a file, or a name that several kinds ship)."
    ),
    set_: List[str] = typer.Option([], "--set", help="Override a field: key.path=value (YAML value)."),
):
    """Print the resolved config as YAML: the preset or file, its --set overrides and every default."""
    import yaml

    cfg = _load_any(preset, kind.value if kind else None, set_)
    typer.echo(yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False).rstrip())


@config_app.command("schema")
def config_schema(kind: ConfigKind = typer.Argument(..., help="Which config.")):
    """Print the JSON Schema of a kind of config (for editors that validate YAML)."""
    typer.echo(json.dumps(_config_kinds()[kind.value][0].model_json_schema(), indent=2))


def main() -> None:
    app()


if __name__ == "__main__":
    sys.exit(main())
