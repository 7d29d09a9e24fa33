"""Unit conversions and physical constants (exact definitions; SI is used everywhere inside).

Sources: the international yard and pound agreement (1959) for the foot, inch and pound;
the international nautical mile (1852 m) for the knot; ISO 80000 / CGPM for standard
gravity. JSBSim speaks feet, pounds-force and slugs (docs/conventions.md, "Units"): the
JSBSim host is the only module that converts.
"""

from __future__ import annotations

G0 = 9.806_65  # standard gravity, m/s²
FT = 0.3048  # m per foot
IN = 0.0254  # m per inch
LB = 0.453_592_37  # kg per pound (mass)
LBF = LB * G0  # N per pound-force (4.448 221 615 260 5)
SLUG = LBF / FT  # kg per slug (14.593 902 94)
SLUG_FT2 = SLUG * FT * FT  # kg·m² per slug·ft²
SLUG_FT3 = SLUG / FT**3  # kg/m³ per slug/ft³ (515.378 818 6)
KNOT = 1852.0 / 3600.0  # m/s per knot (0.514 444…)
