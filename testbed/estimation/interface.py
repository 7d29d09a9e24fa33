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
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

# the χ² and normal quantiles from scipy.special: what scipy.stats's chi2 and norm compute,
# without scipy.stats's import (0.6 s of every campaign worker's start)
from scipy.special import chdtr, gammaincinv, ndtri

INTERFACE_VERSION = 1


def _chi2_quantile(q: float, dof: int) -> float:
    """The χ² distribution's q-quantile with ``dof`` degrees of freedom (as
    ``scipy.stats.chi2.ppf`` computes it: 2 P⁻¹(dof/2, q), the regularised incomplete gamma
    function's inverse)."""
    return float(2.0 * gammaincinv(0.5 * dof, q))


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
class DamageEstimate:
    """An estimator's answer to "what is damaged" (docs/estimator-interface.md): ``kind``
    ("none", "tip", "hole", "control", ...), ``surface`` (the geometry's surface name, e.g.
    "Wing", "Htail", "Fin"; None for "none"), ``side`` ("left", "right"; None on the plane
    of symmetry), ``size_panels`` (panels removed on the filters' lattice), ``station_m``
    (a tip's cut or a hole's centre, m along the side's span; None if not estimated) and
    ``probability`` (0..1, NaN if none). The identification score judges it against the
    truth's family (docs/identification.md, "Campaigns")."""

    kind: str
    surface: str | None = None
    side: str | None = None
    size_panels: float = 0.0
    station_m: float | None = None
    probability: float = math.nan

    def as_dict(self) -> dict:
        return {"kind": self.kind, "surface": self.surface, "side": self.side,
                "station_m": self.station_m, "size_panels": float(self.size_panels),
                "probability": float(self.probability)}  # fmt: skip


@dataclass(frozen=True, slots=True)
class EstimateReport:
    """What an estimator returns each step: ``theta`` — its damage size along its growth
    ordering (panels; None for estimators of another parameter), ``nis`` — the normalised
    innovation squared of this step's update (NaN: no update), ``n_innovation`` — the
    innovation's dimension, ``diverged``, and ``changed`` — the estimator detected a change
    at this step and re-opened its model (a reset of its damage size's variance).

    Optional (the plugin log, docs/estimator-interface.md): ``loads`` — its estimate of the
    airframe's aerodynamic loads now, [X, Y, Z] (N) and [l, m, n] (N·m) about the
    aerodynamic reference point, body axes (6,); ``detected`` — it has detected a damage
    (from the first report that says so on, the time to detect); ``damage`` — its
    identification (:class:`DamageEstimate`); ``slow_states`` (k,) — its random-walk states
    (F3: the force and moment biases, and its flow-angle corrections while it estimates
    them), changed only by its updates, with
    ``slow_information`` (k, k), the sum over its updates of their covariance reductions
    P⁻ − P⁺: the consistency test's drift part (:class:`ConsistencyMonitor`)."""

    t: float
    theta: float | None
    nis: float
    n_innovation: int
    diverged: bool
    changed: bool = False
    loads: np.ndarray | None = None
    detected: bool = False
    damage: DamageEstimate | None = None
    slow_states: np.ndarray | None = None
    slow_information: np.ndarray | None = None


class Estimator(ABC):
    """One estimator of a run (module docstring). ``label`` names it in the logs and the
    summary; ``formulation`` says what it is; ``stream`` is the stream it subscribes to.

    A plugin (docs/estimator-interface.md, "Your own estimator") is constructed as
    ``Class(label, settings, context)``: ``settings`` an instance of its ``Settings``
    dataclass built from its [[filter]] table (None if it declares none), ``context`` a
    :class:`PluginContext`. It says whether it must be told where the damage is
    (``needs_location``) and whether its ``theta`` is a damage size along the told
    damage's growth ordering that the live envelope may fly (``sized``)."""

    label: str
    formulation: str
    stream: str
    interface_version: int = INTERFACE_VERSION
    Settings: type | None = None  # a plugin's declared settings (a dataclass)
    needs_location: bool = False
    sized: bool = False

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
class PluginContext:
    """What a plugin estimator is told of the run (SI, body axes x forward, y right, z
    down): the stream rates (Hz) and channel names of each stream it may subscribe to
    (``channels["sixdof"]``: the six-DOF suite's order, docs/sixdof-estimation.md; absent
    without the six-DOF truth), the aircraft's mass (kg), inertia about the CG (3, 3; kg·m²),
    the aerodynamic reference point's and the thrust line's positions from the CG (m),
    the reference area (m²), span and chord (m), and the damage it is told (``told``: a
    :class:`DamageEstimate`-like dict, kind "none" when told nothing; its ``size_panels``
    is the growth ordering's length for a located damage)."""

    rates_hz: dict[str, float]
    channels: dict[str, tuple[str, ...]]
    mass_kg: float | None
    inertia_kgm2: np.ndarray | None
    ref_arm_m: np.ndarray | None
    thrust_arm_m: np.ndarray | None
    s_ref_m2: float
    b_ref_m: float
    c_ref_m: float
    told: dict


@dataclass(frozen=True)
class ConsistencySettings:
    """The windowed NIS test of :class:`ConsistencyMonitor` (docs/estimator-interface.md,
    "Consistency"): the window (s), the χ²(m) quantile at which each NIS is clipped
    (``clip_quantile``), the false-alarm probability of one window (``alpha``) and how
    long windows must keep failing before the estimator is flagged (``persist_s``)."""

    window_s: float = 5.0
    clip_quantile: float = 0.999
    alpha: float = 1e-4
    persist_s: float = 1.0
    grace_s: float = 1.5  # after a change the estimator reports, its NIS are not counted
    drift_min_s: float = 1.0  # the drift part's shortest window (after a change's grace)
    # the drift part's false-alarm probability per window: smaller than alpha because the
    # slow states also learn the undamaged model's own errors (docs/estimator-interface.md)
    drift_alpha: float = 1e-7

    def __post_init__(self) -> None:
        if not (math.isfinite(self.window_s) and self.window_s > 0.0):
            raise ValueError(f"consistency window_s = {self.window_s}: expected > 0 s")
        if not 0.5 <= self.clip_quantile < 1.0:
            raise ValueError(f"consistency clip_quantile = {self.clip_quantile}: "
                             "expected 0.5..1")  # fmt: skip
        for name in ("alpha", "drift_alpha"):
            if not 0.0 < getattr(self, name) < 0.5:
                raise ValueError(f"consistency {name} = {getattr(self, name)}: expected 0..0.5")
        if not (math.isfinite(self.persist_s) and self.persist_s >= 0.0):
            raise ValueError(f"consistency persist_s = {self.persist_s}: expected >= 0 s")
        if not (math.isfinite(self.grace_s) and self.grace_s >= 0.0):
            raise ValueError(f"consistency grace_s = {self.grace_s}: expected >= 0 s")
        if not (math.isfinite(self.drift_min_s) and 0.0 < self.drift_min_s <= self.window_s):
            raise ValueError(f"consistency drift_min_s = {self.drift_min_s}: expected "
                             "0 < drift_min_s <= window_s")  # fmt: skip


class ConsistencyMonitor:
    """Whether an estimator's innovations fit its own covariance (docs/estimator-interface.md,
    "Consistency").

    Under a consistent model each NIS is χ²(m), m the innovation's dimension. Each NIS is
    clipped at the χ²(m) quantile c (``clip_quantile``) — so that the few huge NIS of a
    change's first samples, which a right model settles within a second, cannot fail a
    window alone — and the clipped values are averaged over a sliding window of n samples.
    With Y = min(X, c), X ~ χ²(m): E[Y] = m F₍ₘ₊₂₎(c) + c (1 − Fₘ(c)) and
    E[Y²] = m (m + 2) F₍ₘ₊₄₎(c) + c² (1 − Fₘ(c)) (from x fₘ(x) = m f₍ₘ₊₂₎(x)), Fₖ the χ²(k)
    distribution function; a full window fails when its mean exceeds
    E[Y] + z₁₋α √(Var Y / n) (normal approximation). The estimator is *inconsistent* from the
    first of ``persist_s`` of failing windows on, for the rest of the run: a model shown
    wrong stays wrong even where its bias states later absorb the misfit. A divergence
    makes it inconsistent at once. For ``grace_s`` after a change the estimator reports
    (``EstimateReport.changed``: it re-opened its model) its NIS are not counted: a right
    model takes about a second to settle on the new damage, and that transient is not a
    misfit.

    The drift part, for an estimator that reports its random-walk states s
    (``EstimateReport.slow_states``, changed only by its updates, by K_s y) and the sum of
    their covariance reductions I = Σ (P⁻_ss − P⁺_ss) (``slow_information``): under a right
    model the innovations are white, so the corrections of different updates are
    uncorrelated with covariances K_s S K_sᵀ = P⁻_ss − P⁺_ss, and their sum over the window,
    d = s(t) − s(t₀), has covariance C = I(t) − I(t₀): dᵀ C⁻¹ d is χ²(k). A wrong model
    shows in the innovations' low frequencies — its slow states keep moving one way to
    absorb a misfit the other states cannot — while each NIS may stay near its
    expectation. The window is ``window_s`` long, starts after a change's grace, and is
    judged from ``drift_min_s`` on; it fails above χ²(k)'s 1 − ``drift_alpha`` quantile, and
    failing drift windows count towards ``persist_s`` as failing NIS windows do."""

    def __init__(self, settings: ConsistencySettings, rate_hz: float, n_innovation: int):
        self.settings = s = settings
        self.n_innovation = m = int(n_innovation)
        self.inconsistent_since: float | None = None
        self.inconsistent_by: str | None = None  # "nis", "drift" or "divergence"
        self._failing_since: float | None = None
        n = max(2, int(round(s.window_s * rate_hz)))
        self._window = np.zeros(n)
        self._head = 0
        self._sum = 0.0
        self._seen = 0
        self._grace_until = -math.inf
        c = _chi2_quantile(s.clip_quantile, m)
        tail = 1.0 - float(chdtr(m, c))
        mean = m * float(chdtr(m + 2, c)) + c * tail
        second = m * (m + 2) * float(chdtr(m + 4, c)) + c * c * tail
        self._clip = c
        self._limit = mean + float(ndtri(1.0 - s.alpha)) * math.sqrt((second - mean**2) / n)
        self._mean = mean
        self._drift_limits: dict[int, float] = {}
        self._slow: deque = deque()  # (t, slow states, their information) since the window
        self.drift_max = 0.0  # the largest drift statistic seen (the summary reports it)

    def _drifting(self, report: EstimateReport) -> bool:
        """The drift part (class docstring): whether the slow states moved more over the
        window than a right model's corrections allow."""
        if report.slow_states is None or report.slow_information is None:
            return False
        past, t = self._slow, report.t
        past.append((t, report.slow_states, report.slow_information))
        while len(past) > 1 and past[1][0] <= t - self.settings.window_s:
            past.popleft()
        t0, s0, c0 = past[0]
        if t - t0 < self.settings.drift_min_s - 1e-9:
            return False
        d = report.slow_states - s0
        try:
            stat = float(d @ np.linalg.solve(report.slow_information - c0, d))
        except np.linalg.LinAlgError:
            return False
        self.drift_max = max(self.drift_max, stat)
        if d.size not in self._drift_limits:
            self._drift_limits[d.size] = _chi2_quantile(1.0 - self.settings.drift_alpha, d.size)
        return stat > self._drift_limits[d.size]

    @property
    def consistent(self) -> bool:
        return self.inconsistent_since is None

    def add(self, report: EstimateReport) -> None:
        """Count one step's report."""
        if self.inconsistent_since is not None:
            return
        t = report.t
        if report.diverged:
            self.inconsistent_since = t
            self.inconsistent_by = "divergence"
            return
        if report.changed:
            self._grace_until = t + self.settings.grace_s
        if t < self._grace_until:
            self._slow.clear()  # the drift window starts after a change's grace
            return
        if not math.isfinite(report.nis):
            return
        y = min(report.nis, self._clip)
        self._sum += y - self._window[self._head]
        self._window[self._head] = y
        self._head = (self._head + 1) % self._window.size
        self._seen += 1
        drifting = self._drifting(report)
        if self._seen < self._window.size and not drifting:
            return
        nis_fails = self._seen >= self._window.size and self._sum / self._window.size > self._limit
        if drifting or nis_fails:
            if self._failing_since is None:
                self._failing_since = t
            if t - self._failing_since >= self.settings.persist_s - 1e-9:
                self.inconsistent_since = self._failing_since
                self.inconsistent_by = "drift" if drifting and not nis_fails else "nis"
        else:
            self._failing_since = None

    def summary(self) -> dict:
        """``consistent`` and ``inconsistent_since_s`` (None while consistent) at the end,
        with the test's parameters."""
        s = self.settings
        return {
            "consistent": self.consistent,
            "inconsistent_since_s": self.inconsistent_since,
            "inconsistent_by": self.inconsistent_by,
            "consistency_test": {
                "window_s": s.window_s,
                "window_samples": int(self._window.size),
                "nis_clip": self._clip,
                "expected_mean": self._mean,
                "mean_limit": self._limit,
                "drift_limit": next(iter(self._drift_limits.values()), None),
                "drift_max": self.drift_max if self._drift_limits else None,
            },
        }
