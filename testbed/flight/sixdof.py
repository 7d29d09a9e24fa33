"""The six-DOF testbed: JSBSim flies the transport on full-VLM (damaged) loads under the
inner loop; trim, hold flights, damage injection and the per-step load callback live here.

Trim (Python side, JSBSim's own trim cannot see Python-set loads): six unknowns against the
six body accelerations u̇, v̇, ẇ, ṗ, q̇, ṙ, solved with scipy's hybrid Powell method; each
evaluation sets the initial condition (attitude, body velocity and body rates), settles the
engines, sets the loads and re-evaluates the accelerations at the frozen state. The
unknowns are α, δe, δa, δr and

* straight flight (the default): throttle and bank φ at a given γ and sideslip β (β = 0
  unless given). Without damage the lateral unknowns come out zero; with it, the
  lateral–directional trim;
* a steady coordinated turn at a given bank φ (``bank=``, + right) and γ: throttle and β.
  The body rates are those of a turn at ω about the vertical, (p, q, r) = ω (−sin θ,
  sin φ cos θ, cos φ cos θ), with the ω of zero lateral specific force (the ball centred):
  ω = g sin φ cos θ / (u cos θ cos φ + w sin θ) — g tan φ / V in level flight at small α —
  and g JSBSim's apparent gravity at the altitude (:meth:`SixDofAircraft.gravity`). The
  heading changes in the turn; the residual is that of the initial instant (JSBSim's u̇ …
  are body-frame derivatives, zero in a steady turn);
* at a given throttle (``throttle=``, e.g. 1.0: the maximum climb): γ instead of the
  throttle (``gamma`` is then the starting guess).

Surfaces beyond their travel (:data:`SURFACE_LIMITS`, read from the aircraft file by
:func:`surface_limits`) are not a trim failure: the trim reports the deflections, the
caller decides (:meth:`Trim.beyond_travel`). α outside :data:`TRIM_ALPHA` and an unknown
throttle outside 0..1 are (:class:`TrimError`).

A hold flight (:meth:`SixDofAircraft.hold`) starts JSBSim at a trim and flies it under the
inner loop commanding the trim's α, β, φ at the trim throttle: :class:`HoldResult` says
whether the trim can be held (surfaces off their stops, bank and α kept).
"""

from __future__ import annotations

import functools
import math
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import OptimizeResult, root

from testbed.common.errors import InputError, InputWarning
from testbed.common.resources import aircraft_dir
from testbed.common.units import G0
from testbed.flight.airframe import AirframeAero, AirState, Loads
from testbed.flight.atmosphere import H_MAX, H_MIN
from testbed.flight.inner_loop import (
    Bandwidths,
    Effectiveness,
    InnerLoop,
    LoopGains,
    Modes,
    scaled_gains,
    unstable_modes,
    with_bandwidths,
)
from testbed.flight.inputs import Channel
from testbed.flight.jsbsim_host import (
    EnginesNotSettled,
    HostError,
    HostState,
    JSBSimHost,
    actuator_travel,
    apparent_gravity,
    pitch_attitude,
)
from testbed.flight.trim_model import LEVEL, TrimModel, environment_from_host
from testbed.vlm.system import FlightCondition

SURFACES = ("elevator", "aileron", "rudder")
TRIM_ALPHA = (-0.2, 0.35)  # rad: the range in which the attached-flow lattice holds
# travel limits (rad) of aircraft/transport/transport.xml's actuators (their <clipto>;
# :func:`surface_limits` reads them from any aircraft file, a test checks these)
SURFACE_LIMITS = {"elevator": 0.44, "aileron": 0.35, "rudder": 0.44}
MAX_BANK = math.radians(80.0)  # a steady turn beyond this is not a meaningful request
# the trim's first throttle guess, then those it starts from again if the solver does not
# converge from it (a model whose thrust falls as the throttle opens near the guess sends
# the solver away: the stock p51d's Merlin at 36..40 inHg; docs/aircraft.md, step 1)
TRIM_THROTTLE_STARTS = (0.5, 0.3, 0.7, 0.15, 0.9)
TRIM_RESIDUAL_MAX = 1e-4  # a trim's largest scaled residual (ft/s², 10 × rad/s²)
# the IC properties a trim evaluation writes (cached nodes, like the host's)


class TrimError(HostError):
    """The requested condition has no trim (docs/jsbsim.md): a run reports ``no_trim``."""


def surface_limits(path: str | Path) -> dict[str, float]:
    """Travel limits (rad) of the actuators writing ``fcs/<surface>-pos-rad`` in a JSBSim
    aircraft file, from their ``<clipto>``; HostError if one of :data:`SURFACES` has none
    or an asymmetric one (the inner loop takes one magnitude per surface)."""
    out: dict[str, float] = {}
    for surface, (lo, hi) in actuator_travel(ET.parse(path).getroot(), path).items():
        if surface in SURFACES and not (lo == -hi and hi > 0.0):
            raise HostError(f"{path}: {surface} travel {lo:g}..{hi:g} rad: expected a "
                            "symmetric range around zero")  # fmt: skip
        out[surface] = hi
    missing = [k for k in SURFACES if k not in out]
    if missing:
        raise HostError(f"{path}: no <clipto> travel limit on the actuator of {missing}")
    return {k: out[k] for k in SURFACES}


def turn_rates(omega: float, phi: float, theta: float) -> tuple[float, float, float]:
    """Body rates (p, q, r) of a rotation at ω (rad/s, + right) about the vertical:
    ω times the down axis in body axes, (−sin θ, sin φ cos θ, cos φ cos θ)."""
    return (-omega * math.sin(theta), omega * math.sin(phi) * math.cos(theta),
            omega * math.cos(phi) * math.cos(theta))  # fmt: skip


def coordinated_turn_rate(g: float, phi: float, theta: float, u: float, w: float) -> float:
    """Turn rate ω (rad/s) about the vertical at which a steady turn has no lateral
    specific force: the body-y part of the acceleration ω ẑ × v equals that of gravity,
    ω (u cos θ cos φ + w sin θ) = g sin φ cos θ (u, w body velocities, m/s)."""
    lateral = u * math.cos(theta) * math.cos(phi) + w * math.sin(theta)
    return g * math.sin(phi) * math.cos(theta) / lateral


# the trim residual's weights: body accelerations in ft/s², angular ones (rad/s²) × 10
_TRIM_SCALE = np.array([1.0, 1.0, 1.0, 10.0, 10.0, 10.0])


def _check_trim_request(bank: float | None, beta: float, throttle: float | None) -> None:
    """InputError for a trim request (:meth:`SixDofAircraft.trim`, angles in rad) that asks
    for no steady flight: both a bank and a sideslip, a turn at MAX_BANK or more, a
    sideslip of 90° or more, a throttle outside 0..1."""
    if bank is not None and beta != 0.0:
        raise InputError("trim: give the bank (a turn, beta free) or the sideslip "
                         "(straight flight, bank free), not both")  # fmt: skip
    if bank is not None and not abs(bank) < MAX_BANK:
        raise InputError(f"trim: bank {math.degrees(bank):g} deg: a steady turn needs "
                         f"|bank| < {math.degrees(MAX_BANK):g} deg")  # fmt: skip
    if not abs(beta) < 0.5 * math.pi:
        raise InputError(f"trim: sideslip {math.degrees(beta):g} deg outside ±90 deg")
    if throttle is not None and not 0.0 <= throttle <= 1.0:
        raise InputError(f"trim: throttle {throttle:g} outside 0..1")


@dataclass(frozen=True)
class _TrimRequest:
    """What :meth:`SixDofAircraft.trim` is asked for: speed (m/s), altitude (m), flight
    path γ (rad; the starting guess with a throttle), JSBSim's heading ψ (rad), the bank
    (rad, + right; None: straight flight, φ free), the sideslip β (rad) of straight
    flight, the throttle (None: free, γ given) and the g (m/s²) of a turn's rate."""

    speed: float
    altitude: float
    gamma: float
    heading: float
    bank: float | None
    beta: float
    throttle: float | None
    gravity: float

    @property
    def turn(self) -> bool:
        """A steady coordinated turn at the bank (β free)."""
        return self.bank is not None

    @property
    def fixed_throttle(self) -> bool:
        """The throttle given, γ free."""
        return self.throttle is not None

    def unpack(self, xv: np.ndarray) -> tuple[float, ...]:
        """(α, γ, throttle, φ, β) of the unknowns xv = (α, γ or throttle, δe, δa, δr, φ or
        β), the given ones from the request (rad, throttle 0..1)."""
        alpha, x2, _, _, _, x6 = (float(v) for v in xv)
        gam, thr = (x2, self.throttle) if self.fixed_throttle else (self.gamma, x2)
        phi, bet = (self.bank, x6) if self.turn else (x6, self.beta)
        return alpha, gam, thr, phi, bet

    def describe(self) -> str:
        """What was asked for, in words, for the error messages."""
        if self.bank is not None:
            side = "right" if self.bank > 0 else "left"
            return f"a {abs(math.degrees(self.bank)):g} deg {side} turn"
        if self.throttle is not None:
            return f"flight at throttle {self.throttle:g}"
        if self.beta != 0.0:
            return f"straight flight at sideslip {math.degrees(self.beta):g} deg"
        return "level flight"

    def check_solution(self, sol: OptimizeResult, res: float, alpha: float, gam: float,
                       thr: float) -> None:  # fmt: skip
        """TrimError unless the solver's result ``sol`` (max scaled residual ``res``;
        α, γ in rad, throttle ``thr``) is a trim: converged, α within TRIM_ALPHA, the
        throttle within 0..1 (when free), the flight path short of vertical (when free)."""
        bank, throttle = self.bank, self.throttle
        what = self.describe()
        where = (f"no trim at {self.speed:.1f} m/s, {self.altitude:.0f} m, gamma "
                 f"{math.degrees(self.gamma):g} deg")  # fmt: skip
        if self.turn:
            where += f", bank {math.degrees(bank):g} deg"
        if self.fixed_throttle:
            where = (f"no trim at {self.speed:.1f} m/s, {self.altitude:.0f} m, throttle "
                     f"{throttle:g}" + (f", bank {math.degrees(bank):g} deg" if self.turn
                                        else ""))  # fmt: skip
        found = f"alpha {math.degrees(alpha):.2f} deg, " + (
            f"gamma {math.degrees(gam):.2f} deg" if self.fixed_throttle else f"throttle {thr:.3f}"
        )
        if not sol.success or res > TRIM_RESIDUAL_MAX:
            raise TrimError(f"{where}: the solver did not converge ({sol.message.rstrip('.')};"
                            f" {found}, max residual {res:.2e})")  # fmt: skip
        if not TRIM_ALPHA[0] < alpha < TRIM_ALPHA[1]:
            lo, hi = (math.degrees(v) for v in TRIM_ALPHA)
            raise TrimError(f"{where}: {what} needs alpha {math.degrees(alpha):.1f} deg, "
                            f"outside the lattice's {lo:.1f}..{hi:.1f} deg (too slow or too "
                            "fast for this aircraft)")  # fmt: skip
        if not self.fixed_throttle and not 0.0 < thr <= 1.0:
            raise TrimError(f"{where}: {what} needs throttle {thr:.2f}, outside "
                            "0..1 (not enough thrust)")  # fmt: skip
        if self.fixed_throttle and not abs(gam) < 0.5 * math.pi - 1e-3:
            raise TrimError(f"{where}: no steady flight path (gamma {math.degrees(gam):.1f} "
                            "deg)")  # fmt: skip


@dataclass
class Trim:
    """A trimmed condition: angles (rad), throttle, surface deflections (rad), residual
    (the largest scaled body acceleration: ft/s², 10 × rad/s²), evaluations; the sideslip,
    the body rates (rad/s, relative to the Earth) and the turn rate ω about the vertical
    of a turn, the heading (rad, JSBSim's ψ at the start), the g (m/s²) the turn rate used
    and whether the damaged configuration was trimmed."""

    speed: float
    altitude: float
    gamma: float
    alpha: float
    phi: float
    throttle: float
    deflections: dict[str, float]
    residual: float
    evaluations: int
    beta: float = 0.0
    rates: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turn_rate: float = 0.0
    heading: float = 0.0
    gravity: float = G0
    damaged: bool = False

    def beyond_travel(self, limits: dict[str, float] | None = None) -> dict[str, float]:
        """The surfaces whose trim deflection exceeds its travel (``limits``, rad; default
        :data:`SURFACE_LIMITS`), with the deflection (rad)."""
        lim = SURFACE_LIMITS if limits is None else limits
        return {k: v for k, v in self.deflections.items() if k in lim and abs(v) > lim[k]}


@dataclass
class HoldResult:
    """A hold flight (:meth:`SixDofAircraft.hold`): its time series and figures.

    ``series`` has one row per step (the start included): t (s), speed (m/s), altitude (m),
    alpha, beta, phi, theta, psi, gamma (rad), p, q, r (rad/s), the surface positions
    elevator, aileron, rudder (rad) and the inner loop's commands elevator_cmd … (rad,
    the command issued at that state; none in the last row). ``limits`` are the surfaces'
    travel (rad); ``ended`` says why the flight stopped before its length (None: it flew
    it all). Deviations are from the trim: Δh from the trimmed path h₀ + V sin γ · t.

    It "stayed controlled" (:attr:`controlled`) when no surface sat on its stop for more
    than ``stop_time_limit`` seconds in total and |Δφ| < ``phi_limit``, |Δα| <
    ``alpha_limit`` throughout; else :attr:`status` is "saturated" (a surface over its
    stop-time limit) or "departed" (bank or α lost with the surfaces free). A surface is
    on its stop within ``stop_tolerance`` (rad) of its limit. The thresholds are fields:
    ``dataclasses.replace(result, phi_limit=…)`` re-judges the same flight."""

    trim: Trim
    series: pd.DataFrame
    limits: dict[str, float]
    dt: float
    ended: str | None = None
    stop_time_limit: float = 1.0  # s, total per surface
    phi_limit: float = math.radians(5.0)
    alpha_limit: float = math.radians(2.0)
    stop_tolerance: float = 1e-4  # rad

    def _on_stop(self, surface: str) -> np.ndarray:
        """Per step (each row but the last stands for the step after it): on the stop."""
        lim = self.limits[surface]
        on = np.abs(self.series[surface].to_numpy()) >= lim - self.stop_tolerance
        return on[:-1] if on.size > 1 else on

    @property
    def duration(self) -> float:
        """Flown time (s)."""
        return float(self.series.t.iloc[-1] - self.series.t.iloc[0])

    @property
    def time_on_stop(self) -> dict[str, float]:
        """Total time (s) each surface sat on its travel limit."""
        return {k: float(self._on_stop(k).sum() * self.dt) for k in SURFACES}

    @property
    def saturation(self) -> dict[str, float]:
        """Fraction of the flight each surface sat on its travel limit."""
        return {k: float(self._on_stop(k).mean()) for k in SURFACES}

    def _max_dev(self, column: str, reference: float | np.ndarray) -> float:
        return float(np.max(np.abs(self.series[column].to_numpy() - reference)))

    @property
    def max_dalpha(self) -> float:
        """max |α − α_trim| (rad)."""
        return self._max_dev("alpha", self.trim.alpha)

    @property
    def max_dphi(self) -> float:
        """max |φ − φ_trim| (rad)."""
        return self._max_dev("phi", self.trim.phi)

    @property
    def max_dspeed(self) -> float:
        """max |V − V_trim| (m/s)."""
        return self._max_dev("speed", self.trim.speed)

    @property
    def max_daltitude(self) -> float:
        """max |h − (h_trim + V sin γ · t)| (m): from the trimmed flight path."""
        tr = self.trim
        t = self.series.t.to_numpy() - self.series.t.iloc[0]
        return self._max_dev("altitude", tr.altitude + tr.speed * math.sin(tr.gamma) * t)

    @property
    def saturated(self) -> bool:
        return any(v > self.stop_time_limit for v in self.time_on_stop.values())

    @property
    def controlled(self) -> bool:
        return (not self.saturated and self.ended is None and self.max_dphi < self.phi_limit
                and self.max_dalpha < self.alpha_limit)  # fmt: skip

    @property
    def status(self) -> str:
        """The verdict: "controlled", "saturated" or "departed" (class docstring)."""
        if self.controlled:
            return "controlled"
        return "saturated" if self.saturated else "departed"

    def summary(self) -> dict:
        """The figures as plain data (degrees for angles)."""
        deg = math.degrees
        return {
            "status": self.status,
            "duration_s": self.duration,
            "ended": self.ended,
            "saturation": self.saturation,
            "time_on_stop_s": self.time_on_stop,
            "max_dalpha_deg": deg(self.max_dalpha),
            "max_dphi_deg": deg(self.max_dphi),
            "max_dspeed_mps": self.max_dspeed,
            "max_daltitude_m": self.max_daltitude,
        }


# a hold stops early once the aircraft is far outside the lattice's envelope (the figures
# have judged it long before): bank beyond ±90°, α outside −20..35°, the ISA's altitudes
HOLD_END_BANK = math.radians(90.0)
HOLD_END_ALPHA = (math.radians(-20.0), math.radians(35.0))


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
        self.lost_mass = 0.0  # kg, the removed part's (set_damage)
        self.lost_centroid: np.ndarray | None = None
        self._mass_fraction = 0.0
        self.last_loads: Loads | None = None
        self.override: dict[str, float] | None = None  # deflections used instead of JSBSim's
        if host.external_loads:  # the lattice's moments are about its reference point
            host.set_moment_reference(aero.system.ref_point)

    @functools.cached_property
    def surface_limits(self) -> dict[str, float]:
        """The travel (rad) of the inner loop's controls
        (:meth:`~testbed.flight.jsbsim_host.JSBSimHost.surface_limits`: the built-in
        aircraft's actuator ``<clipto>``, a model's calibrated FCS; read on first use)."""
        return self.host.surface_limits()

    def set_damage(
        self, removed: np.ndarray, onset: float, ramp: float = 0.0, areal_mass: float = 0.0
    ) -> None:
        """Remove panels (0-based) at ``onset`` (s), blended in over ``ramp`` (s). With
        ``areal_mass`` (kg/m² of planform, 0: off) the removed part's mass leaves too: a
        point mass at the removed panels' area centroid (its own inertia about that point,
        second order for a strip of wing, is neglected), scaled like the loads during a
        ramp and switched with them (:meth:`loads`); JSBSim moves the CG and the inertias."""
        if not areal_mass >= 0.0:
            raise InputError(f"areal mass {areal_mass} kg/m²: expected >= 0")
        if self._mass_fraction != 0.0:  # a previous damage's mass is applied: restore it
            self.host.set_lost_mass(0.0, self.lost_centroid)
        self.keep_damaged = self.keep_clean.copy()
        self.keep_damaged[removed] = False
        self.onset, self.ramp = onset, ramp
        la = self.aero.system.lattice
        area = la.area[removed]
        self.lost_mass = float(areal_mass * area.sum())
        self.lost_centroid = (area @ la.centroid[removed]) / area.sum() if area.size else None
        if self.lost_mass > 0.0:  # checks the model's placeholder now, not at the onset
            self.host.set_lost_mass(0.0, self.lost_centroid)
        self._mass_fraction = 0.0

    def _update_mass(self, t: float) -> None:
        """The lost part's mass at time t (a no-op without mass loss or while the damage
        fraction is unchanged)."""
        if self.lost_mass <= 0.0:
            return
        w = self.damage_fraction(t)
        if w != self._mass_fraction:
            self.host.set_lost_mass(w * self.lost_mass, self.lost_centroid)
            self._mass_fraction = w

    def damage_fraction(self, t: float) -> float:
        if t < self.onset:
            return 0.0
        if self.ramp <= 0.0:
            return 1.0
        return min(1.0, (t - self.onset) / self.ramp)

    def loads(self, s: HostState) -> tuple[np.ndarray, np.ndarray]:
        """Body force (N) and moment (N·m) about AERORP at this state (the JSBSim callback).

        The lattice flies relative to the airmass: airspeed, α, β and the rates p, q, r
        from JSBSim's airmass-relative values, so turbulence enters the loads. JSBSim's wind
        field is uniform over the airframe; its gradients enter only as the Dryden rotary
        components, which the airmass-relative rates include (p_aero = p − p_turb …)."""
        air = AirState.from_host(s, self.override)
        # the mass changes with the loads, at the same state time: JSBSim's mass balance
        # runs in the frozen re-evaluation that follows (integration suspended, models not)
        self._update_mass(s.t)
        w = self.damage_fraction(s.t)
        if w <= 0.0:
            ld = self.aero.loads(self.keep_clean, air)
        elif w >= 1.0:
            ld = self.aero.loads(self.keep_damaged, air)
        else:
            a = self.aero.loads(self.keep_clean, air)
            b = self.aero.loads(self.keep_damaged, air)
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
    def gravity(self, altitude: float) -> float:
        """:func:`apparent_gravity` of the host at ``altitude`` (m/s²): not for use during
        a flight."""
        return apparent_gravity(self.host, altitude)

    def trim(self, speed: float, altitude: float, gamma: float = 0.0, heading: float = 0.0,
             damaged: bool = False, tol: float = 1e-7, *, bank: float | None = None,
             beta: float = 0.0, throttle: float | None = None) -> Trim:  # fmt: skip
        """Six-equation trim (module docstring); TrimError if there is none.

        Unknowns α, δe, δa, δr and: the throttle (γ given) or, with ``throttle``, γ
        (``gamma`` the starting guess); the bank φ (straight flight at sideslip ``beta``)
        or, with ``bank``, β (a steady coordinated turn at that bank, + right). ``heading``
        is JSBSim's ψ at the start (the Earth's rotation makes the trim depend on it at
        the 1e-5 level); ``damaged`` trims the damaged configuration. Leaves JSBSim at the
        trimmed state (override deflections: call :meth:`start_from` to fly it)."""
        _check_trim_request(bank, beta, throttle)
        saved_onset = self.onset
        self.onset = -math.inf if damaged else math.inf
        g = self.gravity(altitude)  # the turn rate's (reported for any trim)
        ask = _TrimRequest(speed, altitude, gamma, heading, bank, beta, throttle, g)
        last = {"n": 0}  # the residual's evaluations, the last one's turn and body rates
        residual = functools.partial(self._trim_residual, ask, last)
        load_factor = 1.0 / math.cos(bank) if ask.turn else 1.0
        x0 = self._initial_guess(speed, altitude, load_factor)
        # x0[1]: the throttle, or γ with a fixed throttle; a free throttle is started again
        # from the other guesses while the solver fails
        starts = TRIM_THROTTLE_STARTS if not ask.fixed_throttle else (gamma,)
        tried = []  # (solution, residual) from each start
        try:
            for start in starts:
                x0[1] = start
                sol = root(residual, x0, method="hybr", options={"xtol": tol})
                tried.append((sol, float(np.max(np.abs(residual(sol.x)))) if sol.success
                              else math.inf))  # fmt: skip
                if tried[-1][1] <= TRIM_RESIDUAL_MAX:
                    break
        except EnginesNotSettled as exc:  # at one of the solver's trials, not a trim
            thr = last["throttle"]
            beyond = (f" (the trial's throttle {thr:.2f} is outside 0..1: the condition may "
                      "need more thrust than the engines give)" if not 0.0 <= thr <= 1.0
                      else "")  # fmt: skip
            raise TrimError(f"no trim at {speed:.1f} m/s, {altitude:.0f} m: at one of the "
                            f"trim solver's trials{beyond}, {exc.reason}") from None  # fmt: skip
        finally:
            self.override = None
            self.onset = saved_onset
        # none converged: the first start's solution is the one reported (as before)
        sol, res = tried[-1] if tried[-1][1] <= TRIM_RESIDUAL_MAX else tried[0]
        alpha, gam, thr, phi, bet = ask.unpack(sol.x)
        try:
            ask.check_solution(sol, res, alpha, gam, thr)
        except TrimError as exc:
            if len(tried) == 1 or res <= TRIM_RESIDUAL_MAX:  # (a later start's trim refused)
                raise
            raise TrimError(f"{exc.reason} (from the first throttle guess, "
                            f"{starts[0]:g}; started again from "
                            f"{', '.join(f'{v:g}' for v in starts[1:])}: none converged)"
                            ) from None  # fmt: skip
        de, da, dr = (float(v) for v in sol.x[2:5])
        return Trim(speed, altitude, gam, alpha, phi, thr,
                    {**self.aero.held, "elevator": de, "aileron": da, "rudder": dr}, res,
                    last["n"],
                    beta=bet, rates=tuple(float(v) for v in last["rates"]),
                    turn_rate=float(last["omega"]), heading=heading, gravity=g,
                    damaged=damaged)  # fmt: skip

    def _trim_residual(self, ask: _TrimRequest, last: dict, xv: np.ndarray) -> np.ndarray:
        """The trim's residual at the unknowns xv (:meth:`_TrimRequest.unpack`; xv[2:5] =
        δe, δa, δr, rad): JSBSim's body accelerations u̇, v̇, ẇ (ft/s²) and 10 × ṗ, q̇, ṙ
        (rad/s²) at the state they make, with the loads of the configuration ``onset``
        selects; 1e6 everywhere for angles no attitude has. Counts the calls in
        ``last["n"]`` and keeps the turn rate ω (rad/s) and body rates of the last there."""
        last["n"] += 1
        alpha, gam, thr, phi, bet = ask.unpack(xv)
        last["throttle"] = thr
        de, da, dr = (float(v) for v in xv[2:5])
        ca, sa, cb = math.cos(alpha), math.sin(alpha), math.cos(bet)
        try:
            theta = pitch_attitude(alpha, bet, phi, gam)
        except InputError:  # an unknown outside any attitude: steer the solver back
            return np.full(6, 1e6)
        omega = 0.0
        if ask.turn:
            u, w = ask.speed * ca * cb, ask.speed * sa * cb
            omega = coordinated_turn_rate(ask.gravity, phi, theta, u, w)
        rates = turn_rates(omega, phi, theta)
        host = self.host
        host.set_initial(ask.speed, ask.altitude, gam, ask.heading, alpha, phi, bet, rates)
        host.set_throttle(thr)
        host.set_surface_commands(de, da, dr)
        host.run_ic()
        host.start_engines()
        self.override = {**self.aero.held, "elevator": de, "aileron": da, "rudder": dr}
        host.evaluate_frozen(self.loads)
        last["omega"], last["rates"] = omega, rates
        get = host.get
        acc = np.array([get("udot"), get("vdot"), get("wdot"),
                        get("pdot"), get("qdot"), get("rdot")])  # fmt: skip
        return acc * _TRIM_SCALE

    def _initial_guess(self, speed: float, altitude: float, load_factor: float = 1.0):
        from testbed.flight.atmosphere import isa

        s = self.aero.system
        basis = s.solve_full()
        rho = isa(altitude).density
        w = self.host.mass_properties()["mass_kg"] * G0
        cl_req = load_factor * w / (0.5 * rho * speed * speed * s.sref)
        c0 = s.coefficients(basis, FlightCondition(alpha=0.0)).CL
        c1 = s.coefficients(basis, FlightCondition(alpha=0.05)).CL
        alpha = (cl_req - c0) / ((c1 - c0) / 0.05)
        return np.array([alpha, TRIM_THROTTLE_STARTS[0], 0.0, 0.0, 0.0, 0.0])

    def loop_gains(self, trim: Trim, phi_command: Channel | None = None,
                   bandwidths: Bandwidths | None = None) -> LoopGains:  # fmt: skip
        """The inner loop's gains at ``trim`` (docs/aircraft.md, "The inner loop"): the
        built-in transport's as tuned (:class:`LoopGains`, the reference), any other
        aircraft's scaled by its modes (:func:`~testbed.flight.inner_loop.scaled_gains`,
        :meth:`modes`), ω_φ raised where need be to track ``phi_command`` (the φ input
        channel to be flown; None: no such floor); then the bandwidths ``bandwidths`` sets
        by hand (:func:`~testbed.flight.inner_loop.with_bandwidths`); the travel limits
        the host's."""
        limits = dict(self.surface_limits)
        if self.host.path.resolve() == (aircraft_dir() / "transport" / "transport.xml").resolve():
            gains = LoopGains(limits=limits)
        else:
            modes = self.modes(trim)
            gains = scaled_gains(modes, limits, phi_command=phi_command)
            bad = unstable_modes(modes)
            if bad and bandwidths is None:  # scaled from a diverging mode: say so
                warnings.warn(InputWarning(
                    f"the trim model's {' and '.join(bad)} is unstable at the trim, and the "
                    f"inner loop's bandwidths are scaled from it (ω_α, ω_φ, ω_β "
                    f"{gains.omega_alpha:.2f}, {gains.omega_phi:.2f}, {gains.omega_beta:.2f} "
                    "rad/s): check the deck's fin and [aircraft.profile] (docs/aircraft.md, "
                    "step 6), or set [sixdof] bandwidths_radps"), stacklevel=2)  # fmt: skip
        return gains if bandwidths is None else with_bandwidths(gains, bandwidths)

    def modes(self, trim: Trim) -> Modes:
        """The undamaged aircraft's modes at the trim's speed, altitude and γ: the trim
        model's linearisation (:meth:`~testbed.flight.trim_model.TrimModel.modes`) with
        this host's mass, gravity and a thrust table of 0.9, 1, 1.1 × the speed and
        throttles 0, ½, 1; TrimError if the trim model finds no trim there. Moves the
        host: not for use during a flight."""
        v = trim.speed
        env = environment_from_host(self.host, self.aero.system.ref_point, trim.altitude,
                                    speeds=np.array([0.9 * v, v, 1.1 * v]),
                                    throttles=np.array([0.0, 0.5, 1.0]))  # fmt: skip
        model = TrimModel(self.aero, self.keep_clean, env)
        point = model.trim(LEVEL, v, gamma=trim.gamma)
        if not point.converged:
            raise TrimError(f"the trim model finds no level trim at {v:.1f} m/s, "
                            f"{trim.altitude:.0f} m (for the inner loop's modes)")  # fmt: skip
        return model.modes(point)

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
            a = self.aero.loads(keep, AirState(trim.speed, 1.0, trim.alpha, 0.0, (0.0,) * 3, up))
            b = self.aero.loads(keep, AirState(trim.speed, 1.0, trim.alpha, 0.0, (0.0,) * 3, dn))
            qbar = 0.5 * trim.speed**2
            out[name] = (a.moment[axis] - b.moment[axis]) / (2 * h) / qbar
        mp = self.host.mass_properties()
        return Effectiveness(
            m_de=out["elevator"],
            l_da=out["aileron"],
            n_dr=out["rudder"],
            ixx=mp["ixx_kgm2"],
            iyy=mp["iyy_kgm2"],
            izz=mp["izz_kgm2"],
        )

    def start_from(self, trim: Trim, heading: float | None = None) -> HostState:
        """Put JSBSim at the trimmed state — attitude, velocity, sideslip and the body rates
        of a turn as the trim had them (heading: the trim's unless given) — actuators
        settled, loads consistent."""
        host = self.host
        psi = trim.heading if heading is None else heading
        host.set_initial(trim.speed, trim.altitude, trim.gamma, psi, trim.alpha, trim.phi,
                         trim.beta, trim.rates)  # fmt: skip
        return host.start(trim.throttle, tuple(trim.deflections[k] for k in SURFACES),
                          self.loads)  # fmt: skip

    def hold(self, trim: Trim, seconds: float = 20.0, loop: InnerLoop | None = None) -> HoldResult:
        """Start at ``trim`` and fly ``seconds`` under the inner loop commanding the trim's
        α, β, φ at the trim throttle (module docstring): HoldResult.

        The configuration is the trim's (damaged or clean throughout, whatever damage
        schedule :meth:`set_damage` set; restored after). Without ``loop`` an
        :class:`InnerLoop` on :meth:`effectiveness` with the trim deflections as operating
        point and the aircraft file's travel limits. The loop is started bumplessly: its
        integrators are preset to cancel its rate damping at the trim's body rates (a turn's
        q and p, and r beyond its turn-rate term), so its first commands are the trim
        deflections. Stops early when the bank passes ±90°, α leaves −20..35° or the
        altitude the ISA range (``HoldResult.ended``)."""
        if not seconds > 0.0:
            raise InputError(f"hold: {seconds} s: expected > 0")
        host = self.host
        saved_onset = self.onset
        self.onset = -math.inf if trim.damaged else math.inf
        try:
            if loop is None:  # before the start: the gains' modes move the host
                loop = InnerLoop(self.effectiveness(trim), trim.deflections,
                                 self.loop_gains(trim))  # fmt: skip
            s = self.start_from(trim)
            _preset_integrals(loop, s)
            limits = dict(self.surface_limits)
            dt = host.dt
            rows, ended = [], None
            cmd = ("elevator_cmd", "aileron_cmd", "rudder_cmd")
            steps = int(round(seconds / dt))
            for k in range(steps + 1):
                row = _hold_row(s)
                rows.append(row)
                ended = _hold_end(s)
                if ended is not None or k == steps:
                    row.update(dict.fromkeys(cmd, math.nan))
                    break
                c = loop.commands(s, trim.alpha, trim.beta, trim.phi, dt)
                row.update(zip(cmd, (c[name] for name in SURFACES), strict=True))
                host.set_surface_commands(c["elevator"], c["aileron"], c["rudder"])
                s = host.step(self.loads)
        finally:
            self.onset = saved_onset
        return HoldResult(trim, pd.DataFrame(rows), limits, dt, ended)


def _preset_integrals(loop: InnerLoop, s: HostState) -> None:
    """Integrator values that cancel the loop's rate damping at the state's body rates
    (inner_loop.py's laws at zero angle error): ∫α = 2ζω_α q / k_i,α, ∫φ = 2ζω_φ p /
    k_i,φ, ∫β = −2ζω_β (r − r_t) / k_i,β, r_t = g sin φ cos θ / V as the loop forms it."""
    g = loop.g
    p, q, r = s.rates
    r_turn = G0 * math.sin(s.phi) * math.cos(s.theta) / s.speed
    damping = (2 * g.zeta * g.omega_alpha * q, 2 * g.zeta * g.omega_phi * p,
               -2 * g.zeta * g.omega_beta * (r - r_turn))  # fmt: skip
    for k, (ki, d) in enumerate(zip((g.ki_alpha, g.ki_phi, g.ki_beta), damping, strict=True)):
        if ki > 0.0:
            loop.integral[k] = d / ki


def _hold_row(s: HostState) -> dict[str, float]:
    p, q, r = s.rates
    return {"t": s.t, "speed": s.speed, "altitude": s.altitude, "alpha": s.alpha,
            "beta": s.beta, "phi": s.phi, "theta": s.theta, "psi": s.psi, "gamma": s.gamma,
            "p": p, "q": q, "r": r, **s.surfaces}  # fmt: skip


def _hold_end(s: HostState) -> str | None:
    """Why a hold stops at this state (None: it goes on)."""
    values = (s.speed, s.alpha, s.beta, s.phi, s.altitude, *s.rates)
    if not all(math.isfinite(v) for v in values):
        return f"non-finite state at t = {s.t:.2f} s"
    if abs(s.phi) > HOLD_END_BANK:
        return f"bank {math.degrees(s.phi):.0f} deg at t = {s.t:.2f} s"
    if not HOLD_END_ALPHA[0] <= s.alpha <= HOLD_END_ALPHA[1]:
        return f"alpha {math.degrees(s.alpha):.1f} deg at t = {s.t:.2f} s"
    if not H_MIN <= s.altitude <= H_MAX:
        return f"altitude {s.altitude:.0f} m at t = {s.t:.2f} s: outside the ISA range"
    return None
