"""A run's results in memory (docs/simulation.md, "Outputs"): what :func:`~testbed.
experiment.simulate.simulate` returns, and what the plots, ``compare`` and the Monte-Carlo
script read.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from testbed.common.errors import InputError
from testbed.experiment.names import table_file
from testbed.experiment.scenario import Scenario


@dataclass
class RunResult:
    """One run: the truth table (one row per truth step), the measurements (one row per
    measurement, Eq. 5 columns), each filter's estimates (label → table, one row per
    measurement), the final circulation vectors (panel_id, truth and each filter's Γ in
    m²/s), the summary (the dict that is ``summary.json``) and, for a six-DOF run, the
    six-DOF sensor samples (one row per sample, :data:`~testbed.estimation.sixdof_sensors.
    CHANNELS`; empty otherwise) and the live envelope of each damage-size filter (label →
    table, one row per refresh, docs/envelope.md). Column names carry their SI
    unit (docs/simulation.md lists them). ``out_dir``: where the run's files went (None:
    nowhere)."""

    truth: pd.DataFrame
    measurements: pd.DataFrame
    estimates: dict[str, pd.DataFrame]
    circulation: pd.DataFrame
    summary: dict
    scenario: Scenario | None = None
    out_dir: Path | None = None
    sixdof_measurements: pd.DataFrame = field(default_factory=pd.DataFrame)
    envelopes: dict[str, pd.DataFrame] = field(default_factory=dict)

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
        six_path = run / table_file("sixdof_measurements")
        six = pd.read_csv(six_path) if six_path.is_file() else pd.DataFrame()
        live = (summary.get("envelope") or {}).get("filters", {})
        envs = {k: pd.read_csv(run / table_file(f"envelope/{k}")) for k in live
                if (run / table_file(f"envelope/{k}")).is_file()}  # fmt: skip
        return cls(truth, meas, est, circ, summary, None, run, six, envs)
