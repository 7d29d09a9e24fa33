"""The geometry loader's front door: a file (chosen by extension) or a built-in name.

``.toml`` files are the project's own format (:mod:`testbed.vlm.toml_geometry`), ``.avl``
files AVL's (:mod:`testbed.vlm.avl`); both give a checked :class:`~testbed.vlm.geometry.
Geometry` (docs/file-formats.md). The readers import the data model, never this module, so
there is no import cycle between the model and its readers.
"""

from __future__ import annotations

from pathlib import Path

from testbed.common.errors import GeometryError, InputError
from testbed.common.resources import BUILTIN_GEOMETRIES, builtin_geometry
from testbed.common.textfile import NOT_REGULAR, is_special
from testbed.vlm.avl import check_missing_airfoils, read_avl
from testbed.vlm.geometry import Geometry, validate_geometry
from testbed.vlm.toml_geometry import read_toml_geometry

READERS = {".toml": read_toml_geometry, ".avl": read_avl}


def load_geometry(path_or_name: str | Path, missing_airfoils: str = "error") -> Geometry:
    """Read a geometry file (``.toml`` or ``.avl``) or a built-in geometry by name
    (``paper-wing``, ``transport``); GeometryError naming the file on any problem.
    ``missing_airfoils``: what an AVL deck's AFILE naming a file that is not there does —
    "error" (default) or "zero-camber", AVL 3.40's flat section (:func:`~testbed.vlm.avl.
    read_avl`); a TOML geometry names no airfoil files."""
    mode = check_missing_airfoils(missing_airfoils)
    text = str(path_or_name)
    if not text.strip():
        raise InputError("empty geometry path")
    builtin = builtin_geometry(text)
    path = builtin if builtin is not None else Path(text)
    if path.is_dir():
        raise GeometryError("is a folder, expected a geometry file (.toml or .avl)", path)
    if is_special(path):
        raise GeometryError(f"{NOT_REGULAR}: expected a geometry file (.toml or .avl)", path)
    if not path.is_file():
        hint = "" if path.suffix else f" and not a built-in ({', '.join(BUILTIN_GEOMETRIES)})"
        raise GeometryError(f"geometry file not found{hint}", path)
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        raise GeometryError(
            f"unknown geometry file extension {path.suffix!r}: expected .toml or .avl", path
        )
    geom = read_avl(path, mode) if reader is read_avl else reader(path)
    validate_geometry(geom)
    return geom
