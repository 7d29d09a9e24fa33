"""Aircraft lifting-surface geometry: the data model and its checks.

A :class:`Geometry` is what a geometry file describes: reference quantities and a list of
lifting :class:`Surface` objects, each made of spanwise :class:`Section` objects (leading-edge
point, chord, incidence, camber, the panel count and spacing of the interval that starts at
the section, and the control surfaces that run through it).

Frame and units (docs/conventions.md): the geometry frame is JSBSim's structural frame and AVL's
geometry frame — x aft, y right (starboard), z up — in metres. Angles are radians in the
data model; the files carry degrees.

The files are read by :func:`testbed.vlm.readers.load_geometry` (the project's TOML format,
:mod:`testbed.vlm.toml_geometry`, or AVL's ``.avl``, :mod:`testbed.vlm.avl`). SCALE, TRANSLATE
and ANGLE are applied by the readers, so a Surface holds final coordinates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from testbed.common.errors import GeometryError, InputError
from testbed.vlm.airfoil import CamberTable

__all__ = [
    "GeometryError",
    "ControlDef",
    "Section",
    "Surface",
    "Reference",
    "Geometry",
    "Symmetry",
    "Body",
    "mirror_y_symmetry",
    "refine_geometry",
]


@dataclass(frozen=True)
class ControlDef:
    """One control surface running through a section (AVL's CONTROL line).

    gain: deflection in degrees per unit of the control variable (the variable is in
    degrees, so gain = 1 means the variable is the deflection). x_hinge: hinge position as a
    chord fraction; panels whose control point lies aft of it deflect (a negative value
    means the part *ahead* of |x_hinge| deflects, as in AVL). hinge_vector: hinge axis in the
    geometry frame; (0, 0, 0) means along the hinge line from this section to the next.
    sign_duplicate: deflection sign on the mirrored image (+1 elevator-like, -1 aileron-like).
    Positive deflection is trailing edge down (right-hand rule about the hinge axis oriented
    along the span, as in AVL).
    """

    name: str
    gain: float
    x_hinge: float
    hinge_vector: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sign_duplicate: float = 1.0


@dataclass(frozen=True)
class Section:
    """A spanwise defining section of a surface, geometry frame, metres and radians.

    n_span and s_space describe the interval from this section to the next one (None when
    the surface gives one count for the whole span). camber is a NACA 4-digit code or None
    (flat); camber_table, when given, is a camber line from airfoil coordinates
    (testbed.vlm.airfoil) and takes its place. line is the source line, for error messages.
    """

    le: tuple[float, float, float]
    chord: float
    incidence: float = 0.0
    camber: str | None = None
    n_span: int | None = None
    s_space: float | None = None
    controls: tuple[ControlDef, ...] = ()
    line: int | None = None
    # AVL's CLAF: the section's lift-slope factor, applied by moving the control points
    # from 3/4 to 1/4 + CLAF/2 of each chordwise element (AVL's CSPACER; 0 < CLAF < 2)
    claf: float = 1.0
    # the part of the camber line (NACA X1 X2) the section uses: its chord fraction ξ reads
    # the airfoil at X1 + ξ (X2 − X1), slope unscaled (AVL)
    camber_range: tuple[float, float] = (0.0, 1.0)
    # AVL's DESIGN lines: (design variable, weight): the section's incidence moves by
    # weight × the variable's value (deg), linearised per strip as AVL does
    design: tuple[tuple[str, float], ...] = ()
    # a camber line from airfoil coordinates (AVL's AFILE / AIRFOIL): its slope table,
    # used instead of ``camber``; None for a NACA line or a flat section
    camber_table: CamberTable | None = None
    # AVL's CDCL: the section's profile-drag polar (CLneg, CDneg, CL0, CD0, CLpos, CDpos),
    # CLneg < CL0 < CLpos; None: no polar (AVL's zeros). docs/vlm.md, "Profile drag"
    polar: tuple[float, float, float, float, float, float] | None = None


@dataclass(frozen=True)
class Surface:
    """A lifting surface: sections root → tip, chordwise and (optional) spanwise panelling.

    y_duplicate: if not None, the surface is mirrored about the plane y = y_duplicate and the
    image is part of this surface (docs/conventions.md, panel numbering: the image's strips
    come first, tip → root).
    """

    name: str
    sections: tuple[Section, ...]
    n_chord: int
    c_space: float = 0.0
    n_span: int | None = None
    s_space: float | None = None
    y_duplicate: float | None = None
    component: int = 1
    line: int | None = None
    # the y and z factors of the surface's SCALE: a surface-level spanwise count is spaced
    # by arc length of the unscaled sections, as AVL does (docs/vlm.md)
    span_scale: tuple[float, float] = (1.0, 1.0)
    # the sections' unscaled (y, z) that spacing uses, when the reader knows them (AVL:
    # needed where a SCALE factor is 0 and the unscaled values cannot be recovered)
    spacing_yz: tuple[tuple[float, float], ...] | None = None
    # AVL's NOLOAD (load = False: the surface's loads are left out of the totals and the
    # Trefftz-plane loads, its wake still induces) and NOALBE (albe = False: the freestream
    # and the rotation are left out of its boundary condition)
    load: bool = True
    albe: bool = True
    # AVL's NOWAKE (wake = False): each strip's trailing-edge condition is replaced by
    # ΣΓ_strip = 0, so the surface sheds no net vorticity
    wake: bool = True
    # each strip of a surface-level spanwise count split into this many equal-width
    # strips (refine_geometry: a finer lattice whose strips nest in the deck's)
    span_subdivide: int = 1


@dataclass(frozen=True)
class Reference:
    """Reference quantities: area S (m²), chord c (m), span b (m), moment point (m, geometry
    frame), Mach number and a parasite drag coefficient CDp (both as in AVL's header)."""

    area: float
    chord: float
    span: float
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mach: float = 0.0
    cdp: float = 0.0


@dataclass(frozen=True)
class Body:
    """A slender body (AVL's BODY with BFILE; testbed.vlm.body, docs/vlm.md "Bodies").

    contour: the body file's side-view profile (x, z in the file's units), counter-clockwise
    as AVL reads it; n_nodes, spacing: AVL's Nbody and Bspace; scale, translate: the body's
    SCALE and TRANSLATE; y_duplicate: YDUPLICATE's plane or None; source: the body file.
    """

    name: str
    contour: tuple[tuple[float, ...], tuple[float, ...]]
    n_nodes: int
    spacing: float = 0.0
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    translate: tuple[float, float, float] = (0.0, 0.0, 0.0)
    y_duplicate: float | None = None
    source: str = ""
    line: int | None = None


@dataclass(frozen=True)
class Symmetry:
    """AVL's image planes (the header's ``iYsym iZsym Zsym``; docs/vlm.md, "Image planes").

    iy = 1: the flow is mirror-symmetric about y = 0 — each horseshoe has a mirror image
    that induces velocity, the loads are those of the given half doubled (CX, CZ, Cm, CL,
    CD, CDi) or zeroed (CY, Cl, Cn), as AVL reports them; iy = −1: antisymmetric images and
    the half's loads as computed (AVL's). iz = 1: a ground plane z = z_plane (images of
    opposite circulation, so no flow through the plane); iz = −1: a free surface. 0: none.
    """

    iy: int = 0
    iz: int = 0
    z_plane: float = 0.0

    def __post_init__(self) -> None:
        for name in ("iy", "iz"):
            if getattr(self, name) not in (-1, 0, 1):
                raise InputError(f"symmetry {name} = {getattr(self, name)!r}: expected -1, 0 or 1")
        if not math.isfinite(self.z_plane):
            raise InputError(f"symmetry z_plane = {self.z_plane!r}: expected a finite number")

    @property
    def any(self) -> bool:
        return self.iy != 0 or self.iz != 0


@dataclass(frozen=True)
class Geometry:
    """A whole configuration: title, reference quantities, surfaces, and where it came from."""

    title: str
    reference: Reference
    surfaces: tuple[Surface, ...]
    source: str | None = None
    # image planes (AVL's iYsym, iZsym); none by default
    symmetry: Symmetry = field(default_factory=Symmetry)
    # slender bodies (AVL's BODY); they induce velocity and carry loads, no panels
    bodies: tuple[Body, ...] = ()
    control_names: tuple[str, ...] = field(default=())
    # the design variables' values (deg) by name (AVL's DESIGN; unset ones are 0):
    # ``dataclasses.replace(geometry, design_values={...})`` or ``aero(..., design=…)``
    design_values: dict[str, float] = field(default_factory=dict)
    design_names: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        names: list[str] = []
        design: list[str] = []
        for surf in self.surfaces:
            for sec in surf.sections:
                for c in sec.controls:
                    if c.name not in names:
                        names.append(c.name)
                for d, _ in sec.design:
                    if d not in design:
                        design.append(d)
        object.__setattr__(self, "control_names", tuple(names))
        object.__setattr__(self, "design_names", tuple(design))
        unknown = [k for k in self.design_values if k not in design]
        if unknown:
            raise InputError(f"design variable {unknown[0]!r}: this geometry has "
                             f"{list(design) or 'none'}")  # fmt: skip
        for k, v in self.design_values.items():
            if not math.isfinite(v):
                raise InputError(f"design variable {k!r} = {v}: expected a finite value (deg)")


def mirror_y_symmetry(geom: Geometry) -> Geometry:
    """An ``iy = 1`` geometry as the whole aircraft: each surface mirrored about y = 0
    (YDUPLICATE 0) instead of the image plane. The loads are the same in symmetric flight;
    with sideslip, rates, asymmetric controls or damage only the mirrored model is the
    aircraft (AVL's image enforces symmetric flow). GeometryError for iy = −1 (no aircraft
    is antisymmetric), a surface with its own YDUPLICATE or one lying in the plane y = 0."""
    sym = geom.symmetry
    if sym.iy == 0:
        return geom
    if sym.iy == -1:
        raise GeometryError("iYsym = -1 (antisymmetric image) describes no whole aircraft: "
                            "it cannot be mirrored", geom.source)  # fmt: skip
    surfaces = []
    for surf in geom.surfaces:
        if surf.y_duplicate is not None:
            raise GeometryError(f"surface {surf.name!r} has YDUPLICATE and the geometry has "
                                "iYsym = 1: give one of them", geom.source, surf.line)  # fmt: skip
        if all(abs(sec.le[1]) < 1e-9 for sec in surf.sections):
            raise GeometryError(f"surface {surf.name!r} lies in the plane y = 0: mirrored, it "
                                "would coincide with itself (with iYsym = 1 it is half of a "
                                "surface); give the whole aircraft", geom.source,
                                surf.line)  # fmt: skip
        surfaces.append(replace(surf, y_duplicate=0.0))
    # a body on the plane y = 0 is already whole; one beside it gets its mirror image
    bodies = tuple(b if b.translate[1] == 0.0 or b.y_duplicate is not None
                   else replace(b, y_duplicate=0.0) for b in geom.bodies)  # fmt: skip
    return replace(geom, surfaces=tuple(surfaces), symmetry=replace(sym, iy=0), bodies=bodies)


def refine_geometry(geom: Geometry, spanwise: int = 2, chordwise: int = 2) -> Geometry:
    """The same airframe panelled finer: every spanwise panel count (each section's Nspan, or
    the surface's where it gives one count) × ``spanwise`` and each surface's Nchord ×
    ``chordwise``; sections, controls, spacing kinds and reference quantities unchanged.

    Nesting (what damage transfer between the two lattices relies on,
    docs/damage.md): spanwise, AVL's spacing is a function of i/n alone, so with per-section
    counts each coarse strip edge is a fine one for any spacing parameter. A surface-level
    count over several sections would snap its nodes to the sections afresh and need not
    nest, so such a surface keeps its count and has each of its strips split into
    ``spanwise`` equal ones instead (``Surface.span_subdivide``; each fine strip's control
    station where the coarse strip has its own, in proportion). Chordwise, equal spacing
    nests; cosine and sine spacing do not (the panel edges are laid on a 4n + 2 or 4n + 1
    point distribution). InputError unless both factors are ints >= 1.
    """
    for name, k in (("spanwise", spanwise), ("chordwise", chordwise)):
        # bool is an int subclass: True would silently mean a factor of 1
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
            raise InputError(f"refine_geometry {name} = {k!r}: expected an integer >= 1",
                             geom.source)  # fmt: skip
    ks, kc = int(spanwise), int(chordwise)

    def times(n: int | None) -> int | None:
        return None if n is None else n * ks

    def finer(surf: Surface) -> Surface:
        if surf.n_span is not None and len(surf.sections) > 2:  # would not nest: split
            return replace(surf, n_chord=surf.n_chord * kc,
                           span_subdivide=surf.span_subdivide * ks)  # fmt: skip
        return replace(surf, n_chord=surf.n_chord * kc, n_span=times(surf.n_span),
                       sections=tuple(replace(sec, n_span=times(sec.n_span))
                                      for sec in surf.sections))  # fmt: skip

    surfaces = tuple(finer(surf) for surf in geom.surfaces)
    title = f"{geom.title} (refined {ks}x spanwise, {kc}x chordwise)"
    return replace(geom, title=title, surfaces=surfaces)


def check_naca_code(code: str, source: str | None, line: int | None) -> str:
    """Validate a NACA 4-digit designation and return it stripped."""
    code = str(code).strip()
    if len(code) != 4 or not code.isdigit():
        raise GeometryError(
            f"NACA designation {code!r}: expected 4 digits (e.g. 2412); only 4-digit camber "
            "lines are supported",
            source,
            line,
        )
    return code


def finite(value: float, what: str, source: str | None, line: int | None) -> float:
    """Return value as a float, or raise a GeometryError if it is not finite."""
    v = float(value)
    if not math.isfinite(v):
        raise GeometryError(f"{what} = {value!r}: expected a finite number", source, line)
    return v


# lengths (in the file's units) beyond which no aircraft lies: 1e5 (100 km in metres) keeps
# every product the solver forms (squares of lengths, 1/r² kernels) far inside double range
MAX_LENGTH = 1e5


MAX_COUNT = 100_000  # panels along one direction of one surface
MAX_SPACING = 3.0  # AVL's spacing parameters run from -3 to 3 (equal, cosine, sine, -sine)


def _check_extras(surf: Surface, src: str | None) -> None:
    """Counts, spacing parameters, incidences and the mirror plane of one surface."""
    where = f"surface {surf.name!r}"
    counts = [("Nchord", surf.n_chord, surf.line), ("Nspan", surf.n_span, surf.line)]
    counts += [("Nspan", sec.n_span, sec.line) for sec in surf.sections]
    for name, n, line in counts:
        if n is not None and n > MAX_COUNT:
            raise GeometryError(f"{where}: {name} = {n}, expected at most {MAX_COUNT}", src, line)
    spacings = [("Cspace", surf.c_space, surf.line), ("Sspace", surf.s_space, surf.line)]
    spacings += [("Sspace", sec.s_space, sec.line) for sec in surf.sections]
    for name, v, line in spacings:
        if v is not None and not abs(v) <= MAX_SPACING:
            raise GeometryError(f"{where}: {name} = {v:g}, expected -3..3 (AVL's spacing "
                                "parameter)", src, line)  # fmt: skip
    for i, (a, b) in enumerate(zip(surf.sections, surf.sections[1:], strict=False)):
        width = math.hypot(b.le[1] - a.le[1], b.le[2] - a.le[2])
        if width < 1e-6 * max(a.chord, b.chord):
            raise GeometryError(f"{where} sections {i + 1} and {i + 2} lie at the same spanwise "
                                f"station (interval {width:g} wide for chords {a.chord:g}, "
                                f"{b.chord:g}): a zero-width interval", src, b.line)  # fmt: skip
    for i, sec in enumerate(surf.sections):
        if not abs(sec.incidence) <= math.pi / 2:
            raise GeometryError(f"{where} section {i + 1}: incidence "
                                f"{math.degrees(sec.incidence):g} deg, expected -90..90 deg",
                                src, sec.line)  # fmt: skip
    if surf.y_duplicate is not None:
        ys = [sec.le[1] for sec in surf.sections]
        tol = 1e-9 * max(1.0, max(abs(y) for y in ys))
        if min(ys) < surf.y_duplicate - tol and max(ys) > surf.y_duplicate + tol:
            raise GeometryError(f"{where} crosses its mirror plane y = {surf.y_duplicate:g} "
                                f"(sections from y = {min(ys):g} to {max(ys):g}): its image "
                                "would overlap it", src, surf.line)  # fmt: skip


def validate_geometry(geom: Geometry) -> None:
    """Check the physical sense of a geometry; raise GeometryError naming the place."""
    src = geom.source
    ref = geom.reference
    for name, v in (("Sref", ref.area), ("Cref", ref.chord), ("Bref", ref.span)):
        if not 0.0 < v < MAX_LENGTH**2:
            raise GeometryError(f"reference {name} = {v}: expected a positive number below "
                                f"{MAX_LENGTH**2:g}", src)  # fmt: skip
    if not all(abs(v) < MAX_LENGTH for v in ref.point):
        raise GeometryError(f"reference point {ref.point}: expected coordinates within "
                            f"±{MAX_LENGTH:g}", src)  # fmt: skip
    if not 0.0 <= ref.mach < 1.0:
        raise GeometryError(f"Mach = {ref.mach}: expected 0 <= Mach < 1", src)
    if not geom.surfaces:
        raise GeometryError("no surfaces defined: expected at least one", src)
    for surf in geom.surfaces:
        if len(surf.sections) < 2:
            raise GeometryError(
                f"surface {surf.name!r} has {len(surf.sections)} section(s): expected at least 2",
                src,
                surf.line,
            )
        if surf.n_chord < 1:
            raise GeometryError(
                f"surface {surf.name!r}: Nchord = {surf.n_chord}, expected >= 1", src, surf.line
            )
        for i, sec in enumerate(surf.sections):
            if not 0.0 < sec.chord < MAX_LENGTH:
                raise GeometryError(
                    f"surface {surf.name!r} section {i + 1}: chord = {sec.chord}, expected "
                    f"0 < chord < {MAX_LENGTH:g}",
                    src,
                    sec.line,
                )
            if not all(abs(v) < MAX_LENGTH for v in sec.le):
                raise GeometryError(
                    f"surface {surf.name!r} section {i + 1}: leading edge {sec.le}, expected "
                    f"coordinates within ±{MAX_LENGTH:g}",
                    src,
                    sec.line,
                )
            if i < len(surf.sections) - 1 and surf.n_span is None:
                if sec.n_span is None:
                    raise GeometryError(
                        f"surface {surf.name!r} section {i + 1}: no spanwise panel count "
                        "(Nspan) on the section or the surface",
                        src,
                        sec.line,
                    )
                if sec.n_span < 1:
                    raise GeometryError(
                        f"surface {surf.name!r} section {i + 1}: Nspan = {sec.n_span}, "
                        "expected >= 1",
                        src,
                        sec.line,
                    )
        if surf.n_span is not None and surf.n_span < 1:
            raise GeometryError(
                f"surface {surf.name!r}: Nspan = {surf.n_span}, expected >= 1", src, surf.line
            )
        _check_extras(surf, src)


def place_geometry(
    geom: Geometry, scale: float = 1.0, origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
) -> Geometry:
    """The geometry in another frame of the same axes (x aft, y right, z up): every point p
    becomes ``origin + scale · p`` — the sections' leading edges, YDUPLICATE planes, the
    bodies' TRANSLATE, the image plane Zsym and the reference point — and every length is
    × ``scale`` (chords, the bodies' SCALE, the reference span and chord; the reference
    area × scale²). A deck in feet placed on a JSBSim model's structural frame in metres is
    ``place_geometry(deck, 0.3048, (x0, y0, z0))`` (docs/aircraft.md). Coefficients do not
    change. With an image plane about y = 0 (iYsym ≠ 0) the origin's y must be 0."""
    if not (math.isfinite(scale) and scale > 0.0):
        raise InputError(f"place_geometry scale = {scale!r}: expected a positive number")
    ox, oy, oz = (float(v) for v in origin)
    if not all(math.isfinite(v) for v in (ox, oy, oz)):
        raise InputError(f"place_geometry origin = {origin!r}: expected three finite numbers")
    if scale == 1.0 and (ox, oy, oz) == (0.0, 0.0, 0.0):
        return geom
    if geom.symmetry.iy != 0 and oy != 0.0:
        raise InputError(f"origin y = {oy:g}: the geometry's image plane is y = 0 (iYsym = "
                         f"{geom.symmetry.iy}), which must stay the model's plane of symmetry",
                         geom.source)  # fmt: skip
    o = np.array([ox, oy, oz])

    def point(p: tuple[float, float, float]) -> tuple[float, float, float]:
        return tuple(float(v) for v in o + scale * np.asarray(p, dtype=float))

    surfaces = []
    for surf in geom.surfaces:
        sections = tuple(replace(sec, le=point(sec.le), chord=sec.chord * scale)
                         for sec in surf.sections)  # fmt: skip
        yz = surf.spacing_yz
        surfaces.append(replace(
            surf,
            sections=sections,
            y_duplicate=None if surf.y_duplicate is None else oy + scale * surf.y_duplicate,
            # spacing works on arc-length fractions: the unscaled (y, z) scale with the rest
            spacing_yz=None if yz is None else tuple((a * scale, b * scale) for a, b in yz),
        ))  # fmt: skip
    bodies = tuple(
        replace(b, scale=tuple(v * scale for v in b.scale), translate=point(b.translate),
                y_duplicate=None if b.y_duplicate is None else oy + scale * b.y_duplicate)
        for b in geom.bodies
    )  # fmt: skip
    ref = geom.reference
    reference = replace(ref, area=ref.area * scale**2, chord=ref.chord * scale,
                        span=ref.span * scale, point=point(ref.point))  # fmt: skip
    symmetry = replace(geom.symmetry, z_plane=oz + scale * geom.symmetry.z_plane)
    return replace(geom, surfaces=tuple(surfaces), bodies=bodies, reference=reference,
                   symmetry=symmetry)  # fmt: skip
