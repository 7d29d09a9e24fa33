"""Sampled, noisy measurements (paper Eq. 5): z = [V, γ, χ, x, y, h, V̇, γ̇, χ̇] + v.

The rates V̇, γ̇, χ̇ are *measured* quantities: taken from the truth (the point-mass
model's derivatives, or the six-DOF host's accelerations), never from a filter's model.
Noise: zero-mean Gaussian, independent, standard deviations configurable; the default is
the reading of the paper's R in docs/conventions.md: σ = 0.1 m/s, 0.1°, 0.1°, 1 m, 1 m,
1 m, 1 m/s², 1°/s, 1°/s. Seeded generator (numpy PCG64), so runs repeat exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MEASUREMENT_NAMES = ("V", "gamma", "chi", "x", "y", "h", "Vdot", "gammadot", "chidot")
MEASUREMENT_UNITS = ("mps", "rad", "rad", "m", "m", "m", "mps2", "radps", "radps")
DEFAULT_SIGMA = (
    0.1,
    math.radians(0.1),
    math.radians(0.1),
    1.0,
    1.0,
    1.0,
    1.0,
    math.radians(1.0),
    math.radians(1.0),
)


@dataclass(frozen=True)
class SensorConfig:
    """Sample rate (Hz) and noise standard deviations (SI, order of MEASUREMENT_NAMES)."""

    rate_hz: float = 20.0
    sigma: tuple[float, ...] = DEFAULT_SIGMA

    @property
    def R(self) -> np.ndarray:
        return np.diag(np.square(self.sigma))


class Sensors:
    """Draws measurements from the truth state and its measured rates."""

    def __init__(self, config: SensorConfig, seed: int):
        self.config = config
        self.rng = np.random.default_rng(seed)
        self.sigma = np.asarray(config.sigma, dtype=float)

    def measure(self, state: np.ndarray, rates: np.ndarray) -> np.ndarray:
        """z from the true state (6,) and the true V̇, γ̇, χ̇ (3,)."""
        clean = np.concatenate([state, rates])
        return clean + self.sigma * self.rng.standard_normal(clean.size)
