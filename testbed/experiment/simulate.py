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

import math
import signal
import sys
import threading
import time
import traceback
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from itertools import chain
from pathlib import Path

import numpy as np
import pandas as pd

from testbed.common.errors import DamageError, InputError, InputWarning, reissue_warnings
from testbed.common.jsonio import dumps
from testbed.common.limits import MAX_SEED, Limits, check
from testbed.damage.descriptions import ResolvedDamage
from testbed.estimation.interface import (
    ConsistencyMonitor,
    ConsistencySettings,
    DamageEstimate,
    EstimateReport,
    Estimator,
    InputFrame,
    StreamSample,
)
from testbed.estimation.prior import prior_rng, told_damage
from testbed.estimation.registry import EstimationContext, build_estimator, builtin_hook
from testbed.estimation.sensors import MEASUREMENT_NAMES, MEASUREMENT_UNITS, Sensors
from testbed.estimation.sixdof_sensors import SixDofSensors
from testbed.experiment.logs import ProgressSink, RunDirectory, RunSink
from testbed.experiment.metrics import Record
from testbed.experiment.names import safe_label
from testbed.experiment.performance import LiveEnvelope
from testbed.experiment.result import RunResult
from testbed.experiment.scenario import Scenario, load_scenario
from testbed.experiment.truth import Truth, make_truth
from testbed.flight.sixdof import TrimError
from testbed.vlm.lattice import Lattice

MEASUREMENT_COLUMNS = ["t"] + [
    f"{n}_{u}" for n, u in zip(MEASUREMENT_NAMES, MEASUREMENT_UNITS, strict=True)
]


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by SIGINT (Ctrl-C) or SIGTERM: everything was recorded and written up
    to the interruption; ``result`` holds it (status ``interrupted``), ``signal`` names the
    signal."""

    def __init__(self, result: RunResult):
        super().__init__("run interrupted")
        self.result = result
        self.signal = result.summary.get("signal") or "SIGINT"


class _StopOnSignal:
    """SIGINT and SIGTERM during a run (main thread only): the first one asks the loop to
    stop after the current step — never an exception inside a compiled kernel or JSBSim —
    and a second one interrupts at once (KeyboardInterrupt)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.received: str | None = None
        self._saved: dict = {}

    def _handler(self, signum: int, frame: object) -> None:
        if self.received is not None:
            raise KeyboardInterrupt
        self.received = signal.Signals(signum).name

    def __enter__(self) -> _StopOnSignal:
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._saved[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._saved.items():
            signal.signal(sig, handler)


def log_megabytes(scn: Scenario, dt: float, duration: float, truth_columns: int) -> float:
    """The run's tables, estimated (MiB; ~16 bytes a value in memory or on disk)."""
    n_meas = duration * scn.sensors.rate_hz
    est_cols = 30 * len(scn.filters)  # an estimate row has 24-25 columns; a margin
    values = (duration / dt) * truth_columns + n_meas * (10 + est_cols)
    return 16.0 * values / 2**20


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
    force: bool = False,
    limits: Limits | None = None,
) -> RunResult:
    """Fly a scenario (a :class:`Scenario`, a built-in name or a scenario file) with its
    estimators and return the results in memory.

    ``seed`` and ``duration`` (s) override the scenario's. ``out_dir``: also stream the logs
    there and write ``summary.json``, the final circulations and (``plots``) the PNG plots;
    None writes nothing; the folder is the run's (a re-run removes exactly the files the
    previous run listed; one holding other files is used only with ``force``).
    ``progress``: a progress bar on standard error (None: only on a terminal). ``sinks``:
    further sinks attached to the loop. ``limits``: size limits (default: from the
    environment, docs/limits.md).

    The summary's ``status`` says how the run ended: ``completed``; ``interrupted``
    (SIGINT or SIGTERM: everything recorded so far is kept and :class:`RunInterrupted` is
    raised carrying the result); ``lost_control`` or ``out_of_range`` (the truth left the
    model's validity; ``reason`` says where and when); ``no_trim`` (the initial condition
    has no trim; nothing flew).
    """
    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if seed is not None:
        if not 0 <= seed <= MAX_SEED:
            raise InputError(f"seed {seed}: expected a whole number 0..{MAX_SEED}")
        scn = scn.with_seed(seed)
    if duration is not None:
        if not duration > 0:
            raise InputError(f"duration {duration:g} s: expected a positive time")
        scn = replace(scn, duration=float(duration))
    lim = limits if limits is not None else Limits.from_env()
    wall0 = time.perf_counter()
    with _StopOnSignal() as stop:
        # the truth first: a scenario that does not fit its lattice fails before any file
        try:
            truth = make_truth(scn, lim)
        except TrimError as exc:  # the scenario asks for a condition that has no trim
            truth, no_trim = None, f"{scn.source}: {exc}" if scn.source else str(exc)
        else:
            duration_check(scn, truth, lim)
        sink_list = list(sinks or [])
        if out_dir is not None:
            sink_list.append(RunDirectory(Path(out_dir), plots=plots, force=force))
        try:
            if truth is None:
                result = _no_trim(scn, no_trim, wall0)
            else:
                n_steps = int(round(truth.duration / truth.dt))
                if progress or (progress is None and sys.stderr.isatty()):
                    sink_list.append(ProgressSink(n_steps, scn.name))
                result = _run(scn, truth, n_steps, sink_list, wall0, stop,
                              lim.max_estimator_s_per_s)  # fmt: skip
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


def duration_check(scn: Scenario, truth: Truth, lim: Limits) -> None:
    """Refuse a run that is not a positive time or is longer than the limits allow
    (simulated time, log volume); also labels that would share an estimates file."""
    if not (math.isfinite(truth.duration) and truth.duration > 0):
        raise InputError(f"duration {truth.duration} s: expected a positive time", scn.source)
    for f in scn.filters:
        if f.stream == "sixdof" and truth.sensor_config is None:
            raise InputError(f"formulation {f.formulation!r} needs the six-DOF truth and its "
                             "sensors (a [sixdof] table)", scn.source)  # fmt: skip
    if not (scn.damage_onset >= 0.0):  # NaN included; inf: never injected
        raise InputError(f"damage onset {scn.damage_onset} s: expected a time >= 0 or "
                         "infinity (never)", scn.source)  # fmt: skip
    if scn.damage is not None and truth.duration <= scn.damage_onset < math.inf:
        # (a --duration shorter than the onset may be meant: a warning, the run flies)
        at = ("damage", 0, "onset_s") if ("damage", 0) in scn.lines else ("damage", "onset_s")
        warnings.warn(InputWarning(f"onset_s = {scn.damage_onset:g} s is not before the run's "
                                   f"end ({truth.duration:g} s): nothing is damaged (onset_s = "
                                   '"never" says so)', scn.source, scn.line_of(*at)),
                      stacklevel=2)  # fmt: skip
    rates = [("[sensors] rate_hz", scn.sensors.rate_hz)]
    if truth.sensor_config is not None:
        rates.append(("[sixdof_sensors] rate_hz", truth.sensor_config.rate_hz))
    for what, rate in rates:
        steps = 1.0 / (rate * truth.dt)
        if not (steps >= 1.0 - 1e-9 and abs(steps - round(steps)) <= 1e-6):
            raise InputError(f"{what} = {rate:g}: the sample interval is not a whole number "
                             f"of the truth's {truth.dt:g} s steps", scn.source)  # fmt: skip
    names = [safe_label(f.label) for f in scn.filters]
    if len(set(names)) != len(names):
        raise InputError(f"filter labels {[f.label for f in scn.filters]} would share an "
                         "estimates file: give each filter its own label", scn.source)  # fmt: skip
    check(truth.duration, lim.max_duration_s, f"a run of {truth.duration:g} s",
          "max_duration_s", "s", scn.source)  # fmt: skip
    mb = log_megabytes(scn, truth.dt, truth.duration, len(truth.columns))
    check(mb, lim.max_log_mb, f"the run's logs would take about {mb:.0f} MiB "
          f"({truth.duration:g} s at {1 / truth.dt:g} Hz)", "max_log_mb", "MiB",
          scn.source)  # fmt: skip


def _no_trim(scn: Scenario, reason: str, wall0: float) -> RunResult:
    """The result of a run whose initial condition has no trim: nothing flew."""
    empty = pd.DataFrame()
    summary = {
        "scenario": scn.name, "description": scn.description, "source": scn.source,
        "seed": scn.seed, "truth": "jsbsim", "status": "no_trim", "reason": reason,
        "interrupted": False, "signal": None, "t_end_s": 0.0, "filters": {},
        "wall_s": time.perf_counter() - wall0,
    }  # fmt: skip
    return RunResult(empty, empty, {}, empty, summary, scn)


@dataclass
class _Loop:
    """What the run loop reads and fills, made before its first step (:func:`_set_up`):
    the sample intervals in truth steps (``k_meas`` the point-mass sensors', ``k6`` the
    six-DOF sensors', 0 without them; ``k_flush`` the sinks' flush), the sensors, the
    tables and their row writers, the sinks that step and flush, the metrics ``record``,
    the streams' rates (Hz) and intervals (s), the estimators (also by stream), the ones
    running (by label), the live envelope (or None) and its tables' writers (by label)."""

    k_meas: int
    k6: int
    k_flush: int
    sensors: Sensors
    sensors6: SixDofSensors | None
    tables: _Tables
    steppers: list[RunSink]
    flushers: list[RunSink]
    write_truth: Callable[[list], None]
    write_measurement: Callable[[list], None]
    write_six: Callable[[list], None] | None
    record: Record
    rates: dict[str, float]
    intervals: dict[str, float]
    estimators: list[Estimator]
    by_stream: dict[str, list[Estimator]]
    runs: dict[str, _Running] = field(default_factory=dict)
    live: LiveEnvelope | None = None
    write_envelope: dict[str, Callable[[list], None]] = field(default_factory=dict)


def _set_up(scn: Scenario, truth: Truth, sinks: list[RunSink]) -> _Loop:
    """The loop's :class:`_Loop`: the sensors seeded from the scenario, the truth's and
    the measurements' tables opened (and the six-DOF measurements' with the six-DOF
    truth), the estimators built and the live envelope set up."""
    k_meas = int(round(1.0 / (scn.sensors.rate_hz * truth.dt)))
    interval = k_meas * truth.dt
    sensors = Sensors(scn.sensors, scn.seed)
    tables = _Tables(sinks)
    steppers = _overrides(sinks, "step")
    flushers = _overrides(sinks, "flush")
    write_truth = tables.open("truth", truth.columns)
    write_measurement = tables.open("measurements", MEASUREMENT_COLUMNS)
    record = Record(scn, truth)
    # the six-DOF sensor suite (six-DOF truth only), at its own rate
    six_cfg = truth.sensor_config
    k6, sensors6, write_six = 0, None, None
    if six_cfg is not None:
        k6 = int(round(1.0 / (six_cfg.rate_hz * truth.dt)))
        sensors6 = SixDofSensors(six_cfg, scn.seed)
        write_six = tables.open("sixdof_measurements", six_cfg.columns)
    rates = {"pointmass": scn.sensors.rate_hz, "sixdof": six_cfg.rate_hz if six_cfg else 0.0}
    intervals = {"pointmass": interval, "sixdof": k6 * truth.dt}
    estimators = build_estimators(scn, truth)
    by_stream = {name: [e for e in estimators if e.stream == name] for name in rates}
    return _Loop(k_meas, k6, max(k_meas, k6), sensors, sensors6, tables, steppers, flushers,
                 write_truth, write_measurement, write_six, record, rates, intervals,
                 estimators, by_stream, live=_live_envelope(scn, truth))  # fmt: skip


def _fly(
    loop: _Loop, truth: Truth, n_steps: int, stop: _StopOnSignal, budget: float
) -> tuple[str, str | None, float]:
    """Step the truth over ``n_steps`` steps (module docstring), recording each step's
    rows; returns the status (``completed``, ``interrupted``, or the truth's reason to end
    when it leaves its model's validity), the reason (None when completed) and the time of
    the last truth row recorded (s)."""
    # the loop's set-up as locals: the loop body reads them as the single function did
    k_meas, k6, k_flush = loop.k_meas, loop.k6, loop.k_flush
    sensors, sensors6, tables, record = loop.sensors, loop.sensors6, loop.tables, loop.record
    steppers, flushers = loop.steppers, loop.flushers
    write_truth, write_measurement = loop.write_truth, loop.write_measurement
    write_six, rates, intervals = loop.write_six, loop.rates, loop.intervals
    by_stream, runs, live = loop.by_stream, loop.runs, loop.live
    write_envelope = loop.write_envelope
    status, reason = "completed", None
    u_held = None
    i = 0
    t_last = 0.0  # time of the last truth row recorded
    try:
        for i in range(n_steps + 1):
            t = i * truth.dt
            sample = truth.sample(t)
            if sample.row is not None:
                write_truth(sample.row)
                t_last = t
            if sample.outside is not None:
                status, reason = sample.outside
                break
            frame = None
            if i % k_meas == 0:
                z = sensors.measure(sample.x, sample.rates)
                write_measurement([t, *z])
                u, controls = truth.filter_inputs(t, sample)
                frame = InputFrame(t, u, truth.known_inputs(u_held), controls)
                u_held = u
                _step_stream(by_stream["pointmass"], runs, record, tables, "pointmass", t, z,
                             intervals, rates, frame, sample, budget)  # fmt: skip
            if k6 and i % k6 == 0:
                z6 = sensors6.measure(truth.sixdof_outputs())
                write_six([t, *z6])
                if by_stream["sixdof"]:
                    if frame is None:
                        u, controls = truth.filter_inputs(t, sample)
                        frame = InputFrame(t, u, truth.known_inputs(u_held), controls)
                    _step_stream(by_stream["sixdof"], runs, record, tables, "sixdof", t, z6,
                                 intervals, rates, frame, sample, budget)  # fmt: skip
            if live is not None and i % k_meas == 0 and live.due(t):
                _refresh_envelope(live, t, [r.estimator for r in runs.values()
                                            if r.failure is None], truth, tables,
                                  write_envelope)  # fmt: skip
            if i % k_flush == 0:  # durable at the slower measurement rate (docs/limits.md)
                for s in flushers:
                    s.flush()
            if stop.received is not None:  # after the step's rows: t_end is the last row's
                status, reason = "interrupted", f"{stop.received} at t = {t:.2f} s"
                break
            if i == n_steps:
                break
            truth.advance(t, sample)
            for s in steppers:
                s.step()
    except KeyboardInterrupt:
        status = "interrupted"
        reason = f"{stop.received or 'SIGINT'} at t = {t_last:.2f} s"
    return status, reason, t_last


def _result(scn: Scenario, truth: Truth, loop: _Loop, status: str, reason: str | None,
            t_end: float, stop: _StopOnSignal, wall0: float) -> RunResult:  # fmt: skip
    """The run's result once the loop has ended at ``t_end`` (s) with ``status`` and
    ``reason``: the summary (the metrics of the estimators that ran, the truth's, the live
    envelope's errors, the wall time since ``wall0`` and the real-time factor) and the
    tables as frames; the final circulations of the estimators that did not fail."""
    tables, live = loop.tables, loop.live
    ran = [loop.runs[e.label] for e in loop.estimators if e.label in loop.runs]
    logged = [r for r in ran if r.write is not None]
    summary = loop.record.summary(ran, status, t_end)
    summary["reason"] = reason
    summary["signal"] = stop.received if status == "interrupted" else None
    truth_table = tables.frame("truth")
    summary.update(truth.summary(truth_table))
    if live is not None:
        onset = scn.damage_onset
        # the errors count from convergence + 5 s; an identifier's from the onset + 5 s
        tc = {k: (onset if "identified" in summary["filters"].get(k, {}) else None
                  if (v := summary["filters"].get(k, {}).get("t_converge_s")) is None
                  else onset + v) for k in live.tracks}  # fmt: skip
        summary["envelope"] = live.summary(tc)
    summary["wall_s"] = time.perf_counter() - wall0
    summary["real_time_factor"] = t_end / summary["wall_s"] if summary["wall_s"] > 0 else None
    return RunResult(
        truth=truth_table,
        measurements=tables.frame("measurements"),
        estimates={r.label: tables.frame(f"estimates/{r.label}") for r in logged},
        circulation=_final_circulation(
            truth, [r.estimator for r in ran if r.failure is None], t_end
        ),  # fmt: skip
        summary=summary,
        scenario=scn,
        sixdof_measurements=(
            tables.frame("sixdof_measurements") if loop.sensors6 is not None else pd.DataFrame()
        ),
        envelopes={k: tables.frame(f"envelope/{k}") for k in loop.write_envelope},
    )


def _run(
    scn: Scenario,
    truth: Truth,
    n_steps: int,
    sinks: list[RunSink],
    wall0: float,
    stop: _StopOnSignal,
    budget: float = math.inf,
) -> RunResult:
    """The loop itself (module docstring): its set-up (:func:`_set_up`), its steps
    (:func:`_fly`) and its result with the summary (:func:`_result`). ``budget``: an
    estimator's wall time per simulated second beyond which it is stopped."""
    loop = _set_up(scn, truth, sinks)
    status, reason, t_end = _fly(loop, truth, n_steps, stop, budget)
    return _result(scn, truth, loop, status, reason, t_end, stop, wall0)


def told_for(scn: Scenario, i: int, truth: ResolvedDamage | None,
             lattice: Lattice) -> ResolvedDamage | None:  # fmt: skip
    """The damage the scenario's filter ``i`` is told, on ``lattice`` (``truth``: the
    truth's damage there; the approximate report drawn from the run's seed, docs/prior.md);
    InputError at the prior's line if it does not fit."""
    spec = scn.filters[i]
    prior = spec.prior or scn.prior
    key = 0 if spec.prior is None else i + 1
    try:
        return told_damage(prior, truth, lattice, prior_rng(scn.seed, key))
    except DamageError as exc:
        where = ("prior", "damage") if spec.prior is None else ("filter", i, "prior")
        what = "the prior's damage"
        if prior.mode == "approximate":  # drawn, not written: say from what
            what = ("the prior's approximate report, drawn with station_sigma_m = "
                    f"{prior.station_sigma_m:g}")  # fmt: skip
        raise InputError(f"filter {spec.label!r}: {what}: {exc.reason}", scn.source,
                         scn.line_of(*where)) from None  # fmt: skip


def check_given_priors(scn: Scenario, lattice: Lattice) -> None:
    """InputError (:func:`told_for`) if a prior of mode "given" tells a damage that does not
    fit ``lattice`` — what a campaign checks of each case before anything runs."""
    for i, spec in enumerate(scn.filters):
        if (spec.prior or scn.prior).mode == "given":
            told_for(scn, i, None, lattice)


def build_estimators(scn: Scenario, truth: Truth) -> list[Estimator]:
    """The run's estimators, one per [[filter]], each told the damage its prior says
    (docs/prior.md): the scenario's [prior] is drawn once for all that share it, a
    [[filter]]'s own prior for it alone. InputError if a told damage does not fit the
    filters' lattice or a damage size θ₀ lies outside its growth ordering."""
    lattice = truth.aero.system.lattice
    cache: dict[int, ResolvedDamage | None] = {}
    out = []
    for i, spec in enumerate(scn.filters):
        key = 0 if spec.prior is None else i + 1
        if key not in cache:
            cache[key] = told_for(scn, i, truth.aero.damage, lattice)
        told = cache[key]
        top = told.ordering.size if told is not None else 0
        if spec.sized and told is not None and not 0.0 <= spec.theta0 <= top:
            raise InputError(f"filter {spec.label!r}: theta0 = {spec.theta0:g} outside the "
                             f"damage's growth ordering, 0..{top} panels", scn.source,
                             scn.line_of("filter", i, "theta0"))  # fmt: skip
        six = truth.sixdof_model
        ctx = EstimationContext(
            replace(truth.filter_model, damage=told),
            None if six is None else replace(six, damage=told),
            scn.sensors.R,
            spec.prior or scn.prior,
            1.0 / scn.sensors.rate_hz,
        )
        out.append(_built(scn, i, ctx))
    return out


def _built(scn: Scenario, i: int, ctx: EstimationContext) -> Estimator:
    """Filter ``i`` built (:func:`build_estimator`); its InputError, and any InputWarning
    its construction gives, at the line of its [[filter]] table."""
    where = scn.source, scn.line_of("filter", i)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InputWarning)
        try:
            est = build_estimator(scn.filters[i], ctx)
        except InputError as exc:
            raise InputError(exc.reason, *where) from None
    # re-issued outside the recording, an InputWarning at the table's line
    reissue_warnings(caught, lambda w: InputWarning(str(w), *where))
    return est


# the largest magnitude a report's θ, NIS or loads may have: the scores square and sum
# them over up to 10⁶ samples, which stays finite below (1e150)² · 1e6 = 1e306 (beyond
# it a finite report scored as an overflow warning and a null figure)
MAX_REPORTED = 1e150


class EstimatorFault(ValueError):
    """An estimator's return that breaks the interface (docs/estimator-interface.md)."""


def check_report(report: object, t: float) -> EstimateReport:
    """The report, checked (EstimatorFault): an :class:`EstimateReport` of this sample's
    time, a finite θ (or None), a NIS ≥ 0 (NaN: no update), loads (6,) finite, a damage
    estimate of finite size — unless it says it diverged (a diverged filter's state may be
    NaN: it is reported ``diverged``, not failed)."""
    if not isinstance(report, EstimateReport):
        raise EstimatorFault(f"step() returned {type(report).__name__}, expected an "
                             "EstimateReport")  # fmt: skip
    if not (_real(report.t) and abs(report.t - t) <= 1e-9 * max(1.0, t)):
        raise EstimatorFault(f"report time {report.t!r}, expected the sample's {t:g} s")
    for flag in ("diverged", "changed", "detected"):  # (a text "no" would read as true)
        if not isinstance(getattr(report, flag), bool | np.bool_):
            raise EstimatorFault(f"{flag} = {getattr(report, flag)!r}: expected True or False")
    if not (isinstance(report.n_innovation, int | np.integer)
            and not isinstance(report.n_innovation, bool | np.bool_)
            and report.n_innovation >= 0):  # fmt: skip
        raise EstimatorFault(f"n_innovation = {report.n_innovation!r}: expected a whole "
                             "number >= 0")  # fmt: skip
    # numpy's scalars as Python's (what the logs, the summary and the rows write); a copy
    # only when one is numpy's — the built-ins report Python's, every step
    if not (type(report.diverged) is type(report.changed) is type(report.detected) is bool
            and type(report.n_innovation) is int):  # fmt: skip
        report = replace(report, diverged=bool(report.diverged), changed=bool(report.changed),
                         detected=bool(report.detected),
                         n_innovation=int(report.n_innovation))  # fmt: skip
    if report.diverged:  # what it says of itself is its summary's; NaN may follow
        return report
    if not _finite_or_none(report.theta):
        raise EstimatorFault(f"theta = {report.theta!r}: expected a finite number (within "
                             f"±{MAX_REPORTED:g}) or None")  # fmt: skip
    nis = float(report.nis) if _real(report.nis) else None  # (numpy's float32 as Python's)
    if nis is None or not (math.isnan(nis) or 0 <= nis <= MAX_REPORTED):
        raise EstimatorFault(f"nis = {report.nis!r}: expected a number 0..{MAX_REPORTED:g} "
                             "(NaN: no update)")  # fmt: skip
    if report.loads is not None:
        loads = np.asarray(report.loads)
        if loads.dtype.kind not in "fiu":  # (text or objects: isfinite cannot judge them)
            raise EstimatorFault(f"loads = {report.loads!r}: expected 6 finite numbers "
                                 "[X, Y, Z, l, m, n]")  # fmt: skip
        if loads.shape != (6,) or not np.isfinite(loads).all():
            raise EstimatorFault(f"loads of shape {loads.shape}: expected 6 finite values "
                                 "[X, Y, Z, l, m, n]" if loads.shape != (6,) else
                                 f"loads = {loads.tolist()}: not finite")  # fmt: skip
        if float(np.abs(loads).max()) > MAX_REPORTED:
            raise EstimatorFault(f"loads = {loads.tolist()}: beyond ±{MAX_REPORTED:g}")
    _check_slow_states(report.slow_states, report.slow_information)
    if report.damage is not None:
        _check_damage(report.damage)
    return report


def check_theta(est: Estimator) -> None:
    """A sized estimator's ``theta`` property, checked (EstimatorFault): a finite number or
    None — the live envelope reads it between steps, outside the run loop's guard."""
    theta = est.theta
    if not _finite_or_none(theta):
        raise EstimatorFault(
            f"its theta property is {theta!r}: expected a finite number (within "
            f"±{MAX_REPORTED:g}) or None (a sized estimator's θ: the live envelope flies it)"
        )


def _real(v: object) -> bool:
    return isinstance(v, int | float | np.floating | np.integer) and not isinstance(v, bool)


def _finite_or_none(v: object) -> bool:
    """Whether ``v`` is None or a finite real number within ±:data:`MAX_REPORTED` (what a
    θ may be)."""
    return v is None or (_real(v) and abs(float(v)) <= MAX_REPORTED)


def _check_damage(d: object) -> None:
    """A report's :class:`DamageEstimate`, checked (EstimatorFault): its kind and surface
    text (the surface None only for "none"), its side "left", "right" or None, a finite
    size, a finite station or None, a probability 0..1 or NaN — what the summary and the
    identification score read of it."""
    if not (isinstance(d, DamageEstimate) and isinstance(d.kind, str) and d.kind.strip()
            and _real(d.size_panels) and math.isfinite(d.size_panels)
            and d.size_panels >= 0):  # fmt: skip
        raise EstimatorFault(f"damage = {d!r}: expected a DamageEstimate of finite size >= 0")
    if not (isinstance(d.surface, str) or (d.surface is None and d.kind == "none")):
        raise EstimatorFault(f"damage surface = {d.surface!r}: expected the surface's name")
    if d.side not in ("left", "right", None):
        raise EstimatorFault(f"damage side = {d.side!r}: expected 'left', 'right' or None")
    if d.station_m is not None and not (_real(d.station_m) and math.isfinite(d.station_m)):
        raise EstimatorFault(f"damage station_m = {d.station_m!r}: expected a finite number "
                             "or None")  # fmt: skip
    p = d.probability
    if not (_real(p) and (math.isnan(p) or 0.0 <= p <= 1.0)):
        raise EstimatorFault(f"damage probability = {p!r}: expected 0..1 (NaN: none)")


def _check_start(info: object) -> None:
    """What ``start`` returned: a dict that the summary can hold (JSON: numbers, strings,
    lists, tables; EstimatorFault otherwise, before it could break the summary's writing
    at the run's end)."""
    if not isinstance(info, dict):
        raise EstimatorFault(f"start() returned {type(info).__name__}, expected a dict")
    try:
        dumps(info)
    except (TypeError, ValueError) as exc:
        raise EstimatorFault(f"start() returned a dict that is not JSON ({exc}): expected "
                             "numbers, strings, lists and tables") from None  # fmt: skip


def _check_slow_states(states: object, information: object) -> None:
    """The consistency test's drift inputs (EstimateReport): both or neither, (k,) and
    (k, k), finite (EstimatorFault)."""
    if states is None and information is None:
        return
    if states is None or information is None:
        raise EstimatorFault("slow_states and slow_information: give both or neither")
    s, c = np.asarray(states), np.asarray(information)
    if s.dtype.kind not in "fiu" or c.dtype.kind not in "fiu":  # (isfinite cannot judge text)
        raise EstimatorFault(f"slow_states of {s.dtype} and slow_information of {c.dtype}: "
                             "expected numbers")  # fmt: skip
    if s.ndim != 1 or s.size == 0 or c.shape != (s.size, s.size):
        raise EstimatorFault(f"slow_states of shape {s.shape} and slow_information of shape "
                             f"{c.shape}: expected (k,) and (k, k), k >= 1")  # fmt: skip
    if not (np.isfinite(s).all() and np.isfinite(c).all()):
        raise EstimatorFault("slow_states or slow_information not finite")


class _Running:
    """An estimator in the loop: its log writer, consistency monitor, set-up, wall time,
    the time of its first sample and its failure (None while it runs)."""

    def __init__(self, estimator: Estimator, info: dict, write: Callable[[list], None] | None,
                 monitor: ConsistencyMonitor | None, t0: float):  # fmt: skip
        self.estimator, self.info, self.write, self.monitor = estimator, info, write, monitor
        self.label = estimator.label
        self.wall = 0.0
        self.t0 = t0
        self.failure: dict | None = None

    def fail(self, t: float, exc: BaseException) -> None:
        """Mark it failed at t (s) with the exception's message and traceback."""
        self.failure = {
            "status": "failed", "failed_at_s": t,
            "error": f"{type(exc).__name__}: {exc}",
            "traceback": "".join(traceback.format_exception(exc)),
        }  # fmt: skip
        print(f"estimator {self.label!r} failed at t = {t:.2f} s: {self.failure['error']} "
              "(the run goes on without it)", file=sys.stderr)  # fmt: skip


def _step_stream(estimators: list[Estimator], runs: dict[str, _Running], record: Record,
                 tables: _Tables, stream: str, t: float, z: np.ndarray, intervals: dict,
                 rates: dict, frame: InputFrame, sample, budget: float) -> None:  # fmt: skip
    """One sample of a stream for the estimators that subscribe to it: the first starts
    them, each later one steps them; each one's report goes to its consistency monitor and
    its row to its log. Each call is guarded (docs/estimator-interface.md, "Your own
    estimator"): an estimator that raises, returns a malformed report or takes more than
    ``budget`` s of wall time per simulated second is marked failed and not stepped again;
    the truth and the others go on."""
    if not estimators:
        return
    values = z.copy()
    values.flags.writeable = False  # estimators may not change what the others see
    first = estimators[0].label not in runs
    sample_in = StreamSample(stream, t, values, 0.0 if first else intervals[stream])
    for est in estimators:
        run = runs.get(est.label)
        if run is not None and run.failure is not None:
            continue
        report = None
        try:
            if first:
                info = est.start(sample_in, frame)
                _check_start(info)
                if est.sized:
                    check_theta(est)
                write = tables.open(f"estimates/{est.label}", record.columns(est))
                n = record.innovation_size(est)
                monitor = ConsistencyMonitor(ConsistencySettings(), rates[stream], n) if n else None
                run = runs[est.label] = _Running(est, info, write, monitor, t)
            else:
                w0 = time.perf_counter()  # the steps' time (set-up is not counted)
                step = est.step(sample_in, frame)
                run.wall += time.perf_counter() - w0
                report = check_report(step, t)
                if est.sized and not report.diverged:
                    check_theta(est)  # what the live envelope flies, read outside this guard
            if t - run.t0 > 1.0 and run.wall > budget * (t - run.t0):
                raise EstimatorFault(f"too slow: {run.wall:.1f} s of wall time for "
                                     f"{t - run.t0:.1f} s simulated (the limit is {budget:g} "
                                     "s per simulated second, "
                                     "TESTBED_MAX_ESTIMATOR_S_PER_S)")  # fmt: skip
            if report is not None:
                if run.monitor is None and report.n_innovation > 0:  # told by its first report
                    run.monitor = ConsistencyMonitor(ConsistencySettings(), rates[stream],
                                                     report.n_innovation)  # fmt: skip
                if run.monitor is not None:
                    run.monitor.add(report)
            row = record.row(est, t, frame, sample, report)
        except (Exception, SystemExit) as exc:  # noqa: BLE001 — contained: the run goes on
            if run is None:
                run = runs[est.label] = _Running(est, {}, None, None, t)
            run.fail(t, exc)
            continue
        run.write(row)


def _live_envelope(scn: Scenario, truth: Truth) -> LiveEnvelope | None:
    """The run's live envelope (docs/envelope.md, "Live"): six-DOF truth with a damage,
    ``[envelope] live`` on and at least one damage-size filter (F2, F3)."""
    sized = [f for f in scn.filters if f.sized]
    identifiers = [f for f in scn.filters if f.identifies]
    if (scn.sixdof is None or not scn.envelope.live or truth.aero.damage is None
            or not (sized or identifiers)):  # fmt: skip
        return None
    live = LiveEnvelope(scn, truth.filter_aero, truth.aero.damage, truth.ac.aero,
                        truth.ac.keep_damaged, truth.speed0)  # fmt: skip
    for f in sized:
        # F3 interpolates between whole groups by default, F2 per panel (docs/damage.md)
        live.add_filter(f.label, f.grouped)
    for f in identifiers:  # F4: its identified configuration (docs/identification.md)
        live.add_identifier(f.label)
    return live


def _refresh_envelope(live: LiveEnvelope, t: float, everyone: list, truth: Truth,
                      tables: _Tables, writers: dict) -> None:  # fmt: skip
    """One live-envelope refresh, its rows recorded (tables ``envelope/<label>``)."""
    thetas = {}
    for f in everyone:
        if f.label not in live.tracks:
            continue
        configuration = builtin_hook(f, "configuration")  # F4's
        if configuration is not None:
            thetas[f.label] = configuration()
        elif f.theta is not None and math.isfinite(f.theta):
            # (a diverged filter's θ may be NaN: it has no estimate to fly, its track pauses)
            thetas[f.label] = float(f.theta)
    if not thetas:
        return
    rows = live.refresh(t, thetas, truth.aero.at(t) is truth.aero.damaged)
    for label, row in rows.items():
        if label not in writers:
            writers[label] = tables.open(f"envelope/{label}", LiveEnvelope.COLUMNS)
        writers[label](row)


def _final_circulation(truth: Truth, estimators: list[Estimator], t_end: float) -> pd.DataFrame:
    """Final circulation vectors (m²/s): the truth's (full VLM, damaged, on the filters'
    lattice) and each circulation estimator's (those with a ``circulation(u)``)."""
    speed, u = truth.final_condition(t_end)
    cols = {
        "panel_id": np.arange(1, truth.aero.system.n + 1),
        "truth_Gamma_m2ps": truth.aero.damaged.circulation(speed, float(u[0]), float(u[1])),
    }
    for f in estimators:
        circulation = builtin_hook(f, "circulation")  # (a plugin's attribute is its own)
        if circulation is not None:
            cols[f"{safe_label(f.label)}_Gamma_m2ps"] = circulation(u)
    return pd.DataFrame(cols)
