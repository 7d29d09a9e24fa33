"""DVLM-EKF damage estimators (paper Sec. IV): continuous–discrete extended Kalman filters on
the point-mass model with augmented parameter states.

Augmented state x_a = [V, γ, χ, x, y, h, θ] with θ first-order Markov, θ̇ = −ζ θ + w
(paper Eq. 20, 24). Between measurements the state and covariance are propagated with
Euler sub-steps (paper Table 1): x̂ ← x̂ + Δt f(x̂), P ← P + Δt (F P + P Fᵀ + Q), with F
evaluated at the start of the measurement interval and f at every sub-step. The
measurement (Eq. 5) is h(x_a) = [x, f(x_a)_{V,γ,χ}], so H = [I 0; F_{V,γ,χ}]; the update is
the Joseph form (:func:`joseph_update`: the same equations as filterpy's
``ExtendedKalmanFilter.update``, which the tests use as the reference implementation).

The per-step arithmetic (f and F, h and H, the update) is compiled with numba: in the
six-DOF loop the filters run at 20 Hz beside JSBSim at 120 Hz, and filterpy's per-call
overhead (SciPy's checked inverse, a deep copy of z) plus numpy's per-operation cost on
these 7–20-state arrays were most of a filter step.

Formulations (:class:`ParameterModel` implementations):

* **F1-heavy** (Eq. 22): θ = δΓ (m²/s) on the neighbourhood panels; Γ_d = Γ_u + δΓ with Γ_u
  the undamaged circulation at the current α, β, V and the known damaged panels zeroed.
* **F1-light** (Eq. 23): Γ_d = Γ_d^DVLM + δΓ, the DVLM (or exact) damaged solution at the
  current condition plus the estimated correction.
* **F2** (Eq. 24): θ = number of impaired panels along the damage's growth ordering,
  continuous, loads interpolated between integer sizes (:mod:`testbed.damage.descriptions`).

Jacobians: the motion block A analytically (:func:`testbed.flight.pointmass.point_mass_jacobians`,
forces ∝ ρ(h) at the held α, β, with their speed derivative at fixed θ — 2F/V for F2, and
for F1, whose δΓ is dimensional, 2F/V − (∂F/∂δΓ · δΓ)/V); the parameter block from the
analytic circulation sensitivities (F1) or the difference between neighbouring integer
damage sizes (F2, exact for the piecewise-linear interpolation). A test checks the whole F
against central differences of f.

Guards: P stays symmetric (exactly in the propagation, symmetrised after each update) and,
after each update, its eigenvalues are floored at ``p_floor`` if rounding made it
indefinite; θ is clipped to its range (F2: [0, θ_max]);
the filter is declared *diverged* — and stops updating, reported, not raised — on a
non-finite state or covariance, a non-positive airspeed, an innovation covariance S that is
not positive definite (the update's Cholesky factorisation fails), or ``divergence_count``
consecutive updates with a normalised innovation squared above ``nis_limit``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numba as nb
import numpy as np

from testbed.common.errors import InputError
from testbed.flight.atmosphere import isa
from testbed.flight.loads import CirculationAero, DamageSizeAero, Forces
from testbed.flight.pointmass import (
    ICHI,
    N_STATE,
    Airframe,
    augmented_model,
    derivatives,
)


class ParameterModel(Protocol):
    """Loads as a function of the parameter state θ (what a formulation estimates)."""

    n_params: int
    lower: np.ndarray
    upper: np.ndarray
    controls: dict[str, float]  # the surface deflections (deg) held in the loads model
    prior_sigma: float | None  # the default initial σ of θ (None: none, it must be given)

    def forces_and_jacobian(
        self, speed: float, alpha: float, beta: float, density: float, theta: np.ndarray
    ) -> tuple[Forces, np.ndarray]: ...

    def forces(
        self, speed: float, alpha: float, beta: float, density: float, theta: np.ndarray
    ) -> Forces: ...

    def speed_derivative(
        self, speed: float, forces: Forces, dforces: np.ndarray, theta: np.ndarray
    ) -> np.ndarray:
        """∂(L, D, S)/∂V (3,) at fixed α, β, ρ and θ, from the loads and their θ-Jacobian."""
        ...

    def circulation(
        self, speed: float, alpha: float, beta: float, theta: np.ndarray
    ) -> np.ndarray: ...


class _HeldControls:
    """``controls`` of :class:`ParameterModel`: the wrapped loads model's held deflections."""

    aero: CirculationAero | DamageSizeAero

    @property
    def controls(self) -> dict[str, float]:
        return self.aero.controls

    @controls.setter
    def controls(self, value: dict[str, float]) -> None:
        self.aero.controls = value


@dataclass
class CirculationParameters(_HeldControls):
    """F1 (heavy or light): θ = δΓ on the aero model's panels."""

    aero: CirculationAero

    def __post_init__(self) -> None:
        self.n_params = int(self.aero.panels.size)
        self.lower = np.full(self.n_params, -np.inf)
        self.upper = np.full(self.n_params, np.inf)
        self.prior_sigma = None

    def forces_and_jacobian(self, speed, alpha, beta, density, theta):
        return self.aero.forces_and_gradient(speed, alpha, beta, density, theta)

    def forces(self, speed, alpha, beta, density, theta):
        return self.aero.forces_and_gradient(speed, alpha, beta, density, theta, False)[0]

    def speed_derivative(self, speed, forces, dforces, theta):
        # loads = q S c(z, δΓ/V): δΓ is dimensional, so at fixed δΓ the loads are not ∝ V²;
        # ∂/∂V = 2 F/V + q S ∂c/∂y (−δΓ/V²) = 2 F/V − (∂F/∂δΓ · δΓ)/V
        return (2.0 * np.asarray(forces) - dforces @ theta) / speed

    def circulation(self, speed, alpha, beta, theta):
        return self.aero.circulation(speed, alpha, beta, theta)


@dataclass
class DamageSizeParameters(_HeldControls):
    """F2: θ = [damage size in panels]."""

    aero: DamageSizeAero

    def __post_init__(self) -> None:
        self.n_params = 1
        self.lower = np.zeros(1)
        self.upper = np.array([self.aero.theta_max])
        # half the growth ordering: an uninformative prior over the admissible sizes
        self.prior_sigma = 0.5 * self.aero.theta_max

    def forces_and_jacobian(self, speed, alpha, beta, density, theta):
        f, d = self.aero.forces_and_gradient(speed, alpha, beta, density, float(theta[0]))
        return f, d[:, None]

    def forces(self, speed, alpha, beta, density, theta):
        return self.forces_and_jacobian(speed, alpha, beta, density, theta)[0]

    def speed_derivative(self, speed, forces, dforces, theta):
        return 2.0 * np.asarray(forces) / speed  # θ is a size: the loads are ∝ V²

    def circulation(self, speed, alpha, beta, theta):
        return self.aero.circulation(speed, alpha, beta, float(theta[0]))


@dataclass(frozen=True)
class FilterSettings:
    """Tuning of one filter (paper defaults where the paper gives them).

    q_param: process-noise spectral density on each parameter state (paper: 1; units of
    θ²/s); q_state: on the motion states (paper: 0); leakage ζ (1/s); initial σ of the
    motion states (SI, 6) and of θ (``sigma0_param``; None = the parameter model's own
    prior, :attr:`ParameterModel.prior_sigma`, resolved when the filter is built); substeps:
    Euler steps per measurement interval. Each formulation's defaults:
    :data:`testbed.estimation.factory.DEFAULT_SETTINGS`.
    """

    q_param: float = 1.0
    q_state: tuple[float, ...] = (0.0,) * N_STATE
    leakage: float = 0.0
    sigma0_state: tuple[float, ...] = (0.5, 0.005, 0.005, 5.0, 5.0, 5.0)
    sigma0_param: float | None = 10.0
    substeps: int = 2
    nis_limit: float = 1000.0
    divergence_count: int = 20
    p_floor: float = 1e-12


class GuardedFilter:
    """The guards both filter kinds share (module docstring, "Guards"): the state ``x``,
    covariance ``P`` and ``settings.p_floor`` of the subclass; divergence is recorded,
    not raised."""

    x: np.ndarray
    P: np.ndarray
    nis: float
    _high_nis: int
    floor_events: int
    diverged: bool
    diverged_at: float | None
    divergence_reason: str

    def _guard_covariance(self, p: np.ndarray) -> np.ndarray:
        """p symmetrised, its eigenvalues floored at ``p_floor`` if rounding made it
        indefinite (a non-finite p is left to :meth:`_finite`)."""
        p = 0.5 * (p + p.T)
        if is_positive_definite(p):  # the usual case: nothing to repair
            return p
        if not np.all(np.isfinite(p)):
            return p  # reported as divergence by _finite
        w, v = np.linalg.eigh(p)
        if w.min() < self.settings.p_floor:
            self.floor_events += 1
            w = np.maximum(w, self.settings.p_floor)
            p = (v * w) @ v.T
            p = 0.5 * (p + p.T)  # exactly symmetric again (the propagation keeps it so)
        return p

    def _finite(self, where: str, t: float | None) -> bool:
        """False (and diverged) on a non-finite state or covariance."""
        if finite_sums(self.x, self.P):
            return True
        self._diverge(t, f"non-finite state or covariance after {where}")
        return False

    def _count_high_nis(self, t: float) -> None:
        """Diverged after ``divergence_count`` consecutive updates with NIS above
        ``nis_limit``."""
        s = self.settings
        self._high_nis = self._high_nis + 1 if self.nis > s.nis_limit else 0
        if self._high_nis >= s.divergence_count:
            self._diverge(t, f"NIS above {s.nis_limit:g} for {self._high_nis} consecutive "
                          "updates")  # fmt: skip

    def _diverge(self, t: float | None, reason: str) -> None:
        self.diverged = True
        self.diverged_at = t
        self.divergence_reason = reason

    @property
    def sigma(self) -> np.ndarray:
        """The standard deviations of the state (√ of P's diagonal)."""
        return np.sqrt(np.maximum(self.P.diagonal(), 0.0))


class DamageEKF(GuardedFilter):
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
        self.x = np.concatenate([np.asarray(x0, float), np.asarray(theta0, float)])
        sigma0 = settings.sigma0_param if settings.sigma0_param is not None else params.prior_sigma
        if sigma0 is None:
            raise ValueError(f"{name}: sigma0_param is needed (the parameter model has no prior)")
        sig = np.concatenate([settings.sigma0_state, np.full(p, sigma0)])
        self.P = np.diag(sig**2)
        self.R = np.asarray(R, float)
        q = np.concatenate([settings.q_state, np.full(p, settings.q_param)])
        self.Q = np.diag(q)
        self.y = np.zeros(self.R.shape[0])  # the last innovation z − h(x̂⁻)
        self.leak = np.full(p, settings.leakage)
        self._bounded = bool(np.isfinite(params.lower).any() or np.isfinite(params.upper).any())
        self._memo: tuple[tuple, tuple[np.ndarray, np.ndarray, Forces]] | None = None
        self._memo_hit = False  # whether the last _model call was served by _memo
        self._logged_reused = True  # whether the last propagation started from forces()'s
        self.diverged = False
        self.diverged_at: float | None = None
        self.divergence_reason = ""
        self.nis = float("nan")
        self._high_nis = 0
        self.floor_events = 0

    # -- model ------------------------------------------------------------------------
    def _model(self, xa: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, Forces]:
        """f(x_a) and F = ∂f/∂x_a at the augmented state for inputs u, and the loads.

        The last evaluation is remembered (read-only arrays), keyed by everything it
        depends on — x_a, u and the held control deflections: the loads logged at the
        updated estimate are the next propagation's starting point, and the measurement
        update asks for h and H at the same state."""
        key = (xa.tobytes(), u.tobytes(), tuple(self.params.controls.items()))
        if self._memo is not None and self._memo[0] == key:
            self._memo_hit = True
            return self._memo[1]
        self._memo_hit = False
        atm = isa(float(xa[5]))
        forces, dforces = self.params.forces_and_jacobian(
            float(xa[0]), float(u[0]), float(u[1]), atm.density, xa[N_STATE:]
        )
        af = self.airframe
        dforces = np.ascontiguousarray(dforces)
        dforces_dv = self.params.speed_derivative(float(xa[0]), forces, dforces, xa[N_STATE:])
        f, big_f = augmented_model(
            xa, float(u[2]), float(u[3]), np.asarray(forces), dforces_dv, dforces, self.leak,
            atm.density_gradient / atm.density, af.mass, af.thrust_max, af.gravity,
        )  # fmt: skip
        f.flags.writeable = big_f.flags.writeable = False
        out = (f, big_f, forces)
        self._memo = (key, out)
        return out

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
        evaluated at the start of each sub-step. An estimate that leaves the atmosphere
        model's range makes the filter diverge (reported, not raised)."""
        if self.diverged or dt <= 0.0:
            return
        try:
            self._propagate(inputs, t0, dt)
        except InputError as exc:
            self._diverge(t0 + dt, f"estimate left the model in the propagation: {exc}")

    def _propagate(self, inputs: Callable[[float], np.ndarray], t0: float, dt: float) -> None:
        h = dt / self.settings.substeps
        x, p = self.x, self.P
        # the Jacobian F is evaluated once, at the start of the interval (Table 1: F at x̂),
        # the state derivative at every sub-step
        f, big_f, _ = self._model(x, inputs(t0))
        # did the logged estimate's loads (:meth:`forces`) serve as this starting point?
        self._logged_reused = self._memo_hit
        hq = h * self.Q
        for k in range(self.settings.substeps):
            if k:
                f = self._derivative(x, inputs(t0 + k * h))
            x = x + h * f
            fp = big_f @ p
            p = p + h * (fp + fp.T) + hq  # P Fᵀ = (F P)ᵀ: P stays exactly symmetric
        self.x = x
        self.P = p  # definiteness is checked (and repaired) after the update
        self._guard_state()
        self._check("propagation")

    def update(self, z: np.ndarray, u: np.ndarray, t: float) -> None:
        """Measurement update with z (Eq. 5) at time t (Joseph form)."""
        if self.diverged:
            return
        try:
            f, big_f, _ = self._model(self.x, u)
        except InputError as exc:
            self._diverge(t, f"estimate left the model: {exc}")
            return
        hx, h = measurement_model(self.x, f, big_f)
        self.y = _residual(z, hx)
        try:
            self.x, p, self.nis = joseph_update(self.x, self.P, self.y, h, self.R)
        except (np.linalg.LinAlgError, ValueError) as exc:
            self._diverge(t, f"update failed: {exc}")
            return
        self.P = self._guard_covariance(p)
        self._guard_state()
        self._count_high_nis(t)
        self._check("update", t)

    # -- guards -----------------------------------------------------------------------
    def _guard_state(self) -> None:
        if self._bounded:
            th = self.x[N_STATE:]
            self.x[N_STATE:] = np.clip(th, self.params.lower, self.params.upper)

    def _check(self, where: str, t: float | None = None) -> None:
        if self._finite(where, t) and self.x[0] <= 0.0:
            self._diverge(t, f"non-positive airspeed after {where}")

    # -- outputs ----------------------------------------------------------------------

    def forces(self, u: np.ndarray) -> Forces:
        """(L, D, S) in N at the current estimate (NaN where the estimate lies outside the
        model, e.g. above the atmosphere's range after a divergence).

        The whole model (f, F) is evaluated and remembered while the next propagation
        starts from it (the inputs and held deflections unchanged over the interval: the
        point-mass truth); when the last one did not (the six-DOF truth's measured
        deflections move every sample), the loads alone — the same values."""
        x = self.x
        try:
            if self._logged_reused:
                return self._model(x, u)[2]
            rho = isa(float(x[5])).density
            return self.params.forces(float(x[0]), float(u[0]), float(u[1]), rho, x[N_STATE:])
        except InputError:
            return (math.nan, math.nan, math.nan)

    def circulation(self, u: np.ndarray) -> np.ndarray:
        x = self.x
        return self.params.circulation(float(x[0]), float(u[0]), float(u[1]), x[N_STATE:])


# -- compiled kernels (the per-step arithmetic; Python's per-operation cost would dominate) --
@nb.njit(cache=True, error_model="numpy")
def measurement_model(
    xa: np.ndarray, f: np.ndarray, big_f: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """h(x_a) = [x, V̇, γ̇, χ̇] (Eq. 5) and H = [I 0; F_{V,γ,χ}] (9, n) from f and F."""
    n = xa.size
    hx = np.empty(N_STATE + 3)
    h = np.zeros((N_STATE + 3, n))
    for i in range(N_STATE):
        hx[i] = xa[i]
        h[i, i] = 1.0
    for i in range(3):
        hx[N_STATE + i] = f[i]
        for j in range(n):
            h[N_STATE + i, j] = big_f[i, j]
    return hx, h


@nb.njit(cache=True, error_model="numpy")
def joseph_update(
    x: np.ndarray, p: np.ndarray, y: np.ndarray, h: np.ndarray, r: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float]:
    """Kalman measurement update in Joseph form for innovation y = z − h(x⁻), Jacobian H
    and noise covariance R: K = P Hᵀ S⁻¹ with S = H P Hᵀ + R, x⁺ = x + K y,
    P⁺ = (I − K H) P (I − K H)ᵀ + K R Kᵀ (positive semi-definite for any gain, so rounding
    cannot make it indefinite the way P − K H P can). Returns x⁺, P⁺ and the normalised
    innovation squared yᵀ S⁻¹ y. S is factorised by Cholesky; ValueError if it is not
    positive definite. Plain loops: these matrices are at most a few tens wide, and loops
    compile in a fraction of the time numba's BLAS/LAPACK bindings take."""
    n, m = x.size, y.size
    pht = _product(p, h.T)
    s = _product(h, pht)
    for i in range(m):
        for j in range(m):
            s[i, j] += r[i, j]
    ell = _cholesky(s)
    if not ell[0, 0] == ell[0, 0]:  # NaN marks a failed factorisation
        raise ValueError("innovation covariance S is not positive definite")
    # K = P Hᵀ S⁻¹: solve S Kᵀ = (P Hᵀ)ᵀ, one row of K at a time
    k = np.empty((n, m))
    for i in range(n):
        row = _cholesky_solve(ell, pht[i])
        for j in range(m):
            k[i, j] = row[j]
    w = _cholesky_solve(ell, y)
    nis = 0.0
    for i in range(m):
        nis += y[i] * w[i]
    x_new = np.empty(n)
    for i in range(n):
        acc = x[i]
        for j in range(m):
            acc += k[i, j] * y[j]
        x_new[i] = acc
    ikh = _product(k, h)
    for i in range(n):
        for j in range(n):
            ikh[i, j] = (1.0 if i == j else 0.0) - ikh[i, j]
    p_new = _product(_product(ikh, p), ikh.T)
    krk = _product(_product(k, r), k.T)
    for i in range(n):
        for j in range(n):
            p_new[i, j] += krk[i, j]
    return x_new, p_new, nis


@nb.njit(cache=True, error_model="numpy")
def nees(p: np.ndarray, e_state: np.ndarray, e_param: np.ndarray) -> tuple[float, float]:
    """Normalised estimation error squared of the motion states (the first e_state.size) and
    of the parameters, each against its own marginal block of P (NaN where a block is not
    positive definite)."""
    out = np.full(2, np.nan)
    lo = 0
    for b in range(2):
        e = e_state if b == 0 else e_param
        ell = _cholesky(p[lo : lo + e.size, lo : lo + e.size])
        if ell[0, 0] == ell[0, 0]:
            w = _cholesky_solve(ell, e)
            acc = 0.0
            for i in range(e.size):
                acc += e[i] * w[i]
            out[b] = acc
        lo += e.size
    return out[0], out[1]


@nb.njit(cache=True, error_model="numpy")
def finite_sums(x: np.ndarray, p: np.ndarray) -> bool:
    """Whether the sums of x (n,) and of p (n, n) are both finite: one running sum per
    array, so a NaN or ±inf entry (or an overflow) makes it False (compiled: the guard runs
    twice per filter step)."""
    acc = 0.0
    for i in range(x.size):
        acc += x[i]
    if not math.isfinite(acc):
        return False
    acc = 0.0
    for i in range(p.shape[0]):
        for j in range(p.shape[1]):
            acc += p[i, j]
    return math.isfinite(acc)


@nb.njit(cache=True, error_model="numpy")
def is_positive_definite(a: np.ndarray) -> bool:
    """Whether the symmetric matrix a has a Cholesky factor (every pivot finite and > 0)."""
    ell = _cholesky(a)
    return bool(ell[0, 0] == ell[0, 0])


@nb.njit(cache=True, error_model="numpy")
def _cholesky(a: np.ndarray) -> np.ndarray:
    """Lower Cholesky factor L (L Lᵀ = a) of a symmetric matrix; L[0, 0] is NaN if a pivot
    is not finite and positive."""
    n = a.shape[0]
    ell = np.zeros((n, n))
    for j in range(n):
        d = a[j, j]
        for q in range(j):
            d -= ell[j, q] * ell[j, q]
        if not (d > 0.0 and d < np.inf):  # also catches NaN
            ell[0, 0] = np.nan
            return ell
        ell[j, j] = math.sqrt(d)
        for i in range(j + 1, n):
            v = a[i, j]
            for q in range(j):
                v -= ell[i, q] * ell[j, q]
            ell[i, j] = v / ell[j, j]
    return ell


@nb.njit(cache=True, error_model="numpy")
def _cholesky_solve(ell: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with L Lᵀ x = b (forward, then back substitution)."""
    n = b.size
    v = np.empty(n)
    for i in range(n):
        acc = b[i]
        for q in range(i):
            acc -= ell[i, q] * v[q]
        v[i] = acc / ell[i, i]
    out = np.empty(n)
    for i in range(n - 1, -1, -1):
        acc = v[i]
        for q in range(i + 1, n):
            acc -= ell[q, i] * out[q]
        out[i] = acc / ell[i, i]
    return out


@nb.njit(cache=True, error_model="numpy")
def _product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b for 2-D arrays of any layout."""
    n, m, q = a.shape[0], a.shape[1], b.shape[1]
    out = np.zeros((n, q))
    for i in range(n):
        for t in range(m):
            ait = a[i, t]
            if ait != 0.0:
                for j in range(q):
                    out[i, j] += ait * b[t, j]
    return out


def _residual(z: np.ndarray, hx: np.ndarray) -> np.ndarray:
    """z − h(x) with the heading residual wrapped to (−π, π]."""
    y = z - hx
    y[ICHI] = math.remainder(y[ICHI], 2.0 * math.pi)
    return y
