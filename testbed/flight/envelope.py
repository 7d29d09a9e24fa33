"""The steady-flight envelope of a (possibly damaged) configuration at one altitude, from
the fast trim model (:mod:`testbed.flight.trim_model`; docs/envelope.md).

* **Trim map** over true airspeed: the straight-flight trim (α, throttle, δe, δa, δr, φ at
  β = 0 — the asymmetric damage is trimmed laterally by bank) and its margins.
* **Minimum speeds**: aerodynamic — the critical-section stall (:class:`StallModel`) in
  straight level flight; control-limited — the lowest speed at which every surface stays
  within its travel; thrust-limited — the lowest at which full throttle holds level flight
  (the back of the drag curve). The minimum speed is the largest of them.
* **Maximum bank** of a steady level coordinated turn, left and right separately: the bank
  at which the first limit (stall, a surface's travel, full throttle, the lattice's α
  range) is reached.
* **Climb**: the steady full-throttle flight-path angle (rad) and rate (m/s), with the
  same limits.
* **Roll authority**: the roll acceleration (rad/s², about body x) the aileron's remaining
  travel gives each way from the straight-flight trim.

Limits are found by bisection on the sign of the smallest margin, warm-started trims all
the way (a whole envelope of 24 speeds ~0.1 s, ``scripts/bench_envelope.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from testbed.common.errors import InputError
from testbed.flight.trim_model import CLIMB, LEVEL, SURFACES, TURN, TrimModel, TrimPoint

# the speeds an envelope may be asked about (m/s TAS): the thrust table's range
# (environment_from_host: 15..300 m/s)
SPEED_RANGE = (15.0, 300.0)
# the map's speed nearest this (m/s) starts the level-trim continuation and is the default
# speed of the headline figures
MIDDLE_SPEED = 130.0


@dataclass(frozen=True)
class EnvelopeConfig:
    """What to compute: true airspeeds of the trim map (m/s; default 24 from 50 to 235),
    the bank search's step and ceiling (rad), the speed of the headline bank, climb and
    roll figures (m/s; default: the map's speed nearest 130 m/s) and the bisections that
    refine each limit within its bracket (grid spacing or bank step)."""

    speeds: tuple[float, ...] = tuple(np.linspace(50.0, 235.0, 24).tolist())
    bank_step: float = math.radians(5.0)
    bank_ceiling: float = math.radians(80.0)
    reference_speed: float | None = None
    bisections: int = 20  # halvings of a bracket (8 m/s or 5°: to 1e-6 of it)

    def __post_init__(self) -> None:
        lo, hi = SPEED_RANGE
        try:
            s = np.asarray(self.speeds, dtype=float)
        except (TypeError, ValueError):
            s = np.zeros(0)
        if (s.ndim != 1 or s.size < 2 or not np.all(np.diff(s) > 0) or not s[0] >= lo
                or not s[-1] <= hi):  # fmt: skip
            raise InputError(f"envelope speeds {self.speeds}: expected 2 or more increasing "
                             f"true airspeeds {lo:g}..{hi:g} m/s")  # fmt: skip
        r = self.reference_speed
        if r is not None and (isinstance(r, bool) or not isinstance(r, int | float)
                              or not lo <= r <= hi):  # fmt: skip
            raise InputError(f"envelope reference speed {r!r}: expected {lo:g}..{hi:g} m/s")
        b = self.bisections
        if isinstance(b, bool) or not isinstance(b, int) or not 1 <= b <= 60:
            raise InputError(f"envelope bisections {b!r}: expected a whole number 1..60")
        for name in ("bank_step", "bank_ceiling"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise InputError(f"envelope {name} {v!r}: expected an angle in rad")
        if not 0.0 < self.bank_step < self.bank_ceiling < math.radians(85.0):
            raise InputError("envelope bank step and ceiling: expected 0 < step < ceiling < 85°")


@dataclass
class EnvelopePoints:
    """The envelope's headline figures (SI, rad): minimum speeds and which limit sets the
    overall one ("stall", "alpha range" — the lattice's attached-flow α, reached before
    the stall criterion — "control" or "thrust"; when several are broken at every speed of the
    map, the limits the level trims break there joined by "and", or "no trim" when no
    level trim exists), maximum bank each way and climb at
    ``speed``; NaN where a figure lies outside the searched range, a minimum speed +inf
    where its limit is broken at every speed of the map (docs/envelope.md)."""

    speed: float
    v_min_aero: float
    v_min_control: float
    v_min_thrust: float
    v_min: float
    v_min_limit: str
    bank_max_left: float
    bank_max_right: float
    bank_limit_left: str
    bank_limit_right: str
    climb_angle: float
    climb_rate: float
    roll_accel_left: float
    roll_accel_right: float

    def as_dict(self) -> dict[str, float | str]:
        """The figures with units in their names (m/s, deg, deg/s²)."""
        deg = math.degrees
        return {
            "speed_mps": self.speed,
            "v_min_aero_mps": self.v_min_aero,
            "v_min_control_mps": self.v_min_control,
            "v_min_thrust_mps": self.v_min_thrust,
            "v_min_mps": self.v_min,
            "v_min_limit": self.v_min_limit,
            "bank_max_left_deg": deg(self.bank_max_left),
            "bank_max_right_deg": deg(self.bank_max_right),
            "bank_limit_left": self.bank_limit_left,
            "bank_limit_right": self.bank_limit_right,
            "climb_angle_deg": deg(self.climb_angle),
            "climb_rate_mps": self.climb_rate,
            "roll_accel_left_dps2": deg(self.roll_accel_left),
            "roll_accel_right_dps2": deg(self.roll_accel_right),
        }


@dataclass
class Envelope:
    """A configuration's envelope: the trim map (a DataFrame, one row per speed) and the
    headline figures at the reference speed."""

    altitude: float
    trim_map: pd.DataFrame
    points: EnvelopePoints
    config: EnvelopeConfig = field(default_factory=EnvelopeConfig)

    def summary(self) -> dict[str, float | str]:
        return {"altitude_m": self.altitude, **self.points.as_dict()}


def _worst(margins: dict[str, float], keys: tuple[str, ...]) -> tuple[float, str]:
    name = min(keys, key=lambda k: margins[k])
    return margins[name], name


_ALL = ("stall", *SURFACES, "throttle", "alpha")
# a margin's minimum-speed limit (EnvelopePoints.v_min_limit)
_LIMIT_OF = {"stall": "stall", "alpha": "alpha range", "throttle": "thrust",
             **dict.fromkeys(SURFACES, "control")}  # fmt: skip


class EnvelopeSolver:
    """The searches of the module docstring on one :class:`TrimModel`."""

    def __init__(self, model: TrimModel, config: EnvelopeConfig | None = None):
        self.model = model
        self.config = config or EnvelopeConfig()
        # the margins of the points judged more than once (the level map's, by each minimum
        # speed; the reference speed's, by both banks), by id with the point kept alive
        self._margins: dict[int, tuple[TrimPoint, dict[str, float]]] = {}

    def margins(self, p: TrimPoint) -> dict[str, float]:
        """:meth:`TrimModel.margins` of ``p``, computed once per point (do not change it)."""
        hit = self._margins.get(id(p))
        if hit is None:
            hit = self._margins[id(p)] = (p, self.model.margins(p))
        return hit[1]

    # -- one-dimensional searches --------------------------------------------------------
    def _level(self, speed: float, guess: TrimPoint | None) -> TrimPoint:
        return self.model.trim(LEVEL, speed, guess=guess)

    def _bisect(self, f, lo: float, hi: float, guess: TrimPoint | None):  # noqa: ANN001, ANN202
        """The crossing of ``f(x, guess) -> (margin, point)`` from ≥ 0 at ``lo`` to < 0 at
        ``hi`` (either order), by bisection; returns the last point inside."""
        inside = guess
        for _ in range(self.config.bisections):
            mid = 0.5 * (lo + hi)
            m, p = f(mid, inside)
            if m >= 0.0 and p.converged:
                lo, inside = mid, p
            else:
                hi = mid
        return 0.5 * (lo + hi), inside

    def min_speed(self, keys: tuple[str, ...], speeds: np.ndarray,
                  level: list[TrimPoint]) -> float:  # fmt: skip
        """The lowest speed (m/s) of the grid's fastest feasible run at which the margins
        ``keys`` of straight level flight are ≥ 0 with α inside the lattice's range; +inf
        if they are broken at every speed of the grid (no steady level flight within the
        limit); NaN if they hold down to the grid's lowest speed (below the map), if the α
        range ends the run first (the limit lies where the lattice does not hold) or if no
        trim exists just below the crossing (the limit cannot be told)."""
        judged = tuple(dict.fromkeys((*keys, "alpha")))
        ok = [p.converged and _worst(self.margins(p), judged)[0] >= 0.0 for p in level]
        if not any(ok):
            return math.inf
        k = len(ok) - 1 - ok[::-1].index(True)  # the fastest feasible speed
        while k > 0 and ok[k - 1]:
            k -= 1
        if k == 0:
            return math.nan  # feasible down to the grid's lowest speed: below the grid

        def f(v: float, guess: TrimPoint | None):  # noqa: ANN202
            p = self._level(v, guess)
            return _worst(self.model.margins(p), judged)[0], p

        v, inside = self._bisect(f, float(speeds[k]), float(speeds[k - 1]), level[k])
        out = self._level(v - 1e-3, inside)
        if not out.converged:
            return math.nan
        if "alpha" not in keys and _worst(self.model.margins(out), judged)[1] == "alpha":
            return math.nan  # the crossing is the α range's, not one of ``keys``
        return v

    def max_bank(self, speed: float, side: float, level: TrimPoint) -> tuple[float, str]:
        """The largest bank (rad, ≥ 0) of a steady level turn to ``side`` (+1 right,
        −1 left) at ``speed`` within every limit, and the limit reached — a margin's name,
        "no trim" when no turn trim exists just beyond, "ceiling" when none is reached by
        the ceiling; (NaN, "") if level flight itself is outside a limit."""
        model = self.model
        if not level.converged or _worst(self.margins(level), _ALL)[0] < 0.0:
            return math.nan, ""
        step, top = self.config.bank_step, self.config.bank_ceiling
        guess, phi = level, 0.0
        while phi < top:
            nxt = min(phi + step, top)
            p = model.trim(TURN, speed, phi=side * nxt, guess=guess)
            if not p.converged or _worst(model.margins(p), _ALL)[0] < 0.0:

                def f(x: float, g: TrimPoint | None):  # noqa: ANN202
                    q = model.trim(TURN, speed, phi=side * x, guess=g)
                    return _worst(model.margins(q), _ALL)[0], q

                phi_max, inside = self._bisect(f, phi, nxt, guess)
                # the limit reached: the worst margin just beyond the crossing
                q = model.trim(TURN, speed, phi=side * min(phi_max + 1e-4, nxt), guess=inside)
                return phi_max, _worst(model.margins(q), _ALL)[1] if q.converged else "no trim"
            guess, phi = p, nxt
        return top, "ceiling"

    def climb(self, speed: float, level: TrimPoint) -> tuple[float, float, TrimPoint]:
        """Full-throttle steady climb at ``speed``: (γ (rad), climb rate (m/s), the trim);
        NaN if it breaks a limit other than the throttle's."""
        p = self.model.trim(CLIMB, speed, throttle=self.model.limits.throttle[1], guess=level)
        m = self.model.margins(p)
        if not p.converged or _worst(m, ("stall", *SURFACES, "alpha"))[0] < 0.0:
            return math.nan, math.nan, p
        return p.gamma, speed * math.sin(p.gamma), p

    def roll_accel(self, level: TrimPoint) -> tuple[float, float]:
        """Roll acceleration (rad/s², body x; left negative, right positive) from the
        straight trim with the aileron moved to each end of its travel, all else held; NaN
        if the trim's aileron is beyond its travel."""
        lim = self.model.limits.surfaces["aileron"]
        if not level.converged or abs(level.aileron) > lim:
            return math.nan, math.nan  # no straight flight within the aileron's travel
        out = []
        base = self.model.residuals(level)[3]
        for end in (-lim, lim):
            v = level.values.copy()
            v[6] = end
            p = TrimPoint(level.mode, level.speed, v, level.theta, level.turn_rate,
                          level.rates, 0.0, True, 0)  # fmt: skip
            out.append(self.model.residuals(p)[3] - base)
        left, right = sorted(out)
        return left, right

    # -- the whole envelope ----------------------------------------------------------------
    def level_map(self, speeds: np.ndarray) -> list[TrimPoint]:
        """Straight level trims over ``speeds``, continued outwards from the map's speed
        nearest the reference speed (default 130 m/s; a trim at the grid's slow end may not
        exist; its neighbours' guesses keep the others on their branch)."""
        out: list[TrimPoint | None] = [None] * len(speeds)
        start = self.config.reference_speed
        mid = int(np.argmin(np.abs(speeds - (MIDDLE_SPEED if start is None else start))))
        out[mid] = self._level(float(speeds[mid]), None)
        for rng in (range(mid + 1, len(speeds)), range(mid - 1, -1, -1)):
            prev = out[mid]
            for i in rng:
                p = self._level(float(speeds[i]), prev if prev.converged else None)
                out[i] = p
                prev = p if p.converged else prev
        return out  # type: ignore[return-value]


def envelope(model: TrimModel, config: EnvelopeConfig | None = None) -> Envelope:
    """The envelope of ``model``'s configuration at its altitude (module docstring): the
    trim map over ``config.speeds`` and the headline figures at the reference speed
    (default: the map's speed nearest 130 m/s)."""
    config = config or EnvelopeConfig()
    solver = EnvelopeSolver(model, config)
    speeds = np.asarray(config.speeds, dtype=float)
    level = solver.level_map(speeds)
    rows = []
    for v, p in zip(speeds, level, strict=True):
        m = solver.margins(p)
        left, lim_l = solver.max_bank(float(v), -1.0, p)
        right, lim_r = solver.max_bank(float(v), 1.0, p)
        gamma, rate, _ = solver.climb(float(v), p)
        ra_l, ra_r = solver.roll_accel(p)
        rows.append({
            "speed_mps": float(v), "converged": p.converged,
            **{f"{k}_deg": math.degrees(getattr(p, k)) for k in
               ("alpha", "phi", "elevator", "aileron", "rudder")},
            "throttle": p.throttle,
            **{f"margin_{k}": m[k] for k in _ALL},
            "feasible": p.converged and min(m.values()) >= 0.0,
            "bank_max_left_deg": math.degrees(left), "bank_limit_left": lim_l,
            "bank_max_right_deg": math.degrees(right), "bank_limit_right": lim_r,
            "climb_angle_deg": math.degrees(gamma), "climb_rate_mps": rate,
            "roll_accel_left_dps2": math.degrees(ra_l),
            "roll_accel_right_dps2": math.degrees(ra_r),
        })  # fmt: skip
    table = pd.DataFrame(rows)
    ref = config.reference_speed
    if ref is None:
        ref = float(speeds[int(np.argmin(np.abs(speeds - MIDDLE_SPEED)))])
    pts = envelope_points(model, ref, speeds=speeds, level=level, solver=solver)
    return Envelope(model.env.altitude, table, pts, config)


def _broken_everywhere(solver: EnvelopeSolver, level: list[TrimPoint]) -> str:
    """The limits (:data:`_LIMIT_OF`'s names, joined by "and") whose margins the level
    trims break at every speed of the map — the α range is judged with each minimum
    speed, so it alone makes all three +inf; "no trim" if no level trim converged; ""
    if no limit is broken at every speed (each speed breaks another)."""
    trims = [p for p in level if p.converged]
    if not trims:
        return "no trim"
    margins = [solver.margins(p) for p in trims]
    broken = {name for name in set(_LIMIT_OF.values())
              if all(any(m[k] < 0.0 for k, c in _LIMIT_OF.items() if c == name)
                     for m in margins)}  # fmt: skip
    return " and ".join(sorted(broken))


def envelope_points(
    model: TrimModel,
    speed: float,
    *,
    speeds: np.ndarray | None = None,
    level: list[TrimPoint] | None = None,
    solver: EnvelopeSolver | None = None,
    config: EnvelopeConfig | None = None,
) -> EnvelopePoints:
    """The headline figures (:class:`EnvelopePoints`) at true airspeed ``speed`` (m/s):
    minimum speeds searched over ``speeds`` (default: ``config``'s grid), bank and climb
    at ``speed``. Cheaper than :func:`envelope` (no map of banks and climbs): what the
    live envelope refreshes during a run."""
    solver = solver or EnvelopeSolver(model, config)
    if speeds is None:
        speeds = np.asarray(solver.config.speeds, dtype=float)
    if level is None:
        level = solver.level_map(speeds)
    v_aero = solver.min_speed(("stall", "alpha"), speeds, level)
    v_ctrl = solver.min_speed(SURFACES, speeds, level)
    v_thr = solver.min_speed(("throttle",), speeds, level)
    named = {"stall": v_aero, "control": v_ctrl, "thrust": v_thr}
    known = {k: v for k, v in named.items() if not math.isnan(v)}  # +inf: broken everywhere
    limit = max(known, key=known.get) if known else ""
    v_min = known[limit] if known else math.nan
    tied = [k for k, v in known.items() if v == math.inf]
    if len(tied) > 1:  # no level flight at any speed, several limits +inf
        limit = _broken_everywhere(solver, level) or " and ".join(sorted(tied))
    if limit == "stall" and math.isfinite(v_min):  # the stall criterion or the α range
        out = model.trim(LEVEL, v_min - 1e-3, guess=level[int(np.argmin(np.abs(speeds - v_min)))])
        if out.converged and _worst(model.margins(out), ("stall", "alpha"))[1] == "alpha":
            limit = "alpha range"
    near = level[int(np.argmin(np.abs(np.asarray(speeds) - speed)))]
    here = model.trim(LEVEL, speed, guess=near if near.converged else None)
    left, lim_l = solver.max_bank(speed, -1.0, here)
    right, lim_r = solver.max_bank(speed, 1.0, here)
    gamma, rate, _ = solver.climb(speed, here)
    ra_l, ra_r = solver.roll_accel(here)
    return EnvelopePoints(speed, v_aero, v_ctrl, v_thr, v_min, limit, left, right, lim_l,
                          lim_r, gamma, rate, ra_l, ra_r)  # fmt: skip
