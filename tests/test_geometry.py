"""Geometry readers, panel numbering (docs/conventions.md) and bad-input errors."""

import math

import numpy as np
import pytest
from conftest import AIRCRAFT

from testbed.common.errors import GeometryError, InputError
from testbed.vlm.lattice import build_lattice, chordwise_spacing, spanwise_spacing
from testbed.vlm.readers import load_geometry


@pytest.fixture(scope="module")
def lattices():
    return [build_lattice(load_geometry(AIRCRAFT / f"paper-wing.{ext}")) for ext in ("toml", "avl")]


def test_avl_and_toml_readers_give_identical_lattices(lattices):
    a, b = lattices
    for name in ("ra", "rb", "rv", "rc", "normal", "corners", "area", "strip", "chord_index"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.geometry.reference == b.geometry.reference


def test_paper_wing_dimensions(lattices):
    la = lattices[0]
    ref = la.geometry.reference
    assert la.n_panels == 200
    # planform area from the panels = trapezoid area b/2 (cr + ct) = 108.8054 m²
    assert la.area.sum() == pytest.approx(14.44 * (5.796 + 1.739), rel=1e-12)
    lam = 1.739 / 5.796
    mac = 2 / 3 * 5.796 * (1 + lam + lam**2) / (1 + lam)
    assert ref.chord == pytest.approx(mac, abs=1e-6)
    # quarter-chord sweep 25°: tip quarter chord vs root quarter chord
    x_qc_tip = 7.747733 + 1.739 / 4
    assert math.degrees(math.atan((x_qc_tip - 5.796 / 4) / 14.44)) == pytest.approx(25, abs=1e-5)


def test_panel_numbering_follows_spec(lattices):
    la = lattices[0]
    y = la.centroid[:, 1]
    # left tip → right tip strip by strip, 5 chordwise panels LE → TE within a strip
    assert np.all(y[:100] < 0) and np.all(y[100:] > 0)
    strip_y = y.reshape(40, 5)[:, 0]
    assert np.all(np.diff(strip_y) > 0)
    x = la.centroid[:, 0].reshape(40, 5)
    assert np.all(np.diff(x, axis=1) > 0)
    # panel 101 is the right root's leading-edge panel, 200 the right tip's trailing edge
    assert la.strip_in_surface[100] == 21 and la.chord_index[100] == 1
    np.testing.assert_allclose(la.corners[199, :, 1], [13.718, 14.44, 14.44, 13.718], atol=1e-12)
    assert la.chord_index[199] == 5
    # paper case 1: ids 186-200 are the 3 outermost right strips
    assert set(la.strip_in_surface[185:200]) == {38, 39, 40}


def test_equal_spacing_is_quarter_three_quarter_rule():
    e, v, c = chordwise_spacing(4, 0.0)
    np.testing.assert_allclose(e, [0, 0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(v, e[:-1] + 0.25 * 0.25)
    np.testing.assert_allclose(c, e[:-1] + 0.75 * 0.25)
    edges, cp = spanwise_spacing(4, 0.0)
    np.testing.assert_allclose(edges, [0, 0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(cp, [0.125, 0.375, 0.625, 0.875])


def test_cosine_spacing_bunches_at_both_ends():
    edges, cp = spanwise_spacing(10, 1.0)
    d = np.diff(edges)
    assert d[0] < d[4] and d[-1] < d[5]
    np.testing.assert_allclose(d, d[::-1], atol=1e-14)
    assert np.all((edges[:-1] < cp) & (cp < edges[1:]))
    e, v, c = chordwise_spacing(6, 1.0)
    assert np.all((e[:-1] < v) & (v < c) & (c < e[1:]))


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


AVL_HEAD = "t\n0.0\n0 0 0\n1 1 2\n0 0 0\n"


def test_avl_unknown_keyword_names_file_and_line(tmp_path):
    p = write(tmp_path, "w.avl", AVL_HEAD + "SURFACE\nW\n2 0\nFOOBAR\n")
    with pytest.raises(GeometryError) as e:
        load_geometry(p)
    assert e.value.line == 9 and "FOOBAR" in str(e.value) and str(p) in str(e.value)


@pytest.mark.parametrize(
    ("body", "line", "words"),
    [
        ("SURFACE\nW\n2 0\nSECTION\n0 0 0 x 0 4 0\n", 10, "not a number"),
        ("SURFACE\nW\n2 0\nSECTION\n0 0 0 1 nan 4 0\n", 10, "not finite"),
        ("SURFACE\nW\n2 0\nSECTION\n0 0 0 1 0 4 0\nAFILE\nx.dat\n", 12, "not found"),
        ("SURFACE\nW\n2 0\nSECTION\n0 0 0 1 0 4 0\nNACA\n23012\n", 12, "4 digits"),
        ("SURFACE\nW\n2 0\nSECTION\n0 0 0 -1 0 4 0\n", 10, "chord"),
        ("SURFACE\nW\n2 0\nSECTION\n0 0 0 1 0 4\n", 10, "Sspace"),
        ("SURFACE\nW\n2 0\nCDCL\n0 0.01 0 0.02 1 0.03\n", 10, "must differ"),
        ("SURFACE\nW\n2 0\nBODY\nF\n10 1\n", 9, "no BFILE"),
        ("SURFACE\nW\n2 0\nBODY\nF\n10 1\nBSEC\n0 0 0 1\n", 12, "BSEC"),
        ("SURFACE\nW\n2 0\nBODY\nF\n10 1\nBFILE\nnone.dat\n", 13, "not found"),
        ("SURFACE\nW\n2 0\nBODY\nF\n10 1\nANGLE\n2\n", 12, "no effect"),
        ("SURFACE\nW\n2 0 -1 1\nSECTION\n0 0 0 1 0 4 0\n", 8, "expected >= 0"),
    ],
)
def test_avl_malformed_lines(tmp_path, body, line, words):
    with pytest.raises(GeometryError) as e:
        load_geometry(write(tmp_path, "w.avl", AVL_HEAD + body))
    assert e.value.line == line, str(e.value)
    assert words in str(e.value)


def test_avl_surface_nspan_zero_means_not_given(tmp_path):
    """AVL reads a surface-level Nspan of 0 as "not given" (amake.f: the sections' counts),
    as AVL's own hers-gp10.avl writes it: the same lattice as without it."""
    wing = "SECTION\n0 0 0 1 0 5 1\nSECTION\n0.2 2 0 0.6 0\n"
    given = load_geometry(write(tmp_path, "a.avl", AVL_HEAD + "SURFACE\nW\n3 1.0 0 -2.0\n" + wing))
    absent = load_geometry(write(tmp_path, "b.avl", AVL_HEAD + "SURFACE\nW\n3 1.0\n" + wing))
    la, lb = build_lattice(given), build_lattice(absent)
    assert la.n_panels == lb.n_panels == 15
    np.testing.assert_array_equal(la.rc, lb.rc)


def test_avl_symmetry_flags(tmp_path):
    """The header's iYsym iZsym Zsym become the geometry's image planes (their loads:
    tests/test_avl_reference.py); a value other than -1, 0, 1 and YDUPLICATE 0.0 with
    iYsym ≠ 0 (AVL stops on it) are errors naming the line. mirror_y_symmetry turns
    iYsym = 1 into the whole aircraft and refuses what has no whole aircraft."""
    from testbed.vlm.geometry import Symmetry, mirror_y_symmetry

    wing = "SURFACE\nW\n2 0\nSECTION\n0 0 0 1 0 4 0\nSECTION\n0 5 0 1 0\n"
    fin = "SURFACE\nFin\n2 0\nSECTION\n0 0 0 1 0 4 0\nSECTION\n0 0 3 1 0\n"
    g = load_geometry(write(tmp_path, "h.avl", "t\n0\n1 -1 -0.5\n1 1 1\n0 0 0\n" + wing))
    assert g.symmetry == Symmetry(1, -1, -0.5) and g.surfaces[0].y_duplicate is None
    m = mirror_y_symmetry(g)
    assert m.symmetry == Symmetry(0, -1, -0.5) and m.surfaces[0].y_duplicate == 0.0
    for header, body, line, words in (
        ("2 0 0", wing, 3, "iYsym"),
        ("0 3 0", wing, 3, "iZsym"),
        ("1 0 0", wing.replace("2 0\n", "2 0\nYDUPLICATE\n0\n"), 6, "redundant"),
    ):  # fmt: skip
        with pytest.raises(GeometryError, match=words) as e:
            load_geometry(write(tmp_path, "s.avl", f"t\n0\n{header}\n1 1 1\n0 0 0\n" + body))
        assert e.value.line == line, (header, str(e.value))
    for header, body, words in (("-1 0 0", wing, "antisymmetric"), ("1 0 0", fin, "y = 0")):
        g = load_geometry(write(tmp_path, "m.avl", f"t\n0\n{header}\n1 1 1\n0 0 0\n" + body))
        with pytest.raises(GeometryError, match=words):
            mirror_y_symmetry(g)


def test_avl_single_section_surface_refused(tmp_path):
    p = write(tmp_path, "w.avl", AVL_HEAD + "SURFACE\nW\n2 0\nSECTION\n0 0 0 1 0 4 0\n")
    with pytest.raises(GeometryError, match="at least 2"):
        load_geometry(p)


TOML = """title = "w"
[reference]
area_m2 = 2.0
chord_m = 1.0
span_m = 2.0
[[surface]]
name = "W"
chordwise = { panels = 2 }
[[surface.section]]
le_m = [0.0, 0.0, 0.0]
chord_m = 1.0
spanwise = { panels = 3 }
[[surface.section]]
le_m = [0.0, 1.0, 0.0]
chord_m = 1.0
"""


def test_toml_minimal_reads(tmp_path):
    la = build_lattice(load_geometry(write(tmp_path, "w.toml", TOML)))
    assert la.n_panels == 6


@pytest.mark.parametrize(
    ("old", "new", "line", "words"),
    [
        ("chord_m = 1.0\nspan_m", "chord_m = 1.0\nspam = 3\nspan_m", 5, "unknown key 'spam'"),
        ('name = "W"', "name = 3", 7, "expected str"),
        ("panels = 3", "panels = 0", 12, "expected >= 1"),
        ("[0.0, 1.0, 0.0]", "[0.0, 1.0]", 14, "three finite numbers"),
        ("area_m2 = 2.0", "area_m2 = nan", 3, "finite"),
        ("chord_m = 1.0\nspanwise", "chord_m = -1.0\nspanwise", 11, "chord_m = -1.0"),
        ("{ panels = 3 }", '{ panels = 3, spacing = "wavy" }', 12, "spacing"),
    ],
)
def test_toml_errors_name_the_line(tmp_path, old, new, line, words):
    text = TOML.replace(old, new, 1)
    assert text != TOML
    with pytest.raises(GeometryError) as e:
        load_geometry(write(tmp_path, "w.toml", text))
    assert e.value.line == line, str(e.value)
    assert words in str(e.value)


def test_toml_syntax_error_has_line(tmp_path):
    with pytest.raises(GeometryError) as e:
        load_geometry(write(tmp_path, "w.toml", TOML + "oops = = 1\n"))
    assert e.value.line == 16


def test_missing_file_and_unknown_extension(tmp_path):
    with pytest.raises(GeometryError, match="not found"):
        load_geometry(tmp_path / "nope.avl")
    with pytest.raises(GeometryError, match="extension"):
        load_geometry(write(tmp_path, "w.xml", "x"))


def test_avl_default_components_count_images(tmp_path):
    """AVL numbers surfaces as it builds them, a YDUPLICATE image included, and a surface's
    default component is its number (ainput.f: LSCOMP(ISURF) = ISURF): after a duplicated
    wing (1, its image 2) the next surface is 3, and an explicit COMPONENT 2 joins neither."""
    sec = "SECTION\n0 0 0 1 0 4 0\nSECTION\n0 5 0 1 0\n"
    body = ("SURFACE\nWing\n2 0\nYDUPLICATE\n0\n" + sec + "SURFACE\nTail\n2 0\n" + sec
            + "SURFACE\nOther\n2 0\nCOMPONENT\n2\n" + sec)  # fmt: skip
    g = load_geometry(write(tmp_path, "c.avl", AVL_HEAD + body))
    assert [s.component for s in g.surfaces] == [1, 3, 2]


def _design_wing(tmp_path, dinc0=0.0, dinc1=0.0, g0="1.0", g1="1.0"):
    root = f"SECTION\n0 0 0 2.4 {2.0 + dinc0} 10 1.0\nDESIGN\ntwist {g0}\n"
    tip = f"SECTION\n1.5 11 0.5 1.2 {-1.0 + dinc1}\nDESIGN\ntwist {g1}\n"
    body = "SURFACE\nW\n5 1.0\nYDUPLICATE\n0\n" + root + tip
    return load_geometry(write(tmp_path, "d.avl", AVL_HEAD + body))


def test_avl_design_variables(tmp_path):
    """DESIGN: a variable with equal weights on every section turns every strip by weight ×
    value exactly (the chord vectors all rotate); with unequal weights the strips turn by
    AVL's linearisation, the derivative of the chord-weighted incidence interpolation
    (checked against central differences of the lattice with the section incidences moved).
    Unset values are 0; an unknown name is an error."""
    from dataclasses import replace

    from testbed.vlm.lattice import build_lattice

    def theta(g):
        return build_lattice(g).normal  # the normals carry the incidence (AVL ENCALC)

    uniform = _design_wing(tmp_path)
    shifted = _design_wing(tmp_path, 2 * 1.5, 2 * 1.5)
    assert uniform.design_names == ("twist",)
    turned = theta(replace(uniform, design_values={"twist": 3.0}))
    assert np.allclose(turned, theta(shifted), atol=1e-12)
    assert np.allclose(theta(uniform), theta(_design_wing(tmp_path, 0.0, 0.0)), atol=0)

    g = _design_wing(tmp_path, g0="1.0", g1="-1.5")
    eps = 1e-4
    plus = theta(_design_wing(tmp_path, eps, -1.5 * eps, "1.0", "-1.5"))
    minus = theta(_design_wing(tmp_path, -eps, 1.5 * eps, "1.0", "-1.5"))
    slope = (plus - minus) / (2 * eps)  # per degree of the variable
    # a small value: the normals are the linear rotation to second order (~1e-10)
    moved = theta(replace(g, design_values={"twist": 1e-3})) - theta(g)
    assert np.max(np.abs(moved - 1e-3 * slope)) < 1e-4 * np.max(np.abs(moved))
    with pytest.raises(InputError, match="design variable 'flap'"):
        replace(g, design_values={"flap": 1.0})


@pytest.mark.parametrize(
    "deck", ["wing_tail.avl", "body_wing.avl", "ground_effect.avl", "ysym_half.avl"]
)
def test_place_geometry_moves_and_scales_without_changing_coefficients(deck):
    """A deck placed in another frame (feet → metres, an origin): every lattice point is
    origin + 0.3048 p, the areas × 0.3048², the coefficients at a condition with sideslip,
    rates and a control the same (measured ≤ 2e-13 relative)."""
    from conftest import DATA

    from testbed.common.units import FT
    from testbed.vlm.geometry import place_geometry
    from testbed.vlm.system import FlightCondition, VLMSystem

    geom = load_geometry(DATA / deck)
    origin = (11.7, 0.0, -0.6)
    moved = place_geometry(geom, FT, origin)
    la, lb = build_lattice(geom), build_lattice(moved)
    np.testing.assert_allclose(lb.rc, np.add(origin, FT * la.rc), rtol=0, atol=1e-12)
    np.testing.assert_allclose(lb.area, FT**2 * la.area, rtol=1e-12)
    sa, sb = VLMSystem(la), VLMSystem(lb)
    names = [c.name for c in la.controls]
    fc = FlightCondition(alpha=0.07, beta=0.05, pb2v=0.02, qc2v=0.01, rb2v=-0.02,
                         controls={names[0]: 3.0} if names else {})  # fmt: skip
    ca = sa.coefficients(sa.solve_full(), fc).as_dict()
    cb = sb.coefficients(sb.solve_full(), fc).as_dict()
    for k, v in ca.items():
        assert cb[k] == pytest.approx(v, rel=1e-12, abs=1e-14), k


def test_place_geometry_keeps_the_image_plane():
    """An origin off y = 0 would move AVL's y image plane off the model's symmetry plane:
    refused; the identity returns the geometry itself."""
    from conftest import DATA

    from testbed.vlm.geometry import place_geometry

    geom = load_geometry(DATA / "ysym_half.avl")
    assert place_geometry(geom) is geom
    with pytest.raises(InputError, match="image plane is y = 0"):
        place_geometry(geom, 1.0, (0.0, 1.0, 0.0))
    with pytest.raises(InputError, match="positive"):
        place_geometry(geom, 0.0)
