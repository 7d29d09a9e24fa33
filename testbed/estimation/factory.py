"""Filter construction: what one estimator of a run is (:class:`FilterSpec`), each
formulation's default tuning (:data:`DEFAULT_SETTINGS`, the ones runs use), what the
filters know of the aircraft (:class:`FilterModel`) and the one factory
(:func:`build_filter`) — docs/estimators.md.

Formulations (paper Sec. IV; :mod:`testbed.estimation.filters`):

* ``F1-heavy`` (Eq. 22) — δΓ on the damage's neighbourhood panels added to the undamaged
  circulation with the known damaged panels zeroed;
* ``F1-light`` (Eq. 23) — δΓ added to the DVLM (or exact) damaged solution;
* ``F2`` (Eq. 24) — the continuous damage size θ along the growth ordering;
* ``F3`` — F2's θ with the whole airframe's forces and moments, observed through the
  six-DOF sensors (:mod:`testbed.estimation.sixdof_filter`; six-DOF truth only).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from testbed.damage.descriptions import ResolvedDamage
from testbed.damage.dvlm import MethodOptions, damaged_basis
from testbed.damage.neighbourhood import neighbourhood
from testbed.estimation.filters import (
    CirculationParameters,
    DamageEKF,
    DamageSizeParameters,
    FilterSettings,
)
from testbed.estimation.identifier import IdentifierSettings
from testbed.estimation.plugins import PluginClass
from testbed.estimation.prior import PriorSpec
from testbed.estimation.sixdof_filter import SixDofDamageEKF, SixDofFilterSettings
from testbed.estimation.sixdof_sensors import SixDofSensorConfig
from testbed.flight.airframe import AirframeAero, DamageSizeAirframe
from testbed.flight.loads import CirculationAero, DamageSizeAero
from testbed.flight.pointmass import N_STATE, Airframe
from testbed.flight.rigid_body import RigidBody
from testbed.vlm.system import VLMSystem

FORMULATIONS = ("F1-heavy", "F1-light", "F2", "F3", "F4")
POINT_MASS_FORMULATIONS = ("F1-heavy", "F1-light", "F2")
SIXDOF_FORMULATIONS = ("F3", "F4")
SIZE_FORMULATIONS = ("F2", "F3")  # those that estimate a damage size θ
IDENTIFIER_FORMULATIONS = ("F4",)  # those that need no damage location
FILTER_METHODS = ("dvlm", "exact")  # the aero method inside a filter (dvlm.METHODS but "full")

_BASE = FilterSettings()
# Per-formulation defaults (docs/estimators.md, "Tuning"): F1's δΓ random walk with a small
# leakage (the paper's q = 1); F2's size changes slowly, so q is small and no leakage. Euler
# sub-steps per measurement interval: enough that the propagation error stays below the
# noise in the paper's dive (F2 is cheap per step; F1 costs an O(N k) gradient). F2's prior
# σ is its parameter model's (half the growth ordering: uninformative over the sizes).
DEFAULT_SETTINGS: dict[str, FilterSettings | SixDofFilterSettings | IdentifierSettings] = {
    "F1-heavy": replace(_BASE, q_param=1.0, leakage=0.05, substeps=4, sigma0_param=10.0),
    "F1-light": replace(_BASE, q_param=1.0, leakage=0.05, substeps=4, sigma0_param=10.0),
    "F2": replace(_BASE, q_param=0.02, leakage=0.0, substeps=8, sigma0_param=None),
    "F3": SixDofFilterSettings(),  # docs/sixdof-estimation.md, "Tuning"
    "F4": IdentifierSettings(),  # docs/identification.md
}


# The aircraft F3's absolute noise defaults were tuned on (docs/sixdof-estimation.md,
# "Scaled to the aircraft"): the built-in transport's mass (kg) and its deck's reference
# span (m). On it the scale is exactly 1: its settings are the defaults, bit for bit.
REFERENCE_MASS_KG = 45941.0
REFERENCE_SPAN_M = 28.88
# F3's settings in N or N·m, by field: the scale (force or moment) and its power — 1 for a
# standard deviation, 2 for a spectral density (a variance per second)
SCALED_SETTINGS = {
    "q_bias_force": ("force", 2),
    "sigma0_bias_force": ("force", 1),
    "sigma_force_model": ("force", 1),
    "q_bias_moment": ("moment", 2),
    "sigma0_bias_moment": ("moment", 1),
}


def aircraft_scales(mass_kg: float, span_m: float) -> dict[str, float]:
    """The force and moment scales of an aircraft against the transport F3 was tuned on:
    k_F = m / m_ref (forces go with the weight), k_M = k_F b / b_ref (moments with the
    weight times the span); ``mass_kg`` its mass, ``span_m`` its lattice's reference span
    in the model's frame. Both exactly 1 on the transport."""
    if not (mass_kg > 0.0 and span_m > 0.0):
        raise ValueError(f"aircraft scales: mass {mass_kg} kg, span {span_m} m: expected > 0")
    k_force = mass_kg / REFERENCE_MASS_KG
    return {"force": k_force, "moment": k_force * (span_m / REFERENCE_SPAN_M)}


def scaled_sixdof_settings(
    settings: SixDofFilterSettings, mass_kg: float, span_m: float
) -> SixDofFilterSettings:
    """``settings`` with the absolute force and moment fields (:data:`SCALED_SETTINGS`)
    scaled from the transport to an aircraft of mass ``mass_kg`` (kg) and reference span
    ``span_m`` (m) by :func:`aircraft_scales` — what a scenario's F3 takes where its
    ``[[filter]]`` does not give a value (docs/sixdof-estimation.md). Every other field
    is dimensionless, in panels, rad/s or seconds, or already the aircraft's own."""
    k = aircraft_scales(mass_kg, span_m)
    return replace(settings, **{name: getattr(settings, name) * k[kind] ** power
                                for name, (kind, power) in SCALED_SETTINGS.items()})  # fmt: skip


@dataclass(frozen=True)
class FilterSpec:
    """One estimator of a run: its label, formulation (:data:`FORMULATIONS`), the aero method
    inside it (``dvlm`` as in the paper, or ``exact``), the DVLM neighbourhood rings and
    smoothing sweeps, the tuning and, for F2, the initial size θ₀ (panels)."""

    label: str
    formulation: str
    method: str = "dvlm"
    rings: int = 1
    sweeps: int = 0
    settings: FilterSettings | SixDofFilterSettings | IdentifierSettings | None = None
    theta0: float = 0.0
    prior: PriorSpec | None = None  # what this filter is told (None: the scenario's [prior])
    # an estimator from outside the package (docs/estimator-interface.md): its class; then
    # ``settings`` is its own settings dataclass (or None)
    plugin: PluginClass | None = None

    def __post_init__(self) -> None:
        if self.plugin is not None:
            return  # its settings were checked against its own schema when read
        if self.formulation not in FORMULATIONS:
            raise ValueError(f"formulation {self.formulation!r}: expected one of "
                             f"{', '.join(FORMULATIONS)}")  # fmt: skip
        if self.settings is None:
            object.__setattr__(self, "settings", DEFAULT_SETTINGS[self.formulation])
        if self.method not in FILTER_METHODS:
            raise ValueError(f"method {self.method!r}: expected one of {FILTER_METHODS}")
        if self.rings < 1 or self.sweeps < 0:
            raise ValueError(f"rings = {self.rings} (>= 1), sweeps = {self.sweeps} (>= 0)")
        if not self.theta0 >= 0.0:
            raise ValueError(f"theta0 = {self.theta0}: expected a damage size >= 0 panels")
        if self.formulation not in ("F2", "F3") and self.theta0 != 0.0:
            raise ValueError("theta0 applies to F2 and F3 only")
        kind = type(DEFAULT_SETTINGS[self.formulation])
        if not isinstance(self.settings, kind):
            raise ValueError(f"{self.formulation}: settings of the wrong kind (it takes "
                             f"{kind.__name__})")  # fmt: skip

    @property
    def stream(self) -> str:
        """The measurement stream the formulation subscribes to
        (:data:`~testbed.estimation.interface.STREAMS`)."""
        if self.plugin is not None:
            return self.plugin.stream
        return "sixdof" if self.formulation in SIXDOF_FORMULATIONS else "pointmass"

    @property
    def needs_location(self) -> bool:
        """Whether the formulation must be told where the damage is (all but an
        identifier; a plugin says so itself)."""
        if self.plugin is not None:
            return bool(self.plugin.cls.needs_location)
        return self.formulation not in IDENTIFIER_FORMULATIONS

    @property
    def sized(self) -> bool:
        """Whether the formulation estimates a damage size θ (panels along the ordering)."""
        if self.plugin is not None:
            return bool(self.plugin.cls.sized)
        return self.formulation in SIZE_FORMULATIONS

    @property
    def identifies(self) -> bool:
        """Whether it offers the live envelope an identified configuration to fly (F4's
        ``configuration()``; a plugin does not: that is no part of its interface)."""
        return self.plugin is None and self.formulation in IDENTIFIER_FORMULATIONS

    @property
    def grouped(self) -> bool:
        """Whether its θ's loads are interpolated between whole groups (docs/damage.md)."""
        return bool(getattr(self.settings, "grouped", False))

    @classmethod
    def default(
        cls,
        formulation: str,
        label: str | None = None,
        *,
        method: str = "dvlm",
        rings: int = 1,
        sweeps: int = 0,
        theta0: float = 0.0,
        **settings: object,
    ) -> FilterSpec:
        """A spec with the formulation's default tuning, any :class:`FilterSettings` field
        overridden by keyword (e.g. ``FilterSpec.default("F2", method="exact",
        q_param=0.05)``)."""
        if formulation not in DEFAULT_SETTINGS:
            raise ValueError(f"formulation {formulation!r}: expected one of "
                             f"{', '.join(FORMULATIONS)}")  # fmt: skip
        tuned = replace(DEFAULT_SETTINGS[formulation], **settings)
        return cls(label or formulation, formulation, method, rings, sweeps, tuned, theta0)


@dataclass(frozen=True)
class FilterModel:
    """What the filters know of the aircraft: the lattice of their model, the damage's
    location (resolved on that lattice), the mass and thrust of the point-mass model, the
    surface deflections held in the lattice (deg) and the parasite-drag coefficient CD0."""

    system: VLMSystem
    damage: ResolvedDamage | None  # None: the filters are told no location
    airframe: Airframe
    controls: dict[str, float] = field(default_factory=dict)
    cd0: float = 0.0

    @property
    def keep(self) -> np.ndarray:
        """Mask of the panels the true damage keeps."""
        return self.system.keep_mask(self.damage.removed)


def build_filter(
    spec: FilterSpec, model: FilterModel, z0: np.ndarray, R: np.ndarray
) -> tuple[DamageEKF, dict]:
    """One estimator from its spec, initialised from the first measurement ``z0`` (Eq. 5,
    whose first six entries are the motion state) with measurement noise covariance ``R``.
    Returns the filter and what the summary reports of its set-up."""
    system, keep = model.system, model.keep
    info: dict = {"formulation": spec.formulation, "method": spec.method,
                  "rings": spec.rings, "sweeps": spec.sweeps}  # fmt: skip
    if spec.formulation == "F2":
        options = MethodOptions(spec.method, spec.rings, spec.sweeps)
        aero = DamageSizeAero(system, model.damage, options, model.cd0, dict(model.controls))
        params = DamageSizeParameters(aero)
        theta0 = np.array([spec.theta0])
        info["theta_true"] = model.damage.size
        info["ordering_length"] = int(model.damage.ordering.size)
    else:
        panels = np.flatnonzero(neighbourhood(system.lattice, ~keep, spec.rings))
        if spec.formulation == "F1-heavy":
            g = system.solve_full().G * keep[:, None]  # Γ_u with the damaged panels zeroed
            ref = system.basis_from_G(keep, g, "undamaged")
        else:
            ref = damaged_basis(system, keep, spec.method, spec.rings, spec.sweeps)
        aero = CirculationAero(system, ref, panels, model.cd0, dict(model.controls))
        params = CirculationParameters(aero)
        theta0 = np.zeros(panels.size)
        info["panels"] = [int(i) + 1 for i in panels]
    ekf = DamageEKF(spec.label, params, model.airframe, z0[:N_STATE], theta0, R, spec.settings)
    return ekf, info


@dataclass(frozen=True)
class SixDofFilterModel:
    """What F3 knows of the aircraft: the airframe loads of its lattice (coarser than the
    truth's), the damage's location resolved on that lattice, the rigid body (mass,
    inertia, CG from the load sheet: the undamaged aircraft's), the sensors' noise and the
    turbulence it is told it flies in: the RMS of the rotary gusts (rad/s, p, q, r) and
    their correlation time (s)."""

    aero: AirframeAero
    damage: ResolvedDamage | None  # None: F3 is told no location
    body: RigidBody
    sensors: SixDofSensorConfig
    rotary_gust_sigma: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_time_s: float = 0.0


def build_sixdof_filter(
    spec: FilterSpec, model: SixDofFilterModel, z0: np.ndarray
) -> tuple[SixDofDamageEKF, dict]:
    """An F3 filter from its spec, initialised from the first six-DOF sample ``z0``."""
    if spec.formulation != "F3":
        raise ValueError(f"{spec.formulation}: not a six-DOF formulation (F3)")
    aero = DamageSizeAirframe(model.aero, model.damage, spec.settings.grouped)
    ekf = SixDofDamageEKF(spec.label, aero, model.body, model.sensors, z0, spec.settings,
                          spec.theta0, model.rotary_gust_sigma, model.gust_time_s)  # fmt: skip
    info = {"formulation": "F3", "method": model.aero.method, "theta_true": model.damage.size,
            "ordering_length": int(model.damage.ordering.size),
            "n_panels": int(model.aero.system.n),
            "groups": None if model.damage.groups is None else model.damage.groups.tolist(),
            "grouped": spec.settings.grouped}  # fmt: skip
    return ekf, info
