"""Golden frames: a few small frames of a frozen bench scene per RGB backend, stored in
``assets/golden/``, so that a change in either backend or in the label code is caught.

    python -m simscenes.golden            # compare a fresh render with the stored frames
    python -m simscenes.golden --refresh  # re-render and overwrite them (a deliberate change)

Labels must match: the same pixels hit, depth within ``DEPTH_TOL_M``, instance and object ids
equal. RGB
within ``RGB_TOL`` (mean absolute difference in 8-bit levels, and the share of pixels more than
``RGB_PIXEL_LEVELS`` apart): tolerances for another CPU's LLVM/OSMesa rounding, far below what a
moved pixel centre, a flipped texture or a changed light does (tested).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from .resources import shipped

SCENE = "room-rich"
CONFIG = f"bench/{SCENE}"  # the shipped bench preset
FOLDER = shipped("assets", "golden", SCENE)
SIZE_HW = (48, 64)
OVERRIDES = [f"camera.width={SIZE_HW[1]}", f"camera.height={SIZE_HW[0]}", "render.path.spp=8"]
BACKENDS = ("raster", "path")
DEPTH_TOL_M = 1e-5
RGB_TOL = {"raster": 1.0, "path": 2.0}  # mean |difference| in levels
RGB_PIXEL_LEVELS, RGB_PIXEL_SHARE = 16, 0.01


def poses(ks) -> np.ndarray:
    """The first frame of each sequence of the bench scene (train and test)."""
    return np.stack([sp.poses[0] for sp in ks.plans])


def render_frames(backend: str, K_shift_px: float = 0.0) -> dict:
    """The golden frames rendered now (``K_shift_px`` moves the principal point, for tests)."""
    import simscenes
    from simscenes.config import load_config

    with simscenes.build_scene(load_config(CONFIG, OVERRIDES)) as ks:
        K = ks.K.copy()
        K[:2, 2] += K_shift_px
        T = poses(ks)
        frames = simscenes.render(ks, T, K, SIZE_HW, renderer=backend)
    return {
        "rgb": np.stack([f.rgb for f in frames]),
        "depth": np.stack([f.depth for f in frames]),
        "instance": np.stack([f.instance for f in frames]),
        "object": np.stack([f.object for f in frames]),
        "K": K,
        "T_wc": T,
    }


def compare(ref: dict, new: dict, backend: str) -> list[str]:
    """What differs beyond the tolerances (empty: the frames match)."""
    bad = []
    hit_r, hit_n = ref["depth"] > 0, new["depth"] > 0
    if (hit_r != hit_n).any():
        bad.append(f"{backend}: {int((hit_r != hit_n).sum())} pixels changed between surface and no surface")
    both = hit_r & hit_n
    err = np.abs(ref["depth"] - new["depth"])[both]
    if err.size and err.max() > DEPTH_TOL_M:
        bad.append(f"{backend}: depth differs by up to {err.max():.2e} m (tolerance {DEPTH_TOL_M:.0e})")
    for ids in ("instance", "object"):
        if (ref[ids] != new[ids]).any():
            bad.append(f"{backend}: {int((ref[ids] != new[ids]).sum())} {ids} ids differ")
    return bad + rgb_differences(ref["rgb"], new["rgb"], backend)


def rgb_differences(ref_rgb: np.ndarray, new_rgb: np.ndarray, backend: str) -> list[str]:
    """RGB of the same frames rendered on two machines, beyond the cross-CPU tolerances."""
    d = np.abs(ref_rgb.astype(np.int16) - new_rgb.astype(np.int16))
    bad = []
    if d.mean() > RGB_TOL[backend]:
        bad.append(f"{backend}: RGB differs by {d.mean():.2f} levels on average (tolerance {RGB_TOL[backend]})")
    share = float((d.max(-1) > RGB_PIXEL_LEVELS).mean())
    if share > RGB_PIXEL_SHARE:
        bad.append(f"{backend}: {100 * share:.1f}% of pixels differ by more than {RGB_PIXEL_LEVELS} levels")
    return bad


def stored(backend: str) -> dict:
    from .errors import DatasetFileError

    path = FOLDER / f"{backend}.npz"
    if not path.is_file():
        raise DatasetFileError(f"no golden frames at {path}; make them with `python -m simscenes.golden --refresh`")
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--refresh", action="store_true", help="overwrite the stored frames with a fresh render")
    args = ap.parse_args(argv)
    from .io import files

    problems = []
    for backend in BACKENDS:
        new = render_frames(backend)
        if args.refresh:
            FOLDER.mkdir(parents=True, exist_ok=True)
            with files.atomic_path(FOLDER / f"{backend}.npz") as tmp, open(tmp, "wb") as f:
                np.savez_compressed(f, **new)
            print(f"wrote {FOLDER / f'{backend}.npz'}")
        else:
            problems += compare(stored(backend), new, backend)
    for p in problems:
        print(p)
    if not args.refresh and not problems:
        print(f"golden frames match ({', '.join(BACKENDS)})")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
