"""The truths a run can fly (docs/simulation.md): the :class:`Truth` interface the one run
loop (:func:`testbed.experiment.simulate.simulate`) drives, and its two implementations.

* :class:`PointMassTruth` — the paper's point-mass model (Eq. 1) integrated with fixed-step
  RK4 at ``truth_rate_hz``; loads from the full VLM on the damaged lattice plus the
  parasite drag; the inputs exactly as scheduled (the ideal inner loop the paper assumes).
* :class:`SixDofTruth` — JSBSim flying the transport under the inner loop
  (:mod:`testbed.flight.sixdof`), trimmed at the scenario's speed, on a finer lattice of
  the same airframe than the filters' (``[sixdof] truth_refine``, default 2 × 2: four times
  the panels), the damage carried over geometrically (docs/damage.md), in the scenario's
  turbulence; the filters' point-mass model uses the coarse airframe lattice with the
  measured (or trim) surface deflections, F3 the coarse airframe's loads and the rigid
  body (docs/sixdof-estimation.md).

A truth owns its state. Per step the loop asks for a :class:`Sample` (the truth-log row,
the point-mass view of the state and its measured rates, the true loads), then for the
filters' view of the inputs at measurement steps, then advances it by ``dt``.
"""

from __future__ import annotations

import functools
import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from testbed.common.errors import DamageError, InputError
from testbed.common.limits import Limits
from testbed.common.units import G0
from testbed.damage.descriptions import Clusters, ControlLoss, ResolvedDamage, transfer
from testbed.damage.dvlm import damaged_basis
from testbed.estimation.factory import FilterModel, SixDofFilterModel
from testbed.estimation.sixdof_sensors import SixDofSensorConfig
from testbed.experiment.scenario import SPEED_RANGE, Scenario, default_inputs, run_duration
from testbed.flight.airframe import AirframeAero, AirState
from testbed.flight.atmosphere import H_MAX, H_MIN, isa
from testbed.flight.inner_loop import InnerLoop
from testbed.flight.inputs import InputSchedule
from testbed.flight.jsbsim_host import HostState, JSBSimHost
from testbed.flight.loads import ConfigurationAero
from testbed.flight.pointmass import (
    IGAMMA,
    IH,
    STATE_NAMES,
    STATE_UNITS,
    Airframe,
    derivatives,
    rk4_step,
)
from testbed.flight.rigid_body import RigidBody
from testbed.flight.sixdof import SixDofAircraft
from testbed.flight.turbulence import TurbulenceSpec
from testbed.vlm.geometry import place_geometry, refine_geometry
from testbed.vlm.lattice import Lattice, build_lattice
from testbed.vlm.readers import load_geometry
from testbed.vlm.system import CirculationBasis, FlightCondition, VLMSystem

# the truths' physics revision, bumped when a change alters what a truth flies (a benchmark
# suite's hash includes it, docs/benchmark.md): 2 = the turbulence's axes along the flight
# path and the yaw gust's sign (docs/jsbsim.md, "Turbulence"); 3 = a lost control's panels
# on a finer truth lattice carried over from the filters' (docs/damage.md, "A lost control
# on two lattices"); not bumped for the split strips of a surface-level Nspan, which leave
# the suite's transport bit for bit as it was (docs/benchmark.md)
TRUTH_REVISION = 3

GAMMA_LIMIT = math.radians(85.0)  # the point-mass model is singular at |γ| = 90°
MASS_TOLERANCE = 0.01  # the scenario's (filters') mass against the JSBSim model's

POINT_MASS_COLUMNS = (
    ["t"] + [f"{n}_{u}" for n, u in zip(STATE_NAMES, STATE_UNITS, strict=True)]
    + ["alpha_rad", "beta_rad", "phi_rad", "eta", "L_N", "D_N", "S_N", "rho_kgpm3",
       "Vdot_mps2", "gammadot_radps", "chidot_radps"]
)  # fmt: skip
SIXDOF_COLUMNS = POINT_MASS_COLUMNS + [
    "theta_rad", "psi_rad", "p_radps", "q_radps", "r_radps",
    "alpha_cmd_rad", "beta_cmd_rad", "phi_cmd_rad", "elevator_rad", "aileron_rad",
    "rudder_rad", "thrust_N", "roll_moment_Nm", "pitch_moment_Nm", "yaw_moment_Nm",
    "damage_fraction", "mass_kg", "p_aero_radps", "q_aero_radps", "r_aero_radps",
    "gust_north_mps", "gust_east_mps", "gust_down_mps",
]  # fmt: skip


@dataclass(frozen=True)
class TruthAero:
    """The truth's aerodynamics seen on the filters' lattice: the clean and the damaged
    configuration, the damage and its onset — what the metrics compare estimates with."""

    system: VLMSystem
    damage: ResolvedDamage | None
    clean: ConfigurationAero
    damaged: ConfigurationAero
    onset: float

    def at(self, t: float) -> ConfigurationAero:
        """The configuration flying at time t."""
        return self.damaged if t >= self.onset else self.clean


@dataclass(frozen=True, slots=True)
class SixDofSample:
    """What F3's metrics compare with at one instant: the true condition (airspeed m/s,
    density kg/m³, α, β rad, the airmass-relative rates rad/s and surface deflections rad),
    the inertial body rates (rad/s), the true loads [force; moment about the reference
    point] (6,) in body axes (N, N·m) and (L, D, S) in N."""

    air: AirState
    rates: tuple[float, float, float]
    loads: np.ndarray
    lds: tuple[float, float, float]


@dataclass(slots=True)
class Sample:
    """The truth at one step: its log row, the point-mass state x = [V, γ, χ, x, y, h]
    (SI; x, y from the start), the measured rates (V̇, γ̇, χ̇), the loads (L, D, S) in N,
    and — if the state has left the truth's model — (status, reason): the run stops there
    with that status (``lost_control``, ``out_of_range``)."""

    row: list[float] | tuple[float, ...] | None  # None: nothing valid to record at t
    x: np.ndarray
    rates: np.ndarray | tuple[float, float, float]
    forces: tuple[float, float, float]
    outside: tuple[str, str] | None = None
    sixdof: SixDofSample | None = None  # the six-DOF truth's condition and loads


class Truth(ABC):
    """What the run loop needs of a truth (module docstring)."""

    kind: str  # "pointmass" or "jsbsim"
    dt: float  # step, s
    duration: float  # run length, s
    columns: list[str]  # the truth table's columns
    aero: TruthAero
    filter_model: FilterModel  # the point-mass filters' model, with the truth's damage
    sixdof_model: SixDofFilterModel | None = None  # F3's model (six-DOF truth)
    sensor_config: SixDofSensorConfig | None = None  # the six-DOF sensors (six-DOF truth)
    speed0: float  # initial (trim) speed, m/s
    throttle0: float  # initial throttle

    @abstractmethod
    def sample(self, t: float) -> Sample:
        """The truth at time t (the state it holds now)."""

    @abstractmethod
    def filter_inputs(self, t: float, sample: Sample) -> tuple[np.ndarray, dict | None]:
        """The inputs the filters see at a measurement time, [α, β, φ, η], and the surface
        deflections (deg) to hold in their lattice from now on (None: unchanged)."""

    @abstractmethod
    def known_inputs(self, held: np.ndarray | None) -> Callable[[float], np.ndarray]:
        """The filters' inputs over the interval to the next measurement, given the ones
        they saw at its start."""

    @abstractmethod
    def advance(self, t: float, sample: Sample) -> None:
        """Step the truth from t to t + dt."""

    @abstractmethod
    def final_condition(self, t_end: float) -> tuple[float, np.ndarray]:
        """(speed, [α, β]) at the end, for the final circulation vectors."""

    def summary(self, table: pd.DataFrame) -> dict:
        """What the run's summary reports of this truth beyond the common items, from its
        recorded table."""
        return {}

    def sixdof_outputs(self) -> np.ndarray:
        """The true values of the six-DOF sensor channels now (SI, order of
        :data:`~testbed.estimation.sixdof_sensors.CHANNELS`); six-DOF truth only."""
        raise InputError(f"the {self.kind} truth has no six-DOF sensors")


def shared_system(
    geometry: Path,
    refine: tuple[int, int],
    limits: Limits | None,
    placement: tuple[float, tuple[float, float, float]] = (1.0, (0.0, 0.0, 0.0)),
    missing_airfoils: str = "error",
) -> VLMSystem:
    """The VLM system of a geometry file (refined ``refine`` = (spanwise, chordwise); placed
    by ``placement`` = (scale, origin), a scenario's ``placement``, as
    :func:`~testbed.vlm.geometry.place_geometry` places it; read with a scenario's
    ``missing_airfoils``, :func:`~testbed.vlm.readers.load_geometry`), shared by the runs of one
    process: a campaign worker builds the lattice, its influence matrices, LU factors and
    inverse once per geometry (docs/campaigns.md, "Execution"). Everything cached depends on
    the file's content alone (the key has its path, size and modification time), so
    sharing changes no result (tested)."""
    st = Path(geometry).stat()
    lim = limits if limits is not None else Limits.from_env()
    return _cached_system(str(geometry), st.st_size, st.st_mtime_ns, refine, lim, placement,
                          missing_airfoils)  # fmt: skip


@functools.lru_cache(maxsize=8)
def _cached_system(
    path: str, size: int, mtime_ns: int, refine: tuple[int, int], limits: Limits,
    placement: tuple, missing_airfoils: str,
) -> VLMSystem:  # fmt: skip
    geom = place_geometry(load_geometry(path, missing_airfoils), *placement)
    if refine != (1, 1):
        geom = refine_geometry(geom, *refine)
    return VLMSystem(build_lattice(geom, limits))


def lattice_and_damage(
    scn: Scenario, limits: Limits | None = None
) -> tuple[VLMSystem, ResolvedDamage | None, np.ndarray]:
    """The scenario's VLM system (within ``limits``), its damage resolved on the lattice
    (InputError naming the [damage] table if it does not fit) and the mask of kept panels."""
    system = shared_system(scn.geometry, (1, 1), limits, scn.placement, scn.missing_airfoils)
    damage = None
    keep = np.ones(system.n, dtype=bool)
    if scn.damage is not None:
        try:
            damage = scn.damage.resolve(system.lattice)
        except DamageError as exc:
            raise InputError(f"[damage]: {exc.reason}", scn.source,
                             damage_line(scn, system.lattice)) from None  # fmt: skip
        keep[damage.removed] = False
    return system, damage, keep


def damage_line(scn: Scenario, lattice: Lattice) -> int | None:
    """The line of the scenario's [damage] table that does not fit ``lattice``: with
    several clusters ([[damage]]), of the first that does not resolve alone (the first
    cluster's when only their union is refused)."""
    if isinstance(scn.damage, Clusters):
        for k, part in enumerate(scn.damage.parts):
            try:
                part.resolve(lattice)
            except DamageError:
                return scn.line_of("damage", k) or scn.damage_line
    return scn.damage_line


def _filter_model(
    system: VLMSystem, damage: ResolvedDamage | None, scn: Scenario, controls: dict, cd0: float
) -> FilterModel:
    """The point-mass filters' model, with the truth's damage (each estimator is told its
    prior's: :func:`~testbed.experiment.simulate.build_estimators`)."""
    return FilterModel(system, damage, Airframe(scn.mass, scn.thrust_max), controls, cd0)


class PointMassTruth(Truth):
    """The paper's point-mass truth (module docstring): trim, RK4, ideal inner loop."""

    kind = "pointmass"

    def __init__(self, scn: Scenario, limits: Limits | None = None):
        system, damage, keep = lattice_and_damage(scn, limits)
        held = dict(scn.held_controls)
        clean = ConfigurationAero(system, system.solve_full(), scn.parasite_cd, held)
        damaged = ConfigurationAero(
            system, damaged_basis(system, keep, "full"), scn.parasite_cd, held
        )
        atm = isa(scn.altitude)
        weight = scn.mass * G0
        speed = scn.speed
        if speed is None:
            fc = FlightCondition(alpha=scn.alpha0, controls=held)
            cl = system.coefficients(clean.basis, fc).CL
            if cl <= 0:
                raise InputError(f"cannot trim the speed: CL = {cl:.4f} at alpha = "
                                 f"{math.degrees(scn.alpha0):g} deg", scn.source)  # fmt: skip
            speed = math.sqrt(2.0 * weight * math.cos(scn.gamma) / (atm.density * system.sref * cl))
            lo, hi = SPEED_RANGE  # as a given speed_mps is checked
            if not lo <= speed <= hi:
                raise InputError(f"trim_speed: the speed at which alpha = "
                                 f"{math.degrees(scn.alpha0):g} deg holds the weight is "
                                 f"{speed:.4g} m/s, outside {lo:g}..{hi:g} m/s (the lattice's "
                                 "range): check mass_kg, the deck's size and length_unit",
                                 scn.source, scn.line_of("initial", "trim_speed"))  # fmt: skip
        throttle = scn.throttle
        if throttle is None:
            if scn.thrust_max <= 0:
                raise InputError("throttle = 'level' needs thrust_max_N > 0", scn.source)
            drag = clean.forces(speed, scn.alpha0, 0.0, atm.density)[1]
            throttle = (drag + weight * math.sin(scn.gamma)) / scn.thrust_max
            if not 0.0 <= throttle <= 1.0:  # as a given throttle is checked
                raise InputError(f"throttle = 'level': holding the speed at gamma = "
                                 f"{math.degrees(scn.gamma):g} deg takes {throttle:.4g} × "
                                 "thrust_max_N, outside 0..1 (more than the engines give, or "
                                 "negative thrust): change gamma_deg or thrust_max_N",
                                 scn.source, scn.line_of("initial", "throttle"))  # fmt: skip
        self.scenario = scn
        self.airframe = Airframe(scn.mass, scn.thrust_max)
        self.inputs: InputSchedule = default_inputs(scn, speed, throttle)
        self.aero = TruthAero(system, damage, clean, damaged, scn.damage_onset)
        self.filter_model = _filter_model(system, damage, scn, held, scn.parasite_cd)
        self.speed0, self.throttle0 = speed, throttle
        self.duration = run_duration(scn, speed)
        self.dt = 1.0 / scn.truth_rate_hz
        self.columns = list(POINT_MASS_COLUMNS)
        self.x = np.array([speed, scn.gamma, scn.heading, 0.0, 0.0, scn.altitude])
        self._left: str | None = None  # why the integration could not go on

    def _forces(self, t: float, x: np.ndarray, u: np.ndarray) -> tuple[float, float, float]:
        """(L, D, S) in N; InputError outside the atmosphere's range (a stage of the
        integration may step there: :meth:`advance` turns it into ``out_of_range``)."""
        rho = isa(float(x[IH])).density
        return self.aero.at(t).forces(float(x[0]), float(u[0]), float(u[1]), rho)

    def _derivative(self, t: float, x: np.ndarray) -> np.ndarray:
        u = self.inputs(t)
        return derivatives(x, u, *self._forces(t, x, u), self.airframe)

    def sample(self, t: float) -> Sample:
        x = self.x
        if not H_MIN <= x[IH] <= H_MAX or self._left is not None:
            # the state at t is not valid (or, when the integration stopped, not computed)
            reason = self._left or f"altitude {x[IH]:.0f} m at t = {t:.2f} s"
            return Sample(None, x.copy(), np.full(3, math.nan), (math.nan,) * 3,
                          ("out_of_range", f"{reason}: outside the ISA model's "
                           f"{H_MIN:g}..{H_MAX:g} m"))  # fmt: skip
        u = self.inputs(t)
        lift, drag, side = self._forces(t, x, u)
        xdot = derivatives(x, u, lift, drag, side, self.airframe)
        rho = isa(float(x[IH])).density
        row = [t, *x, *u, lift, drag, side, rho, *xdot[:3]]
        self._u, self._xdot = u, xdot
        outside = None
        if abs(x[IGAMMA]) > GAMMA_LIMIT:
            outside = ("out_of_range", f"|gamma| = {math.degrees(abs(x[IGAMMA])):.1f} deg > "
                       f"{math.degrees(GAMMA_LIMIT):g} deg at t = {t:.2f} s: outside the "
                       "point-mass model (singular at 90 deg)")  # fmt: skip
        return Sample(row, x.copy(), xdot[:3], (lift, drag, side), outside)

    def filter_inputs(self, t: float, sample: Sample) -> tuple[np.ndarray, dict | None]:
        return self._u, None

    def known_inputs(self, held: np.ndarray | None) -> Callable[[float], np.ndarray]:
        return self.inputs  # the scheduled inputs are known exactly (ideal inner loop)

    def advance(self, t: float, sample: Sample) -> None:
        try:
            self.x = rk4_step(lambda s: self._derivative(t, s), self.x, self.dt, k1=self._xdot)
        except InputError:  # an integration stage left the atmosphere's range
            self._left = f"the altitude left the range between t = {t:.2f} and {t + self.dt:.2f} s"

    def final_condition(self, t_end: float) -> tuple[float, np.ndarray]:
        u = self.inputs(t_end)
        return float(self.x[0]), np.array([u[0], u[1]])


class SixDofTruth(Truth):
    """JSBSim six-DOF truth (module docstring): trim, inner loop, damage injection."""

    kind = "jsbsim"

    def __init__(self, scn: Scenario, limits: Limits | None = None):
        spec = scn.sixdof
        if spec is None:
            raise InputError("not a six-DOF scenario (no [sixdof] table)", scn.source)
        if scn.speed is None:
            raise InputError("six-DOF scenarios need speed_mps or speed_kt (the trim speed)",
                             scn.source)  # fmt: skip
        system, damage, keep = lattice_and_damage(scn, limits)
        truth_system, truth_removed = _truth_lattice(scn, system, damage, limits)
        # the truth flies two configurations: the damaged one by the low-rank update of the
        # undamaged LU factors ("update", docs/damage.md), which costs a fraction of a fresh
        # factorisation of the fine lattice and none of the exact method's inverse
        aero = AirframeAero(truth_system, scn.profile, method="update", held=spec.held)
        host = spec.model.open(dt=spec.dt, lag_fix=spec.lag_fix)
        ac = SixDofAircraft(host, aero)
        trim = ac.trim(scn.speed, scn.altitude, scn.gamma, scn.heading)
        self.mass_before = ac.host.mass_properties()  # valid once JSBSim ran its IC
        model_mass = self.mass_before["mass_kg"]
        if abs(scn.mass - model_mass) > MASS_TOLERANCE * model_mass:
            raise InputError(f"[aircraft] mass_kg = {scn.mass:g}, but the JSBSim model "
                             f"{spec.aircraft!r} weighs {model_mass:.0f} kg: the filters' "
                             "model would fly another aircraft", scn.source)  # fmt: skip
        injected = damage is not None and math.isfinite(scn.damage_onset)
        if injected:
            ac.set_damage(truth_removed, scn.damage_onset, spec.ramp, spec.areal_mass)
        self.lattices = {
            "truth": {"n_panels": int(truth_system.n), "refine": list(spec.truth_refine),
                      "removed": int(truth_removed.size)},
            "filters": {"n_panels": int(system.n),
                        "removed": 0 if damage is None else int(damage.size)},
            "geometry": str(scn.geometry),
        }  # fmt: skip
        # the probing inputs are commands around the six-DOF trim (its α, not the scenario's
        # base α); explicit inputs are used as written
        self.inputs = default_inputs(scn, trim.speed, trim.throttle, alpha=trim.alpha)
        # the roll bandwidth is sized to the φ command flown (docs/aircraft.md, "The inner
        # loop"); (moves the host: before the start below)
        self.gains = ac.loop_gains(trim, self.inputs.phi, spec.bandwidths)
        self.loop = InnerLoop(ac.effectiveness(trim), trim.deflections, self.gains)
        self.duration = scn.duration if scn.duration is not None else run_duration(scn, trim.speed)
        # the filters' point-mass model: the airframe lattice with the trim deflections held
        # and the undamaged profile + fuselage drag as its CD0
        # (on the filters' lattice: the same airframe model as F3's, its own cache)
        filter_aero = self.filter_aero = AirframeAero(system, scn.profile, held=spec.held)
        _, cd_area, _ = filter_aero.configuration(np.ones(system.n, dtype=bool))
        cd0 = cd_area / system.sref + filter_aero.profile.fuselage_cd
        controls = {k: math.degrees(v) for k, v in trim.deflections.items()}
        clean = ConfigurationAero(system, system.solve_full(), cd0, controls)
        dmg = ConfigurationAero(system, filter_aero.configuration(keep)[0], cd0, controls)
        # the damage flown on both lattices: the model error a damage-size estimate lives
        # with (not for onset "never": the filters' hypothesis only, nothing flies it)
        if injected:
            fc = FlightCondition(alpha=trim.alpha, controls=controls)
            truth_keep = truth_system.keep_mask(truth_removed)
            self.lattices["loss_at_trim"] = {
                "filters": damage_loss(system, dmg.basis, fc),
                "truth": damage_loss(truth_system, aero.configuration(truth_keep)[0], fc),
            }
        self.aero = TruthAero(system, damage, clean, dmg, scn.damage_onset)
        self.filter_model = _filter_model(system, damage, scn, controls, cd0)
        self.sensor_config = scn.sixdof_sensors or SixDofSensorConfig()
        body = rigid_body(host, self.mass_before, system.ref_point)
        # F3 is told the turbulence level (as a crew report or the autopilot's turbulence
        # mode would): its rotary gusts at the trim condition (docs/sixdof-estimation.md)
        turb = TurbulenceSpec(spec.turbulence)
        gust = turb.rotary_sigma(scn.altitude, trim.speed, system.bref)
        tau = 4.0 * system.bref / (math.pi * trim.speed)  # the p-gust's break, 1/(πV/4b)
        self.sixdof_model = SixDofFilterModel(filter_aero, damage, body, self.sensor_config,
                                              tuple(gust.tolist()), tau)  # fmt: skip
        self.scenario, self.spec, self.ac, self.trim = scn, spec, ac, trim
        self.controls, self.cd0 = controls, cd0
        self.speed0, self.throttle0 = trim.speed, trim.throttle
        self.dt = spec.dt
        self.columns = list(SIXDOF_COLUMNS)
        self.state = ac.start_from(trim, scn.heading)
        # turbulence from the trimmed start, seeded from the run's seed
        host.set_turbulence(TurbulenceSpec(spec.turbulence), scn.seed)
        self.trim_thrust = self.state.thrust
        self.x_start = (self.state.north, self.state.east)

    def sample(self, t: float) -> Sample:
        s, ac, scn = self.state, self.ac, self.scenario
        cmd_u = self.inputs(t)
        ld = ac.last_loads
        rates = s.path_rates()
        x = np.array([s.speed, s.gamma, s.chi, s.north - self.x_start[0],
                      s.east - self.x_start[1], s.altitude])  # fmt: skip
        self._eta = s.thrust / scn.thrust_max if scn.thrust_max > 0 else 0.0
        row = (t, *x, s.alpha, s.beta, s.phi, self._eta, ld.lift, ld.drag, ld.side,
               s.density, *rates, s.theta, s.psi, *s.rates, cmd_u[0], cmd_u[1], cmd_u[2],
               s.surfaces["elevator"], s.surfaces["aileron"], s.surfaces["rudder"], s.thrust,
               *ld.moment, ac.damage_fraction(t), s.mass, *s.aero_rates,
               *s.gust_ned)  # fmt: skip
        self._cmd = cmd_u
        lds = (ld.lift, ld.drag, ld.side)
        six = SixDofSample(AirState.from_host(s), s.rates, np.concatenate([ld.force, ld.moment]),
                           lds)  # fmt: skip
        return Sample(row, x, rates, lds, self._validity(t, s), six)

    def sixdof_outputs(self) -> np.ndarray:
        s = self.state
        sf = s.surfaces
        return np.array([
            *s.specific_force, *s.rates, s.speed, s.alpha, s.beta, s.phi, s.theta, s.psi,
            s.north - self.x_start[0], s.east - self.x_start[1], s.altitude, s.altitude,
            sf["elevator"], sf["aileron"], sf["rudder"], s.thrust,
        ])  # fmt: skip

    def _validity(self, t: float, s: HostState) -> tuple[str, str] | None:
        """(status, reason) if the aircraft left the envelope the lattice and the inner
        loop are meant for ([sixdof] limits) or the atmosphere's range, else None."""
        spec = self.spec
        lo, hi = spec.alpha_limits
        p, q, r = s.rates
        rl, bl, sl = spec.rate_limit, spec.bank_limit, spec.beta_limit
        if (H_MIN <= s.altitude <= H_MAX and -bl <= s.phi <= bl and lo <= s.alpha <= hi
                and -sl <= s.beta <= sl and -rl <= p <= rl and -rl <= q <= rl
                and -rl <= r <= rl):  # fmt: skip
            return None  # the usual case, in one chained test (this runs every step)
        deg = math.degrees
        at = f"at t = {t:.2f} s"
        if not H_MIN <= s.altitude <= H_MAX:
            return ("out_of_range", f"altitude {s.altitude:.0f} m {at}: outside the ISA "
                    f"model's {H_MIN:g}..{H_MAX:g} m")  # fmt: skip
        if abs(s.phi) > spec.bank_limit:
            return ("lost_control", f"bank {deg(s.phi):.1f} deg {at}: beyond "
                    f"±{deg(spec.bank_limit):g} deg")  # fmt: skip
        if not lo <= s.alpha <= hi:
            return ("lost_control", f"alpha {deg(s.alpha):.1f} deg {at}: outside "
                    f"{deg(lo):g}..{deg(hi):g} deg")  # fmt: skip
        if abs(s.beta) > spec.beta_limit:
            return ("lost_control", f"sideslip {deg(s.beta):.1f} deg {at}: beyond "
                    f"±{deg(spec.beta_limit):g} deg")  # fmt: skip
        rate = max(abs(r) for r in s.rates)
        if rate > spec.rate_limit:
            return ("lost_control", f"body rate {deg(rate):.1f} deg/s {at}: beyond "
                    f"{deg(spec.rate_limit):g} deg/s")  # fmt: skip
        return None

    def filter_inputs(self, t: float, sample: Sample) -> tuple[np.ndarray, dict | None]:
        s, cmd = self.state, self._cmd
        if self.spec.filter_inputs == "measured":
            u = np.array([s.alpha, s.beta, s.phi, self._eta])
        else:
            u = np.array([cmd[0], cmd[1], cmd[2], self._eta])
        controls = None
        if self.spec.filter_controls == "measured":
            controls = {k: math.degrees(v) for k, v in s.surfaces.items()}
        return u, controls

    def known_inputs(self, held: np.ndarray | None) -> Callable[[float], np.ndarray]:
        return lambda _t: held  # zero-order hold of the inputs measured at the interval start

    def advance(self, t: float, sample: Sample) -> None:
        cmd = self._cmd
        c = self.loop.commands(self.state, cmd[0], cmd[1], cmd[2], self.dt)
        self.ac.host.set_surface_commands(c["elevator"], c["aileron"], c["rudder"])
        self.state = self.ac.host.step(self.ac.loads)

    def final_condition(self, t_end: float) -> tuple[float, np.ndarray]:
        s = self.state
        return float(s.speed), np.array([s.alpha, s.beta])

    def summary(self, table: pd.DataFrame) -> dict:
        trim, scn, ac = self.trim, self.scenario, self.ac
        # command tracking, from the recorded table (the commands are logged beside the states)
        err = {k: (table[f"{k}_rad"] - table[f"{k}_cmd_rad"]).to_numpy()
               for k in ("phi", "alpha", "beta")}  # fmt: skip
        after = table.t.to_numpy() >= scn.damage_onset + 5.0

        def rms_deg(key: str) -> float:
            return float(np.degrees(np.sqrt(np.mean(np.square(err[key])))))

        phi_after = np.abs(err["phi"][after])
        return {
            "truth": "jsbsim",
            "trim": {
                "speed_mps": trim.speed,
                "alpha_deg": math.degrees(trim.alpha),
                "throttle": trim.throttle,
                "bank_deg": math.degrees(trim.phi),
                "deflections_deg": self.controls,
                "residual": trim.residual,
                "evaluations": trim.evaluations,
            },  # fmt: skip
            "tracking": {
                "max_abs_phi_error_deg_from_onset_plus_5s": (
                    float(np.degrees(np.max(phi_after))) if after.any() else None
                ),
                "rms_alpha_error_deg": rms_deg("alpha"),
                "rms_beta_error_deg": rms_deg("beta"),
                "rms_phi_error_deg": rms_deg("phi"),
            },
            "mass_loss": None
            if ac.lost_mass <= 0.0
            else {
                "areal_mass_kgpm2": self.spec.areal_mass,
                "lost_mass_kg": ac.lost_mass,
                "lost_centroid_m": ac.lost_centroid.tolist(),
                "before": self.mass_before,
                "at_end": ac.host.mass_properties(),
            },  # fmt: skip
            "inner_loop": {  # docs/aircraft.md, "The inner loop"
                "omega_alpha_radps": self.gains.omega_alpha,
                "omega_phi_radps": self.gains.omega_phi,
                "omega_beta_radps": self.gains.omega_beta,
                "limits_deg": {k: math.degrees(v) for k, v in self.gains.limits.items()},
            },
            "filters_cd0": self.cd0,
            "trim_thrust_N": self.trim_thrust,
            "lattices": self.lattices,
            "turbulence": self.spec.turbulence,
        }


def damage_loss(system: VLMSystem, damaged: CirculationBasis, fc: FlightCondition) -> dict:
    """The lattice's coefficients lost to a damage at ``fc``: damaged − undamaged CL, CY,
    Cl, Cm, Cn (wind-axis lift; body-axis moments about the reference point,
    docs/conventions.md). Compared between the filters' and the truth's lattice it is the
    damage's model error that a damage-size estimate such as F3's θ cannot tell from a size
    (docs/aircraft.md, "Check the damage on both lattices")."""
    clean, hurt = system.coefficients(system.solve_full(), fc), system.coefficients(damaged, fc)
    return {k: getattr(hurt, k) - getattr(clean, k) for k in ("CL", "CY", "Cl", "Cm", "Cn")}


def _truth_lattice(
    scn: Scenario, system: VLMSystem, damage: ResolvedDamage | None, limits: Limits | None
) -> tuple[VLMSystem, np.ndarray]:
    """The six-DOF truth's lattice — the filters' airframe refined by ``[sixdof]
    truth_refine`` — and the damage carried over to it geometrically (0-based removed
    panels; InputError naming the [damage] table if it does not fit)."""
    ks, kc = scn.sixdof.truth_refine
    removed = np.zeros(0, dtype=int) if damage is None else damage.removed
    if (ks, kc) == (1, 1):
        return system, removed
    fine = shared_system(scn.geometry, (ks, kc), limits, scn.placement, scn.missing_airfoils)
    if isinstance(scn.damage, ControlLoss) and scn.damage.truth_panels == "own":
        # the panels aft of the hinge on the truth's own chordwise panelling
        return fine, scn.damage.resolve(fine.lattice).removed
    if damage is not None:
        try:
            removed = transfer(damage, fine.lattice)
        except DamageError as exc:
            raise InputError(f"[damage] on the truth lattice: {exc.reason}", scn.source,
                             scn.damage_line) from None  # fmt: skip
    return fine, removed


def rigid_body(host: JSBSimHost, mass: dict[str, float], ref_point: np.ndarray) -> RigidBody:
    """F3's rigid body from the JSBSim model's mass properties (the load sheet), the
    lattice's reference point and the engines' mean position (structural frame → body axes
    about the CG; :meth:`~testbed.flight.rigid_body.RigidBody.from_mass_properties`)."""
    return RigidBody.from_mass_properties(mass, ref_point, host.thruster_locations().mean(axis=0))


def make_truth(scn: Scenario, limits: Limits | None = None) -> Truth:
    """The scenario's truth: six-DOF if it has a [sixdof] table, else the point mass; its
    lattice within ``limits`` (default: from the environment)."""
    truth = SixDofTruth if scn.sixdof is not None else PointMassTruth
    return truth(scn, limits)
