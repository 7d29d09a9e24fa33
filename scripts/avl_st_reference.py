"""AVL 3.40's own ST and SB output, read from the AVL program itself (not a binding).

This script is NOT part of the package and does not import it. It drives an ``avl``
executable built from AVL 3.40's public source (docs/vlm.md, "Stability derivatives", says
how) through its menus — ``LOAD deck``, ``OPER``, the condition as constraints, ``X``,
``MRF`` (the machine-readable format, ES23.15), ``ST`` and ``SB`` — one AVL process per case,
in the deck's folder as a user would run it, and stores what AVL printed:

* ``st``: the ST block (stability axes) under AVL's own names — ``CLa``, ``CYb``, ``Cla``,
  ``Cmq``, ``Cnr``, …, per control ``CLd1``, ``CYd1``, ``Cld1``, ``Cmd1``, ``Cnd1``,
  ``CDffd1``, ``ed1`` (note: ST's control rows Cl', Cn' are the *body-axis* CRTOT_D and
  CNTOT_D, aoutput.f DERMATS), and ``Xnp``;
* ``sb``: the SB block's control rows (body axes X forward, Z down) ``CXd1``, ``CZd1``, …,
  from which ``CDd1`` = −(CXd cos α + CZd sin α), AVL's CDTOT_D, is added to ``st``.

    python scripts/avl_st_reference.py --avl /path/to/avl --cases  # → tests/data/avl_st.json
    python scripts/avl_st_reference.py --avl /path/to/avl --decks runs/*.avl --out st.json

``--cases`` runs the reference suite's ST conditions on ``tests/data`` geometries;
``--decks`` runs AVL's published decks at α = 4° (``scripts/avl_agreement.py --st`` compares
the package with it).
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import re
import subprocess
import sys
from pathlib import Path

DATA = Path(__file__).resolve().parent.parent / "tests" / "data"
OUT = DATA / "avl_st.json"

# (geometry relative to tests/data, alpha deg, beta deg, {control: deg})
CASES = [
    ("bertin_wing.avl", 4.0, 0.0, {}),
    ("tapered_camber.avl", 4.0, 3.0, {}),
    ("aileron_wing.avl", 4.0, 0.0, {}),
    ("aileron_wing.avl", 4.0, 0.0, {"aileron": 6.0}),
    ("wing_tail.avl", 3.0, 0.0, {}),
    ("wing_tail.avl", 6.0, 4.0, {"elevator": -3.0, "rudder": 2.0}),
    ("ydup_translated.avl", 2.0, 0.0, {}),
    ("ysym_half.avl", 4.0, 0.0, {}),
    ("ground_effect.avl", 4.0, 2.0, {}),
    ("afile_wing.avl", 4.0, 0.0, {}),
    ("body_wing.avl", 4.0, 3.0, {}),
    ("body_images.avl", 4.0, 0.0, {}),
    ("antisym_half.avl", 4.0, 0.0, {"aileron": 4.0}),
    ("cdcl_wing.avl", 4.0, 2.0, {}),
    ("cdcl_wing.avl", 4.0, 0.0, {"aileron": 5.0}),
    ("cdcl_wing.avl", 11.0, 0.0, {}),
]

_NUM = r"[-+]?\d\.\d+E[-+]\d+"


def _run_avl(avl: Path, deck: Path, alpha: float, beta: float, controls: dict) -> str:
    """AVL's screen output for one case: LOAD, OPER, constraints, X, MRF, ST, SB."""
    names = _control_names(avl, deck)
    # AVL's run case starts at Mach 0 whatever the deck's header says: set the header's
    cmds = ["LOAD " + deck.name, "OPER", "m", f"mn {deck_mach(deck)!r}", "",
            f"a a {alpha!r}", f"b b {beta!r}", "r r 0", "p p 0", "y y 0"]  # fmt: skip
    for k, name in enumerate(names, start=1):
        cmds.append(f"d{k} d{k} {float(controls.get(name, 0.0))!r}")
    unknown = set(controls) - set(names)
    if unknown:
        raise SystemExit(f"{deck}: no control {sorted(unknown)} (has {names})")
    cmds += ["x", "mrf", "st", "", "sb", "", "", "quit"]
    proc = subprocess.run([str(avl)], input="\n".join(cmds) + "\n", capture_output=True,
                          text=True, cwd=deck.parent, timeout=600, check=False)  # fmt: skip
    return proc.stdout


def deck_mach(deck: Path) -> float:
    """The Mach number of a deck's header (its second data line; comments # and ! out)."""
    lines = []
    for raw in deck.read_text(errors="replace").splitlines():
        line = raw.split("#", 1)[0].split("!", 1)[0].strip()
        if line:
            lines.append(line)
        if len(lines) == 2:
            return float(lines[1].split()[0])
    raise ValueError(f"{deck}: no Mach line")


def _control_names(avl: Path, deck: Path) -> list[str]:
    """The deck's control variables, in AVL's order (its OPER menu's D1, D2, … lines)."""
    proc = subprocess.run([str(avl)], input=f"LOAD {deck.name}\nOPER\n\nquit\n",
                          capture_output=True, text=True, cwd=deck.parent, timeout=600,
                          check=False)  # fmt: skip
    names = {}
    for m in re.finditer(r"^\s*D(\d+)\s+(\S+)\s+->", proc.stdout, re.M):
        names[int(m.group(1))] = m.group(2)
    return [names[k] for k in sorted(names)]


def _floats(line: str) -> list[float]:
    return [float(x) for x in re.findall(_NUM, line.split("|")[0])]


def parse(text: str, alpha_deg: float) -> dict:
    """The MRF ST and SB blocks of AVL's output → {"st": {...}, "sb": {...}, "state": {...}}."""
    if "Stability-axis derivatives..." not in text:
        raise ValueError("no ST block in AVL's output:\n" + text[-2000:])
    st_text = text.split("Stability-axis derivatives...", 1)[1]
    st_text = st_text.split("Clb Cnr / Clr Cnb", 1)[0]
    st: dict[str, float] = {}
    for line in st_text.splitlines():
        if "|" not in line:
            continue
        label = line.split("|", 1)[1]
        vals = _floats(line)
        if ":" in label and "*" not in label:
            keys = [k.strip() for k in label.split(":", 1)[1].split(",")]
            st.update(zip(keys, vals, strict=True))
        elif "*" in label:
            stem = label.split(":", 1)[1].strip().rstrip("*")
            for k, v in enumerate(vals, start=1):
                st[f"{stem}{k}"] = v
        elif "Neutral point" in label:
            st["Xnp"] = vals[0]
    sb_text = text.split("Geometry-axis derivatives...", 1)[1]
    sb: dict[str, float] = {}
    for line in sb_text.splitlines():
        if "|" in line and "*" in line.split("|", 1)[1]:
            stem = line.split("|", 1)[1].split(":", 1)[1].strip().rstrip("*")
            for k, v in enumerate(_floats(line), start=1):
                sb[f"{stem}{k}"] = v
        if "# design vars" in line:
            break
    ca, sa = math.cos(math.radians(alpha_deg)), math.sin(math.radians(alpha_deg))
    k = 1
    while f"CXd{k}" in sb:
        st[f"CDd{k}"] = -(sb[f"CXd{k}"] * ca + sb[f"CZd{k}"] * sa)
        k += 1
    head = text.split("Stability-axis derivatives...", 1)[0]
    state = {}
    m = re.search(rf"({_NUM})\s+{_NUM}\s+{_NUM}\s+\| Mach", head)
    if m:
        state["mach"] = float(m.group(1))
    m = re.search(rf"({_NUM})\s+{_NUM}\s+{_NUM}\s+\| Alpha", head)
    if m:
        state["alpha_deg"] = float(m.group(1))
    m = re.search(rf"({_NUM})\s+{_NUM}\s+\| Beta", head)
    if m:
        state["beta_deg"] = float(m.group(1))
    if "Standard axis orientation" not in head:
        raise ValueError("AVL's output is not in standard axes (X fwd, Z down)")
    return {"st": st, "sb": sb, "state": state}


def _warnings(text: str) -> list[str]:
    """AVL's lines that say something went wrong (kept with the record)."""
    keys = ("**", "Error", "error", "Warning", "WARNING", "not found")
    return sorted({ln.strip() for ln in text.splitlines() if any(k in ln for k in keys)})


def case_record(avl: Path, deck: Path, alpha: float, beta: float, controls: dict) -> dict:
    text = _run_avl(avl, deck, alpha, beta, controls)
    rec = parse(text, alpha)
    for key, want in (("alpha_deg", alpha), ("beta_deg", beta)):
        if abs(rec["state"].get(key, math.nan) - want) > 1e-9:
            raise SystemExit(f"{deck}: AVL ran {key} = {rec['state'].get(key)}, not {want}")
    if abs(rec["state"].get("mach", math.nan) - deck_mach(deck)) > 1e-9:
        raise SystemExit(f"{deck}: AVL ran Mach {rec['state'].get('mach')}")
    rec["controls"] = _control_names(avl, deck)
    rec["avl_messages"] = _warnings(text)
    return rec


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--avl", type=Path, required=True, help="the AVL 3.40 executable")
    p.add_argument("--cases", action="store_true", help="the tests/data suite → --out")
    p.add_argument("--decks", type=Path, nargs="*", default=[], help="published decks")
    p.add_argument("--out", type=Path, default=None)
    a = p.parse_args(argv)
    avl = a.avl.resolve()
    banner = subprocess.run([str(avl)], input="quit\n", capture_output=True, text=True,
                            check=False).stdout  # fmt: skip
    version = re.search(r"Version\s+(\d\.\d+)", banner)
    doc = {
        "generator": f"AVL {version.group(1) if version else '?'} executable built from its "
        f"source (scripts/avl_st_reference.py), {datetime.date.today().isoformat()}",
        "notes": "st: AVL's ST block (MRF) under its own names, per radian of alpha, beta, "
        "per p'b/2V, q'c/2V, r'b/2V, per degree of a control; its control rows Cl, Cn are "
        "the body-axis moments (aoutput.f DERMATS); CDd = -(CXd cos a + CZd sin a) from "
        "SB's body-axis rows (AVL's CDTOT_D). sb: SB's control rows (X fwd, Z down).",
    }
    if a.cases:
        cases = []
        for geometry, alpha, beta, controls in CASES:
            rec = case_record(avl, (DATA / geometry).resolve(), alpha, beta, controls)
            cases.append({"geometry": geometry, "alpha_deg": alpha, "beta_deg": beta,
                          "deflections": controls, **rec})  # fmt: skip
            print(f"{geometry} a{alpha:g} b{beta:g} {controls}: {len(rec['st'])} values")
        doc["cases"] = cases
        out = a.out or OUT
    else:
        decks = []
        for deck in a.decks:
            try:
                rec = {"deck": str(deck.resolve()), "alpha_deg": 4.0, "beta_deg": 0.0,
                       **case_record(avl, deck.resolve(), 4.0, 0.0, {})}  # fmt: skip
            except (ValueError, SystemExit, IndexError) as exc:
                rec = {"deck": str(deck.resolve()), "avl_error": str(exc)[:300]}
            print(f"{deck.name}: {len(rec.get('st', {}))} values")
            decks.append(rec)
        doc["decks"] = decks
        if a.out is None:
            raise SystemExit("--decks needs --out")
        out = a.out
    out.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
