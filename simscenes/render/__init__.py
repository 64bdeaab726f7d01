"""Renderer backends behind one small interface.

* ``GroundTruthCaster`` (mitsuba ray casting): exact depth / coordinates / instances at pixel centres.
* ``RasterRenderer`` (pyrender, OSMesa): fast RGB (and a z-buffer depth used for cross-checks).
"""
from .gt import GroundTruth, GroundTruthCaster
from .raster import RasterRenderer

__all__ = ["GroundTruth", "GroundTruthCaster", "RasterRenderer"]
