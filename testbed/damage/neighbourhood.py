"""Panel adjacency on the lattice: the DVLM's panel groups (paper Sec. III.B).

Adjacency is 8-connected (diagonals included) on each surface's strip × chordwise grid. A
mirrored surface is one grid whose image strips come first, so its two halves touch across
the mirror plane at the root; different surfaces never touch.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import binary_dilation

from testbed.vlm.lattice import Lattice


def surface_grid_index(lattice: Lattice, surface: int) -> tuple[np.ndarray, tuple[int, int]]:
    """0-based panel indices of one surface laid out as (strips, chordwise) and the shape."""
    idx = np.flatnonzero(lattice.surface == surface)
    shape = (lattice.n_strips[surface], lattice.n_chord[surface])
    return idx.reshape(shape), shape


def neighbourhood(lattice: Lattice, removed: np.ndarray, rings: int) -> np.ndarray:
    """Boolean mask of undamaged panels within ``rings`` 8-connected rings of the removed ones
    (panel group 3 of the paper's Eq. 17). ``removed`` is a boolean mask."""
    out = np.zeros(lattice.n_panels, dtype=bool)
    if rings <= 0 or not removed.any():
        return out
    structure = np.ones((2 * rings + 1, 2 * rings + 1), dtype=bool)
    for s in np.unique(lattice.surface[removed]):
        grid, _ = surface_grid_index(lattice, int(s))
        hit = binary_dilation(removed[grid], structure=structure)
        out[grid[hit]] = True
    out &= ~removed
    return out
