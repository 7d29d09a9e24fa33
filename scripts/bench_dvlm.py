"""Cost study of the damaged-solution methods (paper Table 2), a benchmark, not a test.

For the paper wing panelled at 200, 800 and 3200 panels and a tip loss of the outer 15 %
of the right semispan (the paper's 3-of-20-strip case, scaled: m = 15, 60, 240 panels; DVLM
neighbourhood 2 rings as in the paper), it measures medians of:

* **new hypothesis, one flight condition** — set-up + solve + forces for one damage set at
  one condition: ``full`` (LU of the damaged system), ``dvlm`` (Eq. 19, 0 and 3 sweeps),
  ``exact`` (Schur-complement update from the undamaged inverse);
* **new hypothesis, basis** — the same, solved for every flight condition at once (what the
  filters cache per damage size);
* **per step** — one flight condition on a cached hypothesis (identical for every method,
  an O(nz²) evaluation), against an undamaged re-solve measured in the same run;
* the one-off undamaged set-up the methods share (influence matrices and LU; the inverse
  used by ``exact``).

Beside them it prints the paper's Table 2 operation counts for the same n, m, k.

    python scripts/bench_dvlm.py [--json] [--sizes 200,800,3200]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_vlm import wing_geometry  # noqa: E402

from testbed.damage.descriptions import TipLoss  # noqa: E402
from testbed.damage.dvlm import MethodOptions, damaged_basis, damaged_solution  # noqa: E402
from testbed.damage.neighbourhood import neighbourhood  # noqa: E402
from testbed.vlm.lattice import build_lattice  # noqa: E402
from testbed.vlm.system import FlightCondition, VLMSystem  # noqa: E402

METHODS = {
    "full": MethodOptions("full"),
    "dvlm": MethodOptions("dvlm", rings=2, sweeps=0),
    "dvlm+3 sweeps": MethodOptions("dvlm", rings=2, sweeps=3),
    "exact": MethodOptions("exact"),
}


def median_time(fn, repeats: int) -> float:
    fn()
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out)


def study(n_panels: int) -> dict:
    reps = {200: 30, 800: 15, 3200: 7}.get(n_panels, 5)
    fc = FlightCondition(alpha=math.radians(6), beta=math.radians(1))
    t0 = time.perf_counter()
    system = VLMSystem(build_lattice(wing_geometry(n_panels)))
    undamaged = system.solve_full()
    t_setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    _ = system.induced_by_inverse
    t_inverse = time.perf_counter() - t0
    d = TipLoss("Wing", "right", span_fraction=0.15).resolve(system.lattice)
    keep = system.keep_mask(d.removed)
    removed = ~keep
    k = int(neighbourhood(system.lattice, removed, 2).sum())
    m = d.size
    n = system.n
    one, basis = {}, {}
    for name, opt in METHODS.items():

        def single(o=opt):
            g, vind = damaged_solution(system, keep, fc, o)
            system.coefficients_of(g, fc, vind)

        def whole(o=opt):
            b = damaged_basis(system, keep, o.method, o.rings, o.sweeps)
            system.coefficients(b, fc)

        one[name] = median_time(single, reps)
        basis[name] = median_time(whole, reps)
    cached = damaged_basis(system, keep, "exact")
    step_damaged = median_time(lambda: system.coefficients(cached, fc), 500)
    step_clean = median_time(lambda: system.coefficients(undamaged, fc), 500)
    return {
        "n": n,
        "m": m,
        "k": k,
        "undamaged_setup_s": t_setup,
        "undamaged_inverse_s": t_inverse,
        "one_condition_s": one,
        "basis_s": basis,
        "per_step_damaged_s": step_damaged,
        "per_step_undamaged_s": step_clean,
        "speedup_exact_vs_full_one_condition": one["full"] / one["exact"],
        "speedup_exact_vs_full_basis": basis["full"] / basis["exact"],
        "table2_ops": {
            "VLM": {"inversion": n**3, "velocities": n**2, "pressures": n, "forces": 3 * n**2},
            "DVLM": {
                "inversion": k**3,
                "velocities": k * (n - m),
                "pressures": n - m,
                "forces": 3 * (n - m) ** 2,
            },
        },
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--sizes", default="200,800,3200")
    args = ap.parse_args()
    rows = [study(int(s)) for s in args.sizes.split(",")]
    meta = {
        "machine": f"{platform.machine()}, {__import__('os').cpu_count()} cores",
        "python": platform.python_version(),
        "numpy": np.__version__,
    }
    if args.json:
        print(json.dumps({"meta": meta, "results": rows}, indent=2))
        return
    print(f"DVLM cost study ({meta['machine']}, Python {meta['python']})")
    print("\nnew damage hypothesis, one flight condition: set-up + solve + forces (ms)")
    print(f"{'n':>5} {'m':>4} {'k':>4} " + " ".join(f"{k:>14}" for k in METHODS) + "  exact gain")
    for r in rows:
        vals = " ".join(f"{1e3 * r['one_condition_s'][k]:14.3f}" for k in METHODS)
        gain = r["speedup_exact_vs_full_one_condition"]
        print(f"{r['n']:>5} {r['m']:>4} {r['k']:>4} {vals}  {gain:9.1f}x")
    print("\nnew damage hypothesis, every flight condition (basis) (ms)")
    for r in rows:
        vals = " ".join(f"{1e3 * r['basis_s'][k]:14.3f}" for k in METHODS)
        print(
            f"{r['n']:>5} {r['m']:>4} {r['k']:>4} {vals}  {r['speedup_exact_vs_full_basis']:9.1f}x"
        )
    print("\nper step on a cached hypothesis vs undamaged re-solve (us)")
    for r in rows:
        a, b = r["per_step_damaged_s"] * 1e6, r["per_step_undamaged_s"] * 1e6
        print(f"{r['n']:>5}  damaged {a:7.1f}  undamaged {b:7.1f}  ratio {a / b:5.2f}")
    print("\none-off undamaged set-up (s): matrices + LU + basis; inverse + its velocities")
    for r in rows:
        print(f"{r['n']:>5}  {r['undamaged_setup_s']:.4f}  {r['undamaged_inverse_s']:.4f}")
    print("\npaper Table 2 operation counts (VLM | DVLM)")
    for r in rows:
        v, d = r["table2_ops"]["VLM"], r["table2_ops"]["DVLM"]
        print(
            f"{r['n']:>5}  inversion {v['inversion']:.2e} | {d['inversion']:.2e}   "
            f"velocities {v['velocities']:.2e} | {d['velocities']:.2e}   "
            f"forces {v['forces']:.2e} | {d['forces']:.2e}"
        )


if __name__ == "__main__":
    main()
