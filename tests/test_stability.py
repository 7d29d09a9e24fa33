"""Stability derivatives (AVL's ST set) against AVL 3.40 itself.

``tests/data/avl_stability.json``: AVL 3.40's own stability derivatives (pyavl-wrapper,
``scripts/make_avl_reference.py``) on 11 conditions of 9 geometries — a flat swept wing, a
cranked cambered wing in sideslip, an aileron wing, the wing–tail–fin configuration (two
conditions), translated, mirrored panels, a wing–tail–fin in ground effect with CDp in
sideslip, a wing with airfoil files, a wing–tail with bodies at Mach 0.3 in sideslip and a
wing with CDCL polars (two conditions, one beyond stall), where the set reproduces AVL's
own linearisation of the body and profile-drag terms — with control derivatives from central
differences of AVL's totals (the exact derivatives: the set's ``exact`` key) and AVL's
neutral point. Tolerance 1e-6 relative (1e-8 absolute for derivatives that vanish by
symmetry): the worst measured is 1.0e-7 (CDa in ground effect: the VLM's ~1e-8 and the α
central difference's truncation).

``tests/data/avl_st.json``: what the AVL 3.40 program itself prints (ST and SB in its
machine-readable format, ``scripts/avl_st_reference.py``) on 16 conditions of 12 geometries,
controls deflected in four, both image planes in one: every column of ST, the control
columns as AVL linearises them (body-axis Cl, Cn; CDff, e; CD from SB). Same tolerance.
"""

import json
import math
import re

import pytest
from conftest import DATA

from testbed.api import aero
from testbed.vlm.lattice import build_lattice
from testbed.vlm.readers import load_geometry
from testbed.vlm.stability import stability_axis_control_moments, stability_derivatives
from testbed.vlm.system import VLMSystem

REF = json.loads((DATA / "avl_stability.json").read_text())["cases"]
ST = json.loads((DATA / "avl_st.json").read_text())["cases"]


@pytest.mark.parametrize(
    "case", REF, ids=lambda c: f"{c['geometry']}-a{c['alpha_deg']:g}b{c['beta_deg']:g}"
)
def test_matches_avl_st(case):
    s = VLMSystem(build_lattice(load_geometry(DATA / case["geometry"])))
    ours = stability_derivatives(s, s.solve_full(), math.radians(case["alpha_deg"]),
                                 math.radians(case["beta_deg"]))  # fmt: skip
    assert ours["controls"] == case["controls"]
    # the reference's control columns: central differences of AVL's totals, Cl and Cn
    # about the stability axes — the exact derivatives, rotated
    exact = dict(ours["exact"])
    exact.update(stability_axis_control_moments(exact, math.radians(case["alpha_deg"])))
    for key, want in case["avl"].items():
        got = exact[key] if re.fullmatch(r"C[A-Za-z]d\d+", key) else ours[key]
        assert abs(got - want) <= 1e-6 * abs(want) + 1e-8, (key, got, want)


@pytest.mark.parametrize(
    "case",
    ST,
    ids=lambda c: (
        f"{c['geometry']}-a{c['alpha_deg']:g}b{c['beta_deg']:g}"
        + "".join(f"-{k}{v:g}" for k, v in c["deflections"].items())
    ),
)
def test_matches_avl_program_st(case):
    """Every column AVL 3.40's ST prints, the control columns as AVL linearises them."""
    s = VLMSystem(build_lattice(load_geometry(DATA / case["geometry"])))
    ours = stability_derivatives(s, s.solve_full(), math.radians(case["alpha_deg"]),
                                 math.radians(case["beta_deg"]),
                                 controls=case["deflections"])  # fmt: skip
    assert ours["controls"] == case["controls"]
    assert len(case["st"]) >= 26
    for key, want in case["st"].items():
        got = ours[key]
        assert abs(got - want) <= 1e-6 * abs(want) + 1e-8, (key, got, want)


def test_control_columns_differ_from_exact():
    """AVL's control derivatives are not the exact ones (the induced velocity's sensitivity
    is left out): on the wing–tail–fin at α 3° the rudder's Cl differs by 6.2e-3 relative,
    the elevator's CD by 0.18 (measured), and the exact set matches the central differences
    of the loads at ±2°."""
    case = next(c for c in ST if c["geometry"] == "wing_tail.avl")
    s = VLMSystem(build_lattice(load_geometry(DATA / case["geometry"])))
    basis = s.solve_full()
    a = math.radians(case["alpha_deg"])
    d = stability_derivatives(s, basis, a)
    assert d["Cld2"] / d["exact"]["Cld2"] - 1.0 == pytest.approx(6.19e-3, rel=1e-2)
    assert d["CDd1"] / d["exact"]["CDd1"] - 1.0 == pytest.approx(0.184, rel=1e-2)
    assert d["CDffd1"] == d["exact"]["CDffd1"]  # AVL's Trefftz sensitivity is exact here
    from testbed.vlm.system import FlightCondition

    up = s.coefficients(basis, FlightCondition(alpha=a, controls={"elevator": 2.0}))
    dn = s.coefficients(basis, FlightCondition(alpha=a, controls={"elevator": -2.0}))
    assert d["exact"]["CLd1"] == pytest.approx((up.CL - dn.CL) / 4.0, rel=1e-9)
    assert d["exact"]["Cmd1"] == pytest.approx((up.Cm - dn.Cm) / 4.0, rel=1e-9)


def test_aero_derivatives_key():
    """aero(..., derivatives=True) carries the set (JSON-ready)."""
    case = REF[3]
    out = aero(DATA / case["geometry"], alpha_deg=case["alpha_deg"], derivatives=True)
    d = out["derivatives"]
    assert d["CLa"] == pytest.approx(case["avl"]["CLa"], rel=1e-6)
    assert d["Xnp"] == pytest.approx(case["avl"]["Xnp"], rel=1e-6)
    json.dumps(out)
