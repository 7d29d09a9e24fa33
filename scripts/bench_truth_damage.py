"""The six-DOF truth's damaged configuration (a benchmark, not a test): the 1184-panel truth
lattice of ``sixdof-tip`` and ``sixdof-hole``, the damaged circulation basis (Γ = G z for
every flight condition and the load forms Q, L: what the truth's loads use; the induced
velocities WG are computed when first asked for, which the truth never does) by

* ``update`` — the low-rank update of the undamaged LU factors (what the truth uses;
  docs/damage.md), the factors already there (the undamaged solution made them);
* ``full`` — a fresh LU of the damaged system (what the truth used before);

and, as the baseline measured in the same run, the LU factorisation of the undamaged
1184 × 1184 influence matrix. Also the truth's start-up on that lattice — a new
``VLMSystem`` (influence matrices), its LU and its undamaged basis — and the first damaged
basis on that new system (as the truth computes it at the onset: nothing cached). Medians
over interleaved repeats of the wall time and of the process's CPU time (all threads: on a
shared machine the wall time also counts the other processes' turns); the largest
difference between the two bases relative to the largest entry (G, WG, Q, L).

    python scripts/bench_truth_damage.py [--repeats 9] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
import scipy.linalg as sla

from testbed.damage.dvlm import damaged_basis
from testbed.experiment.scenario import load_scenario
from testbed.experiment.truth import _truth_lattice, lattice_and_damage
from testbed.vlm.system import VLMSystem


def timed(fn) -> tuple[float, float]:
    """(wall, CPU) seconds of one call."""
    t0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t0, time.process_time() - c0


def study(scenario: str, repeats: int) -> dict:
    scn = load_scenario(scenario)
    system, damage, _ = lattice_and_damage(scn)
    fine, removed = _truth_lattice(scn, system, damage, None)
    keep = fine.keep_mask(removed)
    _ = fine.lu  # the undamaged factors (the truth's undamaged solution makes them)

    def basis(method: str):
        fine.basis_cache.clear()
        return damaged_basis(fine, keep, method)

    names = ("update", "full", "undamaged LU", "start-up", "first update")
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in names}
    basis("update")

    def start_up() -> None:
        fresh[0] = VLMSystem(fine.lattice, fine.core)
        _ = fresh[0].lu
        _ = fresh[0].solve_full().Q

    fresh: list[VLMSystem | None] = [None]
    for _ in range(repeats):  # interleaved, so that the VM's drift cancels
        times["update"].append(timed(lambda: basis("update")))
        times["full"].append(timed(lambda: basis("full")))
        times["undamaged LU"].append(timed(lambda: sla.lu_factor(fine.aic, check_finite=False)))
        times["start-up"].append(timed(start_up))
        times["first update"].append(timed(lambda: damaged_basis(fresh[0], keep, "update")))
        fresh[0] = None
    upd, full = basis("update"), basis("full")
    diff = {k: float(np.abs(getattr(upd, k) - getattr(full, k)).max()
                     / np.abs(getattr(full, k)).max()) for k in ("G", "WG", "Q", "L")}  # fmt: skip
    med = {k: statistics.median(w for w, _ in v) for k, v in times.items()}
    cpu = {k: statistics.median(c for _, c in v) for k, v in times.items()}
    return {"n_panels": fine.n, "removed": int(removed.size), "median_s": med,
            "median_cpu_s": cpu,
            "update_over_lu": med["update"] / med["undamaged LU"],
            "full_over_update": med["full"] / med["update"],
            "startup_over_lu": med["start-up"] / med["undamaged LU"],
            "relative_difference": diff}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=9)
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    res = {s: study(s, a.repeats) for s in ("sixdof-tip", "sixdof-hole")}
    if a.json:
        print(json.dumps(res, indent=2))
        return 0
    print(f"the truth's damaged configuration, medians of {a.repeats} (interleaved)")
    for s, r in res.items():
        m, c = r["median_s"], r["median_cpu_s"]
        d = r["relative_difference"]
        print(f"  {s}: {r['n_panels']} panels, {r['removed']} removed")
        print(f"    update {m['update'] * 1e3:.1f} ms (CPU {c['update'] * 1e3:.1f} ms), "
              f"fresh LU {m['full'] * 1e3:.1f} ms (CPU {c['full'] * 1e3:.1f} ms): "
              f"{r['full_over_update']:.1f}x")  # fmt: skip
        print(
            f"    undamaged LU alone {m['undamaged LU'] * 1e3:.1f} ms (CPU "
            f"{c['undamaged LU'] * 1e3:.1f} ms); update / LU {r['update_over_lu']:.2f}"
        )
        print(f"    first update on a new system {m['first update'] * 1e3:.1f} ms (CPU "
              f"{c['first update'] * 1e3:.1f} ms); start-up (matrices, LU, undamaged basis) "
              f"{m['start-up'] * 1e3:.1f} ms (CPU {c['start-up'] * 1e3:.1f} ms): "
              f"{r['startup_over_lu']:.2f}x the LU")  # fmt: skip
        print(
            f"    |update - fresh| / max: G {d['G']:.1e}, WG {d['WG']:.1e}, Q {d['Q']:.1e}, "
            f"L {d['L']:.1e}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
