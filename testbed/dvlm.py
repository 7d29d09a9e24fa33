"""Damaged-configuration circulation: full re-solve, the paper's DVLM, and an exact update.

All three return a :class:`~testbed.vlm.CirculationBasis` (Γ = G z for every flight
condition) on the kept panels, so forces, filters and the CLI treat them alike.

* ``full`` — fresh LU factorisation of the damaged system A_KK (the reference).
* ``dvlm`` — the paper's differential VLM (Eq. 17–19): far panels (group 1) keep the
  undamaged circulation at the current condition, removed panels (group 2) carry none and
  the neighbourhood (group 3, ``rings`` 8-connected rings around the damage, or an explicit
  mask) is re-solved: Γ₃ = A₃₃⁻¹(b₃ − A₃₁Γ₁) (Eq. 19, δΓ₃ = Γ₃ − Γ₃ᵘ). ``sweeps`` optional
  smoothing sweeps then relax the groups against each other: one sweep is a block
  Gauss–Seidel pass over the kept panels strip by strip (each strip's kept chordwise panels
  solved together, strips in id order) followed by the exact re-solve of group 3. The paper
  gives no algorithm for its Gauss–Seidel smoothing; this is our reading, and it leaves the
  exact solution unchanged, so with enough sweeps dvlm tends to full.
* ``exact`` — removing panels changes no influence coefficient, so the damaged solution
  follows from the undamaged inverse M = A⁻¹: with R the removed set,
  Γ_d = Γ_u − M_{:,R} (M_RR)⁻¹ Γ_u,R (a Schur-complement / inverse-of-a-principal-submatrix
  identity; Γ_d,R = 0 and (AΓ_d)_K = b_K hold exactly). Set-up per hypothesis O(n m + m³)
  beyond forming the basis, per-condition cost as an undamaged re-solve.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from testbed.errors import InputError
from testbed.neighbourhood import neighbourhood
from testbed.vlm import CirculationBasis, VLMSystem

METHODS = ("full", "dvlm", "exact")


def exact_basis(system: VLMSystem, keep: np.ndarray) -> CirculationBasis:
    """Exact damaged basis from the undamaged inverse (see module docstring)."""
    g_u = system.solve_full().G
    removed = np.flatnonzero(~keep)
    if removed.size == 0:
        return system.solve_full()
    m = system.inverse
    m_cols = m[:, removed]
    m_rr = m_cols[removed]
    corr = sla.solve(m_rr, g_u[removed], check_finite=False)  # (m, nz)
    g = g_u - m_cols @ corr
    g[removed] = 0.0
    return system.basis_from_G(keep, g, "exact")


def dvlm_basis(
    system: VLMSystem,
    keep: np.ndarray,
    rings: int = 1,
    sweeps: int = 0,
    group3: np.ndarray | None = None,
) -> CirculationBasis:
    """The paper's DVLM basis (Eq. 19) with optional smoothing sweeps (module docstring)."""
    removed = ~keep
    if not removed.any():
        return system.solve_full()
    if group3 is None:
        group3 = neighbourhood(system.lattice, removed, rings)
    group3 = group3 & keep
    g_u = system.solve_full().G
    g = np.where(keep[:, None], g_u, 0.0)
    i3 = np.flatnonzero(group3)
    if i3.size == 0:
        raise InputError("DVLM neighbourhood is empty: use rings >= 1 or give panels")
    a = system.aic
    b = system.rhs
    kept = np.flatnonzero(keep)
    others3 = np.flatnonzero(keep & ~group3)
    lu3 = sla.lu_factor(a[np.ix_(i3, i3)], check_finite=False)

    def solve_group3() -> None:
        r = b[i3] - a[np.ix_(i3, others3)] @ g[others3]
        g[i3] = sla.lu_solve(lu3, r, check_finite=False)

    solve_group3()
    if sweeps:
        strips = system.lattice.strip
        blocks = [kept[strips[kept] == s] for s in np.unique(strips[kept])]
        block_lu = [sla.lu_factor(a[np.ix_(p, p)], check_finite=False) for p in blocks]
        for _ in range(sweeps):
            for p, lu in zip(blocks, block_lu, strict=True):
                r = b[p] - a[np.ix_(p, kept)] @ g[kept]
                g[p] += sla.lu_solve(lu, r, check_finite=False)
            solve_group3()
    return system.basis_from_G(keep, g, "dvlm")


def damaged_basis(
    system: VLMSystem,
    keep: np.ndarray,
    method: str,
    rings: int = 1,
    sweeps: int = 0,
    group3: np.ndarray | None = None,
) -> CirculationBasis:
    """Circulation basis of the configuration with only ``keep`` panels, by method name."""
    if method == "full":
        return system.solve_full(keep)
    if method == "exact":
        return exact_basis(system, keep)
    if method == "dvlm":
        return dvlm_basis(system, keep, rings, sweeps, group3)
    raise InputError(f"method {method!r}: expected one of {', '.join(METHODS)}")
