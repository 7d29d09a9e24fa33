"""The run loop (docs/simulation.md): truth step → sensors → filters → records, for either
truth (:mod:`testbed.experiment.truth`), returning a :class:`~testbed.experiment.result.
RunResult` in memory; files, plots and the progress bar are optional sinks
(:mod:`testbed.experiment.logs`).

Each filter is initialised from the first measurement, then propagated over each
measurement interval with the inputs the truth says the filters know (the point mass: the
scheduled inputs; the six-DOF truth: the inputs measured at the interval's start, held) and
updated with the measurement at its end.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import replace
from itertools import chain
from pathlib import Path

import numpy as np
import pandas as pd

from testbed.common.errors import InputError
from testbed.estimation.factory import build_filter
from testbed.estimation.filters import DamageEKF
from testbed.estimation.sensors import MEASUREMENT_NAMES, MEASUREMENT_UNITS, Sensors
from testbed.experiment.logs import CsvSink, PlotSink, ProgressSink, RunSink
from testbed.experiment.metrics import Record
from testbed.experiment.result import RunResult, safe_label
from testbed.experiment.scenario import Scenario, load_scenario
from testbed.experiment.truth import Truth, make_truth

MEASUREMENT_COLUMNS = ["t"] + [
    f"{n}_{u}" for n, u in zip(MEASUREMENT_NAMES, MEASUREMENT_UNITS, strict=True)
]


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by Ctrl-C (SIGINT): everything was recorded and written up to the
    interruption; ``result`` holds it (status ``interrupted``)."""

    def __init__(self, result: RunResult):
        super().__init__("run interrupted")
        self.result = result


def _overrides(sinks: list[RunSink], method: str) -> list[RunSink]:
    """The sinks that do something in ``method`` (the loop calls only those per step)."""
    return [s for s in sinks if getattr(type(s), method) is not getattr(RunSink, method)]


class _Tables:
    """The run's tables in memory, each row also handed to the sinks as it is made (rows
    are appended as they come, the cheapest per step, and converted once at the end)."""

    def __init__(self, sinks: list[RunSink]):
        self.sinks = sinks
        self.columns: dict[str, list[str]] = {}
        self.rows: dict[str, list] = {}

    def open(self, table: str, columns: list[str]) -> Callable[[list], None]:
        """Start a table; returns the function that records one of its rows."""
        self.columns[table] = list(columns)
        rows = self.rows[table] = []
        writers = [w for s in self.sinks if (w := s.open(table, columns)) is not None]
        if not writers:
            return rows.append

        def write(row: list) -> None:
            rows.append(row)
            for w in writers:
                w(row)

        return write

    def frame(self, table: str) -> pd.DataFrame:
        cols, rows = self.columns[table], self.rows[table]
        flat = np.fromiter(chain.from_iterable(rows), float, count=len(rows) * len(cols))
        return pd.DataFrame(flat.reshape(len(rows), len(cols)), columns=cols)


def simulate(
    scenario: Scenario | str | Path,
    *,
    seed: int | None = None,
    duration: float | None = None,
    out_dir: str | Path | None = None,
    progress: bool | None = False,
    plots: bool = True,
    sinks: list[RunSink] | None = None,
) -> RunResult:
    """Fly a scenario (a :class:`Scenario`, a built-in name or a scenario file) with its
    estimators and return the results in memory.

    ``seed`` and ``duration`` (s) override the scenario's. ``out_dir``: also stream the logs
    there and write ``summary.json``, the final circulations and (``plots``) the PNG plots;
    None writes nothing. ``progress``: a progress bar on standard error (None: only on a
    terminal). ``sinks``: further sinks attached to the loop. Ctrl-C ends the run with
    everything recorded so far and raises :class:`RunInterrupted` carrying the result.
    """
    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if seed is not None:
        if seed < 0:
            raise InputError(f"seed {seed}: expected a whole number >= 0")
        scn = scn.with_seed(seed)
    if duration is not None:
        if not duration > 0:
            raise InputError(f"duration {duration:g} s: expected a positive time")
        scn = replace(scn, duration=float(duration))
    wall0 = time.perf_counter()
    truth = make_truth(scn)
    n_steps = int(round(truth.duration / truth.dt))
    sink_list = list(sinks or [])
    if out_dir is not None:
        sink_list.append(CsvSink(Path(out_dir)))
        if plots:
            sink_list.append(PlotSink(Path(out_dir)))
    if progress or (progress is None and sys.stderr.isatty()):
        sink_list.append(ProgressSink(n_steps, scn.name))
    try:
        result = _run(scn, truth, n_steps, sink_list, wall0)
    except BaseException:
        for s in sink_list:
            s.close(None)
        raise
    result.out_dir = None if out_dir is None else Path(out_dir)
    for s in sink_list:
        s.close(result)
    if result.status == "interrupted":
        raise RunInterrupted(result)
    return result


def _run(scn: Scenario, truth: Truth, n_steps: int, sinks: list[RunSink], wall0: float):
    """The loop itself (module docstring); returns the result with its summary."""
    k_meas = int(round(1.0 / (scn.sensors.rate_hz * truth.dt)))
    interval = k_meas * truth.dt
    sensors = Sensors(scn.sensors, scn.seed)
    tables = _Tables(sinks)
    steppers = _overrides(sinks, "step")
    write_truth = tables.open("truth", truth.columns)
    write_measurement = tables.open("measurements", MEASUREMENT_COLUMNS)
    write_estimate: dict[str, Callable[[list], None]] = {}
    record = Record(scn, truth)
    filters: list[DamageEKF] = []
    infos: dict[str, dict] = {}
    wall: dict[str, float] = {}
    status = "completed"
    u_held = None
    i = 0
    try:
        for i in range(n_steps + 1):
            t = i * truth.dt
            sample = truth.sample(t)
            write_truth(sample.row)
            if sample.outside is not None:
                status = sample.outside
                break
            if i % k_meas == 0:
                z = sensors.measure(sample.x, sample.rates)
                write_measurement([t, *z])
                u, controls = truth.filter_inputs(t, sample)
                if not filters and scn.filters:
                    for spec in scn.filters:
                        ekf, infos[spec.label] = build_filter(
                            spec, truth.filter_model, z, scn.sensors.R
                        )
                        filters.append(ekf)
                        wall[spec.label] = 0.0
                        write_estimate[spec.label] = tables.open(
                            f"estimates/{spec.label}", record.columns(ekf)
                        )
                else:
                    inputs = truth.known_inputs(u_held)
                    for ekf in filters:
                        w0 = time.perf_counter()
                        if controls is not None:
                            ekf.params.controls = controls
                        ekf.propagate(inputs, t - interval, interval)
                        ekf.update(z, u, t)
                        wall[ekf.name] += time.perf_counter() - w0
                u_held = u
                truth_now = (sample.x, sample.forces)
                for ekf in filters:
                    write_estimate[ekf.name](record.row(ekf, t, u, truth_now))
            if i == n_steps:
                break
            truth.advance(t, sample)
            for s in steppers:
                s.step()
    except KeyboardInterrupt:
        status = "interrupted"
    t_end = min(i * truth.dt, truth.duration)
    summary = record.summary(filters, infos, wall, status, t_end)
    summary.update(truth.summary(t_end))
    summary["wall_s"] = time.perf_counter() - wall0
    summary["real_time_factor"] = t_end / summary["wall_s"] if summary["wall_s"] > 0 else None
    return RunResult(
        truth=tables.frame("truth"),
        measurements=tables.frame("measurements"),
        estimates={f.name: tables.frame(f"estimates/{f.name}") for f in filters},
        circulation=_final_circulation(truth, filters, t_end),
        summary=summary,
        scenario=scn,
    )


def _final_circulation(truth: Truth, filters: list[DamageEKF], t_end: float) -> pd.DataFrame:
    """Final circulation vectors (m²/s): the truth's (full VLM, damaged, on the filters'
    lattice) and each filter's."""
    speed, u = truth.final_condition(t_end)
    cols = {
        "panel_id": np.arange(1, truth.aero.system.n + 1),
        "truth_Gamma_m2ps": truth.aero.damaged.circulation(speed, float(u[0]), float(u[1])),
    }
    for f in filters:
        cols[f"{safe_label(f.name)}_Gamma_m2ps"] = f.circulation(u)
    return pd.DataFrame(cols)
