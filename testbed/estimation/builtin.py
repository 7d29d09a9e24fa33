"""The built-in formulations behind the estimator interface
(:mod:`testbed.estimation.interface`): the paper's point-mass filters F1-heavy, F1-light and
F2 (:class:`PointMassEstimator`, stream ``"pointmass"``) and F3 (:class:`SixDofEstimator`,
stream ``"sixdof"``). Each builds its filter from the first sample and steps it; the
filters themselves are :class:`~testbed.estimation.filters.DamageEKF` and
:class:`~testbed.estimation.sixdof_filter.SixDofDamageEKF`."""

from __future__ import annotations

import numpy as np

from testbed.estimation.factory import (
    FilterModel,
    FilterSpec,
    SixDofFilterModel,
    build_filter,
    build_sixdof_filter,
)
from testbed.estimation.filters import DamageEKF
from testbed.estimation.identifier import OnsetDetector
from testbed.estimation.interface import EstimateReport, Estimator, InputFrame, StreamSample
from testbed.estimation.sixdof_filter import ReplayBuffer, SixDofDamageEKF


class PointMassEstimator(Estimator):
    """F1-heavy, F1-light or F2 on the point-mass stream: the first sample initialises the
    filter (its motion state from the measurement), every later one propagates over the
    interval with the known inputs and updates (docs/simulation.md)."""

    stream = "pointmass"

    def __init__(self, spec: FilterSpec, model: FilterModel, R: np.ndarray):
        self.spec, self.model, self.R = spec, model, R
        self.label, self.formulation = spec.label, spec.formulation
        self.filter: DamageEKF | None = None

    def start(self, sample: StreamSample, inputs: InputFrame) -> dict:
        self.filter, info = build_filter(self.spec, self.model, sample.values, self.R)
        return info

    def step(self, sample: StreamSample, inputs: InputFrame) -> EstimateReport:
        ekf = self.filter
        if inputs.controls is not None:
            ekf.params.controls = inputs.controls
        ekf.propagate(inputs.held, sample.t - sample.dt, sample.dt)
        ekf.update(sample.values, inputs.measured, sample.t)
        return self.report(sample.t)

    def report(self, t: float) -> EstimateReport:
        ekf = self.filter
        return EstimateReport(t, self.theta, ekf.nis, ekf.R.shape[0], ekf.diverged)

    @property
    def theta(self) -> float | None:
        ekf = self.filter
        return float(ekf.x[-1]) if ekf.params.n_params == 1 else None

    def circulation(self, u: np.ndarray) -> np.ndarray:
        """The filter's circulation (N,), m²/s, at the inputs u = [α, β, …]."""
        return self.filter.circulation(u)


class SixDofEstimator(Estimator):
    """F3 on the six-DOF stream (:mod:`testbed.estimation.sixdof_filter`)."""

    stream = "sixdof"

    def __init__(self, spec: FilterSpec, model: SixDofFilterModel):
        self.spec, self.model = spec, model
        self.label, self.formulation = spec.label, spec.formulation
        self.filter: SixDofDamageEKF | None = None

    def start(self, sample: StreamSample, inputs: InputFrame) -> dict:
        self.filter, info = build_sixdof_filter(self.spec, self.model, sample.values)
        s = self.filter.settings
        self.detector = None
        if s.detect and s.bank_detect:
            self.detector = OnsetDetector(self.filter, self.model.damage)
            self.detector.start(sample)
        self.replay = ReplayBuffer(s.rewind_s) if self.detector and s.rewind_s > 0 else None
        return info

    def step(self, sample: StreamSample, inputs: InputFrame) -> EstimateReport:
        f = self.filter
        resets = len(f.resets)
        if self.replay is not None:
            self.replay.record(f, sample.values, sample.dt, sample.t)
        f.step(sample.values, sample.dt, sample.t)
        if self.detector is not None:
            start = self.detector.step(sample)
            if start is not None and self.replay is not None:
                self.replay.rewind(f, start)
        return self.report(sample.t, len(f.resets) > resets)

    def report(self, t: float, changed: bool = False) -> EstimateReport:
        f = self.filter
        return EstimateReport(t, f.theta, f.nis, f.R.shape[0], f.diverged, changed,
                              slow_states=f.x[f.slow_index],
                              slow_information=f.slow_information())  # fmt: skip

    @property
    def theta(self) -> float | None:
        return self.filter.theta
