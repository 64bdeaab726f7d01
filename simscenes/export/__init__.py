"""Writing what simscenes made in other tools' layouts: datasets as DSAC*/ACE, raw 7-Scenes or
COLMAP folders (``export``; one writer a format: ``sevenscenes``, ``dsac``, ``colmap``, listed
in ``registry``; ``rerender`` renders frames again at a camera those tools describe) and a scene
as GLB with its trajectories (``scene``). Exporters sit above rendering: they re-plan and
render; ``io`` (the readers and the simscenes format) never renders.
"""

from .colmap import POINTS as COLMAP_POINTS
from .datasets import export
from .dsac import CALIBRATIONS
from .registry import EXPORT_FORMATS
from .scene import export_scene
from .sevenscenes import DepthCamera

__all__ = ["CALIBRATIONS", "COLMAP_POINTS", "EXPORT_FORMATS", "DepthCamera", "export", "export_scene"]
