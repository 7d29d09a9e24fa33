"""Induced velocities of horseshoe vortices (Biot–Savart), vectorised, per unit circulation.

A horseshoe vortex n is the bound segment A_n → B_n plus two trailing legs parallel to the
+x axis of the geometry frame (x aft), from +∞ into A_n and from B_n out to +∞ (Katz &
Plotkin, *Low-Speed Aerodynamics*, §10.4.5 and §12.3). With that orientation a positive
circulation on a segment running towards +y makes lift (+z) in a flow towards +x.

The formulas are AVL's VORVELC, including its optional finite core r_c (a Rankine-like
regularisation; r_c = 0 gives the classical singular filaments):

* bound segment, r1 = A − P, r2 = B − P::

      v = (r1 × r2) [ (|r2|² − r1·r2)/√(|r2|² + r_c²) + (|r1|² − r1·r2)/√(|r1|² + r_c²) ]
                    / ( |r1 × r2|² + |r1 − r2|² r_c² ) / 4π

* semi-infinite leg from a vertex Q to +∞ along x̂, d = P − Q, ρ² = d_y² + d_z²::

      v = (x̂ × d) (1 + d_x/|d|) / (ρ² + r_c²) / 4π

Prandtl–Glauert compressibility (as in AVL): x distances are divided by β = √(1 − M²) and the
x-velocity by β. A point exactly on a filament's line gets zero from that filament, the value
of its symmetric principal part.

Work is done in row blocks so that the temporaries stay in cache; memory is O(block·N).
"""

from __future__ import annotations

import numpy as np

_FOUR_PI = 4.0 * np.pi
_BLOCK = 64


def _block(
    p: np.ndarray,
    ra: np.ndarray,
    rb: np.ndarray,
    rc2: np.ndarray | float,
    beta: float,
    skip_bound: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Velocity components (u, v, w), each (m, n), at points p (m, 3) of unit horseshoes."""
    inv_b = 1.0 / beta
    # r1 = A - P, r2 = B - P (x stretched by 1/beta)
    ax = (ra[None, :, 0] - p[:, None, 0]) * inv_b
    ay = ra[None, :, 1] - p[:, None, 1]
    az = ra[None, :, 2] - p[:, None, 2]
    bx = (rb[None, :, 0] - p[:, None, 0]) * inv_b
    by = rb[None, :, 1] - p[:, None, 1]
    bz = rb[None, :, 2] - p[:, None, 2]
    asq = ax * ax + ay * ay + az * az
    bsq = bx * bx + by * by + bz * bz
    adb = ax * bx + ay * by + az * bz
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    csq = cx * cx + cy * cy + cz * cz
    if np.isscalar(rc2) and rc2 == 0.0:
        an = np.sqrt(asq)
        bn = np.sqrt(bsq)
        num = (bsq - adb) / bn + (asq - adb) / an
        den = csq
    else:
        an = np.sqrt(asq)
        bn = np.sqrt(bsq)
        num = (bsq - adb) / np.sqrt(bsq + rc2) + (asq - adb) / np.sqrt(asq + rc2)
        lsq = (ax - bx) ** 2 + (ay - by) ** 2 + (az - bz) ** 2
        den = csq + lsq * rc2
    tiny = 1e-24 * asq * bsq
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(den > tiny, num / np.where(den > tiny, den, 1.0), 0.0)
    if skip_bound is not None:
        t[skip_bound] = 0.0
    u = cx * t
    v = cy * t
    w = cz * t
    # Trailing legs: out of B (+1), into A (-1, i.e. minus the leg out of A).
    # With d = P - Q = -(Q - P): d_y = -by etc.
    for qy, qz, qn, qx, sign in ((by, bz, bn, bx, 1.0), (ay, az, an, ax, -1.0)):
        rho2 = qy * qy + qz * qz
        den = rho2 + rc2
        ok = den > 1e-24 * qn * qn
        with np.errstate(divide="ignore", invalid="ignore"):
            g = np.where(ok, sign * (1.0 - qx / qn) / np.where(ok, den, 1.0), 0.0)
        # x̂ × d = (0, -d_z, d_y) = (0, qz, -qy)
        v += g * qz
        w -= g * qy
    u *= inv_b / _FOUR_PI
    v /= _FOUR_PI
    w /= _FOUR_PI
    return u, v, w


def core_radius_squared(
    receiver_component: np.ndarray,
    source_component: np.ndarray,
    source_width: np.ndarray,
    source_chord: np.ndarray,
    same: float = 1e-4,
    other_chord: float = 0.25,
    other_width: float = 0.5,
) -> np.ndarray:
    """AVL's vortex core r_c² (m, n): tiny (``same`` × strip width) between panels of the
    same component, max(``other_chord`` × chord, ``other_width`` × width) between components
    (AVL 3.3x defaults: VRCORE = 0.25)."""
    rc_same = same * source_width
    rc_other = np.maximum(other_chord * source_chord, other_width * source_width)
    rc = np.where(receiver_component[:, None] == source_component[None, :], rc_same, rc_other)
    return rc * rc


def horseshoe_velocities(
    points: np.ndarray,
    ra: np.ndarray,
    rb: np.ndarray,
    rc2: np.ndarray | float = 0.0,
    beta: float = 1.0,
    skip_bound_diagonal: bool = False,
) -> np.ndarray:
    """Induced velocity (3, m, n) at each point from each unit-strength horseshoe vortex.

    points: (m, 3); ra, rb: (n, 3) bound-segment ends; geometry frame, metres; result in
    m/s per m²/s of circulation, stacked as u, v, w. rc2: squared core radius, scalar or
    (m, n). skip_bound_diagonal: points[i] lies on vortex i's own bound segment (force
    evaluation at the bound vortex), whose self-induction is left out, as in AVL.
    """
    m, n = points.shape[0], ra.shape[0]
    out = np.empty((3, m, n))
    for i in range(0, m, _BLOCK):
        j = slice(i, min(i + _BLOCK, m))
        r = rc2 if np.isscalar(rc2) else rc2[j]
        skip = None
        if skip_bound_diagonal:
            rows = np.arange(j.start, j.stop)
            skip = (rows - i, rows)
        u, v, w = _block(points[j], ra, rb, r, beta, skip)
        out[0, j], out[1, j], out[2, j] = u, v, w
    return out


def normalwash_matrix(
    points: np.ndarray,
    normals: np.ndarray,
    ra: np.ndarray,
    rb: np.ndarray,
    rc2: np.ndarray | float = 0.0,
    beta: float = 1.0,
) -> np.ndarray:
    """Aerodynamic influence matrix C (m, n): velocity along normals[i] at points[i] from unit
    vortex j (paper Eq. 6–9)."""
    m, n = points.shape[0], ra.shape[0]
    out = np.empty((m, n))
    for i in range(0, m, _BLOCK):
        j = slice(i, min(i + _BLOCK, m))
        r = rc2 if np.isscalar(rc2) else rc2[j]
        u, v, w = _block(points[j], ra, rb, r, beta, None)
        nrm = normals[j]
        out[j] = u * nrm[:, 0:1] + v * nrm[:, 1:2] + w * nrm[:, 2:3]
    return out
