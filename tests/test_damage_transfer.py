"""Geometric damage and its transfer between lattices of one airframe (docs/damage.md).

The expectations are derived by hand from the planforms: the paper wing and the
transport's wing have 20 equal strips of 14.44 / 20 = 0.722 m per side and 5 equal chordwise
panels; ids 1-100 are the left side (tip → root), 101-200 the right (root → tip), so coarse
id i sits on surface strip S = (i - 1) // 5 + 1, chordwise panel c = (i - 1) % 5 + 1. Refined
ks × kc, a coarse panel (S, c) becomes the fine strips ks(S - 1) + 1..ks S and chordwise
panels kc(c - 1) + 1..kc c, fine id (strip - 1) · 5 kc + chordwise.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import AIRCRAFT

from testbed.common.errors import DamageError, InputError
from testbed.damage.descriptions import (
    DamageRegion,
    Hole,
    PanelSet,
    TipLoss,
    damage_from_table,
    transfer,
)
from testbed.damage.panelset import format_panel_list, parse_panel_list
from testbed.vlm.geometry import Section, Surface, refine_geometry, validate_geometry
from testbed.vlm.lattice import build_lattice, panel_count
from testbed.vlm.readers import load_geometry

W = 14.44 / 20  # strip width of both wings, m
EDGE_17 = 17 * W  # inboard edge of the three outermost strips (18-20), 12.274 m

PAPER_TIP_RIGHT = "186-200"
PAPER_TIP_LEFT = "1-15"
PAPER_HOLE_RIGHT = "153,157-159,162-164,168"  # side strips 11-14 = surface strips 31-34
PAPER_HOLE_LEFT = "33,37-39,42-44,48"  # side strips 11-14 = surface strips 10, 9, 8, 7


def ids(text: str) -> list[int]:
    return [int(i) for i in parse_panel_list(text, None)]


def fine_ids(coarse: list[int], ks: int, kc: int, offset: int = 0, n_chord: int = 5) -> list[int]:
    """The hand rule of the module docstring, for a surface starting after ``offset`` ids."""
    out = []
    for i in coarse:
        s, c = divmod(i - 1 - offset, n_chord)
        for fs in range(ks * s + 1, ks * (s + 1) + 1):
            for fc in range(kc * c + 1, kc * (c + 1) + 1):
                out.append(offset * ks * kc + (fs - 1) * n_chord * kc + fc)
    return sorted(out)


def inside_quad(p: np.ndarray, quad: np.ndarray, tol: float = 1e-9) -> bool:
    """Point p inside (or on) the convex quadrilateral ``quad`` (4, 2), in the x–y plane."""
    for k in range(4):
        a, b = quad[k], quad[(k + 1) % 4]
        cross = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
        if cross * orientation(quad) < -tol:
            return False
    return True


def orientation(quad: np.ndarray) -> float:
    a, b, c = quad[0], quad[1], quad[2]
    return float(np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])))


def damage_toml(tmp_path, body: str):
    from testbed.common.tomlsource import TomlSource

    p = tmp_path / "d.toml"
    p.write_text("[damage]\n" + body)
    src = TomlSource.read(p)
    return src, src.data["damage"]


def area(lattice, zero_based) -> float:
    return float(lattice.area[np.asarray(zero_based)].sum())


@pytest.fixture(scope="module")
def transport():
    return build_lattice(load_geometry("transport"))


@pytest.fixture(scope="module")
def transport_fine():
    return build_lattice(refine_geometry(load_geometry("transport")))


@pytest.fixture(scope="module")
def paper():
    return build_lattice(load_geometry(AIRCRAFT / "paper-wing.toml"))


@pytest.fixture(scope="module")
def paper_3x1():
    return build_lattice(refine_geometry(load_geometry(AIRCRAFT / "paper-wing.toml"), 3, 1))


@pytest.fixture(scope="module")
def paper_other():
    """The paper wing panelled so that nothing nests: 30 equal strips a side (0.481 m),
    7 cosine-spaced chordwise panels."""
    g = load_geometry(AIRCRAFT / "paper-wing.toml")
    wing = g.surfaces[0]
    secs = (replace(wing.sections[0], n_span=30), wing.sections[1])
    return build_lattice(
        replace(g, surfaces=(replace(wing, sections=secs, n_chord=7, c_space=1.0),))
    )


# ---------------------------------------------------------------------------------------
# refine_geometry


def test_refine_multiplies_the_counts_and_keeps_the_rest():
    g = load_geometry("transport")
    f = refine_geometry(g, spanwise=2, chordwise=3)
    validate_geometry(f)
    assert "refined 2x spanwise, 3x chordwise" in f.title
    assert f.reference == g.reference and f.control_names == g.control_names
    wing, fwing = g.surfaces[0], f.surfaces[0]
    assert [s.n_span for s in fwing.sections] == [26, 12, 2, None]  # 13, 6, 1 per interval
    assert [s.s_space for s in fwing.sections] == [s.s_space for s in wing.sections]
    assert [s.le for s in fwing.sections] == [s.le for s in wing.sections]
    assert [s.n_chord for s in f.surfaces] == [15, 12, 12]  # 5, 4, 4 chordwise
    assert [s.c_space for s in f.surfaces] == [s.c_space for s in g.surfaces]
    # wing 2·20·5, tail 2·8·4, fin 8·4 = 296 coarse panels; 6 × as many
    assert panel_count(f) == 6 * 296
    assert build_lattice(f).n_panels == 6 * 296


def test_refine_a_surface_level_count():
    secs = (Section(le=(0.0, 0.0, 0.0), chord=1.0), Section(le=(0.0, 5.0, 0.0), chord=1.0))
    surf = Surface("Wing", secs, n_chord=3, n_span=7, s_space=1.0, y_duplicate=0.0)
    g = load_geometry(AIRCRAFT / "paper-wing.toml")
    g = replace(g, surfaces=(surf,))
    f = refine_geometry(g, 2, 1)
    assert (f.surfaces[0].n_span, f.surfaces[0].s_space, f.surfaces[0].n_chord) == (14, 1.0, 3)
    assert [s.n_span for s in f.surfaces[0].sections] == [None, None]
    assert build_lattice(f).n_panels == 2 * 14 * 3


def test_a_surface_level_count_over_sections_nests_when_refined():
    """One cosine Nspan over three sections (AVL's usual way; the node nearest each interior
    section snapped onto it): refined 2 x spanwise, each strip splits in two equal ones, so
    every coarse strip edge is a fine one and the tip's last two strips are the fine
    lattice's last four (doubling Nspan instead snaps afresh: a different cut)."""
    secs = (Section(le=(0.0, 0.0, 0.0), chord=2.0), Section(le=(0.3, 6.4, 0.0), chord=1.6),
            Section(le=(0.5, 9.9, 0.0), chord=1.2))  # fmt: skip
    surf = Surface("Wing", secs, n_chord=4, n_span=14, s_space=1.0, y_duplicate=0.0)
    g = replace(load_geometry(AIRCRAFT / "paper-wing.toml"), surfaces=(surf,))
    coarse = build_lattice(g)
    fine_geom = refine_geometry(g, 2, 1)
    assert fine_geom.surfaces[0].n_span == 14 and fine_geom.surfaces[0].span_subdivide == 2
    fine = build_lattice(fine_geom)
    assert fine.n_panels == panel_count(fine_geom) == 2 * coarse.n_panels

    def edges(lat):  # the right half's strip edges (y of the leading-edge corners)
        return np.unique(np.round(lat.corners[:, :, 1][lat.corners[:, :, 1] > 0], 9))

    assert np.isin(edges(coarse), edges(fine)).all()
    doubled = build_lattice(replace(g, surfaces=(replace(surf, n_span=28),)))
    assert not np.isin(edges(coarse), edges(doubled)).all()


def corner_set(lattice) -> np.ndarray:
    return np.unique(np.round(lattice.corners.reshape(-1, 3), 9), axis=0)


def test_equal_spacing_nests_the_coarse_edges_in_the_fine_lattice(transport, transport_fine):
    coarse, fine = corner_set(transport), corner_set(transport_fine)
    # every coarse strip edge and chordwise panel edge is a fine one: each coarse corner
    # is a fine corner
    hits = (np.abs(coarse[:, None, :] - fine[None, :, :]).max(axis=-1) < 1e-8).any(axis=1)
    assert hits.all()
    # and the fine lattice has its own edges in between (4 × the panels)
    assert fine.shape[0] > coarse.shape[0]


def test_cosine_chordwise_spacing_does_not_nest(paper):
    g = paper.geometry
    cos = replace(g, surfaces=(replace(g.surfaces[0], c_space=1.0),))
    coarse = corner_set(build_lattice(cos))
    fine = corner_set(build_lattice(refine_geometry(cos)))
    hits = (np.abs(coarse[:, None, :] - fine[None, :, :]).max(axis=-1) < 1e-8).any(axis=1)
    assert not hits.all()


@pytest.mark.parametrize(("spanwise", "chordwise"), [(0, 2), (2, -1), (1.5, 2), (True, 2),
                                                     (2, "2"), (2, None)])  # fmt: skip
def test_refine_rejects_bad_factors(spanwise, chordwise):
    with pytest.raises(InputError, match="expected an integer >= 1"):
        refine_geometry(load_geometry("transport"), spanwise, chordwise)


# ---------------------------------------------------------------------------------------
# transfer to a nested lattice


NESTED = [
    (TipLoss("Wing", "right", strips=3), PAPER_TIP_RIGHT),
    (TipLoss("Wing", "left", strips=3), PAPER_TIP_LEFT),
    (Hole("Wing", "right", centre_strip=12.5, centre_chord=3, size=1.5), PAPER_HOLE_RIGHT),
    (Hole("Wing", "left", centre_strip=12.5, centre_chord=3, size=1.5), PAPER_HOLE_LEFT),
]


def check_subdivides(coarse_la, coarse_removed, fine_la, fine_removed):
    """Same area, and each fine panel inside one of the removed coarse panels."""
    assert area(fine_la, fine_removed) == pytest.approx(area(coarse_la, coarse_removed), rel=1e-9)
    quads = coarse_la.corners[coarse_removed][:, :, :2]
    for i in fine_removed:
        corners = fine_la.corners[i][:, :2]
        assert any(all(inside_quad(p, q) for p in corners) for q in quads), i + 1


@pytest.mark.parametrize(("damage", "coarse"), NESTED, ids=lambda v: str(v)[:30])
def test_paper_damage_transfers_to_the_2x2_transport(transport, transport_fine, damage, coarse):
    d = damage.resolve(transport)
    assert format_panel_list(d.removed + 1) == coarse  # the transport's wing = the paper's
    fine = transfer(d, transport_fine)
    assert list(fine + 1) == fine_ids(ids(coarse), 2, 2)
    assert fine.size == 4 * d.size
    check_subdivides(transport, d.removed, transport_fine, fine)


@pytest.mark.parametrize(("damage", "coarse"), NESTED, ids=lambda v: str(v)[:30])
def test_paper_damage_transfers_to_the_3x1_paper_wing(paper, paper_3x1, damage, coarse):
    d = damage.resolve(paper)
    fine = transfer(d, paper_3x1)
    assert list(fine + 1) == fine_ids(ids(coarse), 3, 1)
    check_subdivides(paper, d.removed, paper_3x1, fine)


def test_transfer_back_to_the_coarse_lattice(transport, transport_fine):
    # the fine panels of the paper hole cover exactly the coarse hole again
    fine = PanelSet(tuple(fine_ids(ids(PAPER_HOLE_RIGHT), 2, 2))).resolve(transport_fine)
    assert format_panel_list(transfer(fine, transport) + 1) == PAPER_HOLE_RIGHT


def test_a_panel_set_on_several_surfaces_has_one_region_each(transport, transport_fine):
    # 150: right wing, strip 30, chordwise 5; 201: Htail's first panel (image tip strip, LE);
    # the tail has 4 chordwise panels and starts after the wing's 200 (800 fine) ids
    d = PanelSet("150,201").resolve(transport)
    assert [(r.surface, r.side) for r in d.regions] == [("Wing", "right"), ("Htail", "left")]
    assert isinstance(d.region, tuple)
    want = fine_ids([150], 2, 2) + fine_ids([201], 2, 2, offset=200, n_chord=4)
    assert list(transfer(d, transport_fine) + 1) == want == [589, 590, 599, 600, 801, 802, 809, 810]
    one = PanelSet("186-200").resolve(transport)
    assert isinstance(one.region, DamageRegion) and one.region.side == "right"


def test_a_fin_region_transfers(transport, transport_fine):
    # the fin (8 × 4, ids 265-296, unmirrored on the plane of symmetry): id 270 is strip 2,
    # chordwise 2; the fine fin follows 800 + 256 fine wing and tail ids
    d = PanelSet("270").resolve(transport)
    assert d.region.surface == "Fin"
    assert list(transfer(d, transport_fine) + 1) == fine_ids([270], 2, 2, offset=264, n_chord=4)


def test_the_fin_has_no_side(transport, tmp_path):
    """SPEC §4.9 ("the fin has no side"): a tip or hole on the fin given without a side is the
    one the fin has (either name gives the same panels), from Python and from a scenario's
    [damage]; on a mirrored surface a missing side is an error naming its two sides, at the
    table's line."""
    from testbed.common.resources import scenario_dir
    from testbed.experiment.scenario import read_scenario
    from testbed.experiment.truth import lattice_and_damage

    tip = TipLoss("Fin", None, strips=2).resolve(transport).removed
    assert list(tip + 1) == list(range(289, 297))  # its two top strips of 4 panels
    assert np.array_equal(tip, TipLoss("Fin", "left", strips=2).resolve(transport).removed)
    hole = Hole("Fin", None, centre_strip=4.0, centre_chord=2.0, size=1.0).resolve(transport)
    same = Hole("Fin", "right", centre_strip=4.0, centre_chord=2.0, size=1.0).resolve(transport)
    assert np.array_equal(hole.removed, same.removed) and hole.size > 0
    with pytest.raises(DamageError, match="surface 'Wing' has two sides: give side"):
        TipLoss("Wing", None, strips=2).resolve(transport)
    body = (scenario_dir() / "sixdof-tip.toml").read_text()
    start = body.index("[damage]")
    end = body.index("[", start + 1)
    path = tmp_path / "fin.toml"
    for surface in ("Fin", "Wing"):
        damage = f'[damage]\nkind = "tip"\nsurface = "{surface}"\nstrips = 2\nonset_s = 10.0\n\n'
        path.write_text(body[:start] + damage + body[end:])
        if surface == "Fin":
            _, resolved, _ = lattice_and_damage(read_scenario(path))
            assert np.array_equal(resolved.removed, tip)
        else:
            with pytest.raises(InputError, match="has two sides") as e:
                lattice_and_damage(read_scenario(path))
            assert e.value.line == body[:start].count("\n") + 1


@pytest.mark.parametrize("side", ["left", "right"])
def test_a_lost_control_reaches_the_truth_as_the_filters_panels(side):
    """A lost aileron on the six-DOF truth's 2 × 2 finer lattice: by default the filters'
    panels it moves (60–100 % of chord: the hinge at 75 % lies inside their fourth panel)
    carried over geometrically, four fine panels each, the same area; with
    ``truth_panels = "own"`` the panels the fine lattice's own aileron moves (70–100 %),
    three of the four (docs/damage.md, "A lost control on two lattices")."""
    from testbed.experiment.scenario import load_scenario
    from testbed.experiment.truth import _truth_lattice, lattice_and_damage

    table = {"kind": "control", "control": "aileron", "side": side, "onset_s": 10.0}
    got = {}
    for truth in ("carried", "own"):
        scn = load_scenario("sixdof-tip", {"damage": {**table, "truth_panels": truth}})
        system, damage, _ = lattice_and_damage(scn)
        fine, removed = _truth_lattice(scn, system, damage, None)
        got[truth] = removed
    coarse = damage.removed
    assert coarse.size == 12
    assert list(got["carried"] + 1) == fine_ids(list(coarse + 1), 2, 2)
    check_subdivides(system.lattice, coarse, fine.lattice, got["carried"])
    assert np.isin(got["own"], got["carried"]).all() and got["own"].size == 36


# ---------------------------------------------------------------------------------------
# transfer to a lattice that does not nest


def test_tip_loss_on_a_non_nested_lattice(paper, paper_other):
    d = TipLoss("Wing", "right", strips=3).resolve(paper)  # stations 12.274..14.44 m
    got = transfer(d, paper_other)
    # 30 strips of 0.48133 m: strip k's centre (k - 0.5) · 0.48133 is >= 12.274 m from k = 26
    # (its centre lies exactly on the coarse edge: a centre on a cell's lower edge is in);
    # right side = surface strips 31-60, so strips 56-60, 7 panels each: ids 386-420
    assert format_panel_list(got + 1) == "386-420"
    one_strip = area(paper, np.arange(180, 185))  # the coarse strip 17 (inboard of the tip)
    assert abs(area(paper_other, got) - area(paper, d.removed)) <= one_strip


def test_hole_on_a_non_nested_lattice(paper, paper_other):
    d = Hole("Wing", "right", centre_strip=12.5, centre_chord=3, size=1.5).resolve(paper)
    got = transfer(d, paper_other)
    assert got.size > 0
    one_strip = area(paper, np.arange(155, 160))  # coarse strip 32, across the hole
    assert abs(area(paper_other, got) - area(paper, d.removed)) <= one_strip
    # each target panel's centre (the mean of its corners) lies in a removed coarse panel
    quads = paper.corners[d.removed][:, :, :2]
    for i in got:
        centre = paper_other.corners[i].mean(axis=0)[:2]
        assert any(inside_quad(centre, q) for q in quads), i + 1


# ---------------------------------------------------------------------------------------
# geometric forms agree with the panel-unit forms


@pytest.mark.parametrize(("side", "want"), [("right", PAPER_TIP_RIGHT), ("left", PAPER_TIP_LEFT)])
def test_tip_station_at_the_strip_edge_is_the_three_strip_loss(paper, side, want):
    d = TipLoss("Wing", side, station_m=EDGE_17).resolve(paper)
    assert format_panel_list(d.removed + 1) == want
    np.testing.assert_array_equal(
        d.ordering, TipLoss("Wing", side, strips=3).resolve(paper).ordering
    )


def test_tip_station_ordering_and_strip_centres(paper, transport_fine):
    d = TipLoss("Wing", "right", station_m=EDGE_17).resolve(paper)
    assert list(d.ordering[:6] + 1) == [196, 197, 198, 199, 200, 191]  # tip strip, LE first
    assert d.ordering.size == 30  # twice the damage by default
    # strip 18's centre is at 17.5 · 0.722 = 12.635 m
    assert format_panel_list(TipLoss("Wing", "right", station_m=12.6).resolve(paper).removed + 1) \
        == "186-200"  # fmt: skip
    assert format_panel_list(TipLoss("Wing", "right", station_m=12.7).resolve(paper).removed + 1) \
        == "191-200"  # fmt: skip
    # the same station on the 2×2 transport: fine strips 75-80 of the right side
    fine = TipLoss("Wing", "right", station_m=EDGE_17).resolve(transport_fine)
    assert format_panel_list(fine.removed + 1) == "741-800"


def geometric_hole(side: str, shape: str = "diamond", half_strips: float = 1.5,
                   half_panels: float = 1.5) -> Hole:  # fmt: skip
    # the paper hole's centre: strip 12.5 = the edge between strips 12 and 13 (12 · 0.722 m),
    # chordwise 3 = the middle of the chord (0.5); a chordwise panel is 0.2 of the chord
    return Hole("Wing", side, shape=shape, centre_station_m=12 * W, centre_xc=0.5,
                half_span_m=half_strips * W, half_chord_xc=half_panels * 0.2)  # fmt: skip


@pytest.mark.parametrize(("side", "want"), [("right", PAPER_HOLE_RIGHT), ("left", PAPER_HOLE_LEFT)])
def test_geometric_hole_is_the_paper_hole(paper, side, want):
    d = geometric_hole(side).resolve(paper)
    assert format_panel_list(d.removed + 1) == want
    if side == "right":
        assert set(d.ordering[:2] + 1) == {158, 163}  # the two panels beside the centre
        assert set(d.ordering[:8] + 1) == set(ids(want))


def test_geometric_rectangle_is_the_index_rectangle(paper):
    # max(|Δs| / 0.722, |Δxc| / 0.2) <= 1: strips 12, 13 (0.5 away), chordwise 2-4
    # -> surface strips 32, 33: ids 157-159, 162-164 (the index rectangle of size 1 too)
    d = geometric_hole("right", "rectangle", 1.0, 1.0).resolve(paper)
    assert format_panel_list(d.removed + 1) == "157-159,162-164"
    index = Hole("Wing", "right", 12.5, 3, 1.0, shape="rectangle").resolve(paper)
    assert format_panel_list(index.removed + 1) == "157-159,162-164"


def test_geometric_forms_from_toml(tmp_path, paper):
    src, t = damage_toml(tmp_path, f'kind = "tip"\nsurface = "Wing"\nside = "left"\n'
                                   f"station_m = {EDGE_17!r}\n")  # fmt: skip
    assert format_panel_list(damage_from_table(src, t, "damage").resolve(paper).removed + 1) \
        == PAPER_TIP_LEFT  # fmt: skip
    src, t = damage_toml(tmp_path, f'kind = "hole"\nsurface = "Wing"\nside = "right"\n'
                                   f"centre_station_m = {12 * W!r}\ncentre_xc = 0.5\n"
                                   f"half_span_m = {1.5 * W!r}\nhalf_chord_xc = 0.3\n")  # fmt: skip
    assert format_panel_list(damage_from_table(src, t, "damage").resolve(paper).removed + 1) \
        == PAPER_HOLE_RIGHT  # fmt: skip


@pytest.mark.parametrize(
    ("body", "words"),
    [
        ('kind = "hole"\nsurface = "Wing"\nside = "right"\ncentre_strip = 12.5\ncentre_chord = 3\n'
         "size = 1.5\ncentre_station_m = 8.6\n", "not both"),
        ('kind = "hole"\nsurface = "Wing"\nside = "right"\ncentre_station_m = 8.6\n'
         "centre_xc = 0.5\nhalf_span_m = 1.0\n", "half_chord_xc missing"),
        ('kind = "tip"\nsurface = "Wing"\nside = "right"\nstrips = 3\nstation_m = 12.0\n',
         "exactly one of strips, span_fraction or station_m"),
    ],
)  # fmt: skip
def test_bad_geometric_toml_names_the_table(tmp_path, body, words):
    src, t = damage_toml(tmp_path, body)
    with pytest.raises(InputError, match=words) as e:
        damage_from_table(src, t, "damage")
    assert e.value.source is not None and e.value.line == 1, str(e.value)  # the [damage] line


def test_a_bad_truth_panels_names_its_line(tmp_path):
    src, t = damage_toml(tmp_path, 'kind = "control"\ncontrol = "aileron"\nside = "left"\n'
                                   'truth_panels = "fine"\n')  # fmt: skip
    with pytest.raises(InputError, match="truth_panels = 'fine': expected 'carried'") as e:
        damage_from_table(src, t, "damage")
    assert e.value.source is not None and e.value.line == 5, str(e.value)


# ---------------------------------------------------------------------------------------
# bad input


def test_transfer_to_a_lattice_without_the_surface(transport, paper):
    d = Hole("Htail", "right", centre_strip=4, centre_chord=2, size=1).resolve(transport)
    with pytest.raises(DamageError, match="cannot transfer.*unknown surface 'Htail'"):
        transfer(d, paper)


def test_a_region_too_small_for_the_target(transport, transport_fine):
    # fine 401 = right root strip (0..0.361 m), chord 0..0.1: the coarse panel 101's centre
    # (0.361 m, 0.1) lies on its upper edges, which belong to the next cells
    lone = PanelSet("401").resolve(transport_fine)
    with pytest.raises(DamageError, match="contains no panel centre of the target"):
        transfer(lone, transport)
    # the fine panel on the other side of that corner (strip 2, chordwise 2) has it
    assert list(transfer(PanelSet("412").resolve(transport_fine), transport) + 1) == [101]
    root = DamageRegion("Wing", "right", ((0.0, 0.3, 0.0, 1.0),))  # strip 1's centre: 0.361 m
    assert root.panels(transport).size == 0


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda: Hole("Wing", "right", 12.5, 3, 1.5, centre_station_m=8.6, centre_xc=0.5,
                      half_span_m=1.0, half_chord_xc=0.3), "not both"),
        (lambda: Hole("Wing", "right"), "give one form"),
        (lambda: Hole("Wing", "right", 12.5, 3), "size missing"),
        (lambda: Hole("Wing", "right", centre_station_m=8.6, centre_xc=0.5, half_span_m=1.0,
                      half_chord_xc=0.3, aspect=2.0), "aspect"),
        (lambda: TipLoss("Wing", "right", strips=3, station_m=12.0), "exactly one"),
        (lambda: TipLoss("Wing", "right"), "exactly one"),
        (lambda: DamageRegion("Wing", "right", ()), "no cells"),
        (lambda: DamageRegion("Wing", "right", ((1.0, 1.0, 0.0, 1.0),)), "s0 < s1"),
        (lambda: DamageRegion("Wing", "up", ((0.0, 1.0, 0.0, 1.0),)), "side 'up'"),
    ],
)  # fmt: skip
def test_bad_geometric_descriptions(make, words):
    with pytest.raises(DamageError, match=words):
        make()


@pytest.mark.parametrize(
    ("damage", "words"),
    [
        (TipLoss("Wing", "right", station_m=14.44), r"expected 0 <= station_m < 14\.44"),
        (TipLoss("Wing", "right", station_m=-1.0), "station_m"),
        (TipLoss("Wing", "right", station_m=14.2), "no strip centre"),  # tip centre 14.079 m
        (Hole("Wing", "right", centre_station_m=15.0, centre_xc=0.5, half_span_m=1.0,
              half_chord_xc=0.3), "outside"),
        (Hole("Wing", "right", centre_station_m=8.0, centre_xc=0.5, half_span_m=0.0,
              half_chord_xc=0.3), "positive half-sizes"),
        (Hole("Wing", "right", centre_station_m=8.0, centre_xc=0.5, half_span_m=1.0,
              half_chord_xc=0.3, max_size=0.5), "max_size"),
        (Hole("Wing", "right", centre_station_m=8.0, centre_xc=0.5, half_span_m=0.01,
              half_chord_xc=0.01), "no panel centre"),
    ],
)  # fmt: skip
def test_bad_geometric_damage_on_the_lattice(paper, damage, words):
    with pytest.raises(DamageError, match=words):
        damage.resolve(paper)
