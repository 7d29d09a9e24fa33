"""Point-mass dynamics (paper Eq. 1 as corrected), the atmosphere and their Jacobians."""

import math

import numpy as np
import pytest

from testbed.flight.atmosphere import isa
from testbed.flight.pointmass import (
    Airframe,
    derivatives,
    force_jacobian,
    phugoid_period,
    rk4_step,
    state_jacobian,
)

AF = Airframe(mass=45941.0, thrust_max=242000.0)


def test_isa_against_the_standard_table():
    # ICAO standard atmosphere table values (ISO 2533)
    for h, t, p, rho in [(0, 288.15, 101325.0, 1.2250), (3000, 268.65, 70108.5, 0.90925),
                         (11000, 216.65, 22632.0, 0.36392)]:  # fmt: skip
        s = isa(h)
        assert s.temperature == pytest.approx(t, abs=1e-9)
        assert s.pressure == pytest.approx(p, rel=2e-5)
        assert s.density == pytest.approx(rho, rel=2e-4)
    # dρ/dh against a central difference
    d = (isa(3001).density - isa(2999).density) / 2
    assert isa(3000).density_gradient == pytest.approx(d, rel=1e-6)


def test_steady_coordinated_turn_closes_a_circle():
    # β = 0 on a symmetric aircraft: S = 0; level: L cos φ = W; thrust = drag.
    # Then χ̇ = g tan φ / V and the track is a circle of radius V² / (g tan φ).
    v, phi = 139.0, math.radians(25.0)
    w = AF.mass * AF.gravity
    lift, drag = w / math.cos(phi), 25e3
    u = np.array([0.1, 0.0, phi, drag / AF.thrust_max])
    x = np.array([v, 0.0, 0.0, 0.0, 0.0, 3000.0])
    xd = derivatives(x, u, lift, drag, 0.0, AF)
    assert xd[0] == pytest.approx(0.0, abs=1e-12)
    assert xd[1] == pytest.approx(0.0, abs=1e-12)
    assert xd[2] == pytest.approx(AF.gravity * math.tan(phi) / v, rel=1e-12)
    period = 2 * math.pi / xd[2]
    n = 2000
    dt = period / n
    ys = []
    for _ in range(n):
        x = rk4_step(lambda s: derivatives(s, u, lift, drag, 0.0, AF), x, dt)
        ys.append(x[4])
    radius = v**2 / (AF.gravity * math.tan(phi))
    # turning right (χ̇ > 0) from north: the centre is east; back at the start after 2π
    assert max(ys) == pytest.approx(2 * radius, rel=1e-6)
    np.testing.assert_allclose(x[3:5], [0.0, 0.0], atol=1e-6 * radius)
    assert x[5] == pytest.approx(3000.0, abs=1e-9)


def test_right_side_force_turns_right():
    x = np.array([100.0, 0.0, 0.0, 0.0, 0.0, 1000.0])
    xd = derivatives(x, np.array([0.1, 0.0, 0.0, 0.0]), 1e5, 0.0, 1e4, AF)
    assert xd[2] > 0


def model(x, u, coef=(2.0, 0.3, 0.05)):
    """Forces ∝ ρ(h) V² as the Jacobian assumes."""
    q = 0.5 * isa(x[5]).density * x[0] ** 2 * 100.0
    return tuple(q * c for c in coef)


def test_state_jacobian_matches_finite_differences():
    x = np.array([120.0, 0.05, 0.7, 10.0, -5.0, 3000.0])
    u = np.array([0.1, 0.02, 0.3, 0.2])

    def f(s):
        return derivatives(s, u, *model(s, u), AF)

    atm = isa(x[5])
    a = state_jacobian(x, u, *model(x, u), atm.density_gradient / atm.density, AF)
    h = np.array([1e-4, 1e-7, 1e-7, 1e-3, 1e-3, 1e-2])
    for k in range(6):
        e = np.zeros(6)
        e[k] = h[k]
        fd = (f(x + e) - f(x - e)) / (2 * h[k])
        np.testing.assert_allclose(a[:, k], fd, rtol=1e-6, atol=1e-9, err_msg=str(k))


def test_force_jacobian_is_linear_map():
    x = np.array([120.0, 0.05, 0.7, 10.0, -5.0, 3000.0])
    u = np.array([0.1, 0.02, 0.3, 0.2])
    base = np.array(model(x, u))
    j = force_jacobian(x, u, AF)
    for k in range(3):
        df = np.zeros(3)
        df[k] = 123.0
        d = derivatives(x, u, *(base + df), AF) - derivatives(x, u, *base, AF)
        np.testing.assert_allclose(d, j[:, k] * 123.0, rtol=1e-9, atol=1e-12)


def test_phugoid_period():
    assert phugoid_period(100.0) == pytest.approx(math.sqrt(2) * math.pi * 100 / 9.80665)
