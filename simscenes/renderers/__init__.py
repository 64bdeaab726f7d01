"""Renderer backends behind one small interface.

* ``GroundTruthCaster`` (mitsuba ray casting): exact depth / coordinates / instances at pixel centres.
* RGB backends (``RGBBackend`` protocol in ``base.py``), found by name in ``registry.RGB_BACKENDS``:
  ``raster`` (pyrender, OSMesa: fast) and ``path`` (mitsuba path tracing, time-of-day lighting).
* ``FrameRenderer``: whole frames (RGB with sensor effects + labels) of planned sequences; the
  one per-frame render function that generation, preview and the tests call.

A new RGB backend is one module with a class implementing ``RGBBackend`` plus one registry entry.
"""

from .base import RGBBackend
from .frame import FrameRenderer
from .gt import GroundTruth, GroundTruthCaster
from .path import PathRenderer
from .raster import RasterRenderer
from .registry import RGB_BACKENDS, make_rgb_backend

__all__ = [
    "RGB_BACKENDS",
    "FrameRenderer",
    "GroundTruth",
    "GroundTruthCaster",
    "PathRenderer",
    "RGBBackend",
    "RasterRenderer",
    "make_rgb_backend",
]
