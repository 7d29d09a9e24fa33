"""The six-DOF sensor suite (docs/sixdof-estimation.md, "Six-DOF sensors"): what an instrumented
transport measures, sampled from the six-DOF truth at ``rate_hz`` (default 50 Hz).

Channels (SI, body axes x forward, y right, z down; :data:`CHANNELS`):

* IMU at the CG: specific force ``ax, ay, az`` (m/s², the non-gravitational force over the
  mass — what an accelerometer reads) and body rates ``p, q, r`` (rad/s);
* air data: true airspeed ``V`` (m/s), ``alpha``, ``beta`` (rad, airmass-relative);
* attitude ``phi, theta, psi`` (rad; ``psi`` is the truth's continuous heading — it does
  not jump by 2π at north, so its lag and scale-factor error act on the turn, not on the
  jump — a compass reading is it modulo 2π);
* GPS ``north, east`` (m from the start) and ``h_gps`` (m), barometric ``h_baro`` (m);
* surface positions ``elevator, aileron, rudder`` (rad) and the engines' ``thrust`` (N,
  from the engine model, as an FADEC estimates it).

Default noise (1σ, white Gaussian): the NASA GTM T2 flight-test figures the issue quotes
(α 0.031°, β 0.033°, p 0.54, q 0.34, r 0.45 °/s — within the quoted 0.34–0.54 °/s —,
n_z 0.0068 g, barometric altitude 2.36 ft), the same 0.0068 g for n_x and n_y, and for the
rest typical transport instruments: airspeed 0.3 m/s, attitude 0.1° (AHRS), GPS 2.5 m
horizontal and 4 m vertical, surface position 0.1° (RVDT), thrust 1 % of 100 kN.
Each channel may also have a constant bias, a scale-factor error (reading = (1 + k)·true),
a first-order lag (time constant, s; exact discretisation at the sample rate) and a
quantisation step — all zero by default. The order of the error model: lag, scale,
bias, noise, quantisation (docs/sixdof-estimation.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from testbed.common.errors import InputError
from testbed.common.units import FT, G0

CHANNELS = (
    "ax", "ay", "az", "p", "q", "r", "V", "alpha", "beta", "phi", "theta", "psi",
    "north", "east", "h_gps", "h_baro", "elevator", "aileron", "rudder", "thrust",
)  # fmt: skip
# SI unit of each channel (log column suffix) and the unit files use: (name, factor to SI)
CHANNEL_UNITS = {
    "ax": "mps2", "ay": "mps2", "az": "mps2", "p": "radps", "q": "radps", "r": "radps",
    "V": "mps", "alpha": "rad", "beta": "rad", "phi": "rad", "theta": "rad", "psi": "rad",
    "north": "m", "east": "m", "h_gps": "m", "h_baro": "m", "elevator": "rad",
    "aileron": "rad", "rudder": "rad", "thrust": "N",
}  # fmt: skip
_DEG, _DEGPS = math.radians(1.0), math.radians(1.0)
FILE_UNITS: dict[str, tuple[str, float]] = {
    "mps2": ("mps2", 1.0), "radps": ("degps", _DEGPS), "rad": ("deg", _DEG),
    "mps": ("mps", 1.0), "m": ("m", 1.0), "N": ("N", 1.0),
}  # fmt: skip
IMU = ("ax", "ay", "az", "p", "q", "r")
INDEX = {name: k for k, name in enumerate(CHANNELS)}

DEFAULT_SIGMA = {
    "ax": 0.0068 * G0, "ay": 0.0068 * G0, "az": 0.0068 * G0,
    "p": math.radians(0.54), "q": math.radians(0.34), "r": math.radians(0.45),
    "V": 0.3, "alpha": math.radians(0.031), "beta": math.radians(0.033),
    "phi": math.radians(0.1), "theta": math.radians(0.1), "psi": math.radians(0.1),
    "north": 2.5, "east": 2.5, "h_gps": 4.0, "h_baro": 2.36 * FT,
    "elevator": math.radians(0.1), "aileron": math.radians(0.1), "rudder": math.radians(0.1),
    "thrust": 1000.0,
}  # fmt: skip
MAX_LAG_S = 5.0
MAX_SCALE = 0.5


@dataclass(frozen=True)
class ChannelErrors:
    """One channel's error model (SI): noise σ, constant bias, scale-factor error k, lag
    time constant (s) and quantisation step (0: none)."""

    sigma: float
    bias: float = 0.0
    scale: float = 0.0
    lag_s: float = 0.0
    quantum: float = 0.0

    def check(self, channel: str) -> None:
        """InputError naming the channel for an error model outside its range."""
        for what, v in (("sigma", self.sigma), ("bias", self.bias), ("quantum", self.quantum),
                        ("scale", self.scale), ("lag_s", self.lag_s)):  # fmt: skip
            if not math.isfinite(v):
                raise InputError(f"sensor {channel!r}: {what} = {v}: expected a finite number")
        if self.sigma < 0 or self.quantum < 0:
            raise InputError(f"sensor {channel!r}: sigma and quantum must be >= 0")
        if not 0.0 <= self.lag_s <= MAX_LAG_S:
            raise InputError(f"sensor {channel!r}: lag_s = {self.lag_s:g}: expected "
                             f"0..{MAX_LAG_S:g} s")  # fmt: skip
        if not -MAX_SCALE <= self.scale <= MAX_SCALE:
            raise InputError(f"sensor {channel!r}: scale = {self.scale:g}: expected "
                             f"±{MAX_SCALE:g} at most (a fraction of the reading)")  # fmt: skip


def _default_channels() -> dict[str, ChannelErrors]:
    return {name: ChannelErrors(DEFAULT_SIGMA[name]) for name in CHANNELS}


@dataclass(frozen=True)
class SixDofSensorConfig:
    """Sample rate (Hz) and each channel's :class:`ChannelErrors` (module docstring)."""

    rate_hz: float = 50.0
    channels: dict[str, ChannelErrors] = field(default_factory=_default_channels)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and 0.0 < self.rate_hz <= 1000.0):
            raise InputError(f"six-DOF sensor rate {self.rate_hz:g} Hz: expected 0..1000 Hz")
        unknown = set(self.channels) - set(CHANNELS)
        if unknown:
            raise InputError(f"unknown sensor channel {sorted(unknown)[0]!r}: expected one of "
                             f"{', '.join(CHANNELS)}")  # fmt: skip
        full = _default_channels()
        full.update(self.channels)
        for name, ch in full.items():
            ch.check(name)
        object.__setattr__(self, "channels", full)

    def sigma(self, names: tuple[str, ...] = CHANNELS) -> np.ndarray:
        return np.array([self.channels[n].sigma for n in names])

    @property
    def columns(self) -> list[str]:
        return ["t"] + [f"{n}_{CHANNEL_UNITS[n]}" for n in CHANNELS]


class SixDofSensors:
    """Draws six-DOF measurements from the truth's clean outputs (order of
    :data:`CHANNELS`), seeded (numpy PCG64) so runs repeat exactly."""

    def __init__(self, config: SixDofSensorConfig, seed: int):
        self.config = config
        # its own stream: adding the six-DOF suite leaves the point-mass measurements as they
        # were for the same seed
        self.rng = np.random.default_rng([seed, 6])
        ch = [config.channels[n] for n in CHANNELS]
        self.sigma = np.array([c.sigma for c in ch])
        self.bias = np.array([c.bias for c in ch])
        self.gain = 1.0 + np.array([c.scale for c in ch])
        dt = 1.0 / config.rate_hz
        lag = np.array([c.lag_s for c in ch])
        self.blend = np.where(lag > 0.0, -np.expm1(-dt / np.where(lag > 0, lag, 1.0)), 1.0)
        self.quantum = np.array([c.quantum for c in ch])
        self._quantised = bool((self.quantum > 0).any())
        self._lagged: np.ndarray | None = None

    def measure(self, clean: np.ndarray) -> np.ndarray:
        """One sample from the true outputs (SI, :data:`CHANNELS` order)."""
        if self._lagged is None:
            self._lagged = np.array(clean, dtype=float)  # the lag starts settled
        else:
            self._lagged += self.blend * (clean - self._lagged)
        z = self.gain * self._lagged + self.bias + self.sigma * self.rng.standard_normal(clean.size)
        if self._quantised:
            q = self.quantum
            z = np.where(q > 0, np.round(z / np.where(q > 0, q, 1.0)) * q, z)
        return z
