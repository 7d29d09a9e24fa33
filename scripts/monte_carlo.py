"""Monte-Carlo runs of a scenario's estimators over many noise seeds (point-mass truth).

For each scenario and seed it runs the truth with the scenario's filters (``--only F2``
keeps the F2 ones) and reports per filter: the steady-state (t ≥ 10 s) RMS errors of L, D,
S, the mean NEES of the motion states, divergences; and for F2 how many runs reached and
*stayed* within ±1 panel of the true damage size within 10 s, the convergence times
(median, max), and the mean and largest θ error after 10 s.

    python scripts/monte_carlo.py [--scenarios flyable-tip,flyable-hole] [--seeds 20]
                                  [--duration 30] [--only F2] [--q 0.02] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
from dataclasses import replace

import numpy as np
from tqdm import tqdm

from testbed.experiment.scenario import load_scenario
from testbed.experiment.simulate import simulate


def one(scn, seed: int) -> dict:
    """One seed's figures per filter, from the in-memory result (no files)."""
    result = simulate(scn, seed=seed)
    res = {}
    for label, m in result.summary["filters"].items():
        est = result.estimates[label]
        late = est.t >= 10.0
        f_rms = {k: float(np.sqrt(np.mean(est[f"{k}_err_N"][late] ** 2))) for k in "LDS"}
        r = {
            "rms_force_error_after_10s_N": f_rms,
            "nees_state_mean": m["nees_state_mean"],
            "diverged": m["diverged"],
        }
        if "theta_panels" in est:
            th_err = est.theta_panels[late] - m["theta_true"]
            r |= {
                "t_converge_s": m["t_converge_s"],
                "theta_final": m["theta_final"],
                "theta_mean_error_after_10s": float(th_err.mean()),
                "theta_max_abs_error_after_10s": float(th_err.abs().max()),
            }
        res[label] = r
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="flyable-tip,flyable-hole")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--only", default=None, help="keep only filters of this formulation")
    ap.add_argument("--q", type=float, default=None, help="override F2 q_param")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    table = {}
    for name in args.scenarios.split(","):
        scn = load_scenario(name)
        fs = tuple(f for f in scn.filters if args.only in (None, f.formulation))
        if args.q is not None:
            fs = tuple(
                replace(f, settings=replace(f.settings, q_param=args.q))
                if f.formulation == "F2" else f
                for f in fs
            )  # fmt: skip
        scn = replace(scn, filters=fs, duration=args.duration)
        runs = [one(scn, s) for s in tqdm(range(1, args.seeds + 1), desc=name)]
        for label in runs[0]:
            rs = [r[label] for r in runs]
            row = {
                "runs": len(rs),
                "rms_force_error_after_10s_N": {
                    k: statistics.mean(r["rms_force_error_after_10s_N"][k] for r in rs)
                    for k in "LDS"
                },
                "nees_state_mean": statistics.mean(r["nees_state_mean"] for r in rs),
                "diverged": int(sum(r["diverged"] for r in rs)),
            }
            if "t_converge_s" in rs[0]:
                tc = [r["t_converge_s"] for r in rs]
                done = [t for t in tc if t is not None]
                row |= {
                    "within_1_panel_by_10s": int(sum(t is not None and t <= 10 for t in tc)),
                    "t_converge_median_s": statistics.median(done) if done else None,
                    "t_converge_max_s": max(done) if len(done) == len(tc) else None,
                    "theta_mean_error_after_10s": statistics.mean(
                        r["theta_mean_error_after_10s"] for r in rs
                    ),
                    "theta_max_abs_error_after_10s": max(
                        r["theta_max_abs_error_after_10s"] for r in rs
                    ),
                }
            table[f"{name}/{label}"] = row
    if args.json:
        print(json.dumps(table, indent=2))
        return
    print(f"{args.seeds} seeds, {args.duration:g} s runs; force errors are RMS over t >= 10 s")
    print(f"{'case':<26} {'L rms kN':>9} {'D rms kN':>9} {'S rms kN':>9} {'NEES':>7} "
          f"{'div':>4} {'ok<=10s':>8} {'t_conv med':>10} {'max':>6} {'mean err':>9} "
          f"{'max|err|':>9}")  # fmt: skip
    nan = float("nan")
    for k, v in table.items():
        f = v["rms_force_error_after_10s_N"]
        line = (f"{k:<26} {f['L'] / 1e3:9.2f} {f['D'] / 1e3:9.2f} {f['S'] / 1e3:9.2f} "
                f"{v['nees_state_mean']:7.1f} {v['diverged']:4d}")  # fmt: skip
        if "within_1_panel_by_10s" in v:
            med, mx = v["t_converge_median_s"], v["t_converge_max_s"]
            line += (f" {v['within_1_panel_by_10s']:>4}/{v['runs']:<3} "
                     f"{med if med is not None else nan:10.2f} {mx if mx is not None else nan:6.2f}"
                     f" {v['theta_mean_error_after_10s']:9.2f}"
                     f" {v['theta_max_abs_error_after_10s']:9.2f}")  # fmt: skip
        print(line)


if __name__ == "__main__":
    main()
