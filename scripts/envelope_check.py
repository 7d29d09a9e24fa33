"""The fast envelope against brute force: the same envelope points found with the JSBSim
six-DOF trim (:meth:`~testbed.flight.sixdof.SixDofAircraft.trim`: straight, turning and
full-throttle) on the same airframe model, and edge flights — JSBSim held 20 s under the
inner loop just inside and just outside a computed limit (docs/envelope.md,
"Brute force").

    python scripts/envelope_check.py [--cases undamaged,tip,hole] [--json]

Brute force searches with the JSBSim trim alone: a speed grid every 5 m/s brackets each
minimum speed, bank steps of 5° bracket each maximum bank, then bisection; the margins of a
JSBSim trim are judged as the fast model judges its own (the strip c_l at the JSBSim
state, the surfaces' travel, throttle, α). Acceptance: speeds within 2 %, banks within 1°.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from testbed.common.units import KNOT
from testbed.experiment.performance import flight_environment
from testbed.experiment.scenario import load_scenario
from testbed.experiment.truth import shared_system
from testbed.flight.airframe import AirframeAero
from testbed.flight.envelope import envelope_points
from testbed.flight.jsbsim_host import JSBSimHost
from testbed.flight.sixdof import SixDofAircraft, Trim, TrimError
from testbed.flight.trim_model import CLIMB, LEVEL, SURFACES, TURN, StallModel, TrimModel, TrimPoint

ALT = 3000.0
V_REF = 250 * KNOT
CLIMB_SPEEDS = (100.0, 150.0)
HALVINGS = 14


def as_point(t: Trim, mode: int) -> TrimPoint:
    """A JSBSim trim as the fast model's TrimPoint (for its margins)."""
    d = t.deflections
    v = np.array([t.alpha, t.beta, t.phi, t.gamma, t.throttle, d["elevator"], d["aileron"],
                  d["rudder"]])  # fmt: skip
    return TrimPoint(mode, t.speed, v, 0.0, t.turn_rate, np.array(t.rates), t.residual, True, 0)


def as_trim(p: TrimPoint, damaged: bool) -> Trim:
    """A fast-model trim as a JSBSim start (for edge flights outside a limit, where JSBSim
    has no trim: its actuators and engines then clip what the trim asks)."""
    return Trim(p.speed, ALT, p.gamma, p.alpha, p.phi, p.throttle, p.deflections, p.residual,
                0, beta=p.beta, rates=tuple(p.rates.tolist()), turn_rate=p.turn_rate,
                damaged=damaged)  # fmt: skip


class BruteForce:
    """Envelope points from JSBSim trims (module docstring)."""

    def __init__(self, ac: SixDofAircraft, model: TrimModel, damaged: bool):
        self.ac, self.model, self.damaged = ac, model, damaged
        self.trims = 0

    def margin(self, keys: tuple[str, ...], **kw) -> float:
        self.trims += 1
        try:
            t = self.ac.trim(kw.pop("speed"), ALT, damaged=self.damaged, **kw)
        except TrimError:
            return -1.0  # α or throttle outside their range, or no trim at all
        mode = TURN if "bank" in kw else (CLIMB if "throttle" in kw else LEVEL)
        m = self.model.margins(as_point(t, mode))
        return min(m[k] for k in keys)

    def min_speed(self, keys: tuple[str, ...]) -> float:
        """As the fast model defines it: the crossing of ``keys`` with α in the lattice's
        range (a JSBSim trim outside it is a TrimError); NaN if the α range ends first."""
        grid = np.arange(60.0, 200.1, 5.0)
        ok = [self.margin(keys, speed=float(v)) >= 0.0 for v in grid]
        if not any(ok) or ok[0]:
            return math.nan
        k = len(ok) - 1 - ok[::-1].index(False)  # the fastest infeasible speed
        lo, hi = float(grid[k + 1]), float(grid[k])  # inside, outside
        for _ in range(HALVINGS):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if self.margin(keys, speed=mid) >= 0.0 else (lo, mid)
        if "alpha" not in keys and self.margin(keys, speed=hi - 1e-3) == -1.0:
            return math.nan  # no JSBSim trim just outside: the α range, not ``keys``
        return 0.5 * (lo + hi)

    def max_bank(self, speed: float, side: float) -> float:
        keys = ("stall", *SURFACES, "throttle", "alpha")
        phi = 0.0
        while phi < 80.0:
            nxt = min(phi + 5.0, 80.0)
            if self.margin(keys, speed=speed, bank=side * math.radians(nxt)) < 0.0:
                lo, hi = phi, nxt
                for _ in range(HALVINGS):
                    mid = 0.5 * (lo + hi)
                    inside = self.margin(keys, speed=speed, bank=side * math.radians(mid)) >= 0
                    lo, hi = (mid, hi) if inside else (lo, mid)
                return math.radians(0.5 * (lo + hi))
            phi = nxt
        return math.radians(80.0)

    def climb(self, speed: float) -> float:
        self.trims += 1
        return self.ac.trim(speed, ALT, damaged=self.damaged, throttle=1.0).gamma


def compare_case(name: str, removed: np.ndarray, aero: AirframeAero, env) -> dict:  # noqa: ANN001
    keep = np.ones(aero.system.n, dtype=bool)
    keep[removed] = False
    model = TrimModel(aero, keep, env)
    ac = SixDofAircraft(JSBSimHost(), aero)
    damaged = removed.size > 0
    if damaged:
        ac.set_damage(removed, onset=0.0)
    t0 = time.perf_counter()
    fast = envelope_points(model, V_REF)
    fast_s = time.perf_counter() - t0
    climb_fast = [model.trim(CLIMB, v, throttle=1.0).gamma for v in CLIMB_SPEEDS]
    bf = BruteForce(ac, model, damaged)
    t0 = time.perf_counter()
    brute = {
        "v_min_aero_mps": bf.min_speed(("stall", "alpha")),
        "v_min_control_mps": bf.min_speed(SURFACES),
        "bank_max_left_deg": math.degrees(bf.max_bank(V_REF, -1.0)),
        "bank_max_right_deg": math.degrees(bf.max_bank(V_REF, 1.0)),
        **{f"climb_{v:g}_deg": math.degrees(bf.climb(v)) for v in CLIMB_SPEEDS},
    }
    brute_s = time.perf_counter() - t0
    f = fast.as_dict()
    fastd = {k: f[k] for k in ("v_min_aero_mps", "v_min_control_mps", "bank_max_left_deg",
                               "bank_max_right_deg")}  # fmt: skip
    fastd.update({f"climb_{v:g}_deg": math.degrees(g) for v, g in zip(CLIMB_SPEEDS, climb_fast,
                                                                       strict=True)})  # fmt: skip
    diff = {}
    for k, b in brute.items():
        a = fastd[k]
        diff[k] = 100.0 * (a - b) / b if k.endswith("mps") else a - b
    return {"case": name, "fast": fastd, "jsbsim": brute, "difference": diff,
            "fast_s": fast_s, "jsbsim_s": brute_s, "jsbsim_trims": bf.trims}  # fmt: skip


def edge_flights(removed: np.ndarray, aero: AirframeAero, env) -> list[dict]:  # noqa: ANN001
    """JSBSim held 20 s just inside (3 %, 1°) and just outside the limits the six-DOF model
    can feel — a surface's travel: the control-limited minimum speed, and (stall criterion
    off) the maximum bank at a low speed."""
    keep = np.ones(aero.system.n, dtype=bool)
    keep[removed] = False
    ac = SixDofAircraft(JSBSimHost(), aero)
    ac.set_damage(removed, onset=0.0)
    out = []
    # the stall criterion off: every surface's c_l,max at the model's ceiling
    no_stall = TrimModel(aero, keep, env, StallModel({"Wing": 5.0, "Htail": 5.0, "Fin": 5.0}))
    pts = envelope_points(no_stall, V_REF)
    v_ctrl = pts.v_min_control
    for label, v in (("inside", 1.03 * v_ctrl), ("outside", 0.97 * v_ctrl)):
        p = no_stall.trim(LEVEL, v)
        start = ac.trim(v, ALT, damaged=True) if label == "inside" else as_trim(p, True)
        h = ac.hold(start, 20.0)
        out.append({"limit": f"control-limited minimum speed {v_ctrl:.2f} m/s", "flight": label,
                    "speed_mps": v, "trim_aileron_deg": math.degrees(p.aileron),
                    **h.summary()})  # fmt: skip
    v_low = 1.15 * v_ctrl
    for side, name in ((1.0, "right"), (-1.0, "left")):
        low = envelope_points(no_stall, v_low)
        phi = low.bank_max_right if side > 0 else low.bank_max_left
        limit = low.bank_limit_right if side > 0 else low.bank_limit_left
        if limit not in SURFACES:  # stall and α are criteria the lattice does not fly
            continue
        for label, bank in (
            ("inside", phi - math.radians(1.0)),
            ("outside", phi + math.radians(1.0)),
        ):
            p = no_stall.trim(TURN, v_low, phi=side * bank)
            start = (ac.trim(v_low, ALT, damaged=True, bank=side * bank) if label == "inside"
                     else as_trim(p, True))  # fmt: skip
            h = ac.hold(start, 20.0)
            out.append({"limit": f"max bank {name} {math.degrees(phi):.2f} deg at {v_low:.1f} m/s "
                        f"({limit})", "flight": label, "bank_deg": math.degrees(bank),
                        **h.summary()})  # fmt: skip
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cases", default="undamaged,tip,hole")
    p.add_argument("--no-edges", action="store_true", help="skip the edge flights")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    tip = load_scenario("sixdof-tip")
    system = shared_system(tip.geometry, (1, 1), None)
    aero = AirframeAero(system)
    env = flight_environment("transport", ALT, tuple(system.ref_point.tolist()))
    removed = {"undamaged": np.zeros(0, dtype=int)}
    for name in ("tip", "hole"):
        removed[name] = load_scenario(f"sixdof-{name}").damage.resolve(system.lattice).removed
    results = [compare_case(c, removed[c], aero, env) for c in args.cases.split(",")]
    edges = [] if args.no_edges else edge_flights(removed["tip"], aero, env)
    if args.json:
        print(json.dumps({"cases": results, "edges": edges}, indent=1, default=float))
        return 0
    for r in results:
        print(f"\n{r['case']}: fast {r['fast_s']:.3f} s, JSBSim brute force {r['jsbsim_s']:.1f} s "
              f"({r['jsbsim_trims']} trims)")  # fmt: skip
        print(f"  {'figure':<22} {'fast':>10} {'JSBSim':>10} {'difference':>12}")
        for k, b in r["jsbsim"].items():
            unit = "%" if k.endswith("mps") else "deg"
            print(f"  {k:<22} {r['fast'][k]:10.3f} {b:10.3f} {r['difference'][k]:+11.4f} {unit}")
    for e in edges:
        print(
            f"\nedge: {e['limit']}, {e['flight']}: {e['status']}; on stop "
            f"{ {k: round(v, 2) for k, v in e['time_on_stop_s'].items()} } s, "
            f"max dphi {e['max_dphi_deg']:.2f} deg, dalpha {e['max_dalpha_deg']:.2f} deg"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
