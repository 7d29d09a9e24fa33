"""Damage descriptions: which panels are lost, in what order damage grows, and how a
continuous damage size θ maps to aerodynamics (paper Sec. III.B and IV.B, Figs. 7–8).

Three kinds, each resolved against a :class:`~testbed.vlm.lattice.Lattice`:

* :class:`PanelSet` — explicit panel ids (1-based, docs/conventions.md);
* :class:`TipLoss` — the ``strips`` outermost strips (or the strips whose centres lie in the
  outer ``span_fraction`` of the semispan) of a named surface and side;
* :class:`Hole` — panels of one surface side within a ``size`` of a centre (strip index,
  chordwise position — both may be half-integers), in the L1 metric (``shape="diamond"``,
  the paper's 8-panel hole is the diamond of size 1.5 centred between two strips) or the
  L∞ metric with a chordwise/spanwise aspect (``shape="rectangle"``).

Each kind has a **growth ordering** — the order in which panels are lost as the damage
grows — used by the parameterised-damage filter (paper formulation 2): tip loss from the
tip inwards, strip by strip, each strip leading edge → trailing edge; holes outwards from the
centre (by the shape's metric, ties by Euclidean distance, then panel id); an explicit set
in the order given. The ordering extends past the true damage (``max_size``) so that a
filter can over-estimate.

**Continuous size rule.** θ ∈ [0, len(ordering)]; the aerodynamic state at θ is the linear
interpolation between the integer sizes n = ⌊θ⌋ and n + 1 (the first n, resp. n + 1, panels
of the ordering removed), weight θ − n. This is continuous everywhere and linear between
integers (piecewise smooth), so an EKF can differentiate it; the derivative on each piece is
the difference between neighbouring integer sizes (one-sided, forward, at integers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from testbed.common.errors import DamageError, InputError
from testbed.damage.neighbourhood import surface_grid_index
from testbed.damage.panelset import parse_panel_list
from testbed.vlm.lattice import Lattice

SIDES = ("left", "right")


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
        removed = np.array(sorted(ids)) - 1
        _check_not_whole(removed, lattice, self.allow_whole)
        return ResolvedDamage(removed, np.array(first + rest) - 1, "panels")


@dataclass(frozen=True)
class TipLoss:
    """Loss of a surface's tip on one side: ``strips`` outermost strips, or those whose
    centre lies in the outer ``span_fraction`` of that side's span. ``max_strips`` bounds the
    growth ordering (default: twice the damage, at most the side's strips)."""

    surface: str
    side: str
    strips: int | None = None
    span_fraction: float | None = None
    max_strips: int | None = None
    allow_whole: bool = False

    def resolve(self, lattice: Lattice) -> ResolvedDamage:
        grid, side_strips = _side_grid(lattice, self.surface, self.side)
        n_side = grid.shape[0]
        if (self.strips is None) == (self.span_fraction is None):
            raise DamageError("tip loss: give exactly one of strips or span_fraction")
        if self.strips is not None:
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
        return ResolvedDamage(removed, order, "tip")


@dataclass(frozen=True)
class Hole:
    """A hole in one side of a surface: panels within ``size`` of (centre_strip,
    centre_chord), counted on that side from the root (strip 1 = root strip) and from the
    leading edge (chordwise 1 = leading-edge panel); half-integers put the centre between
    panels. ``aspect`` (rectangle only) scales the chordwise distance. ``max_size`` bounds
    the growth ordering (default 2 × size)."""

    surface: str
    side: str
    centre_strip: float
    centre_chord: float
    size: float
    shape: str = "diamond"
    aspect: float = 1.0
    max_size: float | None = None
    allow_whole: bool = False

    def _distance(self, ds: np.ndarray, dc: np.ndarray) -> np.ndarray:
        if self.shape == "diamond":
            return np.abs(ds) + np.abs(dc)
        if self.shape == "rectangle":
            return np.maximum(np.abs(ds), np.abs(dc) / self.aspect)
        raise DamageError(f"hole shape {self.shape!r}: expected 'diamond' or 'rectangle'")

    def resolve(self, lattice: Lattice) -> ResolvedDamage:
        grid, _ = _side_grid(lattice, self.surface, self.side)
        n_s, n_c = grid.shape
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
        s_idx, c_idx = np.meshgrid(np.arange(1, n_s + 1), np.arange(1, n_c + 1), indexing="ij")
        ds = s_idx - self.centre_strip
        dc = c_idx - self.centre_chord
        d = self._distance(ds, dc)
        inside = d <= self.size + 1e-9
        if not inside.any():
            raise DamageError(f"hole of size {self.size} contains no panel centre")
        max_size = self.max_size if self.max_size is not None else 2.0 * self.size
        if max_size < self.size:
            raise DamageError(f"hole max_size = {max_size} is smaller than its size")
        reach = d <= max_size + 1e-9
        ids = grid[reach]
        key = np.lexsort((ids, np.hypot(ds, dc)[reach], np.round(d[reach], 9)))
        order = ids[key]
        removed = np.sort(grid[inside])
        _check_not_whole(removed, lattice, self.allow_whole)
        return ResolvedDamage(removed, order, "hole")


@dataclass(frozen=True)
class ResolvedDamage:
    """Damage on a concrete lattice: 0-based ``removed`` indices and the growth ``ordering``
    (0-based, removed panels first). ``size`` = number of removed panels = true θ."""

    removed: np.ndarray
    ordering: np.ndarray
    kind: str

    @property
    def size(self) -> int:
        return int(self.removed.size)

    def removed_at(self, n: int) -> np.ndarray:
        """0-based indices removed at integer size n (the first n of the ordering)."""
        if not 0 <= n <= self.ordering.size:
            raise DamageError(f"damage size {n} outside 0..{self.ordering.size}")
        return self.ordering[:n]

    def interpolation(self, theta: float) -> tuple[int, int, float]:
        """(n, n + 1, weight) with θ = n + weight, per the module's continuous-size rule;
        θ is clipped to [0, len(ordering)] and the top segment is used at the end."""
        top = self.ordering.size
        t = min(max(float(theta), 0.0), float(top))
        n = min(int(math.floor(t)), top - 1)
        return n, n + 1, t - n


def _check_ids(ids, lattice: Lattice) -> list[int]:
    out = [int(i) for i in ids]
    bad = [i for i in out if not 1 <= i <= lattice.n_panels]
    if bad:
        raise DamageError(f"panel id {bad[0]} is outside 1..{lattice.n_panels}")
    if len(set(out)) == lattice.n_panels:
        raise DamageError("damage removes every panel: no lifting surface left")
    return out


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


Damage = PanelSet | TipLoss | Hole

_TOML_KEYS = {
    "panels": {"kind", "ids", "ordering", "allow_whole"},
    "tip": {"kind", "surface", "side", "strips", "span_fraction", "max_strips", "allow_whole"},
    "hole": {
        "kind", "surface", "side", "centre_strip", "centre_chord", "size", "shape", "aspect",
        "max_size", "allow_whole",
    },
}  # fmt: skip


def damage_from_table(src, table: dict, *path: str | int) -> Damage:
    """A damage description from a TOML table (a :class:`~testbed.common.tomlsource.TomlSource`
    for line numbers). ``kind`` is "panels" (``ids = "153,157-159"``), "tip" (``surface``,
    ``side``, ``strips`` or ``span_fraction``) or "hole" (``surface``, ``side``,
    ``centre_strip``, ``centre_chord``, ``size``, optional ``shape``, ``aspect``); any kind
    takes ``allow_whole = true`` to accept a damage that removes a whole surface side. Panel
    ids are checked against the lattice when the damage is resolved."""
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
    if kind == "panels":
        order = ids_of("ordering") if "ordering" in table else None
        if order is not None:
            order = tuple(int(i) for i in parse_panel_list(order, None))
        return PanelSet(ids_of("ids"), order, allow)
    try:
        common = {
            "surface": src.get(table, "surface", str, *path),
            "side": src.get(table, "side", str, *path),
            "allow_whole": allow,
        }
        if kind == "tip":
            return TipLoss(
                **common,
                strips=src.get(table, "strips", int, *path, default=None),
                span_fraction=src.get(table, "span_fraction", float, *path, default=None),
                max_strips=src.get(table, "max_strips", int, *path, default=None),
            )
        return Hole(
            **common,
            centre_strip=src.get(table, "centre_strip", float, *path),
            centre_chord=src.get(table, "centre_chord", float, *path),
            size=src.get(table, "size", float, *path),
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
    return Hole(parts[0], parts[1], nums[0], nums[1], nums[2], shape, aspect)
