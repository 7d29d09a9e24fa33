"""The flight envelope of a scenario's aircraft, undamaged and damaged, and the live envelope
of what each damage-size filter estimates during a run (docs/envelope.md).

The fast model (:mod:`testbed.flight.trim_model`) needs the airframe lattice, a keep-mask
and the aircraft's thrust, mass and gravity at the altitude; those come once from the
scenario's JSBSim model (:func:`flight_environment`, cached per process like the VLM
system). A damage-size filter's θ (panels along the damage's growth ordering) is a
configuration on the filters' lattice (:meth:`~testbed.flight.trim_model.TrimModel.
at_damage_size`); the reference is the true damage on the same lattice, so the live
errors measure the estimate, not the lattice (the truth lattice's envelope is reported
beside them as the model's own error).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from testbed.common.errors import InputError, InputWarning
from testbed.damage.descriptions import Damage, DamageError, ResolvedDamage
from testbed.experiment.scenario import EnvelopeSpec, Scenario
from testbed.flight.airframe import AirframeAero, DamageSizeAirframe, ProfileModel
from testbed.flight.envelope import (
    Envelope,
    EnvelopeConfig,
    EnvelopePoints,
    envelope,
    envelope_points,
)
from testbed.flight.jsbsim_host import ModelRef
from testbed.flight.trim_model import (
    THRUST_SPEEDS,
    FlightEnvironment,
    StallModel,
    TrimModel,
    environment_from_host,
    thrust_table_speeds,
)
from testbed.vlm.system import VLMSystem

LIVE_THETA_TOL = 0.02  # panels: a filter's θ within this of the last refresh's reuses it
# the live refresh: 13 speeds 50..235 (15.4 m/s apart) and 10 halvings — limits to 0.015 m/s
# and 0.005° (the whole envelope: 24 speeds, 20 halvings)
LIVE_CONFIG = EnvelopeConfig(speeds=tuple(np.linspace(50.0, 235.0, 13).tolist()), bisections=10)
POINT_KEYS = ("v_min_mps", "v_min_aero_mps", "v_min_control_mps", "bank_max_left_deg",
              "bank_max_right_deg", "climb_angle_deg", "climb_rate_mps")  # fmt: skip


@lru_cache(maxsize=16)
def flight_environment(aircraft: str | ModelRef, altitude: float,
                       ref_point: tuple[float, float, float],
                       speeds: tuple[float, ...] = tuple(THRUST_SPEEDS.tolist())
                       ) -> FlightEnvironment:  # fmt: skip
    """The trim's environment of JSBSim model ``aircraft`` (a built-in's name, or a model
    and its control bindings) at ``altitude`` (m), its thrust table at the speed nodes
    ``speeds`` (m/s TAS; those trims at a range of speeds need:
    :func:`~testbed.flight.trim_model.thrust_table_speeds`), measured once per process
    (:func:`~testbed.flight.trim_model.environment_from_host`; a fresh JSBSim instance, so
    a flying one is not disturbed)."""
    ref = aircraft if isinstance(aircraft, ModelRef) else ModelRef(aircraft)
    env = environment_from_host(ref.open(), np.array(ref_point), altitude,
                                speeds=np.array(speeds))  # fmt: skip
    t = env.thrust
    full = t.thrust[:, int(np.argmax(t.throttles))]
    if not np.any(full > 0.0):  # (a piston's full-rich mixture high up: JSBSim's c172p)
        warnings.warn(InputWarning(
            f"the JSBSim model {ref.name!r}: the engines' full-throttle thrust at {altitude:.0f}"
            f" m is not positive at any speed of the thrust table ({t.speeds[0]:g} to "
            f"{t.speeds[-1]:g} m/s TAS; at most {np.nanmax(full, initial=-np.inf):.0f} N):"
            " level flight there needs more than full throttle, the envelope's minimum "
            "speed 'no level flight' (limited by 'thrust', or 'no trim' where the thrust "
            "does not grow with the throttle) (docs/aircraft.md, step 1)"),
            stacklevel=2)  # fmt: skip
    return env


def _environment(aircraft: str | ModelRef, altitude: float, aero: AirframeAero,
                 speeds: list[float]) -> FlightEnvironment:  # fmt: skip
    """:func:`flight_environment` for trims at ``speeds`` (m/s TAS): a propeller's table
    costs about 50 ms a node (the governor marched to its steady speed at each throttle),
    so a table spans only the nodes the speeds asked about need (docs/envelope.md), and
    asks that need the same nodes share one."""
    nodes = thrust_table_speeds(min(speeds), max(speeds))
    return flight_environment(aircraft, float(altitude), tuple(aero.system.ref_point.tolist()),
                              tuple(nodes.tolist()))  # fmt: skip


def _with_lost_mass(env: FlightEnvironment, aero: AirframeAero, kept: np.ndarray,
                    areal_mass: float) -> FlightEnvironment:  # fmt: skip
    """``env`` less the removed planform's mass (kg/m²; 0: none), ``kept`` the panels'
    kept fractions, the removed part a point mass at its area centroid (as the six-DOF run
    removes it, :meth:`~testbed.flight.sixdof.SixDofAircraft.set_damage`)."""
    from testbed.flight.rigid_body import structural_to_body  # noqa: PLC0415

    la = aero.system.lattice
    w = (1.0 - np.asarray(kept, dtype=float)) * la.area
    if areal_mass <= 0.0 or w.sum() <= 0.0:
        return env
    centroid = (w @ la.centroid) / w.sum()
    # the body-axis position from the CG: the reference arm plus the centroid's offset
    r = env.body.ref_arm + structural_to_body(centroid - aero.system.ref_point)
    return env.without_mass(areal_mass * float(w.sum()), r)


@dataclass
class EnvelopeStudy:
    """The envelope of an aircraft at one altitude, undamaged and (optionally) damaged:
    what ``testbed envelope`` prints and plots."""

    name: str
    altitude: float
    undamaged: Envelope
    damaged: Envelope | None = None
    damage_label: str = ""

    def summary(self) -> dict:
        out = {"name": self.name, "altitude_m": self.altitude,
               "undamaged": self.undamaged.summary()}  # fmt: skip
        if self.damaged is not None:
            out["damaged"] = self.damaged.summary()
            out["damage"] = self.damage_label
        return out

    def plot(self, path: str | Path) -> Path:
        """Speed against maximum bank (each side) and against climb angle, undamaged and
        damaged (:func:`plot_envelopes`)."""
        cases = {"undamaged": self.undamaged}
        if self.damaged is not None:
            cases[f"damaged ({self.damage_label})"] = self.damaged
        return plot_envelopes(cases, f"{self.name}, {self.altitude:.0f} m", path)


def plot_envelopes(cases: dict[str, Envelope], title: str, path: str | Path) -> Path:
    """One figure of several envelopes: true airspeed against the maximum bank of a steady
    level turn (right up, left down) and against the full-throttle climb angle, each
    case's minimum speed dotted."""
    from testbed.experiment.plots import save_figure, subplots  # noqa: PLC0415

    fig, axs = subplots(1, 2, figsize=(12, 5))
    colours = ["k", "tab:red", "tab:blue", "tab:green", "tab:purple"]
    for (label, env), colour in zip(cases.items(), colours * 4, strict=False):
        m = env.trim_map
        axs[0].plot(m.speed_mps, m.bank_max_right_deg, "-", color=colour, label=f"{label}")
        axs[0].plot(m.speed_mps, -m.bank_max_left_deg, "--", color=colour)
        axs[1].plot(m.speed_mps, m.climb_angle_deg, "-", color=colour, label=label)
        for ax in axs:
            ax.axvline(env.points.v_min, color=colour, lw=0.8, ls=":")
    axs[0].set_ylabel("max bank, level turn [deg]: right > 0 (solid), left < 0 (dashed)")
    axs[1].set_ylabel("full-throttle climb angle [deg]")
    for ax in axs:
        ax.set_xlabel("true airspeed [m/s]  (dotted: minimum speed)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"Flight envelope — {title}")
    return save_figure(fig, Path(path))


def _stall(spec: EnvelopeSpec | None) -> StallModel:
    if spec is None:
        return StallModel()
    return StallModel(cl_max=dict(spec.cl_max or {}), chord=spec.stall_chord)


def scenario_damage(scn: Scenario, damage: Damage | None) -> Damage | None:
    """The damage a scenario's aircraft has: ``damage`` if given, else the scenario's —
    none if its onset is "never" (the filters' hypothesis only: nothing is damaged)."""
    if damage is not None:
        return damage
    return scn.damage if math.isfinite(scn.damage_onset) else None


def scenario_configuration(
    scn: Scenario, damage: Damage | None, lattice: str
) -> tuple[VLMSystem, np.ndarray | None]:
    """A six-DOF scenario's airframe system and the 0-based panels ``damage`` removes
    (None without a damage): on the filters' lattice (``lattice="filters"``, the damage
    resolved there) or on the truth's finer one (``"truth"``: resolved on the filters'
    lattice and carried over by its cells, as the six-DOF truth carries it)."""
    from testbed.experiment.truth import _truth_lattice, shared_system  # noqa: PLC0415

    if lattice not in ("filters", "truth"):
        raise InputError(f"lattice {lattice!r}: expected 'filters' or 'truth'")
    system = shared_system(scn.geometry, (1, 1), None, scn.placement, scn.missing_airfoils)
    resolved = None
    if damage is not None:
        try:
            resolved = damage.resolve(system.lattice)
        except DamageError as exc:
            raise InputError(f"damage: {exc.reason}", scn.source) from None
    if lattice == "truth":
        system, removed = _truth_lattice(scn, system, resolved, None)
        return system, None if resolved is None else removed
    return system, None if resolved is None else resolved.removed


def scenario_envelope(
    scn: Scenario,
    *,
    damage: Damage | None = None,
    altitude: float | None = None,
    config: EnvelopeConfig | None = None,
    lattice: str = "filters",
    stall: StallModel | None = None,
) -> EnvelopeStudy:
    """The envelope of a six-DOF scenario's aircraft (module docstring) at ``altitude`` (m;
    default the scenario's), undamaged and with ``damage`` (default the scenario's, none
    with ``onset_s = "never"``; resolved on the filters' lattice), on the filters' lattice
    or (``lattice="truth"``) on the truth's finer one with the damage carried over as the
    six-DOF truth carries it; bank and climb at the scenario's speed; the scenario's
    ``[envelope]`` stall settings (unless ``stall`` is given) and mass loss apply."""
    if scn.sixdof is None:
        raise InputError("the envelope needs a six-DOF scenario (a [sixdof] table names the "
                         "JSBSim model whose thrust and mass it uses)", scn.source)  # fmt: skip
    if lattice not in ("filters", "truth"):
        raise InputError(f"lattice {lattice!r}: expected 'filters' or 'truth'")
    dmg = scenario_damage(scn, damage)
    system, removed = scenario_configuration(scn, dmg, lattice)
    config = config or EnvelopeConfig(reference_speed=scn.speed)
    if config.speeds == EnvelopeConfig().speeds:  # the default grid: the scenario's range
        config = replace(config, speeds=tuple(np.linspace(*scn.envelope.speeds, 24).tolist()))
    study = aircraft_envelope(
        system, scn.sixdof.model, scn.altitude if altitude is None else float(altitude),
        removed=removed, config=config,
        stall=stall or _stall(scn.envelope), areal_mass=scn.sixdof.areal_mass, name=scn.name,
        profile=scn.profile,
    )  # fmt: skip
    if dmg is not None:
        study.damage_label = _damage_label(dmg, int(removed.size))
    return study


def aircraft_envelope(
    system: VLMSystem,
    aircraft: str | ModelRef,
    altitude: float,
    *,
    damage: Damage | None = None,
    removed: np.ndarray | None = None,
    config: EnvelopeConfig | None = None,
    stall: StallModel | None = None,
    areal_mass: float = 0.0,
    name: str = "",
    profile: ProfileModel | None = None,
) -> EnvelopeStudy:
    """The envelope of the airframe ``system`` flown with the thrust and mass of JSBSim
    model ``aircraft`` at ``altitude`` (m), undamaged and with ``damage`` (resolved on
    ``system``'s lattice) or the 0-based panels ``removed``; ``areal_mass`` (kg/m²): the
    removed planform's mass leaves with it (0: none); ``profile``: the airframe's
    non-lattice terms (default :class:`~testbed.flight.airframe.ProfileModel`'s). The
    lattice must be the whole aircraft: an image plane (AVL's iYsym, iZsym) is refused."""
    geom = system.lattice.geometry
    if geom.symmetry.any:
        raise InputError("the envelope needs the whole aircraft in free air: the geometry "
                         f"has an image plane (iYsym {geom.symmetry.iy}, iZsym "
                         f"{geom.symmetry.iz}); mirror a half model with --mirror-symmetry "
                         "(testbed.vlm.geometry.mirror_y_symmetry)", geom.source)  # fmt: skip
    if damage is not None and removed is not None:
        raise InputError("give damage or removed, not both")
    ref = aircraft if isinstance(aircraft, ModelRef) else ModelRef(aircraft)
    held = {c.control: c.held for c in ref.controls or () if c.held is not None}
    aero = AirframeAero(system, profile, held=held)
    cfg = config or EnvelopeConfig()
    # the map's speeds and the headline figures' (by default one of the map's)
    asked = [*cfg.speeds, *([] if cfg.reference_speed is None else [cfg.reference_speed])]
    env = _environment(ref, altitude, aero, asked)
    stall = stall or StallModel()
    clean = envelope(TrimModel(aero, np.ones(system.n, dtype=bool), env, stall), cfg)
    name = name or Path(str(geom.source or "aircraft")).stem
    label = ""
    if damage is not None:
        try:
            removed = damage.resolve(system.lattice).removed
        except DamageError as exc:
            raise InputError(f"damage: {exc.reason}", geom.source) from None
        label = _damage_label(damage, removed.size)
    if removed is None:
        return EnvelopeStudy(name, altitude, clean)
    keep = np.ones(system.n, dtype=bool)
    keep[removed] = False
    env_d = _with_lost_mass(env, aero, keep, areal_mass)
    damaged = envelope(TrimModel(aero, keep, env_d, stall), cfg)
    return EnvelopeStudy(name, altitude, clean, damaged, label or f"{removed.size} panels")


def _damage_label(damage: Damage, n: int) -> str:
    kind = type(damage).__name__
    return f"{kind}, {n} panels"


@dataclass
class _FilterTrack:
    label: str
    size: DamageSizeAirframe | None  # None: an identifier, which hands its configuration
    rows: list[list] = field(default_factory=list)
    last_theta: float = math.nan
    last: EnvelopePoints | None = None
    last_key: tuple | None = None


def _max_finite(values: pd.Series) -> float:
    """max |value| over the finite values (NaN if there are none)."""
    v = np.abs(values.to_numpy(dtype=float))
    v = v[np.isfinite(v)]
    return float(v.max()) if v.size else math.nan


class LiveEnvelope:
    """The envelope of each damage-size filter's current θ, refreshed every ``spec.every``
    s of simulated time (module docstring), against the true configuration's. Rows go to
    the tables ``envelope/<label>``."""

    COLUMNS = ["t", "theta_panels", "wall_ms",
               *[f"{k}" for k in POINT_KEYS], *[f"true_{k}" for k in POINT_KEYS]]  # fmt: skip

    def __init__(self, scn: Scenario, aero: AirframeAero, damage: ResolvedDamage,
                 truth_aero: AirframeAero, truth_keep: np.ndarray, speed: float):  # fmt: skip
        self.spec = scn.envelope
        self.config = replace(LIVE_CONFIG, speeds=tuple(np.linspace(*self.spec.speeds,
                                                                    13).tolist()))  # fmt: skip
        self.aero, self.damage, self.speed = aero, damage, float(speed)
        self.stall = _stall(self.spec)
        asked = [*self.config.speeds, self.speed]  # the refreshes' map and headline speeds
        self.env = _environment(scn.sixdof.model, scn.altitude, aero, asked)
        self.areal = scn.sixdof.areal_mass
        self.tracks: dict[str, _FilterTrack] = {}
        self.next_t = 0.0
        n = aero.system.n
        clean = np.ones(n, dtype=bool)
        keep = clean.copy()
        keep[damage.removed] = False
        self.true_points = {  # before and after the onset, on the filters' lattice
            "undamaged": self._points(TrimModel(aero, clean, self.env, self.stall)),
            "damaged": self._points(self._model(keep, None)),
        }
        # the same configuration on the truth's lattice: the model's own error
        env_t = _environment(scn.sixdof.model, scn.altitude, truth_aero, asked)
        env_t = _with_lost_mass(env_t, truth_aero, truth_keep, self.areal)
        self.truth_lattice = self._points(TrimModel(truth_aero, truth_keep, env_t, self.stall))

    def _model(self, keep: np.ndarray, blend) -> TrimModel:  # noqa: ANN001
        kept = keep.astype(float)
        if blend is not None:
            kept = (1.0 - blend[1]) * kept + blend[1] * blend[0]
        env = _with_lost_mass(self.env, self.aero, kept, self.areal)
        return TrimModel(self.aero, keep, env, self.stall, blend=blend)

    def _points(self, model: TrimModel) -> EnvelopePoints:
        return envelope_points(model, self.speed, config=self.config)

    def add_filter(self, label: str, grouped: bool) -> None:
        """Track a damage-size filter whose θ follows the damage's ordering with the
        grouped (F3) or the per-panel (F2) interpolation rule."""
        self.tracks[label] = _FilterTrack(
            label, DamageSizeAirframe(self.aero, self.damage, grouped)
        )

    def add_identifier(self, label: str) -> None:
        """Track an identifier (F4), which hands its identified configuration at each
        refresh: two keep-masks and the blend between them (docs/identification.md)."""
        self.tracks[label] = _FilterTrack(label, None)

    def due(self, t: float) -> bool:
        return bool(self.tracks) and t >= self.next_t - 1e-9

    def refresh(self, t: float, thetas: dict[str, float | tuple], damaged_now: bool,
                ) -> dict[str, list]:  # fmt: skip
        """One refresh at time t: each tracked filter's envelope at its θ (panels) — or,
        for an identifier, at its configuration (keep-mask a, keep-mask b, blend w, size in
        panels) —; returns label → row (COLUMNS)."""
        import time  # noqa: PLC0415

        self.next_t = t + self.spec.every
        true = self.true_points["damaged" if damaged_now else "undamaged"].as_dict()
        out = {}
        for label, value in thetas.items():
            tr = self.tracks[label]
            w0 = time.perf_counter()
            if tr.size is None:  # an identifier: its configuration, recomputed when it moves
                keep_a, keep_b, w, theta = value
                key = (keep_a.tobytes(), keep_b.tobytes(), round(w, 3))
                if tr.last is None or key != tr.last_key:
                    tr.last = self._points(self._model(keep_a, (keep_b, w)))
                    tr.last_key = key
            else:
                theta = value
                if tr.last is None or abs(theta - tr.last_theta) > LIVE_THETA_TOL:
                    d = tr.size.damage
                    n0, n1, w = d.interpolation(theta, tr.size.grouped)
                    tr.last = self._points(self._model(tr.size.keep(n0), (tr.size.keep(n1), w)))
                    tr.last_theta = theta
            pts = tr.last.as_dict()
            row = [t, theta, 1000.0 * (time.perf_counter() - w0),
                   *[pts[k] for k in POINT_KEYS], *[true[k] for k in POINT_KEYS]]  # fmt: skip
            tr.rows.append(row)
            out[label] = row
        return out

    def summary(self, t_converge: dict[str, float | None], after_s: float = 5.0) -> dict:
        """Per filter: the errors at the last refresh and the largest from t_converge +
        ``after_s`` on (v_min in % of the true, bank and climb angle in deg); the true
        configuration's figures on both lattices."""
        out: dict = {
            "every_s": self.spec.every,
            "speed_mps": self.speed,
            "true": self.true_points["damaged"].as_dict(),
            "true_undamaged": self.true_points["undamaged"].as_dict(),
            "truth_lattice": self.truth_lattice.as_dict(),
            "filters": {},
        }
        for label, tr in self.tracks.items():
            if not tr.rows:
                continue
            f = pd.DataFrame(tr.rows, columns=self.COLUMNS)
            err = pd.DataFrame({
                "v_min_pct": 100.0 * (f.v_min_mps - f.true_v_min_mps) / f.true_v_min_mps,
                "bank_left_deg": f.bank_max_left_deg - f.true_bank_max_left_deg,
                "bank_right_deg": f.bank_max_right_deg - f.true_bank_max_right_deg,
                "climb_deg": f.climb_angle_deg - f.true_climb_angle_deg,
            })  # fmt: skip
            tc = t_converge.get(label)
            late = f.t >= (tc + after_s) if tc is not None else np.zeros(len(f), dtype=bool)
            entry = {"final": {k: float(err[k].iloc[-1]) for k in err},
                     "t_from_s": None if tc is None else tc + after_s,
                     "refreshes": int(len(f)), "wall_ms_mean": float(f.wall_ms.mean())}  # fmt: skip
            # an error is NaN where one side has no figure (e.g. no steady flight at the
            # speed): the largest finite one is reported, with the count of such refreshes
            entry["max_abs_after_converged"] = (
                {k: _max_finite(err[k][late]) for k in err} if late.any() else None
            )
            entry["undefined_after_converged"] = int(err[late].isna().any(axis=1).sum())
            out["filters"][label] = entry
        return out

    def frames(self) -> dict[str, pd.DataFrame]:
        return {k: pd.DataFrame(tr.rows, columns=self.COLUMNS) for k, tr in self.tracks.items()}
