"""Which class implements each formulation, and the one factory the run loop calls
(:func:`build_estimator`): the loop never branches on a formulation
(docs/estimator-interface.md)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from testbed.common.errors import InputError
from testbed.estimation.builtin import PointMassEstimator, SixDofEstimator
from testbed.estimation.factory import FilterModel, FilterSpec, SixDofFilterModel
from testbed.estimation.identifier import DamageIdentifier
from testbed.estimation.interface import Estimator
from testbed.estimation.prior import PriorSpec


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
    return DamageIdentifier(spec.label, _sixdof_model(spec, ctx), spec.settings, ctx.prior)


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
    try:
        build = BUILDERS[spec.formulation]
    except KeyError:
        raise InputError(f"formulation {spec.formulation!r}: expected one of "
                         f"{', '.join(BUILDERS)}") from None  # fmt: skip
    return build(spec, ctx)
