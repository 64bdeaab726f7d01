"""Interop with the field's own tools: DSAC*'s and ACE's unmodified loaders and 7-Scenes setup
scripts read our exports, and what they derive is compared with our ground truth.

Usage (needs checkouts of vislearn/dsacstar and nianticlabs/ace, and a Python environment with
their dependencies: torch, torchvision, scikit-image, joblib, opencv, scipy):

    python experiments/interop.py --dsacstar DIR --ace DIR --peer-python PY [--out experiments/results/interop.json]

Steps: generate a small dataset at the 7-Scenes camera (``camera.preset=7scenes``, occluders in
view); ``simscenes export --format dsac --init`` and ``--format 7scenes``; run each tool's
``datasets/setup_7scenes.py`` on the 7-Scenes export exactly as a user would on the real
download (the export stands in for every scene name the script loops over; ``wget`` is a stub
that fails, so nothing is fetched); load every result with the tool's ``CamLocDataset`` in a
subprocess of the peer Python; compare poses (metres, degrees) and scene coordinates at the
stride-8 cells (millimetres) with our labels. Nothing of the peers' code is copied here.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

import simscenes
from simscenes import geometry as geo
from simscenes.config import load_config
from simscenes.export import export
from simscenes.generate import generate
from simscenes.io.formats.sevenscenes import D2RGB

REPO = Path(__file__).resolve().parents[1]
SCENES = ("chess", "fire", "heads", "office", "pumpkin", "redkitchen", "stairs")  # the scripts loop over all

# Run in the peer Python: load a folder with a tool's CamLocDataset and save what it returns.
LOADER = textwrap.dedent(
    """
    import sys, numpy as np, torch
    repo, root, mode, sparse, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4] == "1", sys.argv[5]
    sys.path.insert(0, repo)
    from dataset import CamLocDataset
    kw = {"use_half": False} if "ace" in repo.lower() else {}
    ds = CamLocDataset(root, mode=mode, sparse=sparse, **kw)
    res = {"n": np.array(len(ds))}
    for k in range(len(ds)):
        item = ds[k]
        if len(item) == 5:  # DSAC*: image, pose, coords, focal_length, file
            _, pose, coords, f, name = item
            K = np.array([[f, 0, item[0].shape[2] / 2], [0, f, item[0].shape[1] / 2], [0, 0, 1]])
        else:  # ACE: image, mask, pose, pose_inv, intrinsics, intrinsics_inv, coords, file
            _, _, pose, _, K, _, coords, name = item
        res[f"pose{k}"] = np.asarray(pose, dtype=np.float64)
        res[f"K{k}"] = np.asarray(K, dtype=np.float64)
        res[f"coords{k}"] = np.asarray(coords) if torch.is_tensor(coords) else np.zeros(0)
        res[f"name{k}"] = np.array(str(name))
    np.savez(out, **res)
    """
)


def _peer_load(py: str, repo: Path, root: Path, mode: int, sparse: bool, work: Path) -> dict:
    out = work / f"load-{len(list(work.glob('load-*')))}.npz"
    script = work / "peer_loader.py"
    script.write_text(LOADER)
    r = subprocess.run(
        [py, str(script), str(repo), str(root), str(mode), "1" if sparse else "0", str(out)],
        capture_output=True,
        text=True,
        timeout=1800,
    )
    if r.returncode != 0:
        return {"error": (r.stderr or r.stdout)[-2000:]}
    z = np.load(out)
    return {k: z[k] for k in z.files}


def _run_setup(py: str, repo: Path, export_dir: Path, work: Path, args: list[str]) -> tuple[Path, float, str]:
    """Run the tool's own setup_7scenes.py in ``work`` with our export as every scene's source."""
    work.mkdir(parents=True)
    src = work / "7scenes_source"
    src.mkdir()
    for name in SCENES:
        os.symlink(export_dir, src / name)
    stub = work / "bin"
    stub.mkdir()
    (stub / "wget").write_text("#!/bin/sh\necho 'interop check: no downloads' >&2\nexit 1\n")
    (stub / "wget").chmod(0o755)
    env = {**os.environ, "PATH": f"{stub}:{os.environ['PATH']}"}
    t0 = time.perf_counter()
    r = subprocess.run(
        [py, str(repo / "datasets/setup_7scenes.py"), *args],
        cwd=work,
        input="yes\n",
        env=env,
        capture_output=True,
        text=True,
        timeout=3600,
    )
    log = (r.stdout + r.stderr)[-3000:]
    if r.returncode != 0:
        raise SystemExit(f"{repo.name} setup_7scenes.py {args} failed:\n{log}")
    return work / "7scenes_chess", time.perf_counter() - t0, log


def _git_commit(repo: Path) -> str:
    r = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True)
    return r.stdout.strip() or "unknown (not a git checkout)"


def _ours(ds, split: str) -> list[tuple[str, object]]:
    """(export file stem, frame) in the order the tools sort their files (by name)."""
    items = [
        (f"{q}-frame-{i:06d}", ds.frame(split, q, i))
        for q in ds.sequences(split)
        for i in range(ds.num_frames(split, q))
    ]
    return sorted(items, key=lambda x: x[0])


def _compare(loaded: dict, frames: list, pose_of, coords: bool, cell_of=None) -> dict:
    """Pose and (optionally) stride-8 coordinate agreement between a tool's items and our frames."""
    if "error" in loaded:
        return {"error": loaded["error"]}
    n = int(loaded["n"])
    assert n == len(frames), (n, len(frames))
    dt, dr, dc, kd = [], [], [], []
    for k, (_, f) in enumerate(frames):
        T = loaded[f"pose{k}"]
        t, r = geo.pose_errors(T, pose_of(f))
        dt.append(float(t))
        dr.append(float(r))
        kd.append(float(np.abs(loaded[f"K{k}"] - geo.intrinsics_to_index_convention(f.K)).max()))
        if coords:
            c = loaded[f"coords{k}"]  # (3, h, w), 0 where invalid
            h, w = c.shape[1:]
            rows, cols = np.arange(h) * 8 + 4, np.arange(w) * 8 + 4
            ours = f.observed_coords[np.ix_(rows[rows < f.rgb.shape[0]], cols[cols < f.rgb.shape[1]])]
            theirs = c[:, : ours.shape[0], : ours.shape[1]].transpose(1, 2, 0)
            ok = np.isfinite(ours).all(-1) & (np.abs(theirs).sum(-1) > 0)
            dc.append(np.linalg.norm(theirs[ok] - ours[ok], axis=1))
    out = {
        "frames": n,
        "pose_max_t_m": max(dt),
        "pose_max_r_deg": max(dr),
        "K_max_abs_diff_px": max(kd),
    }
    if coords:
        d = np.concatenate(dc) if dc else np.zeros(0)
        out.update(
            cells=int(len(d)),
            coords_median_mm=float(np.median(d) * 1e3) if len(d) else None,
            coords_p90_mm=float(np.percentile(d, 90) * 1e3) if len(d) else None,
            coords_share_below_1cm=float(np.mean(d < 0.01)) if len(d) else None,
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dsacstar", type=Path, required=True, help="checkout of vislearn/dsacstar")
    ap.add_argument("--ace", type=Path, required=True, help="checkout of nianticlabs/ace")
    ap.add_argument("--peer-python", required=True, help="Python with the tools' dependencies")
    ap.add_argument(
        "--commits", nargs=2, metavar=("DSACSTAR", "ACE"), help="commit ids, if the folders are no git checkouts"
    )
    ap.add_argument("--out", type=Path, default=REPO / "experiments/results/interop.json")
    ap.add_argument("--keep", type=Path, default=None, help="keep the work folder here")
    args = ap.parse_args()
    py = args.peer_python
    work = Path(tempfile.mkdtemp(prefix="interop-")) if args.keep is None else args.keep
    work.mkdir(parents=True, exist_ok=True)
    cfg = load_config(
        REPO / "configs/scenes/tiny.yaml",
        [
            "camera.preset=7scenes",
            "trajectory.train.frames=3",
            "trajectory.test.frames=3",
            "occluders.count=1",
            "occluders.splits=both",
        ],
    )
    data = generate(cfg, work / "data", progress=False)
    ds = simscenes.load_dataset(data)
    dsac = export(data, "dsac", work / "dsac", init=True)
    seven = export(data, "7scenes", work / "7scenes")
    res: dict = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{platform.node()} {platform.machine()}, {os.cpu_count()} cores",
        "dataset": "configs/scenes/tiny.yaml + camera.preset=7scenes, 1 occluder per sequence, "
        f"{sum(ds.num_frames(s, q) for s in ds.splits() for q in ds.sequences(s))} frames at 640x480",
        "tools": dict(zip(("dsacstar", "ace"), args.commits or (_git_commit(args.dsacstar), _git_commit(args.ace)))),
        "checks": {},
    }
    chk = res["checks"]
    rgb_pose = lambda f: f.T_wc  # noqa: E731
    depth_pose = lambda f: f.T_wc @ D2RGB  # noqa: E731
    for split in ("train", "test"):
        ours = _ours(ds, split)
        # 1. our DSAC*/ACE export, read by each tool's CamLocDataset
        chk[f"dsac export / DSAC* mode 0 / {split}"] = _compare(
            _peer_load(py, args.dsacstar, dsac / split, 0, False, work), ours, rgb_pose, False
        )
        chk[f"dsac export / DSAC* mode 1 depth / {split}"] = _compare(
            _peer_load(py, args.dsacstar, dsac / split, 1, False, work), ours, rgb_pose, True
        )
        chk[f"dsac export / DSAC* mode 1 init / {split}"] = _compare(
            _peer_load(py, args.dsacstar, dsac / split, 1, True, work), ours, rgb_pose, True
        )
        chk[f"dsac export / ACE mode 0 / {split}"] = _compare(
            _peer_load(py, args.ace, dsac / split, 0, False, work), ours, rgb_pose, False
        )
        chk[f"dsac export / ACE mode 1 depth / {split}"] = _compare(
            _peer_load(py, args.ace, dsac / split, 1, False, work), ours, rgb_pose, True
        )
    # 2. the tools' own 7-Scenes setup scripts on our 7-Scenes export
    runs = {
        "DSAC* setup_7scenes.py (defaults)": (args.dsacstar, [], depth_pose, None),
        "ACE setup_7scenes.py (defaults: --poses calibrated --depth none)": (args.ace, [], rgb_pose, None),
        "ACE setup_7scenes.py --depth calibrated": (args.ace, ["--depth", "calibrated"], rgb_pose, 1),
    }
    res["setup_seconds"] = {}
    for k, (name, (repo, flags, pose_of, mode)) in enumerate(runs.items()):
        root, secs, _ = _run_setup(py, repo, seven, work / f"setup{k}", flags)
        res["setup_seconds"][name] = round(secs, 1)
        side = json.loads((seven / "simscenes.json").read_text())["sequences"]
        for split in ("train", "test"):
            # the scripts name frames <seq-XX>-frame-NNNNNN; map back to our sequences
            frames = []
            for key, ref in side.items():
                s, q7 = key.split("/")
                if s != split:
                    continue
                _, q = ref.split("/")
                frames += [(f"{q7}-frame-{i:06d}", ds.frame(split, q, i)) for i in range(ds.num_frames(split, q))]
            frames.sort(key=lambda x: x[0])
            loaded = _peer_load(py, repo, root / split, mode or 0, False, work)
            chk[f"7scenes export / {name} / {split}"] = _compare(loaded, frames, pose_of, mode is not None)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=1) + "\n")
    print(json.dumps(res, indent=1))
    if args.keep is None:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
