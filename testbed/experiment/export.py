"""A scenario's (damaged) aircraft exported as a stock JSBSim aircraft: coefficient tables
instead of the Python loads callback (docs/jsbsim-export.md), flown by any JSBSim (or
FlightGear) with no Python."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from testbed.common.errors import InputError
from testbed.common.textfile import check_folder_writable, check_writable
from testbed.damage.descriptions import Damage
from testbed.experiment.performance import scenario_configuration, scenario_damage
from testbed.experiment.scenario import Scenario
from testbed.flight.airframe import AirframeAero
from testbed.flight.jsbsim_export import ExportedAircraft, ExportGrid, export_jsbsim
from testbed.flight.sixdof import SixDofAircraft


def export_scenario(
    scn: Scenario,
    out_dir: str | Path,
    *,
    damage: Damage | None = None,
    lattice: str = "truth",
    name: str | None = None,
    grid: ExportGrid | None = None,
    force: bool = False,
) -> ExportedAircraft:
    """Export a six-DOF scenario's aircraft with ``damage`` (default the scenario's; none if
    it has none or its onset is "never") under the JSBSim root ``out_dir``
    (``out_dir/aircraft/<name>/<name>.xml``, the engine files beside): the tables of the
    airframe model the six-DOF truth flies — on the truth's lattice by default
    (``lattice="filters"``: the filters' coarser one) — and, with ``[sixdof] mass_loss``,
    the removed part's mass taken off as the run takes it off.
    ``name`` defaults to ``<scenario>-damaged`` (``-undamaged`` without a damage)."""
    spec = scn.sixdof
    if spec is None:
        raise InputError("export-jsbsim needs a six-DOF scenario (its [sixdof] table names "
                         "the JSBSim model to build on)", scn.source)  # fmt: skip
    check_root(Path(out_dir), [name] if name else [f"{scn.name}-damaged", f"{scn.name}-undamaged"])
    system, removed = scenario_configuration(scn, scenario_damage(scn, damage), lattice)
    removed = np.zeros(0, dtype=int) if removed is None else removed
    aero = AirframeAero(system, scn.profile, method="full", held=spec.held)
    # the lost part's mass and centroid exactly as the six-DOF run computes them
    host = spec.model.open()
    ac = SixDofAircraft(host, aero)
    if removed.size:
        ac.set_damage(removed, onset=0.0, areal_mass=spec.areal_mass)
    label = name or f"{scn.name}-{'damaged' if removed.size else 'undamaged'}"
    builtin = spec.controls is None  # the built-in FCS: its file and <clipto> travel as is
    return export_jsbsim(aero, ac.keep_damaged, Path(out_dir), name=label,
                         base_aircraft=spec.aircraft, lost_mass_kg=ac.lost_mass,
                         lost_centroid_m=ac.lost_centroid, grid=grid, force=force,
                         base_xml=None if builtin else host.path, controls=spec.controls,
                         travel=None if builtin else host.control_travel(),
                         engine_dir=None if builtin else host.engine_dir,
                         host_properties=host.host_properties)  # fmt: skip


def check_root(out: Path, names: list[str]) -> None:
    """InputError, before the tables are computed, unless the JSBSim root ``out`` can take
    an export of one of ``names``: ``out``, ``out/aircraft``, ``out/aircraft/<name>`` and
    ``out/engine`` not files (the export writes folders there), ``out/aircraft`` and
    ``out/engine`` if they exist folders it can write in (and ``out`` if it makes one of
    them), and a missing ``out`` one that can be made (its nearest existing parent a folder
    that can be written)."""
    for folder in (out, out / "aircraft", out / "engine", *(out / "aircraft" / n for n in names)):
        if folder.exists() and not folder.is_dir():
            raise InputError(f"--out {out}: {folder} is a file, where the export writes a "
                             "folder")  # fmt: skip
    subfolders = (out / "aircraft", out / "engine")  # what it writes in (out: to make them)
    for folder in (out, *subfolders) if out.is_dir() else ():
        if folder.is_dir() and (folder != out or not all(f.is_dir() for f in subfolders)):
            check_folder_writable(folder, f"--out {out}" + ("" if folder == out else
                                                            f": {folder}"))  # fmt: skip
    if not out.exists():
        first = out  # the first folder that would be made: its parent must take it
        while not first.parent.exists() and first.parent != first:
            first = first.parent
        check_writable(first, "--out")
