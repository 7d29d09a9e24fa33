"""The damaged-solution methods (docs/damage.md): ``full`` (a fresh solve of the damaged
lattice), ``dvlm`` (the paper's Eq. 19, optionally with smoothing sweeps), ``exact`` (the
damaged system as a principal sub-matrix, from the undamaged inverse) and ``update`` (the
same, from the undamaged LU factors). A module of its own so that the command line can offer
them without importing the solvers."""

from __future__ import annotations

METHODS = ("full", "dvlm", "exact", "update")
