"""Six-DOF aerodynamic loads of the (possibly damaged) airframe: the full vortex lattice with
rates and the actual surface deflections, plus a documented model of what the lattice misses.

The lattice gives the inviscid loads of wing, tail and fin (:class:`~testbed.vlm.VLMSystem`,
body axes about the reference point). Added here (all configurable, :class:`ProfileModel`):

* **profile drag of each lifting surface**: a section drag coefficient per surface times each
  *kept* panel's area — removed panels carry none — acting along the freestream at the
  panel centroid (so a lost tip also changes the yawing moment);
* **fuselage**: drag CD_f (on Sref) along the freestream through the reference point, a
  pitching moment Cm_f = Cm0_f + Cm_α,f α (the destabilising Munk moment), side force
  CY_β,f β and yawing moment Cn_β,f β (destabilising).

Defaults are 737-class handbook magnitudes (Roskam, *Airplane Design* VI; Raymer Ch. 12):
wing section cd 0.0065, tail and fin 0.008, CD_f 0.008, Cm_α,f 0.5 /rad, CY_β,f −0.25 /rad,
Cn_β,f −0.10 /rad.

Damage may be injected at once or ramped: during a ramp of length T the loads are blended
linearly between the undamaged and damaged configurations, w = (t − t_onset)/T.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from testbed.common.errors import InputError
from testbed.common.units import FT, LB
from testbed.damage.descriptions import ResolvedDamage
from testbed.damage.dvlm import damaged_basis
from testbed.vlm.system import CirculationBasis, VLMSystem

# Raymer, Aircraft Design: A Conceptual Approach, Table 15.2 (approximate empty-weight
# build-up): a transport's wing weighs about 10 lb per ft² of exposed planform — the
# default mass per area of a lost wing part (six-DOF mass loss)
WING_AREAL_MASS = 10.0 * LB / FT**2  # kg/m² (≈ 48.8)


@dataclass(frozen=True)
class ProfileModel:
    """What the lattice misses (module docstring); coefficients on Sref, cref, bref."""

    section_cd: dict[str, float] = field(
        default_factory=lambda: {"Wing": 0.0065, "Htail": 0.008, "Fin": 0.008}
    )
    fuselage_cd: float = 0.008
    fuselage_cm0: float = 0.0
    fuselage_cm_alpha: float = 0.5
    fuselage_cy_beta: float = -0.25
    fuselage_cn_beta: float = -0.10


@dataclass(frozen=True, slots=True)
class AirState:
    """The condition the airframe's loads depend on: airspeed (m/s), air density (kg/m³),
    α, β (rad), the body rates p, q, r relative to the airmass (rad/s, body axes) and the
    control deflections (rad, by control name) — one value passed to every loads function
    instead of their repeated parameter lists."""

    speed: float
    density: float
    alpha: float
    beta: float
    rates: tuple[float, float, float]
    deflections: Mapping[str, float]

    @classmethod
    def from_host(cls, s, deflections: Mapping[str, float] | None = None) -> AirState:
        """The condition of a host state (:class:`~testbed.flight.jsbsim_host.HostState`:
        its airmass-relative speed, α, β and rates, its density) with its surfaces'
        deflections, or ``deflections`` if given."""
        return cls(s.speed, s.density, s.alpha, s.beta, tuple(s.aero_rates),
                   s.surfaces if deflections is None else deflections)  # fmt: skip


@dataclass
class Loads:
    """Body-axis force (N) and moment (N·m, about the reference point) and the wind-axis
    L, D, S (N) of one evaluation."""

    force: np.ndarray
    moment: np.ndarray
    lift: float
    drag: float
    side: float


def wind_components(
    fx: float, fy: float, fz: float, alpha: float, beta: float
) -> tuple[float, float, float]:
    """Lift, drag and side force (N) of a body-axis force (N) at α, β (rad): the
    geometry-frame force (−fx, fy, −fz) on the lift, drag and side directions
    (:meth:`~testbed.vlm.VLMSystem.wind_axes`, docs/conventions.md)."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    cb, sb = math.cos(beta), math.sin(beta)
    return (
        fx * sa - fz * ca,
        -fx * ca * cb - fy * sb - fz * sa * cb,
        -fx * ca * sb + fy * cb - fz * sa * sb,
    )


class AirframeAero:
    """Loads of the airframe lattice for a keep-mask (damage), cached per configuration."""

    def __init__(self, system: VLMSystem, profile: ProfileModel | None = None, method="exact",
                 held: dict[str, float] | None = None):  # fmt: skip
        """``held``: controls of the lattice held at a fixed deflection (rad, by name; a
        deck control the JSBSim model has no surface for, docs/aircraft.md), filled in
        where the deflections given to :meth:`loads` do not name them."""
        self.system = system
        self.profile = profile or ProfileModel()
        self.method = method
        la = system.lattice
        cd = np.zeros(system.n)
        for name, value in self.profile.section_cd.items():
            if name in la.surface_names:
                cd[la.surface == la.surface_names.index(name)] = value
        self._cd_area = cd * la.area  # m², per panel
        self._arm = la.centroid - system.ref_point
        self._control_names = [c.name for c in la.controls]
        self.held = dict(held or {})
        unknown = [k for k in self.held if k not in self._control_names]
        if unknown:
            raise InputError(f"held controls {unknown}: not controls of the lattice "
                             f"{self._control_names}")  # fmt: skip
        self._configs: dict[bytes, tuple[CirculationBasis, float, np.ndarray]] = {}

    @property
    def lattice_controls(self) -> list[str]:
        """The lattice's control names, in the order of its control derivatives."""
        return list(self._control_names)

    def configuration(self, keep: np.ndarray) -> tuple[CirculationBasis, float, np.ndarray]:
        """(basis, profile-drag area Σ cd A (m²), Σ cd A · arm (m³)) of a keep-mask."""
        key = np.packbits(keep).tobytes()
        if key not in self._configs:
            basis = damaged_basis(self.system, keep, self.method)
            self._configs[key] = (basis, *self.profile_drag(keep))
        return self._configs[key]

    def profile_drag(self, keep: np.ndarray) -> tuple[float, np.ndarray]:
        """(profile-drag area Σ cd A (m²), Σ cd A · arm (m³)) of the kept panels."""
        w = np.where(keep, self._cd_area, 0.0)
        return float(w.sum()), w @ self._arm

    def loads(self, keep: np.ndarray, air: AirState) -> Loads:
        """Loads of the configuration ``keep`` at the condition ``air``."""
        return self._loads(keep, air, False)[0]

    def loads_and_rate_derivatives(
        self, keep: np.ndarray, air: AirState
    ) -> tuple[Loads, np.ndarray]:
        """:meth:`loads` and ∂[force; moment]/∂(p, q, r, δ_1, …, δ_K) (6, 3 + K) in N·s
        and N·m·s per rad/s, N and N·m per rad of each control (lattice order; body axes,
        moment about the reference point). Only the lattice depends on the rates and the
        deflections (the profile and fuselage terms do not), and its coefficients are
        quadratic in the unknowns z = e ⊗ U: with g = (Q + Qᵀ) z, ∂c/∂U_k = g·(e ⊗ 1_k)
        and ∂c/∂e_j = g·(1_j ⊗ U) (docs/sixdof-estimation.md)."""
        return self._loads(keep, air, True)

    def _loads(self, keep: np.ndarray, air: AirState, jacobian: bool):
        basis, cd_area, cd_moment = self.configuration(keep)
        e = self.control_vector(air.deflections)
        out, jac = self.kernel((basis.Q, cd_area, cd_moment), e, air, jacobian)
        lift, drag, side = wind_components(out[0], out[1], out[2], air.alpha, air.beta)
        return Loads(out[0:3], out[3:6], lift, drag, side), (jac if jacobian else None)

    def control_vector(self, deflections: dict[str, float]) -> np.ndarray:
        """e = [1, δ_1, …, δ_K] (rad, lattice order) from deflections by name and the held
        controls; InputError unless together they name exactly the lattice's controls."""
        names, held = self._control_names, self.held
        try:
            e = np.array([1.0] + [deflections[n] if n in deflections else held[n]
                                  for n in names])  # fmt: skip
        except KeyError:
            e = None
        if e is None or len(deflections.keys() | held.keys()) != len(names):
            raise InputError(f"surface deflections {sorted(deflections)} do not match the "
                             f"lattice's controls {names}")  # fmt: skip
        return e

    def kernel(self, config, e: np.ndarray, air: AirState, jacobian: bool):
        """[F; M] (6,) and (with ``jacobian``) their rate and deflection derivatives at the
        condition ``air`` (its deflections given as e = [1, δ…], :meth:`control_vector`)
        for a configuration given by its quadratic forms and profile-drag sums (Q, Σ cd A,
        Σ cd A · arm; the loads are linear in all three, so a blend of two configurations
        is the blend of their loads)."""
        q_forms, cd_area, cd_moment = config
        s, pm = self.system, self.profile
        p, q, r = air.rates
        return airframe_loads(
            q_forms, e, float(cd_area), cd_moment, float(air.speed), float(air.density),
            float(air.alpha), float(air.beta), float(p), float(q), float(r), s.sref, s.cref,
            s.bref, pm.fuselage_cd, pm.fuselage_cy_beta, pm.fuselage_cm0,
            pm.fuselage_cm_alpha, pm.fuselage_cn_beta, jacobian,
        )  # fmt: skip


@nb.njit(cache=True, error_model="numpy")
def airframe_loads(
    q_forms, e, cd_area, cd_moment, speed, density, alpha, beta, p, q, r, sref, cref, bref,
    fus_cd, fus_cy_beta, fus_cm0, fus_cm_alpha, fus_cn_beta, jacobian,
):  # fmt: skip
    """The airframe loads of :meth:`AirframeAero.loads` — [force; moment] (6,) in body axes
    about the reference point (N, N·m) — and, with ``jacobian``, their derivatives with
    respect to p, q, r and the K deflections (6, 3 + K) (:meth:`AirframeAero.
    loads_and_rate_derivatives`), compiled: the six-DOF truth and F3 evaluate it several
    times per step. q_forms: the configuration's quadratic forms (≥ 6, nz, nz), e = [1, δ…]
    (rad); unknowns z = e ⊗ U, U = (V∞, Ω/V) in the geometry frame (x aft, z up:
    Ω = (−p, q, −r))."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    cb, sb = math.cos(beta), math.sin(beta)
    u = np.array([ca * cb, -sb, sa * cb, -p / speed, q / speed, -r / speed])
    ne = e.size
    nz = 6 * ne
    z = np.empty(nz)
    for i in range(ne):
        for k in range(6):
            z[6 * i + k] = e[i] * u[k]
    c = np.empty(6)
    qz = np.empty((6, nz))
    for m in range(6):
        total = 0.0
        for i in range(nz):
            acc = 0.0
            for j in range(nz):
                acc += q_forms[m, i, j] * z[j]
            qz[m, i] = acc
            total += acc * z[i]
        c[m] = total
    sign = np.array([-1.0, 1.0, -1.0, -1.0, 1.0, -1.0])  # geometry -> body (BODY_SIGNS)
    for m in range(6):
        c[m] *= sign[m]
    qbar = 0.5 * density * speed * speed
    qs = qbar * sref
    # freestream direction, geometry frame; profile + fuselage drag along it, with the
    # profile drag's arms (Σ cd A (centroid − ref) × d); body = (−x, y, −z) of geometry
    d0, d1, d2 = ca * cb, -sb, sa * cb
    drag_extra = qbar * (cd_area + fus_cd * sref)
    m0, m1, m2 = cd_moment[0], cd_moment[1], cd_moment[2]
    ax, ay, az = m1 * d2 - m2 * d1, m2 * d0 - m0 * d2, m0 * d1 - m1 * d0
    out = np.empty(6)
    out[0] = qs * c[0] - drag_extra * d0
    out[1] = qs * c[1] + drag_extra * d1 + qs * fus_cy_beta * beta
    out[2] = qs * c[2] - drag_extra * d2
    out[3] = qs * bref * c[3] - qbar * ax
    out[4] = qs * cref * (c[4] + fus_cm0 + fus_cm_alpha * alpha) + qbar * ay
    out[5] = qs * bref * (c[5] + fus_cn_beta * beta) - qbar * az
    jac = np.zeros((6, 3 + ne - 1))
    if not jacobian:
        return out, jac
    # ∂c/∂z = (Q + Qᵀ) z = g; z's rate entries are U[3:6] of each control block, its
    # control-k block is δ_k U
    dim = np.array([qs, qs, qs, qs * bref, qs * cref, qs * bref])
    rate_sign = np.array([-1.0, 1.0, -1.0])
    for m in range(6):
        g = np.empty(nz)
        for i in range(nz):
            acc = qz[m, i]
            for j in range(nz):
                acc += q_forms[m, j, i] * z[j]
            g[i] = acc
        scale = sign[m] * dim[m]
        for k in range(3):
            acc = 0.0
            for i in range(ne):
                acc += g[6 * i + 3 + k] * e[i]
            jac[m, k] = scale * acc * rate_sign[k] / speed
        for i in range(1, ne):
            acc = 0.0
            for k in range(6):
                acc += g[6 * i + k] * u[k]
            jac[m, 3 + i - 1] = scale * acc
    return out, jac


class DamageSizeAirframe:
    """The airframe's loads at a continuous damage size θ along ``damage.ordering`` (F3's
    model, docs/sixdof-estimation.md): [force; moment] (6,) in body axes about the reference point
    interpolated linearly between the integer sizes ⌊θ⌋ and ⌊θ⌋ + 1 (the rule of
    :mod:`testbed.damage.descriptions`), with ∂/∂θ (the difference of the two, exact on
    each piece) and ∂/∂(p, q, r, δ…) with its own θ-derivative. The keep-masks' bases are
    solved on first use and cached by :class:`AirframeAero`."""

    def __init__(self, aero: AirframeAero, damage: ResolvedDamage, grouped: bool = True):
        self.aero = aero
        self.damage = damage
        self.grouped = grouped  # interpolate between whole groups (docs/damage.md)
        self._keep: dict[int, np.ndarray] = {}
        self._configs: dict[int, tuple[np.ndarray, float, np.ndarray]] = {}

    @property
    def theta_max(self) -> float:
        return float(self.damage.ordering.size)

    def keep(self, n: int) -> np.ndarray:
        """Mask of the panels kept at integer size n."""
        mask = self._keep.get(n)
        if mask is None:
            mask = np.ones(self.aero.system.n, dtype=bool)
            mask[self.damage.removed_at(n)] = False
            self._keep[n] = mask
        return mask

    def _config(self, n: int) -> tuple[np.ndarray, float, np.ndarray]:
        """(quadratic forms, Σ cd A, Σ cd A · arm) of integer size n."""
        c = self._configs.get(n)
        if c is None:
            basis, cd_area, cd_moment = self.aero.configuration(self.keep(n))
            c = self._configs[n] = (np.ascontiguousarray(basis.Q[0:6]), cd_area, cd_moment)
        return c

    def loads(
        self, theta: float, air: AirState, jacobian: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
        """([F; M] (6,), ∂[F; M]/∂θ (6,), J = ∂[F; M]/∂(p, q, r, δ…) (6, 3 + K) and
        ∂J/∂θ, or None for both without ``jacobian``; J as in
        :meth:`AirframeAero.loads_and_rate_derivatives`) at size θ and the condition
        ``air`` (N, N·m)."""
        n0, n1, w = self.damage.interpolation(theta, self.grouped)
        e = self.aero.control_vector(air.deflections)
        fa, ja = self.aero.kernel(self._config(n0), e, air, jacobian)
        fb, jb = self.aero.kernel(self._config(n1), e, air, jacobian)
        span = n1 - n0
        if not jacobian:
            return (1.0 - w) * fa + w * fb, (fb - fa) / span, None, None
        return (1.0 - w) * fa + w * fb, (fb - fa) / span, (1.0 - w) * ja + w * jb, (jb - ja) / span

    def loads_at(self, theta: float, air: AirState) -> tuple[np.ndarray, np.ndarray]:
        """([F; M] (6,), J (6, 3 + K)) at size θ with one evaluation: the loads are linear
        in the configuration's quadratic forms and profile sums, so the blend of the two
        neighbouring configurations gives :meth:`loads`' values exactly."""
        n0, n1, w = self.damage.interpolation(theta, self.grouped)
        e = self.aero.control_vector(air.deflections)
        if w == 0.0:
            return self.aero.kernel(self._config(n0), e, air, True)
        qa, ca, ma = self._config(n0)
        qb, cb, mb = self._config(n1)
        blend = ((1.0 - w) * qa + w * qb, (1.0 - w) * ca + w * cb, (1.0 - w) * ma + w * mb)
        return self.aero.kernel(blend, e, air, True)
