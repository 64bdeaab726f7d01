"""The write gate: where a verb may create, write, link and remove.

Every folder a verb makes inside its output goes through ``folder`` (no link out, no name
leaving the output); a folder written whole goes through ``staging`` (a staging folder the verb
made itself, marked as its own, so an interrupted run's is removed and a user's is never
touched); killed writers' temporaries are removed by ``remove_stale_temporaries`` only in the
layout's own folders and only under the names ``files.atomic_path`` gives them; a file named by
``--out`` passes ``output_file`` (never inside a dataset the verb reads, never an existing file
without ``--overwrite``).
"""

from __future__ import annotations

import os
import re
import shutil
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from ..errors import GateError
from . import files

#: The file a staging folder holds from its creation: what says it is a verb's own.
STAGING_MARK = ".simscenes-staging"
#: A temporary of ``files.atomic_path``: ``.STEM.tmpPID[.EXT]``.
_TEMPORARY = re.compile(r"^\.(?P<stem>.+)\.tmp\d+(?P<ext>\.[^./]+)?$")


def _real(p: Path) -> Path:
    return Path(os.path.realpath(p))


def folder(root: str | Path, *parts: str) -> Path:
    """``root / parts...`` created as real folders inside ``root``: a part that is a link, a file,
    or a name that would leave ``root`` is a ``GateError`` (nothing is written through it)."""
    root = Path(root)
    path = root
    for part in parts:
        if not part or part in (".", "..") or "/" in part or "\0" in part:
            raise GateError(f"{root}: {part!r} is not a plain folder name; refused")
        path = path / part
        if path.is_symlink():
            raise GateError(f"{path} is a symbolic link (to {os.path.realpath(path)}); simscenes writes only into "
                            "folders it made: remove the link, then run the same command again")  # fmt: skip
        if path.exists() and not path.is_dir():
            raise GateError(f"{path} is a file where the layout has a folder; remove it, then run again")
        path.mkdir(exist_ok=True)
    return path


def check_inside(root: str | Path, path: str | Path) -> Path:
    """``path`` when its folder (links followed) is inside ``root`` and ``path`` itself is not a
    link; else ``GateError``: a file is never written through a link."""
    path = Path(path)
    top, parent = _real(Path(root)), _real(path.parent)
    if parent != top and not parent.is_relative_to(top):
        raise GateError(f"{path} leads outside {root} (to {parent}); refused")
    if path.is_symlink():
        raise GateError(f"{path} is a symbolic link; simscenes does not write through links: remove it, then run again")
    return path


def remove_stale_temporaries(folders: Iterable[str | Path], owned) -> int:
    """Delete killed writers' temporaries in ``folders`` (not below them): files named as
    ``files.atomic_path`` names them whose final name ``owned(name)`` says the layout has. A
    user's file of any other name stays. Returns how many."""
    n = 0
    for d in folders:
        d = Path(d)
        if not d.is_dir() or d.is_symlink():
            continue
        for p in d.iterdir():
            m = _TEMPORARY.match(p.name)
            if m and p.is_file() and not p.is_symlink() and owned(m["stem"] + (m["ext"] or "")):
                p.unlink()
                n += 1
    return n


@contextmanager
def staging(out: str | Path, what: str, replace: bool = False) -> Iterator[Path]:
    """A staging folder ``OUT.partial`` for a folder written whole, held by this process
    (``files.exclusive``) and renamed onto ``out`` when the block ends without error (``replace``:
    an existing ``out``, which the caller has checked is its own, is removed first, only then).
    It is this verb's own: it holds ``STAGING_MARK`` from its creation, so an interrupted run's is
    emptied and used again, while a ``OUT.partial`` that is a link, a file or a user's folder is a
    ``GateError``, untouched. Emptied (and gone with the lock) when the block raises."""
    out = Path(out)
    part = out.with_name(out.name + ".partial")
    if part.is_symlink() or (part.exists() and not part.is_dir()):
        raise GateError(f"{part} exists and is not a folder {what} made; remove it or choose another --out")
    with files.exclusive(part, what):
        mark = part / STAGING_MARK
        if any(part.iterdir()) and not (mark.is_file() and not mark.is_symlink()):
            raise GateError(f"{part} holds files {what} did not write; remove that folder or choose another --out")
        _empty(part)  # an interrupted run of this verb: start again
        mark.write_text(f"{what}\n")
        try:
            yield part
        except BaseException:
            _empty(part)
            mark.unlink(missing_ok=True)
            raise
        mark.unlink()
        if replace and out.exists():
            shutil.rmtree(out)
        part.rename(out)


def _empty(part: Path) -> None:
    for child in part.iterdir():
        if child.name == STAGING_MARK:
            continue
        if child.is_dir() and not child.is_symlink():
            shutil.rmtree(child)
        else:
            child.unlink()


def output_file(out: str | Path, reads: Iterable[str | Path] = (), overwrite: bool = False) -> Path:
    """``out``, a file a verb is about to write, checked: not inside (links followed) any folder
    of ``reads`` (the datasets and runs the verb reads), not a folder or special file, not an
    existing file unless ``overwrite``; its folder is created. ``GateError`` otherwise."""
    out = Path(out)
    real = _real(out.parent) / out.name
    for src in reads:
        top = _real(Path(src))
        if real == top or real.is_relative_to(top):
            raise GateError(f"--out {out} is inside {src}, which this command reads; write it elsewhere")
    if out.is_symlink() or (out.exists() and not out.is_file()):
        raise GateError(f"--out {out} exists and is not a plain file; choose a new file name")
    if out.exists() and not overwrite:
        raise GateError(f"--out {out} exists; pass --overwrite to replace it, or choose a new file name")
    if out.parent.exists() and not out.parent.is_dir():
        raise GateError(f"--out {out}: a part of this path is a file")
    out.parent.mkdir(parents=True, exist_ok=True)
    return out


def output_folder(out: str | Path, reads: Iterable[str | Path] = ()) -> Path:
    """``out``, a folder a verb writes into, checked: neither one of the folders of ``reads`` (the
    datasets the verb reads) nor inside one. ``GateError`` otherwise."""
    real = _real(Path(out))
    for src in reads:
        top = _real(Path(src))
        if real == top or real.is_relative_to(top):
            where = "is" if real == top else "is inside"
            raise GateError(f"--out {out} {where} {src}, which this command reads; choose a folder apart from it")
    return Path(out)
