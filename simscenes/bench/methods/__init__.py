"""Relocalization methods, by name: each is a ``Method`` class registered as an entry point of
the group ``simscenes.methods`` (the built-ins in this package's pyproject.toml; a third-party
package registers its own the same way); a user's own method may also be a command stanza
(``command.py``), in a sweep's ``methods:`` list or in a YAML file of its own. ``resolve`` turns
what a sweep or ``--methods`` names into ``MethodSpec``s, which make the method of each cell.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path

from simscenes.config import parse_config, read_yaml
from simscenes.errors import SweepError

from .base import CellSpec, LabelSpec, Method
from .command import CommandMethod, CommandStanza

GROUP = "simscenes.methods"


def registered() -> dict[str, type[Method]]:
    """Every method registered in the ``simscenes.methods`` entry-point group, by name."""
    out = {}
    for ep in entry_points(group=GROUP):
        cls = ep.load()
        if not (isinstance(cls, type) and issubclass(cls, Method)) or cls.name != ep.name:
            raise SweepError(f"entry point {ep.name} = {ep.value} ({GROUP}) is not a Method named {ep.name!r}")
        out[ep.name] = cls
    return out


class _Registered(Mapping):
    """The registered methods by name, loaded on first use: a method's own module imports this
    package, so loading them at import would be circular."""

    @staticmethod
    @functools.cache
    def _all() -> dict[str, type[Method]]:
        return registered()

    def __getitem__(self, name: str) -> type[Method]:
        return self._all()[name]

    def __iter__(self):
        return iter(self._all())

    def __len__(self) -> int:
        return len(self._all())


METHODS: Mapping[str, type[Method]] = _Registered()


def default_methods() -> list[str]:
    """What a sweep without a ``methods:`` list runs: the registered methods marked ``default``."""
    return [n for n, cls in sorted(METHODS.items()) if cls.default]


@dataclass(frozen=True)
class MethodSpec:
    """A method as a sweep names it: a registered one (with options) or a command stanza."""

    name: str
    options: dict = field(default_factory=dict)
    stanza: CommandStanza | None = None

    @property
    def uses_labels(self) -> bool:
        return self.stanza.uses_labels if self.stanza else METHODS[self.name].uses_labels

    @property
    def uses_variants(self) -> bool:
        return False if self.stanza else METHODS[self.name].uses_variants

    @property
    def cls(self) -> type[Method]:
        return CommandMethod if self.stanza is not None else METHODS[self.name]

    def row_names(self, variant_estimators) -> list[str]:
        return self.cls.row_names(self.name, tuple(variant_estimators))

    def cell_folder(self, seed: int) -> str:
        return self.cls.cell_folder(self.name, seed)

    def make(self, train: dict, estimators, cpus: int = 1, where: str = "sweep") -> Method:
        """The method of one cell: ``train`` is the cell's training options (its ``LabelSpec``
        comes from them), ``estimators`` the variant's, ``where`` names them in errors."""
        labels = LabelSpec.of(train, where)
        if self.stanza is not None:
            return CommandMethod(self.stanza, labels.as_dict())
        return self.cls.from_cell(CellSpec(dict(self.options), labels, dict(train), tuple(estimators), cpus, where))


def _spec(entry, base: Path) -> MethodSpec:
    if isinstance(entry, str):
        if entry not in METHODS:
            raise SweepError(f"unknown method {entry!r}; registered methods are {sorted(METHODS)}")
        return MethodSpec(entry)
    if isinstance(entry, CommandStanza):
        if entry.name in METHODS:
            raise SweepError(f"a command method may not take a registered method's name ({entry.name!r})")
        return MethodSpec(entry.name, stanza=entry.resolved(base))
    if entry.name not in METHODS:
        raise SweepError(f"unknown method {entry.name!r}; registered methods are {sorted(METHODS)}")
    return MethodSpec(entry.name, dict(entry.options))


def resolve(entries: list, base: Path, wanted: list[str] | None = None) -> dict[str, MethodSpec]:
    """The methods a sweep runs: its own ``entries`` (paths relative to ``base``, the sweep file's
    folder), or those ``wanted`` names: registered methods, entries of the sweep, or YAML files holding one
    command stanza each."""
    known = {s.name: s for s in (_spec(e, base) for e in entries)}
    if not wanted:
        return known
    out = {}
    for w in wanted:
        if w in known:
            out[w] = known[w]
        elif w in METHODS:
            out[w] = MethodSpec(w)
        elif w.endswith((".yaml", ".yml")):
            path = Path(w)
            stanza = parse_config(CommandStanza, read_yaml(path), str(path))
            out[stanza.name] = _spec(stanza, path.resolve().parent)
        else:
            raise SweepError(
                f"unknown method {w!r}: not registered ({sorted(METHODS)}), not in the sweep, not a .yaml stanza"
            )
    return out


__all__ = ["METHODS", "CellSpec", "LabelSpec", "Method", "MethodSpec", "default_methods", "registered", "resolve"]
