"""Reader for AVL 3.40 ``.avl`` decks (docs/file-formats.md; the keyword table: README).

The header (title; Mach; iYsym iZsym Zsym — AVL's image planes; Sref Cref Bref; Xref Yref
Zref; an optional CDp), comments (``#`` and ``!``, whole-line or trailing), numbers
separated by blanks or commas, and every keyword AVL 3.40 reads, matched on its first four
letters, case-insensitive, as AVL does:

* SURFACE with YDUPLICATE, SCALE, TRANSLATE, ANGLE, COMPONENT/INDEX, NOWAKE, NOALBE,
  NOLOAD and a surface-level CDCL; SECTION with NACA, AIRFOIL, AFILE (camber lines built
  as AVL builds them: testbed.vlm.airfoil), CLAF, CDCL, DESIGN and CONTROL;
* BODY with YDUPLICATE, SCALE, TRANSLATE and BFILE (slender bodies: testbed.vlm.body);
* END (ignored, as AVL).

AVL's semantics, each checked against AVL 3.40 output (tests/test_avl_reference.py): a
surface without COMPONENT is its own component (its number as AVL counts surfaces, images
included); YDUPLICATE mirrors about y = Ydupl in the final coordinates; a surface-level
Nspan is spaced on the unscaled sections; Nspan = 0 (SECTION or SURFACE) means "not
given"; SCALE, TRANSLATE and ANGLE apply to the whole surface wherever they appear in it
(positions scale·xyz + translate, chords × the x factor, ANGLE added to every incidence); a
zero hinge vector takes AVL's own arithmetic (below). Airfoil and body files resolve
against the deck's folder.

Refused with an error naming the file and line, never silently defaulted (where AVL goes
on, with a note or without): a missing airfoil or body file (AVL: a flat plate, no body;
``missing_airfoils="zero-camber"`` confirms AVL's flat section for a missing airfoil file,
below),
BSEC (read and never used by AVL 3.40), ANGLE in a body (no effect in AVL), a body without
BFILE, YDUPLICATE 0.0 with iYsym ≠ 0 (AVL stops), a deck without surfaces, any word AVL
does not know (AVL skips the line), airfoil and body points that are not a contour
(testbed.vlm.airfoil.check_contour: repeated or scrambled points, ends away from the
trailing edge) and CDCL values beyond a section's (|CL| > 10, CD > 2).

A missing airfoil file in AVL 3.40 (ainput.f, the ``AFIL`` keyword: ``READBL`` cannot open
it, NBL = 0) prints "Airfoil file not found" and "Using default zero-camber airfoil": the
section's camber slopes are zero at 50 points, the same camber line as a section without
any airfoil line. ``read_avl(path, missing_airfoils="zero-camber")`` reads such a deck as
AVL does (docs/file-formats.md); the default, ``"error"``, refuses it. Only a file that is
not there falls back; a folder in its place or a file that is not a contour stays an error.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from testbed.common.errors import GeometryError, InputError
from testbed.common.textfile import read_text
from testbed.vlm.airfoil import (
    CamberTable,
    airfoil_file_table,
    camber_from_coordinates,
    check_contour,
    counter_clockwise,
    read_airfoil_file,
)
from testbed.vlm.body import body_nodes
from testbed.vlm.geometry import (
    Body,
    ControlDef,
    Geometry,
    Reference,
    Section,
    Surface,
    Symmetry,
    check_naca_code,
)

_SUPPORTED = {
    "SURF": "SURFACE",
    "YDUP": "YDUPLICATE",
    "SCAL": "SCALE",
    "TRAN": "TRANSLATE",
    "ANGL": "ANGLE",
    "COMP": "COMPONENT",
    "INDE": "INDEX",
    "SECT": "SECTION",
    "NACA": "NACA",
    "AFIL": "AFILE",
    "AIRF": "AIRFOIL",
    "CONT": "CONTROL",
    "CLAF": "CLAF",
    "DESI": "DESIGN",
    "NOLO": "NOLOAD",
    "NOAL": "NOALBE",
    "NOWA": "NOWAKE",
    "CDCL": "CDCL",
    "BODY": "BODY",
    "BFIL": "BFILE",
    "END": "END",
}
_REFUSED = {
    # AVL 3.40 reads BSEC lines into arrays its body model never uses
    "BSEC": "BSEC (body sections have no effect in AVL 3.40; give the body's shape with BFILE)",
}
# the SURFACE keywords that act on the last SECTION (an error before any)
_SECTION_KEYWORDS = ("NACA", "AFILE", "AIRFOIL", "CLAF", "DESIGN", "CONTROL")


@dataclass
class _Line:
    number: int
    text: str


@dataclass
class _SurfaceDraft:
    name: str
    line: int
    n_chord: int
    c_space: float
    n_span: int | None
    s_space: float | None
    y_duplicate: float | None = None
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    translate: tuple[float, float, float] = (0.0, 0.0, 0.0)
    angle: float = 0.0
    component: int = 1  # AVL's default: the surface's own number (set by the parser)
    load: bool = True  # NOLOAD clears it
    albe: bool = True  # NOALBE clears it
    wake: bool = True  # NOWAKE clears it
    polar: tuple[float, ...] | None = None  # a CDCL line before the first SECTION
    sections: list[dict] = field(default_factory=list)


# what an AFILE naming a file that is not there does (module docstring)
MISSING_AIRFOILS = ("error", "zero-camber")


def check_missing_airfoils(value: object) -> str:
    """``value`` if it is one of :data:`MISSING_AIRFOILS`, else an InputError naming them."""
    if value not in MISSING_AIRFOILS:
        choices = ", ".join(repr(m) for m in MISSING_AIRFOILS)
        raise InputError(f"missing_airfoils = {value!r}: expected one of {choices} (an "
                         "AFILE naming a file that is not there: an error, or AVL's "
                         "zero-camber section)")  # fmt: skip
    return str(value)


def read_avl(path: str | Path, missing_airfoils: str = "error") -> Geometry:
    """Read an AVL geometry file into a :class:`Geometry` (SI, radians; lengths as given).
    ``missing_airfoils``: "error" (default) or "zero-camber", AVL's flat section for an
    AFILE naming a file that is not there (module docstring)."""
    mode = check_missing_airfoils(missing_airfoils)
    path = Path(path)
    raw = read_text(path, GeometryError).splitlines()
    lines = []
    for i, text in enumerate(raw, start=1):
        cut = len(text)
        for ch in "#!":
            k = text.find(ch)
            if k >= 0:
                cut = min(cut, k)
        text = text[:cut].strip()
        if text:
            lines.append(_Line(i, text))
    return _Parser(path, lines, mode).parse()


MAX_POLAR_CL = 10.0  # |CL| of a CDCL point: beyond any section's lift
MAX_POLAR_CD = 2.0  # CD of a CDCL point: a flat plate normal to the flow


class _Parser:
    def __init__(self, path: Path, lines: list[_Line], missing_airfoils: str = "error"):
        self.path = path
        self.lines = lines
        self.missing_airfoils = missing_airfoils
        self.pos = 0
        self._airfoils: dict[tuple, CamberTable] = {}  # one table per file and x/c range

    # -- low-level helpers -------------------------------------------------------------
    def error(self, message: str, line: int | None) -> GeometryError:
        return GeometryError(message, self.path, line)

    def next_line(self, expected: str) -> _Line:
        if self.pos >= len(self.lines):
            last = self.lines[-1].number if self.lines else None
            raise self.error(f"unexpected end of file: expected {expected}", last)
        ln = self.lines[self.pos]
        self.pos += 1
        return ln

    def numbers(self, expected: str, n_min: int, n_max: int, names: str) -> tuple[list[float], int]:
        ln = self.next_line(f"{expected} ({names})")
        if _keyword(ln.text) is not None:
            raise self.error(f"expected {expected} ({names}), found keyword {ln.text!r}", ln.number)
        parts = ln.text.replace(",", " ").split()  # AVL reads commas as separators
        vals = []
        for p in parts[:n_max]:
            try:
                v = float(p)
            except ValueError:
                raise self.error(
                    f"{expected}: {p!r} is not a number (expected {names})", ln.number
                ) from None
            if not math.isfinite(v):
                raise self.error(f"{expected}: {p!r} is not finite (expected {names})", ln.number)
            vals.append(v)
        if len(vals) < n_min:
            raise self.error(
                f"{expected}: found {len(vals)} number(s), expected at least {n_min} ({names})",
                ln.number,
            )
        return vals, ln.number

    def integer(self, v: float, what: str, line: int) -> int:
        if v != int(v):
            raise self.error(f"{what} = {v}: expected a whole number", line)
        return int(v)

    # -- grammar ------------------------------------------------------------------------
    def parse(self) -> Geometry:
        if not self.lines:
            raise self.error("empty file: expected an AVL header (title line first)", None)
        title = self.next_line("title").text
        self._check_header_count()
        (mach,), _ = self.numbers("Mach line", 1, 1, "Mach")
        (iy, iz, zsym), sym_line = self.numbers("symmetry line", 3, 3, "iYsym iZsym Zsym")
        if iy not in (-1, 0, 1) or iz not in (-1, 0, 1):
            raise self.error(f"iYsym = {iy:g}, iZsym = {iz:g}: expected -1, 0 or 1 each (0 no "
                             "image, 1 a symmetry or ground plane, -1 antisymmetric)",
                             sym_line)  # fmt: skip
        symmetry = Symmetry(int(iy), int(iz), zsym)
        (sref, cref, bref), _ = self.numbers("reference line", 3, 3, "Sref Cref Bref")
        (xr, yr, zr), _ = self.numbers("reference point line", 3, 3, "Xref Yref Zref")
        cdp = 0.0
        if self.pos < len(self.lines) and _keyword(self.lines[self.pos].text) is None:
            (cdp,), _ = self.numbers("CDp line", 1, 1, "CDp")
        ref = Reference(sref, cref, bref, (xr, yr, zr), mach, cdp)
        surfaces = []
        bodies = []
        number = 1  # AVL's running surface number: a YDUPLICATE image counts as one
        while self.pos < len(self.lines):
            ln = self.next_line("a keyword")
            kw = _keyword(ln.text)
            if kw == "SURFACE":
                surfaces.append(self.surface(ln, number))
                number += 1 if surfaces[-1].y_duplicate is None else 2
            elif kw == "BODY":
                bodies.append(self.body(ln))
            elif kw == "END":
                continue  # AVL ignores it ("Line ... ignored: END")
            else:
                raise self._unexpected(ln, "SURFACE or BODY")
        if not surfaces:  # AVL runs a bodies-only deck; a lattice needs a surface
            raise self.error("no SURFACE found: expected at least one (a deck of bodies "
                             "alone is not supported)", self.lines[-1].number)  # fmt: skip
        if iy != 0:
            for surf in surfaces:
                if surf.y_duplicate == 0.0:  # AVL stops on it too
                    raise self.error(f"surface {surf.name!r} has YDUPLICATE 0.0 and the "
                                     f"header iYsym = {iy:g} (line {sym_line}): redundant "
                                     "y-symmetry; give one or the other", surf.line)  # fmt: skip
        return Geometry(title, ref, tuple(surfaces), source=str(self.path), symmetry=symmetry,
                        bodies=tuple(bodies))  # fmt: skip

    def _check_header_count(self) -> None:
        """The header has 4 lines of numbers after the title (Mach; iYsym iZsym Zsym; Sref
        Cref Bref; Xref Yref Zref) and an optional CDp line: name a missing one instead of
        reading the next line's numbers in its place."""
        rows = []
        for ln in self.lines[self.pos :]:
            if _keyword(ln.text) is not None:
                break
            rows.append(ln)
        if len(rows) >= 4:
            return
        counts = ", ".join(f"line {ln.number}: {len(ln.text.split())}" for ln in rows) or "none"
        if rows and len(rows[0].text.split()) >= 3:
            hint = "the Mach line seems to be missing"
        else:
            hint = "a header line is missing"
        last = rows[-1].number if rows else self.lines[self.pos - 1].number
        raise self.error(
            f"AVL header: {len(rows)} line(s) of numbers after the title, expected 4 (Mach; "
            f"iYsym iZsym Zsym; Sref Cref Bref; Xref Yref Zref) and an optional CDp line — "
            f"{hint} (numbers per line: {counts})",
            last,
        )

    def _unexpected(self, ln: _Line, where: str) -> GeometryError:
        key = ln.text.split()[0][:4].upper()
        if key in _REFUSED:
            return self.error(f"keyword {_REFUSED[key]} is not supported by this reader", ln.number)
        if _keyword(ln.text) is not None:
            return self.error(f"keyword {ln.text.split()[0]!r} is not allowed here", ln.number)
        return self.error(f"unknown keyword or stray line {ln.text!r}: expected {where}", ln.number)

    def _block_lines(self) -> Iterator[tuple[str | None, _Line]]:
        """The lines of the current SURFACE or BODY block with their keywords (None: a line
        of data), each consumed as it is given, up to the next SURFACE, BODY or END, which
        is left for the deck's own loop; a keyword's reader may consume its data lines
        between two of them."""
        while self.pos < len(self.lines):
            ln = self.lines[self.pos]
            kw = _keyword(ln.text)
            if kw in ("SURFACE", "BODY", "END"):
                return
            self.pos += 1
            yield kw, ln

    def surface(self, head: _Line, number: int) -> Surface:
        """One SURFACE block; ``number`` (1-based, in file order) is its component unless
        a COMPONENT line says otherwise — AVL's default, so surfaces without COMPONENT lines
        interact through the between-component vortex core."""
        draft = self._surface_head(head, number)
        for kw, ln in self._block_lines():
            if kw in _SECTION_KEYWORDS:
                self._section_keyword(draft, kw, ln)
            else:
                self._surface_keyword(draft, kw, ln)
        return _finish(draft)

    def _surface_head(self, head: _Line, number: int) -> _SurfaceDraft:
        """A SURFACE block's name and panelling lines (Nchord Cspace [Nspan Sspace]) as a
        draft, component ``number`` (:meth:`surface`)."""
        name = self.next_line("surface name").text
        vals, ln = self.numbers("surface panelling line", 2, 4, "Nchord Cspace [Nspan Sspace]")
        if len(vals) == 3:
            raise self.error("surface panelling: Nspan given without Sspace", ln)
        n_chord = self.integer(vals[0], "Nchord", ln)
        if n_chord < 1:
            raise self.error(f"Nchord = {n_chord}: expected >= 1", ln)
        n_span = s_space = None
        if len(vals) == 4:
            n_span = self.integer(vals[2], "Nspan", ln)
            if n_span < 0:
                raise self.error(f"Nspan = {n_span}: expected >= 0", ln)
            # AVL reads a surface Nspan of 0 as "not given": the sections' counts apply
            n_span, s_space = (None, None) if n_span == 0 else (n_span, vals[3])
        return _SurfaceDraft(name, head.number, n_chord, vals[1], n_span, s_space,
                             component=number)  # fmt: skip

    def _surface_keyword(self, draft: _SurfaceDraft, kw: str | None, ln: _Line) -> None:
        """A keyword of the surface as a whole (its line ``ln`` read, its data lines next)
        into ``draft``: transforms, ANGLE (deg), COMPONENT/INDEX, a SECTION, CDCL (the last
        section's, else the surface's), the NOLOAD/NOALBE/NOWAKE flags; an error for any
        other line."""
        if kw in ("YDUPLICATE", "SCALE", "TRANSLATE"):
            name, value = self.transform(kw)
            setattr(draft, "y_duplicate" if name == "ydup" else name, value)
        elif kw == "ANGLE":
            (a,), _ = self.numbers("ANGLE value", 1, 1, "dAinc (deg)")
            draft.angle = math.radians(a)
        elif kw in ("COMPONENT", "INDEX"):
            (c,), cl = self.numbers(f"{kw} value", 1, 1, "Lcomp")
            draft.component = self.integer(c, kw, cl)
        elif kw == "SECTION":
            draft.sections.append(self.section(ln))
            draft.sections[-1]["polar"] = draft.polar  # AVL: CLCDSEC = CLCDSRF
        elif kw == "CDCL":
            polar = self.polar()
            if draft.sections:
                draft.sections[-1]["polar"] = polar
            else:  # before any section: the surface's polar, copied to its sections
                draft.polar = polar
        elif kw == "NOLOAD":
            draft.load = False
        elif kw == "NOALBE":
            draft.albe = False
        elif kw == "NOWAKE":
            draft.wake = False
        else:
            raise self._unexpected(ln, "a SURFACE keyword")

    def _section_keyword(self, draft: _SurfaceDraft, kw: str, ln: _Line) -> None:
        """A keyword of _SECTION_KEYWORDS (its line ``ln`` read, its data lines next) into
        the draft's last section: the camber line (NACA, AFILE, AIRFOIL: the last one
        wins), CLAF, a DESIGN or CONTROL line; an error before any SECTION."""
        if not draft.sections:
            raise self.error(f"{kw} before any SECTION", ln.number)
        section = draft.sections[-1]
        if kw == "NACA":
            section["camber_range"] = self._chord_range(ln)
            section["camber"] = self._naca_code()
            section["camber_table"] = None  # the last airfoil line wins
        elif kw in ("AFILE", "AIRFOIL"):
            table = self.afile(ln) if kw == "AFILE" else self.airfoil(ln)
            section["camber_table"] = table
            section["camber"] = None
        elif kw == "CLAF":
            (claf,), cl = self.numbers("CLAF value", 1, 1, "CLaf (lift-slope factor)")
            if not 0.0 < claf < 2.0:  # AVL resets such a value to 1 with a message
                raise self.error(f"CLAF = {claf:g}: expected 0 < CLAF < 2 (the section's "
                                 "lift slope over 2π)", cl)  # fmt: skip
            section["claf"] = claf
        elif kw == "DESIGN":
            section["design"].append(self.design())
        else:  # CONTROL
            section["controls"].append(self.control())

    def _naca_code(self) -> str:
        """The 4-digit designation on the line after a NACA keyword line, checked."""
        code_ln = self.next_line("NACA designation")
        parts = code_ln.text.split()
        if len(parts) > 1:
            raise self.error(
                "NACA: give only the 4 digits on this line (an x/c range X1 X2 goes on "
                "the NACA keyword line, as in AVL 3.40)",
                code_ln.number,
            )
        return check_naca_code(parts[0], str(self.path), code_ln.number)

    def section(self, head: _Line) -> dict:
        v, ln = self.numbers("SECTION line", 5, 7, "Xle Yle Zle Chord Ainc [Nspan Sspace]")
        if len(v) == 6:
            raise self.error("SECTION: Nspan given without Sspace", ln)
        ns = ss = None
        if len(v) == 7:
            ns = self.integer(v[5], "Nspan", ln)
            if ns < 0:
                raise self.error(f"SECTION Nspan = {ns}: expected >= 0", ln)
            ss = v[6]
            if ns == 0:  # AVL reads Nspan = 0 as "not given" (the surface's count applies)
                ns = ss = None
        if not v[3] > 0:
            raise self.error(f"SECTION chord = {v[3]:g}: expected > 0", ln)
        return {
            "le": (v[0], v[1], v[2]),
            "chord": v[3],
            "incidence": math.radians(v[4]),
            "camber": None,
            "n_span": ns,
            "s_space": ss,
            "controls": [],
            "line": ln,
            "claf": 1.0,
            "camber_range": (0.0, 1.0),
            "design": [],
            "camber_table": None,
        }

    def _chord_range(self, ln: _Line) -> tuple[float, float]:
        """The optional x/c range X1 X2 after an airfoil keyword (AVL 3.40: on the keyword
        line; clipped to 0..1 as AVL does), (0, 1) without one."""
        parts = ln.text.split()[1:]
        if not parts:
            return (0.0, 1.0)
        try:
            x1, x2 = (float(p) for p in parts[:2]) if len(parts) >= 2 else (None, None)
        except ValueError:
            x1 = x2 = None
        if x1 is None or not (math.isfinite(x1) and math.isfinite(x2)):
            raise self.error(f"{parts[0]!r}…: expected an x/c range X1 X2 after the keyword",
                             ln.number)  # fmt: skip
        x1, x2 = max(0.0, x1), min(1.0, x2)
        if not x1 < x2:
            raise self.error(f"x/c range {x1:g} {x2:g}: expected 0 <= X1 < X2 <= 1", ln.number)
        return (x1, x2)

    def transform(self, kw: str) -> tuple[str, float | tuple[float, float, float]]:
        """The value line of a surface's or body's YDUPLICATE, SCALE or TRANSLATE, as
        ("ydup" | "scale" | "translate", value)."""
        if kw == "YDUPLICATE":
            (ydup,), _ = self.numbers("YDUPLICATE value", 1, 1, "Ydupl")
            return "ydup", ydup
        if kw == "SCALE":
            v, line = self.numbers("SCALE values", 3, 3, "Xscale Yscale Zscale")
            if not (0.0 < v[0] < 1e6 and all(0.0 <= f < 1e6 for f in v[1:])):
                raise self.error(f"SCALE {v[0]:g} {v[1]:g} {v[2]:g}: expected a positive "
                                 "x factor (it scales the chords) and y, z factors >= 0 "
                                 "(0 flattens the surface; a negative one would mirror "
                                 "it: use YDUPLICATE)", line)  # fmt: skip
            return "scale", (v[0], v[1], v[2])
        v, _ = self.numbers("TRANSLATE values", 3, 3, "dX dY dZ")
        return "translate", (v[0], v[1], v[2])

    def body(self, head: _Line) -> Body:
        """One BODY block: name, ``Nbody Bspace``, then YDUPLICATE, SCALE, TRANSLATE and the
        shape file (BFILE, resolved against the deck's folder; required — AVL drops a body
        without one)."""
        name = self.next_line("body name").text
        vals, ln = self.numbers("body panelling line", 2, 2, "Nbody Bspace")
        n_nodes = self.integer(vals[0], "Nbody", ln)
        if not 3 <= n_nodes <= 100:  # AVL's KLMAX caps it at 100 (101 nodes)
            raise self.error(f"Nbody = {n_nodes}: expected 3..100 (AVL's limit)", ln)
        d: dict = {"scale": (1.0, 1.0, 1.0), "translate": (0.0, 0.0, 0.0), "ydup": None}
        contour = source = None
        for kw, ln in self._block_lines():
            if kw in ("YDUPLICATE", "SCALE", "TRANSLATE"):
                key, value = self.transform(kw)
                d[key] = value
            elif kw == "BFILE":
                self._chord_range(ln)  # AVL reads an x/c range here and does not use it
                path, _ = self._named_file(ln, "BFILE", "body")
                xs, ys = read_airfoil_file(path)  # a contour (checked), named by its line
                contour = counter_clockwise(xs, ys)
                source = str(path)
            elif kw == "ANGLE":
                raise self.error("ANGLE in a BODY: AVL reads it into no surface (no effect); "
                                 "remove it, or rotate the body file", ln.number)  # fmt: skip
            else:
                raise self._unexpected(ln, "a BODY keyword (YDUPLICATE, SCALE, TRANSLATE, "
                                       "BFILE)")  # fmt: skip
        if contour is None:
            raise self.error(f"body {name!r} has no BFILE: AVL needs its shape file (it "
                             "drops the body otherwise)", head.number)  # fmt: skip
        body = Body(name, (tuple(contour[0]), tuple(contour[1])), n_nodes, vals[1],
                    d["scale"], d["translate"], d["ydup"], source, head.number)  # fmt: skip
        nodes, radii = body_nodes(body)
        if not (np.isfinite(nodes).all() and np.isfinite(radii).all()):
            raise self.error(f"body {name!r}: its axis and radii could not be built from "
                             f"{source} (the spline's nose or surfaces not found)",
                             head.number)  # fmt: skip
        return body

    def _named_file(self, head: _Line, keyword: str, what: str,
                    missing_ok: bool = False) -> tuple[Path | None, _Line]:  # fmt: skip
        """The file named on the line after ``keyword`` (quoted if it has blanks), resolved
        against the deck's folder; an error naming the line if it is not there (AVL would
        go on without it) — None instead with ``missing_ok``."""
        ln = self.next_line(f"the {what} file name after {keyword}")
        name = ln.text.strip()
        if name.startswith('"'):
            end = name.find('"', 1)
            if end <= 1:
                raise self.error(f"{keyword}: bad quotes in the file name {name!r}", ln.number)
            name = name[1:end]
        path = Path(name)
        if not path.is_absolute():
            path = self.path.parent / path
        if path.is_dir():
            raise self.error(f"{keyword}: {what} file {name!r} is a folder ({path}), expected "
                             "a file", ln.number)  # fmt: skip
        if not path.is_file() and missing_ok and not path.exists():
            return None, ln
        if not path.is_file():
            raise self.error(f"{keyword}: {what} file {name!r} not found (looked for {path}; "
                             "names are relative to the deck's folder)", ln.number)  # fmt: skip
        return path, ln

    def afile(self, head: _Line) -> CamberTable | None:
        """AFILE [X1 X2] and the airfoil file's name on the next line (quoted if it has
        blanks), resolved against the deck's folder. AVL falls back to a flat plate when the
        file is missing; here that is an error naming the deck's line and the path, unless
        ``missing_airfoils = "zero-camber"`` confirms AVL's fallback (None: no camber)."""
        x1, x2 = self._chord_range(head)
        path, _ = self._named_file(head, "AFILE", "airfoil",
                                   missing_ok=self.missing_airfoils == "zero-camber")  # fmt: skip
        if path is None:  # AVL: zero slope at every point, a section without camber
            return None
        key = (path.resolve(), x1, x2)
        if key not in self._airfoils:
            self._airfoils[key] = airfoil_file_table(path, x1, x2)
        return self._airfoils[key]

    def airfoil(self, head: _Line) -> CamberTable:
        """AIRFOIL [X1 X2] and the coordinates inline, x y per line, up to the first line
        that is not two numbers (AVL's reading; the points are taken in the order given)."""
        x1, x2 = self._chord_range(head)
        xs: list[float] = []
        ys: list[float] = []
        numbers: list[int] = []
        while self.pos < len(self.lines):
            parts = self.lines[self.pos].text.replace(",", " ").split()
            try:
                x, y = float(parts[0]), float(parts[1])
            except (ValueError, IndexError):
                break
            if not (math.isfinite(x) and math.isfinite(y)):
                raise self.error("AIRFOIL: non-finite coordinate", self.lines[self.pos].number)
            xs.append(x)
            ys.append(y)
            numbers.append(self.lines[self.pos].number)
            self.pos += 1
        if len(xs) < 4:
            raise self.error(f"AIRFOIL: {len(xs)} coordinate line(s) after the keyword, "
                             "expected at least 4 (x y per line)", head.number)  # fmt: skip
        check_contour(xs, ys, self.path, numbers)  # names the deck's line of the fault
        try:
            return camber_from_coordinates(xs, ys, x1, x2, f"AIRFOIL at line {head.number}",
                                           counter_clockwise_first=False)  # fmt: skip
        except GeometryError as exc:
            raise self.error(exc.reason, head.number) from None

    def polar(self) -> tuple[float, float, float, float, float, float]:
        """A CDCL line: three (CL, CD) points of the profile-drag polar, in any order, sorted
        by CL as AVL sorts them; the CLs must differ (AVL drops the polar with a message
        otherwise) and the CDs be >= 0."""
        vals, line = self.numbers("CDCL line", 6, 6, "CL1 CD1 CL2 CD2 CL3 CD3")
        pts = sorted(zip(vals[0::2], vals[1::2], strict=True))
        (c1, d1), (c2, d2), (c3, d3) = pts
        if not c1 < c2 < c3:
            raise self.error(f"CDCL: the three CL values {c1:g} {c2:g} {c3:g} must differ "
                             "(the polar's negative-stall, minimum-drag and positive-stall "
                             "points)", line)  # fmt: skip
        if min(d1, d2, d3) < 0.0:
            raise self.error("CDCL: a negative CD", line)
        if max(abs(c1), abs(c3)) > MAX_POLAR_CL or max(d1, d2, d3) > MAX_POLAR_CD:
            raise self.error(f"CDCL {c1:g} {d1:g} {c2:g} {d2:g} {c3:g} {d3:g}: expected "
                             f"|CL| <= {MAX_POLAR_CL:g} and CD <= {MAX_POLAR_CD:g} (a "
                             "section's lift and profile-drag coefficients; a flat plate "
                             "across the flow has CD ≈ 2)", line)  # fmt: skip
        return (c1, d1, c2, d2, c3, d3)

    def design(self) -> tuple[str, float]:
        """A DESIGN line: the design variable's name and the section's weight (default 1):
        the section's incidence moves by weight × value degrees (AVL)."""
        ln = self.next_line("DESIGN line (name [weight])")
        parts = ln.text.split()
        weight = 1.0
        if len(parts) >= 2:
            try:
                weight = float(parts[1])
            except ValueError:
                raise self.error(
                    f"DESIGN: weight {parts[1]!r} is not a number", ln.number
                ) from None
            if not math.isfinite(weight):
                raise self.error("DESIGN: the weight is not finite", ln.number)
        return parts[0], weight

    def control(self) -> ControlDef:
        ln = self.next_line("CONTROL line (name gain Xhinge XYZhvec SgnDup)")
        parts = ln.text.split()
        if len(parts) < 3:
            raise self.error(
                "CONTROL: expected name gain Xhinge [Xhvec Yhvec Zhvec [SgnDup]]", ln.number
            )
        vals = []
        for p in parts[1:7]:
            try:
                vals.append(float(p))
            except ValueError:
                raise self.error(f"CONTROL: {p!r} is not a number", ln.number) from None
        if not all(math.isfinite(x) for x in vals):
            raise self.error("CONTROL: non-finite number", ln.number)
        hvec = tuple(vals[2:5]) if len(vals) >= 5 else (0.0, 0.0, 0.0)
        sgn = vals[5] if len(vals) >= 6 else 1.0
        if not -1.0 <= vals[1] <= 1.0:
            raise self.error(f"CONTROL Xhinge = {vals[1]:g}: expected -1..1", ln.number)
        return ControlDef(parts[0], vals[0], vals[1], hvec, sgn)


def _keyword(text: str) -> str | None:
    word = text.split()[0]
    if not word[0].isalpha():
        return None
    return _SUPPORTED.get(word[:4].upper()) or ("REFUSED" if word[:4].upper() in _REFUSED else None)


def _default_hinges(d: _SurfaceDraft) -> list[list[ControlDef]]:
    """Each section's controls, a zero hinge vector replaced by the one AVL computes for the
    interval to the next section (amake.f): along the hinge line from the unscaled section
    leading edges, the hinge offsets |chord × Xhinge| on the *scaled* chords, and the sum
    then scaled again — AVL's arithmetic, kept as it is (with SCALE x ≠ 1 it is not the
    hinge line of the final surface). The vector is in final coordinates."""
    sx, sy, sz = d.scale
    out = []
    for i, s in enumerate(d.sections):
        nxt = d.sections[i + 1] if i + 1 < len(d.sections) else None
        row = []
        for c in s["controls"]:
            c = _scaled_control(c, d.scale)
            k1 = next((k for k in nxt["controls"] if k.name == c.name), None) if nxt else None
            if not any(c.hinge_vector) and k1 is not None:
                (x0, y0, z0), (x1, y1, z1) = s["le"], nxt["le"]
                c0, c1 = s["chord"] * sx, nxt["chord"] * sx
                hx = x1 + abs(c1 * k1.x_hinge) - x0 - abs(c0 * c.x_hinge)
                h = (hx * sx, (y1 - y0) * sy, (z1 - z0) * sz)
                c = ControlDef(c.name, c.gain, c.x_hinge, h, c.sign_duplicate)
            row.append(c)
        out.append(row)
    return out


def _finish(d: _SurfaceDraft) -> Surface:
    sx, sy, sz = d.scale
    tx, ty, tz = d.translate
    sections = []
    controls = _default_hinges(d)
    for s, ctrl in zip(d.sections, controls, strict=True):
        x, y, z = s["le"]
        sections.append(
            Section(
                le=(sx * x + tx, sy * y + ty, sz * z + tz),
                chord=s["chord"] * sx,
                incidence=s["incidence"] + d.angle,
                camber=s["camber"],
                n_span=s["n_span"],
                s_space=s["s_space"],
                controls=tuple(ctrl),
                line=s["line"],
                claf=s["claf"],
                camber_range=s["camber_range"],
                design=tuple(s["design"]),
                camber_table=s["camber_table"],
                polar=s["polar"],
            )
        )
    # AVL mirrors about y = Ydupl of the final (scaled, translated) coordinates
    ydup = d.y_duplicate
    # a surface-level Nspan is spaced on the unscaled sections (AVL)
    spacing = tuple((s["le"][1], s["le"][2]) for s in d.sections) if d.n_span else None
    return Surface(
        d.name,
        tuple(sections),
        d.n_chord,
        d.c_space,
        d.n_span,
        d.s_space,
        ydup,
        d.component,
        d.line,
        (sy, sz),
        load=d.load,
        albe=d.albe,
        wake=d.wake,
        spacing_yz=spacing,
    )


def _scaled_control(c: ControlDef, scale: tuple[float, float, float]) -> ControlDef:
    """AVL scales a given hinge vector by the surface's SCALE factors."""
    h = tuple(scale[k] * c.hinge_vector[k] for k in range(3))
    return ControlDef(c.name, c.gain, c.x_hinge, h, c.sign_duplicate)
