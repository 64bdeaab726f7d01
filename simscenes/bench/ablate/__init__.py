"""``simscenes ablate``: a resumable sweep of methods x settings x variants x seeds -> tables and
plots, in three parts: the plan (``plan.py``: configs, digests, cells, what is finished), the
runner (``runner.py``: one cell is data, fit, localize, judge; cells through the engine seam)
and the report (``report.py``: rows, Markdown, plots). ``Sweep`` puts them together.
"""

from __future__ import annotations

from simscenes.errors import SweepError

from . import report
from .config import Setting, SweepConfig, Variant, load_sweep
from .plan import Cell, Plan
from .runner import run_cells


class Sweep:
    """Plans sweep ``path`` in ``out`` at ``size`` (see ``Plan`` for the filters), runs its
    unfinished cells and reports."""

    def __init__(self, path, out, size=None, progress: bool = True, seeds=None, settings=None, variants=None,
                 regime=None, methods=None, train=None, data=None):  # fmt: skip
        self.plan = Plan(path, out, size, seeds, settings, variants, regime, methods, train, data)
        self.progress = progress

    def __getattr__(self, name):  # the plan's cells, configs, folders (cfg, out, cells, configs, run_dir, ...)
        return getattr(self.plan, name)

    def run(self, engine: str = "local", address: str | None = None, cell_cpus: int = 1) -> dict:
        """Run every unfinished selected cell on ``engine``, then write the report."""
        run_cells(self.plan, self.plan.selected(), engine, address, cell_cpus, self.progress)
        return self.report()

    def report(self) -> dict:
        return report.write(self.plan)


__all__ = ["Cell", "Plan", "Setting", "Sweep", "SweepConfig", "SweepError", "Variant", "load_sweep"]
