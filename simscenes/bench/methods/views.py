"""What a method may see, as folders: the only data a method is given.

- ``training_view``: a simscenes dataset folder holding the training split alone (its files are
  symlinks to the dataset's; ``dataset.json`` lists no other split), so labels under any
  sparsity, label policy and noise, and the training poses, can be read with ``load_dataset``;
  the test split's files are not in it.
- ``query_view``: the frames to localize as ``queries.json`` (per frame: sequence, index, K and
  the image's file) and the images (symlinks): no poses, depth, coordinates or instance ids.

Both are made once per dataset (keyed by its config digest) in a cache folder and reused. They
keep a method from using test data by accident (a loader that reads whatever files are there);
the dataset's config is kept in the training view (the readers need it).
"""

from __future__ import annotations

import errno
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np

from simscenes.errors import DataError, SimscenesError
from simscenes.io import files
from simscenes.io.formats.simscenes import layout, manifest, writer

QUERIES_FILE = "queries.json"


def _once(out: Path, done: str, build: Callable[[Path], None]) -> Path:
    """``out``, made by ``build(tmp)`` in a temporary folder renamed onto it, unless its file
    ``done`` is there. The cache folder is held meanwhile (a second sweep process wants the same
    view: it waits, then finds it made)."""
    if (out / done).is_file() and not _symlinked(out):
        return out
    with files.exclusive(out.parent, "a sweep making a method's view", wait=True):
        if not (out / done).is_file() or _symlinked(out):
            tmp = out.with_name(f".{out.name}.partial")
            if tmp.exists():  # left by a killed run
                shutil.rmtree(tmp)
            tmp.mkdir(parents=True)
            build(tmp)
            if out.exists():  # a view of symbolic links (an older sweep): made again
                shutil.rmtree(out)
            tmp.rename(out)
    return out


def _symlinked(view: Path) -> bool:
    """Whether ``view`` is of the older kind, whose files were symbolic links into the dataset."""
    return any(p.is_symlink() for p in view.rglob("*"))


def _link(src: Path, dst: Path) -> None:
    """``dst`` as a hard link to ``src`` (a copy across file systems): a view holds its files itself,
    since a reader refuses a link that leads out of its dataset folder."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(src, dst)
    except OSError as err:
        if err.errno not in (errno.EXDEV, errno.EPERM, errno.EMLINK):
            raise
        shutil.copy2(src, dst)


def training_view(dataset: str | Path, cache: str | Path) -> Path:
    """A dataset folder with ``dataset``'s training split only (made once in ``cache``)."""
    dataset = Path(dataset)
    info = manifest.read_dataset_json(dataset)
    if info.get("format") != layout.FORMAT_NAME or not layout.is_complete(info):
        raise DataError(f"{dataset}: a method's training view needs a complete simscenes dataset")

    def build(tmp: Path) -> None:
        if (dataset / "scene" / "static.ply").is_file():  # an imported capture has no mesh
            _link(dataset / "scene" / "static.ply", tmp / "scene" / "static.ply")
        for seq in info["splits"]["train"]:
            folder = layout.sequence_file(dataset, "train", seq).parent  # checked: inside the dataset
            for p in sorted(folder.iterdir()):
                _link(p, tmp / "train" / seq / p.name)
        view = {**info, "splits": {"train": info["splits"]["train"]}, "view": "training split only"}
        view.pop("stats", None)
        files.write_json(tmp / "dataset.json", writer.seal(tmp, view))

    return _once(Path(cache) / f"{info['config_digest']}-train", "dataset.json", build)


def query_view(dataset: str | Path, split: str, cache: str | Path) -> Path:
    """The frames of ``split`` of a simscenes dataset to localize: ``queries.json`` and the
    images (made once in ``cache``)."""
    dataset = Path(dataset)
    info = manifest.read_dataset_json(dataset)
    if info.get("format") != layout.FORMAT_NAME or not layout.is_complete(info):
        raise DataError(f"{dataset}: a method's query view needs a complete simscenes dataset")

    def build(tmp: Path) -> None:
        import simscenes

        ds = simscenes.load_dataset(dataset)
        frames = []
        for seq in ds.sequences(split):
            for i in range(ds.num_frames(split, seq)):
                name = f"{seq}/frame-{i:06d}.color.png"
                _link(layout.frame_path(dataset, split, seq, i, "color.png"), tmp / name)
                frames.append({"seq": seq, "index": i, "K": ds.frame_K(split, seq, i).tolist(), "image": name})
        H, W = ds.image_size
        files.write_json(tmp / QUERIES_FILE, {"split": split, "image_size": [H, W], "frames": frames}, sort_keys=False)

    return _once(Path(cache) / f"{info['config_digest']}-{split}-queries", QUERIES_FILE, build)


@dataclass(frozen=True)
class Query:
    """One frame to localize, as a method sees it: its key, intrinsics K (3, 3) and its image
    (``rgb()``: (H, W, 3) uint8). Nothing else."""

    split: str
    seq: str
    index: int
    K: np.ndarray
    load: Callable[[], np.ndarray]

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.split, self.seq, self.index)

    def rgb(self) -> np.ndarray:
        return self.load()


def read_queries(view: str | Path) -> list[Query]:
    """The frames of a query view, in order."""
    view = Path(view)
    q = files.read_json(view / QUERIES_FILE)
    src = f"{view / QUERIES_FILE}"
    try:
        return [
            Query(
                q["split"], files.safe_name(f["seq"], src), int(f["index"]), np.array(f["K"], np.float64),
                partial(_png, files.inside(view, f["image"], src)),
            )
            for f in q["frames"]
        ]  # fmt: skip
    except SimscenesError:
        raise
    except (KeyError, TypeError, ValueError) as err:
        raise DataError(f"{src}: malformed ({type(err).__name__}: {err})") from None


def dataset_queries(ds, split: str) -> list[Query]:
    """The frames of ``split`` of a loaded dataset (any readable format) as queries: their images
    and intrinsics only are passed on."""
    return [
        Query(split, seq, i, ds.frame_K(split, seq, i), partial(_rgb, ds, split, seq, i))
        for seq in ds.sequences(split)
        for i in range(ds.num_frames(split, seq))
    ]


def _png(path: Path) -> np.ndarray:
    return files.read_png(path, 3, np.uint8)


def _rgb(ds, split: str, seq: str, index: int) -> np.ndarray:
    return ds.raw(split, seq, index).rgb
