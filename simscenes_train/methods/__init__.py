"""Relocalization methods, by name: each built-in is one file here and one entry in ``METHODS``;
a user's own method is a command stanza (``command.py``), in a sweep's ``methods:`` list or in a
YAML file of its own. ``resolve`` turns what a sweep or ``--methods`` names into ``MethodSpec``s,
which make the method of each sweep cell.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from simscenes.config import parse_config, read_yaml
from simscenes.errors import SweepError

from .base import Method
from .command import CommandMethod, CommandStanza
from .scr_paper import ScrPaper
from .sift_pnp import SiftPnp, SiftPnpOptions

METHODS: dict[str, type[Method]] = {ScrPaper.name: ScrPaper, SiftPnp.name: SiftPnp}


@dataclass(frozen=True)
class MethodSpec:
    """A method as a sweep names it: a built-in (with options) or a command stanza."""

    name: str
    options: dict = field(default_factory=dict)
    stanza: CommandStanza | None = None

    @property
    def uses_labels(self) -> bool:
        return self.stanza.uses_labels if self.stanza else METHODS[self.name].uses_labels

    @property
    def uses_variants(self) -> bool:
        return False if self.stanza else METHODS[self.name].uses_variants

    def make(self, tcfg, estimators, cpus: int = 1) -> Method:
        """The method of one cell: ``tcfg`` is the cell's training config (our network's, and the
        label spec of every method that learns from labels), ``estimators`` the variant's."""
        if self.stanza is not None:
            noise = tcfg.label_noise.model_dump(mode="json") if tcfg.label_noise.active else None
            labels = {"sparsity": tcfg.sparsity, "labels": tcfg.labels, "seed": tcfg.seed, "label_noise": noise}
            return CommandMethod(self.stanza, labels)
        if self.name == ScrPaper.name:
            return ScrPaper(tcfg, estimators, cpus)
        try:
            opts = SiftPnpOptions(**self.options)
        except TypeError as err:
            raise SweepError(f"method {self.name}: bad options {self.options}: {err}") from None
        return SiftPnp(opts, cpus)


def _spec(entry, base: Path) -> MethodSpec:
    if isinstance(entry, str):
        if entry not in METHODS:
            raise SweepError(f"unknown method {entry!r}; built-in methods are {sorted(METHODS)}")
        return MethodSpec(entry)
    if isinstance(entry, CommandStanza):
        if entry.name in METHODS:
            raise SweepError(f"a command method may not take a built-in method's name ({entry.name!r})")
        return MethodSpec(entry.name, stanza=entry.resolved(base))
    if entry.name not in METHODS:
        raise SweepError(f"unknown method {entry.name!r}; built-in methods are {sorted(METHODS)}")
    return MethodSpec(entry.name, dict(entry.options))


def resolve(entries: list, base: Path, wanted: list[str] | None = None) -> dict[str, MethodSpec]:
    """The methods a sweep runs: its own ``entries`` (paths relative to ``base``, the sweep file's
    folder), or those ``wanted`` names: built-ins, entries of the sweep, or YAML files holding one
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
                f"unknown method {w!r}: not built in ({sorted(METHODS)}), not in the sweep, not a .yaml stanza"
            )
    return out


__all__ = ["METHODS", "Method", "MethodSpec", "resolve"]
