"""Six-DOF validation of the damage estimators (issue: F3 on six-DOF truth): F2 and F3 on
seeded JSBSim runs — tip losses of 3 strips and the paper's hole on either wing, the onset
drawn from the seed in 8–12 s, with and without moderate turbulence — and the undamaged
false-alarm check; F2 on the point-mass truth of the same damages for comparison.

Per group of cases it reports, per filter: how many runs entered ±1 panel of the true size
within the time limit (3 s calm, 8 s in turbulence) and stayed; the median and largest
convergence time; the largest final |θ − θ_true|; the median of the L, D, S RMS errors from
the onset (the estimated model at the true condition against the truth's loads); the median
motion-state NEES over its dimension; and for the undamaged runs the largest θ after the
first 5 s; and the live envelope's largest errors (minimum speed %, bank deg) from the
filter's convergence + 5 s on.

    python scripts/sixdof_validation.py [--seeds 3] [--first-seed 101] [--duration 50]
                                        [--workers 2] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np

from testbed.experiment.scenario import load_scenario
from testbed.experiment.simulate import simulate

# group -> (scenario, turbulence, time limit for ±1 panel in s, what the table calls it)
GROUPS = {
    "tip": ("sixdof-tip", "none", 3.0, "six-DOF, tip, calm"),
    "hole": ("sixdof-hole", "none", 3.0, "six-DOF, hole, calm"),
    "tip-turbulence": ("sixdof-tip", "moderate", 8.0, "six-DOF, tip, moderate turbulence"),
    "hole-turbulence": ("sixdof-hole", "moderate", 8.0, "six-DOF, hole, moderate turbulence"),
    "undamaged": ("sixdof-undamaged", "none", None, "six-DOF, undamaged, calm"),
    "pm-tip": ("flyable-tip", None, 3.0, "point-mass truth, tip"),
    "pm-hole": ("flyable-hole", None, 3.0, "point-mass truth, hole"),
}


def case(group: str, seed: int, duration: float) -> dict:
    """One run: the side and onset drawn from the seed; returns the per-filter figures."""
    name, turbulence, limit, _ = GROUPS[group]
    scn = load_scenario(name)
    rng = np.random.default_rng([seed, 1010])
    side = ("left", "right")[int(rng.integers(2))]
    onset = float(rng.uniform(8.0, 12.0))
    if scn.sixdof is not None:
        scn = replace(scn, sixdof=replace(scn.sixdof, turbulence=turbulence))
        scn = replace(scn, filters=tuple(f for f in scn.filters if f.formulation in ("F2", "F3")))
    else:
        scn = replace(scn, filters=tuple(f for f in scn.filters if f.formulation == "F2"))
    if name != "sixdof-undamaged":
        scn = replace(scn, damage=replace(scn.damage, side=side), damage_onset=onset)
    dur = 60.0 if name == "sixdof-undamaged" else duration
    s = simulate(scn, seed=seed, duration=dur).summary
    out = {"group": group, "seed": seed, "side": side, "onset_s": onset, "status": s["status"],
           "real_time_factor": s["real_time_factor"], "filters": {}}  # fmt: skip
    for label, m in s["filters"].items():
        dim = m.get("nees_state_dimension", 6)
        out["filters"][label] = {
            "t_converge_s": m["t_converge_s"],
            "within_limit": m["t_converge_s"] is not None and limit is not None
            and m["t_converge_s"] <= limit,
            "final_error": abs(m["theta_final"] - m["theta_true"]),
            "rms_force_error_N": m["rms_force_error_N"],
            "nees_over_dim": None if m["nees_state_mean"] is None else m["nees_state_mean"] / dim,
            "theta_max_after_5s": m.get("theta_max_after_5s"),
            "diverged": m["diverged"],
            # the live envelope's largest errors from t_converge + 5 s on (docs/envelope.md)
            "envelope": ((s.get("envelope") or {}).get("filters", {}).get(label) or {}).get(
                "max_abs_after_converged"),
        }  # fmt: skip
    return out


def summarise(runs: list[dict]) -> dict:
    """Per group and filter: the figures of the module docstring."""
    table: dict = {}
    for r in runs:
        for label, m in r["filters"].items():
            table.setdefault(r["group"], {}).setdefault(label, []).append(m)
    out: dict = {}
    for group, filters in table.items():
        out[group] = {}
        for label, ms in filters.items():
            tc = [m["t_converge_s"] for m in ms if m["t_converge_s"] is not None]
            rms = {k: statistics.median(m["rms_force_error_N"][k] for m in ms) for k in "LDS"}
            nees = [m["nees_over_dim"] for m in ms if m["nees_over_dim"] is not None]
            th5 = [m["theta_max_after_5s"] for m in ms if m["theta_max_after_5s"] is not None]
            out[group][label] = {
                "runs": len(ms),
                "within_limit": sum(m["within_limit"] for m in ms),
                "t_converge_median_s": statistics.median(tc) if tc else None,
                "t_converge_max_s": max(tc) if len(tc) == len(ms) else None,
                "final_error_max": max(m["final_error"] for m in ms),
                "rms_force_error_median_N": rms,
                "nees_over_dim_median": statistics.median(nees) if nees else None,
                "theta_max_after_5s": max(th5) if th5 else None,
                "diverged": sum(m["diverged"] for m in ms),
                "envelope_v_min_pct_max": _env_max(ms, ("v_min_pct",)),
                "envelope_bank_deg_max": _env_max(ms, ("bank_left_deg", "bank_right_deg")),
            }
    return out


def _env_max(ms: list[dict], keys: tuple[str, ...]) -> float | None:
    """The largest live-envelope error over the runs that have one (None: none has)."""
    v = [max(m["envelope"][k] for k in keys) for m in ms if m.get("envelope")]
    return max(v) if v else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3, help="runs per group")
    ap.add_argument("--first-seed", type=int, default=101, help="seeds first, first + 1, …")
    ap.add_argument("--duration", type=float, default=50.0)
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--groups", default=",".join(GROUPS), help="comma-separated group names")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    groups = [g for g in args.groups.split(",") if g]
    unknown = [g for g in groups if g not in GROUPS]
    if unknown:
        ap.error(f"unknown group {unknown[0]!r}: expected one of {', '.join(GROUPS)}")
    jobs = [(g, args.first_seed + k, args.duration) for g in groups for k in range(args.seeds)]
    with ProcessPoolExecutor(args.workers) as pool:
        runs = list(pool.map(case, *zip(*jobs, strict=True)))
    res = summarise(runs)
    meta = {"machine": f"{platform.machine()}, {os.cpu_count()} cores", "seeds": args.seeds,
            "duration_s": args.duration}  # fmt: skip
    if args.json:
        print(json.dumps({"meta": meta, "summary": res, "runs": runs}, indent=2))
        return
    print(
        "| case | filter | within limit | t_conv median / max (s) | max final error | "
        "L / D / S RMS (kN) | NEES/dim | θ max after 5 s | envelope: v_min % / bank ° |"
    )
    print("|---|---|---|---|---|---|---|---|---|")

    def f(v, fmt="{:.2f}"):
        return "–" if v is None else fmt.format(v)

    for group, filters in res.items():
        for label, m in filters.items():
            r = m["rms_force_error_median_N"]
            print(f"| {GROUPS[group][3]} | {label} | {m['within_limit']}/{m['runs']} | "
                  f"{f(m['t_converge_median_s'])} / {f(m['t_converge_max_s'])} | "
                  f"{m['final_error_max']:.2f} | {r['L'] / 1e3:.2f} / {r['D'] / 1e3:.2f} / "
                  f"{r['S'] / 1e3:.2f} | {f(m['nees_over_dim_median'])} | "
                  f"{f(m['theta_max_after_5s'])} | {f(m['envelope_v_min_pct_max'], '{:.3f}')}"
                  f" / {f(m['envelope_bank_deg_max'], '{:.3f}')} |")  # fmt: skip


if __name__ == "__main__":
    main()
