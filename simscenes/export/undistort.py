"""``simscenes undistort``: a COLMAP model whose cameras have lens distortion (``OPENCV``,
``SIMPLE_RADIAL``, ``RADIAL``, ...) made into one the COLMAP reader takes: pycolmap's undistorter
writes ``images/`` undistorted, ``sparse/`` with ``PINHOLE`` cameras and the same poses and
points, each image at its own size (scale 1: the border the lens bends in or out is cropped or
left black). A ``test_list.txt`` beside the source model is kept. The result is written whole or not at all.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from ..errors import ExportError
from ..io import gate
from ..io.formats.colmap import TEST_LIST, model_folder


def undistort(src: str | Path, out: str | Path) -> Path:
    """Undistort the COLMAP folder ``src`` (``images/`` + ``sparse/0`` or ``sparse/``) into ``out``."""
    import pycolmap

    src, out = Path(src), Path(out)
    model = model_folder(src)
    if model is None or not (src / "images").is_dir():
        raise ExportError(f"{src}: not a COLMAP folder (images/ and sparse/0/ or sparse/ with cameras.bin or .txt)")
    if out.exists():
        raise ExportError(f"{out} exists; undistort writes a new folder")
    if out.resolve().is_relative_to(src.resolve()):
        raise ExportError(f"{out} is inside the source {src}; write it elsewhere")
    with gate.staging(out, "simscenes undistort") as part:
        keep = pycolmap.UndistortCameraOptions()
        keep.min_scale = keep.max_scale = 1.0  # the image size stays (a network wants its multiples of 8)
        pycolmap.undistort_images(str(part), str(model), str(src / "images"), output_type="COLMAP",
                                  undistort_options=keep)  # fmt: skip
        if (src / TEST_LIST).is_file():
            shutil.copyfile(src / TEST_LIST, part / TEST_LIST)
        pycolmap.Reconstruction(str(part / "sparse"))  # what the undistorter wrote must read back
    return out
