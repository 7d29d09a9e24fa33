"""The deck's controls bound to a JSBSim model's flight controls (docs/aircraft.md,
"Controls").

Each control of the lattice (the deck's ``CONTROL`` names) is bound to the model's
surface-position property (:class:`ControlBinding`): the lattice's deflection is

    δ (rad) = gain · value · (π/180 if unit = "deg" else 1),

``value`` the property as JSBSim has it; or the control is held at a fixed deflection
(``held``, a deck control the model has no surface for, e.g. a slat). The inner loop
commands the model's own FCS input of each driven surface (``command``; by default
``fcs/NAME-cmd-norm`` for a position ``fcs/[left-|right-]NAME-pos-…``), so the model's
actuators, summers and travel limits act, and the host reads the positions back.

A ``-cmd-norm`` command is calibrated once per host (:func:`calibrate`): the position at
commands −1, −½, 0, ½, 1 with the FCS settled at a still state — a JSBSim
``aerosurface_scale`` maps −1..0 and 0..1 linearly onto its range's two sides, so the map
is linear on each half (piecewise-linear; a command that does not move its position is an
error naming both properties). A map that is not is measured again at
:data:`CLIP_COMMANDS`: a command the model clips inside its range before the surface's
scale (JSBSim's fokker100 clips its rudder command at ±0.35) is linear up to its clip and
flat beyond, and the clip is then the command's end (:func:`clipped_map`: the slopes from
±⅛, the clips where they reach the positions at ±1); any other shape is an error. Any other
command (the built-in transport's ``fcs/*-cmd-rad``) is the position demand itself, in the
position's units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from testbed.common.errors import InputError

UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
CALIBRATION_COMMANDS = (-1.0, -0.5, 0.0, 0.5, 1.0)
# a map that is not piecewise linear measured again here (a clip inside the range)
CLIP_COMMANDS = (-1.0, -0.5, -0.25, -0.125, 0.0, 0.125, 0.25, 0.5, 1.0)
LINEARITY_TOLERANCE = 0.02  # of the travel: a -cmd-norm map further from piecewise-linear
ROLES = ("elevator", "aileron", "rudder")  # the inner loop's pitch, roll, yaw controls


@dataclass(frozen=True)
class ControlBinding:
    """One deck control's binding (module docstring): the position property, gain and unit
    and the FCS command that moves it — or a fixed deflection ``held`` (rad)."""

    control: str
    position: str | None = None
    gain: float = 1.0
    unit: str = "rad"
    command: str | None = None
    held: float | None = None

    def __post_init__(self) -> None:
        if (self.position is None) == (self.held is None):
            raise InputError(f"control {self.control!r}: give the model's surface-position "
                             "property or a held deflection, one of them")  # fmt: skip
        if self.unit not in UNITS:
            raise InputError(f"control {self.control!r}: unit {self.unit!r}: expected "
                             f"{' or '.join(repr(u) for u in UNITS)}")  # fmt: skip
        if not (math.isfinite(self.gain) and self.gain != 0.0):
            raise InputError(f"control {self.control!r}: gain {self.gain!r}: expected a "
                             "non-zero number")  # fmt: skip
        # JSBSim names a position by its unit: a -deg property read as radians is 57 times
        # the deflection (and a -rad one as degrees 1/57)
        named = (self.position or "").rpartition("-")[2]
        if named in UNITS and named != self.unit:
            raise InputError(f"control {self.control!r}: property {self.position!r} is in "
                             f"{named} but the binding reads it in {self.unit}: give unit = "
                             f"\"{named}\"")  # fmt: skip

    @property
    def scale(self) -> float:
        """Lattice radians per unit of the position property."""
        return self.gain * UNITS[self.unit]

    @property
    def read_back(self) -> bool:
        """Bound to a position with nothing to move it: not one of the inner loop's
        :data:`ROLES` and no ``command`` (the scenario holds it where the model has it)."""
        return self.position is not None and self.control not in ROLES and self.command is None

    @property
    def command_property(self) -> str | None:
        """The FCS input the inner loop writes (module docstring); None for a held one."""
        if self.position is None:
            return None
        if self.command is not None:
            return self.command
        try:
            return default_command(self.position)
        except InputError as exc:  # named by its control (the scenario finds its line by it)
            raise InputError(f"control {self.control!r}: {exc.reason}") from None


def default_command(position: str) -> str:
    """``fcs/NAME-cmd-norm`` for a position ``fcs/[left-|right-]NAME-pos-…`` (JSBSim's
    naming: ``fcs/left-aileron-pos-rad`` is driven by ``fcs/aileron-cmd-norm``)."""
    name = position
    if name.startswith("fcs/"):
        name = name[len("fcs/") :]
    head, sep, _ = name.rpartition("-pos")
    if not sep:
        raise InputError(f"position {position!r}: not fcs/NAME-pos-…; give the FCS input "
                         "that moves it (command = …)")  # fmt: skip
    for side in ("left-", "right-"):
        if head.startswith(side):
            head = head[len(side) :]
    return f"fcs/{head}-cmd-norm"


# the built-in aircraft's and the exported aircraft's FCS (aircraft/transport/transport.xml):
# fcs/NAME-cmd-rad through an actuator into fcs/NAME-pos-rad, the lattice's own names
BUILTIN_CONTROLS = tuple(
    ControlBinding(k, f"fcs/{k}-pos-rad", command=f"fcs/{k}-cmd-rad") for k in ROLES
)


@dataclass(frozen=True)
class CommandMap:
    """A calibrated command → position map of one binding (module docstring), in the
    lattice's radians: δ(c) = δ₀ + c · (up if c > 0 else down) for c in −1..1 (a
    ``-cmd-norm`` command), or the identity (``direct``: the command is the position
    demand, in the property's units)."""

    zero: float = 0.0
    down: float = 1.0  # δ(0) − δ(−1), rad (per unit command below a clip)
    up: float = 1.0  # δ(1) − δ(0), rad (per unit command below a clip)
    direct: bool = True
    # the command's ends: the model clips the command at −low and high (1: its range's)
    low: float = 1.0
    high: float = 1.0

    @property
    def travel(self) -> tuple[float, float]:
        """(min, max) lattice deflection (rad) the command reaches (±inf: direct)."""
        if self.direct:
            return (-math.inf, math.inf)
        a, b = self.zero - self.down * self.low, self.zero + self.up * self.high
        return (min(a, b), max(a, b))

    def command(self, deflection: float) -> float:
        """The command that gives ``deflection`` (rad): −low..high, clipped (norm), or
        the deflection itself (direct; the caller divides by the binding's scale)."""
        if self.direct:
            return deflection
        d = deflection - self.zero
        slope = self.up if d * self.up > 0.0 else self.down
        return min(self.high, max(-self.low, d / slope))


def check_map(binding: ControlBinding, positions: list[float]) -> CommandMap:
    """The :class:`CommandMap` of a ``-cmd-norm`` binding from the positions (property
    units) measured at :data:`CALIBRATION_COMMANDS`; InputError if the command does not
    move the position or the map is not piecewise linear."""
    d = [binding.scale * p for p in positions]
    zero, down, up = d[2], d[2] - d[0], d[4] - d[2]
    span = abs(down) + abs(up)
    who = f"control {binding.control!r}: {binding.command_property} → {binding.position}"
    if span < 1e-9 or down * up <= 0.0:
        raise InputError(f"{who}: the command does not move the position monotonically "
                         f"(at −1, 0, 1: {positions[0]:g}, {positions[2]:g}, "
                         f"{positions[4]:g}); give the FCS input that moves it "
                         "(command = …)")  # fmt: skip
    mid = (zero - 0.5 * down, zero + 0.5 * up)
    off = max(abs(d[1] - mid[0]), abs(d[3] - mid[1]))
    if off > LINEARITY_TOLERANCE * span:
        raise InputError(f"{who}: not linear in the command ({off / span:.1%} of the travel "
                         "off at ±0.5): the inner loop cannot invert it")  # fmt: skip
    return CommandMap(zero, down, up, direct=False)


def clipped_map(binding: ControlBinding, positions: list[float]) -> CommandMap | None:
    """The :class:`CommandMap` of a ``-cmd-norm`` command the model clips inside its range,
    from the positions (property units) at :data:`CLIP_COMMANDS` (module docstring): the
    slope on each side from ±⅛, the clip where it reaches the position at ±1 (0 < clip < 1),
    every position on that line or flat at its end within :data:`LINEARITY_TOLERANCE` of
    the travel; None for any other shape."""
    d = [binding.scale * p for p in positions]
    i0 = CLIP_COMMANDS.index(0.0)
    zero, step = d[i0], CLIP_COMMANDS[i0 + 1]  # the slopes from the smallest commands, ±⅛
    up, down = (d[i0 + 1] - zero) / step, (zero - d[i0 - 1]) / step
    if up == 0.0 or down == 0.0 or up * down < 0.0:
        return None
    high, low = (d[-1] - zero) / up, (zero - d[0]) / down
    if not (step < high <= 1.0 and step < low <= 1.0) or (high == 1.0 and low == 1.0):
        return None
    m = CommandMap(zero, down, up, direct=False, low=low, high=high)
    span = abs(down) * low + abs(up) * high
    for c, v in zip(CLIP_COMMANDS, d, strict=True):
        want = zero + (up * min(c, high) if c > 0.0 else down * max(c, -low))
        if abs(v - want) > LINEARITY_TOLERANCE * span:
            return None
    return m


def surface_travel(travel: dict[str, tuple[float, float]]) -> dict[str, float]:
    """A symmetric travel limit (rad) per control of its travel (min, max; rad): the
    smaller side (the inner loop and the trim take one magnitude per surface); InputError
    if a control's travel does not straddle zero."""
    out = {}
    for name, (lo, hi) in travel.items():
        if not lo < 0.0 < hi:
            raise InputError(f"control {name!r}: travel {math.degrees(lo):.3g}.."
                             f"{math.degrees(hi):.3g} deg does not straddle zero")  # fmt: skip
        out[name] = min(-lo, hi)
    return out


BINDING_KEYS = {"property", "gain", "unit", "command", "held_deg"}
# a held control's largest deflection (deg), as testbed aero's --control: beyond it the
# lattice's hinge rotation means nothing (before, 100 deg flew into a trim that diverged)
MAX_HELD_DEG = 90.0


def bind_controls(
    table: dict[str, object], deck_controls: tuple[str, ...] | list[str], deck: str
) -> tuple[ControlBinding, ...]:
    """The bindings of ``[sixdof.controls]`` (docs/aircraft.md, "Controls"): deck control
    name → the model's position property (a string), or a table with ``property``,
    ``gain``, ``unit``, ``command`` — or ``held_deg`` alone (held at that deflection). Every
    deck control must be bound and every key must be a deck control; the inner loop's
    :data:`ROLES` must be deck controls the model drives; a normalised position
    (``…-norm``) needs its ``gain``. In the deck's control order; InputError naming the
    control (and ``deck``, the geometry's name) otherwise."""
    unknown = [k for k in table if k not in deck_controls]
    if unknown:
        raise InputError(f"control {unknown[0]!r}: the deck {deck} has no such control (its "
                         f"controls: {', '.join(deck_controls) or 'none'})")  # fmt: skip
    out = []
    for name in deck_controls:
        if name not in table:
            raise InputError(f"control {name!r} of the deck {deck} has no mapping in "
                             "[sixdof.controls] (the model's surface-position property, or "
                             "{ held_deg = … })")  # fmt: skip
        value = table[name]
        if isinstance(value, str):
            _check_normalised(name, value, {})
            out.append(ControlBinding(name, value))
            continue
        if not isinstance(value, dict):
            raise InputError(f"control {name!r} = {value!r}: expected the model's property "
                             "name or a table { property = …, gain = …, unit = … }")  # fmt: skip
        bad = [k for k in value if k not in BINDING_KEYS]
        if bad:
            raise InputError(f"control {name!r}: unknown key {bad[0]!r} (expected "
                             f"{', '.join(sorted(BINDING_KEYS))})")  # fmt: skip
        if "held_deg" in value:
            if len(value) != 1 or not _number(value["held_deg"]):
                raise InputError(f"control {name!r}: held_deg takes a number and no other "
                                 "key")  # fmt: skip
            if not -MAX_HELD_DEG <= value["held_deg"] <= MAX_HELD_DEG:
                raise InputError(f"control {name!r}: held_deg = {value['held_deg']:g}: expected "
                                 f"a deflection of -{MAX_HELD_DEG:g}..{MAX_HELD_DEG:g} "
                                 "deg")  # fmt: skip
            out.append(ControlBinding(name, held=math.radians(float(value["held_deg"]))))
            continue
        prop, cmd = value.get("property"), value.get("command")
        if not isinstance(prop, str) or not (cmd is None or isinstance(cmd, str)):
            raise InputError(f"control {name!r}: property (and command) must be property "
                             "names")  # fmt: skip
        gain = value.get("gain", 1.0)
        if not _number(gain):
            raise InputError(f"control {name!r}: gain {gain!r}: expected a number")
        unit = value.get("unit", "rad")
        _check_normalised(name, prop, value)
        out.append(ControlBinding(name, prop, float(gain), str(unit), cmd))
    held = [b.control for b in out if b.control in ROLES and b.held is not None]
    missing = [k for k in ROLES if k not in deck_controls]
    if missing or held:
        raise InputError(f"the inner loop flies the deck's controls {', '.join(ROLES)}: the "
                         f"deck {deck} " + (f"has no {missing}" if missing else
                         f"holds {held}") + " (docs/aircraft.md)")  # fmt: skip
    return tuple(out)


def _check_normalised(name: str, prop: str, table: dict[str, object]) -> None:
    """InputError for a normalised position (JSBSim's ``…-norm``: a fraction of the
    travel, no unit) bound without the ``gain`` that says what its 1 is: read as radians
    it would put 57.3° at 1, and no run shows it — the inner loop inverts whatever the
    lattice reads, so only the travel limits and the envelope would be wrong
    (docs/aircraft.md, step 4)."""
    stem, _, unit = prop.rpartition("-")
    if unit != "norm" or "gain" in table:
        return
    raise InputError(f"control {name!r}: property {prop!r} is a normalised position (JSBSim's "
                     "-norm: a fraction of the travel, no unit; read as radians its 1 would be "
                     f"a 57.3 deg deflection): bind the model's angle ({stem}-rad or "
                     f"{stem}-deg) or give gain, the deflection at 1 (in unit)")  # fmt: skip


def _number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
