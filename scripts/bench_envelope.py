"""The envelope's cost: a whole envelope (trim map of 24 speeds with the bank, climb and roll
limits at each, the minimum speeds), the headline figures alone and the live refresh (the
same on the live envelope's coarser grid), for
the undamaged transport and the paper's tip and hole, medians over repeats; against the
baseline measured in the same run: one JSBSim brute-force level trim
(:meth:`~testbed.flight.sixdof.SixDofAircraft.trim`) against one fast-model trim.

    python scripts/bench_envelope.py [--repeats 7] [--json]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time

import numpy as np

from testbed.common.units import KNOT
from testbed.experiment.performance import LIVE_CONFIG, flight_environment
from testbed.experiment.scenario import load_scenario
from testbed.experiment.truth import shared_system
from testbed.flight.airframe import AirframeAero
from testbed.flight.envelope import envelope, envelope_points
from testbed.flight.jsbsim_host import JSBSimHost
from testbed.flight.sixdof import SixDofAircraft
from testbed.flight.trim_model import LEVEL, TrimModel


def median_s(fn, repeats: int) -> float:  # noqa: ANN001
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)

    tip = load_scenario("sixdof-tip")
    system = shared_system(tip.geometry, (1, 1), None)
    aero = AirframeAero(system)
    t0 = time.perf_counter()
    env = flight_environment("transport", tip.altitude, tuple(system.ref_point.tolist()))
    env_s = time.perf_counter() - t0
    cases = {"undamaged": np.ones(system.n, dtype=bool)}
    for name in ("sixdof-tip", "sixdof-hole"):
        keep = np.ones(system.n, dtype=bool)
        keep[load_scenario(name).damage.resolve(system.lattice).removed] = False
        cases[name.removeprefix("sixdof-")] = keep
    speed = 250 * KNOT
    rows = {}
    for name, keep in cases.items():
        model = TrimModel(aero, keep, env)
        envelope(model)  # compile and warm the configuration caches
        rows[name] = {
            "envelope_s": median_s(lambda m=model: envelope(m), args.repeats),
            "points_s": median_s(lambda m=model: envelope_points(m, speed), args.repeats),
            "live_refresh_s": median_s(
                lambda m=model: envelope_points(m, speed, config=LIVE_CONFIG), args.repeats
            ),
        }
    model = TrimModel(aero, cases["undamaged"], env)
    ac = SixDofAircraft(JSBSimHost(), aero)
    fast = median_s(lambda: model.trim(LEVEL, speed), 5 * args.repeats)
    brute = median_s(lambda: ac.trim(speed, tip.altitude), args.repeats)
    out = {
        "machine": f"{platform.machine()}, {platform.python_version()}",
        "environment_measurement_s": env_s,
        "cases": rows,
        "trim_fast_s": fast,
        "trim_jsbsim_s": brute,
        "jsbsim_over_fast": brute / fast,
    }
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"{'case':<10} {'envelope (24 speeds) s':>24} {'headline figures s':>20} "
          f"{'live refresh s':>16}")  # fmt: skip
    for name, r in rows.items():
        print(f"{name:<10} {r['envelope_s']:24.3f} {r['points_s']:20.4f} "
              f"{r['live_refresh_s']:16.4f}")  # fmt: skip
    print(f"one level trim: fast model {fast * 1e3:.3f} ms, JSBSim brute force "
          f"{brute * 1e3:.1f} ms ({brute / fast:.0f}x); thrust/mass from JSBSim once "
          f"{env_s:.2f} s")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
