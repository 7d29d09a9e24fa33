"""Panel-id lists as people write them: ``153,157-159,162-164,168`` (1-based ids,
docs/conventions.md)."""

from __future__ import annotations

import re

import numpy as np

from testbed.common.errors import InputError

_TOKEN = re.compile(r"^\s*(\d+)\s*(?:-\s*(\d+)\s*)?$")
# no lattice has this many panels (its solver would need 64 TB, docs/limits.md): the bound of
# a list checked before its lattice is known, so that a range is never expanded beyond it
MAX_PANEL_ID = 10**6


def parse_panel_list(text: str, n_panels: int | None, what: str = "panel list") -> np.ndarray:
    """Sorted unique 1-based ids from a comma-separated list of ids and ranges a-b.

    Raises InputError naming the offending item for malformed items, reversed ranges and
    ids outside 1..n_panels (``n_panels`` None: the syntax and ids >= 1 only, for a list
    checked against its lattice later).
    """
    if not text.strip():
        raise InputError(f"{what}: empty; expected ids like 153,157-159")
    ids: list[int] = []
    for item in text.split(","):
        m = _TOKEN.match(item)
        if m is None:
            raise InputError(
                f"{what}: {item.strip()!r} is not a panel id or range (expected e.g. 12 or 12-18)"
            )
        lo = int(m.group(1))
        hi = int(m.group(2)) if m.group(2) else lo
        if hi < lo:
            raise InputError(f"{what}: range {item.strip()!r} runs backwards")
        for v in (lo, hi):
            if n_panels is not None and not 1 <= v <= n_panels:
                raise InputError(f"{what}: panel id {v} is outside 1..{n_panels}")
            if v < 1:
                raise InputError(f"{what}: panel id {v}: ids start at 1")
            if v > MAX_PANEL_ID:
                raise InputError(f"{what}: panel id {v} is beyond any lattice's (at most "
                                 f"{MAX_PANEL_ID} panels)")  # fmt: skip
        ids.extend(range(lo, hi + 1))
    return np.unique(np.asarray(ids, dtype=int))


def format_panel_list(ids: np.ndarray) -> str:
    """Inverse of :func:`parse_panel_list`: compact ``a-b`` ranges."""
    ids = np.unique(np.asarray(ids, dtype=int))
    out = []
    i = 0
    while i < ids.size:
        j = i
        while j + 1 < ids.size and ids[j + 1] == ids[j] + 1:
            j += 1
        out.append(str(ids[i]) if i == j else f"{ids[i]}-{ids[j]}")
        i = j + 1
    return ",".join(out)
