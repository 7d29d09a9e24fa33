"""Generate the independent AVL 3.40 reference dataset ``tests/data/avl_reference.json``.

This script is NOT part of the package and does not import it.  It drives Mark Drela's
AVL through Python wrappers of the AVL Fortran on the geometry files in ``tests/data/``
and stores AVL's total forces and moments for a list of flight conditions, so the
regression tests can compare the package's VLM against AVL without AVL being installed.

Two AVL builds are used (both in the OptVL virtualenv ``/tmp/avlref``)::

    /tmp/avlref/bin/pip install optvl==2.5.0 pyavl-wrapper==1.8.1

* **pyavl-wrapper 1.8.1** (``import pyavl``, OptVL's predecessor) wraps **AVL 3.40**
  (its ``VERSION`` variable reads 3.40).  This is the reference: the ``avl`` block of every
  case comes from it, with AVL 3.40's defaults untouched (forces on the on-surface
  trailing legs included, Scully vortex core ``VRCORE = 0.25`` between components).
* **OptVL 2.5.0** (``import optvl``) is, despite its documentation, built on **AVL 3.52**
  (its ``VERSION`` variable reads 3.52).  AVL 3.5x changed two defaults that matter here:
  trailing-leg forces are off (``LTRFORCE = F``; this changes rolling/yawing moment and
  side force in sideslip, with rotation rates, and on asymmetric wings), and the
  vortex core between different COMPONENTs uses Leishman's r^4 form with
  ``max(VRCOREC*chord, VRCOREW*width)`` instead of the Scully form with
  ``max(0.25*chord, 0.5*width)`` (this changes everything for multi-component
  configurations).  It is run only as a cross-check, with the 3.40 values restored
  (``LTRFORCE = T``, ``VRCOREC = 0.25``, ``VRCOREW = 0.5``); the remaining difference is the
  core formula, so it should agree with AVL 3.40 to round-off on single-component
  geometries and not on ``wing_tail.avl``.  The largest relative difference per case is
  stored in ``crosscheck_optvl352``.

Run it from a working directory other than ``/tmp`` (both wrappers copy their shared
library into a temporary package under ``/tmp`` and refuse to import it if the working
directory is ``/tmp``: "tmp directory collision")::

    cd / && /tmp/avlref/bin/python /work/main/scripts/make_avl_reference.py

With ``--decks DECK.avl ... --out FILE.json`` it instead runs AVL on decks as published (in
each deck's folder) under the agreement conditions (``SURVEY``, each control at 5 deg and
the ST set at alpha 4); ``scripts/avl_agreement.py FILE.json`` compares the package with it.

Conventions of the stored data (all as AVL defines them):

* ``alpha_deg``, ``beta_deg``: angle of attack and sideslip, degrees.
* ``pb2v``, ``qc2v``, ``rb2v``: non-dimensional rotation rates p'b/2V, q'c/2V, r'b/2V in
  AVL's default STABILITY axes (AVL's OPER variables R, P, Y).  For information, the
  corresponding body-axis rates (standard axes: x forward, y right, z down) that AVL
  actually applied are stored in ``avl_body_rates``.
* ``controls``: control-variable deflections, degrees, by CONTROL name.
* ``avl``: CL, CD (near-field, inviscid), CDi (= CD here, no profile drag), CLff, CYff,
  CDff (Trefftz plane), CX, CY, CZ, Cl, Cm, Cn (body axes, X forward, Z down, as AVL's
  "CXtot ... Cntot" printout), Clp, Cnp (AVL's Cl'tot, Cn'tot: stability-axis roll and
  yaw moments) and e (span efficiency from the Trefftz plane).  Note that AVL's CD is the
  drag along the STABILITY x axis, -(CX cos(alpha) + CZ sin(alpha)), which in sideslip is
  not the force along the freestream; the latter is stored as ``avl_derived.CD_wind`` =
  -(CX cos(alpha) cos(beta) + CY sin(beta) + CZ sin(alpha) cos(beta)) (body axes).

Cases with an ``equivalent`` entry describe a damaged wing built as separate surfaces of
one COMPONENT; the package should reproduce the same numbers by running ``geometry`` of
the ``equivalent`` entry (relative to ``tests/data``) with ``remove_panels`` removed.

Each case sets every variable (alpha, beta, the three rates and every control) with a
"variable = value" constraint, so no value leaks from one case into the next; the state
AVL actually used is read back and checked.  One solver instance is made per geometry
and wrapper.
"""

from __future__ import annotations

import contextlib
import datetime
import importlib.metadata
import io
import json
import math
import os
import sys
import tempfile
from pathlib import Path

DATA = Path(__file__).resolve().parent.parent / "tests" / "data"
OUT = DATA / "avl_reference.json"
STAB_OUT = DATA / "avl_stability.json"

# stability-derivative cases (AVL's ST set): geometry, alpha (deg), beta (deg)
STAB_CASES = [
    ("bertin_wing.avl", 4.0, 0.0),
    ("tapered_camber.avl", 4.0, 3.0),
    ("aileron_wing.avl", 4.0, 0.0),
    ("wing_tail.avl", 3.0, 0.0),
    ("wing_tail.avl", 6.0, 4.0),
    ("ydup_translated.avl", 2.0, 0.0),
    ("ground_effect.avl", 4.0, 2.0),
    ("afile_wing.avl", 4.0, 0.0),
    ("body_wing.avl", 4.0, 3.0),
    ("cdcl_wing.avl", 4.0, 2.0),
    ("cdcl_wing.avl", 11.0, 0.0),
]
_STAB_KEYS = {"CL": "CL", "CD": "CD", "CY": "CY", "CR SA": "Cl", "CM": "Cm", "CN SA": "Cn"}
_STAB_VARS = {"alpha": "a", "beta": "b", "roll rate": "p", "pitch rate": "q", "yaw rate": "r"}


def _totals(ref, alpha: float, beta: float, controls: dict) -> dict:
    """AVL's totals (the ST axes' coefficients) at a condition with the given controls."""
    ref.run(dict(alpha=alpha, beta=beta, controls=controls))
    t = ref.s.get_case_total_data()
    return {k: float(t[k]) for k in _STAB_KEYS}


def _stability_at(ref, alpha: float, beta: float) -> dict:
    """AVL's ST set at a condition: its own derivatives, control derivatives per degree by
    central differences of its totals (±1 deg; quadratic in the deflection, so exact: the
    exact derivatives, not the linearisation AVL's ST prints, which
    scripts/avl_st_reference.py reads from the program), and Xnp = Xref - Cref Cma/CLa."""
    s = ref.s
    ref.run(dict(alpha=alpha, beta=beta))
    d = s.get_case_stab_derivs()
    out = {}
    for key, name in _STAB_KEYS.items():
        for var, suffix in _STAB_VARS.items():
            out[f"{name}{suffix}"] = float(d[key][var])
    for k, cname in enumerate(ref.controls, start=1):
        up = _totals(ref, alpha, beta, {cname: 1.0})
        dn = _totals(ref, alpha, beta, {cname: -1.0})
        for key, name in _STAB_KEYS.items():
            out[f"{name}d{k}"] = (up[key] - dn[key]) / 2.0
    xref = float(s.get_avl_fort_arr("CASE_R", "XYZREF")[0])
    cref = float(s.get_reference_data()["Cref"])
    out["Xnp"] = xref - cref * out["Cma"] / out["CLa"]
    return out


def stability_reference() -> list[dict]:
    """AVL 3.40's stability derivatives at each STAB_CASES condition (:func:`_stability_at`)."""
    out = []
    for geometry, alpha, beta in STAB_CASES:
        path = (DATA / geometry).resolve()
        with _CaptureFd1(), contextlib.chdir(path.parent):
            ref = Avl340(path)
            rec = {"geometry": geometry, "alpha_deg": alpha, "beta_deg": beta}
            rec["avl"] = _stability_at(ref, alpha, beta)
            rec["controls"] = list(ref.controls)
        out.append(rec)
        del ref
    return out


# the conditions of a deck survey (--decks): the acceptance set of AVL agreement
SURVEY = [
    dict(alpha=0.0),
    dict(alpha=4.0),
    dict(alpha=8.0),
    dict(alpha=4.0, beta=5.0),
    dict(alpha=4.0, p=0.05),
    dict(alpha=4.0, q=0.05),
    dict(alpha=4.0, r=0.05),
]


def deck_survey(decks: list[Path], out: Path) -> int:
    """AVL 3.40 on decks as published (run in each deck's folder, as a user would): the
    SURVEY conditions, each control at 5 deg at alpha 4, and the ST set at alpha 4. A deck
    AVL itself cannot run is recorded with its error. Writes ``out`` (JSON)."""
    records = []
    for deck in decks:
        path = deck.resolve()
        rec: dict = {"deck": str(path), "cases": []}
        try:
            with _CaptureFd1() as cap, contextlib.chdir(path.parent):
                ref = Avl340(path)
                conds = SURVEY + [dict(alpha=4.0, controls={n: 5.0}) for n in ref.controls]
                for c in conds:
                    avl, _ = ref.run(c)
                    rec["cases"].append({
                        "name": _case_name(path.name, c),
                        "alpha_deg": float(c.get("alpha", 0.0)),
                        "beta_deg": float(c.get("beta", 0.0)),
                        "pb2v": float(c.get("p", 0.0)),
                        "qc2v": float(c.get("q", 0.0)),
                        "rb2v": float(c.get("r", 0.0)),
                        "controls": {k: float(v) for k, v in c.get("controls", {}).items()},
                        "avl": avl,
                        "avl_derived": {"CD_wind": _cd_wind(avl, c)},
                    })  # fmt: skip
                rec["stability"] = _stability_at(ref, 4.0, 0.0)
                rec["controls"] = list(ref.controls)
            rec["avl_messages"] = sorted(set(_suspicious(cap.text)))
            del ref
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - record what AVL could not do
            rec["avl_error"] = f"{type(exc).__name__}: {exc}"
        print(f"{path.name}: {len(rec['cases'])} cases" + (f" ({rec['avl_error']})"
              if "avl_error" in rec else ""))  # fmt: skip
        records.append(rec)
    ver = importlib.metadata.version
    doc = {
        "generator": f"AVL 3.40 via pyavl-wrapper {ver('pyavl-wrapper')} "
        f"(scripts/make_avl_reference.py --decks), {datetime.date.today().isoformat()}",
        "decks": records,
    }
    out.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


PAPER_WING = "../../aircraft/paper-wing.avl"

# A case is a dict with any of alpha, beta (deg), p, q, r (stability-axis pb/2V, qc/2V,
# rb/2V) and controls {name: deg}; its name is generated from them.
_STD = [
    dict(alpha=0.0),
    dict(alpha=4.0),
    dict(alpha=10.0),
    dict(alpha=4.0, beta=5.0),
    dict(alpha=0.0, p=0.05),
    dict(alpha=6.0, p=0.05),
    dict(alpha=3.0, q=0.05),
    dict(alpha=3.0, r=0.05),
]

# (geometry relative to tests/data, cases, equivalent-damage description or None)
CASES = [
    # the sanity-check case (AVL 3.40: CL = 0.47139529 at alpha 6)
    (PAPER_WING, [dict(alpha=6.0)], None),
    ("bertin_wing.avl", _STD, None),
    (
        "bertin_wing_fine.avl",
        [dict(alpha=4.0), dict(alpha=4.0, beta=5.0), dict(alpha=6.0, p=0.05)],
        None,
    ),
    ("tapered_camber.avl", _STD, None),
    (
        "surface_nspan.avl",
        [dict(alpha=4.0), dict(alpha=4.0, beta=5.0), dict(alpha=0.0, p=0.05)],
        None,
    ),
    (
        "aileron_wing.avl",
        [
            dict(alpha=4.0),
            dict(alpha=4.0, controls={"aileron": 10.0}),
            dict(alpha=4.0, beta=5.0),
            dict(alpha=6.0, p=0.05),
        ],
        None,
    ),
    (
        "wing_tail.avl",
        _STD[1:]
        + [
            dict(alpha=3.0, controls={"elevator": -5.0}),
            dict(alpha=3.0, beta=2.0, controls={"elevator": -5.0, "rudder": 5.0}),
        ],
        None,
    ),
    (
        "tip_loss_truncated.avl",
        [
            dict(alpha=4.0),
            dict(alpha=4.0, beta=5.0),
            dict(alpha=0.0, p=0.05),
            dict(alpha=3.0, r=0.05),
        ],
        {"geometry": PAPER_WING, "remove_panels": "186-200"},
    ),
    (
        "gap_truncated.avl",
        [
            dict(alpha=4.0),
            dict(alpha=4.0, beta=5.0),
            dict(alpha=6.0, p=0.05),
            dict(alpha=3.0, q=0.05),
        ],
        {"geometry": PAPER_WING, "remove_panels": "151-160"},
    ),
    # reader semantics (issue: AVL decks as people write them): surfaces without COMPONENT
    # lines (AVL gives each its own), YDUPLICATE about y = Ydupl of the final coordinates
    # after SCALE/TRANSLATE, surface-level Nspan spaced on the unscaled section
    # coordinates, SECTION lines with Nspan = 0 and a closing END
    (
        "wing_tail_nocomp.avl",
        [dict(alpha=4.0), dict(alpha=4.0, beta=5.0), dict(alpha=3.0, controls={"elevator": -5.0})],
        None,
    ),
    (
        "ydup_translated.avl",
        [
            dict(alpha=4.0),
            dict(alpha=4.0, beta=5.0),
            dict(alpha=2.0, p=0.05),
            dict(alpha=3.0, r=0.05),
        ],
        None,
    ),
    (
        "scaled_nspan.avl",
        [dict(alpha=0.0), dict(alpha=4.0), dict(alpha=4.0, beta=5.0), dict(alpha=3.0, q=0.05)],
        None,
    ),
    # image planes: iYsym = 1 (doubled / zeroed half loads, also in asymmetric conditions),
    # iYsym = -1, iZsym = 1 (ground), iZsym = -1 with iYsym = 1; CDp in the totals
    (
        "ysym_half.avl",
        [
            dict(alpha=0.0),
            dict(alpha=4.0),
            dict(alpha=3.0, q=0.05),
            dict(alpha=4.0, beta=5.0),
            dict(alpha=4.0, p=0.05),
            dict(alpha=4.0, r=0.05),
        ],
        None,
    ),
    (
        "ground_effect.avl",
        [
            dict(alpha=0.0),
            dict(alpha=4.0),
            dict(alpha=8.0),
            dict(alpha=4.0, beta=5.0),
            dict(alpha=4.0, p=0.05),
            dict(alpha=4.0, q=0.05),
            dict(alpha=4.0, r=0.05),
            dict(alpha=4.0, controls={"aileron": 5.0, "elevator": -3.0, "rudder": 4.0}),
        ],
        None,
    ),
    (
        "images_yz.avl",
        [dict(alpha=4.0), dict(alpha=4.0, beta=5.0), dict(alpha=4.0, q=0.05)],
        None,
    ),
    (
        "antisym_half.avl",
        [dict(alpha=4.0), dict(alpha=4.0, p=0.05), dict(alpha=4.0, controls={"aileron": 5.0})],
        None,
    ),
    # CLAF: the control points moved within each chordwise element
    (
        "claf_wing.avl",
        [dict(alpha=0.0), dict(alpha=4.0), dict(alpha=4.0, beta=5.0), dict(alpha=2.0, p=0.05)],
        None,
    ),
    # NACA x/c ranges on the keyword line
    ("naca_range.avl", [dict(alpha=0.0), dict(alpha=4.0), dict(alpha=2.0, p=0.05)], None),
    # DESIGN lines (the variables at 0: AVL's default)
    ("design_wing.avl", [dict(alpha=4.0), dict(alpha=4.0, beta=5.0)], None),
    # NOLOAD (loads out of the totals, wake in) and NOALBE (no freestream in the BC)
    (
        "noload_noalbe.avl",
        [
            dict(alpha=4.0),
            dict(alpha=4.0, beta=5.0),
            dict(alpha=2.0, p=0.05),
            dict(alpha=3.0, q=0.05),
        ],
        None,
    ),
    # NOWAKE: zero net strip circulation instead of the trailing-edge condition
    (
        "nowake_body.avl",
        [dict(alpha=4.0), dict(alpha=4.0, beta=5.0), dict(alpha=2.0, r=0.05)],
        None,
    ),
    # camber lines from airfoil coordinates: AFILE (a named Selig file, a clockwise file
    # without a name with an x/c range, a quoted name with a blank), AIRFOIL inline
    (
        "afile_wing.avl",
        [
            dict(alpha=0.0),
            dict(alpha=4.0),
            dict(alpha=4.0, beta=5.0),
            dict(alpha=2.0, p=0.05),
            dict(alpha=3.0, controls={"aileron": 5.0, "elevator": -4.0}),
        ],
        None,
    ),
    # CDCL profile-drag polars (surface-level and per section, a section without one),
    # with CL beyond both stall points at alpha -8 and 12 deg
    (
        "cdcl_wing.avl",
        [
            dict(alpha=-8.0),
            dict(alpha=0.0),
            dict(alpha=4.0),
            dict(alpha=12.0),
            dict(alpha=4.0, beta=5.0),
            dict(alpha=4.0, p=0.05),
            dict(alpha=4.0, q=0.05),
            dict(alpha=4.0, r=0.05),
            dict(alpha=4.0, controls={"aileron": 5.0}),
        ],
        None,
    ),
    # bodies (BODY + BFILE: source/doublet lines), a YDUPLICATE'd pair, SCALE, TRANSLATE,
    # Mach 0.3; and with both image planes (the bodies' images)
    (
        "body_wing.avl",
        [
            dict(alpha=0.0),
            dict(alpha=4.0),
            dict(alpha=8.0),
            dict(alpha=4.0, beta=5.0),
            dict(alpha=4.0, p=0.05),
            dict(alpha=4.0, q=0.05),
            dict(alpha=4.0, r=0.05),
            dict(alpha=4.0, controls={"aileron": 5.0, "elevator": -3.0}),
        ],
        None,
    ),
    (
        "body_images.avl",
        [dict(alpha=4.0), dict(alpha=4.0, beta=5.0), dict(alpha=4.0, q=0.05)],
        None,
    ),
    # damaged geometries as the package writes them (testbed write-avl --tip-loss /
    # --remove-panels): truncated and split surfaces, compared with panel removal
    (
        "paper_tip_written.avl",
        [dict(alpha=4.0), dict(alpha=4.0, beta=5.0), dict(alpha=2.0, p=0.05)],
        None,
    ),
    (
        "transport_gap_written.avl",
        [
            dict(alpha=4.0),
            dict(alpha=4.0, beta=5.0),
            dict(alpha=3.0, controls={"aileron": 5.0, "elevator": -3.0}),
        ],
        None,
    ),
    # the transport's TOML geometry as the package writes it (testbed.vlm.avl_writer): AVL
    # reads the written deck; the tests compare it with the package on the TOML file
    (
        "transport_written.avl",
        [
            dict(alpha=4.0),
            dict(alpha=4.0, beta=5.0),
            dict(alpha=3.0, controls={"aileron": 5.0, "elevator": -3.0}),
            dict(alpha=2.0, p=0.05),
        ],
        None,
    ),
]

KEYS = (
    "CL",
    "CD",
    "CDi",
    "CLff",
    "CYff",
    "CDff",
    "CX",
    "CY",
    "CZ",
    "Cl",
    "Cm",
    "Cn",
    "Clp",
    "Cnp",
    "e",
)

# restored AVL 3.40 defaults for the OptVL (AVL 3.52) cross-check
AVL340_SETTINGS_FOR_352 = {"LTRFORCE": True, "VRCOREC": 0.25, "VRCOREW": 0.5}


class _CaptureFd1:
    """Capture what the Fortran library (and Python) writes to file descriptor 1."""

    def __enter__(self):
        sys.stdout.flush()
        self._tmp = tempfile.TemporaryFile(mode="w+b")
        self._saved = os.dup(1)
        os.dup2(self._tmp.fileno(), 1)
        self._py = contextlib.redirect_stdout(io.StringIO())
        self._buf = self._py.__enter__()
        return self

    def __exit__(self, *exc):
        self._py.__exit__(*exc)
        sys.stdout.flush()
        os.dup2(self._saved, 1)
        os.close(self._saved)
        self._tmp.seek(0)
        self.text = self._tmp.read().decode("utf-8", "replace") + self._buf.getvalue()
        self._tmp.close()
        return False


def _suspicious(text: str) -> list[str]:
    keys = ("warn", "error", "***", "singular", "not converged", "fail", "not found")
    ignore = ("pyavl is deprecated",)
    return [
        ln.strip()
        for ln in text.splitlines()
        if any(k in ln.lower() for k in keys) and not any(k in ln.lower() for k in ignore)
    ]


def _case_name(geometry: str, c: dict) -> str:
    parts = [f"a{c.get('alpha', 0.0):g}"]
    if c.get("beta"):
        parts.append(f"b{c['beta']:g}")
    for k in ("p", "q", "r"):
        if c.get(k):
            parts.append(f"{k}{c[k]:g}")
    for n, v in sorted(c.get("controls", {}).items()):
        parts.append(f"{n}{v:g}")
    return Path(geometry).stem + "_" + "_".join(parts)


def _check_state(tag, get, bref, cref, c, controls, delcon):
    """Read back the state AVL used; return standard body-axis rates (x fwd, z down)."""
    alfa, beta = float(get("ALFA")), float(get("BETA"))
    assert abs(math.degrees(alfa) - c.get("alpha", 0.0)) < 1e-9, (tag, c, alfa)
    assert abs(math.degrees(beta) - c.get("beta", 0.0)) < 1e-9, (tag, c, beta)
    w = [float(v) for v in get("WROT")]
    ca, sa = math.cos(alfa), math.sin(alfa)
    # AVL geometry axes are x aft, y right, z up: standard body rates are (-w1, w2, -w3)
    p, q, r = -w[0], w[1], -w[2]
    assert abs((p * ca + r * sa) * bref / 2 - c.get("p", 0.0)) < 1e-7, (tag, c, w)
    assert abs(q * cref / 2 - c.get("q", 0.0)) < 1e-7, (tag, c, w)
    assert abs((r * ca - p * sa) * bref / 2 - c.get("r", 0.0)) < 1e-7, (tag, c, w)
    for name in controls:
        want = c.get("controls", {}).get(name, 0.0)
        assert abs(float(delcon[name]) - want) < 1e-6, (tag, name, delcon)
    return {"pb2v": p * bref / 2, "qc2v": q * cref / 2, "rb2v": r * bref / 2}


class Avl340:
    """AVL 3.40 through pyavl-wrapper (pyAVL)."""

    name = "AVL 3.40 via pyavl-wrapper"

    def __init__(self, path: Path):
        import pyavl  # noqa: PLC0415  (prints a deprecation notice on import)

        self.s = pyavl.AVLSolver(geo_file=str(path), debug=False)
        version = float(self.s.get_avl_fort_arr("CASE_R", "VERSION"))
        assert abs(version - 3.40) < 1e-4, version
        # AVL 3.40 defaults, asserted rather than set
        assert bool(self.s.get_avl_fort_arr("PLOT_L", "LTRFORCE")), "expected LTRFORCE = T"
        assert abs(float(self.s.get_avl_fort_arr("CASE_R", "VRCORE")) - 0.25) < 1e-7
        assert bool(self.s.get_avl_fort_arr("CASE_L", "LSA_RATES"))
        self.controls = list(self.s.get_control_names())
        ref = self.s.get_reference_data()
        self.bref, self.cref = float(ref["Bref"]), float(ref["Cref"])

    def run(self, c: dict) -> tuple[dict, dict]:
        s = self.s
        s.add_constraint("alpha", float(c.get("alpha", 0.0)))
        s.add_constraint("beta", float(c.get("beta", 0.0)))
        s.add_constraint("roll rate", float(c.get("p", 0.0)))
        s.add_constraint("pitch rate", float(c.get("q", 0.0)))
        s.add_constraint("yaw rate", float(c.get("r", 0.0)))
        for n in self.controls:
            s.add_constraint(n, float(c.get("controls", {}).get(n, 0.0)))
        s.execute_run()

        def g(v):
            return s.get_avl_fort_arr("CASE_R", v)

        rates = _check_state(
            "avl340", g, self.bref, self.cref, c, self.controls, s.get_control_deflections()
        )
        f = lambda v: float(g(v))  # noqa: E731
        # AVL 3.40 keeps CXTOT..CNTOT in its geometry axes (x aft, y right, z up);
        # its printout (and OptVL's CXBAX..CNBAX) flip x and z to X forward, Z down.
        out = {
            "CL": f("CLTOT"),
            "CD": f("CDTOT"),
            "CDi": f("CDTOT") - f("CDVTOT"),
            "CLff": f("CLFF"),
            "CYff": f("CYFF"),
            "CDff": f("CDFF"),
            "CX": -f("CXTOT"),
            "CY": f("CYTOT"),
            "CZ": -f("CZTOT"),
            "Cl": -f("CRTOT"),
            "Cm": f("CMTOT"),
            "Cn": -f("CNTOT"),
            "Clp": f("CRSAX"),
            "Cnp": f("CNSAX"),
            "e": f("SPANEF"),
        }
        return out, rates


class Optvl352:
    """AVL 3.52 through OptVL, with AVL 3.40's LTRFORCE and core sizes restored."""

    name = "AVL 3.52 via OptVL"

    def __init__(self, path: Path):
        import optvl  # noqa: PLC0415

        self.s = optvl.OVLSolver(geo_file=str(path), debug=False)
        self.s.set_avl_fort_arr("PLOT_L", "LTRFORCE", AVL340_SETTINGS_FOR_352["LTRFORCE"])
        self.s.set_avl_fort_arr("CASE_R", "VRCOREC", AVL340_SETTINGS_FOR_352["VRCOREC"])
        self.s.set_avl_fort_arr("CASE_R", "VRCOREW", AVL340_SETTINGS_FOR_352["VRCOREW"])
        self.controls = list(self.s.get_control_names())
        ref = self.s.get_reference_data()
        self.bref, self.cref = float(ref["Bref"]), float(ref["Cref"])

    def run(self, c: dict) -> tuple[dict, dict]:
        s = self.s
        s.set_constraint("alpha", None, float(c.get("alpha", 0.0)))
        s.set_constraint("beta", None, float(c.get("beta", 0.0)))
        s.set_constraint("roll rate", None, float(c.get("p", 0.0)))
        s.set_constraint("pitch rate", None, float(c.get("q", 0.0)))
        s.set_constraint("yaw rate", None, float(c.get("r", 0.0)))
        for n in self.controls:
            s.set_constraint(n, None, float(c.get("controls", {}).get(n, 0.0)))
        s.execute_run()
        rates = _check_state(
            "optvl352",
            lambda v: s.get_avl_fort_arr("CASE_R", v),
            self.bref,
            self.cref,
            c,
            self.controls,
            s.get_control_deflections(),
        )
        f = s.get_total_forces()
        names = {"Clp": "Cl'", "Cnp": "Cn'"}
        return {k: float(f[names.get(k, k)]) for k in KEYS}, rates


def _cd_wind(f: dict, c: dict) -> float:
    """Drag along the freestream from AVL's body-axis forces (x forward, y right, z down)."""
    a, b = math.radians(c.get("alpha", 0.0)), math.radians(c.get("beta", 0.0))
    return -(
        f["CX"] * math.cos(a) * math.cos(b)
        + f["CY"] * math.sin(b)
        + f["CZ"] * math.sin(a) * math.cos(b)
    )


def _max_rel(a: dict, b: dict) -> tuple[float, str]:
    worst, key = 0.0, ""
    for k in KEYS:
        d = abs(a[k] - b[k])
        scale = abs(a[k])
        rel = d / scale if scale > 1e-6 else d / 1e-6  # near-zero values: absolute / 1e-6
        if rel > worst:
            worst, key = rel, k
    return worst, key


def main() -> int:
    try:
        import optvl  # noqa: F401, PLC0415

        have_optvl = True
    except ImportError:
        have_optvl = False
    cases, messages = [], {}
    for geometry, clist, equivalent in CASES:
        path = (DATA / geometry).resolve()
        # AVL opens airfoil and body files relative to its working directory: the deck's
        with _CaptureFd1() as cap, contextlib.chdir(path.parent):
            ref = Avl340(path)
            chk = Optvl352(path) if have_optvl else None
        msgs = _suspicious(cap.text)
        if any("not found" in m.lower() for m in msgs):  # AVL would fly a flat plate
            raise SystemExit(f"{geometry}: AVL did not find a file: {msgs}")
        for c in clist:
            unknown = set(c.get("controls", {})) - set(ref.controls)
            if unknown:
                raise SystemExit(
                    f"{geometry}: unknown control(s) {sorted(unknown)}; have {ref.controls}"
                )
            with _CaptureFd1() as cap:
                avl, rates = ref.run(c)
                other = chk.run(c)[0] if chk else None
            msgs += _suspicious(cap.text)
            rec = {
                "name": _case_name(geometry, c),
                "geometry": geometry,
                "alpha_deg": float(c.get("alpha", 0.0)),
                "beta_deg": float(c.get("beta", 0.0)),
                "pb2v": float(c.get("p", 0.0)),
                "qc2v": float(c.get("q", 0.0)),
                "rb2v": float(c.get("r", 0.0)),
                "rate_axes": "stability",
                "controls": {k: float(v) for k, v in c.get("controls", {}).items()},
                "avl": avl,
                "avl_derived": {"CD_wind": _cd_wind(avl, c)},
                "avl_body_rates": rates,
            }
            if equivalent is not None:
                rec["equivalent"] = dict(equivalent)
            if other is not None:
                worst, key = _max_rel(avl, other)
                rec["crosscheck_optvl352"] = {"max_rel_diff": worst, "worst": key}
            cases.append(rec)
        if msgs:
            messages[geometry] = sorted(set(msgs))
        del ref, chk
    names = [c["name"] for c in cases]
    assert len(names) == len(set(names)), "duplicate case names"
    ver = importlib.metadata.version
    doc = {
        "generator": f"AVL 3.40 via pyavl-wrapper {ver('pyavl-wrapper')} "
        f"(scripts/make_avl_reference.py), {datetime.date.today().isoformat()}",
        "crosscheck": (
            f"AVL 3.52 via OptVL {ver('optvl')} with AVL 3.40 settings {AVL340_SETTINGS_FOR_352} "
            "(its vortex-core formula between components differs from 3.40)"
            if have_optvl
            else "none"
        ),
        "notes": "Rates pb2v/qc2v/rb2v are AVL's stability-axis p'b/2V, q'c/2V, r'b/2V. "
        "avl: CX,CY,CZ,Cl,Cm,Cn body axes (X forward, Z down); Clp, Cnp = AVL Cl', Cn' "
        "(stability axes); CD = CDi near-field drag along the stability x axis "
        "(avl_derived.CD_wind: along the freestream); CLff, CYff, CDff, e from the Trefftz plane. "
        "AVL 3.40 defaults: trailing-leg forces on, vortex core 0.25 (Scully) between "
        "components. Geometry paths are relative to tests/data.",
        "avl_messages": messages,
        "cases": cases,
    }
    OUT.write_text(json.dumps(doc, indent=1) + "\n")
    STAB_OUT.write_text(json.dumps({"generator": doc["generator"], "cases":
                                    stability_reference()}, indent=1) + "\n")  # fmt: skip
    print(f"wrote {OUT} ({len(cases)} cases)")
    if have_optvl:
        print("cross-check against AVL 3.52 (OptVL) with 3.40 settings, max relative difference:")
        for c in cases:
            x = c["crosscheck_optvl352"]
            print(f"  {c['name']:45s} {x['max_rel_diff']:9.2e}  ({x['worst']})")
    if messages:
        print("AVL messages:", json.dumps(messages, indent=1))
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--decks":
        # --decks DECK.avl ... --out FILE.json: a survey of decks as published
        args = sys.argv[2:]
        if "--out" not in args or args.index("--out") + 1 >= len(args):
            raise SystemExit("usage: make_avl_reference.py --decks DECK.avl ... --out FILE.json")
        k = args.index("--out")
        sys.exit(deck_survey([Path(a) for a in args[:k] + args[k + 2 :]], Path(args[k + 1])))
    sys.exit(main())
