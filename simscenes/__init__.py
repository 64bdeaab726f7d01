"""simscenes: synthetic scenes with exact ground truth for single-image camera relocalization."""

import os
from importlib.metadata import version

os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")  # before anything imports OpenGL

from .in_memory import KnownScene, build_scene, render  # noqa: E402
from .io.dataset import Dataset, Frame  # noqa: E402
from .io.formats import load_dataset  # noqa: E402
from .renderers.lighting import SequenceLighting  # noqa: E402

__all__ = ["Dataset", "Frame", "KnownScene", "SequenceLighting", "build_scene", "load_dataset", "render"]
__version__ = version("simscenes")  # pyproject.toml's, one place
