"""The filters' lattice against the six-DOF truth's finer one for one damage: the truth's
load change (body axes, N and N·m about the reference point) at a grid of α and elevator
deflections, and the filters' damage size θ (panels, along F3's growth ordering) whose
load change equals it in Z, l and m (docs/identification.md, "Where it fails").

    python scripts/damage_resolution.py \
        '{"kind": "tip", "surface": "Htail", "side": "right", "strips": 2}'

The damage is a ``[damage]`` table as JSON, applied to the built-in ``sixdof-tip``
scenario (its lattice and truth refinement); rates zero, 128.6 m/s at 3000 m.
"""

from __future__ import annotations

import json
import sys

import numpy as np

from testbed.experiment.scenario import load_scenario
from testbed.experiment.truth import _truth_lattice, lattice_and_damage
from testbed.flight.airframe import AirframeAero, AirState, DamageSizeAirframe

SPEED, DENSITY = 128.6, 0.909  # m/s, kg/m³: 250 kt at 3000 m


def main(table: dict) -> None:
    scn = load_scenario("sixdof-tip", {"damage": {"onset_s": 10.0, **table}})
    system, damage, _ = lattice_and_damage(scn)
    fine, removed = _truth_lattice(scn, system, damage, None)
    filters, truth = AirframeAero(system), AirframeAero(fine)
    sized = DamageSizeAirframe(filters, damage)
    damaged = truth.system.keep_mask(removed)
    whole = np.ones(fine.n, dtype=bool)
    thetas = np.linspace(0.0, sized.theta_max, 321)
    print(f"damage {table}: {damage.size} panels on the filters' lattice, "
          f"{removed.size} on the truth's")  # fmt: skip
    for alpha in (1.0, 3.0, 5.0):
        for elevator in (-4.0, 0.0, 4.0):
            d = dict.fromkeys(filters.lattice_controls, 0.0)
            d["elevator"] = np.radians(elevator)
            air = AirState(SPEED, DENSITY, np.radians(alpha), 0.0, (0.0, 0.0, 0.0), d)
            a, b = truth.loads(damaged, air), truth.loads(whole, air)
            change = np.concatenate([a.force - b.force, a.moment - b.moment])
            base = sized.loads(0.0, air, False)[0]
            model = np.array([sized.loads(t, air, False)[0] - base for t in thetas])
            cells = []
            for k, name in ((2, "Z"), (3, "l"), (4, "m")):
                j = int(np.argmin(np.abs(model[:, k] - change[k])))
                cells.append(f"{name} {change[k]:9.0f} θ {thetas[j]:5.2f}")
            print(f"α {alpha:3.0f}° δe {elevator:3.0f}°: " + " | ".join(cells))


if __name__ == "__main__":
    main(json.loads(sys.argv[1]))
