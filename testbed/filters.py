"""DVLM-EKF damage estimators (paper Sec. IV): continuous–discrete extended Kalman filters on
the point-mass model with augmented parameter states, built on filterpy's
``ExtendedKalmanFilter`` (its Joseph-form measurement update).

Augmented state x_a = [V, γ, χ, x, y, h, θ] with θ first-order Markov, θ̇ = −ζ θ + w
(paper Eq. 20, 24). Between measurements the state and covariance are propagated with
Euler sub-steps (paper Table 1): x̂ ← x̂ + Δt f(x̂), P ← P + Δt (F P + P Fᵀ + Q), with F
evaluated at the start of the measurement interval and f at every sub-step. The
measurement (Eq. 5) is h(x_a) = [x, f(x_a)_{V,γ,χ}], so H = [I 0; F_{V,γ,χ}].

Formulations (:class:`ParameterModel` implementations):

* **F1-heavy** (Eq. 22): θ = δΓ (m²/s) on the neighbourhood panels; Γ_d = Γ_u + δΓ with Γ_u
  the undamaged circulation at the current α, β, V and the known damaged panels zeroed.
* **F1-light** (Eq. 23): Γ_d = Γ_d^DVLM + δΓ, the DVLM (or exact) damaged solution at the
  current condition plus the estimated correction.
* **F2** (Eq. 24): θ = number of impaired panels along the damage's growth ordering,
  continuous, loads interpolated between integer sizes (:mod:`testbed.damage`).

Jacobians: the motion block A analytically (:func:`testbed.pointmass.state_jacobian`, forces
∝ ρ(h)V² at the held α, β); the parameter block from the analytic circulation sensitivities
(F1) or the difference between neighbouring integer damage sizes (F2, exact for the
piecewise-linear interpolation).

Guards: P is symmetrised every step and, after each update, its eigenvalues floored at
``p_floor`` if rounding made it indefinite; θ is clipped to its range (F2: [0, θ_max]);
the filter is declared *diverged* — and stops updating, reported, not raised — on a
non-finite state or covariance, a non-positive airspeed, or ``divergence_count``
consecutive updates with a normalised innovation squared above ``nis_limit``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from testbed.atmosphere import isa
from testbed.forces import CirculationAero, DamageSizeAero, Forces
from testbed.pointmass import (
    ICHI,
    N_STATE,
    Airframe,
    derivatives,
    force_jacobian,
    state_jacobian,
)

FILTER_NAMES = ("F1-heavy", "F1-light", "F2")


class ParameterModel(Protocol):
    """Loads as a function of the parameter state θ (what a formulation estimates)."""

    n_params: int
    lower: np.ndarray
    upper: np.ndarray

    def forces_and_jacobian(
        self, speed: float, alpha: float, beta: float, density: float, theta: np.ndarray
    ) -> tuple[Forces, np.ndarray]: ...

    def forces(
        self, speed: float, alpha: float, beta: float, density: float, theta: np.ndarray
    ) -> Forces: ...

    def circulation(
        self, speed: float, alpha: float, beta: float, theta: np.ndarray
    ) -> np.ndarray: ...


@dataclass
class CirculationParameters:
    """F1 (heavy or light): θ = δΓ on the aero model's panels."""

    aero: CirculationAero

    def __post_init__(self) -> None:
        self.n_params = int(self.aero.panels.size)
        self.lower = np.full(self.n_params, -np.inf)
        self.upper = np.full(self.n_params, np.inf)

    def forces_and_jacobian(self, speed, alpha, beta, density, theta):
        return self.aero.forces_and_gradient(speed, alpha, beta, density, theta)

    def forces(self, speed, alpha, beta, density, theta):
        return self.aero.forces_and_gradient(speed, alpha, beta, density, theta, False)[0]

    def circulation(self, speed, alpha, beta, theta):
        return self.aero.circulation(speed, alpha, beta, theta)


@dataclass
class DamageSizeParameters:
    """F2: θ = [damage size in panels]."""

    aero: DamageSizeAero

    def __post_init__(self) -> None:
        self.n_params = 1
        self.lower = np.zeros(1)
        self.upper = np.array([self.aero.theta_max])

    def forces_and_jacobian(self, speed, alpha, beta, density, theta):
        f, d = self.aero.forces_and_gradient(speed, alpha, beta, density, float(theta[0]))
        return f, d[:, None]

    def forces(self, speed, alpha, beta, density, theta):
        return self.forces_and_jacobian(speed, alpha, beta, density, theta)[0]

    def circulation(self, speed, alpha, beta, theta):
        return self.aero.circulation(speed, alpha, beta, float(theta[0]))


@dataclass(frozen=True)
class FilterSettings:
    """Tuning of one filter (paper defaults where the paper gives them).

    q_param: process-noise spectral density on each parameter state (paper: 1; units of
    θ²/s); q_state: on the motion states (paper: 0); leakage ζ (1/s); initial σ of the
    motion states (SI, 6) and of θ; substeps: Euler steps per measurement interval.
    """

    q_param: float = 1.0
    q_state: tuple[float, ...] = (0.0,) * N_STATE
    leakage: float = 0.0
    sigma0_state: tuple[float, ...] = (0.5, 0.005, 0.005, 5.0, 5.0, 5.0)
    sigma0_param: float = 10.0
    substeps: int = 2
    nis_limit: float = 1000.0
    divergence_count: int = 20
    p_floor: float = 1e-12


class DamageEKF:
    """One continuous–discrete EKF on the augmented point-mass state (module docstring)."""

    def __init__(
        self,
        name: str,
        params: ParameterModel,
        airframe: Airframe,
        x0: np.ndarray,
        theta0: np.ndarray,
        R: np.ndarray,
        settings: FilterSettings,
    ):
        self.name = name
        self.params = params
        self.airframe = airframe
        self.settings = settings
        p = params.n_params
        self.n = N_STATE + p
        self.kf = ExtendedKalmanFilter(dim_x=self.n, dim_z=9)
        self.kf.x = np.concatenate([np.asarray(x0, float), np.asarray(theta0, float)])
        sig = np.concatenate([settings.sigma0_state, np.full(p, settings.sigma0_param)])
        self.kf.P = np.diag(sig**2)
        self.kf.R = np.asarray(R, float)
        q = np.concatenate([settings.q_state, np.full(p, settings.q_param)])
        self.Q = np.diag(q)
        self.leak = np.full(p, settings.leakage)
        self.diverged = False
        self.diverged_at: float | None = None
        self.divergence_reason = ""
        self.nis = float("nan")
        self._high_nis = 0
        self.floor_events = 0

    # -- model ------------------------------------------------------------------------
    def _model(self, xa: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, Forces]:
        """f(x_a) and F = ∂f/∂x_a at the augmented state for inputs u."""
        x, theta = xa[:N_STATE], xa[N_STATE:]
        atm = isa(float(x[5]))
        forces, dforces = self.params.forces_and_jacobian(
            float(x[0]), float(u[0]), float(u[1]), atm.density, theta
        )
        lift, drag, side = forces
        f = np.empty(self.n)
        f[:N_STATE] = derivatives(x, u, lift, drag, side, self.airframe)
        f[N_STATE:] = -self.leak * theta
        big_f = np.zeros((self.n, self.n))
        big_f[:N_STATE, :N_STATE] = state_jacobian(
            x, u, lift, drag, side, atm.density_gradient / atm.density, self.airframe
        )
        big_f[:N_STATE, N_STATE:] = force_jacobian(x, u, self.airframe) @ dforces
        big_f[N_STATE:, N_STATE:] = np.diag(-self.leak)
        return f, big_f, forces

    def _derivative(self, xa: np.ndarray, u: np.ndarray) -> np.ndarray:
        """f(x_a) alone (no Jacobian)."""
        x, theta = xa[:N_STATE], xa[N_STATE:]
        rho = isa(float(x[5])).density
        lift, drag, side = self.params.forces(float(x[0]), float(u[0]), float(u[1]), rho, theta)
        f = np.empty(self.n)
        f[:N_STATE] = derivatives(x, u, lift, drag, side, self.airframe)
        f[N_STATE:] = -self.leak * theta
        return f

    # -- filter steps -----------------------------------------------------------------
    def propagate(self, inputs: Callable[[float], np.ndarray], t0: float, dt: float) -> None:
        """Time update from t0 over dt (Table 1, Euler sub-steps); the known inputs are
        evaluated at the start of each sub-step."""
        if self.diverged or dt <= 0.0:
            return
        h = dt / self.settings.substeps
        x, p = self.kf.x.copy(), self.kf.P.copy()
        # the Jacobian F is evaluated once, at the start of the interval (Table 1: F at x̂),
        # the state derivative at every sub-step
        f, big_f, _ = self._model(x, inputs(t0))
        for k in range(self.settings.substeps):
            if k:
                f = self._derivative(x, inputs(t0 + k * h))
            x = x + h * f
            p = p + h * (big_f @ p + p @ big_f.T + self.Q)
        self.kf.x = x
        self.kf.P = 0.5 * (p + p.T)  # definiteness is checked (and repaired) after the update
        self._guard_state()
        self._check("propagation")

    def update(self, z: np.ndarray, u: np.ndarray, t: float) -> None:
        """Measurement update with z (Eq. 5) at time t (filterpy, Joseph form)."""
        if self.diverged:
            return
        cache: dict[str, object] = {}

        def model(xa):
            key = xa.tobytes()
            if cache.get("key") != key:
                cache["key"] = key
                cache["value"] = self._model(xa, u)
            return cache["value"]

        def hx(xa):
            f, _, _ = model(xa)
            return np.concatenate([xa[:N_STATE], f[:3]])

        def hjac(xa):
            _, big_f, _ = model(xa)
            h = np.zeros((9, self.n))
            h[:N_STATE, :N_STATE] = np.eye(N_STATE)
            h[N_STATE:, :] = big_f[:3, :]
            return h

        try:
            self.kf.update(z, hjac, hx, residual=_residual)
        except (np.linalg.LinAlgError, ValueError) as exc:
            self._diverge(t, f"update failed: {exc}")
            return
        self.nis = float(self.kf.y @ self.kf.SI @ self.kf.y)
        self.kf.P = self._guard_covariance(self.kf.P)
        self._guard_state()
        if self.nis > self.settings.nis_limit:
            self._high_nis += 1
        else:
            self._high_nis = 0
        if self._high_nis >= self.settings.divergence_count:
            self._diverge(t, f"NIS above {self.settings.nis_limit:g} for "
                          f"{self._high_nis} consecutive updates")  # fmt: skip
        self._check("update", t)

    # -- guards -----------------------------------------------------------------------
    def _guard_covariance(self, p: np.ndarray) -> np.ndarray:
        p = 0.5 * (p + p.T)
        if not np.all(np.isfinite(p)):
            return p
        try:  # positive definite (the usual case): Cholesky succeeds, nothing to repair
            np.linalg.cholesky(p)
            return p
        except np.linalg.LinAlgError:
            pass
        w, v = np.linalg.eigh(p)
        if w.min() < self.settings.p_floor:
            self.floor_events += 1
            w = np.maximum(w, self.settings.p_floor)
            p = (v * w) @ v.T
        return p

    def _guard_state(self) -> None:
        th = self.kf.x[N_STATE:]
        self.kf.x[N_STATE:] = np.clip(th, self.params.lower, self.params.upper)

    def _check(self, where: str, t: float | None = None) -> None:
        x, p = self.kf.x, self.kf.P
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(p))):
            self._diverge(t, f"non-finite state or covariance after {where}")
        elif x[0] <= 0.0:
            self._diverge(t, f"non-positive airspeed after {where}")

    def _diverge(self, t: float | None, reason: str) -> None:
        self.diverged = True
        self.diverged_at = t
        self.divergence_reason = reason

    # -- outputs ----------------------------------------------------------------------
    @property
    def x(self) -> np.ndarray:
        return self.kf.x

    @property
    def sigma(self) -> np.ndarray:
        return np.sqrt(np.maximum(np.diag(self.kf.P), 0.0))

    def forces(self, u: np.ndarray) -> Forces:
        """(L, D, S) in N at the current estimate."""
        x = self.kf.x
        return self.params.forces(
            float(x[0]), float(u[0]), float(u[1]), isa(float(x[5])).density, x[N_STATE:]
        )

    def circulation(self, u: np.ndarray) -> np.ndarray:
        x = self.kf.x
        return self.params.circulation(float(x[0]), float(u[0]), float(u[1]), x[N_STATE:])


def _residual(z: np.ndarray, hx: np.ndarray) -> np.ndarray:
    """z − h(x) with the heading residual wrapped to (−π, π]."""
    y = z - hx
    y[ICHI] = math.remainder(y[ICHI], 2.0 * math.pi)
    return y
