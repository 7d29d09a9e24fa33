"""Any JSBSim model as the six-DOF airframe (testbed.flight.jsbsim_model, docs/aircraft.md):
finding it, its metrics, the callback-driven variant and the deck/model mismatch check."""

import os
import shutil
import xml.etree.ElementTree as ET

import pytest

from testbed.common.errors import InputError
from testbed.common.resources import aircraft_dir
from testbed.common.units import FT, IN
from testbed.flight.jsbsim_model import (
    LOAD_AXES,
    callback_variant,
    check_metrics,
    find_model,
    jsbsim_package_root,
    read_model,
)


def test_find_model_places_in_order(tmp_path):
    """A user root's model first, then the built-ins, then the jsbsim package's; a name
    found nowhere lists the three places; a path is not a name."""
    assert find_model("737").origin == "jsbsim package"
    assert find_model("transport").origin == "built-in"
    user = tmp_path / "aircraft" / "737"
    user.mkdir(parents=True)
    shutil.copy(aircraft_dir() / "transport" / "transport.xml", user / "737.xml")
    mine = find_model("737", tmp_path)
    assert mine.origin == "jsbsim_root" and mine.xml == user / "737.xml"
    with pytest.raises(InputError) as e:
        find_model("no-such-model", tmp_path)
    text = str(e.value)
    assert "no-such-model" in text and str(tmp_path) in text and "jsbsim" in text
    with pytest.raises(InputError, match="a JSBSim model's name"):
        find_model("../737")


def test_read_model_metrics_in_si():
    """JSBSim's 737: 94.70 ft span, 1171 ft², AERORP (625, 0, 24) in, two CFM56 jets; the
    c172p: one piston engine on a propeller."""
    info = read_model(find_model("737").xml)
    assert info.span == pytest.approx(94.70 * FT) and info.wing_area == pytest.approx(1171 * FT**2)
    assert info.aerorp == pytest.approx([625 * IN, 0.0, 24 * IN])
    assert info.engines == ("CFM56", "CFM56") and info.thrusters == ("direct", "direct")
    c172 = read_model(find_model("c172p").xml)
    assert c172.engines == ("eng_io320",) and c172.thrusters == ("prop_75in2f",)


def test_read_model_refuses_what_is_not_a_model(tmp_path):
    bad = tmp_path / "x.xml"
    bad.write_text("<system/>")
    with pytest.raises(InputError, match="not a JSBSim model"):
        read_model(bad)
    bad.write_text("<fdm_config><metrics><wingarea>10</wingarea></metrics></fdm_config>")
    with pytest.raises(InputError, match="AERORP"):
        read_model(bad)


def test_read_model_refuses_broken_xml_and_bad_numbers(tmp_path):
    """A model file cut short is an error at the parser's line (the variant's builder reads
    it the same way); a metric that is not a finite number names its element."""
    bad = tmp_path / "x.xml"
    bad.write_text("<fdm_config>\n<metrics>\n")
    for read in (read_model, lambda xml: callback_variant(find_model("x", tmp_path), tmp_path)):
        (tmp_path / "aircraft" / "x").mkdir(parents=True, exist_ok=True)
        shutil.copy(bad, tmp_path / "aircraft" / "x" / "x.xml")
        with pytest.raises(InputError, match="not a readable JSBSim model") as e:
            read(bad)
        assert e.value.line == 3 and e.value.source.endswith("x.xml")
    metrics = ("<fdm_config><metrics><wingarea>{area}</wingarea><wingspan>{span}</wingspan>"
               "<location name='AERORP'><x>{x}</x></location></metrics></fdm_config>")  # fmt: skip
    for values, words in (
        ({"area": "10", "span": "abc", "x": "1"}, "<wingspan> = 'abc': expected a finite number"),
        ({"area": "", "span": "3", "x": "1"}, "<wingarea> is empty: expected a finite number"),
        ({"area": "10", "span": "nan", "x": "1"}, "<wingspan> = 'nan'"),
        ({"area": "10", "span": "3", "x": "one"}, "<location name='AERORP'> <x> = 'one'"),
    ):  # fmt: skip
        bad.write_text(metrics.format(**values))
        with pytest.raises(InputError, match="expected a finite number") as e:
            read_model(bad)
        assert words in str(e.value) and "x.xml" in str(e.value)


def test_callback_variant_replaces_the_aerodynamics_only(tmp_path):
    """The 737's variant: no <input>/<output>, six body-axis loads read from ext/aero/*, the
    mass balance (with a zero-weight point mass 0 at the CG added, the lost part's
    placeholder), propulsion, flight controls and ground reactions as the source's; the
    source folder untouched; a second call reuses the cached variant."""
    src = find_model("737")
    before = sorted(p.name for p in src.xml.parent.iterdir())
    root = callback_variant(src, tmp_path)
    xml = root / "aircraft" / "737" / "737.xml"
    new, old = ET.parse(xml).getroot(), ET.parse(src.xml).getroot()
    assert new.find("input") is None and new.find("output") is None
    axes = new.findall("aerodynamics/axis")
    assert [(a.get("name"), a.findtext("function/property").strip()) for a in axes] == list(
        LOAD_AXES
    )
    placeholder = new.find("mass_balance/pointmass")
    assert placeholder.get("name") == "testbed lost part"
    assert float(placeholder.findtext("weight")) == 0.0
    cg = old.find("mass_balance/location[@name='CG']")
    assert [placeholder.findtext(f"location/{k}") for k in "xyz"] == [cg.findtext(k) for k in "xyz"]
    new.find("mass_balance").remove(placeholder)
    for tag in ("mass_balance", "propulsion", "flight_control", "ground_reactions", "metrics"):
        assert ET.tostring(new.find(tag)) == ET.tostring(old.find(tag)), tag
    assert (root / "engine").resolve() == (jsbsim_package_root() / "engine").resolve()
    assert sorted(p.name for p in src.xml.parent.iterdir()) == before
    stamp = xml.stat().st_mtime_ns
    assert callback_variant(src, tmp_path) == root and xml.stat().st_mtime_ns == stamp


@pytest.mark.parametrize(
    ("name", "speed_kt", "rel"), [("737", 250.0, 5e-6), ("c172p", 100.0, 5e-8)]
)
def test_callback_variant_flies_on_set_loads(tmp_path, name, speed_kt, rel):
    """The variant loads in JSBSim and a body-X load of 10,000 lbf changes udot by F/m, jet
    and piston (measured 1.9e-6 relative on the 737, 1.3e-8 on the c172p: the step's other
    terms barely move)."""
    os.environ.setdefault("JSBSIM_DEBUG", "0")
    import jsbsim

    root = callback_variant(find_model(name), tmp_path)
    fdm = jsbsim.FGFDMExec(str(root))
    fdm.set_debug_level(0)
    fdm.set_aircraft_path(str(root / "aircraft"))
    fdm.set_engine_path(str(root / "engine"))
    fdm.set_systems_path(str(root / "systems"))
    assert fdm.load_model(name)
    fdm["ic/h-sl-ft"] = 10000.0
    fdm["ic/vt-kts"] = speed_kt
    fdm.run_ic()
    fdm.run()
    u0 = fdm["accelerations/udot-ft_sec2"]
    fdm["ext/aero/fx-lbs"] = 10000.0
    fdm.run()
    du = fdm["accelerations/udot-ft_sec2"] - u0
    assert du == pytest.approx(10000.0 / fdm["inertia/mass-slugs"], rel=rel)


def test_metrics_mismatch_names_both_unless_confirmed():
    """AVL's b737.avl (Bref 113 ft, Sref 1260 ft²) against JSBSim's 737 (94.7 ft, 1171 ft²):
    the span differs by +19 %, an error naming both; confirmed, the sentence is returned;
    the area (+8 %) is within 10 %."""
    info = read_model(find_model("737").xml)
    with pytest.raises(InputError) as e:
        check_metrics(113 * FT, 1260 * FT**2, info, "737", confirmed=False)
    text = str(e.value)
    assert "34.44 m" in text and "28.86 m" in text and "+19 %" in text
    assert "metrics_mismatch" in text and "area" not in text.split("(more")[0]
    notes = check_metrics(113 * FT, 1260 * FT**2, info, "737", confirmed=True)
    assert len(notes) == 1 and "span" in notes[0]
    assert check_metrics(info.span, info.wing_area, info, "737", confirmed=False) == []


def test_scenario_checks_the_deck_against_the_model(tmp_path):
    """A six-DOF scenario whose deck's reference span is 34.44 m on the transport model
    (28.88 m) is refused naming both and the geometry's line; [aircraft] metrics_mismatch =
    "accept" lets it through; another value, or the key without [sixdof], is an error."""
    from testbed.common.resources import aircraft_dir, scenario_dir
    from testbed.experiment.scenario import read_scenario

    deck = (aircraft_dir() / "transport" / "transport-vlm.toml").read_text()
    wide = tmp_path / "wide.toml"
    wide.write_text(deck.replace("span_m = 28.88", "span_m = 34.44", 1))
    six = (scenario_dir() / "sixdof-tip.toml").read_text()
    assert 'geometry = "transport"' in six
    text = six.replace('geometry = "transport"', f'geometry = "{wide}"')
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(InputError) as e:
        read_scenario(path)
    msg = str(e.value)
    assert "34.44 m" in msg and "28.88 m" in msg and "metrics_mismatch" in msg
    assert e.value.line == text.splitlines().index(f'geometry = "{wide}"') + 1
    path.write_text(text.replace("[aircraft]\n", '[aircraft]\nmetrics_mismatch = "accept"\n'))
    assert read_scenario(path).sixdof.aircraft == "transport"
    path.write_text(text.replace("[aircraft]\n", '[aircraft]\nmetrics_mismatch = "maybe"\n'))
    with pytest.raises(InputError, match="'check' or 'accept'"):
        read_scenario(path)
    pm = (scenario_dir() / "flyable-tip.toml").read_text()
    path.write_text(pm.replace("[aircraft]\n", '[aircraft]\nmetrics_mismatch = "accept"\n'))
    with pytest.raises(InputError, match="needs a \\[sixdof\\] table"):
        read_scenario(path)


def test_host_carries_the_moments_to_aerorp():
    """Moments given about a point 1 m aft and 0.5 m above the transport's AERORP reach
    JSBSim about AERORP: M + d × F with d the body-axis vector AERORP → point; at AERORP
    itself (the built-in transport's lattice reference point) nothing is added."""
    import numpy as np

    from testbed.common.units import FT, LBF
    from testbed.flight.jsbsim_host import JSBSimHost

    host = JSBSimHost("transport")
    force, moment = np.array([1000.0, 200.0, -5000.0]), np.array([10.0, 20.0, 30.0])
    host.set_moment_reference(np.array([4.2115, 0.0, 0.0]))  # = AERORP
    host.set_loads(force, moment)
    got = [host.fdm[f"ext/aero/{k}-ftlbs"] * LBF * FT for k in "lmn"]
    assert got == pytest.approx(moment.tolist(), rel=1e-12)
    host.set_moment_reference(np.array([5.2115, 0.0, 0.5]))
    host.set_loads(force, moment)
    got = [host.fdm[f"ext/aero/{k}-ftlbs"] * LBF * FT for k in "lmn"]
    want = moment + np.cross([-1.0, 0.0, -0.5], force)
    assert got == pytest.approx(want.tolist(), rel=1e-12)


def test_scenario_places_the_deck(tmp_path):
    """[aircraft] length_unit and geometry_origin_m: the scenario's lattice is the deck's
    placed (origin + 0.0254 p for a deck in inches), the tip damage the same panels; a unit
    or origin that is not one is an error naming the key; an origin off an iYsym deck's
    plane of symmetry too."""
    import numpy as np

    from testbed.common.resources import scenario_dir
    from testbed.experiment.scenario import read_scenario
    from testbed.experiment.truth import lattice_and_damage

    text = (scenario_dir() / "flyable-tip.toml").read_text()
    base = tmp_path / "base.toml"
    base.write_text(text)
    placed = tmp_path / "placed.toml"
    placed.write_text(text.replace("[aircraft]\n", '[aircraft]\nlength_unit = "in"\n'
                                   "geometry_origin_m = [11.7, 0.0, -0.6]\n"))  # fmt: skip
    a, b = read_scenario(base), read_scenario(placed)
    assert b.placement == (IN, (11.7, 0.0, -0.6)) and a.placement == (1.0, (0.0, 0.0, 0.0))
    sa, da, _ = lattice_and_damage(a)
    sb, db, _ = lattice_and_damage(b)
    np.testing.assert_allclose(sb.lattice.rc, np.add((11.7, 0.0, -0.6), IN * sa.lattice.rc),
                               atol=1e-12)  # fmt: skip
    assert np.array_equal(da.removed, db.removed) and da.removed.size == 15
    for key, value, words in (("length_unit", '"yd"', "'m', 'ft', 'in'"),
                              ("geometry_origin_m", "[1, 2]", "three numbers"),
                              ("geometry_origin_m", '[1, "a", 3]', "three numbers")):  # fmt: skip
        placed.write_text(text.replace("[aircraft]\n", f"[aircraft]\n{key} = {value}\n"))
        with pytest.raises(InputError, match=words) as e:
            read_scenario(placed)
        assert e.value.line == text.splitlines().index("[aircraft]") + 2  # the key's line
    from conftest import DATA

    half = text.replace('geometry = "paper-wing"', f'geometry = "{DATA / "ysym_half.avl"}"')
    placed.write_text(half.replace("[aircraft]\n", "[aircraft]\ngeometry_origin_m = [0, 1, 0]\n"))
    with pytest.raises(InputError, match="image plane is y = 0"):
        read_scenario(placed)


def test_scenario_needs_the_controls_of_a_jsbsim_model(tmp_path):
    """[sixdof] aircraft = "737" (JSBSim's own model, found) without [sixdof.controls] is
    refused saying what is missing and pointing at the guide; a name found nowhere lists
    where it was looked for."""
    from testbed.common.resources import scenario_dir
    from testbed.experiment.scenario import read_scenario

    six = (scenario_dir() / "sixdof-tip.toml").read_text()
    assert 'aircraft = "transport"' in six
    path = tmp_path / "s.toml"
    path.write_text(six.replace('aircraft = "transport"', 'aircraft = "737"'))
    with pytest.raises(InputError) as e:
        read_scenario(path)
    assert "[sixdof.controls]" in str(e.value) and "docs/aircraft.md" in str(e.value)
    assert "737.xml" in str(e.value)
    assert e.value.line == six.splitlines().index('aircraft = "transport"') + 1
    path.write_text(six.replace('aircraft = "transport"', 'aircraft = "no-such-jet"'))
    with pytest.raises(InputError, match="no JSBSim model found .*jsbsim"):
        read_scenario(path)
