"""Content digests that identify datasets, runs and sweeps (resume keys, folder names)."""

from __future__ import annotations

import hashlib
import json


def digest(obj, length: int = 16) -> str:
    """First ``length`` hex digits of the sha256 of ``obj`` as sorted-key JSON (non-JSON
    values by ``str``)."""
    blob = json.dumps(obj, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:length]
