"""Aerodynamic force views and the DVLM-EKF filters."""

import math

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter

from testbed.damage.descriptions import Hole, TipLoss
from testbed.damage.dvlm import MethodOptions, damaged_basis
from testbed.damage.neighbourhood import neighbourhood
from testbed.estimation.filters import (
    CirculationParameters,
    DamageEKF,
    DamageSizeParameters,
    FilterSettings,
    joseph_update,
    nees,
)
from testbed.estimation.sensors import SensorConfig
from testbed.flight.loads import CirculationAero, ConfigurationAero, DamageSizeAero
from testbed.flight.pointmass import Airframe
from testbed.vlm.system import FlightCondition

RHO = 0.909


def test_damage_size_loads_continuous_and_piecewise_linear(paper_wing):
    d = TipLoss("Wing", "right", strips=3).resolve(paper_wing.lattice)
    aero = DamageSizeAero(paper_wing, d, MethodOptions("exact"))
    f = lambda th: np.array(aero.forces_and_gradient(139.0, 0.1, 0.02, RHO, th)[0])  # noqa: E731
    for n in (1, 7, 15, 29):
        np.testing.assert_allclose(f(n - 1e-9), f(n + 1e-9), rtol=1e-7)
    # between integers: linear, slope = the reported derivative
    _, slope = aero.forces_and_gradient(139.0, 0.1, 0.02, RHO, 7.3)
    np.testing.assert_allclose(f(7.6) - f(7.2), 0.4 * slope, rtol=1e-9)
    # the integer size is the exact damaged configuration
    keep = np.ones(200, bool)
    keep[d.removed] = False
    full = ConfigurationAero(paper_wing, damaged_basis(paper_wing, keep, "full"))
    np.testing.assert_allclose(f(15.0), full.forces(139.0, 0.1, 0.02, RHO), rtol=1e-10)
    # losing more of the tip loses lift
    assert f(15.0)[0] < f(5.0)[0] < f(0.0)[0]


def test_circulation_correction_gradient_matches_finite_differences(paper_wing):
    d = Hole("Wing", "right", 12.5, 3, 1.5).resolve(paper_wing.lattice)
    keep = np.ones(200, bool)
    keep[d.removed] = False
    panels = np.flatnonzero(neighbourhood(paper_wing.lattice, ~keep, 1))
    ref = damaged_basis(paper_wing, keep, "dvlm", rings=1)
    aero = CirculationAero(paper_wing, ref, panels)
    dg = np.linspace(-5, 5, panels.size)
    (f0, jac) = aero.forces_and_gradient(139.0, 0.1, 0.03, RHO, dg)
    h = 1e-3
    for k in (0, 7, 17):
        e = np.zeros(panels.size)
        e[k] = h
        fp = np.array(aero.forces_and_gradient(139.0, 0.1, 0.03, RHO, dg + e)[0])
        fm = np.array(aero.forces_and_gradient(139.0, 0.1, 0.03, RHO, dg - e)[0])
        np.testing.assert_allclose(jac[:, k], (fp - fm) / (2 * h), rtol=1e-6, atol=1e-6)
    # zero correction on the light model = its DVLM reference configuration
    base = ConfigurationAero(paper_wing, ref).forces(139.0, 0.1, 0.03, RHO)
    np.testing.assert_allclose(
        aero.forces_and_gradient(139.0, 0.1, 0.03, RHO, np.zeros(panels.size))[0],
        base,
        rtol=1e-10,
    )


F2_SETTINGS = FilterSettings(q_param=0.02, substeps=8)


def f2_filter(paper_wing, settings=F2_SETTINGS):
    d = TipLoss("Wing", "right", strips=3).resolve(paper_wing.lattice)
    aero = DamageSizeAero(paper_wing, d, MethodOptions("exact"))
    x0 = np.array([139.0, 0.0, 0.0, 0.0, 0.0, 3000.0])
    return DamageEKF("F2", DamageSizeParameters(aero), Airframe(45941.0, 242000.0), x0,
                     np.array([0.0]), SensorConfig().R, settings)  # fmt: skip


def test_filter_flags_divergence_instead_of_crashing(paper_wing):
    ekf = f2_filter(paper_wing, FilterSettings(q_param=0.02, divergence_count=3))
    u = np.array([0.1, 0.0, 0.0, 0.11])
    bad = np.array([139.0, 0.0, 0.0, 0.0, 0.0, 3000.0, 0.0, 0.0, 0.0])
    bad[5] += 5000.0  # a measurement 5 km off: innovations far beyond the noise
    for k in range(5):
        ekf.propagate(lambda t: u, 0.05 * k, 0.05)
        ekf.update(bad, u, 0.05 * (k + 1))
    assert ekf.diverged and "NIS" in ekf.divergence_reason
    x_before = ekf.x.copy()
    ekf.update(bad, u, 1.0)  # a diverged filter stops updating
    np.testing.assert_array_equal(ekf.x, x_before)


def test_filter_keeps_theta_in_range_and_covariance_spd(paper_wing):
    ekf = f2_filter(paper_wing)
    u = np.array([0.1, 0.0, 0.0, 0.11])
    # measurements claiming far more lift loss than any damage size can explain
    z = np.array([139.0, -0.2, 0.0, 0.0, 0.0, 2990.0, 0.0, -0.5, 0.0])
    for k in range(20):
        ekf.propagate(lambda t: u, 0.05 * k, 0.05)
        ekf.update(z, u, 0.05 * (k + 1))
        th = ekf.x[-1]
        assert 0.0 <= th <= 30.0
        assert np.allclose(ekf.P, ekf.P.T)
        assert np.linalg.eigvalsh(ekf.P).min() > 0


def test_circulation_quadratic_forms_equal_panel_sums(paper_wing):
    # the F1 fast path (extended quadratic forms) and the panel-by-panel model agree
    d = TipLoss("Wing", "right", strips=3).resolve(paper_wing.lattice)
    keep = np.ones(200, bool)
    keep[d.removed] = False
    panels = np.flatnonzero(neighbourhood(paper_wing.lattice, ~keep, 2))
    ref = damaged_basis(paper_wing, keep, "dvlm", rings=2)
    aero = CirculationAero(paper_wing, ref, panels, parasite_cd=0.01)
    dg = np.linspace(-8, 3, panels.size)
    fast, jf = aero.forces_and_gradient(139.0, 0.1, 0.04, RHO, dg)
    slow, js = aero.forces_and_gradient_by_panels(139.0, 0.1, 0.04, RHO, dg)
    np.testing.assert_allclose(fast, slow, rtol=1e-10)
    np.testing.assert_allclose(jf, js, rtol=1e-8, atol=1e-9)


CONTROLS = {"aileron": 2.0, "elevator": -3.0, "rudder": 1.5}  # deg


def test_steady_unknowns_are_the_unknowns(transport_system):
    s = transport_system
    fc = FlightCondition(alpha=0.07, beta=-0.03, controls=CONTROLS)
    got = s.steady_unknowns(fc.alpha, fc.beta, CONTROLS)
    np.testing.assert_array_equal(got, s.unknowns(fc))
    assert abs(got[6:9]).max() > 0  # every control block is filled
    # a condition asked again is served from the kept ones: the same values, in a copy the
    # caller may change without changing the next answer
    got[:] = 0.0
    np.testing.assert_array_equal(s.steady_unknowns(fc.alpha, fc.beta, CONTROLS), s.unknowns(fc))
    other = dict(CONTROLS, rudder=-1.5)
    np.testing.assert_array_equal(
        s.steady_unknowns(fc.alpha, fc.beta, other),
        s.unknowns(FlightCondition(alpha=fc.alpha, beta=fc.beta, controls=other)),
    )


def test_filter_loads_with_controls_equal_the_full_models(transport_system):
    # the filters' fast loads, with every control deflected, against the independent paths:
    # the panel-by-panel F1 model and a fresh solve of the damaged configuration (F2)
    s = transport_system
    d = TipLoss("Wing", "right", strips=3).resolve(s.lattice)
    keep = np.ones(s.n, bool)
    keep[d.removed] = False
    panels = np.flatnonzero(neighbourhood(s.lattice, ~keep, 2))
    ref = damaged_basis(s, keep, "exact")
    f1 = CirculationAero(s, ref, panels, 0.02, dict(CONTROLS))
    dg = np.linspace(-8, 3, panels.size)
    fast, jf = f1.forces_and_gradient(139.0, 0.08, 0.03, RHO, dg)
    slow, js = f1.forces_and_gradient_by_panels(139.0, 0.08, 0.03, RHO, dg)
    np.testing.assert_allclose(fast, slow, rtol=1e-10)
    np.testing.assert_allclose(jf, js, rtol=1e-8, atol=1e-9)
    f2 = DamageSizeAero(s, d, MethodOptions("exact"), 0.02, dict(CONTROLS))
    truth = ConfigurationAero(s, s.solve_full(keep), 0.02, dict(CONTROLS))
    # the configuration's loads are the general path's CL, CD, CS (the AVL-checked one)
    c = s.coefficients(truth.basis, FlightCondition(alpha=0.08, beta=0.03, controls=CONTROLS))
    qs = 0.5 * RHO * 139.0**2 * s.sref
    np.testing.assert_allclose(truth.forces(139.0, 0.08, 0.03, RHO),
                               [qs * c.CL, qs * (c.CD + 0.02), qs * c.CS], rtol=1e-10)  # fmt: skip
    got, _ = f2.forces_and_gradient(139.0, 0.08, 0.03, RHO, float(d.size))
    np.testing.assert_allclose(got, truth.forces(139.0, 0.08, 0.03, RHO), rtol=1e-10)
    # a change of the held deflections (the measured-controls option) is seen at once
    f2.controls = {**CONTROLS, "aileron": -4.0}
    truth.controls = f2.controls
    got, _ = f2.forces_and_gradient(139.0, 0.08, 0.03, RHO, float(d.size))
    np.testing.assert_allclose(got, truth.forces(139.0, 0.08, 0.03, RHO), rtol=1e-10)


def test_joseph_update_equals_filterpy():
    # filterpy's ExtendedKalmanFilter.update is the reference implementation of the same
    # equations (an independent code; only the heading-residual wrap is ours)
    rng = np.random.default_rng(4)
    n, m = 8, 5
    a = rng.normal(size=(n, n))
    p = a @ a.T + n * np.eye(n)
    b = rng.normal(size=(m, m))
    r = b @ b.T + np.eye(m)
    h = rng.normal(size=(m, n))
    x = rng.normal(size=n)
    z = rng.normal(size=m)
    kf = ExtendedKalmanFilter(dim_x=n, dim_z=m)
    kf.x, kf.P, kf.R = x.copy(), p.copy(), r
    kf.update(z, lambda _x: h, lambda xx: h @ xx)
    x1, p1, nis = joseph_update(x, p, z - h @ x, h, r)
    np.testing.assert_allclose(x1, kf.x, rtol=1e-12)
    np.testing.assert_allclose(p1, kf.P, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(nis, kf.y @ kf.SI @ kf.y, rtol=1e-12)


def test_augmented_jacobian_matches_finite_differences(paper_wing):
    # F = ∂f/∂x_a of an F1 filter (motion block, parameter block through the loads, leakage)
    # against central differences of f itself; bank and sideslip make every term non-zero
    d = Hole("Wing", "right", 12.5, 3, 1.5).resolve(paper_wing.lattice)
    keep = np.ones(200, bool)
    keep[d.removed] = False
    panels = np.flatnonzero(neighbourhood(paper_wing.lattice, ~keep, 1))
    aero = CirculationAero(paper_wing, damaged_basis(paper_wing, keep, "exact"), panels, 0.02)
    settings = FilterSettings(leakage=0.05)
    x0 = np.array([139.0, 0.02, 0.3, 0.0, 0.0, 3000.0])
    theta0 = np.linspace(-6.0, 4.0, panels.size)
    ekf = DamageEKF("F1", CirculationParameters(aero), Airframe(45941.0, 242000.0), x0,
                    theta0, SensorConfig().R, settings)  # fmt: skip
    u = np.array([0.1, 0.02, 0.3, 0.4])
    xa = ekf.x.copy()
    f0, big_f, _ = ekf._model(xa, u)
    num = np.zeros_like(big_f)
    for j in range(xa.size):
        h = 1e-5 * max(1.0, abs(xa[j]))
        xp, xm = xa.copy(), xa.copy()
        xp[j] += h
        xm[j] -= h
        num[:, j] = (ekf._model(xp, u)[0] - ekf._model(xm, u)[0]) / (2 * h)
    scale = np.abs(num).max(axis=1, keepdims=True) + 1e-12
    np.testing.assert_allclose(big_f / scale, num / scale, rtol=0, atol=1e-6)


def test_joseph_update_refuses_an_indefinite_innovation_covariance():
    n, m = 4, 2
    with pytest.raises(ValueError, match="not positive definite"):
        joseph_update(np.zeros(n), np.eye(n), np.ones(m), np.zeros((m, n)), -np.eye(m))


def test_nees_per_block_and_singular_blocks():
    p = np.diag([1.0, 4.0, 9.0, 1.0, 1.0, 1.0, 4.0, 16.0])
    s, q = nees(p, np.ones(6), np.ones(2))
    assert s == pytest.approx(3 + 1 + 1 / 4 + 1 / 9) and q == pytest.approx(1 / 4 + 1 / 16)
    p[6:, 6:] = 0.0
    s2, q2 = nees(p, np.ones(6), np.ones(2))
    assert s2 == s and math.isnan(q2)


def test_model_memo_sees_a_change_of_the_held_controls(transport_system):
    # the six-DOF loop logs the loads at the estimate (filling the memo), then sets the
    # newly measured deflections and propagates from the same state: the propagation must
    # use the new deflections, exactly as a filter that never logged
    d = TipLoss("Wing", "right", strips=3).resolve(transport_system.lattice)

    def make():
        aero = DamageSizeAero(transport_system, d, MethodOptions("exact"), 0.02, dict(CONTROLS))
        x0 = np.array([128.0, 0.0, 0.0, 0.0, 0.0, 3000.0])
        return DamageEKF("F2", DamageSizeParameters(aero), Airframe(45941.0, 242000.0), x0,
                         np.array([5.0]), SensorConfig().R, FilterSettings(substeps=1))  # fmt: skip

    u = np.array([0.05, 0.01, 0.1, 0.5])
    logged, fresh = make(), make()
    logged.forces(u)
    new = {**CONTROLS, "elevator": -6.0, "aileron": 4.0}
    for ekf in (logged, fresh):
        ekf.params.controls = dict(new)
        ekf.propagate(lambda _t: u, 0.0, 0.05)
    np.testing.assert_array_equal(logged.x, fresh.x)
    np.testing.assert_array_equal(logged.P, fresh.P)
    assert logged.forces(u) != make().forces(u)  # the deflections do change the loads


def test_consistency_quantiles_are_scipy_stats_own():
    """The consistency test's χ² and normal quantiles come from scipy.special (without
    scipy.stats's import): the same numbers, bit for bit, as scipy.stats gives."""
    from scipy.stats import chi2, norm  # noqa: PLC0415

    from testbed.estimation.interface import _chi2_quantile  # noqa: PLC0415

    for dof in (1, 3, 6, 9):
        for q in (0.999, 0.9999, 1.0 - 1e-7):
            assert _chi2_quantile(q, dof) == float(chi2.ppf(q, dof))
    from scipy.special import chdtr, ndtri  # noqa: PLC0415

    assert float(chdtr(8, 22.4)) == float(chi2.cdf(22.4, 8))
    assert float(ndtri(1.0 - 1e-4)) == float(norm.ppf(1.0 - 1e-4))
