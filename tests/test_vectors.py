"""testbed.common.vectors: the cheap cross product and skew matrices against numpy's."""

from __future__ import annotations

import numpy as np

from testbed.common.vectors import cross, skew


def test_cross_equals_numpy_bit_for_bit_with_broadcasting():
    """The identifier's rates predictor uses it for (3,) × (H, 3) and (3,) × (3,): the same
    products and differences as np.cross, so the same bits (F4's answers are unchanged)."""
    rng = np.random.default_rng(7)
    a, b = rng.normal(size=(203, 3)), rng.normal(size=(203, 3))
    v = rng.normal(size=3)
    for x, y in ((a, b), (v, b), (a, v), (v, v)):
        assert np.array_equal(cross(x, y), np.cross(x, y))


def test_skew_is_the_cross_product_matrix():
    rng = np.random.default_rng(8)
    a, b = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    assert np.allclose(np.einsum("nij,nj->ni", skew(a), b), np.cross(a, b), rtol=0, atol=1e-15)
