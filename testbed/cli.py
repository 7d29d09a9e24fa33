"""Command-line interface (docs/cli.md): ``testbed aero``, ``panels``, ``run``,
``compare``.

Angles are degrees on the command line; everything inside is SI and radians. Each command
imports what it needs when it runs, so the parser itself starts fast.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import warnings
from collections.abc import Sequence

from testbed.common.errors import InputError, InputWarning
from testbed.common.jsonio import dumps
from testbed.common.limits import MAX_SEED
from testbed.common.resources import scenario_dir
from testbed.common.textfile import check_writable
from testbed.damage.descriptions import PanelSet, parse_hole_option, parse_tip_option
from testbed.damage.methods import METHODS
from testbed.damage.panelset import parse_panel_list


def finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return v


def _angle(text: str) -> float:
    v = finite(text)
    if not -90.0 <= v <= 90.0:
        raise argparse.ArgumentTypeError(f"{text} deg is outside -90..90 deg")
    return v


def _name_and_value(text: str, expected: str, what: str) -> tuple[str, str]:
    """``NAME=VALUE`` split, the name not empty (``expected``: the form, ``what``: what
    the name names, for the errors)."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"{text!r}: expected {expected}")
    name, value = text.split("=", 1)
    if not name:
        raise argparse.ArgumentTypeError(f"{text!r}: empty {what} name")
    return name, value


def _control(text: str) -> tuple[str, float]:
    name, value = _name_and_value(text, "NAME=DEG, e.g. aileron=5", "control")
    return name, _angle(value)


def _cl_max(text: str) -> tuple[str, float]:
    """``--cl-max SURFACE=CL``: a surface's name and its section c_l,max (the stall
    model checks the value's range against its surfaces)."""
    name, value = _name_and_value(text, "SURFACE=CL, e.g. Wing=1.5", "surface")
    return name, finite(value)


class _EachNameOnce(argparse.Action):
    """A repeatable ``NAME=VALUE`` option (a list of (name, value)) that refuses a name
    given twice: a dict of them would keep the last, silently."""

    def __call__(self, parser, namespace, values, option_string=None):  # noqa: ANN001
        items = list(getattr(namespace, self.dest) or [])
        earlier = dict(items)
        if values[0] in earlier:
            raise argparse.ArgumentError(self, f"{values[0]!r} given twice ({earlier[values[0]]:g} "
                                               f"and {values[1]:g})")  # fmt: skip
        setattr(namespace, self.dest, [*items, values])


def bounded(lo: float, hi: float, what: str):
    """An option type: a finite number in lo..hi (``what`` explains the range)."""

    def parse(text: str) -> float:
        v = finite(text)
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{text} is outside {lo:g}..{hi:g} ({what})")
        return v

    return parse


def count(hi: int, what: str, lo: int = 0):
    """An option type: a whole number in lo..hi."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{text} is outside {lo}..{hi} ({what})")
        return v

    return parse


def nonempty_path(text: str) -> str:
    if not text.strip():
        raise argparse.ArgumentTypeError("empty path")
    return text


def model_name(text: str) -> str:
    """A JSBSim model's name (an empty one would be no model: the default, silently)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("empty name: expected a JSBSim model's, e.g. c172p")
    return text


# |p b/2V| = 1: the wing tip moves at the flight speed from the rotation alone, far beyond
# the small-disturbance range of a vortex lattice (AVL's own cases stay below ~0.3)
_RATE = bounded(-1.0, 1.0, "non-dimensional rate; 1 means a tip speed of V from the rotation")
_SEED = count(MAX_SEED, "a noise seed")
_RINGS = count(100, "neighbourhood rings")
_SWEEPS = count(1000, "smoothing sweeps: each is a pass over the whole lattice")
_WORKERS = count(256, "worker processes", lo=1)


def duration_option(text: str) -> float:
    """An option type: a run length, s, positive and within the duration limit
    (docs/limits.md; a malformed limit variable is reported by the run itself)."""
    from testbed.common.limits import ENV, Limits

    try:
        limit = Limits.from_env().max_duration_s
    except InputError:
        limit = Limits().max_duration_s
    return bounded(1e-3, limit, f"seconds of flight; set {ENV['max_duration_s']} to raise the "
                   "limit")(text)  # fmt: skip


def _geometry_arguments(p: argparse.ArgumentParser) -> None:
    """The geometry argument and --mirror-symmetry, shared by aero, panels and write-avl."""
    p.add_argument(
        "geometry", type=nonempty_path, help="geometry file (.toml or .avl) or built-in name"
    )
    p.add_argument(
        "--mirror-symmetry",
        action="store_true",
        help="an iYsym = 1 deck as the whole aircraft (mirrored, not AVL's image plane)",
    )


def _damage_arguments(p: argparse.ArgumentParser) -> None:
    """The damage options (one of them) shared by aero and write-avl."""
    dmg = p.add_mutually_exclusive_group()
    dmg.add_argument("--remove-panels", metavar="LIST", help="damage: panel ids, e.g. 153,157-159")
    dmg.add_argument(
        "--tip-loss",
        metavar="SURF:SIDE:N",
        help="damage: N outermost strips (or F%% of the span), e.g. Wing:right:3",
    )
    dmg.add_argument(
        "--hole",
        metavar="SURF:SIDE:STRIP:CHORD:SIZE[:SHAPE[:ASPECT]]",
        help="damage: a hole, e.g. the paper's Wing:right:12.5:3:1.5 (diamond)",
    )
    p.add_argument("--allow-whole-surface", action="store_true",
                   help="accept a damage that removes a whole surface side")  # fmt: skip


def _damage(args: argparse.Namespace, lattice):  # noqa: ANN202 (a Damage or None, lazily)
    """The damage the options describe, or None."""
    from dataclasses import replace

    damage = None
    if args.remove_panels is not None:
        ids = parse_panel_list(args.remove_panels, lattice.n_panels, "--remove-panels")
        damage = PanelSet(tuple(int(i) for i in ids))
    elif args.tip_loss is not None:
        damage = parse_tip_option(args.tip_loss)
    elif args.hole is not None:
        damage = parse_hole_option(args.hole)
    if damage is not None and args.allow_whole_surface:
        damage = replace(damage, allow_whole=True)
    return damage


def _aero_arguments(a: argparse.ArgumentParser) -> None:
    """``testbed aero``'s arguments: the geometry, the flight condition (α, β in deg; the
    non-dimensional rates and their axes; control and AVL DESIGN values in deg), the
    damage and the damaged-solution method, and the output's form."""
    _geometry_arguments(a)
    a.add_argument("--alpha", type=_angle, default=0.0, help="angle of attack, deg")
    a.add_argument("--beta", type=_angle, default=0.0, help="sideslip, deg (+ wind from right)")
    a.add_argument("--pb2v", type=_RATE, default=0.0, help="roll rate p b/2V (-1..1)")
    a.add_argument("--qc2v", type=_RATE, default=0.0, help="pitch rate q c/2V (-1..1)")
    a.add_argument("--rb2v", type=_RATE, default=0.0, help="yaw rate r b/2V (-1..1)")
    a.add_argument(
        "--rate-axes",
        choices=("body", "stability"),
        default="body",
        help="axes of the rates (body: this project's default; stability: AVL's)",
    )
    a.add_argument(
        "--control",
        type=_control,
        action=_EachNameOnce,
        default=[],
        metavar="NAME=DEG",
        help="control variable value, deg (repeatable)",
    )
    a.add_argument("--derivatives", action="store_true",
                   help="also AVL's stability derivatives (ST) at the condition")  # fmt: skip
    a.add_argument(
        "--design",
        type=_control,
        action=_EachNameOnce,
        default=[],
        metavar="NAME=DEG",
        help="AVL DESIGN variable value, deg (repeatable; unset ones are 0)",
    )
    _damage_arguments(a)
    a.add_argument("--method", choices=METHODS, default="full", help="damaged-solution method")
    a.add_argument("--rings", type=_RINGS, default=1, help="DVLM neighbourhood rings k")
    a.add_argument("--sweeps", type=_SWEEPS, default=0, help="DVLM smoothing sweeps")
    a.add_argument("--json", action="store_true", help="print one JSON object")


def _run_arguments(r: argparse.ArgumentParser) -> None:
    """``testbed run``'s arguments: the scenario (the built-in names listed in its help),
    the output folder, the seed and duration overrides, and what it shows."""
    builtins = ", ".join(sorted(f.stem for f in scenario_dir().glob("*.toml")))
    r.add_argument("scenario", help=f"built-in name ({builtins}) or a scenario .toml file")
    r.add_argument(
        "--out", type=nonempty_path, metavar="DIR", help="output directory (default runs/NAME)"
    )
    r.add_argument("--force", action="store_true",
                   help="use an output directory that holds files no run wrote")  # fmt: skip
    r.add_argument("--seed", type=_SEED, help="noise seed (overrides the scenario's)")
    r.add_argument(
        "--duration", type=duration_option, help="run length, s (overrides the scenario)"
    )
    r.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    r.add_argument("--quiet", action="store_true", help="no progress bar or table")


def _compare_arguments(c: argparse.ArgumentParser) -> None:
    """``testbed compare``'s arguments: the six-DOF scenario, the output folder, the seed
    and the duration."""
    c.add_argument("scenario", help="six-DOF scenario: built-in name (sixdof-tip) or .toml")
    c.add_argument("--out", type=nonempty_path, metavar="DIR",
                   help="output directory (default runs/compare-NAME)")  # fmt: skip
    c.add_argument("--force", action="store_true",
                   help="use an output directory that holds files no run wrote")  # fmt: skip
    c.add_argument("--seed", type=_SEED, help="noise seed")
    c.add_argument("--duration", type=duration_option, help="run length, s")
    c.add_argument("--quiet", action="store_true")


def _campaign_arguments(k: argparse.ArgumentParser) -> None:
    """``testbed campaign``'s arguments: the campaign file, the results folder and the
    cluster (worker count or an existing scheduler)."""
    k.add_argument("campaign", type=nonempty_path, help="campaign .toml file")
    k.add_argument("--out", type=nonempty_path, metavar="DIR",
                   help="results folder (default campaigns/NAME); a re-run resumes it")  # fmt: skip
    k.add_argument("--workers", type=_WORKERS, help="LocalCluster processes (default: cores)")
    k.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing Dask scheduler, e.g. tcp://host:8786")  # fmt: skip
    k.add_argument("--keep-logs", action="store_true", help="keep each run's logs")
    k.add_argument("--force", action="store_true",
                   help="use a results folder that holds files no campaign wrote")  # fmt: skip
    k.add_argument("--quiet", action="store_true", help="no progress bar")


def _benchmark_arguments(b: argparse.ArgumentParser) -> None:
    """``testbed benchmark``'s arguments: the estimators scored, the suite's version and
    a subset of its cases, the worker count and the results folder."""
    b.add_argument("--estimator", nargs="+", metavar="NAME", default=None,
                   help="[LABEL=]NAME: a built-in (F1-heavy F1-light F2 F3 F4, the default), "
                   "an entry point of testbed.estimators or python:package.module:Class "
                   "(found from the current folder first)")  # fmt: skip
    b.add_argument("--suite", default="v1", help="the suite's version (default v1)")
    b.add_argument("--only", metavar="CASE,...",
                   help="a subset: case names (all their turbulence levels) or "
                   "CASE@LEVEL")  # fmt: skip
    b.add_argument("--list", action="store_true", help="print the suite's runs and exit")
    b.add_argument("--workers", type=_WORKERS, help="LocalCluster processes (default: cores)")
    b.add_argument("--out", type=nonempty_path, metavar="DIR",
                   help="results folder (default benchmarks/SUITE); a re-run resumes "
                   "it")  # fmt: skip
    b.add_argument("--quiet", action="store_true", help="no progress bar")


def _campaign_report_arguments(kr: argparse.ArgumentParser) -> None:
    """``testbed campaign-report``'s argument: the campaign's results folder."""
    kr.add_argument("folder", type=nonempty_path, help="the campaign's results folder")


def _envelope_arguments(e: argparse.ArgumentParser) -> None:
    """``testbed envelope``'s arguments: the scenario or geometry, the damage, the flight
    condition (altitude m, speed m/s), the JSBSim model, the stall criterion's section
    c_l,max, the lattice, and the plot and output's form."""
    e.add_argument("source", type=nonempty_path,
                   help="a six-DOF scenario (built-in name or .toml) or a geometry")  # fmt: skip
    e.add_argument("--mirror-symmetry", action="store_true",
                   help="a half-model deck (iYsym = 1) as the whole aircraft")  # fmt: skip
    _damage_arguments(e)
    e.add_argument("--altitude", type=bounded(100.0, 15000.0, "m"), metavar="M",
                   help="altitude, m (default: the scenario's, else 3000)")  # fmt: skip
    e.add_argument("--speed", type=bounded(30.0, 300.0, "m/s"), metavar="MPS",
                   help="speed of the bank and climb figures, m/s TAS (default: the "
                   "scenario's)")  # fmt: skip
    e.add_argument("--aircraft", type=model_name,
                   help="JSBSim model for thrust and mass with a geometry "
                   "(default transport; a scenario flies its own)")  # fmt: skip
    e.add_argument("--cl-max", type=_cl_max, action=_EachNameOnce, default=[],
                   metavar="SURFACE=CL",
                   help="section c_l,max of a surface for the stall criterion (repeatable; "
                   "defaults Wing 1.5, Htail 1.2, Fin 1.2)")  # fmt: skip
    e.add_argument("--lattice", choices=("filters", "truth"), default="filters",
                   help="a scenario's lattice: the filters' or the truth's finer one")  # fmt: skip
    plot = e.add_mutually_exclusive_group()
    plot.add_argument(
        "--plot",
        type=nonempty_path,
        metavar="PNG",
        help="the plot's file, .png/.pdf/.svg (default envelope-NAME.png; with --json only "
        "where given)",
    )
    plot.add_argument("--no-plot", action="store_true", help="no plot")
    e.add_argument("--json", action="store_true",
                   help="print one JSON object (headline figures and trim maps)")  # fmt: skip


def _export_jsbsim_arguments(x: argparse.ArgumentParser) -> None:
    """``testbed export-jsbsim``'s arguments: the six-DOF scenario, the damage, the JSBSim
    root written, the aircraft's name and the lattice tabulated."""
    x.add_argument("scenario", help="six-DOF scenario: built-in name (sixdof-tip) or .toml")
    _damage_arguments(x)
    x.add_argument(
        "--out",
        type=nonempty_path,
        required=True,
        metavar="DIR",
        help="the JSBSim root to write (DIR/aircraft/NAME/NAME.xml, DIR/engine/)",
    )
    x.add_argument("--name", help="the aircraft's name (default SCENARIO-damaged)")
    x.add_argument("--lattice", choices=("truth", "filters"), default="truth",
                   help="the truth's lattice (default) or the filters' coarser one")  # fmt: skip
    x.add_argument("--force", action="store_true", help="replace an existing aircraft folder")


def _panels_arguments(q: argparse.ArgumentParser) -> None:
    """``testbed panels``'s arguments: the geometry, the damage, the plot (with a JSBSim
    model's reference points marked) and the output's form."""
    _geometry_arguments(q)
    _damage_arguments(q)
    q.add_argument("--plot", type=nonempty_path, metavar="PNG",
                   help="also draw the lattice (3-D and plan; controls shaded, removed panels "
                   "red) into this .png/.pdf/.svg file")  # fmt: skip
    q.add_argument("--aircraft", type=model_name, metavar="NAME",
                   help="with --plot: mark this JSBSim model's AERORP, CG, thrusters and "
                   "gear (built-in, jsbsim package, or under --jsbsim-root)")  # fmt: skip
    q.add_argument("--jsbsim-root", type=nonempty_path, metavar="DIR",
                   help="a JSBSim root (aircraft/NAME/NAME.xml) searched first for "
                   "--aircraft")  # fmt: skip
    q.add_argument("--json", action="store_true", help="print a JSON list")


def _write_avl_arguments(w: argparse.ArgumentParser) -> None:
    """``testbed write-avl``'s arguments: the geometry, the deck written and the damage."""
    _geometry_arguments(w)
    w.add_argument("--out", type=nonempty_path, required=True, help="the .avl file to write")
    _damage_arguments(w)
    w.add_argument("--force", action="store_true", help="overwrite an existing file")


# each subcommand, in the order of the help: its one-line help and the function adding
# its arguments
_SUBCOMMANDS = {
    "aero": ("one steady VLM solution (like AVL's OPER x)", _aero_arguments),
    "run": ("run a scenario (point-mass truth, sensors, estimators)", _run_arguments),
    "compare": ("fly a six-DOF scenario with both truths and compare", _compare_arguments),
    "campaign": (
        "many seeded runs on Dask, resumable (docs/campaigns.md)",
        _campaign_arguments,
    ),
    "benchmark": (
        "score estimators on the versioned damage suite (docs/benchmark.md)",
        _benchmark_arguments,
    ),
    "campaign-report": ("a campaign folder's report and plots", _campaign_report_arguments),
    "envelope": (
        "the steady-flight envelope, undamaged and damaged (docs/envelope.md)",
        _envelope_arguments,
    ),
    "export-jsbsim": (
        "a scenario's damaged aircraft as a stock JSBSim aircraft "
        "(coefficient tables; docs/jsbsim-export.md)",
        _export_jsbsim_arguments,
    ),
    "panels": ("list the lattice's panels (docs/conventions.md numbering)", _panels_arguments),
    "write-avl": ("write a geometry (TOML or AVL) as an AVL deck", _write_avl_arguments),
}


def build_parser() -> argparse.ArgumentParser:
    """The ``testbed`` command's parser: a subcommand each (:data:`_SUBCOMMANDS`)."""
    p = argparse.ArgumentParser(
        prog="testbed",
        description="Impaired-aircraft aerodynamics: vortex lattice, differential VLM, "
        "EKF damage estimation and a JSBSim six-DOF testbed.",
    )
    sub = p.add_subparsers(dest="command", required=True)
    for name, (text, add_arguments) in _SUBCOMMANDS.items():
        add_arguments(sub.add_parser(name, help=text))
    return p


def _geometry(args: argparse.Namespace):  # noqa: ANN202 (a Geometry, imported lazily)
    """The command's geometry; an iYsym = 1 image plane mirrored with --mirror-symmetry."""
    from testbed.vlm.geometry import mirror_y_symmetry
    from testbed.vlm.readers import load_geometry

    geom = load_geometry(args.geometry)
    return mirror_y_symmetry(geom) if args.mirror_symmetry else geom


def cmd_aero(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from testbed.api import aero
    from testbed.vlm.lattice import build_lattice
    from testbed.vlm.system import VLMSystem

    geom = _geometry(args)
    if args.design:
        geom = replace(geom, design_values=dict(args.design))
    lattice = build_lattice(geom)
    damage = _damage(args, lattice)
    out = aero(VLMSystem(lattice), alpha_deg=args.alpha, beta_deg=args.beta, pb2v=args.pb2v,
               qc2v=args.qc2v, rb2v=args.rb2v, controls=dict(args.control), damage=damage,
               method=args.method, rings=args.rings, sweeps=args.sweeps,
               rate_axes=args.rate_axes, derivatives=args.derivatives)  # fmt: skip
    out["geometry"] = str(args.geometry)
    removed = out["n_removed"]
    if args.json:
        print(dumps(out))
        return 0
    print(f"{geom.title}  ({args.geometry})")
    print(
        f"  panels {lattice.n_panels}, removed {removed}"
        + (f" [{out['removed']}]" if removed else "")
        + f", method {args.method}"
    )
    print(
        f"  alpha {args.alpha:g} deg, beta {args.beta:g} deg, pb/2V {args.pb2v:g}, "
        f"qc/2V {args.qc2v:g}, rb/2V {args.rb2v:g} ({args.rate_axes} axes)"
    )
    if args.control:
        print("  controls " + ", ".join(f"{n} {v:g} deg" for n, v in args.control))
    if str(args.geometry).lower().endswith(".avl"):  # an AVL deck carries no unit
        print(f"  Sref {out['Sref']:g}, Cref {out['Cref']:g}, Bref {out['Bref']:g} "
              "(the deck's length unit; Sref in its square)")  # fmt: skip
    else:
        print(f"  Sref {out['Sref']:g} m^2, Cref {out['Cref']:g} m, Bref {out['Bref']:g} m")
    rows = [
        ("CL", "lift, stability axes"),
        ("CD", "drag along the freestream (near field; induced + CDv)"),
        ("CDi_trefftz", "induced drag, Trefftz plane"),
        ("CDv", "profile drag (CDCL polars and CDp)"),
        ("e_span", "span efficiency (Trefftz)"),
        ("CY", "side force, body y (right)"),
        ("CS", "side force, wind y"),
        ("CX", "body x force (forward)"),
        ("CZ", "body z force (down)"),
        ("Cl", "rolling moment, body (right wing down)"),
        ("Cm", "pitching moment (nose up)"),
        ("Cn", "yawing moment, body (nose right)"),
        ("Cl_stab", "rolling moment, stability axes"),
        ("Cn_stab", "yawing moment, stability axes"),
    ]
    for key, text in rows:
        value = out[key]
        print(f"  {key:<12s} {'undefined' if value is None else f'{value: .6f}'}   {text}")
    if args.derivatives:
        _print_derivatives(out["derivatives"])
    return 0


def _print_derivatives(d: dict) -> None:
    """AVL's ST layout: one row per coefficient, one column per variable."""
    variables = ["a", "b", "p", "q", "r"] + [f"d{k}" for k in range(1, len(d["controls"]) + 1)]
    print("  stability derivatives, AVL's ST: per rad of alpha, beta; per p'b/2V, q'c/2V, "
          "r'b/2V; per deg of a control (AVL's linearisation)")  # fmt: skip
    print("  (CD along, Cl, Cn about the stability axes; in the control columns Cl, Cn about "
          "the body axes, as ST prints them)")  # fmt: skip
    for k, name in enumerate(d["controls"], start=1):
        print(f"    d{k} = {name}")
    print("    " + " " * 4 + "".join(f"{v:>12s}" for v in variables))
    for c in ("CL", "CD", "CY", "Cl", "Cm", "Cn"):
        values = "".join(f"{d[c + v]:12.6f}" for v in variables)
        print(f"    {c:<4s}{values}")
    for c in ("CDff", "e"):
        if d["controls"]:
            pad = " " * 12 * 5
            print(f"    {c:<4s}{pad}" + "".join(f"{d[c + v]:12.6f}" for v in variables[5:]))
    print(f"    Xnp = {d['Xnp']:.6f}")


def cmd_panels(args: argparse.Namespace) -> int:
    from testbed.vlm.lattice import build_lattice

    geom = _geometry(args)
    plot = _plot_file(args.plot, "--plot") if args.plot else None
    if plot is not None:
        check_writable(plot, "--plot")  # before the lattice is built and drawn
    la = build_lattice(geom)
    damage = _damage(args, la)
    removed = damage.resolve(la).removed if damage is not None else []
    gone = set(int(i) for i in removed)
    names = la.surface_names
    rows = [
        {
            "id": int(i + 1),
            "surface": names[la.surface[i]],
            "strip": int(la.strip_in_surface[i]),
            "chord_index": int(la.chord_index[i]),
            "side": "image" if la.image[i] else "original",
            "centroid": [float(v) for v in la.centroid[i]],
            "area": float(la.area[i]),
            "removed": i in gone,
        }
        for i in range(la.n_panels)
    ]
    if (args.aircraft or args.jsbsim_root) and plot is None:
        raise InputError("--aircraft and --jsbsim-root mark a model on the picture: give --plot")
    if args.jsbsim_root and not args.aircraft:
        raise InputError("--jsbsim-root is where --aircraft NAME is looked for: give --aircraft")
    if plot is not None:
        from pathlib import Path

        from testbed.experiment.lattice_plot import plot_lattice
        from testbed.flight.jsbsim_model import find_model, read_model

        model = None
        if args.aircraft:
            root = Path(args.jsbsim_root) if args.jsbsim_root else None
            if root is not None and not root.is_dir():
                raise InputError(f"--jsbsim-root {args.jsbsim_root}: not a folder")
            if root is not None and not (root / "aircraft").is_dir():  # as [sixdof] jsbsim_root
                raise InputError(f"--jsbsim-root {args.jsbsim_root}: no aircraft/ folder there "
                                 "(a JSBSim root holds aircraft/NAME/NAME.xml)")  # fmt: skip
            model = read_model(find_model(args.aircraft, root).xml)
        label = f"{geom.title}: {la.n_panels} panels"
        if gone:
            label += f", {len(gone)} removed"
        plot_lattice(la, plot, removed, title=label, model=model,
                     model_name=args.aircraft or "")  # fmt: skip
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print(f"{geom.title}: {la.n_panels} panels" + (f", {len(gone)} removed (*)" if gone else ""))
    head = ("id", "surface", "strip", "chord", "x", "y", "z", "area")
    print("{:>5} {:<12} {:>5} {:>5} {:>9} {:>9} {:>9} {:>9}".format(*head))
    for r in rows:
        x, y, z = r["centroid"]
        print(
            f"{r['id']:>5} {r['surface'][:12]:<12} {r['strip']:>5} {r['chord_index']:>5} "
            f"{x:9.4f} {y:9.4f} {z:9.4f} {r['area']:9.5f}" + (" *" if r["removed"] else "")
        )
    if plot is not None:
        print(f"plot: {plot}")
    return 0


def _plot_file(text: str, option: str):  # noqa: ANN202 (a Path, imported lazily)
    """A plot's file name: .png, .pdf or .svg, not a folder."""
    from pathlib import Path

    path = Path(text)
    if path.is_dir():  # (a folder named x.png: its name alone would pass)
        raise InputError(f"{option} {text}: is a folder, expected a .png, .pdf or .svg file name")
    if path.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise InputError(f"{option} {text}: expected a .png, .pdf or .svg file name")
    return path


def cmd_run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from testbed.experiment.scenario import load_scenario
    from testbed.experiment.simulate import RunInterrupted, simulate

    scn = load_scenario(args.scenario)
    out = Path(args.out) if args.out else Path("runs") / scn.name
    try:
        result = simulate(scn, seed=args.seed, duration=args.duration, out_dir=out,
                          progress=None if not args.quiet else False,
                          plots=not args.no_plots, force=args.force)  # fmt: skip
    except RunInterrupted as exc:
        print(f"testbed run: interrupted ({exc.signal}); logs so far and the summary are in "
              f"{out}", file=sys.stderr)  # fmt: skip
        return EXIT_SIGNAL.get(exc.signal, 130)
    summary = result.summary
    if summary["status"] != "completed":
        print(f"testbed run: {summary['status']}: {summary['reason']}; logs and the summary "
              f"are in {out}", file=sys.stderr)  # fmt: skip
    if not args.quiet:
        print(f"{scn.name}: {summary['status']}, {summary['t_end_s']:.1f} s simulated in "
              f"{summary['wall_s']:.1f} s; logs and plots in {out}")  # fmt: skip
        loss = (summary.get("lattices") or {}).get("loss_at_trim")
        if loss is not None:
            print(_loss_line(loss, summary["lattices"]["truth"]["refine"]))
        print(f"{'filter':<12} {'rms L kN':>9} {'rms D kN':>9} {'rms S kN':>9} {'theta':>7} "
              f"{'t_conv s':>8} {'NIS':>6} {'ms/step':>8}  {'consistent':<16} status")  # fmt: skip
        for name, m in summary["filters"].items():
            if m.get("status") == "failed":  # contained: the run went on without it
                print(f"{name:<12} FAILED at {m['failed_at_s']:.2f} s: {m['error']}")
                continue
            nan = float("nan")
            f = m["rms_force_error_N"] or {"L": nan, "D": nan, "S": nan}
            th = m.get("theta_final")
            tc = m.get("t_converge_s")
            since = m.get("inconsistent_since_s")
            consistent = "yes" if m.get("consistent", True) else f"no, from {since:.2f} s"
            print(
                f"{name:<12} {f['L'] / 1e3:9.2f} {f['D'] / 1e3:9.2f} {f['S'] / 1e3:9.2f} "
                f"{'' if th is None else f'{th:7.2f}':>7} "
                f"{'' if tc is None else f'{tc:8.2f}':>8} {m['nis_mean'] or float('nan'):6.1f} "
                f"{m['wall_s_per_step'] * 1e3:8.2f}  {consistent:<16} "
                f"{'DIVERGED: ' + m['divergence_reason'] if m['diverged'] else m['status']}"
            )
        for name, m in summary["filters"].items():
            if "identified" in m:
                print(_identified_line(name, m))
    return EXIT_STATUS.get(summary["status"], 1)


def _loss_line(loss: dict, refine: list) -> str:
    """The damage's loss at the trim on the filters' and the truth's lattice (the model
    error F3's θ lives with; docs/aircraft.md, "Check the damage on both lattices")."""
    parts, worst = [], 0.0
    for k in ("CL", "Cl"):
        a, b = loss["filters"][k], loss["truth"][k]
        ratio = b / a - 1.0 if a != 0.0 else None  # the truth's loss beyond the filters'
        rel = f" ({100 * ratio:+.1f} %)" if ratio is not None else ""
        worst = max(worst, abs(ratio or 0.0))
        parts.append(f"{k} {a:+.5f} / {b:+.5f}{rel}")
    line = (f"damage's loss at the trim, filters' lattice / truth's ({refine[0]} x "
            f"{refine[1]} finer): " + ", ".join(parts))  # fmt: skip
    if worst > 0.1:  # what a damage size estimated on the filters' lattice inherits
        line += ("; more than 10 % apart: a damage size estimated on the filters' lattice "
                 "(F3's θ) will be off by about as much (docs/aircraft.md, \"Check the "
                 "damage on both lattices\")")  # fmt: skip
    return line


def _identified_line(name: str, m: dict) -> str:
    """An identifier's answer for people (docs/identification.md, "Outputs")."""
    d = m["identified"]
    if d["kind"] == "none":
        return f"{name} identified: no damage (p = {d['probability']:.2f})"
    where = d["surface"] + (f" {d['side']}" if d["side"] else "")
    since = m.get("identified_since_s")
    return (f"{name} identified: {d['kind']} {where}, {d['size_panels']:.0f} panels, station "
            f"{d['station_m']:.2f} m (p = {d['probability']:.2f}), since "
            f"{since:.2f} s; the truth: {m['size_true_panels']} panels")  # fmt: skip


def cmd_compare(args: argparse.Namespace) -> int:
    from pathlib import Path

    from testbed.experiment.compare import compare
    from testbed.experiment.scenario import load_scenario
    from testbed.experiment.simulate import RunInterrupted

    scn = load_scenario(args.scenario)
    out = Path(args.out) if args.out else Path("runs") / f"compare-{scn.name}"
    try:
        summary = compare(scn, out, seed=args.seed, duration=args.duration, force=args.force,
                          progress=None if not args.quiet else False).summary  # fmt: skip
    except RunInterrupted as exc:
        print(f"testbed compare: interrupted ({exc.signal}); logs so far are in {out}",
              file=sys.stderr)  # fmt: skip
        return EXIT_SIGNAL.get(exc.signal, 130)
    if not args.quiet:
        print(f"{scn.name}: point mass vs six-DOF, results in {out}")
        print("  trajectory divergence (m): " + ", ".join(
            f"{k} {v:.1f}" for k, v in summary["trajectory_divergence_m"].items()))  # fmt: skip
        f = summary["rms_force_difference_N"]
        print(f"  rms force difference: L {f['L'] / 1e3:.2f} kN, D {f['D'] / 1e3:.2f} kN, "
              f"S {f['S'] / 1e3:.2f} kN")  # fmt: skip
        print(format_tracking(summary["tracking_sixdof"]))
    return 0


TRACKING_ROWS = {
    "max_abs_phi_error_deg_from_onset_plus_5s": "max |φ − φ_cmd| from onset + 5 s",
    "rms_phi_error_deg": "rms φ − φ_cmd",
    "rms_alpha_error_deg": "rms α − α_cmd",
    "rms_beta_error_deg": "rms β − β_cmd",
}


def format_tracking(tracking: dict) -> str:
    """The six-DOF inner loop's command tracking as a table (deg; n/a where undefined)."""
    keys = [k for k in TRACKING_ROWS if k in tracking] + [
        k for k in tracking if k not in TRACKING_ROWS
    ]
    lines = ["  six-DOF tracking               deg"]
    for k in keys:
        v = tracking[k]
        cell = "n/a" if v is None else f"{v:8.3f}"
        lines.append(f"    {TRACKING_ROWS.get(k, k):<32s} {cell:>8s}")
    return "\n".join(lines)


def cmd_campaign(args: argparse.Namespace) -> int:
    import sys
    import threading
    from pathlib import Path

    from testbed.experiment.campaign import (
        CampaignStore,
        check_scheduler_address,
        count_campaign,
        load_campaign,
        load_campaign_forked,
        prestart_workers,
        run_campaign,
    )
    from testbed.experiment.campaign_report import import_report_modules, write_report

    if args.scheduler is not None:
        check_scheduler_address(args.scheduler)
    if args.workers is not None and args.scheduler:
        raise InputError("--workers and --scheduler: give one (the scheduler has its workers)")
    out = Path(args.out) if args.out else Path("campaigns") / Path(args.campaign).stem
    runs = count_campaign(args.campaign)
    CampaignStore(out).check_folder(args.force)  # before any cluster starts
    # a new campaign of several runs needs workers: the process they are forked from starts
    # now, imports the testbed and warms, and the campaign is read and resolved in a fork
    # of it while this process starts the cluster, so this one never imports the scenario
    # reader (docs/campaigns.md, "Execution"); one run is run here, and a resumed campaign
    # may have a single run left
    fresh = args.scheduler is None and runs > 1 and not (out / "rows").is_dir()
    # the gathering's and the report's imports while this process only waits, not after
    # the last run (docs/campaigns.md, "Execution")
    importing = threading.Thread(target=import_report_modules, name="import-report-modules",
                                 daemon=True)  # fmt: skip
    if fresh and prestart_workers():
        campaign = load_campaign_forked(args.campaign)
        importing.start()  # while the forkserver warms: this process has a core to spare
    else:
        campaign = load_campaign(args.campaign)
    progress = not args.quiet and sys.stderr.isatty()

    def started(link: str | None) -> None:
        where = args.scheduler or f"LocalCluster, {args.workers or 'one worker per core'}"
        workers = "" if args.scheduler else " worker(s)"
        print(f"dask: {where}{workers}; dashboard: {link or 'none (bokeh is not installed)'}",
              file=sys.stderr)  # fmt: skip
        if importing.ident is None:  # not started yet: while the workers run
            importing.start()

    outcome = run_campaign(campaign, out, workers=args.workers, scheduler=args.scheduler,
                           keep_logs=args.keep_logs, progress=progress,
                           on_start=started, force=args.force)  # fmt: skip
    done = outcome.skipped + outcome.ran
    report = write_report(out) if done else "no report (no run finished)"
    print(f"{outcome.total} runs: {outcome.skipped} already done, {outcome.ran} run now "
          f"({outcome.failed} did not complete) in {outcome.wall_s:.1f} s; "
          f"{outcome.results}; {report}")  # fmt: skip
    if outcome.interrupted:
        print(f"testbed campaign: interrupted ({outcome.interrupted}) with "
              f"{outcome.total - done} runs to go; the same command continues it",
              file=sys.stderr)  # fmt: skip
        return EXIT_SIGNAL.get(outcome.interrupted, 130)
    return 0


def cmd_benchmark(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from testbed.experiment.benchmark import BUILTIN_ESTIMATORS, load_suite, run_benchmark

    suite = load_suite(args.suite)
    if args.list:
        print(f"suite {suite.version} (hash {suite.hash}): {len(suite.runs())} runs")
        for c in suite.cases:
            print(f"  {c.name:<22} {c.description}")
        print(f"  turbulence: {', '.join(suite.turbulence)}; seeds: "
              f"{', '.join(map(str, suite.seeds))}")  # fmt: skip
        return 0
    only = None
    if args.only is not None:  # an empty list is no "every run" (that is no --only)
        only = [x.strip() for x in args.only.split(",")]
        if not all(only):
            raise InputError(f"--only {args.only!r}: expected case names or CASE@LEVEL, "
                             "comma-separated, none empty (testbed benchmark --list)")  # fmt: skip
    out = Path(args.out) if args.out else Path("benchmarks") / suite.version
    outcome, scores = run_benchmark(
        suite, list(args.estimator or BUILTIN_ESTIMATORS), out, only=only,
        workers=args.workers, search=Path.cwd(),
        progress=not args.quiet and sys.stderr.isatty(),
    )  # fmt: skip
    print((out / "scores.md").read_text(encoding="utf-8"))
    print(f"{outcome.total} runs: {outcome.skipped} already done, {outcome.ran} run now "
          f"({outcome.failed} did not complete) in {outcome.wall_s:.1f} s; scores in "
          f"{out / 'scores.json'}")  # fmt: skip
    if outcome.interrupted:
        print(f"testbed benchmark: interrupted ({outcome.interrupted}); the same command "
              "continues it", file=sys.stderr)  # fmt: skip
        return EXIT_SIGNAL.get(outcome.interrupted, 130)
    return 0


def cmd_campaign_report(args: argparse.Namespace) -> int:
    from pathlib import Path

    from testbed.experiment.campaign import CampaignStore, read_campaign_info
    from testbed.experiment.campaign_report import write_report

    folder = Path(args.folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder (expected a campaign's results folder)")
    if not (folder / "campaign.json").is_file():
        raise InputError(f"{folder}: no campaign.json (not a campaign folder)")
    read_campaign_info(folder)  # a foreign campaign.json: nothing is written
    CampaignStore(folder).check_writes(str(folder), rows=False)  # what the report writes
    if (folder / "rows").is_dir() and any((folder / "rows").glob("*.json")):
        # the rows as they are now (a killed campaign's too); an emptied rows/ (a copy kept
        # for its results file) would gather into an empty results.parquet
        CampaignStore(folder).gather()
    if not (folder / "results.parquet").is_file():
        raise InputError(f"{folder}: no results.parquet (not a campaign folder)")
    print(write_report(folder))
    return 0


def cmd_envelope(args: argparse.Namespace) -> int:
    from dataclasses import replace
    from pathlib import Path

    from testbed.api import _is_scenario, flight_envelope
    from testbed.common.jsonio import to_jsonable
    from testbed.experiment.scenario import Scenario, builtin_scenarios, load_scenario
    from testbed.experiment.truth import shared_system
    from testbed.flight.trim_model import StallModel
    from testbed.vlm.geometry import mirror_y_symmetry
    from testbed.vlm.lattice import build_lattice
    from testbed.vlm.readers import load_geometry
    from testbed.vlm.system import VLMSystem

    plot = _plot_file(args.plot, "--plot") if args.plot else None
    if plot is not None:
        check_writable(plot, "--plot")  # before the envelope is computed
    # the default plot file only for the text report: --json writes one where asked only
    draw = args.plot is not None or not (args.no_plot or args.json)
    if _is_scenario(args.source):
        scn = load_scenario(args.source)
        if scn.sixdof is None:
            raise InputError("the envelope needs a six-DOF scenario (its [sixdof] table "
                             "names the JSBSim model whose thrust and mass it uses)",
                             scn.source)  # fmt: skip
        if args.mirror_symmetry:
            raise InputError("--mirror-symmetry applies to a geometry, not a scenario")
        if args.cl_max:
            cl = {**(scn.envelope.cl_max or {}), **dict(args.cl_max)}
            scn = replace(scn, envelope=replace(scn.envelope, cl_max=cl))
        # the scenario's own cached system: the envelope solves on it too
        system = shared_system(scn.geometry, (1, 1), None, scn.placement, scn.missing_airfoils)
        source, lattice = scn, system.lattice
    else:
        try:
            source = load_geometry(args.source)
        except InputError as exc:
            if Path(args.source).exists():
                raise
            raise InputError(f"{exc} (nor a built-in scenario: "
                             f"{', '.join(builtin_scenarios())})") from None  # fmt: skip
        if args.mirror_symmetry:
            source = mirror_y_symmetry(source)
        lattice = build_lattice(source)
        source = VLMSystem(lattice)  # built once: the damage options and the envelope
    stall = None
    if args.cl_max and not isinstance(source, Scenario):
        stall = StallModel(dict(args.cl_max))
    study = flight_envelope(source, damage=_damage(args, lattice), altitude_m=args.altitude,
                            aircraft=args.aircraft, speed_mps=args.speed,
                            lattice=args.lattice, stall=stall)  # fmt: skip
    if draw:
        plot = study.plot(plot or Path(f"envelope-{study.name}.png"))
    if args.json:
        out = study.summary()
        out["trim_map"] = {"undamaged": study.undamaged.trim_map.to_dict(orient="records")}
        if study.damaged is not None:
            out["trim_map"]["damaged"] = study.damaged.trim_map.to_dict(orient="records")
        out["plot"] = None if plot is None else str(plot)
        print(json.dumps(to_jsonable(out), indent=1))
        return 0
    print(format_envelope(study))
    if plot is not None:
        print(f"plot: {plot}")
    return 0


def format_envelope(study) -> str:  # noqa: ANN001 (an EnvelopeStudy)
    """The headline figures side by side and the damaged (else undamaged) trim map."""
    cases = [("undamaged", study.undamaged)]
    if study.damaged is not None:
        cases.append((f"damaged: {study.damage_label}", study.damaged))
    rows = [("minimum speed, m/s", "v_min_mps", ".1f"), ("  limited by", "v_min_limit", "s"),
            ("  stall (critical section), m/s", "v_min_aero_mps", ".1f"),
            ("  control travel, m/s", "v_min_control_mps", ".1f"),
            ("  thrust, m/s", "v_min_thrust_mps", ".1f"),
            ("max bank left, deg", "bank_max_left_deg", ".1f"),
            ("  limited by", "bank_limit_left", "s"),
            ("max bank right, deg", "bank_max_right_deg", ".1f"),
            ("  limited by", "bank_limit_right", "s"),
            ("climb angle, deg", "climb_angle_deg", ".2f"),
            ("climb rate, m/s", "climb_rate_mps", ".2f"),
            ("roll accel. left, deg/s2", "roll_accel_left_dps2", ".1f"),
            ("roll accel. right, deg/s2", "roll_accel_right_dps2", ".1f")]  # fmt: skip
    sums = [e.points.as_dict() for _, e in cases]
    speed = sums[0]["speed_mps"]
    lines = [f"{study.name}: steady-flight envelope at {study.altitude:.0f} m (bank, climb "
             f"and roll at {speed:.1f} m/s TAS; docs/envelope.md)"]  # fmt: skip
    lines.append(f"{'':34}" + "".join(f"{label[:28]:>30}" for label, _ in cases))
    for name, key, fmt in rows:
        cells = []
        for s in sums:
            v = s[key]
            text = ("not reached" if v != v else "no level flight" if v == math.inf
                    else format(v, fmt))  # fmt: skip
            cells.append(f"{text:>30}"
                         if fmt != "s" else f"{v or '-':>30}")  # fmt: skip
        lines.append(f"{name:34}" + "".join(cells))
    label, env = cases[-1]
    cols = ["speed_mps", "alpha_deg", "phi_deg", "elevator_deg", "aileron_deg", "rudder_deg",
            "throttle", "bank_max_left_deg", "bank_max_right_deg", "climb_angle_deg",
            "feasible"]  # fmt: skip
    lines.append(f"\ntrim map ({label}; NaN: no steady flight within the limits)")
    lines.append(env.trim_map[cols].round(2).to_string(index=False))
    return "\n".join(lines)


def cmd_export_jsbsim(args: argparse.Namespace) -> int:
    from testbed.experiment.export import export_scenario
    from testbed.experiment.scenario import load_scenario
    from testbed.experiment.truth import shared_system

    scn = load_scenario(args.scenario)
    if args.name is not None and not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_-]*", args.name):
        raise InputError(f"--name {args.name!r}: expected letters, digits, - and _")
    # the export's own lattice
    system = shared_system(scn.geometry, (1, 1), None, scn.placement, scn.missing_airfoils)
    lattice = system.lattice
    ex = export_scenario(scn, args.out, damage=_damage(args, lattice), lattice=args.lattice,
                         name=args.name, force=args.force)  # fmt: skip
    lo, hi = (math.degrees(v) for v in ex.alpha_range)
    blo, bhi = (math.degrees(v) for v in ex.beta_range)
    print(f"{ex.xml} ({ex.xml.stat().st_size / 1e6:.1f} MB, {ex.seconds:.1f} s): tables over "
          f"alpha {lo:g}..{hi:g} deg, beta {blo:g}..{bhi:g} deg (held at the edges beyond); "
          f"fly it with JSBSim root {ex.root}, model {ex.name!r}")  # fmt: skip
    return 0


def cmd_write_avl(args: argparse.Namespace) -> int:
    from pathlib import Path

    from testbed.damage.avl_deck import damaged_geometry
    from testbed.vlm.avl_writer import write_avl
    from testbed.vlm.lattice import build_lattice

    out = Path(args.out)
    check_writable(out, "--out")
    geom = _geometry(args)
    lattice = build_lattice(geom)
    damage = _damage(args, lattice)
    if damage is not None:  # whole strips only: truncated and split surfaces
        geom = damaged_geometry(geom, lattice, damage.resolve(lattice).removed)
    try:
        write_avl(geom, out, overwrite=args.force)
    except OSError as exc:
        raise InputError(f"--out {out}: cannot write ({exc.strerror})") from None
    print(out)
    return 0


COMMANDS = {
    "aero": cmd_aero,
    "panels": cmd_panels,
    "run": cmd_run,
    "compare": cmd_compare,
    "write-avl": cmd_write_avl,
    "campaign": cmd_campaign,
    "campaign-report": cmd_campaign_report,
    "benchmark": cmd_benchmark,
    "envelope": cmd_envelope,
    "export-jsbsim": cmd_export_jsbsim,
}


# exit statuses (docs/cli.md): 0 done (also when the reader of our output went away, as in
# `| head`); 1 a run that ended early (lost_control, out_of_range); 2 bad input (no_trim
# included: the condition asked for does not exist); 128 + the signal number when
# interrupted
EXIT_SIGNAL = {"SIGINT": 130, "SIGTERM": 143}
EXIT_STATUS = {"completed": 0, "no_trim": 2}


_NEGATIVE = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|nan)$", re.IGNORECASE)


def _attach_negative_values(parser: argparse.ArgumentParser, argv: list[str]) -> list[str]:
    """``--alpha -1e-3`` as ``--alpha=-1e-3``: argparse takes a negative number with an
    exponent for an option and reports "expected one argument"."""
    takes_value = {
        opt
        for sub in parser._subparsers._group_actions[0].choices.values()  # noqa: SLF001
        for action in sub._actions  # noqa: SLF001
        if action.nargs != 0
        for opt in action.option_strings
    }
    out: list[str] = []
    for a in argv:
        if out and out[-1] in takes_value and _NEGATIVE.match(a):
            out[-1] = f"{out[-1]}={a}"
        else:
            out.append(a)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    if sys.stdout is None:  # started with standard output closed (`>&-`): nowhere to print
        print("testbed: error: standard output is closed", file=sys.stderr)
        return 2
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(_attach_negative_values(parser, argv))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", InputWarning)
            shown = warnings.showwarning

            def show(message, category, filename, lineno, file=None, line=None):
                if issubclass(category, InputWarning):
                    print(f"testbed {args.command}: warning: {message}", file=sys.stderr)
                else:
                    shown(message, category, filename, lineno, file, line)

            warnings.showwarning = show  # restored when the block ends
            return COMMANDS[args.command](args)
    except InputError as exc:
        print(f"testbed {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # outside a run's loop (set-up, plotting, a second signal)
        # a campaign interrupted before it resolved names its signal (CampaignInterrupted)
        name = getattr(exc, "signal", "SIGINT")
        print(f"testbed {args.command}: interrupted ({name})", file=sys.stderr)
        return EXIT_SIGNAL.get(name, EXIT_SIGNAL["SIGINT"])
    except MemoryError:
        print(f"testbed {args.command}: error: out of memory (docs/limits.md: the size "
              "limits and how to lower them)", file=sys.stderr)  # fmt: skip
        return 2
    except BrokenPipeError:  # before OSError: a closed pipe is not an error
        # the pipe's reader closed early: stop quietly, as a C tool killed by SIGPIPE would
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as exc:  # e.g. a full disk, an unwritable stdout, a deleted folder
        where = f" ({exc.filename})" if exc.filename else " (writing the output)"
        print(f"testbed {args.command}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2


# commands whose process ends without tearing down its modules (entry): a campaign's calling
# process holds ~1500 (Dask, pandas, matplotlib, bokeh, pyarrow), whose teardown took 0.4-1.9 s
# after the last exit handler (docs/performance.md, "Campaigns")
EXIT_AT_ONCE = frozenset({"campaign"})


class _ExitAtOnce:
    """The last exit handler (registered before any other): for a command of
    :data:`EXIT_AT_ONCE`, once Python has joined the threads and run every other exit
    handler (multiprocessing's, Dask's, the temporary folders'), the standard streams are
    flushed and the process ends with ``status`` — without the module teardown that would
    follow. Unset (an exception out of main, any other command): the usual exit."""

    def __init__(self) -> None:
        self.status: int | None = None

    def __call__(self) -> None:
        if self.status is None:
            return
        for stream in (sys.stdout, sys.stderr):
            try:
                if stream is not None:  # None: started with it closed
                    stream.flush()
            except (OSError, ValueError):  # closed, or its reader gone: nothing to keep
                pass
        os._exit(self.status)


def entry() -> None:
    """The ``testbed`` program (and ``python -m testbed``): :func:`main` on the command
    line, then the exit (:class:`_ExitAtOnce`)."""
    import atexit

    argv = sys.argv[1:]
    at_once = _ExitAtOnce()
    atexit.register(at_once)  # first, so it runs last
    status = main(argv)
    if argv and argv[0] in EXIT_AT_ONCE:  # the command is the first argument (no options
        at_once.status = status  # before it: only --help, which exits in main)
    sys.exit(status)


if __name__ == "__main__":
    entry()
