"""How well the package agrees with AVL 3.40 on AVL decks as published (the README's
agreement table; docs/vlm.md, "AVL decks as published").

Input: the JSON that ``scripts/make_avl_reference.py --decks DECK.avl ... --out FILE.json``
writes (AVL 3.40 run in each deck's folder on the conditions α 0, 4, 8°; α 4° with β 5°, with
p b/2V, q c/2V, r b/2V = 0.05 in AVL's stability axes; each control at 5°; and AVL's ST set
at α 4°). Each deck is read by the package unedited; the coefficients CL, CDi (Trefftz), CY,
Cl, Cm, Cn are compared with the acceptance tolerance |ours − AVL| ≤ max(1e-4 |AVL|, 1e-5)
and the stability derivatives with 1e-3 relative (1e-5 absolute near zero). The survey's
control derivatives are central differences of AVL's totals, so they are compared with the
exact ones (the set's ``exact``, Cl and Cn rotated to the stability axes as the survey's).

With ``--st``, the input is instead what ``scripts/avl_st_reference.py --decks`` wrote —
AVL 3.40's own ST printout (the program, not a binding) at α 4° — and every ST column is
compared, the control columns as AVL linearises them, with the same 1e-3 tolerance: the
worst excess per column (α, β, p', q', r', the controls together; CDd from SB's rows), and
for the control rows ST prints what the exact derivatives would give.

    python scripts/avl_agreement.py survey.json [--markdown] [--json]
    python scripts/avl_agreement.py --st st.json [--markdown] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

from testbed.common.errors import InputError
from testbed.vlm.lattice import build_lattice
from testbed.vlm.readers import load_geometry
from testbed.vlm.stability import stability_axis_control_moments, stability_derivatives
from testbed.vlm.system import FlightCondition, VLMSystem

# ours (AeroCoefficients) → AVL's name in the survey
COMPARED = {"CL": "CL", "CDi_trefftz": "CDff", "CY": "CY", "Cl": "Cl", "Cm": "Cm", "Cn": "Cn"}
REL, ABS = 1e-4, 1e-5
REL_ST, ABS_ST = 1e-3, 1e-5


def _excess(ours: float, avl: float, rel: float, floor: float) -> float:
    """|ours − avl| as a multiple of the tolerance max(rel |avl|, floor)."""
    return abs(ours - avl) / max(rel * abs(avl), floor)


def _system(rec: dict) -> VLMSystem | dict:
    """The package's system of a surveyed deck, or the row saying why there is none."""
    name = Path(rec["deck"]).name
    if "avl_error" in rec:
        return {"deck": name, "status": "AVL failed", "detail": rec["avl_error"]}
    try:
        return VLMSystem(build_lattice(load_geometry(rec["deck"])))
    except InputError as exc:
        return {"deck": name, "status": "refused", "detail": str(exc)}


def compare_deck(rec: dict) -> dict:
    """One deck's agreement: worst relative difference per coefficient and over the ST set,
    whether everything is within tolerance, or why it could not be compared."""
    name = Path(rec["deck"]).name
    system = _system(rec)
    if isinstance(system, dict):
        return system
    basis = system.solve_full()
    worst = dict.fromkeys(COMPARED, 0.0)
    rel = dict.fromkeys(COMPARED, 0.0)
    for case in rec["cases"]:
        fc = FlightCondition(
            alpha=math.radians(case["alpha_deg"]),
            beta=math.radians(case["beta_deg"]),
            pb2v=case["pb2v"],
            qc2v=case["qc2v"],
            rb2v=case["rb2v"],
            controls=case["controls"],
            rate_axes="stability",
        )
        ours = system.coefficients(basis, fc).as_dict()
        for k, a in COMPARED.items():
            want = case["avl"][a]
            worst[k] = max(worst[k], _excess(ours[k], want, REL, ABS))
            rel[k] = max(rel[k], abs(ours[k] - want) / max(abs(want), ABS / REL))
    st = rec.get("stability", {})
    st_worst, st_key = 0.0, ""
    if st:
        ours_st = stability_derivatives(system, basis, math.radians(4.0), 0.0)
        exact = dict(ours_st["exact"])
        exact.update(stability_axis_control_moments(exact, math.radians(4.0)))
        for key, want in st.items():
            got = exact[key] if re.fullmatch(r"C[A-Za-z]d\d+", key) else ours_st[key]
            e = _excess(got, want, REL_ST, ABS_ST)
            if e > st_worst:
                st_worst, st_key = e, key
    ok = max(worst.values()) <= 1.0 and st_worst <= 1.0
    return {
        "deck": name,
        "status": "agrees" if ok else "differs",
        "panels": system.n,
        "cases": len(rec["cases"]),
        "max_rel": rel,
        "excess": worst,
        "st_excess": st_worst,
        "st_worst": st_key,
    }


ST_COLUMNS = ("a", "b", "p", "q", "r", "d")


def _st_column(key: str) -> str | None:
    """The ST column a printed key belongs to ("a" … "r", "d" for every control, "Xnp"),
    None for what ST prints beyond the set (the DESIGN rows)."""
    if key == "Xnp":
        return "Xnp"
    m = re.fullmatch(r"(?:CDff|CL|CY|CD|Cl|Cm|Cn|e)([abpqr]|d\d+)", key)
    return None if m is None else m.group(1)[0]


def compare_st(rec: dict) -> dict:
    """One deck against AVL's ST printout at α 4°: the worst excess (× tolerance) and its
    key per column, and the controls' worst with the exact derivatives instead."""
    name = Path(rec["deck"]).name
    system = _system(rec)
    if isinstance(system, dict):
        return system
    ours = stability_derivatives(system, system.solve_full(), math.radians(rec["alpha_deg"]),
                                 math.radians(rec["beta_deg"]))  # fmt: skip
    worst: dict[str, tuple[float, str]] = {}
    exact_worst = (0.0, "")
    for key, want in rec["st"].items():
        col = _st_column(key)
        if col is None:
            continue
        e = _excess(ours[key], want, REL_ST, ABS_ST)
        if e >= worst.get(col, (-1.0, ""))[0]:
            worst[col] = (e, key)
        if col == "d" and not key.startswith("CDd"):  # ST's printed control rows
            e_x = _excess(ours["exact"][key], want, REL_ST, ABS_ST)
            exact_worst = max(exact_worst, (e_x, key))
    ok = all(w[0] <= 1.0 for w in worst.values())
    return {"deck": name, "status": "agrees" if ok else "differs", "panels": system.n,
            "controls": len(ours["controls"]), "worst": worst,
            "exact_controls": exact_worst}  # fmt: skip


def main_st(path: Path, markdown: bool, as_json: bool) -> int:
    """The ``--st`` comparison's table (module docstring)."""
    rows = [compare_st(r) for r in json.loads(path.read_text())["decks"]]
    if as_json:
        print(json.dumps(rows, indent=1))
        return 0
    cols = [*ST_COLUMNS, "Xnp"]
    if markdown:
        print("| deck | panels | controls | " + " | ".join(cols) + " | controls, exact |")
        print("|---" * (len(cols) + 4) + "|")
    for r in rows:
        if "worst" not in r:
            print(f"| {r['deck']} | {r['status']}: {r['detail'][:90]} |" if markdown
                  else f"{r['deck']}: {r['status']}: {r['detail'][:120]}")  # fmt: skip
            continue
        cells = [f"{r['worst'][c][0]:.1e}" if c in r["worst"] else "—" for c in cols]
        ex = r["exact_controls"]
        exact = f"{ex[0]:.2g} ({ex[1]})" if ex[1] else "—"
        if markdown:
            print(f"| {r['deck']} | {r['panels']} | {r['controls']} | " + " | ".join(cells)
                  + f" | {exact} |")  # fmt: skip
        else:
            print(f"{r['deck']:22s} {r['status']:8s} n={r['panels']:5d} "
                  + " ".join(f"{c}={v}" for c, v in zip(cols, cells, strict=True))
                  + f"  exact d: {exact}")  # fmt: skip
    n_ok = sum(r["status"] == "agrees" for r in rows)
    print(f"\n{n_ok} of {len(rows)} decks agree with AVL's ST within 1e-3", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("survey", type=Path, help="JSON from make_avl_reference.py --decks")
    p.add_argument("--st", action="store_true",
                   help="the input is avl_st_reference.py --decks output: compare ST")  # fmt: skip
    p.add_argument("--markdown", action="store_true", help="print the README's table")
    p.add_argument("--json", action="store_true", help="print the rows as JSON")
    a = p.parse_args(argv)
    if a.st:
        return main_st(a.survey, a.markdown, a.json)
    rows = [compare_deck(r) for r in json.loads(a.survey.read_text())["decks"]]
    if a.json:
        print(json.dumps(rows, indent=1))
        return 0
    keys = list(COMPARED)
    if a.markdown:
        print("| deck | panels | cases | " + " | ".join(keys) + " | ST (× tol.) | |")
        print("|---" * (len(keys) + 5) + "|")
    for r in rows:
        if "max_rel" not in r:
            line = f"{r['deck']}: {r['status']}: {r['detail'][:120]}"
            print(f"| {r['deck']} | | | {r['status']}: {r['detail'][:90]} |" if a.markdown
                  else line)  # fmt: skip
            continue
        cells = [f"{r['max_rel'][k]:.1e}" for k in keys]
        st = f"{r['st_excess']:.2f} ({r['st_worst']})" if r["st_worst"] else "—"
        if a.markdown:
            print(f"| {r['deck']} | {r['panels']} | {r['cases']} | " + " | ".join(cells)
                  + f" | {st} | {r['status']} |")  # fmt: skip
        else:
            print(f"{r['deck']:18s} {r['status']:8s} n={r['panels']:5d} "
                  + " ".join(f"{k}={c}" for k, c in zip(keys, cells, strict=True))
                  + f" ST={st}")  # fmt: skip
    n_ok = sum(r["status"] == "agrees" for r in rows)
    print(f"\n{n_ok} of {len(rows)} decks agree within tolerance", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
