"""The exported JSBSim aircraft against the callback-flown one (docs/jsbsim-export.md).

Flight A flies the six-DOF truth's pieces as ``SixDofTruth`` builds them (the scenario's
finer truth lattice, ``AirframeAero(..., method="full")``, the JSBSim host with the
scenario's dt and lag fix) with the damage present from t = 0: trimmed damaged, then the
inner loop tracks the scenario's information-enhancing commands, the loads from the
Python callback. Flight B exports that damaged airframe (``export_jsbsim``) and flies it
in stock JSBSim (no callback), started in flight A's starting state (attitude, velocity,
rates, altitude; the trim's throttle and surfaces, settled actuators) under an inner loop
with the same gains and effectiveness and the same commands. Printed: the largest |Δh|,
|ΔV|, |Δφ| over the run per damage (exit status 1 if a 30 s run misses the acceptance
figure), the table form's load error along flight A's trajectory and, with ``--errors
N``, its coefficient errors over the flight range; the figure shows both flights and
their differences.

    python scripts/export_check.py [--damage tip|hole|none|all] [--duration 30]
                                   [--mass-loss] [--no-lag-fix] [--errors 400]
                                   [--export-dir DIR] [--out scripts/figures/export-check.png]
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from testbed.common.errors import InputError
from testbed.experiment.scenario import default_inputs, load_scenario
from testbed.experiment.truth import _truth_lattice, lattice_and_damage
from testbed.flight.airframe import WING_AREAL_MASS, AirframeAero, AirState
from testbed.flight.inner_loop import InnerLoop
from testbed.flight.inputs import InputSchedule, information_enhancing
from testbed.flight.jsbsim_export import (
    ExportedAircraft,
    ExportGrid,
    export_jsbsim,
    model_coefficients,
)
from testbed.flight.jsbsim_host import HostState, JSBSimHost, LoadsCallback
from testbed.flight.sixdof import SURFACES, SixDofAircraft, Trim

SCENARIOS = {"tip": "sixdof-tip", "hole": "sixdof-hole", "none": "sixdof-undamaged"}
ACCEPT = {"h": 5.0, "V": 0.5, "phi": 1.0}  # m, m/s, deg over 30 s
FIGURE = Path(__file__).resolve().parent / "figures" / "export-check.png"


@dataclass
class Flights:
    """Both flights of one damage: per step t (s), altitude (m), airspeed (m/s), bank (rad)
    — columns of ``a`` (callback) and ``b`` (exported) — and what was exported."""

    damage: str
    a: np.ndarray
    b: np.ndarray
    trim: Trim
    exported: ExportedAircraft
    removed: int
    lost_mass: float
    load_error: np.ndarray  # (steps, 6) table form − model along flight A, N and N·m
    loads: np.ndarray  # (steps, 6) the model's loads along flight A
    seconds: dict[str, float]
    aero: AirframeAero | None = None  # the truth lattice's airframe (flight A)
    keep: np.ndarray | None = None  # its keep-mask
    conditions: list | None = None  # flight A's (V, ρ, α, β, aero rates, surfaces) per step
    start: dict[str, float] | None = None  # |B − A| of the starting states (SI, rad)

    def max_diff(self) -> dict[str, float]:
        """Largest |Δh| (m), |ΔV| (m/s), |Δφ| (deg) over the flights."""
        d = np.abs(self.a[:, 1:4] - self.b[:, 1:4])
        return {"h": float(d[:, 0].max()), "V": float(d[:, 1].max()),
                "phi": math.degrees(float(d[:, 2].max()))}  # fmt: skip


def start_like(host: JSBSimHost, s: HostState, trim: Trim) -> HostState:
    """Start an aircraft with its own aerodynamics in flight A's starting state ``s``: its
    attitude, Earth-relative body velocity, body rates and altitude as JSBSim's initial
    condition (Euler angles first, then the velocities, which keeps them exactly), the
    trim's throttle and surface commands, engines at steady state, actuators settled
    0.5 s — as :meth:`SixDofAircraft.start_from` started flight A."""
    host.set_initial_state(s.altitude, (s.phi, s.theta, s.psi), s.velocity_body, s.rates)
    return host.start(trim.throttle, tuple(trim.deflections[k] for k in SURFACES), None)


def fly(host: JSBSimHost, s: HostState, loop: InnerLoop, inputs: InputSchedule, steps: int,
        loads: LoadsCallback | None = None,
        log: Callable[[HostState], None] | None = None) -> np.ndarray:  # fmt: skip
    """``steps`` steps from ``s`` under the inner loop tracking ``inputs`` (α, β, φ), the
    loads from ``loads`` (None: the aircraft's own), ``log`` called with each new state;
    rows (t, altitude m, airspeed m/s, bank rad), the start first."""
    rows = [(s.t, s.altitude, s.speed, s.phi)]
    for _ in range(steps):
        u = inputs(s.t)
        c = loop.commands(s, u[0], u[1], u[2], host.dt)
        host.set_surface_commands(c["elevator"], c["aileron"], c["rudder"])
        s = host.step(loads)
        rows.append((s.t, s.altitude, s.speed, s.phi))
        if log is not None:
            log(s)
    return np.array(rows)


def compare_flights(
    damage: str,
    duration: float = 30.0,
    out_dir: Path | None = None,
    mass_loss: bool = False,
    grid: ExportGrid | None = None,
    lag_fix: bool | None = None,
    log_loads: bool = True,
) -> Flights:
    """Flights A and B of the module docstring for ``damage`` (tip, hole, none); the
    exported aircraft in ``out_dir`` (overwritten; default: a temporary folder, removed
    once JSBSim has read it), on ``grid``; flight A
    with the scenario's lag fix unless ``lag_fix`` says otherwise; with ``log_loads`` the
    table form's load error along flight A."""
    if damage not in SCENARIOS:
        raise InputError(f"damage {damage!r}: expected one of {', '.join(SCENARIOS)}")
    seconds = {}
    t0 = time.perf_counter()
    scn = load_scenario(SCENARIOS[damage])
    spec = scn.sixdof
    system, resolved, _ = lattice_and_damage(scn)
    truth_system, removed = _truth_lattice(scn, system, resolved, None)
    if damage == "none":
        removed = removed[:0]
    aero = AirframeAero(truth_system, method="full")
    lag = spec.lag_fix if lag_fix is None else lag_fix
    ac = SixDofAircraft(JSBSimHost(spec.aircraft, dt=spec.dt, lag_fix=lag), aero)
    if removed.size:
        ac.set_damage(removed, onset=0.0, areal_mass=WING_AREAL_MASS if mass_loss else 0.0)
    trim = ac.trim(scn.speed, scn.altitude, scn.gamma, scn.heading, damaged=removed.size > 0)
    eff = ac.effectiveness(trim)
    if scn.inputs is None:  # as SixDofTruth: the probing inputs around the six-DOF trim
        inputs = information_enhancing(trim.alpha, trim.throttle, trim.speed)
    else:
        inputs = default_inputs(scn, trim.speed, trim.throttle)
    steps = int(round(duration / spec.dt))
    seconds["setup_and_trim"] = time.perf_counter() - t0

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(out_dir) if out_dir is not None else Path(tmp)
        ex = export_jsbsim(aero, ac.keep_damaged, root, name=f"transport-{damage}",
                           lost_mass_kg=ac.lost_mass, lost_centroid_m=ac.lost_centroid,
                           grid=grid, force=True)  # fmt: skip
        seconds["export"] = ex.seconds
        host_b = JSBSimHost(ex.name, aircraft_root=ex.root, dt=spec.dt, lag_fix=spec.lag_fix,
                            external_loads=False)  # fmt: skip

    err, model, conditions = [], [], []

    def log(s: HostState) -> None:  # the table form along flight A
        conditions.append((s.speed, s.density, s.alpha, s.beta, s.aero_rates, s.surfaces))
        ld = ac.last_loads
        f, m = ex.tables.loads(AirState.from_host(s))
        truth = np.concatenate([ld.force, ld.moment])
        err.append(np.concatenate([f, m]) - truth)
        model.append(truth)

    t0 = time.perf_counter()
    start_a = ac.start_from(trim, scn.heading)
    a = fly(ac.host, start_a, InnerLoop(eff, trim.deflections), inputs, steps, ac.loads,
            log if log_loads else None)  # fmt: skip
    seconds["flight_a"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    start_b = start_like(host_b, start_a, trim)
    b = fly(host_b, start_b, InnerLoop(eff, trim.deflections), inputs, steps)
    seconds["flight_b"] = time.perf_counter() - t0
    keys = ("altitude", "speed", "alpha", "beta", "phi", "theta", "psi", "thrust")
    start = {k: abs(getattr(start_b, k) - getattr(start_a, k)) for k in keys}
    # headings as angles: each host keeps ψ continuous from its own first reading, so one
    # may start at 2π − ε where the other reads −ε (the hole's trim, heading just left of
    # north: a difference of 2π that is none)
    start["psi"] = abs(math.remainder(start_b.psi - start_a.psi, 2.0 * math.pi))
    start["accel"] = float(np.max(np.abs(np.subtract(start_b.accel_body, start_a.accel_body))))
    return Flights(damage, a, b, trim, ex, int(removed.size), ac.lost_mass,
                   np.array(err).reshape(-1, 6), np.array(model).reshape(-1, 6), seconds,
                   aero, ac.keep_damaged, conditions, start)  # fmt: skip


def exact_form(aero: AirframeAero, keep: np.ndarray, ex: ExportedAircraft, alpha: float,
               beta: float, hat: tuple[float, float, float],
               deflections: dict[str, float]) -> np.ndarray:  # fmt: skip
    """The exported form's coefficients without interpolation: each term of
    docs/jsbsim-export.md evaluated from the model at the point itself (C0, the exact rate
    derivatives, the single-control increments at β = 0 and their β slope by the grid's
    central difference) — the table form minus its interpolation error."""
    refs, still = ex.tables.refs, (0.0, 0.0, 0.0)
    zero = dict.fromkeys(deflections, 0.0)
    c0, dhat = model_coefficients(aero, keep, refs, alpha, beta, still, zero)
    out = c0 + dhat @ np.asarray(hat)
    g = ex.grid
    db = math.radians(g.control_beta_step_deg) if g.control_beta else None
    for name, d in deflections.items():
        one = dict(zero, **{name: d})

        def inc(b: float, one=one) -> np.ndarray:
            return (model_coefficients(aero, keep, refs, alpha, b, still, one)[0]
                    - model_coefficients(aero, keep, refs, alpha, b, still, zero)[0])  # fmt: skip

        out += inc(0.0)
        if db is not None:
            out += beta * (inc(db) - inc(-db)) / (2 * db)
    return out


# the cases of docs/jsbsim-export.md, "Errors" (form_errors draws the points)
ALL = ["elevator", "aileron", "rudder"]
CASES = {
    "base: α, β off-grid": dict(beta=True),
    "rates ±0.1 rad/s": dict(beta=True, rates=True),
    "elevator, β = 0": dict(controls=["elevator"]),
    "aileron, β = 0": dict(controls=["aileron"]),
    "rudder, β = 0": dict(controls=["rudder"]),
    "elevator, β ±5°": dict(beta=True, controls=["elevator"]),
    "aileron, β ±5°": dict(beta=True, controls=["aileron"]),
    "rudder, β ±5°": dict(beta=True, controls=["rudder"]),
    "all three, β = 0": dict(controls=ALL),
    "combined, full travel": dict(beta=True, rates=True, controls=ALL),
    "combined, 1/4 travel": dict(beta=True, rates=True, controls=ALL, fraction=0.25),
}


def form_errors(aero: AirframeAero, keep: np.ndarray, ex: ExportedAircraft, speed: float,
                n: int = 1000, seed: int = 1) -> dict[str, dict[str, np.ndarray]]:  # fmt: skip
    """Per case of :data:`CASES` (α uniform in −4..12°, β in ±5° where drawn, rates in ±0.1
    rad/s at ``speed``, deflections uniform over the travel, or its ``fraction``), the
    largest |error| of (CX, CY, CZ, Cl, Cm, Cn) over ``n`` draws: ``total`` table form −
    model, ``neglected`` exact form − model (the cross terms left out), ``interpolation``
    table form − exact form."""
    rng = np.random.default_rng(seed)
    s, b, c = ex.tables.refs
    out = {}
    for label, case in CASES.items():
        tot, neg, itp = (np.zeros(6) for _ in range(3))
        for _ in range(n):
            alpha = math.radians(rng.uniform(-4.0, 12.0))
            beta = math.radians(rng.uniform(-5.0, 5.0)) if case.get("beta") else 0.0
            w = rng.uniform(-0.1, 0.1, 3) if case.get("rates") else np.zeros(3)
            hat = (w[0] * b / (2 * speed), w[1] * c / (2 * speed), w[2] * b / (2 * speed))
            f = case.get("fraction", 1.0)
            defl = dict.fromkeys(aero.lattice_controls, 0.0)
            for name in case.get("controls", ()):
                lo, hi = ex.control_ranges[name]
                defl[name] = f * rng.uniform(lo, hi)
            model = model_coefficients(aero, keep, ex.tables.refs, alpha, beta, hat, defl)[0]
            form = exact_form(aero, keep, ex, alpha, beta, hat, defl)
            table = ex.tables.coefficients(alpha, beta, hat, defl)
            tot = np.maximum(tot, np.abs(table - model))
            neg = np.maximum(neg, np.abs(form - model))
            itp = np.maximum(itp, np.abs(table - form))
        out[label] = {"total": tot, "neglected": neg, "interpolation": itp}
    return out


def plot(results: list[Flights], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    for k, (label, unit, scale) in enumerate((("altitude", "m", 1.0),
                                              ("airspeed", "m/s", 1.0),
                                              ("bank", "deg", math.degrees(1.0)))):  # fmt: skip
        for r in results:
            (line,) = ax[k, 0].plot(r.a[:, 0], r.a[:, k + 1] * scale, label=f"{r.damage}: callback")
            ax[k, 0].plot(r.b[:, 0], r.b[:, k + 1] * scale, "--", color=line.get_color(),
                          label=f"{r.damage}: exported")  # fmt: skip
            ax[k, 1].plot(r.a[:, 0], (r.b[:, k + 1] - r.a[:, k + 1]) * scale,
                          color=line.get_color(), label=r.damage)  # fmt: skip
        ax[k, 0].set_ylabel(f"{label} ({unit})")
        ax[k, 1].set_ylabel(f"Δ {label} ({unit})")
        ax[k, 1].axhline(0.0, color="0.7", lw=0.5)
    ax[0, 0].legend(fontsize=7)
    ax[0, 1].legend(fontsize=7)
    ax[0, 0].set_title("both flights (dashed: exported)", fontsize=9)
    ax[0, 1].set_title("exported − callback", fontsize=9)
    for a in ax[-1]:
        a.set_xlabel("t (s)")
    fig.suptitle("Exported JSBSim aircraft vs callback-flown run (same damage, inner loop, "
                 "commands)")  # fmt: skip
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def print_errors(results: list[Flights], n: int) -> None:
    """The table of :func:`form_errors` per damage (coefficients × 10⁴)."""
    print("\ntable form − model, max |error| × 1e4 over the flight range (α −4..12°, "
          f"{n} points per case): total / neglected terms / interpolation")  # fmt: skip
    for r in results:
        t0 = time.perf_counter()
        errs = form_errors(r.aero, r.keep, r.exported, r.trim.speed, n)
        print(f"\n{r.damage} ({time.perf_counter() - t0:.1f} s)")
        print(
            f"{'case':24s} " + " ".join(f"{c:>17s}" for c in ("CX", "CY", "CZ", "Cl", "Cm", "Cn"))
        )
        for label, e in errs.items():
            cells = (f"{1e4 * e['total'][k]:5.1f}/{1e4 * e['neglected'][k]:4.1f}/"
                     f"{1e4 * e['interpolation'][k]:4.1f}" for k in range(6))  # fmt: skip
            print(f"{label:24s} " + " ".join(f"{c:>17s}" for c in cells))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--damage", choices=[*SCENARIOS, "all"], default="all")
    ap.add_argument("--duration", type=float, default=30.0, help="seconds (default 30)")
    ap.add_argument(
        "--mass-loss",
        action="store_true",
        help=f"the removed panels' mass leaves too ({WING_AREAL_MASS:.1f} kg/m²)",
    )
    ap.add_argument(
        "--no-lag-fix",
        action="store_true",
        help="fly the callback run without the host's lag fix (docs/jsbsim.md)",
    )
    ap.add_argument(
        "--export-dir",
        type=Path,
        help="keep the exported aircraft in this JSBSim root (overwritten)",
    )
    ap.add_argument("--out", type=Path, default=FIGURE, help="figure (PNG)")
    ap.add_argument(
        "--errors",
        type=int,
        default=0,
        metavar="N",
        help="also measure the table form's coefficient errors over the flight "
        "range with N random points per case (docs/jsbsim-export.md)",
    )
    args = ap.parse_args(argv)
    if not (math.isfinite(args.duration) and 0.0 < args.duration <= 600.0):
        ap.error(f"--duration {args.duration}: expected 0 < s <= 600")
    damages = list(SCENARIOS) if args.damage == "all" else [args.damage]
    results = []
    print(f"{'damage':8s} {'panels':>6s} {'lost kg':>7s} {'max|dh| m':>10s} {'max|dV| m/s':>12s}"
          f" {'max|dphi| deg':>14s}  {'export s':>8s}  {'A s':>5s} {'B s':>5s}")  # fmt: skip
    for d in damages:
        r = compare_flights(d, args.duration, args.export_dir, args.mass_loss,
                            lag_fix=False if args.no_lag_fix else None)  # fmt: skip
        results.append(r)
        m = r.max_diff()
        print(f"{d:8s} {r.removed:6d} {r.lost_mass:7.1f} {m['h']:10.3f} {m['V']:12.4f} "
              f"{m['phi']:14.4f}  {r.seconds['export']:8.2f}  {r.seconds['flight_a']:5.2f} "
              f"{r.seconds['flight_b']:5.2f}")  # fmt: skip
    print("\ntable form − model along flight A: max |error| (force N, moment N·m), and the "
          "largest |load|")  # fmt: skip
    for r in results:
        e, ld = np.abs(r.load_error).max(axis=0), np.abs(r.loads).max(axis=0)
        print(f"{r.damage:8s} error " + " ".join(f"{v:9.1f}" for v in e))
        print(f"{'':8s} load  " + " ".join(f"{v:9.0f}" for v in ld))
    if args.errors > 0:
        print_errors(results, args.errors)
    worst = {k: max(r.max_diff()[k] for r in results) for k in ACCEPT}
    met = all(worst[k] <= ACCEPT[k] for k in ACCEPT)
    verdict = ("met" if met else "NOT met") if args.duration >= 30.0 else "n/a (under 30 s)"
    print(f"\nacceptance (h {ACCEPT['h']:g} m, V {ACCEPT['V']:g} m/s, bank {ACCEPT['phi']:g} "
          f"deg over 30 s): {verdict}")  # fmt: skip
    plot(results, args.out)
    print(f"figure: {args.out}")
    return 1 if verdict == "NOT met" else 0


if __name__ == "__main__":
    sys.exit(main())
