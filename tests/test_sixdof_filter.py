"""F3 and its six-DOF ingredients (docs/estimators.md, "F3"): the airframe's analytic
derivatives and the filter's Jacobians against central differences, the rigid-body model
against JSBSim's own accelerations, the sensor suite's error model, the grouped damage
size, and short end-to-end runs on the finer-lattice six-DOF truth."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import testbed as tb
from testbed.damage.descriptions import Hole, TipLoss
from testbed.estimation.factory import FilterSpec, build_sixdof_filter
from testbed.estimation.sixdof_filter import ITHETA, N_STATE, Inputs, ReplayBuffer
from testbed.estimation.sixdof_sensors import (
    CHANNELS,
    INDEX,
    ChannelErrors,
    SixDofSensorConfig,
    SixDofSensors,
)
from testbed.experiment.truth import _truth_lattice, make_truth, rigid_body
from testbed.flight.airframe import AirframeAero, AirState, DamageSizeAirframe
from testbed.flight.jsbsim_host import JSBSimHost
from testbed.flight.sixdof import SixDofAircraft
from testbed.vlm.lattice import build_lattice
from testbed.vlm.readers import load_geometry
from testbed.vlm.system import VLMSystem

DEFL = {"elevator": 0.02, "aileron": -0.03, "rudder": 0.01}


@pytest.fixture(scope="module")
def airframe():
    return AirframeAero(VLMSystem(build_lattice(load_geometry("transport"))))


def test_airframe_rate_and_surface_derivatives(airframe):
    """∂[F; M]/∂(p, q, r, δ) from the quadratic forms equals central differences of the
    loads (the loads are quadratic in the unknowns: differences of 1e-5 are exact to
    rounding) on a damaged configuration."""
    keep = np.ones(airframe.system.n, dtype=bool)
    keep[185:200] = False
    w = (0.05, -0.03, 0.02)
    _, jac = airframe.loads_and_rate_derivatives(keep, AirState(128.0, 0.9, 0.06, 0.02, w, DEFL))

    def fm(rates, defl):
        ld = airframe.loads(keep, AirState(128.0, 0.9, 0.06, 0.02, tuple(rates), defl))
        return np.concatenate([ld.force, ld.moment])

    h = 1e-5
    names = airframe.lattice_controls
    for k in range(3 + len(names)):
        up, dn = np.array(w), np.array(w)
        du, dd = dict(DEFL), dict(DEFL)
        if k < 3:
            up[k] += h
            dn[k] -= h
        else:
            du[names[k - 3]] += h
            dd[names[k - 3]] -= h
        fd = (fm(up, du) - fm(dn, dd)) / (2 * h)
        assert np.max(np.abs(jac[:, k] - fd)) <= 1e-7 * np.max(np.abs(fd)), k


def test_grouped_damage_size_is_linear_between_whole_strips(airframe):
    """Grouped θ: the loads at 7.5 panels of a tip loss (5 per strip) are the mean of one
    and two whole strips lost, and ∂/∂θ is their difference over 5."""
    dmg = TipLoss("Wing", "right", strips=3).resolve(airframe.system.lattice)
    assert dmg.groups.tolist() == [0, 5, 10, 15, 20, 25, 30]
    model = DamageSizeAirframe(airframe, dmg, grouped=True)
    args = (AirState(128.0, 0.9, 0.06, 0.0, (0.0, 0.0, 0.0), DEFL),)
    mid, d_theta, _, _ = model.loads(7.5, *args)
    one, _, _, _ = model.loads(5.0, *args)
    two, _, _, _ = model.loads(10.0, *args)
    assert np.allclose(mid, 0.5 * (one + two), rtol=1e-12, atol=1e-9)
    assert np.allclose(d_theta, (two - one) / 5.0, rtol=1e-12, atol=1e-9)
    # one evaluation of the blended configuration gives the same loads and derivatives
    blend, jac_blend = model.loads_at(7.5, *args)
    _, _, jac_mid, _ = model.loads(7.5, *args)
    assert np.allclose(blend, mid, rtol=1e-12, atol=1e-9)
    assert np.allclose(jac_blend, jac_mid, rtol=1e-12, atol=1e-9)
    hole = Hole("Wing", "right", 12.5, 3.0, 1.5).resolve(airframe.system.lattice)
    assert hole.groups[:3].tolist() == [0, 2, 8]  # the centre pair, then the 8-panel diamond


@pytest.fixture(scope="module")
def f3_setup():
    """A trimmed six-DOF truth (calm air) and an F3 filter started on its first sample."""
    scn = tb.load_scenario("sixdof-tip")
    truth = make_truth(replace(scn, duration=1.0))
    sensors = SixDofSensors(scn.sixdof_sensors, 1)
    z0 = sensors.measure(truth.sixdof_outputs())
    f3, _ = build_sixdof_filter(FilterSpec.default("F3"), truth.sixdof_model, z0)
    return truth, f3, z0


def test_the_truth_reports_the_damages_loss_on_both_lattices(f3_setup):
    """lattices.loss_at_trim: the lift and rolling moment the damage takes at the trim on
    the filters' lattice and on the truth's (2 × 2 finer), against fresh LU solves of the
    damaged configurations (api.aero, method "full") at the trim's α and deflections; none
    for a damage that never comes (onset "never": nothing flies it)."""
    truth = f3_setup[0]
    scn = truth.scenario
    loss = truth.lattices["loss_at_trim"]
    removed = _truth_lattice(scn, truth.filter_aero.system, truth.aero.damage, None)[1]
    systems = {"filters": (truth.filter_aero.system, scn.damage),
               "truth": (truth.ac.aero.system, tb.PanelSet(removed + 1))}  # fmt: skip
    for name, (system, damage) in systems.items():
        kw = {"alpha_deg": math.degrees(truth.trim.alpha), "controls": truth.controls}
        clean = tb.aero(system, **kw)
        hurt = tb.aero(system, damage=damage, method="full", **kw)
        for k in ("CL", "Cl", "Cm", "Cn"):
            assert loss[name][k] == pytest.approx(hurt[k] - clean[k], rel=1e-9, abs=1e-12)
    # the finer lattice loses more with the same area (docs/aircraft.md)
    assert 1.005 < loss["truth"]["CL"] / loss["filters"]["CL"] < 1.03
    never = make_truth(replace(scn, damage_onset=math.inf, duration=1.0))
    assert "loss_at_trim" not in never.lattices


def test_f3_jacobians_match_central_differences(f3_setup):
    """A = ∂ẋ/∂x and H = ∂h/∂x of F3's model against central differences, at a state with
    θ inside a piece, nonzero biases and rates. The one term the model leaves out (the
    effectiveness corrections' rate dependence, ∂²[F; M]/∂δ∂ω · k) is zero with k = 0, so
    the comparison is to rounding; with k ≠ 0 the θ, bias and k columns stay exact."""
    _, f3, z0 = f3_setup
    u = Inputs.from_measurement(z0)
    u = replace(u, deflections={k: v + 0.01 for k, v in u.deflections.items()})
    base = np.zeros(N_STATE)
    base[0:3] = (0.03, -0.02, 0.01)
    base[ITHETA] = 12.3
    base[4:10] = (300.0, -200.0, 1500.0, 4e3, -6e3, 2e3)
    for k_eff, cols in (((0.0, 0.0, 0.0), range(N_STATE)), ((0.05, -0.04, 0.03), range(3, 13))):
        x = base.copy()
        x[10:13] = k_eff
        _assert_jacobian_columns(f3, x, u, cols)


def _assert_jacobian_columns(f3, x: np.ndarray, u: Inputs, cols) -> None:
    """A's and H's columns ``cols`` of F3's model at x against central differences of
    state_derivative and measurement (to 1e-6 of each column's largest entry)."""
    _, (a, h) = f3._model(x, u)
    for j in cols:
        step = 1e-3 if j == ITHETA else 1e-6 * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += step
        xm[j] -= step
        da = (f3.state_derivative(xp, u) - f3.state_derivative(xm, u)) / (2 * step)
        dh = (f3.measurement(xp, u) - f3.measurement(xm, u)) / (2 * step)
        scale_a = max(np.max(np.abs(da)), 1e-12)
        scale_h = max(np.max(np.abs(dh)), 1e-12)
        assert np.max(np.abs(a[:, j] - da)) <= 1e-6 * scale_a + 1e-12, ("A", j)
        assert np.max(np.abs(h[:, j] - dh)) <= 1e-6 * scale_h + 1e-12, ("H", j)


def test_f3_flow_angle_corrections_jacobians_and_loads(f3_setup):
    """angle_corrections: five more states c = [ΔC_Zα, ΔC_mα, ΔC_Yβ, ΔC_lβ, ΔC_nβ] whose
    load is q̄ S (α − α₀) on Z, q̄ S c̄ (α − α₀) on m, q̄ S (β − β₀) on Y, q̄ S b (β − β₀)
    on l and n (written out here from the reference dimensions); A's and H's columns for
    them (and all others) against central differences; without the setting F3 keeps its 16
    states."""
    truth, f3_plain, z0 = f3_setup
    assert f3_plain.x.size == N_STATE == 16
    spec = FilterSpec.default("F3")
    spec = replace(spec, settings=replace(spec.settings, angle_corrections=True))
    f3, _ = build_sixdof_filter(spec, truth.sixdof_model, z0)
    assert f3.x.size == 21 and np.allclose(np.sqrt(f3.P.diagonal()[16:21]), 0.05)
    u0 = Inputs.from_measurement(z0)
    u = replace(u0, alpha=u0.alpha + 0.02, beta=u0.beta - 0.015)
    x = np.zeros(21)
    x[0:3] = (0.03, -0.02, 0.01)
    x[ITHETA] = 12.3
    x[4:10] = (300.0, -200.0, 1500.0, 4e3, -6e3, 2e3)
    c = np.array([0.03, -0.05, 0.02, 0.004, -0.012])
    air = u.air((0.03, -0.02, 0.01))
    x0 = x.copy()
    x[16:21] = c
    system = truth.sixdof_model.aero.system
    qs = 0.5 * u.density * u.speed**2 * system.sref
    expected = np.zeros(6)
    expected[2] = qs * c[0] * 0.02
    expected[4] = qs * system.cref * c[1] * 0.02
    expected[1] = qs * c[2] * -0.015
    expected[3] = qs * system.bref * c[3] * -0.015
    expected[5] = qs * system.bref * c[4] * -0.015
    np.testing.assert_allclose(f3.model_loads(air, x) - f3.model_loads(air, x0), expected,
                               rtol=1e-9, atol=1e-6)  # fmt: skip
    _assert_jacobian_columns(f3, x, u, range(21))
    _, (a, _) = f3._model(x, u)
    assert np.abs(a[0:3, 16:21]).max(axis=0).min() > 0.0  # each correction moves the rates


def test_f3_slow_states_include_the_free_flow_angle_corrections(f3_setup):
    """The consistency test's drift part judges the random walks F3 estimates: the six
    biases, and the five flow-angle corrections while they are estimated (calm air, before
    a change held by hold_angle_at_change); their information is Σ (P⁻ − P⁺) over the
    updates, summed here from each update's own covariances."""
    truth, _, z0 = f3_setup
    spec = FilterSpec.default("F3")
    spec = replace(spec, settings=replace(spec.settings, angle_corrections=True))
    f3, _ = build_sixdof_filter(spec, truth.sixdof_model, z0)
    slow = np.r_[4:10, 16:21]
    assert np.array_equal(f3.slow_index, slow)
    summed = np.zeros((11, 11))
    update = f3._update

    def counted(z, t):
        before = f3.P[np.ix_(slow, slow)].copy()
        update(z, t)
        nonlocal summed
        summed = summed + before - f3.P[np.ix_(slow, slow)]

    f3._update = counted
    rng = np.random.default_rng(3)
    for k in range(1, 31):
        z = z0.copy()
        z[INDEX["beta"]] += 0.01 * math.sin(0.5 * k)  # the corrections' regressors move
        z[INDEX["alpha"]] += 0.01 * math.cos(0.3 * k)
        z[[INDEX[c] for c in ("ax", "ay", "az", "p", "q", "r")]] += rng.normal(0.0, 0.02, 6)
        f3.step(z, 0.02, k * 0.02)
    np.testing.assert_allclose(f3.slow_information(), summed, rtol=1e-12, atol=0.0)
    assert np.linalg.eigvalsh(summed[6:, 6:]).min() > 0.0  # the corrections were learnt
    f3.reset_size_covariance()  # a change, without hold_angle_at_change: still estimated
    assert np.array_equal(f3.slow_index, slow)
    spec = replace(spec, settings=replace(spec.settings, hold_angle_at_change=True))
    f3, _ = build_sixdof_filter(spec, truth.sixdof_model, z0)
    f3.reset_size_covariance()  # a change: the corrections held from now on
    assert np.array_equal(f3.slow_index, slow[:6])
    assert f3.slow_information().shape == (6, 6)
    gusty = replace(truth.sixdof_model, rotary_gust_sigma=(0.03, 0.02, 0.02), gust_time_s=0.29)
    held, _ = build_sixdof_filter(spec, gusty, z0)  # held in turbulence (angle_in_turbulence)
    assert np.array_equal(held.slow_index, slow[:6])


@pytest.mark.parametrize("turbulence", [False, True])
def test_f3_rewind_equals_a_reset_at_the_change(f3_setup, turbulence):
    """ReplayBuffer.rewind(t₀) leaves F3 exactly where a filter whose damage-size variance
    was reset before the first sample after t₀ is (x, P and the drift part's information
    bit for bit), and the rewound filter's θ differs from the unrewound one's — also in
    turbulence, where the vanes' gust observer is part of the state rewound."""
    _, f3, z0 = f3_setup
    rng = np.random.default_rng(5)
    imu = [INDEX[k] for k in ("ax", "ay", "az", "p", "q", "r")]
    samples = []
    for k in range(1, 41):
        z = z0.copy()
        z[imu] += rng.normal(0.0, 0.02, 6) + (0.3 if k > 20 else 0.0) * np.array([0, 0, 1, 0, 0, 0])
        z[INDEX["alpha"]] += 0.002 * math.sin(0.4 * k)  # a vertical gust the vanes see
        samples.append((k * 0.02, z))
    model = f3_setup[0].sixdof_model
    if turbulence:
        model = replace(model, rotary_gust_sigma=(0.03, 0.02, 0.02), gust_time_s=0.29)

    def fresh():
        return build_sixdof_filter(FilterSpec.default("F3"), model, z0)[0]

    direct, rewound, buffer = fresh(), fresh(), ReplayBuffer(span_s=3.0)
    for k, (t, z) in enumerate(samples, start=1):
        if k == 20:  # t = 0.40 s, the first sample after t₀ = 0.38 s
            direct.reset_size_covariance()
        direct.step(z, 0.02, t)
        buffer.record(rewound, z, 0.02, t)
        rewound.step(z, 0.02, t)
    plain_theta = rewound.theta
    assert (rewound.vane is not None) == turbulence
    if turbulence:
        assert abs(rewound.u.gust[1]) > 1e-4  # the observer saw the gust
    assert buffer.rewind(rewound, 0.38) == 21
    assert np.array_equal(rewound.x, direct.x) and np.array_equal(rewound.P, direct.P)
    assert np.array_equal(rewound.slow_information_all, direct.slow_information_all)
    assert abs(rewound.theta - plain_theta) > 1e-6


def test_f3_vane_gusts_change_nothing_in_calm_air_and_shrink_the_gust_states(f3_setup):
    """vane_gusts: in calm air (no rotary gusts told) F3 is bit for bit the filter without
    it; told a turbulence level, the observed q_g, r_g are inputs and the gust states'
    stationary σ for them is vane_gust_error × σ_g (p_g's unchanged)."""
    truth, _, z0 = f3_setup
    spec = FilterSpec.default("F3")
    rng = np.random.default_rng(3)
    zs = [z0 + np.r_[rng.normal(0.0, 1e-3, len(z0))] for _ in range(30)]
    states = []
    for vane in (False, True):
        s = replace(spec, settings=replace(spec.settings, vane_gusts=vane))
        f3, _ = build_sixdof_filter(s, truth.sixdof_model, z0)
        for k, z in enumerate(zs, start=1):
            f3.step(z, 0.02, 0.02 * k)
        states.append((f3.x.copy(), f3.P.copy()))
    assert np.array_equal(states[0][0], states[1][0])
    assert np.array_equal(states[0][1], states[1][1])
    sigma_g = np.array([0.03, 0.02, 0.025])
    model = replace(truth.sixdof_model, rotary_gust_sigma=tuple(sigma_g), gust_time_s=0.29)
    f3, _ = build_sixdof_filter(spec, model, z0)
    err = spec.settings.vane_gust_error
    np.testing.assert_allclose(np.sqrt(np.diag(f3.P)[13:16]), sigma_g * [1.0, err, err],
                               rtol=1e-12)  # fmt: skip


def _effectiveness_moved_after_reset(f3_setup, **setting) -> np.ndarray:
    """|k − k at the reset| (3,) of an F3 with ``setting`` after 30 samples past a θ reset
    at the 10th, the surfaces moving (so that k is observable) and the IMU offset."""
    truth, _, z0 = f3_setup
    rng = np.random.default_rng(7)
    imu = [INDEX[k] for k in ("ax", "ay", "az", "p", "q", "r")]
    spec = FilterSpec.default("F3")
    f3, _ = build_sixdof_filter(replace(spec, settings=replace(spec.settings, **setting)),
                                truth.sixdof_model, z0)  # fmt: skip
    for k in range(1, 41):
        if k == 10:
            f3.reset_size_covariance()
            k_at_reset = f3.x[10:13].copy()
        z = z0.copy()
        z[imu] += rng.normal(0.0, 0.02, 6) + (0.3 if k > 10 else 0.0) * np.eye(6)[2]
        for name in ("elevator", "aileron", "rudder"):
            z[INDEX[name]] += 0.02 * math.sin(0.5 * k)
        f3.step(z, 0.02, k * 0.02)
    return np.abs(f3.x[10:13] - k_at_reset)


def test_f3_holds_its_effectiveness_corrections_at_a_change(f3_setup):
    """hold_effectiveness_at_change: from the reset on, k keeps its estimate (its variance
    and correlations zeroed, no process noise) while θ is free; without it k moves."""
    held = _effectiveness_moved_after_reset(f3_setup, hold_effectiveness_at_change=True)
    free = _effectiveness_moved_after_reset(f3_setup, hold_effectiveness_at_change=False)
    assert held.max() < 1e-12 and free.min() > 1e-6  # held: σ 1e-9, so k moves by ~1e-16


def test_f3_holds_only_the_affected_surfaces_corrections(f3_setup):
    """hold_affected_effectiveness: at a change only the corrections of the surfaces whose
    panels the told damage removes are held — sixdof-tip's 3 outer strips carry two of the
    aileron's — and the others stay free."""
    truth, _, z0 = f3_setup
    spec = FilterSpec.default("F3")
    settings = replace(spec.settings, hold_affected_effectiveness=True)
    f3, _ = build_sixdof_filter(replace(spec, settings=settings), truth.sixdof_model, z0)
    assert f3._affected_surfaces() == [1]  # elevator, aileron, rudder: the aileron
    moved = _effectiveness_moved_after_reset(f3_setup, hold_affected_effectiveness=True)
    assert moved[1] < 1e-12 and moved[0] > 1e-6 and moved[2] > 1e-6


def test_rigid_body_reproduces_jsbsim_accelerations(airframe):
    """F3's equations of motion with JSBSim's mass properties and the loads JSBSim was given
    reproduce JSBSim's own ṗ, q̇, ṙ (to 2e-5 rad/s²: JSBSim flies a rotating Earth, the model
    a flat one; the moments are ~0.2 rad/s²) and the accelerometer's specific force (to
    1e-4 m/s²) along a manoeuvre of a damaged aircraft (aileron and elevator sinusoids)."""
    host = JSBSimHost("transport", dt=0.01)
    ac = SixDofAircraft(host, airframe)
    trim = ac.trim(128.6, 3000.0)
    ac.set_damage(np.arange(185, 200), 0.5)
    ac.start_from(trim)
    body = rigid_body(host, host.mass_properties(), airframe.system.ref_point)
    worst_w, worst_f, peak = 0.0, 0.0, 0.0
    for k in range(200):
        d = trim.deflections
        de = d["elevator"] + 0.02 * math.sin(0.05 * k)
        host.set_surface_commands(de, d["aileron"] + 0.05 * math.sin(0.07 * k), d["rudder"])
        s = host.step(ac.loads)
        ld = ac.last_loads
        wdot = body.rate_derivative(np.array(s.rates), ld.force, ld.moment, s.thrust)
        js = np.array([host.get("pdot"), host.get("qdot"), host.get("rdot")])
        spec = (ld.force + np.array([s.thrust, 0.0, 0.0])) / body.mass
        worst_w = max(worst_w, float(np.max(np.abs(wdot - js))))
        worst_f = max(worst_f, float(np.max(np.abs(spec - np.array(s.specific_force)))))
        peak = max(peak, float(np.max(np.abs(js))))
    assert peak > 0.05  # the manoeuvre moved it
    assert worst_w < 2e-5 and worst_f < 1e-4, (worst_w, worst_f)


def test_sensor_error_model():
    """Noise σ, bias, scale factor, first-order lag and quantisation as configured, on a
    constant then stepped input (seeded: the same seed repeats exactly)."""
    cfg = SixDofSensorConfig(
        50.0,
        {"alpha": ChannelErrors(sigma=0.01, bias=0.002, scale=0.1),
         "V": ChannelErrors(sigma=0.0, lag_s=0.2), "h_baro": ChannelErrors(0.0, quantum=2.0)},
    )  # fmt: skip
    clean = np.zeros(len(CHANNELS))
    clean[INDEX["alpha"]] = 0.05
    clean[INDEX["V"]] = 100.0
    clean[INDEX["h_baro"]] = 3000.7
    a = SixDofSensors(cfg, 3)
    z = np.array([a.measure(clean) for _ in range(4000)])
    alpha = z[:, INDEX["alpha"]]
    assert abs(alpha.mean() - (1.1 * 0.05 + 0.002)) < 4 * 0.01 / math.sqrt(4000)
    assert abs(alpha.std() / 0.01 - 1.0) < 0.05
    assert np.all(z[:, INDEX["h_baro"]] == 3000.0)  # nearest multiple of 2 m (σ = 0)
    step = clean.copy()
    step[INDEX["V"]] = 110.0
    v = np.array([a.measure(step)[INDEX["V"]] for _ in range(10)])  # 10 samples = 0.2 s
    assert abs(v[-1] - (100.0 + 10.0 * (1 - math.exp(-1.0)))) < 1e-9
    b = SixDofSensors(cfg, 3)
    assert np.array_equal(b.measure(clean), z[0])


def test_sensor_config_checks():
    with pytest.raises(tb.InputError, match="unknown sensor channel 'gyro'"):
        SixDofSensorConfig(50.0, {"gyro": ChannelErrors(0.1)})
    with pytest.raises(tb.InputError, match="lag_s"):
        SixDofSensorConfig(50.0, {"p": ChannelErrors(0.1, lag_s=9.0)})
    with pytest.raises(tb.InputError, match="rate"):
        SixDofSensorConfig(0.0)


def _short_run(name: str, onset: float | None, duration: float, seed: int, side: str):
    scn = tb.load_scenario(name)
    scn = replace(scn, filters=tuple(f for f in scn.filters if f.formulation == "F3"))
    if onset is not None:
        scn = replace(scn, damage=replace(scn.damage, side=side), damage_onset=onset)
    return tb.simulate(scn, seed=seed, duration=duration)


def test_f3_finds_a_tip_loss_on_the_finer_truth_lattice():
    """End to end: the truth flies 1184 panels, F3 its 296; 3 strips of the left tip lost at
    3.3 s. F3 is within ±1 panel of the 15 lost filter panels within 3 s and stays there,
    its lift, drag and side-force errors from the onset below bounds a few times those
    measured over the validation runs (docs/estimators.md: ~1.6 / 0.15 / 0.2 kN)."""
    r = _short_run("sixdof-tip", 3.3, 9.0, 23, "left")
    s = r.summary
    assert s["lattices"]["truth"]["n_panels"] == 4 * s["lattices"]["filters"]["n_panels"]
    assert s["lattices"]["truth"]["removed"] == 60 and s["lattices"]["filters"]["removed"] == 15
    m = s["filters"]["F3"]
    assert m["theta_true"] == 15.0 and not m["diverged"]
    assert m["t_converge_s"] is not None and m["t_converge_s"] <= 3.0, m["t_converge_s"]
    rms = m["rms_force_error_N"]
    assert rms["L"] < 4e3 and rms["D"] < 0.5e3 and rms["S"] < 1e3, rms
    assert set(m["rms_moment_error_Nm"]) == {"l", "m", "n"}
    est = r.estimates["F3"]
    assert {"theta_panels", "sigma_theta_panels", "l_err_Nm"} <= set(est.columns)
    assert len(r.sixdof_measurements) == len(est)  # one F3 row per six-DOF sample (50 Hz)


def test_f3_no_false_alarm_undamaged():
    """Undamaged flight with probing inputs: θ stays below 0.5 after its first 5 s and the
    body-rate NEES is consistent (mean within 0.5–2 × its dimension 3)."""
    r = _short_run("sixdof-undamaged", None, 20.0, 29, "right")
    m = r.summary["filters"]["F3"]
    assert m["theta_true"] == 0.0 and m["change_detected_at_s"] == []
    assert m["theta_max_after_5s"] < 0.5
    assert 1.5 <= m["nees_state_mean"] <= 6.0, m["nees_state_mean"]
