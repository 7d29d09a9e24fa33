"""3-D point-mass aircraft dynamics (paper Eq. 1), SI units, flat non-rotating Earth.

State x = [V, γ, χ, x_N, y_E, h]: airspeed (m/s), flight-path angle (rad, climb > 0),
track/heading angle χ (rad, from north, clockwise = east positive), north and east
position and altitude (m). Inputs u = [α, β, φ, η]: angle of attack, sideslip, bank (rad,
right wing down > 0), held by the inner loop, and throttle η (thrust ηT along the velocity).
Forces: lift L (normal to the velocity in the banked plane of symmetry, up > 0), drag D
(along −velocity), side force S (wind y axis, to the right > 0).

    V̇ = (ηT − D)/M − g sin γ
    γ̇ = (L cos φ − S sin φ)/(M V) − g cos γ / V
    χ̇ = (L sin φ + S cos φ)/(M V cos γ)
    ẋ_N = V cos γ cos χ,  ẏ_E = V cos γ sin χ,  ḣ = V sin γ

**Conventions decided here.** The paper's Eq. 1 writes ẋ = V cos γ sin χ, ẏ = V cos γ cos χ
while its nomenclature calls x the north position; we keep the nomenclature (x north, y
east, χ from north), so the kinematics read as above. Its χ̇ has −S cos φ, which is the
side force positive to the *left*; with this project's side force positive to the right the sign is
+S cos φ (a right-going side force turns the aircraft right). A steady coordinated turn
(β = 0 on a symmetric aircraft: S = 0, L cos φ = W) then gives χ̇ = g tan φ / V.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from testbed.common.units import G0

N_STATE = 6
IV, IGAMMA, ICHI, IX, IY, IH = range(N_STATE)
STATE_NAMES = ("V", "gamma", "chi", "x", "y", "h")
STATE_UNITS = ("mps", "rad", "rad", "m", "m", "m")


@dataclass(frozen=True)
class Airframe:
    """Mass (kg), maximum thrust T (N, ηT along the velocity) and gravity (m/s²)."""

    mass: float
    thrust_max: float
    gravity: float = G0


def derivatives(
    x: np.ndarray, u: np.ndarray, lift: float, drag: float, side: float, af: Airframe
) -> np.ndarray:
    """ẋ of Eq. 1 (as corrected in the module docstring) for given forces (N)."""
    return point_mass_rates(
        np.asarray(x, dtype=np.float64), float(u[2]), float(u[3]), float(lift), float(drag),
        float(side), af.mass, af.thrust_max, af.gravity,
    )  # fmt: skip


def state_jacobian(
    x: np.ndarray,
    u: np.ndarray,
    lift: float,
    drag: float,
    side: float,
    dlog_rho_dh: float,
    af: Airframe,
) -> np.ndarray:
    """∂ẋ/∂x (6 × 6) with the forces ∝ ρ(h) V² at fixed α, β (the inner loop holds them).

    dlog_rho_dh = (dρ/dh)/ρ from the atmosphere model.
    """
    v = float(x[IV])
    return point_mass_jacobians(
        np.asarray(x, dtype=np.float64), float(u[2]), float(lift), float(drag), float(side),
        2.0 * lift / v, 2.0 * drag / v, 2.0 * side / v, float(dlog_rho_dh), af.mass,
        af.gravity,
    )[0]  # fmt: skip


def force_jacobian(x: np.ndarray, u: np.ndarray, af: Airframe) -> np.ndarray:
    """∂ẋ/∂(L, D, S) (6 × 3): maps force sensitivities to state-rate sensitivities."""
    x = np.asarray(x, dtype=np.float64)
    zero = 0.0
    return point_mass_jacobians(x, float(u[2]), *(zero,) * 7, af.mass, af.gravity)[1]


# The kernels behind the three functions above, compiled (the filters call them at every
# step of every filter, where Python's per-operation cost would dominate); scalar
# arguments so that other compiled code (augmented_model below) can call them directly.
@nb.njit(cache=True, error_model="numpy")
def point_mass_rates(
    x: np.ndarray,
    phi: float,
    eta: float,
    lift: float,
    drag: float,
    side: float,
    mass: float,
    thrust_max: float,
    gravity: float,
) -> np.ndarray:
    """ẋ (6,) of Eq. 1 for bank φ (rad), throttle η and forces (N)."""
    v, gam, chi = x[IV], x[IGAMMA], x[ICHI]
    cg, sg = math.cos(gam), math.sin(gam)
    cp, sp = math.cos(phi), math.sin(phi)
    out = np.empty(N_STATE)
    out[IV] = (eta * thrust_max - drag) / mass - gravity * sg
    out[IGAMMA] = (lift * cp - side * sp) / (mass * v) - gravity * cg / v
    out[ICHI] = (lift * sp + side * cp) / (mass * v * cg)
    out[IX] = v * cg * math.cos(chi)
    out[IY] = v * cg * math.sin(chi)
    out[IH] = v * sg
    return out


@nb.njit(cache=True, error_model="numpy")
def point_mass_jacobians(
    x: np.ndarray,
    phi: float,
    lift: float,
    drag: float,
    side: float,
    dlift_dv: float,
    ddrag_dv: float,
    dside_dv: float,
    dlog_rho_dh: float,
    mass: float,
    gravity: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(∂ẋ/∂x (6, 6), ∂ẋ/∂(L, D, S) (6, 3)) for forces with the given speed derivatives
    ∂(L, D, S)/∂V at fixed α, β, ρ (2 F/V when F ∝ V²) and ∝ ρ(h)."""
    v, gam, chi = x[IV], x[IGAMMA], x[ICHI]
    m, g = mass, gravity
    cg, sg = math.cos(gam), math.sin(gam)
    cp, sp = math.cos(phi), math.sin(phi)
    cc, sc = math.cos(chi), math.sin(chi)
    vert = lift * cp - side * sp
    horiz = lift * sp + side * cp
    a = np.zeros((N_STATE, N_STATE))
    a[IV, IV] = -ddrag_dv / m
    a[IV, IGAMMA] = -g * cg
    a[IV, IH] = -drag * dlog_rho_dh / m
    a[IGAMMA, IV] = ((dlift_dv * cp - dside_dv * sp) / (m * v) - vert / (m * v * v)
                     + g * cg / (v * v))  # fmt: skip
    a[IGAMMA, IGAMMA] = g * sg / v
    a[IGAMMA, IH] = vert * dlog_rho_dh / (m * v)
    a[ICHI, IV] = (dlift_dv * sp + dside_dv * cp) / (m * v * cg) - horiz / (m * v * v * cg)
    a[ICHI, IGAMMA] = horiz * sg / (m * v * cg * cg)
    a[ICHI, IH] = horiz * dlog_rho_dh / (m * v * cg)
    a[IX, IV] = cg * cc
    a[IX, IGAMMA] = -v * sg * cc
    a[IX, ICHI] = -v * cg * sc
    a[IY, IV] = cg * sc
    a[IY, IGAMMA] = -v * sg * sc
    a[IY, ICHI] = v * cg * cc
    a[IH, IV] = sg
    a[IH, IGAMMA] = v * cg
    b = np.zeros((N_STATE, 3))
    b[IV, 1] = -1.0 / m
    b[IGAMMA, 0] = cp / (m * v)
    b[IGAMMA, 2] = -sp / (m * v)
    b[ICHI, 0] = sp / (m * v * cg)
    b[ICHI, 2] = cp / (m * v * cg)
    return a, b


@nb.njit(cache=True, error_model="numpy")
def augmented_model(
    xa: np.ndarray,
    phi: float,
    eta: float,
    forces: np.ndarray,
    dforces_dv: np.ndarray,
    dforces: np.ndarray,
    leak: np.ndarray,
    dlog_rho_dh: float,
    mass: float,
    thrust_max: float,
    gravity: float,
) -> tuple[np.ndarray, np.ndarray]:
    """f(x_a) (n,) and F = ∂f/∂x_a (n, n) for the filters' augmented state x_a = [x, θ],
    θ̇ = −ζ θ (Eq. 20, 24): the point-mass block from :func:`point_mass_jacobians` with the
    loads' speed derivative dforces_dv (3,) at fixed θ, the parameter block through the
    loads, ∂ẋ/∂(L, D, S) · ∂(L, D, S)/∂θ (dforces (3, p)).
    Here, beside its callees, because numba's cache tracks only the caller's own file."""
    n = xa.size
    x = xa[:N_STATE]
    f = np.empty(n)
    rates = point_mass_rates(
        x, phi, eta, forces[0], forces[1], forces[2], mass, thrust_max, gravity
    )
    for i in range(N_STATE):
        f[i] = rates[i]
    big_f = np.zeros((n, n))
    a, b = point_mass_jacobians(
        x, phi, forces[0], forces[1], forces[2], dforces_dv[0], dforces_dv[1], dforces_dv[2],
        dlog_rho_dh, mass, gravity,
    )  # fmt: skip
    for i in range(N_STATE):  # loops, not slice assignment: much faster to compile
        for j in range(N_STATE):
            big_f[i, j] = a[i, j]
    for j in range(n - N_STATE):
        f[N_STATE + j] = -leak[j] * xa[N_STATE + j]
        big_f[N_STATE + j, N_STATE + j] = -leak[j]
        for i in range(N_STATE):
            big_f[i, N_STATE + j] = (
                b[i, 0] * dforces[0, j] + b[i, 1] * dforces[1, j] + b[i, 2] * dforces[2, j]
            )
    return f, big_f


def rk4_step(f, x: np.ndarray, dt: float, k1: np.ndarray | None = None) -> np.ndarray:
    """One classical Runge–Kutta step of ẋ = f(x); k1 = f(x) if already known."""
    if k1 is None:
        k1 = f(x)
    k2 = f(x + 0.5 * dt * k1)
    k3 = f(x + 0.5 * dt * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def phugoid_period(speed: float, gravity: float = G0) -> float:
    """Lanchester's phugoid period √2 π V / g (s)."""
    return math.sqrt(2.0) * math.pi * speed / gravity
