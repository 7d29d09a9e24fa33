"""The JSBSim boundary: load the transport, read its state, set its aerodynamic loads, trim.

This is the one place where units change: JSBSim speaks feet, pounds-force, slugs; the rest
of the package SI. Properties are read and written through nodes cached once
(``FGPropertyManager.get_node(name, False)``), never by name in the loop — a misspelt name
fails at start-up instead of silently creating a property.

Each :meth:`JSBSimHost.step` is ``run()`` (integrate to x_k, evaluate the models), then the
loads are computed from x_k and set, then — with ``lag_fix`` — one more ``run()`` with the
integration suspended and the FCS disabled, so the accelerations at x_k use the fresh loads
instead of those of x_{k−1} (docs/jsbsim.md: the one-step lag).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from testbed.common.errors import InputError
from testbed.common.resources import aircraft_dir
from testbed.common.units import FT, IN, KNOT, LB, LBF, SLUG, SLUG_FT2, SLUG_FT3


class HostError(InputError):
    """The JSBSim side cannot be set up (missing or broken aircraft file, trim failure)."""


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
    "u": "velocities/u-fps",
    "v": "velocities/v-fps",
    "w": "velocities/w-fps",
    "udot": "accelerations/udot-ft_sec2",
    "vdot": "accelerations/vdot-ft_sec2",
    "wdot": "accelerations/wdot-ft_sec2",
    "pdot": "accelerations/pdot-rad_sec2",
    "qdot": "accelerations/qdot-rad_sec2",
    "rdot": "accelerations/rdot-rad_sec2",
    "gamma": "flight-path/gamma-rad",
    "chi": "flight-path/psi-gt-rad",
    "north": "position/from-start-neu-n-ft",
    "east": "position/from-start-neu-e-ft",
    "h": "position/h-sl-ft",
    "rho": "atmosphere/rho-slugs_ft3",
    "elevator": "fcs/elevator-pos-rad",
    "aileron": "fcs/aileron-pos-rad",
    "rudder": "fcs/rudder-pos-rad",
    "thrust0": "propulsion/engine[0]/thrust-lbs",
    "thrust1": "propulsion/engine[1]/thrust-lbs",
    "mass": "inertia/mass-slugs",
}
_WRITE = {
    "fx": "ext/aero/fx-lbs",
    "fy": "ext/aero/fy-lbs",
    "fz": "ext/aero/fz-lbs",
    "l": "ext/aero/l-ftlbs",
    "m": "ext/aero/m-ftlbs",
    "n": "ext/aero/n-ftlbs",
    "elevator_cmd": "fcs/elevator-cmd-rad",
    "aileron_cmd": "fcs/aileron-cmd-rad",
    "rudder_cmd": "fcs/rudder-cmd-rad",
    "throttle0": "fcs/throttle-cmd-norm[0]",
    "throttle1": "fcs/throttle-cmd-norm[1]",
    "fcs_enabled": "simulation/models/FGFCS/enabled",
}


Vector3 = tuple[float, float, float]


@dataclass
class HostState:
    """The six-DOF state at one instant, SI units and radians (body axes x fwd, z down)."""

    t: float
    speed: float
    alpha: float
    beta: float
    phi: float
    theta: float
    psi: float
    rates: Vector3  # p, q, r
    velocity_body: Vector3  # u, v, w
    accel_body: Vector3  # udot, vdot, wdot (body-frame derivative of the body velocity)
    gamma: float
    chi: float
    north: float
    east: float
    altitude: float
    density: float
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
        t = body_to_ned(self.phi, self.theta, self.psi)
        vn, ve, vd = (row[0] * u + row[1] * v + row[2] * w for row in t)
        an, ae, ad = (row[0] * a_body[0] + row[1] * a_body[1] + row[2] * a_body[2] for row in t)
        v2 = vn * vn + ve * ve + vd * vd
        vh2 = vn * vn + ve * ve
        vh = math.sqrt(vh2)
        vdot = (vn * an + ve * ae + vd * ad) / math.sqrt(v2)
        vh_dot = (vn * an + ve * ae) / vh
        gamma_dot = (-ad * vh + vd * vh_dot) / v2
        chi_dot = (vn * ae - ve * an) / vh2
        return vdot, gamma_dot, chi_dot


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


class JSBSimHost:
    """A JSBSim instance flying the repository's aircraft on externally set loads."""

    def __init__(
        self,
        aircraft: str = "transport",
        aircraft_root: Path | None = None,
        dt: float = 1.0 / 120.0,
        lag_fix: bool = True,
    ):
        os.environ.setdefault("JSBSIM_DEBUG", "0")  # quiet, before the first FGFDMExec
        import jsbsim

        root = Path(aircraft_root) if aircraft_root is not None else aircraft_dir()
        path = root / aircraft / f"{aircraft}.xml"
        if not path.is_file():
            raise HostError(f"JSBSim aircraft file not found: {path}")
        self.fdm = jsbsim.FGFDMExec(str(root))
        self.fdm.set_debug_level(0)
        self.fdm.set_aircraft_path(str(root))
        self.fdm.set_engine_path(os.path.join(jsbsim.get_default_root_dir(), "engine"))
        try:
            ok = self.fdm.load_model(aircraft)
        except Exception as exc:  # JSBSim raises its own types for XML errors
            raise HostError(f"JSBSim could not load {path}: {exc}") from None
        if not ok:
            raise HostError(f"JSBSim could not load {path} (see its messages above)")
        self.fdm.set_dt(dt)
        self.dt = dt
        self.lag_fix = lag_fix
        pm = self.fdm.get_property_manager()
        self._r = {}
        for k, name in {**_READ, **_WRITE}.items():
            node = pm.get_node(name, False)
            if node is None:
                raise HostError(f"{path}: property {name!r} missing (expected in the model)")
            self._r[k] = node
        self.path = path
        self._lost_nodes: list | None = None  # point mass 0, resolved on first use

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
                raise HostError(f"{self.path}: no <pointmass> in <mass_balance> to carry the "
                                "lost wing part's mass (mass_loss needs one; see "
                                "aircraft/transport)")  # fmt: skip
            w0 = nodes[0].get_double_value()
            if w0 != 0.0:
                raise HostError(f"{self.path}: point mass 0 weighs {w0:g} lbs; mass_loss needs "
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
        }

    # -- properties ------------------------------------------------------------------
    def get(self, key: str) -> float:
        return self._r[key].get_double_value()

    def set(self, key: str, value: float) -> None:
        self._r[key].set_double_value(float(value))

    def set_loads(self, force_body: np.ndarray, moment_body: np.ndarray) -> None:
        """Body-axis aerodynamic force (N) and moment (N·m about AERORP)."""
        r = self._r
        for k, v in zip(("fx", "fy", "fz"), force_body.tolist(), strict=True):
            r[k].set_double_value(v / LBF)
        for k, v in zip(("l", "m", "n"), moment_body.tolist(), strict=True):
            r[k].set_double_value(v / (LBF * FT))

    def set_surface_commands(self, elevator: float, aileron: float, rudder: float) -> None:
        self.set("elevator_cmd", elevator)
        self.set("aileron_cmd", aileron)
        self.set("rudder_cmd", rudder)

    def set_throttle(self, eta: float) -> None:
        self.set("throttle0", eta)
        self.set("throttle1", eta)

    def read(self) -> HostState:
        g = self.get
        return HostState(
            t=g("t"),
            speed=g("vt") * FT,
            alpha=g("alpha"),
            beta=g("beta"),
            phi=g("phi"),
            theta=g("theta"),
            psi=g("psi"),
            rates=(g("p"), g("q"), g("r")),
            velocity_body=(g("u") * FT, g("v") * FT, g("w") * FT),
            accel_body=(g("udot") * FT, g("vdot") * FT, g("wdot") * FT),
            gamma=g("gamma"),
            chi=g("chi"),
            north=g("north") * FT,
            east=g("east") * FT,
            altitude=g("h") * FT,
            density=g("rho") * SLUG_FT3,
            surfaces={"elevator": g("elevator"), "aileron": g("aileron"), "rudder": g("rudder")},
            thrust=(g("thrust0") + g("thrust1")) * LBF,
            mass=g("mass") * SLUG,
        )

    # -- initial conditions and stepping ----------------------------------------------
    def set_initial(self, speed: float, altitude: float, gamma: float = 0.0,
                    heading: float = 0.0, alpha: float = 0.0, phi: float = 0.0,
                    beta: float = 0.0) -> None:  # fmt: skip
        """Initial condition (SI, rad); applied by the next :meth:`run_ic`."""
        f = self.fdm
        f["ic/h-sl-ft"] = altitude / FT
        f["ic/vt-kts"] = speed / KNOT
        f["ic/gamma-deg"] = math.degrees(gamma)
        f["ic/psi-true-deg"] = math.degrees(heading)
        f["ic/alpha-deg"] = math.degrees(alpha)
        f["ic/beta-deg"] = math.degrees(beta)
        f["ic/phi-deg"] = math.degrees(phi)

    def run_ic(self) -> None:
        if not self.fdm.run_ic():
            raise HostError("JSBSim run_ic failed")

    def start_engines(self) -> None:
        self.fdm["propulsion/set-running"] = -1
        self.fdm["propulsion/fuel_freeze"] = 1  # constant mass, as the point-mass model
        self.fdm.suspend_integration()  # let the FCS pass the throttle command through,
        self.fdm.run()  # without moving the state
        self.fdm.resume_integration()
        self.fdm.get_propulsion().get_steady_state()

    def evaluate_frozen(self, loads: Callable[[HostState], tuple[np.ndarray, np.ndarray]]):
        """Set the loads of the current state and re-evaluate the accelerations without
        moving time or the FCS."""
        force, moment = loads(self.read())
        self.set_loads(force, moment)
        self.set("fcs_enabled", 0.0)
        self.fdm.suspend_integration()
        self.fdm.run()
        self.fdm.resume_integration()
        self.set("fcs_enabled", 1.0)

    def settle_actuators(self, seconds: float = 0.5) -> None:
        """Step only the FCS (integration suspended) so the actuators reach their commands
        — bumpless start from a trim (JSBSim actuators start at zero)."""
        self.fdm.suspend_integration()
        for _ in range(int(seconds / self.dt)):
            self.fdm.run()
        self.fdm.resume_integration()

    def step(self, loads: Callable[[HostState], tuple[np.ndarray, np.ndarray]]) -> HostState:
        """Advance one time step (module docstring); returns the state at the new time."""
        self.fdm.run()
        state = self.read()
        force, moment = loads(state)
        self.set_loads(force, moment)
        if self.lag_fix:
            self.set("fcs_enabled", 0.0)
            self.fdm.suspend_integration()
            self.fdm.run()
            self.fdm.resume_integration()
            self.set("fcs_enabled", 1.0)
            # only the accelerations change in the frozen pass
            g = self.get
            state.accel_body = (g("udot") * FT, g("vdot") * FT, g("wdot") * FT)
        return state
