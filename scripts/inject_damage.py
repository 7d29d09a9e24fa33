"""Damage-injection run on the six-DOF testbed: tip loss or hole, size and time from the
command line (the rest from the built-in ``sixdof-tip`` scenario: 250 kt, 3000 m, inner loop,
information-enhancing commands, F1-heavy, F1-light and F2 estimators).

    python scripts/inject_damage.py --tip 3 --onset 10 [--side right] [--ramp 0.5]
           [--mass-loss [KG_PER_M2]]
    python scripts/inject_damage.py --tip-fraction 0.2 --onset 5
    python scripts/inject_damage.py --hole 12.5:3:1.5 --onset 10 [--shape diamond]
           [--duration 60] [--seed 1] [--out runs/inject] [--compare]

``--compare`` also flies the point-mass counterpart and writes the comparison.
``--mass-loss`` removes the lost part's mass too (default areal mass: Raymer's 10 lb/ft²);
only the six-DOF truth models it (``--compare``'s point mass keeps its mass).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from testbed.common.jsonio import dumps
from testbed.damage.descriptions import Hole, TipLoss
from testbed.experiment.compare import compare
from testbed.experiment.scenario import load_scenario
from testbed.experiment.simulate import simulate
from testbed.flight.airframe import WING_AREAL_MASS


def build(args: argparse.Namespace):
    scn = load_scenario(args.scenario)
    if args.tip is not None:
        dmg = TipLoss("Wing", args.side, strips=args.tip)
    elif args.tip_fraction is not None:
        dmg = TipLoss("Wing", args.side, span_fraction=args.tip_fraction)
    else:
        strip, chord, size = (float(v) for v in args.hole.split(":"))
        dmg = Hole("Wing", args.side, strip, chord, size, args.shape)
    six = replace(scn.sixdof, ramp=args.ramp)
    if args.mass_loss is not None:
        if not args.mass_loss > 0:
            raise SystemExit(f"--mass-loss {args.mass_loss}: expected a positive kg/m²")
        six = replace(six, areal_mass=args.mass_loss)
    # the scenario's filters keep their tuning; their neighbourhood is --rings
    filters = tuple(replace(f, rings=args.rings) for f in scn.filters)
    return replace(scn, damage=dmg, damage_onset=args.onset, sixdof=six, filters=filters,
                   duration=args.duration).with_seed(args.seed)  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--tip", type=int, help="outermost strips lost")
    g.add_argument("--tip-fraction", type=float, help="outer span fraction lost")
    g.add_argument("--hole", help="STRIP:CHORD:SIZE (strip from the root, chordwise from LE)")
    ap.add_argument("--shape", default="diamond", choices=("diamond", "rectangle"))
    ap.add_argument("--side", default="right", choices=("left", "right"))
    ap.add_argument("--onset", type=float, default=10.0, help="damage time, s")
    ap.add_argument("--ramp", type=float, default=0.0, help="damage ramp, s (0: at once)")
    ap.add_argument("--mass-loss", type=float, nargs="?", const=WING_AREAL_MASS,
                    metavar="KG_PER_M2", help="the lost part's mass leaves too")  # fmt: skip
    ap.add_argument("--rings", type=int, default=2, help="DVLM / F1 neighbourhood rings")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--scenario", default="sixdof-tip", help="six-DOF base scenario")
    ap.add_argument("--out", default="runs/inject")
    ap.add_argument("--compare", action="store_true", help="also fly the point-mass truth")
    args = ap.parse_args()
    scn = build(args)
    out = Path(args.out)
    if args.compare:
        summary = compare(scn, out).summary
    else:
        summary = simulate(scn, out_dir=out, progress=None).summary
    print(dumps(summary, indent=1)[:4000])


if __name__ == "__main__":
    main()
