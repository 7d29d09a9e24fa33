"""The fast steady-flight model and the envelope (docs/envelope.md): the trim model against
the JSBSim six-DOF trim on the same lattice, steady-state physics (load factor, energy
balance, mirror symmetry), the stall criterion's strip c_l against the lattice's lift, the
limits' consistency, the live envelope of a six-DOF run and the command line."""

import json
import math

import numpy as np
import pytest
from conftest import DATA as AIRCRAFT_DATA

from testbed.common.errors import InputError
from testbed.common.units import KNOT
from testbed.experiment.performance import flight_environment, scenario_envelope
from testbed.experiment.scenario import load_scenario, read_scenario
from testbed.experiment.simulate import simulate
from testbed.flight.airframe import AirframeAero, AirState, DamageSizeAirframe
from testbed.flight.envelope import EnvelopeConfig, envelope_points
from testbed.flight.jsbsim_host import JSBSimHost
from testbed.flight.sixdof import SixDofAircraft
from testbed.flight.trim_model import (
    CLIMB,
    LEVEL,
    TURN,
    VARIABLES,
    StallModel,
    TrimModel,
)
from testbed.vlm.system import FlightCondition

ALT = 3000.0
TIP = np.arange(185, 200)  # the paper's tip: the 3 outermost right wing strips (ids 186-200)


@pytest.fixture(scope="module")
def env(transport_system):
    return flight_environment("transport", ALT, tuple(transport_system.ref_point.tolist()))


@pytest.fixture(scope="module")
def aero(transport_system):
    return AirframeAero(transport_system)


def keep_without(n, removed):
    k = np.ones(n, dtype=bool)
    k[removed] = False
    return k


@pytest.mark.parametrize("damaged", [False, True])
def test_level_trim_matches_the_jsbsim_trim(transport_system, aero, env, damaged):
    """Same lattice, same loads: the fast model's equations (gravity with the Earth's
    rotation, thrust line, moment transfer to the CG, lateral trim by bank) reproduce the
    JSBSim trim. Measured: α, φ, surfaces within 2e-4°, throttle within 6e-4 (the thrust
    table's interpolation)."""
    ac = SixDofAircraft(JSBSimHost(), aero)
    if damaged:
        ac.set_damage(TIP, onset=0.0)
    model = TrimModel(aero, ac.keep_damaged if damaged else ac.keep_clean, env)
    for v in (95.0, 250 * KNOT, 190.0):
        j = ac.trim(v, ALT, damaged=damaged)
        p = model.trim(LEVEL, v)
        assert p.converged and p.residual < 1e-8
        got = [p.alpha, p.phi, *(p.deflections[k] for k in ("elevator", "aileron", "rudder"))]
        want = [j.alpha, j.phi, *(j.deflections[k] for k in ("elevator", "aileron", "rudder"))]
        assert np.degrees(np.abs(np.subtract(got, want))).max() < 1e-3
        assert abs(p.throttle - j.throttle) < 2e-3
        if damaged:  # the asymmetric damage needs lateral trim
            assert abs(p.aileron) > math.radians(1.0)


def test_turn_is_steady_and_mirrors(aero, env, transport_system):
    """A level turn at 30° bank: residuals at round-off, lift = n W with n = 1/cos φ, and
    the undamaged aircraft's left and right turns mirror each other."""
    model = TrimModel(aero, np.ones(transport_system.n, dtype=bool), env)
    v = 250 * KNOT
    right = model.trim(TURN, v, phi=math.radians(30.0))
    left = model.trim(TURN, v, phi=math.radians(-30.0))
    assert right.converged and np.abs(model.residuals(right)).max() < 1e-9
    air = AirState(v, env.density, right.alpha, right.beta, tuple(right.rates), right.deflections)
    ld = aero.loads(model.keep, air)
    thrust = env.thrust(v, right.throttle)
    # lift plus the thrust's component normal to the flight path, over the weight
    normal = ld.lift + thrust * math.sin(right.alpha)
    n = normal / (env.body.mass * env.gravity)
    assert n == pytest.approx(1.0 / math.cos(math.radians(30.0)), rel=2e-3)
    assert left.alpha == pytest.approx(right.alpha, abs=1e-9)
    assert left.throttle == pytest.approx(right.throttle, abs=1e-9)
    assert left.elevator == pytest.approx(right.elevator, abs=1e-9)
    for k in ("beta", "aileron", "rudder"):
        assert getattr(left, k) == pytest.approx(-getattr(right, k), abs=1e-9)


def test_climb_balances_energy(aero, env, transport_system):
    """Full-throttle climb: T cos α − D = W sin γ along the path (β = 0, no rates)."""
    model = TrimModel(aero, np.ones(transport_system.n, dtype=bool), env)
    v = 140.0
    p = model.trim(CLIMB, v, throttle=1.0)
    assert p.converged and p.gamma > math.radians(5.0)
    ld = aero.loads(model.keep, AirState(v, env.density, p.alpha, 0.0, (0.0,) * 3, p.deflections))
    t = env.thrust(v, 1.0)
    w = env.body.mass * env.gravity
    assert (t * math.cos(p.alpha) - ld.drag) / w == pytest.approx(math.sin(p.gamma), abs=1e-6)


def test_strip_cl_is_the_lattice_lift(transport_system, aero, env):
    """The stall criterion's strip c_l (2 Γ / (V c) on the kept chord) from the trim
    model's own z = e ⊗ U, against Γ from the lattice's flight-condition unknowns, and the
    strips' Kutta–Joukowski lift Σ 2Γ w / Sref against the lattice's CL (measured 0.31 %
    apart at α = 0.1 rad: the near-field induced velocities)."""
    s, la = transport_system, transport_system.lattice
    model = TrimModel(
        aero, np.ones(s.n, dtype=bool), env, StallModel({"Wing": 1.0, "Htail": 5.0, "Fin": 5.0})
    )
    p = model.trim(LEVEL, 100.0)
    # the variables by name are the values in VARIABLES order
    assert [getattr(p, k) for k in VARIABLES] == p.values.tolist()
    fc = FlightCondition(alpha=p.alpha, controls={k: math.degrees(v) for k, v in
                                                   p.deflections.items()})  # fmt: skip
    gam = s.solve_full().G @ s.unknowns(fc)
    gs = np.zeros(la.n_strips_total)
    np.add.at(gs, la.strip, gam)
    chord, width, surf = (np.zeros(la.n_strips_total) for _ in range(3))
    chord[la.strip], width[la.strip], surf[la.strip] = la.chord, la.width, la.surface
    wing = surf == la.surface_names.index("Wing")
    assert model.strip_cl_ratio(p) == pytest.approx(np.max(np.abs(2 * gs / chord)[wing]),
                                                     rel=1e-10)  # fmt: skip
    cl = s.coefficients(s.solve_full(), fc).CL
    assert 2 * (gs * width).sum() / s.sref == pytest.approx(cl, rel=6e-3)


def test_limits_are_where_a_margin_crosses_zero(aero, env, transport_system):
    """Just inside each computed limit every margin is ≥ 0, just outside one is < 0."""
    keep = keep_without(transport_system.n, TIP)
    model = TrimModel(aero, keep, env)
    pts = envelope_points(model, 250 * KNOT)
    inside = model.trim(LEVEL, pts.v_min + 0.05)
    outside = model.trim(LEVEL, pts.v_min - 0.05)
    assert min(model.margins(inside).values()) >= 0.0
    assert min(model.margins(outside).values()) < 0.0
    for side, phi in ((-1, pts.bank_max_left), (1, pts.bank_max_right)):
        ok = model.trim(TURN, 250 * KNOT, phi=side * (phi - math.radians(0.05)))
        bad = model.trim(TURN, 250 * KNOT, phi=side * (phi + math.radians(0.05)))
        assert min(model.margins(ok).values()) >= 0.0 > min(model.margins(bad).values())
    # the damage asymmetry: the turn towards the damaged side is more limited
    assert pts.bank_max_right < pts.bank_max_left
    assert pts.v_min_limit == "stall"


def test_envelope_map_and_damage(transport_system):
    """The undamaged envelope is symmetric; the paper's tip raises the minimum speed and
    lowers both banks; a map of 24 speeds with every limit."""
    study = scenario_envelope(load_scenario("sixdof-tip"))
    u, d = study.undamaged, study.damaged
    assert len(u.trim_map) == 24 and d is not None
    assert u.points.bank_max_left == pytest.approx(u.points.bank_max_right, abs=1e-6)
    assert d.points.v_min > u.points.v_min + 2.0
    assert d.points.bank_max_right < u.points.bank_max_right
    feasible = u.trim_map[u.trim_map.feasible]
    assert feasible.speed_mps.min() > u.points.v_min
    # an empty stall model is refused, a surface not in the lattice named
    with pytest.raises(InputError, match="no surface 'Canard'"):
        TrimModel(AirframeAero(transport_system), np.ones(transport_system.n, dtype=bool),
                  flight_environment("transport", ALT, tuple(transport_system.ref_point)),
                  StallModel({"Canard": 1.2}))  # fmt: skip
    with pytest.raises(InputError, match="envelope speeds"):
        EnvelopeConfig(speeds=(100.0, 90.0))


def test_damage_size_blend_is_the_blend_of_its_neighbours(aero, env, transport_system):
    """θ between two integer sizes flies the blended configuration: at any state its
    residuals are the blend of the neighbours' (loads linear in the configuration, the mass
    fixed), and its figures are continuous in θ."""
    dmg = load_scenario("sixdof-tip").damage.resolve(transport_system.lattice)
    size = DamageSizeAirframe(aero, dmg, grouped=False)
    m0, mh, m1 = (TrimModel.at_damage_size(size, th, env) for th in (10.0, 10.25, 11.0))
    p = m0.trim(TURN, 120.0, phi=math.radians(20.0))
    blend = 0.75 * m0.residuals(p) + 0.25 * m1.residuals(p)
    assert np.allclose(mh.residuals(p), blend, rtol=0, atol=1e-12)
    v = [envelope_points(TrimModel.at_damage_size(size, th, env), 250 * KNOT).v_min
         for th in (10.0, 10.001)]  # fmt: skip
    assert abs(v[1] - v[0]) < 0.01


def test_live_envelope_of_a_run(tmp_path):
    """A short six-DOF tip run: the envelope tables of the damage-size filters, their
    summary against the true configuration's; F3's error after convergence well within
    the acceptance (2 %, 2°; measured 0.02 %, 0.04° on seed 1)."""
    r = simulate("sixdof-tip", duration=22.0, out_dir=tmp_path / "run", plots=True)
    env = r.summary["envelope"]
    assert set(r.envelopes) == {"F2", "F3"} and (tmp_path / "run" / "envelope_F3.csv").is_file()
    assert (tmp_path / "run" / "envelope.png").is_file()
    f3 = env["filters"]["F3"]["max_abs_after_converged"]
    assert f3 is not None
    assert abs(f3["v_min_pct"]) < 0.5 and abs(f3["bank_left_deg"]) < 0.5
    assert abs(f3["bank_right_deg"]) < 0.5
    t = r.envelopes["F3"]
    assert (t.true_v_min_mps[t.t >= 12.0] > t.true_v_min_mps[t.t < 10.0].max()).all()
    # the model's own error: the same damage on the truth's finer lattice
    assert abs(env["truth_lattice"]["v_min_mps"] / env["true"]["v_min_mps"] - 1) < 0.01


def test_envelope_table_is_checked(tmp_path):
    base = load_scenario("sixdof-tip").source
    text = open(base, encoding="utf-8").read()
    bad = tmp_path / "bad.toml"
    bad.write_text(text + "\n[envelope]\nevery_s = 0\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"bad.toml:\d+.*every_s"):
        read_scenario(bad)
    bad.write_text(text + "\n[envelope]\nrefresh = 2\n", encoding="utf-8")
    with pytest.raises(InputError, match="refresh"):
        read_scenario(bad)
    pm = open(load_scenario("flyable-tip").source, encoding="utf-8").read()
    bad.write_text(pm + "\n[envelope]\nlive = true\n", encoding="utf-8")
    with pytest.raises(InputError, match="six-DOF"):
        read_scenario(bad)
    ok = tmp_path / "ok.toml"
    ok.write_text(text + "\n[envelope]\nlive = false\ncl_max = { Wing = 1.4 }\n",
                  encoding="utf-8")  # fmt: skip
    s = read_scenario(ok)
    assert s.envelope.live is False and s.envelope.cl_max == {"Wing": 1.4}


def test_envelope_command(tmp_path, capsys):
    from testbed.cli import main

    png = tmp_path / "e.png"
    assert main(["envelope", "sixdof-tip", "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["damaged"]["v_min_mps"] > out["undamaged"]["v_min_mps"]
    assert len(out["trim_map"]["damaged"]) == 24 and png.is_file()
    assert main(["envelope", "paper-wing", "--no-plot"]) == 2
    assert "no control" in capsys.readouterr().err
    assert main(["envelope", "transport", "--tip-loss", "Wing:right:3", "--no-plot"]) == 0
    assert "steady-flight envelope" in capsys.readouterr().out


def test_envelope_json_writes_no_plot_unasked(tmp_path, monkeypatch, capsys):
    """--json without --plot leaves the working folder as it was (the text report's default
    envelope-NAME.png is drawn only where the report is printed)."""
    from testbed.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["envelope", "transport", "--tip-loss", "Wing:right:3", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["plot"] is None
    assert list(tmp_path.iterdir()) == []


def test_damaged_strips_whole_or_kept_chord(aero, env, transport_system):
    """The hole's strips judged on the chord they keep read a higher c_l than on their
    whole chord (measured minimum speeds 107.9 against 83.4 m/s); with the whole chord a
    per-panel θ that leaves a sliver of the last tip strip gives no jump (measured: 87.2 at
    θ = 14.9 against 87.5 m/s at 15; on the kept chord 142 m/s)."""
    hole = load_scenario("sixdof-hole").damage.resolve(transport_system.lattice).removed
    keep = keep_without(transport_system.n, hole)
    full = envelope_points(TrimModel(aero, keep, env), 250 * KNOT).v_min
    kept = envelope_points(TrimModel(aero, keep, env, StallModel(chord="kept")), 250 * KNOT).v_min
    assert kept > full + 10.0
    with pytest.raises(InputError, match="chord"):
        StallModel(chord="half")
    tip = load_scenario("sixdof-tip").damage.resolve(transport_system.lattice)
    size = DamageSizeAirframe(aero, tip, grouped=False)
    v = [envelope_points(TrimModel.at_damage_size(size, th, env), 250 * KNOT).v_min
         for th in (14.9, 15.0)]  # fmt: skip
    assert abs(v[0] - v[1]) < 1.0


def test_api_envelope_of_a_lost_aileron():
    """`flight_envelope` takes every damage kind, a control loss among them: the right
    aileron torn off leaves the left roll acceleration at the reference speed at 0.28 of the
    undamaged aircraft's (measured; the left aileron alone, less the trim it holds against
    the lift lost aft of the hinge), and the right bank is limited by the aileron."""
    import testbed as tb
    from testbed.damage.descriptions import ControlLoss

    study = tb.flight_envelope("sixdof-tip", damage=ControlLoss("aileron", "right"))
    before, after = study.undamaged.points, study.damaged.points
    assert abs(after.roll_accel_left) < 0.5 * abs(before.roll_accel_left)
    assert abs(after.roll_accel_right) < abs(before.roll_accel_right)
    assert after.bank_limit_right == "aileron" and before.bank_limit_right == "stall"


def test_hostile_input_is_refused_or_handled(tmp_path, capsys):
    """What a hostile-input pass found: each refused with a message, or computed right."""
    import testbed as tb
    from testbed.cli import main
    from testbed.damage.descriptions import DamageError, TipLoss

    # the truth lattice carries the damage over as the six-DOF truth does (60 of 1184)
    study = tb.flight_envelope("sixdof-tip", lattice="truth")
    assert "60 panels" in study.damage_label
    assert study.damaged.points.v_min == pytest.approx(87.66, abs=0.05)  # the run's figure
    # onset "never": nothing is damaged
    assert tb.flight_envelope("sixdof-undamaged").damaged is None
    # a partial cl_max adds to the defaults: the wing is still judged
    assert StallModel({"Fin": 1.2}).judged(["Wing", "Htail", "Fin"])["Wing"] == 1.5
    for bad, words in [
        ({"altitude_m": 2.45}, "altitude_m"),
        ({"altitude_m": True}, "altitude"),
        ({"speed_mps": "fast"}, "speed_mps"),
        ({"speed_mps": 10.0}, "15..300 m/s"),  # the envelope's own speed range
        ({"damage": "tip"}, "TipLoss"),
        ({"aircraft": "c172x"}, "own JSBSim model"),
        ({"lattice": "x"}, "'x'"),
    ]:
        with pytest.raises(InputError, match=words):
            tb.flight_envelope("sixdof-tip", **bad)
    with pytest.raises(InputError, match="JSBSim model"):
        tb.flight_envelope("transport", aircraft="../transport")
    with pytest.raises(InputError, match="15..300"):
        EnvelopeConfig(speeds=(50.0, 1e6))
    with pytest.raises(InputError, match="whole number"):
        EnvelopeConfig(bisections=2.5)
    with pytest.raises(InputError, match="1.5"):
        StallModel({"Wing": "1.5"})
    with pytest.raises(DamageError, match="whole number"):
        TipLoss("Wing", "right", strips=2.7)
    # a half-model deck is refused with the way out
    half = tmp_path / "half.avl"
    deck = (AIRCRAFT_DATA / "transport_written.avl").read_text()
    lines = deck.splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.strip().startswith("#IYsym") or
             ln.strip().lower().startswith("#iysym"))  # fmt: skip
    lines[i + 1] = "1 0 0.0"
    # the image plane replaces YDUPLICATE (AVL refuses both): drop each keyword and value
    ydup = [k for k, ln in enumerate(lines) if ln.strip().upper().startswith("YDUP")]
    lines = [ln for k, ln in enumerate(lines) if k not in ydup and k - 1 not in ydup]
    half.write_text("\n".join(lines) + "\n")
    assert main(["envelope", str(half), "--no-plot"]) == 2
    assert "--mirror-symmetry" in capsys.readouterr().err
    for args, words in [(["--plot", str(tmp_path / "x.txt")], ".png"),
                        (["--aircraft", "transport"], "own JSBSim model")]:  # fmt: skip
        assert main(["envelope", "sixdof-tip", *args]) == 2
        assert words in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:  # argparse's own check
        main(["envelope", "sixdof-tip", "--altitude", "50"])
    assert stop.value.code == 2 and "100..15000" in capsys.readouterr().err
    # an unknown surface in a scenario's cl_max names the file and line
    text = open(load_scenario("sixdof-tip").source, encoding="utf-8").read()
    bad = tmp_path / "bad.toml"
    bad.write_text(text + "\n[envelope]\ncl_max = { Canard = 1.5 }\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"bad.toml:\d+.*no surface 'Canard'"):
        read_scenario(bad)


def test_limits_broken_everywhere_and_infeasible_trims(aero, env, transport_system):
    """A limit broken at every speed sets the minimum speed (+inf, named), not drops out;
    roll authority from a trim whose aileron is beyond its travel is undefined (NaN)."""
    from testbed.flight.trim_model import Limits

    weak = TrimModel(aero, np.ones(transport_system.n, dtype=bool), env,
                     limits=Limits(throttle=(0.0, 0.3)))  # fmt: skip
    pts = envelope_points(weak, 250 * KNOT)
    assert pts.v_min == math.inf and pts.v_min_limit == "thrust"
    tip = keep_without(transport_system.n, TIP)
    short = TrimModel(aero, tip, env,
                      limits=Limits(surfaces={"elevator": 0.44, "aileron": 0.05,
                                              "rudder": 0.44}))  # fmt: skip
    pts = envelope_points(short, 250 * KNOT)
    assert pts.v_min_limit == "control" and pts.v_min > 250 * KNOT
    assert math.isnan(pts.roll_accel_left) and math.isnan(pts.roll_accel_right)


@pytest.mark.parametrize(("lo", "hi", "first", "last"),
                         [(50.0, 235.0, 45.0, 240.0), (52.0, 233.0, 45.0, 240.0),
                          (25.0, 110.0, 20.0, 115.0), (16.0, 40.0, 15.0, 45.0),
                          (15.0, 300.0, 15.0, 300.0), (77.2, 77.2, 70.0, 85.0)])  # fmt: skip
def test_thrust_table_brackets_the_speeds_asked(lo, hi, first, last):
    """The table's nodes bracket lo..hi with one more each side (clipped to 15..300): a
    search's trial just outside still interpolates between measured nodes."""
    from testbed.flight.trim_model import THRUST_SPEEDS, thrust_table_speeds

    v = thrust_table_speeds(lo, hi)
    assert (v[0], v[-1]) == (first, last) and np.all(np.diff(v) == 5.0)
    assert np.isin(v, THRUST_SPEEDS).all()


def test_a_thrust_table_over_fewer_speeds_is_the_whole_tables(transport_system):
    """Each node is measured from its own initial condition, the engines settled: a table
    over 45..120 m/s holds exactly the whole 15..300 table's values at those speeds, so the
    envelopes that ask only for those speeds are unchanged."""
    from testbed.flight.jsbsim_host import ModelRef
    from testbed.flight.trim_model import environment_from_host, thrust_table_speeds

    ref = transport_system.ref_point
    whole = environment_from_host(ModelRef("transport").open(), ref, ALT).thrust
    speeds = thrust_table_speeds(50.0, 115.0)
    part = environment_from_host(ModelRef("transport").open(), ref, ALT, speeds=speeds).thrust
    rows = np.searchsorted(whole.speeds, speeds)
    assert np.array_equal(whole.speeds[rows], speeds)
    assert np.array_equal(part.thrust, whole.thrust[rows])
    for v, eta in [(50.0, 0.5), (87.3, 0.72), (115.0, 1.0)]:
        assert part(v, eta) == whole(v, eta)


def test_no_level_flight_names_what_breaks_it(aero, env, transport_system):
    """More than one minimum speed +inf (no level flight at any speed of the map): the
    limit names what the level trims break at every speed, or "no trim" where none exists
    (before: the first of the tied three, "stall", whatever the cause — a model whose
    engines give no thrust was said to be limited by stall)."""
    from dataclasses import replace

    from testbed.flight.rigid_body import RigidBody
    from testbed.flight.trim_model import Limits

    clean = np.ones(transport_system.n, dtype=bool)
    short = Limits(throttle=(0.0, 0.3), surfaces={"elevator": 0.001, "aileron": 0.44,
                                                  "rudder": 0.44})  # fmt: skip
    pts = envelope_points(TrimModel(aero, clean, env, limits=short), 250 * KNOT)
    assert (pts.v_min, pts.v_min_control, pts.v_min_thrust) == (math.inf,) * 3
    assert pts.v_min_limit == "control and thrust"
    b = env.body  # 15 times the mass: α beyond the lattice's range and stalled everywhere
    heavy = replace(env, body=RigidBody(15 * b.mass, 15 * b.inertia, b.ref_arm, b.thrust_arm))
    pts = envelope_points(TrimModel(aero, clean, heavy, limits=Limits(throttle=(0.0, 20.0))),
                          250 * KNOT)  # fmt: skip
    assert pts.v_min == math.inf and pts.v_min_limit == "alpha range and stall"
    dead = replace(env, thrust=replace(env.thrust, thrust=np.full_like(env.thrust.thrust,
                                                                        np.nan)))  # fmt: skip
    pts = envelope_points(TrimModel(aero, clean, dead), 250 * KNOT)
    assert pts.v_min == math.inf and pts.v_min_limit == "no trim"


def test_engines_without_thrust_at_the_altitude_are_said_so():
    """JSBSim's c172p (full-rich mixture) gives no thrust at 3050 m: the envelope has no
    level trim at any speed ("no trim"), and a warning names the cause (before: none —
    only the run's scenario check, at the scenario's own altitude, said so)."""
    from testbed.common.errors import InputWarning

    scn = load_scenario("c172-tip")
    with pytest.warns(InputWarning, match=r"'c172p': the engines' full-throttle thrust at "
                                          r"3050 m is not positive at any speed"):  # fmt: skip
        study = scenario_envelope(scn, altitude=3050.0)
    pts = study.undamaged.points
    assert pts.v_min == math.inf and pts.v_min_limit == "no trim"
