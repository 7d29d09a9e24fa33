"""The JSBSim six-DOF testbed: loading, trim, hold, damage control, sensors, runs, compare.

Full-length acceptance runs (60 s) are ``slow``; CI runs shorter versions of each.
"""

import json
import math
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from conftest import AIRCRAFT

from testbed.common.errors import InputError
from testbed.common.resources import scenario_dir
from testbed.common.units import KNOT as KT
from testbed.experiment.compare import compare
from testbed.experiment.scenario import load_scenario
from testbed.experiment.simulate import simulate
from testbed.flight.airframe import WING_AREAL_MASS, AirframeAero, AirState, ProfileModel
from testbed.flight.inner_loop import InnerLoop
from testbed.flight.inputs import information_enhancing
from testbed.flight.jsbsim_host import HostError, JSBSimHost
from testbed.flight.sixdof import SixDofAircraft
from testbed.vlm.system import FlightCondition

SCENARIOS = scenario_dir()


def aircraft(system):
    return SixDofAircraft(JSBSimHost(), AirframeAero(system))


def fly(ac, trim, seconds, damage_onset=None, probing=False):
    """Fly under the inner loop; returns per-step (t, h, V, φ − φ_cmd) and the final state."""
    if damage_onset is not None:
        ac.set_damage(np.arange(185, 200), onset=damage_onset)
    s = ac.start_from(trim)
    loop = InnerLoop(ac.effectiveness(trim), trim.deflections)
    inp = information_enhancing(trim.alpha, trim.throttle, trim.speed) if probing else None
    rows = []
    for _ in range(int(round(seconds / ac.host.dt))):
        u = inp(s.t) if inp else (trim.alpha, 0.0, 0.0)
        c = loop.commands(s, u[0], u[1], u[2], ac.host.dt)
        ac.host.set_surface_commands(c["elevator"], c["aileron"], c["rudder"])
        s = ac.host.step(ac.loads)
        rows.append((s.t, s.altitude, s.speed, s.phi - u[2], ac.last_loads.moment[0]))
    return np.array(rows), s


def test_trim_is_level_and_symmetric(transport_system):
    ac = aircraft(transport_system)
    tr = ac.trim(250 * KT, 3000.0)
    assert tr.residual < 1e-6
    assert 0.0 < math.degrees(tr.alpha) < 6.0 and 0.2 < tr.throttle < 0.8
    assert abs(tr.deflections["aileron"]) < 1e-9 and abs(tr.deflections["rudder"]) < 1e-9
    assert abs(tr.phi) < 1e-9


def test_trimmed_flight_holds_altitude_and_speed(transport_system):
    # acceptance (short version): constant commands, 20 s; the slow test flies 60 s
    ac = aircraft(transport_system)
    tr = ac.trim(250 * KT, 3000.0)
    rows, _ = fly(ac, tr, 20.0)
    assert np.max(np.abs(rows[:, 1] - 3000.0)) < 15.0
    assert np.max(np.abs(rows[:, 2] - 250 * KT)) < 1.0


@pytest.mark.slow
def test_trimmed_flight_holds_for_60_s(transport_system):
    ac = aircraft(transport_system)
    tr = ac.trim(250 * KT, 3000.0)
    rows, _ = fly(ac, tr, 60.0)
    assert np.max(np.abs(rows[:, 1] - 3000.0)) < 15.0
    assert np.max(np.abs(rows[:, 2] - 250 * KT)) < 1.0


def test_tip_damage_stays_controlled(transport_system):
    # acceptance (short version): tip loss at 10 s during the probing inputs; bank error
    # below 2 deg from 5 s after the damage; the damage shows as a rolling moment
    ac = aircraft(transport_system)
    tr = ac.trim(250 * KT, 3000.0)
    rows, _ = fly(ac, tr, 25.0, damage_onset=10.0, probing=True)
    after = rows[:, 0] >= 15.0
    assert np.degrees(np.max(np.abs(rows[after, 3]))) < 2.0
    before = (rows[:, 0] > 9.0) & (rows[:, 0] < 10.0)
    jump = rows[(rows[:, 0] >= 10.0) & (rows[:, 0] < 10.02), 4]
    # losing the right tip at positive lift rolls right (Cl > 0): a positive moment step
    assert jump.max() - rows[before, 4].mean() > 1e5


def test_airframe_loads_equal_the_lattice_coefficients(transport_system):
    # with the profile/fuselage model switched off, the host's fast loads are the lattice's
    # body-axis coefficients (the AVL-validated general path) at the same rates, deflections
    s = transport_system
    off = ProfileModel(section_cd={}, fuselage_cd=0.0, fuselage_cm_alpha=0.0,
                       fuselage_cy_beta=0.0, fuselage_cn_beta=0.0)  # fmt: skip
    aero = AirframeAero(s, off)
    speed, rho, alpha, beta = 128.0, 0.9, 0.06, -0.02
    rates = (0.05, -0.02, 0.03)
    defl = {"elevator": -0.03, "aileron": 0.02, "rudder": 0.01}
    keep = np.ones(s.n, bool)
    keep[185:200] = False
    ld = aero.loads(keep, AirState(speed, rho, alpha, beta, rates, defl))
    fc = FlightCondition(
        alpha=alpha, beta=beta, pb2v=rates[0] * s.bref / (2 * speed),
        qc2v=rates[1] * s.cref / (2 * speed), rb2v=rates[2] * s.bref / (2 * speed),
        controls={k: math.degrees(v) for k, v in defl.items()},
    )  # fmt: skip
    c = s.coefficients(s.solve_full(keep), fc)
    qs = 0.5 * rho * speed**2 * s.sref
    np.testing.assert_allclose(ld.force, qs * np.array([c.CX, c.CY, c.CZ]), rtol=1e-9)
    np.testing.assert_allclose(
        ld.moment, qs * np.array([s.bref * c.Cl, s.cref * c.Cm, s.bref * c.Cn]), rtol=1e-9
    )
    np.testing.assert_allclose([ld.lift, ld.drag, ld.side], qs * np.array([c.CL, c.CD, c.CS]),
                               rtol=1e-9)  # fmt: skip
    with pytest.raises(InputError, match="do not match"):
        aero.loads(keep, AirState(speed, rho, alpha, beta, rates, {"elevator": 0.0}))


def test_mass_loss_moves_cg_and_inertia_by_parallel_axes(transport_system):
    # the lost tip's mass leaves at its centroid; JSBSim's mass, CG and inertia afterwards
    # against the analytic removal of a point mass: M1 = M0 − m, c1 = (M0 c0 − m r)/M1,
    # J1 = J0 + M0 ⊥(c0 − c1) − m ⊥(r − c1) with ⊥(d)_xx = d_y² + d_z² (parallel axes)
    ac = aircraft(transport_system)
    tr = ac.trim(250 * KT, 3000.0)
    ac.start_from(tr)
    mp0 = ac.host.mass_properties()
    removed = np.arange(185, 200)  # the paper's tip, ids 186-200
    ac.set_damage(removed, 0.0, 0.0, WING_AREAL_MASS)
    la = transport_system.lattice
    assert ac.lost_mass == pytest.approx(WING_AREAL_MASS * la.area[removed].sum())
    ys = la.centroid[removed, 1]
    assert ys.min() < ac.lost_centroid[1] < ys.max()  # on the lost right tip
    ac.host.step(ac.loads)  # the loads callback applies the mass with the damage
    # one more step: JSBSim computes its fuel tanks' inertia about the CG of the previous
    # mass-balance pass, so the inertias settle one evaluation later (1e-5 relative here)
    ac.host.step(ac.loads)
    mp1 = ac.host.mass_properties()
    m, r = ac.lost_mass, ac.lost_centroid
    m0 = mp0["mass_kg"]
    c0 = np.array([mp0["cg_x_m"], mp0["cg_y_m"], mp0["cg_z_m"]])
    c1 = (m0 * c0 - m * r) / (m0 - m)
    assert mp1["mass_kg"] == pytest.approx(m0 - m, rel=1e-9)
    np.testing.assert_allclose([mp1["cg_x_m"], mp1["cg_y_m"], mp1["cg_z_m"]], c1, atol=1e-6)
    assert mp1["cg_y_m"] < -0.05  # the CG moves towards the intact wing

    def perp(d, axis):
        return float(d @ d - d[axis] ** 2)

    for axis, key in enumerate(("ixx_kgm2", "iyy_kgm2", "izz_kgm2")):
        expected = mp0[key] + m0 * perp(c0 - c1, axis) - m * perp(r - c1, axis)
        assert mp1[key] == pytest.approx(expected, rel=1e-6)
    assert mp1["ixx_kgm2"] < mp0["ixx_kgm2"]


def test_mass_loss_needs_a_point_mass_in_the_model(tmp_path):
    src = AIRCRAFT / "transport" / "transport.xml"
    xml = src.read_text()
    start, end = xml.index("<pointmass"), xml.index("</pointmass>") + len("</pointmass>")
    (tmp_path / "aircraft" / "nopm").mkdir(parents=True)
    (tmp_path / "aircraft" / "nopm" / "nopm.xml").write_text(xml[:start] + xml[end:])
    host = JSBSimHost("nopm", aircraft_root=tmp_path / "aircraft")
    with pytest.raises(HostError, match="no <pointmass>"):
        host.set_lost_mass(100.0, np.array([5.0, 15.0, 0.0]))


def test_missing_and_broken_aircraft_files(tmp_path):
    with pytest.raises(HostError, match="not found"):
        JSBSimHost("no-such-aircraft")
    (tmp_path / "aircraft" / "bad").mkdir(parents=True)
    (tmp_path / "aircraft" / "bad" / "bad.xml").write_text("<fdm_config name='bad'>\n<metrics")
    with pytest.raises(HostError, match="bad.xml"):
        JSBSimHost("bad", aircraft_root=tmp_path / "aircraft")


def test_trim_that_cannot_converge_is_a_clear_error(transport_system):
    ac = aircraft(transport_system)
    with pytest.raises(HostError, match="no trim at 35.0 m/s"):
        ac.trim(35.0, 3000.0)  # far below the stall speed: no alpha holds the weight


def test_path_rates_from_accelerations_match_differences(transport_system):
    ac = aircraft(transport_system)
    tr = ac.trim(250 * KT, 3000.0)
    s = ac.start_from(tr)
    loop = InnerLoop(ac.effectiveness(tr), tr.deflections)
    inp = information_enhancing(tr.alpha, tr.throttle, tr.speed)
    hist = []
    for _ in range(600):
        u = inp(s.t)
        c = loop.commands(s, u[0], u[1], u[2], ac.host.dt)
        ac.host.set_surface_commands(c["elevator"], c["aileron"], c["rudder"])
        s = ac.host.step(ac.loads)
        hist.append((s.t, s.speed, s.gamma, s.chi, *s.path_rates()))
    h = np.array(hist)
    dt = ac.host.dt
    for k, tol in ((1, 2e-3), (2, 2e-4), (3, 2e-4)):  # V̇ m/s², γ̇, χ̇ rad/s
        fd = (h[2:, k] - h[:-2, k]) / (2 * dt)
        # round, rotating Earth vs the flat-Earth formulas: ~V/R ≈ 2e-5 rad/s
        np.testing.assert_allclose(h[1:-1, 3 + k], fd, atol=tol)


def test_sixdof_scenario_end_to_end(tmp_path):
    scn = replace(load_scenario("sixdof-tip"), duration=14.0)
    summary = simulate(scn, out_dir=tmp_path, plots=False).summary
    assert summary["truth"] == "jsbsim" and summary["status"] == "completed"
    truth = pd.read_csv(tmp_path / "truth.csv")
    assert {"roll_moment_Nm", "aileron_rad", "phi_cmd_rad", "damage_fraction"} <= set(truth)
    assert truth.damage_fraction.iloc[-1] == 1.0 and truth.damage_fraction.iloc[0] == 0.0
    for label in ("F1-heavy", "F1-light", "F2"):
        m = summary["filters"][label]
        assert not m["diverged"]
        assert len(pd.read_csv(tmp_path / f"estimates_{label}.csv")) == 281


def test_mass_loss_in_a_scenario_run(tmp_path):
    # [sixdof] mass_loss: the truth log shows the mass step at the damage, the summary the
    # lost part; the aircraft stays controlled (acceptance bound, 5 s after the damage on)
    src = (SCENARIOS / "sixdof-tip.toml").read_text()
    src = src.replace('filter_inputs = "measured"', 'filter_inputs = "measured"\nmass_loss = true')
    path = tmp_path / "mass-loss.toml"
    path.write_text(src)
    scn = replace(load_scenario(str(path)), duration=16.0, filters=())
    assert scn.sixdof.areal_mass == WING_AREAL_MASS
    summary = simulate(scn, out_dir=tmp_path / "run", plots=False).summary
    ml = summary["mass_loss"]
    truth = pd.read_csv(tmp_path / "run" / "truth.csv")
    drop = truth.mass_kg[truth.t < 10.0].mean() - truth.mass_kg[truth.t > 10.1].mean()
    assert drop == pytest.approx(ml["lost_mass_kg"], rel=1e-6)
    assert ml["at_end"]["cg_y_m"] < ml["before"]["cg_y_m"]
    assert summary["tracking"]["max_abs_phi_error_deg_from_onset_plus_5s"] < 2.0
    bad = src.replace("mass_loss = true", "wing_areal_mass_kgpm2 = 50.0")
    path.write_text(bad)
    with pytest.raises(
        InputError, match=r"mass-loss.toml:\d+: wing_areal_mass_kgpm2 is set but mass_loss"
    ):
        load_scenario(str(path))


def test_compare_writes_differences(tmp_path):
    scn = replace(load_scenario("sixdof-tip"), duration=12.0)
    summary = compare(scn, tmp_path, progress=False).summary
    d = pd.read_csv(tmp_path / "differences.csv")
    assert len(d) == 241 and "dV_mps" in d and "dL_N" in d
    assert (tmp_path / "compare.png").stat().st_size > 10_000
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert set(on_disk["trajectory_divergence_m"]) == {"5s", "10s"}
    for name in ("F1-heavy", "F1-light", "F2"):
        assert set(on_disk["estimators"][name]) == {"sixdof_truth", "pointmass_truth"}
    assert summary["rms_force_difference_N"]["L"] > 0


@pytest.mark.slow
def test_full_sixdof_tip_run(tmp_path):
    summary = simulate(load_scenario("sixdof-tip"), out_dir=tmp_path).summary
    assert summary["tracking"]["max_abs_phi_error_deg_from_onset_plus_5s"] < 2.0
    f2 = summary["filters"]["F2"]
    assert not f2["diverged"] and abs(f2["theta_final"] - 15.0) < 2.0
