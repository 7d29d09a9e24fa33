"""Every benchmark behind a row of the README's performance table, with short repeats (a few
minutes in all), each figure printed beside the README's and flagged when it is more than
1.5x worse — a guard against a silent regression: run it before committing a change that
touches a hot path (a benchmark, not a test; docs/performance.md).

The README's figures are held here (FIGURES) and checked against the README's text first, so
that the two cannot drift apart unnoticed: a README row changed without this table (or the
reverse) is reported and the run stops. Figures that are ratios to a baseline measured in
the same run (start-up against ``import numpy``, the fresh solve against AeroSandbox, the
real-time factor, the parallel efficiency) compare across machines; absolute times only on
this project's 2-core VM, whose speed drifts by up to ~1.5x with the other work on it.

    python scripts/bench_all.py [--only NAME[,NAME]] [--json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / "scripts"
WORSE = 1.5  # a figure this many times worse than the README's is flagged


@dataclass(frozen=True)
class Figure:
    """One README figure: where it is (``row``: text that starts the README table row;
    ``text``: the figure as the README writes it), its value in ``unit``, whether a larger
    value is better, and how to read it from the benchmark's JSON output."""

    label: str
    row: str
    text: str
    value: float
    unit: str
    higher_is_better: bool
    read: Callable[[dict], float]


def _vlm(n: int) -> Callable[[dict], float]:
    return lambda d: next(r for r in d["results"] if r["n_panels"] == n)["fresh_median_s"]


# benchmark name -> (script and short arguments, the figures read from its --json output)
BENCHMARKS: dict[str, tuple[list[str], list[Figure]]] = {
    "vlm": (
        ["bench_vlm.py", "--repeats", "9"],
        [
            Figure(
                "fresh solve, 200 panels",
                "| fresh VLM solve",
                "2.5–5.8 ms",
                5.8e-3,
                "s",
                False,
                _vlm(200),
            ),
            Figure(
                "fresh solve, 3200 panels",
                "| fresh VLM solve",
                "0.79–0.89 s",
                0.89,
                "s",
                False,
                _vlm(3200),
            ),
            Figure(
                "AeroSandbox VortexLatticeMethod / fresh solve, 200 panels",
                "| fresh VLM solve",
                "6.1–8.2×",
                6.1,
                "x",
                True,
                lambda d: d["aerosandbox_200"]["aerosandbox_over_fresh"],
            ),
            Figure(
                "re-solve at a new condition, 200 panels",
                "| re-solve",
                "32 µs",
                32e-6,
                "s",
                False,
                lambda d: d["results"][0]["resolve_median_s"],
            ),
        ],
    ),
    "dvlm": (
        ["bench_dvlm.py", "--sizes", "3200"],
        [
            Figure(
                "new damage hypothesis, exact update, 3200 panels",
                "| new damage hypothesis",
                "20 ms",
                20e-3,
                "s",
                False,
                lambda d: d["results"][0]["one_condition_s"]["exact"],
            ),
        ],
    ),
    "truth-damage": (
        ["bench_truth_damage.py", "--repeats", "5"],
        [
            Figure(
                "truth's damaged configuration (1184 panels, sixdof-tip), update",
                "| six-DOF truth's damaged configuration",
                "7.4 ms",
                7.4e-3,
                "s",
                False,
                lambda d: d["sixdof-tip"]["median_s"]["update"],
            ),
        ],
    ),
    "envelope": (
        ["bench_envelope.py", "--repeats", "3"],
        [
            Figure(
                "whole flight envelope, undamaged",
                "| whole flight envelope",
                "0.10–0.11 s",
                0.10,
                "s",
                False,
                lambda d: d["cases"]["undamaged"]["envelope_s"],
            ),
            Figure(
                "JSBSim trim / fast trim",
                "| whole flight envelope",
                "21×",
                21.0,
                "x",
                True,
                lambda d: d["jsbsim_over_fast"],
            ),
        ],
    ),
    "startup": (
        ["bench_startup.py", "--repeats", "7"],
        [
            Figure(
                "`testbed aero paper-wing --alpha 4` / `import numpy`",
                "| `testbed aero paper-wing --alpha 4` start-up",
                "2.64×",
                2.64,
                "x",
                False,
                lambda d: d["testbed aero paper-wing --alpha 4"]["ratio_to_numpy"],
            ),
        ],
    ),
    "testbed": (
        ["bench_testbed.py", "--repeats", "2"],
        [
            Figure(
                "six-DOF loop, four filters and logs, real-time factor",
                "| six-DOF loop",
                "17.8× and 17.3×",
                17.3,
                "x",
                True,
                lambda d: d["results"]["full loop (4 filters)"]["real_time_factor_median"],
            ),
        ],
    ),
    "identify": (
        ["bench_identify.py", "--repeats", "1"],
        [
            Figure(
                "F4 beside the six-DOF truth, real-time factor",
                "| F4 (the identifier",
                "12.6–17.4× real time",
                15.7,  # the median of the three runs the README quotes
                "x",
                True,
                lambda d: d["results"]["F4 alone (prior none)"]["real_time_factor_median"],
            ),
        ],
    ),
    "campaign": (
        ["bench_campaign.py", "--repeats", "1"],
        [
            Figure(
                "campaign parallel efficiency, 1 vs 2 workers",
                "| campaign of 16",
                "90–93 %",
                0.90,
                "",
                True,
                lambda d: d["parallel_efficiency"],
            ),
        ],
    ),
    "campaign-command": (
        ["bench_campaign.py", "--whole-command", "--repeats", "1"],
        [
            Figure(
                "whole `testbed campaign` command, 8 runs of 20 s, parallel efficiency",
                "| campaign of 16",
                "0.50 in 3 interleaved pairs",
                0.50,
                "",
                True,
                lambda d: d["parallel_efficiency"],
            ),
        ],
    ),
}


def readme_problems(readme: str) -> list[str]:
    """The figures whose README row is missing or no longer writes them as held here."""
    rows = [line for line in readme.splitlines() if line.startswith("| ")]
    out = []
    for _, figures in BENCHMARKS.values():
        for f in figures:
            row = next((r for r in rows if r.startswith(f.row)), None)
            if row is None:
                out.append(f"no README row starting {f.row!r} ({f.label})")
            elif f.text not in row:
                out.append(f"the README row {f.row!r} no longer has {f.text!r} ({f.label})")
    return out


def run(script: list[str]) -> dict:
    cmd = [sys.executable, str(SCRIPTS / script[0]), *script[1:], "--json"]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(script)} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout)


def verdict(f: Figure, got: float) -> tuple[float, bool]:
    """(how many times worse than the README, flagged)."""
    worse = f.value / got if f.higher_is_better else got / f.value
    return worse, worse > WORSE


def show(value: float, unit: str) -> str:
    if unit == "s":
        for scale, name in ((1.0, "s"), (1e-3, "ms"), (1e-6, "µs")):
            if abs(value) >= scale or scale == 1e-6:
                return f"{value / scale:.3g} {name}"
    if unit == "x":
        return f"{value:.3g}×"
    return f"{value:.3g}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--only", default="", help="comma-separated benchmark names: "
                   + ", ".join(BENCHMARKS))  # fmt: skip
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    problems = readme_problems((ROOT / "README.md").read_text(encoding="utf-8"))
    if problems:
        print("scripts/bench_all.py and the README disagree; update FIGURES or the README:",
              *problems, sep="\n  ")  # fmt: skip
        return 2
    names = [n for n in a.only.split(",") if n] or list(BENCHMARKS)
    unknown = set(names) - set(BENCHMARKS)
    if unknown:
        p.error(f"unknown benchmark(s) {sorted(unknown)}: expected {', '.join(BENCHMARKS)}")
    results, flagged = [], 0
    for name in names:
        script, figures = BENCHMARKS[name]
        t0 = time.perf_counter()
        data = run(script)
        took = time.perf_counter() - t0
        for f in figures:
            try:
                got = float(f.read(data))
            except (KeyError, StopIteration):  # e.g. AeroSandbox not installed
                results.append({"benchmark": name, "figure": f.label, "readme": f.text,
                                "measured": None})  # fmt: skip
                if not a.json:
                    print(f"{f.label:<66} README {f.text:>8}  measured: not available")
                continue
            worse, flag = verdict(f, got)
            flagged += flag
            results.append({"benchmark": name, "figure": f.label, "readme": f.text,
                            "measured": got, "unit": f.unit, "times_worse": worse,
                            "flagged": flag})  # fmt: skip
            if not a.json:
                mark = f"  <-- {worse:.2f}x worse than the README" if flag else ""
                print(f"{f.label:<66} README {f.text:>8}  measured {show(got, f.unit):>8}"
                      f"{mark}")  # fmt: skip
        if not a.json:
            print(f"  ({name}: {' '.join(script)}, {took:.0f} s)")
    if a.json:
        print(json.dumps({"results": results, "flagged": flagged}, indent=1))
    else:
        print(f"{flagged} figure(s) more than {WORSE}x worse than the README" if flagged
              else f"no figure more than {WORSE}x worse than the README")  # fmt: skip
    return 1 if flagged else 0


if __name__ == "__main__":
    sys.exit(main())
