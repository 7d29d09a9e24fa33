"""What the estimators are told about the damage (docs/prior.md): ``[prior]`` apart from
``[damage]``, which is what the truth suffers.

Modes (:data:`PRIOR_MODES`):

* ``exact`` (default) — the truth's damage itself (every earlier result);
* ``approximate`` — a camera-like report: the truth's surface and side, its station and
  chordwise position with Gaussian errors (``station_sigma_m``, ``chord_sigma_xc``) and,
  with probability ``kind_error``, the wrong kind (a tip reported as a hole of the same
  extent, a hole as a tip cut at its inboard edge), drawn from the run's seed;
* ``given`` — the damage written in the table (``[damage]``'s keys), right or wrong;
* ``none`` — nothing: only an identifier (F4) can run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from testbed.damage.descriptions import (
    Damage,
    DamageRegion,
    Hole,
    ResolvedDamage,
    TipLoss,
    side_cells,
)
from testbed.vlm.lattice import Lattice

PRIOR_MODES = ("exact", "approximate", "given", "none")


@dataclass(frozen=True)
class PriorSpec:
    """One prior (module docstring): its mode, the approximate report's error model
    (station σ in metres along the surface side's y–z trace, chord-position σ as a chord
    fraction, the probability of the wrong kind) and, for ``given``, the damage told."""

    mode: str = "exact"
    station_sigma_m: float = 1.5
    chord_sigma_xc: float = 0.1
    kind_error: float = 0.0
    damage: Damage | None = None

    def __post_init__(self) -> None:
        if self.mode not in PRIOR_MODES:
            raise ValueError(f"prior mode {self.mode!r}: expected one of {', '.join(PRIOR_MODES)}")
        for name in ("station_sigma_m", "chord_sigma_xc"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"prior {name} = {v}: expected a finite number >= 0")
        if not 0.0 <= self.kind_error <= 1.0:
            raise ValueError(f"prior kind_error = {self.kind_error}: expected 0..1")
        if (self.mode == "given") != (self.damage is not None):
            raise ValueError("prior mode 'given' needs the damage told (and only it has one)")


def told_damage(
    prior: PriorSpec,
    truth: ResolvedDamage | None,
    lattice: Lattice,
    rng: np.random.Generator,
) -> ResolvedDamage | None:
    """The damage an estimator is told, resolved on its ``lattice`` (None: told nothing).
    ``truth``: the truth's damage on that lattice; ``rng`` draws the approximate report.
    DamageError if a given or drawn report does not fit the lattice."""
    if prior.mode == "none":
        return None
    if prior.mode == "exact":
        return truth
    if prior.mode == "given":
        return prior.damage.resolve(lattice)
    if truth is None:
        return None
    return approximate_report(prior, truth, lattice, rng).resolve(lattice)


def approximate_report(
    prior: PriorSpec, truth: ResolvedDamage, lattice: Lattice, rng: np.random.Generator
) -> Damage:
    """A camera-like report of the truth's damage (module docstring) as a geometric
    description: a tip loss outboard of a station, or a hole of the region's extent. The
    first region is reported (several clusters: the first one's surface side); a station
    drawn beyond the side is put back on it (a tip's cut at most at the outermost strip's
    centre)."""
    region: DamageRegion = truth.regions[0]
    _, side = side_cells(lattice, region.surface, region.side)
    span = float(side[-1, 0, 1])
    tip_centre = 0.5 * float(side[-1, 0, 0] + side[-1, 0, 1])
    cells = np.asarray(region.cells)
    s0, s1 = float(cells[:, 0].min()), float(cells[:, 1].max())
    c0, c1 = float(cells[:, 2].min()), float(cells[:, 3].max())
    tip = truth.kind == "tip"
    if rng.random() < prior.kind_error:
        tip = not tip
    d_station = prior.station_sigma_m * rng.standard_normal()
    d_chord = prior.chord_sigma_xc * rng.standard_normal()
    if tip:
        # the cut: a tip's inboard edge, or a hole's inboard edge reported as a tip
        cut = min(max(0.0, s0 + d_station), tip_centre)
        return TipLoss(region.surface, region.side, station_m=cut)
    half_s = max(0.5 * (s1 - s0), 1e-3)
    half_c = max(0.5 * (c1 - c0), 0.05)
    centre_c = min(max(0.5 * (c0 + c1) + d_chord, 0.0), 1.0)
    centre_s = min(max(0.0, 0.5 * (s0 + s1) + d_station), span)
    return Hole(
        region.surface,
        region.side,
        centre_station_m=centre_s,
        centre_xc=centre_c,
        half_span_m=half_s,
        half_chord_xc=half_c,
    )


def prior_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of a run's approximate reports: the scenario's prior (index 0) and each
    [[filter]]'s own (index i + 1), so the estimators sharing a prior hear one report."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), 0x50524952, int(index)]))
