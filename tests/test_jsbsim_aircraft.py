"""Flying JSBSim's own models (docs/aircraft.md): the deck's controls bound to a model's
FCS, its engines, the inner loop scaled by the trim model's modes, and real short flights
of the built-in pairs c172-tip (JSBSim's c172p on a deck written here) and jsb737-tip
(JSBSim's 737 on the transport lattice)."""

import math
from pathlib import Path

import numpy as np
import pytest

from testbed.common.errors import InputError
from testbed.flight.fcs import ControlBinding, bind_controls, check_map, default_command
from testbed.flight.inner_loop import REFERENCE_MODES, LoopGains, scaled_gains
from testbed.flight.jsbsim_host import HostError, JSBSimHost, ModelRef

C172 = (ControlBinding("elevator", "fcs/elevator-pos-rad"),
        ControlBinding("aileron", "fcs/right-aileron-pos-rad"),
        ControlBinding("rudder", "fcs/rudder-pos-rad"))  # fmt: skip
DEG = math.pi / 180.0


def test_default_command_follows_jsbsim_naming():
    assert default_command("fcs/left-aileron-pos-rad") == "fcs/aileron-cmd-norm"
    assert default_command("fcs/elevator-pos-deg") == "fcs/elevator-cmd-norm"
    with pytest.raises(InputError, match="command ="):
        default_command("fcs/elevator")


def test_c172p_fcs_is_calibrated_from_its_aerosurface_scales():
    """The c172p's elevator scale (−28..23 deg × 0.01745), its right aileron (−1 × the
    left: 15 deg down at −1, 20 up at +1) and rudder (±16 deg): the calibrated maps are
    the model's own to 1e-12; a commanded deflection reads back exactly; the inner loop's
    travel is each surface's smaller side."""
    h = ModelRef("c172p", controls=C172).open(dt=0.01)
    m = {k: v[2] for k, v in h._commands.items()}
    assert m["elevator"].down == pytest.approx(28 * 0.01745, abs=1e-12)
    assert m["elevator"].up == pytest.approx(23 * 0.01745, abs=1e-12)
    assert m["aileron"].travel == pytest.approx((-15 * 0.01745, 20 * 0.01745), abs=1e-12)
    assert h.surface_limits() == pytest.approx(
        {"elevator": 23 * 0.01745, "aileron": 15 * 0.01745, "rudder": 16 * 0.01745}, abs=1e-12
    )
    want = {"elevator": -0.1, "aileron": 0.05, "rudder": -0.02}
    h.set_controls(want)
    h.settle_actuators(0.1)
    assert h.surfaces() == pytest.approx(want, abs=1e-12)
    h.set_controls({"elevator": 1.0})  # beyond the travel: the model's stop
    h.settle_actuators(0.1)
    assert h.surfaces()["elevator"] == pytest.approx(23 * 0.01745, abs=1e-12)


def test_engines_of_the_model():
    """Every engine is throttled and summed: the c172p's one piston engine runs once
    started (magnetos, mixture), the 737's two CFM56s; the transport as before."""
    h = ModelRef("c172p", controls=C172).open()
    h.set_initial(50.0, 1500.0)
    h.set_throttle(0.8)
    h.run_ic()
    h.start_engines()
    assert h._pistons == [0] and h.thrust() > 1000.0
    assert h.fdm["propulsion/engine[0]/set-running"] == 1.0
    j = ModelRef("737", controls=C172).open()
    assert len(j._thrust) == 2 and j._pistons == []
    assert len(JSBSimHost()._thrust) == 2


def test_bad_bindings_name_the_control_and_the_property():
    deck = ("aileron", "elevator", "rudder", "flap")
    base = {"elevator": "fcs/elevator-pos-rad", "aileron": "fcs/right-aileron-pos-rad",
            "rudder": "fcs/rudder-pos-rad"}  # fmt: skip
    with pytest.raises(InputError, match="'flap' of the deck d.avl has no mapping"):
        bind_controls(base, deck, "d.avl")
    with pytest.raises(InputError, match="'slat': the deck d.avl has no such control"):
        bind_controls({**base, "flap": {"held_deg": 0}, "slat": "fcs/x"}, deck, "d.avl")
    with pytest.raises(InputError, match="holds \\['rudder'\\]"):
        bind_controls({**base, "flap": {"held_deg": 0}, "rudder": {"held_deg": 0}}, deck, "d")
    with pytest.raises(InputError, match="unit 'grad'"):
        bind_controls({**base, "flap": {"property": "fcs/flap-pos-deg", "unit": "grad"}},
                      deck, "d")  # fmt: skip
    out = bind_controls({**base, "flap": {"property": "fcs/flap-pos-deg", "unit": "deg",
                                          "gain": 0.5}}, deck, "d")  # fmt: skip
    assert [b.control for b in out] == list(deck) and out[3].scale == pytest.approx(0.5 * DEG)
    # a normalised position says nothing of its angle: refused without a gain, as a string
    # or a table, and taken with one (the deflection at 1)
    for flap in ("fcs/flap-pos-norm", {"property": "fcs/flap-pos-norm", "unit": "deg"}):
        with pytest.raises(InputError, match="'flap'.*normalised position.*fcs/flap-pos-deg"):
            bind_controls({**base, "flap": flap}, deck, "d")
    out = bind_controls({**base, "flap": {"property": "fcs/flap-pos-norm", "unit": "deg",
                                          "gain": 30}}, deck, "d")  # fmt: skip
    assert out[3].scale == pytest.approx(30 * DEG)
    bad = (*C172[:2], ControlBinding("rudder", "fcs/rudder-position-rad"))
    with pytest.raises(HostError, match="'rudder'.*no property 'fcs/rudder-position-rad'"):
        ModelRef("c172p", controls=bad).open()
    still = (*C172[:2], ControlBinding("rudder", "fcs/rudder-pos-rad",
                                       command="fcs/speedbrake-cmd-norm"))  # fmt: skip
    with pytest.raises(HostError, match="does not move the position"):
        ModelRef("c172p", controls=still).open()


def test_check_map_refuses_a_nonlinear_command():
    b = ControlBinding("elevator", "fcs/elevator-pos-rad")
    assert check_map(b, [-0.4, -0.2, 0.0, 0.1, 0.2]).up == pytest.approx(0.2)
    with pytest.raises(InputError, match="not linear"):
        check_map(b, [-0.4, -0.3, 0.0, 0.1, 0.2])


def test_a_command_clipped_inside_its_range_is_calibrated_to_its_clip():
    """A command the model clips at ±0.35 before the surface's scale (JSBSim's fokker100
    rudder: ±7.02° at ±0.35 of a ±20° scale): linear to the clip, flat beyond — the map's
    ends are the clip, its travel the clipped positions, and a deflection inside it is
    commanded on the slope; a map of another shape (a curve) or one not clipped (a line:
    check_map's) gives None."""
    from testbed.flight.fcs import CLIP_COMMANDS, clipped_map

    b = ControlBinding("rudder", "fcs/rudder-pos-rad")
    slope = math.radians(20.0)

    def pos(c):
        return slope * max(-0.35, min(0.35, c))

    m = clipped_map(b, [pos(c) for c in CLIP_COMMANDS])
    assert (m.low, m.high) == (pytest.approx(0.35), pytest.approx(0.35))
    assert m.travel == (pytest.approx(-0.35 * slope), pytest.approx(0.35 * slope))
    assert m.command(0.1 * slope) == pytest.approx(0.1)
    assert m.command(0.9 * slope) == pytest.approx(0.35)  # beyond the travel: the clip
    assert clipped_map(b, [slope * c * abs(c) for c in CLIP_COMMANDS]) is None  # a curve
    assert clipped_map(b, [slope * c for c in CLIP_COMMANDS]) is None  # not clipped
    with pytest.raises(InputError, match="not linear"):
        check_map(b, [pos(c) for c in (-1.0, -0.5, 0.0, 0.5, 1.0)])


def test_an_unstable_mode_is_named():
    """unstable_modes: none on the transport's reference modes; the fokker100's first deck's
    Dutch roll (+0.12 ± 0.25j 1/s: 0.277 rad/s, damping ratio −0.43, from which ω_β was
    scaled to 0.29 rad/s and the pair lost control) is named with its figures."""
    from dataclasses import replace

    from testbed.flight.inner_loop import REFERENCE_MODES, unstable_modes

    assert unstable_modes(REFERENCE_MODES) == []
    w = math.hypot(0.12, 0.25)
    bad = replace(REFERENCE_MODES, dutch_roll=w, dutch_roll_damping=-0.12 / w)
    assert unstable_modes(bad) == ["Dutch roll (0.277 rad/s, damping ratio -0.43)"]


def test_modes_of_the_transport_are_the_reference(transport_system):
    """The transport's modes at 250 kt, 3000 m, measured by the trim model's linearisation,
    are REFERENCE_MODES (rounded to 1e-4); scaled on them, the gains are the transport's
    own (ratio 1 within the rounding)."""
    from testbed.flight.airframe import AirframeAero
    from testbed.flight.sixdof import SixDofAircraft

    ac = SixDofAircraft(JSBSimHost(), AirframeAero(transport_system))
    tr = ac.trim(250 * 0.514444, 3000.0)
    m = ac.modes(tr)
    for k in ("short_period", "short_period_damping", "roll", "dutch_roll",
              "dutch_roll_damping"):  # fmt: skip
        assert getattr(m, k) == pytest.approx(getattr(REFERENCE_MODES, k), abs=2e-4), k
    g = scaled_gains(m, ac.surface_limits)
    base = LoopGains()
    assert g.omega_alpha == pytest.approx(base.omega_alpha, rel=1e-4)
    assert g.ki_phi == pytest.approx(base.ki_phi, rel=5e-4)
    assert ac.loop_gains(tr) == LoopGains()  # the reference aircraft keeps its gains


def _short(name: str, duration: float = 16.0):
    from testbed.experiment.simulate import simulate

    return simulate(name, duration=duration, plots=False)


@pytest.mark.parametrize(
    ("name", "theta", "phi_max", "t_conv"),
    [("c172-tip", 10.0, 0.5, 0.06), ("jsb737-tip", 15.0, 2.0, 0.44)],
)
def test_a_jsbsim_model_flies_the_tip_loss(name, theta, phi_max, t_conv):
    """16 s of the built-in pairs (damage at 10 s): completed; the inner loop, with gains
    scaled from the trim model's modes (the 737's ω_φ raised to track its φ command),
    holds φ within a bound near the measured error from the onset + 5 s (0.18° c172p,
    0.83° 737 in 16 s; 0.31°, 1.61° in the 40 s runs); F3 within ±1 panel of the true
    size for good after the measured time from the onset (0.06 s with c172-tip's bank
    detector, 0.38 s before it; 0.44 s), finally within a panel."""
    res = _short(name)
    s = res.summary
    assert s["status"] == "completed", s.get("reason")
    assert s["tracking"]["max_abs_phi_error_deg_from_onset_plus_5s"] < phi_max
    f3 = s["filters"]["F3"]
    assert f3["theta_true"] == theta
    assert f3["t_converge_s"] is not None and f3["t_converge_s"] < 3 * t_conv
    assert abs(f3["theta_final"] - theta) < 1.0


def test_export_of_a_jsbsim_model_reads_its_own_properties(tmp_path):
    """export-jsbsim on c172-tip: the tables read the c172p's own surface positions
    (fcs/right-aileron-pos-rad …), its FCS untouched; JSBSim flying the file computes the
    lattice model's body forces to 1e-3 of the largest (measured 4.3e-4) at a state with
    sideslip, rates and deflections."""
    from testbed.common.units import LBF
    from testbed.experiment.export import export_scenario
    from testbed.experiment.performance import scenario_configuration, scenario_damage
    from testbed.experiment.scenario import load_scenario
    from testbed.flight.airframe import AirframeAero, AirState

    scn = load_scenario("c172-tip")
    ex = export_scenario(scn, tmp_path)
    text = ex.xml.read_text()
    assert "fcs/right-aileron-pos-rad" in text and "fcs/aileron-cmd-rad" not in text
    spec = scn.sixdof
    system, removed = scenario_configuration(scn, scenario_damage(scn, None), "truth")
    aero = AirframeAero(system, scn.profile, method="full", held=spec.held)
    keep = np.ones(system.n, bool)
    keep[removed] = False
    h = JSBSimHost(ex.name, aircraft_root=ex.root, external_loads=False, controls=spec.controls)
    h.set_initial(scn.speed, scn.altitude, alpha=3 * DEG, beta=2 * DEG, rates=(0.05, 0.02, -0.03))
    h.run_ic()
    h.set_controls({"elevator": -0.03, "aileron": 0.05, "rudder": 0.02})
    h.settle_actuators(0.5)
    h.evaluate_frozen(None)
    s = h.read()
    ld = aero.loads(keep, AirState.from_host(s))
    f = h.fdm
    got = np.array([f[f"forces/fb{k}-aero-lbs"] for k in "xyz"]) * LBF
    assert np.abs(got - ld.force).max() < 1e-3 * np.abs(ld.force).max()


def test_acceptance_pair_set_up_by_the_guide(tmp_path):
    """The acceptance pair (tests/data/pa28-tip.toml: JSBSim's pa28 on tests/data/pa28.avl,
    written following docs/aircraft.md, not tuned): trims, flies 40 s with a 2-strip tip
    loss at 10 s, completed; φ within 2° from the onset + 5 s (measured 0.65°); F3 within
    ±1 panel for good within 3 s of the onset (measured 0.20 s); the envelope and the
    export work on it."""
    from conftest import DATA

    import testbed as tb
    from testbed.experiment.export import export_scenario
    from testbed.experiment.scenario import load_scenario
    from testbed.experiment.simulate import simulate

    path = DATA / "pa28-tip.toml"
    s = simulate(path, plots=False).summary
    assert s["status"] == "completed" and s["t_end_s"] == pytest.approx(40.0)
    assert s["trim"]["throttle"] < 1.0
    phi = s["tracking"]["max_abs_phi_error_deg_from_onset_plus_5s"]
    assert phi <= 2.0 and phi < 1.3
    f3 = s["filters"]["F3"]
    assert f3["t_converge_s"] is not None and f3["t_converge_s"] <= 3.0
    assert f3["t_converge_s"] < 0.6 and abs(f3["theta_final"] - 10.0) < 1.0
    study = tb.flight_envelope(path)
    assert 25.0 < study.undamaged.points.v_min < study.damaged.points.v_min < 40.0
    ex = export_scenario(load_scenario(path), tmp_path)
    assert ex.xml.is_file() and "flap" not in ex.tables.control


def test_export_carries_the_moments_to_aerorp(tmp_path):
    """A deck placed with its reference point 0.2 m aft and 0.1 m above the model's AERORP
    (c172-tip moved): JSBSim flying the export computes the lattice model's moments about
    the CG to 1e-8 of the largest (measured 1.1e-9: the file's 9 digits) at a state on
    the tables' grid (α = 3°, no
    sideslip, rates or deflections) — the moments were carried from the reference point
    to AERORP — and within 1e-2 elsewhere (measured 3.5e-3 with β = 2°, rates and
    deflections: the table form's own error, the same as the unmoved deck's)."""
    from testbed.common.resources import scenario_dir
    from testbed.common.units import FT, IN, LBF
    from testbed.experiment.export import export_scenario
    from testbed.experiment.performance import scenario_configuration, scenario_damage
    from testbed.experiment.scenario import read_scenario
    from testbed.flight.airframe import AirframeAero, AirState

    text = (scenario_dir() / "c172-tip.toml").read_text()
    path = tmp_path / "moved.toml"
    path.write_text(text.replace("[0.72009, 0.0, 1.50876]", "[0.92009, 0.0, 1.60876]"))
    scn = read_scenario(path)
    ex = export_scenario(scn, tmp_path / "out", damage=None)
    system, removed = scenario_configuration(scn, scenario_damage(scn, None), "truth")
    assert np.allclose(system.ref_point, [43.2 * IN + 0.2, 0.0, 59.4 * IN + 0.1])
    aero = AirframeAero(system, scn.profile, method="full")
    keep = np.ones(system.n, bool)
    keep[removed] = False
    h = JSBSimHost(ex.name, aircraft_root=ex.root, external_loads=False,
                   controls=scn.sixdof.controls)  # fmt: skip
    for beta, rates, defl, tol in (
        (0.0, (0.0, 0.0, 0.0), {"elevator": 0.0, "aileron": 0.0, "rudder": 0.0}, 1e-8),
        (2 * DEG, (0.05, 0.02, -0.03), {"elevator": -0.03, "aileron": 0.05, "rudder": 0.02},
         1e-2),
    ):  # fmt: skip
        h.set_initial(scn.speed, scn.altitude, alpha=3 * DEG, beta=beta, rates=rates)
        h.run_ic()
        h.set_controls(defl)
        h.settle_actuators(0.5)
        h.evaluate_frozen(None)
        s = h.read()
        ld = aero.loads(keep, AirState.from_host(s))
        mp = h.mass_properties()
        d = system.ref_point - np.array([mp["cg_x_m"], mp["cg_y_m"], mp["cg_z_m"]])
        want = ld.moment + np.cross([-d[0], d[1], -d[2]], ld.force)  # about the CG, body
        f = h.fdm
        got = np.array([f[f"moments/{k}-aero-lbsft"] for k in "lmn"]) * LBF * FT
        assert np.abs(got - want).max() < tol * np.abs(want).max(), (beta, got, want)


def test_mass_and_thrust_come_from_the_model(tmp_path):
    """A six-DOF scenario without [aircraft] mass_kg and thrust_max_N takes the model's:
    the c172p's mass (852.75 kg: 1500 lb empty, the 180 lb pilot, 200 lb of fuel) and its
    full-throttle thrust at the initial condition (1988 N measured earlier at 100 kt,
    1500 m); given, they are kept; a point-mass scenario still needs them."""
    from testbed.common.resources import scenario_dir
    from testbed.common.units import LB
    from testbed.experiment.scenario import load_scenario, read_scenario

    scn = load_scenario("c172-tip")
    assert scn.mass == pytest.approx((1500 + 180 + 200) * LB, rel=1e-7)  # 1.4e-8: slugs
    assert scn.thrust_max == pytest.approx(1988.0, rel=1e-3)
    text = (scenario_dir() / "c172-tip.toml").read_text()
    path = tmp_path / "s.toml"
    path.write_text(text.replace('length_unit = "in"', 'length_unit = "in"\nmass_kg = 852.0'))
    assert read_scenario(path).mass == 852.0
    pm = (scenario_dir() / "flyable-tip.toml").read_text()
    path.write_text("\n".join(line for line in pm.splitlines() if "mass_kg" not in line))
    with pytest.raises(InputError, match="mass_kg"):
        read_scenario(path)


def test_constant_speed_propellers_are_settled_by_marching():
    """JSBSim's own steady state (0.5 s steps) leaves the c310's constant-speed propellers
    anywhere in their governor's oscillation (5956 N at full throttle, 150 kt, 2000 m);
    marched at the host's step they settle at 2991 N (measured) and stay there (2 s more
    at the initial condition move the thrust by less than 1 N), the thrust rising with the
    throttle. The c172p's fixed-pitch propeller is left to JSBSim's steady state."""
    from testbed.common.units import KNOT

    c310 = (ControlBinding("elevator", "fcs/elevator-pos-rad"),
            ControlBinding("aileron", "fcs/right-aileron-pos-rad"),
            ControlBinding("rudder", "fcs/rudder-pos-rad"))  # fmt: skip
    h = ModelRef("c310", controls=c310).open(dt=0.01)
    assert h.governed_engines == (0, 1)
    h.set_initial(150 * KNOT, 2000.0, 0.0)
    thrust = []
    for eta in (0.4, 0.7, 1.0):
        h.set_throttle(eta)
        h.run_ic()
        h.start_engines()
        thrust.append(h.thrust())
    assert thrust == sorted(thrust)
    assert thrust[-1] == pytest.approx(2991.1, rel=2e-3)
    for _ in range(200):
        h.fdm.run()
        h.fdm.run_ic()
    assert abs(h.thrust() - thrust[-1]) < 1.0
    assert ModelRef("c172p", controls=C172).open().governed_engines == ()


def test_a_governed_engine_stopped_by_the_steady_state_starts_and_follows_the_throttle():
    """JSBSim's p51d, as the jsbsim package ships it: JSBSim's 0.5 s steady state stalls its
    Merlin (0 rpm, the blades on the 65° stop; propulsion/set-running again did the same),
    and its FCS sets the throttle position itself, a manifold-pressure hold on FlightGear's
    copy of the manifold pressure (/engines/engine/mp-inhg, 0 in JSBSim alone: the throttle
    went full whatever the pilot throttle). Started by its own InitRunning, marched with
    its FCS, the copy set as FlightGear sets it, it runs at the governor's 1800 rpm, holds
    the pilot throttle's manifold pressure, and its thrust rises with the throttle (3.01,
    6.57, 9.82 kN at 100 m/s, 2000 m, measured)."""
    p51d = (ControlBinding("elevator", "fcs/elevator-pos-rad"),
            ControlBinding("aileron", "fcs/right-aileron-pos-rad"),
            ControlBinding("rudder", "fcs/rudder-pos-rad"))  # fmt: skip
    h = ModelRef("p51d", controls=p51d).open(dt=1.0 / 120.0)
    assert h.governed_engines == (0,)
    h.set_initial(100.0, 2000.0, 0.0)
    f, thrust = h.fdm, []
    for eta in (0.2, 0.5, 0.8):
        h.set_throttle(eta)
        h.run_ic()
        h.start_engines()
        assert f["propulsion/engine/set-running"] == 1.0
        assert f["propulsion/engine/engine-rpm"] == pytest.approx(1800.0, abs=2.0)
        # the last pass's input: the pass before's manifold pressure
        assert f["/engines/engine/mp-inhg"] == pytest.approx(f["propulsion/engine/map-inhg"])
        if eta < 0.8:  # at 0.8 the throttle is open (0.99) short of the target
            assert f["propulsion/engine/map-inhg"] == pytest.approx(
                f["systems/engine/target-mp-inhg"], abs=0.01
            )
        thrust.append(h.thrust())
    assert 0.0 < thrust[0] < thrust[1] < thrust[2]
    assert thrust[1] == pytest.approx(6574.0, rel=2e-3)
    assert h._fcs_throttle and not ModelRef("c310", controls=p51d).open()._fcs_throttle


def test_a_variants_later_errors_name_the_models_own_file():
    """A host on a model's callback-driven variant (written to the cache) names the model's
    own file in its errors, those raised after it is made too (before: only the
    construction's; the stock fokker50's "the engines' thrust did not settle" named
    ~/.cache/testbed/jsbsim/fokker50-…/aircraft/fokker50/fokker50.xml)."""
    from testbed.flight.jsbsim_model import find_model

    h = ModelRef("c172p", controls=C172).open()
    own = find_model("c172p").xml
    assert h.source == own and h.path != own
    with pytest.raises(HostError) as err:
        h.step(None)
    assert err.value.reason.startswith(f"{own}: flies on external loads"), err.value.reason


def test_a_governor_limit_cycle_is_named_and_a_thrust_table_takes_its_mean():
    """JSBSim's pc7 (a PT6A turboprop on a constant-speed propeller) at 250 m/s, 3000 m and
    throttle 0.05 has no steady thrust: its governor stays in a limit cycle (-637 to 750 N
    over the last second, measured), so start_engines fails naming the condition. A thrust
    table (the trim's environment: 15..300 m/s, every throttle, whatever the scenario's
    speeds) takes the mean of that last second there, with one warning, instead of
    failing the run; the points that settle are start_engines' thrust."""
    from testbed.common.errors import InputWarning
    from testbed.flight.jsbsim_host import EnginesNotSettled
    from testbed.flight.trim_model import environment_from_host

    h = ModelRef("pc7", controls=C172).open(dt=0.01)
    assert h.governed_engines == (0,) and h._turboprops == [0]
    h.set_initial(250.0, 3000.0, 0.0)
    h.set_throttle(0.05)
    h.run_ic()
    with pytest.raises(EnginesNotSettled, match=r"pc7.xml: .* \(250.0 m/s TAS, 3000 m, throttle "
                       r"0.05; .* the governor in a limit cycle\)"):  # fmt: skip
        h.start_engines()
    h.set_initial(80.0, 3000.0, 0.0)
    h.set_throttle(1.0)
    h.run_ic()
    h.start_engines()
    settled = h.thrust()
    with pytest.warns(InputWarning, match=r"'pc7': the engines' thrust has no steady state at 1 "
                      r"of the thrust table's 4 points at 3000 m \(250 to 250 m/s TAS, throttle "
                      r"0.05 to 0.05\)"):  # fmt: skip
        env = environment_from_host(h, np.zeros(3), 3000.0, speeds=np.array([80.0, 250.0]),
                                    throttles=np.array([0.05, 1.0]))  # fmt: skip
    table = env.thrust.thrust
    assert np.isfinite(table).all()
    assert table[0, 1] == pytest.approx(settled, rel=1e-4)
    assert -700.0 < table[1, 0] < 800.0  # within the cycle's range
    assert table[1, 0] < table[1, 1]  # and below full throttle's


def test_turboprops_keep_their_spool_through_zero_time_passes():
    """JSBSim's FGTurboProp restarts from idle N1 at the first pass with time moving after
    any pass at dt = 0 (run_ic, the lag fix's frozen pass): the DHC6's PT6A-27s, started at
    throttle 0.8 (N1 92 %), were held at idle by the lag fix (N1 60.3 %, thrust 956 N after
    1 s for 4336 N). Held out of those passes they keep their N1 exactly; the thrust moves
    only with the airspeed (3.3 % in 1 s of flight on zero aerodynamic loads, measured)."""
    from testbed.common.units import KNOT

    h = ModelRef("DHC6", controls=C172).open(dt=0.01)
    assert h._turboprops == [0, 1]
    assert h.governed_engines == (0, 1)  # its Propeller.xml in aircraft/DHC6/Engines/
    h.set_initial(150 * KNOT, 3000.0, 0.0)

    def no_loads(state):  # noqa: ANN001, ANN202 (the host's state)
        return np.zeros(3), np.zeros(3)

    h.start(0.8, (0.0, 0.0, 0.0), no_loads)
    n1, thrust = h.fdm["propulsion/engine[0]/n1"], h.thrust()
    assert n1 == pytest.approx(92.0, abs=1e-9)
    for _ in range(100):
        h.step(no_loads)
    assert h.fdm["propulsion/engine[0]/n1"] == pytest.approx(n1, abs=1e-9)
    assert h.thrust() == pytest.approx(thrust, rel=0.05)
    assert h.fdm["simulation/models/FGPropulsion/enabled"] == 1.0
    assert ModelRef("c172p", controls=C172).open()._turboprops == []


def test_export_copies_the_models_systems_and_autopilot(tmp_path):
    """JSBSim's c310 (here on the c172 deck: the export does not check the pair) has an
    autopilot file whose ap/*_cmd outputs its flight control's summers read: the export
    copies the model's <system> and <autopilot> elements with their files (GNCUtilities
    into systems/, c310ap.xml beside the aircraft), and JSBSim loads and flies the export
    (without them: "The property ap/elevator_cmd does not exist" at run_ic)."""
    from testbed.common.resources import scenario_dir
    from testbed.common.units import KNOT
    from testbed.experiment.export import export_scenario
    from testbed.experiment.scenario import read_scenario

    text = (scenario_dir() / "c172-tip.toml").read_text()
    path = tmp_path / "c310.toml"
    path.write_text(text.replace('aircraft = "c172p"', 'aircraft = "c310"'))
    scn = read_scenario(path)
    ex = export_scenario(scn, tmp_path / "out", damage=None)
    assert (ex.root / "systems" / "GNCUtilities.xml").is_file()
    assert (ex.xml.parent / "c310ap.xml").is_file()
    h = JSBSimHost(ex.name, aircraft_root=ex.root, external_loads=False,
                   controls=scn.sixdof.controls)  # fmt: skip
    h.set_initial(150 * KNOT, 2000.0, alpha=1 * DEG)
    h.run_ic()
    for _ in range(50):
        h.fdm.run()
    assert h.fdm["ap/elevator_cmd"] == 0.0  # the autopilot there, and off


def test_export_copies_the_engine_files_from_the_models_engines_folder(tmp_path):
    """JSBSim's DHC6 keeps its engine and propeller files in aircraft/DHC6/Engines (its
    Propeller.xml is in no engine folder): the export copies them from where JSBSim reads
    them to the same place beside the exported aircraft (before: "engine file 'Propeller'
    not in the jsbsim wheel"), and JSBSim loads the export and runs its PT6As (here on the
    c172 deck, the pair confirmed: the export does not check it)."""
    from testbed.common.resources import scenario_dir
    from testbed.common.units import KNOT
    from testbed.experiment.export import export_scenario
    from testbed.experiment.scenario import read_scenario

    text = (scenario_dir() / "c172-tip.toml").read_text()
    path = tmp_path / "dhc6.toml"
    path.write_text(
        text.replace('aircraft = "c172p"', 'aircraft = "DHC6"').replace(
            'length_unit = "in"', 'length_unit = "in"\nmetrics_mismatch = "accept"'
        )
    )
    scn = read_scenario(path)
    ex = export_scenario(scn, tmp_path / "out", damage=None)
    engines = ex.xml.parent / "Engines"
    assert sorted(f.name for f in engines.iterdir()) == ["PT6A-27.xml", "Propeller.xml"]
    assert not (ex.root / "engine" / "Propeller.xml").exists()
    h = JSBSimHost(ex.name, aircraft_root=ex.root, external_loads=False,
                   controls=scn.sixdof.controls)  # fmt: skip
    h.set_initial(150 * KNOT, 3000.0, alpha=1 * DEG)
    h.set_throttle(0.8)
    h.run_ic()
    h.start_engines()
    assert h.fdm["propulsion/engine[0]/n1"] == pytest.approx(92.0, abs=1e-9)


PUSHBACK = {"/sim/model/pushback/position-norm", "/gear/gear/wow", "/sim/model/pushback/kp",
            "/sim/model/pushback/ki", "/sim/model/pushback/kd"}  # fmt: skip


def test_a_host_programs_properties_are_declared_at_zero(capfd):
    """JSBSim's fokker100, as the jsbsim package ships it: its pushback system reads five
    properties only FlightGear sets, and JSBSim's run_ic stops at the first ("The property
    /sim/model/pushback/position-norm does not exist"). The host declares each at 0 (the
    pushback unlinked, no force), a warning names them, JSBSim's own report of them is not
    printed, and the model initialises."""
    from testbed.common.errors import InputWarning
    from testbed.flight.jsbsim_model import jsbsim_package_root

    with pytest.warns(InputWarning, match=r"reads 5 properties .* declared at 0: .*pushback/kp"):
        h = JSBSimHost("fokker100", aircraft_root=jsbsim_package_root(), external_loads=False,
                       controls=())  # fmt: skip
    assert set(h.host_properties) == PUSHBACK
    assert all(h.fdm[name] == 0.0 for name in PUSHBACK)
    h.set_initial(120.0, 3000.0, alpha=2 * DEG)
    h.run_ic()
    assert "does not exist" not in capfd.readouterr().out


def test_a_model_reading_flightgears_throttle_follows_the_throttle():
    """JSBSim's fokker50 computes fcs/throttle-cmd-norm[i] from FlightGear's pilot throttle
    /controls/engines/engine[i]/throttle (times its EEC's multiplier): the host writes the
    throttle there too, as FlightGear does, so the engines' command follows it (declared at
    0 alone, it would stay at 0 whatever the trim asked)."""
    from testbed.common.errors import InputWarning
    from testbed.flight.jsbsim_model import jsbsim_package_root

    with pytest.warns(InputWarning, match="set to the throttle, as FlightGear sets it"):
        h = JSBSimHost("fokker50", aircraft_root=jsbsim_package_root(), external_loads=False,
                       controls=())  # fmt: skip
    h.set_initial(100.0, 3000.0, alpha=2 * DEG)
    h.run_ic()
    for eta in (0.3, 0.7):
        h.set_throttle(eta)
        for _ in range(3):
            h.fdm.run()
        gain = h.fdm["fcs/eec-throttle-multiplier"]
        assert gain > 0.5
        for i in range(2):
            assert h.fdm[f"fcs/throttle-cmd-norm[{i}]"] == pytest.approx(gain * eta, rel=1e-12)


def test_export_declares_the_host_programs_properties(tmp_path):
    """The export of the fokker100 (here on the c172 deck, placed at its AERORP, the pair
    confirmed) declares the five pushback properties in its <aerodynamics>: JSBSim alone
    loads it and runs its initial condition, with nothing left to declare."""
    import jsbsim

    from testbed.common.errors import InputWarning
    from testbed.common.resources import scenario_dir
    from testbed.experiment.export import export_scenario
    from testbed.experiment.scenario import read_scenario

    text = (scenario_dir() / "c172-tip.toml").read_text()
    path = tmp_path / "f100.toml"
    path.write_text(text.replace('aircraft = "c172p"', 'aircraft = "fokker100"').replace(
        "geometry_origin_m = [0.72009, 0.0, 1.50876]",
        'geometry_origin_m = [17.39, 0.0, 0.965]\nmetrics_mismatch = "accept"'))  # fmt: skip
    with pytest.warns(InputWarning, match=r"f100.toml:\d+: .*fokker100.xml: .*declared at 0"):
        scn = read_scenario(path)
    assert set(scn.sixdof.host_properties) == PUSHBACK
    ex = export_scenario(scn, tmp_path / "out", damage=None)
    aero = ex.xml.read_text()
    for name in PUSHBACK:
        assert f'<property value="0">{name}</property>' in aero
    fdm = jsbsim.FGFDMExec(str(ex.root))
    assert fdm.load_model(ex.name)
    assert fdm.run_ic()
    h = JSBSimHost(ex.name, aircraft_root=ex.root, external_loads=False,
                   controls=scn.sixdof.controls)  # fmt: skip
    assert h.host_properties == ()


def test_a_control_only_read_back_is_held_at_the_models_setting(tmp_path):
    """A deck control bound to a property alone (the pa28 deck's flap on the model's
    fcs/flap-pos-deg: no command, not an inner-loop control) is held where the model has it
    at the initial condition (the flap up: 0) — the trim, the filters and the envelope take
    it as a held control; before, the trim failed ("surface deflections ... do not match
    the lattice's controls") — and a short run completes."""
    from conftest import DATA

    from testbed.experiment.scenario import read_scenario
    from testbed.experiment.simulate import simulate

    text = (DATA / "pa28-tip.toml").read_text()
    old = "flap = { held_deg = 0.0 }"
    assert old in text
    path = tmp_path / "pa28-flap.toml"
    path.write_text(
        text.replace(old, 'flap = { property = "fcs/flap-pos-deg", unit = "deg" }').replace(
            'geometry = "pa28.avl"', f'geometry = "{DATA / "pa28.avl"}"'
        )
    )
    scn = read_scenario(path)
    assert scn.sixdof.held == {"flap": 0.0}
    s = simulate(path, duration=1.0, plots=False).summary
    assert s["status"] == "completed" and s["trim"]["deflections_deg"]["flap"] == 0.0


def test_f3_noise_defaults_scale_with_the_aircraft(tmp_path):
    """F3's force and moment defaults (N, N·m) are the transport's scaled to the aircraft
    flown (docs/sixdof-estimation.md, "Scaled to the aircraft"): on the transport's
    scenarios exactly the defaults (F4's reference filter too); on the c172p (1880 lb, the
    deck's span 433 in) forces by k_F = m / 45,941 kg, moments by k_M = k_F b / 28.88 m,
    spectral densities by the squares; a key given is the user's, ``scale_to_aircraft =
    false`` keeps the transport's, and F4's reference filter is scaled alike."""
    from dataclasses import replace

    from testbed.common.resources import scenario_dir
    from testbed.common.units import IN, LB
    from testbed.estimation.factory import DEFAULT_SETTINGS
    from testbed.experiment.scenario import load_scenario, read_scenario

    base = DEFAULT_SETTINGS["F3"]
    for name in ("sixdof-tip", "sixdof-identify"):
        for f in load_scenario(name).filters:
            if f.formulation in ("F3", "F4"):
                assert (f.settings if f.formulation == "F3" else f.settings.reference) == base
    base = replace(base, bank_detect=True)  # c172-tip's F3 has its bank detector on
    k_f = 1880 * LB / 45941.0
    k_m = k_f * 433 * IN / 28.88
    want = replace(base, q_bias_force=1e3 * k_f**2, q_bias_moment=1e5 * k_m**2,
                   sigma0_bias_force=5e3 * k_f, sigma0_bias_moment=5e4 * k_m,
                   sigma_force_model=500 * k_f)  # fmt: skip
    text = (scenario_dir() / "c172-tip.toml").read_text()
    # F3 is the last table (keys added), with its bank detector (docs/aircraft.md)
    assert text.rstrip().endswith('formulation = "F3"\nbank_detect = true')
    scaled = ("q_bias_force", "q_bias_moment", "sigma0_bias_force", "sigma0_bias_moment",
              "sigma_force_model")  # fmt: skip
    path = tmp_path / "s.toml"
    for extra, expected in (
        ("", want),
        ("q_bias_moment = 2.5\n", replace(want, q_bias_moment=2.5)),
        ("scale_to_aircraft = false\n", base),
        ("scale_to_aircraft = false\nsigma_force_model = 9.0\n",
         replace(base, sigma_force_model=9.0)),
    ):  # fmt: skip
        path.write_text(text + extra)
        got = next(f.settings for f in read_scenario(path).filters if f.formulation == "F3")
        for k in scaled:
            assert getattr(got, k) == pytest.approx(getattr(expected, k), rel=1e-7), (extra, k)
        # every other field is the default's
        assert replace(got, **{k: getattr(expected, k) for k in scaled}) == expected
    path.write_text(text + '\n[[filter]]\nformulation = "F4"\n')
    f4 = next(f.settings for f in read_scenario(path).filters if f.formulation == "F4")
    assert f4.reference.sigma0_bias_moment == pytest.approx(5e4 * k_m, rel=1e-7)


@pytest.mark.parametrize(
    ("name", "d_aileron"), [("jsb737-tip", 0.0), ("c172-tip", 0.214), ("b737-tip", 0.0)]
)
def test_fast_trim_model_agrees_with_the_jsbsim_trim(name, d_aileron):
    """The fast trim model (thrust table, rigid body from the model) against JSBSim's own
    trim of the same model and lattice, level at the scenario's condition: α to 1e-3°
    (measured < 1e-4° on all three), the throttle to 5e-3 (0.0006 jet, 0.0012 piston,
    0.0005 the 737 on AVL's b737.avl at Mach 0.78); the aileron differs by what the model
    lacks — the propeller's torque: 0.214° on the c172p, nothing on the 737's jets."""
    from testbed.experiment.scenario import load_scenario
    from testbed.experiment.truth import lattice_and_damage
    from testbed.flight.airframe import AirframeAero
    from testbed.flight.sixdof import SixDofAircraft
    from testbed.flight.trim_model import LEVEL, TrimModel, environment_from_host

    scn = load_scenario(name)
    system, _, _ = lattice_and_damage(scn)
    aero = AirframeAero(system, scn.profile, held=scn.sixdof.held)
    ac = SixDofAircraft(scn.sixdof.model.open(dt=scn.sixdof.dt), aero)
    tr = ac.trim(scn.speed, scn.altitude)
    env = environment_from_host(scn.sixdof.model.open(), system.ref_point, scn.altitude)
    p = TrimModel(aero, np.ones(system.n, bool), env).trim(LEVEL, scn.speed)
    assert abs(math.degrees(p.alpha - tr.alpha)) < 1e-3
    assert abs(p.throttle - tr.throttle) < 5e-3
    da = math.degrees(p.deflections["aileron"] - tr.deflections["aileron"])
    assert da == pytest.approx(d_aileron, abs=0.02)


def test_a_model_reading_too_many_undefined_properties_is_refused(tmp_path, monkeypatch):
    """Past MAX_HOST_PROPERTIES declarations the host stops and says why (here the
    fokker100's five pushback properties against a limit of 3), naming the model's file."""
    from testbed.flight import jsbsim_host
    from testbed.flight.jsbsim_model import jsbsim_package_root

    monkeypatch.setattr(jsbsim_host, "MAX_HOST_PROPERTIES", 3)
    with pytest.raises(HostError, match=r"fokker100.xml: JSBSim's run_ic failed: .* does not "
                       r"exist \(after 3 properties no JSBSim model defines"):  # fmt: skip
        JSBSimHost("fokker100", aircraft_root=jsbsim_package_root(), external_loads=False,
                   controls=())  # fmt: skip


def test_a_trim_the_first_throttle_guess_misses_starts_again(monkeypatch, transport_system):
    """A solve that fails from the first throttle guess (0.5) starts again from the next
    (0.3, …): the trim found is the one a first solve finds (the transport, its first
    solve made to fail); with every start failing, the error reports the first start's
    solution and names the others."""
    import testbed.flight.sixdof as sixdof
    from testbed.flight.airframe import AirframeAero
    from testbed.flight.sixdof import SixDofAircraft, TrimError

    ac = SixDofAircraft(JSBSimHost(), AirframeAero(transport_system))
    first = ac.trim(128.6, 3000.0)
    tried = []

    def failing_once(fun, x0, **kw):  # noqa: ANN001, ANN202
        tried.append(float(x0[1]))
        sol = sixdof_root(fun, x0, **kw)
        if len(tried) == 1:
            sol.success = False
        return sol

    sixdof_root = sixdof.root
    monkeypatch.setattr(sixdof, "root", failing_once)
    again = ac.trim(128.6, 3000.0)
    assert tried == [0.5, 0.3]
    assert again.throttle == pytest.approx(first.throttle, abs=1e-6)
    assert again.alpha == pytest.approx(first.alpha, abs=1e-7)

    def failing(fun, x0, **kw):  # noqa: ANN001, ANN202
        sol = sixdof_root(fun, x0, **kw)
        sol.success = False
        return sol

    monkeypatch.setattr(sixdof, "root", failing)  # every start fails: all are named
    with pytest.raises(TrimError, match=r"did not converge.*\(from the first throttle guess, "
                                        r"0\.5; started again from 0\.3, 0\.7, 0\.15, 0\.9: "
                                        r"none converged\)"):  # fmt: skip
        ac.trim(128.6, 3000.0)


def test_the_stock_p51d_trims():
    """JSBSim's p51d as shipped on tests/data/p51d.avl: its engine tables make the thrust
    fall as the throttle opens at 36..40 inHg (629 hp at 0.5 against 632 at 0.45), where
    the trim's first guess, 0.5, sits; from there the solver left for a throttle of −47
    on the truth's lattice and the run ended no_trim (before), and it may (with OpenBLAS
    on one thread, −1.32 on the filters' lattice). Started again from the next guess it
    trims (measured on the filters' lattice: throttle 0.1674, α 1.845°, δe −2.27°)."""
    from conftest import DATA

    from testbed.experiment.performance import scenario_configuration, scenario_damage
    from testbed.experiment.scenario import load_scenario
    from testbed.flight.airframe import AirframeAero
    from testbed.flight.sixdof import SixDofAircraft

    scn = load_scenario(DATA / "p51d-tip.toml")
    system, _ = scenario_configuration(scn, scenario_damage(scn, None), "filters")
    aero = AirframeAero(system, scn.profile, held=scn.sixdof.held)
    trim = SixDofAircraft(scn.sixdof.model.open(), aero).trim(scn.speed, scn.altitude)
    assert trim.throttle == pytest.approx(0.1674, abs=1e-3)
    assert math.degrees(trim.alpha) == pytest.approx(1.845, abs=5e-3)
    assert math.degrees(trim.deflections["elevator"]) == pytest.approx(-2.27, abs=0.02)


def test_jsbsims_own_messages_name_the_models_folder(capfd):
    """JSBSim's own messages while a model's variant loads (the stock p51d's systems
    redefining its tanks' priorities: "already defined") name the user's model folder,
    not the cached variant's under ~/.cache/testbed/jsbsim (before: the variant's)."""
    import jsbsim

    ModelRef("p51d", controls=C172).open()
    out = capfd.readouterr()
    text = out.out + out.err
    systems = Path(jsbsim.get_default_root_dir()) / "aircraft" / "p51d" / "Systems"
    assert f"In file {systems / 'electrical.xml'}: line" in text
    assert "already defined" in text and ".cache" not in text


def test_a_stopped_turboprop_is_restarted_as_before():
    """A host reused across conditions, as a thrust table reuses one across its nodes: the
    stock fokker50's PW125s stop at 200 kt, throttle 0.5 → 120 m/s, 0.8 and are restarted
    by propulsion/set-running, 13115 N at 2255 rpm (measured, as before the p51d's piston
    restart; InitRunning alone, which a piston gets, left them at 0 N)."""
    import warnings

    from testbed.flight.jsbsim_model import jsbsim_package_root

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its host-program throttles, its thrust
        h = JSBSimHost("fokker50", aircraft_root=jsbsim_package_root(), external_loads=False,
                       controls=())  # fmt: skip
    for v, eta in [(200 * 0.514444, 1.0), (200 * 0.514444, 0.5), (120.0, 0.8)]:
        h.set_initial(v, 3000.0, 0.0)
        h.set_throttle(eta)
        h.run_ic()
        h.start_engines()
    assert h.thrust() == pytest.approx(13115.4, rel=1e-4)
    assert h.fdm["propulsion/engine/engine-rpm"] == pytest.approx(2255.1, abs=0.5)
