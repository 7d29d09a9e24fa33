"""The README's envelope figures: the transport's envelope at 3000 m undamaged, with the
paper's tip loss and with its hole (``scripts/figures/envelope.png``), and the live
envelope of a 40 s ``sixdof-tip`` run (``scripts/figures/live-envelope.png``).

    python scripts/envelope_figures.py [--out scripts/figures] [--duration 40]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from testbed.experiment.performance import plot_envelopes, scenario_envelope
from testbed.experiment.plots import live_envelope_figure, save_figure
from testbed.experiment.scenario import load_scenario
from testbed.experiment.simulate import simulate


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "figures")
    p.add_argument("--duration", type=float, default=40.0)
    args = p.parse_args(argv)
    tip = scenario_envelope(load_scenario("sixdof-tip"))
    hole = scenario_envelope(load_scenario("sixdof-hole"))
    cases = {"undamaged": tip.undamaged, f"paper tip ({tip.damage_label})": tip.damaged,
             f"paper hole ({hole.damage_label})": hole.damaged}  # fmt: skip
    print(plot_envelopes(cases, "transport, 3000 m", args.out / "envelope.png"))
    for label, env in cases.items():
        s = env.points.as_dict()
        print(f"{label}: v_min {s['v_min_mps']:.1f} m/s ({s['v_min_limit']}), bank left "
              f"{s['bank_max_left_deg']:.1f}, right {s['bank_max_right_deg']:.1f} deg, climb "
              f"{s['climb_angle_deg']:.2f} deg at {s['speed_mps']:.1f} m/s")  # fmt: skip
    run = simulate("sixdof-tip", duration=args.duration)
    fig = live_envelope_figure(run.envelopes, f"sixdof-tip, {args.duration:g} s, seed 1")
    print(save_figure(fig, args.out / "live-envelope.png"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
