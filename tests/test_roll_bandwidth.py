"""The inner loop's roll bandwidth sized to the φ command (docs/aircraft.md, "The inner
loop"): the linear tracking-error model checked against a time-domain simulation of the
same loop, the transport's figure that sets the budget, a slow-roll aircraft raised and a
fast-roll one left as scaled; bandwidths set by hand."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from testbed.flight.inner_loop import (
    MAX_BANDWIDTH,
    PHI_TRACKING_FRACTION,
    REFERENCE_MODES,
    Bandwidths,
    LoopGains,
    Modes,
    phi_bandwidth,
    phi_tracking_error,
    scaled_gains,
    with_bandwidths,
)
from testbed.flight.inputs import information_enhancing

KT = 0.514444
DEG = math.pi / 180.0


def _phi_command(speed: float):
    return information_enhancing(0.0, 0.5, speed).phi


def _simulated_error(omega: float, roll: float, amplitude: float, period: float) -> float:
    """The largest |φ* − φ| over the seventh period, the loop law of
    inner_loop.py on ṗ = −roll·p + ṗ* (gains scaled from LoopGains' as scaled_gains
    scales them), from rest."""
    b = LoopGains()
    ki = b.ki_phi * (omega / b.omega_phi) ** 3
    w = 2 * math.pi / period

    def rhs(t, x):
        phi, p, integral = x
        e = amplitude * math.sin(w * t) - phi
        pdot = omega**2 * e + ki * integral - 2 * b.zeta * omega * p - roll * p
        return [p, pdot, e]

    t = np.linspace(6 * period, 7 * period, 2001)
    sol = solve_ivp(rhs, (0.0, t[-1]), [0.0, 0.0, 0.0], t_eval=t, rtol=1e-8, atol=1e-10)
    return float(np.max(np.abs(amplitude * np.sin(w * t) - sol.y[0])))


@pytest.mark.parametrize(("omega", "roll", "speed"),
                         [(3.0, 1.6204, 250 * KT), (2.34, 1.26, 150 * KT),
                          (4.6, 1.26, 150 * KT)])  # fmt: skip
def test_tracking_error_model_matches_a_simulation(omega, roll, speed):
    """phi_tracking_error's |S(jω)| × amplitude against the simulated steady error of the
    same linear loop: within 0.5 % (the steady state after 6 periods)."""
    cmd = _phi_command(speed)
    (sine,) = cmd.sinusoids
    want = _simulated_error(omega, roll, sine.amplitude, sine.period)
    assert phi_tracking_error(omega, roll, cmd) == pytest.approx(want, rel=5e-3)


def test_the_transport_as_tuned_sets_the_budget():
    """The transport (ω_φ 3.0 rad/s, roll mode 1.6204 1/s) on its ±10° command at 250 kt:
    0.0496 of the amplitude, within PHI_TRACKING_FRACTION (so its gains would stand)."""
    cmd = _phi_command(250 * KT)
    frac = phi_tracking_error(3.0, REFERENCE_MODES.roll, cmd) / (10 * DEG)
    assert frac == pytest.approx(0.0496, abs=1e-4)
    assert frac <= PHI_TRACKING_FRACTION
    assert phi_bandwidth(3.0, REFERENCE_MODES.roll, cmd) == 3.0


def test_a_slow_roll_mode_is_raised_to_track_its_command():
    """A c310-like aircraft (roll mode 1.26 1/s at 150 kt, scaled ω_φ 2.33 rad/s: 0.22 of
    the amplitude) is raised to the smallest bandwidth within the budget, 4.6 rad/s; the
    α and β axes stay as scaled; integral gain by the cube."""
    modes = Modes(short_period=5.1, short_period_damping=0.5, roll=1.26, dutch_roll=1.44,
                  dutch_roll_damping=0.2)  # fmt: skip
    cmd = _phi_command(150 * KT)
    plain = scaled_gains(modes, {})
    assert plain.omega_phi == pytest.approx(3.0 * 1.26 / REFERENCE_MODES.roll)
    assert phi_tracking_error(plain.omega_phi, 1.26, cmd) / (10 * DEG) == pytest.approx(
        0.222, abs=2e-3
    )
    g = scaled_gains(modes, {}, phi_command=cmd)
    assert g.omega_phi == pytest.approx(4.64, abs=0.01)
    budget = PHI_TRACKING_FRACTION * 10 * DEG
    assert phi_tracking_error(g.omega_phi, 1.26, cmd) <= budget
    assert phi_tracking_error(g.omega_phi - 1e-3, 1.26, cmd) > budget  # the smallest
    assert g.ki_phi == pytest.approx(6.0 * (g.omega_phi / 3.0) ** 3)
    assert (g.omega_alpha, g.omega_beta, g.ki_beta) == (plain.omega_alpha, plain.omega_beta,
                                                        plain.ki_beta)  # fmt: skip


def test_a_fast_roll_mode_keeps_its_scaled_bandwidth_exactly():
    """c172p-like (roll 6.53 1/s at 100 kt, ω_φ capped at 12) and pa28-like (5.52 1/s at
    105 kt, ω_φ 10.2): the scaled gains come back unchanged, bit for bit; a command no
    bandwidth up to the cap tracks (a 1.1 s period, on a roll mode of 0.1 1/s) gets the
    cap."""
    modes = Modes(short_period=6.13, short_period_damping=0.58, roll=6.53, dutch_roll=1.78,
                  dutch_roll_damping=0.22)  # fmt: skip
    assert scaled_gains(modes, {}, phi_command=_phi_command(100 * KT)) == scaled_gains(modes, {})
    pa28 = Modes(short_period=6.3, short_period_damping=0.6, roll=5.5153, dutch_roll=1.66,
                 dutch_roll_damping=0.2)  # fmt: skip
    assert scaled_gains(pa28, {}, phi_command=_phi_command(105 * KT)) == scaled_gains(pa28, {})
    fast = information_enhancing(0.0, 0.5, 5.0).phi  # period 1.13 s
    assert phi_bandwidth(0.5, 0.1, fast) == MAX_BANDWIDTH


def test_bandwidths_set_by_hand():
    """with_bandwidths replaces the axes given, integral gains by the cube of the ratio to
    LoopGains' defaults; a bad value is refused."""
    g = with_bandwidths(LoopGains(limits={"aileron": 0.3}), Bandwidths(phi=5.0))
    assert (g.omega_phi, g.ki_phi) == (5.0, pytest.approx(6.0 * (5.0 / 3.0) ** 3))
    assert (g.omega_alpha, g.ki_alpha, g.limits) == (2.5, 3.0, {"aileron": 0.3})
    for bad in (0.0, -1.0, 13.0, math.nan):
        with pytest.raises(ValueError, match="phi"):
            Bandwidths(phi=bad)
