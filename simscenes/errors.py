"""One error hierarchy for everything a user can get wrong.

``SimscenesError`` is the base of every error whose message is meant for the user (a bad
config value, a missing or corrupt file, a request the data cannot satisfy); the CLI catches
it in one place, prints the message and exits with code 2. Anything else is a bug and is
shown with its traceback. The subclasses that report bad values are also ``ValueError``s.
"""

from __future__ import annotations

import errno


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


class GateError(SimscenesError, ValueError):
    """A verb was about to write, link or remove outside what it owns (``io/gate.py``)."""


class FolderBusyError(SimscenesError, RuntimeError):
    """Another process is writing the same output folder (a dataset, a run): one writer at a time."""


_OS_ERRORS = {
    errno.ENOSPC: "no space left on the device of {path}: free space and run the same command again (what was "
    "complete is kept and resumed)",
    errno.EDQUOT: "disk quota exceeded writing {path}: free space and run the same command again",
    errno.EROFS: "{path} is on a read-only file system: choose a writable output folder",
    errno.EACCES: "permission denied: {path}: choose a folder you may write to, or fix its permissions",
    errno.EPERM: "operation not permitted on {path}: choose a folder you may write to",
    errno.ENOTDIR: "{path}: a part of this path is a file, not a folder",
    errno.EISDIR: "{path} is a folder where a file is needed",
    errno.EEXIST: "{path} exists and is not a folder where one is needed: choose another path",
    errno.ENAMETOOLONG: "{path}: the name is too long for the file system",
}


def os_error_message(err: OSError) -> str | None:
    """The one-line message for an I/O failure a user can act on (a full, read-only or forbidden
    disk, a path through a file), naming the path; None for any other ``OSError`` (a bug)."""
    msg = _OS_ERRORS.get(err.errno)
    if msg is None:
        return None
    path = err.filename if err.filename is not None else "a file"
    return msg.format(path=path) + (f" (also {err.filename2})" if err.filename2 else "")
