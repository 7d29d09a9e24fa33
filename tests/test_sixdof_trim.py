"""Six-DOF trims beyond straight flight and hold flights (testbed/flight/sixdof.py): steady
coordinated turns, the fixed-throttle climb, straight flight in sideslip, the surfaces'
travel limits, and holding a trim under the inner loop."""

import math
from dataclasses import replace

import numpy as np
import pytest

from testbed.common.errors import InputError
from testbed.common.resources import aircraft_dir
from testbed.common.units import KNOT
from testbed.experiment.scenario import load_scenario
from testbed.flight import jsbsim_host
from testbed.flight.airframe import AirframeAero
from testbed.flight.inner_loop import LoopGains
from testbed.flight.jsbsim_host import HostError, JSBSimHost
from testbed.flight.sixdof import (
    SURFACE_LIMITS,
    SixDofAircraft,
    Trim,
    TrimError,
    pitch_attitude,
    surface_limits,
)

SPEED, ALTITUDE = 250 * KNOT, 3000.0
BANK = math.radians(30.0)


@pytest.fixture(scope="module")
def aero(transport_system):
    """One airframe model for the module: it caches each damage configuration's basis."""
    return AirframeAero(transport_system)


def aircraft(aero):
    return SixDofAircraft(JSBSimHost(), aero)


def tip_damage(system, strips=None):
    """The paper's tip loss as sixdof-tip.toml resolves it on the lattice (0-based panels),
    optionally with another number of strips."""
    dmg = load_scenario("sixdof-tip").damage
    if strips is not None:
        dmg = replace(dmg, strips=strips)
    return dmg.resolve(system.lattice).removed


def accelerations(host):
    g = host.get
    return np.array([g(k) for k in ("udot", "vdot", "wdot", "pdot", "qdot", "rdot")])


# -- travel limits -----------------------------------------------------------------------
def test_surface_limits_are_the_aircraft_files(aero, tmp_path):
    path = aircraft_dir() / "transport" / "transport.xml"
    assert surface_limits(path) == SURFACE_LIMITS == LoopGains().limits
    assert aircraft(aero).surface_limits == SURFACE_LIMITS
    bad = tmp_path / "bad.xml"
    bad.write_text(path.read_text().replace("<min> -0.35 </min>", "<min> -0.30 </min>"))
    with pytest.raises(HostError, match="aileron travel -0.3..0.35 rad"):
        surface_limits(bad)


# -- straight flight: the existing trim, its new fields ------------------------------------
def test_straight_trim_reports_no_rates_and_old_constructions_work(aero):
    ac = aircraft(aero)
    tr = ac.trim(SPEED, ALTITUDE)
    assert tr.beta == 0.0 and tr.rates == (0.0, 0.0, 0.0) and tr.turn_rate == 0.0
    assert tr.heading == 0.0 and not tr.damaged and tr.beyond_travel() == {}
    # JSBSim's gravitation at 3000 m (WGS84 + J2, equator) less the Earth's centrifugal
    assert tr.gravity == pytest.approx(9.8050 - 0.0339, abs=2e-4)
    old = Trim(SPEED, ALTITUDE, 0.0, tr.alpha, 0.0, tr.throttle, tr.deflections, 0.0, 1)
    assert old.beta == 0.0 and old.rates == (0.0, 0.0, 0.0)


def test_sideslip_trim_holds_the_given_beta(aero):
    # straight flight at a given sideslip: bank, aileron and rudder against it, mirrored
    # (flying east: the Earth's rotation mirrors too, test_left_and_right_turns_mirror…)
    ac = aircraft(aero)
    beta, east = math.radians(5.0), 0.5 * math.pi
    right = ac.trim(SPEED, ALTITUDE, heading=east, beta=beta)
    left = ac.trim(SPEED, ALTITUDE, heading=east, beta=-beta)
    assert right.residual < 1e-6 and right.beta == beta and right.rates == (0.0, 0.0, 0.0)
    assert right.phi > 0.01 and right.deflections["rudder"] < -0.01
    assert left.phi == pytest.approx(-right.phi, abs=1e-9)
    for k in ("aileron", "rudder"):
        assert left.deflections[k] == pytest.approx(-right.deflections[k], abs=1e-9)
    s = ac.start_from(right)
    assert s.beta == pytest.approx(beta, abs=1e-12) and s.phi == pytest.approx(right.phi)
    # the start flies the actuators' positions, settled to ~4e-6 of the deflections
    assert abs(s.gamma) < 1e-12 and max(np.abs(accelerations(ac.host))) < 1e-4


# -- the coordinated turn ------------------------------------------------------------------
def test_turn_trim_is_steady_and_coordinated(aero):
    ac = aircraft(aero)
    tr = ac.trim(SPEED, ALTITUDE, bank=BANK)
    assert tr.residual < 1e-6 and tr.evaluations < 30
    assert max(np.abs(accelerations(ac.host))) < 1e-6  # JSBSim is left at the trim
    s, ld = ac.host.read(), ac.last_loads
    # turn rate and body rates: ω ≈ g tan φ / V, (p, q, r) = ω (−sin θ, sin φ cos θ, cos φ cos θ)
    assert tr.turn_rate == pytest.approx(tr.gravity * math.tan(BANK) / SPEED, rel=5e-3)
    theta = pitch_attitude(tr.alpha, tr.beta, BANK, 0.0)
    assert s.theta == pytest.approx(theta, abs=1e-12)
    expected = tr.turn_rate * np.array([-math.sin(theta), math.sin(BANK) * math.cos(theta),
                                        math.cos(BANK) * math.cos(theta)])  # fmt: skip
    np.testing.assert_allclose(tr.rates, expected, atol=1e-15)
    np.testing.assert_allclose(s.rates, tr.rates, atol=1e-15)
    # load factor: the force normal to the path (lift + the thrust's share) over the weight
    weight = s.mass * tr.gravity
    n = (ld.lift + s.thrust * math.sin(s.alpha)) / weight
    assert n == pytest.approx(1.0 / math.cos(BANK), abs=1e-3)
    # exactly 1/cos μ, the bank of the lift about the velocity (level, β ≈ 0)
    cos_mu = math.sin(theta) * math.sin(tr.alpha) + math.cos(BANK) * math.cos(theta) * math.cos(
        tr.alpha
    )
    assert n == pytest.approx(1.0 / cos_mu, abs=1e-4)
    # coordinated: β, the lateral specific force and the lateral surfaces small
    assert abs(tr.beta) < math.radians(0.1) and abs(s.specific_force[1]) < 1e-3
    assert abs(tr.deflections["aileron"]) < math.radians(1.0)
    assert abs(tr.deflections["rudder"]) < math.radians(1.0)
    assert abs(s.gamma) < 1e-12 and tr.beyond_travel() == {}


def test_turn_start_stays_steady_with_the_heading_turning(aero):
    # JSBSim's u̇ … ṙ are body-frame derivatives: zero in a steady turn, where the body
    # velocity and rates stay while the heading turns at ω
    ac = aircraft(aero)
    tr = ac.trim(SPEED, ALTITUDE, bank=BANK)
    s0 = ac.start_from(tr)
    assert (s0.alpha, s0.beta, s0.phi) == pytest.approx((tr.alpha, tr.beta, BANK), abs=1e-12)
    assert s0.speed == pytest.approx(SPEED, rel=1e-12)
    for k, v in s0.surfaces.items():
        assert v == pytest.approx(tr.deflections[k], abs=1e-6)
    for _ in range(240):  # 2 s with the surfaces held
        s = ac.host.step(ac.loads)
    assert abs(s.alpha - tr.alpha) < 1e-4 and abs(s.beta - tr.beta) < 1e-4
    assert abs(s.phi - BANK) < 1e-4 and abs(s.speed - SPEED) < 2e-3
    np.testing.assert_allclose(s.rates, tr.rates, atol=1e-4)
    assert (s.psi - s0.psi) / s.t == pytest.approx(tr.turn_rate, rel=1e-4)


@pytest.mark.parametrize(("psi0", "bank"), [(2 * math.pi - 0.03, BANK), (0.03, -BANK)],
                         ids=["right-through-north", "left-through-north"])  # fmt: skip
def test_heading_and_course_stay_continuous_through_north(aero, psi0, bank):
    # JSBSim keeps ψ and χ in 0..2π; the host's are continuous, so a turn through north
    # (0.087 rad in 2 s at 0.0437 rad/s) reads as the turn, not as a jump of 2π
    ac = aircraft(aero)
    tr = ac.trim(SPEED, ALTITUDE, heading=psi0, bank=bank)
    s0 = ac.start_from(tr)
    chi0 = s0.chi
    for _ in range(240):
        s = ac.host.step(ac.loads)
    raw = ac.host.get("psi")
    assert abs(math.remainder(raw - s.psi, 2 * math.pi)) < 1e-12  # the same direction
    assert abs(raw - s.psi) == pytest.approx(2 * math.pi, abs=1e-9)  # JSBSim wrapped
    assert (s.psi - s0.psi) / s.t == pytest.approx(tr.turn_rate, rel=1e-4)
    assert (s.chi - chi0) / s.t == pytest.approx(tr.turn_rate, rel=2e-2)


def test_left_and_right_turns_mirror_for_the_undamaged_aircraft(aero):
    ac = aircraft(aero)
    # flying east on the equator the Earth's rotation is normal to the plane of symmetry
    # and mirrors with it; flying north it lies in that plane and tilts the mirror (1e-5)
    for heading, tol in ((0.5 * math.pi, 1e-9), (0.0, 1e-4)):
        r = ac.trim(SPEED, ALTITUDE, heading=heading, bank=BANK)
        lft = ac.trim(SPEED, ALTITUDE, heading=heading, bank=-BANK)
        assert (lft.alpha, lft.throttle) == pytest.approx((r.alpha, r.throttle), abs=tol)
        assert lft.deflections["elevator"] == pytest.approx(r.deflections["elevator"], abs=tol)
        for k in ("aileron", "rudder"):
            assert lft.deflections[k] == pytest.approx(-r.deflections[k], abs=tol)
        assert lft.beta == pytest.approx(-r.beta, abs=tol)
        np.testing.assert_allclose(lft.rates, np.array(r.rates) * (-1, 1, -1), atol=tol)
        assert lft.turn_rate < 0 < r.turn_rate


def test_turn_rate_centres_the_ball_on_a_non_rotating_earth(aero, tmp_path, monkeypatch):
    # without the Earth's rotation (a JSBSim planet file) the turn rate's formula leaves no
    # lateral specific force: the only JSBSim terms it does not model are the rotation's
    planet = tmp_path / "still-earth.xml"
    planet.write_text(
        '<planet name="Earth, not rotating">'
        '<semimajor_axis unit="FT">20925646.32546</semimajor_axis>'
        '<semiminor_axis unit="FT">20855486.5951</semiminor_axis>'
        '<rotation_rate unit="RAD/SEC">0.0</rotation_rate>'
        '<GM unit="FT3/SEC2">14.0764417572E15</GM><J2>1.08262982E-03</J2></planet>'
    )
    monkeypatch.setattr(jsbsim_host, "EARTH_RATE", 0.0)  # apparent_gravity's home
    ac = aircraft(aero)
    assert ac.host.fdm.load_planet(str(planet), False)
    tr = ac.trim(SPEED, ALTITUDE, bank=BANK)
    assert tr.gravity == pytest.approx(9.8050, abs=2e-4)
    assert abs(ac.host.read().specific_force[1]) < 1e-8
    assert abs(tr.beta) < math.radians(0.05)  # the side force of rudder and rates only


def test_damaged_turns_are_not_mirror_images(aero, transport_system):
    removed = tip_damage(transport_system)
    np.testing.assert_array_equal(removed, np.arange(185, 200))  # the paper's ids 186-200
    ac = aircraft(aero)
    ac.set_damage(removed, onset=10.0)
    r = ac.trim(SPEED, ALTITUDE, damaged=True, bank=BANK)
    lft = ac.trim(SPEED, ALTITUDE, damaged=True, bank=-BANK)
    assert r.damaged and max(r.residual, lft.residual) < 1e-6
    # both hold the aileron against the lost right tip's lift; the turns differ
    assert r.deflections["aileron"] > 0.05 and lft.deflections["aileron"] > 0.05
    assert abs(r.deflections["aileron"] + lft.deflections["aileron"]) > 0.1
    assert abs(r.deflections["rudder"] + lft.deflections["rudder"]) > 0.005
    assert abs(r.beta + lft.beta) > 1e-3 and abs(r.alpha - lft.alpha) > 1e-5
    assert ac.onset == 10.0  # the damage schedule is restored


# -- fixed throttle, free flight path --------------------------------------------------------
def test_full_throttle_climb_balances_energy(aero):
    ac = aircraft(aero)
    level = ac.trim(SPEED, ALTITUDE)
    tr = ac.trim(SPEED, ALTITUDE, throttle=1.0)
    assert tr.residual < 1e-6 and tr.throttle == 1.0 and tr.gamma > math.radians(5.0)
    s, ld = ac.host.read(), ac.last_loads
    assert s.gamma == pytest.approx(tr.gamma, abs=1e-12)
    weight = s.mass * tr.gravity
    assert (s.thrust - ld.drag) / weight == pytest.approx(math.sin(tr.gamma), abs=1e-3)
    # exact with the thrust's component along the path (it acts along the body x axis)
    along = s.thrust * math.cos(s.alpha) * math.cos(s.beta)
    assert (along - ld.drag) / weight == pytest.approx(math.sin(tr.gamma), abs=1e-9)
    # at the level trim's throttle the free flight path comes out level
    same = ac.trim(SPEED, ALTITUDE, throttle=level.throttle)
    assert abs(same.gamma) < 1e-6 and same.alpha == pytest.approx(level.alpha, abs=1e-6)


def test_trim_requests_that_are_errors(aero):
    ac = aircraft(aero)
    with pytest.raises(InputError, match="not both"):
        ac.trim(SPEED, ALTITUDE, bank=BANK, beta=0.01)
    with pytest.raises(InputError, match="bank 85 deg"):
        ac.trim(SPEED, ALTITUDE, bank=math.radians(85.0))
    with pytest.raises(InputError, match="throttle 1.5 outside"):
        ac.trim(SPEED, ALTITUDE, throttle=1.5)
    with pytest.raises(TrimError, match="a 60 deg left turn needs alpha"):
        ac.trim(90.0, ALTITUDE, bank=math.radians(-60.0))


# -- hold flights ----------------------------------------------------------------------------
def test_hold_of_the_level_trim_stays_controlled(aero):
    ac = aircraft(aero)
    tr = ac.trim(SPEED, ALTITUDE)
    h = ac.hold(tr, 20.0)
    assert h.status == "controlled" and h.controlled and h.ended is None
    assert len(h.series) == 2401 and h.duration == pytest.approx(20.0)
    assert {"t", "speed", "altitude", "alpha", "beta", "phi", "theta", "p", "q", "r",
            "elevator", "aileron", "rudder", "elevator_cmd"} <= set(h.series)  # fmt: skip
    assert h.saturation == {"elevator": 0.0, "aileron": 0.0, "rudder": 0.0}
    assert h.max_dalpha < math.radians(0.01) and h.max_dphi < 1e-6
    assert h.max_dspeed < 0.1 and h.max_daltitude < 2.0
    # bumpless: the first commands are the trim deflections
    first = h.series.iloc[0]
    for k, v in tr.deflections.items():
        assert first[f"{k}_cmd"] == pytest.approx(v, abs=1e-9)


def test_hold_of_a_turn_is_bumpless_after_another_flight(aero):
    # the turn's rates preset the inner loop's integrators, and start_from re-seeds
    # JSBSim's integrator history with the turn's accelerations (not the level flight's)
    ac = aircraft(aero)
    level = ac.trim(SPEED, ALTITUDE)
    turn = ac.trim(SPEED, ALTITUDE, bank=BANK)
    ac.hold(level, 2.0)
    h = ac.hold(turn, 10.0)
    assert h.status == "controlled" and h.max_dphi < math.radians(0.01)
    assert abs(h.series.alpha.iloc[1] - turn.alpha) < 1e-8
    first = h.series.iloc[0]
    for k, v in turn.deflections.items():
        assert first[f"{k}_cmd"] == pytest.approx(v, abs=1e-7)


def test_hold_of_a_turn_beyond_the_aileron_travel_saturates(aero, transport_system):
    # five tip strips lost (ids 176-200): a 45 deg right turn at 250 kt needs more aileron
    # than the 0.35 rad the actuator gives; the trim reports it, the hold saturates
    ac = aircraft(aero)
    ac.set_damage(tip_damage(transport_system, strips=5), onset=0.0)
    tr = ac.trim(SPEED, ALTITUDE, damaged=True, bank=math.radians(45.0))
    assert set(tr.beyond_travel()) == {"aileron"}
    assert set(tr.beyond_travel(ac.surface_limits)) == {"aileron"}
    h = ac.hold(tr, 10.0)
    assert h.status == "saturated" and not h.controlled
    assert h.saturation["aileron"] > 0.9 and h.time_on_stop["aileron"] > 1.0
    assert h.max_dphi > math.radians(5.0)  # the roll it cannot stop
    # the thresholds are fields: without the stop-time criterion it is the bank that fails
    assert replace(h, stop_time_limit=math.inf).status == "departed"
