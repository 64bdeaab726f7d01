"""Renderer backends behind one small interface.

* ``GroundTruthCaster`` (mitsuba ray casting): exact depth / coordinates / instances at pixel centres.
* ``RasterRenderer`` (pyrender, OSMesa): fast RGB (and a z-buffer depth used for cross-checks).
* ``PathRenderer`` (mitsuba path tracing): physically based RGB, time-of-day lighting.

RGB backends share ``set_dynamic(objects)``; the path tracer also ``set_lighting(state)``.
"""
from .gt import GroundTruth, GroundTruthCaster
from .path import PathRenderer
from .raster import RasterRenderer

__all__ = ["GroundTruth", "GroundTruthCaster", "PathRenderer", "RasterRenderer"]
