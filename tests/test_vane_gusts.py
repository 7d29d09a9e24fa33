"""The rotary gusts observed from the vanes (testbed.estimation.vane_gusts,
docs/sixdof-estimation.md "Rotary gusts from the vanes"): the observer against the Dryden
transfer function it implements, its sign, and its silence in calm manoeuvres."""

import math

import numpy as np
import pytest

from testbed.common.units import G0
from testbed.estimation.sixdof_sensors import CHANNELS, INDEX
from testbed.estimation.vane_gusts import VaneGustObserver, kinematic_angle_rates

SPEED, SPAN, DT = 130.0, 28.88, 0.02


def sample(alpha=0.05, beta=0.0, q=0.0, theta=None, az=None, ay=0.0):
    """A six-DOF sample of wings-level flight at SPEED: unless given, θ = α (level path)
    and the specific force that of a straight path."""
    z = np.zeros(len(CHANNELS))
    theta = alpha if theta is None else theta
    z[INDEX["V"]], z[INDEX["alpha"]], z[INDEX["beta"]] = SPEED, alpha, beta
    z[INDEX["theta"]], z[INDEX["q"]] = theta, q
    z[INDEX["az"]] = -G0 * math.cos(theta) if az is None else az
    z[INDEX["ax"]] = G0 * math.sin(theta)
    z[INDEX["ay"]] = ay
    return z


def run(samples):
    obs = VaneGustObserver(SPAN)
    state = obs.start(samples[0])
    out = [np.zeros(3)]
    for z in samples[1:]:
        state, g = obs.step(state, z, DT)
        out.append(np.array(g))
    return np.array(out)


@pytest.mark.parametrize("axis", ["q", "r"])
@pytest.mark.parametrize("hz", [0.3, 0.8])
def test_a_sinusoidal_gust_gives_the_dryden_rotary_gust(axis, hz):
    # w_g = W sin ωt changes the vanes' α by −w_g/V (v_g changes β by −v_g/V) while the
    # inertial angles stay: q_g = −ẇ_g/V and r_g = +v̇_g/V through 1/(1 + τs), τ = 4b/πV
    # (3b/πV for r); amplitude and phase against the transfer function, after the start
    amp, omega = 1.5, 2.0 * math.pi * hz
    t = np.arange(0.0, 12.0, DT)
    gust = amp * np.sin(omega * t)
    if axis == "q":
        zs = [sample(alpha=0.05 - g / SPEED, theta=0.05) for g in gust]
        tau, sign, k = 4 * SPAN / (math.pi * SPEED), -1.0, 1
    else:
        zs = [sample(beta=-g / SPEED, theta=0.05) for g in gust]  # small angles: linear
        tau, sign, k = 3 * SPAN / (math.pi * SPEED), 1.0, 2
    est = run(zs)[:, k]
    late = t > 6.0
    # the recurrence's own response: ĝ_k = (1 − a) ĝ_{k−1} + (e_k − e_{k−1})/τ, a = Δt/τ,
    # H(z) = (1 − z⁻¹) / (τ (1 − (1 − a) z⁻¹)) on e = ∓g/V
    a, zinv = DT / tau, np.exp(-1j * omega * DT)
    h = sign * amp / SPEED * (1 - zinv) / (tau * (1 - (1 - a) * zinv))
    expected = np.imag(h * np.exp(1j * omega * t))
    assert np.abs(est[late] - expected[late]).max() < 1e-6 * np.abs(h)
    # and that is the continuous s/(1 + τs) within the forward Euler step's error (of
    # order ωΔt/2: 1.7–1.8 % at 0.3 Hz, 3.0–3.5 % at 0.8 Hz for τ_q, τ_r)
    cont = sign * 1j * omega / (SPEED * (1 + 1j * omega * tau)) * amp
    assert abs(h - cont) / abs(cont) < 0.7 * omega * DT


def test_a_calm_pull_up_gives_no_gust():
    # a pull-up at q = 0.05 rad/s, α constant: the vanes and the kinematics agree
    # (ẇ = q u + a_z + g cos θ = 0 with a_z = −q u − g cos θ), so no gust is seen
    q, alpha = 0.05, 0.05
    zs = []
    for k in range(300):
        theta = alpha + q * k * DT
        u = SPEED * math.cos(alpha)
        zs.append(sample(alpha=alpha, q=q, theta=theta, az=-q * u - G0 * math.cos(theta)))
        zs[-1][INDEX["ax"]] = G0 * math.sin(theta) + q * SPEED * math.sin(alpha)
    assert abs(kinematic_angle_rates(zs[10])[0]) < 1e-12
    assert np.abs(run(zs)).max() < 1e-9


def test_a_bad_span_is_refused():
    with pytest.raises(ValueError, match="span"):
        VaneGustObserver(0.0)
