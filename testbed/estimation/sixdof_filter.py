"""F3: the damage size θ estimated from the six-DOF sensors with the whole airframe's
forces and moments (docs/sixdof-estimation.md derives it and gives the choices).

State x = [p, q, r, θ, b_F (3), b_M (3), k_e, k_a, k_r, p_g, q_g, r_g] (rad/s, panels, N,
N·m, —, rad/s): the body rates, F2's damage size along the growth ordering (interpolated
between whole groups), random-walk biases of the model's body force and moment (about the
reference point), corrections of the elevator's, ailerons' and rudder's effectiveness —
what the filter's coarser lattice, profile model and inertia get wrong about the undamaged
aircraft, learned in flight before any damage — and the rotary gusts. The corrections scale
each surface's load derivative of the current configuration, D(θ) = ∂[F; M]/∂δ (6 × 3):
[F; M] += D(θ) diag(k) (δ − δ₀), δ₀ the first measured deflections (a lost tip takes part
of the aileron with it, and D(θ) knows); they are held at zero in turbulence. With
``angle_corrections`` five more states c = [ΔC_Zα, ΔC_mα, ΔC_Yβ, ΔC_lβ, ΔC_nβ] (per rad)
correct the lattice's flow-angle derivatives: [F; M] += q̄ S [0, ΔC_Yβ Δβ, ΔC_Zα Δα,
b ΔC_lβ Δβ, c̄ ΔC_mα Δα, b ΔC_nβ Δβ] (Δ from the first sample's α, β; ċ = w_c).

Model (:mod:`testbed.flight.rigid_body`), with the loads F(θ, ω_a), M(θ, ω_a) of the whole
airframe lattice (every surface, the aerodynamic rates ω_a = ω − ω_g, the measured surface
deflections, profile and fuselage terms: :class:`~testbed.flight.airframe.
DamageSizeAirframe`) at the measured air data (V, α, β; density from the barometric
altitude):

    ω̇ = J⁻¹ (M + r_ref × F + r_T × T e_x − ω × J ω),
    [F; M] = [F(θ, ω − ω_g); M(θ, ω − ω_g)] + b + D(θ) diag(k) (δ − δ₀),
    θ̇ = −ζ θ + w_θ,   ḃ = w_b,   k̇ = w_k,   ω̇_g = −ω_g / τ + w_g,

observed through the IMU: z = [p, q, r, a_x, a_y, a_z] = [ω, (F + T e_x)/m] + v.
The accelerometers see the force equation directly (equation error: no velocity states);
the gyros see the moment equation through the rates' dynamics (output error). The air-data,
surface-position and thrust noise enter through the model: their covariance is mapped
through the model's sensitivities once, at the first sample, into R (accelerometers) and
the rates' process noise. The rotary gusts (the gust field's gradients) are Gauss–Markov
states with the stationary σ_g of the turbulence level the filter is told, held at zero in
calm air (``gust_states = false``: white noise on the rates instead, spectral density
2 τ σ_g²); with ``vane_gusts`` the pitch and yaw gusts observed from the vanes
(:class:`~testbed.estimation.vane_gusts.VaneGustObserver`) are known inputs, ω_a = ω − ω̂_g −
ω_g, and the states model the observation's error.

θ is constant between detected changes: an NIS short/long-ratio test resets its variance at
an onset. Discrete EKF at the sensor rate: Euler propagation over the interval with the
inputs held from its start (from the update's linearisation), P ← Φ P Φᵀ + Q_d
(Φ = I + Δt A), Joseph-form update (:func:`~testbed.estimation.filters.joseph_update`), θ
clipped to [0, θ_max], the same divergence guards as the point-mass filters.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numba as nb
import numpy as np

from testbed.estimation.filters import GuardedFilter, joseph_update, nees
from testbed.estimation.sixdof_sensors import IMU, INDEX, SixDofSensorConfig
from testbed.estimation.vane_gusts import VaneGustObserver
from testbed.flight.airframe import AirState, DamageSizeAirframe
from testbed.flight.atmosphere import isa
from testbed.flight.rigid_body import RigidBody, skew

N_RATES = 3
N_STATE = 16  # p, q, r, θ, b_F (3), b_M (3), k (3), ω_g (3); + c (5) with angle corrections
ITHETA = 3
STATE_NAMES = ("p", "q", "r", "theta", "bX", "bY", "bZ", "bl", "bm", "bn", "ke", "ka", "kr",
               "pg", "qg", "rg")  # fmt: skip
IGUST = slice(13, 16)
IANGLE = slice(16, 21)  # the flow-angle corrections c (SixDofFilterSettings.angle_corrections)
ANGLE_NAMES = ("cZa", "cma", "cYb", "clb", "cnb")
IBIAS = slice(4, 10)
IEFF = slice(10, 13)
SURFACES = ("elevator", "aileron", "rudder")
_IMU_IDX = np.array([INDEX[n] for n in IMU])
_NO_ANGLES = np.zeros((6, 0))  # the regressors without flow-angle corrections (empty)


@dataclass(frozen=True)
class SixDofFilterSettings:
    """F3's tuning (docs/sixdof-estimation.md, "Tuning"). Spectral densities: q_rate on the
    rates (model error, (rad/s)²/s), q_param on θ (panels²/s), q_bias_force (N²/s) and
    q_bias_moment ((N·m)²/s); leakage ζ (1/s); initial σ of the rates (rad/s), θ (panels),
    force and moment biases (N, N·m); q_effectiveness (1/s) and sigma0_effectiveness: the
    surfaces' effectiveness corrections k; sigma_force_model (N): the force model's error
    added to the accelerometers' noise; substeps: Euler steps per sample interval."""

    q_rate: float = 1e-6
    q_param: float = 0.0
    q_bias_force: float = 1e3
    q_bias_moment: float = 1e5
    leakage: float = 0.0
    sigma0_rate: float = 0.01
    sigma0_param: float = 0.1
    sigma0_bias_force: float = 5e3
    sigma0_bias_moment: float = 5e4
    q_effectiveness: float = 1e-6
    sigma0_effectiveness: float = 0.1
    # in turbulence the inner loop moves the surfaces against the gusts, so their motion
    # correlates with the unmodelled gust moments and k would learn those: held at 0
    effectiveness_in_turbulence: bool = False
    # corrections of the lattice's flow-angle derivatives, c = [ΔC_Zα, ΔC_mα, ΔC_Yβ, ΔC_lβ,
    # ΔC_nβ] (per rad; body axes, moments about the reference point): what the coarser
    # lattice gets wrong about the static stability, learned before any damage, which a
    # tail's or fin's tip loss would otherwise take into θ (docs/sixdof-estimation.md,
    # "Flow-angle corrections"); σ₀ (per rad) and random-walk density q_angle (1/rad²/s).
    # Off by default: they need inputs that move α and β (the identification scenario's)
    angle_corrections: bool = False
    sigma0_angle: float = 0.05
    q_angle: float = 1e-8
    # in turbulence the gusts move α and β with loads the model lacks: held at 0, as k
    angle_in_turbulence: bool = False
    # at a detected change the flow-angle corrections are held at their estimate (the
    # undamaged lattice's error), so that θ alone takes the damage's change of the
    # derivatives
    hold_angle_at_change: bool = False
    gust_scale: float = 1.0  # the told rotary gusts' σ is multiplied by this
    # the rotary gusts as Gauss–Markov states (True), or only as white noise on the rates;
    # gust_white: the share of their moment variance also given to the rates as white noise
    gust_states: bool = True
    gust_white: float = 0.0
    # the pitch and yaw gusts observed from the vanes (VaneGustObserver) and taken as
    # known inputs, the gust states then modelling only the observation's error, whose σ is
    # vane_gust_error times the told σ_g (docs/sixdof-estimation.md, "Rotary gusts from the
    # vanes"); in turbulence only
    vane_gusts: bool = True
    vane_gust_error: float = 0.35
    sigma_force_model: float = 500.0
    substeps: int = 1
    reuse_linearisation: bool = True  # propagate from the update's model (see _propagate)
    grouped: bool = True  # θ's loads between whole groups (strips, rings): docs/damage.md
    # change detection (docs/sixdof-estimation.md, "Detecting the onset"): when the NIS's
    # short exponential average (time constant detect_tau_s) exceeds detect_ratio times
    # its long one (baseline_tau_s, which the alarms themselves do not feed), θ's variance
    # is reset to sigma_reset² (None: (θ_max/2)²) and its correlations cleared; not again
    # within holdoff_s
    detect: bool = True
    # a second detector: the CUSUM of the told family's sizes on a hypothesis bank
    # (testbed.estimation.identifier.OnsetDetector), threshold in nats; off by default: it
    # finds tail tip losses the NIS test misses but costs ~0.5 ms per sample
    bank_detect: bool = False
    bank_threshold: float = 25.0
    # the bank detector's warm-up (s: no detection before; its second half calibrates the
    # bank's noise model) and its CUSUM's reference value (nats/s: evidence gained more
    # slowly than this is taken for the model's own error, as F4's detect_drift_per_s)
    bank_warmup_s: float = 3.0
    bank_drift_per_s: float = 0.0
    # the bank detector is armed while θ is below half a panel, or below this share of the
    # told family's smallest size if larger (0.5: while θ is nearer "no damage" than any
    # member, as after a false detection; docs/sixdof-estimation.md, "Detecting the onset")
    bank_armed_fraction: float = 0.5
    # at a detection whose change time is known (the bank detector's CUSUM), the filter
    # is rewound to its state before that time and the samples since replayed with θ's
    # variance reset (ReplayBuffer): the corrections that absorbed the damage in between
    # are undone; 0 keeps no history
    rewind_s: float = 3.0
    # at a detected change the effectiveness corrections k are held at their estimate (the
    # undamaged model's error), so that θ alone takes the damage's change of the surfaces'
    # effect (D(θ) knows it)
    hold_effectiveness_at_change: bool = False
    # at a detected change only the corrections of the surfaces whose panels the told
    # damage removes are held (D(θ) carries their loss; a free k trades it with θ)
    hold_affected_effectiveness: bool = False
    detect_tau_s: float = 0.3
    baseline_tau_s: float = 10.0
    detect_ratio: float = 2.2
    sigma_reset: float | None = None
    holdoff_s: float = 2.0
    nis_limit: float = 1000.0
    divergence_count: int = 20
    p_floor: float = 1e-12

    def __post_init__(self) -> None:
        for name in ("q_rate", "q_param", "q_bias_force", "q_bias_moment", "leakage",
                     "q_effectiveness", "sigma_force_model", "gust_scale", "gust_white",
                     "holdoff_s", "rewind_s", "vane_gust_error", "bank_warmup_s",
                     "bank_drift_per_s", "bank_armed_fraction", "q_angle"):  # fmt: skip
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"F3 {name} = {v}: expected a finite number >= 0")
        positive = (
            "sigma0_rate",
            "sigma0_param",
            "sigma0_bias_force",
            "sigma0_bias_moment",
            "sigma0_effectiveness",
            "sigma0_angle",
            "detect_tau_s",
            "baseline_tau_s",
            "nis_limit",
        )
        for name in positive:
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"F3 {name} = {v}: expected a finite number > 0")
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ValueError(f"F3 substeps = {self.substeps}: expected a whole number >= 1")
        if not self.detect_ratio >= 1.0:
            raise ValueError(f"F3 detect_ratio = {self.detect_ratio}: expected >= 1")


@dataclass(frozen=True)
class Inputs:
    """What F3 takes as known over an interval (measured): airspeed (m/s), density
    (kg/m³), α, β (rad), surface deflections (rad), thrust (N) and the rotary gusts
    observed from the vanes (rad/s, body axes, ω − ω_a; zero unless ``vane_gusts``)."""

    speed: float
    density: float
    alpha: float
    beta: float
    deflections: dict[str, float]
    thrust: float
    gust: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def air(self, rates: tuple[float, float, float]) -> AirState:
        """The condition at these inputs with the airmass-relative body rates ``rates``
        (rad/s; the filter's state, not an input)."""
        return AirState(self.speed, self.density, self.alpha, self.beta, rates, self.deflections)

    @classmethod
    def from_measurement(
        cls, z: np.ndarray, gust: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ) -> Inputs:
        """From a six-DOF sample (:data:`~testbed.estimation.sixdof_sensors.CHANNELS`);
        the density from the barometric altitude (ISA); ``gust`` the observed rotary gusts."""
        i = INDEX
        return cls(
            float(z[i["V"]]),
            isa(float(z[i["h_baro"]])).density,
            float(z[i["alpha"]]),
            float(z[i["beta"]]),
            {k: float(z[i[k]]) for k in SURFACES},
            float(z[i["thrust"]]),
            gust,
        )


class SixDofDamageEKF(GuardedFilter):
    """F3 (module docstring)."""

    formulation = "F3"

    def __init__(
        self,
        name: str,
        aero: DamageSizeAirframe,
        body: RigidBody,
        sensors: SixDofSensorConfig,
        z0: np.ndarray,
        settings: SixDofFilterSettings,
        theta0: float = 0.0,
        rotary_gust_sigma: tuple[float, float, float] = (0.0, 0.0, 0.0),
        gust_time_s: float = 0.0,
    ):
        self.name = name
        self.aero = aero
        self.body = body
        self.settings = s = settings
        self.j_inv = body.inertia_inv
        n_angle = len(ANGLE_NAMES) if s.angle_corrections else 0
        self.x = np.zeros(N_STATE + n_angle)
        self.x[0:3] = z0[_IMU_IDX[3:6]]
        self.x[ITHETA] = theta0
        self._covariances(n_angle, z0, rotary_gust_sigma, gust_time_s)
        self.sensors = sensors
        self.u = Inputs.from_measurement(z0)
        self.delta0 = np.array([self.u.deflections[k] for k in SURFACES])
        system = aero.aero.system
        # the flow angles' reference (the first sample's) and the coefficients' dimensions
        self._angle_ref = (self.u.alpha, self.u.beta, n_angle)
        self._angle_dims = (system.sref, system.cref, system.bref)
        names = aero.aero.lattice_controls
        # columns of the lattice's control derivatives in SURFACES order
        self._surface_cols = np.array([3 + names.index(k) for k in SURFACES])
        self.R, self.q_input = self._input_noise(z0)
        self.q_gust = self._gust_noise(gust_time_s)
        self.theta_max = aero.theta_max
        self.y = np.zeros(6)
        self.nis = math.nan
        self._high_nis = 0
        self.diverged = False
        self.diverged_at: float | None = None
        self.divergence_reason = ""
        self.floor_events = 0
        self._linearised: tuple | None = None  # the last update's (x⁻, ω̇, A)
        self._qd: dict[float, np.ndarray] = {}
        self.nis_average = float(self.R.shape[0])  # both start at its expectation
        self.nis_baseline = float(self.R.shape[0])
        self.resets: list[float] = []  # times θ's covariance was reset (change detected)
        # Σ over the updates of the slow states' covariance reduction P⁻ − P⁺: what the
        # consistency test's drift part needs (EstimateReport.slow_information)
        self.slow_information_all = np.zeros((self._slow.size, self._slow.size))

    def _covariances(self, n_angle: int, z0: np.ndarray, rotary_gust_sigma: tuple,
                     gust_time_s: float) -> None:  # fmt: skip
        """The initial covariance ``P`` and the random walks' intensities ``q`` (diagonal,
        the settings' σ₀ and q), the rotary gusts' σ (``gust``, rad/s) and the vanes'
        observer; in turbulence the states the settings hold (the effectiveness, the flow
        angles' corrections) held, and the gust states stationary Gauss–Markov
        (docs/sixdof-estimation.md); the slow states the drift test judges."""
        s = self.settings
        aero = self.aero
        sig = np.array([s.sigma0_rate] * 3 + [s.sigma0_param] + [s.sigma0_bias_force] * 3
                       + [s.sigma0_bias_moment] * 3 + [s.sigma0_effectiveness] * 3
                       + [1e-9] * 3 + [s.sigma0_angle] * n_angle)  # fmt: skip
        self.P = np.diag(sig**2)
        self.q = np.array([s.q_rate] * 3 + [s.q_param] + [s.q_bias_force] * 3
                          + [s.q_bias_moment] * 3 + [s.q_effectiveness] * 3
                          + [0.0] * 3 + [s.q_angle] * n_angle)  # fmt: skip
        self._eye = np.eye(self.x.size)
        self.gust = s.gust_scale * np.asarray(rotary_gust_sigma, dtype=float)
        self.gust_tau = gust_time_s if gust_time_s > 0.0 else 1.0
        held = 1e-9**2  # a held state's variance (P stays definite)
        # the vanes observe q_g and r_g: the gust states then model the observation's error
        self.vane = (
            VaneGustObserver(aero.aero.system.bref) if s.vane_gusts and self.gust.any() else None
        )
        self.vane_state = self.vane.start(z0) if self.vane is not None else None
        if self.vane is not None:
            self.gust = self.gust * np.array([1.0, s.vane_gust_error, s.vane_gust_error])
        if self.gust.any() and not s.effectiveness_in_turbulence:
            self.P[10:13, 10:13] = np.diag([held] * 3)
            self.q[10:13] = 0.0
        # the random-walk states the consistency test's drift part judges (slow_index)
        self._slow = np.r_[np.arange(IBIAS.start, IBIAS.stop), IANGLE.start + np.arange(n_angle)]
        # their block of P: slices without the corrections (a fancy index costs ~3× more)
        self._slow_block = (IBIAS, IBIAS) if not n_angle else np.ix_(self._slow, self._slow)
        self._angles_free = n_angle > 0
        if n_angle and self.gust.any() and not s.angle_in_turbulence:
            self.P[IANGLE, IANGLE] = np.diag([held] * n_angle)
            self.q[IANGLE] = 0.0
            self._angles_free = False
        if self.gust.any() and s.gust_states:  # stationary Gauss–Markov: P = σ², q = 2σ²/τ
            self.P[IGUST, IGUST] = np.diag(np.maximum(self.gust**2, held))
            self.q[IGUST] = 2.0 * self.gust**2 / self.gust_tau

    # -- noise ------------------------------------------------------------------------
    def _input_noise(self, z0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """R of [gyros, accelerometers] and the rates' discrete process noise per unit
        interval² from the measured inputs' noise, mapped through the model at the first
        sample by central differences (module docstring)."""
        cfg, body = self.sensors, self.body
        gyro = cfg.sigma(IMU[3:6])
        acc = cfg.sigma(IMU[0:3])
        r_acc = np.diag(acc**2 + (self.settings.sigma_force_model / body.mass) ** 2)
        q_w = np.zeros((3, 3))
        x = self.x.copy()
        pairs = []  # the inputs one σ above and below the first sample's, per noise source
        for name in ("V", "alpha", "beta", "h_baro", *SURFACES, "thrust"):
            sigma = cfg.channels[name].sigma
            if sigma == 0.0:
                continue
            k = INDEX[name]
            zp, zm = z0.copy(), z0.copy()
            zp[k] += sigma
            zm[k] -= sigma
            pairs.append((Inputs.from_measurement(zp), Inputs.from_measurement(zm)))
        if self.vane is not None:
            # the vanes' noise passes the observer's high-pass as white noise of σ_vane/τ on
            # the observed gusts (docs/sixdof-estimation.md, "Rotary gusts from the vanes")
            u0 = Inputs.from_measurement(z0)
            taus = self.vane.time_constants(u0.speed)
            for axis, name, tau in ((1, "alpha", taus[0]), (2, "beta", taus[1])):
                g = [0.0, 0.0, 0.0]
                g[axis] = cfg.channels[name].sigma / tau
                pairs.append((replace(u0, gust=tuple(g)), replace(u0, gust=tuple(-v for v in g))))
        for up, um in pairs:
            fp, wp = self._outputs(x, up)
            fm, wm = self._outputs(x, um)
            da, dw = 0.5 * (fp - fm), 0.5 * (wp - wm)  # one σ's effect
            r_acc += np.outer(da, da)
            q_w += np.outer(dw, dw)
        r = np.zeros((6, 6))
        r[0:3, 0:3] = np.diag(gyro**2)
        r[3:6, 3:6] = r_acc
        return r, q_w

    def _deflection_change(self, deflections: dict[str, float]) -> np.ndarray:
        """δ − δ₀ (3,), rad, in SURFACES order."""
        return np.array([deflections[k] for k in SURFACES]) - self.delta0

    def _angle_regressors(self, air: Inputs | AirState) -> np.ndarray:
        """∂[F; M]/∂c (6, n_c), body axes, about the reference point: the flow-angle
        corrections' load per unit of c (c per rad, so N·rad and N·m·rad), q̄ S (α − α₀) on
        Z, q̄ S c̄ (α − α₀) on m, q̄ S (β − β₀) on Y and q̄ S b (β − β₀) on l and n
        (docs/sixdof-estimation.md, "Flow-angle corrections"); (6, 0) without them."""
        alpha0, beta0, n = self._angle_ref
        if not n:
            return _NO_ANGLES
        out = np.zeros((6, n))
        sref, cref, bref = self._angle_dims
        qs = 0.5 * air.density * air.speed * air.speed * sref
        da, db = air.alpha - alpha0, air.beta - beta0
        out[2, 0] = qs * da
        out[4, 1] = qs * cref * da
        out[1, 2] = qs * db
        out[3, 3] = qs * bref * db
        out[5, 4] = qs * bref * db
        return out

    def _gust_noise(self, tau: float) -> np.ndarray:
        """The rotary gusts' effect (module docstring): adds their force variance to R
        (accelerometers) and returns the rates' process-noise spectral density (3, 3),
        (rad/s²)²·s, from the model's rate derivatives at the first sample."""
        share = self.settings.gust_white if self.settings.gust_states else 1.0
        if not self.gust.any() or share == 0.0:
            return np.zeros((3, 3))
        d_m, d_f = self.rate_sensitivities(self.u)
        cov = np.diag(share * self.gust**2)
        self.R[3:6, 3:6] += d_f @ cov @ d_f.T
        return 2.0 * tau * (d_m @ cov @ d_m.T)

    def rate_sensitivities(self, u: Inputs) -> tuple[np.ndarray, np.ndarray]:
        """(∂ω̇/∂ω_a (3, 3), 1/s; ∂(specific force)/∂ω_a (3, 3), m/s² per rad/s) of the
        model at the current state for inputs u: how aerodynamic rates — the rotary gusts'
        among them — move the rates' dynamics and the accelerometers."""
        x = self.x
        _, _, jac, _ = self.aero.loads(x[ITHETA], u.air(tuple(x[0:3].tolist())))
        d_w = jac[:, 0:3]
        d_m = self.j_inv @ (d_w[3:6] + skew(self.body.ref_arm) @ d_w[0:3])
        return d_m, d_w[0:3] / self.body.mass

    def _outputs(self, x: np.ndarray, u: Inputs) -> tuple[np.ndarray, np.ndarray]:
        """(specific force (3,), ω̇ (3,)) of the model at x for inputs u."""
        f, _ = self._model(x, u, jacobian=False)
        return f[1], f[0]

    # -- model ------------------------------------------------------------------------
    def _model(self, x: np.ndarray, u: Inputs, jacobian: bool = True):
        """((ω̇, specific force, F, M_ref), (A, H)) at x for inputs u (module docstring)."""
        # the aerodynamic rates: inertial minus the rotary gusts (observed and estimated)
        w_air = x[0:3] - x[IGUST] - np.asarray(u.gust)
        fm, d_theta, jac, djac = self.aero.loads(float(x[ITHETA]), u.air(tuple(w_air.tolist())))
        dd = self._deflection_change(u.deflections)
        body = self.body
        wdot, spec, force, moment, a, h = f3_model(
            x, fm, d_theta, jac, djac, self._surface_cols, dd, self._angle_regressors(u),
            float(u.thrust), body.inertia, self.j_inv, body.ref_arm, body.thrust_arm, body.mass,
            self.settings.leakage, self.gust_tau, jacobian,
        )  # fmt: skip
        out = (wdot, spec, force, moment)
        return out, ((a, h) if jacobian else None)

    def state_derivative(self, x: np.ndarray, u: Inputs) -> np.ndarray:
        """ẋ (n,) of the module docstring (the biases' mean derivative is zero)."""
        (wdot, *_), _ = self._model(x, u, jacobian=False)
        f = np.zeros(x.size)
        f[0:3] = wdot
        f[ITHETA] = -self.settings.leakage * x[ITHETA]
        f[IGUST] = -x[IGUST] / self.gust_tau
        return f

    def measurement(self, x: np.ndarray, u: Inputs) -> np.ndarray:
        """h(x) = [ω, specific force] (6,)."""
        (_, spec, *_), _ = self._model(x, u, jacobian=False)
        return np.concatenate([x[0:3], spec])

    # -- filter steps -----------------------------------------------------------------
    def step(self, z: np.ndarray, dt: float, t: float) -> None:
        """One sample: propagate over dt with the inputs held from the previous sample,
        then update with this sample's IMU against the model at this sample's inputs (the
        air data, surfaces and thrust measured with it), which are held from now on."""
        if self.diverged:
            return
        try:
            self._propagate(dt)
        except (ValueError, np.linalg.LinAlgError) as exc:
            self._diverge(t, f"model evaluation failed: {exc}")
            return
        try:
            gust = (0.0, 0.0, 0.0)
            if self.vane is not None:
                self.vane_state, gust = self.vane.step(self.vane_state, z, dt)
            self.u = Inputs.from_measurement(z, gust)
        except ValueError as exc:  # the atmosphere's range (InputError is a ValueError)
            self._diverge(t, f"measured inputs outside the model: {exc}")
            return
        try:
            self._update(z, t)
        except (ValueError, np.linalg.LinAlgError) as exc:
            self._diverge(t, f"model evaluation failed: {exc}")

    def _propagate(self, dt: float) -> None:
        s = self.settings
        h = dt / s.substeps
        x, p = self.x, self.P
        if self._linearised is not None:
            # the update's model at the prior x⁻ (same inputs): ẋ(x⁺) ≈ ẋ(x⁻) + A (x⁺ − x⁻),
            # exact for the loads' linear dependence on ω, θ (within a group), b, k, ω_g,
            # so the sample costs one model evaluation (docs/sixdof-estimation.md)
            x_prior, wdot_prior, a = self._linearised
            wdot = wdot_prior + a[0:3] @ (x - x_prior)
        else:
            (wdot, *_), (a, _) = self._model(x, self.u)
        phi = self._eye + h * a
        qd = self._qd.get(h)
        if qd is None:  # the discrete process noise of an interval (constant per step size)
            qd = np.diag(self.q * h)
            qd[0:3, 0:3] += self.q_input * h * h + self.q_gust * h
            self._qd[h] = qd
        for k in range(s.substeps):
            if k:
                wdot = self.state_derivative(x, self.u)[0:3]
            x = x.copy()
            x[0:3] += h * wdot
            x[ITHETA] -= h * s.leakage * x[ITHETA]
            x[IGUST] -= h * x[IGUST] / self.gust_tau
            p = phi @ p @ phi.T + qd
        self.x = x
        self.P = 0.5 * (p + p.T)
        self._clip()
        self._check("propagation")

    def _update(self, z: np.ndarray, t: float) -> None:
        if self.diverged:
            return
        (wdot, spec, *_), (a, h) = self._model(self.x, self.u)
        self._linearised = (self.x.copy(), wdot, a) if self.settings.reuse_linearisation else None
        zi = z[_IMU_IDX]
        hx = np.concatenate([self.x[0:3], spec])
        # z's order is [ax, ay, az, p, q, r]; the model's [p, q, r, ax, ay, az]
        self.y = np.concatenate([zi[3:6], zi[0:3]]) - hx
        p_slow = self.P[self._slow_block].copy()
        try:
            x, p, self.nis = joseph_update(self.x, self.P, self.y, h, self.R)
        except (np.linalg.LinAlgError, ValueError) as exc:
            self._diverge(t, f"update failed: {exc}")
            return
        self.x = x
        self.P = self._guard_covariance(p)
        self.slow_information_all = self.slow_information_all + (p_slow - self.P[self._slow_block])
        self._clip()
        self._detect(t)
        self._count_high_nis(t)
        self._check("update", t)

    def _detect(self, t: float) -> None:
        """The change detector of :class:`SixDofFilterSettings` (after an update)."""
        s = self.settings
        if not s.detect or not math.isfinite(self.nis):
            return
        dt = 1.0 / self.sensors.rate_hz
        self.nis_average += min(1.0, dt / s.detect_tau_s) * (self.nis - self.nis_average)
        holding = bool(self.resets) and t - self.resets[-1] < s.holdoff_s
        threshold = s.detect_ratio * self.nis_baseline
        if self.nis_average <= threshold and not holding:  # what the baseline learns from
            self.nis_baseline += min(1.0, dt / s.baseline_tau_s) * (self.nis - self.nis_baseline)
        if self.nis_average <= threshold or holding:
            return
        self.reset_size(t)

    def reset_size(self, t: float) -> bool:
        """A change detected at t: θ's variance reset to ``sigma_reset``² (None:
        (θ_max/2)²) and its correlations cleared — unless within ``holdoff_s`` of the last
        reset (False then)."""
        if self.resets and t - self.resets[-1] < self.settings.holdoff_s:
            return False
        self.reset_size_covariance()
        self.resets.append(t)
        return True

    def reset_size_covariance(self) -> None:
        """θ's variance set to ``sigma_reset``² (None: (θ_max/2)²), its correlations cleared."""
        s = self.settings
        sigma = s.sigma_reset if s.sigma_reset is not None else 0.5 * self.theta_max
        p = self.P
        p[ITHETA, :] = 0.0
        p[:, ITHETA] = 0.0
        p[ITHETA, ITHETA] = sigma * sigma
        held = [0, 1, 2] if s.hold_effectiveness_at_change else []
        if s.hold_affected_effectiveness and not held:
            held = self._affected_surfaces()
        idx = IEFF.start + np.array(held, dtype=int)
        if s.hold_angle_at_change and self.x.size > N_STATE:
            idx = np.r_[idx, np.arange(IANGLE.start, self.x.size)]
            self._angles_free = False
        if idx.size:
            p[idx, :] = 0.0
            p[:, idx] = 0.0
            p[idx, idx] = 1e-9**2
            self.q[idx] = 0.0
            self._qd.clear()

    def _affected_surfaces(self) -> list[int]:
        """The indices (SURFACES order) of the surfaces of which the told damage removes
        panels (their deflection moves a removed panel)."""
        lattice = self.aero.aero.system.lattice
        removed = self.aero.damage.removed
        names = [c.name for c in lattice.controls]
        out = []
        for k, name in enumerate(SURFACES):
            if name in names:
                moved = np.abs(lattice.controls[names.index(name)].dnormal).max(axis=1) > 1e-9
                if moved[removed].any():
                    out.append(k)
        return out

    # the state a sample changes (ReplayBuffer); the settings, model and noise do not
    _SNAPSHOT = (
        "u",
        "y",
        "nis",
        "_high_nis",
        "_linearised",
        "nis_average",
        "nis_baseline",
        "slow_information_all",
        "vane_state",
    )

    def snapshot(self) -> tuple:
        """What :meth:`step` changes, copied: restored by :meth:`restore`."""
        return (self.x.copy(), self.P.copy(), *(getattr(self, k) for k in self._SNAPSHOT))

    def restore(self, snap: tuple) -> None:
        """The filter as it was at :meth:`snapshot` (the change detections kept)."""
        self.x, self.P = snap[0].copy(), snap[1].copy()
        for k, v in zip(self._SNAPSHOT, snap[2:], strict=True):
            setattr(self, k, v)

    # -- guards -----------------------------------------------------------------------
    def _clip(self) -> None:
        self.x[ITHETA] = min(max(self.x[ITHETA], 0.0), self.theta_max)

    def _check(self, where: str, t: float | None = None) -> None:
        self._finite(where, t)

    # -- outputs ----------------------------------------------------------------------
    @property
    def slow_index(self) -> np.ndarray:
        """The state indices of the random walks the consistency test's drift part judges
        (EstimateReport.slow_states): the force and moment biases, and the flow-angle
        corrections while they are estimated (not held in turbulence or at a change).
        docs/sixdof-estimation.md, "Flow-angle corrections"."""
        return self._slow if self._angles_free else self._slow[:6]

    def slow_information(self) -> np.ndarray:
        """Σ over the updates of P⁻ − P⁺ of :attr:`slow_index`'s states (k × k)."""
        k = self.slow_index.size
        return self.slow_information_all[:k, :k]

    @property
    def theta(self) -> float:
        return float(self.x[ITHETA])

    def model_loads(self, air: AirState, x: np.ndarray | None = None) -> np.ndarray:
        """The estimated model's [force; moment about the reference point] (6,) in body
        axes (N, N·m) at the condition ``air`` — the estimate's loads,
        biases and effectiveness corrections included — at the current state, or at the
        state ``x`` if given."""
        x = self.x if x is None else x
        theta = min(max(float(x[ITHETA]), 0.0), self.theta_max)
        fm, jac = self.aero.loads_at(theta, air)
        dd = self._deflection_change(air.deflections)
        return (fm + x[4:10] + (jac[:, self._surface_cols] * dd) @ x[10:13]
                + self._angle_regressors(air) @ x[IANGLE])  # fmt: skip

    def nees(self, true_rates: np.ndarray, true_theta: float) -> tuple[float, float]:
        """NEES of the motion states (the body rates) and of θ, each against its own block of
        P (NaN where a block is not positive definite)."""
        e = self.x[0:3] - np.asarray(true_rates, dtype=float)
        block = np.ascontiguousarray(self.P[0:4, 0:4])
        return nees(block, e, np.array([self.x[ITHETA] - true_theta]))


class ReplayBuffer:
    """F3's recent samples, each with the filter's state before it, over ``span_s``: at a
    detected change whose start t₀ is estimated, :meth:`rewind` restores the state before
    the first sample after t₀, resets θ's variance there and replays the samples since —
    so that the biases and effectiveness corrections, which absorb part of the damage
    while it goes undetected (a tail tip's pitching moment into k_e and b_m), learn from
    the damaged samples only with θ free to take them (docs/sixdof-estimation.md,
    "Detecting the onset")."""

    def __init__(self, span_s: float):
        self.span_s = span_s
        self._entries: deque = deque()  # (t, dt, z, the filter's state before the sample)

    def record(self, filt: SixDofDamageEKF, z: np.ndarray, dt: float, t: float) -> None:
        """Before the filter steps the sample z at t."""
        self._entries.append((t, dt, z, filt.snapshot()))
        while self._entries and self._entries[0][0] < t - self.span_s:
            self._entries.popleft()

    def rewind(self, filt: SixDofDamageEKF, t0: float) -> int:
        """Replay from the first recorded sample after t₀ (the oldest kept if t₀ is older)
        with θ's variance reset; returns the number of samples replayed."""
        entries = [e for e in self._entries if e[0] > t0] or list(self._entries)
        if not entries or filt.diverged:
            return 0
        filt.restore(entries[0][3])
        filt.reset_size_covariance()
        for t, dt, z, _ in entries:
            filt.step(z, dt, t)
        return len(entries)


@nb.njit(cache=True, error_model="numpy")
def f3_model(
    x, fm, d_theta, jac, djac, cols, dd, ang, thrust, inertia, j_inv, ref_arm, thrust_arm,
    mass, leakage, gust_tau, jacobian,
):  # fmt: skip
    """F3's model (module docstring) from the airframe's loads at the state's θ and
    aerodynamic rates — fm = [F; M] (6,), d_theta = ∂fm/∂θ, jac = ∂fm/∂(p, q, r, δ…) and
    djac = ∂jac/∂θ — compiled (it runs twice per sample): (ω̇, specific force, F, M_ref, A,
    H). The effectiveness corrections D(θ) diag(k) (δ − δ₀) use the deflection columns
    ``cols`` of jac; their rate dependence (∂²[F; M]/∂δ∂ω · k, second order) is left out of
    A and H. ``ang`` (6, n − 16): the flow-angle corrections' regressors (states 16…)."""
    n = x.size
    na = ang.shape[1]
    jk = np.empty((6, 3))
    for m in range(6):
        for k in range(3):
            jk[m, k] = jac[m, cols[k]] * dd[k]
    force = np.empty(3)
    moment = np.empty(3)
    dth = np.empty(6)
    for m in range(6):
        corr = 0.0
        dcorr = 0.0
        for k in range(3):
            corr += jk[m, k] * x[10 + k]
            dcorr += djac[m, cols[k]] * dd[k] * x[10 + k]
        dth[m] = d_theta[m] + dcorr
        for k in range(na):
            corr += ang[m, k] * x[16 + k]
        if m < 3:
            force[m] = fm[m] + x[4 + m] + corr
        else:
            moment[m - 3] = fm[m] + x[4 + m] + corr
    w = x[0:3].copy()
    jw = _mv(inertia, w)
    m_cg = moment + _cross(ref_arm, force) + _cross(thrust_arm, np.array([thrust, 0.0, 0.0]))
    wdot = _mv(j_inv, m_cg - _cross(w, jw))
    spec = force / mass
    spec[0] += thrust / mass
    a = np.zeros((n, n))
    h = np.zeros((6, n))
    if not jacobian:
        return wdot, spec, force, moment, a, h
    arm = _skew(ref_arm)
    d_w = jac[:, 0:3].copy()
    dm_dw = d_w[3:6] + _mm(arm, d_w[0:3])
    gyro = _mm(_skew(w), inertia) - _skew(jw)
    a[0:3, 0:3] = _mm(j_inv, dm_dw - gyro)
    a[0:3, 3] = _mv(j_inv, dth[3:6] + _mv(arm, dth[0:3].copy()))
    a[0:3, 4:7] = _mm(j_inv, arm)
    a[0:3, 7:10] = j_inv
    a[0:3, 10:13] = _mm(j_inv, jk[3:6] + _mm(arm, jk[0:3]))
    a[0:3, 13:16] = -_mm(j_inv, dm_dw)
    if na:
        a[0:3, 16:n] = _mm(j_inv, ang[3:6] + _mm(arm, ang[0:3]))
    a[3, 3] = -leakage
    for k in range(3):
        a[13 + k, 13 + k] = -1.0 / gust_tau
        h[k, k] = 1.0
        h[3 + k, 4 + k] = 1.0 / mass
    for m in range(3):
        h[3 + m, 3] = dth[m] / mass
        for k in range(3):
            h[3 + m, k] = d_w[m, k] / mass
            h[3 + m, 10 + k] = jk[m, k] / mass
            h[3 + m, 13 + k] = -d_w[m, k] / mass
        for k in range(na):
            h[3 + m, 16 + k] = ang[m, k] / mass
    return wdot, spec, force, moment, a, h


@nb.njit(cache=True)
def _mv(a, v):
    """a @ v for a small matrix (loops: no BLAS binding to compile)."""
    out = np.zeros(a.shape[0])
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            out[i] += a[i, j] * v[j]
    return out


@nb.njit(cache=True)
def _mm(a, b):
    """a @ b for small matrices."""
    out = np.zeros((a.shape[0], b.shape[1]))
    for i in range(a.shape[0]):
        for t in range(a.shape[1]):
            for j in range(b.shape[1]):
                out[i, j] += a[i, t] * b[t, j]
    return out


@nb.njit(cache=True)
def _cross(a, b):
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@nb.njit(cache=True)
def _skew(v):
    out = np.zeros((3, 3))
    out[0, 1], out[0, 2] = -v[2], v[1]
    out[1, 0], out[1, 2] = v[2], -v[0]
    out[2, 0], out[2, 1] = -v[1], v[0]
    return out
