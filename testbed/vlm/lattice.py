"""The vortex lattice: panels, horseshoe vortices, control points and normals of a geometry.

:func:`build_lattice` turns a :class:`~testbed.vlm.geometry.Geometry` into a :class:`Lattice` of
arrays (geometry frame: x aft, y right, z up; metres). Panel numbering follows docs/conventions.md:
surfaces in file order; within a surface, strips from the first section to the last, a
mirrored surface's image first (tip → root) then the original (root → tip); within a strip
panels run leading edge → trailing edge. Ids are 1-based in files and on the command line,
0-based in arrays.

Discretisation (as AVL does it, so results compare panel for panel):

* strips are bounded by lines of constant (y, z) running along x; the chord lies along +x
  from the interpolated leading-edge point — incidence, twist and camber do not move the
  lattice, they tilt the normal vectors (the small-angle, flat-wake VLM of Katz & Plotkin
  §12.3 and of AVL);
* chordwise, each panel carries its bound vortex at its quarter chord and its control point
  at its three-quarter chord (equal spacing) or at the matching points of AVL's cosine
  distribution (:func:`chordwise_spacing`);
* spanwise, the control point sits at the strip's middle for equal spacing, at AVL's
  intermediate spacing point otherwise (:func:`spanwise_spacing`);
* the normal at a control point is the strip normal rotated about the strip's spanwise axis
  by θ = incidence − atan(dz/dx of the camber line at the control point); a deflected control
  surface adds a rotation about its hinge axis (linearised, as in AVL: n + δ ĥ × n).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from functools import cached_property

import numpy as np

from testbed.common.errors import GeometryError, InputWarning
from testbed.common.limits import Limits, check
from testbed.common.vectors import cross
from testbed.vlm.airfoil import naca4_table
from testbed.vlm.geometry import ControlDef, Geometry, Section, Surface


def spanwise_spacing(n: int, space: float) -> tuple[np.ndarray, np.ndarray]:
    """Strip edges (n+1) and control-point stations (n) as fractions 0..1 of an interval.

    AVL's SPACER parameter: 0 equal, 1 cosine (bunched at both ends), 2 sine (bunched at the
    end), −2 −sine (bunched at the start); fractional values blend neighbouring kinds. The
    stations come from one distribution of 2n intervals (edges at even points, control
    points at odd points), as AVL lays them.
    """
    f = spacer(2 * n, space)
    return f[0::2], f[1::2]


def spacer(n: int, space: float) -> np.ndarray:
    """AVL SPACER: n+1 points 0..1 for spacing parameter ``space``."""
    pabs = abs(space)
    nabs = int(pabs) + 1
    if nabs == 1:
        peq, pcos, psin = 1.0 - pabs, pabs, 0.0
    elif nabs == 2:
        peq, pcos, psin = 0.0, 2.0 - pabs, pabs - 1.0
    else:
        peq, pcos, psin = pabs - 2.0, 0.0, 3.0 - pabs
    frac = np.arange(n + 1) / n
    theta = frac * np.pi
    if space >= 0.0:
        sin_part = 1.0 - np.cos(0.5 * theta)
    else:
        sin_part = np.sin(0.5 * theta)
    x = peq * frac + pcos * 0.5 * (1.0 - np.cos(theta)) + psin * sin_part
    x[0], x[-1] = 0.0, 1.0
    return x


def control_fractions(n: int, space: float, claf: np.ndarray) -> np.ndarray:
    """Control-point chord fractions (len(claf), n) for per-strip lift-slope factors: AVL's
    CSPACER with the control point 1 + 2·CLAF sub-intervals behind each panel's leading
    edge (3 for CLAF = 1, :func:`chordwise_spacing`)."""
    return _cspacer(n, space, 1.0 + 2.0 * np.asarray(claf, dtype=float)[:, None, None])[..., 0]


def chordwise_spacing(n: int, space: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Panel edges (n+1), bound-vortex (n) and control-point (n) chord fractions.

    AVL's CSPACER: each panel is split into four sub-intervals of the chosen distribution;
    the vortex sits one sub-interval behind the panel's leading edge and the control point
    three, so equal spacing gives the classical 1/4–3/4 rule. Cosine points are
    ½(1 − cos θ) with θ = (4i − 3 + k)·π/(4n + 2), sine points 1 − cos θ with
    θ = (4i − 3 + k)·π/(2(4n + 1)) and −sine points sin θ with θ = (4i − 4 + k)·π/(2(4n + 1)),
    i = 1..n, k = 0 (edge), 1 (vortex), 3 (control point); the end edges are pinned to 0, 1.
    """
    x = _cspacer(n, space, np.array([0.0, 1.0, 3.0]))
    edges = np.append(x[:, 0], 1.0)
    edges[0] = 0.0
    return edges, x[:, 1], x[:, 2]


def _cspacer(n: int, space: float, k: np.ndarray) -> np.ndarray:
    """AVL's CSPACER points of each panel i at k sub-intervals behind its leading edge
    (broadcast against (n, 1)): the blend of equal, cosine and sine distributions."""
    acsp = abs(space)
    ncsp = int(acsp)
    if ncsp == 0:
        f0, f1, f2 = 1.0 - acsp, acsp, 0.0
    elif ncsp == 1:
        f0, f1, f2 = 0.0, 2.0 - acsp, acsp - 1.0
    else:
        f0, f1, f2 = acsp - 2.0, 0.0, 3.0 - acsp
    base = 4.0 * np.arange(n)[:, None]  # 4i - 4
    x0 = (base + k) / (4 * n)
    x1 = 0.5 * (1.0 - np.cos((base + 1.0 + k) * np.pi / (4 * n + 2)))
    dth2 = 0.5 * np.pi / (4 * n + 1)
    if space > 0.0:
        x2 = 1.0 - np.cos((base + 1.0 + k) * dth2)
    else:
        x2 = np.sin((base + k) * dth2)
    return f0 * x0 + f1 * x1 + f2 * x2


@dataclass(frozen=True)
class ControlPanels:
    """Which panels one control surface moves and how: the normal's rate of change dn/dδ per
    radian of the control variable (gain, hinge coverage and mirror sign included),
    geometry frame, linearised as in AVL (n(δ) = n + δ·dn/dδ)."""

    name: str
    dnormal: np.ndarray  # (N, 3), zero rows for unaffected panels

    @property
    def moves_any(self) -> bool:
        """False for a control that spans no panel (e.g. defined on a single section)."""
        return bool(np.abs(self.dnormal).max(initial=0.0) > 1e-9)  # per rad; moved: O(1)


@dataclass(frozen=True)
class Lattice:
    """Panel arrays of a whole configuration (N panels), geometry frame, metres.

    ra, rb: bound-vortex ends (A → B, positive circulation gives lift); rv: the point of the
    bound vortex where its force is evaluated (on the segment, at the strip's control
    station); rc: control points; normal: unit normals at the control points (undeflected);
    leg_mid, leg_vec: (N, 2, 3) midpoints and vectors (as the vortex runs) of the two
    trailing-leg pieces lying on the surface, from the bound vortex to the trailing edge;
    corners: (N, 4, 3) panel corners [LE-A, LE-B, TE-B, TE-A] (area, centroid derived).
    surface, component, strip (global, 0-based), strip_in_surface and chord_index (1-based);
    image: True for panels of a mirror image; width, chord: the strip's y–z width and chord;
    quarter_chord, polar: the strip's quarter-chord point and CDCL polar, per panel.
    """

    geometry: Geometry
    ra: np.ndarray
    rb: np.ndarray
    rv: np.ndarray
    rc: np.ndarray
    normal: np.ndarray
    leg_mid: np.ndarray
    leg_vec: np.ndarray
    corners: np.ndarray
    surface: np.ndarray
    component: np.ndarray
    strip: np.ndarray
    strip_in_surface: np.ndarray
    chord_index: np.ndarray
    image: np.ndarray
    width: np.ndarray
    chord: np.ndarray
    quarter_chord: np.ndarray  # (N, 3) the strip's quarter-chord point at its centre
    polar: np.ndarray  # (N, 6) the strip's CDCL polar (zeros: none)
    controls: tuple[ControlPanels, ...] = field(default=())
    surface_names: tuple[str, ...] = field(default=())
    n_chord: tuple[int, ...] = field(default=())
    n_strips: tuple[int, ...] = field(default=())

    @cached_property
    def _area_centroid(self) -> tuple[np.ndarray, np.ndarray]:
        c0, c1, c2, c3 = (self.corners[:, k] for k in range(4))
        t1 = 0.5 * np.linalg.norm(cross(c1 - c0, c2 - c0), axis=-1)
        t2 = 0.5 * np.linalg.norm(cross(c2 - c0, c3 - c0), axis=-1)
        area = t1 + t2
        centroid = (t1[:, None] * (c0 + c1 + c2) + t2[:, None] * (c0 + c2 + c3)) / (
            3.0 * area[:, None]
        )
        return area, centroid

    @property
    def area(self) -> np.ndarray:
        """Panel areas (N,), m², from the two triangles of each quadrilateral."""
        return self._area_centroid[0]

    @property
    def centroid(self) -> np.ndarray:
        """Panel area centroids (N, 3), geometry frame, m."""
        return self._area_centroid[1]

    @cached_property
    def counts_load(self) -> np.ndarray:
        """(N,) bool: the panels whose loads enter the totals (not on a NOLOAD surface)."""
        return np.array([s.load for s in self.geometry.surfaces], dtype=bool)[self.surface]

    @cached_property
    def sees_freestream(self) -> np.ndarray:
        """(N,) bool: the panels whose boundary condition has the freestream and the
        rotation (not on a NOALBE surface)."""
        return np.array([s.albe for s in self.geometry.surfaces], dtype=bool)[self.surface]

    @cached_property
    def wake_closed(self) -> np.ndarray:
        """(N,) bool: the trailing-edge panels of NOWAKE surfaces, whose condition is
        ΣΓ_strip = 0 instead of flow tangency (AVL's NOWAKE)."""
        flags = np.array([not s.wake for s in self.geometry.surfaces], dtype=bool)[self.surface]
        n_chord = np.asarray(self.n_chord)[self.surface]
        return flags & (self.chord_index == n_chord)

    @property
    def n_panels(self) -> int:
        return int(self.ra.shape[0])

    @property
    def n_strips_total(self) -> int:
        return int(sum(self.n_strips))

    @property
    def ids(self) -> np.ndarray:
        """Panel ids 1..N (docs/conventions.md)."""
        return np.arange(1, self.n_panels + 1)

    @property
    def control_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.controls)

    def control_index(self, name: str) -> int:
        """Index of a control by name; GeometryError listing the known ones otherwise."""
        for i, c in enumerate(self.controls):
            if c.name == name:
                return i
        raise GeometryError(
            f"unknown control {name!r}: this geometry has {list(self.control_names) or 'none'}",
            self.geometry.source,
        )

    def check_deflectable(self, name: str) -> None:
        """GeometryError unless ``name`` is a control that moves at least one panel."""
        if not self.controls[self.control_index(name)].moves_any:
            raise GeometryError(f"control {name!r} moves no panel (defined on one section "
                                "only, its gain zero or its hinge at the trailing edge): "
                                "deflecting it would change nothing",
                                self.geometry.source)  # fmt: skip


_X = np.array([1.0, 0.0, 0.0])


@dataclass
class _Strips:
    """Strip arrays of one side of a surface (S strips, C chordwise panels)."""

    le_a: np.ndarray  # (S, 3) leading edge at the A edge
    le_b: np.ndarray  # (S, 3) leading edge at the B edge
    chord_a: np.ndarray  # (S,)
    chord_b: np.ndarray
    le_c: np.ndarray  # (S, 3) leading edge at the control station
    chord_c: np.ndarray
    theta: np.ndarray  # (S, C) incidence − camber angle at each control point (rad)
    xcp: np.ndarray  # (S, C) control-point chord fractions (moved by CLAF)
    ctrl_coef: dict[str, np.ndarray]  # name -> (S, C) rad of deflection per rad of variable
    ctrl_hinge: dict[str, np.ndarray]  # name -> (S, 3) unit hinge vector
    polar: np.ndarray  # (S, 6) CDCL polar, linear between the sections (AVL's CLCD)


def _interval_fractions(surf: Surface, source: str | None) -> list[tuple[np.ndarray, ...]]:
    """(edge fractions, control-station fractions, spacing) for each section interval.

    Per-section Nspan/Sspace: each interval spaced on its own (AVL's SPACER over 2n
    sub-intervals). Surface-level Nspan/Sspace: as AVL does, one distribution over the whole
    y–z arc length of the *unscaled* sections (before the surface's SCALE), the edge node
    nearest to each interior section moved onto it and the nodes in between remapped
    linearly.
    """
    secs = surf.sections
    if surf.n_span is None:
        return [spanwise_spacing(int(s.n_span), float(s.s_space or 0.0)) for s in secs[:-1]]
    if surf.spacing_yz is not None:
        yz = np.array(surf.spacing_yz, dtype=float)
    else:  # unscaled (AVL)
        yz = np.array([s.le[1:] for s in secs]) / np.asarray(surf.span_scale)
    seg = np.hypot(*(yz[1:] - yz[:-1]).T)
    s_sec = np.concatenate([[0.0], np.cumsum(seg)])
    edges, stations = spanwise_spacing(surf.n_span, float(surf.s_space or 0.0))
    node = [0]
    for k in range(1, len(secs) - 1):
        node.append(int(np.argmin(np.abs(edges * s_sec[-1] - s_sec[k]))))
    node.append(surf.n_span)
    out = []
    for k in range(len(secs) - 1):
        i0, i1 = node[k], node[k + 1]
        if i1 <= i0:
            raise GeometryError(
                f"surface {surf.name!r}: Nspan = {surf.n_span} leaves no strip between "
                f"sections {k + 1} and {k + 2}; increase Nspan or give Nspan per section",
                source,
                surf.line,
            )
        e = edges[i0 : i1 + 1]
        c = stations[i0:i1]
        e, c = (e - e[0]) / (e[-1] - e[0]), (c - e[0]) / (e[-1] - e[0])
        out.append(_subdivided(e, c, surf.span_subdivide))
    return out


def _subdivided(edges: np.ndarray, stations: np.ndarray, k: int) -> tuple[np.ndarray, ...]:
    """Each strip [edges[j], edges[j+1]] split into ``k`` equal strips, each with its
    control station at the fraction of its width the strip's ``stations[j]`` has
    (``Surface.span_subdivide``; k = 1: unchanged)."""
    if k == 1:
        return edges, stations
    lo, width = edges[:-1], np.diff(edges)
    rel = (stations - lo) / width
    fine_lo = (lo[:, None] + width[:, None] * (np.arange(k) / k)).ravel()
    fine_stations = fine_lo + np.repeat(width * rel / k, k)
    return np.append(fine_lo, edges[-1]), fine_stations


def _slope(sec: Section, xcp: np.ndarray) -> np.ndarray:
    """The section's mean-line slope at chord fractions xcp, read from its AVL slope table
    with AVL's Akima interpolation (testbed.vlm.airfoil; docs/vlm.md, "Camber lines")."""
    if sec.camber_table is not None:
        return sec.camber_table.slope_at(xcp)
    if sec.camber is None:
        return np.zeros_like(xcp)
    return naca4_table(sec.camber, *sec.camber_range).slope_at(xcp)


def _find_control(controls: tuple[ControlDef, ...], name: str) -> ControlDef | None:
    for c in controls:
        if c.name == name:
            return c
    return None


def _surface_strips(
    surf: Surface,
    names: list[str],
    edges_c: np.ndarray,
    xcp_std: np.ndarray,
    source: str | None,
    design: Mapping[str, float] | None = None,
) -> _Strips:
    """Lay out the strips of one surface (original side), interval by interval."""
    secs = surf.sections
    c_space = surf.c_space
    parts: dict[str, list[np.ndarray]] = {
        k: [] for k in ("le_a", "le_b", "ch_a", "ch_b", "le_c", "ch_c", "theta", "xcp", "polar")
    }
    coef: dict[str, list[np.ndarray]] = {n: [] for n in names}
    hinge: dict[str, list[np.ndarray]] = {n: [] for n in names}
    for i, (fe, fc) in enumerate(_interval_fractions(surf, source)):
        s0, s1 = secs[i], secs[i + 1]
        p0, p1 = np.asarray(s0.le), np.asarray(s1.le)
        if np.allclose(p0[1:], p1[1:]):
            raise GeometryError(
                f"surface {surf.name!r}: sections {i + 1} and {i + 2} have the same y and z; "
                "a strip needs spanwise extent",
                source,
                s1.line,
            )
        c0, c1 = s0.chord, s1.chord
        fa, fb = fe[:-1], fe[1:]
        parts["le_a"].append(p0 + fa[:, None] * (p1 - p0))
        parts["le_b"].append(p0 + fb[:, None] * (p1 - p0))
        parts["ch_a"].append(c0 + fa * (c1 - c0))
        parts["ch_b"].append(c0 + fb * (c1 - c0))
        parts["le_c"].append(p0 + fc[:, None] * (p1 - p0))
        # AVL: a section without CDCL has a zero polar, interpolated all the same
        q0, q1 = (np.asarray(sec.polar or np.zeros(6), dtype=float) for sec in (s0, s1))
        parts["polar"].append((1.0 - fc)[:, None] * q0 + fc[:, None] * q1)
        chc = c0 + fc * (c1 - c0)
        parts["ch_c"].append(chc)
        # AVL: incidence from chord-weighted sin/cos, camber slope chord-weighted
        w0, w1 = (1.0 - fc) * c0, fc * c1
        # CLAF chord-weighted too (AVL's CLAFC); it moves the control points
        if s0.claf != 1.0 or s1.claf != 1.0:
            xcp = control_fractions(edges_c.size - 1, c_space, (w0 * s0.claf + w1 * s1.claf) / chc)
        else:
            xcp = np.broadcast_to(xcp_std, (fc.size, xcp_std.size))
        parts["xcp"].append(xcp)
        ch_sin = w0 * np.sin(s0.incidence) + w1 * np.sin(s1.incidence)
        ch_cos = w0 * np.cos(s0.incidence) + w1 * np.cos(s1.incidence)
        inc = np.arctan2(ch_sin, ch_cos) + _design_incidence(s0, s1, w0, w1, ch_sin, ch_cos,
                                                            design or {})  # fmt: skip
        slope = (w0[:, None] * _slope(s0, xcp) + w1[:, None] * _slope(s1, xcp)) / chc[:, None]
        parts["theta"].append(inc[:, None] - np.arctan(slope))
        for name in names:
            k0, k1 = _find_control(s0.controls, name), _find_control(s1.controls, name)
            cf = np.zeros(xcp.shape)
            hv = np.tile(_X, (fc.size, 1))
            if k0 is not None and k1 is not None:
                cf, h = _control_coverage(k0, k1, p0, p1, c0, c1, fc, chc, edges_c)
                hv = np.tile(h, (fc.size, 1))
            coef[name].append(cf)
            hinge[name].append(hv)
    cat = {k: np.concatenate(v) for k, v in parts.items()}
    return _Strips(
        cat["le_a"],
        cat["le_b"],
        cat["ch_a"],
        cat["ch_b"],
        cat["le_c"],
        cat["ch_c"],
        cat["theta"],
        cat["xcp"],
        {n: np.concatenate(v) for n, v in coef.items()},
        {n: np.concatenate(v) for n, v in hinge.items()},
        cat["polar"],
    )


def _design_incidence(s0: Section, s1: Section, w0, w1, ch_sin, ch_cos,
                      values: Mapping[str, float]) -> np.ndarray | float:  # fmt: skip
    """The strips' incidence change (rad) from the design variables' values (deg), AVL's
    linearisation: with the chord vectors' sin/cos components chord-weighted between the
    sections, d(sin)/dδ = Σ w g cos(i) and d(cos)/dδ = −Σ w g sin(i) (g the section's
    weight, per degree), so ∂ainc/∂δ = (cos·d sin − sin·d cos)/(sin² + cos²)."""
    total = 0.0
    for name, value in values.items():
        g0 = sum(w for n, w in s0.design if n == name)
        g1 = sum(w for n, w in s1.design if n == name)
        if value == 0.0 or (g0 == 0.0 and g1 == 0.0):
            continue
        rad = math.radians(1.0)
        d_sin = rad * (w0 * g0 * math.cos(s0.incidence) + w1 * g1 * math.cos(s1.incidence))
        d_cos = -rad * (w0 * g0 * math.sin(s0.incidence) + w1 * g1 * math.sin(s1.incidence))
        total = total + value * (ch_cos * d_sin - ch_sin * d_cos) / (ch_sin**2 + ch_cos**2)
    return total


def _control_coverage(
    k0: ControlDef,
    k1: ControlDef,
    p0: np.ndarray,
    p1: np.ndarray,
    c0: float,
    c1: float,
    fc: np.ndarray,
    chc: np.ndarray,
    edges_c: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Deflection per unit control variable (S, C; gain × hinge coverage) and unit hinge
    vector (3,).

    As AVL: hinge x/c chord-weighted between the sections; a panel moves by the fraction of
    its chord lying aft of the hinge (ahead of |x_hinge| for a negative x_hinge); gain
    interpolated linearly; hinge axis from the first section's vector or, if zero, along
    the hinge line between the two sections.
    """
    xhd = (1.0 - fc) * c0 * k0.x_hinge + fc * c1 * k1.x_hinge
    xh = xhd / chc
    lo = np.where(xhd >= 0.0, xh, 0.0)
    hi = np.where(xhd >= 0.0, 1.0, -xh)
    x1, x2 = edges_c[:-1][None, :], edges_c[1:][None, :]
    frac = np.clip(np.minimum(hi[:, None], x2) - np.maximum(lo[:, None], x1), 0.0, None)
    frac /= x2 - x1
    # AVL: deflection = gain × control variable (both in degrees, so gain is a plain ratio)
    gain = (1.0 - fc) * k0.gain + fc * k1.gain
    hvec = np.asarray(k0.hinge_vector, dtype=float)
    if not np.any(hvec):
        hvec = np.array(
            [
                p1[0] + abs(c1 * k1.x_hinge) - p0[0] - abs(c0 * k0.x_hinge),
                p1[1] - p0[1],
                p1[2] - p0[2],
            ]
        )
    return gain[:, None] * frac, hvec / np.linalg.norm(hvec)


def _mirror(st: _Strips, ydup: float, sign_dup: dict[str, float]) -> _Strips:
    """Image of the strips about y = ydup, ordered tip → root, with A/B swapped so that the
    image's bound vortices still run towards +y. As AVL's SDUPL: incidence and camber
    copied, hinge y component negated and deflection × (−SgnDup)."""

    def m(p: np.ndarray) -> np.ndarray:
        q = p.copy()
        q[..., 1] = 2.0 * ydup - q[..., 1]
        return q[::-1]

    hinge = {}
    for n, h in st.ctrl_hinge.items():
        q = h.copy()
        q[:, 1] = -q[:, 1]
        hinge[n] = q[::-1]
    return _Strips(
        le_a=m(st.le_b),
        le_b=m(st.le_a),
        chord_a=st.chord_b[::-1].copy(),
        chord_b=st.chord_a[::-1].copy(),
        le_c=m(st.le_c),
        chord_c=st.chord_c[::-1].copy(),
        theta=st.theta[::-1].copy(),
        xcp=st.xcp[::-1].copy(),
        ctrl_coef={n: -sign_dup[n] * c[::-1] for n, c in st.ctrl_coef.items()},
        ctrl_hinge=hinge,
        polar=st.polar[::-1].copy(),
    )


def _concatenate(parts: list[_Strips]) -> _Strips:
    """The strips of several sides of one surface, in order, as one set."""
    if len(parts) == 1:
        return parts[0]
    cat = {f.name: np.concatenate([getattr(p, f.name) for p in parts])
           for f in fields(_Strips) if f.name not in ("ctrl_coef", "ctrl_hinge")}  # fmt: skip
    for key in ("ctrl_coef", "ctrl_hinge"):
        cat[key] = {n: np.concatenate([getattr(p, key)[n] for p in parts])
                    for n in getattr(parts[0], key)}  # fmt: skip
    return _Strips(**cat)


def _panels(
    s: _Strips, edges: np.ndarray, xvr: np.ndarray, xcp: np.ndarray, names: list[str]
) -> dict[str, np.ndarray]:
    """Panel arrays (strip-major, chordwise fastest) for one side of a surface."""
    n_s, n_c = s.theta.shape
    n = n_s * n_c

    def along(le: np.ndarray, chord: np.ndarray, frac: np.ndarray) -> np.ndarray:
        # frac: (C,) common to every strip, or (S, C) per strip
        return le[:, None, :] + (chord[:, None] * np.atleast_2d(frac))[:, :, None] * _X

    ra = along(s.le_a, s.chord_a, xvr)
    rb = along(s.le_b, s.chord_b, xvr)
    rv = along(s.le_c, s.chord_c, xvr)
    rc = along(s.le_c, s.chord_c, s.xcp)
    ea = along(s.le_a, s.chord_a, edges)
    eb = along(s.le_b, s.chord_b, edges)
    corners = np.stack([ea[:, :-1], eb[:, :-1], eb[:, 1:], ea[:, 1:]], axis=2)
    # AVL ENCALC: ES = strip normal in the y–z plane, EB = bound-vortex direction,
    # EC = chord line tilted by θ, n = unit(EC × EB).
    d = rb - ra
    dyz = np.hypot(d[..., 1], d[..., 2])
    es_y, es_z = -d[..., 2] / dyz, d[..., 1] / dyz
    eb = d / np.linalg.norm(d, axis=-1, keepdims=True)
    th = s.theta
    ec = np.stack([np.cos(th), -np.sin(th) * es_y, -np.sin(th) * es_z], axis=-1)
    normal = cross(ec, eb)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    # trailing-leg pieces on the surface: TE of edge A → A (runs forward), B → TE of edge B
    te_a = s.le_a[:, 0] + s.chord_a
    te_b = s.le_b[:, 0] + s.chord_b
    leg_vec = np.zeros((n_s, n_c, 2, 3))
    leg_vec[..., 0, 0] = ra[..., 0] - te_a[:, None]
    leg_vec[..., 1, 0] = te_b[:, None] - rb[..., 0]
    leg_mid = np.stack([ra, rb], axis=2).copy()
    leg_mid[..., 0, 0] = 0.5 * (ra[..., 0] + te_a[:, None])
    leg_mid[..., 1, 0] = 0.5 * (rb[..., 0] + te_b[:, None])
    dnormal = {}
    for name in names:
        h = np.broadcast_to(s.ctrl_hinge[name][:, None, :], normal.shape)
        dnormal[name] = (s.ctrl_coef[name][..., None] * cross(h, normal)).reshape(n, 3)
    return {
        "ra": ra.reshape(n, 3),
        "rb": rb.reshape(n, 3),
        "rv": rv.reshape(n, 3),
        "rc": rc.reshape(n, 3),
        "normal": normal.reshape(n, 3),
        "leg_mid": leg_mid.reshape(n, 2, 3),
        "leg_vec": leg_vec.reshape(n, 2, 3),
        "corners": corners.reshape(n, 4, 3),
        "width": np.repeat(dyz[:, 0], n_c),
        "chord": np.repeat(s.chord_c, n_c),
        "quarter_chord": np.repeat(s.le_c + 0.25 * s.chord_c[:, None] * _X, n_c, axis=0),
        "polar": np.repeat(s.polar, n_c, axis=0),
        "strip_in_surface": np.repeat(np.arange(1, n_s + 1), n_c),
        "chord_index": np.tile(np.arange(1, n_c + 1), n_s),
        "dnormal": dnormal,
    }


def panel_count(geom: Geometry) -> int:
    """The number of panels :func:`build_lattice` makes of a (validated) geometry."""
    n = 0
    for surf in geom.surfaces:
        strips = surf.n_span * surf.span_subdivide if surf.n_span is not None else sum(
            sec.n_span or 0 for sec in surf.sections[:-1]
        )  # fmt: skip
        n += surf.n_chord * strips * (2 if surf.y_duplicate is not None else 1)
    return n


def solver_bytes(n_panels: int) -> float:
    """Memory the solver needs for an n-panel lattice (bytes): about eight n × n double
    matrices (normalwash, induced velocities ×3, LU, inverse, its induced field)."""
    n = float(n_panels)
    return 64.0 * n * n if n < 1e100 else math.inf


def build_lattice(geom: Geometry, limits: Limits | None = None) -> Lattice:
    """Panel the geometry (docs/conventions.md numbering; the module docstring has the
    rules). A lattice whose solver would need more memory than ``limits.max_memory_gb``
    (default :meth:`Limits.from_env`) is refused before anything is allocated."""
    lim = limits if limits is not None else Limits.from_env()
    n = panel_count(geom)
    need = solver_bytes(n) / 2**30
    check(need, lim.max_memory_gb, f"{n} panels: the solver would need about {need:.1f} GiB",
          "max_memory_gb", "GiB", geom.source)  # fmt: skip
    names = list(geom.control_names)
    blocks = []
    surface_names, n_chord, n_strips = [], [], []
    strip_offset = 0
    for si, surf in enumerate(geom.surfaces):
        edges, xvr, xcp = chordwise_spacing(surf.n_chord, surf.c_space)
        st = _surface_strips(surf, names, edges, xcp, geom.source, geom.design_values)
        sides = [(st, False)]
        if surf.y_duplicate is not None:
            sign = {}
            for n in names:
                first = next(
                    (c for sec in surf.sections for c in sec.controls if c.name == n), None
                )
                sign[n] = 1.0 if first is None else first.sign_duplicate
            sides.insert(0, (_mirror(st, surf.y_duplicate, sign), True))
        # both sides panelled at once (the panel formulas act strip by strip; one call
        # halves their fixed cost), the image first
        b = _panels(_concatenate([side for side, _ in sides]), edges, xvr, xcp, names)
        b["strip"] = b["strip_in_surface"] - 1 + strip_offset
        k = b["ra"].shape[0]
        b["surface"] = np.full(k, si)
        b["component"] = np.full(k, surf.component)
        b["image"] = np.concatenate(
            [np.full(side.theta.size, is_image) for side, is_image in sides]
        )
        blocks.append(b)
        local = sum(side.theta.shape[0] for side, _ in sides)
        surface_names.append(surf.name)
        n_chord.append(surf.n_chord)
        n_strips.append(local)
        strip_offset += local
    cat = {k: np.concatenate([b[k] for b in blocks]) for k in blocks[0] if k != "dnormal"}
    controls = tuple(
        ControlPanels(n, np.concatenate([b["dnormal"][n] for b in blocks])) for n in names
    )
    for c in controls:
        if not c.moves_any:
            warnings.warn(InputWarning(
                f"control {c.name!r} moves no panel (defined on one section only, its gain zero "
                "or its hinge at the trailing edge): deflecting it changes nothing",
                geom.source), stacklevel=2)  # fmt: skip
    return Lattice(
        geometry=geom,
        ra=cat["ra"],
        rb=cat["rb"],
        rv=cat["rv"],
        rc=cat["rc"],
        normal=cat["normal"],
        leg_mid=cat["leg_mid"],
        leg_vec=cat["leg_vec"],
        corners=cat["corners"],
        surface=cat["surface"],
        component=cat["component"],
        strip=cat["strip"],
        strip_in_surface=cat["strip_in_surface"],
        chord_index=cat["chord_index"],
        image=cat["image"],
        width=cat["width"],
        chord=cat["chord"],
        quarter_chord=cat["quarter_chord"],
        polar=cat["polar"],
        controls=controls,
        surface_names=tuple(surface_names),
        n_chord=tuple(n_chord),
        n_strips=tuple(n_strips),
    )
