"""A picture of a lattice (``testbed panels GEOMETRY --plot FILE.png``, docs/cli.md): every
panel in 3-D and from above, the control surfaces shaded (one colour per control variable),
the panels a damage removes in red, the reference point marked and, given a JSBSim model,
its AERORP, CG, thrusters and gear contacts — so that a deck, its placement on the model
and a damage definition can be checked at a glance.

Coordinates are the geometry frame as the deck gives them (docs/conventions.md: x aft,
y right, z up, metres or the deck's unit); a mirrored surface (YDUPLICATE) is drawn with
its image, an image plane (iYsym, iZsym) is not (its half is named in the title).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from testbed.experiment.plots import save_figure
from testbed.flight.jsbsim_model import ModelInfo
from testbed.vlm.lattice import Lattice

INTACT = "0.85"
REMOVED = "red"
CONTROL_COLOURS = ("tab:blue", "tab:green", "tab:orange", "tab:purple", "tab:cyan",
                   "tab:olive", "tab:brown", "tab:pink")  # fmt: skip


def panel_colours(lattice: Lattice, removed: np.ndarray) -> tuple[list[str], list[Patch]]:
    """Each panel's face colour — removed red, else the first control variable that moves
    it, else grey — and the legend's entries (with the panel counts)."""
    colours = [INTACT] * lattice.n_panels
    legend = []
    moved = np.zeros(lattice.n_panels, dtype=bool)
    for k, control in enumerate(lattice.controls):
        on = np.any(control.dnormal != 0.0, axis=1) & ~moved
        colour = CONTROL_COLOURS[k % len(CONTROL_COLOURS)]
        for i in np.flatnonzero(on):
            colours[i] = colour
        moved |= on
        legend.append(Patch(color=colour, label=f"control {control.name} ({on.sum()} panels)"))
    legend.insert(0, Patch(color=INTACT, label=f"panels ({lattice.n_panels})"))
    for i in removed:
        colours[int(i)] = REMOVED
    if len(removed):
        legend.append(Patch(color=REMOVED, label=f"removed ({len(removed)} panels)"))
    return colours, legend


MODEL_MARKS = (("aerorp", "AERORP", "x", "k"), ("cg", "CG", "o", "tab:red"),
               ("thrusters", "thrusters", "^", "tab:brown"),
               ("contacts", "gear contacts", "s", "tab:gray"))  # fmt: skip


def model_points(model: ModelInfo) -> dict[str, np.ndarray]:
    """A JSBSim model's points to mark (structural frame, m): (k, 3) arrays by kind."""
    out = {"aerorp": model.aerorp.reshape(1, 3), "thrusters": model.thruster_locations,
           "contacts": model.contacts}  # fmt: skip
    if model.cg is not None:
        out["cg"] = model.cg.reshape(1, 3)
    return {k: v for k, v in out.items() if len(v)}


def plot_lattice(
    lattice: Lattice,
    path: str | Path,
    removed: np.ndarray | None = None,
    title: str = "",
    model: ModelInfo | None = None,
    model_name: str = "",
) -> Path:
    """Draw the lattice into ``path`` (.png, .pdf or .svg): a 3-D view and the plan view
    (nose up), ``removed`` (0-based panel indices) in red, and with ``model`` a JSBSim
    model's AERORP, CG, thrusters and gear contacts (its structural frame, in metres, drawn
    over the deck's coordinates as they are); returns the path."""
    removed = np.asarray([] if removed is None else removed, dtype=int)
    colours, legend = panel_colours(lattice, removed)
    corners = lattice.corners
    ref = np.asarray(lattice.geometry.reference.point, dtype=float)
    fig = Figure(figsize=(16, 6.5))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax3.add_collection3d(Poly3DCollection(corners, facecolors=colours, edgecolors="0.35",
                                          linewidths=0.2))  # fmt: skip
    extent = np.vstack([corners.reshape(-1, 3),
                        *(model_points(model).values() if model is not None else [])])  # fmt: skip
    lo, hi = extent.min(axis=0), extent.max(axis=0)
    centre, half = (lo + hi) / 2.0, max(float((hi - lo).max()) / 2.0, 1e-9)
    for setter, c in zip((ax3.set_xlim, ax3.set_ylim, ax3.set_zlim), centre, strict=True):
        setter(c - half, c + half)
    ax3.set_box_aspect((1.0, 1.0, 1.0))
    ax3.scatter(*ref, color="k", marker="+", s=80)
    ax3.set_xlabel("x aft")
    ax3.set_ylabel("y right")
    ax3.set_zlabel("z up")
    ax3.view_init(elev=25.0, azim=-130.0)
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.add_collection(PolyCollection(corners[:, :, [1, 0]], facecolors=colours,
                                      edgecolors="0.35", linewidths=0.2))  # fmt: skip
    ax2.plot(ref[1], ref[0], "k+", ms=12, label="reference point")
    marks = model_points(model) if model is not None else {}
    for key, label, marker, colour in MODEL_MARKS:
        if key in marks:
            pts = marks[key]
            ax3.scatter(pts[:, 0], pts[:, 1], pts[:, 2], marker=marker, color=colour, s=40)
            ax2.plot(pts[:, 1], pts[:, 0], marker, color=colour, ls="none", ms=7,
                     label=f"{model_name} {label}".strip())  # fmt: skip
    ax2.set_xlim(lo[1] - 0.05 * half, hi[1] + 0.05 * half)
    ax2.set_ylim(hi[0] + 0.05 * half, lo[0] - 0.05 * half)  # x aft downwards: nose up
    ax2.set_aspect("equal")
    ax2.set_xlabel("y right")
    ax2.set_ylabel("x aft")
    ax2.grid(alpha=0.3)
    # the legend outside the plan view, where it hides nothing
    ax2.legend(
        handles=[*legend, *ax2.get_legend_handles_labels()[0]],
        fontsize=8,
        loc="upper left",
        bbox_to_anchor=(1.02, 1.0),
    )
    sym = lattice.geometry.symmetry
    planes = [f"iYsym = {sym.iy}"] * bool(sym.iy) + [f"iZsym = {sym.iz}"] * bool(sym.iz)
    note = f" (image planes not drawn: {', '.join(planes)})" if planes else ""
    fig.suptitle((title or lattice.geometry.title) + note)
    return save_figure(fig, Path(path))
