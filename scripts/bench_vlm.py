"""Benchmark of the vortex-lattice core (a benchmark, not a test).

Measures, for the paper wing panelled at 200, 800 and 3200 panels (20x5, 40x10, 80x20 per
semispan):

* fresh solve: geometry → lattice → influence matrices → LU → circulation basis → forces;
* re-solve: a new flight condition (α, β, rates) on the existing, factorised geometry;
* baseline, in the same run: scipy's LU factorisation of the same n × n matrix, so that the
  figures can be read against this machine's speed at the moment (shared VMs drift);
* AeroSandbox's ``VortexLatticeMethod`` on the same 200-panel wing (flat plate, 20 × 5
  uniform panels per semispan), interleaved with the package's fresh solve, when AeroSandbox
  is installed (it is not a dependency: ``pip install aerosandbox``).

The fresh solves run in a process that has loaded the compiled influence kernels, as every
simulation and campaign worker has; a process that has not (a command-line solve) builds
lattices of up to 500 panels with the numpy form of the same formulas, timed here first
("fresh, numpy path") at 200 panels, before anything loads numba.

Reports medians over repeats (and the spread), and the ratio of fresh to re-solve measured
in the same run. Usage::

    python scripts/bench_vlm.py [--json] [--repeats N] [--sizes 200,800,3200]
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import math
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from testbed.vlm.lattice import build_lattice
from testbed.vlm.readers import load_geometry
from testbed.vlm.system import FlightCondition, VLMSystem

WING = Path(__file__).resolve().parents[1] / "aircraft" / "paper-wing.toml"
PANELLING = {200: (20, 5), 800: (40, 10), 3200: (80, 20)}


def wing_geometry(n_panels: int):
    """The paper wing with the panel count scaled (strips per semispan x chordwise)."""
    n_span, n_chord = PANELLING[n_panels]
    g = load_geometry(WING)
    surf = g.surfaces[0]
    secs = (dataclasses.replace(surf.sections[0], n_span=n_span),) + surf.sections[1:]
    surf = dataclasses.replace(surf, sections=secs, n_chord=n_chord)
    return dataclasses.replace(g, surfaces=(surf,))


def fresh_solve(geom, fc: FlightCondition) -> float:
    system = VLMSystem(build_lattice(geom))
    return system.coefficients(system.solve_full(), fc).CL


def aerosandbox_solver(geom):
    """A function running AeroSandbox's VLM on the (single-surface, two-section, flat,
    mirrored) wing of ``geom`` at α = 6°, uniform spacing, the panel counts of ``geom``;
    returns (function, CL). None when AeroSandbox is not installed."""
    try:
        import aerosandbox as asb  # noqa: PLC0415 (optional, not a dependency)
    except ImportError:
        return None
    surf = geom.surfaces[0]
    foil = asb.Airfoil("naca0012")  # symmetric: its mean line, which the VLM uses, is flat
    wing = asb.Wing(symmetric=True, xsecs=[
        asb.WingXSec(xyz_le=list(sec.le), chord=sec.chord, airfoil=foil)
        for sec in surf.sections])  # fmt: skip
    ref = geom.reference
    plane = asb.Airplane(wings=[wing], s_ref=ref.area, c_ref=ref.chord, b_ref=ref.span,
                         xyz_ref=list(ref.point))  # fmt: skip
    op = asb.OperatingPoint(velocity=100.0, alpha=6.0)

    def run() -> float:
        return asb.VortexLatticeMethod(
            plane, op, spanwise_resolution=surf.sections[0].n_span,
            chordwise_resolution=surf.n_chord, spanwise_spacing_function=np.linspace,
            chordwise_spacing_function=np.linspace).run()["CL"]  # fmt: skip

    return run, float(run())


def timed(fn, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--repeats", type=int, default=0, help="0: automatic per size")
    ap.add_argument("--sizes", default="200,800,3200")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    fc = FlightCondition(alpha=math.radians(6))
    rng = np.random.default_rng(0)
    conds = [
        FlightCondition(alpha=math.radians(a), beta=math.radians(b), pb2v=p, qc2v=q, rb2v=r)
        for a, b, p, q, r in zip(
            rng.uniform(-5, 12, 64),
            rng.uniform(-5, 5, 64),
            *rng.uniform(-0.05, 0.05, (3, 64)),
            strict=True,
        )
    ]
    results = []
    extra = {}
    if 200 in sizes:  # the numpy path, before anything in this process loads numba
        geom = wing_geometry(200)
        if "numba" not in sys.modules:
            fresh_solve(geom, fc)
            numpy_path = timed(lambda: fresh_solve(geom, fc), args.repeats or 30)
            extra["fresh_numpy_path_200_median_s"] = statistics.median(numpy_path)
    import testbed.vlm.kernels  # noqa: F401, PLC0415 (the compiled kernels, as a simulation)

    if 200 in sizes:
        asb = aerosandbox_solver(wing_geometry(200))
        if asb is not None:
            run_asb, cl_asb = asb
            geom = wing_geometry(200)
            fresh_solve(geom, fc)
            ours, theirs = [], []
            for _ in range(args.repeats or 30):  # interleaved: the VM's drift cancels
                ours += timed(lambda g=geom: fresh_solve(g, fc), 1)
                theirs += timed(run_asb, 1)
            extra["aerosandbox_200"] = {
                "fresh_median_s": statistics.median(ours),
                "aerosandbox_median_s": statistics.median(theirs),
                "aerosandbox_over_fresh": statistics.median(theirs) / statistics.median(ours),
                "CL": fresh_solve(geom, fc),
                "CL_aerosandbox": cl_asb,
            }
    for n in sizes:
        geom = wing_geometry(n)
        fresh_solve(geom, fc)  # warm-up
        reps = args.repeats or {200: 50, 800: 10, 3200: 3}.get(n, 3)
        fresh = timed(lambda g=geom: fresh_solve(g, fc), reps)
        system = VLMSystem(build_lattice(geom))
        basis = system.solve_full()
        # machine baseline in the same run: LU factorisation of this n x n influence matrix
        lu = timed(lambda a=system.aic: sla.lu_factor(a, check_finite=False), max(reps, 5))
        cycle = itertools.cycle(conds)

        def resolve(s=system, b=basis, c=cycle):
            s.coefficients(b, next(c))

        resolve()
        re = timed(resolve, 2000 if n <= 800 else 500)
        results.append(
            {
                "n_panels": system.n,
                "fresh_median_s": statistics.median(fresh),
                "fresh_min_s": min(fresh),
                "fresh_max_s": max(fresh),
                "fresh_repeats": reps,
                "resolve_median_s": statistics.median(re),
                "resolve_min_s": min(re),
                "resolve_repeats": len(re),
                "fresh_over_resolve": statistics.median(fresh) / statistics.median(re),
                "baseline_lu_median_s": statistics.median(lu),
                "fresh_over_lu": statistics.median(fresh) / statistics.median(lu),
            }
        )
    meta = {
        "machine": f"{platform.machine()}, {platform.processor() or 'cpu'}, "
        f"{__import__('os').cpu_count()} cores",
        "python": platform.python_version(),
        "numpy": np.__version__,
    }
    if args.json:
        print(json.dumps({"meta": meta, "results": results, **extra}, indent=2))
        return
    print(f"VLM benchmark  ({meta['machine']}, Python {meta['python']}, numpy {meta['numpy']})")
    print(
        f"{'panels':>7} {'fresh solve':>14} {'re-solve':>12} {'fresh/re':>9} "
        f"{'LU alone':>12} {'fresh/LU':>9}"
    )
    for r in results:
        print(
            f"{r['n_panels']:>7} {r['fresh_median_s'] * 1e3:11.2f} ms "
            f"{r['resolve_median_s'] * 1e6:9.1f} us {r['fresh_over_resolve']:9.0f} "
            f"{r['baseline_lu_median_s'] * 1e3:9.2f} ms {r['fresh_over_lu']:9.1f}"
        )
    if "fresh_numpy_path_200_median_s" in extra:
        print(f"200 panels, fresh, numpy path (no numba loaded): "
              f"{extra['fresh_numpy_path_200_median_s'] * 1e3:.2f} ms")  # fmt: skip
    a = extra.get("aerosandbox_200")
    if a is None:
        print("AeroSandbox not installed: no comparison (pip install aerosandbox)")
    else:
        print(f"200 panels against AeroSandbox's VortexLatticeMethod, interleaved: fresh "
              f"{a['fresh_median_s'] * 1e3:.2f} ms, AeroSandbox "
              f"{a['aerosandbox_median_s'] * 1e3:.2f} ms: {a['aerosandbox_over_fresh']:.1f}x; "
              f"CL {a['CL']:.8f} and {a['CL_aerosandbox']:.8f}")  # fmt: skip


if __name__ == "__main__":
    main()
