"""The exporters by format name, one file each (``sevenscenes``, ``dsac``, ``colmap``, ``native``: the
simscenes layout itself, for datasets of other formats): a new
layout is a ``base.Writer`` subclass in a file of its own and one entry here (``EXPORT_FORMATS``,
the CLI's ``--format`` choices and command methods' ``layout:`` follow)."""

from __future__ import annotations

from .base import Writer
from .colmap import ColmapWriter
from .dsac import DsacWriter
from .native import NativeWriter
from .sevenscenes import SevenScenesWriter

WRITERS: dict[str, type[Writer]] = {w.format: w for w in (SevenScenesWriter, DsacWriter, ColmapWriter, NativeWriter)}
EXPORT_FORMATS = tuple(WRITERS)
