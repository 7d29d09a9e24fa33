"""F4: identify the damage — what and where, then how much — from the six-DOF sensors
without being told where it is (docs/identification.md derives it and gives the choices).

A multiple-model bank over damage hypotheses generated from the filters' lattice
(:func:`hypotheses`): for every lifting surface and side, tip losses of 1, 2, … strips
from the outer end, diamond holes centred on a station grid (every strip and half strip)
at mid chord (and, refined at the detection when a hole leads, ahead of and behind it), the
loss of each control surface (its trailing-edge panels lost, the rest of it inert, and
blends between depths), and "no damage". Each
hypothesis h is a configuration of the lattice (its keep-mask), so its airframe loads at
the measured condition are the quadratic forms of the configuration
(:func:`~testbed.flight.airframe.airframe_loads`): one matrix product gives all of them
(:class:`LoadBank`).

1. A **reference filter** — F3 on the undamaged configuration, its damage size held at 0 —
   learns before any damage what the filters' model gets wrong (F3's force and moment
   biases and surface effectiveness corrections); the bank uses its corrections as they
   were ``lookback_s`` earlier, so that a damage has not leaked into them.
2. The bank runs from the start: every hypothesis carries its own body rates ω̂_h,
   predicted with its loads
   (ω̇ = J⁻¹ (M_h + r_ref × F_h + r_T × T e_x − ω × J ω)) and corrected with one
   steady-state gain K per axis, and scores the innovation
   e_h = [ω − ω̂_h⁻; a − (F_h + T e_x)/m] against the common innovation variance S
   (the reference filter's noise model): ℓ_h = −½ Σ e_h²/S. Each hypothesis's CUSUM
   of ℓ_h − ℓ_none detects the onset when the largest passes ``detect_threshold``; then
   the reference's corrections are frozen and the CUSUMs become the log-likelihoods the
   posterior accumulates from.
3. The **posterior** is kept in log space (log-sum-exp), with the prior's weights
   (:func:`log_prior`); a family's probability is the sum over its sizes. After the
   detection, members far behind the best are pruned from the bank. The answer is the
   most probable family and, within it, the most probable size refined between
   neighbouring sizes by a parabola through their log-probabilities.
"""

from __future__ import annotations

import copy
import functools
import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from testbed.common.errors import DamageError
from testbed.common.vectors import cross
from testbed.damage.descriptions import Hole, ResolvedDamage, TipLoss, side_cells
from testbed.estimation.interface import EstimateReport, Estimator, InputFrame, StreamSample
from testbed.estimation.prior import PriorSpec
from testbed.estimation.sixdof_filter import (
    ITHETA,
    Inputs,
    SixDofDamageEKF,
    SixDofFilterSettings,
)
from testbed.estimation.sixdof_sensors import IMU, INDEX
from testbed.flight.airframe import AirframeAero, AirState, DamageSizeAirframe
from testbed.vlm.lattice import Lattice

KINDS = ("tip", "hole", "control", "none")
_IMU_IDX = np.array([INDEX[n] for n in IMU])


PRIOR_SHARES = ("kind", "family")  # IdentifierSettings.prior_share


@dataclass(frozen=True)
class IdentifierSettings:
    """F4's settings (docs/identification.md): the largest tip loss as a fraction of a
    side's strips, the holes' diamond sizes (panel units), the prior probability of "no
    damage" after a detection, the share of the reference's rate noise in the bank's gain
    (``rate_q_scale``), the look-back of the reference's corrections (s), a tempering of
    the log-likelihood (1: none), the detection threshold of the bank's CUSUM (nats) and
    the warm-up before which nothing is detected (s)."""

    max_tip_fraction: float = 0.5
    hole_sizes: tuple[float, ...] = (1.0, 1.5)
    # the holes' chordwise centres, panel units from mid chord (kept within the chord)
    hole_chord_offsets: tuple[float, ...] = (0.0,)
    # when holes lead at the detection (the most probable kind on a surface and side,
    # summed over its stations and sizes, is a hole), holes centred at these
    # further chordwise offsets on its surface (both sides) join the bank, their evidence
    # replayed from the change point, at most refine_buffer_s (s) of samples back
    # (docs/identification.md, "Refinement"); () for none
    refine_hole_chord_offsets: tuple[float, ...] = (-0.5, 0.5)
    refine_buffer_s: float = 10.0
    # with the rescoring, how long after the detection holes may still come to lead (s)
    refine_window_s: float = 1.0
    # after the detection, every prune_every_s (s) the members whose log posterior lies
    # more than prune_nats below the best's leave the bank (their probability < e^-prune)
    prune_nats: float = 100.0
    prune_every_s: float = 1.0
    p_none: float = 0.5
    # how the prior is shared before any report weights it: "kind", equally among the
    # kinds of damage on each surface and side (tip, hole, each control), then among a
    # kind's stations and sizes; "family", equally among the families, so that the many
    # hole stations hold most of it (docs/identification.md, "Prior")
    prior_share: str = "kind"
    rate_q_scale: float = 1.0
    lookback_s: float = 0.5
    # at the detection, the bank's evidence rescored from the change point its leading
    # CUSUM estimates, with the reference's corrections from lookback_s before it
    # (docs/identification.md, "At the detection"); False: the CUSUMs as they stand, with
    # the corrections from lookback_s before the detection
    rescore_from_change: bool = True
    tempering: float = 1.0
    detect_threshold: float = 25.0  # nats: the CUSUM of the best hypothesis against none
    warmup_s: float = 6.0  # no detection before (the reference's corrections settle)
    # the CUSUM's reference value (nats/s): evidence gained more slowly than this is taken
    # for the model's own errors (turbulence), not a damage
    detect_drift_per_s: float = 5.0
    detect_window_s: float | None = None  # the evidence a detection hands (None: the CUSUMs)
    # the reported size: the most probable member's (False) or the parabola between the
    # neighbouring members' log-probabilities (True); both are in the answer
    size_refinement: bool = False
    # a lost control's members between two depths of trailing-edge panels (the blend
    # weights: the hinge lies between the lattice's chordwise panel edges)
    control_blends: tuple[float, ...] = (0.25, 0.5, 0.75)
    reference: SixDofFilterSettings = SixDofFilterSettings()

    def __post_init__(self) -> None:
        if not 0.0 < self.max_tip_fraction <= 1.0:
            raise ValueError(f"F4 max_tip_fraction = {self.max_tip_fraction}: expected 0..1")
        if not self.hole_sizes or not all(0.0 < s <= 20.0 for s in self.hole_sizes):
            raise ValueError(f"F4 hole_sizes = {self.hole_sizes}: expected sizes in 0..20")
        for name in ("hole_chord_offsets", "refine_hole_chord_offsets"):
            offsets = getattr(self, name)
            if (name == "hole_chord_offsets" and not offsets) or not all(
                math.isfinite(c) and abs(c) <= 20.0 for c in offsets
            ):
                raise ValueError(f"F4 {name} = {offsets}: expected offsets in -20..20 panels")
        for name in ("refine_buffer_s", "refine_window_s", "prune_nats", "prune_every_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"F4 {name} = {v}: expected a finite number >= 0")
        if not (math.isfinite(self.warmup_s) and self.warmup_s >= 0.0):
            raise ValueError(f"F4 warmup_s = {self.warmup_s}: expected >= 0 s")
        if not all(0.0 < w < 1.0 for w in self.control_blends):
            raise ValueError(f"F4 control_blends = {self.control_blends}: expected weights "
                             "strictly between 0 and 1")  # fmt: skip
        if self.prior_share not in PRIOR_SHARES:
            raise ValueError(f"F4 prior_share = {self.prior_share!r}: expected one of "
                             f"{', '.join(PRIOR_SHARES)}")  # fmt: skip
        if not 0.0 < self.p_none < 1.0:
            raise ValueError(f"F4 p_none = {self.p_none}: expected 0..1")
        for name in ("rate_q_scale", "lookback_s", "tempering", "detect_threshold"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"F4 {name} = {v}: expected a finite number > 0")


@dataclass(frozen=True)
class Hypothesis:
    """One damage hypothesis: its family (kind, surface, side — None for a surface on the
    plane of symmetry —, and for holes the centre's station), its size in panels, the
    station reported (m along the side's y–z trace: a hole's centre, a tip's cut) and the
    removed panels (0-based). A lost control's members also carry the control's panels that
    stay but no longer deflect (``inert``), and the members between two depths of it
    (``blend``: their loads blended, the removed panels the deeper one's; the size between
    theirs)."""

    kind: str
    surface: str | None
    side: str | None
    station_m: float | None
    size: float
    removed: np.ndarray
    # a lost control: the control's index in the lattice and the panels it moved that
    # stay in the lattice but no longer deflect (the hinge between chordwise panel edges)
    inert: tuple[int, np.ndarray] | None = None
    # a configuration between two others: their loads blended, (a, b, w) = (1 - w) a + w b
    blend: tuple[Hypothesis, Hypothesis, float] | None = None

    @property
    def family(self) -> tuple:
        """What identifies the family (the size left out; a hole's station kept)."""
        station = None if self.kind != "hole" else round(float(self.station_m), 6)
        return (self.kind, self.surface, self.side, station)


def _sides(lattice: Lattice, surface: str) -> list[str | None]:
    """The sides of a surface: left and right, or one (None) for a surface on the plane of
    symmetry (a fin)."""
    try:
        left, _ = side_cells(lattice, surface, "left")
        right, _ = side_cells(lattice, surface, "right")
    except DamageError:  # an unmirrored surface off the plane of symmetry: one side
        for side in ("left", "right"):
            try:
                side_cells(lattice, surface, side)
                return [side]
            except DamageError:
                continue
        return []
    return [None] if left.min() == right.min() else ["left", "right"]


def describe(damage: ResolvedDamage | None, lattice: Lattice) -> dict:
    """A damage's family as F4 reports one: ``kind`` ("tip", "hole", "control", "panels",
    "clusters" or "none"), ``surface``, ``side`` (None on the plane of symmetry) and
    ``station_m`` (a tip's cut, a hole's or a control's centre, metres along the side's
    y–z trace) of its first region, and ``size_panels`` on ``lattice``."""
    if damage is None or not damage.regions:
        return {"kind": "none", "surface": None, "side": None, "station_m": None,
                "size_panels": 0}  # fmt: skip
    region = damage.regions[0]
    cells = np.asarray(region.cells)
    s0, s1 = float(cells[:, 0].min()), float(cells[:, 1].max())
    sides = _sides(lattice, region.surface)
    return {
        "kind": damage.kind,
        "surface": region.surface,
        "side": None if sides == [None] else region.side,
        "station_m": s0 if damage.kind == "tip" else 0.5 * (s0 + s1),
        "size_panels": damage.size,
    }


def hypotheses(lattice: Lattice, settings: IdentifierSettings) -> list[Hypothesis]:
    """The candidate damages of a lattice (module docstring), "no damage" first; identical
    configurations are kept once."""
    out = [Hypothesis("none", None, None, None, 0, np.zeros(0, dtype=int))]
    seen: set[tuple] = set()
    for h in (*_tip_losses(lattice, settings), *_holes(lattice, settings),
              *_control_losses(lattice, settings)):  # fmt: skip
        key = _recipe(h)
        if h.removed.size and key not in seen:
            seen.add(key)
            out.append(h)
    return out


def _tip_losses(lattice: Lattice, settings: IdentifierSettings) -> list[Hypothesis]:
    """Tip losses of 1, 2, … strips of every surface and side, up to ``max_tip_fraction``
    of the side's strips; the station is the cut's."""
    out = []
    for surface in lattice.surface_names:
        for side in _sides(lattice, surface):
            named = side or "right"
            grid, cells = side_cells(lattice, surface, named)
            n_s = grid.shape[0]
            for k in range(1, max(1, int(n_s * settings.max_tip_fraction)) + 1):
                removed = np.sort(TipLoss(surface, named, strips=k).resolve(lattice).removed)
                out.append(Hypothesis("tip", surface, side, float(cells[n_s - k, 0, 0]),
                                      int(removed.size), removed))  # fmt: skip
    return out


def hole_chords(n_chord: int, offsets: tuple[float, ...]) -> list[float]:
    """The holes' chordwise centres (panel units, 1 … ``n_chord`` from the leading edge) on
    a side of ``n_chord`` chordwise panels: mid chord moved by each offset, those within
    the chord, ascending."""
    mid = 0.5 * (n_chord + 1)
    return sorted({mid + o for o in offsets if 1.0 <= mid + o <= n_chord})


def off_every_chord(lattice: Lattice, offsets: tuple[float, ...]) -> bool:
    """Whether ``offsets`` put no hole centre on the chord of any surface side of
    ``lattice`` (F4's bank would then have no holes at all)."""
    return not any(
        hole_chords(side_cells(lattice, surface, side or "right")[0].shape[1], offsets)
        for surface in lattice.surface_names
        for side in _sides(lattice, surface)
    )


def _holes(lattice: Lattice, settings: IdentifierSettings,
           surfaces: tuple[str, ...] | None = None) -> list[Hypothesis]:  # fmt: skip
    """Diamond holes centred at every strip and strip edge of every surface and side, at
    mid chord moved by each of the ``hole_chord_offsets`` (panels; centres kept within the
    chord), of the ``hole_sizes``, on ``surfaces`` (None: all); the station is the
    centre's. A hole through the tip strip is a notched tip loss, and one through a whole
    chord a cut that takes what is outboard with it: the tip families cover both
    (docs/identification.md)."""
    out = []
    for surface in surfaces or lattice.surface_names:
        for side in _sides(lattice, surface):
            named = side or "right"
            grid, cells = side_cells(lattice, surface, named)
            n_s, n_c = grid.shape
            chords = hole_chords(n_c, settings.hole_chord_offsets)
            for c in np.arange(1.0, n_s + 0.25, 0.5):
                i = int(round(c - 1.0)) if c == int(c) else int(c) - 1
                station = float(0.5 * (cells[i, 0, 0] + cells[i, 0, 1]))
                if c != int(c):  # between strips i and i + 1: on their shared edge
                    station = float(cells[i, 0, 1])
                for chord, size in ((x, y) for x in chords for y in settings.hole_sizes):
                    try:
                        hole = Hole(surface, named, float(c), chord, float(size))
                        removed = np.sort(hole.resolve(lattice).removed)
                    except DamageError:
                        continue
                    lost = np.zeros(lattice.n_panels, dtype=bool)
                    lost[removed] = True
                    if lost[grid[-1]].any() or lost[grid].all(axis=1).any():
                        continue  # a notched tip, or a cut through a whole chord
                    out.append(Hypothesis("hole", surface, side, station, int(removed.size),
                                          removed))  # fmt: skip
    return out


def _control_losses(lattice: Lattice, settings: IdentifierSettings) -> list[Hypothesis]:
    """The loss of each control surface on each side: the k trailing-edge panels of each
    strip the control moves (k = 1 … the panels it moves), the control's remaining panels
    no longer deflecting, and members blended between consecutive depths
    (``control_blends``): a hinge between the lattice's chordwise panel edges lies between
    two depths (docs/identification.md)."""
    out = []
    for j, ctl in enumerate(lattice.controls):
        moved = np.abs(ctl.dnormal).max(axis=1) > 1e-9
        for surface in lattice.surface_names:
            for side in _sides(lattice, surface):
                grid, cells = side_cells(lattice, surface, side or "right")
                hit = moved[grid]  # (strips, chordwise)
                if not hit.any():
                    continue
                s = cells[hit]
                station = float(0.5 * (s[:, 0].min() + s[:, 1].max()))
                depths = []
                for k in range(1, int(hit.sum(axis=1).max()) + 1):
                    aft = [row[h][::-1] for row, h in zip(grid, hit, strict=True)]
                    lost = np.sort(np.concatenate([a[:k] for a in aft]))
                    rest = np.sort(np.concatenate([a[k:] for a in aft])).astype(int)
                    depths.append(Hypothesis("control", surface, side, station,
                                             int(lost.size), lost,
                                             (j, rest) if rest.size else None))  # fmt: skip
                out += depths
                for a, b in zip(depths[:-1], depths[1:], strict=False):
                    out += [Hypothesis("control", surface, side, station,
                                       a.size + w * (b.size - a.size), b.removed, None,
                                       (a, b, w)) for w in settings.control_blends]  # fmt: skip
    return out


def log_prior(hyps: list[Hypothesis], prior: PriorSpec, told: ResolvedDamage | None,
              settings: IdentifierSettings, lattice: Lattice) -> np.ndarray:  # fmt: skip
    """Log prior probabilities of the hypotheses (docs/identification.md, "Prior"): "no
    damage" ``p_none``, the rest shared equally among the kinds of damage on each surface
    and side (``prior_share`` "kind"; "family": among the families) and, within one,
    among its stations and sizes; an approximate or given report weights the families by
    a Gaussian in the station (σ ``station_sigma_m``; a given report: one strip width),
    the reported kind against the others (1 − ``kind_error`` : ``kind_error``) and the
    reported surface and side against the others (0.99 : 0.01)."""
    fam = [h.family for h in hyps[1:]]
    families = sorted(set(fam), key=fam.index)
    index = {f: i for i, f in enumerate(families)}
    counts = np.bincount([index[f] for f in fam], minlength=len(families))
    weights = np.ones(len(families))
    if settings.prior_share == "kind":  # each (kind, surface, side) its equal share
        groups = [f[:3] for f in families]
        weights = np.array([1.0 / groups.count(g) for g in groups])
    if prior.mode in ("approximate", "given", "exact") and told is not None and told.regions:
        region = told.regions[0]
        cells = np.asarray(region.cells)
        s0, s1 = float(cells[:, 0].min()), float(cells[:, 1].max())
        sigma = prior.station_sigma_m if prior.mode == "approximate" else max(s1 - s0, 0.5)
        kind_error = prior.kind_error if prior.mode == "approximate" else 0.01
        for i, (kind, surface, side, _) in enumerate(families):
            h = next(x for x in hyps[1:] if x.family == families[i])
            station = s0 if told.kind == "tip" else 0.5 * (s0 + s1)
            w = math.exp(-0.5 * ((h.station_m - station) / max(sigma, 1e-3)) ** 2) + 1e-6
            w *= (1.0 - kind_error) if kind == told.kind else max(kind_error, 1e-3)
            same = surface == region.surface and (side is None or side == region.side)
            w *= 0.99 if same else 0.01
            weights[i] *= w
    total = weights.sum()
    weights = weights / total if total > 0 else np.full(len(families), 1.0 / len(families))
    out = np.empty(len(hyps))
    out[0] = math.log(settings.p_none)
    for k, f in enumerate(fam, start=1):
        # kind_error = 1 makes the reported kind certainly wrong: its families' prior is 0
        # (log −∞, as a pruned member's likelihood), not a domain error
        share = weights[index[f]] / counts[index[f]]
        out[k] = math.log(1.0 - settings.p_none) + (math.log(share) if share > 0 else -math.inf)
    return out


class LoadBank:
    """The airframe loads of every hypothesis at one condition: [F; M] (H, 6) in body axes
    about the reference point (N, N·m), the same numbers as
    :func:`~testbed.flight.airframe.airframe_loads` for each configuration (tested), by one
    product of the stacked quadratic forms with z zᵀ. The stacked forms depend only on the
    lattice, the profile model and the hypotheses, so a process builds them once
    (:func:`_stacked_forms`: a campaign worker's later runs reuse them)."""

    def __init__(self, aero: AirframeAero, hyps: list[Hypothesis]):
        self.aero = aero
        key = _BankKey(aero, tuple(_recipe(h) for h in hyps))
        self._iu, self._w2, self._cd_area, self._cd_moment, self._configs = _stacked_forms(key)

    def subset(self, rows: np.ndarray) -> LoadBank:
        """The bank of the hypotheses ``rows`` (indices into this one's), its stacked forms
        sliced from this one's (no configuration recomputed)."""
        out = object.__new__(LoadBank)
        out.aero, out._iu = self.aero, self._iu
        picks = (6 * rows[:, None] + np.arange(6)).ravel()
        out._w2 = np.ascontiguousarray(self._w2[picks])
        out._cd_area, out._cd_moment = self._cd_area[rows], self._cd_moment[rows]
        out._configs = [self._configs[int(r)] for r in rows]
        return out

    def joined(self, other: LoadBank) -> LoadBank:
        """This bank's hypotheses followed by ``other``'s (the same airframe model)."""
        out = object.__new__(LoadBank)
        out.aero, out._iu = self.aero, self._iu
        out._w2 = np.concatenate([self._w2, other._w2])
        out._cd_area = np.concatenate([self._cd_area, other._cd_area])
        out._cd_moment = np.concatenate([self._cd_moment, other._cd_moment])
        out._configs = self._configs + other._configs
        return out

    def one(self, k: int, air: AirState) -> np.ndarray:
        """[F; M] (6,) of hypothesis k alone (the compiled kernel on its configuration)."""
        e = self.aero.control_vector(air.deflections)
        return self.aero.kernel(self._configs[k], e, air, False)[0]

    def loads(self, air: AirState) -> np.ndarray:
        """[F; M] (H, 6) at the condition ``air``."""
        a = self.aero
        s, pm = a.system, a.profile
        e = a.control_vector(air.deflections)
        speed, density, alpha, beta, rates = air.speed, air.density, air.alpha, air.beta, air.rates
        ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
        p, q, r = rates
        u = np.array([ca * cb, -sb, sa * cb, -p / speed, q / speed, -r / speed])
        z = (e[:, None] * u).ravel()  # e ⊗ U (np.kron's general path costs more than the product)
        c = (self._w2 @ (z[self._iu[0]] * z[self._iu[1]])).reshape(-1, 6)
        c *= np.array([-1.0, 1.0, -1.0, -1.0, 1.0, -1.0])
        qbar = 0.5 * density * speed * speed
        qs = qbar * s.sref
        d = np.array([ca * cb, -sb, sa * cb])
        drag = qbar * (self._cd_area + pm.fuselage_cd * s.sref)
        arm = cross(self._cd_moment, d)  # Σ cd A (centroid − ref) × d
        out = np.empty_like(c)
        out[:, 0] = qs * c[:, 0] - drag * d[0]
        out[:, 1] = qs * c[:, 1] + drag * d[1] + qs * pm.fuselage_cy_beta * beta
        out[:, 2] = qs * c[:, 2] - drag * d[2]
        out[:, 3] = qs * s.bref * c[:, 3] - qbar * arm[:, 0]
        out[:, 4] = qs * s.cref * (c[:, 4] + pm.fuselage_cm0 + pm.fuselage_cm_alpha * alpha)
        out[:, 4] += qbar * arm[:, 1]
        out[:, 5] = qs * s.bref * (c[:, 5] + pm.fuselage_cn_beta * beta) - qbar * arm[:, 2]
        return out


class StateHistory:
    """A filter's recent states, to read its corrections (biases, effectiveness) as they
    were ``lookback_s`` ago — before a damage just detected could leak into them."""

    def __init__(self, lookback_s: float, keep_s: float = 0.0):
        self.lookback_s = lookback_s
        self.keep_s = max(2.0 * lookback_s, keep_s)
        self._states: deque = deque()

    def add(self, t: float, x: np.ndarray) -> None:
        """Record the state at t (copied); states older than ``keep_s`` (at least twice the
        look-back) go."""
        self._states.append((t, x.copy()))
        while self._states and self._states[0][0] < t - self.keep_s:
            self._states.popleft()

    def lagged(self, t: float) -> np.ndarray:
        """The newest state at least ``lookback_s`` before t (the oldest kept, early on)."""
        back = t - self.lookback_s
        return next((x for (tt, x) in reversed(self._states) if tt <= back), self._states[0][1])


class HypothesisBank:
    """Every hypothesis's own body rates, predicted with its loads and corrected with one
    steady-state gain, and its IMU innovation scored (module docstring, step 2): what F4
    identifies with and F3's onset detector (``bank_detect``) detects with. The corrections
    (biases, effectiveness) are a reference filter's at a given state."""

    def __init__(self, aero: AirframeAero, hyps: list[Hypothesis], body, warmup_s: float,
                 rate_q_scale: float = 1.0, tempering: float = 1.0):  # fmt: skip
        self.loads = LoadBank(aero, hyps)
        self.body = body
        self._inertia_inv_t = body.inertia_inv.T  # the body's property inverts on each read
        self.n = len(hyps)
        self.warmup_s, self.rate_q_scale, self.tempering = warmup_s, rate_q_scale, tempering
        self._calibration: list[np.ndarray] = []
        self._weight: np.ndarray | None = None
        self.calibration: dict = {}
        self.nis = math.nan

    def start(self, sample: StreamSample, reference: SixDofDamageEKF) -> None:
        """The gain and innovation variance from the reference filter's noise model at the
        first sample (module docstring)."""
        h = 1.0 / reference.sensors.rate_hz
        ref = reference
        # the rates' process noise per interval (F3's: model error, inputs, gusts)
        q_rate = ref.q[0:3] * h + np.diag(ref.q_input) * h * h + np.diag(ref.q_gust) * h
        gust_w, gust_a = self._gust_variances(sample, ref)
        q_rate = (q_rate + gust_w * h) * self.rate_q_scale
        r_gyro = np.diag(ref.R)[0:3]
        p_minus = 0.5 * (q_rate + np.sqrt(q_rate**2 + 4.0 * q_rate * r_gyro))
        self._gain = p_minus / (p_minus + r_gyro)
        self._s = np.concatenate([p_minus + r_gyro, np.diag(ref.R)[3:6] + gust_a])
        self._t0 = sample.t
        w = sample.values[_IMU_IDX][3:6]
        self.w_hat = np.repeat(w[None, :], self.n, axis=0)

    def joined(self, other: HypothesisBank) -> HypothesisBank:
        """This bank followed by ``other``'s members (one sharing its noise model), their
        stacked forms and rate predictors concatenated."""
        out = copy.copy(self)
        out.loads = self.loads.joined(other.loads)
        out.n = self.n + other.n
        out.w_hat = np.concatenate([self.w_hat, other.w_hat])
        return out

    def subset(self, rows: np.ndarray) -> HypothesisBank:
        """This bank restricted to the hypotheses ``rows`` (indices into its own), its noise
        model, calibration and those members' rate predictors kept."""
        out = copy.copy(self)
        out.loads = self.loads.subset(rows)
        out.n = int(rows.size)
        out.w_hat = self.w_hat[rows].copy()
        return out

    def sharing_noise_model(self, aero: AirframeAero, hyps: list[Hypothesis]) -> HypothesisBank:
        """A bank over other hypotheses with this one's gain, noise model and calibration
        (started and calibrated already); its rate predictors are the caller's to set."""
        other = HypothesisBank(aero, hyps, self.body, self.warmup_s, self.rate_q_scale,
                               self.tempering)  # fmt: skip
        other._gain, other._s, other._t0 = self._gain, self._s, self._t0
        other._weight, other.calibration = self._weight, self.calibration
        return other

    def _gust_variances(self, sample: StreamSample,
                        ref: SixDofDamageEKF) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """The rotary gusts' share of the bank's noise, which the reference models as
        states and the bank's members do not: the rates' spectral density 2 τ (d_m Σ_g d_mᵀ)
        ((rad/s²)²·s, diagonal) and the accelerometers' variance d_f Σ_g d_fᵀ ((m/s²)²),
        from the loads' rate derivatives at the first sample (docs/identification.md)."""
        gust = ref.gust
        if not gust.any():
            return np.zeros(3), np.zeros(3)
        d_m, d_f = ref.rate_sensitivities(Inputs.from_measurement(sample.values))
        cov = np.diag(gust**2)
        return (np.diag(2.0 * ref.gust_tau * d_m @ cov @ d_m.T),
                np.diag(d_f @ cov @ d_f.T))  # fmt: skip

    def score(self, sample: StreamSample, reference: SixDofDamageEKF, x_corr: np.ndarray,
              gust: tuple[float, float, float] | None = None,
              ) -> tuple[np.ndarray, np.ndarray] | None:  # fmt: skip
        """(log-likelihood of each hypothesis at this sample (H,), innovations (H, 6)), or
        None during the warm-up (whose no-damage innovations calibrate the bank). ``gust``:
        the rotary gusts observed from the vanes (rad/s, ω − ω_a), subtracted from the
        measured rates the loads see."""
        z = sample.values
        u = Inputs.from_measurement(z)
        zi = z[_IMU_IDX]
        w_meas = zi[3:6]
        body = self.body
        rates = tuple((w_meas if gust is None else w_meas - np.asarray(gust)).tolist())
        air = u.air(rates)
        fm = self.loads.loads(air)
        corrected = reference.model_loads(air, x=x_corr)
        fm += corrected - fm[0]  # the reference's corrections, the same for every hypothesis
        force, moment = fm[:, 0:3], fm[:, 3:6]
        thrust = np.array([u.thrust, 0.0, 0.0])
        # testbed.common.vectors.cross: np.cross's axis handling cost ~65 µs a call here
        m_cg = moment + cross(body.ref_arm, force) + cross(body.thrust_arm, thrust)
        jw = body.inertia @ w_meas
        wdot = (m_cg - cross(w_meas, jw)) @ self._inertia_inv_t
        w_pred = self.w_hat + sample.dt * wdot
        e_w = w_meas - w_pred
        e_a = zi[0:3] - (force + thrust) / body.mass
        self.w_hat = w_pred + self._gain * e_w
        e = np.concatenate([e_w, e_a], axis=1)
        if sample.t < self._t0 + self.warmup_s:
            # the reference's corrections are still settling: no evidence yet, but the
            # no-damage innovations calibrate the bank's noise model
            self._calibration.append(e[0].copy())
            return None
        if self._weight is None:
            self._calibrate()
        ell = -0.5 * np.sum(self._weight * e * e / self._s, axis=1) / self.tempering
        return ell, e

    def cusum_step(self, cusum: np.ndarray, increment: np.ndarray) -> np.ndarray:
        """Each hypothesis's CUSUM against "no damage" after one more sample's evidence,
        max(0, C + increment). A CUSUM at zero restarts its hypothesis's evidence — "the
        damage starts now" —, so its rate predictor restarts from the no-damage
        hypothesis's, without the memory of a damage that was not there
        (docs/identification.md, "Detection")."""
        out = np.maximum(0.0, cusum + increment)
        self.restart(out == 0.0)
        return out

    def restart(self, members: np.ndarray | slice) -> None:
        """The rate predictors of ``members`` set to the no-damage hypothesis's."""
        self.w_hat[members] = self.w_hat[0]

    def nis_of(self, e: np.ndarray) -> float:
        """The normalised square of one hypothesis's innovation (6,)."""
        return float(np.sum(e**2 / self._s))

    def _calibrate(self) -> None:
        """The bank's noise model from the no-damage innovations of the warm-up's second
        half (docs/identification.md, "Calibration"): each channel's variance S scaled up to
        what was seen (never down), and its score weighted by the effective share of
        independent samples 1/τ, τ = 1 + 2 Σ ρ_k its integrated autocorrelation time in
        samples (the lags up to the first non-positive ρ_k, at most 1 s) — turbulence makes
        the innovations coloured, and white-noise scores would count each gust many times
        over."""
        e = np.array(self._calibration)
        self._calibration = []
        e = e[e.shape[0] // 2 :]
        if e.shape[0] < 10:
            self._weight = np.ones(6)
            return
        ratio = np.mean(e * e, axis=0) / self._s
        self._s = self._s * np.maximum(ratio, 1.0)
        ec = e - e.mean(axis=0)
        var = np.maximum(np.sum(ec * ec, axis=0), 1e-300)
        tau = np.ones(6)
        for c in range(6):  # Geyer's initial positive sequence, up to 1 s of lags
            for k in range(1, min(50, ec.shape[0] // 3)):
                rho = float(np.sum(ec[k:, c] * ec[:-k, c]) / var[c])
                if rho <= 0.0:
                    break
                tau[c] += 2.0 * rho
        self._weight = 1.0 / tau
        self.calibration = {"variance_ratio": ratio.tolist(), "autocorrelation_time": tau.tolist()}


class DamageIdentifier(Estimator):
    """F4 (module docstring) on the six-DOF stream."""

    stream = "sixdof"
    formulation = "F4"
    log_kind = "identifier"  # its estimate log: the answer and the posterior's summary

    def __init__(self, label: str, model, settings: IdentifierSettings, prior: PriorSpec,
                 truth_size: int | None = None):  # fmt: skip
        self.label = label
        self.model = model
        self.settings = settings
        self.prior = prior
        lattice = model.aero.system.lattice
        self.hyps = hypotheses(lattice, settings)
        self.log_prior = log_prior(self.hyps, prior, model.damage, settings, lattice)
        self.bank = HypothesisBank(model.aero, self.hyps, model.body, settings.warmup_s,
                                   settings.rate_q_scale, settings.tempering)  # fmt: skip
        self._index_families()
        self.log_like = np.zeros(len(self.hyps))
        self._cusum = np.zeros(len(self.hyps))
        # the hypotheses the bank scores (its rows, ascending); pruned ones keep log_like −∞
        self._active = np.arange(len(self.hyps))
        self._pruned_at: float | None = None
        self.pruned = 0
        # the scores of the last detect_window_s before a detection (50 Hz: a deque bound)
        window = settings.detect_window_s
        self._recent: deque | None = (
            None if window is None else deque(maxlen=max(1, int(round(window * 50))))
        )
        # what the bank scored each sample with, for the refinement's replay
        self._replay: deque | None = (
            deque() if settings.refine_hole_chord_offsets or settings.rescore_from_change
            else None
        )  # fmt: skip
        # the time each hypothesis's CUSUM was last at zero: the change point it estimates
        self._left_zero = np.zeros(len(self.hyps))
        self.refined: list[dict] = []
        self.reference: SixDofDamageEKF | None = None
        self._vane_state = None
        self.detected_at: float | None = None
        self.change_at: float | None = None  # the leading CUSUM's last zero at the detection
        self._history = StateHistory(
            settings.lookback_s,
            settings.refine_buffer_s + settings.lookback_s if settings.rescore_from_change else 0.0,
        )
        self._frozen: np.ndarray | None = None
        self.answer: dict = self._answer_of(0, 1.0, 0.0)
        self.identified_since: float | None = None
        self.nis = math.nan

    def _index_families(self) -> None:
        """The families and the kinds of damage on a surface and side (the prior's groups,
        :func:`log_prior`), each in the order of its first member, and each hypothesis's."""
        fam = [h.family for h in self.hyps]
        self.families = sorted(set(fam), key=fam.index)
        index = {f: i for i, f in enumerate(self.families)}
        self._family_of = np.array([index[f] for f in fam])
        groups = [f[:3] for f in fam]
        self._groups = sorted(set(groups), key=groups.index)
        index = {g: i for i, g in enumerate(self._groups)}
        self._group_of = np.array([index[g] for g in groups])

    # -- interface --------------------------------------------------------------------
    def start(self, sample: StreamSample, inputs: InputFrame) -> dict:
        m = self.model
        # F3 needs a growth ordering; any will do, as its size is held at 0 (σ₀ = 1e-9, no
        # process noise, a reset to 1e-9): it flies the undamaged configuration
        ref_damage = TipLoss(self.hyps[1].surface or "Fin", self.hyps[1].side or "right",
                             strips=1).resolve(m.aero.system.lattice)  # fmt: skip
        s = replace(self.settings.reference, sigma0_param=1e-9, q_param=0.0, sigma_reset=1e-9,
                    bank_detect=False)  # fmt: skip
        aero = DamageSizeAirframe(m.aero, ref_damage, s.grouped)
        self.reference = SixDofDamageEKF(self.label + "/reference", aero, m.body, m.sensors,
                                         sample.values, s, 0.0, m.rotary_gust_sigma,
                                         m.gust_time_s)  # fmt: skip
        self.bank.start(sample, self.reference)
        self._history.add(sample.t, self.reference.x)
        # the bank's view of the vanes' gusts: the reference's observer while it steps, a
        # copy of its state carried on from the detection, when the reference stops
        vane = self.reference.vane
        self._vane_state = vane.start(sample.values) if vane is not None else None
        return {"formulation": "F4", "hypotheses": len(self.hyps),
                "families": len(self.families), "n_panels": int(m.aero.system.n),
                "prior": self.prior.mode}  # fmt: skip

    def step(self, sample: StreamSample, inputs: InputFrame) -> EstimateReport:
        ref, t = self.reference, sample.t
        if self.detected_at is None:
            ref.step(sample.values, sample.dt, t)
            self._history.add(t, ref.x)
        self._bank_step(sample, t)
        if self.detected_at is not None:
            self._decide(t)
        return EstimateReport(t, None, self.nis, 6, ref.diverged, self.detected_at == t)

    @property
    def theta(self) -> float | None:
        return None

    @property
    def calibration(self) -> dict:
        """The bank's noise calibration (docs/identification.md, "Calibration")."""
        return self.bank.calibration

    # -- the bank ---------------------------------------------------------------------
    def _corrections_state(self, t: float) -> np.ndarray:
        """The reference's state whose corrections the bank uses: ``lookback_s`` old before
        the detection (so a damage has not leaked into them), then frozen."""
        return self._frozen if self._frozen is not None else self._history.lagged(t)

    def _bank_step(self, sample: StreamSample, t: float) -> None:
        """Every hypothesis's score (:class:`HypothesisBank`); the CUSUM of each against
        "no damage" detects the onset, then the scores accumulate into the posterior."""
        x_c = self._corrections_state(t)
        ref, gust = self.reference, None
        if self._vane_state is not None and self.detected_at is None and not ref.diverged:
            # the reference stepped this sample: its observer's answer (the same numbers)
            self._vane_state, gust = ref.vane_state, ref.u.gust
        elif self._vane_state is not None:  # it has stopped: the bank's own observer goes on
            self._vane_state, gust = ref.vane.step(self._vane_state, sample.values, sample.dt)
        scored = self.bank.score(sample, ref, x_c, gust)
        if scored is None:
            return
        ell, e = scored
        ratio = ell - ell[0]  # against "no damage"
        self.nis = self.bank.nis_of(e[0])
        if self.detected_at is not None:
            self.log_like[self._active] += ratio
            k = int(np.argmax(self.log_like + self.log_prior))
            self.nis = self.bank.nis_of(e[self._row_of(k)])
            if self._replay is not None:  # a refinement may still come ("Refinement")
                self._record(sample, x_c, gust, ell, t)
                self._refine(t)  # after this sample's NIS: it adds rows this e lacks
            if t - self._pruned_at >= self.settings.prune_every_s:
                self._prune(t)
            return
        drift = self.settings.detect_drift_per_s * sample.dt
        self._cusum = self.bank.cusum_step(self._cusum, ratio - drift)
        self._left_zero[self._cusum == 0.0] = t
        if self._recent is not None:
            self._recent.append(ratio)
        if self._replay is not None:
            self._record(sample, x_c, gust, ell, t)
        if self._cusum.max() > self.settings.detect_threshold:
            self.detected_at = t
            self._frozen = x_c.copy()
            # the CUSUMs are the evidence since each hypothesis last fell back to zero;
            # with detect_window_s, only the last seconds' (docs/identification.md)
            self.log_like = (self._cusum.copy() if self._recent is None
                             else np.sum(self._recent, axis=0))  # fmt: skip
            self.change_at = float(self._left_zero[int(np.argmax(self._cusum))])
            if self.settings.rescore_from_change and self._replay:
                self._rescore(self._replay)
            self._refine(t)
            self._pruned_at = t

    def _record(self, sample: StreamSample, x_c: np.ndarray, gust, ell: np.ndarray,
                t: float) -> None:  # fmt: skip
        """Buffer what the bank scored this sample with, for the replays, over the last
        ``refine_buffer_s``."""
        self._replay.append((sample, x_c, gust, self.bank.w_hat[0].copy(), float(ell[0])))
        while self._replay[0][0].t < t - self.settings.refine_buffer_s:
            self._replay.popleft()

    def _since_change(self, records: deque) -> list:
        """The buffered samples from the change point on (at least the last two)."""
        recs = [r for r in records if r[0].t >= self.change_at]
        return list(records)[-2:] if len(recs) < 2 else recs

    def _replayed(self, bank: HypothesisBank, recs: list) -> np.ndarray:
        """Each of ``bank``'s members' evidence against its first ("no damage") over the
        samples ``recs``, their rates started from the no-damage member's at the first,
        scored with the frozen corrections and the recorded gusts."""
        bank.w_hat = np.repeat(recs[0][3][None, :], bank.n, axis=0)
        evidence = np.zeros(bank.n)
        for sample, _x, gust, _w0, _ell0 in recs[1:]:
            ell, _ = bank.score(sample, self.reference, self._frozen, gust)
            evidence += ell - ell[0]
        return evidence

    def _rescore(self, records: deque) -> None:
        """Every member's evidence replayed over the buffered samples since the change
        point ``change_at`` (the last zero of the leading CUSUM), with the reference's
        corrections frozen ``lookback_s`` before it (docs/identification.md, "At the
        detection"): before a late detection the reference's biases have taken part of the
        damage, and corrections read after the change would hand every member that part."""
        if len(records) < 2:
            return
        self._frozen = self._history.lagged(self.change_at).copy()
        self.log_like[self._active] = self._replayed(self.bank, self._since_change(records))

    def _row_of(self, k: int) -> int:
        """The bank's row of hypothesis k (one it still scores)."""
        return int(np.searchsorted(self._active, k))

    def _prune(self, t: float) -> None:
        """The members more than ``prune_nats`` below the best in log posterior leave the
        bank ("no damage" stays): their probability is below e^−prune_nats and the
        evidence against them only grows while the damage stays; the bank's rows are
        rebuilt over the rest, their rate predictors kept."""
        self._pruned_at = t
        lp = self.log_like + self.log_prior
        keep = lp[self._active] >= lp.max() - self.settings.prune_nats
        keep[0] = True
        if keep.all():
            return
        active = self._active[keep]
        self.log_like[self._active[~keep]] = -math.inf
        self.bank, self._active = self.bank.subset(np.flatnonzero(keep)), active
        self.pruned += int((~keep).sum())

    def _refine(self, t: float) -> None:
        """When holes lead — the most probable kind of damage on a surface and side, its
        stations and sizes summed, is a hole (the prior's groups, :func:`log_prior`) — at
        the detection or, with the rescoring, within ``refine_window_s`` after it, holes
        centred at ``refine_hole_chord_offsets`` on either side of its surface join the
        bank (docs/identification.md, "Refinement"). Their evidence is replayed from the
        change point beside the no-damage member's, with the frozen corrections; without
        the rescoring, their rate predictors and CUSUMs are replayed over the buffered
        samples exactly as the bank ran its own (restarting from the no-damage member's
        rates at each zero). The prior is then shared again over the larger families."""
        s, records = self.settings, self._replay
        if not s.rescore_from_change or t - self.detected_at >= s.refine_window_s:
            self._replay = None  # this is the last chance
        if not s.refine_hole_chord_offsets or records is None or len(records) < 2:
            self._replay = None
            return
        post = self.posterior()
        mass = np.bincount(self._group_of, weights=post, minlength=len(self._groups))
        mass[self._group_of[0]] = -1.0  # "no damage" is no kind of damage
        lead = int(np.argmax(mass))
        if self._groups[lead][0] != "hole":
            return
        self._replay = None  # once
        members = np.flatnonzero(self._group_of == lead)
        best = self.hyps[int(members[np.argmax(post[members])])]
        lattice = self.model.aero.system.lattice
        seen = {_recipe(h) for h in self.hyps}
        extra = []
        grid = replace(s, hole_chord_offsets=s.refine_hole_chord_offsets)
        for h in _holes(lattice, grid, (best.surface,)):
            key = _recipe(h)
            if key not in seen:
                seen.add(key)
                extra.append(h)
        if not extra:
            return
        aero = self.model.aero
        if s.rescore_from_change:
            both = self.bank.sharing_noise_model(aero, [self.hyps[0], *extra])
            evidence = self._replayed(both, self._since_change(records))[1:]
            new, cusum = both.subset(np.arange(1, both.n)), np.zeros(len(extra))
        else:
            new = self.bank.sharing_noise_model(aero, extra)
            new.w_hat = np.repeat(records[0][3][None, :], len(extra), axis=0)
            evidence, cusum = self._replayed_cusums(new, records)
        n = len(self.hyps)
        self.bank, self.hyps = self.bank.joined(new), self.hyps + extra
        self._active = np.concatenate([self._active, np.arange(n, n + len(extra))])
        self.log_like = np.concatenate([self.log_like, evidence])
        self._cusum = np.concatenate([self._cusum, cusum])
        self.log_prior = log_prior(self.hyps, self.prior, self.model.damage, s, lattice)
        self._index_families()
        since = max(self.change_at if s.rescore_from_change else -math.inf, records[0][0].t)
        self.refined.append({"t_s": t, "surface": best.surface, "side": best.side,
                             "hypotheses": len(extra),
                             "replayed_s": records[-1][0].t - since})  # fmt: skip

    def _replayed_cusums(self, new: HypothesisBank,
                         records: deque) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """(evidence, CUSUMs) of ``new``'s members after the buffered samples, scored with
        the corrections and gusts each was scored with and restarting from the no-damage
        member's rates at each zero (the bank's own rule, :meth:`HypothesisBank.cusum_step`)."""
        s = self.settings
        cusum = np.zeros(new.n)
        recent: deque = deque(maxlen=self._recent.maxlen if self._recent is not None else 1)
        for sample, x_c, gust, w0, ell0 in list(records)[1:]:
            ell, _ = new.score(sample, self.reference, x_c, gust)
            cusum = np.maximum(0.0, cusum + (ell - ell0) - s.detect_drift_per_s * sample.dt)
            new.w_hat[cusum == 0.0] = w0
            recent.append(ell - ell0)
        return (cusum if self._recent is None else np.sum(recent, axis=0)), cusum

    def posterior(self) -> np.ndarray:
        """The hypotheses' posterior probabilities now (sum 1)."""
        lp = self.log_prior + self.log_like
        lp = lp - lp.max()
        w = np.exp(lp)
        return w / w.sum()

    def _decide(self, t: float) -> None:
        post = self.posterior()
        fam_p = np.bincount(self._family_of, weights=post, minlength=len(self.families))
        f = int(np.argmax(fam_p))
        members = np.flatnonzero(self._family_of == f)
        k = int(members[np.argmax(post[members])])
        size = refined = float(self.hyps[k].size)
        sizes = np.array([self.hyps[i].size for i in members])
        order = np.argsort(sizes)
        members, sizes = members[order], sizes[order]
        j = int(np.flatnonzero(members == k)[0])
        if 0 < j < len(members) - 1:  # a parabola through the log-probabilities
            lp = self.log_like[members[j - 1 : j + 2]] + self.log_prior[members[j - 1 : j + 2]]
            den = lp[0] - 2.0 * lp[1] + lp[2]
            if den < 0.0 and np.isfinite(lp).all():  # a pruned neighbour has −∞
                shift = 0.5 * (lp[0] - lp[2]) / den
                step = (sizes[j + 1] - sizes[j - 1]) / 2.0
                refined = float(sizes[j] + max(-0.5, min(0.5, shift)) * step)
        if self.settings.size_refinement:
            size = refined
        answer = self._answer_of(k, float(fam_p[f]), size)
        answer["size_refined_panels"] = refined if self.hyps[k].kind != "none" else 0.0
        # "since" follows what was identified — kind, surface, side —; a hole's station may
        # still move between neighbouring centres as the evidence sharpens
        if answer["key"][:3] != self.answer["key"][:3]:
            self.identified_since = t
        self.answer = answer

    def _answer_of(self, k: int, probability: float, size: float) -> dict:
        h = self.hyps[k]
        return {"kind": h.kind, "surface": h.surface, "side": h.side,
                "station_m": h.station_m, "size_panels": size if h.kind != "none" else 0.0,
                "probability": probability, "key": h.family, "hypothesis": k}  # fmt: skip

    # -- outputs ----------------------------------------------------------------------
    def identified(self) -> dict:
        """The answer now (docs/identification.md, "Outputs")."""
        return {k: v for k, v in self.answer.items() if k not in ("key", "hypothesis")}

    def model_loads(self, air: AirState) -> np.ndarray:
        """The identified model's [force; moment] (6,) at the condition ``air``, the
        reference's corrections included."""
        x = self._frozen if self._frozen is not None else self.reference.x
        corrected = self.reference.model_loads(air, x=x)  # the clean configuration's, corrected
        k = self.answer["hypothesis"]
        if k == 0:
            return corrected
        one = self.bank.loads.one
        return corrected + one(self._row_of(k), air) - one(self._row_of(0), air)

    def configuration(self) -> tuple[np.ndarray, np.ndarray, float, float]:
        """The identified configuration on the filters' lattice: keep-masks of the two
        family members around the identified size, the blend w between them (the loads are
        linear in the configuration) and the size (panels) — what the live envelope flies
        (docs/identification.md)."""
        n = self.model.aero.system.n
        k = self.answer["hypothesis"]
        size = float(self.answer["size_panels"])
        members = sorted((i for i, h in enumerate(self.hyps) if h.family == self.hyps[k].family),
                         key=lambda i: self.hyps[i].size)  # fmt: skip
        if k == 0:
            members = [0]
        j = members.index(k)
        lo, hi = members[j], members[j]
        if size > self.hyps[k].size and j + 1 < len(members):
            hi = members[j + 1]
        elif size < self.hyps[k].size and j > 0:
            lo = members[j - 1]
        a, b = self.hyps[lo].size, self.hyps[hi].size
        w = 0.0 if b == a else (size - a) / (b - a)

        def keep(i: int) -> np.ndarray:
            mask = np.ones(n, dtype=bool)
            mask[self.hyps[i].removed] = False
            return mask

        return keep(lo), keep(hi), min(max(w, 0.0), 1.0), size

    def top(self, n: int = 3) -> list[tuple[str, float]]:
        """The n most probable families with their probabilities."""
        post = self.posterior()
        fam_p = np.bincount(self._family_of, weights=post, minlength=len(self.families))
        best = np.argsort(fam_p)[::-1][:n]
        return [(family_label(self.families[i]), float(fam_p[i])) for i in best]


def family_hypotheses(damage: ResolvedDamage) -> list[Hypothesis]:
    """ "No damage" and the sizes at the ends of a told damage's groups along its growth
    ordering (every size for a damage without groups): the bank of F3's onset detector."""
    ends = damage.groups[1:] if damage.groups is not None else [damage.size]
    hyps = [Hypothesis("none", None, None, None, 0, np.zeros(0, dtype=int))]
    for n in sorted({int(k) for k in ends if k > 0}):
        hyps.append(Hypothesis(damage.kind, None, None, None, n, np.sort(damage.removed_at(n))))
    return hyps


class OnsetDetector:
    """F3's second onset detector (``bank_detect``, docs/sixdof-estimation.md, "Detecting
    the onset"): the CUSUM of the told family's sizes against "no damage" on a
    :class:`HypothesisBank`, with F3's own corrections as they were ``lookback_s`` before;
    its threshold, warm-up, reference value and arming are the filter's settings
    (``bank_threshold``, ``bank_warmup_s``, ``bank_drift_per_s``, ``bank_armed_fraction``).
    When the largest CUSUM passes the threshold (nats) the filter's damage-size variance is
    reset (as F3's NIS ratio test does) and the CUSUM starts again. It is armed only while
    the filter's size is below ``armed_below`` panels — half a panel, or that share of the
    family's smallest size if larger —: once the filter sees a damage, its own innovations
    follow it; a size closer to "no damage" than to any member (after a false detection)
    leaves it armed."""

    def __init__(self, filt: SixDofDamageEKF, damage: ResolvedDamage, lookback_s: float = 0.5):
        self.filter = filt
        s = filt.settings
        hyps = family_hypotheses(damage)
        self.bank = HypothesisBank(filt.aero.aero, hyps, filt.body, s.bank_warmup_s)
        self.threshold, self.drift_per_s = s.bank_threshold, s.bank_drift_per_s
        smallest = min((h.size for h in hyps[1:]), default=0.0)
        self.armed_below = max(0.5, s.bank_armed_fraction * smallest)  # panels
        self._cusum = np.zeros(self.bank.n)
        self._since = np.zeros(self.bank.n)  # each CUSUM's last time at zero, s
        self._history = StateHistory(lookback_s)
        self.detections: list[float] = []

    def start(self, sample: StreamSample) -> None:
        self.bank.start(sample, self.filter)
        self._history.add(sample.t, self.filter.x)

    def step(self, sample: StreamSample) -> float | None:
        """After the filter's step at this sample: the estimated change time (s; the
        detecting CUSUM's last time at zero, after which the damage's evidence began) if a
        change was detected and θ's variance reset, else None."""
        t, f = sample.t, self.filter
        x_c = self._history.lagged(t)
        self._history.add(t, f.x)
        scored = self.bank.score(sample, f, _with_size(x_c, 0.0), f.u.gust)
        if scored is None or f.diverged:
            return None
        if f.theta > self.armed_below:  # the filter already sees a damage: nothing to detect
            self._cusum[:] = 0.0
            self._since[:] = t
            self.bank.restart(slice(None))
            return None
        ell, _ = scored
        self._cusum = self.bank.cusum_step(self._cusum, ell - ell[0] - self.drift_per_s * sample.dt)
        self._since[self._cusum == 0.0] = t
        if self._cusum.max() <= self.threshold:
            return None
        start = float(self._since[int(np.argmax(self._cusum))])
        self._cusum[:] = 0.0
        self._since[:] = t
        self.bank.restart(slice(None))
        if not f.reset_size(t):
            return None
        self.detections.append(t)
        return start


def _with_size(x: np.ndarray, theta: float) -> np.ndarray:
    """A copy of an F3 state with its damage size set (the bank's corrections are taken
    at the undamaged configuration)."""
    out = x.copy()
    out[ITHETA] = theta
    return out


class _BankKey:
    """What a load bank's stacked forms depend on — the lattice (the shared system, by
    identity), the aero method, the profile model and the hypotheses' panel sets — with the
    airframe model that computes them."""

    def __init__(self, aero: AirframeAero, removed: tuple[bytes, ...]):
        self.aero = aero
        # the system itself (hashed by identity): held by the key, it cannot be collected
        # and its identity reused while cached
        self._key = (aero.system, aero.method, repr(aero.profile), removed)

    def __hash__(self) -> int:
        return hash(self._key)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _BankKey) and other._key == self._key


@functools.lru_cache(maxsize=4)
def _stacked_forms(key: _BankKey) -> tuple:
    """(upper-triangle indices, stacked weighted forms (6H, P), Σ cd A (H,), Σ cd A · arm
    (H, 3), each configuration's (Q[0:6], Σ cd A, Σ cd A · arm)) of a bank (LoadBank)."""
    aero = key.aero
    qs, cds, cdm, configs = [], [], [], []
    memo: dict[tuple, tuple] = {}  # a blend's members are hypotheses of the bank too
    for recipe in key._key[3]:
        q, cd_area, cd_moment = _configuration(aero, recipe, memo)
        configs.append((q, cd_area, cd_moment))
        qs.append((q + np.swapaxes(q, 1, 2)) * 0.5)
        cds.append(cd_area)
        cdm.append(cd_moment)
    nz = qs[0].shape[1]
    iu = np.triu_indices(nz)
    double = np.where(iu[0] == iu[1], 1.0, 2.0)
    # zᵀ Q z = Σ_{i<=j} w_ij Q_ij z_i z_j with w = 1 on the diagonal, 2 off it
    w = np.stack([q[:, iu[0], iu[1]] * double for q in qs])  # (H, 6, P)
    return (
        iu,
        np.ascontiguousarray(w.reshape(len(qs) * 6, -1)),
        np.array(cds),
        np.array(cdm),
        configs,
    )


def _recipe(h: Hypothesis) -> tuple:
    """What a hypothesis's configuration is made of, hashable (the bank's cache key)."""
    if h.blend is not None:
        a, b, w = h.blend
        return ("blend", _recipe(a), _recipe(b), w)
    inert = None if h.inert is None else (h.inert[0], h.inert[1].tobytes())
    return (h.removed.tobytes(), inert)


def _configuration(aero: AirframeAero, recipe: tuple,
                   memo: dict[tuple, tuple]) -> tuple[np.ndarray, float, np.ndarray]:  # fmt: skip
    """(Q[0:6], Σ cd A, Σ cd A · arm) of a hypothesis's configuration (its recipe), each
    recipe computed once (``memo``)."""
    if recipe in memo:
        return memo[recipe]
    if recipe[0] == "blend":
        _, a, b, w = recipe
        qa, ca, ma = _configuration(aero, a, memo)
        qb, cb, mb = _configuration(aero, b, memo)
        out = ((1.0 - w) * qa + w * qb, (1.0 - w) * ca + w * cb, (1.0 - w) * ma + w * mb)
    else:
        removed, inert = recipe
        keep = np.ones(aero.system.n, dtype=bool)
        keep[np.frombuffer(removed, dtype=int)] = False
        if inert is None:
            basis, cd_area, cd_moment = aero.configuration(keep)
        else:  # its own basis: the plain configuration's would be computed for nothing
            basis = _inert_basis(aero, keep, inert[0], np.frombuffer(inert[1], dtype=int))
            cd_area, cd_moment = aero.profile_drag(keep)
        out = (np.ascontiguousarray(basis.Q[0:6]), cd_area, cd_moment)
    memo[recipe] = out
    return out


def _inert_basis(aero: AirframeAero, keep: np.ndarray, control: int, inert: np.ndarray):
    """The circulation basis of a configuration whose control ``control`` no longer
    deflects on the kept panels ``inert``: a fresh solve on the kept panels with those
    rows of the control's right-hand side columns zeroed (the control's ∂n/∂δ is what
    the right-hand side carries; controls move no air, docs/identification.md)."""
    s = aero.system
    rhs = s.rhs.copy()
    cols = slice(6 * (control + 1), 6 * (control + 2))
    rhs[inert, cols] = 0.0
    idx = np.flatnonzero(keep)
    g = np.zeros((s.n, s.nz))
    g[idx] = np.linalg.solve(s.aic[np.ix_(idx, idx)], rhs[idx])
    return s.basis_from_G(keep, g, "full")


def family_label(f: tuple) -> str:
    """A family's name for people, e.g. "tip Wing right", "hole Wing left @9.75 m"."""
    kind, surface, side, station = f
    if kind == "none":
        return "none"
    where = f"{surface}" + (f" {side}" if side else "")
    return f"{kind} {where}" + (f" @{station:.2f} m" if station is not None else "")
