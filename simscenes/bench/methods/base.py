"""What a relocalization method is, for ``ablate`` and ``evaluate``.

A method **fits** on a training view (``views.training_view``: the training split alone; labels
under the cell's sparsity, label policy and noise for methods that learn from labels, and the
training poses), writing what it needs into a run folder, and **localizes** queries
(``views.Query``: images and intrinsics only), writing poses files (``simscenes.bench.poses``). Every
method is judged by its poses alone (``judge.py``), so rows of different methods compare.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pydantic import ValidationError

from simscenes.errors import SweepError
from simscenes.io.labels import check_policy
from simscenes.io.noise import LabelNoise
from simscenes.io.sparsity import parse_sparsity

from .views import Query


@dataclass(frozen=True)
class LabelSpec:
    """The labels a sweep cell gives a method that learns from labels: GT sparsity spec, label
    policy, label noise (``simscenes.io.noise`` fields; None: exact) and the cell's seed."""

    sparsity: str = "dense"
    labels: str = "observed"
    label_noise: dict | None = None
    seed: int = 0

    def as_dict(self) -> dict:
        return {"sparsity": self.sparsity, "labels": self.labels, "seed": self.seed, "label_noise": self.label_noise}

    @classmethod
    def of(cls, options: dict, where: str = "sweep") -> LabelSpec:
        """The label spec in a cell's training options (the keys ``sparsity``, ``labels``,
        ``label_noise``, ``seed``; the rest is the method's), each checked."""
        try:
            sparsity, labels = str(options.get("sparsity", "dense")), str(options.get("labels", "observed"))
            parse_sparsity(sparsity)
            check_policy(labels)
            noise = LabelNoise.model_validate(options.get("label_noise") or {})
        except (ValueError, ValidationError) as err:
            if isinstance(err, ValidationError):
                e = err.errors()[0]
                first = f"label_noise.{'.'.join(map(str, e['loc']))}: {e['msg']}" if e["loc"] else e["msg"]
            else:
                first = str(err)
            raise SweepError(f"{where}: {first}") from None
        return cls(
            sparsity, labels, noise.model_dump(mode="json") if noise.active else None, int(options.get("seed", 0))
        )


@dataclass(frozen=True)
class CellSpec:
    """What a sweep knows of one cell when it makes the cell's method: the method's options from
    the sweep file, the cell's labels, the cell's training options (the sweep's ``train:`` under
    its size, setting, variant and regime: for a method that trains from such a file, which it
    parses itself), the variant's estimators, its CPUs, and where the options come from (for
    error messages)."""

    options: dict
    labels: LabelSpec
    train: dict
    estimators: tuple[str, ...]
    cpus: int = 1
    where: str = "sweep"


class Method:
    """Base of the methods. A built-in is one file and one entry point (``simscenes.methods`` in
    pyproject.toml); a third-party package registers its own the same way; command methods are
    made from a YAML stanza. A method describes itself: the class attributes below and
    ``from_cell``, ``row_names``, ``cell_folder``, ``wants_gpu``; no sweep code names one."""

    name = "?"
    #: a sweep without a ``methods:`` list runs it
    default = False
    #: sparsity, label policy and label noise apply to it (a method that uses no labels shows
    #: those axes as "not applicable" in reports, and its fits are shared across them)
    uses_labels = True
    #: a sweep's variants (training overrides, estimators) apply to it
    uses_variants = False
    #: the estimators a variant may name for it (rows of one fit's several pose solvers)
    estimator_choices: tuple[str, ...] = ()
    cpus, gpus = 1, 0  # what one cell of it holds on a Ray cluster
    #: the layout its commands read (``command`` methods): the runner exports the views in it;
    #: None: it reads the views themselves (in this process)
    layout: str | None = None

    @classmethod
    def from_cell(cls, cell: CellSpec) -> Method:
        """The method of one sweep cell (default: made from the sweep file's options alone)."""
        return cls(**cell.options)

    @classmethod
    def row_names(cls, name: str, variant_estimators: tuple[str, ...]) -> list[str]:
        """The estimator names the rows of method ``name`` carry (default: one, its name)."""
        return [name]

    @classmethod
    def cell_folder(cls, name: str, seed: int) -> str:
        """The folder of its cell of ``seed`` under ``cells/SETTING/VARIANT/``."""
        return f"seed{seed}-{name}"

    def wants_gpu(self, have_gpus: int) -> bool:
        """Whether its cells go to a GPU, given how many the engine has."""
        return bool(self.gpus)

    def identity(self) -> dict:
        """Everything that changes what ``fit`` computes (with the training data's digest and the
        seed, the key of its run folder)."""
        raise NotImplementedError

    def fit(self, train_view: Path, run: Path, seed: int) -> None:
        """Map the scene from the training view into ``run`` (resumable: a finished fit is kept)."""
        raise NotImplementedError

    def localize(self, queries: list[Query], run: Path, out: Path, data: Path | None = None) -> dict[str, Path]:
        """Poses of every query: ``{estimator: poses file}`` (one entry, the method's name, for a
        method with one estimator), written into ``out``. ``data``: the queries' folder in the
        method's ``layout`` (the query view itself when it has none)."""
        raise NotImplementedError
