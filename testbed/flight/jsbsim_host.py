"""The JSBSim boundary: load the transport, read its state, set its aerodynamic loads, trim.

This is the one place where units change: JSBSim speaks feet, pounds-force, slugs; the rest
of the package SI. Properties are read and written through nodes cached once
(``FGPropertyManager.get_node(name, False)``), never by name in the loop — a misspelt name
fails at start-up instead of silently creating a property.

Each :meth:`JSBSimHost.step` is ``run()`` (integrate to x_k, evaluate the models), then the
loads are computed from x_k and set, then — with ``lag_fix`` — one more ``run()`` with the
integration suspended and the FCS disabled, so the accelerations at x_k use the fresh loads
instead of those of x_{k−1} (docs/jsbsim.md: the one-step lag).

Turbulence (:meth:`JSBSimHost.set_turbulence`, docs/jsbsim.md "Turbulence") is JSBSim's
MIL-F-8785C Dryden model in FGWinds. Every pass at a frozen state (integration suspended,
dt = 0: the lag fix, the trim's evaluations, the actuator settling) skips FGWinds, so the
gusts stay those of the state — FGWinds would otherwise draw new random numbers, and its
Tustin filter divides by dt and turns NaN for good — and :meth:`JSBSimHost.run_ic` is
gust-free: trims and starts are in still air, the first gust comes with the first step.

A turboprop (JSBSim's FGTurboProp) takes every pass at dt = 0 for a trim and, at the next
pass with time moving, restarts from idle N1 (its "trimming is finished" branch): the lag
fix's pass every step held the DHC6's PT6As at idle, its thrust falling from 4.5 kN to zero
in 3 s. With turboprops on board FGPropulsion is therefore skipped in every zero-time pass
(``run_ic``, the frozen passes, the propellers' settling; docs/aircraft.md, step 1): the
engines keep the state of their last pass with time moving, or of JSBSim's steady state.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from testbed.common.errors import InputError, InputWarning, reissue_warnings
from testbed.common.resources import aircraft_dir
from testbed.common.units import FT, IN, LB, LBF, SLUG, SLUG_FT2, SLUG_FT3
from testbed.flight.fcs import (
    BUILTIN_CONTROLS,
    CALIBRATION_COMMANDS,
    CLIP_COMMANDS,
    ROLES,
    CommandMap,
    ControlBinding,
    check_map,
    clipped_map,
    surface_travel,
)
from testbed.flight.jsbsim_model import find_engine_file
from testbed.flight.turbulence import TurbulenceSpec, check_seed, generator_seed

# the Earth's rotation rate JSBSim uses (FGInertial's default, not exposed as a property)
EARTH_RATE = 7.292115e-5  # rad/s
# a governed propeller's engine settled by marching (JSBSimHost.start_engines): this many
# steps between checks, until the total thrust moves less than SETTLE_TOLERANCE_N between
# checks, within SETTLE_MAX_S of simulated time (measured on the c310's IO-470 and
# constant-speed propeller at 0.01 s: settled in 3.2-9.4 s)
SETTLE_CHUNK = 10
SETTLE_TOLERANCE_N = 1e-3
SETTLE_MAX_S = 60.0
THROTTLE_PROBE = 0.5  # the throttle of JSBSimHost._fcs_sets_throttle's pass
# a property a model reads and no JSBSim model defines (FGPropertyValue::GetValue's message)
_UNDEFINED = re.compile(r"The property (\S+) does not exist")
MAX_HOST_PROPERTIES = 64  # declared by JSBSimHost._declare_host_properties at most
# FlightGear's pilot throttle of engine i, which it copies to fcs/throttle-cmd-norm[i]; a
# model may read it instead (JSBSim's fokker50, p51d)
PILOT_THROTTLE = "/controls/engines/engine[{}]/throttle"
_PILOT_THROTTLE = re.compile(r"^/controls/engines/engine(\[\d+\])?/throttle$")
# FlightGear's copy of piston engine i's manifold pressure (inHg), which it writes from
# propulsion/engine[i]/map-inhg after every FDM pass; a model may read it (JSBSim's p51d: the
# Merlin's boost control holds it at the pilot throttle's target)
FG_MANIFOLD_PRESSURE = "/engines/engine[{}]/mp-inhg"


def _undefined_property(exc: Exception) -> str | None:
    """The property JSBSim's error ``exc`` says does not exist, or None."""
    m = _UNDEFINED.search(str(exc))
    return m.group(1) if m else None


def _relay_logger(jsbsim, previous, *, drop: re.Pattern | None = None,
                  rename: tuple[str, str] | None = None):  # noqa: ANN001, ANN202  # fmt: skip
    """A JSBSim logger passing each record on to ``previous``, but those whose message
    matches ``drop``, with ``rename`` = (old, new) replaced in the file it names and in its
    text; a class made here because jsbsim is imported only where a host is made."""

    def renamed(text: str) -> str:
        return text.replace(*rename) if rename is not None else text

    class Relay(jsbsim.FGLogger):
        def __init__(self) -> None:
            super().__init__()
            self.calls: list[tuple[str, tuple]] = []

        def set_level(self, level) -> None:  # noqa: ANN001
            self.calls = [("set_level", (level,))]

        def file_location(self, filename: str, line: int) -> None:
            self.calls.append(("file_location", (renamed(filename), line)))

        def message(self, message: str) -> None:
            self.calls.append(("message", (renamed(message),)))

        def format(self, format) -> None:  # noqa: ANN001, A002 (JSBSim's name)
            self.calls.append(("format", (format,)))

        def flush(self) -> None:
            text = "".join(a[0] for name, a in self.calls if name == "message")
            if drop is None or not drop.search(text):
                for name, args in self.calls:
                    getattr(previous, name)(*args)
                previous.flush()
            self.calls = []

    return Relay()


@contextlib.contextmanager
def _jsbsim_logger(make: Callable):  # noqa: ANN202 (JSBSim's logger types)
    """JSBSim's logger replaced by ``make(jsbsim, previous)`` inside the block (JSBSim
    ≥ 1.3; older ones have none and the block runs as it is)."""
    import jsbsim  # noqa: PLC0415 (imported where a host is made: start-up)

    previous = getattr(jsbsim, "get_logger", lambda: None)()
    if previous is None:
        yield
        return
    jsbsim.set_logger(make(jsbsim, previous))
    try:
        yield
    finally:
        jsbsim.set_logger(previous)


class HostError(InputError):
    """The JSBSim side cannot be set up (missing or broken aircraft file, trim failure)."""


class EnginesNotSettled(HostError):
    """A governed propeller's thrust did not settle at the initial condition
    (:meth:`JSBSimHost.start_engines`): its governor in a limit cycle. ``thrust_N`` is the
    total thrust at the last second's checks (N; their mean is what a thrust table takes:
    :func:`~testbed.flight.trim_model.environment_from_host`); not kept through pickling."""

    thrust_N: tuple[float, ...] = ()


_READ = {
    "t": "simulation/sim-time-sec",
    "vt": "velocities/vt-fps",
    "alpha": "aero/alpha-rad",
    "beta": "aero/beta-rad",
    "phi": "attitude/phi-rad",
    "theta": "attitude/theta-rad",
    "psi": "attitude/psi-rad",
    "p": "velocities/p-rad_sec",
    "q": "velocities/q-rad_sec",
    "r": "velocities/r-rad_sec",
    # airmass-relative rates: inertial minus FGWinds' rotary turbulence (FGAuxiliary)
    "p_aero": "velocities/p-aero-rad_sec",
    "q_aero": "velocities/q-aero-rad_sec",
    "r_aero": "velocities/r-aero-rad_sec",
    "u": "velocities/u-fps",
    "v": "velocities/v-fps",
    "w": "velocities/w-fps",
    "udot": "accelerations/udot-ft_sec2",
    "vdot": "accelerations/vdot-ft_sec2",
    "wdot": "accelerations/wdot-ft_sec2",
    "pdot": "accelerations/pdot-rad_sec2",
    "qdot": "accelerations/qdot-rad_sec2",
    "rdot": "accelerations/rdot-rad_sec2",
    # total non-gravitational force (aero + propulsion + gear + external), body axes; over
    # the mass it is FGAccelerations' body acceleration. accelerations/Nx.. are the same
    # divided by g but read by FGAuxiliary before FGAccelerations runs: one pass stale
    "fx_total": "forces/fbx-total-lbs",
    "fy_total": "forces/fby-total-lbs",
    "fz_total": "forces/fbz-total-lbs",
    # the turbulence velocity (north, east, down; without the steady wind)
    "turb_n": "atmosphere/turb-north-fps",
    "turb_e": "atmosphere/turb-east-fps",
    "turb_d": "atmosphere/turb-down-fps",
    "gamma": "flight-path/gamma-rad",
    "chi": "flight-path/psi-gt-rad",
    "north": "position/from-start-neu-n-ft",
    "east": "position/from-start-neu-e-ft",
    "h": "position/h-sl-ft",
    "rho": "atmosphere/rho-slugs_ft3",
    "mass": "inertia/mass-slugs",
}
_WRITE = {
    "fx": "ext/aero/fx-lbs",
    "fy": "ext/aero/fy-lbs",
    "fz": "ext/aero/fz-lbs",
    "l": "ext/aero/l-ftlbs",
    "m": "ext/aero/m-ftlbs",
    "n": "ext/aero/n-ftlbs",
    "fcs_enabled": "simulation/models/FGFCS/enabled",
    "winds_enabled": "simulation/models/FGWinds/enabled",
    "propulsion_enabled": "simulation/models/FGPropulsion/enabled",
    "turb_type": "atmosphere/turb-type",
    "turb_w20": "atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps",
    "turb_severity": "atmosphere/turbulence/milspec/severity",
    # FGWinds' own generator (writing it replaces the FDM's shared one, which
    # simulation/randomseed seeds, for the winds only)
    "turb_seed": "atmosphere/randomseed",
    # the steady wind, written only to fix the turbulence's axes (set_turbulence)
    "wind_n": "atmosphere/wind-north-fps",
    "wind_e": "atmosphere/wind-east-fps",
}
# the steady wind that fixes FGWinds' turbulence axes, ft/s: nothing to the flight
TURBULENCE_AXIS_WIND_FPS = 1e-9


_LOADS = ("fx", "fy", "fz", "l", "m", "n")  # the ext/aero/* properties of _WRITE
# the initial condition as a state (set_initial_state)
_IC = {"h": "ic/h-sl-ft", "phi": "ic/phi-rad", "theta": "ic/theta-rad",
       "psi": "ic/psi-true-rad", "u": "ic/u-fps", "v": "ic/v-fps", "w": "ic/w-fps",
       "p": "ic/p-rad_sec", "q": "ic/q-rad_sec", "r": "ic/r-rad_sec"}  # fmt: skip

Vector3 = tuple[float, float, float]


@dataclass
class HostState:
    """The six-DOF state at one instant, SI units and radians (body axes x fwd, z down).

    ``speed``, ``alpha``, ``beta`` and ``aero_rates`` are relative to the airmass (they
    include the turbulence); ``rates``, ``velocity_body`` and ``accel_body`` are relative
    to the Earth. ``specific_force`` is what an accelerometer at the CG measures: with the
    Earth's rotation Ω_e (body axes), u̇vẇ = f − (ω + 2Ω_e) × uvw − Ω_e × (Ω_e × r) + g."""

    t: float
    speed: float
    alpha: float
    beta: float
    phi: float
    theta: float
    psi: float  # heading, continuous (:meth:`JSBSimHost.read`): no jump at north
    rates: Vector3  # p, q, r (inertial: body relative to the Earth, what a gyro sees)
    aero_rates: Vector3  # p, q, r relative to the airmass (minus the rotary turbulence)
    velocity_body: Vector3  # u, v, w (relative to the Earth)
    accel_body: Vector3  # udot, vdot, wdot (body-frame derivative of the body velocity)
    specific_force: Vector3  # non-gravitational force / mass at the CG, body axes, m/s²
    gamma: float
    chi: float  # course over the ground, continuous like psi
    north: float
    east: float
    altitude: float
    density: float
    gust_ned: Vector3  # turbulence velocity, north, east, down (m/s)
    surfaces: dict[str, float]
    thrust: float
    mass: float

    def path_rates(self) -> tuple[float, float, float]:
        """(V̇, γ̇, χ̇) formed from the accelerations (docs/jsbsim.md): a_ned = T_b→ned
        (uvw_dot + ω × uvw); V̇ = v·a/V, γ̇ = (−a_d v_h + v_d v̇_h)/V², χ̇ = (v_n a_e −
        v_e a_n)/v_h² (flat Earth; JSBSim's round Earth differs by ~V/R). Scalar arithmetic:
        this runs at every host step."""
        (p, q, r), (u, v, w) = self.rates, self.velocity_body
        du, dv, dw = self.accel_body
        a_body = (du + q * w - r * v, dv + r * u - p * w, dw + p * v - q * u)
        t0, t1, t2 = body_to_ned(self.phi, self.theta, self.psi)
        vn = t0[0] * u + t0[1] * v + t0[2] * w
        ve = t1[0] * u + t1[1] * v + t1[2] * w
        vd = t2[0] * u + t2[1] * v + t2[2] * w
        a0, a1, a2 = a_body
        an = t0[0] * a0 + t0[1] * a1 + t0[2] * a2
        ae = t1[0] * a0 + t1[1] * a1 + t1[2] * a2
        ad = t2[0] * a0 + t2[1] * a1 + t2[2] * a2
        v2 = vn * vn + ve * ve + vd * vd
        vh2 = vn * vn + ve * ve
        vh = math.sqrt(vh2)
        vdot = (vn * an + ve * ae + vd * ad) / math.sqrt(v2)
        vh_dot = (vn * an + ve * ae) / vh
        gamma_dot = (-ad * vh + vd * vh_dot) / v2
        chi_dot = (vn * ae - ve * an) / vh2
        return vdot, gamma_dot, chi_dot


LoadsCallback = Callable[[HostState], tuple[np.ndarray, np.ndarray]]


def pitch_attitude(alpha: float, beta: float, phi: float, gamma: float) -> float:
    """θ (rad) of the flight-path angle γ at α, β and bank φ (still air; Stevens & Lewis,
    the rate-of-climb constraint): sin γ = a sin θ − b cos θ with a = cos α cos β,
    b = sin φ sin β + cos φ sin α cos β; the principal root (|θ| < 90°; wings level,
    α + γ). InputError if none."""
    a = math.cos(alpha) * math.cos(beta)
    b = math.sin(phi) * math.sin(beta) + math.cos(phi) * math.sin(alpha) * math.cos(beta)
    r = math.hypot(a, b)
    if not abs(math.sin(gamma)) <= r:
        raise InputError(f"no attitude gives gamma {math.degrees(gamma):g} deg at alpha "
                         f"{math.degrees(alpha):g}, beta {math.degrees(beta):g}, "
                         f"bank {math.degrees(phi):g} deg")  # fmt: skip
    return math.atan2(b, a) + math.asin(math.sin(gamma) / r)


def actuator_travel(root: ET.Element, path: str | Path) -> dict[str, tuple[float, float]]:
    """Surface → travel (min, max; rad) of the FCS actuators of a JSBSim aircraft file
    (``root`` its parsed element, ``path`` for messages) that write ``fcs/<surface>-pos-rad``
    through a ``<clipto>``; HostError if a clipto is not two numbers."""
    out: dict[str, tuple[float, float]] = {}
    for act in root.iter("actuator"):
        name = (act.findtext("output") or "").strip()
        clip = act.find("clipto")
        if not (name.startswith("fcs/") and name.endswith("-pos-rad")) or clip is None:
            continue
        try:
            lo, hi = float(clip.findtext("min")), float(clip.findtext("max"))
        except (TypeError, ValueError):  # a property as a limit, or none
            raise HostError(f"{path}: {name}'s <clipto> needs numeric <min> and <max>") from None
        out[name[len("fcs/") : -len("-pos-rad")]] = (lo, hi)
    return out


def _continuous(angle: float, previous: float | None) -> float:
    """``angle`` (rad) plus the multiple of 2π that brings it nearest ``previous`` (None:
    ``angle`` itself)."""
    if previous is None:
        return angle
    return previous + math.remainder(angle - previous, 2.0 * math.pi)


def body_to_ned(phi: float, theta: float, psi: float) -> tuple[Vector3, Vector3, Vector3]:
    """Rotation matrix body → north-east-down (3-2-1 Euler angles), as three rows."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return (
        (ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp),
        (ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp),
        (-st, sf * ct, cf * ct),
    )


@dataclass(frozen=True)
class ModelRef:
    """A six-DOF airframe: the JSBSim model's name (found by
    :func:`~testbed.flight.jsbsim_model.find_model` — the user's ``jsbsim_root``, the
    built-in aircraft, the jsbsim package), and the lattice's controls bound to its flight
    controls (None: the built-in aircraft's). Hashable: a cache key."""

    name: str = "transport"
    jsbsim_root: Path | None = None
    controls: tuple[ControlBinding, ...] | None = None
    host_properties: tuple[str, ...] = ()  # JSBSimHost's, known (declared without warning)

    def open(self, **kwargs) -> JSBSimHost:  # noqa: ANN003 (JSBSimHost's keywords)
        """A host flying the model: a built-in aircraft as it is, any other model's
        callback-driven variant (:func:`~testbed.flight.jsbsim_model.callback_variant`,
        built once in a cache)."""
        from testbed.flight.jsbsim_model import callback_variant, find_model  # noqa: PLC0415

        src = find_model(self.name, self.jsbsim_root)
        if src.origin == "built-in":
            return JSBSimHost(self.name, controls=self.controls, **kwargs)
        root = callback_variant(src)
        # errors, warnings and JSBSim's own messages (a stock model's "already defined",
        # say) named by the user's folder, not by the cached variant's
        folders = (str((root / "aircraft" / self.name).resolve()), str(src.xml.parent))

        def renaming(jsb, previous):  # noqa: ANN001, ANN202 (JSBSim's types)
            return _relay_logger(jsb, previous, rename=folders)

        try:
            with warnings.catch_warnings(record=True) as caught, _jsbsim_logger(renaming):
                warnings.simplefilter("always", InputWarning)
                host = JSBSimHost(self.name, aircraft_root=root, controls=self.controls,
                                  host_properties=self.host_properties, **kwargs)  # fmt: skip
        except HostError as exc:
            raise HostError(exc.reason.replace(*folders)) from None
        reissue_warnings(caught, lambda w: InputWarning(str(w).replace(*folders)))
        host.source = src.xml  # later errors name the user's file too
        return host


class JSBSimHost:
    """A JSBSim instance flying the repository's aircraft on externally set loads."""

    def __init__(
        self,
        aircraft: str = "transport",
        aircraft_root: Path | None = None,
        dt: float = 1.0 / 120.0,
        lag_fix: bool = True,
        external_loads: bool = True,
        controls: tuple[ControlBinding, ...] | None = None,
        host_properties: tuple[str, ...] = (),
    ):
        """``aircraft_root``: the folder holding ``<aircraft>/<aircraft>.xml`` (default: the
        built-in aircraft), or a JSBSim root holding ``aircraft/<aircraft>/<aircraft>.xml``
        (an export, docs/jsbsim-export.md, or a model's callback-driven variant,
        :meth:`ModelRef.open`); its ``engine`` and ``systems`` folders are used where it has
        them, else the jsbsim package's. ``external_loads`` False: the aircraft computes
        its own aerodynamics (no ``ext/aero/*`` properties); :meth:`set_loads` refuses and
        :meth:`step` takes no loads callback. ``controls``: the lattice's controls bound to
        the model's flight controls (:mod:`testbed.flight.fcs`; default the built-in
        aircraft's ``fcs/NAME-cmd-rad`` → ``fcs/NAME-pos-rad``); a ``-cmd-norm`` command is
        calibrated here (:func:`~testbed.flight.fcs.check_map`). ``host_properties``: the
        properties only the model's host program sets, known from an earlier host of the
        same model (:meth:`_declare_host_properties`: declared at 0 without a warning)."""
        self.path = self._load(aircraft, aircraft_root)
        # the file the messages name: the model's own for a variant (ModelRef.open)
        self.source = self.path
        self.fdm.set_dt(dt)
        self.dt = dt
        self.lag_fix = lag_fix
        self.external_loads = external_loads
        pm = self.fdm.get_property_manager()
        self._resolve_nodes(pm)
        self._engines(pm)
        self._fg_engine_outputs: list[tuple] = []  # (JSBSim's node, FlightGear's copy)
        self.host_properties = self._declare_host_properties(pm, host_properties)
        # FlightGear's engine outputs where the model has them (declared or read: p51d)
        self._fg_engine_outputs = [
            (pm.get_node(f"propulsion/engine[{i}]/map-inhg", False), node)
            for i in self._pistons
            if (node := pm.get_node(FG_MANIFOLD_PRESSURE.format(i), False))
        ]
        # FlightGear's pilot throttles where the model reads them (fokker50, p51d)
        self._throttle += [node for i in range(len(self._thrust))
                           if (node := pm.get_node(PILOT_THROTTLE.format(i), False))]  # fmt: skip
        # (read by the governed propellers' settling march alone)
        self._fcs_throttle = bool(self._governed) and self._fcs_sets_throttle(pm)
        self._lost_nodes: list | None = None  # point mass 0, resolved on first use
        # body-axis vector AERORP → the point the given moments are about (None: AERORP)
        self._moment_arm: np.ndarray | None = None
        self.turbulence = TurbulenceSpec()
        self._heading: tuple[float | None, float | None] = (None, None)  # last ψ, χ read
        self._bind(pm, BUILTIN_CONTROLS if controls is None else tuple(controls))

    def _load(self, aircraft: str, aircraft_root: Path | None) -> Path:
        """Make ``self.fdm`` and load the model (:meth:`__init__`'s folders); returns the
        model file. HostError if it is not there or JSBSim cannot load it."""
        os.environ.setdefault("JSBSIM_DEBUG", "0")  # quiet, before the first FGFDMExec
        import jsbsim  # noqa: PLC0415 (imported where a host is made: start-up)

        root = Path(aircraft_root).resolve() if aircraft_root is not None else aircraft_dir()
        path = root / aircraft / f"{aircraft}.xml"
        jsbsim_root = None
        if not path.is_file() and (root / "aircraft" / aircraft / f"{aircraft}.xml").is_file():
            jsbsim_root, root = root, root / "aircraft"  # a JSBSim root folder
            path = root / aircraft / f"{aircraft}.xml"
        if not path.is_file():
            raise HostError(f"JSBSim aircraft file not found: {path}")
        self.fdm = jsbsim.FGFDMExec(str(root))
        self.fdm.set_debug_level(0)
        self.fdm.set_aircraft_path(str(root))
        package = Path(jsbsim.get_default_root_dir())
        folders = {}
        for sub, setter in (("engine", self.fdm.set_engine_path),
                            ("systems", self.fdm.set_systems_path)):  # fmt: skip
            own = jsbsim_root / sub if jsbsim_root is not None else None
            folders[sub] = own if own is not None and own.is_dir() else package / sub
            setter(str(folders[sub]))
        self.engine_dir = folders["engine"]
        try:
            ok = self.fdm.load_model(aircraft)
        except Exception as exc:  # JSBSim raises its own types for XML errors
            raise HostError(f"JSBSim could not load {path}: {exc}") from None
        if not ok:
            raise HostError(f"JSBSim could not load {path} (see its messages above)")
        return path

    def _resolve_nodes(self, pm) -> None:  # noqa: ANN001 (JSBSim's property manager)
        """The state, load and initial-condition nodes (the loads' only with
        ``external_loads``); HostError naming a property the model lacks."""
        self._r = {}
        skip = () if self.external_loads else _LOADS
        for k, name in {**_READ, **_WRITE}.items():
            if k in skip:
                continue
            node = pm.get_node(name, False)
            if node is None:
                raise HostError(f"{self.path}: property {name!r} missing (expected in the "
                                "model)")  # fmt: skip
            self._r[k] = node
        self._ic = {}
        for k, name in _IC.items():
            node = pm.get_node(name, False)
            if node is None:
                raise HostError(f"{self.path}: property {name!r} missing (JSBSim's initial "
                                "conditions)")  # fmt: skip
            self._ic[k] = node

    def _declare_host_properties(self, pm, known: tuple[str, ...]) -> tuple[str, ...]:  # noqa: ANN001
        """Declare, at 0, each property the model reads that no JSBSim model defines — one
        its host program sets (FlightGear's ``/sim/model/pushback/*``, ``/gear/gear/wow``,
        ``/controls/engines/engine/throttle``: 6 of the jsbsim package's 60 models) —
        found as JSBSim's ``run_ic()`` reports them, one at a time; an InputWarning names
        those not ``known`` (docs/aircraft.md, step 1). Returns all their names, the
        ``known`` first; HostError for any other failure of ``run_ic()``, or for more than
        :data:`MAX_HOST_PROPERTIES`."""
        import jsbsim  # noqa: PLC0415 (imported where a host is made, as in __init__)

        for name in known:
            pm.get_node(name, True).set_double_value(0.0)
        declared: list[str] = []
        # JSBSim's own report of each one left out
        with _jsbsim_logger(lambda jsb, previous: _relay_logger(jsb, previous, drop=_UNDEFINED)):
            while True:
                try:
                    self._run_ic_engines_held()
                    break
                except jsbsim.BaseError as exc:
                    name = _undefined_property(exc)
                    full = len(declared) + len(known) >= MAX_HOST_PROPERTIES
                    if name is None or name in (*declared, *known) or full:
                        more = (f" (after {MAX_HOST_PROPERTIES} properties no JSBSim model "
                                "defines, declared at 0: a model for another host program)"
                                if full else "")  # fmt: skip
                        raise HostError(f"{self.source}: JSBSim's run_ic failed: "
                                        f"{str(exc).strip()}{more}") from None  # fmt: skip
                    pm.get_node(name, True).set_double_value(0.0)
                    declared.append(name)
        if declared:
            n = len(declared)
            # the pilot throttles of the model's engines (set to the throttle), and of
            # engines it does not have (left at 0: nothing sets them)
            index = [int((m.group(1) or "[0]")[1:-1]) for name in declared
                     if (m := _PILOT_THROTTLE.match(name))]  # fmt: skip
            pilot = sum(i < len(self._thrust) for i in index)
            stray = [i for i in index if i >= len(self._thrust)]
            n_eng = len(self._thrust)
            warnings.warn(InputWarning(
                f"the model reads {n} propert{'y' if n == 1 else 'ies'} no JSBSim model "
                "defines (its host program's, e.g. FlightGear's), declared at 0: "
                f"{', '.join(declared)}" + (f"; the pilot throttle{'s' if pilot > 1 else ''} "
                "among them set to the throttle, as FlightGear sets it" if pilot else "")
                + (f"; the pilot throttle{'s' if len(stray) > 1 else ''} of engine"
                   f"{'s' if len(stray) > 1 else ''} {', '.join(map(str, stray))} held at 0: "
                   f"the model has {n_eng} engine{'s' if n_eng > 1 else ''} (0.."
                   f"{n_eng - 1})" if stray else "")
                + " (docs/aircraft.md, step 1)", self.path), stacklevel=3)  # fmt: skip
        return (*known, *declared)

    def _engines(self, pm) -> None:  # noqa: ANN001 (JSBSim's property manager)
        """The engines' thrust and throttle nodes (``propulsion/engine[i]``, every engine
        the model has), which are pistons (they need magnetos and mixture to run) and
        which turboprops (FGTurboProp, the only engine with ``ielu_intervent``: kept out
        of the zero-time passes, module docstring); HostError for a model without
        engines."""
        self._thrust, self._throttle, self._pistons, self._turboprops = [], [], [], []
        while True:
            i = len(self._thrust)
            node = pm.get_node(f"propulsion/engine[{i}]/thrust-lbs", False)
            if node is None:
                break
            self._thrust.append(node)
            self._throttle.append(pm.get_node(f"fcs/throttle-cmd-norm[{i}]", False))
            if pm.get_node(f"propulsion/engine[{i}]/map-inhg", False) is not None:
                self._pistons.append(i)
            if pm.get_node(f"propulsion/engine[{i}]/ielu_intervent", False) is not None:
                self._turboprops.append(i)
        if not self._thrust:
            raise HostError(f"{self.source}: the model has no engines (<propulsion><engine>): "
                            "the six-DOF truth trims with the throttle")  # fmt: skip
        self._governed = self._governed_propellers()

    def _fcs_sets_throttle(self, pm) -> bool:  # noqa: ANN001 (JSBSim's property manager)
        """Whether the model's FCS makes an engine's throttle position
        (``fcs/throttle-pos-norm[i]``) differ from the throttle set — a channel between
        them: the p51d's manifold-pressure hold, the fokker50's 0.825 scaling, the T38's,
        f16's and others' (none governed) — found by one ``run_ic`` at every throttle
        :data:`THROTTLE_PROBE`, the throttles then put back (the positions stay at the
        probe's until the next pass). Such an FCS runs in the propellers' settling march
        (:meth:`_settle_engines`)."""
        saved = [node.get_double_value() for node in self._throttle]
        for node in self._throttle:
            node.set_double_value(THROTTLE_PROBE)
        try:
            self._run_ic_engines_held()
            positions = [pm.get_node(f"fcs/throttle-pos-norm[{i}]", False)
                         for i in range(len(self._thrust))]  # fmt: skip
            return any(p is not None and abs(p.get_double_value() - THROTTLE_PROBE) > 1e-9
                       for p in positions)  # fmt: skip
        finally:
            for node, value in zip(self._throttle, saved, strict=True):
                node.set_double_value(value)

    @property
    def governed_engines(self) -> tuple[int, ...]:
        """The engines with a constant-speed propeller (settled by marching:
        :meth:`start_engines`)."""
        return tuple(self._governed)

    def _governed_propellers(self) -> list[int]:
        """The engines whose thruster is a constant-speed propeller: variable pitch
        (``<minpitch>`` ≠ ``<maxpitch>``) with a governor (``<minrpm>`` ≠ ``<maxrpm>``),
        the thruster file found where JSBSim finds it (the model folder's ``Engines/``
        first: :func:`~testbed.flight.jsbsim_model.find_engine_file`)."""
        out = []
        engines = ET.parse(self.path).getroot().iterfind("./propulsion/engine")
        for i, engine in enumerate(engines):
            thruster = engine.find("thruster")
            name = thruster.get("file", "") if thruster is not None else ""
            f = find_engine_file(name, self.path.parent, self.engine_dir) if name else None
            prop = ET.parse(f).getroot() if f is not None else None
            if prop is not None and prop.tag == "propeller":
                v = {k: (prop.findtext(k) or "").strip()
                     for k in ("minpitch", "maxpitch", "minrpm", "maxrpm")}  # fmt: skip
                if v["minpitch"] != v["maxpitch"] and v["minrpm"] != v["maxrpm"]:
                    out.append(i)
        return out

    def _bind(self, pm, controls: tuple[ControlBinding, ...]) -> None:  # noqa: ANN001
        """Resolve the control bindings' nodes (HostError naming the control and the
        property the model lacks) and calibrate the ``-cmd-norm`` commands. The inner
        loop's controls (:data:`~testbed.flight.fcs.ROLES`) and any with an explicit
        ``command`` are commanded; another bound control is only read back (the lattice
        follows the model's own, e.g. its flaps at their setting)."""
        self.controls = controls
        self._surfaces: list[tuple[str, object, float]] = []  # (control, node, scale)
        self._commands: dict[str, tuple[object, float, CommandMap]] = {}
        self._held = {c.control: c.held for c in controls if c.held is not None}
        for c in controls:
            if c.position is None:
                continue
            node = pm.get_node(c.position, False)
            if node is None:
                raise HostError(f"control {c.control!r}: the model {self.path.name} has no "
                                f"property {c.position!r}")  # fmt: skip
            self._surfaces.append((c.control, node, c.scale))
            if c.control not in ROLES and c.command is None:
                continue  # read back only: the model's own (e.g. its flaps), not commanded
            cmd = pm.get_node(c.command_property, False)
            if cmd is None:
                raise HostError(f"control {c.control!r}: the model {self.path.name} has no "
                                f"FCS input {c.command_property!r} (command)")  # fmt: skip
            self._commands[c.control] = (cmd, c.scale, CommandMap())
        norm = [c for c in controls if c.control in self._commands
                and c.command_property.endswith("-cmd-norm")]  # fmt: skip
        if norm:
            self._calibrate(norm)

    def _calibrate(self, bindings: list[ControlBinding]) -> None:
        """Each ``-cmd-norm`` binding's command → position map (:mod:`testbed.flight.fcs`):
        the positions at the calibration commands, all commands set together, the FCS
        stepped 1 s at a still state (integration suspended) to settle actuators."""
        self.set_initial(60.0, 1000.0)
        self.run_ic()
        nodes = {c.control: self._commands[c.control][0] for c in bindings}
        measured = self._settled_positions(nodes, CALIBRATION_COMMANDS)
        for c in bindings:
            try:
                m = check_map(c, measured[c.control])
            except InputError as exc:  # measured again alone: a clip inside its range?
                again = self._settled_positions({c.control: nodes[c.control]}, CLIP_COMMANDS)
                m = clipped_map(c, again[c.control])
                if m is None:
                    raise HostError(f"{self.path.name}: {exc.reason}") from None
            node, scale, _ = self._commands[c.control]
            self._commands[c.control] = (node, scale, m)

    def _settled_positions(self, nodes: dict, commands: tuple[float, ...]) -> dict:
        """The surface positions (property units) of the commands ``nodes`` (control →
        command node), all set together to each of ``commands`` with the FCS stepped 1 s at
        a still state (integration suspended) to settle the actuators; the commands left
        at 0."""
        pos = {name: node for name, node, _ in self._surfaces}
        measured: dict[str, list[float]] = {name: [] for name in nodes}
        for value in commands:
            for node in nodes.values():
                node.set_double_value(value)
            self._frozen_runs(max(1, int(round(1.0 / self.dt))), fcs=True)
            for name in nodes:
                measured[name].append(pos[name].get_double_value())
        for node in nodes.values():
            node.set_double_value(0.0)
        return measured

    def control_travel(self) -> dict[str, tuple[float, float]]:
        """Each commanded control's travel (min, max; lattice rad): a calibrated command's
        (:attr:`~testbed.flight.fcs.CommandMap.travel`), a direct one's actuator
        ``<clipto>`` times its scale; HostError where a direct one has none."""
        out: dict[str, tuple[float, float]] = {}
        clip = None
        for c in self.controls:
            if c.control not in self._commands:
                continue
            m = self._commands[c.control][2]
            if not m.direct:
                out[c.control] = m.travel
                continue
            if clip is None:
                clip = actuator_travel(ET.parse(self.path).getroot(), self.path)
            surface = c.position.removeprefix("fcs/").rpartition("-pos")[0]
            if surface not in clip:
                raise HostError(f"{self.source}: no <clipto> travel limit on the actuator of "
                                f"{c.position}")  # fmt: skip
            lo, hi = (c.scale * v for v in clip[surface])
            out[c.control] = (min(lo, hi), max(lo, hi))
        return out

    def surface_limits(self) -> dict[str, float]:
        """Travel limit (rad, symmetric) of each of the inner loop's controls (elevator,
        aileron, rudder), from :meth:`control_travel`: a calibrated command's smaller side
        (:func:`~testbed.flight.fcs.surface_travel`), a direct one's ``<clipto>``, which
        must be symmetric; HostError for a role no binding drives."""
        travel = self.control_travel()
        missing = [k for k in ROLES if k not in travel]
        if missing:
            raise HostError(f"{self.source}: no travel limit on the actuator of {missing}")
        calibrated = {k for k, (_, _, m) in self._commands.items() if not m.direct}
        for k in ROLES:
            lo, hi = travel[k]
            if k not in calibrated and not (lo == -hi and hi > 0.0):
                raise HostError(f"{self.source}: {k} travel {lo:g}..{hi:g} rad: expected a "
                                "symmetric <clipto> range around zero")  # fmt: skip
        try:
            return surface_travel({k: travel[k] for k in ROLES})
        except InputError as exc:
            raise HostError(f"{self.path.name}: {exc.reason}") from None

    # -- mass properties ---------------------------------------------------------------
    def set_lost_mass(self, mass: float, location: np.ndarray) -> None:
        """Remove ``mass`` (kg) at ``location`` (structural frame, m) — the model's point
        mass 0, a zero-weight placeholder, set to the negative weight; JSBSim moves the CG
        and the inertias (parallel axes) when its mass balance next runs."""
        if self._lost_nodes is None:
            pm = self.fdm.get_property_manager()
            names = ("inertia/pointmass-weight-lbs[0]", "inertia/pointmass-location-X-inches[0]",
                     "inertia/pointmass-location-Y-inches[0]",
                     "inertia/pointmass-location-Z-inches[0]")  # fmt: skip
            nodes = [pm.get_node(n, False) for n in names]
            if any(n is None for n in nodes):
                raise HostError(f"{self.source}: no <pointmass> in <mass_balance> to carry the "
                                "lost wing part's mass (mass_loss needs one; see "
                                "aircraft/transport)")  # fmt: skip
            w0 = nodes[0].get_double_value()
            if w0 != 0.0:
                raise HostError(f"{self.source}: point mass 0 weighs {w0:g} lbs; mass_loss needs "
                                "it as a zero-weight placeholder for the lost part")  # fmt: skip
            self._lost_nodes = nodes
        weight, *xyz = self._lost_nodes
        weight.set_double_value(-mass / LB)
        for node, v in zip(xyz, location, strict=True):
            node.set_double_value(float(v) / IN)

    def mass_properties(self) -> dict[str, float]:
        """Mass (kg), CG (structural frame, m) and principal inertias (kg·m²), as JSBSim has
        them now."""
        f = self.fdm
        return {
            "mass_kg": f["inertia/mass-slugs"] * SLUG,
            "cg_x_m": f["inertia/cg-x-in"] * IN,
            "cg_y_m": f["inertia/cg-y-in"] * IN,
            "cg_z_m": f["inertia/cg-z-in"] * IN,
            "ixx_kgm2": f["inertia/ixx-slugs_ft2"] * SLUG_FT2,
            "iyy_kgm2": f["inertia/iyy-slugs_ft2"] * SLUG_FT2,
            "izz_kgm2": f["inertia/izz-slugs_ft2"] * SLUG_FT2,
            "ixz_kgm2": f["inertia/ixz-slugs_ft2"] * SLUG_FT2,
        }

    def thruster_locations(self) -> np.ndarray:
        """The engines' thrust points (structural frame, m; one row per engine), read from
        the aircraft file's ``<thruster><location>`` elements (JSBSim does not expose
        them as properties)."""
        to_m = {"M": 1.0, "IN": IN, "FT": FT}
        rows = []
        for loc in ET.parse(self.path).getroot().iterfind("./propulsion/engine/thruster/location"):
            unit = loc.get("unit", "IN").upper()
            if unit not in to_m:
                raise HostError(f"{self.source}: thruster location unit {unit!r}: expected "
                                "M, IN or FT")  # fmt: skip
            rows.append([float(loc.findtext(k)) * to_m[unit] for k in ("x", "y", "z")])
        if not rows:
            raise HostError(f"{self.source}: no <thruster><location> in <propulsion>")
        return np.array(rows)

    # -- properties ------------------------------------------------------------------
    @cached_property
    def _getters(self) -> dict[str, Callable[[], float]]:
        """Each property's bound ``get_double_value`` (the hot reads call it directly: a
        Python-level :meth:`get` per value was a third of :meth:`read`'s cost)."""
        return {k: node.get_double_value for k, node in self._r.items()}

    @cached_property
    def _setters(self) -> dict[str, Callable[[float], None]]:
        """Each property's bound ``set_double_value`` (as :attr:`_getters`)."""
        return {k: node.set_double_value for k, node in self._r.items()}

    def get(self, key: str) -> float:
        return self._getters[key]()

    def set(self, key: str, value: float) -> None:
        self._setters[key](float(value))

    def set_moment_reference(self, point: np.ndarray) -> None:
        """The structural-frame point (m; x aft, y right, z up) the moments given to
        :meth:`set_loads` are about — the lattice's reference point. JSBSim takes the
        moments about the model's AERORP, so :meth:`set_loads` carries them there,
        M_AERORP = M + d × F with d the body-axis vector AERORP → point (nothing to carry
        where the two coincide, as on the built-in transport)."""
        from testbed.flight.jsbsim_model import read_model  # noqa: PLC0415

        d = np.asarray(point, dtype=float) - read_model(self.path).aerorp
        arm = np.array([-d[0], d[1], -d[2]])  # structural → body axes
        self._moment_arm = arm if arm.any() else None

    def set_loads(self, force_body: np.ndarray, moment_body: np.ndarray) -> None:
        """Body-axis aerodynamic force (N) and moment (N·m about AERORP, or about the point
        :meth:`set_moment_reference` gave)."""
        if not self.external_loads:
            raise HostError(f"{self.source}: the aircraft computes its own aerodynamics "
                            "(external_loads=False): there are no loads to set")  # fmt: skip
        if self._moment_arm is not None:
            moment_body = moment_body + np.cross(self._moment_arm, force_body)
        w = self._setters
        for k, v in zip(("fx", "fy", "fz"), force_body.tolist(), strict=True):
            w[k](v / LBF)
        for k, v in zip(("l", "m", "n"), moment_body.tolist(), strict=True):
            w[k](v / (LBF * FT))

    def set_surface_commands(self, elevator: float, aileron: float, rudder: float) -> None:
        """Command the inner loop's three controls (lattice deflections, rad)."""
        self.set_controls({"elevator": elevator, "aileron": aileron, "rudder": rudder})

    def set_controls(self, deflections: dict[str, float]) -> None:
        """Command lattice deflections (rad, by control name) through each control's FCS
        input (:mod:`testbed.flight.fcs`); a held control or an unknown name is an error."""
        cmds = self._commands
        for name, value in deflections.items():
            entry = cmds.get(name)
            if entry is None:
                raise HostError(f"control {name!r}: not a commanded control of "
                                f"{self.path.name} (commanded: {', '.join(cmds)})")  # fmt: skip
            node, scale, m = entry
            if m.direct:
                node.set_double_value(float(value) / scale)
            else:
                node.set_double_value(m.command(float(value)))

    def set_throttle(self, eta: float) -> None:
        """Every engine's throttle command (0..1)."""
        for node in self._throttle:
            node.set_double_value(float(eta))

    def thrust(self) -> float:
        """Total thrust of the engines (N, each along its own thruster)."""
        return sum(node.get_double_value() for node in self._thrust) * LBF

    def turboprop_states(self) -> dict[int, tuple[str, float, float, bool]]:
        """Each turboprop's (FGTurboProp's) engine file name, N1 (%), power (hp) and whether
        its torque limiter (the IELU, ``<ielumaxtorque>`` in the engine file) is holding its
        throttle down, now, by engine index (the warning of a thrust that is not positive)."""
        engines = list(ET.parse(self.path).getroot().iterfind("./propulsion/engine"))
        f = self.fdm
        return {i: (engines[i].get("file", ""), f[f"propulsion/engine[{i}]/n1"],
                    f[f"propulsion/engine[{i}]/power-hp"],
                    f[f"propulsion/engine[{i}]/ielu_intervent"] > 0.5)
                for i in self._turboprops}  # fmt: skip

    def surfaces(self) -> dict[str, float]:
        """The lattice's deflections (rad, by control name): the bound positions read back
        times their scale, the held ones."""
        out = {name: node.get_double_value() * scale for name, node, scale in self._surfaces}
        out.update(self._held)
        return out

    def set_turbulence(self, spec: TurbulenceSpec | str, seed: int) -> None:
        """Fly in ``spec``'s turbulence from the next :meth:`step` on (a level name is
        taken as ``TurbulenceSpec(level)``), its random numbers from ``seed`` (0..2⁶³−1).

        Writes ``atmosphere/turb-type``, the MIL-F-8785C W20 and severity and FGWinds' own
        seed ``atmosphere/randomseed`` (:func:`~testbed.flight.turbulence.generator_seed`),
        which restarts its generator: on a host that has not flown turbulence before, the
        same spec, seed and flight give the same gust history. FGWinds' filter states are
        private (only a full JSBSim reset clears them), so a host that flew turbulence
        carries them into the next history. "none" keeps the model with severity 0 —
        FGWinds then zeroes the gust velocities and rotary rates every pass, where its
        ``ttNone`` would leave the rotary rates at their last values.

        In turbulence the steady wind is set to 1e-9 ft/s towards π − ψ (ψ the heading
        now): FGWinds lays its turbulence axes along the wind's azimuth ψ_w (rotated by
        −ψ_w) and takes ψ_w from a wind that is otherwise the trim's round-off (~1e-13
        ft/s, any direction), so its rotary gusts' axes and signs were arbitrary; with
        ψ_w = π − ψ the longitudinal gust lies along the flight path and the rotary gusts
        have the frozen field's sign about the body axes, q_g = −ẇ_g/V low-passed
        (docs/jsbsim.md, "Turbulence")."""
        if isinstance(spec, str):
            spec = TurbulenceSpec(spec)
        elif not isinstance(spec, TurbulenceSpec):
            raise InputError(f"turbulence {spec!r}: expected a TurbulenceSpec or a level name")
        seed = check_seed(seed)
        r = self._r
        r["turb_type"].set_double_value(float(spec.turb_type))
        r["turb_w20"].set_double_value(spec.windspeed_20ft / FT)
        r["turb_severity"].set_double_value(float(spec.severity))
        r["turb_seed"].set_double_value(float(generator_seed(seed)))
        if spec.severity > 0:
            psi_w = math.pi - self._getters["psi"]()
            r["wind_n"].set_double_value(TURBULENCE_AXIS_WIND_FPS * math.cos(psi_w))
            r["wind_e"].set_double_value(TURBULENCE_AXIS_WIND_FPS * math.sin(psi_w))
        self.turbulence = spec

    def read(self) -> HostState:
        """The state now (:class:`HostState`). The heading ψ and the course χ, which JSBSim
        keeps in 0..2π (a jump of 2π at north), are continuous: the first reading after
        :meth:`run_ic` is JSBSim's, each later one the JSBSim value plus the multiple of 2π
        nearest the previous reading — so heading differences and rates are the turn's."""
        g = self._getters
        mass = g["mass"]()
        psi, chi = (
            _continuous(g["psi"](), self._heading[0]),
            _continuous(g["chi"](), self._heading[1]),
        )
        self._heading = (psi, chi)
        r_rate = g["r"]()
        return HostState(
            t=g["t"](),
            speed=g["vt"]() * FT,
            alpha=g["alpha"](),
            beta=g["beta"](),
            phi=g["phi"](),
            theta=g["theta"](),
            psi=psi,
            rates=(g["p"](), g["q"](), r_rate),
            # FGWinds gives r_turb the sign of q_turb's relation to its gust (+Δv as +Δw),
            # where the frozen field's kinematics have q_g = −∂w_g/∂x but r_g = +∂v_g/∂x
            # (MIL-F-8785C's ± and ∓): the yaw gust is taken with the physical sign,
            # r_aero = r + r_turb (docs/jsbsim.md, "Turbulence")
            aero_rates=(g["p_aero"](), g["q_aero"](), 2.0 * r_rate - g["r_aero"]()),
            velocity_body=(g["u"]() * FT, g["v"]() * FT, g["w"]() * FT),
            accel_body=(g["udot"]() * FT, g["vdot"]() * FT, g["wdot"]() * FT),
            specific_force=self._specific_force(mass),
            gamma=g["gamma"](),
            chi=chi,
            north=g["north"]() * FT,
            east=g["east"]() * FT,
            altitude=g["h"]() * FT,
            density=g["rho"]() * SLUG_FT3,
            gust_ned=(g["turb_n"]() * FT, g["turb_e"]() * FT, g["turb_d"]() * FT),
            surfaces=self.surfaces(),
            thrust=self.thrust(),
            mass=mass * SLUG,
        )

    def _specific_force(self, mass_slugs: float) -> Vector3:
        """Total non-gravitational body force over the mass (m/s²; lbf/slug = ft/s²)."""
        g = self._getters
        k = FT / mass_slugs
        return (g["fx_total"]() * k, g["fy_total"]() * k, g["fz_total"]() * k)

    # -- initial conditions and stepping ----------------------------------------------
    def set_initial(self, speed: float, altitude: float, gamma: float = 0.0,
                    heading: float = 0.0, alpha: float = 0.0, phi: float = 0.0,
                    beta: float = 0.0, rates: Vector3 = (0.0, 0.0, 0.0)) -> float:  # fmt: skip
        """Initial condition (SI, rad; applied by the next :meth:`run_ic`): airspeed,
        altitude, flight-path angle, heading, α, bank, β and the body rates (relative to
        the Earth), as the attitude (φ, θ of γ by :func:`pitch_attitude`, ψ) and the body
        velocity V (cos α cos β, sin β, sin α cos β) (:meth:`set_initial_state`); returns
        θ (rad).

        JSBSim's angle setters each keep other quantities (1.3: an Euler angle keeps the
        body velocity, α keeps the velocity's direction and moves θ and β, β moves θ and
        ψ): writing ``ic/gamma``, ``ic/alpha`` … and then a bank leaves γ off by α(1 −
        cos φ). Euler angles first, then the three body velocities, gives exactly this
        state whatever the previous one."""
        theta = pitch_attitude(alpha, beta, phi, gamma)
        vt, cb = speed / FT, math.cos(beta)
        body = (vt * math.cos(alpha) * cb, vt * math.sin(beta), vt * math.sin(alpha) * cb)
        self._write_ic(altitude, (phi, theta, heading), body, rates)
        return theta

    def set_initial_state(self, altitude: float, attitude: Vector3, velocity_body: Vector3,
                          rates: Vector3 = (0.0, 0.0, 0.0)) -> None:  # fmt: skip
        """Initial condition as a state (applied by the next :meth:`run_ic`): altitude (m),
        Euler angles φ, θ, ψ (rad), body velocity (m/s) and body rates (rad/s), both
        relative to the Earth — written in that order (:meth:`set_initial`)."""
        self._write_ic(altitude, attitude, tuple(v / FT for v in velocity_body), rates)

    def _write_ic(self, altitude: float, attitude: Vector3, velocity_fps: Vector3,
                  rates: Vector3) -> None:  # fmt: skip
        n = self._ic
        n["h"].set_double_value(altitude / FT)
        for key, value in zip(("phi", "theta", "psi"), attitude, strict=True):
            n[key].set_double_value(float(value))
        for key, value in zip("uvw", velocity_fps, strict=True):
            n[key].set_double_value(float(value))
        for key, value in zip("pqr", rates, strict=True):
            n[key].set_double_value(float(value))

    def run_ic(self) -> None:
        """Apply the initial condition, in still air: ``run_ic()`` evaluates the models at
        dt = 0, where the Tustin filter would divide by zero. With severity 0 FGWinds
        zeroes its gust velocities and rotary rates and returns before its filters (their
        states and the random sequence untouched); the turbulence is restored after."""
        r = self._r
        saved = r["turb_type"].get_double_value(), r["turb_severity"].get_double_value()
        r["turb_type"].set_double_value(float(TurbulenceSpec().turb_type))
        r["turb_severity"].set_double_value(0.0)
        import jsbsim  # noqa: PLC0415 (imported where a host is made, as in __init__)

        try:
            ok = self._run_ic_engines_held()
        except jsbsim.BaseError as exc:  # the host's properties were declared at start-up
            raise HostError(f"{self.source}: JSBSim's run_ic failed: {str(exc).strip()}"
                            ) from None  # fmt: skip
        finally:
            r["turb_type"].set_double_value(saved[0])
            r["turb_severity"].set_double_value(saved[1])
        if not ok:
            raise HostError("JSBSim run_ic failed")
        self._heading = (None, None)  # a new initial condition: JSBSim's heading as it is

    def _hold_turboprops(self, held: bool) -> None:
        """Skip FGPropulsion (``held``) or run it again, on a model with turboprops (a
        no-op on any other): around every zero-time pass (module docstring)."""
        if self._turboprops:
            self._r["propulsion_enabled"].set_double_value(0.0 if held else 1.0)

    def _copy_engine_outputs(self) -> None:
        """FlightGear's copies of the engines' outputs the model has (each piston's
        manifold pressure, :data:`FG_MANIFOLD_PRESSURE`) set from JSBSim's, as FlightGear
        sets them after every pass: called before every pass."""
        for source, copy in self._fg_engine_outputs:
            copy.set_double_value(source.get_double_value())

    def _pass(self) -> None:
        """One JSBSim ``run()``, the model's FlightGear copies of the engines' outputs set
        first (:meth:`_copy_engine_outputs`), as FlightGear hosts each pass."""
        self._copy_engine_outputs()
        self.fdm.run()

    def _run_ic_engines_held(self) -> bool:
        """JSBSim's ``run_ic()`` (a pass at dt = 0), turboprops held."""
        self._copy_engine_outputs()
        self._hold_turboprops(True)
        try:
            return self.fdm.run_ic()
        finally:
            self._hold_turboprops(False)

    def _frozen_runs(self, passes: int = 1, fcs: bool = True) -> None:
        """``passes`` runs at the current state: integration suspended (dt = 0), FGWinds
        skipped and turboprops held (module docstring), the FCS optionally off (it would
        step its actuators and integrators)."""
        r, fdm = self._r, self.fdm
        if not fcs:
            r["fcs_enabled"].set_double_value(0.0)
        r["winds_enabled"].set_double_value(0.0)
        self._hold_turboprops(True)
        fdm.suspend_integration()
        try:
            for _ in range(passes):
                self._pass()
        finally:
            fdm.resume_integration()
            self._hold_turboprops(False)
            r["winds_enabled"].set_double_value(1.0)
            if not fcs:
                r["fcs_enabled"].set_double_value(1.0)

    def start_engines(self) -> None:
        """Every engine running at its throttle, settled (turbines spooled, propellers at
        their steady speed); pistons with both magnetos on and the mixture full rich.
        Called at the initial condition (after :meth:`run_ic`)."""
        for i in self._pistons:
            self.fdm[f"fcs/mixture-cmd-norm[{i}]"] = 1.0
        if self._pistons:
            self.fdm["propulsion/magneto_cmd"] = 3
        self.fdm["propulsion/set-running"] = -1
        self.fdm["propulsion/fuel_freeze"] = 1  # constant mass, as the point-mass model
        # let the FCS pass the throttle command through, without moving the state
        self._frozen_runs(1, fcs=True)
        self.fdm.get_propulsion().get_steady_state()
        if self._governed:
            self._settle_engines()

    def _settle_engines(self) -> None:
        """From JSBSim's steady state, the engines marched at the host's step until their
        thrust settles, the airframe held at the initial condition (each step followed by
        ``run_ic``; the FCS and FGWinds off). JSBSim's own steady state marches every engine
        at 0.5 s steps, at which a constant-speed propeller's governor (pitch −= Δrpm · Δt)
        and a light propeller's speed are unstable: it ends anywhere in the oscillation
        (the c310 at 150 kt, 2000 m, full throttle: 5956 N against 2991 N settled) or, where
        it is close (the pa28's), the march takes a few steps. Where it ends stopped (the
        p51d's Merlin at 100 m/s, 2000 m: marched at 0.5 s from its start, 849 propeller rpm
        after the first step, then the governor puts the blades on their 65° stop and the
        engine stalls at 0 rpm, from which JSBSim's propeller, its power Cp ρ n³ D⁵, never
        windmills, and below 200 rpm the pitch cannot move), a piston is started again by
        its own ``InitRunning`` alone (twice its idle rpm; ``propulsion/set-running`` would
        march the same steady state again) and settled here; a stopped turbine is restarted
        by ``propulsion/set-running`` as before (InitRunning alone does not keep JSBSim's
        turboprop running). The FCS is off in the march, unless it makes the throttle
        position differ from the throttle (:meth:`_fcs_sets_throttle`: the p51d's
        manifold-pressure hold, which JSBSim's steady state, FGPropulsion alone, leaves
        where it was; the fokker50's scaling, the same with the FCS on or off). HostError
        if the thrust has not settled within :data:`SETTLE_MAX_S`."""
        r, fdm = self._r, self.fdm
        stopped = [i for i in self._governed if fdm[f"propulsion/engine[{i}]/engine-rpm"] <= 0.0]
        if any(i not in self._pistons for i in stopped):
            # a turbine's restart as before: InitRunning alone does not keep JSBSim's
            # turboprop running (the fokker50 from a table's earlier node: 0 N, or 23 MN)
            fdm["propulsion/set-running"] = -1
        for i in stopped:
            if i in self._pistons:
                fdm.get_propulsion().get_engine(i).init_running()
        if not self._fcs_throttle:
            r["fcs_enabled"].set_double_value(0.0)
        r["winds_enabled"].set_double_value(0.0)
        checks = []
        try:
            last = math.inf
            for _ in range(max(1, round(SETTLE_MAX_S / (self.dt * SETTLE_CHUNK)))):
                for _ in range(SETTLE_CHUNK):
                    try:
                        self._pass()
                    except RuntimeError as exc:  # e.g. a property read only now
                        raise self._run_failed(exc) from None
                    self._run_ic_engines_held()
                thrust = self.thrust()
                if abs(thrust - last) < SETTLE_TOLERANCE_N:
                    return
                last = thrust
                checks.append(thrust)
        finally:
            r["winds_enabled"].set_double_value(1.0)
            r["fcs_enabled"].set_double_value(1.0)
        tail = tuple(checks[-max(1, round(1.0 / (self.dt * SETTLE_CHUNK))) :])  # the last 1 s
        v, h = fdm["velocities/vt-fps"] * FT, fdm["position/h-sl-ft"] * FT
        eta = self._throttle[0].get_double_value()
        exc = EnginesNotSettled(
            f"{self.source}: the engines' thrust did not settle within {SETTLE_MAX_S:g} s at "
            f"the initial condition ({v:.1f} m/s TAS, {h:.0f} m, throttle {eta:.2f}; "
            f"constant-speed propellers on engines {self._governed}: {min(tail):.0f} to "
            f"{max(tail):.0f} N over the last second, the governor in a limit cycle)")  # fmt: skip
        exc.thrust_N = tail
        raise exc

    def evaluate_frozen(self, loads: LoadsCallback | None):
        """Set the loads of the current state (None: the aircraft's own) and re-evaluate
        the accelerations without moving time or the FCS."""
        if loads is not None:
            force, moment = loads(self.read())
            self.set_loads(force, moment)
        self._frozen_runs(1, fcs=False)

    def start(self, throttle: float, deflections: tuple[float, float, float],
              loads: LoadsCallback | None) -> HostState:  # fmt: skip
        """Start from the initial condition already set: the throttle, the surface commands
        (elevator, aileron, rudder; rad), ``run_ic``, engines at steady state, actuators
        settled 0.5 s, time 0, the loads of the state (None: the aircraft's own). With a
        callback, ``run_ic`` once more with those loads set: it seeds JSBSim's multistep
        integrator (translational AB2) with the accelerations of its own pass, made with
        the loads set before it (another flight's: a 5e-5 rad α step in the first step)."""
        self.set_throttle(throttle)
        self.set_surface_commands(*deflections)
        self.run_ic()
        self.start_engines()
        self.settle_actuators(0.5)
        self.fdm.set_sim_time(0.0)
        self.evaluate_frozen(loads)
        if loads is not None:
            self.run_ic()
            self.fdm.set_sim_time(0.0)
            self.evaluate_frozen(loads)
        return self.read()

    def settle_actuators(self, seconds: float = 0.5) -> None:
        """Step only the FCS (integration suspended) so the actuators reach their commands
        — bumpless start from a trim (JSBSim actuators start at zero)."""
        self._frozen_runs(int(seconds / self.dt), fcs=True)

    def step(self, loads: LoadsCallback | None) -> HostState:
        """Advance one time step (module docstring); returns the state at the new time.
        ``loads`` None (an aircraft with ``external_loads=False``): JSBSim's ``run()``
        alone — its own aerodynamics are evaluated in the same pass as the accelerations,
        so there is no lag to fix."""
        if loads is None:  # both checks before time moves
            if self.external_loads:
                raise HostError(f"{self.source}: flies on external loads: step needs a loads "
                                "callback")  # fmt: skip
            try:
                self._pass()
            except RuntimeError as exc:  # JSBSim's BaseError: e.g. a property read only now
                raise self._run_failed(exc) from None
            return self.read()
        if not self.external_loads:
            raise HostError(f"{self.source}: the aircraft computes its own aerodynamics "
                            "(external_loads=False): there are no loads to set")  # fmt: skip
        try:
            return self._step(loads)
        except RuntimeError as exc:  # JSBSim's BaseError: e.g. a property read only now
            raise self._run_failed(exc) from None

    def _run_failed(self, exc: RuntimeError) -> Exception:
        """The error to raise for JSBSim's ``exc`` out of a ``run()`` in flight: a
        HostError naming the model's file (and the property no JSBSim model defines, read
        only after the start, where the declaration at start-up did not find it), or
        ``exc`` itself if it is not JSBSim's."""
        import jsbsim  # noqa: PLC0415 (imported where a host is made, as in __init__)

        if not isinstance(exc, jsbsim.BaseError):
            return exc
        name = _undefined_property(exc)
        if name is None:
            return HostError(f"{self.source}: JSBSim's run failed at t = "
                             f"{self.fdm.get_sim_time():.2f} s: {str(exc).strip()}")  # fmt: skip
        return HostError(f"{self.source}: at t = {self.fdm.get_sim_time():.2f} s the model "
                         f"reads {name}, which no JSBSim model defines and it had not read "
                         "at the initial condition (e.g. a channel or a condition that "
                         "reaches it later): declare it, <property>NAME</property>, in a "
                         "copy of the model under [sixdof] jsbsim_root (docs/aircraft.md, "
                         "step 1)")  # fmt: skip

    def _step(self, loads: LoadsCallback) -> HostState:
        """:meth:`step` on external loads."""
        self._pass()
        state = self.read()
        force, moment = loads(state)
        self.set_loads(force, moment)
        if self.lag_fix:
            self._frozen_runs(1, fcs=False)
            # only the accelerations (and the forces behind them) change in the frozen pass
            g = self._getters
            state.accel_body = (g["udot"]() * FT, g["vdot"]() * FT, g["wdot"]() * FT)
            state.specific_force = self._specific_force(g["mass"]())
        return state


def apparent_gravity(host: JSBSimHost, altitude: float) -> float:
    """JSBSim's apparent gravity (m/s²) at ``altitude``: the magnitude of its gravitation
    (``accelerations/gravity-ft_sec2``, WGS84 with J2) less the centrifugal Ω²ρ of the
    Earth's rotation (ρ the distance from the axis). Exact on the equator, where the host's
    initial conditions are (no latitude is set): both act along the vertical there. At
    3000 m 9.8049 − 0.0339 = 9.7710 m/s² (G0 = 9.80665). Runs JSBSim's initial condition
    at that altitude: not for use during a flight."""
    host.set_initial(100.0, altitude)
    host.run_ic()
    f = host.fdm
    rho = math.hypot(f["position/ecef-x-ft"], f["position/ecef-y-ft"]) * FT
    return f["accelerations/gravity-ft_sec2"] * FT - EARTH_RATE**2 * rho
