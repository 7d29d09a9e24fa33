"""Point-mass against six-DOF truth: the same scenario (damage, commanded α, β, φ) flown by
the paper's point-mass model with an ideal inner loop and by JSBSim under the real one.

The point-mass counterpart of a six-DOF scenario uses the same lattice with the six-DOF
trim's surface deflections held, the same profile/fuselage drag as a CD0, the trim speed,
and a throttle giving the six-DOF trim thrust; its inputs are the six-DOF *commands*.
Both runs write their full logs (``pointmass/``, ``sixdof/``); the comparison adds
``differences.csv`` (six-DOF minus point-mass on the 20 Hz measurement grid),
``compare.png`` and ``summary.json`` (trajectory divergence over time, force differences,
command tracking, and each estimator's errors against each truth).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from testbed.errors import InputError
from testbed.logs import CsvLog, write_json
from testbed.run import run_scenario
from testbed.scenario import Scenario

COLUMNS = ["V_mps", "gamma_rad", "chi_rad", "x_m", "y_m", "h_m", "alpha_rad", "beta_rad",
           "phi_rad", "L_N", "D_N", "S_N"]  # fmt: skip


def point_mass_counterpart(scn: Scenario, six: dict) -> Scenario:
    """The point-mass scenario matching a six-DOF run's trim (module docstring)."""
    trim = six["trim"]
    cd0 = six["filters_cd0"]
    thrust = six["trim_thrust_N"]
    return replace(
        scn,
        name=scn.name + "-pointmass",
        sixdof=None,
        speed=trim["speed_mps"],
        alpha0=math.radians(trim["alpha_deg"]),
        throttle=thrust / scn.thrust_max,
        parasite_cd=cd0,
        held_controls=dict(trim["deflections_deg"]),
        inputs=None,
        duration=six["t_end_s"],
    )


def compare(scn: Scenario, out_dir: Path, progress: bool | None = None) -> dict:
    """Fly both truths and write the comparison (module docstring)."""
    if scn.sixdof is None:
        raise InputError("testbed compare needs a six-DOF scenario (with a [sixdof] table)",
                         scn.source)  # fmt: skip
    out_dir = Path(out_dir)
    six = run_scenario(scn, out_dir / "sixdof", progress=progress)
    pm = run_scenario(point_mass_counterpart(scn, six), out_dir / "pointmass", progress=progress)
    t6 = pd.read_csv(out_dir / "sixdof" / "truth.csv")
    tp = pd.read_csv(out_dir / "pointmass" / "truth.csv")
    grid = pd.read_csv(out_dir / "sixdof" / "measurements.csv").t.to_numpy()
    diff = {c: np.interp(grid, t6.t, t6[c]) - np.interp(grid, tp.t, tp[c]) for c in COLUMNS}
    with CsvLog(out_dir / "differences.csv", ["t"] + [f"d{c}" for c in COLUMNS]) as log:
        for k, t in enumerate(grid):
            log.write([t] + [diff[c][k] for c in COLUMNS])
    pos = np.sqrt(diff["x_m"] ** 2 + diff["y_m"] ** 2 + diff["h_m"] ** 2)
    marks = [m for m in (5, 10, 20, 30, 45, 60) if m <= grid[-1]]
    summary = {
        "scenario": scn.name,
        "trajectory_divergence_m": {f"{m}s": float(np.interp(m, grid, pos)) for m in marks},
        "speed_difference_mps": {
            f"{m}s": float(np.interp(m, grid, diff["V_mps"])) for m in marks
        },  # fmt: skip
        "rms_force_difference_N": {
            k: float(np.sqrt(np.mean(diff[f"{k}_N"] ** 2))) for k in "LDS"
        },  # fmt: skip
        "tracking_sixdof": six["tracking"],
        # what only the six-DOF truth models (the point mass keeps its mass and geometry)
        "sixdof_only": ["mass_loss"] if six.get("mass_loss") else [],
        "estimators": {
            name: {
                "sixdof_truth": _errors(six["filters"].get(name)),
                "pointmass_truth": _errors(pm["filters"].get(name)),
            }
            for name in six["filters"]
        },
    }
    write_json(out_dir / "summary.json", summary)
    _plot(out_dir, t6, tp)
    return summary


def _errors(m: dict | None) -> dict | None:
    if m is None:
        return None
    keys = ("rms_force_error_N", "theta_final", "theta_true", "t_converge_s", "nees_state_mean",
            "diverged")  # fmt: skip
    return {k: m[k] for k in keys if k in m}


def _plot(out_dir: Path, t6: pd.DataFrame, tp: pd.DataFrame) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [("V_mps", "V [m/s]", 1), ("h_m", "h [m]", 1), ("gamma_rad", "γ [deg]", 180 / np.pi),
            ("phi_rad", "φ [deg]", 180 / np.pi), ("alpha_rad", "α [deg]", 180 / np.pi),
            ("L_N", "L [kN]", 1e-3), ("S_N", "S [kN]", 1e-3), ("y_m", "y east [m]", 1)]  # fmt: skip
    fig, axs = plt.subplots(4, 2, figsize=(11, 10), sharex=True)
    for ax, (c, lab, k) in zip(axs.ravel(), rows, strict=True):
        ax.plot(tp.t, tp[c] * k, label="point mass (ideal inner loop)")
        ax.plot(t6.t, t6[c] * k, label="six-DOF (JSBSim)")
        if c in ("phi_rad", "alpha_rad"):
            ax.plot(t6.t, t6[c.replace("_rad", "_cmd_rad")] * k, "k:", lw=1, label="command")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=8)
    for ax in axs[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle("Point-mass vs six-DOF truth")
    fig.tight_layout()
    fig.savefig(out_dir / "compare.png", dpi=110)
    plt.close(fig)
