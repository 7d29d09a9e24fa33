"""Reading TOML input files with line numbers for error messages.

``tomllib`` parses TOML but forgets where each value came from; configuration errors must
name the file and line (which key, what was expected). :class:`TomlSource` parses the file
and keeps a map from each key's table path to its line, found by a light scan of the text.
The scan understands ``[table]`` and ``[[array.of.tables]]`` headers and ``key = value`` lines
(inline tables are located by their first line, a dotted key ``a.b = …`` at its full path
alone); that is all our input files use.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from testbed.common.errors import InputError
from testbed.common.textfile import read_text

_HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\-\"' ]+?)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"^\s*([A-Za-z0-9_\-]+|\"[^\"]*\")\s*=")
# a dotted key, a.b = … (TOML's nested tables): located at its full path
_PART = r"(?:[A-Za-z0-9_\-]+|\"[^\"]*\")"
_DOTTED = re.compile(rf"^\s*({_PART}(?:\s*\.\s*{_PART})+)\s*=")

Path_ = tuple[str | int, ...]
# TOML's words for the Python types tomllib gives
_KIND_NAMES = {dict: "a table", list: "an array"}


@dataclass
class TomlSource:
    """A parsed TOML file: ``data`` (as tomllib gives it) plus key → line lookup."""

    path: Path
    data: dict[str, Any]
    lines: dict[Path_, int]
    error: Callable[..., Exception] = InputError

    @classmethod
    def read(cls, path: str | Path, error: Callable[..., Exception] = InputError) -> TomlSource:
        path = Path(path)
        text = read_text(path, error)
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            m = re.search(r"line (\d+)", str(exc))
            raise error(f"TOML syntax error: {exc}", path, int(m.group(1)) if m else None) from None
        return cls(path, data, _scan_lines(text), error)

    def line_of(self, *path: str | int) -> int | None:
        """Line of a key (or table header) at ``path``; falls back to the enclosing table."""
        return line_at(self.lines, path)

    def fail(self, message: str, *path: str | int) -> Exception:
        """An error for the key at ``path`` (to be raised by the caller)."""
        return self.error(message, self.path, self.line_of(*path))

    def check_keys(self, table: dict[str, Any], allowed: set[str], *path: str | int) -> None:
        """Raise for the first key of ``table`` that is not in ``allowed``."""
        for key in table:
            if key not in allowed:
                where = ".".join(str(p) for p in path) or "top level"
                raise self.fail(
                    f"unknown key {key!r} in {where}: expected one of {sorted(allowed)}",
                    *path,
                    key,
                )

    def get(
        self,
        table: dict[str, Any],
        key: str,
        kind: type | tuple[type, ...],
        *path: str | int,
        default: Any = ...,
    ) -> Any:
        """``table[key]`` checked against ``kind``; missing → default, or an error if none."""
        if key not in table:
            if default is ...:
                where = ".".join(str(p) for p in path) or "top level"
                raise self.fail(f"missing key {key!r} in {where}", *path)
            return default
        value = table[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        ok = isinstance(value, kinds) and not (isinstance(value, bool) and bool not in kinds)
        if float in kinds and isinstance(value, int) and not isinstance(value, bool):
            ok = True
            value = float(value)
        if not ok:
            names = " or ".join(_KIND_NAMES.get(k, k.__name__) for k in kinds)
            shown = repr(value)
            shown = shown if len(shown) <= 60 else shown[:57] + "..."
            got = _KIND_NAMES.get(type(value), type(value).__name__)
            raise self.fail(f"key {key!r} = {shown}: expected {names}, got {got}", *path, key)
        return value


def line_at(lines: Mapping[Path_, int], path: Path_) -> int | None:
    """The line of ``path`` in a :attr:`TomlSource.lines` map, else of the nearest enclosing
    table that has one — an array of tables by its first element's header (None: none)."""
    p = tuple(path)
    while p:
        if p in lines:
            return lines[p]
        if (*p, 0) in lines:  # [[name]] where a table (or a value) is expected
            return lines[(*p, 0)]
        p = p[:-1]
    return None


def _scan_lines(text: str) -> dict[Path_, int]:
    """Map table paths and keys to 1-based line numbers (first occurrence)."""
    lines: dict[Path_, int] = {}
    counters: dict[tuple[str | int, ...], int] = {}
    current: Path_ = ()
    for lineno, raw in enumerate(text.splitlines(), start=1):
        stripped = raw.strip()
        if not stripped or stripped.startswith("#"):
            continue
        m = _HEADER.match(raw)
        if m and stripped.startswith("["):
            is_array = m.group(1) == "[["
            names = [n.strip().strip("\"'") for n in m.group(2).split(".")]
            # Resolve each component against the current array-of-tables indices.
            resolved: list[str | int] = []
            for i, name in enumerate(names):
                resolved.append(name)
                key = tuple(resolved)
                last = i == len(names) - 1
                if last and is_array:
                    idx = counters.get(key, -1) + 1
                    counters[key] = idx
                    # a new element resets the counters of its children
                    for k in [k for k in counters if len(k) > len(key) and k[: len(key)] == key]:
                        del counters[k]
                    resolved.append(idx)
                elif key in counters:
                    resolved.append(counters[key])
            current = tuple(resolved)
            lines.setdefault(current, lineno)
            continue
        k = _KEY.match(raw)
        if k:
            lines.setdefault(current + (k.group(1).strip('"'),), lineno)
        elif dotted := _DOTTED.match(raw):
            parts = re.findall(_PART, dotted.group(1))
            lines.setdefault(current + tuple(q.strip('"') for q in parts), lineno)
    return lines


def set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    """Set ``data[a][b]... = value`` for a dotted key ``"a.b.c"``; a whole-number component
    indexes an array of tables (``"filter.0.q_param"``); missing tables are created. KeyError
    (with the reason) for a path through a value that is not a table or an index out of
    range."""
    parts = key.split(".")
    node: Any = data
    for i, part in enumerate(parts[:-1]):
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise KeyError(f"{where}: expected an index below {len(node)} into the array")
            node = node[int(part)]
        elif isinstance(node, dict):
            node = node.setdefault(part, {})
        else:
            raise KeyError(f"{where}: not a table")
        if not isinstance(node, dict | list):
            raise KeyError(f"{where}: holds a value, not a table")
    last = parts[-1]
    if isinstance(node, list):
        raise KeyError(f"{key}: ends at an array of tables; name a key of one element")
    node[last] = value
