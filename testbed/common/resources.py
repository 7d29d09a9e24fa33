"""Where the built-in data lives: aircraft files (the package ``testbed.aircraft``, the
repository's ``aircraft/`` folder) and scenarios (``testbed/experiment/scenarios``), located
with :mod:`importlib.resources` so that an installed (non-editable) package finds them as
well as a checkout does.

Built-in geometry names (docs/aircraft.md): ``paper-wing`` (the paper's 200-panel wing) and
``transport`` (the six-DOF transport's wing–tail–fin lattice).
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from testbed.common.errors import InputError
from testbed.common.textfile import NOT_REGULAR, is_special

BUILTIN_GEOMETRIES = {
    "paper-wing": "paper-wing.toml",
    "transport": "transport/transport-vlm.toml",
}


def _directory(package: str) -> Path:
    """The folder of a data package on the file system (JSBSim and the readers need real
    files: a zipped install is refused with a clear message)."""
    root = files(package)
    if not isinstance(root, Path):
        raise InputError(f"{package}: installed in a form that is not a folder ({root!r}); "
                         "install the package unzipped")  # fmt: skip
    return root


def suite_dir() -> Path:
    """The benchmark suites' folder (``VERSION.toml`` per suite, docs/benchmark.md)."""
    return _directory("testbed.experiment") / "suites"


def aircraft_dir() -> Path:
    """The built-in aircraft folder (holds ``paper-wing.toml``, ``transport/``, …)."""
    return _directory("testbed.aircraft")


def scenario_dir() -> Path:
    """The built-in scenario folder (``NAME.toml`` per scenario)."""
    return _directory("testbed.experiment") / "scenarios"


def builtin_geometry(name: str) -> Path | None:
    """The file of a built-in geometry name (``paper-wing``, ``transport``), or None."""
    rel = BUILTIN_GEOMETRIES.get(name)
    return None if rel is None else aircraft_dir() / rel


def geometry_path(name_or_path: str | Path, base: Path | None = None) -> Path:
    """A geometry file from a built-in name, a path (relative to ``base`` if given, else to
    the working directory), or a path inside the built-in aircraft folder
    (``transport/transport-vlm.toml``). InputError listing the built-ins if none exists."""
    text = str(name_or_path)
    if not text.strip():
        raise InputError("empty geometry path")
    builtin = builtin_geometry(text)
    if builtin is not None:
        return builtin
    p = Path(text)
    candidates = [p] if p.is_absolute() else [(base or Path.cwd()) / p, aircraft_dir() / p]
    for q in candidates:
        if q.is_file():
            return q.resolve()
        if is_special(q):
            raise InputError(f"geometry {text!r}: {NOT_REGULAR}, expected a geometry file "
                             "(.toml or .avl)")  # fmt: skip
    raise InputError(f"geometry {text!r}: no such file and not a built-in "
                     f"(built-ins: {', '.join(BUILTIN_GEOMETRIES)})")  # fmt: skip
