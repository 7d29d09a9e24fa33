"""The public API's functions that are not simply re-exported (docs/api.md): one steady
vortex-lattice solution with optional damage, as ``testbed aero --json`` reports it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path

import numpy as np

from testbed.common.errors import InputError
from testbed.common.jsonio import to_jsonable
from testbed.damage.descriptions import Damage
from testbed.damage.dvlm import METHODS, damaged_basis
from testbed.damage.panelset import format_panel_list
from testbed.vlm.geometry import Geometry
from testbed.vlm.lattice import Lattice, build_lattice
from testbed.vlm.readers import load_geometry
from testbed.vlm.stability import stability_derivatives
from testbed.vlm.system import CirculationBasis, FlightCondition, VLMSystem

# the coefficients that must be finite for a solution to mean anything (the span efficiency
# e_span, undefined at zero lift, may be null)
CHECKED = ("CL", "CD", "CY", "Cl", "Cm", "Cn", "CX", "CZ", "CDi_trefftz")


def _system(geometry: Geometry | VLMSystem | str | Path) -> VLMSystem:
    if isinstance(geometry, VLMSystem):
        return geometry
    if not isinstance(geometry, Geometry):
        geometry = load_geometry(geometry)
    return VLMSystem(build_lattice(geometry))


def aero(
    geometry: Geometry | VLMSystem | str | Path,
    *,
    alpha_deg: float = 0.0,
    beta_deg: float = 0.0,
    pb2v: float = 0.0,
    qc2v: float = 0.0,
    rb2v: float = 0.0,
    controls: Mapping[str, float] | None = None,
    damage: Damage | None = None,
    method: str = "full",
    rings: int = 1,
    sweeps: int = 0,
    rate_axes: str = "body",
    design: Mapping[str, float] | None = None,
    derivatives: bool = False,
) -> dict:
    """One steady VLM solution: the coefficients and inputs ``testbed aero --json`` prints.

    ``geometry``: a :class:`Geometry`, a solved :class:`VLMSystem` (re-used: its
    factorisation is cached), a file or a built-in name. Angles in degrees; rates
    non-dimensional (p b/2V, q c/2V, r b/2V) in body axes (``rate_axes="stability"``: AVL's);
    ``controls``: control variable → degrees. ``damage``: a :class:`~testbed.damage.
    descriptions.TipLoss`, ``Hole``, ``PanelSet``, ``ControlLoss`` or ``Clusters``, solved
    with ``method`` ``full`` (fresh LU), ``dvlm`` (paper Eq. 19, ``rings``, ``sweeps``) or
    ``exact`` (docs/damage.md). Loads in body axes about the reference point, CL/CD/CS in
    wind axes (docs/conventions.md); JSON-ready (non-finite values as None). ``design``:
    AVL DESIGN variables' values in degrees (unset ones 0; a new lattice, so not with a
    :class:`VLMSystem`). ``derivatives``: also AVL's stability derivatives at the condition
    (key ``derivatives``; :func:`~testbed.vlm.stability.stability_derivatives`).
    """
    system = _requested_system(geometry, method, rate_axes, design)
    lattice = system.lattice
    controls = _checked_controls(lattice, controls)
    removed = np.array([], dtype=int)
    if damage is not None:
        removed = damage.resolve(lattice).removed
    keep = system.keep_mask(removed)
    fc = FlightCondition(
        alpha=math.radians(alpha_deg),
        beta=math.radians(beta_deg),
        pb2v=pb2v,
        qc2v=qc2v,
        rb2v=rb2v,
        controls=controls,
        rate_axes=rate_axes,
    )
    basis = damaged_basis(system, keep, method, rings=rings, sweeps=sweeps)
    coeffs = system.coefficients(basis, fc).as_dict()
    _check_finite(coeffs, lattice)
    out = {**coeffs, **_lattice_entries(system, removed), "method": method}
    out |= {"alpha_deg": alpha_deg, "beta_deg": beta_deg, "pb2v": pb2v, "qc2v": qc2v,
            "rb2v": rb2v, "rate_axes": rate_axes, "controls_deg": controls}  # fmt: skip
    out |= _reference_entries(system)
    out["geometry"] = str(geometry) if isinstance(geometry, str | Path) else lattice.geometry.source
    if method == "dvlm":
        out["rings"] = rings
        out["sweeps"] = sweeps
    if derivatives:
        out["derivatives"] = _derivatives(system, basis, fc)
    return to_jsonable(out)


def _requested_system(
    geometry: Geometry | VLMSystem | str | Path,
    method: str,
    rate_axes: str,
    design: Mapping[str, float] | None,
) -> VLMSystem:
    """The system :func:`aero` solves: InputError for an unknown ``method`` or
    ``rate_axes`` or ``design`` values with a solved system; the geometry with the design
    values (degrees) applied, else as given (:func:`_system`)."""
    if method not in METHODS:
        raise InputError(f"method {method!r}: expected one of {', '.join(METHODS)}")
    if rate_axes not in ("body", "stability"):
        raise InputError(f"rate_axes {rate_axes!r}: expected 'body' or 'stability'")
    if design:
        if isinstance(geometry, VLMSystem):
            raise InputError("design values need a geometry (a file, a name or a Geometry), "
                             "not a solved VLMSystem: they change the lattice")  # fmt: skip
        geom = geometry if isinstance(geometry, Geometry) else load_geometry(geometry)
        geometry = replace(geom, design_values={**geom.design_values, **design})
    return _system(geometry)


def _checked_controls(lattice: Lattice, controls: Mapping[str, float] | None) -> dict:
    """The control values (variable → degrees) as a dict, each variable one of the
    lattice's and each non-zero one deflectable (the lattice's errors otherwise)."""
    controls = dict(controls or {})
    for c, value in controls.items():
        lattice.control_index(c)
        if value != 0.0:
            lattice.check_deflectable(c)
    return controls


def _check_finite(coeffs: dict, lattice: Lattice) -> None:
    """InputError naming the geometry's file unless the CHECKED coefficients are finite."""
    bad = [k for k in CHECKED if not math.isfinite(coeffs[k])]
    if bad:
        raise InputError(f"the solution is not finite ({bad[0]} = {coeffs[bad[0]]}): check the "
                         "geometry's dimensions and the reference quantities",
                         lattice.geometry.source)  # fmt: skip


def _lattice_entries(system: VLMSystem, removed: np.ndarray) -> dict:
    """:func:`aero`'s panel counts and the removed panels' ids (1-based, a LIST string)."""
    return {
        "n_panels": system.lattice.n_panels,
        "n_removed": int(removed.size),
        "removed": format_panel_list(np.sort(removed) + 1) if removed.size else "",
    }


def _reference_entries(system: VLMSystem) -> dict:
    """:func:`aero`'s reference area (m²), chord and span (m) and point (geometry frame, m)."""
    return {
        "Sref": system.sref,
        "Cref": system.cref,
        "Bref": system.bref,
        "ref_point": list(system.ref_point),
    }


def _derivatives(system: VLMSystem, basis: CirculationBasis, fc: FlightCondition) -> dict:
    """AVL's stability derivatives at the condition fc
    (:func:`~testbed.vlm.stability.stability_derivatives`), fc's rates (p b/2V, q c/2V,
    r b/2V) turned into AVL's stability axes at α where they are body rates."""
    a = fc.alpha
    if fc.rate_axes == "stability":
        rates = (fc.pb2v, fc.qc2v, fc.rb2v)
    else:  # body rates → AVL's stability-axis rates at α
        rates = (fc.pb2v * math.cos(a) + fc.rb2v * math.sin(a), fc.qc2v,
                 fc.rb2v * math.cos(a) - fc.pb2v * math.sin(a))  # fmt: skip
    return stability_derivatives(system, basis, a, fc.beta, rates, fc.controls)


def _is_scenario(source: str | Path) -> bool:
    """A built-in scenario name, or a .toml file with an [initial] table (a scenario, not
    a geometry)."""
    from testbed.experiment.scenario import builtin_scenarios  # noqa: PLC0415

    p = Path(source)
    if p.suffix == "" and p.name in builtin_scenarios():
        return True
    if p.suffix == ".toml" and p.is_file():
        import tomllib  # noqa: PLC0415

        try:
            return "initial" in tomllib.loads(p.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            return False  # the geometry reader gives the file's error
    return False


def flight_envelope(
    source,  # noqa: ANN001 (a Scenario, a scenario or geometry name or file, a VLMSystem)
    *,
    damage: Damage | None = None,
    altitude_m: float | None = None,
    aircraft: str | None = None,
    speed_mps: float | None = None,
    lattice: str = "filters",
    stall=None,  # noqa: ANN001 (a StallModel, imported lazily)
):  # noqa: ANN201 (an EnvelopeStudy, imported lazily)
    """The steady-flight envelope (docs/envelope.md) of a six-DOF scenario's aircraft — a
    :class:`~testbed.experiment.scenario.Scenario` or a scenario name or file: its
    geometry, JSBSim model, altitude, speed and damage unless given (no damage if its
    onset is "never") — or of a geometry (a file, a built-in name, a :class:`Geometry` or
    a :class:`VLMSystem`; the whole aircraft, no image plane) flown with the thrust and
    mass of JSBSim model ``aircraft`` (default ``transport``) at ``altitude_m`` (default
    3000 m; 100..15000 m). Returns an :class:`~testbed.experiment.performance.
    EnvelopeStudy`: undamaged and, with a damage, damaged envelopes (trim maps as
    DataFrames, headline figures), ``.plot(path)``. ``speed_mps``: where the bank and
    climb headline figures are taken (15..300 m/s; default the scenario's speed, else the
    map's speed nearest 130 m/s). ``lattice="truth"`` (scenarios): the truth's finer
    lattice, the damage carried over as the six-DOF truth carries it. ``stall``: a
    :class:`~testbed.flight.trim_model.StallModel` (default: a scenario's ``[envelope]``
    settings, else the defaults)."""
    from testbed.experiment.performance import aircraft_envelope, scenario_envelope  # noqa: PLC0415
    from testbed.experiment.scenario import MIN_SIXDOF_ALTITUDE, Scenario, load_scenario  # noqa: PLC0415
    from testbed.flight.envelope import SPEED_RANGE, EnvelopeConfig  # noqa: PLC0415
    from testbed.flight.trim_model import StallModel  # noqa: PLC0415

    def number(v: object, name: str, lo: float, hi: float, unit: str) -> None:
        if v is None:
            return
        if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi:
            raise InputError(f"{name} = {v!r}: expected a number {lo:g}..{hi:g} {unit}")

    number(altitude_m, "altitude_m", MIN_SIXDOF_ALTITUDE, 15e3, "m")
    number(speed_mps, "speed_mps", *SPEED_RANGE, "m/s")
    if lattice not in ("filters", "truth"):
        raise InputError(f"lattice {lattice!r}: expected 'filters' or 'truth'")
    if damage is not None and not isinstance(damage, Damage):
        raise InputError(f"damage {damage!r}: expected a TipLoss, Hole, PanelSet, ControlLoss "
                         "or Clusters")  # fmt: skip
    if stall is not None and not isinstance(stall, StallModel):
        raise InputError(f"stall {stall!r}: expected a StallModel")
    if aircraft is not None and not isinstance(aircraft, str):
        raise InputError(f"aircraft {aircraft!r}: expected a JSBSim model's name")
    if isinstance(source, Scenario) or (isinstance(source, str | Path) and _is_scenario(source)):
        scn = source if isinstance(source, Scenario) else load_scenario(source)
        if aircraft is not None:
            raise InputError("aircraft: a scenario flies its own JSBSim model ([sixdof] "
                             "aircraft); give aircraft only with a geometry",
                             scn.source)  # fmt: skip
        cfg = EnvelopeConfig(reference_speed=speed_mps if speed_mps is not None else scn.speed)
        return scenario_envelope(scn, damage=damage, altitude=altitude_m, config=cfg,
                                 lattice=lattice, stall=stall)  # fmt: skip
    if lattice != "filters":
        raise InputError("lattice='truth' needs a scenario (its [sixdof] truth_refine)")
    if not isinstance(source, str | Path | Geometry | VLMSystem):
        raise InputError(f"source {source!r}: expected a scenario, a geometry (file, name, "
                         "Geometry) or a VLMSystem")  # fmt: skip
    model = aircraft or "transport"
    import re  # noqa: PLC0415

    from testbed.common.resources import aircraft_dir  # noqa: PLC0415

    valid = re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_-]*", model)
    if not valid or not (aircraft_dir() / model / f"{model}.xml").is_file():
        raise InputError(f"aircraft {model!r}: no JSBSim model aircraft/{model}/{model}.xml "
                         "among the built-in aircraft (a deck alone flies a built-in model; "
                         "any other JSBSim model needs a scenario, which places the deck and "
                         "binds its controls: docs/aircraft.md)")  # fmt: skip
    system = _system(source)
    altitude = 3000.0 if altitude_m is None else float(altitude_m)
    return aircraft_envelope(system, model, altitude, damage=damage, stall=stall,
                             config=EnvelopeConfig(reference_speed=speed_mps))  # fmt: skip
