"""The AVL writer (testbed.vlm.avl_writer): every geometry read back from its written deck
gives the same lattice, and AVL 3.40 itself, run on the written transport deck
(tests/data/transport_written.avl, in tests/data/avl_reference.json), agrees with this
package on the TOML original."""

import json
import math

import numpy as np
import pytest
from conftest import AIRCRAFT, DATA

from testbed.vlm.avl_writer import avl_text, write_avl
from testbed.vlm.body import body_nodes
from testbed.vlm.lattice import build_lattice
from testbed.vlm.readers import load_geometry
from testbed.vlm.system import FlightCondition, VLMSystem

DECKS = sorted(p.name for p in DATA.glob("*.avl")) + ["paper-wing", "transport"]
ARRAYS = ("ra", "rb", "rv", "rc", "normal", "corners", "surface", "component", "strip",
          "chord_index", "image", "polar", "quarter_chord")  # fmt: skip


def _lattice_arrays(geom):
    la = build_lattice(geom)
    out = {k: getattr(la, k) for k in ARRAYS}
    out["controls"] = np.array([c.dnormal for c in la.controls]).reshape(-1)
    out["load"], out["albe"], out["wake"] = la.counts_load, la.sees_freestream, la.wake_closed
    return out


@pytest.mark.parametrize("name", DECKS)
def test_round_trip_gives_the_same_lattice(tmp_path, name):
    geom = load_geometry(DATA / name if name.endswith(".avl") else name)
    again = load_geometry(write_avl(geom, tmp_path / "w.avl"))
    a, b = _lattice_arrays(geom), _lattice_arrays(again)
    for k in a:
        assert a[k].shape == b[k].shape and np.allclose(a[k], b[k], rtol=0, atol=1e-12), k
    assert again.reference == geom.reference and again.symmetry == geom.symmetry
    assert [s.name for s in again.surfaces] == [s.name for s in geom.surfaces]
    for b0, b1 in zip(geom.bodies, again.bodies, strict=True):  # written to files beside
        for a, b in zip(body_nodes(b0), body_nodes(b1), strict=True):
            assert np.allclose(a, b, rtol=0, atol=1e-12)


def test_written_transport_deck_is_the_committed_one():
    """The deck AVL's reference was run on is what the writer writes today."""
    assert avl_text(load_geometry("transport")) == (DATA / "transport_written.avl").read_text()


def test_avl_on_the_written_deck_matches_the_toml_geometry():
    """AVL 3.40 reads the written deck and gives what this package gives on the TOML file
    (1e-6 relative, as the reference suite)."""
    cases = [c for c in json.loads((DATA / "avl_reference.json").read_text())["cases"]
             if c["geometry"] == "transport_written.avl"]  # fmt: skip
    assert len(cases) == 4
    s = VLMSystem(build_lattice(load_geometry(AIRCRAFT / "transport" / "transport-vlm.toml")))
    basis = s.solve_full()
    for c in cases:
        fc = FlightCondition(alpha=math.radians(c["alpha_deg"]), beta=math.radians(c["beta_deg"]),
                             pb2v=c["pb2v"], qc2v=c["qc2v"], rb2v=c["rb2v"],
                             controls=c["controls"], rate_axes="stability")  # fmt: skip
        co = s.coefficients(basis, fc)
        for ours, theirs in (("CL", "CL"), ("CY", "CY"), ("Cl", "Cl"), ("Cm", "Cm"),
                             ("Cn", "Cn"), ("CDi_trefftz", "CDff")):  # fmt: skip
            want = c["avl"][theirs]
            got = getattr(co, ours)
            assert abs(got - want) <= 1e-6 * abs(want) + 1e-9, (c["name"], ours, got, want)


def test_a_refined_surface_level_count_is_not_written():
    """refine_geometry splits the strips of a surface-level Nspan over several sections
    (b737.avl's wing): no AVL keyword lays them out, so writing it is an error naming the
    surface, not a deck with other strips."""
    from testbed.common.errors import GeometryError
    from testbed.vlm.geometry import refine_geometry

    fine = refine_geometry(load_geometry(AIRCRAFT / "b737" / "b737.avl"), 2, 1)
    with pytest.raises(GeometryError, match="surface 'Wing': its strips are split 2 ways"):
        avl_text(fine)
