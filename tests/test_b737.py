"""The third-party pair b737-tip (docs/aircraft.md, "A third-party pair"): JSBSim's own 737
on AVL 3.40's own sample deck b737.avl with its airfoil file a1.dat, both shipped as AVL
distributes them; the metrics check that refuses the pair until it is confirmed; the
``[aircraft] missing_airfoils`` key that reads a deck whose airfoil file is not there as
AVL 3.40 does; and a short flight."""

import hashlib

import numpy as np
import pytest
from conftest import without_afile

from testbed.common.errors import GeometryError, InputError
from testbed.common.resources import aircraft_dir, scenario_dir
from testbed.experiment.scenario import read_scenario
from testbed.experiment.truth import shared_system
from testbed.vlm.readers import load_geometry

B737 = aircraft_dir() / "b737"


def test_the_deck_and_its_airfoil_are_avls_unmodified():
    """b737.avl and a1.dat are the files of AVL 3.40's runs/ folder, byte for byte: their
    SHA-256 are the ones aircraft/b737/NOTICE states; the deck reads a1.dat on each of its
    7 wing sections (camber from the file, not a flat plate) and has AVL's 1505 panels."""
    notice = (B737 / "NOTICE").read_text()
    for name in ("b737.avl", "a1.dat"):
        digest = hashlib.sha256((B737 / name).read_bytes()).hexdigest()
        assert f"{digest}  {name}" in notice, name
    assert "GPL" in notice and (B737 / "COPYING").read_text().count("GNU GENERAL PUBLIC") >= 1
    g = load_geometry(B737 / "b737.avl")
    wing = g.surfaces[0]
    assert wing.name == "Wing" and len(wing.sections) == 7
    assert all(s.camber_table.source.endswith("a1.dat") for s in wing.sections)
    assert len(g.surfaces) == 7  # wing, stab, fin, the fuselage's three surfaces, nacelle
    from testbed.vlm.lattice import build_lattice

    assert build_lattice(g).n_panels == 1505  # README's AVL agreement table, AVL's count


def _b737_text() -> str:
    return (scenario_dir() / "b737-tip.toml").read_text()


def test_the_pair_is_refused_until_confirmed(tmp_path):
    """The deck's 113 ft span against the 737 model's 94.7 ft (+19 %): without
    metrics_mismatch the scenario is an error naming both spans; with the key (as
    b737-tip has it) it is read, its deck placed in feet on the model."""
    text = _b737_text()
    line = 'metrics_mismatch = "accept"\n'
    assert line in text
    path = tmp_path / "s.toml"
    path.write_text(text.replace(line, "").replace('"b737/b737.avl"', f'"{B737 / "b737.avl"}"'))
    with pytest.raises(InputError) as e:
        read_scenario(path)
    msg = str(e.value)
    assert "34.44 m" in msg and "28.86 m" in msg and "+19 %" in msg and "metrics_mismatch" in msg
    scn = read_scenario(scenario_dir() / "b737-tip.toml")
    assert scn.sixdof.aircraft == "737" and scn.placement[0] == pytest.approx(0.3048)
    assert scn.missing_airfoils == "error"


@pytest.mark.parametrize("held", ["100.0", "-1e300"])
def test_a_held_deflection_beyond_90_deg_is_an_error_at_its_control(tmp_path, held):
    """[sixdof.controls] flap = { held_deg = 100 }: an error at the flap's line (before:
    read, then the trim failed with 'no trim … max residual inf', naming no key)."""
    text = _b737_text().replace('"b737/b737.avl"', f'"{B737 / "b737.avl"}"')
    old = "flap = { held_deg = 0.0 }"
    path = tmp_path / "s.toml"
    path.write_text(text.replace(old, f"flap = {{ held_deg = {held} }}"))
    with pytest.raises(InputError) as e:
        read_scenario(path)
    words = f"control 'flap': held_deg = {float(held):g}: expected a deflection of -90..90 deg"
    assert words in str(e.value), str(e.value)
    assert e.value.line == text[: text.index(old)].count("\n") + 1


def test_a_scenario_reads_the_deck_without_its_airfoil_as_avl_does(tmp_path):
    """b737.avl alone (a1.dat not beside it): the scenario is an error naming the deck's
    first AFILE file-name line (49); with ``[aircraft] missing_airfoils =
    "zero-camber"`` it is AVL 3.40's zero-camber wing — the lattice of the deck with its
    AFILE lines removed, panel for panel, refined too; another value is an error naming the
    key's line."""
    deck = tmp_path / "b737.avl"
    deck.write_text((B737 / "b737.avl").read_text())
    plain = tmp_path / "plain.avl"
    plain.write_text(without_afile(deck.read_text()))
    text = _b737_text().replace('"b737/b737.avl"', f'"{deck}"')
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(GeometryError, match="a1.dat' not found") as e:
        read_scenario(path)
    assert e.value.line == 49 and e.value.source == str(deck)
    key = '[aircraft]\nmissing_airfoils = "zero-camber"\n'
    path.write_text(text.replace("[aircraft]\n", key))
    scn = read_scenario(path)
    assert scn.missing_airfoils == "zero-camber"
    for refine in ((1, 1), (2, 2)):
        a = shared_system(scn.geometry, refine, None, scn.placement, scn.missing_airfoils)
        b = shared_system(plain, refine, None, scn.placement)
        np.testing.assert_array_equal(a.lattice.normal, b.lattice.normal)
        np.testing.assert_array_equal(a.lattice.corners, b.lattice.corners)
    # with a1.dat the wing is cambered: the fallback is not the deck as AVL ships it
    with_file = shared_system(B737 / "b737.avl", (1, 1), None, scn.placement)
    flat = shared_system(plain, (1, 1), None, scn.placement)
    assert np.abs(with_file.lattice.normal - flat.lattice.normal).max() > 0.01
    for bad in ('"zero_camber"', '"flat"', "true"):
        bad_text = text.replace("[aircraft]\n", f"[aircraft]\nmissing_airfoils = {bad}\n")
        path.write_text(bad_text)
        with pytest.raises(InputError, match="missing_airfoils") as e:
            read_scenario(path)
        assert e.value.line == bad_text.splitlines().index(f"missing_airfoils = {bad}") + 1


@pytest.mark.slow
def test_the_pair_flies_the_loss():
    """16 s of b737-tip (the wing outboard of y = 47 ft lost at 10 s): completed; trimmed at
    Mach 0.78, 35,000 ft at α 0.560°, throttle 0.632, elevator 0.502° (measured, on the
    truth's lattice with its strips nested in the deck's); φ within 0.5° from the onset + 5 s
    (0.58° in 40 s); F3's θ within 1.5 panels of the 96 lost (measured 96.76 in 40 s: the
    truth's lattice, 2 x 2 finer, loses 2.9 % more lift with the same area, docs/aircraft.md,
    "A third-party pair")."""
    from testbed.experiment.simulate import simulate

    s = simulate("b737-tip", duration=16.0, plots=False).summary
    assert s["status"] == "completed", s.get("reason")
    assert s["trim"]["alpha_deg"] == pytest.approx(0.560, abs=0.01)
    assert s["trim"]["throttle"] == pytest.approx(0.632, abs=0.005)
    assert s["trim"]["deflections_deg"]["elevator"] == pytest.approx(0.502, abs=0.01)
    assert s["trim"]["deflections_deg"]["slat"] == 0.0 == s["trim"]["deflections_deg"]["flap"]
    assert s["tracking"]["max_abs_phi_error_deg_from_onset_plus_5s"] < 0.5
    f3 = s["filters"]["F3"]
    assert f3["theta_true"] == 96.0 and abs(f3["theta_final"] - 96.0) < 1.5


@pytest.mark.slow
def test_envelope_and_export_of_the_pair(tmp_path):
    """The envelope of b737-tip (true airspeed at 35,000 ft): the wing's stall speed
    undamaged 128.96 m/s, damaged 143.71 m/s (measured; the strips inboard of the cut reach
    c_l,max first); export-jsbsim writes the model with its own surface properties, the
    held slat and flap not tabulated."""
    import testbed as tb
    from testbed.experiment.export import export_scenario
    from testbed.experiment.scenario import load_scenario

    study = tb.flight_envelope("b737-tip")
    v0, v1 = study.undamaged.points.v_min, study.damaged.points.v_min
    assert v0 == pytest.approx(128.96, abs=0.5) and v1 == pytest.approx(143.71, abs=0.5)
    assert study.damaged.points.v_min_limit == "stall"
    ex = export_scenario(load_scenario("b737-tip"), tmp_path)
    text = ex.xml.read_text()
    assert "fcs/left-aileron-pos-rad" in text and "fcs/rudder-pos-rad" in text
    assert "flap" not in ex.tables.control and "slat" not in ex.tables.control
