"""Stability derivatives as AVL's ST command gives them (docs/vlm.md, "Stability
derivatives"), from a solved configuration.

At a condition (α, β, the rates p'b/2V, q'c/2V, r'b/2V in stability axes as AVL's, control
deflections in degrees) the derivatives of CL, CD, CY, Cl, Cm, Cn — AVL's axes: CD along the
stability x axis, −(CX cos α + CZ sin α); Cl and Cn about the stability x and z axes (AVL's
Cl', Cn'); CY and Cm body axes — with respect to

* α and β, per radian (``CLa``, ``CYb``, …), the stability-axis rates held, as AVL does;
* p'b/2V, q'c/2V, r'b/2V (``CLp``, ``Cmq``, ``Cnr``, …);

and, per degree of each control variable (``CLd1``, ``Cmd2``, … in the lattice's control
order, AVL's numbering; ``controls`` lists the names), the columns AVL 3.40's ST prints:
CL, CY, Cm, the *body-axis* Cl and Cn (ST prints CRTOT_D, CNTOT_D under its Cl', Cn'
labels), CD along the stability x axis (AVL's CDTOT_D, which ST leaves out and SB shows
through CX, CZ), the Trefftz drag ``CDffd1`` and the span efficiency ``ed1`` — all as AVL
linearises the control effect: the circulation's sensitivity acting in the local velocity,
the induced velocity held (aero.f: FGAM_D = 2 Γ_D (V + Ω × r + w) × l, no term of the
induced velocity's own sensitivity). The exact derivatives of the loads are under
``exact`` (same keys); they differ from AVL's by Σ 2 Γ (w_D × l), typically 1e-2 relative.

The neutral point ``Xnp`` = Xref − Cref · Cma / CLa (AVL's). The coefficients are quadratic
in the unknowns z = e ⊗ U, so the rate and exact control derivatives are exact by central
differences; α and β enter through cos and sin, and their central differences of 1e-4 rad
are exact to ~1e-9 relative. Where AVL's analytic derivatives are not the exact derivatives
of its loads — the bodies' terms, the CDCL profile drag and the controls (docs/vlm.md) —
AVL's linearisation is reproduced, so that the set is AVL's ST output.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from testbed.vlm.body import body_loads
from testbed.vlm.system import CirculationBasis, FlightCondition, VLMSystem, cdcl, cdcl_slope

COEFFICIENTS = ("CL", "CD", "CY", "Cl", "Cm", "Cn")
ANGLE_STEP = 1e-4  # rad
RATE_STEP = 1e-3  # non-dimensional rate
CONTROL_STEP = 1.0  # deg


def _condition(
    alpha: float,
    beta: float,
    rates: tuple[float, float, float],
    controls: Mapping[str, float] | None = None,
) -> FlightCondition:
    """The flight condition at α, β (rad) with AVL's stability-axis rates (p'b/2V, q'c/2V,
    r'b/2V) turned into body-axis ones at this α, and controls (deg)."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    p_s, q_s, r_s = rates
    return FlightCondition(alpha=alpha, beta=beta, pb2v=p_s * ca - r_s * sa, qc2v=q_s,
                           rb2v=p_s * sa + r_s * ca, controls=dict(controls or {}))  # fmt: skip


def _avl_coefficients(
    system: VLMSystem,
    basis: CirculationBasis,
    alpha: float,
    beta: float,
    rates: tuple[float, float, float],
    controls: Mapping[str, float],
) -> np.ndarray:
    """[CL, CD, CY, Cl, Cm, Cn] in AVL's ST axes (module docstring) at α, β (rad) with the
    stability-axis rates (p'b/2V, q'c/2V, r'b/2V) and controls (deg)."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    c = system.coefficients(basis, _condition(alpha, beta, rates, controls))
    # AVL adds CDp to CX, CY, CZ along the freestream but to its CD whole (aero.f): the
    # stability-axis drag of the totals carries CDp cos β, AVL's CD carries CDp
    cd_stab = -(c.CX * ca + c.CZ * sa) + system.cdp * (1.0 - math.cos(beta))
    return np.array([c.CL, cd_stab, c.CY, c.Cl_stab, c.Cm, c.Cn_stab])


def _unknowns(system: VLMSystem, alpha: float, beta: float, rates) -> np.ndarray:
    """U = (V∞, Ω) per unit speed, geometry frame, at α, β with stability-axis rates."""
    return system.unknowns(_condition(alpha, beta, rates))[:6]


def _avl_body_terms(system: VLMSystem, alpha: float, beta: float, rates) -> dict:
    """What AVL's analytic body derivatives (aero.f BDFORC) differ from the exact ones by,
    so that the set is AVL's: its CL and CD α derivatives leave out the stability axes'
    rotation under the bodies' loads, and its sensitivity of the apparent velocity to U
    omits the Prandtl–Glauert 1/β of the x component."""
    lines, sref = system.bodies, system.sref
    ca, sa = math.cos(alpha), math.sin(alpha)
    u0 = _unknowns(system, alpha, beta, rates)
    f_b, _ = body_loads(lines, u0[:3], u0[3:6], system.beta_pg, system.ref_point)
    out = {"CDa": -(-f_b[0] * sa + f_b[2] * ca) / sref, "CLa": (f_b[0] * ca + f_b[2] * sa) / sref}
    if system.beta_pg == 1.0:
        return out
    # ΔFB_U = P ((1 − 1/β) (dV/dU)_x x̂) σ per segment, P = I − ê êᵀ (ê as AVL's, x/β)
    d = (lines.r2 - lines.r1) * [1.0 / system.beta_pg, 1.0, 1.0]
    es = d / np.linalg.norm(d, axis=1)[:, None]
    arm = lines.mid - system.ref_point
    sigma = lines.source @ u0
    dv_x = np.zeros((arm.shape[0], 6))
    dv_x[:, 0] = 1.0
    dv_x[:, 3:6] = np.cross(arm[:, None, :], np.eye(3)[None, :, :])[:, :, 0]  # (arm × e_k)_x
    un_x = (1.0 - 1.0 / system.beta_pg) * dv_x  # (L, 6): Δ(VEFF_U)_x
    proj = np.eye(3)[None, :, :] - es[:, :, None] * es[:, None, :]  # (L, 3, 3)
    dfb = 2.0 * proj[:, :, 0, None] * (un_x * sigma[:, None])[:, None, :]  # (L, 3, 6)
    d_force = dfb.sum(axis=0)
    d_moment = np.cross(arm[:, :, None], dfb, axis=1).sum(axis=0)

    def coefficients(f: np.ndarray, m: np.ndarray) -> np.ndarray:
        cl_b, cn_b = -m[0] / system.bref, -m[2] / system.bref
        return np.array([(-f[0] * sa + f[2] * ca), (f[0] * ca + f[2] * sa), f[1],
                         cl_b * ca + cn_b * sa, m[1] / system.cref,
                         cn_b * ca - cl_b * sa]) / sref  # fmt: skip

    def u_at(a: float = alpha, b: float = beta, r=rates) -> np.ndarray:
        return _unknowns(system, a, b, r)

    h = ANGLE_STEP
    steps = {
        "a": (u_at(a=alpha + h) - u_at(a=alpha - h)) / (2 * h),
        "b": (u_at(b=beta + h) - u_at(b=beta - h)) / (2 * h),
    }
    for k, suffix in enumerate("pqr"):
        up, dn = list(rates), list(rates)
        up[k] += RATE_STEP
        dn[k] -= RATE_STEP
        steps[suffix] = (u_at(r=up) - u_at(r=dn)) / (2 * RATE_STEP)
    for suffix, du in steps.items():
        delta = coefficients(d_force @ du, d_moment @ du)
        for name, v in zip(COEFFICIENTS, delta, strict=True):
            out[f"{name}{suffix}"] = out.get(f"{name}{suffix}", 0.0) + float(v)
    return out


def _st_map(system: VLMSystem, alpha: float, body_moments: bool = False):  # noqa: ANN202
    """(force, moment) per unit q, geometry frame → AVL's ST coefficient vector
    [CL, CD, CY, Cl, Cm, Cn] at α (the axes held), with a y-symmetry plane's doubling and
    zeroing; Cl, Cn about the stability axes, or the body axes with ``body_moments`` (what
    ST prints in its control columns)."""
    cos_a, sin_a = math.cos(alpha), math.sin(alpha)
    ca, sa = (1.0, 0.0) if body_moments else (cos_a, sin_a)  # the moments' axes
    fmask = np.array([2.0, 0.0, 2.0]) if system.symmetry.iy == 1 else np.ones(3)
    mmask = np.array([0.0, 2.0, 0.0]) if system.symmetry.iy == 1 else np.ones(3)

    def st(f: np.ndarray, m: np.ndarray) -> np.ndarray:
        f, m = f * fmask, m * mmask
        cl_b, cn_b = -m[0] / system.bref, -m[2] / system.bref
        return np.array([(-f[0] * sin_a + f[2] * cos_a), (f[0] * cos_a + f[2] * sin_a), f[1],
                         cl_b * ca + cn_b * sa, m[1] / system.cref,
                         cn_b * ca - cl_b * sa]) / system.sref  # fmt: skip

    return st


def _avl_profile_terms(
    system: VLMSystem, basis: CirculationBasis, alpha: float, beta: float, rates, controls
) -> dict:
    """What AVL's analytic derivatives of the CDCL drag (aero.f SFFORC) differ from the
    exact ones by (docs/vlm.md, "Profile drag"): AVL differentiates v|v| component by
    component, takes the strip c_l's sensitivity along (0, ENSY, ENSZ) rotated by α only in
    x–z, holds its lift direction when α changes, and uses cdcl.f's CD_CL. Returned per ST
    derivative of α, β and the rates (the control derivatives are central differences of
    AVL's totals in the reference, so exact)."""
    ps = system._profile_strips
    e = system.control_vector(controls)
    ca, sa = math.cos(alpha), math.sin(alpha)
    area, arm, polar = ps["area"], ps["arm"], ps["polar"]
    ensy, ensz = -ps["span"][:, 2], ps["span"][:, 1]

    def strip_cf(u: np.ndarray) -> np.ndarray:
        z = system.unknowns_from(u, e)
        gamma = np.where(basis.keep, basis.G @ z, 0.0)
        fb, fl, _ = system.panel_forces(gamma, system.induced(gamma), z[:3], z[3:6])
        return (system._strip_sum @ (fb + fl.sum(axis=1)))[ps["strips"]] / area[:, None]

    def viscous(a: float, u: np.ndarray) -> np.ndarray:
        z = system.unknowns_from(u, e)
        gamma = np.where(basis.keep, basis.G @ z, 0.0)
        fb, fl, _ = system.panel_forces(gamma, system.induced(gamma), z[:3], z[3:6])
        return np.concatenate(system.profile_loads(fb, fl, z[:3], z[3:6], a))

    u0 = _unknowns(system, alpha, beta, rates)
    cf = strip_cf(u0)
    cf_u = np.stack([(strip_cf(u0 + d) - strip_cf(u0 - d)) / 2.0 for d in np.eye(6)], axis=-1)
    udrag = np.array([ca, 0.0, sa])
    ulift = np.cross(np.broadcast_to(udrag, ps["span"].shape), ps["span"])
    ulift /= np.linalg.norm(ulift, axis=1)[:, None]
    cl = (ulift * cf).sum(axis=1)
    cd, dcd = cdcl(polar, cl), cdcl_slope(polar, cl)
    veff = u0[:3] + np.cross(arm, u0[3:6])
    vmag = np.linalg.norm(veff, axis=1)
    dveff = np.zeros((arm.shape[0], 3, 6))
    dveff[:, :, 0:3] = np.eye(3)
    dveff[:, :, 3:6] = np.cross(arm[:, None, :], np.eye(3)[None, :, :]).transpose(0, 2, 1)
    clv_u = ensy[:, None] * cf_u[:, 1] + ensz[:, None] * (cf_u[:, 2] * ca - cf_u[:, 0] * sa)
    df = area[:, None, None] * (
        dveff * (vmag[:, None] + veff**2 / vmag[:, None])[:, :, None] * cd[:, None, None]
        + (veff * vmag[:, None])[:, :, None] * (dcd[:, None] * clv_u)[:, None, :]
    )  # (S, 3, 6): AVL's ∂F/∂U per strip
    f_u = df.sum(axis=0)
    m_u = np.cross(arm[:, :, None], df, axis=1).sum(axis=0)
    st = _st_map(system, alpha)
    h = ANGLE_STEP
    out: dict[str, float] = {}
    for suffix, step in (("a", h), ("b", h)):
        da = step if suffix == "a" else 0.0
        db = step if suffix == "b" else 0.0
        up = _unknowns(system, alpha + da, beta + db, rates)
        dn = _unknowns(system, alpha - da, beta - db, rates)
        du = (up - dn) / (2 * step)
        exact = (viscous(alpha + da, up) - viscous(alpha - da, dn)) / (2 * step)
        avl = np.concatenate([f_u @ du, m_u @ du])
        for name, v in zip(COEFFICIENTS, st(avl[:3] - exact[:3], avl[3:] - exact[3:]),
                           strict=True):  # fmt: skip
            out[f"{name}{suffix}"] = float(v)
    for k, suffix in enumerate("pqr"):
        r_up, r_dn = list(rates), list(rates)
        r_up[k] += RATE_STEP
        r_dn[k] -= RATE_STEP
        up, dn = _unknowns(system, alpha, beta, r_up), _unknowns(system, alpha, beta, r_dn)
        du = (up - dn) / (2 * RATE_STEP)
        exact = (viscous(alpha, up) - viscous(alpha, dn)) / (2 * RATE_STEP)
        avl = np.concatenate([f_u @ du, m_u @ du])
        for name, v in zip(COEFFICIENTS, st(avl[:3] - exact[:3], avl[3:] - exact[3:]),
                           strict=True):  # fmt: skip
            out[f"{name}{suffix}"] = float(v)
    return out


CONTROL_COEFFICIENTS = ("CL", "CD", "CY", "Cl", "Cm", "Cn", "CDff", "e")


def _control_columns(
    system: VLMSystem,
    basis: CirculationBasis,
    alpha: float,
    beta: float,
    rates: tuple[float, float, float],
    controls: Mapping[str, float],
) -> tuple[dict[str, float], dict[str, float]]:
    """The control columns per degree (module docstring): AVL's linearisation as ST prints
    it, and the exact derivatives (central differences of ±1°: the loads are quadratic in
    the deflection, so exact). Keys ``CLd1``, ``CDd1``, ``CYd1``, ``Cld1``, ``Cmd1``,
    ``Cnd1``, ``CDffd1``, ``ed1``, …; Cl and Cn about the body axes, CD along the stability
    x axis."""
    names = [c.name for c in system.lattice.controls]
    ca, sa = math.cos(alpha), math.sin(alpha)
    u = _unknowns(system, alpha, beta, rates)

    def coeffs(ctrl: Mapping[str, float]):  # noqa: ANN202
        return system.coefficients(basis, _condition(alpha, beta, rates, ctrl))

    def vector(c) -> np.ndarray:  # noqa: ANN001
        cd_stab = -(c.CX * ca + c.CZ * sa)
        return np.array([c.CL, cd_stab, c.CY, c.Cl, c.Cm, c.Cn,
                         c.CDi_trefftz, c.CL_trefftz, c.CY_trefftz])  # fmt: skip

    base = coeffs(controls)
    ar = system.bref**2 / system.sref

    def span_efficiency_rate(d: np.ndarray) -> float:
        """de/dδ, e = (CLff² + CYff²) / (π AR CDff) (atpforc.f SPANEF_D; 0 at CDff = 0)."""
        cdff = base.CDi_trefftz
        if cdff == 0.0:
            return 0.0
        e = (base.CL_trefftz**2 + base.CY_trefftz**2) / (math.pi * ar * cdff)
        return float((2.0 * base.CL_trefftz * d[7] + 2.0 * base.CY_trefftz * d[8])
                     / (math.pi * ar * cdff) - e * d[6] / cdff)  # fmt: skip

    exact: dict[str, float] = {}
    avl: dict[str, float] = {}
    e = system.control_vector(controls)
    z = system.unknowns_from(u, e)
    gamma = np.where(basis.keep, basis.G @ z, 0.0)
    vind = system.induced(gamma)
    v, w = z[:3], z[3:6]
    st = _st_map(system, alpha, body_moments=True)
    viscous = _avl_profile_control(system, gamma, vind, v, w, alpha)
    for k, name in enumerate(names, start=1):
        up, dn = dict(controls), dict(controls)
        up[name] += CONTROL_STEP
        dn[name] -= CONTROL_STEP
        d = (vector(coeffs(up)) - vector(coeffs(dn))) / (2 * CONTROL_STEP)
        for key, value in zip(CONTROL_COEFFICIENTS[:7], d[:7], strict=True):
            exact[f"{key}d{k}"] = float(value)
        exact[f"ed{k}"] = span_efficiency_rate(d)
        # AVL's: Γ_D = G ∂z/∂δ acting in the velocity of the condition, induced part held
        dz = np.zeros_like(z)
        dz[6 * k : 6 * k + 6] = np.multiply(u, math.radians(1.0))
        g_d = np.where(basis.keep, basis.G @ dz, 0.0)
        fb, fl, leg_arm = system.panel_forces(g_d, vind, v, w)
        force = fb.sum(axis=0) + fl.sum(axis=(0, 1))
        moment = (np.cross(system.arm, fb).sum(axis=0)
                  + np.cross(leg_arm, fl).sum(axis=(0, 1)))  # fmt: skip
        if viscous is not None:
            f_v, m_v = viscous(fb, fl)
            force, moment = force + f_v, moment + m_v
        for key, value in zip(CONTROL_COEFFICIENTS[:6], st(force, moment), strict=True):
            avl[f"{key}d{k}"] = float(value)
        d[6] += _avl_trefftz_drag_term(system, gamma, g_d)
        avl[f"CDffd{k}"] = float(d[6])
        avl[f"ed{k}"] = span_efficiency_rate(d)
    return avl, exact


def stability_axis_control_moments(columns: Mapping[str, float], alpha: float) -> dict:
    """The control columns' Cl, Cn (body axes, as ST prints them) rotated to the stability
    axes, Cl' = Cl cos α + Cn sin α, Cn' = Cn cos α − Cl sin α: ``{"Cld1": …, "Cnd1": …}``
    from a set's columns (the set, or its ``exact``); α in rad."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    out = {}
    k = 1
    while f"Cld{k}" in columns:
        cl, cn = columns[f"Cld{k}"], columns[f"Cnd{k}"]
        out[f"Cld{k}"], out[f"Cnd{k}"] = cl * ca + cn * sa, cn * ca - cl * sa
        k += 1
    return out


def _avl_trefftz_drag_term(system: VLMSystem, gamma: np.ndarray, g_d: np.ndarray) -> float:
    """What AVL's CDFF_D differs from the exact derivative by (atpforc.f): with both image
    planes, the sensitivity of the velocity the doubly mirrored wake induces enters with
    −iy·iz where the velocity itself has +iy·iz, so AVL's CDff derivative lacks twice that
    term. Zero without both planes; gamma the circulation, g_d its control sensitivity."""
    images = [im for im in system._trefftz_images if im[0] == "yz"]
    if not images:
        return 0.0
    _, vy, vz = images[0]
    a, b, _ = system._trefftz_points
    strips = system.lattice.strip
    n_s = a.shape[0]
    gl = np.bincount(strips, weights=gamma, minlength=n_s) * system._strip_load
    gs_d = np.bincount(strips, weights=g_d, minlength=n_s)
    dy, dz = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    term = (gl * (dz * (vy @ gs_d) - dy * (vz @ gs_d))).sum() / system.sref
    return float(-2.0 * term * (2.0 if system.symmetry.iy == 1 else 1.0))


def _avl_profile_control(
    system: VLMSystem,
    gamma: np.ndarray,
    vind: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
    alpha: float,
):  # noqa: ANN202 (a function or None)
    """AVL's control sensitivity of the CDCL drag (aero.f SFFORC; docs/vlm.md, "Profile
    drag"): per strip c_d'(c_l) ∂c_l/∂δ |v| v S_strip, ∂c_l/∂δ along (0, ENSY, ENSZ) rotated
    by α in x–z only, of the strip force's control sensitivity (AVL's, given as the panel
    and leg forces of Γ_D), v = V∞ + Ω × r at the quarter chord, acting there. Returns
    (fb_D, fl_D) → (force, moment) / q in the geometry frame, or None without polars."""
    ps = system._profile_strips
    if ps is None:
        return None
    ca, sa = math.cos(alpha), math.sin(alpha)
    area, arm = ps["area"], ps["arm"]
    ensy, ensz = -ps["span"][:, 2], ps["span"][:, 1]

    def strip_cf(fb: np.ndarray, fl: np.ndarray) -> np.ndarray:
        return (system._strip_sum @ (fb + fl.sum(axis=1)))[ps["strips"]] / area[:, None]

    fb0, fl0, _ = system.panel_forces(gamma, vind, v, w)
    cf = strip_cf(fb0, fl0)
    udrag = np.array([ca, 0.0, sa])
    ulift = np.cross(np.broadcast_to(udrag, ps["span"].shape), ps["span"])
    ulift /= np.linalg.norm(ulift, axis=1)[:, None]
    dcd = cdcl_slope(ps["polar"], (ulift * cf).sum(axis=1))
    veff = v + np.cross(arm, np.broadcast_to(w, arm.shape))
    scale = area * np.linalg.norm(veff, axis=1) * dcd

    def loads(fb: np.ndarray, fl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cf_d = strip_cf(fb, fl)
        clv_d = ensy * cf_d[:, 1] + ensz * (cf_d[:, 2] * ca - cf_d[:, 0] * sa)
        df = veff * (scale * clv_d)[:, None]
        return df.sum(axis=0), np.cross(arm, df).sum(axis=0)

    return loads


def stability_derivatives(
    system: VLMSystem,
    basis: CirculationBasis,
    alpha: float,
    beta: float = 0.0,
    rates: tuple[float, float, float] = (0.0, 0.0, 0.0),
    controls: Mapping[str, float] | None = None,
) -> dict:
    """AVL's ST set at the condition (module docstring): ``{"CLa": …, …, "Xnp": …,
    "controls": [names]}``; α, β in rad, rates in stability axes, controls in degrees."""
    base = {c.name: 0.0 for c in system.lattice.controls}
    base.update(controls or {})

    def f(a=alpha, b=beta, r=rates, ctrl=base):
        return _avl_coefficients(system, basis, a, b, r, ctrl)

    out: dict = {}

    def put(suffix: str, d: np.ndarray) -> None:
        for name, v in zip(COEFFICIENTS, d, strict=True):
            out[f"{name}{suffix}"] = float(v)

    h = ANGLE_STEP
    put("a", (f(a=alpha + h) - f(a=alpha - h)) / (2 * h))
    put("b", (f(b=beta + h) - f(b=beta - h)) / (2 * h))
    for k, suffix in enumerate("pqr"):
        up, dn = list(rates), list(rates)
        up[k] += RATE_STEP
        dn[k] -= RATE_STEP
        put(suffix, (f(r=tuple(up)) - f(r=tuple(dn))) / (2 * RATE_STEP))
    names = [c.name for c in system.lattice.controls]
    avl, exact = _control_columns(system, basis, alpha, beta, rates, base)
    out.update(avl)
    out["exact"] = exact
    out["controls"] = names
    if system.bodies is not None:
        for key, value in _avl_body_terms(system, alpha, beta, rates).items():
            out[key] += value
    if system._profile_strips is not None:
        for key, value in _avl_profile_terms(system, basis, alpha, beta, rates, base).items():
            out[key] += value
    cla, cma = out["CLa"], out["Cma"]
    out["Xnp"] = float(system.ref_point[0] - system.cref * cma / cla) if cla != 0 else math.nan
    return out
