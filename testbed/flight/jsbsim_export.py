"""Export the (damaged) airframe model as a stock JSBSim aircraft (docs/jsbsim-export.md).

The loads of :meth:`AirframeAero.loads <testbed.flight.airframe.AirframeAero.loads>` are
q̄ times coefficients that depend only on α, β, the non-dimensional rates and the surface
deflections. :func:`export_jsbsim` tabulates them for one keep-mask and writes a JSBSim
aircraft that is the repository's ``aircraft/<base>/<base>.xml`` — metrics, mass balance,
ground reactions, propulsion and FCS copied element by element (the FCS's surface inputs
also taking JSBSim's standard pilot and trim commands) — with an
``<aerodynamics>`` section of coefficient tables in place of the ``ext/aero/*``
properties, so stock JSBSim flies it without a Python loads callback. Per body axis
(JSBSim's X, Y, Z forward, right, down, in lbf; ROLL, PITCH, YAW about ``metrics/AERORP``,
the lattice's reference point, in ft·lbf)::

    F = q̄ S [C0(α, β) + C_p̂(α, β) p̂ + C_q̂(α, β) q̂ + C_r̂(α, β) r̂
             + Σ_j (ΔC_j(α, δ_j) + β ∂ΔC_j/∂β (α, δ_j))]

(moments also × b, c̄, b), with p̂ = p b/2V, q̂ = q c̄/2V, r̂ = r b/2V from the
airmass-relative rates; the rate derivatives exact (the lattice's quadratic form) at zero
deflections; ΔC_j(α, δ) = C(α, 0, 0, δ_j) − C(α, 0, 0, 0) for each control alone, over its
travel; and its β slope at β = 0 (central differences; ``ExportGrid.control_beta``, on by
default). What the form neglects (rate × rate, rate × δ, δ × δ, higher powers of β in the
increments) and its interpolation error are measured in docs/jsbsim-export.md. JSBSim's
tables clamp at their ends: outside the tabulated α, β, δ the loads are those of the
nearest edge.

This module converts to JSBSim's units (feet, pounds) for the file it writes, like the
JSBSim host (docs/conventions.md, "Units"), with the factors of :mod:`testbed.common.units`.
"""

from __future__ import annotations

import copy
import math
import os
import re
import shutil
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from testbed.common.errors import InputError
from testbed.common.resources import aircraft_dir
from testbed.common.units import FT, IN, LB
from testbed.flight.airframe import AirframeAero, AirState
from testbed.flight.fcs import ControlBinding
from testbed.flight.jsbsim_host import actuator_travel
from testbed.flight.jsbsim_model import find_engine_file

AXES = ("X", "Y", "Z", "ROLL", "PITCH", "YAW")
COEFFICIENTS = ("CX", "CY", "CZ", "Cl", "Cm", "Cn")
RATES = ("p", "q", "r")
# the elements of the base aircraft copied, in the file's order (the flight control with
# JSBSim's pilot and trim commands added to the surfaces' inputs: _pilot_inputs)
COPIED = ("metrics", "mass_balance", "ground_reactions", "propulsion", "flight_control")
# the model's systems and autopilots, copied (before its flight control) with the files
# they name: its flight control may read their outputs (the c310's summers read the
# ap/*_cmd its autopilot writes), and JSBSim refuses a file reading a property nothing
# defines
SYSTEMS = ("system", "autopilot")
# JSBSim properties the tables read (standard names, JSBSim 1.3.3)
QBAR = "aero/qbar-psf"
AREA, SPAN, CHORD = "metrics/Sw-sqft", "metrics/bw-ft", "metrics/cbarw-ft"
ALPHA, BETA = "aero/alpha-rad", "aero/beta-rad"
RATE_PROPERTY = {r: f"velocities/{r}-aero-rad_sec" for r in RATES}  # airmass-relative
RATE_SCALE = {"p": "aero/bi2vel", "q": "aero/ci2vel", "r": "aero/bi2vel"}  # b/2V, c/2V
_SPEED = 100.0  # m/s, the evaluation speed (the coefficients depend only on Ω/V)
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
_TO_M = {"M": 1.0, "FT": FT, "IN": IN}
_TO_M2 = {"M2": 1.0, "FT2": FT * FT}


def _breakpoints(first: float, last: float, step: float, what: str) -> np.ndarray:
    """first, first + step, …, last (degrees in, radians out); InputError unless the step
    divides the range."""
    if not (math.isfinite(first) and math.isfinite(last) and last > first):
        raise InputError(f"export grid {what}: range {first:g}..{last:g} deg is empty")
    if not (math.isfinite(step) and step > 0.0):
        raise InputError(f"export grid {what}: step {step:g} deg must be > 0")
    n = (last - first) / step
    if abs(n - round(n)) > 1e-6 or round(n) < 1:
        raise InputError(f"export grid {what}: step {step:g} deg does not divide "
                         f"{first:g}..{last:g} deg")  # fmt: skip
    return np.radians(np.linspace(first, last, int(round(n)) + 1))


@dataclass(frozen=True)
class ExportGrid:
    """Table breakpoints (degrees; docs/jsbsim-export.md, "Tables").

    ``alpha_deg``, ``beta_deg``: (first, last, step) of the base and rate tables (default
    α −10..20° every 0.5°, β −15..15° every 1°). ``control_step_deg``: the largest step of
    the deflection breakpoints, which run symmetrically over each surface's travel (the
    FCS ``clipto`` limits) with 0 among them (default 1°). ``control_alpha_deg``: the α
    breakpoints of the control tables (default: ``alpha_deg``). ``control_beta``: add the
    β-linear correction of the control increments (default True); ``control_beta_step_deg``
    the β step of its central difference (default 1°)."""

    alpha_deg: tuple[float, float, float] = (-10.0, 20.0, 0.5)
    beta_deg: tuple[float, float, float] = (-15.0, 15.0, 1.0)
    control_step_deg: float = 1.0
    control_alpha_deg: tuple[float, float, float] | None = None
    control_beta: bool = True
    control_beta_step_deg: float = 1.0

    def __post_init__(self) -> None:
        ranges = (("alpha", self.alpha_deg), ("beta", self.beta_deg),
                  ("control alpha", self.control_alpha_deg))  # fmt: skip
        for what, rng in ranges:
            if rng is None:
                continue
            if len(rng) != 3:
                raise InputError(f"export grid {what}: expected (first, last, step) in deg")
            b = _breakpoints(*(float(v) for v in rng), what)
            if np.max(np.abs(b)) >= math.radians(90.0):
                raise InputError(f"export grid {what}: {rng[0]:g}..{rng[1]:g} deg reaches "
                                 "±90 deg (outside the attached-flow lattice's range)")  # fmt: skip
        steps = (("control step", self.control_step_deg),
                 ("control beta step", self.control_beta_step_deg))  # fmt: skip
        for what, v in steps:
            if not (math.isfinite(v) and 0.0 < v <= 10.0):
                raise InputError(f"export grid {what}: {v:g} deg, expected in (0, 10]")

    @property
    def alphas(self) -> np.ndarray:
        """α breakpoints of the base and rate tables (rad)."""
        return _breakpoints(*self.alpha_deg, "alpha")

    @property
    def betas(self) -> np.ndarray:
        """β breakpoints of the base and rate tables (rad)."""
        return _breakpoints(*self.beta_deg, "beta")

    @property
    def control_alphas(self) -> np.ndarray:
        """α breakpoints of the control tables (rad)."""
        return _breakpoints(*(self.control_alpha_deg or self.alpha_deg), "control alpha")

    def deflections(self, lo: float, hi: float) -> np.ndarray:
        """Deflection breakpoints (rad) over a travel lo < 0 < hi: equal steps of at most
        ``control_step_deg`` on either side of 0."""
        step = math.radians(self.control_step_deg)
        neg = np.linspace(lo, 0.0, max(1, math.ceil(-lo / step - 1e-9)) + 1)
        pos = np.linspace(0.0, hi, max(1, math.ceil(hi / step - 1e-9)) + 1)
        return np.concatenate([neg, pos[1:]])


@dataclass
class Table2D:
    """JSBSim 2-D tables sharing their breakpoints: ``values`` (6, rows, columns), one
    table per coefficient of :data:`COEFFICIENTS`, read by bilinear interpolation clamped
    at the ends, as JSBSim's FGTable reads each (docs/jsbsim-export.md, "Tables")."""

    rows: np.ndarray
    columns: np.ndarray
    values: np.ndarray

    def __call__(self, row: float, column: float) -> np.ndarray:
        """The six interpolated values at (row, column)."""
        i, fr = _locate(self.rows, row)
        j, fc = _locate(self.columns, column)
        v = self.values
        top = v[:, i, j] + fc * (v[:, i, j + 1] - v[:, i, j])
        bottom = v[:, i + 1, j] + fc * (v[:, i + 1, j + 1] - v[:, i + 1, j])
        return top + fr * (bottom - top)


def _locate(breaks: np.ndarray, x: float) -> tuple[int, float]:
    """Interval index and the clamped fraction in it (JSBSim's FGTable lookup)."""
    i = min(max(int(np.searchsorted(breaks, x)) - 1, 0), breaks.size - 2)
    f = (x - breaks[i]) / (breaks[i + 1] - breaks[i])
    return i, min(max(f, 0.0), 1.0)


@dataclass
class CoefficientTables:
    """The exported coefficient model (module docstring): ``base`` C0(α, β); ``rate[r]``
    ∂C/∂r̂ (α, β) for r in p, q, r; ``control[name]`` ΔC(α, δ) at β = 0 and
    ``control_beta[name]`` ∂ΔC/∂β (α, δ) per rad (empty without the β correction); each a
    :class:`Table2D` of the six coefficients (CX, CY, CZ on S; Cl, Cm, Cn on S b, S c̄, S b;
    the JSBSim metrics ``refs``), body axes, moments about the reference point."""

    refs: tuple[float, float, float]  # S (m²), b (m), c̄ (m)
    base: Table2D
    rate: dict[str, Table2D]
    control: dict[str, Table2D]
    control_beta: dict[str, Table2D] = field(default_factory=dict)

    def coefficients(
        self,
        alpha: float,
        beta: float,
        rates_hat: tuple[float, float, float],
        deflections: dict[str, float],
    ) -> np.ndarray:
        """(CX, CY, CZ, Cl, Cm, Cn) of the table form at α, β (rad), p̂, q̂, r̂ and the
        deflections (rad, by control name), as JSBSim evaluates the exported file."""
        out = self.base(alpha, beta)
        for name, rh in zip(RATES, rates_hat, strict=True):
            out += rh * self.rate[name](alpha, beta)
        for name, d in deflections.items():
            out += self.control[name](alpha, d)
            if name in self.control_beta:
                out += beta * self.control_beta[name](alpha, d)
        return out

    def loads(self, air: AirState) -> tuple[np.ndarray, np.ndarray]:
        """Body-axis force (N) and moment about the reference point (N·m) of the table form
        at the condition ``air`` (its rates the airmass-relative ones)."""
        s, b, c = self.refs
        p, q, r = air.rates
        v = air.speed
        hat = (p * b / (2 * v), q * c / (2 * v), r * b / (2 * v))
        coef = self.coefficients(air.alpha, air.beta, hat, air.deflections)
        qs = 0.5 * air.density * v * v * s
        return qs * coef[0:3], qs * coef[3:6] * np.array([b, c, b])


def model_coefficients(
    aero: AirframeAero,
    keep: np.ndarray,
    refs: tuple[float, float, float],
    alpha: float,
    beta: float,
    rates_hat: tuple[float, float, float],
    deflections: dict[str, float],
) -> tuple[np.ndarray, np.ndarray]:
    """(CX, CY, CZ, Cl, Cm, Cn) of :meth:`AirframeAero.loads` at α, β (rad), p̂, q̂, r̂
    (non-dimensional with the metrics ``refs`` = S, b, c̄) and deflections (rad), on S, b,
    c̄; and ∂C/∂(p̂, q̂, r̂) (6, 3), exact (the lattice's quadratic form)."""
    s, b, c = refs
    v = _SPEED
    rates = (rates_hat[0] * 2 * v / b, rates_hat[1] * 2 * v / c, rates_hat[2] * 2 * v / b)
    ld, jac = aero.loads_and_rate_derivatives(
        keep, AirState(v, 1.0, alpha, beta, rates, deflections)
    )
    scale = 0.5 * v * v * s * np.array([1.0, 1.0, 1.0, b, c, b])
    coef = np.concatenate([ld.force, ld.moment]) / scale
    dhat = jac[:, 0:3] * (2 * v / np.array([b, c, b])) / scale[:, None]
    return coef, dhat


def tabulate(
    aero: AirframeAero,
    keep: np.ndarray,
    refs: tuple[float, float, float],
    travel: dict[str, tuple[float, float]],
    grid: ExportGrid | None = None,
    skip: list[str] | tuple[str, ...] = (),
) -> CoefficientTables:
    """The coefficient tables of the module docstring for the keep-mask ``keep`` on the
    grid (deflection travels (lo, hi) in rad by control name); the controls in ``skip``
    held at zero and not tabulated."""
    grid = grid or ExportGrid()
    names = [n for n in aero.lattice_controls if n not in skip]
    zero = dict.fromkeys(names, 0.0)
    al, be = grid.alphas, grid.betas
    base = np.empty((6, al.size, be.size))
    rate = np.empty((3, 6, al.size, be.size))
    for i, a in enumerate(al):
        for j, b in enumerate(be):
            coef, dhat = model_coefficients(aero, keep, refs, a, b, (0.0, 0.0, 0.0), zero)
            base[:, i, j] = coef
            rate[:, :, i, j] = dhat.T
    tables = CoefficientTables(
        refs,
        Table2D(al, be, base),
        {r: Table2D(al, be, rate[n]) for n, r in enumerate(RATES)},
        {},
    )
    ca = grid.control_alphas
    db = math.radians(grid.control_beta_step_deg)
    for name in names:
        d = grid.deflections(*travel[name])
        inc = np.empty((6, ca.size, d.size))
        slope = np.empty((6, ca.size, d.size))
        for i, a in enumerate(ca):

            def coef(beta: float, defl: dict[str, float], a=a) -> np.ndarray:
                return model_coefficients(aero, keep, refs, a, beta, (0.0, 0.0, 0.0), defl)[0]

            ref = {b: coef(b, zero) for b in (0.0, -db, db)}
            for j, dj in enumerate(d):
                one = dict(zero, **{name: float(dj)})
                inc[:, i, j] = coef(0.0, one) - ref[0.0]
                if grid.control_beta:  # central difference of the increment in β
                    up, dn = coef(db, one) - ref[db], coef(-db, one) - ref[-db]
                    slope[:, i, j] = (up - dn) / (2 * db)
        tables.control[name] = Table2D(ca, d, inc)
        if grid.control_beta:
            tables.control_beta[name] = Table2D(ca, d, slope)
    return tables


@dataclass
class ExportedAircraft:
    """What :func:`export_jsbsim` wrote: the JSBSim root (``FGFDMExec(root)``), its
    ``aircraft/`` folder (``JSBSimHost(name, aircraft_root=...)``), the XML file, the
    tables' ranges (rad; JSBSim clamps outside them), the properties of each axis's terms
    (their sum is the axis's load, lbf or ft·lbf about AERORP), the tables themselves, the
    grid and the seconds the export took."""

    name: str
    root: Path
    aircraft_dir: Path
    xml: Path
    alpha_range: tuple[float, float]
    beta_range: tuple[float, float]
    control_ranges: dict[str, tuple[float, float]]
    functions: dict[str, list[str]]
    tables: CoefficientTables
    grid: ExportGrid
    lost_mass_kg: float
    seconds: float


def _float(el: ET.Element | None, what: str, path: Path) -> float:
    if el is None or el.text is None:
        raise InputError(f"{path}: {what} missing", path)
    try:
        return float(el.text)
    except ValueError:
        raise InputError(f"{path}: {what} {el.text.strip()!r} is not a number", path) from None


def _metrics(root: ET.Element, path: Path) -> tuple[tuple[float, float, float], np.ndarray]:
    """(S m², b m, c̄ m) and AERORP (structural frame, m) of an FDM file."""
    m = root.find("metrics")
    if m is None:
        raise InputError(f"{path}: no <metrics>", path)
    out = []
    for tag, units in (("wingarea", _TO_M2), ("wingspan", _TO_M), ("chord", _TO_M)):
        el = m.find(tag)
        unit = el.get("unit", "FT2" if tag == "wingarea" else "FT") if el is not None else ""
        if unit.upper() not in units:
            raise InputError(f"{path}: <{tag}> unit {unit!r}: expected one of {list(units)}")
        out.append(_float(el, f"<metrics><{tag}>", path) * units[unit.upper()])
    rp = m.find("location[@name='AERORP']")
    if rp is None:
        raise InputError(f"{path}: no AERORP <location> in <metrics>", path)
    unit = rp.get("unit", "IN").upper()
    if unit not in _TO_M:
        raise InputError(f"{path}: AERORP unit {unit!r}: expected one of {list(_TO_M)}")
    xyz = np.array([_float(rp.find(k), f"AERORP <{k}>", path) for k in "xyz"]) * _TO_M[unit]
    return (out[0], out[1], out[2]), xyz


def _travel(root: ET.Element, names: list[str], path: Path) -> dict[str, tuple[float, float]]:
    """Each control's travel (rad): the ``clipto`` of the FCS actuator whose output is
    ``fcs/<name>-pos-rad`` (:func:`~testbed.flight.jsbsim_host.actuator_travel`)."""
    out = {k: v for k, v in actuator_travel(root, path).items() if k in names}
    for name, (lo, hi) in out.items():
        if not lo < 0.0 < hi:
            raise InputError(f"{path}: fcs/{name}-pos-rad travel {lo:g}..{hi:g} rad must "
                             "contain 0")  # fmt: skip
    missing = [n for n in names if n not in out]
    if missing:
        raise InputError(f"{path}: no FCS actuator with <clipto> writes "
                         f"{', '.join(f'fcs/{n}-pos-rad' for n in missing)} (the lattice's "
                         "controls)", path)  # fmt: skip
    return out


# JSBSim's trim commands per surface (FGTrim trims q̇, ṗ, ṙ with them; FGFCS binds them)
_TRIM_CMD = {"elevator": "fcs/pitch-trim-cmd-norm", "aileron": "fcs/roll-trim-cmd-norm",
             "rudder": "fcs/yaw-trim-cmd-norm"}  # fmt: skip


def _pilot_inputs(fcs: ET.Element, travel: dict[str, tuple[float, float]]) -> None:
    """Let JSBSim's own controls drive the surfaces (docs/jsbsim-export.md, "Controls"):
    each actuator writing ``fcs/<name>-pos-rad`` from ``fcs/<name>-cmd-rad`` (the Python
    inner loop's command) gets, in front of it, the sum of that command and JSBSim's
    standard ``fcs/<name>-cmd-norm`` plus its trim command (``fcs/pitch-trim-cmd-norm``,
    ``roll-``, ``yaw-``) × the travel (±1 → the larger end of the travel, rad, in the
    lattice's sign convention) — so JSBSim's own trim, a script or a joystick moves them
    too, and the Python inner loop is unchanged (the norm commands stay 0)."""
    for channel in fcs.iterfind("channel"):
        for i, comp in enumerate(list(channel)):
            target = (comp.findtext("output") or "").strip()
            m = re.fullmatch(r"fcs/(\w+)-pos-rad", target)
            source = comp.find("input")
            if not m or m.group(1) not in travel or source is None:
                continue
            name = m.group(1)
            if (source.text or "").strip() != f"fcs/{name}-cmd-rad":
                continue
            lo, hi = travel[name]
            new = []
            norm = f"fcs/{name}-cmd-norm"
            trim = _TRIM_CMD.get(name)
            if trim is not None:  # JSBSim's trim moves the trim commands
                both = ET.Element("summer", {"name": f"fcs/{name}-norm-sum"})
                ET.SubElement(both, "input").text = norm
                ET.SubElement(both, "input").text = trim
                new.append(both)
                norm = f"fcs/{name}-norm-sum"
            gain = ET.Element("pure_gain", {"name": f"fcs/{name}-norm-rad"})
            ET.SubElement(gain, "input").text = norm
            ET.SubElement(gain, "gain").text = _fmt(max(-lo, hi))
            total = ET.Element("summer", {"name": f"fcs/{name}-cmd-total-rad"})
            ET.SubElement(total, "input").text = f"fcs/{name}-cmd-rad"
            ET.SubElement(total, "input").text = f"fcs/{name}-norm-rad"
            new += [gain, total]
            for el in new:
                ET.indent(el, space="  ", level=3)
                el.tail = "\n      "
            for el in reversed(new):
                channel.insert(i, el)
            source.text = f" fcs/{name}-cmd-total-rad "


def _fmt(v: float) -> str:
    return f"{v:.9g}"


def _table_element(parent: ET.Element, t: Table2D, k: int, row: str, column: str,
                   column_scale: float = 1.0) -> None:  # fmt: skip
    """A ``<table>`` of coefficient k of ``t`` read at the properties ``row``, ``column``;
    the column property is ``column_scale`` times less than the table's column variable (a
    control bound to a position property in its own units, :mod:`testbed.flight.fcs`),
    its breakpoints written in the property's units, increasing."""
    tab = ET.SubElement(parent, "table")
    ET.SubElement(tab, "independentVar", lookup="row").text = row
    ET.SubElement(tab, "independentVar", lookup="column").text = column
    pad = " " * 14
    columns, values = t.columns / column_scale, t.values[k]
    if column_scale < 0.0:
        columns, values = columns[::-1], values[:, ::-1]
    lines = ["", pad + " " * 16 + " ".join(f"{_fmt(c):>16s}" for c in columns)]
    for r, vals in zip(t.rows, values, strict=True):
        lines.append(pad + " ".join(f"{_fmt(v):>16s}" for v in (r, *vals)))
    ET.SubElement(tab, "tableData").text = "\n".join(lines) + "\n" + " " * 12


def _aerodynamics(tables: CoefficientTables, columns: dict[str, tuple[str, float]]
                  ) -> tuple[ET.Element, dict[str, list[str]]]:  # fmt: skip
    """The ``<aerodynamics>`` element of the tables, and each axis's function names;
    ``columns``: each control's position property and scale (lattice rad per unit)."""
    aero = ET.Element("aerodynamics")
    lengths = ([], [], [], [SPAN], [CHORD], [SPAN])
    functions: dict[str, list[str]] = {}
    for k, (axis, coef) in enumerate(zip(AXES, COEFFICIENTS, strict=True)):
        ax = ET.SubElement(aero, "axis", name=axis)
        names = functions[axis] = []

        def term(suffix: str, what: str, factors: list[str], k=k, ax=ax, coef=coef, names=names):
            name = f"aero/export/{coef}-{suffix}"
            names.append(name)
            fn = ET.SubElement(ax, "function", name=name)
            ET.SubElement(fn, "description").text = what
            prod = ET.SubElement(fn, "product")
            for f in [QBAR, AREA, *lengths[k], *factors]:
                ET.SubElement(prod, "property").text = f
            return prod

        _table_element(term("base", f"{coef}(alpha, beta), no rates, no deflections", []),
                       tables.base, k, ALPHA, BETA)  # fmt: skip
        for r in RATES:
            prod = term(f"{r}hat", f"d{coef}/d{r}hat(alpha, beta) * {r}hat",
                        [RATE_SCALE[r], RATE_PROPERTY[r]])  # fmt: skip
            _table_element(prod, tables.rate[r], k, ALPHA, BETA)
        for name, per in tables.control.items():
            pos, scale = columns[name]
            _table_element(term(name, f"delta {coef}(alpha, {name}) at beta = 0", []),
                           per, k, ALPHA, pos, scale)  # fmt: skip
            if name in tables.control_beta:
                prod = term(f"{name}-beta", f"d(delta {coef})/dbeta(alpha, {name}) * beta",
                            [BETA])  # fmt: skip
                _table_element(prod, tables.control_beta[name], k, ALPHA, pos, scale)
    return aero, functions


def _to_aerorp(tables: CoefficientTables, d: np.ndarray) -> None:
    """Carry every table's moment coefficients from the lattice's reference point to the
    model's AERORP, ``d`` the structural vector AERORP → reference point (m): M_AERORP =
    M + r × F with r = (−d_x, d_y, −d_z) in body axes, per coefficient (ΔCl = (r × C_F)_x
    / b, ΔCm = … / c̄, ΔCn = … / b); nothing where the two coincide."""
    r = np.array([-d[0], d[1], -d[2]], dtype=float)
    if not r.any():
        return
    s, b, c = tables.refs
    lengths = np.array([b, c, b])
    parts = [tables.base, *tables.rate.values(), *tables.control.values(),
             *tables.control_beta.values()]  # fmt: skip
    for t in parts:
        f = t.values[0:3]
        t.values[3:6] += np.cross(r, f, axis=0) / lengths.reshape(3, *([1] * (f.ndim - 1)))


def _engine_files(propulsion: ET.Element) -> list[str]:
    """The engine and thruster files a ``<propulsion>`` names."""
    files = set()
    for eng in propulsion.iterfind("engine"):
        files.add(eng.get("file"))
        files.update(t.get("file") for t in eng.iterfind("thruster"))
    return sorted(f for f in files if f)


@dataclass(frozen=True)
class _Target:
    """Where an export writes: the JSBSim root ``root``, the aircraft's folder
    ``root/aircraft/<name>`` and its file ``<name>.xml`` there; ``force``: existing files
    of these names may be replaced."""

    root: Path
    folder: Path
    xml: Path
    force: bool


def _checked_damage(
    aero: AirframeAero,
    keep: np.ndarray,
    name: str,
    lost_mass_kg: float,
    lost_centroid_m: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray | None]:
    """The keep-mask and the lost part's centroid (structural frame, m) as arrays, after
    checking them, the aircraft name and the lost mass (kg); InputError naming the one
    out of range."""
    n = aero.system.n
    keep = np.asarray(keep)
    if keep.shape != (n,) or keep.dtype != bool:
        raise InputError(f"keep-mask of shape {keep.shape} ({keep.dtype}): expected ({n},) "
                         "bool, False on removed panels")  # fmt: skip
    if not _NAME.fullmatch(name):
        raise InputError(f"aircraft name {name!r}: letters, digits, '_', '.', '-' only")
    if not (math.isfinite(lost_mass_kg) and lost_mass_kg >= 0.0):
        raise InputError(f"lost mass {lost_mass_kg} kg: expected >= 0")
    if lost_mass_kg > 0.0:
        if lost_centroid_m is None or np.shape(lost_centroid_m) != (3,):
            raise InputError("a lost mass needs lost_centroid_m (x, y, z in m, structural "
                             "frame)")  # fmt: skip
        lost_centroid_m = np.asarray(lost_centroid_m, dtype=float)
        if not np.all(np.isfinite(lost_centroid_m)):
            raise InputError(f"lost centroid {lost_centroid_m.tolist()}: not finite")
    return keep, lost_centroid_m


def _target(out_dir: Path, name: str, force: bool) -> _Target:
    """The export's :class:`_Target`; InputError if ``out_dir`` is a file or the built-in
    aircraft folder's root, or if the aircraft's folder exists (unless ``force``)."""
    out_dir = Path(out_dir)
    folder = out_dir / "aircraft" / name
    target = _Target(out_dir, folder, folder / f"{name}.xml", force)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"{out_dir}: exists and is not a folder")
    if (out_dir / "aircraft").resolve() == aircraft_dir().resolve():
        raise InputError(f"{out_dir}: would write into the built-in aircraft folder "
                         f"{aircraft_dir()}; export to another folder")  # fmt: skip
    if folder.exists() and not force:
        raise InputError(f"{folder} exists: force=True (--force) replaces it")
    return target


def _export_tables(
    aero: AirframeAero,
    keep: np.ndarray,
    src: ET.Element,
    base_path: Path,
    grid: ExportGrid,
    controls: tuple[ControlBinding, ...] | None,
    travel: dict[str, tuple[float, float]] | None,
) -> tuple[CoefficientTables, dict[str, tuple[float, float]], dict[str, tuple[str, float]]]:
    """The coefficient tables of the model file ``src`` (:func:`tabulate`, the moments
    carried to its AERORP: :func:`_to_aerorp`); the travel (rad) of each tabulated control
    (given, else the ``<clipto>`` of its actuator; held controls left out); and the
    position property and scale (lattice rad per unit) each control's table reads.
    InputError for a control held away from zero or one with no travel."""
    refs, aerorp = _metrics(src, base_path)
    bound = {c.control: c for c in controls or ()}
    held = [k for k, c in bound.items() if c.held is not None]
    if any(bound[k].held != 0.0 for k in held):
        raise InputError(f"controls {held}: the export tabulates each control from zero; "
                         "a control held at another deflection is not supported")  # fmt: skip
    if travel is None:
        travel = _travel(src, aero.lattice_controls, base_path)
    travel = {k: v for k, v in travel.items() if k not in held}
    untabulated = [k for k in aero.lattice_controls if k not in travel and k not in held]
    if untabulated:
        raise InputError(f"controls {untabulated}: no travel to tabulate over (a control "
                         "only read back from the model; bind it with a command, or hold "
                         "it)")  # fmt: skip
    tables = tabulate(aero, keep, refs, travel, grid, skip=held)
    _to_aerorp(tables, aero.system.ref_point - aerorp)
    columns = {k: ((bound[k].position, bound[k].scale) if k in bound
                   else (f"fcs/{k}-pos-rad", 1.0)) for k in tables.control}  # fmt: skip
    return tables, travel, columns


def _copied_model(src: ET.Element, base_path: Path, name: str, description: str
                  ) -> tuple[ET.Element, ET.Element]:  # fmt: skip
    """The new ``<fdm_config>`` named ``name`` and its ``<fileheader>`` (``description``):
    the elements :data:`COPIED` of the base file ``src``, in that order, its systems and
    autopilots (:data:`SYSTEMS`) before its flight control. InputError if one is missing."""
    fdm = ET.Element("fdm_config", {**src.attrib, "name": name})
    header = ET.SubElement(fdm, "fileheader")
    ET.SubElement(header, "author").text = "impaired-aircraft testbed (jsbsim_export)"
    ET.SubElement(header, "description").text = description
    for tag in COPIED:
        el = src.find(tag)
        if el is None:
            raise InputError(f"{base_path}: no <{tag}> to copy", base_path)
        if tag == "flight_control":
            fdm.extend(copy.deepcopy(s) for s in src if s.tag in SYSTEMS)
        fdm.append(copy.deepcopy(el))
    return fdm, header


def _remove_lost_mass(fdm: ET.Element, base_path: Path, lost_mass_kg: float,
                      lost_centroid_m: np.ndarray) -> None:  # fmt: skip
    """Set the copied point mass 0 (the lost wing part's placeholder) to minus
    ``lost_mass_kg`` (written in lb) at ``lost_centroid_m`` (structural frame, m), as
    :meth:`JSBSimHost.set_lost_mass` does at run time, and reword the base file's comment
    on it; InputError if the base file has no placeholder."""
    pm = fdm.find("mass_balance/pointmass")
    if pm is None or pm.find("weight") is None or pm.find("location") is None:
        raise InputError(f"{base_path}: no <pointmass> placeholder for the lost mass")
    pm.set("name", "lost wing part (removed)")
    mb = list(fdm.find("mass_balance"))
    i = mb.index(pm)
    if i > 0 and mb[i - 1].tag is ET.Comment:  # the base file's note on the placeholder
        mb[i - 1].text = (" pointmass 0: the lost part of the damaged wing, removed by "
                          "the export (negative weight at its area centroid) ")  # fmt: skip
    w = pm.find("weight")
    w.set("unit", "LBS")
    w.text = f" {_fmt(-lost_mass_kg / LB)} "
    loc = pm.find("location")
    loc.set("unit", "M")
    for k, v in zip("xyz", lost_centroid_m, strict=True):
        loc.find(k).text = f" {_fmt(v)} "


def _lay_out(fdm: ET.Element, new: tuple[ET.Element, ...]) -> None:
    """Indent the ``new`` elements of ``fdm`` (the copied ones keep their text as
    written) and put each top-level element on its own line."""
    fdm.text = "\n  "
    for el in new:
        ET.indent(el, space="  ", level=1)
    for el in fdm:
        el.tail = "\n  "
    new[-1].tail = "\n"


def _file_copies(src: ET.Element, base_path: Path, target: _Target,
                 engine_dir: Path | None) -> list[tuple[Path, Path]]:  # fmt: skip
    """(source, target) of every file the export copies beside its aircraft: the engine
    and thruster files the base model ``src`` names (its propulsion is copied as it is),
    found where JSBSim finds them
    (:func:`~testbed.flight.jsbsim_model.find_engine_file`: the model folder's
    ``Engines/`` …, then ``engine_dir``, default the jsbsim wheel's ``engine/``) and
    copied to the same place in the export (the DHC6's ``Engines/Propeller.xml`` to the
    exported aircraft's ``Engines/``, a wheel's file to ``engine/``), and the system files
    of :func:`_system_files`. InputError if one is missing, or if a shared file
    (``engine/``, ``systems/``) exists with other content (unless ``target.force``)."""
    engines = Path(engine_dir) if engine_dir is not None else Path(_jsbsim_root()) / "engine"
    out_dir, force = target.root, target.force
    copies = []
    for f in _engine_files(src.find("propulsion")):
        source = find_engine_file(f, base_path.parent, engines)
        if source is None:
            raise InputError(f"engine file {f!r} neither in the model's folder "
                             f"({base_path.parent}/Engines, …) nor in {engines}")  # fmt: skip
        if source.parent == engines:
            dest = out_dir / "engine" / f"{f}.xml"
        else:  # the model's own: beside the exported aircraft, as the model has it
            dest = target.folder / source.parent.name / f"{f}.xml"
        _not_a_folder(dest)
        if dest.exists() and not force and dest.read_bytes() != source.read_bytes():
            raise InputError(f"{dest} exists and differs from {source}: pass force=True "
                             "(--force) to overwrite it")  # fmt: skip
        copies.append((source, dest))
    for source, relative in _system_files(src, base_path, target.folder.name):
        dest = out_dir / relative
        _not_a_folder(dest)
        if (relative.parts[0] == "systems" and dest.exists() and not force
                and dest.read_bytes() != source.read_bytes()):  # fmt: skip
            raise InputError(f"{dest} exists and differs from {source}: pass force=True "
                             "(--force) to overwrite it")  # fmt: skip
        copies.append((source, dest))
    return copies


def _not_a_folder(dest: Path) -> None:
    """InputError if a file the export copies is there as a folder (even ``force`` cannot
    replace a folder by a file; before: 'Is a directory', raised by the copy)."""
    if dest.is_dir():
        raise InputError(f"{dest}: is a folder, where the export writes a file of that name: "
                         "move it away or export to another folder")  # fmt: skip


def _write_export(target: _Target, fdm: ET.Element, copies: list[tuple[Path, Path]],
                  comment: str) -> None:  # fmt: skip
    """Write the export: the aircraft's folder made anew, ``engine/`` made, the
    ``copies`` copied, and the XML file (UTF-8): the declaration, ``comment``, ``fdm``."""
    if target.folder.exists():
        shutil.rmtree(target.folder)
    target.folder.mkdir(parents=True)
    (target.root / "engine").mkdir(exist_ok=True)
    for source, dest in copies:
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source, dest)
    text = ET.tostring(fdm, encoding="unicode")
    target.xml.write_text(f'<?xml version="1.0"?>\n<!--{comment}-->\n{text}\n',
                          encoding="utf-8")  # fmt: skip


def export_jsbsim(
    aero: AirframeAero,
    keep: np.ndarray,
    out_dir: Path,
    *,
    name: str = "transport-damaged",
    base_aircraft: str = "transport",
    lost_mass_kg: float = 0.0,
    lost_centroid_m: np.ndarray | None = None,
    grid: ExportGrid | None = None,
    force: bool = False,
    base_xml: Path | None = None,
    controls: tuple[ControlBinding, ...] | None = None,
    travel: dict[str, tuple[float, float]] | None = None,
    engine_dir: Path | None = None,
    host_properties: tuple[str, ...] = (),
) -> ExportedAircraft:
    """Write the airframe with the panels ``keep`` (bool mask of ``aero.system``, False on
    removed panels) as the JSBSim aircraft ``name`` under the JSBSim root ``out_dir``:
    ``out_dir/aircraft/<name>/<name>.xml`` and the engine files it names, copied from the
    jsbsim wheel's ``engine/`` folder to ``out_dir/engine/`` (a model's own, from its
    ``Engines/`` folder, to the exported aircraft's) — so ``FGFDMExec(out_dir)`` +
    ``load_model(name)`` loads it, and ``JSBSimHost(name, aircraft_root=out_dir,
    external_loads=False)`` flies it.

    The file is ``base_aircraft`` (a built-in aircraft folder) with its ``<aerodynamics>``
    replaced by the coefficient tables of :func:`tabulate` (module docstring,
    docs/jsbsim-export.md) and, with ``lost_mass_kg`` > 0, its point mass 0 (the lost
    wing part's placeholder) set to minus that mass at ``lost_centroid_m`` (structural
    frame, m), as :meth:`JSBSimHost.set_lost_mass` does at run time. InputError if the
    aircraft folder exists (unless ``force``), the base file lacks what the tables need,
    or the arguments are out of range.

    Any JSBSim model (docs/aircraft.md): ``base_xml`` its callback-driven variant (or any
    model file; default the built-in ``base_aircraft``'s), ``controls`` the lattice's
    control bindings (default the built-in ``fcs/NAME-pos-rad``; the tables read each
    bound position property in its own units; a held control must be held at zero),
    ``travel`` each control's (min, max) in lattice rad (default the ``<clipto>`` of the
    actuator writing ``fcs/NAME-pos-rad``), ``engine_dir`` where its engine files are
    (default the jsbsim wheel's), ``host_properties`` the properties it reads that only a
    host program sets (:attr:`JSBSimHost.host_properties`), declared at 0 in the tables'
    ``<aerodynamics>`` so that JSBSim alone initialises it. Where the lattice's reference
    point is not the model's AERORP, the moment coefficients are carried to AERORP
    (M + d × F, exact: every table term is linear in the force and moment)."""
    t0 = time.perf_counter()
    grid = grid or ExportGrid()
    keep, lost_centroid_m = _checked_damage(aero, keep, name, lost_mass_kg, lost_centroid_m)
    base_path = (Path(base_xml) if base_xml is not None
                 else aircraft_dir() / base_aircraft / f"{base_aircraft}.xml")  # fmt: skip
    if not base_path.is_file():
        raise InputError(f"base aircraft {base_aircraft!r}: no file {base_path}")
    target = _target(out_dir, name, force)

    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    src = ET.parse(base_path, parser).getroot()
    copies = _file_copies(src, base_path, target, engine_dir)  # its errors before the tables
    tables, travel, columns = _export_tables(aero, keep, src, base_path, grid, controls, travel)

    n = aero.system.n
    removed = int(n - keep.sum())
    fdm, header = _copied_model(src, base_path, name, (
        f"{base_aircraft} with tabulated lattice aerodynamics, {removed} of {n} panels "
        f"removed, lost mass {lost_mass_kg:g} kg"))  # fmt: skip
    if lost_mass_kg > 0.0:
        _remove_lost_mass(fdm, base_path, lost_mass_kg, lost_centroid_m)
    if controls is None:  # the built-in FCS: JSBSim's pilot commands added
        _pilot_inputs(fdm.find("flight_control"), travel)
    aero_el, functions = _aerodynamics(tables, columns)
    for i, prop in enumerate(host_properties):  # before the axes
        declared = ET.Element("property", value="0")
        declared.text = prop
        aero_el.insert(i, declared)
    fdm.append(aero_el)
    # a top-level <input> is a network socket (an FCS component's <input> is its source)
    assert fdm.find("input") is None and fdm.find("output") is None
    _lay_out(fdm, (header, aero_el))

    _write_export(target, fdm, copies, (
        "\n  Exported by testbed.flight.jsbsim_export (docs/jsbsim-export.md) from "
        f"{base_path.name}:\n  {removed} of {n} lattice panels removed; coefficient "
        "tables in body axes about AERORP;\n  no network <input> elements.\n"))  # fmt: skip
    return ExportedAircraft(
        name=name, root=target.root, aircraft_dir=target.root / "aircraft", xml=target.xml,
        alpha_range=(float(grid.alphas[0]), float(grid.alphas[-1])),
        beta_range=(float(grid.betas[0]), float(grid.betas[-1])), control_ranges=travel,
        functions=functions, tables=tables, grid=grid, lost_mass_kg=float(lost_mass_kg),
        seconds=time.perf_counter() - t0)  # fmt: skip


def _system_files(src: ET.Element, base_path: Path, name: str) -> list[tuple[Path, Path]]:
    """The files the model's ``<system file=…>`` and ``<autopilot file=…>`` name, found as
    JSBSim finds them (FGFCS: the model's folder; for a system also its ``Systems``
    folder, then the JSBSim root's ``systems`` folder; ``.xml`` added to a bare name):
    (source, path in the export's root, whose aircraft is ``name``). InputError naming
    the element if one is not there."""
    folder = base_path.parent
    roots = folder.parent.parent / "systems", Path(_jsbsim_root()) / "systems"
    systems = next((r for r in roots if r.is_dir()), roots[-1])
    out = []
    own = Path("aircraft") / name
    for el in src:
        given = el.get("file", "").strip() if el.tag in SYSTEMS else ""
        if not given:
            continue
        file = given if given.endswith(".xml") else f"{given}.xml"
        places = [(folder / file, own / file)]
        if el.tag == "system":
            places += [(folder / "Systems" / file, own / "Systems" / file),
                       (systems / file, Path("systems") / file)]  # fmt: skip
        found = next(((s, t) for s, t in places if s.is_file()), None)
        if found is None:
            raise InputError(f"{base_path}: <{el.tag} file={given!r}>: no such file in "
                             f"{', '.join(str(s.parent) for s, _ in places)}")  # fmt: skip
        out.append(found)
    return out


def _jsbsim_root() -> str:
    os.environ.setdefault("JSBSIM_DEBUG", "0")  # quiet, before the first FGFDMExec
    import jsbsim

    return jsbsim.get_default_root_dir()
