"""A third-party-style estimator for the testbed, written against its estimator interface
only (docs/estimator-interface.md, "Your own estimator"): a windowed least-squares fit of the
airframe's aerodynamic loads on the six-DOF sensors, with a CUSUM change detector.

What it does, each six-DOF sample (SI, body axes x forward, y right, z down):

* the *measured* aerodynamic loads: force F = m·a − [T, 0, 0] (the accelerometers read the
  specific force; the thrust T acts along x), moment about the CG I·ω̇ + ω × I·ω (ω̇ by a
  central difference, so the data lag one sample), less the thrust's moment, moved to the
  aerodynamic reference point;
* a linear model of the six load coefficients (on q̄S, q̄Sb, q̄Sc̄) in
  [1, α, β, p̂, q̂, r̂, δe, δa, δr] (p̂ = pb/2V, q̂ = qc̄/2V, r̂ = rb/2V), fitted by
  exponentially weighted least squares (memory ``window_s``);
* its reported loads: the model at the current sample (the fit smooths the ω̇ noise);
* NIS: the squared prediction errors of the newest data over their variances (6 channels;
  running until ``warmup_s``, then frozen so that a change cannot hide in them), and a
  two-sided CUSUM per channel on the standardised errors less ``drift``: one above
  ``threshold`` reports ``detected`` and ``changed`` and shortens the fit's memory so that
  it follows the damaged aircraft.

It identifies nothing (no DamageEstimate): it is scored on its loads and detection.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from testbed.estimation.interface import (
    EstimateReport,
    Estimator,
    InputFrame,
    PluginContext,
    StreamSample,
)


@dataclass(frozen=True)
class LsqSettings:
    """The fit's memory (s), warm-up before the detector runs (s), the CUSUM's drift and
    threshold, and the memory kept at a detection (fraction of the data's weight)."""

    window_s: float = 4.0
    warmup_s: float = 5.0
    drift: float = 0.25
    threshold: float = 12.0
    keep_at_change: float = 0.3

    def __post_init__(self) -> None:
        if not 0.2 <= self.window_s <= 600.0:
            raise ValueError(f"window_s = {self.window_s}: expected 0.2..600 s")
        if not 0.0 <= self.warmup_s <= 600.0:
            raise ValueError(f"warmup_s = {self.warmup_s}: expected 0..600 s")
        if not 0.0 <= self.drift <= 100.0:
            raise ValueError(f"drift = {self.drift}: expected 0..100")
        if not 0.0 < self.threshold <= 1e6:
            raise ValueError(f"threshold = {self.threshold}: expected 0..1e6")
        if not 0.0 <= self.keep_at_change <= 1.0:
            raise ValueError(f"keep_at_change = {self.keep_at_change}: expected 0..1")


def isa_density(h: float) -> float:
    """ISA troposphere density (kg/m³) at geopotential altitude h (m)."""
    t = 288.15 - 0.0065 * h
    return 1.225 * (t / 288.15) ** 4.255876


class WindowedLeastSquares(Estimator):
    """The module docstring's estimator, on the ``sixdof`` stream."""

    stream = "sixdof"
    Settings = LsqSettings
    needs_location = False
    sized = False

    def __init__(self, label: str, settings: LsqSettings, context: PluginContext):
        if "sixdof" not in context.channels or context.inertia_kgm2 is None:
            raise ValueError("needs the six-DOF truth and its sensors")
        self.label = label
        self.s = settings
        self.ctx = context
        self.ix = {name: k for k, name in enumerate(context.channels["sixdof"])}
        self.inertia = np.asarray(context.inertia_kgm2, float)
        self.n_reg = 9
        self.A = np.zeros((self.n_reg, self.n_reg))
        self.B = np.zeros((self.n_reg, 6))
        self.coef = np.zeros((self.n_reg, 6))
        self.var = np.ones(6)
        self.history: list[tuple[float, np.ndarray]] = []
        self.cusum = np.zeros((2, 6))  # the upper and lower sums per channel
        self.t0 = 0.0
        self.detected_at: float | None = None
        self.n_fit = 0

    # -- pieces ---------------------------------------------------------------------------
    def _condition(self, z: np.ndarray) -> tuple[float, np.ndarray]:
        """Dynamic pressure (Pa) and the regressors of a sample."""
        ix, c = self.ix, self.ctx
        v = max(float(z[ix["V"]]), 1.0)
        qbar = 0.5 * isa_density(float(z[ix["h_baro"]])) * v * v
        p, q, r = (float(z[ix[k]]) for k in "pqr")
        x = np.array([1.0, z[ix["alpha"]], z[ix["beta"]], p * c.b_ref_m / (2 * v),
                      q * c.c_ref_m / (2 * v), r * c.b_ref_m / (2 * v), z[ix["elevator"]],
                      z[ix["aileron"]], z[ix["rudder"]]], float)  # fmt: skip
        return qbar, x

    def _scale(self, qbar: float) -> np.ndarray:
        c = self.ctx
        qs = qbar * c.s_ref_m2
        return np.array([qs, qs, qs, qs * c.b_ref_m, qs * c.c_ref_m, qs * c.b_ref_m])

    def _measured(
        self, prev: np.ndarray, mid: np.ndarray, nxt: np.ndarray, dt: float
    ) -> np.ndarray:
        """The aerodynamic loads at the middle sample (N, N·m about the reference point)."""
        ix, c = self.ix, self.ctx
        acc = np.array([mid[ix["ax"]], mid[ix["ay"]], mid[ix["az"]]])
        thrust = np.array([mid[ix["thrust"]], 0.0, 0.0])
        force = c.mass_kg * acc - thrust
        w = np.array([mid[ix["p"]], mid[ix["q"]], mid[ix["r"]]])
        wdot = np.array([nxt[ix[k]] for k in "pqr"]) - np.array([prev[ix[k]] for k in "pqr"])
        wdot /= 2.0 * dt
        m_cg = self.inertia @ wdot + np.cross(w, self.inertia @ w)
        m_cg -= np.cross(c.thrust_arm_m, thrust)
        m_ref = m_cg - np.cross(c.ref_arm_m, force)
        return np.concatenate([force, m_ref])

    # -- interface --------------------------------------------------------------------------
    def start(self, sample: StreamSample, inputs: InputFrame) -> dict:
        self.t0 = sample.t
        self.history = [(sample.t, np.array(sample.values))]
        return {"regressors": ["1", "alpha", "beta", "p_hat", "q_hat", "r_hat", "elevator",
                               "aileron", "rudder"]}  # fmt: skip

    def step(self, sample: StreamSample, inputs: InputFrame) -> EstimateReport:
        z = np.array(sample.values)
        self.history.append((sample.t, z))
        self.history = self.history[-3:]
        nis, changed = math.nan, False
        if len(self.history) == 3:
            (_, prev), (_, mid), (_, nxt) = self.history
            qbar, x = self._condition(mid)
            y = self._measured(prev, mid, nxt, sample.dt) / self._scale(qbar)
            if self.n_fit > self.n_reg * 3:
                e = y - x @ self.coef
                nis = float(np.sum(e * e / self.var))
                if sample.t - self.t0 < self.s.warmup_s:
                    lam_v = math.exp(-sample.dt / self.s.window_s)
                    self.var = lam_v * self.var + (1.0 - lam_v) * e * e
                elif self.detected_at is None:
                    u = e / np.sqrt(self.var)
                    self.cusum = np.maximum(0.0, self.cusum + np.stack([u, -u]) - self.s.drift)
                    if self.cusum.max() > self.s.threshold:
                        self.detected_at, changed = sample.t, True
                        self.A *= self.s.keep_at_change
                        self.B *= self.s.keep_at_change
            lam = math.exp(-sample.dt / self.s.window_s)
            self.A = lam * self.A + np.outer(x, x)
            self.B = lam * self.B + np.outer(x, y)
            self.n_fit += 1
            if self.n_fit >= self.n_reg:
                ridge = 1e-6 * np.trace(self.A) / self.n_reg * np.eye(self.n_reg)
                self.coef = np.linalg.solve(self.A + ridge, self.B)
                if self.n_fit == self.n_reg * 3:  # the residual variances' first guess
                    e = y - x @ self.coef
                    self.var = np.maximum(e * e, 1e-12) * 10.0
        qbar, x = self._condition(z)
        loads = (x @ self.coef) * self._scale(qbar) if self.n_fit >= self.n_reg else None
        return EstimateReport(
            t=sample.t, theta=None, nis=nis, n_innovation=6, diverged=False, changed=changed,
            loads=loads, detected=self.detected_at is not None,
        )  # fmt: skip

    @property
    def theta(self) -> float | None:
        return None
