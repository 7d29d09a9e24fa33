"""The airframe exported as a stock JSBSim aircraft (testbed.flight.jsbsim_export;
docs/jsbsim-export.md): the file loads in a fresh FDM, copies the base aircraft, its
tables reproduce AirframeAero.loads within the documented errors and clamp at their ends,
the lost mass, bad input, the host without external loads, and the acceptance check —
flown in JSBSim alone, the exported damaged aircraft follows the callback-flown one.
"""

import importlib.util
import math
import os
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from conftest import AIRCRAFT, ROOT

from testbed.common.errors import InputError
from testbed.common.units import FT, LBF
from testbed.flight.airframe import AirframeAero, AirState
from testbed.flight.jsbsim_export import (
    AXES,
    COPIED,
    ExportGrid,
    export_jsbsim,
    model_coefficients,
)
from testbed.flight.jsbsim_host import HostError, JSBSimHost

TIP = np.arange(185, 200)  # the paper's tip (ids 186-200) on the 296-panel lattice
TRANSPORT_XML = (AIRCRAFT / "transport" / "transport.xml").read_text()


def check_script():
    """scripts/export_check.py as a module (registered: its dataclasses need it)."""
    if "export_check" not in sys.modules:
        spec = importlib.util.spec_from_file_location(
            "export_check", ROOT / "scripts" / "export_check.py"
        )
        mod = importlib.util.module_from_spec(spec)
        sys.modules["export_check"] = mod
        spec.loader.exec_module(mod)
    return sys.modules["export_check"]


@pytest.fixture(scope="module")
def aero(transport_system):
    return AirframeAero(transport_system)


@pytest.fixture(scope="module")
def keep(transport_system):
    k = np.ones(transport_system.n, dtype=bool)
    k[TIP] = False
    return k


@pytest.fixture(scope="module")
def exported(aero, keep, tmp_path_factory):
    return export_jsbsim(aero, keep, tmp_path_factory.mktemp("export"), name="tip")


def frozen_state(ex, alpha, beta, rates, deflections):
    """The exported aircraft at 250 kt / 3000 m at α, β (rad), body rates (rad/s) and
    settled surfaces (rad), evaluated without moving; returns (host, state)."""
    h = JSBSimHost(ex.name, aircraft_root=ex.root, dt=0.01, external_loads=False)
    h.set_initial(128.6, 3000.0, 0.0, 0.0, alpha, 0.0, beta)
    for k, w in zip("pqr", rates, strict=True):
        h.fdm[f"ic/{k}-rad_sec"] = w
    h.set_surface_commands(deflections["elevator"], deflections["aileron"], deflections["rudder"])
    h.run_ic()
    h.settle_actuators(1.5)  # 0.44 rad at the 0.7 rad/s rate limit
    h.evaluate_frozen(None)
    return h, h.read()


def jsbsim_loads(h, ex):
    """Each axis's load from the exported file's terms (N, N·m about AERORP)."""
    f = h.fdm
    total = np.array([sum(f[n] for n in ex.functions[ax]) for ax in AXES])
    return np.concatenate([total[:3] * LBF, total[3:] * LBF * FT])


def test_export_loads_in_a_fresh_fdm_and_copies_the_base_aircraft(exported):
    import jsbsim

    assert exported.xml == exported.root / "aircraft" / "tip" / "tip.xml"
    assert sorted(p.name for p in (exported.root / "engine").iterdir()) == [
        "CFM56.xml",
        "direct.xml",
    ]
    # JSBSim's root layout: nothing but the root, as stock JSBSim would be started
    os.environ.setdefault("JSBSIM_DEBUG", "0")
    fdm = jsbsim.FGFDMExec(str(exported.root))
    fdm.set_debug_level(0)
    assert fdm.load_model("tip")
    fdm["ic/h-sl-ft"], fdm["ic/vt-kts"] = 10000.0, 250.0
    assert fdm.run_ic() and fdm.run()
    assert abs(fdm["forces/fbz-aero-lbs"]) > 1e3  # the tables, not zero
    new = ET.parse(exported.xml).getroot()
    base = ET.parse(AIRCRAFT / "transport" / "transport.xml").getroot()
    assert new.find("input") is None and new.find("output") is None  # no network I/O
    for tag in COPIED:  # identical elements (no lost mass here) but the surface inputs
        if tag != "flight_control":
            assert ET.tostring(new.find(tag)) == ET.tostring(base.find(tag)), tag
    fcs = new.find("flight_control")
    for name, trim in (("elevator", "pitch"), ("aileron", "roll"), ("rudder", "yaw")):
        act = next(c for c in fcs.iter("actuator")
                   if c.findtext("output").strip() == f"fcs/{name}-pos-rad")  # fmt: skip
        old = next(c for c in base.iter("actuator")
                   if c.findtext("output").strip() == f"fcs/{name}-pos-rad")  # fmt: skip
        assert act.findtext("input").strip() == f"fcs/{name}-cmd-total-rad"
        assert ET.tostring(act.find("clipto")) == ET.tostring(old.find("clipto"))
        inputs = {i.text.strip() for c in fcs.iter("summer") for i in c.iter("input")}
        assert {f"fcs/{name}-cmd-rad", f"fcs/{name}-cmd-norm",
                f"fcs/{trim}-trim-cmd-norm"} <= inputs  # fmt: skip
    text = exported.xml.read_text()
    assert "ext/aero" not in text
    assert [a.get("name") for a in new.iterfind("aerodynamics/axis")] == list(AXES)


def test_tables_reproduce_the_model_off_grid(aero, keep, exported):
    """In JSBSim, at off-grid conditions: the file's loads are the Python table form's
    (to JSBSim's unit rounding) and the model's within the documented errors
    (docs/jsbsim-export.md, "Errors": base interpolation ≤ 1.3e-4, flight-like conditions
    ≤ 3.4e-4 in any coefficient)."""
    refs = exported.tables.refs
    s, b, c = refs
    zero = {"elevator": 0.0, "aileron": 0.0, "rudder": 0.0}
    points = [
        # (α deg, β deg, rates rad/s, deflections rad, coefficient tolerance)
        (3.27, 0.63, (0.0, 0.0, 0.0), zero, 1.5e-4),
        (-2.13, -3.41, (0.0, 0.0, 0.0), zero, 1.5e-4),
        (9.71, 4.77, (0.0, 0.0, 0.0), zero, 1.5e-4),
        (
            3.61,
            1.27,
            (0.03, -0.01, 0.02),
            {"elevator": 0.043, "aileron": 0.137, "rudder": -0.017},
            4e-4,
        ),  # fmt: skip
        (
            2.93,
            -1.49,
            (-0.04, 0.012, -0.03),
            {"elevator": 0.051, "aileron": 0.071, "rudder": 0.013},
            4e-4,
        ),  # fmt: skip
    ]
    for a_deg, b_deg, rates, defl, tol in points:
        h, st = frozen_state(exported, math.radians(a_deg), math.radians(b_deg), rates, defl)
        got = jsbsim_loads(h, exported)
        f, m = exported.tables.loads(AirState.from_host(st))
        assert np.allclose(got, np.concatenate([f, m]), rtol=1e-6, atol=1e-3)
        hat = (st.aero_rates[0] * b / (2 * st.speed), st.aero_rates[1] * c / (2 * st.speed),
               st.aero_rates[2] * b / (2 * st.speed))  # fmt: skip
        model, _ = model_coefficients(aero, keep, refs, st.alpha, st.beta, hat, st.surfaces)
        table = exported.tables.coefficients(st.alpha, st.beta, hat, st.surfaces)
        assert np.max(np.abs(table - model)) < tol, (a_deg, b_deg, table - model)


def test_tables_clamp_at_their_ends(exported):
    """Outside the tabulated α (and β) JSBSim holds the edge values: the base term at
    α = 25° (β = 20°) is its value at 20° (15°)."""
    base = [n for n in exported.functions["Z"] if n.endswith("-base")][0]
    zero = {"elevator": 0.0, "aileron": 0.0, "rudder": 0.0}
    still = (0.0, 0.0, 0.0)
    values = {}
    for a, b in ((25.0, 20.0), (20.0, 15.0), (19.5, 15.0)):
        h, st = frozen_state(exported, math.radians(a), math.radians(b), still, zero)
        values[a] = h.fdm[base] / h.fdm["aero/qbar-psf"]
    assert values[25.0] == pytest.approx(values[20.0], rel=1e-9)
    assert values[19.5] != pytest.approx(values[20.0], rel=1e-4)
    assert exported.alpha_range == pytest.approx((math.radians(-10), math.radians(20)))
    assert exported.control_ranges["elevator"] == (-0.44, 0.44)


def test_lost_mass_is_a_negative_point_mass(aero, keep, transport_system, tmp_path):
    la = transport_system.lattice
    area = la.area[TIP]
    centroid = area @ la.centroid[TIP] / area.sum()
    ex = export_jsbsim(aero, keep, tmp_path, name="tip-mass", lost_mass_kg=216.0,
                       lost_centroid_m=centroid)  # fmt: skip
    pm = ET.parse(ex.xml).getroot().find("mass_balance/pointmass")
    assert float(pm.findtext("weight")) < 0
    exp = JSBSimHost("tip-mass", aircraft_root=tmp_path, external_loads=False)
    ref = JSBSimHost()
    ref.set_lost_mass(216.0, centroid)  # as the callback run removes it
    for h in (exp, ref):
        h.set_initial(128.6, 3000.0)
        h.run_ic()
    got, want = exp.mass_properties(), ref.mass_properties()
    for k, v in want.items():
        assert got[k] == pytest.approx(v, rel=1e-6, abs=1e-6), k
    assert got["mass_kg"] == pytest.approx(45941.0 - 216.0, abs=1.0)
    with pytest.raises(HostError, match="point mass 0 weighs"):
        exp.set_lost_mass(10.0, centroid)  # already removed: not twice


def test_bad_input_fails_clearly(aero, keep, exported):
    with pytest.raises(InputError, match=r"exists: force=True \(--force\) replaces it"):
        export_jsbsim(aero, keep, exported.root, name="tip")
    before = exported.xml.read_text()
    export_jsbsim(aero, keep, exported.root, name="tip", force=True)  # allowed, rewritten
    assert exported.xml.read_text() == before
    with pytest.raises(InputError, match="built-in aircraft folder"):
        export_jsbsim(aero, keep, AIRCRAFT.parent, name="transport", force=True)
    assert (AIRCRAFT / "transport" / "transport.xml").read_text() == TRANSPORT_XML
    with pytest.raises(InputError, match="is not a folder"):
        export_jsbsim(aero, keep, exported.xml, name="x")
    with pytest.raises(InputError, match=r"reaches ±90 deg"):
        ExportGrid(alpha_deg=(-10.0, 95.0, 0.5))
    with pytest.raises(InputError, match="does not divide"):
        ExportGrid(beta_deg=(-15.0, 15.0, 0.7))
    with pytest.raises(InputError, match="is empty"):
        ExportGrid(alpha_deg=(5.0, -5.0, 0.5))
    with pytest.raises(InputError, match="control step"):
        ExportGrid(control_step_deg=0.0)
    with pytest.raises(InputError, match="keep-mask"):
        export_jsbsim(aero, keep[:-1], exported.root, name="x")
    with pytest.raises(InputError, match="lost_centroid_m"):
        export_jsbsim(aero, keep, exported.root, name="x", lost_mass_kg=10.0)
    with pytest.raises(InputError, match="aircraft name"):
        export_jsbsim(aero, keep, exported.root, name="../x")
    assert not (exported.root / "aircraft" / "x").exists()


@pytest.mark.parametrize("which", ["aircraft", "engine", "root"])
def test_export_command_into_a_root_it_cannot_write(tmp_path, capsys, monkeypatch, which):
    """A JSBSim root whose aircraft/ or engine/ folder cannot be written in (or the root,
    when it must make them): exit 2 naming it before the tables are computed (before:
    'Operation not permitted (…/aircraft/sixdof-tip-damaged)' after them)."""
    from conftest import read_only

    import testbed.experiment.export
    from testbed.cli import main

    def never(*a, **k):
        raise AssertionError("the tables were computed")

    monkeypatch.setattr(testbed.experiment.export, "scenario_configuration", never)
    root = tmp_path / "root"
    for sub in ("aircraft", "engine"):
        if which != "root":
            (root / sub).mkdir(parents=True)
    root.mkdir(exist_ok=True)
    locked = root if which == "root" else root / which
    with read_only(locked):
        code = main(["export-jsbsim", "sixdof-tip", "--out", str(root)])
    err = capsys.readouterr().err
    where = f"--out {root}" + ("" if which == "root" else f": {locked}")
    assert code == 2 and f"{where}: cannot write (" in err and "Traceback" not in err, err


def test_an_engine_file_that_is_a_folder_or_differs(aero, keep, tmp_path, monkeypatch):
    """An engine file the export copies that is a folder (even with force) or differs from
    the wheel's (without force): an error naming it before the tables are computed
    (before: 'Is a directory (…/CFM56.xml)' from the copy, after the tables; the other
    said 'pass force=True' only)."""
    import testbed.flight.jsbsim_export as export

    def never(*a, **k):
        raise AssertionError("the tables were computed")

    monkeypatch.setattr(export, "_export_tables", never)
    (tmp_path / "engine" / "CFM56.xml").mkdir(parents=True)
    with pytest.raises(InputError, match=r"CFM56.xml: is a folder, where the export writes a "
                       "file of that name"):  # fmt: skip
        export_jsbsim(aero, keep, tmp_path, name="x", force=True)
    (tmp_path / "engine" / "CFM56.xml").rmdir()
    (tmp_path / "engine" / "CFM56.xml").write_text("<mine/>")
    with pytest.raises(InputError, match=r"CFM56.xml exists and differs from .*CFM56.xml: "
                       r"pass force=True \(--force\) to overwrite it"):  # fmt: skip
        export_jsbsim(aero, keep, tmp_path, name="x")
    assert (tmp_path / "engine" / "CFM56.xml").read_text() == "<mine/>"


def test_host_without_external_loads(exported):
    h = JSBSimHost(exported.name, aircraft_root=exported.root, external_loads=False)
    with pytest.raises(HostError, match="external_loads=False"):
        h.set_loads(np.zeros(3), np.zeros(3))
    with pytest.raises(HostError, match="property 'ext/aero/fx-lbs' missing"):
        JSBSimHost(exported.name, aircraft_root=exported.root)  # the default expects them
    with pytest.raises(HostError, match="needs a loads callback"):
        JSBSimHost().step(None)
    h.set_initial(128.6, 3000.0, alpha=0.05)
    h.run_ic()
    with pytest.raises(HostError, match="no loads to set"):
        h.step(lambda s: (np.zeros(3), np.zeros(3)))
    assert h.get("t") == 0.0  # refused before time moved
    s = h.step(None)
    assert s.t == pytest.approx(h.dt) and s.accel_body[2] != 0.0


@pytest.mark.parametrize(
    ("damage", "removed"),
    [("tip", 60), ("hole", 32), ("none", 0)],
)
def test_exported_aircraft_flies_like_the_callback_run(damage, removed):
    """Acceptance (docs/jsbsim-export.md, "The check"): trimmed with the damage, 30 s of
    the scenario's commands under the same inner loop, callback-flown and exported —
    measured max |Δh|, |ΔV|, |Δφ|: tip 0.26 m, 0.016 m/s, 0.005°; hole 0.23 m, 0.015 m/s,
    0.003°; undamaged 0.24 m, 0.016 m/s, 0.003° (acceptance 5 m, 0.5 m/s, 1°)."""
    r = check_script().compare_flights(damage, 30.0, log_loads=False)
    m = r.max_diff()
    assert r.removed == removed and r.a[-1, 0] == pytest.approx(30.0)
    assert max(v for k, v in r.start.items() if k not in ("thrust", "accel")) < 1e-9
    assert r.start["accel"] < 5e-3  # the table form's error at the trim (~1e-3 m/s²)
    assert m["h"] < 1.0 and m["V"] < 0.05 and m["phi"] < 0.02, m


def test_export_command(tmp_path, capsys):
    """`testbed export-jsbsim`: the scenario's damaged aircraft on the truth's lattice, a
    folder stock JSBSim loads; a second export into it needs --force."""
    import jsbsim

    from testbed.cli import main

    assert main(["export-jsbsim", "sixdof-tip", "--out", str(tmp_path)]) == 0
    xml = tmp_path / "aircraft" / "sixdof-tip-damaged" / "sixdof-tip-damaged.xml"
    assert xml.is_file() and "sixdof-tip-damaged" in capsys.readouterr().out
    fdm = jsbsim.FGFDMExec(str(tmp_path))
    fdm.set_debug_level(0)
    assert fdm.load_model("sixdof-tip-damaged")
    assert main(["export-jsbsim", "sixdof-tip", "--out", str(tmp_path)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["export-jsbsim", "flyable-tip", "--out", str(tmp_path / "x")]) == 2
    assert "six-DOF" in capsys.readouterr().err


def test_jsbsims_own_trim_of_the_export_matches_the_testbed_trim(aero, keep, exported):
    """Stock JSBSim's own full trim (`simulation/do_simple_trim = 1`, which drives the
    standard `fcs/*-cmd-norm` and trim commands the export wires in) on the exported tip
    damage finds the testbed's Python trim of the callback aircraft with the same loads.
    Measured: α 2e-4°, φ 1.4e-3°, surfaces at most 5e-3° (rudder), throttle 4e-4 apart."""
    import jsbsim

    from testbed.flight.sixdof import SixDofAircraft

    ac = SixDofAircraft(JSBSimHost(), aero)
    ac.set_damage(TIP, onset=0.0)
    want = ac.trim(128.6, 3000.0, damaged=True)
    fdm = jsbsim.FGFDMExec(str(exported.root))
    fdm.set_debug_level(0)
    assert fdm.load_model(exported.name)
    fdm["ic/h-sl-ft"] = 3000.0 / FT
    fdm["ic/vt-fps"] = 128.6 / FT
    fdm.run_ic()
    fdm["propulsion/set-running"] = -1
    fdm["propulsion/fuel_freeze"] = 1
    fdm.run()
    fdm["simulation/do_simple_trim"] = 1  # raises if JSBSim finds no trim
    got = {"alpha": fdm["aero/alpha-rad"], "phi": fdm["attitude/phi-rad"],
           "elevator": fdm["fcs/elevator-pos-rad"], "aileron": fdm["fcs/aileron-pos-rad"],
           "rudder": fdm["fcs/rudder-pos-rad"]}  # fmt: skip
    ref = {"alpha": want.alpha, "phi": want.phi, **want.deflections}
    for k, v in ref.items():
        assert math.degrees(abs(got[k] - v)) < 0.02, k
    assert abs(fdm["fcs/throttle-cmd-norm[0]"] - want.throttle) < 2e-3


@pytest.mark.parametrize("where", ["parent-file", "engine-file", "aircraft-file", "name-file",
                                   "proc"])  # fmt: skip
def test_export_command_into_odd_places(tmp_path, capsys, monkeypatch, where):
    """export-jsbsim --out where a folder it writes is a file (--out's parent, engine/,
    aircraft/, aircraft/NAME/ even with --force) or cannot be made: exit 2 naming it before
    the tables are computed (before: 'Not a directory' or 'File exists' after them)."""
    import testbed.experiment.export
    from testbed.cli import main

    def never(*a, **k):
        raise AssertionError("the tables were computed")

    monkeypatch.setattr(testbed.experiment.export, "scenario_configuration", never)
    (tmp_path / "afile").write_text("")
    root = tmp_path / "root"
    (root / "aircraft").mkdir(parents=True)
    (root / "engine").write_text("")
    (tmp_path / "r2").mkdir()
    (tmp_path / "r2" / "aircraft").write_text("")
    (tmp_path / "r3" / "aircraft").mkdir(parents=True)
    (tmp_path / "r3" / "aircraft" / "sixdof-tip-damaged").write_text("")
    out, words = {
        "parent-file": (tmp_path / "afile" / "x", f"cannot write: {tmp_path / 'afile'} is a file"),
        "engine-file": (root, f"{root / 'engine'} is a file, where the export writes a folder"),
        "aircraft-file": (tmp_path / "r2", "aircraft is a file, where the export writes a folder"),
        "name-file": (tmp_path / "r3", "sixdof-tip-damaged is a file, where the export writes"),
        "proc": ("/proc/testbed-export", "cannot write"),
    }[where]  # fmt: skip
    code = main(["export-jsbsim", "sixdof-tip", "--out", str(out), "--force"])
    err = capsys.readouterr().err
    assert code == 2 and f"--out {out}: " in err and words in err and "Traceback" not in err, err
