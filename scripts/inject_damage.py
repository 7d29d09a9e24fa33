"""Damage-injection run on the six-DOF testbed: tip loss or hole, size and time from the
command line (the rest from the built-in ``sixdof-tip`` scenario: 250 kt, 3000 m, inner loop,
information-enhancing commands, F1-heavy, F1-light, F2 and F3 estimators, the truth on a
2 × 2 finer lattice than the filters').

    python scripts/inject_damage.py --tip 3 --onset 10 [--side right] [--ramp 0.5]
           [--mass-loss [KG_PER_M2]]
    python scripts/inject_damage.py --tip-fraction 0.2 --onset 5
    python scripts/inject_damage.py --hole 12.5:3:1.5 --onset 10 [--shape diamond]
           [--duration 60] [--seed 1] [--out runs/inject] [--compare]
           [--turbulence none|light|moderate|severe]

``--compare`` also flies the point-mass counterpart and writes the comparison.
``--turbulence`` flies JSBSim's MIL-F-8785C turbulence at that level, seeded from ``--seed``
(docs/jsbsim.md, "Turbulence"); F3 is told the level.
``--mass-loss`` removes the lost part's mass too (default areal mass: Raymer's 10 lb/ft²);
only the six-DOF truth models it (``--compare``'s point mass keeps its mass).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from testbed.cli import bounded, count, duration_option, finite, nonempty_path
from testbed.common.errors import DamageError, InputError
from testbed.common.jsonio import dumps
from testbed.common.limits import MAX_SEED
from testbed.damage.descriptions import Hole, TipLoss
from testbed.experiment.compare import compare
from testbed.experiment.scenario import load_scenario
from testbed.experiment.simulate import RunInterrupted, simulate
from testbed.flight.airframe import WING_AREAL_MASS
from testbed.flight.turbulence import TURBULENCE_LEVELS
from testbed.vlm.lattice import build_lattice
from testbed.vlm.readers import load_geometry


def hole_option(text: str) -> tuple[float, float, float]:
    """STRIP:CHORD:SIZE, three finite numbers."""
    parts = text.split(":")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"{text!r}: expected STRIP:CHORD:SIZE, e.g. 12.5:3:1.5")
    return tuple(finite(v) for v in parts)


def build(args: argparse.Namespace):
    try:
        scn = load_scenario(args.scenario)
    except InputError as exc:
        if exc.source is not None:
            raise
        raise InputError(f"--scenario {args.scenario}: {exc.reason}") from None
    if scn.sixdof is None:
        raise InputError(f"--scenario {args.scenario}: not a six-DOF scenario (no [sixdof] "
                         "table)", scn.source)  # fmt: skip
    whole = args.allow_whole_surface
    if args.tip is not None:
        dmg = TipLoss("Wing", args.side, strips=args.tip, allow_whole=whole)
        option = f"--tip {args.tip}"
    elif args.tip_fraction is not None:
        dmg = TipLoss("Wing", args.side, span_fraction=args.tip_fraction, allow_whole=whole)
        option = f"--tip-fraction {args.tip_fraction:g}"
    else:
        dmg = Hole("Wing", args.side, *args.hole, args.shape, allow_whole=whole)
        option = "--hole " + ":".join(f"{v:g}" for v in args.hole)
    try:  # the damage comes from the command line: check it there, on the lattice it hits
        dmg.resolve(build_lattice(load_geometry(scn.geometry, scn.missing_airfoils)))
    except DamageError as exc:
        raise InputError(f"{option}: {exc.reason}") from None
    six = replace(scn.sixdof, ramp=args.ramp)
    if args.turbulence is not None:
        six = replace(six, turbulence=args.turbulence)
    if args.mass_loss is not None:
        six = replace(six, areal_mass=args.mass_loss)
    # the scenario's filters keep their tuning; their neighbourhood is --rings
    filters = tuple(replace(f, rings=args.rings) for f in scn.filters)
    return replace(scn, damage=dmg, damage_onset=args.onset, sixdof=six, filters=filters,
                   duration=args.duration).with_seed(args.seed)  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--tip", type=count(10_000, "strips"), help="outermost strips lost")
    g.add_argument("--tip-fraction", type=bounded(1e-6, 1.0, "a span fraction"),
                   help="outer span fraction lost")  # fmt: skip
    g.add_argument("--hole", type=hole_option,
                   help="STRIP:CHORD:SIZE (strip from the root, chordwise from LE)")  # fmt: skip
    ap.add_argument("--shape", default="diamond", choices=("diamond", "rectangle"))
    ap.add_argument("--allow-whole-surface", action="store_true",
                    help="accept a damage that removes a whole wing side")  # fmt: skip
    ap.add_argument("--side", default="right", choices=("left", "right"))
    ap.add_argument("--onset", type=bounded(0.0, 1e7, "seconds"), default=10.0,
                    help="damage time, s")  # fmt: skip
    ap.add_argument("--ramp", type=bounded(0.0, 1e4, "seconds"), default=0.0,
                    help="damage ramp, s (0: at once)")  # fmt: skip
    ap.add_argument("--mass-loss", type=bounded(1e-3, 1e4, "kg per m² of removed planform"),
                    nargs="?", const=WING_AREAL_MASS, metavar="KG_PER_M2",
                    help="the lost part's mass leaves too")  # fmt: skip
    ap.add_argument("--turbulence", choices=tuple(TURBULENCE_LEVELS),
                    help="JSBSim turbulence level (default: the scenario's)")  # fmt: skip
    ap.add_argument("--rings", type=count(100, "neighbourhood rings", lo=1), default=2,
                    help="DVLM / F1 neighbourhood rings")  # fmt: skip
    ap.add_argument("--duration", type=duration_option, default=60.0)
    ap.add_argument("--seed", type=count(MAX_SEED, "a noise seed"), default=1)
    ap.add_argument("--scenario", default="sixdof-tip", help="six-DOF base scenario")
    ap.add_argument("--out", type=nonempty_path, default="runs/inject")
    ap.add_argument("--force", action="store_true", help="use a folder holding other files")
    ap.add_argument("--compare", action="store_true", help="also fly the point-mass truth")
    args = ap.parse_args()
    try:
        scn = build(args)
        out = Path(args.out)
        if args.compare:
            summary = compare(scn, out, force=args.force).summary
        else:
            summary = simulate(scn, out_dir=out, progress=None, force=args.force).summary
    except InputError as exc:
        print(f"inject_damage: error: {exc}", file=sys.stderr)
        return 2
    except RunInterrupted as exc:
        print(f"inject_damage: interrupted ({exc.signal}); logs so far in {args.out}",
              file=sys.stderr)  # fmt: skip
        return {"SIGTERM": 143}.get(exc.signal, 130)
    print(dumps(summary, indent=1)[:4000])
    return 0 if summary.get("status", "completed") == "completed" else 1


if __name__ == "__main__":
    sys.exit(main())
