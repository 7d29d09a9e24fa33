"""Run logs: CSV files written row by row as the run goes (flushed, so an interrupted run
keeps everything up to the interruption) and the JSON summary.

Column names carry their SI unit (``V_mps``, ``gamma_rad``, ``L_N``); every file has a
``t`` column in seconds. Values are written with 12 significant digits.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any


class CsvLog:
    """One CSV file with a fixed header, flushed every ``flush_every`` rows (and on close,
    which an interrupted run still reaches), so a killed process loses at most that many."""

    def __init__(self, path: Path, columns: Sequence[str], flush_every: int = 20):
        self.path = Path(path)
        self.columns = list(columns)
        self.flush_every = flush_every
        self._pending = 0
        # one C-level format per row: 12 significant digits, ints and bools as integers
        self._line = ",".join(["%.12g"] * len(self.columns)) + "\n"
        self._f = self.path.open("w", encoding="utf-8", newline="")
        self._f.write(",".join(self.columns) + "\n")
        self._f.flush()

    def write(self, row: Sequence[float]) -> None:
        if len(row) != len(self.columns):
            raise ValueError(f"{self.path.name}: row of {len(row)} values for "
                             f"{len(self.columns)} columns")  # fmt: skip
        self._f.write(self._line % tuple(row))
        self._pending += 1
        if self._pending >= self.flush_every:
            self._f.flush()
            self._pending = 0

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()

    def __enter__(self) -> CsvLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_json(path: Path, obj: Any) -> None:
    """Write ``obj`` as indented JSON (NaN written as null)."""
    Path(path).write_text(json.dumps(_clean(obj), indent=2) + "\n", encoding="utf-8")


def _clean(o: Any) -> Any:
    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_clean(v) for v in o]
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if hasattr(o, "item") and not isinstance(o, str):
        return _clean(o.item())
    return o
