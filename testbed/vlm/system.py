"""The vortex-lattice solver (paper Sec. III.A): influence matrix, circulation, forces.

Everything that depends only on the geometry is built once in :class:`VLMSystem`: the
normal-wash influence matrix C (paper Eq. 9), the induced-velocity matrices at the bound
vortices (for Kutta–Joukowski forces), the right-hand-side basis and the Trefftz-plane
matrices. The boundary condition (paper Eq. 8, AVL's form)

    Σ_n C_mn Γ_n = −(n_m + Σ_k δ_k ∂n_m/∂δ_k) · (V∞ + (r_m − r_ref) × Ω)

is linear in the *unknown vector* z = [U, δ_1 U, …, δ_K U], U = (V∞, Ω/V) in the geometry
frame per unit speed, so a solved :class:`CirculationBasis` G (Γ = G z) turns a new flight
condition into an O(N) product. Removing panels (damage) keeps every influence coefficient:
the damaged system is the principal sub-matrix on the kept panels (docs/damage.md).

Units: circulations are per unit airspeed (metres), forces and moments are returned as
coefficients; :meth:`AeroCoefficients.dimensional` scales them with q = ½ρV².

Frames (docs/conventions.md): the lattice lives in the geometry frame (x aft, y right,
z up); results are reported in body axes (x forward, y right, z down), lift and drag in
stability/wind axes, about the reference point.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property, partial

import numpy as np

from testbed.common.errors import GeometryError, InputError
from testbed.common.vectors import cross, skew
from testbed.vlm.body import body_lines, body_loads, body_velocity
from testbed.vlm.influence import Cores, horseshoe_velocities, normalwash_matrix
from testbed.vlm.lattice import Lattice

# from this many panels a mirror-symmetric lattice's load forms use its halves' blocks
# (VLMSystem._mirror_blocks): below it their one-off build costs more than their products
# save for the one or two bases a process solves per lattice (measured, one thread: 200
# panels, build 0.60 ms against 0.13 ms for the direct blocks, product 0.075 against
# 0.056 ms; 800 panels 2.1 / 1.0 ms, 0.41 / 0.55 ms; 1184 panels, the six-DOF truth's,
# 10 / 6-9 ms and 2.4 / 4.4 ms)
MIRROR_PANELS = 1000
# geometry frame (x aft, y right, z up) -> body frame (x fwd, y right, z down)
GEOM_TO_BODY = np.diag([-1.0, 1.0, -1.0])
BODY_SIGNS = np.array([-1.0, 1.0, -1.0, -1.0, 1.0, -1.0])  # force and moment, geometry → body
# conditions kept by VLMSystem.steady_unknowns: a six-DOF point-mass sample asks for two
# (the interval's held inputs and the sample's), each several times
_STEADY_KEPT = 4


@dataclass(frozen=True)
class FlightCondition:
    """A steady flight condition for the VLM, SI/radians.

    alpha, beta: angle of attack and sideslip (rad; beta > 0 wind from the right).
    pb2v, qc2v, rb2v: non-dimensional rates (p b/2V, q c/2V, r b/2V) in ``rate_axes``:
    "body" (docs/conventions.md, the default) or "stability" (AVL's default: the body rates
    rotated by α).
    controls: control-variable values in degrees by name (gain × value = deflection).
    """

    alpha: float = 0.0
    beta: float = 0.0
    pb2v: float = 0.0
    qc2v: float = 0.0
    rb2v: float = 0.0
    controls: Mapping[str, float] = field(default_factory=dict)
    rate_axes: str = "body"

    def body_rates_nondim(self) -> tuple[float, float, float]:
        """(p̂, q̂, r̂) in body axes."""
        p, q, r = self.pb2v, self.qc2v, self.rb2v
        if self.rate_axes == "body":
            return p, q, r
        if self.rate_axes == "stability":
            ca, sa = np.cos(self.alpha), np.sin(self.alpha)
            return p * ca - r * sa, q, p * sa + r * ca
        raise InputError(f"rate_axes = {self.rate_axes!r}: expected 'body' or 'stability'")


@dataclass(frozen=True)
class AeroCoefficients:
    """Force and moment coefficients of one solution (docs/conventions.md, docs/cli.md).

    Body axes (x fwd, y right, z down) about the reference point: CX, CY, CZ, Cl, Cm, Cn
    (moments / (q S b), (q S c), (q S b)). CL: lift along the stability z axis (normal to the
    freestream, in the plane of symmetry, α only); CD: drag along the freestream; CS: side
    force along the wind y axis (right). CDi_trefftz, CL_trefftz, CY_trefftz: far-field values
    (AVL's Trefftz plane normal to x); e_span: span efficiency from them.
    """

    CX: float
    CY: float
    CZ: float
    Cl: float
    Cm: float
    Cn: float
    CL: float
    CD: float
    CS: float
    Cl_stab: float
    Cn_stab: float
    CDi_trefftz: float
    CL_trefftz: float
    CY_trefftz: float
    e_span: float
    # profile drag as AVL reports it (CDvis): the CDCL strips' drag along the stability x
    # axis plus the header's CDp; part of CD, CX, CY, CZ above
    CDv: float = 0.0

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class CirculationBasis:
    """Γ = G z for every flight condition on one (possibly damaged) configuration.

    keep: boolean mask of panels that carry circulation; G: (N, nz) with zero rows on removed
    panels; WG: (3, N, nz) induced velocity at the bound-vortex points per unit z, computed
    by ``induced_velocities`` on first use (the load forms below need only its components
    normal to the bound vortices, :meth:`VLMSystem.crossflow_basis`, a cheaper product).
    Q: (7, nz, nz) quadratic forms, zᵀ Q_k z = force / (q Sref) (k = 0..2, geometry frame),
    moment / (q Sref) (k = 3..5) and Trefftz CDi (k = 6); L: (2, nz) linear Trefftz CL, CY.
    Forces are bilinear in Γ and the velocities, both linear in z, so a new flight condition
    costs O(nz²), independent of the panel count.
    """

    keep: np.ndarray
    G: np.ndarray
    Q: np.ndarray
    L: np.ndarray
    method: str = "full"
    induced_velocities: Callable[[], np.ndarray] | None = field(default=None, repr=False)

    @cached_property
    def WG(self) -> np.ndarray:
        """(3, N, nz) induced velocity at the bound vortices per unit z (m/s per m/s of
        speed), computed on first use and kept."""
        if self.induced_velocities is None:
            raise InputError("this circulation basis was built without its induced velocities")
        return self.induced_velocities()


class VLMSystem:
    """Geometry-only VLM data for one lattice, built once and reused for every solve.

    core: vortex core model, "avl" (AVL 3.3x: tiny core within a component, 0.25 chord
    between components) or "none" (singular filaments).
    """

    def __init__(self, lattice: Lattice, core: str = "avl"):
        self.lattice = lattice
        ref = lattice.geometry.reference
        self.sref, self.cref, self.bref = ref.area, ref.chord, ref.span
        self.cdp = float(ref.cdp)  # AVL's header CDp, added to the totals as AVL does
        self.ref_point = np.asarray(ref.point, dtype=float)
        self.beta_pg = float(np.sqrt(1.0 - ref.mach**2))
        self.n = lattice.n_panels
        self.n_controls = len(lattice.controls)
        self.nz = 6 * (1 + self.n_controls)
        if core == "avl":
            cores = Cores.avl(lattice.component, lattice.component, lattice.width, lattice.chord)
        elif core == "none":
            cores = Cores.none(self.n, self.n)
        else:
            raise InputError(f"core = {core!r}: expected 'avl' or 'none'")
        self.core = core
        la = lattice
        self.aic = normalwash_matrix(la.rc, la.normal, la.ra, la.rb, cores, self.beta_pg)
        # induced velocity at the bound vortices, source-major: wv_src[j, :, i] at rv_i
        self.wv_src = horseshoe_velocities(
            la.rv, la.ra, la.rb, cores, self.beta_pg, skip_bound_diagonal=True
        )
        self.symmetry = lattice.geometry.symmetry
        for sign, ra, rb in self._image_vortices():
            self.aic += sign * normalwash_matrix(la.rc, la.normal, ra, rb, cores, self.beta_pg)
            self.wv_src += sign * horseshoe_velocities(la.rv, ra, rb, cores, self.beta_pg)
        # AVL's bodies: source/doublet lines set by V∞ and Ω alone; their velocity at the
        # control points and the bound vortices per unit U = (V∞, Ω/V), (N, 3, 6)
        self.bodies = body_lines(lattice.geometry, self.beta_pg)
        self.wc_body = self.wv_body = None
        if self.bodies is not None:
            geom = lattice.geometry
            self.wc_body = body_velocity(la.rc, self.bodies, geom, self.beta_pg)
            self.wv_body = body_velocity(la.rv, self.bodies, geom, self.beta_pg)
        self.bound = la.rb - la.ra
        self.arm = la.rv - self.ref_point
        self._close_wakes()
        self.rhs = self._rhs_basis()
        self._full: CirculationBasis | None = None
        # damaged configurations' bases by (method, packed keep-mask), for the methods whose
        # result depends on the mask alone (filled by testbed.damage.dvlm.damaged_basis)
        self.basis_cache: dict[tuple[str, bytes], CirculationBasis] = {}
        # the last few (α, β, deflections) → z of :meth:`steady_unknowns`: at a point-mass
        # sample every filter (and its log row) asks for the same condition several times
        self._steady: dict[tuple, np.ndarray] = {}

    def _image_vortices(self) -> list[tuple[float, np.ndarray, np.ndarray]]:
        """AVL's image horseshoes (aic.f VVOR; docs/vlm.md, "Image planes"): (sign, A, B)
        for the image about y = 0 (iYsym) and z = Zsym (iZsym) — the mirrored horseshoe run
        backwards, times the flag — and, with both, the doubly mirrored one as it is."""
        sym, la = self.symmetry, self.lattice
        out = []
        if sym.iy:
            ra, rb = la.rb * [1.0, -1.0, 1.0], la.ra * [1.0, -1.0, 1.0]
            out.append((float(sym.iy), ra, rb))
        if sym.iz:
            flip = np.array([1.0, 1.0, -1.0])
            shift = np.array([0.0, 0.0, 2.0 * sym.z_plane])
            out.append((float(sym.iz), la.rb * flip + shift, la.ra * flip + shift))
            if sym.iy:
                flip2 = np.array([1.0, -1.0, -1.0])
                out.append((float(sym.iy * sym.iz), la.ra * flip2 + shift, la.rb * flip2 + shift))
        return out

    # -- right-hand side --------------------------------------------------------------
    def _close_wakes(self) -> None:
        """NOWAKE surfaces (AVL's asetup): each strip's trailing-edge row of the influence
        matrix becomes ΣΓ_strip = 0 (its RHS row is zeroed in :meth:`_rhs_basis`)."""
        la = self.lattice
        for i in np.flatnonzero(la.wake_closed):
            self.aic[i, :] = 0.0
            self.aic[i, la.strip == la.strip[i]] = 1.0

    def _rhs_basis(self) -> np.ndarray:
        """B (N, nz): RHS = B z. Columns: −n·e_j for V∞ components, −(n × r)·e_j for Ω/V,
        then the same with ∂n/∂δ_k for each control k; zero rows on NOALBE surfaces (they
        see neither the freestream nor the rotation, AVL's LVALBE)."""
        la = self.lattice
        r = la.rc - self.ref_point
        blocks = [la.normal] + [c.dnormal for c in la.controls]
        cols = []
        for nv in blocks:
            cols.append(-nv)
            cols.append(-cross(nv, r))
        rows = la.sees_freestream & ~la.wake_closed
        b = np.concatenate(cols, axis=1) * rows[:, None]
        if self.wc_body is not None:  # bodies' velocity: on every surface, NOALBE too (AVL)
            body = [-np.einsum("nk,nku->nu", nv, self.wc_body) for nv in blocks]
            b += np.concatenate(body, axis=1) * ~la.wake_closed[:, None]
        return b

    def unknowns(self, fc: FlightCondition) -> np.ndarray:
        """z = [U, δ_1 U, …] for a flight condition (U per unit speed, geometry frame)."""
        ca, sa = math.cos(fc.alpha), math.sin(fc.alpha)
        cb, sb = math.cos(fc.beta), math.sin(fc.beta)
        u = [ca * cb, -sb, sa * cb, 0.0, 0.0, 0.0]
        if fc.pb2v or fc.qc2v or fc.rb2v:
            p, q, r = fc.body_rates_nondim()
            u[3:6] = (-2.0 * p / self.bref, 2.0 * q / self.cref, -2.0 * r / self.bref)
        return self.unknowns_from(u, self.control_vector(fc.controls))

    def steady_unknowns(
        self, alpha: float, beta: float, controls: Mapping[str, float]
    ) -> np.ndarray:
        """:meth:`unknowns` at zero body rates (the point-mass model's case), controls in
        degrees; the filters' hot path, without building a :class:`FlightCondition`. The
        last few conditions' z are kept (a copy is returned: the caller may change it)."""
        key = (alpha, beta, *controls.items())
        memo = self._steady
        z = memo.get(key)
        if z is None:
            ca, sa = math.cos(alpha), math.sin(alpha)
            cb, sb = math.cos(beta), math.sin(beta)
            z = self.unknowns_from(
                (ca * cb, -sb, sa * cb, 0.0, 0.0, 0.0), self.control_vector(controls)
            )
            if len(memo) >= _STEADY_KEPT:
                del memo[next(iter(memo))]  # the oldest
            memo[key] = z
        return z.copy()

    def control_vector(self, controls: Mapping[str, float]) -> list[float]:
        """e = [1, δ_1, …, δ_K] (radians, lattice order) from deflections in degrees by name;
        an unknown name raises, naming the known ones."""
        e = [1.0] + [0.0] * len(self.lattice.controls)
        slot = self._control_slot
        for name, value in controls.items():
            k = slot.get(name)
            if k is None:
                k = self.lattice.control_index(name)  # raises, naming the known ones
            e[k + 1] = math.radians(value)
        return e

    @staticmethod
    def unknowns_from(u: Sequence[float], e: Sequence[float]) -> np.ndarray:
        """z = e ⊗ U for U = (V∞, Ω̂) (6, geometry frame, per unit speed; Ω̂ = Ω/V in 1/m)
        and e = [1, δ_1, …, δ_K] (control deflections in radians, in lattice order)."""
        return np.multiply.outer(e, u).ravel()

    @cached_property
    def _control_slot(self) -> dict[str, int]:
        return {c.name: k for k, c in enumerate(self.lattice.controls)}

    def wind_force_coefficients(
        self,
        basis: CirculationBasis,
        alpha: float,
        beta: float,
        controls: Mapping[str, float] | None = None,
    ) -> np.ndarray:
        """[CL, CD, CS] only — the point-mass model's hot path (same values as
        :meth:`coefficients`, without the other outputs); controls in degrees."""
        z = self.unknowns(FlightCondition(alpha=alpha, beta=beta, controls=controls or {}))
        return self.wind_force_coefficients_z(basis, z, alpha, beta)

    def body_coefficients(
        self, basis: CirculationBasis, fc: FlightCondition
    ) -> tuple[np.ndarray, np.ndarray]:
        """Body-axis [CX, CY, CZ] and [Cl, Cm, Cn] only (the same values as
        :meth:`coefficients`)."""
        v = self.body_coefficients_z(basis, self.unknowns(fc))
        return v[0:3], v[3:6]

    @staticmethod
    def body_coefficients_z(basis: CirculationBasis, z: np.ndarray) -> np.ndarray:
        """[CX, CY, CZ, Cl, Cm, Cn] (6,) in body axes for an unknown vector z already formed
        (the six-DOF host's hot path)."""
        return BODY_SIGNS * ((basis.Q[0:6] @ z) @ z)

    def wind_force_coefficients_z(
        self, basis: CirculationBasis, z: np.ndarray, alpha: float, beta: float
    ) -> np.ndarray:
        """:meth:`wind_force_coefficients` for an unknown vector z already formed."""
        from testbed.vlm.kernels import wind_quadratic  # noqa: PLC0415 (numba on demand)

        return wind_quadratic(basis.Q, z, self.wind_axes(alpha, beta))

    @staticmethod
    def wind_axes(alpha: float, beta: float) -> np.ndarray:
        """(3, 3), rows: the lift (stability z, up), drag (freestream) and side (wind y,
        right) unit vectors in the geometry frame (docs/conventions.md); side = lift × drag."""
        ca, sa = math.cos(alpha), math.sin(alpha)
        cb, sb = math.cos(beta), math.sin(beta)
        return np.array([[-sa, 0.0, ca], [ca * cb, -sb, sa * cb], [ca * sb, cb, sa * sb]])

    # -- circulation ------------------------------------------------------------------
    def keep_mask(self, removed: np.ndarray | None) -> np.ndarray:
        """Boolean mask of kept panels from 0-based removed indices; checks the input."""
        keep = np.ones(self.n, dtype=bool)
        if removed is None or len(removed) == 0:
            return keep
        removed = np.asarray(removed)
        if removed.min() < 0 or removed.max() >= self.n:
            raise InputError(f"panel index out of range 1..{self.n}")
        keep[removed] = False
        if not keep.any():
            raise GeometryError("every panel removed: no lifting surface left")
        return keep

    def solve_full(self, keep: np.ndarray | None = None) -> CirculationBasis:
        """Fresh LU solve of the (damaged) system on the kept panels: the reference method."""
        if keep is None or keep.all():
            if self._full is None:
                self._full = self._basis_from_solve(np.ones(self.n, dtype=bool))
            return self._full
        return self._basis_from_solve(keep)

    @cached_property
    def lu(self) -> tuple[np.ndarray, np.ndarray]:
        """LU factors of the undamaged influence matrix."""
        return factorise(self.aic, self.lattice.geometry.source)

    @cached_property
    def lu_rows(self) -> np.ndarray:
        """(N,) where each row of the influence matrix sits in the pivoted LU factors
        (:attr:`lu`): P C = L U takes row r of C to row ``lu_rows[r]`` (from LAPACK's
        interchanges)."""
        perm = np.arange(self.n)
        for i, p in enumerate(self.lu[1]):
            perm[i], perm[p] = perm[p], perm[i]
        rows = np.empty(self.n, dtype=int)
        rows[perm] = np.arange(self.n)
        return rows

    @cached_property
    def inverse(self) -> np.ndarray:
        """Undamaged inverse M = C⁻¹ (for the exact damage update; built on first use)."""
        import scipy.linalg as sla  # noqa: PLC0415 (scipy only for the damage updates)

        return sla.lu_solve(self.lu, np.eye(self.n), check_finite=False)

    @cached_property
    def inverse_t(self) -> np.ndarray:
        """Mᵀ, contiguous, so that the columns M[:, R] of a removed set are rows."""
        return np.ascontiguousarray(self.inverse.T)

    @cached_property
    def induced_by_inverse(self) -> np.ndarray:
        """(N, 3N): row r = induced velocity at the bound vortices of Γ = M e_r (the
        circulation a unit boundary-condition residual on panel r causes). One-off O(N³);
        with it the exact damage update of the induced velocities costs O(N m)."""
        n = self.n
        return self.inverse_t @ self.wv_src.reshape(n, 3 * n)

    def induced(self, gamma: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Induced velocity (N, 3) at the bound vortices of circulation ``gamma`` (N,), or
        of ``gamma`` on ``rows`` only (then gamma has len(rows) entries)."""
        n = self.n
        if rows is None:
            return (gamma @ self.wv_src.reshape(n, 3 * n)).reshape(3, n).T
        return (gamma @ self.wv_src[rows].reshape(len(rows), 3 * n)).reshape(3, n).T

    def _basis_from_solve(self, keep: np.ndarray) -> CirculationBasis:
        """Γ = G z on the kept panels by a fresh solve (LAPACK's LU, gesv). numpy's solve
        unless the LU factors are already there (the exact low-rank update needs them): a
        one-off solve then needs no scipy (start-up). gesv is getrf + getrs, so both give the
        same basis (identical on this project's numpy and scipy builds)."""
        source = self.lattice.geometry.source
        if keep.all() and "lu" in self.__dict__:  # the factors the damage updates share
            import scipy.linalg as sla  # noqa: PLC0415

            g = sla.lu_solve(self.lu, self.rhs, check_finite=False)
            return self.basis_from_G(keep, g, "full")
        if keep.all():  # undamaged: the whole matrix, without copying it out first
            return self.basis_from_G(keep, solve(self.aic, self.rhs, source), "full")
        idx = np.flatnonzero(keep)
        g = np.zeros((self.n, self.nz))
        g[idx] = solve(self.aic[np.ix_(idx, idx)], self.rhs[idx], source)
        return self.basis_from_G(keep, g, "full")

    def basis_from_G(
        self, keep: np.ndarray, g: np.ndarray, method: str, wg: np.ndarray | None = None
    ) -> CirculationBasis:
        """Wrap a circulation basis with its load quadratic forms and its induced velocities
        WG (3, N, nz): ``wg`` if given, else computed from g when first asked for (the forms
        need only the cross-flow components, :meth:`crossflow_basis`)."""
        if wg is None:
            q, lin = self._quadratic_forms(g, self.crossflow_basis(g))
            # the velocity matrix, not the system: no reference cycle through basis_cache
            return CirculationBasis(keep, g, q, lin, method, partial(_induced, self.wv_src, g))
        q, lin = self._quadratic_forms(g, np.einsum("nca,anw->cnw", self._bound_frames, wg))
        return CirculationBasis(keep, g, q, lin, method, partial(_given, wg))

    def induced_basis(self, g_rows: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Induced velocities (3, N, nz) of a basis (N, nz), or of the basis rows ``g_rows``
        on panels ``rows`` only."""
        return _induced(self.wv_src if rows is None else self.wv_src[rows], g_rows)

    @cached_property
    def _bound_frames(self) -> np.ndarray:
        """(N, 2, 3) unit vectors e_a, e_b = b̂ × e_a normal to each bound vortex b̂: e_a =
        the unit of (the coordinate axis least aligned with b̂) × b̂, so that a vortex lying in
        a coordinate plane gets frame vectors with exact zeros, e_b then exactly that plane's
        normal axis (a planar surface's own field, normal to its plane, has no e_a
        component)."""
        b = self.bound
        length = np.linalg.norm(b, axis=1)
        bh = b / np.where(length > 0.0, length, 1.0)[:, None]
        ref = np.zeros_like(bh)
        ref[np.arange(self.n), np.argmin(np.abs(bh), axis=1)] = 1.0
        ea = cross(ref, bh)
        size = np.linalg.norm(ea, axis=1)
        ea /= np.where(size > 0.0, size, 1.0)[:, None]
        eb = cross(bh, ea)  # unit up to round-off; normalised, so that an axis is exactly one
        eb /= np.where(size > 0.0, np.linalg.norm(eb, axis=1), 1.0)[:, None]
        return np.stack([ea, eb], axis=1)

    @cached_property
    def _crossflow_blocks(self) -> list[tuple[slice | np.ndarray, int, slice | np.ndarray,
                                              np.ndarray, np.ndarray | None]]:  # fmt: skip
        """The induced velocities' components on the bound frames (:attr:`_bound_frames`) as
        dense blocks (target panels t, component c, source panels s, matrix (|s|, |t|),
        scale (|t|,) or None): e_c(t_i) · (velocity at t_i of unit Γ on s_j) = scale_i ·
        matrix[j, i], by target surface.

        Where e_c has one non-zero axis on a whole surface (a surface in a coordinate plane:
        e_b is that plane's normal), the block is a view of that component of the induced
        velocities, scaled after the product (no copy). Otherwise it is built, without the
        surfaces whose field is exactly zero on the frame's axes: a planar surface induces
        no velocity in its own plane, so a wing's and a tail's e_a components come from the
        other surfaces alone. Panel sets are slices where contiguous; adjacent surfaces
        with the same unscaled view share one (fewer BLAS calls: on OpenBLAS's two threads
        each call waits for the second core)."""
        w, frames = self.wv_src, self._bound_frames
        surface = self.lattice.surface
        groups = [_index(np.flatnonzero(surface == k)) for k in np.unique(surface)]
        index = np.arange(self.n)
        blocks: list = []
        views: dict[tuple[int, int], tuple | None] = {}  # the last unscaled view per (c, axis)
        for t in groups:
            for c in range(2):
                e = frames[t, c]
                axes = [a for a in range(3) if e[:, a].any()]
                if len(axes) == 1 and isinstance(t, slice):
                    scale = np.ascontiguousarray(e[:, axes[0]])
                    scale = None if np.all(scale == 1.0) else scale
                    last = views.get((c, axes[0]))
                    if scale is None and last is not None and last[0].stop == t.start:
                        t = slice(last[0].start, t.stop)  # one product for both surfaces
                        blocks = [b for b in blocks if b is not last]
                    block = (t, c, slice(0, self.n), w[:, axes[0], t], scale)
                    blocks.append(block)
                    views[(c, axes[0])] = block if scale is None else None
                    continue
                on = [src for src in groups if any(_nonzero(w, index[src], a, t) for a in axes)]
                if not on:
                    continue
                src = _index(np.concatenate([index[k] for k in on]))
                blocks.append((t, c, src, _projected(w, index[src], t, e, axes), None))
        return blocks

    @cached_property
    def _mirror(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(π, σ, s) on a lattice with an exact mirror symmetry about y = 0
        (:func:`_mirror_pairs`: π, σ), s (N, 2) = ±1 with S e_c(π(i)) = s_c(i) e_c(i) for
        the bound frames (:attr:`_bound_frames`), S = diag(1, −1, 1); None without the
        symmetry, with image planes (the induced velocities include the images' fields) or
        if the frames do not show it exactly."""
        pairs = None if self.symmetry.iy or self.symmetry.iz else _mirror_pairs(self.lattice)
        if pairs is None:
            return None
        pi, sigma = pairs
        frames = self._bound_frames
        image = frames[pi] * _FLIP_Y
        s = np.where((image * frames).sum(axis=2) < 0.0, -1.0, 1.0)
        if not np.array_equal(image, s[..., None] * frames):
            return None
        return pi, sigma, s

    @cached_property
    def _mirror_blocks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                      list[tuple[np.ndarray, np.ndarray, np.ndarray]],
                                      list[_MirrorProduct]]:  # fmt: skip
        """:attr:`_crossflow_blocks` for a mirror-symmetric lattice (:attr:`_mirror`): half
        the entries, for half the targets (T: the panels with π(i) ≥ i).

        A basis column g splits into parts g± = (g ± T g) / 2, (T g)_j = σ_j g_π(j), whose
        fields are (anti)symmetric: v±(x_π(i)) = ±S v±(x_i). So the field on T gives the
        whole, v(x_i) = v+ + v−, e_c·v(x_π(i)) = s_c(i) e_c(x_i)·(v+ − v−), and each part's
        field on T comes from half the sources: v±(x_i) = Σ_j g±_j (w(x_i; j) ± σ_j w(x_i;
        π(j))) over the pairs' first panels (π(j) > j) and, for the + (−) part, the panels
        in the plane with σ = +1 (−1), whose g± is g and whose term is w(x_i; j) alone: the
        product has half the rows and half the columns. On a target in the plane the part
        whose sign is not s_c(i) has no e_c component (the two expressions above agree
        there) and is left out; so are the source surfaces whose field on a target surface
        and its mirror is exactly zero (a planar surface's own, as in
        :attr:`_crossflow_blocks`). The combined rows are built once per lattice, both
        parts' from one read of the field: a product's rows are the pairs' then the plane's,
        its columns per target surface the plane's + targets, the pairs', the plane's −
        targets (the + part's a prefix, the − part's a suffix).

        Returns (T, the positions in T of the targets with a distinct mirror, those mirrors,
        per part (+, −): (source panels, π of them, the input weight ±σ_j), the products
        [(part, c, source positions in the part's sources, target positions in T, matrix
        (sources, targets))], consecutive target surfaces with the same sources sharing
        one)."""
        pi, sigma, _ = self._mirror
        index = np.arange(self.n)
        targets = np.flatnonzero(pi >= index)
        paired = pi[targets] > targets
        sources = [np.flatnonzero((pi > index) | ((pi == index) & (sigma == part)))
                   for part in _MIRROR_SIGNS]  # fmt: skip
        groups = self._mirror_groups(targets, paired)
        products = _mirror_products(groups, sources, self.n)
        for g in groups:  # fill: the pairs' rows of both parts from one read of the field
            self._fill_mirror_group(g, targets)
        parts = [(src, pi[src], part * sigma[src])
                 for src, part in zip(sources, _MIRROR_SIGNS, strict=True)]  # fmt: skip
        return targets, np.flatnonzero(paired), pi[targets[paired]], parts, products

    def _mirror_groups(self, targets: np.ndarray, paired: np.ndarray) -> list[_MirrorGroup]:
        """The :class:`_MirrorGroup` of each frame component c and target surface of
        :attr:`_mirror_blocks` (c outer, surfaces in number order), their blocks not placed
        yet. targets: T (panel indices); paired: whether each has a distinct mirror."""
        pi, sigma, s = self._mirror
        w, frames = self.wv_src, self._bound_frames
        index = np.arange(self.n)
        surface = self.lattice.surface
        kinds = np.unique(surface)
        by_surface = [np.flatnonzero((pi >= index) & (surface == k)) for k in kinds]
        # per (c, target surface): its targets ordered [plane +, pairs, plane −] (the +
        # part's columns a prefix, the − part's a suffix), the pairs' first panels and the
        # plane's panels among the sources whose field there is not exactly zero
        groups = []
        for c in range(2):
            for k in kinds:
                tpos_k = np.flatnonzero(surface[targets] == k)
                t = targets[tpos_k]
                axes = [a for a in range(3) if frames[t, c, a].any()]
                cover = _index(np.union1d(t, pi[t]))  # the surface's targets and mirrors
                on = np.concatenate([rows for rows in by_surface if rows.size and any(
                    _nonzero(w, rows, a, cover) for a in axes)] or [index[:0]])  # fmt: skip
                on.sort()
                plane = [tpos_k[~paired[tpos_k] & (s[t, c] == part)] for part in _MIRROR_SIGNS]
                tord = np.concatenate([plane[0], tpos_k[paired[tpos_k]], plane[1]])
                pairs = on[pi[on] > on]
                fixed = [on[(pi[on] == on) & (sigma[on] == part)] for part in _MIRROR_SIGNS]
                split = (plane[0].size, tord.size - plane[1].size)
                groups.append(_MirrorGroup(c, tord, axes, pairs, fixed, split))
        return groups

    def _fill_mirror_group(self, g: _MirrorGroup, targets: np.ndarray) -> None:
        """Write a group's blocks of :attr:`_mirror_blocks` (placed by
        :func:`_mirror_products`): the plane's source panels' rows, their own field alone,
        then the pairs' rows of both parts from one read of the field (m/s per unit Γ on
        the frame vector e_c). targets: T."""
        pi, sigma, _ = self._mirror
        w = self.wv_src
        t = targets[g.order]
        e = self._bound_frames[t, g.c]
        lo, hi = g.split
        blocks: list[np.ndarray | None] = []
        for p, (first, last) in enumerate(((0, hi), (lo, t.size))):
            if g.place[p] is None:
                blocks.append(None)
                continue
            matrix, col = g.place[p]
            blocks.append(matrix[:, col : col + last - first])
            if g.fixed[p].size:  # the plane's panels: their own field alone
                _projected(w, g.fixed[p], _index(t[first:last]), e[first:last], g.axes,
                           blocks[-1][g.pairs.size :])  # fmt: skip
        if g.pairs.size:
            _mirror_pairs_rows(w, g.pairs, pi[g.pairs], sigma[g.pairs], _index(t), e,
                               g.axes, g.split, blocks)  # fmt: skip

    def crossflow_basis(self, g: np.ndarray) -> np.ndarray:
        """(2, N, nz) components on the bound frames e_a, e_b (:attr:`_bound_frames`) of the
        induced velocity at the bound vortices of a basis g (N, nz), m/s per unit z: all the
        Kutta–Joukowski loads need (v × l has no part along l), from the non-zero blocks of
        :attr:`_mirror_blocks` where they pay (:attr:`_mirror_pays`), else of
        :attr:`_crossflow_blocks`."""
        # columns of g that are exactly zero (a right-hand side that is zero on every panel,
        # e.g. a rudder's rolling-rate term) induce nothing: the products skip them
        live = np.flatnonzero(g.any(axis=0))
        gt = np.ascontiguousarray(g[:, live].T)  # (live, N), C order: BLAS's fastest layout
        if not self._mirror_pays:
            out = np.zeros((2, live.size, self.n))  # (c, z, target): each block's rows at once
            for t, c, src, matrix, scale in self._crossflow_blocks:
                v = gt[:, src] @ matrix
                out[c][:, t] = v if scale is None else v * scale
        else:
            out = self._mirror_crossflow(gt)
        if live.size < g.shape[1]:
            full = np.zeros((2, g.shape[1], self.n))
            full[:, live] = out
            out = full
        return out.transpose(0, 2, 1)

    @cached_property
    def _mirror_pays(self) -> bool:
        """Whether the load forms take the mirror blocks (:attr:`_mirror_blocks`): on a
        mirror-symmetric lattice of MIRROR_PANELS panels or more that is not planar. A
        planar lattice's field is normal to its plane, so its direct blocks are one view of
        that component, nothing to build, and the mirror blocks' build costs more than a
        fresh solve's product saves (the 3200-panel paper wing: 26.6 ms against 13.5 ms for
        the direct blocks' zero checks, product 6.9 against 10.4 ms)."""
        if self.n < MIRROR_PANELS or self._mirror is None:
            return False
        ends = np.concatenate([self.lattice.ra, self.lattice.rb])
        return not any(np.ptp(ends[:, a]) == 0.0 for a in range(3))

    def _mirror_crossflow(self, gt: np.ndarray) -> np.ndarray:
        """(2, k, N) cross-flow components of the basis columns gt (k, N) on a
        mirror-symmetric lattice, by parts (:attr:`_mirror_blocks`)."""
        targets, pairs, mirrors, parts, products = self._mirror_blocks
        z = [0.5 * (gt[:, src] + weight * gt[:, partner]) for src, partner, weight in parts]
        h = np.zeros((2, 2, gt.shape[0], targets.size))  # (part, c, z, target in T)
        for p, c, spos, tpos, matrix in products:
            h[p, c][:, tpos] = z[p][:, spos] @ matrix
        out = np.empty((2, gt.shape[0], self.n))
        out[:, :, targets] = h[0] + h[1]
        sign = self._mirror[2][targets[pairs]].T[:, None, :]  # s_c of the pairs' targets
        out[:, :, mirrors] = (h[0][..., pairs] - h[1][..., pairs]) * sign
        return out

    def extended_quadratic_forms(
        self, basis: CirculationBasis, panels: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Q, L for Γ = G z + Σ_j y_j e_{panels_j}: the loads of a basis plus free circulation
        y (per unit speed) on ``panels``, as quadratic forms in [z, y] (the F1 filters'
        model, O((nz + k)²) per evaluation)."""
        e = np.zeros((self.n, len(panels)))
        e[panels, np.arange(len(panels))] = 1.0
        g = np.hstack([basis.G, e])
        return self._quadratic_forms(g, self.crossflow_basis(g))

    @cached_property
    def _geometric_load_rates(self) -> tuple[np.ndarray, np.ndarray]:
        """The Γ-independent parts of the load per unit Γ and unit z: (force, moment), each
        (N, 3, nz) — freestream and rotation on the bound vortex and the trailing-leg
        pieces (the same model as :meth:`panel_forces`)."""
        la = self.lattice
        # z columns 0:3 (freestream) and 3:6 (rotation) only: controls move no air
        lx = skew(self.bound)
        ax = skew(self.arm)
        p_f = np.zeros((self.n, 3, self.nz))
        p_f[:, :, 0:3] = -lx  # vel × l = -[l]× vel, vel = V + [arm]× W
        p_f[:, :, 3:6] = -lx @ ax
        if self.wv_body is not None:  # + the bodies' velocity, linear in (V, W)
            p_f[:, :, 0:6] += -lx @ self.wv_body
        leg_arm = la.leg_mid - self.ref_point
        gx = skew(la.leg_vec)
        lax = skew(leg_arm)
        leg_v = -gx  # (N, 2, 3, 3)
        leg_w = -gx @ lax
        p_m = ax @ p_f
        p_f[:, :, 0:3] += leg_v.sum(axis=1)
        p_f[:, :, 3:6] += leg_w.sum(axis=1)
        p_m[:, :, 0:3] += (lax @ leg_v).sum(axis=1)
        p_m[:, :, 3:6] += (lax @ leg_w).sum(axis=1)
        load = la.counts_load[:, None, None]  # NOLOAD surfaces' loads leave the totals
        return p_f * load, p_m * load

    @cached_property
    def _strip_load(self) -> np.ndarray:
        """(S,) 1.0 for strips whose loads count, 0.0 on NOLOAD surfaces."""
        out = np.zeros(self.lattice.n_strips_total)
        out[self.lattice.strip] = self.lattice.counts_load
        return out

    @cached_property
    def _strip_sum(self) -> np.ndarray:
        """(S, N) 0/1 matrix summing panel circulations into strip circulations."""
        out = np.zeros((self.lattice.n_strips_total, self.n))
        out[self.lattice.strip, np.arange(self.n)] = 1.0
        return out

    @cached_property
    def _crossflow_load_rates(self) -> tuple[np.ndarray, ...]:
        """(N, 3) each: the force and the moment (about the reference point) on panel n per
        unit Γ_n and unit cross-flow component v_a, v_b on its bound frame: v × l =
        |l| (v_b e_a − v_a e_b) (e_b = l̂ × e_a); zero on NOLOAD surfaces."""
        frames = self._bound_frames
        scale = np.linalg.norm(self.bound, axis=1) * self.lattice.counts_load
        fa, fb = -scale[:, None] * frames[:, 1], scale[:, None] * frames[:, 0]
        return fa, fb, cross(self.arm, fa), cross(self.arm, fb)

    def _quadratic_forms(self, g: np.ndarray, vperp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Q, L of :class:`CirculationBasis`: Γ-independent rates plus the induced part, from
        the basis g (N, nz) and its cross-flow velocities vperp (2, N, nz)
        (:meth:`crossflow_basis`).

        g may have columns beyond the nz flight-condition unknowns — circulation added on
        chosen panels (:meth:`extended_quadratic_forms`); they move no air, so their
        Γ-independent rates are zero.
        """
        nz = g.shape[1]
        p_f, p_m = self._geometric_load_rates
        if nz > self.nz:
            pad = ((0, 0), (0, 0), (0, nz - self.nz))
            p_f, p_m = np.pad(p_f, pad), np.pad(p_m, pad)
        fa, fb, ma, mb = self._crossflow_load_rates
        va, vb = vperp[0][:, None, :], vperp[1][:, None, :]
        # (p + fa va) + fb vb in three work arrays, not six (a new large array costs its
        # first touch's page faults)
        induced = np.multiply(fa[:, :, None], va)
        p_f = np.add(p_f, induced, out=induced)
        part = np.multiply(fb[:, :, None], vb)
        p_f += part
        induced = np.multiply(ma[:, :, None], va)
        p_m = np.add(p_m, induced, out=induced)
        p_m += np.multiply(mb[:, :, None], vb, out=part)
        q = np.empty((7, nz, nz))
        n = g.shape[0]
        # Q_k[z, w] = Σ_n g[n, z] p[n, k, w], as one BLAS product (einsum: 20-30× slower)
        q[0:3] = (g.T @ p_f.reshape(n, 3 * nz)).reshape(nz, 3, nz).transpose(1, 0, 2)
        q[3:6] = (g.T @ p_m.reshape(n, 3 * nz)).reshape(nz, 3, nz).transpose(1, 0, 2)
        q[0:6] *= 2.0 / self.sref
        q[3:6] /= np.array([self.bref, self.cref, self.bref])[:, None, None]
        a, b, vy, vz = self._trefftz_geometry
        gs = self._strip_sum @ g
        gl = gs * self._strip_load[:, None]  # loaded strips; every wake induces
        dy = b[:, 0] - a[:, 0]
        dz = b[:, 1] - a[:, 1]
        q[6] = (gl.T @ (dz[:, None] * (vy @ gs) - dy[:, None] * (vz @ gs))) / self.sref
        lin = np.stack([2.0 * dy @ gl, -2.0 * dz @ gl]) / self.sref
        return q, lin

    # -- forces -----------------------------------------------------------------------
    def coefficients(
        self, basis: CirculationBasis, fc: FlightCondition, gamma: np.ndarray | None = None
    ) -> AeroCoefficients:
        """Force and moment coefficients for a flight condition on a solved configuration.

        With the basis alone this is the O(nz²) quadratic-form evaluation. gamma (per unit
        speed) overrides the basis' circulation — e.g. a filter's estimate — and the loads
        are then summed panel by panel (:meth:`panel_forces`).
        """
        z = self.unknowns(fc)
        if gamma is None and self._profile_strips is not None:
            gamma = basis.G @ z  # CDCL drag is not quadratic in Γ: sum the strips
        if gamma is None:
            qz = basis.Q @ z
            vals = qz @ z
            lin = basis.L @ z
            cf, cm = vals[0:3], vals[3:6]
            tp = {"CDi_trefftz": vals[6], "CL_trefftz": lin[0], "CY_trefftz": lin[1]}
            return self._assemble(cf, cm, tp, fc)
        return self.coefficients_of(np.where(basis.keep, gamma, 0.0), fc)

    def coefficients_of(
        self, gamma: np.ndarray, fc: FlightCondition, vind: np.ndarray | None = None
    ) -> AeroCoefficients:
        """Coefficients of a given circulation (per unit speed; removed panels zero), summed
        panel by panel. vind (N, 3), the induced velocity at the bound vortices, is computed
        (O(N²)) unless given."""
        z = self.unknowns(fc)
        if vind is None:
            vind = self.induced(gamma)
        fb, fl, leg_arm = self.panel_forces(gamma, vind, z[:3], z[3:6])
        force = fb.sum(axis=0) + fl.sum(axis=(0, 1))
        moment = cross(self.arm, fb).sum(axis=0) + cross(leg_arm, fl).sum(axis=(0, 1))
        cdv = 0.0
        if self._profile_strips is not None:
            f_v, m_v = self.profile_loads(fb, fl, z[:3], z[3:6], fc.alpha)
            force, moment = force + f_v, moment + m_v
            cdv = (math.cos(fc.alpha) * f_v[0] + math.sin(fc.alpha) * f_v[2]) / self.sref
        cf = force / self.sref
        cm = moment / self.sref / np.array([self.bref, self.cref, self.bref])
        return self._assemble(cf, cm, self.trefftz(gamma), fc, cdv)

    def panel_forces(
        self, gamma: np.ndarray, vind: np.ndarray, v: np.ndarray, w: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Forces / q, geometry frame, as AVL's SFFORC: Kutta–Joukowski on each bound vortex
        (velocity = freestream + rotation + induced) → (N, 3), and on the two on-surface
        trailing-leg pieces (freestream + rotation only) → (N, 2, 3), with their arms about
        the reference point (N, 2, 3)."""
        la = self.lattice
        leg_arm = la.leg_mid - self.ref_point
        if w.any():
            vel = v + cross(self.arm, w) + vind
            vleg = v + cross(leg_arm, w)
        else:  # no rotation (point-mass use): skip the zero cross products
            vel = v + vind
            vleg = np.broadcast_to(v, la.leg_vec.shape)
        if self.wv_body is not None:
            vel = vel + self.wv_body @ np.concatenate([v, w])
        load = la.counts_load
        fb = 2.0 * (gamma * load)[:, None] * cross(vel, self.bound)
        fl = 2.0 * (gamma * load)[:, None, None] * cross(vleg, la.leg_vec)
        return fb, fl, leg_arm

    @cached_property
    def _profile_strips(self) -> dict[str, np.ndarray] | None:
        """The strips with a CDCL polar (AVL's LVISCSTRP: CD0 ≠ 0) on loaded surfaces, and
        what their profile drag needs; None when there are none."""
        la = self.lattice
        first = np.zeros(la.n_strips_total, dtype=int)
        first[la.strip[::-1]] = np.arange(la.n_panels)[::-1]
        on = (la.polar[first, 3] != 0.0) & la.counts_load[first]
        if not on.any():
            return None
        j = first[on]
        d = la.rb[j] - la.ra[j]
        dyz = np.hypot(d[:, 1], d[:, 2])
        return {
            "strips": np.flatnonzero(on),
            "polar": la.polar[j],
            "span": np.column_stack([np.zeros(j.size), d[:, 1] / dyz, d[:, 2] / dyz]),
            "area": la.chord[j] * la.width[j],
            "arm": la.quarter_chord[j] - self.ref_point,
        }

    def profile_loads(
        self, fb: np.ndarray, fl: np.ndarray, v: np.ndarray, w: np.ndarray, alpha: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Profile drag of the CDCL strips as AVL's SFFORC adds it (docs/vlm.md, "Profile
        drag"): the strip's lift coefficient c_l = ĺ · (strip force / q S_strip), ĺ the unit
        of (stability x axis) × (strip span direction); c_d from the strip's polar
        (:func:`cdcl`); the force c_d |v| v S_strip along the local velocity v = V∞ + Ω × r
        at the strip's quarter-chord point, acting there. Returns (force, moment about the
        reference point) / q, geometry frame; fb, fl the inviscid panel and leg forces."""
        ps = self._profile_strips
        if ps is None:
            return np.zeros(3), np.zeros(3)
        f = fb + fl.sum(axis=1)
        cf = (self._strip_sum @ f)[ps["strips"]] / ps["area"][:, None]
        udrag = np.array([math.cos(alpha), 0.0, math.sin(alpha)])
        ulift = cross(np.broadcast_to(udrag, ps["span"].shape), ps["span"])
        mag = np.linalg.norm(ulift, axis=1)
        ulift = np.where(mag[:, None] > 0.0, ulift / np.where(mag > 0.0, mag, 1.0)[:, None],
                         [0.0, 0.0, 1.0])  # fmt: skip
        cd = cdcl(ps["polar"], (ulift * cf).sum(axis=1))
        veff = v + cross(ps["arm"], np.broadcast_to(w, ps["arm"].shape))
        fv = veff * (np.linalg.norm(veff, axis=1) * cd * ps["area"])[:, None]
        return fv.sum(axis=0), cross(ps["arm"], fv).sum(axis=0)

    def coefficient_gradient(
        self,
        basis: CirculationBasis,
        fc: FlightCondition,
        panels: np.ndarray,
        gamma: np.ndarray | None = None,
        vind: np.ndarray | None = None,
    ) -> dict[str, np.ndarray]:
        """Analytic ∂(coefficient)/∂Γ_j for the 0-based ``panels`` j (Γ per unit speed, m).

        The loads are quadratic in Γ: ∂F/∂Γ_j = 2(v_j × l_j) + 2 Σ_n Γ_n (W_nj × l_n) + the
        trailing-leg pieces, v_j the local velocity at bound vortex j; moments likewise with
        the arms. Keys as :class:`AeroCoefficients` for CX…Cn, CL, CD, CS; each (len(panels),).
        Used for the filters' Jacobians (paper Eq. 21, B block). vind (N, 3): the induced
        velocity of gamma at the bound vortices, if already known.
        """
        z = self.unknowns(fc)
        v, w = z[:3], z[3:6]
        if gamma is None:
            gamma = basis.G @ z
        gamma = np.where(basis.keep, gamma, 0.0)
        la = self.lattice
        if vind is None:
            vind = self.induced(gamma)
        j = np.asarray(panels)
        leg_arm = la.leg_mid[j] - self.ref_point
        if w.any():
            vel = v + cross(self.arm[j], w) + vind[j]
            vleg = v + cross(leg_arm, w)
        else:
            vel = v + vind[j]
            vleg = np.broadcast_to(v, leg_arm.shape)
        if self.wv_body is not None:
            vel = vel + self.wv_body[j] @ np.concatenate([v, w])
        load = la.counts_load
        own = 2.0 * cross(vel, self.bound[j]) * load[j][:, None]  # (k, 3)
        wj = self.wv_src[j].transpose(2, 0, 1)  # (N, k, 3): velocity at n from vortex j
        ind = 2.0 * (gamma * load)[:, None, None] * cross(wj, self.bound[:, None, :])  # (N,k,3)
        legs = 2.0 * cross(vleg, la.leg_vec[j]) * load[j][:, None, None]  # (k, 2, 3)
        d_force = own + ind.sum(axis=0) + legs.sum(axis=1)
        d_moment = (
            cross(self.arm[j], own)
            + cross(self.arm[:, None, :], ind).sum(axis=0)
            + cross(leg_arm, legs).sum(axis=1)
        )
        cf = d_force / self.sref
        cm = d_moment / self.sref / np.array([self.bref, self.cref, self.bref])
        lift_dir, drag_dir, side_dir = self.wind_axes(fc.alpha, fc.beta)
        cfb = cf @ GEOM_TO_BODY.T
        cmb = cm @ GEOM_TO_BODY.T
        return {
            "CX": cfb[:, 0],
            "CY": cfb[:, 1],
            "CZ": cfb[:, 2],
            "Cl": cmb[:, 0],
            "Cm": cmb[:, 1],
            "Cn": cmb[:, 2],
            "CL": cf @ lift_dir,
            "CD": cf @ drag_dir,
            "CS": cf @ side_dir,
        }

    def _assemble(
        self,
        cf: np.ndarray,
        cm: np.ndarray,
        tp: dict[str, float],
        fc: FlightCondition,
        cdv: float = 0.0,
    ) -> AeroCoefficients:
        """Coefficients in the reported axes from geometry-frame force/moment coefficients.

        As AVL reports them (aero.f, atpforc.f): with a y-symmetry plane (iYsym = 1) the
        given half's X, Z forces, pitching moment and Trefftz lift and drag doubled, its
        side force, rolling and yawing moments zeroed; then the header's CDp along the
        freestream (CDp |V| V, no moment)."""
        cl, cd_ff = float(tp["CL_trefftz"]), float(tp["CDi_trefftz"])
        cy = float(tp["CY_trefftz"])
        if self.symmetry.iy == 1:
            cf = cf * np.array([2.0, 0.0, 2.0])
            cm = cm * np.array([0.0, 2.0, 0.0])
            cl, cd_ff, cy, cdv = 2.0 * cl, 2.0 * cd_ff, 0.0, 2.0 * cdv
        if self.bodies is not None:  # AVL adds the bodies after the symmetry doubling
            z = self.unknowns(fc)
            f_b, m_b = body_loads(self.bodies, z[:3], z[3:6], self.beta_pg, self.ref_point)
            cf = cf + f_b / self.sref
            cm = cm + m_b / self.sref / np.array([self.bref, self.cref, self.bref])
        if self.cdp:
            v = self.unknowns(fc)[:3]
            cf = cf + self.cdp * np.linalg.norm(v) * v
        cfb = GEOM_TO_BODY @ cf
        cmb = GEOM_TO_BODY @ cm
        ca, sa = np.cos(fc.alpha), np.sin(fc.alpha)
        lift_dir, drag_dir, side_dir = self.wind_axes(fc.alpha, fc.beta)
        ar = self.bref**2 / self.sref
        e = (cl**2 + cy**2) / (np.pi * ar * cd_ff) if cd_ff > 0 else float("nan")
        return AeroCoefficients(
            CX=float(cfb[0]),
            CY=float(cfb[1]),
            CZ=float(cfb[2]),
            Cl=float(cmb[0]),
            Cm=float(cmb[1]),
            Cn=float(cmb[2]),
            CL=float(cf @ lift_dir),
            CD=float(cf @ drag_dir),
            CS=float(cf @ side_dir),
            Cl_stab=float(cmb[0] * ca + cmb[2] * sa),
            Cn_stab=float(cmb[2] * ca - cmb[0] * sa),
            CDi_trefftz=cd_ff,
            CL_trefftz=cl,
            CY_trefftz=cy,
            e_span=float(e),
            CDv=float(cdv + self.cdp),
        )

    # -- Trefftz plane ----------------------------------------------------------------
    @cached_property
    def _trefftz_geometry(self) -> tuple[np.ndarray, ...]:
        """Per strip: trailing-vortex points (y, z) at A and B, and the 2-D velocity
        matrices (vy, vz per unit strip circulation) at the strips' field points, plane
        normal to x (AVL), the image planes' wakes included (:attr:`_trefftz_images`)."""
        a, b, c = self._trefftz_points
        vy, vz = _point_vortex_pairs(c, a, b)
        for _, vy_i, vz_i in self._trefftz_images:
            vy, vz = vy + vy_i, vz + vz_i
        return a, b, vy, vz

    @cached_property
    def _trefftz_points(self) -> tuple[np.ndarray, ...]:
        """Per strip, (y, z) of its trailing legs A and B and its field point (its first
        panel's, as AVL's TPFORC)."""
        la = self.lattice
        first = np.zeros(la.n_strips_total, dtype=int)
        first[la.strip[::-1]] = np.arange(la.n_panels)[::-1]
        return la.ra[first][:, 1:], la.rb[first][:, 1:], la.rc[first][:, 1:]

    @cached_property
    def _trefftz_images(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """The image planes' wakes in the Trefftz plane (AVL's TPFORC): (plane, vy, vz) for
        the wake pairs mirrored about y = 0 ("y"), z = Zsym ("z") and both ("yz"), each
        times −flag (the doubly mirrored one +iy·iz)."""
        a, b, c = self._trefftz_points
        sym = self.symmetry
        planes = []
        if sym.iy:
            planes.append(("y", -float(sym.iy), np.array([-1.0, 1.0]), np.zeros(2)))
        if sym.iz:
            zoff = np.array([0.0, 2.0 * sym.z_plane])
            planes.append(("z", -float(sym.iz), np.array([1.0, -1.0]), zoff))
            if sym.iy:
                planes.append(("yz", float(sym.iy * sym.iz), np.array([-1.0, -1.0]), zoff))
        out = []
        for name, sign, flip, off in planes:
            vy, vz = _point_vortex_pairs(c, a * flip + off, b * flip + off)
            out.append((name, sign * vy, sign * vz))
        return out

    def trefftz(self, gamma: np.ndarray) -> dict[str, float]:
        """Far-field CL, CY, induced drag CDi and span efficiency from strip circulations.

        AVL's TPFORC: each strip sheds its total circulation at its edges; 2-D point vortices
        in the plane normal to x; CDi = Σ Γ_s (Δz v_y − Δy v_z) / S.
        """
        a, b, vy, vz = self._trefftz_geometry
        gs = np.bincount(self.lattice.strip, weights=gamma, minlength=a.shape[0])
        gl = gs * self._strip_load  # NOLOAD strips' loads left out, their wakes not
        dy = b[:, 0] - a[:, 0]
        dz = b[:, 1] - a[:, 1]
        vys = vy @ gs
        vzs = vz @ gs
        cl = 2.0 * (gl * dy).sum() / self.sref
        cy = -2.0 * (gl * dz).sum() / self.sref
        cd = (gl * (dz * vys - dy * vzs)).sum() / self.sref
        return {"CDi_trefftz": float(cd), "CL_trefftz": float(cl), "CY_trefftz": float(cy)}


@dataclass
class _MirrorGroup:
    """One target surface's frame component c in :attr:`VLMSystem._mirror_blocks`: its
    targets' positions in T ordered [plane +, pairs, plane −] (order), the frame's non-zero
    axes there, the pairs' first panels and, per part, the plane's panels among the source
    surfaces whose field there is not exactly zero, the + part's columns order[:split[1]]
    and the − part's order[split[0]:], and where each part's block sits (matrix, first
    column), None where the part has none."""

    c: int
    order: np.ndarray
    axes: list[int]
    pairs: np.ndarray
    fixed: list[np.ndarray]
    split: tuple[int, int]
    place: list[tuple[np.ndarray, int] | None] = field(default_factory=lambda: [None, None])


_MIRROR_SIGNS = (1.0, -1.0)  # the parts g+, g− of VLMSystem._mirror_blocks
# (part, c, source positions, target positions in T, matrix): VLMSystem._mirror_blocks
_MirrorProduct = tuple[int, int, slice | np.ndarray, slice | np.ndarray, np.ndarray]


def _mirror_products(groups: list[_MirrorGroup], sources: list[np.ndarray],
                     n: int) -> list[_MirrorProduct]:  # fmt: skip
    """The products of :attr:`VLMSystem._mirror_blocks` for its groups (their matrices
    allocated, not filled; each group's ``place`` set): per (part, c), consecutive groups
    whose rows (the pairs' first panels, then the part's plane panels) are the same share
    one matrix, their columns side by side. sources: each part's source panels; n: the
    lattice's panel count."""
    merged: dict[tuple[int, int], list] = {}  # (part, c) → [[rows, [group, ...]], ...]
    for g in groups:
        for p in range(2):
            rows = np.concatenate([g.pairs, g.fixed[p]])
            cols = g.order[: g.split[1]] if p == 0 else g.order[g.split[0] :]
            if rows.size == 0 or cols.size == 0:
                continue
            runs = merged.setdefault((p, g.c), [])
            if runs and np.array_equal(runs[-1][0], rows):
                runs[-1][1].append((g, cols))
            else:
                runs.append([rows, [(g, cols)]])
    where = [np.full(n, -1), np.full(n, -1)]  # a panel's place in sources[p]
    for p in range(2):
        where[p][sources[p]] = np.arange(sources[p].size)
    # the matrices share one buffer: numpy asks the kernel for huge pages for an
    # allocation of 4 MB or more, whose first touch then takes a fraction of the page
    # faults of separate ~2-3 MB arrays (measured: 8.4 MB, 0.6 k faults against 2 k)
    sizes = [rows.size * sum(cols.size for _, cols in run)
             for runs in merged.values() for rows, run in runs]  # fmt: skip
    store, used = np.empty(sum(sizes)), 0
    products = []
    for (p, c), runs in merged.items():
        for rows, run in runs:
            width = sum(cols.size for _, cols in run)
            matrix = store[used : used + rows.size * width].reshape(rows.size, width)
            used += matrix.size
            col = 0
            for g, cols in run:
                g.place[p] = (matrix, col)
                col += cols.size
            tpos = np.concatenate([cols for _, cols in run])
            products.append((p, c, _index(where[p][rows]), _index(tpos), matrix))
    return products


_FLIP_Y = np.array([1.0, -1.0, 1.0])  # S: the mirror about y = 0


def _mirror_pairs(lattice: Lattice) -> tuple[np.ndarray, np.ndarray] | None:
    """The lattice's exact mirror symmetry about y = 0, if it has one: (π, σ). π (N,) is
    each panel's mirror image (π(π(i)) = i; π(i) = i in the plane y = 0); σ (N,) = +1 where
    the image's bound vortex runs from the mirror of B to that of A (a mirrored half's
    panels), −1 where from the mirror of A to that of B (a panel in the plane).

    A mirrored filament's field at the mirrored point is −S times the original's, S =
    diag(1, −1, 1) (Biot–Savart: dl × r of mirrored vectors), so a horseshoe's field obeys
    w(S x; π(j)) = σ_j S w(x; j) — the cores too, as they are the same on a panel and its
    image (same component, strip width and chord). None unless the vortex points, ends and
    cores match their mirror images exactly.
    """
    la, n = lattice, lattice.n_panels
    mirrored = la.rv * _FLIP_Y
    a, b = np.lexsort(la.rv.T[::-1]), np.lexsort(mirrored.T[::-1])
    if not np.array_equal(la.rv[a], mirrored[b]):
        return None
    pi = np.empty(n, dtype=np.intp)
    pi[b] = a  # the vortex point of panel a[k] is the mirror of panel b[k]'s
    if not (np.array_equal(pi[pi], np.arange(n)) and all(
            np.array_equal(x[pi], x) for x in (la.component, la.width, la.chord))):  # fmt: skip
        return None
    ra, rb = la.ra[pi] * _FLIP_Y, la.rb[pi] * _FLIP_Y
    rev = (ra == la.rb).all(axis=1) & (rb == la.ra).all(axis=1)
    same = (ra == la.ra).all(axis=1) & (rb == la.rb).all(axis=1)
    if not np.all(rev ^ same):
        return None
    return pi, np.where(rev, 1.0, -1.0)


def _index(idx: np.ndarray) -> slice | np.ndarray:
    """A sorted index array as the slice it spans when it has no gaps (views, not copies)."""
    if idx.size and idx[-1] - idx[0] + 1 == idx.size:
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


def _induced(wv_src: np.ndarray, g_rows: np.ndarray) -> np.ndarray:
    """Induced velocities (3, N, nz) at the bound vortices of basis rows g_rows (k, nz) on
    the sources of wv_src (k, 3, N) (:meth:`VLMSystem.induced_basis`)."""
    k, _, n = wv_src.shape
    wg_t = g_rows.T @ wv_src.reshape(k, 3 * n)  # (nz, 3N)
    return wg_t.reshape(-1, 3, n).transpose(1, 2, 0)


def _nonzero(w: np.ndarray, rows: np.ndarray, a: int, t: slice | np.ndarray) -> bool:
    """Whether the block w[rows, a, t] has a non-zero entry, its first row looked at first
    (a field that is not structurally zero almost always shows it there)."""
    return bool(w[rows[0], a, t].any() or _take(w, rows, a, t).any())


def _take(w: np.ndarray, rows: np.ndarray | slice, a: int, t: slice | np.ndarray) -> np.ndarray:
    """w[rows, a, t] (|rows|, |t|), a view where both index sets are slices."""
    rows = _index(rows) if isinstance(rows, np.ndarray) else rows
    if isinstance(t, slice) or isinstance(rows, slice):
        return w[rows, a, t] if isinstance(t, slice) else w[rows, a][:, t]
    return w[np.ix_(rows, [a], t)][:, 0]


def _projected(w: np.ndarray, rows: np.ndarray, t: slice | np.ndarray, e: np.ndarray,
               axes: list[int], out: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """(len(rows), |t|), in out if given: Σ_a w[rows, a, t] e[:, a] over the frame vector's
    non-zero axes, in chunks of source rows (the weights contiguous: numpy broadcasts a
    strided vector several times slower)."""
    weights = [np.ascontiguousarray(e[:, a]) for a in axes]
    out = np.empty((rows.size, e.shape[0])) if out is None else out
    part = np.empty((_ROWS, e.shape[0]))
    for i in range(0, rows.size, _ROWS):
        r = _index(rows[i : i + _ROWS])
        view = out[i : i + _ROWS]
        np.multiply(_take(w, r, axes[0], t), weights[0], out=view)
        for a, wa in zip(axes[1:], weights[1:], strict=True):
            view += np.multiply(_take(w, r, a, t), wa, out=part[: view.shape[0]])
    return out


def _mirror_pairs_rows(w: np.ndarray, rows: np.ndarray, partner: np.ndarray,
                       sigma: np.ndarray, t: slice | np.ndarray, e: np.ndarray,
                       axes: list[int], split: tuple[int, int],
                       out: list[np.ndarray | None]) -> None:  # fmt: skip
    """Both parts' rows of mirror pairs (:attr:`VLMSystem._mirror_blocks`) from one read
    of the field: out[0][j] = Σ_a e[:hi, a] (w[rows_j, a, t[:hi]] + σ_j w[partner_j, a,
    t[:hi]]) and out[1][j] the same with − over t[lo:] ((lo, hi) = split; a part's out None
    if it has no block here), in chunks of _MIRROR_ROWS source rows."""
    lo, hi = split
    weights = [np.ascontiguousarray(e[:, a]) for a in axes]
    unit = [bool(np.all(wa == 1.0)) for wa in weights]
    n = e.shape[0]
    image, acc = np.empty((_MIRROR_ROWS, n)), np.empty((_MIRROR_ROWS, n))
    for i in range(0, rows.size, _MIRROR_ROWS):
        r = _index(rows[i : i + _MIRROR_ROWS])
        k = min(_MIRROR_ROWS, rows.size - i)
        sg = sigma[i : i + _MIRROR_ROWS]
        for j, (a, wa) in enumerate(zip(axes, weights, strict=True)):
            field = _take(w, r, a, t)
            mirrored = _take(w, partner[i : i + _MIRROR_ROWS], a, t)
            if not np.all(sg == 1.0):
                mirrored = np.multiply(mirrored, sg[:, None], out=image[:k])
            for view, first, last, combine in ((out[0], 0, hi, np.add),
                                               (out[1], lo, n, np.subtract)):  # fmt: skip
                if view is None:
                    continue
                block = view[i : i + k, : last - first]
                sl = slice(first, last)
                if j == 0 and unit[j]:
                    combine(field[:, sl], mirrored[:, sl], out=block)
                    continue
                both = combine(field[:, sl], mirrored[:, sl], out=acc[:k, : last - first])
                if not unit[j]:
                    both *= wa[sl]
                if j == 0:
                    np.copyto(block, both)
                else:
                    block += both


_ROWS = 32  # source rows per pass of _projected: its temporary stays in the cache
# the same for the mirror pairs' rows, a gather per pass: fewer, larger ones (measured on
# the truth's blocks: 128 rows 13–16 ms, 32 rows 16–19 ms)
_MIRROR_ROWS = 128


def _given(value: np.ndarray) -> np.ndarray:
    """value (a basis' induced velocities given when it was built)."""
    return value


def _point_vortex_pairs(c: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, ...]:
    """2-D velocities (vy, vz) (S, S) at the points c of unit-circulation point-vortex pairs
    (+ at a, − at b) in the Trefftz plane, AVL's TPFORC kernel (no core)."""
    d1 = c[:, None, :] - a[None, :, :]
    d2 = c[:, None, :] - b[None, :, :]
    r1 = (d1**2).sum(-1)
    r2 = (d2**2).sum(-1)
    hpi = 1.0 / (2.0 * np.pi)
    return (hpi * (d1[..., 1] / r1 - d2[..., 1] / r2),
            hpi * (-d1[..., 0] / r1 + d2[..., 0] / r2))  # fmt: skip


def cdcl(polar: np.ndarray, cl: np.ndarray) -> np.ndarray:
    """AVL's CDCL profile-drag model (cdcl.f) for strips with polars (S, 6) = (CLneg,
    CDneg, CL0, CD0, CLpos, CDpos) at lift coefficients cl (S,): parabolas through the
    minimum-drag point with zero slope out to CLneg and CLpos, and beyond them a quadratic
    rise CDINC (CL − CL_end)²/CLINC² (CLINC 0.2, CDINC 0.05) continuing the parabola's
    slope. A polar out of order (AVL prints a line and takes 0) gives 0."""
    clmin, cdmin, cl0, cd0, clmax, cdmax = polar.T
    ok = (clmax > cl0) & (cl0 > clmin)
    clmin, clmax = np.where(ok, clmin, -1.0), np.where(ok, clmax, 1.0)
    cl0 = np.where(ok, cl0, 0.0)
    clinc, cdinc = 0.2, 0.05
    cdx1 = 2.0 * (cdmin - cd0) * (clmin - cl0) / (clmin - cl0) ** 2
    cdx2 = 2.0 * (cdmax - cd0) * (clmax - cl0) / (clmax - cl0) ** 2
    below = cdmin + cdinc * ((cl - clmin) / clinc) ** 2 + cdx1 * (1.0 - (cl - cl0) / (clmin - cl0))
    neg = cd0 + (cdmin - cd0) * (cl - cl0) ** 2 / (clmin - cl0) ** 2
    pos = cd0 + (cdmax - cd0) * (cl - cl0) ** 2 / (clmax - cl0) ** 2
    above = cdmax + cdinc * ((cl - clmax) / clinc) ** 2 - cdx2 * (1.0 - (cl - cl0) / (clmax - cl0))
    cd = np.where(cl < clmin, below, np.where(cl < cl0, neg, np.where(cl < clmax, pos, above)))
    return np.where(ok, cd, 0.0)


def cdcl_slope(polar: np.ndarray, cl: np.ndarray) -> np.ndarray:
    """dc_d/dc_l of :func:`cdcl` as AVL's cdcl.f writes it (CD_CL, which its stability
    derivatives use): exact on the parabolas; beyond the stall points AVL's expression
    lacks a factor 1/CLINC and the matching term's slope — kept, it is AVL's."""
    clmin, cdmin, cl0, cd0, clmax, cdmax = polar.T
    ok = (clmax > cl0) & (cl0 > clmin)
    clmin, clmax = np.where(ok, clmin, -1.0), np.where(ok, clmax, 1.0)
    cl0 = np.where(ok, cl0, 0.0)
    clinc, cdinc = 0.2, 0.05
    below = cdinc / clinc * 2.0 * (cl - clmin)
    neg = (cdmin - cd0) * 2.0 * (cl - cl0) / (clmin - cl0) ** 2
    pos = (cdmax - cd0) * 2.0 * (cl - cl0) / (clmax - cl0) ** 2
    above = cdinc / clinc * 2.0 * (cl - clmax)
    d = np.where(cl < clmin, below, np.where(cl < cl0, neg, np.where(cl < clmax, pos, above)))
    return np.where(ok, d, 0.0)


_SINGULAR = ("the influence matrix is singular: coincident or overlapping panels (a surface "
             "defined twice, or crossing another)")  # fmt: skip


def solve(matrix: np.ndarray, rhs: np.ndarray, source: str | None = None) -> np.ndarray:
    """matrix⁻¹ rhs; GeometryError if the matrix is singular (as :func:`factorise`)."""
    try:
        out = np.linalg.solve(matrix, rhs)
    except np.linalg.LinAlgError:
        raise GeometryError(_SINGULAR, source) from None
    if not np.all(np.isfinite(out)):
        raise GeometryError(_SINGULAR, source)
    return out


def factorise(matrix: np.ndarray, source: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """LU factors of an influence matrix (or a principal sub-matrix); GeometryError if it
    is singular — coincident or overlapping panels make two rows equal — instead of
    solutions full of inf and NaN."""
    import scipy.linalg as sla  # noqa: PLC0415 (scipy only where factors are reused)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sla.LinAlgWarning)
        lu, piv = sla.lu_factor(matrix, check_finite=False)
    pivots = np.abs(np.diagonal(lu))
    if pivots.size and not (np.all(np.isfinite(pivots)) and pivots.min() > 0.0):
        raise GeometryError(_SINGULAR, source)
    return lu, piv
