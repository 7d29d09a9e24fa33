"""Campaigns: many seeded runs of resolved scenarios on Dask, resumable, one table of results
(docs/campaigns.md).

A campaign file (TOML, checked like a scenario file) names scenarios, seeds, ``[overrides]``,
a ``[grid]`` of values (their cartesian product) and ``[random]`` draws; every run is a fully
resolved scenario with a stable id — the hash of its resolved scenario, seed and filters —
so re-running a file into the same folder skips the runs already there, and a changed file
adds only its new runs. Runs execute on ``dask.distributed`` (a LocalCluster of one
single-threaded worker process per core by default — JSBSim and the compiled kernels are
not thread-safe — or an existing scheduler), each writing its row the moment it finishes
(``rows/<id>.json``), so a killed campaign loses at most the runs in flight;
``results.parquet`` gathers the rows.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import math
import numbers
import os
import re
import signal
import socket
import sys
import threading
import time
import warnings
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from testbed.common.errors import InputError, InputWarning, reissue_warnings
from testbed.common.jsonio import write_json
from testbed.common.limits import MAX_CAMPAIGN_SEED, MAX_SEED
from testbed.common.textfile import (
    check_folder_writable,
    check_own_names,
    check_writable,
    read_text,
)
from testbed.common.tomlsource import TomlSource

if TYPE_CHECKING:
    from testbed.experiment.scenario import Scenario

_TOP = {"scenario", "seeds", "filters", "overrides", "grid", "random", "report"}
_DISTRIBUTIONS = {"uniform", "choice", "normal"}
MAX_RUNS = 1_000_000
# distinct resolved scenarios (scenario × grid point × draw): each is read and its damage
# resolved on its lattice before anything runs (about 3 ms each)
MAX_CASES = 100_000
CONNECT_TIMEOUT_S = 10.0  # an existing scheduler that does not answer within this
GATHER_EVERY_S = 30.0  # results.parquet rewritten this often while a campaign runs


@dataclass(frozen=True)
class RunTask:
    """One run: its id, its case (the run without its seed), the scenario file, the dotted
    values set on it (overrides, grid, random), the seed and the filters kept (None: all)."""

    run_id: str
    case_id: str
    scenario: str
    scenario_file: str
    values: dict[str, Any]
    seed: int
    filters: tuple[str, ...] | None = None
    steady_after_s: float = 10.0  # the late window's start for the steady figures


@dataclass(frozen=True)
class Campaign:
    """A campaign file, resolved into its runs (:func:`load_campaign`)."""

    source: str
    tasks: tuple[RunTask, ...]
    varied: tuple[str, ...]  # the dotted keys that take more than one value
    within_s: float = 10.0  # the report's "within ±1 panel by T s"
    settings: dict[str, Any] = field(default_factory=dict)
    # the InputWarnings its scenarios gave as they were read (issued then): its runs' same
    # ones are not issued again (issue_run_warnings)
    warned: tuple[str, ...] = ()


def _hash(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


def run_key(case_id: str, seed: int) -> str:
    """A run's id: a hash of its case and its seed (its row's file name, ``rows/ID.json``)."""
    return _hash({"case": case_id, "seed": int(seed)})


def _draws(src: TomlSource, table: dict) -> list[dict[str, Any]]:
    """``[random]``: ``draws`` sets of values, each key from its distribution, reproducibly
    from the table's own ``seed``."""
    import numpy as np  # noqa: PLC0415

    src.check_keys(table, {"draws", "seed"} | {k for k in table if "." in k}, "random")
    n = src.get(table, "draws", int, "random")
    if not 1 <= n <= 100_000:
        raise src.fail(f"draws = {n}: expected 1..100000", "random", "draws")
    seed = src.get(table, "seed", int, "random", default=0)
    if not 0 <= seed < 2**63:
        raise src.fail(f"seed = {seed}: expected a whole number >= 0", "random", "seed")
    rng = np.random.default_rng(seed)
    keys = sorted(k for k in table if "." in k)
    if not keys:
        raise src.fail("[random] names no dotted scenario key to draw", "random")
    columns: dict[str, list[Any]] = {}
    for key in keys:
        spec = src.get(table, key, dict, "random")
        if len(spec) != 1 or next(iter(spec)) not in _DISTRIBUTIONS:
            raise src.fail(f"{key}: expected one of {{ uniform = [lo, hi] }}, {{ choice = "
                           f"[v1, v2, …] }}, {{ normal = [mean, sd] }}", "random", key)  # fmt: skip
        kind, args = next(iter(spec.items()))
        if not isinstance(args, list) or not args:
            raise src.fail(f"{key}: {kind} needs a list", "random", key)
        if kind == "choice":
            idx = rng.integers(0, len(args), n)
            columns[key] = [args[int(i)] for i in idx]
            continue
        nums = all(isinstance(a, int | float) and not isinstance(a, bool) for a in args)
        if len(args) != 2 or not nums or not all(math.isfinite(a) for a in args):
            raise src.fail(f"{key}: {kind} needs two finite numbers", "random", key)
        lo, hi = args
        if kind == "uniform":
            if not lo < hi:
                raise src.fail(f"{key}: uniform [{lo}, {hi}]: expected lo < hi", "random", key)
            columns[key] = [float(v) for v in rng.uniform(lo, hi, n)]
        else:
            if not hi > 0:
                raise src.fail(f"{key}: normal [{lo}, {hi}]: the sd must be > 0", "random", key)
            columns[key] = [float(v) for v in rng.normal(lo, hi, n)]
    return [{k: columns[k][i] for k in keys} for i in range(n)]


@dataclass(frozen=True)
class _CampaignFile:
    """A campaign file read and checked, its runs counted, no scenario read yet."""

    src: TomlSource
    names: list[str]
    seeds: list[int]
    filters: tuple[str, ...] | None
    overrides: dict[str, Any]
    grid: dict[str, list[Any]]
    draws: list[dict[str, Any]]
    within_s: float
    steady_after_s: float
    runs: int


def _check_quoted(src: TomlSource, table: str) -> None:
    """InputError for a bare dotted key in ``table`` (``[overrides]``, ``[grid]``,
    ``[random]``): TOML reads ``simulation.duration_s = 4`` as a table ``simulation`` of its
    own, which as an override would replace the scenario's whole [simulation] (its other keys
    gone, silently); the campaign's dotted keys are quoted, ``"simulation.duration_s" = 4``."""
    t = src.data.get(table)
    if not isinstance(t, dict):
        return  # (its own type error comes when it is read)
    for key, value in t.items():
        if not isinstance(value, dict) or (table, key) in src.lines:
            continue  # a value, an inline table or a [table.key] header: as written
        at = next((p for p in src.lines if p[:2] == (table, key) and len(p) > 2), None)
        if at is not None:
            dotted = ".".join(str(k) for k in at[1:])
            raise src.fail(f"{table}: {dotted} = … unquoted is TOML's dotted key, a table "
                           f"{key!r} of its own (it would replace the scenario's whole "
                           f"[{key}]): quote the scenario key, \"{dotted}\" = …", *at)  # fmt: skip


def _repeated(values: list[Any]) -> int | None:
    """The index of the first value of ``values`` equal to an earlier one (1 and 1.0 are
    one value, true and 1 are not), None if they all differ."""
    for i, v in enumerate(values):
        if any(v == w and isinstance(v, bool) == isinstance(w, bool) for w in values[:i]):
            return i
    return None


def count_campaign(path: str | Path) -> int:
    """The number of runs of a campaign file, read and checked as :func:`load_campaign`
    checks it but without reading its scenarios (InputError with file:line): what the
    caller needs to decide how to run it, without the scenario reader's import."""
    return _read_campaign_file(path).runs


def _read_campaign_file(path: str | Path) -> _CampaignFile:
    src = TomlSource.read(path)
    d = src.data
    src.check_keys(d, _TOP)
    scen = src.get(d, "scenario", (str, list))
    names = [scen] if isinstance(scen, str) else scen
    if not names or not all(isinstance(n, str) and n for n in names):
        raise src.fail("scenario: expected a name or path, or a list of them", "scenario")
    seeds_v = src.get(d, "seeds", (int, list))
    if isinstance(seeds_v, int):
        if not 1 <= seeds_v <= 100_000:
            raise src.fail(f"seeds = {seeds_v}: expected a count 1..100000", "seeds")
        seeds = list(range(1, seeds_v + 1))
    else:
        if not seeds_v or not all(type(s) is int and 0 <= s <= MAX_CAMPAIGN_SEED
                                  for s in seeds_v):  # fmt: skip
            raise src.fail("seeds: expected whole numbers 0..2^31-1", "seeds")
        if len(set(seeds_v)) != len(seeds_v):
            raise src.fail("seeds: a seed is listed twice", "seeds")
        seeds = list(seeds_v)
    filters = None
    if "filters" in d:
        fl = src.get(d, "filters", list)
        if not fl or not all(isinstance(f, str) for f in fl):
            raise src.fail("filters: expected a list of filter labels", "filters")
        twice = _repeated(fl)
        if twice is not None:
            raise src.fail(f"filters: {fl[twice]!r} is listed twice", "filters")
        filters = tuple(fl)
    overrides = src.get(d, "overrides", dict, default={})
    grid = src.get(d, "grid", dict, default={})
    for table in ("overrides", "grid", "random"):
        _check_quoted(src, table)
    for table, keys in (("overrides", overrides), ("grid", grid)):
        if "seed" in keys:  # a run's seed replaces the scenario's: the value would be ignored
            raise src.fail(f"{table} 'seed': each run's noise seed is one of the campaign's "
                           "seeds (it replaces the scenario's seed): give them in seeds",
                           table, "seed")  # fmt: skip
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise src.fail(f"grid {key!r}: expected a non-empty list of values", "grid", key)
        if key in overrides:
            raise src.fail(f"grid {key!r} is also in [overrides]", "grid", key)
        twice = _repeated(values)
        if twice is not None:  # the same runs twice (one id: run twice into one row)
            raise src.fail(f"grid {key!r}: the value {values[twice]!r} is listed twice (the "
                           "same runs twice, as a repeated seed would be)", "grid",
                           key)  # fmt: skip
    draws = _draws(src, src.get(d, "random", dict)) if "random" in d else [{}]
    for key in draws[0]:
        if key in grid or key in overrides:
            raise src.fail(f"random {key!r} is also in [grid] or [overrides]", "random", key)
    report = src.get(d, "report", dict, default={})
    src.check_keys(report, {"within_s", "steady_after_s"}, "report")
    within = src.get(report, "within_s", (int, float), "report", default=10.0)
    steady = src.get(report, "steady_after_s", (int, float), "report", default=10.0)
    for key, value, lo in (("within_s", within, "> 0"), ("steady_after_s", steady, ">= 0")):
        ok = not isinstance(value, bool) and math.isfinite(value)
        if not (ok and (value > 0 if key == "within_s" else value >= 0)):
            raise src.fail(f"{key} = {value}: expected a finite time {lo} (s)", "report", key)
    within, steady = float(within), float(steady)
    # counted before anything is built: a grid's product can be far beyond memory
    points = math.prod(len(v) for v in grid.values())
    total = len(names) * points * len(draws) * len(seeds)
    if total > MAX_RUNS:
        raise src.fail(f"{total:.4g} runs ({len(names)} scenario(s) × {points:.4g} grid "
                       f"point(s) × {len(draws)} draw(s) × {len(seeds)} seed(s)): more than "
                       f"the limit of {MAX_RUNS} runs",
                       "grid" if points > 1 else "seeds")  # fmt: skip
    cases = len(names) * points * len(draws)
    if cases > MAX_CASES:
        raise src.fail(f"{cases:.4g} distinct cases (scenario × grid point × draw): more "
                       f"than the limit of {MAX_CASES}, each resolved before anything "
                       "runs", "grid" if points > 1 else "random")  # fmt: skip
    return _CampaignFile(src, names, seeds, filters, overrides, grid, draws, within, steady,
                         total)  # fmt: skip


def load_campaign(path: str | Path) -> Campaign:
    """Read and check a campaign file and resolve its runs (InputError with file:line).
    Every distinct resolved scenario is read once here, so a bad override fails before
    anything runs, naming the campaign key (the scenario reader's import and the
    resolution are most of this function's time: :func:`load_campaign_forked` does it in
    a process that has imported them)."""
    from testbed.experiment.scenario import scenario_path  # noqa: PLC0415 (heavy)

    cf = _read_campaign_file(path)
    src, names, seeds, filters, overrides, grid, draws = (
        cf.src, cf.names, cf.seeds, cf.filters, cf.overrides, cf.grid, cf.draws)  # fmt: skip
    within, steady = cf.within_s, cf.steady_after_s
    base = Path(path).parent
    files: list[Path] = []
    for n in names:
        cand = base / n
        try:
            # beside the campaign file first (a folder there is reported as one)
            file = cand if cand.is_file() else scenario_path(cand if cand.is_dir() else n)
        except InputError as exc:
            raise src.fail(exc.reason, "scenario") from None
        twin = next((names[k] for k, f in enumerate(files) if f.resolve() == file.resolve()), None)
        if twin is not None:  # the same runs twice, as a repeated seed would be
            raise src.fail(f"scenario: {n!r} is listed twice ({twin!r} is the same file, "
                           f"{file})", "scenario")  # fmt: skip
        files.append(file)
    grid_keys = list(grid)
    combos = [dict(zip(grid_keys, v, strict=True)) for v in itertools.product(*grid.values())]
    tasks = []
    checked: dict[str, Any] = {}
    warned: list[str] = []
    drawn: Counter[tuple[str, str]] = Counter()  # how often each case was drawn so far
    for file, combo, draw in itertools.product(files, combos, draws):
        values = {**overrides, **combo, **draw}
        case_key = (str(file), json.dumps(values, sort_keys=True, default=str))
        drawn[case_key] += 1
        if case_key not in checked:
            try:
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always", InputWarning)
                    scn = resolve_case(file, values)
            except InputError as exc:
                raise _attributed(src, file, values, grid, overrides, exc) from None
            # issued here, each once, and remembered: a run's are not issued again
            reissue_warnings(caught, lambda w: _first_time(w, warned))
            labels = [f.label for f in scn.filters]
            if filters is not None:
                unknown = [f for f in filters if f not in labels]
                if unknown:
                    raise src.fail(f"filters: {unknown} not among {file.name}'s filters "
                                   f"{labels}", "filters")  # fmt: skip
            checked[case_key] = TomlSource.read(file).data
        resolved = checked[case_key]
        name = Path(file).stem
        identity = {"scenario": resolved, "values": values, "filters": filters,
                    "steady_after_s": steady}  # fmt: skip
        if drawn[case_key] > 1:  # a [random] draw repeating an earlier one: its own runs
            identity["repeat"] = drawn[case_key] - 1
        case_id = _hash(identity)
        for seed in seeds:
            run_id = run_key(case_id, seed)
            tasks.append(RunTask(run_id, case_id, name, str(file), values, seed, filters,
                                 steady))  # fmt: skip
    varied = [k for k in grid_keys if len(grid[k]) > 1]
    varied += sorted(k for k in draws[0])
    if len(files) > 1:
        varied.insert(0, "scenario")
    return Campaign(str(path), tuple(tasks), tuple(varied), within,
                    {"overrides": overrides, "grid": grid, "seeds": seeds,
                     "steady_after_s": steady}, tuple(warned))  # fmt: skip


def _first_time(w: InputWarning, warned: list[str]) -> InputWarning | None:
    """``w`` if its message is not in ``warned`` (then added to it), else None."""
    if str(w) in warned:
        return None
    warned.append(str(w))
    return w


def _attributed(src: TomlSource, file: Path, values: dict, grid: dict, overrides: dict,
                exc: InputError) -> Exception:  # fmt: skip
    """The scenario's error on the campaign key that causes it alone (its line), or on the
    scenario line when only a combination of values does."""
    for key, value in values.items():
        try:
            resolve_case(file, {key: value})
        except InputError:
            table = "grid" if key in grid else "overrides" if key in overrides else "random"
            return src.fail(f"{key} = {value!r} in {file.name}: {exc}", table, key)
    return src.fail(f"scenario {file.name} with {values}: {exc}", "scenario")


def resolve_case(file: Path, values: dict[str, Any]) -> Scenario:
    """The scenario ``file`` with the dotted ``values`` set, read and checked as a run's
    start-up would check it: the file's keys, and its damage and any prior's given damage
    resolved on its lattice (InputError, naming the scenario's table, for a value only the
    lattice refuses, such as a side the surface does not have)."""
    from testbed.experiment.scenario import read_scenario  # noqa: PLC0415 (heavy)
    from testbed.experiment.simulate import check_given_priors  # noqa: PLC0415
    from testbed.experiment.truth import lattice_and_damage  # noqa: PLC0415

    scn = read_scenario(file, values)
    system, _, _ = lattice_and_damage(scn)
    check_given_priors(scn, system.lattice)
    return scn


def _steady(label: str, est: Any, after_s: float, row: dict[str, Any]) -> None:
    """The late-window figures of a filter's estimates (t ≥ after_s): RMS force errors
    and, for damage-size filters, θ's mean and largest error (as scripts/monte_carlo.py
    reported them before it became the campaign files in scripts/campaigns/)."""
    import numpy as np  # noqa: PLC0415

    if est is None or not len(est):
        return
    late = est["t"] >= after_s
    if not late.any():
        return
    for comp in "LDS":
        col = f"{comp}_err_N"
        if col in est:
            row[f"{label}.rms_force_error_steady_N.{comp}"] = float(
                np.sqrt(np.mean(est[col][late] ** 2)))  # fmt: skip
    if "theta_panels" in est and row.get("theta_true") is not None:
        err = est["theta_panels"][late] - row["theta_true"]
        row[f"{label}.theta_mean_error_steady"] = float(err.mean())
        row[f"{label}.theta_max_abs_error_steady"] = float(err.abs().max())


def _flat(prefix: str, value: Any, out: dict[str, Any]) -> None:
    """Scalars of a summary entry as ``prefix.key`` columns (nested tables flattened)."""
    if isinstance(value, dict):
        for k, v in value.items():
            _flat(f"{prefix}.{k}", v, out)
    elif value is None or isinstance(value, bool | int | float | str):
        out[prefix] = value


def _row_value(value: Any) -> Any:
    """A varied value as its row holds it: a single value or a table of them as it is; a
    nested table (a whole [prior] with its damage) or an array (of [[damage]] clusters) as
    its JSON text, which the results file and :func:`row_problem` take as a single value."""
    if isinstance(value, dict | list) and not _is_table(value):
        return json.dumps(value, sort_keys=True)
    return value


def execute_run(task: RunTask, logs_dir: str | None = None) -> dict[str, Any]:
    """Run one task and return its row (on a worker). A run that raises is a row with status
    ``failed`` and its error, never an exception (which Dask would retry)."""
    from dataclasses import replace  # noqa: PLC0415

    from testbed.experiment.scenario import read_scenario  # noqa: PLC0415
    from testbed.experiment.simulate import simulate  # noqa: PLC0415

    t0 = time.perf_counter()
    row: dict[str, Any] = {"run_id": task.run_id, "case_id": task.case_id,
                           "scenario": task.scenario, "seed": task.seed,
                           "worker": f"{socket.gethostname()}:{os.getpid()}"}  # fmt: skip
    row.update({f"value.{k}": _row_value(v) for k, v in task.values.items()})
    try:
        # the run's InputWarnings go into its row, issued once by the calling process
        # (issue_run_warnings), not printed raw on the worker's stderr once per run
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", InputWarning)
            scn = read_scenario(task.scenario_file, task.values)
            if task.filters is not None:
                kept = tuple(f for f in scn.filters if f.label in task.filters)
                scn = replace(scn, filters=kept)
            out = None if logs_dir is None else str(Path(logs_dir) / task.run_id)
            result = simulate(scn, seed=task.seed, out_dir=out, plots=False, force=True)
        _record_warnings(caught, row)
        summary = result.summary
        row["status"] = summary.get("status", "completed")
        row["error"] = summary.get("reason") if row["status"] != "completed" else None
        row["theta_true"] = next((m.get("theta_true") for m in summary["filters"].values()
                                  if "theta_true" in m), None)  # fmt: skip
        damage = summary.get("damage") or {}
        # the truth's damage family (docs/identification.md), what identifiers are judged on
        _flat("damage", {"injected": bool(damage.get("injected")),
                         "onset_s": damage.get("onset_s"),
                         **(damage.get("family") or {"kind": "none"})}, row)  # fmt: skip
        for label, metrics in summary.get("filters", {}).items():
            _flat(label, metrics, row)
            _steady(label, result.estimates.get(label), task.steady_after_s, row)
        # the live envelope's errors per damage-size filter (docs/envelope.md, "Live")
        live = summary.get("envelope") or {}
        for label, entry in live.get("filters", {}).items():
            _flat(f"{label}.envelope", {"final": entry.get("final"),
                                        "max_after_converged":
                                            entry.get("max_abs_after_converged")}, row)  # fmt: skip
        if live:
            _flat("envelope.true", live.get("true"), row)
        # the six-DOF truth's inner-loop tracking and trim (absent on the point-mass truth)
        for key in ("tracking", "trim"):
            if summary.get("truth") == "jsbsim" and key in summary:
                _flat(key, summary[key], row)
    except Exception as exc:  # noqa: BLE001 — the row records it; the campaign goes on
        row["status"] = "failed"
        row["error"] = f"{type(exc).__name__}: {exc}"
    row["wall_s"] = time.perf_counter() - t0
    # an infinite figure as null, as summary.json holds it (the live envelope's minimum
    # speeds are +inf with no level flight at any speed of its map): a row holding one is
    # not a row this code writes (row_problem), its file refused and its run done again
    return {k: None if _is_number(v) and math.isinf(v) else v for k, v in row.items()}


def _record_warnings(caught: list[warnings.WarningMessage], row: dict[str, Any]) -> None:
    """A run's InputWarnings as its row's ``warnings`` (their messages, one per line; the
    key absent without any); any other warning re-issued as it came."""
    texts = []
    for w in caught:
        if issubclass(w.category, InputWarning):
            if str(w.message) not in texts:
                texts.append(str(w.message))
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if texts:
        row["warnings"] = "\n".join(texts)


def issue_run_warnings(row: dict[str, Any], issued: set[str]) -> None:
    """The InputWarnings of a run's row (:func:`execute_run`) issued in this process, each
    message once per campaign call (``issued``: those issued so far), naming the first run
    that gave it."""
    text = row.get("warnings")
    if not isinstance(text, str):
        return
    for message in text.split("\n"):
        if message not in issued:
            issued.add(message)
            warnings.warn(InputWarning(f"{message} (run {row['run_id']}, seed "
                                       f"{row['seed']}; each warning shown once per "
                                       "campaign call)"), stacklevel=2)  # fmt: skip


# -- the campaign folder's schema: what this module writes is all it reads back ----------
# every row has these keys (a finished run's also wall_s)
ROW_KEYS: dict[str, type] = {"run_id": str, "case_id": str, "scenario": str, "seed": int,
                             "status": str}  # fmt: skip
# figures the report computes with (label.figure columns): a number, true/false or none
# (LABEL a top-level label: a plugin's start() info nests its own keys under it, which this
# code did not write and must not refuse; a label holding dots goes unchecked)
_FIGURES = re.compile(r"[^.]+\.(t_converge_s|t_within_bound_s|theta_final|theta_true|"
                      r"nees_state_mean|wall_s_per_step|"
                      r"(rms_force_error(_steady|_whole_run)?_N|rms_moment_error_Nm|"
                      r"rms_state_error|"
                      r"envelope\.max_after_converged|envelope\.final)\..+|"
                      # an identifier's (docs/identification.md) and the truth's damage
                      r"identified\.(size_panels|station_m|probability)|identified_since_s|"
                      r"detected_at_s)|damage\.(onset_s|size_panels|station_m)|"
                      # the six-DOF truth's tracking and trim (execute_run)
                      r"tracking\..+|trim\..+")  # fmt: skip
# what the identification report and the benchmark compare as text, and as true/false
_TEXTS = re.compile(r"(damage|[^.]+\.identified)\.(kind|surface|side)|[^.]+\.status")
_BOOLS = re.compile(r"damage\.injected|[^.]+\.diverged")
# the names a campaign writes in its folder, and whether each is a folder (its plots of
# other names — per case or estimator — are not checked)
_OWN_KINDS = {"campaign.json": False, "results.parquet": False, "report.md": False,
              "report.json": False, "report-identification.json": False,
              "report-convergence.png": False, "report-errors.png": False,
              "report-heatmap.png": False, "rows": True}  # fmt: skip


def _missing(v: Any) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


def _is_bool(v: Any) -> bool:
    return type(v).__name__ in ("bool", "bool_")  # Python's or numpy's (a parquet record)


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not _is_bool(v)


def _is_table(v: Any) -> bool:
    """A varied value that is a table of single values (a table-valued grid entry)."""
    return isinstance(v, dict) and all(
        isinstance(k, str) and (_missing(x) or _is_bool(x) or isinstance(x, str | numbers.Real))
        for k, x in v.items()
    )


def _kind(v: Any) -> str:
    """A row value's kind as a parquet column holds it: text, true/false, a number or a
    table (missing values fit any)."""
    if isinstance(v, str):
        return "text"
    if _is_bool(v):
        return "bool"
    return "table" if isinstance(v, dict) else "number"


def _mixed(column: Any) -> bool:
    """Whether the (pandas) ``column``'s values are of more than one :func:`_kind`."""
    return len({_kind(v) for v in column if not _missing(v)}) > 1


def value_text(v: Any) -> Any:
    """A varied value as text (missing values and text as they are, others as JSON): how
    ``results.parquet`` holds a ``value.`` column whose values are of several kinds — a
    grid or ``[random]`` choice of onsets ``[8.0, "never"]``, say — where a column holds
    one kind."""
    if _missing(v) or isinstance(v, str):
        return v
    return json.dumps(v.item() if hasattr(v, "item") else v, sort_keys=True)


def row_problem(row: Any, run_id: str | None = None) -> str | None:
    """Why ``row`` is not a row this module writes (:func:`execute_run`'s, or a lost run's),
    None if it is one: the keys of :data:`ROW_KEYS` with their types (``run_id`` the file's
    name when ``run_id`` is given, and the id of the row's case and seed,
    :func:`run_key`), ``wall_s`` a number unless the run was lost, ``error``
    text or none, every figure the report reads a number (or true/false, or none), and
    every value a scalar. Rows from a parquet file may hold NaN for "none"."""
    if not isinstance(row, dict):
        return "not a JSON object"
    for key, kind in ROW_KEYS.items():
        v = row.get(key)
        good = (isinstance(v, str) and v != "") if kind is str else (
            isinstance(v, numbers.Integral) and not _is_bool(v))  # fmt: skip
        if not good:
            return f"{key!r} is {'missing' if _missing(v) else repr(v)}: expected {kind.__name__}"
    if not 0 <= row["seed"] <= MAX_SEED:
        return f"'seed' is {row['seed']}: expected 0..{MAX_SEED}"
    if run_id is not None and row["run_id"] != run_id:
        return f"run_id {row['run_id']!r} is not the file's name"
    if run_id is not None and run_id != run_key(row["case_id"], row["seed"]):
        # an edited case or seed: taken as done, the run it names would never be flown
        return (f"run_id {row['run_id']!r} is not that of its case_id {row['case_id']!r} "
                f"and seed {row['seed']}")  # fmt: skip
    if row["status"] != "lost" and not (_is_number(row.get("wall_s"))
                                        and 0 <= row["wall_s"] < math.inf):  # fmt: skip
        return f"'wall_s' is {row.get('wall_s')!r}: expected the run's seconds"
    if not (_missing(row.get("error")) or isinstance(row.get("error"), str)):
        return f"'error' is {row.get('error')!r}: expected text or null"
    if not (_missing(row.get("warnings")) or isinstance(row.get("warnings"), str)):
        return (f"'warnings' is {row.get('warnings')!r}: expected text (the run's input "
                "warnings, one a line) or none")  # fmt: skip
    for key, v in row.items():
        if _missing(v):
            continue
        if isinstance(key, str) and key.startswith("value.") and _is_table(v):
            # a table-valued grid or override (a whole [damage] table, say): its numbers
            # finite, as the scenario's own checks leave them
            bad = next((k for k, x in v.items() if _is_number(x) and math.isinf(x)), None)
            if bad is not None:
                return f"{key!r} is {v!r}: {bad!r} is not a finite number"
            continue
        if not isinstance(key, str) or not (_is_bool(v) or isinstance(v, str | numbers.Real)):
            return f"{key!r} is {v!r}: expected a single value"
        if _FIGURES.fullmatch(key) and not (_is_number(v) or _is_bool(v)):
            return f"{key!r} is {v!r}: expected a number"
        if _TEXTS.fullmatch(key) and not isinstance(v, str):
            return f"{key!r} is {v!r}: expected text"
        if _BOOLS.fullmatch(key) and not _is_bool(v):
            return f"{key!r} is {v!r}: expected true or false"
        if _is_number(v) and not math.isfinite(v):  # (JSON's 1e999 or Infinity)
            return f"{key!r} is {v!r}: expected a finite number (none is written as null)"
    return None


def campaign_info_problem(info: Any) -> str | None:
    """Why ``info`` is not the ``campaign.json`` :meth:`CampaignStore.prepare` writes (None
    if it is): ``source`` text, ``varied`` a list of keys, ``within_s`` a positive time,
    ``runs`` a count, ``settings`` with ``overrides`` and ``grid`` tables (the grid's values
    lists), ``seeds`` whole numbers and ``steady_after_s`` a time >= 0."""
    if not isinstance(info, dict):
        return "not a JSON object"
    settings = info.get("settings")
    checks = [
        ("source", isinstance(info.get("source"), str), "text"),
        ("varied", isinstance(info.get("varied"), list)
         and all(isinstance(k, str) for k in info["varied"]), "a list of keys"),
        ("within_s", _is_number(info.get("within_s")) and math.isfinite(info["within_s"])
         and info["within_s"] > 0, "a time > 0 (s)"),
        ("runs", isinstance(info.get("runs"), int) and not _is_bool(info["runs"])
         and info["runs"] >= 0, "a count"),
        ("settings", isinstance(settings, dict), "a table"),
    ]  # fmt: skip
    if isinstance(settings, dict):
        grid, seeds, steady = (
            settings.get("grid"),
            settings.get("seeds"),
            settings.get("steady_after_s"),
        )
        checks += [
            ("settings.overrides", isinstance(settings.get("overrides"), dict), "a table"),
            ("settings.grid", isinstance(grid, dict)
             and all(isinstance(v, list) and v for v in grid.values()), "a table of lists"),
            ("settings.seeds", isinstance(seeds, list)
             and all(isinstance(v, int) and not _is_bool(v) for v in seeds), "whole numbers"),
            ("settings.steady_after_s", _is_number(steady) and math.isfinite(steady)
             and steady >= 0, "a time >= 0 (s)"),
        ]  # fmt: skip
    for key, good, expected in checks:
        if not good:
            value = info.get(key) if "." not in key else settings.get(key.split(".", 1)[1])
            return (
                f"{key} is {'missing' if value is None else repr(value)[:60]}: expected {expected}"
            )
    return None


def read_campaign_info(folder: str | Path) -> dict[str, Any]:
    """A campaign folder's ``campaign.json``, checked by :func:`campaign_info_problem`
    (InputError naming the file and the field otherwise)."""
    path = Path(folder) / "campaign.json"
    text = read_text(path)
    try:
        info = json.loads(text)
    except ValueError as exc:
        problem = f"not JSON ({exc})"
    else:
        problem = campaign_info_problem(info)
    if problem is not None:
        raise InputError(f"unreadable ({problem}); re-run the campaign into this folder to "
                         "rewrite it", path)  # fmt: skip
    return info


def check_scheduler_address(address: str) -> str:
    """``address`` if it is a Dask scheduler address (``tcp://host:port`` and the other
    protocols Dask speaks, the port 1..65535); InputError naming ``--scheduler`` otherwise
    — before anything connects (an empty one would otherwise mean a LocalCluster)."""
    m = re.fullmatch(r"(tcp|tls|inproc|ucx|ws|wss)://(\[[0-9A-Fa-f:.]+\]|[^\s/:\[\]]+)"
                     r"(:(\d{1,5}))?/?", address)  # fmt: skip
    if m is None:
        raise InputError(f"--scheduler {address!r}: expected a Dask scheduler address such "
                         "as tcp://host:8786 (without --scheduler a LocalCluster "
                         "starts)")  # fmt: skip
    if m.group(4) is not None and not 1 <= int(m.group(4)) <= 65535:
        raise InputError(f"--scheduler {address!r}: port {int(m.group(4))} is outside "
                         "1..65535 (a Dask scheduler address such as tcp://host:8786)")  # fmt: skip
    return address


def connect_scheduler(address: str, timeout_s: float = CONNECT_TIMEOUT_S):  # noqa: ANN201
    """A Dask client of the scheduler at ``address`` (:func:`check_scheduler_address`);
    InputError naming the address if none answers within ``timeout_s``."""
    from dask.distributed import Client  # noqa: PLC0415

    check_scheduler_address(address)
    try:
        return Client(address, timeout=timeout_s)
    except (OSError, TimeoutError) as exc:
        raise InputError(f"--scheduler {address}: no Dask scheduler answered within "
                         f"{timeout_s:g} s ({type(exc).__name__}: {exc})") from None  # fmt: skip


class CampaignStore:
    """A campaign's folder: ``rows/<run id>.json`` written as runs finish (atomically),
    ``results.parquet`` gathered from them, ``campaign.json`` (the resolved runs)."""

    def __init__(self, out: str | Path):
        self.out = Path(out)
        self.rows = self.out / "rows"
        self._rows: dict[str, dict[str, Any]] | None = None  # read once, then kept

    def check_folder(self, force: bool = False) -> None:
        """InputError unless the folder is absent, empty or a campaign folder (a ``rows``
        folder, or a ``campaign.json`` of :func:`campaign_info_problem`'s form) — or
        ``force``: a folder of other files is then used, its files left alone except those
        of a campaign's names."""
        if not self.out.exists():
            first = self.out  # the first folder that would be made: its parent must take it
            while not first.parent.exists() and first.parent != first:
                first = first.parent
            check_writable(first, "--out")
            return
        if not self.out.is_dir():
            raise InputError(f"--out {self.out}: not a folder")
        self.check_writes(f"--out {self.out}")
        try:
            entries = sorted(p.name for p in self.out.iterdir())
        except OSError as exc:
            raise InputError(f"--out {self.out}: cannot read the folder ({exc.strerror})") from None
        if not entries or self.rows.is_dir() or force:
            return
        if (self.out / "campaign.json").is_file():
            try:
                read_campaign_info(self.out)
                return
            except InputError:
                pass  # not this code's campaign.json: a foreign folder
        shown = ", ".join(entries[:5]) + (
            f" and {len(entries) - 5} more" if len(entries) > 5 else ""
        )
        raise InputError(f"--out {self.out}: not a campaign folder (no campaign.json or rows "
                         f"of a campaign) and not empty: it holds {shown}; choose another "
                         "folder, or --force to use it (a campaign's files — campaign.json, "
                         "results.parquet, report.md, report-*.png, rows/ — are then written "
                         "there)")  # fmt: skip

    def check_writes(self, where: str, rows: bool = True) -> None:
        """InputError (``where``: how the folder is named) if the folder cannot be written
        in, or a file the campaign writes is there as a folder, or (``rows``: the runs'
        rows are to be written) ``rows/`` cannot be written in, is a file, or a row file is
        a folder (:func:`check_own_names`): found before any run, not when its write
        fails."""
        check_folder_writable(self.out, where)
        names = _OWN_KINDS if rows else {k: v for k, v in _OWN_KINDS.items() if k != "rows"}
        check_own_names(self.out, names, where, "a campaign")
        if rows and self.rows.is_dir():
            check_folder_writable(self.rows, f"{where} (rows/)")
            files = dict.fromkeys((p.name for p in self.rows.glob("*.json")), False)
            check_own_names(self.rows, files, f"{where} (rows/)", "a campaign")

    def prepare(self, campaign: Campaign, force: bool = False) -> None:
        """Check the folder (:meth:`check_folder`), then write ``campaign.json`` (strict
        JSON, atomically) and make ``rows/``."""
        self.check_folder(force)
        self.rows.mkdir(parents=True, exist_ok=True)
        info = {"source": campaign.source, "varied": list(campaign.varied),
                "within_s": campaign.within_s, "runs": len(campaign.tasks),
                "settings": campaign.settings}  # fmt: skip
        write_json(self.out / "campaign.json", info)

    def _all(self) -> dict[str, dict[str, Any]]:
        """Every row on disk that is one (:func:`row_problem`), read once; any other file
        in ``rows/`` (torn by a crash, hand-edited, foreign) is reported with a warning and
        left out, so that its run is done again."""
        if self._rows is None:
            self._rows = {}
            for p in sorted(self.rows.glob("*.json")) if self.rows.is_dir() else ():
                try:
                    row = json.loads(p.read_text(encoding="utf-8"))
                except (OSError, ValueError) as exc:
                    problem = f"unreadable ({exc})"
                else:
                    problem = row_problem(row, p.stem)
                if problem is None:
                    self._rows[p.stem] = row
                else:
                    warnings.warn(InputWarning(f"not a row this code writes ({problem}): left "
                                               "out; a campaign re-run does it again", p),
                                  stacklevel=2)  # fmt: skip
        return self._rows

    def finished(self) -> set[str]:
        """Run ids with a row (lost runs are run again)."""
        return {k for k, r in self._all().items() if r.get("status") != "lost"}

    def write_row(self, row: dict[str, Any]) -> None:
        tmp = self.rows / f".{row['run_id']}.tmp"
        tmp.write_text(json.dumps(row, default=str))
        os.replace(tmp, self.rows / f"{row['run_id']}.json")
        self._all()[row["run_id"]] = row

    def gather(self) -> Path:
        """``results.parquet`` from every row (pyarrow), from memory."""
        import pandas as pd  # noqa: PLC0415

        frame = pd.DataFrame(list(self._all().values()))
        for col in frame.columns:  # a parquet column holds one kind of value
            if not _mixed(frame[col]):
                continue
            if isinstance(col, str) and col.startswith("value."):
                frame[col] = frame[col].map(value_text)
            else:  # a figure this code writes as one kind: a row edited, or foreign
                raise InputError(self._mixed_problem(frame, col))
        if "run_id" in frame:
            frame = frame.sort_values(["case_id", "seed", "run_id"]).reset_index(drop=True)
        target = self.out / "results.parquet"
        tmp = self.out / ".results.parquet.tmp"
        try:
            frame.to_parquet(tmp, engine="pyarrow", index=False)
        except (OverflowError, TypeError, ValueError) as exc:  # pyarrow's errors are these
            tmp.unlink(missing_ok=True)
            raise InputError(f"{self.rows}: the rows cannot be gathered into {target.name} "
                             f"({exc}): a row was edited or written by other code; remove "
                             "its file (a re-run does its run again)") from None  # fmt: skip
        os.replace(tmp, target)
        return target

    def _mixed_problem(self, frame: Any, col: str) -> str:
        """Why the rows of ``frame`` cannot share the column ``col``: its first value of
        each kind, with the row file holding it."""
        seen: dict[str, str] = {}
        for run_id, v in zip(frame.get("run_id", frame.index), frame[col], strict=True):
            if not _missing(v):
                seen.setdefault(_kind(v), f"{self.rows / f'{run_id}.json'} {v!r} ({_kind(v)})")
        return (f"{self.rows}: {col!r} is of several kinds — {'; '.join(seen.values())} — "
                "where a column holds one: a row was edited or written by other code (or "
                "an estimator's start() gave this key values of several kinds); remove the "
                "file that is wrong (a re-run does its run again)")  # fmt: skip


@dataclass
class CampaignOutcome:
    """What a campaign call did: runs in the file, skipped (already done), run now, failed."""

    total: int
    skipped: int
    ran: int
    failed: int
    wall_s: float
    results: Path
    interrupted: str | None = None
    dashboard: str | None = None


def _prepare(store: CampaignStore, campaign: Campaign, force: bool) -> list[RunTask]:
    """The folder prepared for ``campaign`` (:meth:`CampaignStore.prepare`); its runs
    without a row."""
    store.prepare(campaign, force)
    done = store.finished()
    return [t for t in campaign.tasks if t.run_id not in done]


@dataclass
class _Tally:
    """What a campaign call has done so far: the runs it ran and, of them, those that did
    not complete; the signal that interrupted it (None: none) and the cluster's dashboard
    address (None: no cluster, or none)."""

    ran: int = 0
    failed: int = 0
    interrupted: str | None = None
    dashboard: str | None = None


@dataclass(frozen=True)
class _Submission:
    """How a campaign call runs its pending runs (:func:`run_campaign`'s options): ``logs``
    the folder keeping each run's logs (None: not kept), the cluster (``workers``,
    ``scheduler``: :func:`campaign_client`), ``progress`` a progress bar, ``on_start``
    called with the dashboard's link once the cluster is up, and ``force`` for the folder
    of a campaign that resolves only once the cluster has started."""

    logs: str | None
    workers: int | None
    scheduler: str | None
    progress: bool
    on_start: Callable[[str | None], None] | None
    force: bool


def _run_here(store: CampaignStore, task: RunTask, logs: str | None, tally: _Tally,
              warned: tuple[str, ...] = ()) -> None:  # fmt: skip
    """Run a single pending run in this process (no cluster: it could only start later),
    as ``testbed run`` would, and write its row; a signal interrupts it (``tally``). Its
    InputWarnings are issued but those in ``warned`` (:attr:`Campaign.warned`)."""
    stop = _Stop()
    with stop:
        try:
            stop.arm()
            row = execute_run(task, logs)
            issue_run_warnings(row, set(warned))
            store.write_row(row)
            tally.ran, tally.failed = 1, int(row["status"] != "completed")
        except (_Interrupted, KeyboardInterrupt):
            tally.interrupted = stop.received or "SIGINT"
        finally:
            stop.disarm()


def _lost_row(task: RunTask, exc: Exception) -> dict[str, Any]:
    """The row of a run whose worker was lost twice (status ``lost``: run again by a
    re-run)."""
    return {"run_id": task.run_id, "case_id": task.case_id, "scenario": task.scenario,
            "seed": task.seed, "status": "lost",
            "error": f"{type(exc).__name__}: {exc}"}  # fmt: skip


def _collect(client: Any, store: CampaignStore, pending: list[RunTask], logs: str | None,
             bar: Any, stop: _Stop, tally: _Tally,
             warned: tuple[str, ...] = ()) -> None:  # fmt: skip
    """Submit the pending runs to the cluster and write each row as its run finishes
    (counted in ``tally``, shown on ``bar`` if any), ``results.parquet`` gathered every
    :data:`GATHER_EVERY_S` seconds; :class:`_Interrupted` once ``stop`` has a signal. A
    run's InputWarnings are issued once (:func:`issue_run_warnings`), none of ``warned``
    (the campaign's, issued as it was read: :attr:`Campaign.warned`)."""
    from dask.distributed import as_completed  # noqa: PLC0415

    futures = [client.submit(execute_run, t, logs, key=f"run-{t.run_id}",
                             retries=1, pure=False) for t in pending]  # fmt: skip
    by_key = {f.key: t for f, t in zip(futures, pending, strict=True)}
    last_gather = time.perf_counter()
    issued: set[str] = set(warned)  # those issued as the campaign was read
    for fut in as_completed(futures):
        if stop.received:  # the signal's exception was swallowed somewhere
            raise _Interrupted(stop.received)
        try:
            row = fut.result()
        except Exception as exc:  # noqa: BLE001 — the worker was lost twice
            row = _lost_row(by_key[fut.key], exc)
        issue_run_warnings(row, issued)
        store.write_row(row)
        tally.ran += 1
        tally.failed += row["status"] not in ("completed",)
        if bar is not None:
            bar.update(1)
            bar.set_postfix(failed=tally.failed, remaining=len(pending) - tally.ran)
        if time.perf_counter() - last_gather > GATHER_EVERY_S:
            store.gather()
            last_gather = time.perf_counter()


def _run_on_cluster(
    campaign: Campaign | PendingCampaign,
    store: CampaignStore,
    pending: list[RunTask],
    how: _Submission,
    tally: _Tally,
) -> tuple[Campaign | PendingCampaign, list[RunTask]]:
    """Start the cluster, resolve a :class:`PendingCampaign` meanwhile (its folder then
    prepared), and run the pending runs there (:func:`_collect`); a signal stops it with
    every finished row kept (``tally``). Returns the campaign (still pending if the signal
    came before it resolved) and its pending runs."""
    stop = _Stop()
    with stop, contextlib.ExitStack() as cluster_stack:
        if not isinstance(campaign, Campaign):
            cluster_stack.callback(campaign.close)
        try:
            client, _ = cluster_stack.enter_context(campaign_client(how.workers, how.scheduler))
        except Exception:
            # a Ctrl-C reaches the workers too (the terminal signals the process group):
            # the cluster's start then fails for that reason, not a fault
            if stop.received is None:
                raise
            client = None
        bar = None
        try:
            stop.arm()  # a signal noted while the cluster started interrupts here
            if not isinstance(campaign, Campaign):
                try:
                    campaign = campaign.result()  # it resolved while the cluster started
                except Exception:
                    if stop.received is None:  # its own error, not the signal's doing
                        raise
                    raise _Interrupted(stop.received) from None
                pending = _prepare(store, campaign, how.force)
            tally.dashboard = _link(client)
            if how.on_start:
                how.on_start(tally.dashboard)
            bar = _bar(how.progress, len(campaign.tasks), len(campaign.tasks) - len(pending))
            _collect(client, store, pending, how.logs, bar, stop, tally, campaign.warned)
        except (_Interrupted, KeyboardInterrupt):
            tally.interrupted = stop.received or "SIGINT"
        finally:
            stop.disarm()
            if bar is not None:
                bar.close()
    return campaign, pending


def run_campaign(
    campaign: Campaign | PendingCampaign,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    keep_logs: bool = False,
    progress: bool = False,
    on_start: Callable[[str | None], None] | None = None,
    force: bool = False,
) -> CampaignOutcome:
    """Run the campaign's runs not yet in ``out`` (module docstring) and gather the results.
    ``workers``: LocalCluster processes (default: one per core); ``scheduler``: an existing
    Dask scheduler's address instead. A single pending run without a scheduler runs in this
    process (no cluster). SIGINT/SIGTERM stop submitting, keep every finished row and return
    with ``interrupted`` set. ``on_start(dashboard_link)`` is called once a cluster is up.
    ``out`` must be absent, empty or a campaign folder unless ``force``
    (:meth:`CampaignStore.check_folder`); the scheduler's address is checked before
    anything is written.

    A :class:`PendingCampaign` (being resolved in another process) has its cluster started
    while it resolves, and its runs submitted once it has: its InputError is raised with
    the cluster closed and nothing written, and a signal before it has resolved raises
    :class:`CampaignInterrupted` (nothing written either)."""
    t0 = time.perf_counter()
    if scheduler is not None:
        check_scheduler_address(scheduler)
    store = CampaignStore(out)
    logs = str(store.out / "logs") if keep_logs else None
    if logs is not None and store.out.is_dir():  # where each run writes: before any run
        check_own_names(store.out, {"logs": True}, f"--out {store.out}", "--keep-logs")
        if Path(logs).is_dir():
            check_folder_writable(Path(logs), f"--out {store.out} (logs/)")
    tally = _Tally()
    if isinstance(campaign, Campaign):
        pending = _prepare(store, campaign, force)
    else:
        store.check_folder(force)  # before the cluster starts
        pending = []
    if isinstance(campaign, Campaign) and len(pending) == 1 and scheduler is None:
        _run_here(store, pending[0], logs, tally, campaign.warned)
    elif pending or not isinstance(campaign, Campaign):
        how = _Submission(logs, workers, scheduler, progress, on_start, force)
        campaign, pending = _run_on_cluster(campaign, store, pending, how, tally)
    if not isinstance(campaign, Campaign):  # interrupted before it resolved
        raise CampaignInterrupted(tally.interrupted or "SIGINT")
    results = store.gather()
    return CampaignOutcome(len(campaign.tasks), len(campaign.tasks) - len(pending), tally.ran,
                           tally.failed, time.perf_counter() - t0, results, tally.interrupted,
                           tally.dashboard)  # fmt: skip


class CampaignInterrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM (``signal``: its name) before a :class:`PendingCampaign` resolved:
    no run started and nothing was written."""

    def __init__(self, signal_name: str):
        super().__init__(signal_name)
        self.signal = signal_name


class PendingCampaign:
    """A campaign file being read and resolved (:func:`load_campaign`) in a process forked
    from :func:`prestart_workers`' warmed one, which has the scenario reader and the
    testbed imported: the caller imports neither, and goes on (starting the cluster)
    meanwhile. Made by :func:`load_campaign_forked`."""

    def __init__(self, path: str | Path):
        from concurrent.futures import ThreadPoolExecutor  # noqa: PLC0415

        self.path = str(path)
        # asking the forkserver for a process waits until its preload (the warm-up) is
        # done: a thread waits for it, not the caller
        self._thread = ThreadPoolExecutor(1, thread_name_prefix="campaign-resolve")
        self._future = self._thread.submit(self._resolve)

    def _resolve(self) -> tuple[Campaign, list[Warning]]:
        import multiprocessing  # noqa: PLC0415
        from concurrent.futures import ProcessPoolExecutor  # noqa: PLC0415

        ctx = multiprocessing.get_context("forkserver")
        with ProcessPoolExecutor(1, mp_context=ctx) as pool:
            return pool.submit(_load_recording_warnings, self.path, os.getcwd()).result()

    def result(self) -> Campaign:
        """The resolved campaign, waiting for it; its InputError (file:line) raised here,
        and its warnings issued here, as :func:`load_campaign` would have."""
        try:
            campaign, caught = self._future.result()
        finally:
            self.close()
        for message in caught:
            warnings.warn(message, stacklevel=2)
        return campaign

    def close(self) -> None:
        """Let the resolving thread and process go (they end once they have finished)."""
        self._thread.shutdown(wait=False)


def _load_recording_warnings(path: str, cwd: str) -> tuple[Campaign, list[Warning]]:
    """:func:`load_campaign` and the warnings it issued, in the resolving process (in the
    caller's working folder: the forkserver's is the one it started in)."""
    os.chdir(cwd)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        campaign = load_campaign(path)
    return campaign, [w.message for w in caught if isinstance(w.message, Warning)]


def load_campaign_forked(path: str | Path) -> PendingCampaign:
    """:func:`load_campaign` of ``path`` in a process forked from the warmed process of
    :func:`prestart_workers`, which must be running (it returns True)."""
    return PendingCampaign(path)


# what the process that LocalCluster workers are forked from imports (prestart_workers): Dask,
# and the testbed with its warm-up run, once there rather than once per worker
_WORKER_PRELOAD = ("distributed", "testbed.experiment.campaign_warm")


def prestart_workers() -> bool:
    """Start, in the background, the process that a LocalCluster's workers are forked from
    (multiprocessing's forkserver) and let it import Dask and the testbed and fly the
    warm-up run (:mod:`testbed.experiment.campaign_warm`) — once, and while the caller goes
    on (reading the campaign, starting the scheduler) — so that each worker starts warm
    instead of importing and warming itself. It starts with the
    environment Dask's nanny gives a spawned worker (``distributed.nanny.pre-spawn-environ``:
    one BLAS thread; the nanny's fixed hash seed), which its forks inherit: a forked worker
    runs in the environment a spawned one did. The calling process's own environment is
    left as it was. Nothing happens if it is already running, or where the platform has no
    forkserver (Windows: the workers are then spawned and warm themselves; False is
    returned, True otherwise)."""
    import multiprocessing  # noqa: PLC0415

    if "forkserver" not in multiprocessing.get_all_start_methods():
        return False
    from multiprocessing import forkserver  # noqa: PLC0415

    env = _nanny_environ()
    multiprocessing.get_context("forkserver").set_forkserver_preload(list(_WORKER_PRELOAD))
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        forkserver.ensure_running()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return True


def _nanny_environ() -> dict[str, str]:
    """The environment Dask's nanny gives a worker it spawns: ``distributed.nanny.
    pre-spawn-environ``, each variable already set in this process's environment keeping
    its value, and the nanny's fixed hash seed unless one is set (as distributed's
    ``Nanny`` computes it). Read without importing distributed when it is not imported
    yet: its defaults file is loaded into Dask's configuration as its own config module
    does on import, since the import (0.5 s of CPU) would delay the forkserver's start."""
    import dask.config  # noqa: PLC0415

    if "distributed" not in sys.modules:
        import importlib.util  # noqa: PLC0415

        import yaml  # noqa: PLC0415 (a dependency of Dask's)

        spec = importlib.util.find_spec("distributed")
        if spec is None or spec.origin is None:
            raise ImportError("distributed is not installed: a campaign needs dask.distributed")
        with open(Path(spec.origin).parent / "distributed.yaml", encoding="utf-8") as f:
            dask.config.update_defaults(yaml.safe_load(f))
    cfg = dask.config.get("distributed.nanny.pre-spawn-environ")
    env = {k: os.environ.get(k, str(v)) for k, v in cfg.items() if v is not None}
    if env.get("PYTHONHASHSEED") in (None, "0"):
        env["PYTHONHASHSEED"] = "6640"  # the fixed seed distributed's Nanny gives its workers
    return env


@contextlib.contextmanager
def campaign_client(workers: int | None = None, scheduler: str | None = None) -> Iterator[Any]:
    """A Dask client and the LocalCluster it owns (else None), closed on leaving:
    ``scheduler``'s address, or ``workers`` single-threaded worker processes (default one
    per core).

    The LocalCluster's workers are forked from :func:`prestart_workers`'s process (Dask
    imported and the testbed with it) and warm themselves as they start (this module is
    their preload: :func:`dask_setup`), in parallel with each other; the client is returned
    before any worker exists, runs submitted now wait in the scheduler's queue, and each
    worker takes its first run the moment it is warm — no run waits for every worker. An
    existing scheduler's workers are warmed by a WorkerPlugin (:class:`_WarmWorker`) before
    the client is returned."""
    import multiprocessing  # noqa: PLC0415

    import dask  # noqa: PLC0415
    from dask.distributed import Client, LocalCluster  # noqa: PLC0415

    if scheduler:
        client = connect_scheduler(scheduler)
        try:
            client.register_plugin(_WarmWorker(), name="testbed-warm-worker")
            yield client, None
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    prestart_workers()
    # forked, not spawned: the whole cluster's life, a worker restarted after a crash too
    method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    with dask.config.set({"distributed.worker.multiprocessing-method": method}):
        cluster = LocalCluster(n_workers=0, threads_per_worker=1, processes=True,
                               dashboard_address=_dashboard_address(),
                               preload=[__name__])  # fmt: skip
        try:
            # the client first, on a cluster of no worker: Client(cluster) waits for every
            # worker the cluster has (their warm-up included); the n workers then start in
            # the background. The scheduler's default queuing hands a single-threaded
            # worker two runs at a time (one running, the next ready: no round trip between
            # runs) and a worker that joins later its share of the rest
            client = Client(cluster)
            try:
                cluster.scale(n)
                yield client, cluster
            finally:
                client.close()
        finally:
            cluster.close()


def warm_up() -> None:
    """Import the testbed and load its compiled kernels by flying one short point-mass run
    (numba's on-disk cache makes it a load, not a compilation), so that a worker's first real
    run does not pay for them and per-run time is the run's own."""
    from testbed.experiment.scenario import load_scenario  # noqa: PLC0415
    from testbed.experiment.simulate import simulate  # noqa: PLC0415

    simulate(load_scenario("flyable-tip", {"simulation.duration_s": 0.5}))


def dask_setup(worker: Any) -> None:  # noqa: ARG001 (Dask's preload interface)
    """Dask's preload hook: a LocalCluster worker (:func:`campaign_client`) runs it as it
    starts, before it registers with the scheduler, so it takes runs warm. A warm-up that
    fails leaves the worker cold rather than unable to start (the cluster would wait for it
    for ever): the runs then report the error in their rows. A worker forked from the
    warmed process of :func:`prestart_workers` is warm already."""
    if getattr(sys.modules.get("testbed.experiment.campaign_warm"), "WARM", False):
        return
    try:
        warm_up()
    except Exception:  # noqa: BLE001, S110 — each run fails with its own, recorded error
        pass


def _warm_plugin_base():  # noqa: ANN202 (distributed's WorkerPlugin, imported lazily)
    from distributed.diagnostics.plugin import WorkerPlugin  # noqa: PLC0415

    return WorkerPlugin


class _WarmWorker:
    """Worker set-up for an existing scheduler's workers, once per worker process (a Dask
    WorkerPlugin running :func:`warm_up`)."""

    name = "testbed-warm-worker"

    def __new__(cls):  # a WorkerPlugin subclass made on first use (distributed is lazy here)
        base = _warm_plugin_base()

        class Warm(base):  # type: ignore[misc, valid-type]
            name = cls.name

            def setup(self, worker) -> None:  # noqa: ANN001, ARG002
                warm_up()

        return Warm()


def _dashboard_address() -> str | None:
    """A dashboard on a free port when bokeh is installed; none otherwise."""
    try:
        import bokeh  # noqa: F401, PLC0415
    except ImportError:
        return None
    return "127.0.0.1:0"


def _link(client: Any) -> str | None:
    try:
        return client.dashboard_link if _dashboard_address() else None
    except Exception:  # noqa: BLE001
        return None


def _bar(progress: bool, total: int, initial: int):  # noqa: ANN202
    if not progress:
        return None
    from tqdm import tqdm  # noqa: PLC0415

    return tqdm(total=total, initial=initial, unit="run", desc="campaign")


class _Interrupted(BaseException):  # noqa: N818 (a signal, not an error)
    """Raised by :class:`_Stop`'s handler once armed: a signal arrived (a BaseException,
    like KeyboardInterrupt, so that no library's ``except Exception`` swallows it)."""


class _Stop:
    """SIGINT and SIGTERM while a campaign runs (main thread): stop taking results, keep
    the rows, close the cluster. Until :meth:`arm` (the cluster starting) a signal is only
    noted; armed, the first one raises :class:`_Interrupted`, so the wait for the next
    result ends at once; later ones are ignored."""

    def __init__(self) -> None:
        self.received: str | None = None
        self._saved: dict = {}
        self._armed = False

    def _handler(self, signum: int, frame: object) -> None:
        # only the first signal counts: a signal to the process group (a terminal's Ctrl-C,
        # `timeout`) reaches the main process more than once as the workers go down
        if self.received is not None:
            return
        self.received = signal.Signals(signum).name
        if self._armed:
            raise _Interrupted(self.received)

    def arm(self) -> None:
        self._armed = True
        if self.received is not None:
            raise _Interrupted(self.received)

    def disarm(self) -> None:
        self._armed = False

    def __enter__(self) -> _Stop:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._saved[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._saved.items():
            signal.signal(sig, handler)
