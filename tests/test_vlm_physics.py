"""The VLM against analytic results and textbook examples, and its symmetry properties."""

import dataclasses
import math

import numpy as np
import pytest
from conftest import elliptic_wing, straight_wing

from testbed.vlm.lattice import build_lattice
from testbed.vlm.system import FlightCondition, VLMSystem


def cl_alpha(geom, alpha_deg=1.0):
    s = VLMSystem(build_lattice(geom))
    a = math.radians(alpha_deg)
    return s.coefficients(s.solve_full(), FlightCondition(alpha=a)).CL / a


def test_bertin_example_four_by_one():
    # Bertin, Aerodynamics for Engineers, VLM example: AR 5, 45° swept untapered wing,
    # 4 spanwise x 1 chordwise horseshoes per semispan: CL_alpha = 0.0601 /deg = 3.443 /rad.
    # 0.1 %: the book's four-digit rounding.
    got = cl_alpha(straight_wing(5.0, 1.0, 45.0, 4, 1))
    assert got == pytest.approx(3.443, rel=1e-3)


def test_bertin_wing_refined_converges_near_3_2():
    # Bertin: refining the lattice converges to about 3.2 /rad; successive refinements
    # must approach monotonically and the finest must lie within 1 % of 3.2.
    vals = [cl_alpha(straight_wing(5.0, 1.0, 45.0, 4 * k, k)) for k in (1, 2, 4, 8)]
    assert all(d < 0 for d in np.diff(vals))
    assert vals[-1] == pytest.approx(3.2, rel=1e-2)


def test_elliptic_wing_induced_drag_is_cl2_over_pi_ar():
    # Prandtl: an elliptic load gives CDi = CL²/(π AR), e = 1. With 20 sections x 4 cosine
    # strips per semispan the discretisation error is ~0.1 %; allow 0.5 %.
    geom = elliptic_wing(20, 4)
    s = VLMSystem(build_lattice(geom))
    c = s.coefficients(s.solve_full(), FlightCondition(alpha=math.radians(4)))
    ar = geom.reference.span**2 / geom.reference.area
    assert c.CDi_trefftz == pytest.approx(c.CL_trefftz**2 / (math.pi * ar), rel=5e-3)
    assert c.e_span == pytest.approx(1.0, abs=5e-3)


def test_symmetric_wing_has_no_lateral_loads(paper_wing):
    c = paper_wing.coefficients(paper_wing.solve_full(), FlightCondition(alpha=0.1))
    for v in (c.CY, c.Cl, c.Cn, c.CS, c.CY_trefftz):
        assert abs(v) < 1e-12


def test_lift_linear_in_alpha_at_small_angles(paper_wing):
    b = paper_wing.solve_full()
    cl = [paper_wing.coefficients(b, FlightCondition(alpha=math.radians(a))).CL for a in (0, 1, 2)]
    assert abs(cl[0]) < 1e-14
    # CL ∝ sin α up to O(α²) terms from the induced x-velocity: 0.1 % at 2°
    assert cl[2] == pytest.approx(2 * cl[1], rel=1e-3)


def test_mirrored_damage_flips_lateral_signs(paper_wing):
    s = paper_wing
    fc = FlightCondition(alpha=math.radians(5))
    right = s.coefficients(s.solve_full(s.keep_mask(np.arange(185, 200))), fc)
    left = s.coefficients(s.solve_full(s.keep_mask(np.arange(0, 15))), fc)
    assert right.CL == pytest.approx(left.CL, rel=1e-12)
    assert right.CD == pytest.approx(left.CD, rel=1e-12)
    assert right.Cm == pytest.approx(left.Cm, rel=1e-12)
    for k in ("CY", "Cl", "Cn"):
        a, b = getattr(right, k), getattr(left, k)
        assert a == pytest.approx(-b, rel=1e-10)
        assert abs(a) > 1e-6
    # losing the right tip at positive lift rolls the aircraft right (right wing down)
    assert right.Cl > 0


def test_removing_panels_lowers_lift(paper_wing):
    s = paper_wing
    fc = FlightCondition(alpha=math.radians(6))
    clean = s.coefficients(s.solve_full(), fc).CL
    for removed in (np.arange(185, 200), np.array([152, 156, 157, 158, 161, 162, 163, 167])):
        assert s.coefficients(s.solve_full(s.keep_mask(removed)), fc).CL < clean


def test_rate_damping_signs(paper_wing):
    s = paper_wing
    b = s.solve_full()
    base = s.coefficients(b, FlightCondition(alpha=math.radians(4)))
    roll = s.coefficients(b, FlightCondition(alpha=math.radians(4), pb2v=0.05))
    pitch = s.coefficients(b, FlightCondition(alpha=math.radians(4), qc2v=0.05))
    yaw = s.coefficients(b, FlightCondition(alpha=math.radians(4), rb2v=0.05))
    assert roll.Cl < 0  # roll damping: right wing going down sees more lift
    assert pitch.CL > base.CL  # nose-up rate raises the incidence of panels aft of the ref
    assert pitch.Cm < base.Cm  # pitch damping about the MAC quarter chord
    assert yaw.Cl > 0  # yaw to the right speeds up the left wing: rolls right
    # A yaw rate moves the air in the plane of a flat planar wing: no normal-wash, so the
    # circulation, hence the x and y forces and Cn, are unchanged (Γ linear, KJ exact).
    assert yaw.Cn == pytest.approx(base.Cn, abs=1e-14)
    np.testing.assert_allclose(
        b.G @ s.unknowns(FlightCondition(alpha=math.radians(4), rb2v=0.05)),
        b.G @ s.unknowns(FlightCondition(alpha=math.radians(4))),
        atol=1e-15,
    )


def test_sideslip_on_swept_wing_gives_stable_dihedral_effect(paper_wing):
    s = paper_wing
    c = s.coefficients(s.solve_full(), FlightCondition(alpha=math.radians(5), beta=0.05))
    assert c.Cl < 0  # Cl_beta < 0: sweep's effective dihedral


def test_rates_in_stability_axes_match_rotated_body_rates(paper_wing):
    s = paper_wing
    b = s.solve_full()
    a = math.radians(8)
    st = s.coefficients(b, FlightCondition(alpha=a, pb2v=0.03, rb2v=-0.01, rate_axes="stability"))
    p = 0.03 * math.cos(a) + 0.01 * math.sin(a)
    r = 0.03 * math.sin(a) - 0.01 * math.cos(a)
    bo = s.coefficients(b, FlightCondition(alpha=a, pb2v=p, rb2v=r))
    assert st.Cl == pytest.approx(bo.Cl, rel=1e-12)
    assert st.Cn == pytest.approx(bo.Cn, rel=1e-12)


def test_trefftz_lift_matches_near_field_on_planar_wing(paper_wing):
    # Kutta–Joukowski in the near and far field: same lift to the lattice's x-velocity
    # effects (measured 0.2 %); 0.5 % bound.
    c = paper_wing.coefficients(paper_wing.solve_full(), FlightCondition(alpha=math.radians(6)))
    assert c.CL_trefftz == pytest.approx(c.CL, rel=5e-3)


def test_quadratic_form_loads_equal_panel_by_panel_sum(paper_wing):
    # The O(nz²) fast path and the direct Kutta–Joukowski sum are the same force model.
    s = paper_wing
    b = s.solve_full(s.keep_mask(np.array([152, 156, 157, 158, 161, 162, 163, 167])))
    fc = FlightCondition(alpha=0.12, beta=-0.05, pb2v=0.02, qc2v=-0.01, rb2v=0.03)
    fast = s.coefficients(b, fc).as_dict()
    slow = s.coefficients(b, fc, gamma=b.G @ s.unknowns(fc)).as_dict()
    for k, v in fast.items():
        assert v == pytest.approx(slow[k], rel=1e-10, abs=1e-14), k


def test_crossflow_blocks_on_wing_tail_and_fin(transport_system):
    """The load forms' cross-flow velocities (the two components normal to each bound
    vortex, from surface blocks without the exactly zero ones) equal the full induced
    velocities projected on the bound frames, and the forms equal the panel-by-panel
    Kutta–Joukowski sum with controls and rates on a damaged wing + tail + fin."""
    s = transport_system
    keep = s.keep_mask(np.arange(40, 52))
    b = s.solve_full(keep)
    frames = s._bound_frames
    np.testing.assert_allclose(np.einsum("nca,na->nc", frames, s.bound), 0.0, atol=1e-15)
    np.testing.assert_allclose(np.einsum("nca,nda->ncd", frames, frames),
                               np.broadcast_to(np.eye(2), (s.n, 2, 2)), atol=1e-15)  # fmt: skip
    ref = np.einsum("nca,anw->cnw", frames, s.induced_basis(b.G))
    got = s.crossflow_basis(b.G)
    assert np.abs(got - ref).max() <= 1e-14 * np.abs(ref).max()
    # the planar wing's and tail's own in-plane fields are exactly zero and left out
    held = sum(m.shape[0] * m.shape[1] for *_, m, _ in s._crossflow_blocks)
    assert held <= 0.5 * 3 * s.n**2  # measured 0.495 of the full field's entries
    # the lattice is mirror-symmetric (below MIRROR_PANELS, so the loads take the direct
    # blocks): its halves' (anti)symmetric parts give the same components from a quarter
    live = np.flatnonzero(b.G.any(axis=0))
    mirrored = s._mirror_crossflow(np.ascontiguousarray(b.G[:, live].T)).transpose(0, 2, 1)
    assert np.abs(mirrored - ref[:, :, live]).max() <= 1e-14 * np.abs(ref).max()  # 1.8e-15
    held = sum(m.size for *_, m in s._mirror_blocks[4])
    assert held <= 0.26 * 3 * s.n**2  # measured 0.249 of the full field's entries
    fc = FlightCondition(alpha=0.1, beta=0.04, pb2v=0.02, qc2v=-0.01, rb2v=0.03,
                         controls={"aileron": 3.0, "elevator": -2.0, "rudder": 4.0})  # fmt: skip
    fast = s.coefficients(b, fc).as_dict()
    slow = s.coefficients(b, fc, gamma=b.G @ s.unknowns(fc)).as_dict()
    for k, v in fast.items():
        assert v == pytest.approx(slow[k], rel=1e-10, abs=1e-14), k


def test_mirror_map_of_the_transport_lattice(transport_system):
    """The mirror symmetry the cross-flow blocks use: each panel's image π(i) about y = 0
    (the fin's panels their own, with the horseshoe's sense σ = −1; the halves' σ = +1), and
    the induced velocities obey w(x_π(i); π(j)) = σ_j S w(x_i; j), S = diag(1, −1, 1), to
    round-off (measured 2e-16 of the largest entry)."""
    s = transport_system
    pi, sigma, _ = s._mirror
    index = np.arange(s.n)
    assert np.array_equal(pi[pi], index)
    fin = s.lattice.surface == 2
    assert np.array_equal(pi == index, fin)
    assert np.all(sigma[fin] == -1.0) and np.all(sigma[~fin] == 1.0)
    w = s.wv_src  # w[j, :, i]: at x_i from panel j
    image = w[pi][:, :, pi] * (sigma[:, None, None] * np.array([1.0, -1.0, 1.0])[:, None])
    assert np.abs(image - w).max() <= 1e-15 * np.abs(w).max()


def test_crossflow_without_mirror_symmetry():
    """A lattice without the mirror symmetry (a half wing with no image) takes the direct
    blocks, equal to the projected induced velocities."""
    half = straight_wing(10.0, 1.0, 20.0, 8, 4)
    surface = dataclasses.replace(half.surfaces[0], y_duplicate=None)
    s = VLMSystem(build_lattice(dataclasses.replace(half, surfaces=(surface,))))
    assert s._mirror is None
    g = s.solve_full().G
    ref = np.einsum("nca,anw->cnw", s._bound_frames, s.induced_basis(g))
    got = s.crossflow_basis(g)
    assert np.abs(got - ref).max() <= 1e-15 * np.abs(ref).max()  # measured 1e-16


def test_body_coefficients_fast_path_matches(paper_wing):
    s = paper_wing
    b = s.solve_full(s.keep_mask(np.arange(185, 200)))
    fc = FlightCondition(alpha=0.08, beta=0.03, pb2v=0.01, qc2v=0.02, rb2v=-0.01)
    cf, cm = s.body_coefficients(b, fc)
    c = s.coefficients(b, fc)
    np.testing.assert_allclose(cf, [c.CX, c.CY, c.CZ], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(cm, [c.Cl, c.Cm, c.Cn], rtol=1e-12, atol=1e-15)


def _with_symmetry(geom, **kw):
    from dataclasses import replace

    from testbed.vlm.geometry import Symmetry

    return replace(geom, symmetry=Symmetry(**kw))


def test_y_image_equals_the_mirrored_wing_in_symmetric_flight(paper_wing):
    """iYsym = 1 on the right half (image vortices, loads doubled) gives the whole wing's
    loads at α and pitch rate — the image is the mirror's field exactly."""
    from dataclasses import replace

    geom = paper_wing.lattice.geometry
    half = replace(geom, surfaces=tuple(replace(s, y_duplicate=None) for s in geom.surfaces))
    img = VLMSystem(build_lattice(_with_symmetry(half, iy=1)))
    whole = paper_wing
    for fc in (FlightCondition(alpha=0.07), FlightCondition(alpha=0.05, qc2v=0.04)):
        a = img.coefficients(img.solve_full(), fc)
        b = whole.coefficients(whole.solve_full(), fc)
        for k in ("CL", "CX", "CZ", "Cm", "CDi_trefftz", "CL_trefftz"):
            assert getattr(a, k) == pytest.approx(getattr(b, k), rel=1e-10), k


def test_ground_plane_has_no_normal_flow_and_raises_lift(paper_wing):
    """iZsym = 1: on the plane z = Zsym the induced normal velocity vanishes (the image's
    purpose); near the ground lift rises and induced drag falls at fixed α, and far from it
    the free-air loads return."""
    from testbed.vlm.influence import Cores, horseshoe_velocities

    fc = FlightCondition(alpha=math.radians(4.0))
    free = paper_wing
    paper_wing = free.lattice.geometry
    c0 = free.coefficients(free.solve_full(), fc)
    near = VLMSystem(build_lattice(_with_symmetry(paper_wing, iz=1, z_plane=-2.0)))
    gamma = near.solve_full().G @ near.unknowns(fc)
    la = near.lattice
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(-5, 30, 40), rng.uniform(-20, 20, 40), np.full(40, -2.0)])
    cores = Cores.none(40, la.n_panels)
    w = np.zeros(40)
    for sign, ra, rb in [(1.0, la.ra, la.rb), *near._image_vortices()]:
        w += sign * np.einsum("j,ji->i", gamma, horseshoe_velocities(pts, ra, rb, cores)[:, 2])
    w_real = np.einsum("j,ji->i", gamma, horseshoe_velocities(pts, la.ra, la.rb, cores)[:, 2])
    assert np.max(np.abs(w)) < 1e-12 * np.max(np.abs(w_real))
    c1 = near.coefficients(near.solve_full(), fc)
    assert c1.CL > 1.02 * c0.CL and c1.CDi_trefftz < 0.9 * c0.CDi_trefftz
    far = VLMSystem(build_lattice(_with_symmetry(paper_wing, iz=1, z_plane=-1e5)))
    c2 = far.coefficients(far.solve_full(), fc)
    assert c2.CL == pytest.approx(c0.CL, rel=1e-7)
