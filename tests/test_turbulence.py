"""Turbulence in the JSBSim six-DOF host (docs/jsbsim.md, "Turbulence"): the named levels,
JSBSim's parameters read back, seeded gust histories, gust-free starts and frozen passes,
the airmass-relative rates in the loads, and the specific force at the CG."""

import math
from dataclasses import replace

import numpy as np
import pytest

from testbed.common.errors import InputError
from testbed.common.units import FT, KNOT
from testbed.flight.airframe import AirframeAero
from testbed.flight.inner_loop import InnerLoop
from testbed.flight.jsbsim_host import JSBSimHost, body_to_ned
from testbed.flight.sixdof import SixDofAircraft
from testbed.flight.turbulence import TURBULENCE_LEVELS, TurbulenceSpec, generator_seed

ALTITUDE = 3000.0


@pytest.fixture(scope="module")
def trimmed(transport_system):
    """One trim at 250 kt / 3000 m, reused by fresh hosts (a Trim is plain data)."""
    ac = SixDofAircraft(JSBSimHost(), AirframeAero(transport_system))
    trim = ac.trim(250 * KNOT, ALTITUDE)
    return transport_system, trim, ac.effectiveness(trim)


def fly(trimmed, spec, seed, seconds, phi_cmd=0.0):
    """Start a fresh host from the trim, set the turbulence, fly under the inner loop
    holding the trim α (wings at ``phi_cmd``); returns the aircraft and the states."""
    system, trim, eff = trimmed
    ac = SixDofAircraft(JSBSimHost(), AirframeAero(system))
    s = ac.start_from(trim)
    ac.host.set_turbulence(spec, seed)
    loop = InnerLoop(eff, trim.deflections)
    states = []
    for _ in range(int(round(seconds / ac.host.dt))):
        c = loop.commands(s, trim.alpha, 0.0, phi_cmd, ac.host.dt)
        ac.host.set_surface_commands(c["elevator"], c["aileron"], c["rudder"])
        s = ac.host.step(ac.loads)
        states.append(s)
    return ac, states


def gusts(states):
    return np.array([s.gust_ned for s in states])


def test_unknown_level_model_or_seed_is_an_input_error():
    with pytest.raises(InputError, match="'strong': expected one of none, light, moderate, "
                                         "severe"):  # fmt: skip
        TurbulenceSpec("strong")
    with pytest.raises(InputError, match="'culp': expected one of milspec, tustin"):
        TurbulenceSpec("light", "culp")
    host = JSBSimHost()
    with pytest.raises(InputError, match="expected one of none, light"):
        host.set_turbulence("Moderate", 1)
    for seed in (-1, 1.5, True, 2**63):
        with pytest.raises(InputError, match="turbulence seed"):
            host.set_turbulence("light", seed)
    assert list(TURBULENCE_LEVELS) == ["none", "light", "moderate", "severe"]


def test_levels_set_jsbsim_milspec_parameters():
    host = JSBSimHost()
    f = host.fdm
    # a fresh FDM: FGWinds' constructor sets ttMilspec, which reads back as 3
    assert f["atmosphere/turb-type"] == 3.0
    expected = {"none": (0, 0), "light": (25, 3), "moderate": (50, 4), "severe": (75, 6)}
    for model, turb_type in (("milspec", 3), ("tustin", 4)):
        for level, (w20_fps, severity) in expected.items():
            host.set_turbulence(TurbulenceSpec(level, model), 42)
            assert f["atmosphere/turb-type"] == turb_type
            assert f["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] == (
                pytest.approx(w20_fps, rel=1e-12))  # fmt: skip
            assert f["atmosphere/turbulence/milspec/severity"] == severity
            assert f["atmosphere/randomseed"] == generator_seed(42) == 43


def test_sigma_follows_jsbsims_table():
    # 3000 m = 9843 ft: between the 7500 and 15000 ft columns of MIL-F-8785C Fig. 7
    w = (ALTITUDE / FT - 7500.0) / 7500.0
    for level, (a, b) in {"light": (6.7, 4.6), "moderate": (10.1, 8.0),
                          "severe": (23.6, 22.1)}.items():  # fmt: skip
        su, sv, sw = TurbulenceSpec(level).sigma(ALTITUDE)
        assert su == sv == sw == pytest.approx((a + w * (b - a)) * FT, rel=1e-12)
    assert TurbulenceSpec("light").sigma(12000.0)[2] < 0.1  # light is ~nothing up there
    # low altitude: σ_w = 0.1 W20, from the wind speed, not the severity
    assert TurbulenceSpec("moderate").sigma(100.0)[2] == pytest.approx(5.0 * FT)
    assert TurbulenceSpec("none").sigma(ALTITUDE) == (0.0, 0.0, 0.0)


def test_same_seed_same_gusts_other_seed_other_gusts(trimmed):
    a = gusts(fly(trimmed, "moderate", 7, 1.5)[1])
    b = gusts(fly(trimmed, "moderate", 7, 1.5)[1])
    c = gusts(fly(trimmed, "moderate", 8, 1.5)[1])
    assert np.abs(a).max() > 0.1
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.1
    # JSBSim's generator treats seeds 0 and 1 alike; the host's mapping keeps them apart
    d = gusts(fly(trimmed, "moderate", 0, 0.5)[1])
    e = gusts(fly(trimmed, "moderate", 1, 0.5)[1])
    assert np.abs(d - e).max() > 0.01


def test_no_turbulence_no_gusts_and_aero_rates_are_the_rates(trimmed):
    # a 10 deg bank command: nonzero rates, and still airmass rates == inertial rates
    _, states = fly(trimmed, "none", 1, 2.0, phi_cmd=math.radians(10.0))
    assert not gusts(states).any()
    rates = np.array([s.rates for s in states])
    assert np.abs(rates[:, 0]).max() > 0.02
    np.testing.assert_array_equal(np.array([s.aero_rates for s in states]), rates)


def test_moderate_turbulence_at_altitude(trimmed):
    # 60 s at 3000 m: each component's RMS near the σ JSBSim's table gives (2.88 m/s; the
    # docs' table measured 0.79..1.05 σ with this seed), the rotary turbulence near
    # 1.9 σ_w / sqrt(L_w b) (0.044 rad/s) and inside the aero rates
    spec = TurbulenceSpec("moderate")
    ac, states = fly(trimmed, spec, 1, 60.0)
    sigma = spec.sigma(ALTITUDE)[2]
    rms = np.sqrt(np.mean(gusts(states) ** 2, axis=0))
    assert np.all((0.4 * sigma < rms) & (rms < 2.5 * sigma)), rms / sigma
    diff = np.array([np.subtract(s.aero_rates, s.rates) for s in states])
    rms_p = math.sqrt(np.mean(diff[:, 0] ** 2))
    assert 0.015 < rms_p < 0.13
    # the difference is FGWinds' rotary turbulence, uniform wind otherwise (last state),
    # the yaw gust with the frozen field's sign (docs/jsbsim.md, "Turbulence")
    f = ac.host.fdm
    turb = [f[f"atmosphere/{k}-turb-rad_sec"] for k in "pqr"]
    np.testing.assert_allclose(diff[-1], -np.array(turb) * [1, 1, -1], rtol=0, atol=1e-15)
    alpha = np.array([s.alpha for s in states])
    assert np.std(alpha) > math.radians(0.2)  # the gusts reach α and the loads
    # the Tustin form runs too (no NaN from the frozen passes at dt = 0)
    _, tustin = fly(trimmed, TurbulenceSpec("moderate", "tustin"), 1, 1.0)
    g = gusts(tustin)
    assert np.all(np.isfinite(g)) and np.abs(g).max() > 0.1


def test_frozen_passes_and_starts_keep_the_air_still(trimmed):
    ac, states = fly(trimmed, TurbulenceSpec("severe", "tustin"), 3, 1.0)
    host = ac.host
    before = host.read()
    host.evaluate_frozen(ac.loads)  # a frozen pass neither draws nor moves the gusts
    host.settle_actuators(0.1)
    after = host.read()
    assert after.gust_ned == before.gust_ned and after.aero_rates == before.aero_rates
    s = ac.start_from(trimmed[1])  # run_ic is gust-free, and so is the state after it
    assert s.gust_ned == (0.0, 0.0, 0.0) and s.aero_rates == s.rates
    assert host.fdm["atmosphere/turbulence/milspec/severity"] == 6  # restored


def test_loads_use_the_airmass_relative_rates(trimmed):
    ac, states = fly(trimmed, "moderate", 2, 0.5)
    s = states[-1]
    f0, m0 = ac.loads(s)
    f1, m1 = ac.loads(replace(s, rates=(0.3, -0.2, 0.1)))
    np.testing.assert_array_equal(f0, f1)
    np.testing.assert_array_equal(m0, m1)
    _, m2 = ac.loads(replace(s, aero_rates=(s.aero_rates[0] + 0.05, *s.aero_rates[1:])))
    assert abs(m2[0] - m0[0]) > 1e4  # roll damping: N·m


def specific_force_from_motion(host):
    """u̇vẇ + (ω + 2Ω_e) × uvw + Ω_e × (Ω_e × r) − g in body axes (m/s²), all from JSBSim's
    own state: Ω_e = (inertial − Earth-relative) rates, centripetal term at the geocentric
    latitude, g = weight / mass."""
    f = host.fdm
    w = np.array([f[f"velocities/{a}-rad_sec"] for a in "pqr"])
    we = np.array([f[f"velocities/{a}i-rad_sec"] for a in "pqr"]) - w
    v = np.array([f[f"velocities/{a}-fps"] for a in "uvw"])
    vdot = np.array([f[f"accelerations/{a}dot-ft_sec2"] for a in "uvw"])
    g = np.array([f[f"forces/fb{a}-weight-lbs"] for a in "xyz"]) / f["inertia/mass-slugs"]
    lat, r = f["position/lat-gc-rad"], f["position/radius-to-vehicle-ft"]
    om2 = float(we @ we)
    centripetal_ned = om2 * r * math.cos(lat) * np.array([math.sin(lat), 0.0, math.cos(lat)])
    t = np.array(body_to_ned(f["attitude/phi-rad"], f["attitude/theta-rad"],
                             f["attitude/psi-rad"]))  # fmt: skip
    naive = vdot + np.cross(w, v) - g
    return (naive + 2 * np.cross(we, v) + t.T @ centripetal_ned) * FT, naive * FT


def test_specific_force_matches_the_motion(trimmed):
    # at the trim in still air, then in moderate turbulence (loads change every step: the
    # value must be the one after the frozen re-evaluation)
    for spec, seconds in (("none", 0.1), ("moderate", 2.0)):
        ac, states = fly(trimmed, spec, 5, seconds)
        full, naive = specific_force_from_motion(ac.host)
        np.testing.assert_allclose(states[-1].specific_force, full, rtol=0, atol=1e-6)
    # without the Earth's rotation the balance misses ~Ω_e² R = 0.034 m/s² (at the equator)
    assert 0.02 < np.abs(naive - full).max() < 0.05
    # level flight: about 1 g up (m/s², body z down)
    s = fly(trimmed, "none", 1, 0.1)[1][-1]
    assert s.specific_force[2] == pytest.approx(-9.76, abs=0.05)


def _high_pass_rate(x, tau, dt):
    """s/(1 + τs) of a sampled signal (its low-passed rate of change), forward Euler."""
    low, out = x[0], np.empty_like(x)
    for k, v in enumerate(x):
        low += dt / tau * (v - low)
        out[k] = (v - low) / tau
    return out


@pytest.mark.parametrize("heading_deg", [0.0, 135.0])
def test_rotary_gusts_follow_the_frozen_fields_kinematics(trimmed, heading_deg):
    # a point x ahead of the CG moves relative to the air with w − q x − (w_g + x ∂w_g/∂x)
    # and v + r x − (v_g + x ∂v_g/∂x): the gradients act as q_g = −∂w_g/∂x and
    # r_g = +∂v_g/∂x, and flying through the frozen field ∂/∂x = (1/V) d/dt, low-passed
    # over the span (MIL-F-8785C): q_g = −ẇ_g/V, r_g = +v̇_g/V about the body axes, at any
    # heading (the host fixes FGWinds' turbulence axes along the flight path)
    system, trim, eff = trimmed
    ac = SixDofAircraft(JSBSimHost(), AirframeAero(system))
    s = ac.start_from(trim, math.radians(heading_deg))
    ac.host.set_turbulence("light", 5)
    loop = InnerLoop(eff, trim.deflections)
    states = []
    for _ in range(int(round(12.0 / ac.host.dt))):
        c = loop.commands(s, trim.alpha, 0.0, 0.0, ac.host.dt)
        ac.host.set_surface_commands(c["elevator"], c["aileron"], c["rudder"])
        s = ac.host.step(ac.loads)
        states.append(s)
    dt, speed, b = ac.host.dt, states[0].speed, system.bref
    gust_body = np.array(
        [np.array(body_to_ned(s.phi, s.theta, s.psi)).T @ s.gust_ned for s in states]
    )
    rotary = np.array([np.subtract(s.rates, s.aero_rates) for s in states])
    q_kin = -_high_pass_rate(gust_body[:, 2], 4 * b / (math.pi * speed), dt) / speed
    r_kin = _high_pass_rate(gust_body[:, 1], 3 * b / (math.pi * speed), dt) / speed
    late = slice(200, None)
    assert np.corrcoef(rotary[late, 1], q_kin[late])[0, 1] > 0.95
    assert np.corrcoef(rotary[late, 2], r_kin[late])[0, 1] > 0.9
