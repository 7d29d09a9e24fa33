"""The fast steady-flight model of the (possibly damaged) aircraft: the airframe loads of
:class:`~testbed.flight.airframe.AirframeAero`, the engines' thrust, gravity and the rigid
body, solved for steady straight flight, steady level turns and full-throttle climbs
without JSBSim in the loop (docs/envelope.md).

Body axes x forward, y right, z down; SI; angles in rad. The equations are those of the
six-DOF model in a steady state — the body-frame derivatives of velocity and rates zero:

    0 = (F_aero + T e_x) / m + g_b − ω × v_b,          0 = J⁻¹ (M_cg − ω × J ω),

v_b = V (cos α cos β, sin β, sin α cos β), g_b = g (−sin θ, sin φ cos θ, cos φ cos θ),
M_cg the aerodynamic moment moved from the reference point to the CG plus the thrust's
(:class:`~testbed.flight.rigid_body.RigidBody`). A turn turns about the vertical at the
coordinated rate — the ball centred, no lateral specific force: ψ̇ = g sin φ cos θ /
(u cos φ cos θ + w sin θ), ≈ g tan φ / V — with ω = ψ̇ (−sin θ, sin φ cos θ, cos φ cos θ);
θ follows from α, β, φ and the flight-path angle γ (docs/envelope.md, "Kinematics").

Three trims, six unknowns each, solved by Newton's method with a forward-difference
Jacobian, compiled (a trim costs ~0.07 ms):

* ``LEVEL`` — given γ: α, throttle, δe, δa, δr, φ (β = 0), as the JSBSim trim
  (:meth:`~testbed.flight.sixdof.SixDofAircraft.trim`);
* ``TURN`` — given φ (γ = 0): α, β, throttle, δe, δa, δr;
* ``CLIMB`` — given the throttle: α, γ, δe, δa, δr, φ (β = 0).

Surfaces and throttle are not limited inside the solve: a trim beyond a surface's travel
is a trim, and its margins (:meth:`TrimModel.margins`) say which limit it breaks.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from testbed.common.errors import InputError, InputWarning
from testbed.flight.airframe import AirframeAero, DamageSizeAirframe, airframe_loads
from testbed.flight.inner_loop import Modes
from testbed.flight.jsbsim_host import EnginesNotSettled, JSBSimHost, apparent_gravity
from testbed.flight.rigid_body import RigidBody

# the variable vector: α, β, φ, γ, throttle, δe, δa, δr
VARIABLES = ("alpha", "beta", "phi", "gamma", "throttle", "elevator", "aileron", "rudder")
LEVEL, TURN, CLIMB = 0, 1, 2
_UNKNOWNS = {
    LEVEL: (0, 4, 5, 6, 7, 2),
    TURN: (0, 1, 4, 5, 6, 7),
    CLIMB: (0, 3, 5, 6, 7, 2),
}
SURFACES = ("elevator", "aileron", "rudder")
# the thrust table's speed nodes (m/s TAS; docs/envelope.md, "Gravity, thrust, mass"): every
# 5 m/s over the envelope's speeds, a table taking those that bracket its trims
THRUST_SPEEDS = np.arange(15.0, 301.0, 5.0)


@dataclass(frozen=True)
class ThrustTable:
    """Total installed thrust (N, all engines, along body x) against true airspeed (m/s)
    and throttle (0..1) at one altitude, interpolated bilinearly; the speed is held at the
    table's ends, the throttle extrapolated linearly beyond them (so a trim can ask for
    more than full throttle and be told it is infeasible)."""

    altitude: float
    speeds: np.ndarray
    throttles: np.ndarray
    thrust: np.ndarray  # (len(speeds), len(throttles)), N

    def __call__(self, speed: float, throttle: float) -> float:
        return float(_thrust(self.speeds, self.throttles, self.thrust, speed, throttle))


@nb.njit(cache=True)
def _thrust(speeds, throttles, table, speed, throttle):  # noqa: ANN001, ANN202
    ns, nt = speeds.size, throttles.size
    v = min(max(speed, speeds[0]), speeds[ns - 1])
    i = min(max(np.searchsorted(speeds, v) - 1, 0), ns - 2)
    j = min(max(np.searchsorted(throttles, throttle) - 1, 0), nt - 2)
    wv = (v - speeds[i]) / (speeds[i + 1] - speeds[i])
    wt = (throttle - throttles[j]) / (throttles[j + 1] - throttles[j])
    a = table[i, j] + wt * (table[i, j + 1] - table[i, j])
    b = table[i + 1, j] + wt * (table[i + 1, j + 1] - table[i + 1, j])
    return a + wv * (b - a)


@dataclass(frozen=True)
class FlightEnvironment:
    """What a trim needs besides the airframe loads, at one altitude (m): the rigid body
    (mass, inertia about the CG, arms of the reference point and thrust line), the thrust,
    the air density (kg/m³) and the effective gravity (m/s²) — JSBSim's, the Earth's
    rotation included (:func:`environment_from_host`)."""

    altitude: float
    body: RigidBody
    thrust: ThrustTable
    density: float
    gravity: float
    surface_limits: dict[str, float] | None = None  # rad, the model's travel (None: Limits')

    def __post_init__(self) -> None:
        if not (self.density > 0.0 and self.gravity > 0.0 and self.body.mass > 0.0):
            raise InputError(f"density {self.density} kg/m³, gravity {self.gravity} m/s², "
                             f"mass {self.body.mass} kg: expected > 0")  # fmt: skip

    def without_mass(self, mass: float, location: np.ndarray) -> FlightEnvironment:
        """The environment with ``mass`` (kg) removed at ``location`` (body axes from the
        CG, m) — a lost wing part as a point mass: the CG moves, the inertia about the new
        CG follows by parallel axes (the part's own inertia neglected, as the six-DOF
        model does)."""
        if mass <= 0.0:
            return self
        b = self.body
        m1 = b.mass - mass
        if not m1 > 0.0:
            raise InputError(f"removing {mass:g} kg of a {b.mass:g} kg aircraft")
        r = np.asarray(location, dtype=float)
        shift = -mass * r / m1  # the new CG from the old

        def parallel(m: float, d: np.ndarray) -> np.ndarray:  # m (|d|² 1 − d dᵀ)
            return m * (np.dot(d, d) * np.eye(3) - np.outer(d, d))

        inertia = b.inertia - parallel(mass, r) - parallel(m1, shift)
        body = RigidBody(m1, inertia, b.ref_arm - shift, b.thrust_arm - shift)
        return FlightEnvironment(self.altitude, body, self.thrust, self.density, self.gravity,
                                 self.surface_limits)  # fmt: skip


def thrust_table_speeds(lo: float, hi: float) -> np.ndarray:
    """The thrust table's speed nodes (m/s TAS) for trims at ``lo``..``hi`` m/s: those of
    :data:`THRUST_SPEEDS` from the last at or below ``lo`` to the first at or above ``hi``,
    and one more each side (a search's trial a hair beyond its range stays interpolated
    between the same nodes, not held at the table's end). Each node is measured from its
    own initial condition, so a trim inside the range sees the whole table's thrust (a
    governed propeller's to a trace of the march before it: docs/envelope.md)."""
    g = THRUST_SPEEDS
    i = max(int(np.searchsorted(g, lo, side="right")) - 2, 0)
    j = min(int(np.searchsorted(g, hi, side="left")) + 1, g.size - 1)
    return g[i : j + 1].copy()


def environment_from_host(
    host: JSBSimHost,
    ref_point: np.ndarray,
    altitude: float,
    speeds: np.ndarray | None = None,
    throttles: np.ndarray | None = None,
) -> FlightEnvironment:
    """Measure the trim's environment from a JSBSim model once (docs/envelope.md,
    "Gravity, thrust, mass"): its mass properties after an initial condition at
    ``altitude`` (m); the engines' steady-state thrust over true airspeed (m/s; default
    :data:`THRUST_SPEEDS`, 15..300 every 5; :func:`thrust_table_speeds` those a range of
    trims needs) and throttle (default 0..1 every 0.05) — where a governed propeller
    does not settle (its governor in a limit cycle: JSBSim's pc7 from 185 m/s,
    idle), the mean of the last second of its march, and an InputWarning naming them; the
    density there; the effective gravity
    (:func:`~testbed.flight.jsbsim_host.apparent_gravity`, the JSBSim trim's:
    9.771 m/s² at 3000 m, the gravity model's 9.805 less the Earth's rotation at the
    equator, where JSBSim starts); the travel of the inner loop's controls, where the host
    binds them (:meth:`~testbed.flight.jsbsim_host.JSBSimHost.surface_limits`).
    ``ref_point``: the lattice's moment reference (structural frame, m)."""
    speeds = THRUST_SPEEDS if speeds is None else np.asarray(speeds, float)
    throttles = np.linspace(0.0, 1.0, 21) if throttles is None else np.asarray(throttles, float)
    table = np.empty((speeds.size, throttles.size))
    unsettled = []  # (speed, throttle, lowest, highest thrust of the last second)
    for i, v in enumerate(speeds):
        for j, eta in enumerate(throttles):
            host.set_initial(float(v), altitude)
            host.set_throttle(float(eta))
            host.run_ic()
            try:
                host.start_engines()
            except EnginesNotSettled as exc:  # a governor's limit cycle: its mean thrust
                table[i, j] = float(np.mean(exc.thrust_N))
                unsettled.append((float(v), float(eta), min(exc.thrust_N), max(exc.thrust_N)))
                continue
            table[i, j] = host.read().thrust
    if unsettled:
        sp = sorted({u[0] for u in unsettled})
        th = sorted({u[1] for u in unsettled})
        warnings.warn(InputWarning(
            f"the JSBSim model {host.path.stem!r}: the engines' thrust has no steady state "
            f"at {len(unsettled)} of the thrust table's {table.size} points at "
            f"{altitude:.0f} m ({sp[0]:g} to {sp[-1]:g} m/s TAS, throttle {th[0]:g} to "
            f"{th[-1]:g}): a constant-speed propeller's governor in a limit cycle "
            f"({min(u[2] for u in unsettled):.0f} to {max(u[3] for u in unsettled):.0f} N); "
            "the table takes the thrust's mean over its last second there (docs/aircraft.md, "
            "step 1)"), stacklevel=2)  # fmt: skip
    gravity = apparent_gravity(host, altitude)  # leaves the host at the altitude's IC
    density = host.read().density
    body = RigidBody.from_mass_properties(host.mass_properties(), ref_point,
                                          host.thruster_locations().mean(axis=0))  # fmt: skip
    thrust = ThrustTable(altitude, speeds, throttles, table)
    limits = host.surface_limits() if host.controls else None
    return FlightEnvironment(altitude, body, thrust, density, gravity, limits)


@dataclass(frozen=True)
class TrimPoint:
    """A solved steady state: the eight variables (rad; throttle 0..1 when feasible), the
    speed (m/s TAS), the turn rate ψ̇ (rad/s), θ (rad), the body rates (rad/s), the largest
    residual (m/s², rad/s²) and whether Newton converged."""

    mode: int
    speed: float
    values: np.ndarray  # (8,) in VARIABLES order
    theta: float
    turn_rate: float
    rates: np.ndarray
    residual: float
    converged: bool
    iterations: int

    # the variables by name (VARIABLES order): properties, read at every margin test of
    # the envelope's searches (a __getattr__ fallback cost ~2 µs a read)
    @property
    def alpha(self) -> float:
        return float(self.values[0])

    @property
    def beta(self) -> float:
        return float(self.values[1])

    @property
    def phi(self) -> float:
        return float(self.values[2])

    @property
    def gamma(self) -> float:
        return float(self.values[3])

    @property
    def throttle(self) -> float:
        return float(self.values[4])

    @property
    def elevator(self) -> float:
        return float(self.values[5])

    @property
    def aileron(self) -> float:
        return float(self.values[6])

    @property
    def rudder(self) -> float:
        return float(self.values[7])

    @property
    def deflections(self) -> dict[str, float]:
        return {k: float(self.values[5 + i]) for i, k in enumerate(SURFACES)}


DEFAULT_CL_MAX = {"Wing": 1.5, "Htail": 1.2, "Fin": 1.2}
CL_MAX_RANGE = (0.1, 5.0)


@dataclass(frozen=True)
class StallModel:
    """The critical-section stall criterion (docs/envelope.md, "Stall"): the aircraft is at
    its aerodynamic limit when the first judged strip reaches its surface's section
    |c_l,max|. Strip c_l = 2 Γ_strip / (V c) — the Kutta–Joukowski lift per unit of the
    strip's y–z width — on the strip's whole chord (``chord="full"``, the default) or on
    the chord it keeps (``"kept"``: a holed strip's pieces carry its lift on less chord;
    conservative, but a strip that keeps a sliver of chord then reads a huge c_l —
    docs/envelope.md, "Damaged strips").

    The judged surfaces are those of :data:`DEFAULT_CL_MAX` the lattice has — a clean
    transport wing's section c_l,max at low Mach, 1.5 (Obert, *Aerodynamic Design of
    Transport Aircraft*, ch. 30: clean supercritical sections 1.4–1.7), and 1.2 for the
    tail surfaces (thinner symmetric sections) — with ``cl_max`` (surface name →
    c_l,max, 0.1..5) added or overriding; a name in ``cl_max`` must be a surface of the
    lattice. Strips that keep no chord are not judged."""

    cl_max: dict[str, float] = field(default_factory=dict)
    chord: str = "full"

    def __post_init__(self) -> None:
        if self.chord not in ("full", "kept"):
            raise InputError(f"stall model chord {self.chord!r}: expected 'full' or 'kept'")
        if not isinstance(self.cl_max, dict):
            raise InputError(f"stall model cl_max {self.cl_max!r}: expected a table of "
                             "surface name → section c_l,max")  # fmt: skip
        lo, hi = CL_MAX_RANGE
        for name, v in self.cl_max.items():
            ok = isinstance(v, int | float) and not isinstance(v, bool) and lo <= v <= hi
            if not isinstance(name, str) or not ok:
                raise InputError(f"stall model c_l,max of {name!r} = {v!r}: expected a "
                                 f"number {lo:g}..{hi:g}")  # fmt: skip

    def judged(self, surfaces: tuple[str, ...] | list[str], source: str | None = None
               ) -> dict[str, float]:  # fmt: skip
        """Surface name → c_l,max of the judged surfaces of a lattice with ``surfaces``."""
        missing = [k for k in self.cl_max if k not in surfaces]
        if missing:
            raise InputError(f"stall model: no surface {missing[0]!r} in the lattice "
                             f"(surfaces {list(surfaces)})", source)  # fmt: skip
        out = {k: v for k, v in DEFAULT_CL_MAX.items() if k in surfaces}
        out.update(self.cl_max)
        if not out:
            raise InputError(f"stall model: none of the lattice's surfaces {list(surfaces)} "
                             f"has a section c_l,max (defaults for {list(DEFAULT_CL_MAX)}); "
                             "give them (cl_max)", source)  # fmt: skip
        return out


@dataclass(frozen=True)
class Limits:
    """Travel limits of the surfaces (rad, symmetric; the transport's FCS clipto), the
    throttle range and the lattice's attached-flow α range (rad)."""

    surfaces: dict[str, float] = field(
        default_factory=lambda: {"elevator": 0.44, "aileron": 0.35, "rudder": 0.44}
    )
    throttle: tuple[float, float] = (0.0, 1.0)
    alpha: tuple[float, float] = (-0.2, 0.35)


class TrimModel:
    """Steady flight of one configuration (module docstring): the airframe lattice with a
    keep-mask, the rigid body, the thrust at one altitude, the air density (kg/m³) and
    gravity (m/s²) there."""

    def __init__(
        self,
        aero: AirframeAero,
        keep: np.ndarray,
        env: FlightEnvironment,
        stall: StallModel | None = None,
        limits: Limits | None = None,
        blend: tuple[np.ndarray, float] | None = None,
    ):
        """``keep``: the kept panels (False: removed). ``blend = (keep_b, w)`` flies the
        configuration (1 − w)·keep + w·keep_b instead — the loads, circulations and kept
        chords are linear in the configuration (a damage-size filter's continuous θ,
        :meth:`at_damage_size`)."""
        names = aero.lattice_controls
        missing = [s for s in SURFACES if s not in names]
        if missing:
            raise InputError(f"the lattice has no control {missing}: the trim needs "
                             f"{list(SURFACES)} (it has {names})",
                             aero.system.lattice.geometry.source)  # fmt: skip
        self.aero, self.env = aero, env
        self.body, self.thrust = env.body, env.thrust
        self.density, self.gravity = env.density, env.gravity
        self.stall = stall or StallModel()
        if limits is None:  # the model's own travel, where the environment measured it
            travel = env.surface_limits
            limits = Limits(surfaces=dict(travel)) if travel else Limits()
        self.limits = limits
        parts = [(np.asarray(keep, dtype=bool), 1.0)]
        if blend is not None:
            w = float(blend[1])
            if not 0.0 <= w <= 1.0:
                raise InputError(f"configuration blend weight {w}: expected 0..1")
            parts = [(parts[0][0], 1.0 - w), (np.asarray(blend[0], dtype=bool), w)]
        self.keep = parts[0][0]
        q = cd_area = cd_moment = g = kept = 0.0
        for mask, w in parts:
            basis, a, m = aero.configuration(mask)
            q = q + w * basis.Q[0:6]
            cd_area, cd_moment = cd_area + w * a, cd_moment + w * np.asarray(m, dtype=float)
            g = g + w * basis.G
            kept = kept + w * mask
        self._q = np.ascontiguousarray(q)
        self._cd_area, self._cd_moment = float(cd_area), np.asarray(cd_moment, dtype=float)
        # e = [1, δ…] in lattice order; other controls than the three at their held
        # deflections (AirframeAero.held; zero unless held otherwise)
        self._slot = np.array([1 + names.index(s) for s in SURFACES], dtype=np.int64)
        self._e0 = np.array([1.0] + [aero.held.get(n, 0.0) for n in names])
        s, pm = aero.system, aero.profile
        self._ref = np.array([s.sref, s.cref, s.bref, pm.fuselage_cd, pm.fuselage_cy_beta,
                              pm.fuselage_cm0, pm.fuselage_cm_alpha,
                              pm.fuselage_cn_beta])  # fmt: skip
        self._jinv = np.linalg.inv(self.body.inertia)
        self._strips = self._strip_basis(g, kept)

    @classmethod
    def at_damage_size(
        cls, damage_size: DamageSizeAirframe, theta: float, *args, **kwargs
    ) -> TrimModel:
        """The model at a damage-size filter's continuous θ (panels along the damage's
        growth ordering; docs/damage.md, "Continuous size rule"): the blend of the two
        neighbouring integer sizes. ``args``, ``kwargs``: the constructor's after
        ``keep``."""
        d = damage_size
        n0, n1, w = d.damage.interpolation(theta, d.grouped)
        return cls(d.aero, d.keep(n0), *args, blend=(d.keep(n1), w), **kwargs)

    def _strip_basis(self, g: np.ndarray, kept: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(strip circulation per unit z (S, nz), 1 / (c c_l,max) per strip, c the whole or
        the kept chord) of the judged strips that keep any chord; g the circulation basis
        (N, nz), kept the panels' kept fractions (N,)."""
        la = self.aero.system.lattice
        rows, scale = [], []
        # the strip's chord times the kept fraction of its area (a hole shortens it)
        area, kept_area, chord = (np.zeros(la.n_strips_total) for _ in range(3))
        np.add.at(area, la.strip, la.area)
        np.add.at(kept_area, la.strip, kept * la.area)
        chord[la.strip] = la.chord
        kept_chord = chord * kept_area / area
        gs = np.zeros((la.n_strips_total, g.shape[1]))
        np.add.at(gs, la.strip, g)
        surf = np.zeros(la.n_strips_total, dtype=int)
        surf[la.strip] = la.surface
        for name, clmax in self.stall.judged(la.surface_names, la.geometry.source).items():
            on = np.flatnonzero((surf == la.surface_names.index(name)) & (kept_chord > 1e-9))
            rows.append(gs[on])
            judged = kept_chord if self.stall.chord == "kept" else chord
            scale.append(1.0 / (judged[on] * clmax))
        return np.ascontiguousarray(np.vstack(rows)), np.concatenate(scale)

    # -- solving ---------------------------------------------------------------------
    def trim(
        self,
        mode: int,
        speed: float,
        *,
        phi: float = 0.0,
        gamma: float = 0.0,
        throttle: float = 1.0,
        guess: TrimPoint | None = None,
        tol: float = 1e-9,
    ) -> TrimPoint:
        """The steady state of ``mode`` at true airspeed ``speed`` (m/s): ``phi`` is given
        for TURN, ``gamma`` for LEVEL, ``throttle`` for CLIMB (module docstring); from
        ``guess`` if given (continuation), else from a lift-equals-weight start."""
        if mode not in _UNKNOWNS:
            raise InputError(f"trim mode {mode}: expected LEVEL, TURN or CLIMB")
        if not speed > 0.0:
            raise InputError(f"trim speed {speed} m/s: expected > 0")
        v = np.zeros(8)
        if guess is not None:
            v[:] = guess.values
        else:
            v[0] = self._alpha_guess(speed, 1.0 / max(math.cos(phi), 0.2))
            v[4] = 0.5
        if mode == TURN:
            v[2], v[3] = phi, 0.0
        elif mode == LEVEL:
            v[1], v[3] = 0.0, gamma
        else:
            v[1], v[4] = 0.0, throttle
        unknowns = np.array(_UNKNOWNS[mode], dtype=np.int64)
        out, res, it, ok = _newton(v, unknowns, mode == TURN, speed, *self._args(), tol)
        theta, psidot, rates = _kinematics(out, speed, self.gravity, mode == TURN)
        return TrimPoint(mode, speed, out, theta, psidot, rates, res, ok, it)

    def _args(self) -> tuple:
        t = self.thrust
        b = self.body
        return (self._q, self._cd_area, self._cd_moment, self._slot, self._e0, self._ref,
                self.density, self.gravity, b.mass, b.inertia, self._jinv, b.ref_arm,
                b.thrust_arm, t.speeds, t.throttles, t.thrust)  # fmt: skip

    def _alpha_guess(self, speed: float, n: float) -> float:
        """α of the lattice's lift at n g (linear in α between 0 and 0.05 rad)."""
        w = self.body.mass * self.gravity * n
        qs = 0.5 * self.density * speed * speed * self.aero.system.sref
        lift = []
        for a in (0.0, 0.05):
            v = np.array([a, 0, 0, 0, 0.5, 0, 0, 0])
            f = _loads(v, speed, np.zeros(3), *self._args()[:6], self.density)
            lift.append((f[0] * math.sin(a) - f[2] * math.cos(a)) / qs)
        slope = (lift[1] - lift[0]) / 0.05
        return (w / qs - lift[0]) / slope if slope > 0 else 0.05

    def derivative(self, point: TrimPoint, x: np.ndarray) -> np.ndarray:
        """ẋ of the rigid aircraft at state x = (u, v, w, p, q, r, φ, θ) (body axes, m/s,
        rad/s, rad) with the throttle and surfaces of ``point`` held: the module
        docstring's equations plus the Euler-angle kinematics φ̇ = p + tan θ (q sin φ +
        r cos φ), θ̇ = q cos φ − r sin φ (ψ does not enter)."""
        u, v, w, p, q, r, phi, theta = (float(a) for a in x)
        speed = math.sqrt(u * u + v * v + w * w)
        vals = point.values.copy()
        vals[0], vals[1] = math.atan2(w, u), math.asin(v / speed)
        a = self._args()
        rates = np.array([p, q, r])
        f = _loads(vals, speed, rates, *a[:6], self.density)
        thrust = _thrust(a[13], a[14], a[15], speed, vals[4])
        b = self.body
        vb = np.array([u, v, w])
        st, ct, sf, cf = math.sin(theta), math.cos(theta), math.sin(phi), math.cos(phi)
        gb = self.gravity * np.array([-st, sf * ct, cf * ct])
        force = f[0:3].copy()
        force[0] += thrust
        acc = force / b.mass + gb - np.cross(rates, vb)
        m = (f[3:6] + np.cross(b.ref_arm, f[0:3]) + np.cross(b.thrust_arm, [thrust, 0.0, 0.0])
             - np.cross(rates, b.inertia @ rates))  # fmt: skip
        out = np.empty(8)
        out[0:3], out[3:6] = acc, self._jinv @ m
        out[6] = p + math.tan(theta) * (q * sf + r * cf)
        out[7] = q * cf - r * sf
        return out

    def modes(self, point: TrimPoint) -> Modes:
        """The short-period, roll and Dutch-roll modes (:class:`~testbed.flight.inner_loop.
        Modes`) of the linearisation of :meth:`derivative` about a straight trim point
        (central differences: 1e-3 of V in the velocities, 1e-4 rad/s and rad in the
        rates and angles). The longitudinal (u, w, q, θ) and lateral (v, p, r, φ) blocks
        are taken apart — exact for a symmetric aircraft in straight flight: the short
        period is the longitudinal pair of largest magnitude (ω = √(λ₁λ₂), ζ =
        −(λ₁+λ₂)/2ω, also when overdamped), the roll mode the lateral real root of largest
        magnitude besides the Dutch roll — the oscillatory lateral pair, or (all roots
        real) the middle two. InputError for a turn or an unconverged point."""
        if point.mode == TURN or not point.converged:
            raise InputError("modes: a converged straight-flight trim point is needed")
        a, b = point.alpha, point.beta
        x0 = np.array([point.speed * math.cos(a) * math.cos(b), point.speed * math.sin(b),
                       point.speed * math.sin(a) * math.cos(b), *point.rates, point.phi,
                       point.theta])  # fmt: skip
        steps = np.array([1e-3 * point.speed] * 3 + [1e-4] * 5)
        jac = np.empty((8, 8))
        for k in range(8):
            dx = np.zeros(8)
            dx[k] = steps[k]
            jac[:, k] = (self.derivative(point, x0 + dx) - self.derivative(point, x0 - dx)) / (
                2.0 * steps[k]
            )
        lon, lat = [0, 2, 4, 7], [1, 3, 5, 6]
        ev_lon = np.linalg.eigvals(jac[np.ix_(lon, lon)])
        ev_lat = np.linalg.eigvals(jac[np.ix_(lat, lat)])
        sp = sorted(ev_lon, key=abs)[-2:]
        w_sp = math.sqrt(abs(sp[0] * sp[1]))
        pairs = [e for e in ev_lat if e.imag > 1e-9]
        reals = sorted((e for e in ev_lat if abs(e.imag) <= 1e-9), key=abs)
        if pairs:  # the Dutch roll: the oscillatory lateral pair (the fastest, if two)
            d = max(pairs, key=abs)
            dr = [d, d.conjugate()]
        elif len(reals) == 4:  # all real: roll the fastest, spiral the slowest
            dr = reals[1:3]
        else:
            dr = []
        rest = [e for e in reals if not any(e is x for x in dr)]
        if len(dr) != 2 or not rest:
            raise InputError("modes: no roll and Dutch-roll roots in the lateral "
                             "linearisation")  # fmt: skip
        roll = rest[-1]
        w_dr = math.sqrt(abs(dr[0] * dr[1]))
        rest = dr
        return Modes(
            short_period=w_sp,
            short_period_damping=float(-(sp[0] + sp[1]).real / (2.0 * w_sp)),
            roll=float(abs(roll.real)),
            dutch_roll=w_dr,
            dutch_roll_damping=float(-(rest[0] + rest[1]).real / (2.0 * w_dr)),
            eigenvalues=tuple(complex(e) for e in (*ev_lon, *ev_lat)),
        )

    def residuals(self, point: TrimPoint) -> np.ndarray:
        """The six steady-state residuals (m/s², rad/s²) of a trim point (module
        docstring), for checks."""
        return _residual(point.values, point.speed, point.mode == TURN, *self._args())

    # -- limits ------------------------------------------------------------------------
    def strip_cl_ratio(self, point: TrimPoint) -> float:
        """max over the stall model's strips of |c_l| / c_l,max at a trim point."""
        gs, scale = self._strips
        z = _strip_unknowns(point.values, point.rates, point.speed, self._e0, self._slot)
        return _largest_strip_cl(gs @ z, scale)

    def margins(self, point: TrimPoint) -> dict[str, float]:
        """Each limit's margin at a trim point, positive inside it (docs/envelope.md,
        "Limits"): ``stall`` 1 − max |c_l|/c_l,max; each surface 1 − |δ|/δ_max;
        ``throttle`` the distance to the nearer end of the range; ``alpha`` to the
        lattice's range (rad). An unconverged trim has every margin −1."""
        if not point.converged:
            return {k: -1.0 for k in ("stall", *SURFACES, "throttle", "alpha")}
        lim = self.limits
        out = {"stall": 1.0 - self.strip_cl_ratio(point)}
        for s in SURFACES:
            out[s] = 1.0 - abs(getattr(point, s)) / lim.surfaces[s]
        lo, hi = lim.throttle
        out["throttle"] = min(point.throttle - lo, hi - point.throttle)
        out["alpha"] = min(point.alpha - lim.alpha[0], lim.alpha[1] - point.alpha)
        return out


@nb.njit(cache=True)
def _strip_unknowns(v, rates, speed, e0, slot):  # noqa: ANN001, ANN202
    """z = e ⊗ U at a trim point's variables v, body rates and speed: U = (V∞, Ω/V) in the
    geometry frame, e = e0 with the three surfaces (``slot``) at their trim deflections."""
    ca, sa, cb, sb = math.cos(v[0]), math.sin(v[0]), math.cos(v[1]), math.sin(v[1])
    u = np.array([ca * cb, -sb, sa * cb, -rates[0] / speed, rates[1] / speed, -rates[2] / speed])
    e = e0.copy()
    for k in range(3):
        e[slot[k]] = v[5 + k]
    z = np.empty(e.size * 6)
    for i in range(e.size):
        for k in range(6):
            z[6 * i + k] = e[i] * u[k]
    return z


@nb.njit(cache=True)
def _largest_strip_cl(g, scale):  # noqa: ANN001, ANN202
    """max |2 Γ_strip / (c c_l,max)| from the strips' Γ per unit speed g and 1/(c c_l,max)."""
    out = 0.0
    for i in range(g.size):
        c = abs(2.0 * g[i] * scale[i])
        if c != c:  # NaN: the answer, as np.max's
            return c
        if c > out:
            out = c
    return out


@nb.njit(cache=True)
def _kinematics(v, speed, gravity, turn):  # noqa: ANN001, ANN202
    """θ (rad) from α, β, φ, γ; the turn rate ψ̇ (rad/s) and the body rates (rad/s)."""
    alpha, beta, phi, gamma = v[0], v[1], v[2], v[3]
    a = math.cos(alpha) * math.cos(beta)
    b = math.sin(phi) * math.sin(beta) + math.cos(phi) * math.sin(alpha) * math.cos(beta)
    sg = math.sin(gamma)
    # sin γ = a sin θ − b cos θ (the velocity's vertical component), the root near α + γ
    theta = math.atan2(b, a) + math.asin(min(1.0, max(-1.0, sg / math.sqrt(a * a + b * b))))
    st, ct = math.sin(theta), math.cos(theta)
    psidot = 0.0
    if turn:  # the ball centred: no lateral specific force (docs/envelope.md, "Kinematics")
        u = speed * math.cos(alpha) * math.cos(beta)
        w = speed * math.sin(alpha) * math.cos(beta)
        psidot = gravity * math.sin(phi) * ct / (u * math.cos(phi) * ct + w * st)
    rates = np.array([-psidot * st, psidot * math.sin(phi) * ct, psidot * math.cos(phi) * ct])
    return theta, psidot, rates


@nb.njit(cache=True)
def _loads(v, speed, rates, q_forms, cd_area, cd_moment, slot, e0, ref, density):  # noqa: ANN001, ANN202
    e = e0.copy()
    for k in range(3):
        e[slot[k]] = v[5 + k]
    out, _ = airframe_loads(q_forms, e, cd_area, cd_moment, speed, density, v[0], v[1],
                            rates[0], rates[1], rates[2], ref[0], ref[1], ref[2], ref[3],
                            ref[4], ref[5], ref[6], ref[7], False)  # fmt: skip
    return out


@nb.njit(cache=True)
def _residual(v, speed, turn, q_forms, cd_area, cd_moment, slot, e0, ref, density, gravity,  # noqa: ANN001, ANN202
              mass, inertia, jinv, ref_arm, thrust_arm, t_speeds, t_throttles,
              t_table):  # fmt: skip
    theta, _, w = _kinematics(v, speed, gravity, turn)
    f = _loads(v, speed, w, q_forms, cd_area, cd_moment, slot, e0, ref, density)
    thrust = _thrust(t_speeds, t_throttles, t_table, speed, v[4])
    alpha, beta, phi = v[0], v[1], v[2]
    vb = speed * np.array([math.cos(alpha) * math.cos(beta), math.sin(beta),
                           math.sin(alpha) * math.cos(beta)])  # fmt: skip
    st, ct = math.sin(theta), math.cos(theta)
    gb = gravity * np.array([-st, math.sin(phi) * ct, math.cos(phi) * ct])
    force = f[0:3].copy()
    force[0] += thrust
    acc = force / mass + gb - np.cross(w, vb)
    m = f[3:6] + np.cross(ref_arm, f[0:3]) + np.cross(thrust_arm, np.array([thrust, 0.0, 0.0]))
    m = m - np.cross(w, inertia @ w)
    out = np.empty(6)
    out[0:3] = acc
    out[3:6] = jinv @ m
    return out


@nb.njit(cache=True)
def _newton(v0, unknowns, turn, speed, *args_and_tol):  # noqa: ANN001, ANN202
    """Newton on the six unknowns with a forward-difference Jacobian (step 1e-7), kept while
    each step cuts the residual at least tenfold (a warm start needs one Jacobian), step
    halving when the residual grows; returns (variables, max residual, iterations,
    converged)."""
    tol = args_and_tol[-1]
    args = args_and_tol[:-1]
    v = v0.copy()
    r = _residual(v, speed, turn, *args)
    scale = np.array([1.0, 1.0, 1.0, 10.0, 10.0, 10.0])  # rad/s² weigh like 0.1 m/s²
    norm = np.max(np.abs(r * scale))
    h = 1e-7
    jac = np.empty((6, 6))
    reuse = False  # the last Jacobian serves the next step (a chord step)
    for it in range(40):
        if norm < tol:
            return v, np.max(np.abs(r)), it, True
        if not reuse:
            for k in range(6):
                vp = v.copy()
                vp[unknowns[k]] += h
                jac[:, k] = (_residual(vp, speed, turn, *args) - r) / h
        try:
            dx = np.linalg.solve(jac, -r)
        except Exception:  # noqa: BLE001 (numba: a singular Jacobian)
            return v, np.max(np.abs(r)), it, False
        step = 1.0
        for _ in range(12):
            vt = v.copy()
            for k in range(6):
                vt[unknowns[k]] += step * dx[k]
            # keep angles in a physical range so a bad step cannot wrap around
            vt[0] = min(max(vt[0], -0.6), 0.9)
            vt[1] = min(max(vt[1], -0.6), 0.6)
            vt[2] = min(max(vt[2], -1.45), 1.45)
            vt[3] = min(max(vt[3], -0.8), 0.8)
            rt = _residual(vt, speed, turn, *args)
            nt = np.max(np.abs(rt * scale))
            if nt < norm or nt < tol:
                break
            step *= 0.5
        # keep the Jacobian only after a full step that cut the residual tenfold; anything
        # less: a fresh one at the new point
        reuse = step == 1.0 and nt < 0.1 * norm
        v, r, norm = vt, rt, nt
    return v, np.max(np.abs(r)), 40, norm < tol
