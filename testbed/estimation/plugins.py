"""Estimators from outside the package (docs/estimator-interface.md, "Your own estimator"):
finding the class a ``[[filter]] formulation`` names and building its declared settings.

A formulation is either ``python:package.module:Class`` (resolved with
:func:`pkgutil.resolve_name`; the scenario file's folder, and the ``python_path`` folders
the [[filter]] names relative to it, are searched first) or a bare name: a built-in
(:data:`~testbed.estimation.factory.FORMULATIONS`) or an entry point of the group
``testbed.estimators``. Only what a scenario names is imported (a broken plugin cannot
disturb a run that does not use it). A scenario can thus import arbitrary code: scenario
files are trusted input.

The class must subclass :class:`~testbed.estimation.interface.Estimator`, declare the
interface version it was written for (:data:`~testbed.estimation.interface.
INTERFACE_VERSION`) and subscribe to a known stream. Its settings are a dataclass
(``Settings``): every key of the [[filter]] table but the reserved ones
(:data:`RESERVED_KEYS`) must be one of its fields, of the field's type (an int is accepted
for a float); the dataclass's own checks (``__post_init__``) give the ranges.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata
import pkgutil
import sys
import types
import typing
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from testbed.estimation.interface import INTERFACE_VERSION, STREAMS, Estimator

PREFIX = "python:"
ENTRY_POINT_GROUP = "testbed.estimators"
# keys of a plugin's [[filter]] table the scenario reader takes (the rest are its settings)
RESERVED_KEYS = ("formulation", "label", "prior", "python_path")


class PluginError(ValueError):
    """A plugin that cannot be loaded or configured; ``key`` names the [[filter]] key at
    fault (None: the table or the formulation)."""

    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.key = key


@dataclass(frozen=True)
class PluginClass:
    """A resolved plugin: the formulation as written, the class and where it came from."""

    name: str
    cls: type
    provider: str

    @property
    def stream(self) -> str:
        return self.cls.stream


@contextmanager
def _search_path(folders: list[Path]) -> Iterator[None]:
    """``folders`` first on the import path while importing (then removed: what was
    imported stays in sys.modules)."""
    added = [str(f) for f in folders if str(f) not in sys.path]
    sys.path[:0] = added
    importlib.invalidate_caches()
    try:
        yield
    finally:
        for f in added:
            if f in sys.path:
                sys.path.remove(f)


def _entry_points(name: str) -> list[importlib.metadata.EntryPoint]:
    return [
        ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP) if ep.name == name
    ]


def resolve(name: str, folders: list[Path] | None = None,
            builtins: tuple[str, ...] = ()) -> PluginClass:  # fmt: skip
    """The plugin class a formulation names (module docstring); PluginError if it cannot
    be found or imported, or is not an estimator of this interface (``builtins``: the
    built-in names, for the message)."""
    if name.startswith(PREFIX):
        target = name[len(PREFIX) :]
        module, _, cls = target.partition(":")
        if not (module.strip() and cls.strip()):  # (an empty name: "python::X", "python:m:")
            raise PluginError(f"formulation {name!r}: expected python:package.module:Class "
                              "(a colon before the class)", "formulation")  # fmt: skip
        try:
            with _search_path(folders or []):
                obj = pkgutil.resolve_name(target)
        except (Exception, SystemExit) as exc:  # noqa: BLE001 — any import failure is the plugin's
            where = ", ".join(str(f) for f in folders or []) or "the import path"
            raise PluginError(f"formulation {name!r}: cannot import it ({_failure(exc)}; "
                              f"searched {where} first)", "formulation") from None  # fmt: skip
        provider = name
    else:
        eps = _entry_points(name)
        if not eps:
            raise PluginError(f"formulation {name!r}: expected one of {', '.join(builtins)}, "
                              "a python:package.module:Class or the name of an entry point "
                              f"of the group {ENTRY_POINT_GROUP!r}", "formulation")  # fmt: skip
        if len(eps) > 1:
            who = " and ".join(f"{ep.value} ({ep.dist.name if ep.dist else '?'})" for ep in eps)
            raise PluginError(f"formulation {name!r}: offered twice, by {who}", "formulation")
        ep = eps[0]
        try:
            obj = ep.load()
        except (Exception, SystemExit) as exc:  # noqa: BLE001
            raise PluginError(f"formulation {name!r}: entry point {ep.value} cannot be loaded "
                              f"({_failure(exc)})", "formulation") from None  # fmt: skip
        provider = f"entry point {name} = {ep.value}"
    check_class(name, obj)
    return PluginClass(name, obj, provider)


def check_class(name: str, obj: Any) -> None:
    """PluginError unless ``obj`` is an Estimator subclass of this interface version with a
    known stream and a dataclass (or no) ``Settings``."""
    if not (isinstance(obj, type) and issubclass(obj, Estimator)):
        raise PluginError(f"formulation {name!r}: {obj!r} is not a subclass of "
                          "testbed.estimation.interface.Estimator", "formulation")  # fmt: skip
    if obj.interface_version != INTERFACE_VERSION:
        raise PluginError(f"formulation {name!r}: written for estimator interface version "
                          f"{obj.interface_version!r}, this testbed has {INTERFACE_VERSION}",
                          "formulation")  # fmt: skip
    stream = getattr(obj, "stream", None)
    if stream not in STREAMS:
        raise PluginError(f"formulation {name!r}: stream = {stream!r}: expected one of "
                          f"{', '.join(STREAMS)}", "formulation")  # fmt: skip
    for flag in ("needs_location", "sized"):  # (a text "no" would read as true)
        if not isinstance(getattr(obj, flag), bool):
            raise PluginError(f"formulation {name!r}: {flag} = {getattr(obj, flag)!r}: expected "
                              "True or False", "formulation")  # fmt: skip
    settings = obj.Settings
    if settings is not None and not (isinstance(settings, type)
                                     and dataclasses.is_dataclass(settings)):  # fmt: skip
        raise PluginError(f"formulation {name!r}: Settings = {settings!r}: expected a dataclass "
                          "(the class, not an instance) or None", "formulation")  # fmt: skip
    try:  # its fields' types, which the settings are checked against (build_settings)
        if settings is not None:
            typing.get_type_hints(settings)
    except Exception as exc:  # noqa: BLE001 — an annotation naming what its module lacks
        raise PluginError(f"formulation {name!r}: the types of its Settings' fields cannot be "
                          f"read ({_failure(exc)})", "formulation") from None  # fmt: skip


def _accepts(hint: Any, value: Any) -> bool:
    """Whether a TOML value is of a settings field's declared type."""
    if hint is Any:
        return True
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return any(_accepts(h, value) for h in typing.get_args(hint))
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if hint is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if hint is str:
        return isinstance(value, str)
    if hint in (tuple, list):  # bare: TOML's arrays (a tuple field takes one as a tuple)
        return isinstance(value, list)
    if origin is typing.Literal:
        return any(type(value) is type(a) and value == a for a in typing.get_args(hint))
    if origin is dict:
        key, inner = typing.get_args(hint) or (Any, Any)
        return isinstance(value, dict) and all(
            _accepts(key, k) and _accepts(inner, v) for k, v in value.items()
        )
    if origin in (tuple, list):
        args = typing.get_args(hint)
        if not isinstance(value, list):
            return False
        if origin is tuple and args and args[-1] is not Ellipsis:
            return len(args) == len(value) and all(map(_accepts, args, value))
        inner = args[0] if args else Any
        return all(_accepts(inner, v) for v in value)
    if isinstance(hint, type):
        return isinstance(value, hint)
    return True  # a type the reader cannot check: the dataclass's own checks decide


def _convert(hint: Any, value: Any) -> Any:
    """A TOML value as the field's type (a float field gets a float, a tuple a tuple)."""
    if hint is float and isinstance(value, int):
        return float(value)
    if hint is tuple and isinstance(value, list):
        return tuple(value)
    origin = typing.get_origin(hint)
    if origin is tuple and isinstance(value, list):
        args = typing.get_args(hint)
        if args and args[-1] is Ellipsis:
            return tuple(_convert(args[0], v) for v in value)
        return tuple(_convert(h, v) for h, v in zip(args, value, strict=False))
    if origin is list and isinstance(value, list) and typing.get_args(hint):
        return [_convert(typing.get_args(hint)[0], v) for v in value]
    if origin is dict and isinstance(value, dict) and typing.get_args(hint):
        inner = typing.get_args(hint)[1]
        return {k: _convert(inner, v) for k, v in value.items()}
    return value


def _failure(exc: BaseException) -> str:
    """A plugin's exception as ``Type: message`` (an empty message, as a bare assert
    gives, left out)."""
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__


def _type_name(hint: Any) -> str:
    if typing.get_origin(hint) is not None:  # with its arguments: dict[str, float], Literal[…]
        return str(hint).replace("typing.", "")
    return getattr(hint, "__name__", None) or str(hint).replace("typing.", "")


def build_settings(plugin: PluginClass, table: dict[str, Any]) -> Any:
    """The plugin's settings from its [[filter]] table (reserved keys left out): None if it
    declares none and the table has no other key; PluginError naming the key otherwise."""
    values = {k: v for k, v in table.items() if k not in RESERVED_KEYS}
    schema = plugin.cls.Settings
    if schema is None:
        if values:
            key = next(iter(values))
            raise PluginError(f"{key}: unknown key ({plugin.name} declares no settings)", key)
        return None
    hints = typing.get_type_hints(schema)
    fields = {f.name: f for f in dataclasses.fields(schema) if f.init}
    for key, value in values.items():
        if key not in fields:
            raise PluginError(f"{key}: unknown key (the settings of {plugin.name}: "
                              f"{', '.join(fields) or 'none'})", key)  # fmt: skip
        hint = hints.get(key, Any)
        if not _accepts(hint, value):
            raise PluginError(f"{key} = {value!r}: expected {_type_name(hint)}", key)
        values[key] = _convert(hint, value)
    missing = [n for n, f in fields.items() if n not in values
               and f.default is dataclasses.MISSING
               and f.default_factory is dataclasses.MISSING]  # fmt: skip
    if missing:
        raise PluginError(f"{', '.join(missing)}: required by {plugin.name}'s settings", None)
    try:
        return schema(**values)
    except (Exception, SystemExit) as exc:  # noqa: BLE001 — its checks may raise anything
        key = next((k for k in values if k in str(exc)), None)
        detail = str(exc) if isinstance(exc, ValueError | TypeError) else _failure(exc)
        raise PluginError(f"settings of {plugin.name}: {detail}", key) from None


def resolved_settings(settings: Any) -> dict[str, Any] | None:
    """Every field of a plugin's settings, defaults included (for summary.json)."""
    if settings is None:
        return None
    return {f.name: getattr(settings, f.name) for f in dataclasses.fields(settings)}
