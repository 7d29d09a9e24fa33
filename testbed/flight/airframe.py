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
from dataclasses import dataclass, field

import numpy as np

from testbed.common.errors import InputError
from testbed.common.units import FT, LB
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


@dataclass
class Loads:
    """Body-axis force (N) and moment (N·m, about the reference point) and the wind-axis
    L, D, S (N) of one evaluation."""

    force: np.ndarray
    moment: np.ndarray
    lift: float
    drag: float
    side: float


class AirframeAero:
    """Loads of the airframe lattice for a keep-mask (damage), cached per configuration."""

    def __init__(self, system: VLMSystem, profile: ProfileModel | None = None, method="exact"):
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
        self._configs: dict[bytes, tuple[CirculationBasis, float, np.ndarray]] = {}

    def configuration(self, keep: np.ndarray) -> tuple[CirculationBasis, float, np.ndarray]:
        """(basis, profile-drag area Σ cd A (m²), Σ cd A · arm (m³)) of a keep-mask."""
        key = np.packbits(keep).tobytes()
        if key not in self._configs:
            basis = damaged_basis(self.system, keep, self.method)
            w = np.where(keep, self._cd_area, 0.0)
            self._configs[key] = (basis, float(w.sum()), w @ self._arm)
        return self._configs[key]

    def loads(
        self,
        keep: np.ndarray,
        speed: float,
        density: float,
        alpha: float,
        beta: float,
        rates: tuple[float, float, float],
        deflections: dict[str, float],
    ) -> Loads:
        """Loads at airspeed (m/s), density (kg/m³), α, β (rad), body rates p, q, r (rad/s)
        and control deflections (rad, by control name)."""
        s = self.system
        basis, cd_area, cd_moment = self.configuration(keep)
        p, q, r = rates
        ca, sa = math.cos(alpha), math.sin(alpha)
        cb, sb = math.cos(beta), math.sin(beta)
        # unknowns z = e ⊗ (V∞, Ω/V) in the geometry frame (x aft, z up: Ω = (−p, q, −r))
        names = self._control_names
        if len(deflections) != len(names) or not all(n in deflections for n in names):
            raise InputError(f"surface deflections {sorted(deflections)} do not match the "
                             f"lattice's controls {names}")  # fmt: skip
        z = s.unknowns_from(
            (ca * cb, -sb, sa * cb, -p / speed, q / speed, -r / speed),
            [1.0] + [deflections[n] for n in names],
        )
        cfx, cfy, cfz, cml, cmm, cmn = s.body_coefficients_z(basis, z).tolist()
        qbar = 0.5 * density * speed * speed
        qs = qbar * s.sref
        pm = self.profile
        # freestream direction, geometry frame; profile + fuselage drag along it, with the
        # profile drag's arms (Σ cd A (centroid − ref) × d); body = (−x, y, −z) of geometry
        d0, d1, d2 = ca * cb, -sb, sa * cb
        drag_extra = qbar * (cd_area + pm.fuselage_cd * s.sref)
        m0, m1, m2 = cd_moment.tolist()
        ax, ay, az = m1 * d2 - m2 * d1, m2 * d0 - m0 * d2, m0 * d1 - m1 * d0
        fx = qs * cfx - drag_extra * d0
        fy = qs * cfy + drag_extra * d1 + qs * pm.fuselage_cy_beta * beta
        fz = qs * cfz - drag_extra * d2
        mx = qs * s.bref * cml - qbar * ax
        my = qs * s.cref * (cmm + pm.fuselage_cm0 + pm.fuselage_cm_alpha * alpha) + qbar * ay
        mz = qs * s.bref * (cmn + pm.fuselage_cn_beta * beta) - qbar * az
        # wind-axis L, D, S: the geometry-frame force (−fx, fy, −fz) on the lift, drag and
        # side directions (VLMSystem.wind_axes)
        lift = fx * sa - fz * ca
        drag = -fx * ca * cb - fy * sb - fz * sa * cb
        side = -fx * ca * sb + fy * cb - fz * sa * sb
        return Loads(np.array([fx, fy, fz]), np.array([mx, my, mz]), lift, drag, side)
