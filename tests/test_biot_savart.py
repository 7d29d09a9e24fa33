"""Horseshoe-vortex kernel against Biot–Savart references derived by hand."""

import numpy as np
import pytest

from testbed.vlm.influence import horseshoe_velocities, normalwash_matrix


def segment_velocity(p, a, b):
    """Finite straight vortex A→B, unit circulation (Katz & Plotkin Eq. 10.115)."""
    r0, r1, r2 = b - a, p - a, p - b
    c = np.cross(r1, r2)
    return c / (4 * np.pi * (c @ c)) * (r0 @ (r1 / np.linalg.norm(r1) - r2 / np.linalg.norm(r2)))


def test_horseshoe_equals_long_segment_chain():
    # Trailing legs replaced by 1e7 m segments: the far ends contribute O(1e-7).
    rng = np.random.default_rng(1)
    a, b = np.array([0.3, -0.7, 0.1]), np.array([0.5, 0.9, -0.05])
    far = 1e7
    for p in rng.normal(size=(20, 3)) * 2.0:
        ref = (
            segment_velocity(p, a + [far, 0, 0], a)
            + segment_velocity(p, a, b)
            + segment_velocity(p, b, b + [far, 0, 0])
        )
        got = horseshoe_velocities(p[None], a[None], b[None])[0, :, 0]
        np.testing.assert_allclose(got, ref, rtol=1e-6, atol=1e-9)


def test_long_bound_vortex_gives_two_dimensional_limit():
    # A 2e4 m bound segment along y, point 1 m ahead (-x) and its trailing legs far away:
    # |v| -> Γ/(2π h) = 1/(2π); circulation towards +y induces upwash (+z) ahead of it.
    a, b = np.array([[0.0, -1e4, 0.0]]), np.array([[0.0, 1e4, 0.0]])
    v = horseshoe_velocities(np.array([[-1.0, 0.0, 0.0]]), a, b)[0, :, 0]
    assert v[2] > 0
    # the trailing legs add 1/(4π·1e4)·2 at most; the bound part is 1/(2π)
    np.testing.assert_allclose(v[2], 1 / (2 * np.pi), rtol=1e-3)
    # behind the wing, inside the span: downwash
    w = horseshoe_velocities(np.array([[5.0, 0.0, 0.0]]), a, b)[0, 2, 0]
    assert w < 0


def test_point_on_own_bound_segment_gets_no_self_induction():
    a, b = np.array([[0.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]])
    mid = np.array([[0.0, 0.5, 0.0]])
    v = horseshoe_velocities(mid, a, b, skip_bound_diagonal=True)[0, :, 0]
    # only the trailing legs: each at distance 0.5, semi-infinite from the point's x
    np.testing.assert_allclose(v, [0.0, 0.0, -2 * 1 / (4 * np.pi * 0.5)], atol=1e-14)


def test_normalwash_matrix_is_velocity_dot_normal():
    rng = np.random.default_rng(2)
    pts, nrm = rng.normal(size=(7, 3)), rng.normal(size=(7, 3))
    a, b = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    v = horseshoe_velocities(pts, a, b)
    np.testing.assert_allclose(normalwash_matrix(pts, nrm, a, b), np.einsum("jki,ik->ij", v, nrm))


def test_fewer_points_than_vortices():
    """A few field points of a large lattice (the kernel once wrote past its work array
    when points < vortices): the same values as those points among many."""
    rng = np.random.default_rng(5)
    ra = rng.uniform(-1, 1, (60, 3))
    rb = ra + [0.0, 0.3, 0.0]
    pts = rng.uniform(-2, 2, (90, 3))
    few = horseshoe_velocities(pts[:4], ra, rb)
    assert np.array_equal(few, horseshoe_velocities(pts, ra, rb)[:, :, :4])
    with pytest.raises(ValueError, match="one point per vortex"):
        horseshoe_velocities(pts[:4], ra, rb, skip_bound_diagonal=True)


def test_numpy_and_compiled_kernels_agree():
    """Processes without numba use the numpy form of the pair formulas, the others the
    compiled kernels: the same operations in the same order, so identical numbers (with
    cores between components, Prandtl–Glauert, the bound self-term skipped) — no result
    depends on which form built it."""
    from testbed.vlm.influence import Cores, _pairs_numpy
    from testbed.vlm.kernels import normalwash, velocities

    rng = np.random.default_rng(11)
    n = 70
    ra = rng.uniform(-2, 2, (n, 3))
    rb = ra + rng.uniform(0.1, 0.5, (n, 3)) * [0.2, 1.0, 0.3]
    rv = 0.5 * (ra + rb)
    comp = rng.integers(1, 3, n)
    cores = Cores.avl(comp, comp, np.full(n, 0.3), np.full(n, 0.8))
    normals = rng.normal(size=(n, 3))
    for skip in (False, True):
        diag = 0 if skip else None
        point_major = np.stack(_pairs_numpy(rv, ra, rb, cores, 0.8, diag), axis=1)  # (m, 3, n)
        source_major = np.stack(_pairs_numpy(rv, ra, rb, cores, 0.8, diag, True), axis=1)
        out = np.empty((n, 3, n))
        velocities(np.ascontiguousarray(rv.T), ra, rb, cores.component_points,
                   cores.component_vortices, cores.same_sq, cores.other_sq, 1 / 0.8, skip,
                   out)  # fmt: skip
        assert np.array_equal(source_major, out)
        assert np.array_equal(point_major.transpose(2, 1, 0), out)
    mat = np.empty((n, n))
    normalwash(rv, normals, np.ascontiguousarray(ra.T), np.ascontiguousarray(rb.T),
               cores.component_points, cores.component_vortices, cores.same_sq,
               cores.other_sq, 1 / 0.8, mat)  # fmt: skip
    u, v, w = _pairs_numpy(rv, ra, rb, cores, 0.8, None)
    assert np.array_equal(u * normals[:, 0:1] + v * normals[:, 1:2] + w * normals[:, 2:3], mat)
    # with the kernels loaded (this process), the public functions run them at any size
    assert np.array_equal(normalwash_matrix(rv, normals, ra, rb, cores, 0.8), mat)
