"""Strict JSON out: NaN and ±inf become ``null`` (strict parsers reject ``NaN``), numpy
scalars and arrays become numbers and lists."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any


def to_jsonable(o: Any) -> Any:
    """``o`` with every non-finite float replaced by None and numpy values made plain."""
    if isinstance(o, dict):
        return {str(k): to_jsonable(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [to_jsonable(v) for v in o]
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if hasattr(o, "tolist") and not isinstance(o, str):
        return to_jsonable(o.tolist())
    return o


def dumps(obj: Any, indent: int | None = 2) -> str:
    """Strict JSON text of ``obj`` (non-finite numbers as null)."""
    return json.dumps(to_jsonable(obj), indent=indent, allow_nan=False)


def write_json(path: Path, obj: Any) -> None:
    """Write ``obj`` as indented strict JSON (NaN written as null), atomically: a kill
    leaves the previous file or the new one, never half of it."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(dumps(obj) + "\n", encoding="utf-8")
    os.replace(tmp, path)
