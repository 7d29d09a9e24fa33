"""Which class implements each formulation, and the one factory the run loop calls
(:func:`build_estimator`): the loop never branches on a formulation
(docs/estimator-interface.md)."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from testbed.common.errors import InputError, InputWarning
from testbed.estimation.builtin import PointMassEstimator, SixDofEstimator
from testbed.estimation.factory import FilterModel, FilterSpec, SixDofFilterModel
from testbed.estimation.identifier import DamageIdentifier, describe, off_every_chord
from testbed.estimation.interface import Estimator, PluginContext
from testbed.estimation.plugins import resolved_settings
from testbed.estimation.prior import PriorSpec
from testbed.estimation.sensors import MEASUREMENT_NAMES
from testbed.estimation.sixdof_sensors import CHANNELS


@dataclass(frozen=True)
class EstimationContext:
    """What a run offers its estimators: the point-mass filters' model of the aircraft
    (:class:`FilterModel`: lattice, the damage they are told, mass and thrust), F3's
    (:class:`SixDofFilterModel`; None without the six-DOF truth) and the point-mass
    stream's noise covariance R (Eq. 5 order, SI²) and the prior the damage came from."""

    pointmass: FilterModel | None
    sixdof: SixDofFilterModel | None
    R: np.ndarray
    prior: PriorSpec = PriorSpec()  # what the estimator was told (its model's damage)
    sensors_dt: float = 0.0  # the point-mass stream's sample interval (s; 0: unknown)


def _located(spec: FilterSpec, model: FilterModel | SixDofFilterModel | None) -> None:
    """InputError unless the estimator's model is told where the damage is."""
    if model is not None and model.damage is None:
        raise InputError(f"filter {spec.label!r} ({spec.formulation}): estimators need a damage "
                         "location (a [damage] table, or a [prior] that gives one)")  # fmt: skip


def _point_mass(spec: FilterSpec, ctx: EstimationContext) -> Estimator:
    _located(spec, ctx.pointmass)
    return PointMassEstimator(spec, ctx.pointmass, ctx.R)


def _sixdof_model(spec: FilterSpec, ctx: EstimationContext) -> SixDofFilterModel:
    """The six-DOF model, or an InputError: the formulation needs the six-DOF truth."""
    if ctx.sixdof is None:
        raise InputError(f"filter {spec.label!r}: formulation {spec.formulation} needs the "
                         "six-DOF truth and its sensors (a [sixdof] table)")  # fmt: skip
    return ctx.sixdof


def _sixdof(spec: FilterSpec, ctx: EstimationContext) -> Estimator:
    model = _sixdof_model(spec, ctx)
    _located(spec, model)
    return SixDofEstimator(spec, model)


def _identifier(spec: FilterSpec, ctx: EstimationContext) -> Estimator:
    model = _sixdof_model(spec, ctx)
    for key in ("hole_chord_offsets", "refine_hole_chord_offsets"):
        offsets = getattr(spec.settings, key)
        if offsets and off_every_chord(model.aero.system.lattice, offsets):
            raise InputError(f"filter {spec.label!r}: {key} = {list(offsets)} put no hole "
                             "centre on any surface's chord (offsets from mid chord, in "
                             "chordwise panels): they would add no hole to its bank")  # fmt: skip
    est = DamageIdentifier(spec.label, model, spec.settings, ctx.prior)
    if not any(h.kind == "hole" for h in est.hyps):
        warnings.warn(InputWarning(f"filter {spec.label!r}: no hole of hole_sizes = "
                                   f"{list(spec.settings.hole_sizes)} fits this lattice (each "
                                   "would cut a whole chord or notch a tip): its bank has no "
                                   "holes"), stacklevel=2)  # fmt: skip
    return est


def plugin_context(spec: FilterSpec, ctx: EstimationContext) -> PluginContext:
    """What a plugin is told of the run (:class:`PluginContext`): the six-DOF model's
    body and sensors if there is a six-DOF truth, else the point-mass model's mass; the
    damage its prior tells it (:func:`~testbed.estimation.identifier.describe`)."""
    six, pm = ctx.sixdof, ctx.pointmass
    system = six.aero.system if six is not None else pm.system
    told_damage = (six or pm).damage
    told = describe(told_damage, system.lattice)
    if told_damage is not None:
        told["size_panels"] = int(told_damage.ordering.size)
    rates = {"pointmass": float(1.0 / ctx.sensors_dt)} if ctx.sensors_dt else {}
    channels: dict[str, tuple[str, ...]] = {"pointmass": MEASUREMENT_NAMES}
    body = None
    if six is not None:
        rates["sixdof"] = float(six.sensors.rate_hz)
        channels["sixdof"] = CHANNELS
        body = six.body
    return PluginContext(
        rates_hz=rates, channels=channels,
        mass_kg=float(body.mass) if body is not None else float(pm.airframe.mass),
        inertia_kgm2=None if body is None else body.inertia.copy(),
        ref_arm_m=None if body is None else body.ref_arm.copy(),
        thrust_arm_m=None if body is None else body.thrust_arm.copy(),
        s_ref_m2=float(system.sref), b_ref_m=float(system.bref), c_ref_m=float(system.cref),
        told=told,
    )  # fmt: skip


def _plugin(spec: FilterSpec, ctx: EstimationContext) -> Estimator:
    """A plugin estimator (docs/estimator-interface.md, "Your own estimator"): built as
    ``Class(label, settings, context)``; whatever it raises becomes an InputError naming
    its label and class, before the run starts."""
    plugin = spec.plugin
    if plugin.stream == "sixdof":
        _sixdof_model(spec, ctx)
    if spec.needs_location:
        _located(spec, ctx.sixdof if plugin.stream == "sixdof" else ctx.pointmass)
    try:
        est = plugin.cls(spec.label, spec.settings, plugin_context(spec, ctx))
    except (Exception, SystemExit) as exc:  # noqa: BLE001 — the plugin's own failure, reported as input
        raise InputError(f"filter {spec.label!r} ({plugin.provider}): its construction "
                         f"failed: {type(exc).__name__}: {exc}") from None  # fmt: skip
    # what the loop and the summary need of it, whatever it set itself: its log is the
    # generic one of its reports (docs/estimator-interface.md, "Your own estimator")
    try:
        est.label, est.formulation, est.log_kind = spec.label, spec.formulation, "report"
        est.provider = plugin.provider
        est.resolved_settings = resolved_settings(spec.settings)
    except AttributeError as exc:  # a read-only property of the same name, or __slots__
        raise InputError(f"filter {spec.label!r} ({plugin.provider}): the run loop sets its "
                         "label, formulation, log_kind, provider and resolved_settings, "
                         f"which it does not allow ({exc})") from None  # fmt: skip
    return est


def builtin_hook(est: Estimator, name: str) -> Callable | None:
    """A built-in estimator's hook ``name`` — ``circulation(u)`` (the final circulation of
    F1–F3), ``configuration()`` (F4's identified configuration, which the live envelope
    flies) — or None: a plugin's attribute of that name is its own, not the interface's
    (docs/estimator-interface.md)."""
    if type(est).__module__.partition(".")[0] != "testbed":
        return None
    return getattr(est, name, None)


BUILDERS: dict[str, Callable[[FilterSpec, EstimationContext], Estimator]] = {
    "F1-heavy": _point_mass,
    "F1-light": _point_mass,
    "F2": _point_mass,
    "F3": _sixdof,
    "F4": _identifier,
}


def build_estimator(spec: FilterSpec, ctx: EstimationContext) -> Estimator:
    """The estimator of a [[filter]] (not yet started: it starts on its stream's first
    sample)."""
    if spec.plugin is not None:
        return _plugin(spec, ctx)
    try:
        build = BUILDERS[spec.formulation]
    except KeyError:
        raise InputError(f"formulation {spec.formulation!r}: expected one of "
                         f"{', '.join(BUILDERS)}") from None  # fmt: skip
    return build(spec, ctx)
