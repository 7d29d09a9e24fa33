"""Cost of F4, the identifier, beside the six-DOF truth (a benchmark, not a test;
docs/identification.md, "Cost").

Runs the identification campaigns' scenario (``scripts/campaigns/identify-base.toml``: the
six-DOF transport, a 3-strip right wing-tip loss at 10 s, 25 s, no live envelope) four
ways in one process, interleaved, each after a warm-up run that builds the shared lattices
and F4's load bank (a campaign worker's later runs reuse them): without estimators (the
baseline), with F3 alone (its defaults), with F3 as the campaigns fly it (``bank_detect``:
the bank's onset detector and its rewind; ``angle_corrections``), with F4 alone (told
nothing) and with F4 alone on a 4-panel hole behind mid chord (where it refines its holes
at the detection). Reports medians over repeats of the real-time factor (simulated / wall
seconds of the whole run, set-up included), each estimator's cost per 50 Hz sample, and the
ratio of each run's wall time to the baseline's.

    python scripts/bench_identify.py [--json] [--duration 25] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
import warnings
from dataclasses import replace
from pathlib import Path

from testbed.common.errors import InputWarning
from testbed.experiment.scenario import read_scenario
from testbed.experiment.simulate import simulate

BASE = Path(__file__).resolve().parent / "campaigns" / "identify-base.toml"
HOLE = {"kind": "hole", "surface": "Wing", "side": "right", "centre_strip": 12.5,
        "centre_chord": 3.5, "size": 1.5, "onset_s": 10.0}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--duration", type=float, default=25.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    base = replace(read_scenario(BASE), duration=args.duration)
    by_label = {f.formulation: f for f in base.filters}
    # the campaigns fly F3 with the bank detector and its rewind; F3's default has neither
    f3_bank = replace(by_label["F3"], label="F3-bank")
    f3 = replace(by_label["F3"], settings=replace(by_label["F3"].settings, bank_detect=False,
                                                   angle_corrections=False))  # fmt: skip
    # a hole off mid chord: F4 refines its holes' chordwise positions at the detection
    # (docs/identification.md, "Refinement"), which the tip does not call for
    hole = replace(read_scenario(BASE, {"damage": HOLE}), duration=args.duration)
    cases = {
        "no estimators (baseline)": replace(base, filters=()),
        "F3 alone": replace(base, filters=(f3,)),
        "F3 with bank_detect": replace(base, filters=(f3_bank,)),
        "F4 alone (prior none)": replace(base, filters=(by_label["F4"],)),
        "F4 alone, a hole (refined)": replace(hole, filters=(by_label["F4"],)),
    }
    with warnings.catch_warnings():  # the warm-up ends before the onset, on purpose
        warnings.simplefilter("ignore", InputWarning)
        for scn in cases.values():  # warm-up: lattices, compiled kernels, F4's bank
            simulate(replace(scn, duration=4.0))
    rtf: dict[str, list[float]] = {k: [] for k in cases}
    wall: dict[str, list[float]] = {k: [] for k in cases}
    per: dict[str, list[float]] = {}
    for _ in range(args.repeats):
        for name, scn in cases.items():  # interleaved: a drifting machine hits all alike
            t0 = time.perf_counter()
            s = simulate(scn).summary
            w = time.perf_counter() - t0
            wall[name].append(w)
            rtf[name].append(s["t_end_s"] / w)
            for f, m in s["filters"].items():
                per.setdefault(f"{f} ({name})", []).append(m["wall_s_per_step"])
    bare = statistics.median(wall["no estimators (baseline)"])
    res = {
        name: {
            "real_time_factor_median": statistics.median(rtf[name]),
            "wall_s_median": statistics.median(wall[name]),
            "wall_over_baseline": statistics.median(wall[name]) / bare,
        }
        for name in cases
    }
    res["ms_per_sample_median"] = {f: 1e3 * statistics.median(v) for f, v in per.items()}
    meta = {"machine": f"{platform.machine()}, {os.cpu_count()} cores",
            "python": platform.python_version(), "duration_s": args.duration,
            "repeats": args.repeats}  # fmt: skip
    if args.json:
        print(json.dumps({"meta": meta, "results": res}, indent=1))
        return
    print(f"# F4 beside the six-DOF truth — {meta['machine']}, Python {meta['python']}, "
          f"{args.duration:g} s runs, medians of {args.repeats}")  # fmt: skip
    for name in cases:
        r = res[name]
        ratio = r["wall_over_baseline"]
        print(f"{name:28s} real time x{r['real_time_factor_median']:6.1f}, wall "
              f"{r['wall_s_median']:6.2f} s, x{ratio:.2f} of the baseline")  # fmt: skip
    for f, v in res["ms_per_sample_median"].items():
        print(f"{f}: {v:.3f} ms per 50 Hz sample")


if __name__ == "__main__":
    main()
