"""The six-DOF testbed: JSBSim flies the transport on full-VLM (damaged) loads under the
inner loop; trim, damage injection and the per-step load callback live here.

Trim (Python side, JSBSim's own trim cannot see Python-set loads): unknowns α, throttle,
elevator, aileron, rudder and bank φ (β = 0), residuals the six body accelerations u̇, v̇,
ẇ, ṗ, q̇, ṙ, solved with scipy's hybrid Powell method; each evaluation sets the initial
condition, settles the engines, sets the loads and re-evaluates the accelerations. Without
damage the lateral unknowns come out zero; with it, the lateral–directional trim.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import root

from testbed.airframe import AirframeAero, Loads
from testbed.inner_loop import Effectiveness
from testbed.jsbsim_host import HostError, HostState, JSBSimHost
from testbed.vlm import FlightCondition, VLMSystem

SURFACES = ("elevator", "aileron", "rudder")
SLUG_FT2 = 1.355_817_948  # kg·m² per slug·ft²


@dataclass
class Trim:
    """A trimmed condition: angles (rad), throttle, surface deflections (rad), residual."""

    speed: float
    altitude: float
    gamma: float
    alpha: float
    phi: float
    throttle: float
    deflections: dict[str, float]
    residual: float
    evaluations: int


class SixDofAircraft:
    """JSBSim host + airframe aerodynamics + the current damage state."""

    def __init__(self, host: JSBSimHost, aero: AirframeAero):
        self.host = host
        self.aero = aero
        n = aero.system.n
        self.keep_clean = np.ones(n, dtype=bool)
        self.keep_damaged = self.keep_clean.copy()
        self.onset = math.inf
        self.ramp = 0.0
        self.last_loads: Loads | None = None
        self.override: dict[str, float] | None = None  # deflections used instead of JSBSim's

    def set_damage(self, removed: np.ndarray, onset: float, ramp: float = 0.0) -> None:
        self.keep_damaged = self.keep_clean.copy()
        self.keep_damaged[removed] = False
        self.onset, self.ramp = onset, ramp

    def damage_fraction(self, t: float) -> float:
        if t < self.onset:
            return 0.0
        if self.ramp <= 0.0:
            return 1.0
        return min(1.0, (t - self.onset) / self.ramp)

    def loads(self, s: HostState) -> tuple[np.ndarray, np.ndarray]:
        """Body force (N) and moment (N·m) about AERORP at this state (the JSBSim callback)."""
        defl = self.override if self.override is not None else s.surfaces
        args = (s.speed, s.density, s.alpha, s.beta, tuple(s.rates), defl)
        w = self.damage_fraction(s.t)
        if w <= 0.0:
            ld = self.aero.loads(self.keep_clean, *args)
        elif w >= 1.0:
            ld = self.aero.loads(self.keep_damaged, *args)
        else:
            a = self.aero.loads(self.keep_clean, *args)
            b = self.aero.loads(self.keep_damaged, *args)
            ld = Loads(
                (1 - w) * a.force + w * b.force,
                (1 - w) * a.moment + w * b.moment,
                (1 - w) * a.lift + w * b.lift,
                (1 - w) * a.drag + w * b.drag,
                (1 - w) * a.side + w * b.side,
            )
        self.last_loads = ld
        return ld.force, ld.moment

    # -- trim -------------------------------------------------------------------------
    def trim(self, speed: float, altitude: float, gamma: float = 0.0, heading: float = 0.0,
             damaged: bool = False, tol: float = 1e-7) -> Trim:  # fmt: skip
        """Six-equation trim (module docstring); HostError if it does not converge."""
        host = self.host
        saved_onset = self.onset
        self.onset = -math.inf if damaged else math.inf
        count = {"n": 0}
        scale = np.array([1.0, 1.0, 1.0, 10.0, 10.0, 10.0])

        def residual(xv: np.ndarray) -> np.ndarray:
            count["n"] += 1
            alpha, throttle, de, da, dr, phi = xv
            host.set_initial(speed, altitude, gamma, heading, alpha, phi, 0.0)
            host.set_throttle(throttle)
            host.set_surface_commands(de, da, dr)
            host.run_ic()
            host.start_engines()
            self.override = {"elevator": de, "aileron": da, "rudder": dr}
            host.evaluate_frozen(self.loads)
            g = host.get
            acc = np.array([g("udot"), g("vdot"), g("wdot"), g("pdot"), g("qdot"), g("rdot")])
            return acc * scale

        x0 = self._initial_guess(speed, altitude)
        try:
            sol = root(residual, x0, method="hybr", options={"xtol": tol})
        finally:
            self.override = None
            self.onset = saved_onset
        res = float(np.max(np.abs(residual(sol.x)))) if sol.success else math.inf
        self.override = None
        if not sol.success or res > 1e-4 or not (-0.2 < sol.x[0] < 0.35) or not 0 < sol.x[1] <= 1:
            raise HostError(
                f"trim at {speed:.1f} m/s, {altitude:.0f} m did not converge: {sol.message} "
                f"(alpha {math.degrees(sol.x[0]):.2f} deg, throttle {sol.x[1]:.3f}, "
                f"max residual {res:.2e})"
            )
        a, t, de, da, dr, phi = sol.x
        return Trim(speed, altitude, gamma, float(a), float(phi), float(t),
                    {"elevator": float(de), "aileron": float(da), "rudder": float(dr)},
                    res, count["n"])  # fmt: skip

    def _initial_guess(self, speed: float, altitude: float) -> np.ndarray:
        from testbed.atmosphere import isa

        s = self.aero.system
        basis = s.solve_full()
        rho = isa(altitude).density
        w = self.host.get("mass") * 14.593_902_94 * 9.806_65
        cl_req = w / (0.5 * rho * speed * speed * s.sref)
        c0 = s.coefficients(basis, FlightCondition(alpha=0.0)).CL
        c1 = s.coefficients(basis, FlightCondition(alpha=0.05)).CL
        alpha = (cl_req - c0) / ((c1 - c0) / 0.05)
        return np.array([alpha, 0.5, 0.0, 0.0, 0.0, 0.0])

    def effectiveness(self, trim: Trim) -> Effectiveness:
        """Control moments per radian per unit dynamic pressure at the trim (finite
        differences of the lattice), and the principal inertias from JSBSim."""
        keep = self.keep_clean
        base = dict(trim.deflections)
        out = {}
        h = 0.02
        for name, axis in (("elevator", 1), ("aileron", 0), ("rudder", 2)):
            up = dict(base, **{name: base[name] + h})
            dn = dict(base, **{name: base[name] - h})
            a = self.aero.loads(keep, trim.speed, 1.0, trim.alpha, 0.0, (0.0, 0.0, 0.0), up)
            b = self.aero.loads(keep, trim.speed, 1.0, trim.alpha, 0.0, (0.0, 0.0, 0.0), dn)
            qbar = 0.5 * trim.speed**2
            out[name] = (a.moment[axis] - b.moment[axis]) / (2 * h) / qbar
        f = self.host.fdm
        return Effectiveness(
            m_de=out["elevator"],
            l_da=out["aileron"],
            n_dr=out["rudder"],
            ixx=f["inertia/ixx-slugs_ft2"] * SLUG_FT2,
            iyy=f["inertia/iyy-slugs_ft2"] * SLUG_FT2,
            izz=f["inertia/izz-slugs_ft2"] * SLUG_FT2,
        )

    def start_from(self, trim: Trim, heading: float = 0.0) -> HostState:
        """Put JSBSim at the trimmed state, actuators settled, loads consistent."""
        host = self.host
        host.set_initial(trim.speed, trim.altitude, trim.gamma, heading, trim.alpha, trim.phi)
        host.set_throttle(trim.throttle)
        host.set_surface_commands(*(trim.deflections[k] for k in SURFACES))
        host.run_ic()
        host.start_engines()
        host.settle_actuators(0.5)
        host.fdm.set_sim_time(0.0)
        host.evaluate_frozen(self.loads)
        return host.read()


# -- a scenario on six-DOF truth --------------------------------------------------------
TRUTH_COLUMNS = [
    "t", "V_mps", "gamma_rad", "chi_rad", "x_m", "y_m", "h_m", "alpha_rad", "beta_rad",
    "phi_rad", "eta", "L_N", "D_N", "S_N", "rho_kgpm3", "Vdot_mps2", "gammadot_radps",
    "chidot_radps", "theta_rad", "psi_rad", "p_radps", "q_radps", "r_radps",
    "alpha_cmd_rad", "beta_cmd_rad", "phi_cmd_rad", "elevator_rad", "aileron_rad",
    "rudder_rad", "thrust_N", "roll_moment_Nm", "pitch_moment_Nm", "yaw_moment_Nm",
    "damage_fraction",
]  # fmt: skip


def run_sixdof(scn, out_dir, progress=None, plots=True) -> dict:
    """Run a scenario with JSBSim as the truth (see the module docstring); the same logs,
    summary and plots as the point-mass runner, plus the six-DOF columns in truth.csv."""
    import sys
    import time
    from pathlib import Path

    from tqdm import tqdm

    from testbed.errors import DamageError, InputError
    from testbed.forces import ConfigurationAero
    from testbed.geometry import load_geometry
    from testbed.inner_loop import InnerLoop
    from testbed.inputs import information_enhancing
    from testbed.lattice import build_lattice
    from testbed.logs import CsvLog, write_json
    from testbed.pointmass import Airframe
    from testbed.run import Prepared, Record, circulation_final, start_filters
    from testbed.scenario import default_inputs
    from testbed.sensors import MEASUREMENT_NAMES, MEASUREMENT_UNITS, Sensors

    wall0 = time.perf_counter()
    spec = scn.sixdof
    if scn.speed is None:
        raise InputError("six-DOF scenarios need speed_mps or speed_kt (the trim speed)",
                         scn.source)  # fmt: skip
    system = VLMSystem(build_lattice(load_geometry(scn.geometry)))
    damage = None
    keep = np.ones(system.n, dtype=bool)
    if scn.damage is not None:
        try:
            damage = scn.damage.resolve(system.lattice)
        except DamageError as exc:
            raise InputError(f"[damage]: {exc.reason}", scn.source, scn.damage_line) from None
        keep[damage.removed] = False
    aero = AirframeAero(system)
    ac = SixDofAircraft(JSBSimHost(spec.aircraft, dt=spec.dt, lag_fix=spec.lag_fix), aero)
    trim = ac.trim(scn.speed, scn.altitude, scn.gamma, scn.heading)
    if damage is not None:
        ac.set_damage(damage.removed, scn.damage_onset, spec.ramp)
    loop = InnerLoop(ac.effectiveness(trim), trim.deflections)
    if scn.inputs is None:
        inputs = information_enhancing(trim.alpha, trim.throttle, trim.speed)
    else:
        inputs = default_inputs(scn, trim.speed, trim.throttle)
    duration = scn.duration if scn.duration is not None else 60.0
    # the filters' point-mass model: the airframe lattice with the trim deflections held and
    # the undamaged profile + fuselage drag as its CD0
    _, cd_area, _ = aero.configuration(np.ones(system.n, dtype=bool))
    cd0 = cd_area / system.sref + aero.profile.fuselage_cd
    controls = {k: math.degrees(v) for k, v in trim.deflections.items()}
    clean = ConfigurationAero(system, system.solve_full(), cd0, controls)
    dmg = ConfigurationAero(system, aero.configuration(keep)[0], cd0, controls)
    p = Prepared(scn, system, damage, keep, Airframe(scn.mass, scn.thrust_max), trim.speed,
                 trim.throttle, inputs, duration, clean, dmg, controls=controls,
                 parasite_cd=cd0)  # fmt: skip

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    host = ac.host
    k_meas = int(round(1.0 / (scn.sensors.rate_hz * spec.dt)))
    n_steps = int(round(duration / spec.dt))
    sensors = Sensors(scn.sensors, scn.seed)
    truth_log = CsvLog(out_dir / "truth.csv", TRUTH_COLUMNS)
    meas_log = CsvLog(
        out_dir / "measurements.csv",
        ["t"] + [f"{n}_{u}" for n, u in zip(MEASUREMENT_NAMES, MEASUREMENT_UNITS, strict=True)],
    )
    logs = [truth_log, meas_log]
    record = Record(p)
    filters, est_logs, infos, wall = [], {}, {}, {}
    track = {"phi": [], "alpha": [], "beta": [], "t": []}
    status = "completed"
    s = ac.start_from(trim, scn.heading)
    trim_thrust = s.thrust
    x_start = (s.north, s.east)
    u_f = None
    bar = tqdm(total=n_steps, unit="step", desc=scn.name,
               disable=not (sys.stderr.isatty() if progress is None else progress))  # fmt: skip
    i = 0
    try:
        for i in range(n_steps + 1):
            t = i * spec.dt
            cmd_u = inputs(t)
            ld = ac.last_loads
            rates = s.path_rates()
            x = np.array([s.speed, s.gamma, s.chi, s.north - x_start[0], s.east - x_start[1],
                          s.altitude])  # fmt: skip
            eta_eff = s.thrust / scn.thrust_max if scn.thrust_max > 0 else 0.0
            truth_log.write([t, *x, s.alpha, s.beta, s.phi, eta_eff, ld.lift, ld.drag, ld.side,
                             s.density, *rates, s.theta, s.psi, *s.rates, cmd_u[0], cmd_u[1],
                             cmd_u[2], s.surfaces["elevator"], s.surfaces["aileron"],
                             s.surfaces["rudder"], s.thrust, *ld.moment,
                             ac.damage_fraction(t)])  # fmt: skip
            track["t"].append(t)
            track["phi"].append(s.phi - cmd_u[2])
            track["alpha"].append(s.alpha - cmd_u[0])
            track["beta"].append(s.beta - cmd_u[1])
            if i % k_meas == 0:
                z = sensors.measure(x, rates)
                meas_log.write([t, *z])
                if spec.filter_inputs == "measured":
                    u_now = np.array([s.alpha, s.beta, s.phi, eta_eff])
                else:
                    u_now = np.array([cmd_u[0], cmd_u[1], cmd_u[2], eta_eff])
                if not filters and scn.filters:
                    start_filters(p, z, record, out_dir, filters, est_logs, infos, wall)
                    logs += est_logs.values()
                else:
                    held = u_f
                    if spec.filter_controls == "measured":
                        defl = {k: math.degrees(v) for k, v in s.surfaces.items()}
                        for ekf in filters:
                            ekf.params.aero.controls = defl
                    for ekf in filters:
                        w0 = time.perf_counter()
                        ekf.propagate(lambda _t, h=held: h, t - k_meas * spec.dt, k_meas * spec.dt)
                        ekf.update(z, u_now, t)
                        wall[ekf.name] += time.perf_counter() - w0
                u_f = u_now
                for ekf in filters:
                    est_logs[ekf.name].write(
                        record.row(ekf, t, u_now, (x.copy(), (ld.lift, ld.drag, ld.side)))
                    )
            if i == n_steps:
                break
            c = loop.commands(s, cmd_u[0], cmd_u[1], cmd_u[2], spec.dt)
            host.set_surface_commands(c["elevator"], c["aileron"], c["rudder"])
            s = host.step(ac.loads)
            bar.update(1)
    except KeyboardInterrupt:
        status = "interrupted"
    finally:
        bar.close()
        for log in logs:
            log.close()
    t_end = i * spec.dt
    summary = record.summary(filters, infos, wall, status, t_end)
    summary["truth"] = "jsbsim"
    summary["trim"] = {"speed_mps": trim.speed, "alpha_deg": math.degrees(trim.alpha),
                       "throttle": trim.throttle, "bank_deg": math.degrees(trim.phi),
                       "deflections_deg": controls, "residual": trim.residual,
                       "evaluations": trim.evaluations}  # fmt: skip
    tt = np.array(track["t"])
    after = tt >= scn.damage_onset + 5.0
    summary["tracking"] = {
        "max_abs_phi_error_deg_from_onset_plus_5s": float(
            np.degrees(np.max(np.abs(np.array(track["phi"])[after])))) if after.any() else None,
        "rms_alpha_error_deg": float(np.degrees(np.sqrt(np.mean(np.square(track["alpha"]))))),
        "rms_beta_error_deg": float(np.degrees(np.sqrt(np.mean(np.square(track["beta"]))))),
        "rms_phi_error_deg": float(np.degrees(np.sqrt(np.mean(np.square(track["phi"]))))),
    }  # fmt: skip
    summary["filters_cd0"] = cd0
    summary["trim_thrust_N"] = trim_thrust
    summary["wall_s"] = time.perf_counter() - wall0
    summary["real_time_factor"] = t_end / summary["wall_s"] if summary["wall_s"] > 0 else None
    circulation_final(out_dir, p, filters, np.array([s.speed]), np.array([s.alpha, s.beta]))
    write_json(out_dir / "summary.json", summary)
    if plots and filters:
        from testbed.plots import plot_run

        plot_run(out_dir)
    if status == "interrupted":
        raise KeyboardInterrupt
    return summary
