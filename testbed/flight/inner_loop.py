"""Inner-loop controller: tracks commanded α, β, φ with elevator, rudder and ailerons.

Written in Python rather than as JSBSim ``<pid>`` channels: it is started bumplessly from
the trim (integrators at zero, trim deflections as the operating point — a JSBSim PID
integrator cannot be preset), tested on its own, and its gains are set in physical units.

Each axis is a PID on the angle error with rate damping, turned into a surface increment by
dividing the desired angular acceleration by the surface's moment effectiveness at the
current dynamic pressure (an approximate inversion, from the lattice's control
derivatives at the trim):

    q̇* = ω_α² (α* − α) + k_i,α ∫(α* − α) − 2 ζ ω_α q,           δe = δe₀ + I_yy q̇* / M_δe
    ṗ* = ω_φ² (φ* − φ) + k_i,φ ∫(φ* − φ) − 2 ζ ω_φ p,           δa = δa₀ + I_xx ṗ* / L_δa
    ṙ* = −ω_β² (β* − β) − k_i,β ∫(β* − β) − 2 ζ ω_β (r − r_t),  δr = δr₀ + I_zz ṙ* / N_δr

with r_t = g sin φ cos θ / V the turn rate of a coordinated turn (not damped away).
Integrators are frozen while their surface sits on its travel limit (anti-windup).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from testbed.common.units import G0
from testbed.flight.inputs import Channel
from testbed.flight.jsbsim_host import HostState


@dataclass(frozen=True)
class LoopGains:
    """Bandwidths (rad/s), damping ratio, integral gains (1/s³) and travel limits (rad)."""

    omega_alpha: float = 2.5
    omega_phi: float = 3.0
    omega_beta: float = 1.5
    zeta: float = 0.8
    ki_alpha: float = 3.0
    ki_phi: float = 6.0
    ki_beta: float = 0.6
    limits: dict[str, float] = field(
        default_factory=lambda: {"elevator": 0.44, "aileron": 0.35, "rudder": 0.44}
    )


@dataclass(frozen=True)
class Modes:
    """The rigid aircraft's short-period, roll and Dutch-roll modes at a trim (the trim
    model's linearisation, :meth:`~testbed.flight.trim_model.TrimModel.modes`): natural
    frequencies (rad/s), damping ratios, the roll mode's |λ| (1/s, one over its time
    constant) and all eight eigenvalues (1/s)."""

    short_period: float
    short_period_damping: float
    roll: float
    dutch_roll: float
    dutch_roll_damping: float
    eigenvalues: tuple[complex, ...] = ()


# the built-in transport's modes at 250 kt (128.6 m/s), 3000 m, level (measured with
# TrimModel.modes; tests/test_sixdof_trim.py re-measures them): the aircraft its gains
# (LoopGains' defaults) were tuned on
REFERENCE_MODES = Modes(short_period=1.7902, short_period_damping=0.4403, roll=1.6204,
                        dutch_roll=1.4258, dutch_roll_damping=0.1504)  # fmt: skip
MAX_BANDWIDTH = 12.0  # rad/s: a scaled bandwidth stays below this (docs/aircraft.md)


# the φ command's steady tracking error, as a fraction of its amplitude, that a roll
# bandwidth must reach (docs/aircraft.md, "The inner loop"): the transport as tuned makes
# 0.0496 on its ±10° command (period 29.1 s at 250 kt) by phi_tracking_error
PHI_TRACKING_FRACTION = 0.05


@dataclass(frozen=True)
class Bandwidths:
    """Bandwidths set by hand (rad/s; None: the rule's), ``[sixdof] bandwidths_radps``
    (docs/file-formats.md); each integral gain follows by the cube of the bandwidth's ratio
    to :class:`LoopGains`' default, as in :func:`scaled_gains`."""

    alpha: float | None = None
    phi: float | None = None
    beta: float | None = None

    def __post_init__(self) -> None:
        for name in ("alpha", "phi", "beta"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and 0.0 < v <= MAX_BANDWIDTH):
                raise ValueError(f"{name} = {v!r} rad/s: expected > 0 and <= {MAX_BANDWIDTH:g}")


def phi_tracking_error(omega_phi: float, roll_mode: float, command: Channel,
                       base: LoopGains | None = None) -> float:  # fmt: skip
    """The roll loop's steady error (rad) on ``command``'s sinusoids, an upper bound
    Σ Aᵢ |S(jωᵢ)| over its components (amplitude Aᵢ, rad; ωᵢ = 2π/periodᵢ, rad/s); steps
    are left out (a step's error is its transient, not a bandwidth's steady figure).

    The model: the law of the module docstring with the aileron's effectiveness inverted
    exactly and the aircraft's own roll damping left in (ṗ = −|λ_roll| p + ṗ*; the roll
    mode's |λ_roll| in 1/s), the gains of ``base`` (default the transport's) scaled to
    ``omega_phi`` (rad/s) as :func:`scaled_gains` scales them (k_i by the cube), so

        S(s) = s² (s + c) / (s³ + c s² + ω_φ² s + k_i),   c = 2 ζ ω_φ + |λ_roll|."""
    b = base or LoopGains()
    ki = b.ki_phi * (omega_phi / b.omega_phi) ** 3
    c = 2.0 * b.zeta * omega_phi + roll_mode
    total = 0.0
    for sine in command.sinusoids:
        s = 2j * math.pi / sine.period
        total += abs(sine.amplitude) * abs(
            s * s * (s + c) / (s**3 + c * s * s + omega_phi**2 * s + ki)
        )
    return total


def phi_bandwidth(
    omega_phi: float, roll_mode: float, command: Channel, base: LoopGains | None = None
) -> float:
    """ω_φ (rad/s) raised, if need be, to the smallest bandwidth whose
    :func:`phi_tracking_error` on ``command`` is within :data:`PHI_TRACKING_FRACTION` of
    its amplitude Σ|Aᵢ| (to 1e-6 rad/s), at most :data:`MAX_BANDWIDTH`; ``omega_phi``
    itself when it already is (or the command has no sinusoid)."""
    budget = PHI_TRACKING_FRACTION * sum(abs(s.amplitude) for s in command.sinusoids)
    if phi_tracking_error(omega_phi, roll_mode, command, base) <= budget:
        return omega_phi
    lo, hi = omega_phi, MAX_BANDWIDTH
    if phi_tracking_error(hi, roll_mode, command, base) > budget:
        return hi  # the cap wins: docs/aircraft.md says what the aircraft then misses
    while hi - lo > 1e-6:  # the error falls as ω_φ rises (a tighter loop, same shape)
        mid = 0.5 * (lo + hi)
        if phi_tracking_error(mid, roll_mode, command, base) > budget:
            lo = mid
        else:
            hi = mid
    return hi


def with_bandwidths(gains: LoopGains, bandwidths: Bandwidths,
                    base: LoopGains | None = None) -> LoopGains:  # fmt: skip
    """``gains`` with the bandwidths ``bandwidths`` sets (the others kept), each of those
    axes' integral gain ``base``'s (default the transport's) × the cube of the bandwidth's
    ratio to ``base``'s."""
    b = base or LoopGains()
    out = {}
    for axis in ("alpha", "phi", "beta"):
        omega = getattr(bandwidths, axis)
        if omega is not None:
            k = omega / getattr(b, f"omega_{axis}")
            out[f"omega_{axis}"] = omega
            out[f"ki_{axis}"] = getattr(b, f"ki_{axis}") * k**3
    return replace(gains, **out)


def unstable_modes(modes: Modes) -> list[str]:
    """The oscillatory modes (short period, Dutch roll) that are unstable at a trim (their
    damping ratio negative), described for a warning: the inner loop's bandwidths scaled
    from an unstable mode's frequency mean nothing (docs/aircraft.md, "The inner loop": the
    fokker100's first deck, ω_β 0.29 rad/s from a diverging Dutch roll, lost control)."""
    out = []
    pairs = (("short period", modes.short_period, modes.short_period_damping),
             ("Dutch roll", modes.dutch_roll, modes.dutch_roll_damping))  # fmt: skip
    for name, omega, zeta in pairs:
        if zeta < 0.0:
            out.append(f"{name} ({omega:.3g} rad/s, damping ratio {zeta:.2f})")
    return out


def scaled_gains(modes: Modes, limits: dict[str, float], base: LoopGains | None = None,
                 reference: Modes = REFERENCE_MODES,
                 phi_command: Channel | None = None) -> LoopGains:  # fmt: skip
    """The inner loop for another aircraft (docs/aircraft.md, "Inner loop"): ``base``'s
    gains (default the transport's) with each axis's bandwidth scaled by the ratio of the
    aircraft's mode to the transport's — α by the short period's natural frequency, φ by
    the roll mode's |λ|, β by the Dutch roll's natural frequency — and its integral gain
    by the cube of that ratio (the same closed-loop polynomial in scaled time), each
    bandwidth capped at :data:`MAX_BANDWIDTH`; ``limits`` the aircraft's travel (rad).
    With ``phi_command`` (the φ input channel flown) ω_φ is then raised where need be so
    that command is tracked within :data:`PHI_TRACKING_FRACTION` (:func:`phi_bandwidth`):
    a slow roll mode scales ω_φ down while the command stays as fast."""
    b = base or LoopGains()
    ratios = []
    for omega, mode, ref in ((b.omega_alpha, modes.short_period, reference.short_period),
                             (b.omega_phi, modes.roll, reference.roll),
                             (b.omega_beta, modes.dutch_roll, reference.dutch_roll)):  # fmt: skip
        k = mode / ref
        if not (math.isfinite(k) and k > 0.0):
            raise ValueError(f"mode {mode!r} against the reference {ref!r}: no scale")
        ratios.append(min(k, MAX_BANDWIDTH / omega))
    ka, kp, kb = ratios
    if phi_command is not None:
        omega = phi_bandwidth(b.omega_phi * kp, modes.roll, phi_command, b)
        if omega != b.omega_phi * kp:  # (kept as is otherwise: the same gains to the bit)
            kp = omega / b.omega_phi
    return LoopGains(omega_alpha=b.omega_alpha * ka, omega_phi=b.omega_phi * kp,
                     omega_beta=b.omega_beta * kb, zeta=b.zeta, ki_alpha=b.ki_alpha * ka**3,
                     ki_phi=b.ki_phi * kp**3, ki_beta=b.ki_beta * kb**3,
                     limits=dict(limits))  # fmt: skip


@dataclass
class Effectiveness:
    """Moment per radian of surface per unit dynamic pressure (N·m/rad/Pa) and the
    principal inertias (kg·m²)."""

    m_de: float
    l_da: float
    n_dr: float
    ixx: float
    iyy: float
    izz: float


class InnerLoop:
    """The controller of the module docstring, bumpless from ``trim`` deflections."""

    def __init__(self, eff: Effectiveness, trim: dict[str, float], gains: LoopGains | None = None):
        self.eff = eff
        self.trim = dict(trim)
        self.g = gains or LoopGains()
        self.integral = [0.0, 0.0, 0.0]  # ∫ of the α, φ, β errors (rad·s)
        self.last = dict(trim)

    def commands(self, s: HostState, alpha_cmd: float, beta_cmd: float, phi_cmd: float,
                 dt: float) -> dict[str, float]:  # fmt: skip
        """Surface commands (rad) for the state and the commanded angles."""
        g, e = self.g, self.eff
        qbar = 0.5 * s.density * s.speed * s.speed
        p, q, r = s.rates
        err = (alpha_cmd - s.alpha, phi_cmd - s.phi, beta_cmd - s.beta)
        integral = self.integral
        r_turn = G0 * math.sin(s.phi) * math.cos(s.theta) / s.speed
        qdd = g.omega_alpha**2 * err[0] + g.ki_alpha * integral[0] - 2 * g.zeta * g.omega_alpha * q
        pdd = g.omega_phi**2 * err[1] + g.ki_phi * integral[1] - 2 * g.zeta * g.omega_phi * p
        rdd = (-(g.omega_beta**2) * err[2] - g.ki_beta * integral[2]
               - 2 * g.zeta * g.omega_beta * (r - r_turn))  # fmt: skip
        raw = (
            ("elevator", self.trim["elevator"] + e.iyy * qdd / (qbar * e.m_de)),
            ("aileron", self.trim["aileron"] + e.ixx * pdd / (qbar * e.l_da)),
            ("rudder", self.trim["rudder"] + e.izz * rdd / (qbar * e.n_dr)),
        )
        out = {}
        for k, (name, value) in enumerate(raw):
            lim = g.limits[name]
            out[name] = min(max(value, -lim), lim)
            if abs(value) < lim:  # anti-windup: integrate only off the stops
                integral[k] += err[k] * dt
        self.last = out
        return out
