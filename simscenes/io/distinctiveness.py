"""How distinctive a dataset's images are, measured exactly with its ground truth.

SIFT features (OpenCV, ``FEATURES`` a frame, on frames no wider than ``MAX_WIDTH``: a larger
frame is reduced by an integer factor, so the figure means the same at every size) of
overlapping training frames, pairs ``GAP`` frames apart in a sequence and pairs of nearby
cameras across sequences. Two shares, each over all pairs:

Keypoints on occluding edges (a depth in their neighbourhood departs from theirs by more than
``EDGE_REL``) are left out: their 3D point is ill-defined.

- ``wrong_ratio_matches``: of Lowe-ratio matches (``RATIO``), those whose two keypoints' true 3D
  points lie more than ``FAR_M`` apart: matches that join wrong places;
- ``wrong_nearest``: of keypoints that have a true correspondent in the other frame (a keypoint
  there whose point lies within ``MATCHABLE_M``), those whose nearest descriptor there belongs to
  a point more than ``FAR_M`` away;
- ``wrong_without_correspondent``: of the wrong ratio matches, those whose keypoint has no true
  correspondent there (nothing right to match: a part out of view or not detected again), as
  against a confusion of two places.

A room of repeating or textureless surfaces scores high on both; see docs/FORMAT.md ("stats").
"""

from __future__ import annotations

from typing import Callable

import cv2
import numpy as np
from scipy.spatial import cKDTree

FEATURES = 1500
MAX_WIDTH = 320
RATIO = 0.8
FAR_M = 0.25
GAP = 4
MATCHABLE_M = 0.05  # a keypoint of the other frame this close to the true point is its correspondent
ACROSS_M, ACROSS_DEG = 1.0, 30.0  # cameras of two sequences this close overlap
EDGE_WINDOW, EDGE_REL = 5, 0.1  # a keypoint whose 5x5 neighbourhood's depth departs from its own by more
# than 10 % sits on an occluding edge: its point is ill-defined (a right match would count wrong)
MIN_MATCHES = 50  # below this many ratio matches in all, the figure is not given (None)
GENERATION_PAIRS = 12  # the pairs `generate` measures for dataset.json (and `info` for a dataset without it)

#: ``read(sequence, index)`` -> (rgb (H, W, 3) uint8, depth (H, W) float32 with 0 = none,
#: coords (H, W, 3) float32 world with NaN = none)
Reader = Callable[[str, int], tuple]


def pairs(poses: dict[str, np.ndarray], limit: int, gap: int = GAP) -> list[tuple[tuple[str, int], tuple[str, int]]]:
    """Up to ``limit`` frame pairs: up to half the nearest cameras of two sequences (within
    ``ACROSS_M`` and ``ACROSS_DEG``), the rest ``gap`` apart within sequences; evenly spaced."""
    within = [((q, i), (q, i + gap)) for q, T in sorted(poses.items()) for i in range(0, len(T) - gap, gap)]
    across = []
    names = sorted(poses)
    for a, qa in enumerate(names):
        for qb in names[a + 1 :]:
            Ta, Tb = poses[qa], poses[qb]
            d = np.linalg.norm(Ta[:, None, :3, 3] - Tb[None, :, :3, 3], axis=-1)
            cos = np.einsum("ik,jk->ij", Ta[:, :3, 2], Tb[:, :3, 2])
            ok = (d < ACROSS_M) & (cos > np.cos(np.radians(ACROSS_DEG)))
            for i in range(0, len(Ta), gap):
                if ok[i].any():
                    j = int(np.argmin(np.where(ok[i], d[i], np.inf)))
                    across.append(((qa, i), (qb, j)))
    half = limit // 2
    take = lambda xs, n: [xs[k] for k in np.linspace(0, len(xs) - 1, n).round().astype(int)] if len(xs) > n else xs  # noqa: E731
    b = take(across, half)
    return take(within, limit - len(b)) + b


def _reduced(rgb, depth, coords):
    """Frames wider than ``MAX_WIDTH`` reduced by an integer factor s: colour averaged over s x s
    blocks, depth and coordinates at the blocks' centre pixels."""
    s = -(-rgb.shape[1] // MAX_WIDTH)
    if s == 1:
        return rgb, depth, coords
    h, w = rgb.shape[0] // s, rgb.shape[1] // s
    small = cv2.resize(rgb[: h * s, : w * s], (w, h), interpolation=cv2.INTER_AREA)
    c = s // 2
    return small, depth[c : h * s : s, c : w * s : s], coords[c : h * s : s, c : w * s : s]


def _features(sift, rgb: np.ndarray, depth: np.ndarray, coords: np.ndarray):
    kp, desc = sift.detectAndCompute(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), None)
    if desc is None or not kp:
        return np.zeros((0, 2)), np.zeros((0, 128), np.float32), np.zeros((0, 3))
    xy = np.array([k.pt for k in kp])
    H, W = coords.shape[:2]
    px = np.clip(np.round(xy).astype(int), 0, [W - 1, H - 1])
    X = coords[px[:, 1], px[:, 0]].astype(np.float64)
    k = np.ones((EDGE_WINDOW, EDGE_WINDOW), np.uint8)
    d = depth.astype(np.float32)
    lo, hi = cv2.erode(np.where(d > 0, d, 0).astype(np.float32), k), cv2.dilate(d, k)  # a hole is an edge too
    d, lo, hi = d[px[:, 1], px[:, 0]], lo[px[:, 1], px[:, 0]], hi[px[:, 1], px[:, 0]]
    smooth = (lo > (1 - EDGE_REL) * d) & (hi < (1 + EDGE_REL) * d)
    keep = np.isfinite(X).all(1) & (d > 0) & smooth
    return xy[keep], desc[keep], X[keep]


def measure(
    read: Reader, poses: dict[str, np.ndarray], limit: int = GENERATION_PAIRS, features: int = FEATURES
) -> dict | None:
    """The two shares (and their counts) over ``pairs(poses, limit)``; None where the frames give
    fewer than ``MIN_MATCHES`` ratio matches (too small or too plain to say)."""
    sift = cv2.SIFT_create(nfeatures=features)
    cache: dict = {}

    def frame(key):
        if key not in cache:
            cache[key] = _features(sift, *_reduced(*read(*key)))
        return cache[key]

    matcher = cv2.BFMatcher(cv2.NORM_L2)
    n_ratio = n_ratio_wrong = n_matchable = n_nn_wrong = n_wrong_alone = 0
    chosen = pairs(poses, limit)
    for a, b in chosen:
        _, da, Xa = frame(a)
        _, db, Xb = frame(b)
        if len(da) == 0 or len(db) < 2:
            continue
        knn = matcher.knnMatch(da, db, k=2)
        first = np.array([m[0].trainIdx for m in knn])
        ratio = np.array([m[0].distance < RATIO * m[1].distance for m in knn])
        far = np.linalg.norm(Xa - Xb[first], axis=1) > FAR_M
        gap = cKDTree(Xb).query(Xa)[0]  # each keypoint's true point to the nearest of the other frame's
        matchable = gap < MATCHABLE_M
        n_ratio += int(ratio.sum())
        n_ratio_wrong += int((ratio & far).sum())
        n_wrong_alone += int((ratio & far & ~matchable).sum())
        n_matchable += int(matchable.sum())
        n_nn_wrong += int((matchable & far).sum())
    if n_ratio < MIN_MATCHES:
        return None
    return {
        "wrong_ratio_matches": n_ratio_wrong / n_ratio,
        "wrong_nearest": n_nn_wrong / n_matchable if n_matchable else None,  # None: no keypoint has a correspondent
        "wrong_without_correspondent": n_wrong_alone / max(n_ratio_wrong, 1),
        "ratio_matches": n_ratio,
        "matchable_keypoints": n_matchable,
        "pairs": len(chosen),
        "sift_features": features,
        "far_m": FAR_M,
    }


def of_dataset(ds, split: str = "train", limit: int = GENERATION_PAIRS, features: int = FEATURES) -> dict | None:
    """``measure`` over a dataset's ``split`` (any reader)."""
    poses = {q: ds.poses(split, q) for q in ds.sequences(split)}

    def read(q, i):
        r = ds.raw(split, q, i)
        return r.rgb, r.depth, r.coords

    return measure(read, poses, limit, features)


def describe(fig: dict | None) -> str:
    """One line for ``info``."""
    if fig is None:
        return "too few SIFT matches between training frames to say (frames too small or too plain)"
    nearest = fig["wrong_nearest"]
    nearest = "no keypoint with a correspondent" if nearest is None else f"{100 * nearest:.1f}%"
    return (
        f"{100 * fig['wrong_ratio_matches']:.1f}% of SIFT ratio matches join places > {100 * fig['far_m']:.0f} cm "
        f"apart ({100 * fig['wrong_without_correspondent']:.0f}% of those had no right match), nearest descriptor "
        f"wrong: {nearest} ({fig['pairs']} pairs of training frames, {fig['ratio_matches']} matches)"
    )
