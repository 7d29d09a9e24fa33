"""Accuracy study of the paper's differential VLM against a fresh full solve.

For four damage cases on the built-in 200-panel wing — the paper's tip case (ids 186-200),
the paper's hole (153,157-159,162-164,168), a 20 % tip loss of the right semispan
(4 strips, ids 181-200) and a two-strip full-chord gap (ids 151-160) — and for
k = 1..5 neighbourhood rings and 0, 1, 3, 10 smoothing sweeps, it reports the relative error
of ``dvlm`` against ``full``:

* for the total coefficients CL, CD, CY, Cl, Cm, Cn: |dvlm − full| / |full|;
* for the *damage increment* Δ = damaged − undamaged (what the estimators need):
  |Δ_dvlm − Δ_full| / |Δ_full| (for CY, Cl, Cn the undamaged value is zero, so the two
  coincide).

and the largest relative difference of ``exact`` against ``full`` over all coefficients.
Flight condition: α = 6°, β = 0 (``--alpha``, ``--beta`` to change). Output: a Markdown
table per case (``--json`` for machine-readable output).

    python scripts/dvlm_accuracy.py [--json] [--alpha 6] [--beta 0]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from testbed.damage.descriptions import Hole, PanelSet, ResolvedDamage, TipLoss
from testbed.damage.dvlm import damaged_basis
from testbed.damage.neighbourhood import neighbourhood
from testbed.vlm.lattice import build_lattice
from testbed.vlm.readers import load_geometry
from testbed.vlm.system import FlightCondition, VLMSystem

WING = Path(__file__).resolve().parents[1] / "aircraft" / "paper-wing.toml"
KEYS = ("CL", "CD", "CY", "Cl", "Cm", "Cn")
CASES = {
    "paper tip (186-200)": TipLoss("Wing", "right", strips=3),
    "paper hole (8 panels)": Hole("Wing", "right", centre_strip=12.5, centre_chord=3, size=1.5),
    "20% tip loss (181-200)": TipLoss("Wing", "right", span_fraction=0.2),
    "full-chord gap (151-160)": PanelSet(tuple(range(151, 161))),
}
RINGS = (1, 2, 3, 4, 5)
SWEEPS = (0, 1, 3, 10)


def study(alpha_deg: float, beta_deg: float) -> dict:
    system = VLMSystem(build_lattice(load_geometry(WING)))
    fc = FlightCondition(alpha=math.radians(alpha_deg), beta=math.radians(beta_deg))
    clean = system.coefficients(system.solve_full(), fc).as_dict()
    out = {"alpha_deg": alpha_deg, "beta_deg": beta_deg, "cases": []}
    for name, damage in CASES.items():
        d = damage.resolve(system.lattice)
        keep = system.keep_mask(d.removed)
        full = system.coefficients(damaged_basis(system, keep, "full"), fc).as_dict()
        exact = system.coefficients(damaged_basis(system, keep, "exact"), fc).as_dict()
        exact_err = max(abs(exact[k] - full[k]) / max(abs(full[k]), 1e-300) for k in KEYS)
        rows = []
        for rings in RINGS:
            for sweeps in SWEEPS:
                b = damaged_basis(system, keep, "dvlm", rings=rings, sweeps=sweeps)
                c = system.coefficients(b, fc).as_dict()
                total = {k: abs(c[k] - full[k]) / abs(full[k]) for k in KEYS}
                incr = {
                    k: abs((c[k] - clean[k]) - (full[k] - clean[k])) / abs(full[k] - clean[k])
                    for k in KEYS
                }
                rows.append(
                    {
                        "rings": rings,
                        "sweeps": sweeps,
                        "n_group3": _group3_size(system, d, rings),
                        "total": total,
                        "increment": incr,
                    }
                )
        out["cases"].append(
            {
                "name": name,
                "n_removed": d.size,
                "exact_vs_full_max_rel": exact_err,
                "full": full,
                "clean": clean,
                "rows": rows,
            }
        )
    return out


def _group3_size(system: VLMSystem, d: ResolvedDamage, rings: int) -> int:
    removed = np.zeros(system.n, dtype=bool)
    removed[d.removed] = True
    return int(neighbourhood(system.lattice, removed, rings).sum())


def markdown(res: dict) -> str:
    lines = [f"DVLM vs full VLM, alpha = {res['alpha_deg']:g} deg, beta = {res['beta_deg']:g} deg"]
    for case in res["cases"]:
        lines += [
            "",
            f"**{case['name']}** — {case['n_removed']} panels removed; "
            f"exact vs full: max relative difference {case['exact_vs_full_max_rel']:.1e}",
            "",
            "| rings | group 3 | sweeps | "
            + " | ".join(f"{k} total" for k in ("CL", "Cm"))
            + " | "
            + " | ".join(f"Δ{k}" for k in KEYS)
            + " |",
            "|" + "---|" * (3 + 2 + len(KEYS)),
        ]
        for r in case["rows"]:
            tot = " | ".join(f"{100 * r['total'][k]:.2f} %" for k in ("CL", "Cm"))
            inc = " | ".join(f"{100 * r['increment'][k]:.1f} %" for k in KEYS)
            lines.append(f"| {r['rings']} | {r['n_group3']} | {r['sweeps']} | {tot} | {inc} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--alpha", type=float, default=6.0)
    ap.add_argument("--beta", type=float, default=0.0)
    args = ap.parse_args()
    res = study(args.alpha, args.beta)
    print(json.dumps(res, indent=1) if args.json else markdown(res))


if __name__ == "__main__":
    main()
