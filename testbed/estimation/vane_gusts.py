"""The rotary gusts q_g, r_g observed from the air-data vanes (docs/sixdof-estimation.md,
"Rotary gusts from the vanes").

In MIL-F-8785C's Dryden model (the form JSBSim's turbulence implements) the pitch- and
yaw-rate gusts are the vertical and lateral gust velocities' rates of change, low-passed
over the time the air takes to cross the span:

    q_g = −(1/V) · s / (1 + τ_q s) · w_g,   τ_q = 4b / (πV),
    r_g = +(1/V) · s / (1 + τ_r s) · v_g,   τ_r = 3b / (πV),

with the frozen field's signs (q_g = −∂w_g/∂x, r_g = +∂v_g/∂x, ω_a = ω − ω_g; docs/jsbsim.md,
"Turbulence"). The vanes measure the airmass-relative angles, the
IMU and attitude the inertial ones' rates: with u, v, w the body velocity (from V, α, β)
and a the specific force,

    α̇_kin = (u ẇ − w u̇) / (u² + w²),   β̇_kin = (V v̇ − v V̇) / (V² cos β),
    u̇ = r v − q w + a_x − g sin θ,  v̇ = p w − r u + a_y + g cos θ sin φ,
    ẇ = q u − p v + a_z + g cos θ cos φ,

so that e_α = α − ∫ α̇_kin dt = −w_g/V + const (and e_β likewise with v_g). The gust rate
is then the high-passed difference, ĝ = s/(1 + τ s) · e = (e − LP_τ e)/τ — no numerical
derivative, and the integral's drift (sensor bias, the constant) removed by the high-pass.
Discretised as JSBSim's MIL-spec recurrence is, ĝ_k = (1 − Δt/τ) ĝ_{k−1} + (e_k − e_{k−1})/τ
(the low-pass ē_k = ē_{k−1} + (Δt/τ)(e_{k−1} − ē_{k−1}), ĝ_k = (e_k − ē_k)/τ): unit gain at
low frequency, where a low-pass of the current sample would give 1 − Δt/τ (7 % at 50 Hz).
ĝ is the inertial minus the aerodynamic rate (ω − ω_a, as F3's gust states mean it): against
the six-DOF truth's, correlation 0.94–0.96 in light turbulence. p_g (the spanwise gradient of
w_g) is not seen by the vanes and stays zero.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from testbed.common.units import G0
from testbed.estimation.sixdof_sensors import INDEX

_I = INDEX
# the channels the observer reads, in the order kinematic_angle_rates unpacks them
_READ = np.array([INDEX[k] for k in ("V", "alpha", "beta", "p", "q", "r", "ax", "ay", "az",
                                     "phi", "theta")])  # fmt: skip


class VaneGustState(NamedTuple):
    """The observer's memory between samples: the integrals of the kinematic α̇ and β̇
    (rad), the low-passed differences ē and the last differences e (rad), and the last
    kinematic rates (rad/s, for the trapezoidal integral). A named tuple: one is made per
    sample, and a frozen dataclass costs several times as much to build."""

    alpha_int: float
    beta_int: float
    alpha_low: float
    beta_low: float
    alpha_err: float
    beta_err: float
    alpha_rate: float
    beta_rate: float


def kinematic_angle_rates(z: np.ndarray) -> tuple[float, float]:
    """(α̇, β̇) (rad/s) of the inertial velocity's angles from one six-DOF sample (the
    module docstring's kinematics; the body velocity from the measured V, α, β, which
    differ from the inertial by the gust, O(σ_w/V))."""
    return _angle_rates(*z[_READ].tolist())


def _angle_rates(speed, alpha, beta, p, q, r, ax, ay, az, phi, theta) -> tuple[float, float]:
    cb = math.cos(beta)
    u = speed * math.cos(alpha) * cb
    v = speed * math.sin(beta)
    w = speed * math.sin(alpha) * cb
    ct = math.cos(theta)
    du = r * v - q * w + ax - G0 * math.sin(theta)
    dv = p * w - r * u + ay + G0 * ct * math.sin(phi)
    dw = q * u - p * v + az + G0 * ct * math.cos(phi)
    d_alpha = (u * dw - w * du) / (u * u + w * w)
    d_speed = (u * du + v * dv + w * dw) / speed
    d_beta = (speed * dv - v * d_speed) / (speed * speed * cb)
    return d_alpha, d_beta


class VaneGustObserver:
    """q̂_g, r̂_g (rad/s, body axes) from the vanes and the IMU (module docstring), for a
    lattice of reference span ``span_m``. Stateless itself: :meth:`start` and :meth:`step`
    return the new :class:`VaneGustState`, so that a filter that rewinds (F3's
    ReplayBuffer) rewinds the observer with its own state."""

    def __init__(self, span_m: float):
        if not (math.isfinite(span_m) and span_m > 0.0):
            raise ValueError(f"vane gust observer: span {span_m} m, expected > 0")
        self.span_m = float(span_m)

    def time_constants(self, speed: float) -> tuple[float, float]:
        """(τ_q, τ_r) (s) at airspeed ``speed`` (m/s): 4b/(πV), 3b/(πV)."""
        return 4.0 * self.span_m / (math.pi * speed), 3.0 * self.span_m / (math.pi * speed)

    def start(self, z: np.ndarray) -> VaneGustState:
        """The state at the first sample (the gust rates start at zero)."""
        d_alpha, d_beta = kinematic_angle_rates(z)
        alpha, beta = float(z[_I["alpha"]]), float(z[_I["beta"]])
        return VaneGustState(0.0, 0.0, alpha, beta, alpha, beta, d_alpha, d_beta)

    def step(self, state: VaneGustState, z: np.ndarray,
             dt: float) -> tuple[VaneGustState, tuple[float, float, float]]:  # fmt: skip
        """(the state after the sample z taken dt (s) after the previous one, the gust
        rates (0, q̂_g, r̂_g), rad/s)."""
        values = z[_READ].tolist()
        speed, alpha, beta = values[0:3]
        d_alpha, d_beta = _angle_rates(*values)
        a_int = state.alpha_int + 0.5 * (d_alpha + state.alpha_rate) * dt
        b_int = state.beta_int + 0.5 * (d_beta + state.beta_rate) * dt
        e_a = alpha - a_int
        e_b = beta - b_int
        tau_q, tau_r = self.time_constants(speed)
        a_low = state.alpha_low + min(1.0, dt / tau_q) * (state.alpha_err - state.alpha_low)
        b_low = state.beta_low + min(1.0, dt / tau_r) * (state.beta_err - state.beta_low)
        # e = −w_g/V, −v_g/V: q_g = −ẇ_g/V and r_g = +v̇_g/V (module docstring)
        gust = (0.0, (e_a - a_low) / tau_q, -(e_b - b_low) / tau_r)
        return VaneGustState(a_int, b_int, a_low, b_low, e_a, e_b, d_alpha, d_beta), gust
