"""Real-time factor of the six-DOF testbed loop (a benchmark, not a test).

Runs the built-in ``sixdof-tip`` scenario (JSBSim at 100 Hz + full VLM loads of the 1184-panel
truth lattice with the lag fix + inner loop + the point-mass sensors at 20 Hz and the six-DOF
sensors at 50 Hz + the four filters F1-heavy, F1-light, F2 (20 Hz) and F3 (50 Hz), with
logs) and, as the baseline measured in the same run, the same scenario without estimators.
Reports medians over repeats of the real-time factor (simulated / wall seconds of the
whole run, set-up and trim included), the filters' cost per measurement step, and the ratio
of the two runs' wall times.

    python scripts/bench_testbed.py [--json] [--duration 30] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
import warnings
from dataclasses import replace

from testbed.common.errors import InputWarning
from testbed.experiment.scenario import load_scenario
from testbed.experiment.simulate import simulate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    base = replace(load_scenario("sixdof-tip"), duration=args.duration)
    cases = {f"full loop ({len(base.filters)} filters)": base,
             "no estimators (baseline)": replace(base, filters=())}  # fmt: skip
    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        with warnings.catch_warnings():  # the warm-up ends before the onset, on purpose
            warnings.simplefilter("ignore", InputWarning)
            simulate(replace(base, duration=2.0), out_dir=f"{tmp}/warm", plots=False)
        for name, scn in cases.items():
            rtf, per = [], {}
            for k in range(args.repeats):
                t0 = time.perf_counter()
                s = simulate(scn, out_dir=f"{tmp}/{k}", plots=False).summary
                rtf.append(s["t_end_s"] / (time.perf_counter() - t0))
                for f, m in s["filters"].items():
                    per.setdefault(f, []).append(m["wall_s_per_step"])
            res[name] = {
                "real_time_factor_median": statistics.median(rtf),
                "real_time_factor_all": rtf,
                "filter_ms_per_step_median": {
                    f: 1e3 * statistics.median(v) for f, v in per.items()
                },  # fmt: skip
            }
    full, bare = (res[k]["real_time_factor_median"] for k in cases)
    res["ratio"] = {"wall_full_over_baseline": bare / full}
    meta = {"machine": f"{platform.machine()}, {os.cpu_count()} cores",
            "python": platform.python_version(), "duration_s": args.duration,
            "repeats": args.repeats}  # fmt: skip
    if args.json:
        print(json.dumps({"meta": meta, "results": res}, indent=2))
        return
    print(f"six-DOF testbed, {args.duration:g} s of flight, median of {args.repeats} "
          f"({meta['machine']}, Python {meta['python']})")  # fmt: skip
    for name in cases:
        r = res[name]
        extra = ", ".join(f"{f} {v:.2f} ms" for f, v in r["filter_ms_per_step_median"].items())
        print(f"  {name:<28} {r['real_time_factor_median']:6.1f}x real time  {extra}")
    print(f"  the loop with estimators takes {res['ratio']['wall_full_over_baseline']:.2f}x the "
          "wall time of the loop without")  # fmt: skip


if __name__ == "__main__":
    main()
