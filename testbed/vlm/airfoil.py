"""Camber lines as AVL 3.40 builds them: a table of mean-line slopes per section, read by
AVL's Akima interpolation at the control points (docs/vlm.md, "Camber lines").

AVL does not evaluate a camber line analytically. For every section it stores 50 chord
fractions and the mean-line slope dz/dx there (ainput.f), and the lattice reads the slope
at each control point with Akima's local cubic (sgutil.f ``AKIMA``). The table comes from

* ``NACA [X1 X2]`` + 4 digits: the NACA 4-digit mean-line slope at 50 equally spaced
  fractions ξ from X1 to X2, the fractions then renormalised to 0..1 (``NRMLIZ``);
* ``AFILE [X1 X2]`` + a file, or ``AIRFOIL [X1 X2]`` + inline coordinates: the coordinates
  splined against arc length (spline.f, segment splines with zero third derivative at the
  ends), the leading edge found as the spline's leftmost point (``LEFIND``), the airfoil
  normalised to unit chord with the trailing edge at the mid-point of the first and last
  points (``NORMIT``), the mean line taken at 50 cosine-spaced x between the upper and lower
  surfaces (``GETCAM``, Newton inversion of x(s) from s_LE ∓ 0.01), and its Akima slope at
  50 equally spaced fractions of X1..X2 (renormalised as above).

Reproducing these steps (not a smoother or more exact camber line) is what makes the loads
agree with AVL's; tests/test_avl_reference.py checks decks with coordinate files against
AVL 3.40 output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from testbed.common.errors import GeometryError
from testbed.common.textfile import read_text

N_TABLE = 50  # AVL: NIN = MIN(50, IBX)


@dataclass(frozen=True)
class CamberTable:
    """A section's mean-line slope table: chord fractions ``x`` (0..1, ascending) and the
    slope dz/dx of the mean line there (AVL's XASEC, SASEC), plus where it came from."""

    x: tuple[float, ...]
    slope: tuple[float, ...]
    source: str = ""
    # the contour the table was made from (counter-clockwise, as AVL used it) and the x/c
    # range X1 X2, so a deck writer can give AVL the same airfoil; None for NACA tables
    contour: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    x_range: tuple[float, float] = (0.0, 1.0)

    def slope_at(self, xc: np.ndarray) -> np.ndarray:
        """dz/dx at chord fractions ``xc`` (any shape): the table's Akima interpolant."""
        xx = np.asarray(xc, float)
        return akima(np.asarray(self.x), np.asarray(self.slope), xx)[0]


def akima(x: np.ndarray, y: np.ndarray, xx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Value and dy/dx of AVL's Akima interpolant (sgutil.f ``AKIMA``) of (x, y), x
    ascending, at xx (any shape).

    Segment slopes are extended by quadratic extrapolation (two on each side); the node
    slopes are Akima's weighted averages (equal weights where both differences vanish); the
    interval is the one whose lower node is the last ≤ xx, clipped to the first and last.
    """
    n = x.size
    m = np.diff(y) / np.diff(x)
    if n == 2:
        m = np.array([m[0], m[0]])
    lo = [2.0 * m[0] - m[1]]
    lo.insert(0, 2.0 * lo[0] - m[0])
    hi = [2.0 * m[-1] - m[-2]]
    hi.append(2.0 * hi[0] - m[-1])
    d = np.concatenate([lo, m, hi])  # d[k + 2] is the slope of segment k
    flat = xx.ravel()
    i = np.clip(np.searchsorted(x, flat, side="right") - 1, 0, n - 2)
    dd = [d[i + j] for j in range(5)]  # AVL's D(1..5) for interval i
    t = []
    for j in range(2):
        a = np.abs(dd[j + 3] - dd[j + 2])
        b = np.abs(dd[j + 1] - dd[j])
        zero = (a + b) == 0.0
        a = np.where(zero, 1.0, a)
        b = np.where(zero, 1.0, b)
        t.append((a * dd[j + 1] + b * dd[j + 2]) / (a + b))
    xint = x[i + 1] - x[i]
    xdif = flat - x[i]
    p2 = (3.0 * dd[2] - 2.0 * t[0] - t[1]) / xint
    p3 = (t[0] + t[1] - 2.0 * dd[2]) / xint**2
    yy = y[i] + xdif * (t[0] + xdif * (p2 + xdif * p3))
    slp = t[0] + xdif * (2.0 * p2 + xdif * 3.0 * p3)
    on_node = flat == x[i + 1]  # AVL takes the node's own value and slope there
    yy = np.where(on_node, y[np.minimum(i + 1, n - 1)], yy)
    slp = np.where(on_node, t[1], slp)
    return yy.reshape(xx.shape), slp.reshape(xx.shape)


@lru_cache(maxsize=256)
def naca4_table(code: str, x1: float = 0.0, x2: float = 1.0) -> CamberTable:
    """AVL's table for ``NACA X1 X2`` + ``code`` (ainput.f): the 4-digit mean-line slope
    2m/p² (p − ξ) for ξ < p, 2m/(1 − p)² (p − ξ) otherwise, at 50 equally spaced ξ in
    X1..X2, the abscissae renormalised to 0..1. (AVL's formula is used as written: with
    m > 0 and p = 0 every ξ takes the aft branch.)"""
    m = int(code[0]) / 100.0
    p = int(code[1]) / 10.0
    xf = x1 + (x2 - x1) * np.arange(N_TABLE) / (N_TABLE - 1)
    if m == 0.0:
        slope = np.zeros(N_TABLE)
    else:
        fore = m / p**2 * 2.0 * (p - xf) if p > 0.0 else np.zeros(N_TABLE)
        slope = np.where(xf < p, fore, m / (1.0 - p) ** 2 * 2.0 * (p - xf))
    return CamberTable(tuple(_normalised(xf)), tuple(slope), f"NACA {code}")


def _normalised(x: np.ndarray) -> np.ndarray:
    """AVL's NRMLIZ: map the table's abscissae onto 0..1."""
    dx = x[-1] - x[0]
    return (x - x[0]) / (dx if dx != 0.0 else 1.0)


# -- AVL's arc-length splines (spline.f), scalar, as AVL evaluates them ------------------


def _splind(xv: list[float], sv: list[float]) -> list[float]:
    """dX/dS of a spline with zero third derivative at both ends (SPLIND with −999)."""
    n = len(xv)
    a, b, c, d = [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n
    for i in range(1, n - 1):
        dsm, dsp = sv[i] - sv[i - 1], sv[i + 1] - sv[i]
        b[i], a[i], c[i] = dsp, 2.0 * (dsm + dsp), dsm
        d[i] = 3.0 * ((xv[i + 1] - xv[i]) * dsm / dsp + (xv[i] - xv[i - 1]) * dsp / dsm)
    a[0], c[0] = 1.0, 1.0
    d[0] = 2.0 * (xv[1] - xv[0]) / (sv[1] - sv[0])
    b[-1], a[-1] = 1.0, 1.0
    d[-1] = 2.0 * (xv[-1] - xv[-2]) / (sv[-1] - sv[-2])
    if n == 2:  # both ends zero-third-derivative is singular: AVL takes zero 2nd at the right
        b[-1], a[-1] = 1.0, 2.0
        d[-1] = 3.0 * (xv[-1] - xv[-2]) / (sv[-1] - sv[-2])
    for k in range(1, n):  # TRISOL
        c[k - 1] /= a[k - 1]
        d[k - 1] /= a[k - 1]
        a[k] -= b[k] * c[k - 1]
        d[k] -= b[k] * d[k - 1]
    d[-1] /= a[-1]
    for k in range(n - 2, -1, -1):
        d[k] -= c[k] * d[k + 1]
    return d


def _segspl(xv: list[float], sv: list[float]) -> list[float]:
    """SEGSPL: splines between repeated arc-length values (corners), each as SPLIND."""
    n = len(xv)
    out: list[float] = []
    i0 = 0
    for i in range(1, n - 2):
        if sv[i] == sv[i + 1]:
            out += _splind(xv[i0 : i + 1], sv[i0 : i + 1])
            i0 = i + 1
    out += _splind(xv[i0:], sv[i0:])
    return out


class _Spline:
    """x(s) with AVL's SEVAL / DEVAL / D2VAL (interval by bisection, as AVL)."""

    def __init__(self, xv: list[float], xs: list[float], sv: list[float]):
        self.x, self.xs, self.s = xv, xs, sv

    def _interval(self, ss: float) -> tuple[float, float, float, float, float]:
        lo, i = 0, len(self.s) - 1
        while i - lo > 1:
            mid = (i + lo) // 2
            if ss < self.s[mid]:
                i = mid
            else:
                lo = mid
        ds = self.s[i] - self.s[i - 1]
        t = (ss - self.s[i - 1]) / ds
        cx1 = ds * self.xs[i - 1] - self.x[i] + self.x[i - 1]
        cx2 = ds * self.xs[i] - self.x[i] + self.x[i - 1]
        return ds, t, cx1, cx2, i

    def value(self, ss: float) -> float:
        ds, t, cx1, cx2, i = self._interval(ss)
        x0, x1 = self.x[i - 1], self.x[i]
        return t * x1 + (1.0 - t) * x0 + (t - t * t) * ((1.0 - t) * cx1 - t * cx2)

    def deriv(self, ss: float) -> float:
        ds, t, cx1, cx2, i = self._interval(ss)
        d = self.x[i] - self.x[i - 1] + (1.0 - 4.0 * t + 3.0 * t * t) * cx1
        return (d + t * (3.0 * t - 2.0) * cx2) / ds

    def deriv2(self, ss: float) -> float:
        ds, t, cx1, cx2, _ = self._interval(ss)
        return ((6.0 * t - 4.0) * cx1 + (6.0 * t - 2.0) * cx2) / ds**2

    def invert(self, si: float, xi: float) -> float:
        """SINVRT: Newton for x(s) = xi from the guess si (10 steps, 1e-5 of the length)."""
        span = self.s[-1] - self.s[0]
        for _ in range(10):
            step = -(self.value(si) - xi) / self.deriv(si)
            si += step
            if abs(step / span) < 1.0e-5:
                break
        return si


def counter_clockwise(xb: list[float], yb: list[float]) -> tuple[list[float], list[float]]:
    """The contour reversed if it runs clockwise (AVL's READBL: negative shoelace area)."""
    twice_area = sum(
        (xb[i + 1] + xb[i]) * (yb[i + 1] - yb[i]) - (yb[i + 1] + yb[i]) * (xb[i + 1] - xb[i])
        for i in range(len(xb) - 1)
    )
    return (xb[::-1], yb[::-1]) if twice_area < 0.0 else (xb, yb)


def getcam(
    xb: list[float], yb: list[float], normalise: bool, n: int = N_TABLE
) -> tuple[list[float], list[float], list[float]]:
    """AVL's GETCAM (airutil.f): the mean line (x, y) and the thickness at ``n`` stations
    of a contour — arc-length splines, the leading edge as the spline's leftmost point
    (LEFIND), with ``normalise`` unit chord and the leading edge at x = 0 (NORMIT), then n
    cosine-spaced x from the leading edge to the mid-point of the first and last points,
    the upper and lower surfaces found by Newton from s_LE ∓ 0.01 (SINVRT)."""
    nb = len(xb)
    s = [0.0]
    for i in range(1, nb):
        s.append(s[-1] + math.hypot(xb[i] - xb[i - 1], yb[i] - yb[i - 1]))
    sx = _Spline(xb, _segspl(xb, s), s)
    sy = _Spline(yb, _segspl(yb, s), s)
    # LEFIND: leftmost point as the guess, Newton on dx/ds = 0
    k = next((i for i in range(1, nb) if xb[i] > xb[i - 1]), nb)
    sle = s[k - 1]
    sref = s[-1] - s[0]
    for _ in range(20):
        step = -sx.deriv(sle) / sx.deriv2(sle)
        sle += step
        if abs(step) / sref < 1.0e-5:
            break
    else:
        sle = s[k - 1]  # AVL: "Leading edge not found.  Continuing..."
    if normalise:  # NORMIT: the spline slopes are unchanged
        xle = sx.value(sle)
        dnorm = 1.0 / (0.5 * (xb[0] + xb[-1]) - xle)
        sn = [v * dnorm for v in s]
        sx = _Spline([(v - xle) * dnorm for v in xb], sx.xs, sn)
        sy = _Spline([v * dnorm for v in yb], sy.xs, sn)
        sle *= dnorm
    xle, yle = sx.value(sle), sy.value(sle)
    xte = 0.5 * (sx.x[0] + sx.x[-1])
    xc, yc, tc = [xle], [yle], [0.0]
    su, sl = sle - 0.01, sle + 0.01
    for i in range(2, n + 1):
        xout = xle + (xte - xle) * 0.5 * (1.0 - math.cos(math.pi * (i - 1) / (n - 1)))
        su = sx.invert(su, xout)
        sl = sx.invert(sl, xout)
        yu, yl = sy.value(su), sy.value(sl)
        xc.append(xout)
        yc.append(0.5 * (yu + yl))
        tc.append(yu - yl)
    return xc, yc, tc


def camber_from_coordinates(
    xb: list[float],
    yb: list[float],
    x1: float = 0.0,
    x2: float = 1.0,
    source: str = "",
    counter_clockwise_first: bool = True,
) -> CamberTable:
    """AVL's slope table from airfoil coordinates (module docstring; ainput.f AFILE,
    :func:`getcam`): the Akima slope of the mean line at 50 equally spaced fractions of
    X1..X2. The points go round the contour from the trailing edge;
    ``counter_clockwise_first`` reverses a clockwise contour first, as AVL's READBL does for
    a file (AVL's inline AIRFOIL takes the points as given)."""
    xb, yb = list(map(float, xb)), list(map(float, yb))
    check_contour(xb, yb, source)
    if counter_clockwise_first:
        xb, yb = counter_clockwise(xb, yb)
    xc, yc, _ = getcam(xb, yb, normalise=True)
    xc_a, yc_a = np.array(xc), np.array(yc)
    xf = x1 + (x2 - x1) * np.arange(N_TABLE) / (N_TABLE - 1)
    xa = xc_a[0] + xf * (xc_a[-1] - xc_a[0])
    slope = akima(xc_a, yc_a, xa)[1]
    if not np.isfinite(slope).all():  # the checks above leave no known case; never silent
        raise GeometryError("contour: its camber line could not be built (the spline's "
                            "leading edge or surfaces not found)", source or None)  # fmt: skip
    contour = (tuple(xb), tuple(yb))
    return CamberTable(tuple(_normalised(xa)), tuple(slope), source, contour, (x1, x2))


def read_airfoil_file(path: Path) -> tuple[list[float], list[float]]:
    """Coordinates of an airfoil file as AVL's READBL reads it: an optional name line (any
    character other than digits, signs, points, commas, blanks and exponent letters), then
    x y pairs (further numbers on a line ignored); ``999 999`` ends the element. Refused with
    the file and line: a second element, a Lednicer file (counts line first), a non-numeric
    line, and points that are not a contour (:func:`check_contour`)."""
    text = read_text(path, GeometryError)
    xs: list[float] = []
    ys: list[float] = []
    lines: list[int] = []  # each point's line
    first_data = True  # the line after a name line may be an ISES domain line
    named = False
    ended_at = None
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.replace(",", " ").strip()
        if not line:
            continue
        if number == 1 and any(ch not in "0123456789-+.,EDed " for ch in raw.rstrip()):
            named = True
            continue  # the name line (READBL's test, character by character)
        parts = line.split()
        try:
            vals = [float(p.replace("D", "E").replace("d", "e")) for p in parts[:2]]
        except ValueError:
            raise GeometryError(
                f"airfoil coordinates: {raw.strip()!r} is not an x y pair", path, number
            ) from None
        if len(vals) < 2 or not all(math.isfinite(v) for v in vals):
            raise GeometryError(
                f"airfoil coordinates: {raw.strip()!r}: expected two finite numbers x y",
                path,
                number,
            )
        if ended_at is not None:
            raise GeometryError(
                f"a second airfoil element after the 999 line {ended_at}: multi-element "
                "files are not supported (AVL reads one element)",
                path,
                number,
            )
        if vals[0] == 999.0:
            ended_at = number
            continue
        if first_data and named and len(parts) >= 4:
            first_data = False
            continue  # an ISES blade file's domain line (XINL XOUT YBOT YTOP), as READBL
        if first_data and vals[0] > 1.5 and vals[1] > 1.5 and vals[0] == int(vals[0]):
            raise GeometryError(
                f"{raw.strip()!r} looks like a Lednicer point-count line: AVL reads only "
                "Selig-format files (x y from the trailing edge round the contour and back); "
                "convert the file",
                path,
                number,
            )
        first_data = False
        xs.append(vals[0])
        ys.append(vals[1])
        lines.append(number)
    check_contour(xs, ys, path, lines)
    return xs, ys


def airfoil_file_table(path: Path, x1: float = 0.0, x2: float = 1.0) -> CamberTable:
    """:func:`camber_from_coordinates` of an airfoil file (:func:`read_airfoil_file`)."""
    xs, ys = read_airfoil_file(path)
    return camber_from_coordinates(xs, ys, x1, x2, str(path))


MAX_POINTS = 10_000  # a contour's points (AVL's own buffers hold far fewer)
MAX_COORDINATE = 1e6  # |x|, |y| of a contour point (chord units or metres)
MIN_EXTENT = 1e-6  # the contour's chordwise extent, in its own units
END_FRACTION = 0.9  # the first and last points lie in the aft tenth of the extent
REVERSAL_FRACTION = 0.05  # x turning back by less than this part of the extent is noise
TOUCH_TOLERANCE = 1e-12  # |cross product| / extent² below which points are collinear


def check_contour(
    xs: list[float], ys: list[float], source: str | Path, lines: list[int] | None = None
) -> None:
    """GeometryError, naming ``source`` and the line of the point at fault (``lines[k]``:
    point k's line, None when the points were not read from lines), for a point list that
    is not a contour AVL's spline and GETCAM can take:

    * fewer than 4 points, a coordinate beyond ±1e6, a chordwise extent below 1e-6;
    * the first or last point repeated (SEGSPL stops on it), a point three times in a row,
      or a stretch between corners (a doubled point is AVL's corner) of fewer than 3
      points (its spline has no curvature, and LEFIND divides by it);
    * ends that are not at the trailing edge — the contour runs from the trailing edge (the
      aftmost points) round the leading edge and back, and AVL takes the mid-point of the
      first and last points as the trailing edge (a contour started at the leading edge
      would be flown with a chord and a camber line that are not the airfoil's);
    * x turning back other than once (at the leading edge), or two segments that cross (a
      scrambled, self-intersecting or twice-wound contour)."""
    where = str(source) or None

    def fail(message: str, k: int | None = None) -> GeometryError:
        line = lines[k] if lines is not None and k is not None else None
        return GeometryError(f"contour: {message}", where, line)

    def at(k: int) -> str:
        return f"line {lines[k]}" if lines is not None else f"point {k + 1}"

    n = len(xs)
    if n < 4:
        raise fail(f"{n} point(s): expected at least 4 (x y pairs round the contour)")
    if n > MAX_POINTS:
        raise fail(f"{n} points: expected at most {MAX_POINTS} (an airfoil or body contour)")
    for k, (x, y) in enumerate(zip(xs, ys, strict=True)):
        if not (math.isfinite(x) and math.isfinite(y)):
            raise fail(f"point ({x:g}, {y:g}) is not finite", k)
        if max(abs(x), abs(y)) > MAX_COORDINATE:
            raise fail(f"point ({x:g}, {y:g}): expected coordinates within ±{MAX_COORDINATE:g}", k)
    if (xs[0], ys[0]) == (xs[1], ys[1]) or (xs[-1], ys[-1]) == (xs[-2], ys[-2]):
        k = 1 if (xs[0], ys[0]) == (xs[1], ys[1]) else n - 1
        raise fail("the first or last point is repeated (AVL's spline stops on it)", k)
    extent = max(xs) - min(xs)
    if not extent >= MIN_EXTENT:
        raise fail(f"the points have no chordwise extent (x from {min(xs):g} to {max(xs):g}; "
                   f"expected at least {MIN_EXTENT:g})")  # fmt: skip
    # corners (doubled points) split the contour into stretches, each splined on its own
    start = 0
    for k in range(1, n + 1):
        if k < n and (xs[k], ys[k]) != (xs[k - 1], ys[k - 1]):
            continue
        if k < n - 1 and (xs[k + 1], ys[k + 1]) == (xs[k], ys[k]):
            raise fail(f"the point ({xs[k]:g}, {ys[k]:g}) is written three times in a row "
                       f"({at(k - 1)} on): once, or twice for a corner", k + 1)  # fmt: skip
        if k - start < 3:
            raise fail(f"{k - start} point(s) from {at(start)} to {at(k - 1)} between corners "
                       "(a doubled point is a corner of AVL's spline): expected at least 3 "
                       "in each stretch", k - 1)  # fmt: skip
        start = k
    aft = min(xs) + END_FRACTION * extent
    if xs[0] < aft or xs[-1] < aft:
        k = 0 if xs[0] < aft else n - 1
        raise fail(f"the contour starts at x = {xs[0]:g} ({at(0)}) and ends at x = "
                   f"{xs[-1]:g} ({at(n - 1)}), the points spanning x = {min(xs):g}.."
                   f"{max(xs):g}: expected both ends at the trailing edge (the aft end) — "
                   "the points run from the trailing edge round the leading edge and "
                   "back", k)  # fmt: skip
    turns = _x_turns(xs, REVERSAL_FRACTION * extent)
    if len(turns) != 1:
        k = turns[1] if len(turns) > 1 else 0
        shown = ", ".join(at(t) for t in turns[:3]) + ", …" * (len(turns) > 3)
        raise fail(f"x turns back {len(turns)} time(s) (at {shown}): expected once, at "
                   "the leading edge — the points go forward from the trailing edge over one "
                   "surface and back over the other", k)  # fmt: skip
    crossing = _first_crossing(np.asarray(xs), np.asarray(ys), TOUCH_TOLERANCE * extent**2)
    if crossing is not None:
        i, j = crossing
        raise fail(f"the segment {at(i)}–{at(i + 1)} crosses the segment {at(j)}–"
                   f"{at(j + 1)}: the points do not go round the contour in order", j)  # fmt: skip


def _x_turns(xs: list[float], hysteresis: float) -> list[int]:
    """Indices of the points where x turns back: the extreme of x on a run, once x has come
    back from it by more than ``hysteresis`` (smaller wiggles are not turns)."""
    turns: list[int] = []
    going = 0  # +1 aft, −1 forward, 0 until x has left the first point by the hysteresis
    ext, k_ext = xs[0], 0  # the run's extreme so far and its index
    for k, x in enumerate(xs):
        if going == 0:
            if abs(x - xs[0]) > hysteresis:
                going, ext, k_ext = (1 if x > xs[0] else -1), x, k
        elif (x - ext) * going > 0:
            ext, k_ext = x, k
        elif abs(x - ext) > hysteresis:
            turns.append(k_ext)
            going, ext, k_ext = -going, x, k
    return turns


def _first_crossing(
    x: np.ndarray, y: np.ndarray, tol: float, chunk: int = 1_000_000
) -> tuple[int, int] | None:
    """(i, j), i < j, of the crossing pair of segments (k: points k, k+1) with the smallest
    j, then i — a strict crossing: touching at an end (adjacent segments, a closed trailing
    edge, a corner) is not one, nor a point within ``tol`` (a cross product, the square of a
    length) of the other segment's line; None if no two cross. Only pairs whose x ranges
    overlap are tested (a sweep over the segments sorted by their lower x): for a contour
    whose x turns back once that is a few pairs per segment, not all n²."""
    ax, ay, bx, by = x[:-1], y[:-1], x[1:], y[1:]
    lo_x, hi_x = np.minimum(ax, bx), np.maximum(ax, bx)
    lo_y, hi_y = np.minimum(ay, by), np.maximum(ay, by)
    order = np.argsort(lo_x, kind="stable")
    sorted_lo = lo_x[order]
    # for the segment at sorted place p, the candidates sit at places p+1 .. end[p]−1
    end = np.searchsorted(sorted_lo, hi_x[order], side="right")
    counts = np.maximum(end - np.arange(order.size) - 1, 0)
    starts = np.arange(order.size) + 1
    best: tuple[int, int] | None = None

    def side(px, py, qx, qy, rx, ry):  # noqa: ANN001, ANN202 — r's side of the line p→q
        c = (qx - px) * (ry - py) - (qy - py) * (rx - px)
        return np.where(np.abs(c) <= tol, 0.0, np.sign(c))

    place = 0
    while place < order.size:  # chunks of about ``chunk`` candidate pairs
        stop = place + max(1, int(np.searchsorted(np.cumsum(counts[place:]), chunk)))
        stop = min(stop, order.size)
        n_pairs = counts[place:stop]
        p = np.repeat(np.arange(place, stop), n_pairs)
        if p.size:
            q = np.concatenate([np.arange(starts[k], starts[k] + counts[k])
                                for k in range(place, stop) if counts[k]])  # fmt: skip
            i, j = order[p], order[q]
            i, j = np.minimum(i, j), np.maximum(i, j)
            keep = (j >= i + 2) & (lo_y[i] <= hi_y[j]) & (lo_y[j] <= hi_y[i])
            i, j = i[keep], j[keep]
            cross = (side(ax[i], ay[i], bx[i], by[i], ax[j], ay[j])
                     * side(ax[i], ay[i], bx[i], by[i], bx[j], by[j]) < 0) & (
                side(ax[j], ay[j], bx[j], by[j], ax[i], ay[i])
                * side(ax[j], ay[j], bx[j], by[j], bx[i], by[i]) < 0)  # fmt: skip
            if cross.any():
                ci, cj = i[cross], j[cross]
                k = np.lexsort((ci, cj))[0]
                cand = (int(ci[k]), int(cj[k]))
                if best is None or (cand[1], cand[0]) < (best[1], best[0]):
                    best = cand
        place = stop
    return best
