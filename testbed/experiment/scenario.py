"""Scenarios: what one run simulates — aircraft, initial condition, damage, inputs, sensors
and estimators — read from TOML files, with the paper's cases built in.

Built-in scenarios (``testbed run NAME``), files in ``testbed/experiment/scenarios/``:

* ``paper-tip``, ``paper-hole`` — the paper's Sec. V cases verbatim: 200-panel wing, damage
  at t = 0, mass 45,941 kg, thrust 5791 N, α = 6°, V₀ = 130 kt, h₀ = 3000 m, no parasite
  drag. As docs/decisions.md notes, these do not balance: at 130 kt and 3000 m the wing at 6° makes
  about a quarter of the weight in lift, so the aircraft dives (kept as a record of the
  paper's numbers);
* ``flyable-tip``, ``flyable-hole`` — the same damage and estimators from a condition that
  flies: the initial speed is *trimmed* so that α = 6° holds the weight of the undamaged
  aircraft (≈ 139 m/s, 270 kt at 3000 m), two CFM56-class engines (T_max = 242 kN) at the
  throttle that balances drag, parasite drag CD0 = 0.02.

File format: docs/file-formats.md ("Scenario files"); every key is checked, with the file and line
in the error, before anything runs.
"""

from __future__ import annotations

import copy
import math
import re
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from testbed.common.errors import InputError, InputWarning, reissue_warnings
from testbed.common.limits import ENV, MAX_SEED, Limits
from testbed.common.resources import geometry_path, scenario_dir
from testbed.common.textfile import NOT_REGULAR, is_special
from testbed.common.tomlsource import TomlSource, line_at, set_dotted
from testbed.common.units import FT, IN, KNOT
from testbed.damage.descriptions import Clusters, ControlLoss, Damage, damage_from_table
from testbed.estimation.factory import (
    DEFAULT_SETTINGS,
    FILTER_METHODS,
    FORMULATIONS,
    SIXDOF_FORMULATIONS,
    FilterSpec,
    scaled_sixdof_settings,
)
from testbed.estimation.identifier import PRIOR_SHARES
from testbed.estimation.plugins import PluginError, build_settings
from testbed.estimation.plugins import resolve as resolve_plugin
from testbed.estimation.prior import PRIOR_MODES, PriorSpec
from testbed.estimation.sensors import SensorConfig
from testbed.estimation.sixdof_filter import SixDofFilterSettings
from testbed.estimation.sixdof_sensors import (
    CHANNEL_UNITS,
    CHANNELS,
    FILE_UNITS,
    MAX_LAG_S,
    MAX_SCALE,
    SixDofSensorConfig,
)
from testbed.experiment.names import safe_label
from testbed.flight.airframe import WING_AREAL_MASS, ProfileModel
from testbed.flight.atmosphere import H_MAX, H_MIN
from testbed.flight.envelope import SPEED_RANGE as ENVELOPE_SPEEDS
from testbed.flight.fcs import ControlBinding, bind_controls
from testbed.flight.inner_loop import MAX_BANDWIDTH, Bandwidths
from testbed.flight.inputs import (
    DESIGN_AMPLITUDES_DEG,
    AddedComponents,
    Channel,
    InputSchedule,
    Sinusoid,
    Step,
    information_enhancing,
)
from testbed.flight.jsbsim_host import ModelRef
from testbed.flight.jsbsim_model import ModelSource, check_metrics, find_model, read_model
from testbed.flight.pointmass import phugoid_period
from testbed.flight.turbulence import TURBULENCE_LEVELS
from testbed.vlm.avl import check_missing_airfoils
from testbed.vlm.geometry import place_geometry, refine_geometry
from testbed.vlm.lattice import panel_count, solver_bytes
from testbed.vlm.readers import load_geometry

MAX_RATE_HZ = 10_000.0  # truth rates (and 1/dt) above this are a typo, not a model
ALTITUDE_MARGIN = 100.0  # m inside the ISA range: a start at its edge would leave at once
MIN_SIXDOF_ALTITUDE = 100.0  # m: JSBSim's terrain is at 0 m and the gear hangs below the CG
MIN_TRUTH_RATE_HZ = 10.0  # RK4 on the path dynamics is converged well above this
SPEED_RANGE = (10.0, 400.0)  # m/s: the incompressible lattice's range (Mach < ~1.2 at sea level)
MAX_RINGS, MAX_SWEEPS, MAX_SUBSTEPS = 100, 1000, 1000
# angle limits of the scheduled inputs, deg: beyond them the attached-flow lattice and the
# point-mass model's inner-loop assumption mean nothing
INPUT_LIMITS_DEG = {"alpha": 30.0, "beta": 30.0, "phi": 80.0}
NAME_PATTERN = re.compile(r"[A-Za-z0-9_\-][A-Za-z0-9_.\-]*")  # scenario names (run folders)
LENGTH_UNITS = {"m": 1.0, "ft": FT, "in": IN}  # [aircraft] length_unit: the deck's unit
MAX_ORIGIN_M = 1e4  # |geometry_origin_m| components: beyond, no aircraft
IDENTITY_PLACEMENT = (1.0, (0.0, 0.0, 0.0))
# the placed deck's reference point within this fraction of the model's span of its AERORP
MAX_REFERENCE_OFFSET = 0.25


@dataclass(frozen=True)
class SixDofSpec:
    """Six-DOF truth settings: the JSBSim model (in aircraft/), its time step, the one-step
    lag fix, the damage ramp, and whether the filters see the measured (default) or the
    commanded α, β, φ, the optional mass loss of the removed part (``mass_loss``, at
    ``wing_areal_mass_kgpm2``, default Raymer's 10 lb/ft²), and the envelope the lattice
    and the inner loop are meant for: beyond it the run stops as ``lost_control``
    (docs/jsbsim.md, "Validity")."""

    aircraft: str = "transport"
    jsbsim_root: Path | None = None  # a user's JSBSim root, searched first (find_model)
    controls: tuple[ControlBinding, ...] | None = None  # None: the built-in aircraft's FCS
    dt: float = 1.0 / 120.0
    lag_fix: bool = True
    ramp: float = 0.0
    filter_inputs: str = "measured"
    filter_controls: str = "measured"  # surface deflections in the filters' lattice (or "trim")
    areal_mass: float = 0.0  # kg/m² of the removed planform that leaves with it (0: none)
    bank_limit: float = math.radians(60.0)  # |φ|, rad
    alpha_limits: tuple[float, float] = (math.radians(-5.0), math.radians(20.0))  # rad
    beta_limit: float = math.radians(15.0)  # |β|, rad
    rate_limit: float = math.radians(40.0)  # |p|, |q|, |r|, rad/s
    turbulence: str = "none"  # testbed.flight.turbulence.TURBULENCE_LEVELS
    truth_refine: tuple[int, int] = (2, 2)  # the truth lattice: (spanwise, chordwise) factors
    bandwidths: Bandwidths | None = None  # the inner loop's set by hand (None: the rule's)
    # the model's properties only its host program sets (JSBSimHost.host_properties)
    host_properties: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and 1.0 / MAX_RATE_HZ <= self.dt <= 0.1):
            raise InputError(f"[sixdof] dt = {self.dt} s: expected {1 / MAX_RATE_HZ:g}..0.1 s")
        if self.turbulence not in TURBULENCE_LEVELS:
            raise InputError(f"[sixdof] turbulence {self.turbulence!r}: expected one of "
                             f"{', '.join(TURBULENCE_LEVELS)}")  # fmt: skip
        if not all(isinstance(k, int) and 1 <= k <= MAX_REFINE for k in self.truth_refine):
            raise InputError(f"[sixdof] truth_refine {self.truth_refine}: expected two whole "
                             f"numbers 1..{MAX_REFINE}")  # fmt: skip

    @property
    def held(self) -> dict[str, float]:
        """The deck controls held at a fixed deflection (rad), by name."""
        return {c.control: c.held for c in self.controls or () if c.held is not None}

    @property
    def model(self) -> ModelRef:
        """The JSBSim model and its control bindings (what a host is opened with)."""
        return ModelRef(self.aircraft, self.jsbsim_root, self.controls, self.host_properties)


@dataclass(frozen=True)
class EnvelopeSpec:
    """The live envelope of a six-DOF run (docs/envelope.md, "Live"): on or off, how often
    it refreshes (s of simulated time) and the stall model's section c_l,max per surface
    (None: :class:`~testbed.flight.trim_model.StallModel`'s defaults)."""

    live: bool = True
    every: float = 2.0
    cl_max: dict[str, float] | None = None
    stall_chord: str = "full"  # the strip c_l on the whole ("full") or the kept chord
    speeds: tuple[float, float] = (50.0, 235.0)  # m/s TAS: the trim maps' and live range


@dataclass(frozen=True)
class Scenario:
    """Everything one run needs (SI units, radians)."""

    name: str
    description: str
    geometry: Path
    mass: float
    thrust_max: float
    parasite_cd: float
    altitude: float
    speed: float | None  # None: trim the speed for level flight at the base α
    gamma: float
    heading: float
    throttle: float | None  # None: the throttle that balances drag at the start
    damage: Damage | None
    damage_onset: float
    inputs: InputSchedule | None  # None: information_enhancing() once the speed is known
    alpha0: float
    duration: float | None  # None: one phugoid period
    truth_rate_hz: float
    sensors: SensorConfig
    filters: tuple[FilterSpec, ...]
    seed: int = 1
    source: str | None = None
    damage_line: int | None = None
    sixdof: SixDofSpec | None = None  # None: point-mass truth
    sixdof_sensors: SixDofSensorConfig | None = None  # six-DOF truth only
    held_controls: dict[str, float] = field(default_factory=dict)  # deg, point-mass lattice
    envelope: EnvelopeSpec = field(default_factory=EnvelopeSpec)
    prior: PriorSpec = field(default_factory=PriorSpec)  # what the estimators are told
    # the deck placed (docs/aircraft.md): (scale to metres, origin in the model's frame, m)
    placement: tuple[float, tuple[float, float, float]] = IDENTITY_PLACEMENT
    # [aircraft] missing_airfoils: an AFILE naming a file that is not there — "error", or
    # AVL's "zero-camber" section (testbed.vlm.avl, docs/aircraft.md)
    missing_airfoils: str = "error"
    profile: ProfileModel = field(default_factory=ProfileModel)  # [aircraft.profile]
    # [inputs] added: components on top of the information-enhancing design (None: none)
    inputs_added: AddedComponents | None = None
    # the file's key → line map (TomlSource.lines): errors found once the lattice is known
    # (a [[damage]] cluster, a prior's damage, a plugin's construction) name their line
    lines: Mapping[tuple[str | int, ...], int] = field(default_factory=dict, compare=False,
                                                       repr=False)  # fmt: skip

    def with_seed(self, seed: int) -> Scenario:
        return replace(self, seed=seed)

    def line_of(self, *path: str | int) -> int | None:
        """The file's line of the key at ``path`` (or of its enclosing table; None without
        a file)."""
        return line_at(self.lines, path)


def builtin_scenarios() -> list[str]:
    """The built-in scenarios' names (``testbed run NAME``)."""
    return sorted(p.stem for p in scenario_dir().glob("*.toml"))


def scenario_path(name_or_path: str | Path) -> Path:
    """The file of a built-in scenario name or of a scenario path (InputError if neither)."""
    p = Path(name_or_path)
    builtin = scenario_dir() / f"{p.name}.toml"
    if p.suffix == "" and builtin.is_file():
        p = builtin
    if p.is_dir():
        raise InputError(f"scenario {str(name_or_path)!r}: is a folder, expected a scenario "
                         ".toml file or a built-in name")  # fmt: skip
    if is_special(p):
        raise InputError(f"scenario {str(name_or_path)!r}: {NOT_REGULAR}, expected a "
                         "scenario .toml file")  # fmt: skip
    if not p.is_file():
        raise InputError(
            f"scenario {str(name_or_path)!r}: no such file and not a built-in "
            f"(built-ins: {', '.join(builtin_scenarios())})"
        )
    return p


def load_scenario(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """A built-in scenario by name (:func:`builtin_scenarios`), or a scenario file, with
    optional dotted-key ``overrides`` (:func:`read_scenario`)."""
    return read_scenario(scenario_path(name_or_path), overrides)


_TOP = {"name", "description", "seed", "aircraft", "initial", "damage", "inputs",
        "simulation", "sensors", "filter", "sixdof", "sixdof_sensors", "envelope",
        "prior"}  # fmt: skip
_PRIOR = {"mode", "station_sigma_m", "chord_sigma_xc", "kind_error", "damage"}
_ENVELOPE = {"live", "every_s", "cl_max", "stall_chord", "speeds_mps"}
_SIXDOF = {"aircraft", "jsbsim_root", "controls", "dt_s", "lag_fix", "ramp_s",
           "filter_inputs", "filter_controls", "mass_loss", "wing_areal_mass_kgpm2",
           "bank_limit_deg", "alpha_limits_deg", "beta_limit_deg", "rate_limit_dps",
           "turbulence", "truth_refine", "bandwidths_radps"}  # fmt: skip
MAX_REFINE = 8
# a six-DOF sensor channel's error model, in the file's units (ChannelErrors.check)
_CHANNEL_RANGES = {"scale": (-MAX_SCALE, MAX_SCALE), "lag_s": (0.0, MAX_LAG_S)}
# the largest |sigma|, |bias|, quantum a channel of each SI unit may have (in SI): beyond
# these a sensor measures nothing (and the barometric altitude would leave the atmosphere)
_CHANNEL_LIMITS = {"rad": math.radians(10.0), "radps": math.radians(30.0), "mps2": 10.0,
                   "mps": 20.0, "m": 1000.0, "N": 1e5}  # fmt: skip
_AIRCRAFT = {"geometry", "mass_kg", "thrust_max_N", "parasite_cd", "metrics_mismatch",
             "length_unit", "geometry_origin_m", "profile", "missing_airfoils"}  # fmt: skip
# [aircraft.profile]: ProfileModel's fields (the six-DOF airframe's non-lattice terms)
_PROFILE_RANGES = {"fuselage_cd": (0.0, 1.0), "fuselage_cm0": (-1.0, 1.0),
                   "fuselage_cm_alpha": (-10.0, 10.0), "fuselage_cy_beta": (-10.0, 10.0),
                   "fuselage_cn_beta": (-10.0, 10.0)}  # fmt: skip
_INITIAL = {"altitude_m", "speed_mps", "speed_kt", "trim_speed", "gamma_deg", "heading_deg",
            "throttle"}  # fmt: skip
_INPUTS = {"design", "alpha", "beta", "phi", "eta", "added"}
_ADDED = {"alpha", "beta", "phi"}
# a channel's, a sinusoid's and a step's keys; an angle's values in degrees (``_deg``)
_CHANNEL = {"base", "sinusoids", "steps"}
_SINE = {"amplitude", "period_s", "phase_deg", "start_s"}
_STEP = {"time_s", "size"}
_VALUES = ("base", "amplitude", "size")  # those an angle channel gives in degrees
_SIM = {"duration_s", "truth_rate_hz"}
_SENS = {"rate_hz", "sigma"}
_FILTER = {"label", "formulation", "method", "rings", "sweeps", "q_param", "leakage",
           "sigma0_param", "theta0", "substeps", "nis_limit", "prior"}  # fmt: skip
# F3's keys: its tuning (SixDofFilterSettings) by field name, with these ranges
_F3_RANGES = {
    "q_rate": (0.0, 1e3), "q_param": (0.0, 1e6), "q_bias_force": (0.0, 1e12),
    "q_bias_moment": (0.0, 1e14), "leakage": (0.0, 1e3), "sigma0_rate": (1e-9, 10.0),
    "sigma0_param": (1e-9, 1e6), "sigma0_bias_force": (1e-9, 1e9),
    "sigma0_bias_moment": (1e-9, 1e10), "sigma_force_model": (0.0, 1e9),
    "q_effectiveness": (0.0, 1e3), "sigma0_effectiveness": (1e-9, 10.0),
    "detect_tau_s": (1e-3, 1e3), "baseline_tau_s": (1e-3, 1e6), "detect_ratio": (1.0, 1e6),
    "sigma_reset": (1e-9, 1e6),
    "holdoff_s": (0.0, 1e6), "gust_scale": (0.0, 100.0), "gust_white": (0.0, 1.0),
    "nis_limit": (1e-3, 1e12), "bank_threshold": (0.1, 1e6), "rewind_s": (0.0, 60.0),
    "vane_gust_error": (0.0, 1.0), "bank_warmup_s": (0.0, 600.0),
    "bank_drift_per_s": (0.0, 1e6), "bank_armed_fraction": (0.0, 1.0),
    "sigma0_angle": (1e-9, 10.0), "q_angle": (0.0, 1e3),
}  # fmt: skip
_F3_FLAGS = ("grouped", "detect", "effectiveness_in_turbulence", "gust_states",
             "reuse_linearisation", "bank_detect", "hold_effectiveness_at_change",
             "vane_gusts", "hold_affected_effectiveness", "angle_corrections",
             "angle_in_turbulence", "hold_angle_at_change")  # fmt: skip
# scale_to_aircraft: F3's force and moment defaults scaled from the transport to the
# aircraft flown (docs/sixdof-estimation.md, "Scaled to the aircraft"); read here, not a
# setting of the filter
_F3 = {"label", "formulation", "theta0", "substeps", "prior", "scale_to_aircraft",
       *_F3_FLAGS, *_F3_RANGES}  # fmt: skip
# F4's keys (IdentifierSettings) with these ranges
_F4_RANGES = {"max_tip_fraction": (0.01, 1.0), "p_none": (1e-6, 1.0 - 1e-6),
              "rate_q_scale": (1e-6, 1e6), "lookback_s": (0.02, 10.0),
              "tempering": (1e-3, 1e3), "detect_threshold": (0.1, 1e6),
              "warmup_s": (0.0, 1e4), "detect_window_s": (0.02, 10.0),
              "detect_drift_per_s": (0.0, 1e4), "refine_buffer_s": (0.0, 60.0),
              "refine_window_s": (0.0, 60.0),
              "prune_nats": (0.0, 1e9), "prune_every_s": (0.0, 1e4)}  # fmt: skip
# F4's list keys: (an element's test, whether the list may be empty, what is expected)
_OFFSETS = "a list of chordwise offsets from mid chord in panels, -20..20"
_F4_LISTS = {
    "hole_sizes": (lambda v: 0 < v <= 20, False, "a list of diamond sizes in panel units, 0..20"),
    "hole_chord_offsets": (lambda v: -20 <= v <= 20, False, _OFFSETS),
    "refine_hole_chord_offsets": (lambda v: -20 <= v <= 20, True, _OFFSETS),
    "control_blends": (lambda v: 0 < v < 1, True,
                       "a list of weights strictly between 0 and 1 (may be empty)"),
}  # fmt: skip
# F4's switches (IdentifierSettings booleans)
_F4_FLAGS = ("size_refinement", "rescore_from_change")
_F4 = {
    "label",
    "formulation",
    "prior",
    "scale_to_aircraft",
    *_F4_LISTS,
    *_F4_FLAGS,
    "prior_share",
    "vane_gusts",  # its reference's and bank's (SixDofFilterSettings.vane_gusts)
    "vane_gust_error",
    "angle_corrections",  # its reference's (SixDofFilterSettings.angle_corrections)
    *_F4_RANGES,
}


def read_scenario(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Parse and check a scenario file (InputError with file:line on any problem).

    ``overrides``: dotted keys → values set in the file's tables before the checks (a
    campaign's ``[overrides]``, ``[grid]`` and ``[random]``; docs/campaigns.md), so an
    overridden value is checked as the file's own would be. Each table has its reader
    below, returning the :class:`Scenario` fields it sets."""
    src = TomlSource.read(path)
    for key, value in (overrides or {}).items():
        try:
            set_dotted(src.data, key, copy.deepcopy(value))
        except KeyError as exc:
            raise InputError(f"override {key!r}: {exc.args[0]}", path) from None
    d = src.data
    src.check_keys(d, _TOP)
    fields: dict[str, Any] = {"name": _name(src, d, path)}
    fields.update(_aircraft(src, d))
    fields.update(_initial(src, d))
    damage = _damage(src, d)
    fields.update(damage)
    fields.update(_inputs(src, d))
    fields.update(_simulation(src, d))
    fields.update(_sensors(src, d, fields["truth_rate_hz"]))
    fields["prior"] = prior = _prior(src, d, "prior")
    fields.update(_sixdof(src, d, fields))  # before the filters: F3's defaults need its mass
    _check_truth_panels(src, fields["damage"], fields["sixdof"])
    fields["filters"] = _filters(src, d, damage["rings"], damage["damage"] is not None, prior,
                                 _f3_aircraft(src, fields))  # fmt: skip
    for i, f in enumerate(fields["filters"]):
        if f.stream == "sixdof" and fields["sixdof"] is None:
            raise src.fail(f"formulation {f.formulation!r} needs the six-DOF truth and its "
                           "sensors ([sixdof] table)", "filter", i, "formulation")  # fmt: skip
    fields["envelope"] = _envelope(src, d, fields["sixdof"] is not None, fields["geometry"],
                                   fields["missing_airfoils"])  # fmt: skip
    seed = src.get(d, "seed", int, default=1)
    if not 0 <= seed <= MAX_SEED:
        raise src.fail(f"seed = {seed}: expected a whole number 0..{MAX_SEED}", "seed")
    del fields["rings"]
    return Scenario(
        **fields,
        description=src.get(d, "description", str, default=""),
        seed=seed,
        source=str(path),
        damage_line=src.line_of("damage", 0),  # a [[damage]] array: its first cluster's
        lines=src.lines,
    )


def _name(src: TomlSource, d: dict, path: str | Path) -> str:
    name = src.get(d, "name", str, default=Path(path).stem)
    if not NAME_PATTERN.fullmatch(name):
        raise src.fail(f"name = {name!r}: expected letters, digits, '.', '_' or '-' (it names "
                       "the default output folder runs/NAME), not starting with '.'",
                       "name")  # fmt: skip
    return name


def _aircraft(src: TomlSource, d: dict) -> dict[str, Any]:
    """[aircraft]: the geometry, mass, maximum thrust and parasite drag."""
    ac = src.get(d, "aircraft", dict)
    src.check_keys(ac, _AIRCRAFT, "aircraft")
    geom = _resolve_path(src, src.get(ac, "geometry", str, "aircraft"), "aircraft", "geometry")
    optional = {"default": None} if "sixdof" in d else {}
    airfoils = src.get(ac, "missing_airfoils", str, "aircraft", default="error")
    try:
        check_missing_airfoils(airfoils)
    except InputError as exc:
        raise src.fail(str(exc), "aircraft", "missing_airfoils") from None
    return {
        "geometry": geom,
        "missing_airfoils": airfoils,
        "placement": _placement(src, ac, geom, airfoils),
        # six-DOF: the JSBSim model's unless given (_model_mass_thrust)
        "mass": _ranged(src, ac, "mass_kg", 1.0, 1e7, "aircraft", **optional),
        "thrust_max": _ranged(src, ac, "thrust_max_N", 0.0, 1e8, "aircraft", **optional),
        "parasite_cd": _ranged(src, ac, "parasite_cd", 0.0, 1.0, "aircraft", default=0.0),
        "profile": _profile(src, ac, geom, airfoils),
    }


def _profile(src: TomlSource, ac: dict, geom: Path, airfoils: str) -> ProfileModel:
    """[aircraft.profile]: what the six-DOF airframe adds to the lattice
    (:class:`~testbed.flight.airframe.ProfileModel`, docs/aircraft.md): ``section_cd``
    (surface name → section profile drag coefficient, replacing the defaults' table) and
    the fuselage's ``fuselage_cd``, ``fuselage_cm0`` and the per-radian
    ``fuselage_cm_alpha``, ``fuselage_cy_beta``, ``fuselage_cn_beta`` (on the deck's Sref,
    Cref, Bref); each key not given keeps the 737-class default."""
    t = src.get(ac, "profile", dict, "aircraft", default=None)
    if t is None:
        return ProfileModel()
    src.check_keys(t, {"section_cd", *_PROFILE_RANGES}, "aircraft", "profile")
    kw: dict[str, Any] = {k: _ranged(src, t, k, lo, hi, "aircraft", "profile")
                          for k, (lo, hi) in _PROFILE_RANGES.items() if k in t}  # fmt: skip
    if "section_cd" in t:
        cd = src.get(t, "section_cd", dict, "aircraft", "profile")
        _check_surfaces(src, cd, geom, airfoils, "aircraft", "profile", "section_cd")
        kw["section_cd"] = {str(k): _ranged(src, cd, k, 0.0, 0.2, "aircraft", "profile",
                                            "section_cd") for k in cd}  # fmt: skip
    return ProfileModel(**kw)


def _check_surfaces(src: TomlSource, table: dict, geom: Path, airfoils: str,
                    *path: str) -> None:  # fmt: skip
    """InputError at its key for a key of ``table`` (a per-surface table: ``cl_max``,
    ``section_cd``) that names no surface of the geometry (a typo would leave the surface
    its default silently)."""
    try:
        names = [s.name for s in load_geometry(geom, airfoils).surfaces]
    except InputError:
        return  # the geometry's own error comes when the truth is built
    for k in table:
        if k not in names:
            raise src.fail(f"{path[-1]}: no surface {k!r} in {geom.name} (surfaces: "
                           f"{', '.join(names)})", *path, k)  # fmt: skip


def _placement(
    src: TomlSource, ac: dict, geom: Path, airfoils: str
) -> tuple[float, tuple[float, ...]]:
    """[aircraft] ``length_unit`` ("m", default, "ft" or "in": the deck's unit) and
    ``geometry_origin_m`` (where the deck's origin sits, x aft, y right, z up, m; default
    the origin): the deck placed as :func:`~testbed.vlm.geometry.place_geometry` places it
    (docs/aircraft.md), checked on the geometry here so that an error names the key."""
    unit = src.get(ac, "length_unit", str, "aircraft", default="m")
    if unit not in LENGTH_UNITS:
        raise src.fail(f"length_unit = {unit!r}: expected one of "
                       f"{', '.join(repr(u) for u in LENGTH_UNITS)}", "aircraft",
                       "length_unit")  # fmt: skip
    origin = src.get(ac, "geometry_origin_m", list, "aircraft", default=[0.0, 0.0, 0.0])
    if len(origin) != 3 or not all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
        and abs(v) <= MAX_ORIGIN_M for v in origin
    ):  # fmt: skip
        raise src.fail(f"geometry_origin_m = {origin!r}: expected [x, y, z], three numbers "
                       f"within ±{MAX_ORIGIN_M:g} m", "aircraft", "geometry_origin_m")  # fmt: skip
    placement = (LENGTH_UNITS[unit], tuple(float(v) for v in origin))
    if placement != IDENTITY_PLACEMENT:
        try:
            place_geometry(load_geometry(geom, airfoils), *placement)
        except InputError as exc:
            if "place_geometry" in str(exc) or "image plane" in str(exc):
                raise src.fail(str(exc), "aircraft", "geometry_origin_m") from None
            # the geometry's own error comes when the truth is built
    return placement


def _initial(src: TomlSource, d: dict) -> dict[str, Any]:
    """[initial]: altitude, speed (or trim_speed), flight-path angle, heading, throttle."""
    ini = src.get(d, "initial", dict)
    src.check_keys(ini, _INITIAL, "initial")
    altitude = _num(src, ini, "altitude_m", "initial")
    lo, hi = H_MIN + ALTITUDE_MARGIN, H_MAX - ALTITUDE_MARGIN
    if not lo <= altitude <= hi:
        raise src.fail(f"altitude_m = {altitude:g}: expected {lo:g}..{hi:g} (the ISA model's "
                       f"{H_MIN:g}..{H_MAX:g} m, with {ALTITUDE_MARGIN:g} m to fly in)",
                       "initial", "altitude_m")  # fmt: skip
    given = [k for k in ("speed_mps", "speed_kt", "trim_speed") if k in ini]
    if len(given) != 1:
        raise src.fail("give exactly one of speed_mps, speed_kt or trim_speed = true", "initial")
    speed: float | None
    if "speed_mps" in ini:
        speed = _ranged(src, ini, "speed_mps", *SPEED_RANGE, "initial")
    elif "speed_kt" in ini:
        lo, hi = (v / KNOT for v in SPEED_RANGE)
        speed = _ranged(src, ini, "speed_kt", lo, hi, "initial") * KNOT
    else:
        if not src.get(ini, "trim_speed", bool, "initial"):
            raise src.fail("trim_speed = false: give speed_mps or speed_kt instead", "initial")
        speed = None
    # the point-mass model is singular at |gamma| = 90 deg (and stops at 85)
    gamma = math.radians(_ranged(src, ini, "gamma_deg", -80.0, 80.0, "initial", default=0.0))
    heading = math.radians(_ranged(src, ini, "heading_deg", -360.0, 360.0, "initial",
                                   default=0.0))  # fmt: skip
    thr = ini.get("throttle", "level")
    if thr == "level":
        throttle = None
    else:
        throttle = _nonneg(src, ini, "throttle", "initial")
        if throttle > 1.0:
            raise src.fail(f"throttle = {throttle:g}: expected 0..1 or 'level'",
                           "initial", "throttle")  # fmt: skip
    return {"altitude": altitude, "speed": speed, "gamma": gamma, "heading": heading,
            "throttle": throttle}  # fmt: skip


def _damage(src: TomlSource, d: dict) -> dict[str, Any]:
    """[damage] (or [[damage]], several clusters at once): what the truth suffers, its
    onset (s, or "never") and the DVLM neighbourhood rings of the filters."""
    onset, rings = 0.0, 1
    if "damage" not in d:
        return {"damage": None, "damage_onset": onset, "rings": rings}
    raw = d["damage"]
    tables = raw if isinstance(raw, list) else [src.get(d, "damage", dict)]
    if not tables:
        raise src.fail("[[damage]] is empty: give at least one cluster", "damage")
    parts = []
    for i, table in enumerate(tables):
        p = ("damage", i) if isinstance(raw, list) else ("damage",)
        if not isinstance(table, dict):
            raise src.fail("each [[damage]] must be a table", *p)
        dt = dict(table)
        if i == 0 or "onset_s" in dt or "rings" in dt:
            if i > 0:
                raise src.fail("onset_s and rings belong to the first [[damage]] cluster (all "
                               "clusters start together)", *p)  # fmt: skip
            if dt.get("onset_s") == "never":  # the filters' hypothesis only: nothing is damaged
                onset = math.inf
            elif isinstance(dt.get("onset_s"), str):
                raise src.fail(f"onset_s = {dt['onset_s']!r}: expected a time in seconds or "
                               '"never" (the damage is the estimators\' hypothesis only)',
                               *p, "onset_s")  # fmt: skip
            else:
                onset = _ranged(src, dt, "onset_s", 0.0, 1e7, *p, default=0.0)
            rings = src.get(dt, "rings", int, *p, default=1)
            if not 1 <= rings <= MAX_RINGS:
                raise src.fail(f"rings = {rings}: expected 1..{MAX_RINGS}", *p, "rings")
            dt.pop("onset_s", None)
            dt.pop("rings", None)
        parts.append(damage_from_table(src, dt, *p))
    damage = parts[0] if len(parts) == 1 else Clusters(tuple(parts))
    return {"damage": damage, "damage_onset": onset, "rings": rings}


def _check_truth_panels(src: TomlSource, damage: Damage | None, six: SixDofSpec | None) -> None:
    """An InputWarning for a lost control's ``truth_panels = "own"`` where the truth flies
    the filters' lattice itself (a point-mass truth, or ``truth_refine = [1, 1]``): there
    "own" and "carried" are the same panels, so the key changes nothing."""
    parts = damage.parts if isinstance(damage, Clusters) else (damage,)
    if six is not None and six.truth_refine != (1, 1):
        return
    for k, part in enumerate(parts):
        if isinstance(part, ControlLoss) and part.truth_panels == "own":
            where = ("damage", k) if isinstance(damage, Clusters) else ("damage",)
            why = ("truth_panels = 'own' changes nothing here: the truth flies the filters' "
                   "lattice (no [sixdof] truth_refine finer than [1, 1])")  # fmt: skip
            line = src.line_of(*where, "truth_panels")
            warnings.warn(InputWarning(why, src.path, line), stacklevel=2)


def _inputs(src: TomlSource, d: dict) -> dict[str, Any]:
    """[inputs]: the information-enhancing design (default) or explicit channels."""
    alpha0 = math.radians(6.0)
    inputs: InputSchedule | None = None
    added: AddedComponents | None = None
    if "inputs" in d:
        inp = src.get(d, "inputs", dict)
        src.check_keys(inp, _INPUTS, "inputs")
        design = src.get(inp, "design", str, "inputs", default="information-enhancing")
        if design not in ("information-enhancing", "explicit"):
            raise src.fail(
                f"design = {design!r}: expected 'information-enhancing' or 'explicit'",
                "inputs",
                "design",
            )
        if "alpha" in inp:
            alpha = _channel(src, inp["alpha"], "inputs", "alpha", angle=True)
            if design != "explicit" and (alpha.sinusoids or alpha.steps):
                key = "sinusoids" if alpha.sinusoids else "steps"
                raise src.fail(f"alpha {key}: the information-enhancing design takes α's "
                               "base_deg only (it makes its own sinusoid): put further "
                               "components in [inputs] added, or give design = 'explicit'",
                               "inputs", "alpha", key)  # fmt: skip
            if "base_deg" in inp["alpha"] or design == "explicit":
                alpha0 = alpha.base  # (an [inputs.alpha] without base_deg: the design's 6°)
        if design == "explicit":
            chans = {
                k: _channel(src, inp[k], "inputs", k, angle=k != "eta")
                for k in ("alpha", "beta", "phi", "eta")
                if k in inp
            }
            if "alpha" not in chans:
                raise src.fail("explicit inputs need an [inputs.alpha] table", "inputs")
            inputs = InputSchedule(**chans)
        elif any(k in inp for k in ("beta", "phi", "eta")):
            raise src.fail(
                "beta/phi/eta channels need design = 'explicit' (the information-enhancing "
                "design generates them; [inputs] added puts components on top of it)",
                "inputs",
            )
        if "added" in inp:
            if design == "explicit":
                raise src.fail("added: only with design = 'information-enhancing' (explicit "
                               "channels take their own sinusoids and steps)", "inputs",
                               "added")  # fmt: skip
            added = _added_components(src, src.get(inp, "added", dict, "inputs"))
    return {"alpha0": alpha0, "inputs": inputs, "inputs_added": added}


def _added_components(src: TomlSource, t: dict) -> AddedComponents:
    """[inputs] added = { alpha = {...}, beta = {...}, phi = {...} }: each a channel table
    of sinusoids and steps (degrees) without a base, added to the generated design's."""
    src.check_keys(t, _ADDED, "inputs", "added")
    chans = {}
    for name, table in t.items():
        p = ("inputs", "added", name)
        if isinstance(table, dict) and "base_deg" in table:
            raise src.fail("an added component has no base (the design's base holds): give "
                           "sinusoids and steps", *p, "base_deg")  # fmt: skip
        chans[name] = channel = _channel(src, table, *p, angle=True)
        # with the design's own sinusoid (α: about its base, the trim α; its own base 0)
        reach = DESIGN_AMPLITUDES_DEG[name] + math.degrees(channel.reach)
        if reach > INPUT_LIMITS_DEG[name]:
            raise src.fail(f"the {name} channel with the design's ±{DESIGN_AMPLITUDES_DEG[name]:g} "
                           f"deg reaches {_reach(reach)} deg: expected at most "
                           f"{INPUT_LIMITS_DEG[name]:g} deg", *p)  # fmt: skip
    return AddedComponents(**chans)


def _simulation(src: TomlSource, d: dict) -> dict[str, Any]:
    """[simulation]: the run's duration (s, or one phugoid period) and the point-mass
    truth's rate."""
    sim = src.get(d, "simulation", dict, default={})
    src.check_keys(sim, _SIM, "simulation")
    duration = None
    if sim.get("duration_s", "phugoid") != "phugoid":
        duration = _positive(src, sim, "duration_s", "simulation")
        limit = Limits.from_env().max_duration_s
        if duration > limit:
            raise src.fail(f"duration_s = {duration:g}: above the limit of {limit:g} s (set "
                           f"{ENV['max_duration_s']} to raise it)", "simulation",
                           "duration_s")  # fmt: skip
    truth_rate = _ranged(src, sim, "truth_rate_hz", MIN_TRUTH_RATE_HZ, MAX_RATE_HZ,
                         "simulation", default=100.0)  # fmt: skip
    return {"duration": duration, "truth_rate_hz": truth_rate}


def _sensors(src: TomlSource, d: dict, truth_rate: float) -> dict[str, Any]:
    """[sensors]: the point-mass measurement set's rate and noise (Eq. 5)."""
    sens = src.get(d, "sensors", dict, default={})
    src.check_keys(sens, _SENS, "sensors")
    rate = _ranged(src, sens, "rate_hz", 0.1, MAX_RATE_HZ, "sensors", default=20.0)
    if rate > truth_rate:
        raise src.fail(
            f"measurement rate {rate:g} Hz is above the truth rate {truth_rate:g} Hz",
            "sensors",
            "rate_hz",
        )
    ratio = truth_rate / rate
    if abs(ratio - round(ratio)) > 1e-9:
        raise src.fail(
            f"truth rate {truth_rate:g} Hz is not a whole multiple of the measurement rate "
            f"{rate:g} Hz",
            "sensors",
            "rate_hz",
        )
    sigma = SensorConfig().sigma
    if "sigma" in sens:
        sg = src.get(sens, "sigma", list, "sensors")
        ok = all(isinstance(v, int | float) and not isinstance(v, bool) and 1e-9 <= v < 1e6
                 for v in sg)  # fmt: skip
        if len(sg) != 9 or not ok:
            raise src.fail("sigma: expected 9 numbers from 1e-9 to 1e6 (SI units)", "sensors",
                           "sigma")  # fmt: skip
        sigma = tuple(float(v) for v in sg)
    return {"sensors": SensorConfig(rate, sigma)}


def _filters(src: TomlSource, d: dict, rings: int, has_damage: bool, prior: PriorSpec,
             aircraft: tuple[float, float] | None) -> tuple[FilterSpec, ...]:  # fmt: skip
    """[[filter]]: the estimators, each with its label, formulation, tuning and prior;
    ``aircraft`` (mass kg, reference span m: :func:`_f3_aircraft`) what F3's defaults are
    scaled to."""
    filt_t = src.get(d, "filter", list, default=[])
    filters = tuple(_filter(src, f, i, rings, aircraft) for i, f in enumerate(filt_t))
    # the estimates file names, compared without case (case-insensitive file systems)
    files = [safe_label(f.label).lower() for f in filters]
    for i, file in enumerate(files):
        if not filters[i].label.strip():
            raise src.fail("filter label is empty: give it a name (it names the estimates "
                           "file)", "filter", i, "label")  # fmt: skip
        if file in files[:i]:
            raise src.fail(f"filter label {filters[i].label!r} names the same estimates file "
                           f"(estimates_{safe_label(filters[i].label)}.csv) as an earlier one: "
                           "give each [[filter]] its own label", "filter", i)  # fmt: skip
    for i, f in enumerate(filters):
        told = f.prior or prior
        if told.mode == "given" or (told.mode in ("exact", "approximate") and has_damage):
            continue
        where = ("filter", i, "prior") if f.prior is not None else ("filter", i)
        if told.mode == "none" and f.needs_location:
            raise src.fail(f"formulation {f.formulation!r} needs a damage location: prior mode "
                           "'none' is for an identifier (F4)", *where)  # fmt: skip
        if told.mode != "none" and not has_damage:
            raise src.fail("estimators need a [damage] table (the damage location) or a "
                           "[prior] with mode = 'given'", *where)  # fmt: skip
    return filters


def _prior(src: TomlSource, d: dict, *path: str | int) -> PriorSpec:
    """[prior] (or a [[filter]]'s ``prior = {...}``): what the estimators are told of the
    damage (docs/prior.md) — ``mode`` "exact" (default), "approximate"
    (``station_sigma_m``, ``chord_sigma_xc``, ``kind_error``), "given" (a ``damage``
    table with [damage]'s keys) or "none"."""
    *up, key = path
    t = src.get(_table_at(d, up), key, dict, *up, default={})
    src.check_keys(t, _PRIOR, *path)
    mode = src.get(t, "mode", str, *path, default="exact")
    if mode not in PRIOR_MODES:
        raise src.fail(f"mode = {mode!r}: expected one of {', '.join(PRIOR_MODES)}", *path,
                       "mode")  # fmt: skip
    approx = {k: t[k] for k in ("station_sigma_m", "chord_sigma_xc", "kind_error") if k in t}
    if approx and mode != "approximate":
        raise src.fail(f"{', '.join(approx)}: only for mode = 'approximate'", *path)
    told = None
    if mode == "given":
        if "damage" not in t:
            raise src.fail("mode = 'given' needs the damage told: a damage = { kind = ..., "
                           "... } table with [damage]'s keys", *path)  # fmt: skip
        told = damage_from_table(src, src.get(t, "damage", dict, *path), *path, "damage")
    elif "damage" in t:
        raise src.fail("damage: only for mode = 'given'", *path, "damage")
    return PriorSpec(
        mode=mode,
        station_sigma_m=_ranged(src, t, "station_sigma_m", 0.0, 1e3, *path, default=1.5),
        chord_sigma_xc=_ranged(src, t, "chord_sigma_xc", 0.0, 10.0, *path, default=0.1),
        kind_error=_ranged(src, t, "kind_error", 0.0, 1.0, *path, default=0.0),
        damage=told,
    )


def _table_at(d: dict, path: list) -> Any:
    for k in path:
        d = d[k]
    return d


def _sixdof_step(src: TomlSource, sx: dict, rate: float) -> float:
    """[sixdof] dt_s (s): the truth's step, a whole fraction of the measurement interval
    1/rate."""
    dt6 = _positive(src, sx, "dt_s", "sixdof", default=0.01)
    if dt6 < 1.0 / MAX_RATE_HZ:
        raise src.fail(f"dt_s = {dt6:g}: expected at least {1 / MAX_RATE_HZ:g} s",
                       "sixdof", "dt_s")  # fmt: skip
    if dt6 > 1.0 / rate:
        raise src.fail("dt_s is longer than the measurement interval", "sixdof", "dt_s")
    steps = 1.0 / (rate * dt6)
    if abs(steps - round(steps)) > 1e-6:
        raise src.fail(f"dt_s = {dt6:g}: the measurement interval 1/{rate:g} s is not a "
                       "whole number of steps", "sixdof", "dt_s")  # fmt: skip
    return dt6


def _sixdof_model(src: TomlSource, sx: dict) -> tuple[str, Path | None, ModelSource]:
    """[sixdof] aircraft and jsbsim_root: the JSBSim model's name, the user's JSBSim root
    (relative to the scenario file; None: none) and where the model was found
    (docs/aircraft.md)."""
    model = src.get(sx, "aircraft", str, "sixdof", default="transport")
    root = src.get(sx, "jsbsim_root", str, "sixdof", default=None)
    if root is not None:
        root = src.path.parent / root
        if not (root / "aircraft").is_dir():
            raise src.fail(f"jsbsim_root = {str(root)!r}: no aircraft/ folder there (a JSBSim "
                           "root; paths are relative to the scenario file)", "sixdof",
                           "jsbsim_root")  # fmt: skip
    try:
        found = find_model(model, root)
        read_model(found.xml)  # its own errors before JSBSim's, which only point at its log
    except InputError as exc:
        raise src.fail(str(exc) if exc.source else exc.reason, "sixdof", "aircraft") from None
    return model, root, found


def _check_sixdof_initial(src: TomlSource, d: dict, fields: dict[str, Any]) -> None:
    """InputError for the point-mass truth's initial-condition and step keys in a six-DOF
    scenario (the six-DOF truth trims its own throttle and α at the given speed, and steps
    at [sixdof] dt_s), and for an altitude below the six-DOF aircraft's floor."""
    if fields["speed"] is None:
        raise src.fail("six-DOF scenarios need speed_mps or speed_kt (the trim speed), "
                       "not trim_speed", "initial")  # fmt: skip
    if fields["throttle"] is not None:
        raise src.fail("throttle sets the point-mass truth's; the six-DOF truth trims its "
                       "own (its JSBSim engines at the initial condition): remove it",
                       "initial", "throttle")  # fmt: skip
    if fields["inputs"] is None and "alpha" in d.get("inputs", {}):
        raise src.fail("alpha: the six-DOF truth flies the information-enhancing design "
                       "around its own trim α, not base_deg: remove it (or give design = "
                       "'explicit' channels)", "inputs", "alpha")  # fmt: skip
    altitude = fields["altitude"]
    if altitude < MIN_SIXDOF_ALTITUDE:
        raise src.fail(f"altitude_m = {altitude:g}: the six-DOF aircraft flies from "
                       f"{MIN_SIXDOF_ALTITUDE:g} m up (lower, its gear is on the ground, at "
                       "0 m)", "initial", "altitude_m")  # fmt: skip
    if "truth_rate_hz" in src.get(d, "simulation", dict, default={}):
        raise src.fail("truth_rate_hz sets the point-mass truth's step; the six-DOF truth "
                       "steps at [sixdof] dt_s", "simulation", "truth_rate_hz")  # fmt: skip


def _sixdof(src: TomlSource, d: dict, fields: dict[str, Any]) -> dict[str, Any]:
    """[sixdof] (and [sixdof_sensors]): the JSBSim truth, its step, validity envelope,
    turbulence and finer lattice (None: the point-mass truth)."""
    if "sixdof" not in d:
        if "sixdof_sensors" in d:
            raise src.fail("[sixdof_sensors] needs a six-DOF truth ([sixdof] table)",
                           "sixdof_sensors")  # fmt: skip
        if "metrics_mismatch" in d["aircraft"]:
            raise src.fail("metrics_mismatch compares the deck with the six-DOF truth's JSBSim "
                           "model: it needs a [sixdof] table", "aircraft",
                           "metrics_mismatch")  # fmt: skip
        return {"sixdof": None, "sixdof_sensors": None}
    rate = fields["sensors"].rate_hz
    sx = src.get(d, "sixdof", dict)
    src.check_keys(sx, _SIXDOF, "sixdof")
    fi = src.get(sx, "filter_inputs", str, "sixdof", default="measured")
    if fi not in ("measured", "commanded"):
        raise src.fail(f"filter_inputs = {fi!r}: expected 'measured' or 'commanded'",
                       "sixdof", "filter_inputs")  # fmt: skip
    fcn = src.get(sx, "filter_controls", str, "sixdof", default="measured")
    if fcn not in ("measured", "trim"):
        raise src.fail(f"filter_controls = {fcn!r}: expected 'measured' or 'trim'",
                       "sixdof", "filter_controls")  # fmt: skip
    dt6 = _sixdof_step(src, sx, rate)
    mass_loss = src.get(sx, "mass_loss", bool, "sixdof", default=False)
    if not mass_loss and "wing_areal_mass_kgpm2" in sx:
        raise src.fail("wing_areal_mass_kgpm2 is set but mass_loss is false",
                       "sixdof", "wing_areal_mass_kgpm2")  # fmt: skip
    areal = _ranged(src, sx, "wing_areal_mass_kgpm2", 1.0, 1000.0, "sixdof",
                    default=WING_AREAL_MASS)  # fmt: skip
    _check_sixdof_initial(src, d, fields)
    model, root, found = _sixdof_model(src, sx)
    airfoils = fields["missing_airfoils"]
    controls, host_properties = _controls(src, sx, fields, found, airfoils)
    turb = src.get(sx, "turbulence", str, "sixdof", default="none")
    if turb not in TURBULENCE_LEVELS:
        raise src.fail(f"turbulence = {turb!r}: expected one of "
                       f"{', '.join(TURBULENCE_LEVELS)}", "sixdof", "turbulence")  # fmt: skip
    refine = src.get(sx, "truth_refine", list, "sixdof", default=[2, 2])
    if len(refine) != 2 or not all(type(v) is int and 1 <= v <= MAX_REFINE for v in refine):
        raise src.fail(f"truth_refine = {refine!r}: expected [spanwise, chordwise], whole "
                       f"numbers 1..{MAX_REFINE} (the truth lattice's panels per filter "
                       "panel, each way)", "sixdof", "truth_refine")  # fmt: skip
    sensors6 = _sixdof_sensors(src, d, dt6)
    _check_truth_size(src, fields["geometry"], refine, airfoils)
    _check_model_metrics(src, d, fields["geometry"], found, fields["placement"], airfoils)
    sixdof = SixDofSpec(
        turbulence=turb,
        truth_refine=(refine[0], refine[1]),
        aircraft=model,
        jsbsim_root=root,
        controls=controls,
        dt=dt6,
        lag_fix=src.get(sx, "lag_fix", bool, "sixdof", default=True),
        ramp=_ranged(src, sx, "ramp_s", 0.0, 1e4, "sixdof", default=0.0),
        filter_inputs=fi,
        filter_controls=fcn,
        areal_mass=areal if mass_loss else 0.0,
        bandwidths=_bandwidths(src, sx),
        host_properties=host_properties,
        **_validity(src, sx),
    )
    return {"sixdof": sixdof, "sixdof_sensors": sensors6,
            **_model_mass_thrust(src, sixdof, fields)}  # fmt: skip


def _bandwidths(src: TomlSource, sx: dict) -> Bandwidths | None:
    """[sixdof] bandwidths_radps = { alpha = …, phi = …, beta = … } (rad/s, any of the
    three): the inner loop's bandwidths set by hand (docs/aircraft.md, "The inner loop")."""
    table = src.get(sx, "bandwidths_radps", dict, "sixdof", default=None)
    if table is None:
        return None
    src.check_keys(table, {"alpha", "phi", "beta"}, "sixdof", "bandwidths_radps")
    if not table:
        raise src.fail("bandwidths_radps = {}: expected one or more of alpha, phi, beta",
                       "sixdof", "bandwidths_radps")  # fmt: skip
    values = {}
    for axis in table:
        v = _num(src, table, axis, "sixdof", "bandwidths_radps")
        if not (math.isfinite(v) and 0.0 < v <= MAX_BANDWIDTH):
            raise src.fail(f"bandwidths_radps.{axis} = {v:g} rad/s: expected > 0 and "
                           f"<= {MAX_BANDWIDTH:g} (the inner loop's cap)", "sixdof",
                           "bandwidths_radps", axis)  # fmt: skip
        values[axis] = v
    return Bandwidths(**values)


def _model_mass_thrust(src: TomlSource, spec: SixDofSpec, fields: dict[str, Any]
                       ) -> dict[str, float]:  # fmt: skip
    """A six-DOF scenario's ``[aircraft] mass_kg`` and ``thrust_max_N`` where the file does
    not give them (docs/aircraft.md, step 5): the JSBSim model's mass at the initial
    condition and its full-throttle thrust there (engines settled) — what the point-mass
    filters' model and η = T / T_max use; given, they are kept (the run checks the mass
    against the model's)."""
    out = {}
    if fields["mass"] is not None and fields["thrust_max"] is not None:
        return out
    try:
        host = spec.model.open(dt=spec.dt)
        host.set_initial(fields["speed"], fields["altitude"], fields["gamma"])
        host.set_throttle(1.0)
        host.run_ic()
        host.start_engines()
    except InputError as exc:
        raise src.fail(exc.reason, "sixdof", "aircraft") from None
    if fields["mass"] is None:
        out["mass"] = host.mass_properties()["mass_kg"]
    if fields["thrust_max"] is None:
        out["thrust_max"] = host.thrust()
        if not out["thrust_max"] > 0.0:  # no trim solves for a throttle that cannot push
            states = "; ".join(
                f"engine {i} ({name}): N1 {n1:.1f} %, {hp:.1f} hp"
                + (", its torque limiter (<ielumaxtorque>) holding the throttle" if ielu else "")
                for i, (name, n1, hp, ielu) in host.turboprop_states().items())  # fmt: skip
            # a warning, not an error: the export needs neither a trim nor the thrust
            warnings.warn(InputWarning(
                f"aircraft = {spec.aircraft!r}: the engines' full-throttle thrust at the "
                f"initial condition ({fields['speed']:.1f} m/s, {fields['altitude']:.0f} m), "
                f"engines started, is {out['thrust_max'] / 1e3:.1f} kN, not positive"
                + (f" ({states})" if states else "") + ": no trim solving for the throttle "
                "can be found, and thrust_max_N is meaningless (docs/aircraft.md, step 1)",
                src.path, src.line_of("sixdof", "aircraft")), stacklevel=2)  # fmt: skip
    return out


def _envelope(src: TomlSource, d: dict, sixdof: bool, geom: Path, airfoils: str) -> EnvelopeSpec:
    """[envelope]: ``live`` (default true: six-DOF runs log the live envelope of each
    damage-size filter), ``every_s`` (default 2, 0.1..1e4 s) and ``cl_max`` (surface name
    → section c_l,max, 0.1..5, added to the defaults; the names checked against the
    geometry's surfaces) and
    ``stall_chord`` ("full", default, or "kept": the chord a damaged strip's c_l is on) and
    ``speeds_mps`` ([slowest, fastest] of the trim maps and the live envelope, default
    [50, 235]: a transport's)."""
    t = src.get(d, "envelope", dict, default={})
    src.check_keys(t, _ENVELOPE, "envelope")
    if t and not sixdof:
        raise src.fail("[envelope] needs a six-DOF truth ([sixdof] table): the envelope's "
                       "thrust and mass come from its JSBSim model", "envelope")  # fmt: skip
    cl = src.get(t, "cl_max", dict, "envelope", default=None)
    if cl is not None:
        _check_surfaces(src, cl, geom, airfoils, "envelope", "cl_max")
        cl = {str(k): _ranged(src, cl, k, 0.1, 5.0, "envelope", "cl_max") for k in cl}
    chord = src.get(t, "stall_chord", str, "envelope", default="full")
    if chord not in ("full", "kept"):
        raise src.fail(f"stall_chord = {chord!r}: expected 'full' or 'kept'", "envelope",
                       "stall_chord")  # fmt: skip
    speeds = src.get(t, "speeds_mps", list, "envelope", default=[50.0, 235.0])
    lo, hi = ENVELOPE_SPEEDS
    if len(speeds) != 2 or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in speeds
    ) or not lo <= speeds[0] < speeds[1] <= hi:  # fmt: skip
        raise src.fail(f"speeds_mps = {speeds!r}: expected [slowest, fastest], true airspeeds "
                       f"{lo:g}..{hi:g} m/s", "envelope", "speeds_mps")  # fmt: skip
    live = src.get(t, "live", bool, "envelope", default=sixdof)
    every = _ranged(src, t, "every_s", 0.1, 1e4, "envelope", default=2.0)
    if not live and "every_s" in t:  # the refresh interval of a live envelope not computed
        warnings.warn(InputWarning("every_s changes nothing with live = false: no live "
                                   "envelope is computed", src.path,
                                   src.line_of("envelope", "every_s")), stacklevel=2)  # fmt: skip
    return EnvelopeSpec(
        speeds=(float(speeds[0]), float(speeds[1])),
        stall_chord=chord,
        live=live,
        every=every,
        cl_max=cl,
    )


def _controls(
    src: TomlSource, sx: dict, fields: dict[str, Any], found: ModelSource, airfoils: str
) -> tuple[tuple[ControlBinding, ...] | None, tuple[str, ...]]:
    """[sixdof.controls] (docs/aircraft.md, "Controls"), and the properties the model reads
    that only its host program sets (declared at 0, a warning at ``[sixdof] aircraft``:
    :attr:`~testbed.flight.jsbsim_host.JSBSimHost.host_properties`): the deck's controls
    bound to the model's flight controls (:func:`~testbed.flight.fcs.bind_controls`),
    checked against the model itself — a property it lacks, a command that does not move
    its surface, a model without engines — so that an error names the key. None (the
    built-in aircraft's FCS) for a built-in model without the table; any other model needs it.
    A control bound to a property alone (not one the inner loop flies, and no
    ``command``: nothing moves it) is held where the model has it at the initial
    condition, as the trim, the filters and the envelope take a held control."""
    geom = fields["geometry"]
    table = src.get(sx, "controls", dict, "sixdof", default=None)
    if table is None:
        if found.origin == "built-in":
            return None, ()
        raise src.fail(f"aircraft = {found.name!r} ({found.xml}): a JSBSim model's flight "
                       "controls need [sixdof.controls], each deck control mapped to the "
                       "model's surface-position property (docs/aircraft.md)", "sixdof",
                       "aircraft")  # fmt: skip
    # the geometry's own error (its file and line) now: without the deck's controls the
    # model would be opened on the built-in FCS inputs and refuse them, naming neither
    names = load_geometry(geom, airfoils).control_names
    try:
        controls = bind_controls(table, names, geom.name)
    except InputError as exc:
        key = next((k for k in table if f"control {k!r}" in exc.reason), None)
        raise src.fail(exc.reason, "sixdof", "controls", *([key] if key else [])) from None
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", InputWarning)
            host = ModelRef(found.name, found.root if found.origin == "jsbsim_root" else None,
                            controls).open()  # fmt: skip
    except InputError as exc:
        key = next((k for k in table if f"control {k!r}" in exc.reason), None)
        where = ("sixdof", "controls", key) if key else ("sixdof", "aircraft")
        raise src.fail(exc.reason, *where) from None
    # the host's warnings (its host program's properties) at the key's line
    line = src.line_of("sixdof", "aircraft")
    reissue_warnings(caught, lambda w: InputWarning(str(w), src.path, line))
    if any(c.read_back for c in controls):
        host.set_initial(fields["speed"], fields["altitude"], fields["gamma"])
        host.run_ic()
        now = host.surfaces()
        controls = tuple(ControlBinding(c.control, held=now[c.control]) if c.read_back
                         else c for c in controls)  # fmt: skip
    return controls, host.host_properties


def _check_model_metrics(
    src: TomlSource, d: dict, geom: Path, found: ModelSource, placement: tuple, airfoils: str
) -> None:
    """The deck's reference span and area against the JSBSim model's ``<metrics>``
    (docs/aircraft.md): more than 10 % apart is an error naming both (and the key
    length_unit where it is given), unless ``[aircraft] metrics_mismatch = "accept"`` says
    the pair is meant ("check", the default, checks); the placed deck's reference point
    more than :data:`MAX_REFERENCE_OFFSET` of the model's span from its AERORP is an error
    naming geometry_origin_m."""
    mode = src.get(d["aircraft"], "metrics_mismatch", str, "aircraft", default="check")
    if mode not in ("check", "accept"):
        raise src.fail(f"metrics_mismatch = {mode!r}: expected 'check' or 'accept'",
                       "aircraft", "metrics_mismatch")  # fmt: skip
    try:
        ref = place_geometry(load_geometry(geom, airfoils), *placement).reference
    except InputError:
        return  # the geometry's own error comes when the truth is built
    info = read_model(found.xml)
    try:
        check_metrics(ref.span, ref.area, info, found.name, confirmed=mode == "accept")
    except InputError as exc:
        key = "length_unit" if "length_unit" in d["aircraft"] else "geometry"
        raise src.fail(str(exc), "aircraft", key) from None
    off = float(np.linalg.norm(np.asarray(ref.point) - info.aerorp))
    if off > MAX_REFERENCE_OFFSET * info.span:
        raise src.fail(f"the deck's reference point {np.round(ref.point, 3).tolist()} m sits "
                       f"{off:.3g} m from the JSBSim model {found.name!r}'s AERORP "
                       f"{np.round(info.aerorp, 3).tolist()} m, more than "
                       f"{MAX_REFERENCE_OFFSET:g} of its span: geometry_origin_m (and "
                       "length_unit) put the deck off the model (docs/aircraft.md)",
                       "aircraft", "geometry_origin_m")  # fmt: skip


def _check_truth_size(src: TomlSource, geom: Path, refine: list[int], airfoils: str) -> None:
    """The refined truth lattice within the solver-memory limit (docs/limits.md), checked
    here so that the error names truth_refine's line."""
    lim = Limits.from_env()
    try:
        n = panel_count(refine_geometry(load_geometry(geom, airfoils), *refine))
    except InputError:
        return  # the geometry's own error comes when the truth is built
    need = solver_bytes(n) / 2**30
    if need > lim.max_memory_gb:
        raise src.fail(f"truth_refine = {refine}: the truth lattice would have {n} panels and "
                       f"its solver about {need:.1f} GiB; the limit is {lim.max_memory_gb:g} "
                       f"GiB (set {ENV['max_memory_gb']} to raise it)", "sixdof",
                       "truth_refine")  # fmt: skip


def _sixdof_sensors(src: TomlSource, d: dict, dt: float) -> SixDofSensorConfig:
    """[sixdof_sensors]: ``rate_hz`` (default 50) and per-channel tables, e.g.
    ``[sixdof_sensors.alpha] sigma_deg = 0.05, bias_deg = 0.1, lag_s = 0.05``: keys
    ``sigma_U``, ``bias_U``, ``quantum_U`` in the channel's file unit U (deg, degps, mps2,
    mps, m, N), ``scale`` (fraction) and ``lag_s`` (docs/file-formats.md)."""
    t = src.get(d, "sixdof_sensors", dict, default={})
    src.check_keys(t, {"rate_hz", *CHANNELS}, "sixdof_sensors")
    rate = _ranged(src, t, "rate_hz", 0.1, 1000.0, "sixdof_sensors", default=50.0)
    steps = 1.0 / (rate * dt)
    if steps < 1.0 - 1e-9 or abs(steps - round(steps)) > 1e-6:
        raise src.fail(f"rate_hz = {rate:g}: the six-DOF sample interval 1/{rate:g} s is not a "
                       f"whole number of truth steps (dt_s = {dt:g} s)", "sixdof_sensors",
                       "rate_hz")  # fmt: skip
    base = SixDofSensorConfig().channels
    channels = {}
    for name in CHANNELS:
        if name not in t:
            continue
        c = src.get(t, name, dict, "sixdof_sensors")
        unit, factor = FILE_UNITS[CHANNEL_UNITS[name]]
        keys = {f"sigma_{unit}": "sigma", f"bias_{unit}": "bias", f"quantum_{unit}": "quantum",
                "scale": "scale", "lag_s": "lag_s"}  # fmt: skip
        src.check_keys(c, set(keys), "sixdof_sensors", name)
        values = {}
        for key, attr in keys.items():
            if key in c:
                if attr in _CHANNEL_RANGES:
                    lo, hi = _CHANNEL_RANGES[attr]
                    values[attr] = _ranged(src, c, key, lo, hi, "sixdof_sensors", name)
                    continue
                top = _CHANNEL_LIMITS[CHANNEL_UNITS[name]] / factor  # in the file's unit
                lo = -top if attr == "bias" else 0.0
                values[attr] = _ranged(src, c, key, lo, top, "sixdof_sensors", name) * factor
        ch = replace(base[name], **values)
        channels[name] = ch
    return SixDofSensorConfig(rate, channels)


def _validity(src: TomlSource, sx: dict) -> dict:
    """The six-DOF validity envelope keys of [sixdof] (degrees in the file)."""
    base = SixDofSpec()
    out = {}
    for key, attr, hi in (("bank_limit_deg", "bank_limit", 180.0),
                           ("beta_limit_deg", "beta_limit", 90.0),
                           ("rate_limit_dps", "rate_limit", 1000.0)):  # fmt: skip
        v = _positive(src, sx, key, "sixdof", default=math.degrees(getattr(base, attr)))
        if v > hi:
            raise src.fail(f"{key} = {v:g}: expected 0..{hi:g}", "sixdof", key)
        out[attr] = math.radians(v)
    if "alpha_limits_deg" in sx:
        lim = src.get(sx, "alpha_limits_deg", list, "sixdof")
        if (len(lim) != 2 or not all(isinstance(v, int | float) and math.isfinite(v) for v in lim)
                or not -90.0 <= lim[0] < lim[1] <= 90.0):  # fmt: skip
            raise src.fail(f"alpha_limits_deg = {lim}: expected [low, high] degrees with "
                           "-90 <= low < high <= 90", "sixdof", "alpha_limits_deg")  # fmt: skip
        out["alpha_limits"] = (math.radians(lim[0]), math.radians(lim[1]))
    return out


def default_inputs(scn: Scenario, speed: float, throttle: float,
                   alpha: float | None = None) -> InputSchedule:  # fmt: skip
    """The scenario's inputs, generating the information-enhancing design if asked — around
    ``alpha`` (rad; None: the scenario's base α), with its added components."""
    if scn.inputs is None:
        return information_enhancing(scn.alpha0 if alpha is None else alpha, throttle, speed,
                                     scn.inputs_added)  # fmt: skip
    if scn.inputs.eta is None:
        return replace(scn.inputs, eta=Channel(throttle))
    return scn.inputs


def run_duration(scn: Scenario, speed: float) -> float:
    return scn.duration if scn.duration is not None else phugoid_period(speed)


# -- helpers -----------------------------------------------------------------------------
def _resolve_path(src: TomlSource, text: str, *key: str) -> Path:
    """A geometry: a built-in name, or a file relative to the scenario file's folder."""
    try:
        return geometry_path(text, base=src.path.parent)
    except InputError as exc:
        raise src.fail(f"{exc.reason} (paths are relative to the scenario file)", *key) from None


def _num(src, t, key, *p, default=...):
    v = src.get(t, key, float, *p, default=default)
    if v is default and default is not ...:
        return v
    if not math.isfinite(v):
        raise src.fail(f"{key} = {v}: expected a finite number", *p, key)
    return float(v)


def _positive(src, t, key, *p, default=...):
    v = _num(src, t, key, *p, default=default)
    if not v > 0:
        raise src.fail(f"{key} = {v}: expected a positive number", *p, key)
    return v


def _ranged(src, t, key, lo, hi, *p, default=...):
    v = _num(src, t, key, *p, default=default)
    if v is default and default is not ...:
        return v
    if not lo <= v <= hi:
        raise src.fail(f"{key} = {v:g}: expected {lo:g}..{hi:g}", *p, key)
    return v


def _nonneg(src, t, key, *p, default=...):
    v = _num(src, t, key, *p, default=default)
    if v < 0:
        raise src.fail(f"{key} = {v}: expected a number >= 0", *p, key)
    return v


def _channel(src, t, *p, angle: bool) -> Channel:
    """One input channel; its largest excursion |base| + Σ|amplitude| + Σ|step| stays within
    the channel's limit (:data:`INPUT_LIMITS_DEG`; throttle 0..1.5)."""
    channel = _channel_table(src, t, *p, angle=angle)
    reach = channel.reach
    name = p[-1]
    if angle:
        limit = INPUT_LIMITS_DEG.get(name, 80.0)
        if math.degrees(reach) > limit:
            raise src.fail(f"the {name} channel reaches {_reach(math.degrees(reach))} deg: "
                           f"expected at most {limit:g} deg (base + amplitudes + steps)",
                           *p)  # fmt: skip
    elif reach > 1.5:
        raise src.fail(f"the {name} channel reaches {reach:g}: expected at most 1.5 "
                       "(base + amplitudes + steps)", *p)  # fmt: skip
    return channel


def _reach(deg: float) -> str:
    """A channel's reach (deg) as its error shows it: one decimal, a huge one in powers of ten
    (amplitude_deg = 1e308 is not written out in 309 digits)."""
    return f"{deg:.1f}" if abs(deg) < 1e6 else f"{deg:.3g}"


def _channel_keys(src, t, keys: set[str], *p, angle: bool) -> None:
    """The keys of a channel, sinusoid or step table (``keys``: their plain names): an angle
    channel's values in degrees (``base_deg``, ``amplitude_deg``, ``size_deg``), the
    throttle's plain; a value in the other unit is an error at its line, not ignored
    beside the one read."""
    for key in t:
        plain = key.removesuffix("_deg")
        if plain in _VALUES and plain in keys and (key == plain) == angle:
            why = "angles are given in degrees" if angle else "the throttle is a fraction"
            raise src.fail(f"{key} in {'.'.join(str(k) for k in p)}: {why}: use "
                           f"{plain + '_deg' if angle else plain}", *p, key)  # fmt: skip
    src.check_keys(t, {f"{k}_deg" if angle and k in _VALUES else k for k in keys}, *p)


def _channel_table(src, t, *p, angle: bool) -> Channel:
    if not isinstance(t, dict):
        raise src.fail("expected a table", *p)
    _channel_keys(src, t, _CHANNEL, *p, angle=angle)
    scale = math.radians(1.0) if angle else 1.0
    bkey = "base_deg" if angle else "base"
    base = _num(src, t, bkey, *p, default=0.0 if angle else 1.0) * scale
    sines = []
    for i, s in enumerate(src.get(t, "sinusoids", list, *p, default=[])):
        q = (*p, "sinusoids", i)
        if not isinstance(s, dict):
            raise src.fail("each sinusoid is an inline table", *p, "sinusoids")
        _channel_keys(src, s, _SINE, *q, angle=angle)
        akey = "amplitude_deg" if angle else "amplitude"
        sines.append(
            Sinusoid(
                _num(src, s, akey, *q) * scale,
                _ranged(src, s, "period_s", 1e-3, 1e7, *q),
                math.radians(_num(src, s, "phase_deg", *q, default=0.0)),
                _ranged(src, s, "start_s", 0.0, 1e7, *q, default=0.0),
            )
        )
    steps = []
    for i, s in enumerate(src.get(t, "steps", list, *p, default=[])):
        q = (*p, "steps", i)
        if not isinstance(s, dict):
            raise src.fail("each step is an inline table", *p, "steps")
        _channel_keys(src, s, _STEP, *q, angle=angle)
        skey = "size_deg" if angle else "size"
        steps.append(Step(_ranged(src, s, "time_s", 0.0, 1e7, *q),
                          _num(src, s, skey, *q) * scale))  # fmt: skip
    return Channel(base, tuple(sines), tuple(steps))


def _f3_aircraft(src: TomlSource, fields: dict[str, Any]) -> tuple[float, float] | None:
    """What F3's force and moment defaults are scaled to (docs/sixdof-estimation.md,
    "Scaled to the aircraft"): the six-DOF aircraft's mass — ``[aircraft] mass_kg``, which
    a run checks against the JSBSim model's to 1 %, else the model's at the initial
    condition — and the placed deck's reference span (m). None without a six-DOF truth
    (F3 is refused then) or an F3 or F4 [[filter]] (nothing to scale)."""
    filters = src.data.get("filter", [])
    if (
        fields["sixdof"] is None
        or not isinstance(filters, list)
        or not any(
            isinstance(f, dict) and f.get("formulation") in SIXDOF_FORMULATIONS for f in filters
        )
    ):
        return None
    geom = load_geometry(fields["geometry"], fields["missing_airfoils"])  # its own error
    return fields["mass"], place_geometry(geom, *fields["placement"]).reference.span


def _f3_defaults(src: TomlSource, f: dict, p: tuple,
                 aircraft: tuple[float, float] | None) -> SixDofFilterSettings:  # fmt: skip
    """F3's defaults for a [[filter]]: the transport's (:data:`DEFAULT_SETTINGS`) scaled to
    ``aircraft`` unless its ``scale_to_aircraft = false``."""
    base = DEFAULT_SETTINGS["F3"]
    if aircraft is None or not src.get(f, "scale_to_aircraft", bool, *p, default=True):
        return base
    return scaled_sixdof_settings(base, *aircraft)


def _f3_filter(src: TomlSource, f: dict, p: tuple,
               aircraft: tuple[float, float] | None) -> FilterSpec:  # fmt: skip
    """An F3 [[filter]]: its tuning keys (:class:`SixDofFilterSettings` field names), each
    not given the aircraft-scaled default (:func:`_f3_defaults`)."""
    src.check_keys(f, _F3, *p)
    base = _f3_defaults(src, f, p, aircraft)
    values = {k: _ranged(src, f, k, lo, hi, *p) for k, (lo, hi) in _F3_RANGES.items() if k in f}
    substeps = src.get(f, "substeps", int, *p, default=base.substeps)
    if not 1 <= substeps <= MAX_SUBSTEPS:
        raise src.fail(f"substeps = {substeps}: expected 1..{MAX_SUBSTEPS}", *p, "substeps")
    for key in _F3_FLAGS:
        values[key] = src.get(f, key, bool, *p, default=getattr(base, key))
    settings: SixDofFilterSettings = replace(base, substeps=substeps, **values)
    _warn_inert_f3_keys(src, f, p, settings)
    return FilterSpec(
        label=src.get(f, "label", str, *p, default="F3"),
        formulation="F3",
        method="exact",
        settings=settings,
        theta0=_ranged(src, f, "theta0", 0.0, 1e6, *p, default=0.0),
        prior=_filter_prior(src, f, p),
    )


# F3 keys that act only through another setting (docs/sixdof-estimation.md, "Tuning"): the
# change detector's (every reset and what it holds), the bank detector's and the flow-angle
# corrections'
_F3_BANK_KEYS = ("bank_threshold", "bank_warmup_s", "bank_drift_per_s", "bank_armed_fraction",
                 "rewind_s")  # fmt: skip
_F3_DETECT_KEYS = ("detect_tau_s", "baseline_tau_s", "detect_ratio", "holdoff_s", "sigma_reset",
                   "bank_detect", "hold_effectiveness_at_change", "hold_affected_effectiveness",
                   "hold_angle_at_change", *_F3_BANK_KEYS)  # fmt: skip
_F3_ANGLE_KEYS = ("sigma0_angle", "q_angle", "angle_in_turbulence", "hold_angle_at_change")


def _warn_inert_f3_keys(src: TomlSource, f: dict, p: tuple, s: SixDofFilterSettings) -> None:
    """An InputWarning at the line of each key of an F3 [[filter]] that its other settings
    make change nothing — a number given, or a switch turned on: the detector's keys with
    ``detect = false`` (no change is detected, so nothing is reset, held or rewound), the
    bank detector's with ``bank_detect = false``, the flow-angle corrections' with
    ``angle_corrections = false``. A warning, not an error: a campaign may vary the switch
    under a file that sets the keys."""
    rules = []
    if not s.detect:
        rules.append((_F3_DETECT_KEYS, "detect = false: no change is detected"))
    elif not s.bank_detect:
        rules.append((_F3_BANK_KEYS, "bank_detect = false: the bank detector is off"))
    if not s.angle_corrections:
        rules.append((_F3_ANGLE_KEYS, "angle_corrections = false: the filter has no flow-angle "
                                      "corrections"))  # fmt: skip
    label = f.get("label", "F3")
    warned = set()
    for keys, why in rules:
        for key in keys:
            if key in f and f[key] is not False and key not in warned:
                warned.add(key)
                message = f"filter {label!r}: {key} changes nothing with {why}"
                warnings.warn(InputWarning(message, src.path, src.line_of(*p, key)), stacklevel=2)


def _f4_filter(src: TomlSource, f: dict, p: tuple,
               aircraft: tuple[float, float] | None) -> FilterSpec:  # fmt: skip
    """An F4 [[filter]]: its settings (:class:`IdentifierSettings` field names); its
    reference filter takes F3's aircraft-scaled defaults (:func:`_f3_defaults`)."""
    base = replace(DEFAULT_SETTINGS["F4"], reference=_f3_defaults(src, f, p, aircraft))
    values = {k: _ranged(src, f, k, lo, hi, *p) for k, (lo, hi) in _F4_RANGES.items() if k in f}
    for key, (ok, may_be_empty, expected) in _F4_LISTS.items():
        if key not in f:
            continue
        items = src.get(f, key, list, *p)
        if (not items and not may_be_empty) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and ok(v) for v in items
        ):
            raise src.fail(f"{key} = {items!r}: expected {expected}", *p, key)
        if len(set(items)) != len(items):  # a repeated size or blend: its members twice
            raise src.fail(f"{key} = {items!r}: a value is listed twice (expected {expected}, "
                           "each once)", *p, key)  # fmt: skip
        values[key] = tuple(float(v) for v in items)
    values.update({k: src.get(f, k, bool, *p) for k in _F4_FLAGS if k in f})
    if "prior_share" in f:
        share = src.get(f, "prior_share", str, *p)
        if share not in PRIOR_SHARES:
            raise src.fail(f"prior_share = {share!r}: expected one of {', '.join(PRIOR_SHARES)}",
                           *p, "prior_share")  # fmt: skip
        values["prior_share"] = share
    ref, ref_values = base.reference, {}
    if "vane_gusts" in f or "vane_gust_error" in f:
        ref_values["vane_gusts"] = src.get(f, "vane_gusts", bool, *p, default=ref.vane_gusts)
        ref_values["vane_gust_error"] = _ranged(src, f, "vane_gust_error", 0.0, 1.0, *p,
                                                default=ref.vane_gust_error)  # fmt: skip
    if "angle_corrections" in f:
        ref_values["angle_corrections"] = src.get(f, "angle_corrections", bool, *p)
    if ref_values:
        values["reference"] = replace(ref, **ref_values)
    settings = replace(base, **values)
    replays = settings.refine_hole_chord_offsets or settings.rescore_from_change
    if replays and settings.refine_buffer_s == 0.0:
        raise src.fail("refine_buffer_s = 0 leaves the refinement and the rescoring no samples "
                       "to replay: give it seconds, or turn them off (refine_hole_chord_offsets "
                       "= [], rescore_from_change = false)", *p, "refine_buffer_s")  # fmt: skip
    return FilterSpec(
        label=src.get(f, "label", str, *p, default="F4"),
        formulation="F4",
        method="exact",
        settings=settings,
        prior=_filter_prior(src, f, p),
    )


def _plugin_filter(src: TomlSource, f: dict, p: tuple) -> FilterSpec:
    """A [[filter]] whose formulation is not a built-in: a ``python:`` path or an entry
    point (docs/estimator-interface.md, "Your own estimator"). Its ``python_path``
    (a folder or a list of them, relative to the scenario file) and the scenario's folder
    are searched first; every other key but ``label`` and ``prior`` is its settings'."""
    form = f["formulation"]
    base = src.path.resolve().parent
    extra = src.get(f, "python_path", (str, list), *p, default=[])
    extra = [extra] if isinstance(extra, str) else extra
    folders = []
    for rel in extra:
        if not isinstance(rel, str):
            raise src.fail(f"python_path: expected a folder or a list of folders, got {rel!r}",
                           *p, "python_path")  # fmt: skip
        folder = (base / rel).resolve()
        if not folder.is_dir():
            raise src.fail(f"python_path {rel!r}: no such folder ({folder})", *p, "python_path")
        folders.append(folder)
    folders.append(base)
    try:
        plugin = resolve_plugin(form, folders, FORMULATIONS)
        settings = build_settings(plugin, f)
    except PluginError as exc:
        raise src.fail(str(exc), *p, *((exc.key,) if exc.key else ())) from None
    label = src.get(f, "label", str, *p, default=form.rsplit(":", 1)[-1])
    return FilterSpec(label=label, formulation=form, settings=settings,
                      prior=_filter_prior(src, f, p), plugin=plugin)  # fmt: skip


def _filter_prior(src: TomlSource, f: dict, p: tuple) -> PriorSpec | None:
    """A [[filter]]'s own ``prior = {...}`` (None: it is told the scenario's [prior])."""
    return _prior(src, src.data, *p, "prior") if "prior" in f else None


def _filter(src: TomlSource, f, i: int, rings_default: int,
            aircraft: tuple[float, float] | None) -> FilterSpec:  # fmt: skip
    p = ("filter", i)
    if not isinstance(f, dict):
        raise src.fail("each [[filter]] must be a table", *p)
    form = src.get(f, "formulation", str, *p)
    if form not in FORMULATIONS:
        return _plugin_filter(src, f, p)
    src.check_keys(f, {"F3": _F3, "F4": _F4}.get(form, _FILTER), *p)
    if form == "F3":
        return _f3_filter(src, f, p, aircraft)
    if form == "F4":
        return _f4_filter(src, f, p, aircraft)
    method = src.get(f, "method", str, *p, default="dvlm")
    if method not in FILTER_METHODS:
        raise src.fail(f"method {method!r}: expected one of {', '.join(FILTER_METHODS)}", *p,
                       "method")  # fmt: skip
    base = DEFAULT_SETTINGS[form]  # the formulation's defaults, any key overridden
    settings = replace(
        base,
        q_param=_ranged(src, f, "q_param", 0.0, 1e6, *p, default=base.q_param),
        leakage=_ranged(src, f, "leakage", 0.0, 1e3, *p, default=base.leakage),
        sigma0_param=(
            _ranged(src, f, "sigma0_param", 1e-9, 1e6, *p)
            if "sigma0_param" in f
            else base.sigma0_param
        ),
        substeps=src.get(f, "substeps", int, *p, default=base.substeps),
        nis_limit=_ranged(src, f, "nis_limit", 1e-3, 1e12, *p, default=base.nis_limit),
    )
    if not 1 <= settings.substeps <= MAX_SUBSTEPS:
        raise src.fail(f"substeps = {settings.substeps}: expected 1..{MAX_SUBSTEPS}", *p,
                       "substeps")  # fmt: skip
    rings = src.get(f, "rings", int, *p, default=rings_default)
    if not 1 <= rings <= MAX_RINGS:
        raise src.fail(f"rings = {rings}: expected 1..{MAX_RINGS}", *p, "rings")
    sweeps = src.get(f, "sweeps", int, *p, default=0)
    if not 0 <= sweeps <= MAX_SWEEPS:
        raise src.fail(f"sweeps = {sweeps}: expected 0..{MAX_SWEEPS}", *p, "sweeps")
    theta0 = _ranged(src, f, "theta0", 0.0, 1e6, *p, default=0.0)
    if form != "F2" and "theta0" in f:
        raise src.fail("theta0 applies to F2 only", *p, "theta0")
    return FilterSpec(
        label=src.get(f, "label", str, *p, default=form),
        formulation=form,
        method=method,
        rings=rings,
        sweeps=sweeps,
        settings=settings,
        theta0=theta0,
        prior=_filter_prior(src, f, p),
    )
