"""The benchmark (docs/benchmark.md): a versioned suite of damage cases, flown as a
campaign with any set of estimators, and the score table of each estimator.

A suite is data in the package (``testbed/experiment/suites/VERSION.toml`` and the
scenario it names): its cases (a damage with a fixed onset), the turbulence levels each is
flown in and the seeds. Its content hash (SHA-256 of the suite file and its scenario, first
16 hex digits) goes into every score table, so tables from two machines are comparable
when the hashes agree.

``run_benchmark`` writes one scenario per case and turbulence into ``OUT/cases/`` (the
suite's flight with the estimators' [[filter]] tables: located estimators told the damage
exactly, the others told nothing), a campaign file ``OUT/campaign.toml`` naming them, and
runs it into ``OUT/campaign/`` with the campaign machinery (docs/campaigns.md: resumable,
Dask workers). One truth run carries every estimator. ``score`` turns the campaign's rows
into ``scores.json``, ``scores.md`` and plots.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from testbed.common.errors import InputError
from testbed.common.jsonio import write_json
from testbed.common.limits import MAX_CAMPAIGN_SEED
from testbed.common.resources import suite_dir
from testbed.common.textfile import check_folder_writable, check_own_names
from testbed.common.tomlsource import TomlSource
from testbed.experiment.identification_report import IsolationCriteria, judge
from testbed.experiment.intervals import wilson
from testbed.experiment.scenario import NAME_PATTERN
from testbed.experiment.truth import TRUTH_REVISION
from testbed.flight.turbulence import TURBULENCE_LEVELS

BUILTIN_ESTIMATORS = ("F1-heavy", "F1-light", "F2", "F3", "F4")
# the built-ins' [[filter]] tables in a benchmark (one Euler step per point-mass interval,
# as the six-DOF scenarios fly them; F2 on the exact method)
_BUILTIN_TABLES = {
    "F1-heavy": {"substeps": 1},
    "F1-light": {"substeps": 1},
    "F2": {"method": "exact", "substeps": 1},
    "F3": {},
    "F4": {"prior": {"mode": "none"}},
}
_SUITE_KEYS = {"version", "scenario", "seeds", "turbulence", "within_s", "case"}
_CASE_KEYS = {"name", "description", "damage"}


@dataclass(frozen=True)
class Case:
    """One case of a suite: its name, what it is and its [damage] table (with onset)."""

    name: str
    description: str
    damage: dict[str, Any]
    line: int | None = None  # its damage's line in the suite file


@dataclass(frozen=True)
class Suite:
    """A benchmark suite (module docstring)."""

    version: str
    hash: str
    scenario: Path
    path: Path  # the suite file
    seeds: tuple[int, ...]
    turbulence: tuple[str, ...]
    within_s: float
    cases: tuple[Case, ...]

    def runs(self) -> list[str]:
        """Every run's name, ``CASE@TURBULENCE``."""
        return [f"{c.name}@{t}" for c in self.cases for t in self.turbulence]

    def select(self, only: list[str] | None) -> list[tuple[Case, str]]:
        """The (case, turbulence) pairs ``only`` names (a case name: all its turbulence
        levels; ``CASE@LEVEL``: one); all without ``only``. InputError for a name not in
        the suite."""
        pairs = [(c, t) for c in self.cases for t in self.turbulence]
        if not only:
            return pairs
        names = {c.name for c in self.cases}
        chosen = []
        for item in only:
            case, at, level = item.partition("@")
            if case not in names or (at and level not in self.turbulence):
                raise InputError(f"--only {item!r}: not a case of suite {self.version} (see "
                                 "testbed benchmark --list)")  # fmt: skip
            chosen += [(c, t) for c, t in pairs if c.name == case and (not level or t == level)]
        return [p for p in pairs if p in chosen]


def load_suite(version: str) -> Suite:
    """The suite ``version`` from the package (InputError naming the file and line)."""
    path = suite_dir() / f"{version}.toml"
    if (not NAME_PATTERN.fullmatch(version) or not path.is_file()  # a name, not a path
            or version.endswith("-base")):  # a suite's flight, not a suite  # fmt: skip
        known = sorted(p.stem for p in suite_dir().glob("*.toml") if not p.stem.endswith("-base"))
        raise InputError(f"suite {version!r}: not in the package (suites: {', '.join(known)})")
    src = TomlSource.read(path)
    d = src.data
    src.check_keys(d, _SUITE_KEYS)
    given = src.get(d, "scenario", str)
    scenario = path.parent / given
    if not scenario.is_file():
        raise src.fail(f"scenario {given!r}: no such file beside the suite", "scenario")
    version = src.get(d, "version", str)
    if version != path.stem:
        raise src.fail(f"version = {version!r}: expected {path.stem!r}, the file's name (the "
                       "scores name the suite by it)", "version")  # fmt: skip
    cases = _suite_cases(src, d)
    # the truths' revision too: the same files flown by other physics are another suite
    stamp = f"truth revision {TRUTH_REVISION}".encode()
    digest = hashlib.sha256(path.read_bytes() + b"\0" + scenario.read_bytes() + b"\0"
                            + stamp).hexdigest()  # fmt: skip
    within = src.get(d, "within_s", float, default=5.0)
    if not (math.isfinite(within) and within > 0):
        raise src.fail(f"within_s = {within}: expected a finite time > 0 (s)", "within_s")
    # (its runs are a campaign's: the campaign's seeds)
    seeds = _suite_list(src, d, "seeds", lambda v: type(v) is int and 0 <= v <= MAX_CAMPAIGN_SEED,
                        f"distinct whole numbers 0..{MAX_CAMPAIGN_SEED}")  # fmt: skip
    levels = _suite_list(src, d, "turbulence", lambda v: v in TURBULENCE_LEVELS,
                         f"distinct levels of {', '.join(TURBULENCE_LEVELS)}")  # fmt: skip
    return Suite(version=version, hash=digest[:16], scenario=scenario, path=path, seeds=seeds,
                 turbulence=levels, within_s=within, cases=cases)  # fmt: skip


def _suite_cases(src: TomlSource, d: dict) -> tuple[Case, ...]:
    """A suite's [[case]] tables: each a table with a distinct name that can name a run's
    scenario and file (``CASE@LEVEL``), a description and a damage table."""
    cases = []
    for i, c in enumerate(src.get(d, "case", list)):
        if not isinstance(c, dict):
            raise src.fail("each [[case]] must be a table", "case", i)
        src.check_keys(c, _CASE_KEYS, "case", i)
        name = src.get(c, "name", str, "case", i)
        if not NAME_PATTERN.fullmatch(name):
            raise src.fail(f"name = {name!r}: expected letters, digits, '.', '_' or '-' "
                           "(it names the run's file, CASE@LEVEL)", "case", i, "name")  # fmt: skip
        damage = src.get(c, "damage", dict, "case", i)
        if "onset_s" not in damage:  # (a scenario's default, 0 s, is no case's fixed onset)
            raise src.fail("damage: expected its onset_s (s, or \"never\" for an undamaged "
                           "case): each case has a fixed onset", "case", i, "damage")  # fmt: skip
        cases.append(Case(name, src.get(c, "description", str, "case", i, default=""),
                          damage, src.line_of("case", i, "damage")))  # fmt: skip
    names = [c.name for c in cases]
    if not cases or len(set(names)) != len(names):
        raise src.fail("case names must differ (and there must be a case)", "case")
    return tuple(cases)


def _suite_list(src: TomlSource, d: dict, key: str, ok: Any, expected: str) -> tuple:
    """A suite's non-empty list ``key`` of distinct values that pass ``ok``."""
    values = src.get(d, key, list)
    if not values or not all(ok(v) for v in values) or len(set(values)) != len(values):
        raise src.fail(f"{key} = {values!r}: expected {expected}", key)
    return tuple(values)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


def estimator_tables(names: list[str], search: Path) -> list[dict[str, Any]]:
    """The [[filter]] tables of the estimators named on the command line: a built-in
    (:data:`BUILTIN_ESTIMATORS`), an entry-point name or ``python:pkg.mod:Class`` (found
    from ``search``, the folder the command runs in, or the import path), each optionally
    ``LABEL=NAME``. A plugin is told the damage exactly if it needs a location, nothing
    otherwise."""
    from testbed.estimation.plugins import PluginError, build_settings  # noqa: PLC0415
    from testbed.estimation.plugins import resolve as resolve_plugin  # noqa: PLC0415

    tables, labels = [], []
    for item in names:
        label, eq, name = item.rpartition("=") if "=" in item.split(":")[0] else ("", "", item)
        if eq and not label.strip():
            raise InputError(f"--estimator {item!r}: an empty label before '=' (LABEL=NAME)")
        if name in _BUILTIN_TABLES:
            table = {"formulation": name, "label": label or name, **_BUILTIN_TABLES[name]}
        else:
            try:
                plugin = resolve_plugin(name, [search], BUILTIN_ESTIMATORS)
                build_settings(plugin, {})  # its defaults: a benchmark gives it no settings
            except PluginError as exc:
                raise InputError(f"--estimator {item!r}: {exc}" + (
                    " (a benchmark flies an estimator on its settings' defaults: give every "
                    "field one)" if exc.key != "formulation" else "")) from None  # fmt: skip
            table = {"formulation": name, "label": label or name.rsplit(":", 1)[-1],
                     "python_path": str(search.resolve())}  # fmt: skip
            if not plugin.cls.needs_location:
                table["prior"] = {"mode": "none"}
        if table["label"] in labels:
            raise InputError(f"--estimator {item!r}: label {table['label']!r} given twice "
                             "(name them LABEL=NAME)")  # fmt: skip
        labels.append(table["label"])
        tables.append(table)
    return tables


def _toml(data: dict[str, Any]) -> str:
    """A scenario's data as TOML (scalars and inline tables in tables, arrays of tables):
    what the suite's scenario and the [[filter]] tables hold."""
    top = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict | list)
           or (isinstance(v, list) and not all(isinstance(x, dict) for x in v))]  # fmt: skip
    parts = ["\n".join(top) + "\n"]
    for k, v in data.items():
        if isinstance(v, dict):
            parts.append(f"[{k}]\n" + "".join(f"{kk} = {_toml_value(x)}\n" for kk, x in v.items()))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            parts += [f"[[{k}]]\n" + "".join(f"{kk} = {_toml_value(x)}\n" for kk, x in t.items())
                      for t in v]  # fmt: skip
    return "\n".join(parts)


def case_scenario(suite: Suite, case: Case, level: str, tables: list[dict[str, Any]]) -> str:
    """The scenario file of one run: the suite's flight with the case's damage and onset,
    the turbulence level and the estimators' [[filter]] tables."""
    data = TomlSource.read(suite.scenario).data
    data["name"] = f"{case.name}-{level}"
    data["description"] = f"suite {suite.version} ({suite.hash}): {case.description}, {level}"
    data["damage"] = dict(case.damage)
    data.setdefault("sixdof", {})["turbulence"] = level
    data["filter"] = tables
    return f"# testbed benchmark, suite {suite.version} ({suite.hash})\n" + _toml(data)


def write_campaign(suite: Suite, tables: list[dict[str, Any]], pairs: list[tuple[Case, str]],
                   out: Path) -> Path:  # fmt: skip
    """The benchmark's scenario files (one per case and turbulence, ``cases/CASE@LEVEL.toml``)
    and its campaign file in ``out``; returns the campaign file."""
    cases = out / "cases"
    cases.mkdir(parents=True, exist_ok=True)
    names = []
    for case, level in pairs:
        name = f"{case.name}@{level}"
        (cases / f"{name}.toml").write_text(case_scenario(suite, case, level, tables),
                                            encoding="utf-8")  # fmt: skip
        names.append(name)
    lines = [f"# testbed benchmark, suite {suite.version} ({suite.hash})",
             f"scenario = {_toml_value([f'cases/{n}.toml' for n in names])}",
             f"seeds = {_toml_value(list(suite.seeds))}", ""]  # fmt: skip
    camp = out / "campaign.toml"
    camp.write_text("\n".join(lines), encoding="utf-8")
    return camp


def _suite_of(out: Path) -> tuple[str, str] | None:
    """The suite (version, hash) whose benchmark wrote ``out``: its scores.json's, else its
    campaign file's header (a benchmark killed before scoring); None if neither is there.
    InputError if they are there but unreadable."""
    scores, camp = out / "scores.json", out / "campaign.toml"
    try:
        if scores.is_file():
            suite = json.loads(scores.read_text(encoding="utf-8"))["suite"]
            return str(suite["version"]), str(suite["hash"])
        if camp.is_file():
            head = camp.read_text(encoding="utf-8").partition("\n")[0]
            version, _, digest = head.removeprefix("# testbed benchmark, suite ").partition(" (")
            if head.startswith("# testbed benchmark, suite ") and digest.endswith(")"):
                return version, digest[:-1]
            raise ValueError(f"its first line {head!r} is not a benchmark's")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        name = scores.name if scores.is_file() else camp.name
        raise InputError(f"--out {out}: its {name} is not a benchmark's ({exc}): give "
                         "another folder") from None  # fmt: skip
    return None


# what a benchmark writes in its folder, each a folder (True) or a file
_OWN = {"cases": True, "campaign": True, "campaign.toml": False, "scores.json": False,
        "scores.md": False, "scores-force.png": False}  # fmt: skip


def check_out(suite: Suite, out: Path) -> None:
    """InputError unless ``out`` can take this suite's benchmark: a folder (or none yet),
    not holding the results of another suite or suite version (a score table compares
    one suite's runs; docs/benchmark.md, "Version and hash"), nor, without a benchmark's
    scores or campaign file, other files (a folder of something else), nor a folder where
    the benchmark writes a file or the reverse."""
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: not a folder")
    if not out.is_dir():
        return
    found = _suite_of(out)
    if found is not None and found != (suite.version, suite.hash):
        raise InputError(f"--out {out}: holds the results of suite {found[0]} (hash "
                         f"{found[1]}), not of suite {suite.version} ({suite.hash}): give "
                         "another --out (default benchmarks/SUITE)")  # fmt: skip
    check_folder_writable(out, f"--out {out}")  # before the runs, not at the scores
    check_own_names(out, _OWN, f"--out {out}", "the benchmark")
    try:
        foreign = sorted(p.name for p in out.iterdir()
                         if p.name not in _OWN and not p.name.startswith("."))  # fmt: skip
    except OSError as exc:
        raise InputError(f"--out {out}: cannot read the folder ({exc.strerror})") from None
    if found is None and foreign:
        shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5
                                           else "")  # fmt: skip
        raise InputError(f"--out {out}: not a benchmark's folder (no scores.json or "
                         f"campaign.toml) and it holds {shown}: give another --out (default "
                         "benchmarks/SUITE)")  # fmt: skip


def check_cases(suite: Suite, tables: list[dict[str, Any]], pairs: list[tuple[Case, str]]) -> None:
    """InputError, before anything is written, unless each selected run's scenario reads
    and its damage fits the truth's lattice (the campaign's own check, ``resolve_case``)
    with the onset within the flight: an error in a case's damage names the suite file and
    the case's line, one in the suite's flight its scenario file's."""
    import tempfile  # noqa: PLC0415

    from testbed.experiment.campaign import resolve_case  # noqa: PLC0415
    from testbed.experiment.scenario import read_scenario  # noqa: PLC0415

    read_scenario(suite.scenario)  # the flight alone first: its errors at its own lines
    with tempfile.TemporaryDirectory(prefix="testbed-suite-") as tmp:
        for case, level in pairs:
            text = case_scenario(suite, case, level, tables)
            path = Path(tmp) / f"{case.name}@{level}.toml"
            path.write_text(text, encoding="utf-8")
            head = text.splitlines().index("[damage]") + 1  # the table's lines in the file
            try:
                scn = resolve_case(path, {})
            except InputError as exc:
                if exc.line is not None and head <= exc.line <= head + len(case.damage):
                    raise InputError(f"case {case.name!r}: {exc.reason}", suite.path,
                                     case.line) from None  # fmt: skip
                raise InputError(f"case {case.name!r} in {level} turbulence: {exc.reason}",
                                 suite.path) from None  # fmt: skip
            end = scn.duration
            if math.isfinite(scn.damage_onset) and end is not None and scn.damage_onset >= end:
                raise InputError(f"case {case.name!r}: onset_s = {scn.damage_onset:g}: expected "
                                 f"before the flight's end ({end:g} s, {suite.scenario.name}): "
                                 'a damaged case\'s damage must happen ("never": an undamaged '
                                 "case)", suite.path, case.line)  # fmt: skip


def run_benchmark(suite: Suite, estimators: list[str], out: Path, *, only: list[str] | None,
                  workers: int | None, search: Path, progress: bool = False):  # fmt: skip  # noqa: ANN201
    """Fly the suite's selected runs with the estimators into ``out`` (module docstring)
    and write the scores; returns (campaign outcome, scores)."""
    from testbed.experiment.campaign import load_campaign, run_campaign  # noqa: PLC0415

    tables = estimator_tables(estimators, search)
    pairs = suite.select(only)
    check_out(suite, out)
    check_cases(suite, tables, pairs)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {out}: cannot write ({exc.strerror or exc})") from None
    campaign = load_campaign(write_campaign(suite, tables, pairs, out))
    outcome = run_campaign(campaign, out / "campaign", workers=workers, progress=progress)
    scores = score(suite, [t["label"] for t in tables], out)
    return outcome, scores


# -- scores ---------------------------------------------------------------------------------
def _num(v: Any) -> float | None:
    if v is None or isinstance(v, bool):
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _norm(row: dict, prefix: str, keys: str) -> float | None:
    vals = [_num(row.get(f"{prefix}.{k}")) for k in keys]
    return None if any(v is None for v in vals) else math.sqrt(sum(v * v for v in vals))


def run_scores(row: dict, label: str, within_s: float) -> dict[str, Any]:
    """One run's figures for one estimator (docs/benchmark.md, "Scores")."""
    status = row.get(f"{label}.status")
    out: dict[str, Any] = {"status": status if isinstance(status, str) else None,
                           "error": row.get(f"{label}.error")}  # fmt: skip
    injected = bool(row.get("damage.injected"))
    onset = _num(row.get("damage.onset_s"))
    detected = _num(row.get(f"{label}.detected_at_s"))
    out["t_detect_s"] = (None if detected is None or onset is None or not injected
                         or detected < onset else detected - onset)  # fmt: skip
    out["false_alarm"] = detected is not None and (
        not injected or (onset is not None and detected < onset)
    )
    out["detects"] = f"{label}.detected_at_s" in row
    if isinstance(row.get(f"{label}.identified.kind"), str):
        v = judge(row, label, IsolationCriteria(within_s=within_s))
        out.update({"identified": v["identified"], "true": v["true"], "success": v["success"],
                    "t_isolate_s": v["t_isolate_s"], "size_error": v["size_error"],
                    "station_error_m": v["station_error_m"]})  # fmt: skip
        if not injected and v["identified"] != "none":
            out["false_alarm"] = True
    elif _num(row.get(f"{label}.theta_final")) is not None:
        true = _num(row.get(f"{label}.theta_true")) or 0.0
        out["size_error"] = _num(row.get(f"{label}.theta_final")) - (true if injected else 0.0)
    out["force_rms_N"] = _norm(row, f"{label}.rms_force_error_N", "LDS")
    out["moment_rms_Nm"] = _norm(row, f"{label}.rms_moment_error_Nm", "lmn")
    env = _num(row.get(f"{label}.envelope.final.v_min_pct"))
    out["envelope_vmin_error_pct"] = None if env is None else abs(env)
    wall = _num(row.get(f"{label}.wall_s_per_step"))
    out["us_per_sample"] = None if wall is None else wall * 1e6
    return out


def _median(values: list) -> float | None:
    v = sorted(x for x in values if x is not None)
    if not v:
        return None
    n = len(v)
    return v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2])


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """An estimator's score over its runs (docs/benchmark.md, "Scores")."""
    ok = [r for r in runs if r["status"] not in (None, "failed")]
    judged = [r for r in ok if "success" in r and r["true"] != "none"]
    k = sum(r["success"] for r in judged)
    undamaged = [r for r in ok if r.get("damaged") is False]
    fa = sum(r["false_alarm"] for r in undamaged)
    damaged = [r for r in ok if r.get("damaged")]
    det = [r for r in damaged if r["t_detect_s"] is not None]
    return {
        "runs": len(runs),
        "failed": len(runs) - len(ok),
        "identification": None if not judged else {
            "runs": len(judged), "success": k, "rate": k / len(judged),
            "ci95": list(wilson(k, len(judged)))},
        "detected": None if not any(r["detects"] for r in ok) else {
            "runs": len(damaged), "detected": len(det),
            "rate": len(det) / len(damaged) if damaged else None,
            "ci95": list(wilson(len(det), len(damaged)))},
        "t_detect_median_s": _median([r["t_detect_s"] for r in damaged]),
        "t_isolate_median_s": _median([r.get("t_isolate_s") for r in damaged]),
        "size_abs_error_median_panels": _median(
            [abs(r["size_error"]) for r in damaged if r.get("size_error") is not None]),
        "station_abs_error_median_m": _median(
            [abs(r["station_error_m"]) for r in damaged if r.get("station_error_m") is not None]),
        "force_rms_median_N": _median([r["force_rms_N"] for r in ok]),
        "moment_rms_median_Nm": _median([r["moment_rms_Nm"] for r in ok]),
        "envelope_vmin_error_median_pct": _median([r["envelope_vmin_error_pct"] for r in damaged]),
        "false_alarms": None if not any(r["detects"] or "success" in r for r in ok) else {
            "runs": len(undamaged), "false": fa, "ci95": list(wilson(fa, len(undamaged)))},
    }  # fmt: skip


def score(suite: Suite, labels: list[str], out: Path) -> dict:
    """Score the benchmark in ``out`` (the runs of its campaign file, by run id: rows of
    other estimator sets in the same folder are not mixed in) and write ``scores.json``,
    ``scores.md`` and ``scores-*.png`` there; returns the scores. A run is named
    ``CASE@LEVEL`` (``#SEED`` appended when the suite has several seeds). The figures that
    measure time (µs per sample) are kept apart (``timing``): they vary by machine and load,
    the rest reproduce number for number."""
    import pandas as pd  # noqa: PLC0415

    from testbed.experiment.campaign import load_campaign  # noqa: PLC0415

    tasks = load_campaign(out / "campaign.toml").tasks
    results = out / "campaign" / "results.parquet"
    rows = pd.read_parquet(results).to_dict("records") if results.is_file() else []
    by_id = {str(r["run_id"]): r for r in rows}
    several = len(suite.seeds) > 1
    names = [t.scenario + (f"#{t.seed}" if several else "") for t in tasks]
    estimators: dict[str, Any] = {}
    timing: dict[str, Any] = {}
    missing = [n for n, t in zip(names, tasks, strict=True) if t.run_id not in by_id]
    for label in labels:
        per_case, runs, us = {}, [], []
        for name, task in zip(names, tasks, strict=True):
            row = by_id.get(task.run_id)
            if row is None:
                continue
            if row.get("status") != "completed":
                r = {"status": "failed", "error": row.get("error"), "detects": False,
                     "false_alarm": False}  # fmt: skip
            else:
                r = run_scores(row, label, suite.within_s)
            r["damaged"] = bool(row.get("damage.injected"))
            us.append(r.pop("us_per_sample", None))
            per_case[name] = r
            runs.append(r)
        estimators[label] = {"overall": summarise(runs), "cases": per_case}
        timing[label] = {"us_per_sample_median": _median(us)}
    scores = {
        "suite": {"version": suite.version, "hash": suite.hash, "runs": names,
                  "complete": not missing, "missing": missing},
        "estimators": estimators,
        "timing": timing,
    }  # fmt: skip
    write_json(out / "scores.json", scores)
    (out / "scores.md").write_text("\n".join(score_lines(scores)) + "\n", encoding="utf-8")
    _plots(scores, out)
    return scores


def _f(v: float | None, fmt: str, scale: float = 1.0) -> str:
    return "–" if v is None else format(v * scale, fmt)


def _rate(d: dict | None, key: str = "rate", k: str = "success") -> str:
    if d is None or d.get("runs", 0) == 0 or d.get(key) is None:
        return "–"
    lo, hi = d["ci95"]
    return f"{d[k]}/{d['runs']} {d[key]:.0%} ({lo:.0%}..{hi:.0%})"


def score_lines(scores: dict) -> list[str]:
    """The score table in Markdown (the main table reproduces; the cost table is
    measured)."""
    s = scores["suite"]
    lines = [f"# Benchmark scores: suite {s['version']} (hash {s['hash']})", "",
             f"{len(s['runs'])} runs" + ("" if s["complete"] else
                                         f"; MISSING {len(s['missing'])}: "
                                         f"{', '.join(s['missing'])}"),
             "",
             "| estimator | runs (failed) | identified (95 % CI) | detected (95 % CI) | "
             "t detect s | t isolate s | size err panels | station err m | force RMS kN | "
             "moment RMS kN·m | envelope V_min err % | false alarms (95 % CI) |",
             "|" + "---|" * 12]  # fmt: skip
    for label, e in scores["estimators"].items():
        o = e["overall"]
        fa = o["false_alarms"]
        fa_cell = "–"
        if fa is not None and fa["runs"]:
            lo, hi = fa["ci95"]
            fa_cell = f"{fa['false']}/{fa['runs']} ({lo:.0%}..{hi:.0%})"
        lines.append("| " + " | ".join([
            label, f"{o['runs']} ({o['failed']})", _rate(o["identification"]),
            _rate(o["detected"], "rate", "detected"),
            _f(o["t_detect_median_s"], ".2f"), _f(o["t_isolate_median_s"], ".2f"),
            _f(o["size_abs_error_median_panels"], ".1f"),
            _f(o["station_abs_error_median_m"], ".2f"),
            _f(o["force_rms_median_N"], ".2f", 1e-3), _f(o["moment_rms_median_Nm"], ".1f", 1e-3),
            _f(o["envelope_vmin_error_median_pct"], ".1f"), fa_cell]) + " |")  # fmt: skip
    lines += ["", "Medians over the runs (errors: absolute; times from the onset). Cost, "
              "measured on this machine (varies with the machine and its load):", "",
              "| estimator | µs per sample (median) |", "|---|---|"]  # fmt: skip
    for label, t in scores["timing"].items():
        lines.append(f"| {label} | {_f(t['us_per_sample_median'], '.0f')} |")
    labels = list(scores["estimators"])
    lines += ["", "Per run: force RMS kN / time to detect s / identified (✓ judged right, ✗ "
              "wrong, – none); ! failed", "", "| run | " + " | ".join(labels) + " |",
              "|" + "---|" * (len(labels) + 1)]  # fmt: skip
    for name in s["runs"]:
        cells = [name]
        for label in labels:
            r = scores["estimators"][label]["cases"].get(name)
            if r is None or r["status"] == "failed":
                cells.append("!" if r is not None else "missing")
                continue
            mark = "–" if "success" not in r else "✓" if r["success"] else "✗"
            cells.append(f"{_f(r.get('force_rms_N'), '.2f', 1e-3)} / "
                         f"{_f(r.get('t_detect_s'), '.2f')} / {mark}")  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    failed = [(label, name, r.get("error")) for label, e in scores["estimators"].items()
              for name, r in e["cases"].items() if r["status"] == "failed"]  # fmt: skip
    if failed:
        lines += ["", "Failed runs:", ""]
        lines += [f"- {label} in {name}: {err}" for label, name, err in failed]
    return lines


def _plots(scores: dict, out: Path) -> None:
    """``scores-force.png``: each estimator's force RMS per case (kN)."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    runs = scores["suite"]["runs"]
    fig, ax = plt.subplots(figsize=(max(6.0, 0.3 * len(runs)), 4.0))
    positive = False
    for label, e in scores["estimators"].items():
        ys = [e["cases"].get(n, {}).get("force_rms_N") for n in runs]
        ys = [math.nan if y is None else y / 1e3 for y in ys]
        positive |= any(y > 0 for y in ys)
        ax.plot(range(len(runs)), ys, "o-", label=label, ms=3)
    ax.set_xticks(range(len(runs)), runs, rotation=90, fontsize=6)
    ax.set_ylabel("force RMS error (kN)")
    if positive:  # (none: every estimator failed or estimates no loads)
        ax.set_yscale("log")
    ax.set_title(f"suite {scores['suite']['version']} ({scores['suite']['hash']})")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "scores-force.png", dpi=110)
    plt.close(fig)
