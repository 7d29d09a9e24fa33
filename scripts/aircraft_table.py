"""The README's table of JSBSim model and deck pairs (docs/aircraft.md): for each scenario a
40 s run (the tip lost at 10 s) and its envelope — the trim (α, throttle, elevator), the
largest |φ − φ_cmd| from the onset + 5 s, F3's time to within ±1 panel for good and its
final θ, the undamaged and damaged minimum speeds, the run's real-time factor and the inner
loop's bandwidths — one JSON line per scenario, the runs one after the other.

    python scripts/aircraft_table.py [--duration 40] [SCENARIO ...]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import testbed as tb

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = ["sixdof-tip", "jsb737-tip", "b737-tip", "c172-tip",
           str(ROOT / "tests" / "data" / "pa28-tip.toml")]  # fmt: skip


def row(source: str, duration: float) -> dict:
    """One scenario's figures (module docstring)."""
    s = tb.simulate(source, duration=duration, plots=False).summary
    trim, f3 = s["trim"], s["filters"]["F3"]
    env = tb.flight_envelope(source)
    return {
        "scenario": s["scenario"],
        "status": s["status"],
        "trim_alpha_deg": trim["alpha_deg"],
        "trim_throttle": trim["throttle"],
        "trim_elevator_deg": trim["deflections_deg"]["elevator"],
        "max_phi_error_deg": s["tracking"]["max_abs_phi_error_deg_from_onset_plus_5s"],
        "f3_t_converge_s": f3["t_converge_s"],
        "f3_theta": [f3["theta_final"], f3["theta_true"]],
        "v_min_mps": [env.undamaged.points.v_min, env.damaged.points.v_min],
        "real_time_factor": s["real_time_factor"],
        "bandwidths_radps": [s["inner_loop"][f"omega_{k}_radps"] for k in ("alpha", "phi", "beta")],
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("scenarios", nargs="*", default=DEFAULT)
    p.add_argument("--duration", type=float, default=40.0)
    args = p.parse_args()
    for source in args.scenarios:
        print(json.dumps(row(source, args.duration)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
