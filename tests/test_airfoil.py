"""Camber lines as AVL builds them (testbed.vlm.airfoil; docs/vlm.md, "Camber lines").

References: SciPy's Akima interpolant (the same 1970 method AVL's AKIMA codes: slope
weights |m4 − m3|, |m2 − m1|, quadratic extrapolation of the end slopes), the NACA 4-digit
mean line's analytic slope, and invariances of AVL's construction (contour direction, scale
and offset of the coordinates). Agreement with AVL itself: the ``afile_wing`` cases of
tests/test_avl_reference.py (AFILE, an x/c range, a clockwise file, AIRFOIL inline).
"""

import math

import numpy as np
import pytest
from conftest import DATA, without_afile
from scipy.interpolate import Akima1DInterpolator

from testbed.common.errors import GeometryError
from testbed.vlm.airfoil import (
    airfoil_file_table,
    akima,
    camber_from_coordinates,
    naca4_table,
    read_airfoil_file,
)
from testbed.vlm.readers import load_geometry


def naca4_contour(code: str, n: int = 61) -> tuple[list[float], list[float]]:
    """Selig-order coordinates of a NACA 4-digit section (Abbott & von Doenhoff)."""
    m, p, t = int(code[0]) / 100, int(code[1]) / 10, int(code[2:]) / 100
    x = 0.5 * (1 - np.cos(np.linspace(0, math.pi, n)))
    yt = 5 * t * (0.2969 * np.sqrt(x) - 0.126 * x - 0.3516 * x**2 + 0.2843 * x**3 - 0.1015 * x**4)
    if m:
        yc = np.where(x < p, m / p**2 * (2 * p * x - x**2),
                      m / (1 - p) ** 2 * (1 - 2 * p + 2 * p * x - x**2))  # fmt: skip
        th = np.arctan(np.where(x < p, 2 * m / p**2 * (p - x), 2 * m / (1 - p) ** 2 * (p - x)))
    else:
        yc = th = np.zeros_like(x)
    xu, yu = x - yt * np.sin(th), yc + yt * np.cos(th)
    xl, yl = x + yt * np.sin(th), yc - yt * np.cos(th)
    return list(np.r_[xu[::-1], xl[1:]]), list(np.r_[yu[::-1], yl[1:]])


def test_akima_matches_scipy():
    rng = np.random.default_rng(7)
    x = np.sort(rng.uniform(0, 1, 30))
    y = np.sin(6 * x) + 0.3 * rng.standard_normal(30)
    xx = np.linspace(x[0], x[-1], 400)
    ref = Akima1DInterpolator(x, y)
    yy, slope = akima(x, y, xx)
    assert np.allclose(yy, ref(xx), rtol=0, atol=1e-12)
    assert np.allclose(slope, ref(xx, 1), rtol=0, atol=1e-10)


def test_naca_table_is_the_mean_line_slope():
    """At its 50 nodes the table is the analytic slope; between them Akima reproduces the
    piecewise-linear slope exactly except next to the kink at x = p."""
    t = naca4_table("4412")
    x = np.asarray(t.x)
    exact = np.where(x < 0.4, 0.04 / 0.16 * 2 * (0.4 - x), 0.04 / 0.36 * 2 * (0.4 - x))
    assert np.allclose(t.slope, exact, rtol=0, atol=1e-15)
    xc = np.linspace(0.0, 1.0, 301)
    far = np.abs(xc - 0.4) > 2.5 / 49
    analytic = np.where(xc < 0.4, 0.5 * (0.4 - xc), 0.04 / 0.36 * 2 * (0.4 - xc))
    assert np.allclose(t.slope_at(xc)[far], analytic[far], rtol=0, atol=1e-14)
    # and AVL's table rounds the kink off
    assert not np.allclose(t.slope_at(xc), analytic, rtol=0, atol=1e-6)


def test_naca_table_range_reads_part_of_the_line():
    """NACA X1 X2: chord fraction ξ reads the mean line at X1 + ξ (X2 − X1)."""
    t = naca4_table("2412", 0.2, 0.7)
    full = naca4_table("2412")
    xi = np.array([0.0, 0.5, 1.0])
    assert np.allclose(t.slope_at(xi), full.slope_at(0.2 + 0.5 * xi), rtol=0, atol=2e-4)
    assert t.slope_at(np.array([0.0]))[0] == pytest.approx(2 * 0.02 / 0.16 * (0.4 - 0.2), abs=1e-15)


def test_symmetric_coordinates_give_zero_camber():
    xs, ys = naca4_contour("0012")
    t = camber_from_coordinates(xs, ys)
    assert np.max(np.abs(t.slope)) < 1e-12


def test_coordinates_camber_close_to_the_mean_line():
    """From the NACA 2412 contour the mean line (halfway between the surfaces at equal x)
    is the analytic one to the thickness-rotation error, a few 1e-3 in slope."""
    t = camber_from_coordinates(*naca4_contour("2412", 81))
    x = np.array([0.2, 0.3, 0.5, 0.7, 0.9])
    analytic = np.where(x < 0.4, 0.25 * (0.4 - x), 0.02 / 0.36 * 2 * (0.4 - x))
    assert np.max(np.abs(t.slope_at(x) - analytic)) < 3e-3


def test_contour_direction_scale_and_offset_do_not_matter():
    xs, ys = naca4_contour("4415")
    t = camber_from_coordinates(xs, ys)
    rev = camber_from_coordinates(xs[::-1], ys[::-1])  # clockwise: reversed as AVL's READBL
    moved = camber_from_coordinates([2 * x + 0.7 for x in xs], [2 * y - 0.3 for y in ys])
    assert np.array_equal(t.slope, rev.slope)
    assert np.allclose(moved.slope, t.slope, rtol=0, atol=1e-9)
    # AVL's AIRFOIL takes the points as given: the mean of the two surfaces is the same
    inline = camber_from_coordinates(xs[::-1], ys[::-1], counter_clockwise_first=False)
    assert np.allclose(inline.slope, t.slope, rtol=0, atol=1e-12)


def test_airfoil_files(tmp_path):
    named = read_airfoil_file(DATA / "airfoils" / "naca4415.dat")
    plain = read_airfoil_file(DATA / "airfoils" / "naca2412_cw.dat")
    assert len(named[0]) == 121 and len(plain[0]) == 81
    t = airfoil_file_table(DATA / "airfoils" / "naca4415.dat", 0.0, 0.8)
    assert t.x_range == (0.0, 0.8) and t.contour is not None and len(t.slope) == 50

    def bad(text, words, line):
        p = tmp_path / "a.dat"
        p.write_text(text)
        with pytest.raises(GeometryError, match=words) as e:
            read_airfoil_file(p)
        assert e.value.line == line and str(p) in str(e.value)

    bad("NACA 0012\n17. 17.\n\n0 0\n0.5 0.06\n1 0\n", "Lednicer", 2)
    bad("name\n1 0\n0.5 0.1\n0 0\n0.5 -0.1\n1 0\n999 999\n1 0\n0.5 0\n", "second airfoil", 8)
    bad("name\n1 0\n0.5 zero\n", "not an x y pair", 3)
    bad("name\n1 0\n0.5 0.1\n0 0\n", "at least 4", None)


def test_afile_in_a_deck(tmp_path):
    """AFILE names resolve against the deck's folder (not the working directory); a missing
    file is an error on the file-name line, not AVL's silent flat plate."""
    g = load_geometry(DATA / "afile_wing.avl")
    tables = [s.camber_table for s in g.surfaces[0].sections]
    assert tables[0].source.endswith("naca4415.dat") and tables[1].x_range == (0.0, 0.8)
    assert tables[2].source.startswith("AIRFOIL at line")
    assert g.surfaces[1].sections[0].camber_table.source.endswith("naca 6409.dat")
    deck = (DATA / "afile_wing.avl").read_text()
    p = tmp_path / "moved.avl"
    p.write_text(deck)
    with pytest.raises(GeometryError, match="naca4415.dat' not found") as e:
        load_geometry(p)
    assert e.value.line == 17  # the line naming the file


def test_missing_airfoil_files_as_avl_reads_them(tmp_path):
    """``missing_airfoils = "zero-camber"``: an AFILE naming a file that is not there gives
    AVL 3.40's zero-camber section (ainput.f: "Using default zero-camber airfoil") — the
    lattice of the same deck with those AFILE lines removed, panel for panel, and the same
    loads; without the key it stays an error naming the line. A NACA line before the AFILE
    of the same section is overwritten, as in AVL (the reference drops both)."""
    from testbed.api import aero
    from testbed.vlm.lattice import build_lattice

    deck = (DATA / "afile_wing.avl").read_text()
    moved = tmp_path / "moved.avl"  # its airfoils/ folder is not next to it
    moved.write_text(deck)
    plain = tmp_path / "plain.avl"
    plain.write_text(without_afile(deck))
    with pytest.raises(GeometryError, match="not found") as e:
        load_geometry(moved)
    assert e.value.line == 17
    fallback = load_geometry(moved, missing_airfoils="zero-camber")
    reference = load_geometry(plain)
    a, b = build_lattice(fallback), build_lattice(reference)
    assert a.n_panels == b.n_panels == 8 * 24 + 6 * 14  # the deck's counts, both sides
    np.testing.assert_array_equal(a.normal, b.normal)
    np.testing.assert_array_equal(a.corners, b.corners)
    # the inline AIRFOIL keeps its camber; the files' sections are flat
    tip = fallback.surfaces[0].sections[2].camber_table
    assert tip is not None and tip.source.startswith("AIRFOIL at line")
    assert fallback.surfaces[0].sections[0].camber_table is None
    for kw in ({"alpha_deg": 4.0}, {"alpha_deg": 2.0, "beta_deg": 5.0, "pb2v": 0.05}):
        assert aero(fallback, **kw)["CL"] == aero(reference, **kw)["CL"]
        assert aero(fallback, **kw)["Cl"] == aero(reference, **kw)["Cl"]
    # with its airfoil files the deck is cambered: the fallback is not a no-op
    assert (
        aero(DATA / "afile_wing.avl", alpha_deg=4.0)["CL"]
        > aero(fallback, alpha_deg=4.0)["CL"] + 0.05
    )

    # a NACA line, then an AFILE whose file is missing, on one section: flat, as in AVL
    naca_then_missing = deck.replace("AFILE\nairfoils/naca4415.dat", "NACA\n4415\nAFILE\nnone.dat")
    p = tmp_path / "naca_then_missing.avl"
    p.write_text(naca_then_missing)
    q = tmp_path / "naca_then_missing_ref.avl"
    q.write_text(
        without_afile(naca_then_missing, also=("NACA",)).replace(
            "0.3  1.8  0.0  0.5  -2.0\n", "0.3  1.8  0.0  0.5  -2.0\nNACA\n0012\n"
        )
    )
    np.testing.assert_array_equal(
        build_lattice(load_geometry(p, missing_airfoils="zero-camber")).normal,
        build_lattice(load_geometry(q)).normal,
    )


@pytest.mark.parametrize("bad", ["zero_camber", "flat", "", "ERROR", 0, None])
def test_missing_airfoils_values(bad):
    """missing_airfoils takes "error" or "zero-camber" only: anything else is an error
    naming both choices, for either reader entry."""
    from testbed.common.errors import InputError
    from testbed.vlm.avl import read_avl

    with pytest.raises(InputError, match="expected one of 'error', 'zero-camber'"):
        load_geometry(DATA / "afile_wing.avl", missing_airfoils=bad)
    with pytest.raises(InputError, match="expected one of 'error', 'zero-camber'"):
        read_avl(DATA / "afile_wing.avl", missing_airfoils=bad)


def test_crossing_search_finds_what_every_pair_finds():
    """The contour check's sweep over x-overlapping segments finds the same first crossing
    (smallest j, then i) as testing every pair, on random polylines (some x-sorted), for
    any chunk size."""
    from testbed.vlm.airfoil import _first_crossing

    def every_pair(x, y, tol):
        def side(p, q, r):
            c = (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
            return 0 if abs(c) <= tol else (1 if c > 0 else -1)

        pts = list(zip(x, y, strict=True))
        for j in range(len(pts) - 1):
            for i in range(j - 1):
                a, b, c, d = pts[i], pts[i + 1], pts[j], pts[j + 1]
                if side(a, b, c) * side(a, b, d) < 0 and side(c, d, a) * side(c, d, b) < 0:
                    return (i, j)
        return None

    rng = np.random.default_rng(1)
    found = 0
    for trial in range(300):
        k = int(rng.integers(4, 40))
        x, y = rng.random(k), rng.random(k)
        if trial % 3 == 0:
            x = np.sort(x)
        expected = every_pair(x, y, 1e-12)
        assert _first_crossing(x, y, 1e-12, chunk=int(rng.integers(1, 50))) == expected
        found += expected is not None
    assert 100 < found < 300  # both outcomes exercised
