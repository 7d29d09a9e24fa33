"""One run of a scenario: truth → sensors → filters → logs → plots.

Truth (point mass): paper Eq. 1 integrated with fixed-step RK4 at ``truth_rate_hz``, loads
from the full VLM on the damaged lattice (plus the parasite drag), the inputs exactly as
scheduled (the ideal inner loop the paper assumes). Sensors sample the truth at ``rate_hz``.
Each filter is initialised from the first measurement, then propagated and updated at every
later one.

Truth (six-DOF, scenarios with a [sixdof] table, :func:`run_sixdof`): JSBSim flying the
transport under the inner loop (:mod:`testbed.sixdof`); the filters' point-mass model uses
the airframe lattice with the measured (or trim) surface deflections.

Outputs in the run directory (written as the run goes): ``truth.csv``, ``measurements.csv``,
``estimates_<label>.csv``, ``circulation_final.csv``, ``summary.json`` and PNG plots.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from testbed.airframe import AirframeAero
from testbed.atmosphere import isa
from testbed.damage import ResolvedDamage
from testbed.dvlm import MethodOptions, damaged_basis
from testbed.errors import DamageError, InputError
from testbed.filters import CirculationParameters, DamageEKF, DamageSizeParameters, nees
from testbed.forces import CirculationAero, ConfigurationAero, DamageSizeAero
from testbed.geometry import load_geometry
from testbed.inner_loop import InnerLoop
from testbed.inputs import InputSchedule, information_enhancing
from testbed.jsbsim_host import JSBSimHost
from testbed.lattice import build_lattice
from testbed.logs import CsvLog, write_json
from testbed.neighbourhood import neighbourhood
from testbed.pointmass import (
    IGAMMA,
    IH,
    N_STATE,
    STATE_NAMES,
    STATE_UNITS,
    Airframe,
    derivatives,
    rk4_step,
)
from testbed.scenario import FilterSpec, Scenario, default_inputs, run_duration
from testbed.sensors import MEASUREMENT_NAMES, MEASUREMENT_UNITS, Sensors
from testbed.sixdof import SixDofAircraft
from testbed.vlm import FlightCondition, VLMSystem

GAMMA_LIMIT = math.radians(85.0)  # the point-mass model is singular at |γ| = 90°


@dataclass
class Prepared:
    """A scenario bound to its lattice: trim, truth aerodynamics, inputs, duration."""

    scenario: Scenario
    system: VLMSystem
    damage: ResolvedDamage | None
    keep: np.ndarray
    airframe: Airframe
    speed0: float
    throttle0: float
    inputs: InputSchedule
    duration: float
    clean: ConfigurationAero
    damaged: ConfigurationAero
    x0: np.ndarray = field(default_factory=lambda: np.zeros(N_STATE))
    controls: dict[str, float] = field(default_factory=dict)  # held deflections, deg
    parasite_cd: float | None = None  # the filters' CD0 (None: the scenario's)


def lattice_and_damage(scn: Scenario) -> tuple[VLMSystem, ResolvedDamage | None, np.ndarray]:
    """The scenario's VLM system, its damage resolved on the lattice (InputError naming the
    [damage] table if it does not fit) and the mask of kept panels."""
    system = VLMSystem(build_lattice(load_geometry(scn.geometry)))
    damage = None
    keep = np.ones(system.n, dtype=bool)
    if scn.damage is not None:
        try:
            damage = scn.damage.resolve(system.lattice)
        except DamageError as exc:
            raise InputError(f"[damage]: {exc.reason}", scn.source, scn.damage_line) from None
        keep[damage.removed] = False
    return system, damage, keep


def open_measurement_log(out_dir: Path) -> CsvLog:
    """measurements.csv with the Eq. 5 columns and their units."""
    names = zip(MEASUREMENT_NAMES, MEASUREMENT_UNITS, strict=True)
    return CsvLog(out_dir / "measurements.csv", ["t"] + [f"{n}_{u}" for n, u in names])


def prepare(scn: Scenario) -> Prepared:
    """Build the lattice, resolve the damage, trim, and fix the inputs (no time stepping)."""
    system, damage, keep = lattice_and_damage(scn)
    held = dict(scn.held_controls)
    clean = ConfigurationAero(system, system.solve_full(), scn.parasite_cd, held)
    damaged = ConfigurationAero(system, damaged_basis(system, keep, "full"), scn.parasite_cd, held)
    atm = isa(scn.altitude)
    weight = scn.mass * 9.806_65
    speed = scn.speed
    if speed is None:
        cl = system.coefficients(clean.basis, FlightCondition(alpha=scn.alpha0, controls=held)).CL
        if cl <= 0:
            raise InputError(
                f"cannot trim the speed: CL = {cl:.4f} at alpha = {math.degrees(scn.alpha0):g} deg",
                scn.source,
            )
        speed = math.sqrt(2.0 * weight * math.cos(scn.gamma) / (atm.density * system.sref * cl))
    throttle = scn.throttle
    if throttle is None:
        if scn.thrust_max <= 0:
            raise InputError("throttle = 'level' needs thrust_max_N > 0", scn.source)
        drag = clean.forces(speed, scn.alpha0, 0.0, atm.density)[1]
        throttle = (drag + weight * math.sin(scn.gamma)) / scn.thrust_max
    inputs = default_inputs(scn, speed, throttle)
    x0 = np.array([speed, scn.gamma, scn.heading, 0.0, 0.0, scn.altitude])
    return Prepared(
        scn,
        system,
        damage,
        keep,
        Airframe(scn.mass, scn.thrust_max),
        speed,
        throttle,
        inputs,
        run_duration(scn, speed),
        clean,
        damaged,
        x0,
        controls=held,
    )


def build_filter(p: Prepared, spec: FilterSpec, z0: np.ndarray) -> tuple[DamageEKF, dict]:
    """One estimator from its spec, initialised from the first measurement z0."""
    scn, system = p.scenario, p.system
    cd0 = scn.parasite_cd if p.parasite_cd is None else p.parasite_cd
    rings = spec.rings if spec.rings is not None else scn.rings
    removed = ~p.keep
    group3 = neighbourhood(system.lattice, removed, rings)
    panels = np.flatnonzero(group3)
    info: dict = {"formulation": spec.formulation, "method": spec.method, "rings": rings,
                  "sweeps": spec.sweeps}  # fmt: skip
    if spec.formulation == "F2":
        aero = DamageSizeAero(
            system, p.damage, MethodOptions(spec.method, rings, spec.sweeps), cd0, p.controls
        )
        params = DamageSizeParameters(aero)
        theta0 = np.array([spec.theta0])
        if math.isnan(spec.settings.sigma0_param):
            settings = replace(spec.settings, sigma0_param=0.5 * float(p.damage.ordering.size))
            spec = replace(spec, settings=settings)
        info["theta_true"] = p.damage.size
        info["ordering_length"] = int(p.damage.ordering.size)
    else:
        if spec.formulation == "F1-heavy":
            g = system.solve_full().G * p.keep[:, None]  # Γ_u with the damaged panels zeroed
            ref = system.basis_from_G(p.keep, g, "undamaged")
        else:
            ref = damaged_basis(system, p.keep, spec.method, rings, spec.sweeps)
        aero = CirculationAero(system, ref, panels, cd0, p.controls)
        params = CirculationParameters(aero)
        theta0 = np.zeros(panels.size)
        info["panels"] = [int(i) + 1 for i in panels]
    ekf = DamageEKF(
        spec.label, params, p.airframe, z0[:N_STATE], theta0, scn.sensors.R, spec.settings
    )
    return ekf, info


def start_filters(
    p: Prepared,
    z0: np.ndarray,
    record: Record,
    out_dir: Path,
    filters: list[DamageEKF],
    est_logs: dict[str, CsvLog],
    infos: dict[str, dict],
    wall: dict[str, float],
) -> None:
    """Build the scenario's filters from the first measurement and open their logs (fills the
    given containers, which the run loop and the summary share)."""
    for spec in p.scenario.filters:
        ekf, info = build_filter(p, spec, z0)
        filters.append(ekf)
        infos[spec.label] = info
        wall[spec.label] = 0.0
        est_logs[spec.label] = CsvLog(
            out_dir / f"estimates_{_safe(spec.label)}.csv", record.columns(ekf)
        )


def estimate(
    filters: list[DamageEKF],
    wall: dict[str, float],
    inputs: Callable[[float], np.ndarray],
    t_prev: float,
    interval: float,
    z: np.ndarray,
    u: np.ndarray,
    t: float,
) -> None:
    """One measurement step of every filter — propagate from t_prev over the interval with
    the known inputs, update with z at t — adding each filter's wall time to ``wall``."""
    for ekf in filters:
        w0 = time.perf_counter()
        ekf.propagate(inputs, t_prev, interval)
        ekf.update(z, u, t)
        wall[ekf.name] += time.perf_counter() - w0


def log_estimates(
    filters: list[DamageEKF], est_logs: dict[str, CsvLog], record: Record, t: float,
    u: np.ndarray, truth: tuple,
) -> None:  # fmt: skip
    """Each filter's estimate-log row at t against the truth (state, (L, D, S))."""
    for ekf in filters:
        est_logs[ekf.name].write(record.row(ekf, t, u, truth))


def _truth_forces(p: Prepared, t: float, x: np.ndarray, u: np.ndarray):
    aero = p.damaged if t >= p.scenario.damage_onset else p.clean
    return aero.forces(float(x[0]), float(u[0]), float(u[1]), isa(float(x[IH])).density)


def _truth_derivative(p: Prepared, t: float, x: np.ndarray) -> np.ndarray:
    u = p.inputs(t)
    return derivatives(x, u, *_truth_forces(p, t, x, u), p.airframe)


def run_scenario(
    scn: Scenario, out_dir: Path, progress: bool | None = None, plots: bool = True
) -> dict:
    """Run a scenario, writing logs into out_dir; returns the summary (also summary.json).
    Scenarios with a [sixdof] table fly JSBSim as the truth (:func:`run_sixdof`)."""
    if scn.sixdof is not None:
        return run_sixdof(scn, out_dir, progress, plots)
    wall0 = time.perf_counter()
    p = prepare(scn)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    dt = 1.0 / scn.truth_rate_hz
    k_meas = int(round(scn.truth_rate_hz / scn.sensors.rate_hz))
    n_steps = int(round(p.duration / dt))
    sensors = Sensors(scn.sensors, scn.seed)
    logs: list[CsvLog] = []
    truth_log = CsvLog(
        out_dir / "truth.csv",
        ["t"] + [f"{n}_{u}" for n, u in zip(STATE_NAMES, STATE_UNITS, strict=True)]
        + ["alpha_rad", "beta_rad", "phi_rad", "eta", "L_N", "D_N", "S_N", "rho_kgpm3",
           "Vdot_mps2", "gammadot_radps", "chidot_radps"],
    )  # fmt: skip
    meas_log = open_measurement_log(out_dir)
    logs += [truth_log, meas_log]
    record = Record(p)
    filters: list[DamageEKF] = []
    est_logs: dict[str, CsvLog] = {}
    infos: dict[str, dict] = {}
    wall: dict[str, float] = {}
    status = "completed"
    x = p.x0.copy()
    bar = tqdm(total=n_steps, unit="step", desc=scn.name,
               disable=not (sys.stderr.isatty() if progress is None else progress))  # fmt: skip
    try:
        for i in range(n_steps + 1):
            t = i * dt
            u = p.inputs(t)
            lift, drag, side = _truth_forces(p, t, x, u)
            xdot = derivatives(x, u, lift, drag, side, p.airframe)
            rho = isa(float(x[IH])).density
            truth_log.write([t, *x, *u, lift, drag, side, rho, *xdot[:3]])
            if abs(x[IGAMMA]) > GAMMA_LIMIT:
                status = (
                    f"stopped at t = {t:.2f} s: |gamma| > {math.degrees(GAMMA_LIMIT):g} deg, "
                    "outside the point-mass model (the aircraft does not fly this condition)"
                )
                break
            if i % k_meas == 0:
                z = sensors.measure(x, xdot[:3])
                meas_log.write([t, *z])
                if not filters and scn.filters:
                    start_filters(p, z, record, out_dir, filters, est_logs, infos, wall)
                    logs += est_logs.values()
                else:
                    estimate(filters, wall, p.inputs, t - k_meas * dt, k_meas * dt, z, u, t)
                log_estimates(filters, est_logs, record, t, u, (x.copy(), (lift, drag, side)))
            if i == n_steps:
                break
            x = rk4_step(lambda s, t=t: _truth_derivative(p, t, s), x, dt, k1=xdot)
            bar.update(1)
    except KeyboardInterrupt:
        status = "interrupted"
    finally:
        bar.close()
        for log in logs:
            log.close()
    t_end = min(i * dt, p.duration)
    summary = record.summary(filters, infos, wall, status, t_end)
    summary["wall_s"] = time.perf_counter() - wall0
    return _finish(out_dir, p, filters, x, p.inputs(t_end), summary, plots)


def _finish(
    out_dir: Path,
    p: Prepared,
    filters: list[DamageEKF],
    x: np.ndarray,
    u: np.ndarray,
    summary: dict,
    plots: bool,
) -> dict:
    """The end of a run, either truth: final circulations, summary.json, plots; re-raise an
    interruption once everything is written."""
    circulation_final(out_dir, p, filters, x, u)
    write_json(out_dir / "summary.json", summary)
    if plots and filters:
        from testbed.plots import plot_run

        plot_run(out_dir)
    if summary["status"] == "interrupted":
        raise KeyboardInterrupt
    return summary


def _safe(label: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in label)


def circulation_final(out_dir: Path, p: Prepared, filters, x, u) -> None:
    """Final circulation vectors (m²/s): truth (full VLM, damaged) and each filter's."""
    truth = p.damaged.circulation(float(x[0]), float(u[0]), float(u[1]))
    cols = ["panel_id", "truth_Gamma_m2ps"] + [f"{_safe(f.name)}_Gamma_m2ps" for f in filters]
    est = [f.circulation(u) for f in filters]
    with CsvLog(out_dir / "circulation_final.csv", cols) as log:
        for j in range(p.system.n):
            log.write([j + 1, truth[j]] + [e[j] for e in est])


class Record:
    """Per-filter rows for the estimate logs and the running metrics for summary.json."""

    def __init__(self, p: Prepared):
        self.p = p
        self.acc: dict[str, dict[str, list]] = {}
        self._rows: dict[str, tuple[np.ndarray, ...]] = {}

    def columns(self, ekf: DamageEKF) -> list[str]:
        names = [f"{n}_{u}" for n, u in zip(STATE_NAMES, STATE_UNITS, strict=True)]
        cols = ["t", *names, *[f"sigma_{n}" for n in names], "L_N", "D_N", "S_N",
                "L_err_N", "D_err_N", "S_err_N", "nis", "nees_state"]  # fmt: skip
        if ekf.params.n_params == 1:
            cols += ["theta_panels", "sigma_theta_panels"]
        else:
            cols += ["dGamma_rms_m2ps", "dGamma_err_rms_m2ps"]
        return cols + ["diverged"]

    def _true_param(
        self, ekf: DamageEKF, x_true: np.ndarray, u: np.ndarray, t: float
    ) -> np.ndarray:
        params = ekf.params
        truth_aero = self.p.damaged if t >= self.p.scenario.damage_onset else self.p.clean
        if isinstance(params, DamageSizeParameters):
            return np.array([float(self.p.damage.size) if truth_aero is self.p.damaged else 0.0])
        # δΓ_true = Γ_truth − Γ_ref on the filter's panels (rows of G cached per filter)
        aero = params.aero
        rows = self._rows.get(ekf.name)
        if rows is None:  # (clean, damaged, reference)
            rows = self._rows[ekf.name] = tuple(
                b.G[aero.panels] for b in (self.p.clean.basis, self.p.damaged.basis, aero.reference)
            )
        s = self.p.system
        speed, alpha, beta = float(x_true[0]), float(u[0]), float(u[1])
        z_truth = s.steady_unknowns(alpha, beta, truth_aero.controls)
        z_ref = (z_truth if aero.controls == truth_aero.controls
                 else s.steady_unknowns(alpha, beta, aero.controls))  # fmt: skip
        g_truth = rows[1] if truth_aero is self.p.damaged else rows[0]
        return speed * (g_truth @ z_truth - rows[2] @ z_ref)

    def row(self, ekf: DamageEKF, t: float, u: np.ndarray, truth) -> list[float]:
        x_true, f_true = truth
        xe = ekf.x
        sig = ekf.sigma.tolist()
        forces = ekf.forces(u)
        err = [float(a - b) for a, b in zip(forces, f_true, strict=True)]
        e = xe[:N_STATE] - x_true
        e[2] = math.remainder(e[2], 2 * math.pi)
        th_true = self._true_param(ekf, x_true, u, t)
        th = xe[N_STATE:]
        nees_s, nees_p = nees(ekf.P, e, th - th_true)
        a = self.acc.setdefault(ekf.name, {k: [] for k in ("t", "e", "f", "nis", "nees",
                                                           "th", "th_true", "nees_p")})  # fmt: skip
        a["t"].append(t)
        a["e"].append(e)
        a["f"].append(err)
        a["nis"].append(ekf.nis)
        a["nees"].append(nees_s)
        a["th"].append(th.copy())
        a["th_true"].append(th_true)
        a["nees_p"].append(nees_p)
        row = [t, *xe[:N_STATE].tolist(), *sig[:N_STATE], *map(float, forces), *err, ekf.nis,
               nees_s]  # fmt: skip
        if th.size == 1:
            row += [float(th[0]), sig[N_STATE]]
        else:
            d = th - th_true
            row += [math.sqrt(float(th @ th) / th.size), math.sqrt(float(d @ d) / th.size)]
        return row + [ekf.diverged]

    def summary(self, filters, infos, wall, status: str, t_end: float) -> dict:
        p = self.p
        scn = p.scenario
        out: dict = {
            "scenario": scn.name,
            "description": scn.description,
            "source": scn.source,
            "seed": scn.seed,
            "status": status,
            "interrupted": status == "interrupted",
            "duration_s": p.duration,
            "t_end_s": t_end,
            "initial_speed_mps": p.speed0,
            "initial_throttle": p.throttle0,
            "damage": None if p.damage is None else {
                "kind": p.damage.kind, "n_panels": p.damage.size,
                "panels": [int(i) + 1 for i in np.sort(p.damage.removed)],
                "onset_s": scn.damage_onset,
            },
            "filters": {},
        }  # fmt: skip
        for ekf in filters:
            a = self.acc.get(ekf.name)
            if not a:
                continue
            e = np.array(a["e"])
            f = np.array(a["f"])
            t = np.array(a["t"])
            m: dict = dict(infos[ekf.name])
            m["rms_state_error"] = {
                f"{n}_{u}": float(np.sqrt(np.mean(e[:, k] ** 2)))
                for k, (n, u) in enumerate(zip(STATE_NAMES, STATE_UNITS, strict=True))
            }
            m["rms_force_error_N"] = {
                k: float(np.sqrt(np.mean(f[:, j] ** 2))) for j, k in enumerate("LDS")
            }
            m["nis_mean"] = float(np.nanmean(a["nis"][1:])) if len(a["nis"]) > 1 else None
            m["nees_state_mean"] = float(np.nanmean(a["nees"]))
            m["nees_param_mean"] = float(np.nanmean(a["nees_p"]))
            # steps where a covariance block was not positive definite (NEES undefined,
            # left out of the means above)
            m["nees_undefined_steps"] = int(np.isnan(a["nees"]).sum() + np.isnan(a["nees_p"]).sum())
            m["diverged"] = ekf.diverged
            m["diverged_at_s"] = ekf.diverged_at
            m["divergence_reason"] = ekf.divergence_reason
            m["covariance_floor_events"] = ekf.floor_events
            n_upd = max(len(t) - 1, 1)
            m["wall_s_per_step"] = wall[ekf.name] / n_upd
            if ekf.params.n_params == 1:
                th = np.array(a["th"])[:, 0]
                true = np.array(a["th_true"])[:, 0]
                m["theta_true"] = float(p.damage.size)
                m["theta_final"] = float(th[-1])
                m["theta_rms_error"] = float(np.sqrt(np.mean((th - true) ** 2)))
                after = t >= scn.damage_onset
                m["t_converge_s"] = _converge_time(t[after], th[after], float(p.damage.size), 1.0)
                if m["t_converge_s"] is not None:
                    m["t_converge_s"] -= scn.damage_onset  # time from the damage onset
            out["filters"][ekf.name] = m
        return out


def _converge_time(t: np.ndarray, value: np.ndarray, target: float, band: float):
    """First time after which |value − target| ≤ band for the rest of the run (None: never)."""
    if len(t) == 0:
        return None
    outside = np.abs(value - target) > band
    if not outside.any():
        return float(t[0])
    last = int(np.flatnonzero(outside)[-1])
    return None if last == len(t) - 1 else float(t[last + 1])


# -- a scenario on six-DOF truth --------------------------------------------------------
SIXDOF_TRUTH_COLUMNS = [
    "t", "V_mps", "gamma_rad", "chi_rad", "x_m", "y_m", "h_m", "alpha_rad", "beta_rad",
    "phi_rad", "eta", "L_N", "D_N", "S_N", "rho_kgpm3", "Vdot_mps2", "gammadot_radps",
    "chidot_radps", "theta_rad", "psi_rad", "p_radps", "q_radps", "r_radps",
    "alpha_cmd_rad", "beta_cmd_rad", "phi_cmd_rad", "elevator_rad", "aileron_rad",
    "rudder_rad", "thrust_N", "roll_moment_Nm", "pitch_moment_Nm", "yaw_moment_Nm",
    "damage_fraction", "mass_kg",
]  # fmt: skip


def run_sixdof(
    scn: Scenario, out_dir: Path, progress: bool | None = None, plots: bool = True
) -> dict:
    """Run a scenario with JSBSim as the truth (see the module docstring); the same logs,
    summary and plots as the point-mass runner, plus the six-DOF columns in truth.csv."""
    wall0 = time.perf_counter()
    spec = scn.sixdof
    if scn.speed is None:
        raise InputError("six-DOF scenarios need speed_mps or speed_kt (the trim speed)",
                         scn.source)  # fmt: skip
    system, damage, keep = lattice_and_damage(scn)
    aero = AirframeAero(system)
    ac = SixDofAircraft(JSBSimHost(spec.aircraft, dt=spec.dt, lag_fix=spec.lag_fix), aero)
    trim = ac.trim(scn.speed, scn.altitude, scn.gamma, scn.heading)
    mass_before = ac.host.mass_properties()
    if damage is not None:
        ac.set_damage(damage.removed, scn.damage_onset, spec.ramp, spec.areal_mass)
    loop = InnerLoop(ac.effectiveness(trim), trim.deflections)
    # the probing inputs are commands around the six-DOF trim (its α, not the scenario's base
    # α); explicit inputs are used as written
    if scn.inputs is None:
        inputs = information_enhancing(trim.alpha, trim.throttle, trim.speed)
    else:
        inputs = default_inputs(scn, trim.speed, trim.throttle)
    duration = scn.duration if scn.duration is not None else run_duration(scn, trim.speed)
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
    truth_log = CsvLog(out_dir / "truth.csv", SIXDOF_TRUTH_COLUMNS)
    meas_log = open_measurement_log(out_dir)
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
                             ac.damage_fraction(t), s.mass])  # fmt: skip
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
                            ekf.params.controls = defl
                    estimate(filters, wall, lambda _t, h=held: h, t - k_meas * spec.dt,
                             k_meas * spec.dt, z, u_now, t)  # fmt: skip
                u_f = u_now
                truth_now = (x.copy(), (ld.lift, ld.drag, ld.side))
                log_estimates(filters, est_logs, record, t, u_now, truth_now)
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
    summary["mass_loss"] = None if ac.lost_mass <= 0.0 else {
        "areal_mass_kgpm2": spec.areal_mass, "lost_mass_kg": ac.lost_mass,
        "lost_centroid_m": ac.lost_centroid.tolist(), "before": mass_before,
        "at_end": host.mass_properties(),
    }  # fmt: skip
    summary["filters_cd0"] = cd0
    summary["trim_thrust_N"] = trim_thrust
    summary["wall_s"] = time.perf_counter() - wall0
    summary["real_time_factor"] = t_end / summary["wall_s"] if summary["wall_s"] > 0 else None
    x_end, u_end = np.array([s.speed]), np.array([s.alpha, s.beta])
    return _finish(out_dir, p, filters, x_end, u_end, summary, plots)
