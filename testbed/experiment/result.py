"""A run's results in memory (docs/simulation.md, "Outputs"): what :func:`~testbed.
experiment.simulate.simulate` returns, and what the plots, ``compare`` and the Monte-Carlo
script read.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from testbed.common.errors import InputError
from testbed.experiment.scenario import Scenario


def safe_label(label: str) -> str:
    """A filter label as it appears in file and column names: characters other than
    letters, digits, - and _ become _."""
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in label)


def table_file(table: str) -> str:
    """The CSV file name of a run table: ``truth.csv``, ``measurements.csv``,
    ``estimates_<label>.csv`` for the table ``estimates/<label>``."""
    if table.startswith("estimates/"):
        return f"estimates_{safe_label(table[len('estimates/') :])}.csv"
    return table + ".csv"


@dataclass
class RunResult:
    """One run: the truth table (one row per truth step), the measurements (one row per
    measurement, Eq. 5 columns), each filter's estimates (label → table, one row per
    measurement), the final circulation vectors (panel_id, truth and each filter's Γ in
    m²/s) and the summary (the dict that is ``summary.json``). Column names carry their SI
    unit (docs/simulation.md lists them). ``out_dir``: where the run's files went (None:
    nowhere)."""

    truth: pd.DataFrame
    measurements: pd.DataFrame
    estimates: dict[str, pd.DataFrame]
    circulation: pd.DataFrame
    summary: dict
    scenario: Scenario | None = None
    out_dir: Path | None = None

    @property
    def status(self) -> str:
        return self.summary["status"]

    @classmethod
    def load(cls, run_dir: str | Path) -> RunResult:
        """A run read back from the files it wrote (``testbed run --out DIR``)."""
        run = Path(run_dir)
        try:
            summary = json.loads((run / "summary.json").read_text(encoding="utf-8"))
            truth = pd.read_csv(run / "truth.csv")
            meas = pd.read_csv(run / "measurements.csv")
            circ = pd.read_csv(run / "circulation_final.csv")
        except (OSError, ValueError) as exc:
            raise InputError(f"not a complete run directory: {exc}", run) from None
        # the summary lists the filters in run order; file names follow table_file
        est = {}
        for label in summary.get("filters", {}):
            path = run / table_file(f"estimates/{label}")
            if path.is_file():
                est[label] = pd.read_csv(path)
        return cls(truth, meas, est, circ, summary, None, run)
