"""Damage descriptions: which panels are lost, in what order damage grows, and how a
continuous damage size θ maps to aerodynamics (paper Sec. III.B and IV.B, Figs. 7–8).

Three kinds, each resolved against a :class:`~testbed.vlm.lattice.Lattice`:

* :class:`PanelSet` — explicit panel ids (1-based, docs/conventions.md);
* :class:`TipLoss` — the ``strips`` outermost strips (or the strips whose centres lie in the
  outer ``span_fraction`` of the semispan, or outboard of the spanwise station ``station_m``)
  of a named surface and side;
* :class:`Hole` — panels of one surface side within a ``size`` of a centre (strip index,
  chordwise position — both may be half-integers), in the L1 metric (``shape="diamond"``,
  the paper's 8-panel hole is the diamond of size 1.5 centred between two strips) or the
  L∞ metric with a chordwise/spanwise aspect (``shape="rectangle"``); or, in geometric form,
  within half-sizes ``half_span_m`` (metres) and ``half_chord_xc`` (chord fraction) of a
  centre at station ``centre_station_m`` and chord fraction ``centre_xc``.

**Geometric coordinates** (so that one damage applies to lattices of different panelling —
the six-DOF truth flies a finer lattice than the estimators): on one side of a surface a
panel occupies the cell [s0, s1] × [xc0, xc1] — s the spanwise station, metres along the
side's y–z trace from the inboard edge of its root strip (arc length through any dihedral
break), xc the chord fraction of the strip's local chord (0 leading edge, 1 trailing edge).
A panel's *centre* is its cell's centre: the mid-station of its strip (the area centroid
of a tapered strip lies a few thousandths of a strip width inboard of it) and the mid
chord fraction (which is exactly the area centroid's chord fraction). A :class:`DamageRegion`
is a union of cells on one surface side; it covers the panels whose centre lies in a cell,
each cell taken half-open, [s0, s1) × [xc0, xc1) with a tolerance of 1e-9 (of the side's
span, resp. of the chord), so a centre on an edge shared by two cells belongs to exactly one
and a union of adjacent cells has no seam. Every :class:`ResolvedDamage` carries the region
of its removed panels' cells; :func:`transfer` finds the panels that region covers on
another lattice. With nested panelling (:func:`~testbed.vlm.geometry.refine_geometry`, equal
chordwise spacing) these are exactly the fine panels that subdivide the removed coarse ones.

Each kind has a **growth ordering** — the order in which panels are lost as the damage
grows — used by the parameterised-damage filter (paper formulation 2): tip loss from the
tip inwards, strip by strip, each strip leading edge → trailing edge; holes outwards from the
centre (by the shape's metric, ties by Euclidean distance, then panel id; the geometric form
measures in units of its half-sizes); an explicit set in the order given. The ordering
extends past the true damage (``max_size``) so that a filter can over-estimate.

**Continuous size rule.** θ ∈ [0, len(ordering)]; the aerodynamic state at θ is the linear
interpolation between the integer sizes n = ⌊θ⌋ and n + 1 (the first n, resp. n + 1, panels
of the ordering removed), weight θ − n. This is continuous everywhere and linear between
integers (piecewise smooth), so an EKF can differentiate it; the derivative on each piece is
the difference between neighbouring integer sizes (one-sided, forward, at integers).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, replace

import numpy as np

from testbed.common.errors import DamageError, InputError
from testbed.damage.neighbourhood import surface_grid_index
from testbed.damage.panelset import parse_panel_list
from testbed.vlm.lattice import Lattice

SIDES = ("left", "right")
_TOL = 1e-9  # relative: of a side's span (stations), of the chord (chord fractions)


@dataclass(frozen=True)
class PanelSet:
    """Explicit damage: 1-based panel ids (docs/conventions.md), as a sequence of ids or a
    list string such as ``"153,157-159,162-164,168"`` (checked against the lattice when
    resolved). ``ordering`` (optional) is the growth order."""

    ids: tuple[int, ...] | str
    ordering: tuple[int, ...] | None = None
    allow_whole: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.ids, str):
            object.__setattr__(self, "ids", tuple(int(i) for i in self.ids))
        if self.ordering is not None:
            object.__setattr__(self, "ordering", tuple(int(i) for i in self.ordering))

    def resolve(self, lattice: Lattice) -> ResolvedDamage:
        _check_whole_aircraft(lattice)
        given = self.ids
        if isinstance(given, str):
            try:
                given = parse_panel_list(given, lattice.n_panels, "panel set")
            except InputError as exc:
                raise DamageError(exc.reason) from None
        ids = _check_ids(given, lattice)
        order = _check_ids(self.ordering, lattice) if self.ordering else ids
        if not set(ids) <= set(order):
            raise DamageError("ordering must contain every damaged panel")
        # the damaged panels first, in ordering order, then the rest of the ordering
        first = [i for i in order if i in set(ids)]
        rest = [i for i in order if i not in set(ids)]
        removed = np.array(sorted(ids), dtype=int) - 1
        _check_not_whole(removed, lattice, self.allow_whole)
        order = np.array(first + rest, dtype=int) - 1
        return ResolvedDamage(removed, order, "panels", _region_of(lattice, removed))


@dataclass(frozen=True)
class TipLoss:
    """Loss of a surface's tip on one side: ``strips`` outermost strips, those whose centre
    lies in the outer ``span_fraction`` of that side's span, or (geometric form, the same
    damage on any lattice) those whose centre lies outboard of ``station_m`` — metres along
    the side's y–z trace from its root (module docstring; a centre exactly on the station is
    lost). Give exactly one of the three. ``max_strips`` bounds the growth ordering (default:
    twice the damage, at most the side's strips). ``side`` None: the surface's one side, for
    a surface that is not mirrored (a fin has no side)."""

    surface: str
    side: str | None
    strips: int | None = None
    span_fraction: float | None = None
    max_strips: int | None = None
    allow_whole: bool = False
    station_m: float | None = None

    def __post_init__(self) -> None:
        given = [v for v in (self.strips, self.span_fraction, self.station_m) if v is not None]
        if len(given) != 1:
            raise DamageError("tip loss: give exactly one of strips, span_fraction or station_m")
        for name in ("strips", "max_strips"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int | np.integer)):
                raise DamageError(f"tip loss {name} = {v!r}: expected a whole number")

    def resolve(self, lattice: Lattice) -> ResolvedDamage:
        _check_whole_aircraft(lattice)
        if self.side is None:
            return replace(self, side=_only_side(lattice, self.surface)).resolve(lattice)
        grid, side_strips = _side_grid(lattice, self.surface, self.side)
        n_side = grid.shape[0]
        if self.station_m is not None:
            n = self._strips_outboard(lattice, grid)
        elif self.strips is not None:
            n = int(self.strips)
            if not 1 <= n <= n_side:
                raise DamageError(
                    f"tip loss of {n} strips on {self.surface!r} {self.side}: "
                    f"that side has 1..{n_side} strips"
                )
        else:
            f = float(self.span_fraction)
            if not 0.0 < f <= 1.0 or not math.isfinite(f):
                raise DamageError(f"tip loss span_fraction = {f}: expected 0 < f <= 1")
            # strip centres' distance from the root, as a fraction of the side's span
            yz = lattice.rc[grid[:, 0]][:, 1:]
            root = yz[0]
            dist = np.hypot(*(yz - root).T)
            edge = lattice.ra[grid[-1, 0]][1:], lattice.rb[grid[-1, 0]][1:]
            span = max(np.hypot(*(e - root)) for e in edge)
            n = int(np.count_nonzero(dist / span > 1.0 - f))
            if n == 0:
                raise DamageError(
                    f"tip loss span_fraction = {f}: no strip centre lies in the outer part"
                )
        n_max = self.max_strips if self.max_strips is not None else min(n_side, 2 * n)
        if not n <= n_max <= n_side:
            raise DamageError(f"tip loss max_strips = {n_max}: expected {n}..{n_side}")
        order = grid[::-1][:n_max].ravel()  # tip strip first, LE -> TE within a strip
        removed = np.sort(grid[::-1][:n].ravel())
        _check_not_whole(removed, lattice, self.allow_whole)
        groups = np.arange(n_max + 1) * grid.shape[1]  # whole strips
        return ResolvedDamage(removed, order, "tip", _region_of(lattice, removed), groups)

    def _strips_outboard(self, lattice: Lattice, grid: np.ndarray) -> int:
        """How many strips of the side (root → tip ``grid``) have their centre outboard of
        ``station_m``."""
        station = float(self.station_m)
        cells = _side_cells(lattice, grid)
        span = float(cells[-1, 0, 1])
        if not (math.isfinite(station) and 0.0 <= station < span):
            raise DamageError(f"tip loss station_m = {station:g}: expected 0 <= station_m < "
                              f"{span:g} m (the span of {self.surface!r} {self.side} along "
                              "its y–z trace)")  # fmt: skip
        centre = 0.5 * (cells[:, 0, 0] + cells[:, 0, 1])
        # half-open as a region's cells: a centre on the station is outboard of it
        n = int(np.count_nonzero(centre >= station - _TOL * max(span, 1.0)))
        if n == 0:
            raise DamageError(f"tip loss station_m = {station:g}: no strip centre lies outboard "
                              f"(the tip strip's centre is at {centre[-1]:g} m)")  # fmt: skip
        return n


@dataclass(frozen=True)
class Hole:
    """A hole in one side of a surface, in one of two forms (give exactly one).

    Panel units: panels within ``size`` of (centre_strip, centre_chord), counted on that
    side from the root (strip 1 = root strip) and from the leading edge (chordwise 1 =
    leading-edge panel); half-integers put the centre between panels. ``aspect`` (rectangle
    only) scales the chordwise distance. ``max_size`` bounds the growth ordering (default
    2 × size).

    Geometric (the same hole on any lattice): panels whose centre (module docstring) lies
    within d <= 1 of (centre_station_m, centre_xc), d = |Δs|/half_span_m + |Δxc|/half_chord_xc
    (diamond) or max(|Δs|/half_span_m, |Δxc|/half_chord_xc) (rectangle); s in metres along the
    side's y–z trace from its root, xc a chord fraction. ``aspect`` must stay 1 (the two
    half-sizes set it); ``max_size`` is then the ordering's reach in d (default 2, i.e. twice
    the half-sizes).
    """

    surface: str
    side: str | None  # None: the one side of a surface that is not mirrored (a fin)
    centre_strip: float | None = None
    centre_chord: float | None = None
    size: float | None = None
    shape: str = "diamond"
    aspect: float = 1.0
    max_size: float | None = None
    allow_whole: bool = False
    centre_station_m: float | None = None
    centre_xc: float | None = None
    half_span_m: float | None = None
    half_chord_xc: float | None = None

    _INDEX = ("centre_strip", "centre_chord", "size")
    _GEOMETRIC = ("centre_station_m", "centre_xc", "half_span_m", "half_chord_xc")

    def __post_init__(self) -> None:
        index = [getattr(self, k) is not None for k in self._INDEX]
        geometric = [getattr(self, k) is not None for k in self._GEOMETRIC]
        if any(index) == any(geometric):
            raise DamageError(
                "hole: give one form — centre_strip, centre_chord and size (panel units) or "
                "centre_station_m, centre_xc, half_span_m and half_chord_xc (metres and chord "
                "fractions)" + (", not both" if any(index) else "")
            )
        keys, given = (self._INDEX, index) if any(index) else (self._GEOMETRIC, geometric)
        missing = [k for k, g in zip(keys, given, strict=True) if not g]
        if missing:
            raise DamageError(f"hole: {', '.join(missing)} missing (this form needs "
                              f"{', '.join(keys)})")  # fmt: skip
        if any(geometric) and self.aspect != 1.0:
            raise DamageError(f"hole aspect = {self.aspect:g}: the geometric form takes its "
                              "aspect from half_span_m and half_chord_xc")  # fmt: skip

    @property
    def geometric(self) -> bool:
        """True for the geometric form (metres and chord fractions)."""
        return self.centre_station_m is not None

    def _distance(self, ds: np.ndarray, dc: np.ndarray) -> np.ndarray:
        if self.shape == "diamond":
            return np.abs(ds) + np.abs(dc)
        if self.shape == "rectangle":
            return np.maximum(np.abs(ds), np.abs(dc) / self.aspect)
        raise DamageError(f"hole shape {self.shape!r}: expected 'diamond' or 'rectangle'")

    def resolve(self, lattice: Lattice) -> ResolvedDamage:
        _check_whole_aircraft(lattice)
        if self.side is None:
            return replace(self, side=_only_side(lattice, self.surface)).resolve(lattice)
        grid, _ = _side_grid(lattice, self.surface, self.side)
        if self.geometric:
            ds, dc, size, max_size = self._geometric_offsets(lattice, grid)
        else:
            ds, dc, size, max_size = self._index_offsets(*grid.shape)
        d = self._distance(ds, dc)
        inside = d <= size + 1e-9
        if not inside.any():
            what = "" if self.geometric else f" of size {self.size}"
            raise DamageError(f"hole{what} contains no panel centre")
        reach = d <= max_size + 1e-9
        ids = grid[reach]
        rank = np.round(d[reach], 9)
        key = np.lexsort((ids, np.hypot(ds, dc)[reach], rank))
        order = ids[key]
        removed = np.sort(grid[inside])
        _check_not_whole(removed, lattice, self.allow_whole)
        # rings of equal distance from the centre, in the ordering's order
        _, counts = np.unique(rank[key], return_counts=True)
        groups = np.concatenate([[0], np.cumsum(counts)])
        return ResolvedDamage(removed, order, "hole", _region_of(lattice, removed), groups)

    def _index_offsets(self, n_s: int, n_c: int) -> tuple[np.ndarray, np.ndarray, float, float]:
        """Panel-unit offsets (strips, chordwise panels) of each panel from the centre, the
        size and the ordering's reach."""
        for v, what in ((self.centre_strip, "centre_strip"), (self.centre_chord, "centre_chord")):
            if not math.isfinite(v):
                raise DamageError(f"hole {what} = {v}: expected a finite number")
        if not (1 <= self.centre_strip <= n_s and 1 <= self.centre_chord <= n_c):
            raise DamageError(
                f"hole centre (strip {self.centre_strip}, chordwise {self.centre_chord}) lies "
                f"outside {self.surface!r} {self.side}: strips 1..{n_s}, chordwise 1..{n_c}"
            )
        if not self.size > 0 or not 0.01 <= self.aspect <= 100.0:
            raise DamageError(f"hole size {self.size:g} and aspect {self.aspect:g}: expected a "
                              "positive size and an aspect of 0.01..100")  # fmt: skip
        max_size = self.max_size if self.max_size is not None else 2.0 * self.size
        if not max_size >= self.size:  # (NaN too: its ordering would reach no panel)
            raise DamageError(f"hole max_size = {max_size}: expected a number at least its "
                              f"size {self.size:g}")  # fmt: skip
        s_idx, c_idx = np.meshgrid(np.arange(1, n_s + 1), np.arange(1, n_c + 1), indexing="ij")
        return s_idx - self.centre_strip, c_idx - self.centre_chord, self.size, max_size

    def _geometric_offsets(
        self, lattice: Lattice, grid: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float, float]:
        """Offsets of each panel centre from the centre in units of the half-sizes, the size
        (1) and the ordering's reach."""
        vals = [float(getattr(self, k)) for k in self._GEOMETRIC]
        for v, what in zip(vals, self._GEOMETRIC, strict=True):
            if not math.isfinite(v):
                raise DamageError(f"hole {what} = {v}: expected a finite number")
        station, xc, half_s, half_c = vals
        cells = _side_cells(lattice, grid)
        span = float(cells[-1, 0, 1])
        if not (0.0 <= station <= span and 0.0 <= xc <= 1.0):
            raise DamageError(
                f"hole centre (station {station:g} m, chord fraction {xc:g}) lies outside "
                f"{self.surface!r} {self.side}: stations 0..{span:g} m, chord fractions 0..1"
            )
        if not (half_s > 0.0 and half_c > 0.0):
            raise DamageError(f"hole half_span_m = {half_s:g}, half_chord_xc = {half_c:g}: "
                              "expected positive half-sizes")  # fmt: skip
        max_size = self.max_size if self.max_size is not None else 2.0
        if not max_size >= 1.0:
            raise DamageError(f"hole max_size = {max_size}: the geometric form's ordering "
                              "reach, in units of its half-sizes, expected >= 1")  # fmt: skip
        s_mid = 0.5 * (cells[..., 0] + cells[..., 1])
        xc_mid = 0.5 * (cells[..., 2] + cells[..., 3])
        return (s_mid - station) / half_s, (xc_mid - xc) / half_c, 1.0, max_size


@dataclass(frozen=True)
class ResolvedDamage:
    """Damage on a concrete lattice: 0-based ``removed`` indices and the growth ``ordering``
    (0-based, removed panels first). ``size`` = number of removed panels = true θ.

    ``region``: the removed panels' cells as a :class:`DamageRegion` — one, for a tip loss, a
    hole or a panel set on one surface side; a tuple of them, one per surface side in lattice
    order, for a panel set spanning several; None when nothing is removed. :func:`transfer`
    carries it to another lattice."""

    removed: np.ndarray
    ordering: np.ndarray
    kind: str
    region: DamageRegion | tuple[DamageRegion, ...] | None = None
    # sizes at which a whole group of the ordering is lost — strips of a tip loss, rings of
    # equal distance of a hole — from 0 to len(ordering) (None: every size, a panel set)
    groups: np.ndarray | None = None

    @property
    def regions(self) -> tuple[DamageRegion, ...]:
        """``region`` as a tuple whatever its form (empty when there is none)."""
        if self.region is None:
            return ()
        return self.region if isinstance(self.region, tuple) else (self.region,)

    @property
    def size(self) -> int:
        return int(self.removed.size)

    def removed_at(self, n: int) -> np.ndarray:
        """0-based indices removed at integer size n (the first n of the ordering)."""
        if not 0 <= n <= self.ordering.size:
            raise DamageError(f"damage size {n} outside 0..{self.ordering.size}")
        return self.ordering[:n]

    def interpolation(self, theta: float, grouped: bool = False) -> tuple[int, int, float]:
        """(n₀, n₁, weight) with θ = n₀ + weight (n₁ − n₀), per the module's continuous-size
        rule: between neighbouring integer sizes (n₁ = n₀ + 1), or with ``grouped``
        between the ends of neighbouring groups (:attr:`groups`; docs/damage.md, "Growth
        by groups"). θ is clipped to [0, len(ordering)] and the top segment is used at the
        end."""
        top = self.ordering.size
        t = min(max(float(theta), 0.0), float(top))
        if grouped and self.groups is not None:
            g = self.groups.tolist()  # bisect on a list: this runs several times a step
            k = min(bisect.bisect_right(g, t) - 1, len(g) - 2)
            n0, n1 = g[k], g[k + 1]
            return n0, n1, (t - n0) / (n1 - n0)
        n = min(int(math.floor(t)), top - 1)
        return n, n + 1, t - n


@dataclass(frozen=True)
class DamageRegion:
    """A damaged part of one side of a surface as a union of cells (s0, s1, xc0, xc1):
    spanwise stations s0 < s1 in metres along the side's y–z trace from its root and chord
    fractions xc0 < xc1 (module docstring). Lattice-independent, so it carries a damage from
    one panelling of an airframe to another (:func:`transfer`)."""

    surface: str
    side: str
    cells: tuple[tuple[float, float, float, float], ...]

    def __post_init__(self) -> None:
        if self.side not in SIDES:
            raise DamageError(f"damage region side {self.side!r}: expected 'left' or 'right'")
        cells = tuple(tuple(float(v) for v in c) for c in self.cells)
        if not cells:
            raise DamageError("damage region: no cells; expected at least one (s0, s1, xc0, xc1)")
        for c in cells:
            if (
                len(c) != 4
                or not all(math.isfinite(v) for v in c)
                or not (c[0] < c[1] and c[2] < c[3])
            ):
                raise DamageError(f"damage region cell {c}: expected finite (s0, s1, xc0, xc1) "
                                  "with s0 < s1 (m) and xc0 < xc1 (chord fractions)")  # fmt: skip
        object.__setattr__(self, "cells", cells)

    def panels(self, lattice: Lattice) -> np.ndarray:
        """Sorted 0-based indices of the panels of this surface side whose centre (the
        centre of its own cell) lies in a cell, each cell half-open [s0, s1) × [xc0, xc1)
        within a tolerance, so a centre on an edge shared by two cells counts once and a
        union of adjacent cells has no seam. Empty if the region covers no panel centre;
        DamageError if the lattice has no such surface or side."""
        grid, _ = _side_grid(lattice, self.surface, self.side)
        own = _side_cells(lattice, grid).reshape(-1, 4)
        tol_s = _TOL * max(float(own[:, 1].max()), 1.0)  # m: the side's span sets the scale
        s = 0.5 * (own[:, 0] + own[:, 1])[:, None]
        xc = 0.5 * (own[:, 2] + own[:, 3])[:, None]
        c = np.asarray(self.cells).T[:, None, :]  # (4, 1, K) against (P, 1) centres
        inside = (s >= c[0] - tol_s) & (s < c[1] - tol_s) & (xc >= c[2] - _TOL) & (xc < c[3] - _TOL)
        return np.sort(grid.ravel()[inside.any(axis=1)])


def transfer(damage: ResolvedDamage, target: Lattice) -> np.ndarray:
    """The damage's region carried to another lattice of the same airframe (e.g. the
    six-DOF truth's finer one): sorted 0-based indices of the target's panels it covers
    (:meth:`DamageRegion.panels`, each region of a multi-side panel set in turn).

    DamageError if the damage has no region, a region's surface or side is missing from the
    target, or a region covers no target panel (the target is too coarse to resolve it). The
    whole-side check of the descriptions is not repeated: the source damage passed it.
    """
    regions = damage.regions
    if not regions:
        raise DamageError("damage has no region (no panel removed): nothing to transfer")
    found = []
    for r in regions:
        try:
            idx = r.panels(target)
        except DamageError as exc:
            raise DamageError(f"cannot transfer the damage to this lattice: {exc.reason}") from None
        if idx.size == 0:
            cells = np.asarray(r.cells)
            raise DamageError(
                f"cannot transfer the damage to this lattice: its region on {r.surface!r} "
                f"{r.side} (stations {cells[:, 0].min():g}..{cells[:, 1].max():g} m, chord "
                f"fractions {cells[:, 2].min():g}..{cells[:, 3].max():g}) contains no panel "
                "centre of the target"
            )
        found.append(idx)
    return np.unique(np.concatenate(found))


def side_cells(lattice: Lattice, surface: str, side: str) -> tuple[np.ndarray, np.ndarray]:
    """One side of a surface: its panel grid (0-based ids, strips root → tip, chordwise
    LE → TE) and each panel's cell (s0, s1, xc0, xc1), shape (strips, chordwise, 4) —
    stations in metres along the side's y–z trace, chord fractions (module docstring)."""
    grid, _ = _side_grid(lattice, surface, side)
    return grid, _side_cells(lattice, grid)


def _side_cells(lattice: Lattice, grid: np.ndarray) -> np.ndarray:
    """(s0, s1, xc0, xc1) of each panel of one side's grid (strips root → tip, chordwise
    LE → TE), shape (strips, chordwise, 4).

    s: metres along the side's y–z trace (the strips' leading-edge ends, as the lattice
    puts strip edges on the lines between sections) from the root strip's inboard edge,
    summed strip by strip so a dihedral break is followed. xc: chord fractions of the panel
    edges at the strip's A edge — the same at every station of a surface, whose chordwise
    spacing is one distribution for all strips.
    """
    corners = lattice.corners
    le_a, le_b = corners[grid[:, 0], 0], corners[grid[:, 0], 1]  # strip LE at edges A, B
    if grid.shape[0] >= 2:
        # the inboard edge is the root strip's edge away from the next strip
        nxt = 0.5 * (le_a[1, 1:] + le_b[1, 1:])
        a_inboard = np.hypot(*(le_a[0, 1:] - nxt)) >= np.hypot(*(le_b[0, 1:] - nxt))
    else:
        # one strip: A lies towards the first section — inboard on the original side, and
        # the image's A/B are swapped (docs/conventions.md)
        a_inboard = not bool(lattice.image[grid[0, 0]])
    inner, outer = (le_a, le_b) if a_inboard else (le_b, le_a)
    width = np.hypot(*(outer[:, 1:] - inner[:, 1:]).T)
    s1 = np.cumsum(width)
    s0 = s1 - width
    x_le = le_a[:, 0][:, None]
    chord = corners[grid[:, -1], 3, 0][:, None] - x_le  # TE-A of the trailing-edge panel
    xc0 = (corners[grid, 0, 0] - x_le) / chord
    xc1 = (corners[grid, 3, 0] - x_le) / chord
    shape = grid.shape
    return np.stack(
        [np.broadcast_to(s0[:, None], shape), np.broadcast_to(s1[:, None], shape), xc0, xc1],
        axis=-1,
    )


def _region_of(
    lattice: Lattice, removed: np.ndarray
) -> DamageRegion | tuple[DamageRegion, ...] | None:
    """The cells of the removed panels, one :class:`DamageRegion` per surface side touched
    (a tuple if several, None if none)."""
    gone = np.zeros(lattice.n_panels, dtype=bool)
    gone[removed] = True
    regions = []
    for si, name in enumerate(lattice.surface_names):
        if not gone[lattice.surface == si].any():
            continue
        seen = set()
        for side in SIDES:
            try:
                grid, _ = _side_grid(lattice, name, side)
            except DamageError:  # an unmirrored surface off the plane of symmetry: one side
                continue
            first = int(grid.min())
            if first in seen:  # an unmirrored surface on the plane of symmetry: both names
                continue
            seen.add(first)
            hit = gone[grid]
            if hit.any():
                cells = _side_cells(lattice, grid)[hit]
                regions.append(DamageRegion(name, side, tuple(map(tuple, cells.tolist()))))
    if not regions:
        return None
    return regions[0] if len(regions) == 1 else tuple(regions)


def _check_ids(ids, lattice: Lattice) -> list[int]:
    out = [int(i) for i in ids]
    bad = [i for i in out if not 1 <= i <= lattice.n_panels]
    if bad:
        raise DamageError(f"panel id {bad[0]} is outside 1..{lattice.n_panels}")
    if len(set(out)) == lattice.n_panels:
        raise DamageError("damage removes every panel: no lifting surface left")
    return out


def _check_whole_aircraft(lattice: Lattice) -> None:
    """DamageError on a geometry with a y image plane (AVL's iYsym): the image makes every
    change symmetric, and damage is not (docs/vlm.md, "Image planes")."""
    if lattice.geometry.symmetry.iy != 0:
        raise DamageError(
            "the geometry has a y image plane (iYsym ≠ 0: AVL's symmetric half-model), so "
            "damage would be mirrored too; use the whole aircraft (--mirror-symmetry on the "
            "command line, testbed.vlm.geometry.mirror_y_symmetry in Python)",
            lattice.geometry.source,
        )


def _check_not_whole(removed: np.ndarray, lattice: Lattice, allowed: bool) -> None:
    """DamageError if the damage takes a whole side of a surface (every panel of its
    original or its mirror image) — rarely meant, so allowed only when asked for."""
    if allowed or removed.size == 0:
        return
    gone = np.zeros(lattice.n_panels, dtype=bool)
    gone[removed] = True
    for si, name in enumerate(lattice.surface_names):
        on_surface = lattice.surface == si
        mirrored = bool(lattice.image[on_surface].any())
        for image in (True, False):
            side = on_surface & (lattice.image == image)
            if side.any() and gone[side].all():
                what = (
                    ("the mirror image" if image else "the original side")
                    if mirrored
                    else "all of it"
                )
                raise DamageError(
                    f"the damage removes every panel of {name!r} ({what}: {int(side.sum())} "
                    "panels): allowed only when asked for (allow_whole = true in [damage], "
                    "--allow-whole-surface on the command line)"
                )


def _only_side(lattice: Lattice, surface: str) -> str:
    """The side a damage given without one takes: that of a surface that is not mirrored
    (on the plane of symmetry, a fin, either name takes it: "right"); DamageError naming
    both for a mirrored surface."""
    if surface not in lattice.surface_names:
        raise DamageError(
            f"unknown surface {surface!r}: this geometry has {list(lattice.surface_names)}"
        )
    si = lattice.surface_names.index(surface)
    grid, _ = surface_grid_index(lattice, si)
    if lattice.image[grid[:, 0]].any():
        raise DamageError(f"surface {surface!r} has two sides: give side = 'left' or 'right'")
    return "left" if lattice.rc[grid[:, 0], 1].mean() < -1e-9 else "right"


def _side_grid(lattice: Lattice, surface: str, side: str) -> tuple[np.ndarray, int]:
    """Panel grid (strips root → tip, chordwise LE → TE) of one side of a surface."""
    if side not in SIDES:
        raise DamageError(f"side {side!r}: expected 'left' or 'right'")
    if surface not in lattice.surface_names:
        raise DamageError(
            f"unknown surface {surface!r}: this geometry has {list(lattice.surface_names)}"
        )
    si = lattice.surface_names.index(surface)
    grid, (n_s, _) = surface_grid_index(lattice, si)
    image = lattice.image[grid[:, 0]]
    mid_y = lattice.rc[grid[:, 0], 1]
    if image.any():
        # mirrored surface: the image strips come first (tip -> root)
        img, orig = grid[image], grid[~image]
        right_is_orig = mid_y[~image].mean() >= mid_y[image].mean()
        if (side == "right") == right_is_orig:
            return orig, orig.shape[0]
        return img[::-1], img.shape[0]
    # unmirrored surface: it has the side its strips lie on (a fin on the plane of
    # symmetry has no side: both names take it)
    span_y = float(np.ptp(lattice.rc[grid.ravel(), 1]))
    centred = abs(mid_y.mean()) <= 1e-6 * max(span_y, 1.0) or np.ptp(mid_y) <= 1e-9
    on_right = mid_y.mean() > 0
    if not centred and (side == "right") != on_right:
        raise DamageError(
            f"surface {surface!r} is not mirrored and lies on the "
            f"{'right' if on_right else 'left'} side only: use side = "
            f"{'right' if on_right else 'left'!r}"
        )
    # root = strip nearest the plane of symmetry
    if abs(mid_y[0]) <= abs(mid_y[-1]):
        return grid, n_s
    return grid[::-1], n_s


@dataclass(frozen=True)
class ControlLoss:
    """A control surface torn off on one side: the panels its deflection moves (those
    aft of its hinge, docs/damage.md) on that side of the surface that carries it. A
    control on a surface in the plane of symmetry (a rudder) has one side: ``side`` may be
    None. The growth ordering is the lost panels themselves (no size to grow).
    ``truth_panels``: what a finer truth lattice loses — "carried", these panels carried
    over geometrically as for every other kind, or "own", the panels its own chordwise
    panelling moves (docs/damage.md, "A lost control on two lattices")."""

    control: str
    side: str | None = None
    allow_whole: bool = False
    truth_panels: str = "carried"

    def __post_init__(self) -> None:
        if self.truth_panels not in ("carried", "own"):
            raise DamageError(f"truth_panels = {self.truth_panels!r}: expected 'carried' (the "
                              "filters' panels carried to the truth's lattice) or 'own' (the "
                              "truth's own panels aft of the hinge)")  # fmt: skip

    def resolve(self, lattice: Lattice) -> ResolvedDamage:
        _check_whole_aircraft(lattice)
        names = [c.name for c in lattice.controls]
        if self.control not in names:
            raise DamageError(f"unknown control {self.control!r}: this geometry has "
                              f"{names or 'none'}")  # fmt: skip
        ctl = lattice.controls[names.index(self.control)]
        moved = np.abs(ctl.dnormal).max(axis=1) > 1e-9
        if not moved.any():
            raise DamageError(f"control {self.control!r} moves no panel")
        surfaces = np.unique(lattice.surface[moved])
        removed = []
        for si in surfaces.tolist():
            name = lattice.surface_names[si]
            grid, _ = _side_grid(lattice, name, self.side or "right")
            if self.side is None:
                other, _ = _side_grid(lattice, name, "left")
                if other.min() != grid.min():
                    raise DamageError(f"control loss of {self.control!r} on {name!r}: give "
                                      "side = 'left' or 'right' (the surface has two)")  # fmt: skip
            ids = grid.ravel()
            removed.append(ids[moved[ids]])
        out = np.sort(np.concatenate(removed))
        if out.size == 0:
            raise DamageError(f"control {self.control!r} moves no panel on the {self.side} side")
        _check_not_whole(out, lattice, self.allow_whole)
        return ResolvedDamage(out, out.copy(), "control", _region_of(lattice, out))


@dataclass(frozen=True)
class Clusters:
    """Several damages at once (``[[damage]]``: a hole and a tip loss, say): the union of
    their removed panels. The growth ordering is each cluster's removed panels in turn,
    then the rest of each one's ordering; there are no groups."""

    parts: tuple[PanelSet | TipLoss | Hole | ControlLoss, ...]

    def __post_init__(self) -> None:
        if len(self.parts) < 2:
            raise DamageError("several damage clusters: expected at least two")

    def resolve(self, lattice: Lattice) -> ResolvedDamage:
        """The union on ``lattice``; DamageError if a cluster removes no panel the earlier
        ones do not (a repeated table, rarely meant) or the union takes a whole surface
        side without any cluster's ``allow_whole``."""
        resolved = [p.resolve(lattice) for p in self.parts]
        for k in range(1, len(resolved)):
            earlier = np.concatenate([r.removed for r in resolved[:k]])
            if np.isin(resolved[k].removed, earlier).all():
                raise DamageError(f"cluster {k + 1} of [[damage]] removes no panel that the "
                                  "clusters before it do not: remove it or move it")  # fmt: skip
        removed = np.unique(np.concatenate([r.removed for r in resolved]))
        _check_not_whole(removed, lattice, any(p.allow_whole for p in self.parts))
        seen: set[int] = set()
        order: list[int] = []
        for seq in [r.ordering[: r.size] for r in resolved] + [
            r.ordering[r.size :] for r in resolved
        ]:
            for i in seq.tolist():
                if i not in seen:
                    seen.add(i)
                    order.append(i)
        regions: list[DamageRegion] = []
        for r in resolved:
            regions.extend(r.regions)
        return ResolvedDamage(removed, np.array(order, dtype=int), "clusters", tuple(regions))


Damage = PanelSet | TipLoss | Hole | ControlLoss | Clusters

_TOML_KEYS = {
    "panels": {"kind", "ids", "ordering", "allow_whole"},
    "control": {"kind", "control", "side", "allow_whole", "truth_panels"},
    "tip": {
        "kind", "surface", "side", "strips", "span_fraction", "station_m", "max_strips",
        "allow_whole",
    },
    "hole": {
        "kind", "surface", "side", "centre_strip", "centre_chord", "size", "shape", "aspect",
        "max_size", "allow_whole", "centre_station_m", "centre_xc", "half_span_m",
        "half_chord_xc",
    },
}  # fmt: skip


def damage_from_table(src, table: dict, *path: str | int) -> Damage:
    """A damage description from a TOML table (a :class:`~testbed.common.tomlsource.TomlSource`
    for line numbers). ``kind`` is "panels" (``ids = "153,157-159"``), "control"
    (``control = "aileron"``, ``side``: the control surface torn off), "tip" (``surface``,
    ``side``, one of ``strips``, ``span_fraction`` or ``station_m``) or "hole" (``surface``,
    ``side`` — left out on a surface that is not mirrored, a fin —, ``centre_strip``,
    ``centre_chord``, ``size`` — or the geometric
    ``centre_station_m``, ``centre_xc``, ``half_span_m``, ``half_chord_xc`` — optional
    ``shape``, ``aspect``, ``max_size``); any kind takes ``allow_whole = true`` to accept a
    damage that removes a whole surface side. A missing or doubled form is an error naming
    the table's line; panel ids are checked against the lattice when the damage is resolved."""
    kind = src.get(table, "kind", str, *path)
    if kind not in _TOML_KEYS:
        raise src.fail(f"damage kind {kind!r}: expected one of {sorted(_TOML_KEYS)}", *path, "kind")
    src.check_keys(table, _TOML_KEYS[kind], *path)

    def ids_of(key: str) -> tuple[int, ...] | str:
        text = src.get(table, key, str, *path)
        try:
            parse_panel_list(text, None, f"damage {key}")  # the syntax now, ranges on resolve
        except InputError as exc:
            raise src.fail(exc.reason, *path, key) from None
        return text

    allow = src.get(table, "allow_whole", bool, *path, default=False)
    if kind == "control":
        side = src.get(table, "side", str, *path, default=None)
        if side is not None and side not in SIDES:
            raise src.fail(f"side = {side!r}: expected 'left' or 'right'", *path, "side")
        truth = src.get(table, "truth_panels", str, *path, default="carried")
        try:
            return ControlLoss(src.get(table, "control", str, *path), side, allow, truth)
        except DamageError as exc:
            raise src.fail(exc.reason, *path, "truth_panels") from None
    if kind == "panels":
        order = ids_of("ordering") if "ordering" in table else None
        if order is not None:
            order = tuple(int(i) for i in parse_panel_list(order, None))
        return PanelSet(ids_of("ids"), order, allow)
    try:
        common = {
            "surface": src.get(table, "surface", str, *path),
            # a surface that is not mirrored (a fin) has no side to give
            "side": src.get(table, "side", str, *path, default=None),
            "allow_whole": allow,
        }
        if kind == "tip":
            return TipLoss(
                **common,
                strips=src.get(table, "strips", int, *path, default=None),
                span_fraction=src.get(table, "span_fraction", float, *path, default=None),
                station_m=src.get(table, "station_m", float, *path, default=None),
                max_strips=src.get(table, "max_strips", int, *path, default=None),
            )
        # both forms' keys are optional here; Hole itself insists on exactly one form
        forms = {k: src.get(table, k, float, *path, default=None)
                 for k in Hole._INDEX + Hole._GEOMETRIC}  # fmt: skip
        return Hole(
            **common,
            **forms,
            shape=src.get(table, "shape", str, *path, default="diamond"),
            aspect=src.get(table, "aspect", float, *path, default=1.0),
            max_size=src.get(table, "max_size", float, *path, default=None),
        )
    except InputError as exc:
        if exc.source is not None:
            raise
        raise src.fail(exc.reason, *path) from None


def parse_tip_option(text: str) -> TipLoss:
    """``SURFACE:SIDE:N`` (N outermost strips) or ``SURFACE:SIDE:F%`` (span fraction)."""
    parts = text.split(":")
    if len(parts) != 3:
        raise InputError(f"--tip-loss {text!r}: expected SURFACE:SIDE:STRIPS or SURFACE:SIDE:F%")
    surface, side, size = parts
    side = side or None  # "Fin::2": a surface that is not mirrored has no side
    try:
        if size.endswith("%"):
            return TipLoss(surface, side, span_fraction=float(size[:-1]) / 100.0)
        return TipLoss(surface, side, strips=int(size))
    except ValueError:
        raise InputError(f"--tip-loss {text!r}: {size!r} is not a strip count or F%") from None


def parse_hole_option(text: str) -> Hole:
    """``SURFACE:SIDE:STRIP:CHORD:SIZE[:SHAPE[:ASPECT]]`` (strip from the root, chordwise
    from the leading edge, both may be x.5)."""
    parts = text.split(":")
    if not 5 <= len(parts) <= 7:
        raise InputError(
            f"--hole {text!r}: expected SURFACE:SIDE:STRIP:CHORD:SIZE[:SHAPE[:ASPECT]]"
        )
    try:
        nums = [float(p) for p in parts[2:5]]
        aspect = float(parts[6]) if len(parts) == 7 else 1.0
    except ValueError:
        raise InputError(f"--hole {text!r}: strip, chord, size and aspect are numbers") from None
    shape = parts[5] if len(parts) >= 6 else "diamond"
    return Hole(parts[0], parts[1] or None, nums[0], nums[1], nums[2], shape, aspect)
