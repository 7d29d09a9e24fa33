"""Write a geometry (read from TOML or AVL) as an AVL ``.avl`` deck that AVL reads and that
gives the same lattice (docs/file-formats.md, "Writing AVL decks").

Every surface is written in final coordinates: SECTION lines carry the positions, chords and
incidences as the lattice uses them (no ANGLE), with COMPONENT, YDUPLICATE, the
per-section NACA (with its x/c range), airfoils from coordinates as inline AIRFOIL blocks
(the contour as AVL used it, so the deck needs no other file), CDCL, CLAF, DESIGN and
CONTROL lines and NOLOAD / NOALBE / NOWAKE. A surface-level spanwise count, which AVL
spaces on the unscaled sections, keeps its SCALE (y, z) and a TRANSLATE, the sections
written unscaled (the hinge vectors divided by the scale), so that AVL spaces it the same
way. The header
carries the geometry's image planes (iYsym iZsym Zsym); mirrored surfaces carry YDUPLICATE.
"""

from __future__ import annotations

import math
from pathlib import Path

from testbed.common.errors import GeometryError, InputError
from testbed.vlm.geometry import Body, Geometry, Surface


def _num(v: float) -> str:
    """A number's shortest text that reads back to the same double (Python's repr)."""
    return repr(float(v))


def body_file_names(geom: Geometry, stem: str) -> list[str]:
    """The names :func:`write_avl` gives the bodies' shape files, next to the deck."""
    return [f"{stem}.body{i}.dat" for i in range(1, len(geom.bodies) + 1)]


def avl_text(geom: Geometry, body_files: list[str] | None = None) -> str:
    """The AVL deck of a geometry (module docstring); ``body_files``: the shape file each
    body's BFILE names (AVL reads bodies only from files; :func:`write_avl` writes them)."""
    if geom.bodies and (body_files is None or len(body_files) != len(geom.bodies)):
        msg = "the geometry has bodies, whose shapes AVL reads from files: give their names"
        raise GeometryError(msg + " (write_avl writes the files)", geom.source)
    ref = geom.reference
    lines = [
        geom.title.replace("\n", " ") or "geometry",
        "#Mach",
        _num(ref.mach),
        "#IYsym  IZsym  Zsym",
        f"{geom.symmetry.iy}  {geom.symmetry.iz}  {_num(geom.symmetry.z_plane)}",
        "#Sref  Cref  Bref",
        " ".join(_num(v) for v in (ref.area, ref.chord, ref.span)),
        "#Xref  Yref  Zref",
        " ".join(_num(v) for v in ref.point),
        "#CDp",
        _num(ref.cdp),
    ]
    for body, name in zip(geom.bodies, body_files or [], strict=True):
        lines += _body(body, name)
    for surf in geom.surfaces:
        lines += _surface(surf)
    return "\n".join(lines) + "\n"


def _body(body: Body, file_name: str) -> list[str]:
    out = ["#", "BODY", body.name, f"{body.n_nodes} {_num(body.spacing)}"]
    if body.y_duplicate is not None:
        out += ["YDUPLICATE", _num(body.y_duplicate)]
    out += ["SCALE", " ".join(_num(v) for v in body.scale)]
    out += ["TRANSLATE", " ".join(_num(v) for v in body.translate)]
    return out + ["BFILE", f'"{file_name}"']


def _body_file(body: Body) -> str:
    """The body's contour as AVL read it (counter-clockwise), one x y pair per line."""
    rows = [f"{body.name} (written by testbed.vlm.avl_writer)"]
    rows += [f"{_num(x)} {_num(y)}" for x, y in zip(*body.contour, strict=True)]
    return "\n".join(rows) + "\n"


def _surface(surf: Surface) -> list[str]:
    if surf.span_subdivide != 1:  # refine_geometry's split strips: no AVL keyword lays them
        msg = (f"its strips are split {surf.span_subdivide} ways (a refined lattice), which "
               "an AVL deck cannot express: write the geometry before refining it")  # fmt: skip
        raise GeometryError(f"surface {surf.name!r}: {msg}")
    out = ["#", "SURFACE", surf.name]
    panelling = [surf.n_chord, _num(surf.c_space)]
    if surf.n_span is not None:
        panelling += [surf.n_span, _num(surf.s_space or 0.0)]
    out += ["#Nchord Cspace [Nspan Sspace]", " ".join(str(v) for v in panelling)]
    out += ["COMPONENT", str(surf.component)]
    if surf.y_duplicate is not None:
        out += ["YDUPLICATE", _num(surf.y_duplicate)]
    sy, sz = surf.span_scale if surf.n_span is not None else (1.0, 1.0)
    # sections' (y, z) as written: the unscaled ones where the reader kept them (needed
    # with a zero SCALE factor), the final ones divided by the scale otherwise
    if surf.n_span is not None and surf.spacing_yz is not None:
        yz = [tuple(p) for p in surf.spacing_yz]
    else:
        yz = [(sec.le[1] / sy, sec.le[2] / sz) for sec in surf.sections]
    ty = surf.sections[0].le[1] - sy * yz[0][0]
    tz = surf.sections[0].le[2] - sz * yz[0][1]
    if (sy, sz) != (1.0, 1.0):
        out += ["SCALE", f"1.0 {_num(sy)} {_num(sz)}"]
    if (ty, tz) != (0.0, 0.0):
        out += ["TRANSLATE", f"0.0 {_num(ty)} {_num(tz)}"]
    for flag, keyword in ((surf.load, "NOLOAD"), (surf.albe, "NOALBE"), (surf.wake, "NOWAKE")):
        if not flag:
            out.append(keyword)
    for sec, (y, z) in zip(surf.sections, yz, strict=True):
        row = [sec.le[0], y, z, sec.chord, math.degrees(sec.incidence)]
        text = " ".join(_num(v) for v in row)
        if sec.n_span is not None:
            text += f" {sec.n_span} {_num(sec.s_space or 0.0)}"
        out += ["SECTION", text]
        if sec.camber is not None:
            x1, x2 = sec.camber_range
            out += ["NACA" if (x1, x2) == (0.0, 1.0) else f"NACA {_num(x1)} {_num(x2)}",
                    sec.camber]  # fmt: skip
        table = sec.camber_table
        if table is not None:
            if table.contour is None:
                msg = "a camber table without its airfoil coordinates cannot be written"
                raise GeometryError(f"surface {surf.name!r}: {msg}")
            x1, x2 = table.x_range
            out.append("AIRFOIL" if (x1, x2) == (0.0, 1.0) else f"AIRFOIL {_num(x1)} {_num(x2)}")
            out += [f"{_num(x)} {_num(y)}" for x, y in zip(*table.contour, strict=True)]
        if sec.polar is not None:
            out += ["CDCL", " ".join(_num(v) for v in sec.polar)]
        if sec.claf != 1.0:
            out += ["CLAF", _num(sec.claf)]
        for name, weight in sec.design:
            out += ["DESIGN", f"{name} {_num(weight)}"]
        for c in sec.controls:
            hx, hy, hz = c.hinge_vector
            hv = (hx, hy / sy if sy else 0.0, hz / sz if sz else 0.0)
            words = [c.name, _num(c.gain), _num(c.x_hinge), *(_num(v) for v in hv),
                     _num(c.sign_duplicate)]  # fmt: skip
            out += ["CONTROL", " ".join(words)]
    return out


def write_avl(geom: Geometry, path: str | Path, overwrite: bool = False) -> Path:
    """Write :func:`avl_text` to ``path`` and each body's shape file beside it
    (:func:`body_file_names`); returns the deck's path. Any of these files that exists is
    an InputError naming it, before anything is written, unless ``overwrite``."""
    p = Path(path)
    names = body_file_names(geom, p.stem)
    if not overwrite:
        for target in (p, *(p.parent / n for n in names)):
            if target.exists() or target.is_symlink():
                what = "the deck" if target == p else "a body file the deck names"
                raise InputError(f"{target}: exists ({what}; --force overwrites "
                                 "it)")  # fmt: skip
    for body, name in zip(geom.bodies, names, strict=True):
        (p.parent / name).write_text(_body_file(body), encoding="utf-8")
    p.write_text(avl_text(geom, names), encoding="utf-8")
    return p
