"""Induced velocities of horseshoe vortices (Biot–Savart), per unit circulation.

A horseshoe vortex n is the bound segment A_n → B_n plus two trailing legs parallel to the
+x axis of the geometry frame (x aft), from +∞ into A_n and from B_n out to +∞ (Katz &
Plotkin, *Low-Speed Aerodynamics*, §10.4.5 and §12.3). With that orientation a positive
circulation on a segment running towards +y makes lift (+z) in a flow towards +x.

The formulas are AVL's VORVELC, including its finite core r_c (a regularisation; r_c = 0
gives the classical singular filaments):

* bound segment, r1 = A − P, r2 = B − P::

      v = (r1 × r2) [ (|r2|² − r1·r2)/√(|r2|² + r_c²) + (|r1|² − r1·r2)/√(|r1|² + r_c²) ]
                    / ( |r1 × r2|² + |r1 − r2|² r_c² ) / 4π

* semi-infinite leg from a vertex Q to +∞ along x̂, d = P − Q, ρ² = d_y² + d_z²::

      v = (x̂ × d) (1 + d_x/|d|) / (ρ² + r_c²) / 4π

Prandtl–Glauert compressibility (as in AVL): x distances are divided by β = √(1 − M²) and the
x-velocity by β. A point exactly on a filament's line gets zero from that filament, the value
of its symmetric principal part.

The pair loops run compiled (numba, testbed.vlm.kernels) wherever numba's import is
already paid — a process that has loaded the kernels (a simulation, a campaign worker, the
benchmarks) — and for every lattice above COMPILED_PAIRS point–vortex pairs, where the
kernel is the cost of every fresh solve. Otherwise (a command-line solve, which never imports
numba) the same formulas run in numpy. The numpy form performs the compiled kernel's
operations in the same order, so both give identical numbers (tests/test_biot_savart.py)
and no result depends on which built it.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np

_INV_FOUR_PI = 1.0 / (4.0 * math.pi)
# above this many point–vortex pairs the compiled kernels (testbed.vlm.kernels) are used
# even where they are not loaded yet: below it numba's import and cached-code load (~0.3 s)
# would dominate the small solves a command-line call makes
COMPILED_PAIRS = 250_000
_KERNELS = "testbed.vlm.kernels"
_BLOCK_PAIRS = 5000  # pairs per block of the numpy form (see _blocks)


def _compiled(pairs: int) -> bool:
    """Whether to run the compiled kernels for this many point–vortex pairs: above
    COMPILED_PAIRS, or at any size once the process has imported them (numba paid)."""
    return pairs > COMPILED_PAIRS or _KERNELS in sys.modules


@dataclass(frozen=True)
class Cores:
    """Vortex-core radii for a set of receiving points and vortices.

    AVL's rule (3.3x defaults): between a point and a vortex of the same component
    r_c = 1e-4 × the vortex's strip width; between components r_c = max(0.25 × chord,
    0.5 × width) of the vortex's strip. ``none`` gives singular filaments.
    """

    component_points: np.ndarray
    component_vortices: np.ndarray
    same_sq: np.ndarray
    other_sq: np.ndarray

    @classmethod
    def avl(
        cls,
        component_points: np.ndarray,
        component_vortices: np.ndarray,
        width: np.ndarray,
        chord: np.ndarray,
    ) -> Cores:
        other = np.maximum(0.25 * chord, 0.5 * width)
        return cls(
            np.ascontiguousarray(component_points, dtype=np.int64),
            np.ascontiguousarray(component_vortices, dtype=np.int64),
            (1e-4 * width) ** 2,
            other**2,
        )

    @classmethod
    def none(cls, n_points: int, n_vortices: int) -> Cores:
        z = np.zeros(n_vortices)
        return cls(np.zeros(n_points, np.int64), np.zeros(n_vortices, np.int64), z, z)


def _f64(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def _soa(a: np.ndarray) -> np.ndarray:
    """(n, 3) → contiguous (3, n)."""
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64).T)


def horseshoe_velocities(
    points: np.ndarray,
    ra: np.ndarray,
    rb: np.ndarray,
    cores: Cores | None = None,
    beta: float = 1.0,
    skip_bound_diagonal: bool = False,
) -> np.ndarray:
    """Induced velocity of each unit-strength horseshoe vortex at each point, (n, 3, m):
    ``out[j, :, i]`` is (u, v, w) at points[i] from vortex j (source-major, so a vortex's
    whole field, or a circulation-weighted sum over vortices, is one contiguous product).

    points: (m, 3); ra, rb: (n, 3) bound-segment ends; geometry frame, metres; result in
    m/s per m²/s of circulation. skip_bound_diagonal: points[i] lies on vortex i's own bound
    segment (forces at the bound vortex), whose self-induction is left out, as in AVL.
    """
    m, n = points.shape[0], ra.shape[0]
    if skip_bound_diagonal and m != n:
        raise ValueError(f"skip_bound_diagonal needs one point per vortex, got {m} and {n}")
    c = cores or Cores.none(m, n)
    if not _compiled(m * n):
        out = np.empty((n, 3, m))
        for sl in _blocks(n, m):  # rows of vortices
            cb = Cores(c.component_points, c.component_vortices[sl], c.same_sq[sl],
                       c.other_sq[sl])  # fmt: skip
            diag = sl.start if skip_bound_diagonal else None
            u, v, w = _pairs_numpy(points, ra[sl], rb[sl], cb, beta, diag, vortex_major=True)
            out[sl, 0], out[sl, 1], out[sl, 2] = u, v, w
        return out
    from testbed.vlm.kernels import velocities  # noqa: PLC0415 (numba only when needed)

    out = np.empty((n, 3, m))
    velocities(
        _soa(points), _f64(ra), _f64(rb), c.component_points, c.component_vortices,
        c.same_sq, c.other_sq, 1.0 / beta, skip_bound_diagonal, out,
    )  # fmt: skip
    return out


def normalwash_matrix(
    points: np.ndarray,
    normals: np.ndarray,
    ra: np.ndarray,
    rb: np.ndarray,
    cores: Cores | None = None,
    beta: float = 1.0,
) -> np.ndarray:
    """Aerodynamic influence matrix C (m, n): velocity along normals[i] at points[i] from unit
    vortex j (paper Eq. 6–9)."""
    m, n = points.shape[0], ra.shape[0]
    c = cores or Cores.none(m, n)
    if not _compiled(m * n):
        nrm = np.asarray(normals, dtype=float)
        out = np.empty((m, n))
        for sl in _blocks(m, n):  # rows of points
            cb = Cores(c.component_points[sl], c.component_vortices, c.same_sq, c.other_sq)
            u, v, w = _pairs_numpy(points[sl], ra, rb, cb, beta, None)
            # u n_x + v n_y + w n_z, summed in the compiled kernel's order
            o = np.multiply(u, nrm[sl, 0:1], out=out[sl])
            o += np.multiply(v, nrm[sl, 1:2], out=v)
            o += np.multiply(w, nrm[sl, 2:3], out=w)
        return out
    from testbed.vlm.kernels import normalwash  # noqa: PLC0415 (numba only when needed)

    out = np.empty((m, n))
    normalwash(
        _f64(points), _f64(normals), _soa(ra), _soa(rb), c.component_points,
        c.component_vortices, c.same_sq, c.other_sq, 1.0 / beta, out,
    )  # fmt: skip
    return out


def _blocks(rows: int, cols: int) -> list[slice]:
    """Row blocks of a (rows, cols) pair array small enough for the numpy form's work
    arrays to stay in cache (measured: 2× faster than whole arrays at 200 panels)."""
    step = max(1, _BLOCK_PAIRS // max(cols, 1))
    return [slice(i, min(i + step, rows)) for i in range(0, rows, step)]


def _pairs_numpy(
    points: np.ndarray,
    ra: np.ndarray,
    rb: np.ndarray,
    c: Cores,
    beta: float,
    diag_offset: int | None,
    vortex_major: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(u, v, w): the velocity at point i from unit horseshoe j — the formulas of the module
    docstring as whole arrays, each (m, n), or (n, m) with ``vortex_major``. diag_offset:
    the bound segment's self-induction is left out on the pairs (row k, column k + offset),
    where a point is its vortex's own bound midpoint (None: nowhere).

    The compiled kernels' ``pair`` operation for operation (the same products and sums in
    the same order, IEEE arithmetic in both), so the two give identical numbers and a
    result does not depend on which one built it. One (m, n) array per intermediate and
    in-place ufuncs: no (m, n, 3) temporaries, whose reductions over a length-3 axis cost
    most of the time of the vector form."""
    a, b, rc2 = _pair_vectors(points, ra, rb, c, beta, vortex_major)
    t1, t2 = np.empty_like(a[0]), np.empty_like(a[0])
    asq = _dot3(*a, *a, t1)
    bsq = _dot3(*b, *b, t1)
    u, v, w, spare = _bound_segments(a, b, asq, bsq, rc2, diag_offset, t1, t2)
    _add_trailing_legs(v, w, a, b, asq, bsq, rc2, spare, t1, t2)
    u *= 1.0 / beta
    u *= _INV_FOUR_PI
    v *= _INV_FOUR_PI
    w *= _INV_FOUR_PI
    return u, v, w


_Triple = tuple[np.ndarray, np.ndarray, np.ndarray]


def _pair_vectors(
    points: np.ndarray,
    ra: np.ndarray,
    rb: np.ndarray,
    c: Cores,
    beta: float,
    vortex_major: bool,
) -> tuple[_Triple, _Triple, np.ndarray]:
    """(a, b, r_c²) of every point–vortex pair, the layout of :func:`_pairs_numpy`: a = A − P
    and b = B − P by component (three (m, n) arrays each, m, x divided by β: Prandtl–Glauert)
    and the squared core radius of the pair (m², :class:`Cores`: same component or not)."""
    p = np.asarray(points, dtype=float)
    qa = np.asarray(ra, dtype=float)
    qb = np.asarray(rb, dtype=float)
    if vortex_major:  # rows: vortices, columns: points
        pt, va, vb = p.T[:, None, :], qa.T[:, :, None], qb.T[:, :, None]
        same = c.component_vortices[:, None] == c.component_points[None, :]
        rc2 = np.where(same, c.same_sq[:, None], c.other_sq[:, None])
    else:
        pt, va, vb = p.T[:, :, None], qa.T[:, None, :], qb.T[:, None, :]
        same = c.component_points[:, None] == c.component_vortices[None, :]
        rc2 = np.where(same, c.same_sq[None, :], c.other_sq[None, :])
    inv_beta = 1.0 / beta
    ax, ay, az = va[0] - pt[0], va[1] - pt[1], va[2] - pt[2]
    bx, by, bz = vb[0] - pt[0], vb[1] - pt[1], vb[2] - pt[2]
    ax *= inv_beta
    bx *= inv_beta
    return (ax, ay, az), (bx, by, bz), rc2


def _dot3(
    x1: np.ndarray, y1: np.ndarray, z1: np.ndarray,
    x2: np.ndarray, y2: np.ndarray, z2: np.ndarray, tmp: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """((x1 x2 + y1 y2) + z1 z2) element by element, the compiled kernel's order, in a new
    array; ``tmp`` a work array of the same shape (overwritten)."""
    out = np.multiply(x1, x2)
    out += np.multiply(y1, y2, out=tmp)
    out += np.multiply(z1, z2, out=tmp)
    return out


def _diff_of_products(
    p1: np.ndarray, p2: np.ndarray, q1: np.ndarray, q2: np.ndarray, tmp: np.ndarray
) -> np.ndarray:
    """p1 p2 − q1 q2 element by element in a new array; ``tmp`` a work array (overwritten)."""
    out = np.multiply(p1, p2)
    out -= np.multiply(q1, q2, out=tmp)
    return out


def _bound_segments(
    a: _Triple,
    b: _Triple,
    asq: np.ndarray,
    bsq: np.ndarray,
    rc2: np.ndarray,
    diag_offset: int | None,
    t1: np.ndarray,
    t2: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(u, v, w, spare): 4π × the velocity of the pairs' bound segments A → B (module
    docstring, r1 = a, r2 = b, |a|² = asq, |b|² = bsq; u still to be divided by β), zero on
    a segment's line and at the pairs diag_offset leaves out (:func:`_pairs_numpy`); spare:
    a free work array of the same shape. t1, t2: work arrays (overwritten)."""
    ax, ay, az = a
    bx, by, bz = b
    adb = _dot3(ax, ay, az, bx, by, bz, t1)
    cx = _diff_of_products(ay, bz, az, by, t1)
    cy = _diff_of_products(az, bx, ax, bz, t1)
    cz = _diff_of_products(ax, by, ay, bx, t1)
    lx, ly, lz = np.subtract(ax, bx), np.subtract(ay, by), np.subtract(az, bz)
    den = _dot3(cx, cy, cz, cx, cy, cz, t1)
    lsq = _dot3(lx, ly, lz, lx, ly, lz, t1)
    lsq *= rc2
    den += lsq
    # num = (|b|² − a·b)/√(|b|² + r_c²) + (|a|² − a·b)/√(|a|² + r_c²)
    num = np.subtract(bsq, adb, out=lx)
    num /= np.sqrt(np.add(bsq, rc2, out=t2), out=t2)
    t3 = np.subtract(asq, adb, out=ly)
    t3 /= np.sqrt(np.add(asq, rc2, out=t2), out=t2)
    num += t3
    ok = np.greater(den, np.multiply(np.multiply(asq, 1e-24, out=t2), bsq, out=t2))
    t = np.divide(num, den, out=num, where=ok)
    np.copyto(t, 0.0, where=~ok)
    if diag_offset is not None:
        k = np.arange(min(t.shape[0], t.shape[1] - diag_offset))
        t[k, k + diag_offset] = 0.0
    u, v, w = np.multiply(cx, t, out=cx), np.multiply(cy, t, out=cy), np.multiply(cz, t, out=cz)
    return u, v, w, lz


def _add_trailing_legs(
    v: np.ndarray,
    w: np.ndarray,
    a: _Triple,
    b: _Triple,
    asq: np.ndarray,
    bsq: np.ndarray,
    rc2: np.ndarray,
    d: np.ndarray,
    t1: np.ndarray,
    t2: np.ndarray,
) -> None:
    """Add to v, w (in place) 4π × the velocity of the pairs' trailing legs (module
    docstring: the leg out of B to +∞ and the one from +∞ into A; a leg induces no u), zero
    on a leg's line. d, t1, t2: work arrays (overwritten)."""
    for (qx, qy, qz), qsq, sign in ((b, bsq, 1.0), (a, asq, -1.0)):
        # leg out of B (+1), into A (−1): g = (1 − q_x/|q|)/(q_y² + q_z² + r_c²)
        np.multiply(qy, qy, out=d)
        d += np.multiply(qz, qz, out=t1)
        d += rc2
        fine = np.greater(d, np.multiply(qsq, 1e-24, out=t2))
        with np.errstate(divide="ignore", invalid="ignore"):
            g = np.divide(qx, np.sqrt(qsq, out=t2), out=t2)
        np.subtract(1.0, g, out=g)
        np.divide(g, d, out=g, where=fine)
        np.copyto(g, 0.0, where=~fine)
        if sign > 0.0:
            v += np.multiply(g, qz, out=t1)
            w -= np.multiply(g, qy, out=t1)
        else:
            v -= np.multiply(g, qz, out=t1)
            w += np.multiply(g, qy, out=t1)
