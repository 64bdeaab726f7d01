"""Fault injection for the integrity tests: real kills and full disks at chosen writes.

``SIMSCENES_FAULT=write:N:kill`` sends SIGKILL to the process at its N-th atomic write, after
the data is in the temporary file and before it is renamed into place (the worst moment);
``write:N:enospc`` raises ``OSError(ENOSPC)`` there instead, as a full disk would. Unset in
normal use: one environment look-up per written file.
"""

from __future__ import annotations

import errno
import os
import signal

_writes = 0


def at_write(path) -> None:
    """Called by ``files.atomic_path`` between writing and renaming ``path``."""
    spec = os.environ.get("SIMSCENES_FAULT")
    if not spec:
        return
    global _writes
    _writes += 1
    kind, n, action = spec.split(":")
    if kind == "write" and _writes == int(n):
        if action == "kill":
            os.kill(os.getpid(), signal.SIGKILL)
        raise OSError(errno.ENOSPC, "No space left on device (injected)", str(path))
