"""Damaged-configuration circulation: full re-solve, the paper's DVLM, and an exact update.

Each method solves C_KK Γ_K = b_K (K = kept panels) for a right-hand side b that is either
one flight condition (N,) or the whole unknown basis (N, nz) — then the result is a
:class:`~testbed.vlm.CirculationBasis` (Γ = G z for every flight condition), so forces,
filters and the CLI treat the methods alike.

* ``full`` — fresh LU factorisation of the damaged system C_KK (the reference).
* ``dvlm`` — the paper's differential VLM (Eq. 17–19): far panels (group 1) keep the
  undamaged circulation at the current condition, removed panels (group 2) carry none and
  the neighbourhood (group 3, ``rings`` 8-connected rings around the damage, or an explicit
  mask) is re-solved: Γ₃ = C₃₃⁻¹(b₃ − C₃₁Γ₁) (Eq. 19, δΓ₃ = Γ₃ − Γ₃ᵘ). ``sweeps`` optional
  smoothing sweeps then relax the groups against each other: one sweep is a block
  Gauss–Seidel pass over the kept panels strip by strip (each strip's kept chordwise panels
  solved together, strips in id order) followed by the exact re-solve of group 3. The paper
  gives no algorithm for its Gauss–Seidel smoothing; this is our reading. It leaves the
  exact solution unchanged, so with enough sweeps dvlm converges to full.
* ``exact`` — removing panels changes no influence coefficient, so the damaged solution
  follows from the undamaged inverse M = C⁻¹: with R the removed set,
  Γ_d = Γ_u − M_{:,R} (M_RR)⁻¹ Γ_u,R (inverse of a principal sub-matrix by a Schur
  complement; Γ_d,R = 0 and (CΓ_d)_K = b_K hold exactly). Per hypothesis O(n m + m³) for one
  condition, O(n m nz) for the whole basis, beyond the one-off undamaged inverse.
* ``update`` — the same low-rank update with M's columns M_{:,R} solved from the undamaged LU
  factors (O(n² m)) instead of read from the inverse, and the induced velocities recomputed
  (O(n² nz)): no O(n³) work beyond the one factorisation the undamaged solution makes — for
  one or a few configurations of a large lattice (the six-DOF truth's), where ``exact``'s
  inverse and its induced field would cost more than they save.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from testbed.common.errors import InputError
from testbed.damage.methods import METHODS
from testbed.damage.neighbourhood import neighbourhood
from testbed.vlm.system import CirculationBasis, FlightCondition, VLMSystem, factorise


def _sla():  # noqa: ANN202 (the scipy.linalg module)
    """scipy.linalg, imported when a damaged solution first needs it (start-up)."""
    import scipy.linalg  # noqa: PLC0415

    return scipy.linalg


@dataclass(frozen=True)
class MethodOptions:
    """Choice of damaged-solution method and the DVLM's settings."""

    method: str = "full"
    rings: int = 1
    sweeps: int = 0
    group3: np.ndarray | None = None  # explicit neighbourhood mask (overrides rings)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"method {self.method!r}: expected one of {', '.join(METHODS)}")
        if self.rings < 0 or self.sweeps < 0:
            raise InputError("rings and sweeps must be >= 0")


def solve_full(system: VLMSystem, keep: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Γ on the kept panels by a fresh LU of C_KK (zeros elsewhere)."""
    idx = np.flatnonzero(keep)
    out = np.zeros(rhs.shape)
    if keep.all():
        out[:] = _sla().lu_solve(system.lu, rhs, check_finite=False)
        return out
    lu = factorise(system.aic[np.ix_(idx, idx)])
    out[idx] = _sla().lu_solve(lu, rhs[idx], check_finite=False)
    return out


def exact_update(
    system: VLMSystem, keep: np.ndarray, gamma_u: np.ndarray, vind_u: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """Exact damaged Γ from the undamaged one, Γ_d = Γ_u − M_{:,R} c, c = M_RR⁻¹ Γ_u,R.

    gamma_u: (N,) or (N, nz). With vind_u, the undamaged induced velocities at the bound
    vortices ((N, 3), or (3, N, nz) for a basis), also returns the damaged ones, updated in
    O(N m) from the precomputed velocities of M's columns.
    """
    removed = np.flatnonzero(~keep)
    if removed.size == 0:
        return gamma_u.copy(), vind_u
    m_cols = system.inverse_t[removed]  # (m, N) = M[:, R]ᵀ
    c = _sla().solve(m_cols[:, removed].T, gamma_u[removed], check_finite=False)
    gamma = gamma_u - m_cols.T @ c
    gamma[removed] = 0.0
    if vind_u is None:
        return gamma, None
    n = system.n
    dv = c.T @ system.induced_by_inverse[removed]  # (3N,) or (nz, 3N)
    if gamma_u.ndim == 1:
        return gamma, vind_u - dv.reshape(3, n).T
    return gamma, vind_u - dv.reshape(-1, 3, n).transpose(1, 2, 0)


def factor_update(system: VLMSystem, keep: np.ndarray, gamma_u: np.ndarray) -> np.ndarray:
    """Exact damaged Γ from the undamaged one and the undamaged LU factors P C = L U:
    Γ_d = Γ_u − X X_R⁻¹ Γ_u,R with X = M_{:,R} = C⁻¹ E_R = U⁻¹ Y, Y = L⁻¹ P E_R; gamma_u
    (N,) or (N, nz).

    Triangular solves only where they are needed: Y is zero above the first pivoted row k0
    the removed rows reach, X_R needs the back substitution from the first removed row r0
    down, and X X_R⁻¹ Γ_u,R = U⁻¹ (Y c) with c = X_R⁻¹ Γ_u,R is one back substitution with
    nz right-hand sides instead of m: O((n − k0)² m + (n − r0)² m + n² nz) in all. Both
    partial solves run on the factors' trailing block from min(k0, r0) (the rows above k0 of
    Y stay exactly zero, the rows above r0 of X are not used), by panels of rows
    (:func:`_trailing_solve`: no copy of the block).
    """
    removed = np.flatnonzero(~keep)
    if removed.size == 0:
        return gamma_u.copy()
    lu = system.lu[0]
    n, m = system.n, removed.size
    pos = system.lu_rows[removed]
    lo = min(int(pos.min()), int(removed.min()))
    y = np.zeros((n - lo, m), order="F")  # rows lo.. of Y
    y[pos - lo, np.arange(m)] = 1.0
    y = _trailing_solve(lu, lo, y, lower=True)
    tail = _trailing_solve(lu, lo, y.copy(order="F"), lower=False)  # rows lo.. of X
    g_u = gamma_u.reshape(n, -1)
    c = _sla().solve(tail[removed - lo], g_u[removed], check_finite=False)
    live = np.flatnonzero(c.any(axis=0))  # columns the damage changes (zero on R: none)
    rhs = np.zeros((n, live.size), order="F")
    rhs[lo:] = y @ c[:, live]
    gamma = g_u.copy()
    # the whole factors: contiguous, so BLAS solves in place (no copy)
    gamma[:, live] -= _sla().blas.dtrsm(1.0, lu, rhs, overwrite_b=1)
    gamma = gamma.reshape(gamma_u.shape)
    gamma[removed] = 0.0
    return gamma


def _trailing_solve(lu: np.ndarray, lo: int, b: np.ndarray, lower: bool) -> np.ndarray:
    """b ← T⁻¹ b in place for T the unit lower (lower) or the upper triangle of the LU
    factors' trailing block lu[lo:, lo:], b (n − lo, k) Fortran-ordered: by panels of
    _PANEL rows, each a product with the rows already solved (on views of the factors) and
    a small triangular solve. BLAS's own solve would need the block as a contiguous copy,
    up to n² entries whose first touch costs page faults (measured: 2.7 MB, 0.65 k faults,
    ~2 ms on the 1184-panel lattice)."""
    trsm = _sla().blas.dtrsm
    a, k = lu[lo:, lo:], b.shape[0]
    starts = range(0, k, _PANEL)
    for s in starts if lower else reversed(starts):
        e = min(s + _PANEL, k)
        if lower and s:
            b[s:e] -= a[s:e, :s] @ b[:s]
        elif not lower and e < k:
            b[s:e] -= a[s:e, e:] @ b[e:]
        b[s:e] = trsm(1.0, np.asfortranarray(a[s:e, s:e]), np.asfortranarray(b[s:e]),
                      lower=int(lower), diag=int(lower))  # fmt: skip
    return b


_PANEL = 64  # rows per panel of _trailing_solve (its diagonal block's copy: 32 kB)


def solve_dvlm(
    system: VLMSystem,
    keep: np.ndarray,
    rhs: np.ndarray,
    gamma_u: np.ndarray,
    rings: int = 1,
    sweeps: int = 0,
    group3: np.ndarray | None = None,
) -> np.ndarray:
    """The paper's DVLM (Eq. 19) with optional smoothing sweeps (module docstring)."""
    removed = ~keep
    g = np.where(keep.reshape((-1,) + (1,) * (rhs.ndim - 1)), gamma_u, 0.0)
    if not removed.any():
        return g
    if group3 is None:
        group3 = neighbourhood(system.lattice, removed, rings)
    i3 = np.flatnonzero(group3 & keep)
    if i3.size == 0:
        raise InputError("DVLM neighbourhood is empty: use rings >= 1 or give panels")
    a = system.aic
    kept = np.flatnonzero(keep)
    others = np.flatnonzero(keep & ~group3)
    lu3 = factorise(a[np.ix_(i3, i3)])

    def solve_group3() -> None:
        g[i3] = _sla().lu_solve(
            lu3, rhs[i3] - a[np.ix_(i3, others)] @ g[others], check_finite=False
        )

    solve_group3()
    if sweeps:
        strips = system.lattice.strip[kept]
        blocks = [kept[strips == s] for s in np.unique(strips)]
        rows = [a[np.ix_(p, kept)] for p in blocks]
        lus = [factorise(a[np.ix_(p, p)]) for p in blocks]
        for _ in range(sweeps):
            for p, row, lu in zip(blocks, rows, lus, strict=True):
                g[p] += _sla().lu_solve(lu, rhs[p] - row @ g[kept], check_finite=False)
            solve_group3()
    return g


def damaged_circulation(
    system: VLMSystem,
    keep: np.ndarray,
    rhs: np.ndarray,
    gamma_u: np.ndarray,
    options: MethodOptions,
) -> np.ndarray:
    """Damaged Γ for right-hand side(s) ``rhs`` whose undamaged solution is ``gamma_u``."""
    if options.method == "full":
        return solve_full(system, keep, rhs)
    if options.method == "exact":
        return exact_update(system, keep, gamma_u)[0]
    if options.method == "update":
        return factor_update(system, keep, gamma_u)
    return solve_dvlm(system, keep, rhs, gamma_u, options.rings, options.sweeps, options.group3)


def damaged_basis(
    system: VLMSystem,
    keep: np.ndarray,
    method: str = "full",
    rings: int = 1,
    sweeps: int = 0,
    group3: np.ndarray | None = None,
) -> CirculationBasis:
    """Circulation basis (every flight condition) of the configuration with ``keep`` panels.

    The induced velocities are updated from the undamaged ones where that is cheaper than
    recomputing them: by M's columns for ``exact``, by the changed panels (group 3 and the
    removed ones) for ``dvlm`` without sweeps.
    """
    opts = MethodOptions(method, rings, sweeps, group3)
    if method == "update":  # the undamaged basis from the factors the update reuses
        _ = system.lu
    undamaged = system.solve_full()
    if keep.all():
        return undamaged
    # exact and full solutions depend on the mask alone: filters and truths that ask for
    # the same configuration share it (F2's integer sizes include F3's whole groups)
    key = (method, np.packbits(keep).tobytes()) if method != "dvlm" else None
    if key is not None and key in system.basis_cache:
        return system.basis_cache[key]
    if method == "exact":
        g, wg = exact_update(system, keep, undamaged.G, undamaged.WG)
        basis = system.basis_from_G(keep, g, method, wg)
        system.basis_cache[key] = basis
        return basis
    g = damaged_circulation(system, keep, system.rhs, undamaged.G, opts)
    wg = None
    if method == "dvlm" and sweeps == 0:
        changed = np.flatnonzero(np.any(g != undamaged.G, axis=1))
        wg = undamaged.WG + system.induced_basis((g - undamaged.G)[changed], changed)
    basis = system.basis_from_G(keep, g, method, wg)
    if key is not None:
        system.basis_cache[key] = basis
    return basis


def damaged_solution(
    system: VLMSystem, keep: np.ndarray, fc: FlightCondition, options: MethodOptions
) -> tuple[np.ndarray, np.ndarray]:
    """Damaged Γ (per unit speed, (N,)) at one flight condition and the induced velocity at
    the bound vortices (N, 3), without building a basis — the cost of one new damage
    hypothesis at one condition (paper Table 2)."""
    z = system.unknowns(fc)
    undamaged = system.solve_full()
    gamma_u = undamaged.G @ z
    vind_u = undamaged.WG @ z  # (3, N)
    if options.method == "exact":
        gamma, vind = exact_update(system, keep, gamma_u, vind_u.T)
        return gamma, vind
    gamma = damaged_circulation(system, keep, system.rhs @ z, gamma_u, options)
    if options.method == "dvlm" and options.sweeps == 0:
        changed = np.flatnonzero(gamma != gamma_u)
        return gamma, vind_u.T + system.induced((gamma - gamma_u)[changed], changed)
    return gamma, system.induced(gamma)
