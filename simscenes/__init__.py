"""simscenes: synthetic scenes with exact ground truth for single-image camera relocalization."""

import os

os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")  # before anything imports OpenGL

from .io.dataset import Dataset, Frame
from .io.formats import load_dataset

__all__ = ["Dataset", "Frame", "load_dataset"]
__version__ = "0.1.0"
