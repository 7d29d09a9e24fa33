"""Damage descriptions, the DVLM's panel groups, and the damaged-solution methods."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from testbed.common.errors import DamageError
from testbed.damage.descriptions import Hole, PanelSet, TipLoss
from testbed.damage.dvlm import MethodOptions, damaged_basis, damaged_solution
from testbed.damage.neighbourhood import neighbourhood
from testbed.damage.panelset import format_panel_list
from testbed.vlm.system import FlightCondition

FC = FlightCondition(alpha=math.radians(6), beta=math.radians(2), pb2v=0.02, qc2v=0.01)
KEYS = ("CL", "CD", "CY", "Cl", "Cm", "Cn", "CS", "CDi_trefftz")


def mask(n, idx):
    m = np.zeros(n, dtype=bool)
    m[idx] = True
    return m


def test_paper_tip_groups(paper_wing):
    la = paper_wing.lattice
    d = TipLoss("Wing", "right", strips=3).resolve(la)
    assert format_panel_list(d.removed + 1) == "186-200"
    g3 = neighbourhood(la, mask(200, d.removed), rings=2)
    assert format_panel_list(np.flatnonzero(g3) + 1) == "176-185"
    # growth from the tip inwards, leading edge first
    assert list(d.ordering[:6] + 1) == [196, 197, 198, 199, 200, 191]


def test_paper_hole_groups(paper_wing):
    la = paper_wing.lattice
    d = Hole("Wing", "right", centre_strip=12.5, centre_chord=3, size=1.5).resolve(la)
    assert format_panel_list(d.removed + 1) == "153,157-159,162-164,168"
    g3 = neighbourhood(la, mask(200, d.removed), rings=1)
    assert g3.sum() == 18
    # every neighbour touches the hole, diagonals included; none is damaged
    assert not (g3 & mask(200, d.removed)).any()
    assert set(d.ordering[:2] + 1) == {158, 163} and set(d.ordering[:8] + 1) == set(d.removed + 1)


def test_neighbourhood_crosses_the_mirror_plane(paper_wing):
    la = paper_wing.lattice
    g3 = neighbourhood(la, mask(200, [100]), rings=1)  # right root LE panel
    # strips 20 (ids 96-100, the left root strip), 21 and 22, chordwise 1-2
    assert set(np.flatnonzero(g3) + 1) == {96, 97, 102, 106, 107}


@pytest.mark.parametrize(
    ("damage", "words"),
    [
        (PanelSet((0, 5)), "outside 1..200"),
        (PanelSet(tuple(range(1, 201))), "every panel"),
        (TipLoss("Tail", "right", strips=2), "unknown surface 'Tail'"),
        (TipLoss("Wing", "up", strips=2), "side 'up'"),
        (TipLoss("Wing", "right", strips=25), "1..20"),
        (Hole("Wing", "right", 25, 3, 1.5), "outside"),
        (Hole("Wing", "right", 10, 7, 1.5), "outside"),
        (Hole("Wing", "right", 10, 3, 1.5, shape="star"), "shape"),
    ],
)
def test_bad_damage_is_a_clear_error(paper_wing, damage, words):
    with pytest.raises(DamageError, match=words):
        damage.resolve(paper_wing.lattice)


def test_theta_interpolation_rule(paper_wing):
    d = TipLoss("Wing", "right", strips=3).resolve(paper_wing.lattice)
    assert d.interpolation(7.25) == (7, 8, 0.25)
    assert d.interpolation(0.0) == (0, 1, 0.0)
    top = d.ordering.size
    assert d.interpolation(top) == (top - 1, top, 1.0)
    assert d.interpolation(-3) == (0, 1, 0.0)


def coeffs(system, keep, method, **kw):
    return system.coefficients(damaged_basis(system, keep, method, **kw), FC).as_dict()


removed_sets = st.lists(st.integers(0, 199), min_size=1, max_size=40, unique=True)


@settings(max_examples=25, deadline=None)
@given(removed_sets)
def test_exact_equals_full_for_any_damage(paper_wing, removed):
    s = paper_wing
    keep = s.keep_mask(np.array(removed))
    full = coeffs(s, keep, "full")
    exact = coeffs(s, keep, "exact")
    for k in KEYS:
        assert exact[k] == pytest.approx(full[k], rel=1e-10, abs=1e-13), k


@settings(max_examples=15, deadline=None)
@given(removed_sets)
def test_dvlm_with_everything_in_the_neighbourhood_is_full(paper_wing, removed):
    s = paper_wing
    keep = s.keep_mask(np.array(removed))
    full = coeffs(s, keep, "full")
    dvlm = coeffs(s, keep, "dvlm", group3=keep.copy())
    for k in KEYS:
        assert dvlm[k] == pytest.approx(full[k], rel=1e-10, abs=1e-13), k


def test_dvlm_sweeps_approach_full(paper_wing):
    s = paper_wing
    keep = s.keep_mask(np.arange(185, 200))
    full = coeffs(s, keep, "full")["CL"]
    clean = s.coefficients(s.solve_full(), FC).CL
    sweeps = (0, 1, 3, 10, 30, 100)
    err = [abs(coeffs(s, keep, "dvlm", rings=2, sweeps=k)["CL"] - full) for k in sweeps]
    assert all(a > b for a, b in zip(err, err[1:], strict=False))
    # block Gauss–Seidel on the damaged system converges to its solution: after 100 sweeps
    # the CL error is round-off compared with the damage increment
    assert err[-1] < 1e-9 * abs(full - clean)


def test_gradient_matches_finite_differences(paper_wing):
    s = paper_wing
    keep = s.keep_mask(np.array([152, 156, 157, 158, 161, 162, 163, 167]))
    b = s.solve_full(keep)
    gamma = b.G @ s.unknowns(FC)
    panels = np.array([147, 148, 160, 175, 20])
    grad = s.coefficient_gradient(b, FC, panels)
    h = 1e-6 * np.abs(gamma).max()
    for k, j in enumerate(panels):
        gp, gm = gamma.copy(), gamma.copy()
        gp[j] += h
        gm[j] -= h
        cp = s.coefficients(b, FC, gamma=gp).as_dict()
        cm = s.coefficients(b, FC, gamma=gm).as_dict()
        for key in ("CL", "CD", "CS", "CY", "Cl", "Cm", "Cn"):
            fd = (cp[key] - cm[key]) / (2 * h)
            # central differences of a quadratic are exact up to round-off
            assert grad[key][k] == pytest.approx(fd, rel=1e-6, abs=1e-9), (key, j)


@pytest.mark.parametrize(
    "opts",
    [MethodOptions("full"), MethodOptions("exact"), MethodOptions("update"),
     MethodOptions("dvlm", 1, 0), MethodOptions("dvlm", 2, 3)],
    ids=["full", "exact", "update", "dvlm", "dvlm-sweeps"],
)  # fmt: skip
def test_single_condition_solution_equals_basis(paper_wing, opts):
    # one flight condition without a basis (with the O(N m) velocity updates) must give the
    # same loads as the basis built for all conditions
    s = paper_wing
    keep = s.keep_mask(np.array([152, 156, 157, 158, 161, 162, 163, 167]))
    gamma, vind = damaged_solution(s, keep, FC, opts)
    np.testing.assert_allclose(vind, s.induced(gamma), rtol=1e-10, atol=1e-13)
    one = s.coefficients_of(gamma, FC, vind).as_dict()
    basis = s.coefficients(damaged_basis(s, keep, opts.method, opts.rings, opts.sweeps), FC)
    for k in KEYS:
        assert one[k] == pytest.approx(basis.as_dict()[k], rel=1e-10, abs=1e-13), k


def damage_toml(tmp_path, body):
    from testbed.common.tomlsource import TomlSource

    p = tmp_path / "d.toml"
    p.write_text("[damage]\n" + body)
    src = TomlSource.read(p)
    return src, src.data["damage"]


def test_damage_from_toml(tmp_path, paper_wing):
    from testbed.damage.descriptions import damage_from_table

    la = paper_wing.lattice
    src, t = damage_toml(
        tmp_path,
        'kind = "hole"\nsurface = "Wing"\nside = "right"\ncentre_strip = 12.5\n'
        "centre_chord = 3\nsize = 1.5\n",
    )
    d = damage_from_table(src, t, "damage").resolve(la)
    assert format_panel_list(d.removed + 1) == "153,157-159,162-164,168"
    src, t = damage_toml(tmp_path, 'kind = "panels"\nids = "186-200"\n')
    assert damage_from_table(src, t, "damage").resolve(la).size == 15
    # ids are checked against the lattice they land on, with its own panel range
    src, t = damage_toml(tmp_path, 'kind = "panels"\nids = "190-201"\n')
    with pytest.raises(DamageError, match=r"panel id 201 is outside 1\.\.200"):
        damage_from_table(src, t, "damage").resolve(la)


@pytest.mark.parametrize(
    ("body", "line", "words"),
    [
        ('kind = "crack"\n', 2, "damage kind"),
        ('kind = "tip"\nsurface = "Wing"\nside = "right"\nstrip = 3\n', 5, "unknown key"),
        ('kind = "panels"\nids = "0-4"\n', 3, "ids start at 1"),
        ('kind = "tip"\nsurface = "Wing"\nside = "right"\nstrips = "3"\n', 5, "expected int"),
    ],
)
def test_bad_damage_toml_names_the_line(tmp_path, body, line, words):
    from testbed.common.errors import InputError
    from testbed.damage.descriptions import damage_from_table

    src, t = damage_toml(tmp_path, body)
    with pytest.raises(InputError) as e:
        damage_from_table(src, t, "damage")
    assert words in str(e.value)
    assert e.value.line == line, str(e.value)


def test_dilation_matches_scipy():
    """The neighbourhood's dilation (numpy, so the damage layer imports no scipy.ndimage)
    equals scipy's binary_dilation with a (2k + 1)² square on random masks."""
    from scipy.ndimage import binary_dilation

    from testbed.damage.neighbourhood import dilate

    rng = np.random.default_rng(0)
    for _ in range(100):
        mask = rng.random((int(rng.integers(1, 30)), int(rng.integers(1, 8)))) < 0.1
        k = int(rng.integers(1, 4))
        ref = binary_dilation(mask, structure=np.ones((2 * k + 1, 2 * k + 1), dtype=bool))
        assert np.array_equal(dilate(mask, k), ref)


@settings(max_examples=25, deadline=None)
@given(removed_sets)
def test_update_equals_full_for_any_damage(paper_wing, removed):
    # the low-rank update of the undamaged LU factors against a fresh LU of the damaged
    # system, the whole basis (measured ≤ 1e-15 of the largest entry)
    s = paper_wing
    keep = s.keep_mask(np.array(removed))
    full, update = (damaged_basis(s, keep, m) for m in ("full", "update"))
    for name in ("G", "WG", "Q", "L"):
        a, b = getattr(update, name), getattr(full, name)
        assert np.abs(a - b).max() <= 1e-14 * np.abs(b).max(), name
    assert not update.G[~keep].any()


@pytest.mark.parametrize("scenario", ["sixdof-tip", "sixdof-hole"])
def test_truth_damage_by_update_equals_fresh_solve(scenario):
    """The six-DOF truth's damaged configuration (1184 panels) by the low-rank update of
    the undamaged factors equals a fresh LU of the damaged system to 1e-12 of the largest
    entry (measured ≤ 1e-15 in G and Q, 5e-15 in WG)."""
    from testbed.experiment.scenario import load_scenario
    from testbed.experiment.truth import _truth_lattice, lattice_and_damage

    scn = load_scenario(scenario)
    system, damage, _ = lattice_and_damage(scn)
    fine, removed = _truth_lattice(scn, system, damage, None)
    assert fine.n == 1184 and removed.size > 0
    assert fine._mirror_pays  # its load forms by the mirror blocks (VLMSystem._mirror_blocks)
    keep = fine.keep_mask(removed)
    update = damaged_basis(fine, keep, "update")
    fine.basis_cache.clear()
    full = damaged_basis(fine, keep, "full")
    for name, measured in (("G", 1e-15), ("WG", 5e-15), ("Q", 1e-15), ("L", 1e-15)):
        a, b = getattr(update, name), getattr(full, name)
        err = np.abs(a - b).max() / np.abs(b).max()
        assert err <= 1e-12 and err <= 20 * measured, (name, err)
