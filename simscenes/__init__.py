"""simscenes: synthetic scenes with exact ground truth for single-image camera relocalization."""

from importlib.metadata import version

from .in_memory import KnownScene, build_scene, render
from .io.dataset import Dataset, Frame
from .io.formats import load_dataset
from .renderers.lighting import SequenceLighting

__all__ = ["Dataset", "Frame", "KnownScene", "SequenceLighting", "build_scene", "load_dataset", "render"]
__version__ = version("simscenes")  # pyproject.toml's, one place
