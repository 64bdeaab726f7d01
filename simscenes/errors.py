"""One error hierarchy for everything a user can get wrong.

``SimscenesError`` is the base of every error whose message is meant for the user (a bad
config value, a missing or corrupt file, a request the data cannot satisfy); the CLI catches
it in one place, prints the message and exits with code 2. Anything else is a bug and is
shown with its traceback. The subclasses that report bad values are also ``ValueError``s.
"""

from __future__ import annotations


class SimscenesError(Exception):
    """A user error; the message says what is wrong and, where it can, how to fix it."""


class ConfigError(SimscenesError, ValueError):
    """A configuration file or override is invalid; the message names the field."""


class DatasetFileError(SimscenesError, ValueError):
    """A dataset file is missing, unreadable or has unexpected content (message names it)."""


class GeometryError(SimscenesError, ValueError):
    """Degenerate or invalid geometry (a non-rigid pose, a singular K, too few points)."""


class GenerationError(SimscenesError, ValueError):
    """The target folder or the generation request cannot be used (message says why)."""


class TrajectoryError(SimscenesError, ValueError):
    """No valid camera path could be planned in the scene."""


class OccluderError(SimscenesError, ValueError):
    """Occluders cannot be placed as configured."""


class RenderError(SimscenesError, ValueError):
    """The scene or camera cannot be rendered as requested by this backend."""


class ExportError(SimscenesError, ValueError):
    """A dataset cannot be written in the requested layout (message names the option to use)."""


class TrainingError(SimscenesError, RuntimeError):
    """Training cannot go on (a mismatched checkpoint, a non-finite loss naming its term)."""


class DataError(SimscenesError, ValueError):
    """A dataset cannot feed the method as configured (too few frames, a bad image size)."""


class EngineError(SimscenesError, RuntimeError):
    """An execution engine cannot run the work: a cluster that does not answer or refuses this
    client, a worker process that died, an output folder the workers do not share."""


class MethodError(SimscenesError, RuntimeError):
    """A relocalization method failed on a cell: an external command that crashed or ran past its
    timeout, or a malformed poses file (the message holds the command's last lines)."""


class SweepError(SimscenesError, ValueError):
    """An ablation sweep file or folder is invalid."""


class FolderBusyError(SimscenesError, RuntimeError):
    """Another process is writing the same output folder (a dataset, a run): one writer at a time."""
