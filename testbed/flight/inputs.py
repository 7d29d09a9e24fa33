"""Input histories held by the inner loop: α, β, φ (rad) and throttle η, as sums of a base
value, sinusoids and steps — the paper's information-enhancing inputs (Sec. V.B).

Default design (:func:`information_enhancing`), from the phugoid period T_ph = √2 π V/g
(the paper chooses frequencies and run length from it but gives no numbers): α ± 1° with
period T_ph/4, β ± 2° with period T_ph/6, φ ± 10° with period T_ph/2, throttle constant;
different frequencies so the three channels are distinguishable, and a run of one phugoid
period. All of it is configuration: :class:`AddedComponents` puts further sinusoids and steps
on the design's α, β and φ (``[inputs] added``) — the identification campaigns add α and β
components near the short-period and Dutch-roll frequencies, which the phugoid-based design
leaves unexcited (docs/identification.md, "Inputs").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from testbed.flight.pointmass import phugoid_period


@dataclass(frozen=True)
class Sinusoid:
    """amplitude · sin(2π (t − start)/period + phase) for t ≥ start (0 before)."""

    amplitude: float
    period: float
    phase: float = 0.0
    start: float = 0.0

    def __call__(self, t: float) -> float:
        if t < self.start:
            return 0.0
        return self.amplitude * math.sin(
            2.0 * math.pi * (t - self.start) / self.period + self.phase
        )


@dataclass(frozen=True)
class Step:
    """A step of ``size`` at ``time``."""

    time: float
    size: float

    def __call__(self, t: float) -> float:
        return self.size if t >= self.time else 0.0


@dataclass(frozen=True)
class Channel:
    """base + Σ sinusoids + Σ steps."""

    base: float
    sinusoids: tuple[Sinusoid, ...] = ()
    steps: tuple[Step, ...] = ()

    @property
    def reach(self) -> float:
        """The channel's largest excursion from zero, |base| + Σ|amplitude| + Σ|step size|
        (its unit: rad, or the throttle's fraction)."""
        return (abs(self.base) + sum(abs(s.amplitude) for s in self.sinusoids)
                + sum(abs(s.size) for s in self.steps))  # fmt: skip

    def plus(self, other: Channel) -> Channel:
        """This channel with ``other``'s base, sinusoids and steps added."""
        return Channel(self.base + other.base, self.sinusoids + other.sinusoids,
                       self.steps + other.steps)  # fmt: skip

    def __call__(self, t: float) -> float:
        value = self.base
        for s in self.sinusoids:
            value += s(t)
        for s in self.steps:
            value += s(t)
        return value


@dataclass(frozen=True)
class InputSchedule:
    """u(t) = [α, β, φ, η] (rad, rad, rad, –). eta None: the scenario's initial throttle
    (filled in by the scenario once the trim is known)."""

    alpha: Channel
    beta: Channel = field(default_factory=lambda: Channel(0.0))
    phi: Channel = field(default_factory=lambda: Channel(0.0))
    eta: Channel | None = None

    def __call__(self, t: float) -> np.ndarray:
        if self.eta is None:
            raise ValueError("throttle channel not set (InputSchedule.eta is None)")
        return np.array([self.alpha(t), self.beta(t), self.phi(t), self.eta(t)])


@dataclass(frozen=True)
class AddedComponents:
    """Sinusoids and steps added to the generated design's α, β and φ channels (rad; each
    channel's base 0)."""

    alpha: Channel = field(default_factory=lambda: Channel(0.0))
    beta: Channel = field(default_factory=lambda: Channel(0.0))
    phi: Channel = field(default_factory=lambda: Channel(0.0))


# the design's amplitudes (deg): α, β and φ sinusoids of periods T_ph/4, T_ph/6, T_ph/2
DESIGN_AMPLITUDES_DEG = {"alpha": 1.0, "beta": 2.0, "phi": 10.0}
DESIGN_PERIODS = {"alpha": 4.0, "beta": 6.0, "phi": 2.0}  # T_ph divided by these


def information_enhancing(alpha0: float, eta0: float, speed: float,
                          added: AddedComponents | None = None) -> InputSchedule:  # fmt: skip
    """The default probing inputs (module docstring) around α0 (rad) and η0, with the
    ``added`` components on top (None: none)."""
    tp = phugoid_period(speed)
    amp, div = DESIGN_AMPLITUDES_DEG, DESIGN_PERIODS
    schedule = InputSchedule(
        alpha=Channel(alpha0, (Sinusoid(math.radians(amp["alpha"]), tp / div["alpha"]),)),
        beta=Channel(0.0, (Sinusoid(math.radians(amp["beta"]), tp / div["beta"]),)),
        phi=Channel(0.0, (Sinusoid(math.radians(amp["phi"]), tp / div["phi"]),)),
        eta=Channel(eta0),
    )
    if added is None:
        return schedule
    return InputSchedule(schedule.alpha.plus(added.alpha), schedule.beta.plus(added.beta),
                         schedule.phi.plus(added.phi), schedule.eta)  # fmt: skip
