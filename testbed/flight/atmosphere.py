"""International Standard Atmosphere (ISO 2533 / ICAO), troposphere and lower stratosphere.

Geopotential altitude h in metres (0 ≤ h ≤ 20 km), SI outputs. Troposphere: T = T0 − L h,
p = p0 (T/T0)^(g0/(R L)); above 11 km isothermal, p decays exponentially.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from testbed.common.errors import InputError
from testbed.common.units import G0

T0 = 288.15  # K
P0 = 101_325.0  # Pa
LAPSE = 0.0065  # K/m
R_AIR = 287.052_87  # J/(kg K)
GAMMA = 1.4
H_TROPOPAUSE = 11_000.0
T_TROPOPAUSE = T0 - LAPSE * H_TROPOPAUSE
P_TROPOPAUSE = P0 * (T_TROPOPAUSE / T0) ** (G0 / (R_AIR * LAPSE))
H_MIN = -500.0
H_MAX = 20_000.0


@dataclass(frozen=True)
class AtmosphereState:
    """Temperature (K), pressure (Pa), density (kg/m³), speed of sound (m/s) and the density
    gradient dρ/dh (kg/m⁴) at one altitude."""

    temperature: float
    pressure: float
    density: float
    speed_of_sound: float
    density_gradient: float


def isa(h: float) -> AtmosphereState:
    """ISA at geopotential altitude h (m); InputError outside −500 m … 20 km."""
    if not H_MIN <= h <= H_MAX or not math.isfinite(h):
        raise InputError(f"altitude {h:.1f} m outside the ISA model's {H_MIN:g}..{H_MAX:g} m")
    if h <= H_TROPOPAUSE:
        t = T0 - LAPSE * h
        p = P0 * (t / T0) ** (G0 / (R_AIR * LAPSE))
        rho = p / (R_AIR * t)
        # ρ ∝ T^(g0/(R L) − 1)
        drho = -rho * (G0 / (R_AIR * LAPSE) - 1.0) * LAPSE / t
    else:
        t = T_TROPOPAUSE
        p = P_TROPOPAUSE * math.exp(-G0 * (h - H_TROPOPAUSE) / (R_AIR * t))
        rho = p / (R_AIR * t)
        drho = -rho * G0 / (R_AIR * t)
    return AtmosphereState(t, p, rho, math.sqrt(GAMMA * R_AIR * t), drho)
