"""Shared fixtures: the paper wing and small synthetic geometries."""

from __future__ import annotations

import contextlib
import subprocess
from pathlib import Path

import numpy as np
import pytest

from testbed.vlm.geometry import Geometry, Reference, Section, Surface
from testbed.vlm.lattice import build_lattice
from testbed.vlm.readers import load_geometry
from testbed.vlm.system import VLMSystem


@contextlib.contextmanager
def read_only(*folders: Path):
    """The folders made unwritable for the block: mode 0o555, or, where that does not stop
    this user (root), the immutable attribute (chattr +i); the test is skipped if neither
    works here."""
    made = []
    try:
        for folder in folders:
            folder.chmod(0o555)
            made.append(folder)
            if _writable(folder) and subprocess.run(["chattr", "+i", str(folder)],
                                                    capture_output=True).returncode:  # fmt: skip
                pytest.skip("no way to make a folder read-only here")
            if _writable(folder):
                pytest.skip("no way to make a folder read-only here")
        yield
    finally:
        for folder in made:
            subprocess.run(["chattr", "-i", str(folder)], capture_output=True)
            folder.chmod(0o755)


def _writable(folder: Path) -> bool:
    try:
        (folder / ".probe").write_text("")
    except OSError:
        return False
    (folder / ".probe").unlink()
    return True


ROOT = Path(__file__).resolve().parents[1]
AIRCRAFT = ROOT / "aircraft"
DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="session")
def paper_wing() -> VLMSystem:
    """The paper's 200-panel wing, solved once for the session."""
    return VLMSystem(build_lattice(load_geometry(AIRCRAFT / "paper-wing.toml")))


@pytest.fixture(scope="session")
def transport_system() -> VLMSystem:
    """The six-DOF transport's 296-panel lattice (wing, tail, fin; three controls)."""
    return VLMSystem(build_lattice(load_geometry(AIRCRAFT / "transport" / "transport-vlm.toml")))


def straight_wing(
    span: float,
    chord: float,
    sweep_le_deg: float,
    n_span: int,
    n_chord: int,
    s_space: float = 0.0,
) -> Geometry:
    """An untapered mirrored wing with root LE at the origin (reference point there)."""
    tip_x = 0.5 * span * np.tan(np.radians(sweep_le_deg))
    secs = (
        Section(le=(0.0, 0.0, 0.0), chord=chord, n_span=n_span, s_space=s_space),
        Section(le=(tip_x, 0.5 * span, 0.0), chord=chord),
    )
    ref = Reference(area=span * chord, chord=chord, span=span, point=(0.0, 0.0, 0.0))
    return Geometry("straight", ref, (Surface("Wing", secs, n_chord, 0.0, y_duplicate=0.0),))


def elliptic_wing(n_sections: int, per_interval: int, span: float = 10.0, c0: float = 1.0):
    """Mirrored elliptic planform with a straight (unswept) quarter-chord line, sections at
    cosine-distributed y, cosine spacing inside each interval; tip chord 1e-3 c0."""
    th = np.linspace(0.0, np.pi / 2, n_sections + 1)
    y = 0.5 * span * np.sin(th)
    c = c0 * np.sqrt(np.maximum(1.0 - (2.0 * y / span) ** 2, 0.0))
    c[-1] = max(c[-1], 1e-3 * c0)
    secs = tuple(
        Section(le=(0.25 * (c0 - ci), yi, 0.0), chord=float(ci), n_span=per_interval, s_space=1.0)
        for yi, ci in zip(y, c, strict=True)
    )
    area = np.pi * span * c0 / 4.0
    ref = Reference(area=area, chord=c0, span=span, point=(0.25 * c0, 0.0, 0.0))
    return Geometry("elliptic", ref, (Surface("Wing", secs, 4, 0.0, y_duplicate=0.0),))


def without_afile(text: str, also: tuple[str, ...] = ()) -> str:
    """The deck's text with every AFILE line and the file-name line after it removed (and
    the keyword lines in ``also`` with the line after each): the deck as written without
    those airfoil lines."""
    out, skip = [], False
    for line in text.splitlines():
        if skip:
            skip = False
            continue
        word = line.split()[0].upper() if line.split() else ""
        if word.startswith("AFIL") or word in also:
            skip = True
            continue
        out.append(line)
    return "\n".join(out) + "\n"
