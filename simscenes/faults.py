"""Fault injection for the integrity tests: real kills, hangs and full disks at chosen writes.

``SIMSCENES_FAULT=write:N:ACTION`` acts at the process's N-th atomic write, after the data is
in the temporary file and before it is renamed into place (the worst moment);
``write:N:ACTION:PATTERN`` counts only writes of files whose name matches the glob PATTERN
(``write:2:kill:checkpoint.pt``: the second checkpoint, whatever else is written). ACTION ``kill``
sends SIGKILL to the process, ``enospc`` raises ``OSError(ENOSPC)`` as a full disk would, and
``hang`` stops the process there for good (a run frozen mid-way, to be killed from outside).
With ``SIMSCENES_FAULT_ONCE=PATH`` the fault fires in the first process to reach it and never
again: that process creates ``PATH`` exclusively (on a shared file system, once per cluster),
so a worker that Ray restarts with the same environment does not die again. With
``SIMSCENES_FAULT_REACHED=PATH`` the process creates ``PATH`` as the fault fires, so a test can
wait for that moment (a hang reached) instead of guessing it from the files.
Unset in normal use: one environment look-up per written file.
"""

from __future__ import annotations

import errno
import fnmatch
import os
import signal
import time

_writes = 0


def _first(marker: str | None) -> bool:
    if not marker:
        return True
    try:
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        return True
    except FileExistsError:
        return False


def at_write(path) -> None:
    """Called by ``files.atomic_path`` between writing and renaming ``path``."""
    spec = os.environ.get("SIMSCENES_FAULT")
    if not spec:
        return
    kind, n, action, *pattern = spec.split(":", 3)
    if pattern and not fnmatch.fnmatch(os.path.basename(str(path)), pattern[0]):
        return
    global _writes
    _writes += 1
    if kind != "write" or _writes != int(n) or not _first(os.environ.get("SIMSCENES_FAULT_ONCE")):
        return
    reached = os.environ.get("SIMSCENES_FAULT_REACHED")
    if reached:
        os.close(os.open(reached, os.O_CREAT | os.O_WRONLY))
    if action == "kill":
        os.kill(os.getpid(), signal.SIGKILL)
    if action == "hang":
        while True:
            time.sleep(3600)
    raise OSError(errno.ENOSPC, "No space left on device (injected)", str(path))
