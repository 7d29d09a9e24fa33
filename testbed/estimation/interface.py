"""The estimator interface the run loop drives (docs/estimator-interface.md): what an
estimator receives each sample and what it returns, the same for every formulation.

An :class:`Estimator` subscribes to one measurement stream (:data:`STREAMS`) and is
stepped at that stream's rate:

* ``"pointmass"`` — the paper's measurement set (Eq. 5), z = [V, γ, χ, x, y, h, V̇, γ̇, χ̇]
  (SI), at ``[sensors] rate_hz``;
* ``"sixdof"`` — the six-DOF sensor suite
  (:data:`~testbed.estimation.sixdof_sensors.CHANNELS`, SI), at ``[sixdof_sensors] rate_hz``.

Each step it is handed the :class:`StreamSample` (read-only values) and the
:class:`InputFrame` (the inputs the estimators know: the point-mass inputs [α, β, φ, η]
measured at the sample, the inputs over the interval just ended, the surface deflections);
it returns an :class:`EstimateReport`: its damage-size estimate (if it estimates one), its
innovation's normalised square (NIS) and dimension, and whether it diverged. The run loop
feeds every report to one :class:`ConsistencyMonitor` per estimator, so that every
estimator — built-in or not — says the same way when its model is wrong.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.stats import binom, chi2

INTERFACE_VERSION = 1
STREAMS = ("pointmass", "sixdof")


@dataclass(frozen=True, slots=True)
class StreamSample:
    """One sample of a measurement stream: its name (:data:`STREAMS`), time (s), the
    values (SI, read-only) and the time since the stream's previous sample (s; 0 at the
    first)."""

    stream: str
    t: float
    values: np.ndarray
    dt: float


@dataclass(frozen=True, slots=True)
class InputFrame:
    """The inputs the estimators know at a sample: ``measured`` = [α, β, φ, η] (rad, rad,
    rad, throttle) at the sample; ``held`` gives them over the interval just ended (the
    point-mass truth: the schedule itself; the six-DOF truth: those measured at the
    interval's start, held); ``controls``: the surface deflections (deg) to hold in a
    point-mass lattice from now on (None: unchanged)."""

    t: float
    measured: np.ndarray
    held: Callable[[float], np.ndarray]
    controls: dict[str, float] | None = None


@dataclass(frozen=True, slots=True)
class EstimateReport:
    """What an estimator returns each step: ``theta`` — its damage size along its growth
    ordering (panels; None for estimators of another parameter), ``nis`` — the normalised
    innovation squared of this step's update (NaN: no update), ``n_innovation`` — the
    innovation's dimension, ``diverged``."""

    t: float
    theta: float | None
    nis: float
    n_innovation: int
    diverged: bool


class Estimator(ABC):
    """One estimator of a run (module docstring). ``label`` names it in the logs and the
    summary; ``formulation`` says what it is; ``stream`` is the stream it subscribes to."""

    label: str
    formulation: str
    stream: str
    interface_version: int = INTERFACE_VERSION

    @abstractmethod
    def start(self, sample: StreamSample, inputs: InputFrame) -> dict:
        """Initialise from the stream's first sample; returns what the summary reports of
        the estimator's set-up."""

    @abstractmethod
    def step(self, sample: StreamSample, inputs: InputFrame) -> EstimateReport:
        """Propagate over ``sample.dt`` and update with the sample."""

    @property
    @abstractmethod
    def theta(self) -> float | None:
        """The current damage size (panels), or None if the estimator has none."""


@dataclass(frozen=True)
class ConsistencySettings:
    """The windowed NIS test of :class:`ConsistencyMonitor` (docs/estimators.md,
    "Consistency"): the window (s), the per-sample χ² quantile a NIS is counted against
    (``sample_quantile``), and the false-alarm probability of the window's count
    (``alpha``); an estimator is flagged after ``persist_s`` of failed windows."""

    window_s: float = 5.0
    sample_quantile: float = 0.99
    alpha: float = 1e-6
    persist_s: float = 0.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.window_s) and self.window_s > 0.0):
            raise ValueError(f"consistency window_s = {self.window_s}: expected > 0 s")
        if not 0.5 <= self.sample_quantile < 1.0:
            raise ValueError(f"consistency sample_quantile = {self.sample_quantile}: "
                             "expected 0.5..1")  # fmt: skip
        if not 0.0 < self.alpha < 0.5:
            raise ValueError(f"consistency alpha = {self.alpha}: expected 0..0.5")
        if not (math.isfinite(self.persist_s) and self.persist_s >= 0.0):
            raise ValueError(f"consistency persist_s = {self.persist_s}: expected >= 0 s")


@dataclass
class ConsistencyMonitor:
    """Whether an estimator's innovations fit its own covariance (docs/estimators.md,
    "Consistency").

    Under a consistent model each NIS is χ²(m) with m the innovation's dimension, so it
    exceeds the χ²(m) quantile q (``sample_quantile``) with probability 1 − q. Over a window
    of n samples the count of exceedances is Binomial(n, 1 − q); the window fails when the
    count is above that distribution's 1 − ``alpha`` quantile. A count is robust where a
    windowed NIS sum is not: the few huge NIS of a change's first samples, which a right
    model settles within a second, cannot fail a window on their own, while a wrong model
    fails nearly every sample. The estimator is *inconsistent* from the first failed window
    that is followed by ``persist_s`` of failed windows, until a window passes again; a
    divergence makes it inconsistent for good."""

    settings: ConsistencySettings
    rate_hz: float
    n_innovation: int
    inconsistent_since: float | None = None
    _failing_since: float | None = None
    _flags: list[bool] = field(default_factory=list)
    _head: int = 0
    _count: int = 0
    _threshold: float = 0.0
    _limit: int = 0

    def __post_init__(self) -> None:
        s = self.settings
        n = max(1, int(round(s.window_s * self.rate_hz)))
        self._flags = [False] * n
        self._threshold = float(chi2.ppf(s.sample_quantile, self.n_innovation))
        self._limit = int(binom.ppf(1.0 - s.alpha, n, 1.0 - s.sample_quantile))
        self._seen = 0

    @property
    def consistent(self) -> bool:
        return self.inconsistent_since is None

    def add(self, report: EstimateReport) -> None:
        """Count one step's report."""
        t = report.t
        if report.diverged:
            if self.inconsistent_since is None:
                self.inconsistent_since = t
            self._failing_since = self.inconsistent_since
            return
        if not math.isfinite(report.nis):
            return
        high = report.nis > self._threshold
        old = self._flags[self._head]
        self._flags[self._head] = high
        self._head = (self._head + 1) % len(self._flags)
        self._count += int(high) - int(old)
        self._seen += 1
        failed = self._count > self._limit
        if failed:
            if self._failing_since is None:
                self._failing_since = t
            if self.inconsistent_since is None and t - self._failing_since >= (
                self.settings.persist_s - 1e-9
            ):
                self.inconsistent_since = self._failing_since
        else:
            self._failing_since = None
            self.inconsistent_since = None

    def summary(self) -> dict:
        """``consistent`` and ``inconsistent_since_s`` (None while consistent) at the end,
        with the test's parameters."""
        s = self.settings
        return {
            "consistent": self.consistent,
            "inconsistent_since_s": self.inconsistent_since,
            "consistency_test": {
                "window_s": s.window_s,
                "nis_threshold": self._threshold,
                "max_exceedances": self._limit,
                "window_samples": len(self._flags),
            },
        }
