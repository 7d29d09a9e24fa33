"""Impaired-aircraft testbed: vortex-lattice aerodynamics, the differential VLM, EKF damage
estimation, and a JSBSim six-DOF host (docs/architecture.md).

The public API (docs/api.md)::

    import testbed as tb
    wing = tb.load_geometry("paper-wing")
    loads = tb.aero(wing, alpha_deg=6, damage=tb.TipLoss("Wing", "right", strips=3),
                    method="exact")
    result = tb.simulate(tb.load_scenario("flyable-tip"), duration=20, seed=3)
    result.summary["filters"]["F2"]["theta_final"], result.estimates["F2"].theta_panels

Layers, each importing only those below it (an import-linter contract): ``common`` →
``vlm`` → ``damage`` → ``flight`` → ``estimation`` → ``experiment`` → ``api``/``cli``.
Names are imported on first use, so ``import testbed`` is cheap and selects no matplotlib
backend. SI units and radians inside; degrees in files and options meant for people.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

# public name → the module that defines it
_EXPORTS = {
    "load_geometry": "testbed.vlm.readers",
    "Geometry": "testbed.vlm.geometry",
    "VLMSystem": "testbed.vlm.system",
    "FlightCondition": "testbed.vlm.system",
    "build_lattice": "testbed.vlm.lattice",
    "aero": "testbed.api",
    "flight_envelope": "testbed.api",
    "EnvelopeConfig": "testbed.flight.envelope",
    "StallModel": "testbed.flight.trim_model",
    "TipLoss": "testbed.damage.descriptions",
    "Hole": "testbed.damage.descriptions",
    "PanelSet": "testbed.damage.descriptions",
    "FilterSpec": "testbed.estimation.factory",
    "FilterSettings": "testbed.estimation.filters",
    "SixDofFilterSettings": "testbed.estimation.sixdof_filter",
    "SixDofSensorConfig": "testbed.estimation.sixdof_sensors",
    "ChannelErrors": "testbed.estimation.sixdof_sensors",
    "TurbulenceSpec": "testbed.flight.turbulence",
    "DamageRegion": "testbed.damage.descriptions",
    "transfer": "testbed.damage.descriptions",
    "refine_geometry": "testbed.vlm.geometry",
    "Scenario": "testbed.experiment.scenario",
    "load_scenario": "testbed.experiment.scenario",
    "builtin_scenarios": "testbed.experiment.scenario",
    "simulate": "testbed.experiment.simulate",
    "RunInterrupted": "testbed.experiment.simulate",
    "RunResult": "testbed.experiment.result",
    "compare": "testbed.experiment.compare",
    "InputError": "testbed.common.errors",
}
__all__ = [
    "ChannelErrors",
    "DamageRegion",
    "EnvelopeConfig",
    "FilterSettings",
    "FilterSpec",
    "FlightCondition",
    "Geometry",
    "Hole",
    "InputError",
    "PanelSet",
    "RunInterrupted",
    "RunResult",
    "Scenario",
    "SixDofFilterSettings",
    "SixDofSensorConfig",
    "StallModel",
    "TipLoss",
    "TurbulenceSpec",
    "VLMSystem",
    "aero",
    "build_lattice",
    "builtin_scenarios",
    "compare",
    "flight_envelope",
    "load_geometry",
    "load_scenario",
    "refine_geometry",
    "simulate",
    "transfer",
]

if TYPE_CHECKING:
    from testbed.api import aero, flight_envelope
    from testbed.common.errors import InputError
    from testbed.damage.descriptions import DamageRegion, Hole, PanelSet, TipLoss, transfer
    from testbed.estimation.factory import FilterSpec
    from testbed.estimation.filters import FilterSettings
    from testbed.estimation.sixdof_filter import SixDofFilterSettings
    from testbed.estimation.sixdof_sensors import ChannelErrors, SixDofSensorConfig
    from testbed.experiment.compare import compare
    from testbed.experiment.result import RunResult
    from testbed.experiment.scenario import Scenario, builtin_scenarios, load_scenario
    from testbed.experiment.simulate import RunInterrupted, simulate
    from testbed.flight.envelope import EnvelopeConfig
    from testbed.flight.trim_model import StallModel
    from testbed.flight.turbulence import TurbulenceSpec
    from testbed.vlm.geometry import Geometry, refine_geometry
    from testbed.vlm.lattice import build_lattice
    from testbed.vlm.readers import load_geometry
    from testbed.vlm.system import FlightCondition, VLMSystem


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'testbed' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
