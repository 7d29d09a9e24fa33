"""Plots of a run (PNG), from its :class:`~testbed.experiment.result.RunResult` — the
counterparts of the paper's Figs. 11–21: inputs; motion states, truth against each filter
(Figs. 12, 14); their errors with ±1σ (13, 15); lift, drag, side force (16, 18) and their
errors (17, 19); the estimated number of impaired panels (20); the final circulation
vector, truth against the filters (21); and for F3 (six-DOF truth) the aerodynamic moments
and their errors.

``python -m testbed.experiment.plots RUN_DIR`` redraws them.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from testbed.common.jsonio import write_json
from testbed.experiment.names import PLOT_NAMES
from testbed.experiment.result import RunResult

STATES = [("V_mps", "V [m/s]", 1.0), ("gamma_rad", "γ [deg]", 180 / np.pi),
          ("chi_rad", "χ [deg]", 180 / np.pi), ("x_m", "x north [m]", 1.0),
          ("y_m", "y east [m]", 1.0), ("h_m", "h [m]", 1.0)]  # fmt: skip
# (estimate column, truth column, label): values in kN or kN·m, errors in `<col>_err_<unit>`
FORCES = [("L_N", "L_N", "L [kN]"), ("D_N", "D_N", "D [kN]"), ("S_N", "S_N", "S [kN]")]
MOMENTS = [("l_Nm", "roll_moment_Nm", "rolling l [kN·m]"),
           ("m_Nm", "pitch_moment_Nm", "pitching m [kN·m]"),
           ("n_Nm", "yaw_moment_Nm", "yawing n [kN·m]")]  # fmt: skip


def plot_run(result: RunResult, out_dir: str | Path) -> list[Path]:
    """Draw every plot of a run into ``out_dir``; returns the files written."""
    run = Path(out_dir)
    run.mkdir(parents=True, exist_ok=True)
    truth, est, summary = result.truth, result.estimates, result.summary
    png = {name: run / f"{name}.png" for name in PLOT_NAMES}
    title = f"{summary['scenario']} (seed {summary['seed']})"
    # the point-mass filters' motion states (F3's are the body rates: its moments plot)
    pm = {n: d for n, d in est.items() if "V_mps" in d}
    out = [
        save_figure(_inputs_figure(truth, title), png["inputs"]),
        save_figure(_states_figure(truth, pm, title), png["states"]),
        save_figure(_state_errors_figure(truth, pm, title), png["state_errors"]),
    ]
    fig = values_and_errors(truth, est, FORCES, f"Aerodynamic forces and their errors — {title}")
    out.append(save_figure(fig, png["forces"]))
    # the estimates of θ: a plugin's log has the column whether it reports θ or not (NaN),
    # and no σ (docs/estimator-interface.md, "Logs")
    f2 = {n: d for n, d in est.items() if "theta_panels" in d and d.theta_panels.notna().any()}
    if f2:
        fig = _theta_figure(truth, f2, summary.get("damage"), title)
        out.append(save_figure(fig, png["theta"]))
    # the moments against the six-DOF truth's (a point-mass truth has none; a plugin's log
    # has the columns, NaN where it reports no loads)
    f3 = {n: d for n, d in est.items() if "l_Nm" in d and d.l_Nm.notna().any()}
    if f3 and "roll_moment_Nm" in truth:
        fig = values_and_errors(truth, f3, MOMENTS, "Aerodynamic moments (body axes, about "
                                f"the reference point) — {title}")  # fmt: skip
        out.append(save_figure(fig, png["moments"]))
    out.append(save_figure(_circulation_figure(result.circulation, title), png["circulation"]))
    if result.envelopes:
        out.append(save_figure(live_envelope_figure(result.envelopes, title), png["envelope"]))
    return out


def _inputs_figure(truth, title: str) -> Figure:
    """The inputs against time: α, β, φ (deg) and the throttle η."""
    fig, axs = subplots(4, 1, figsize=(8, 8), sharex=True)
    for ax, (col, lab, k) in zip(axs, [("alpha_rad", "α [deg]", 180 / np.pi),
                                       ("beta_rad", "β [deg]", 180 / np.pi),
                                       ("phi_rad", "φ [deg]", 180 / np.pi),
                                       ("eta", "η [-]", 1.0)], strict=True):  # fmt: skip
        ax.plot(truth.t, truth[col] * k, "k")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axs[-1].set_xlabel("t [s]")
    fig.suptitle(f"Inputs — {title}")
    return fig


def _states_figure(truth, pm: dict, title: str) -> Figure:
    """The motion states (STATES, in their plotted units): the truth and each point-mass
    filter's estimate (``pm``: label → estimates) against time (Figs. 12, 14)."""
    fig, axs = subplots(3, 2, figsize=(11, 8), sharex=True)
    for ax, (col, lab, k) in zip(axs.ravel(), STATES, strict=True):
        ax.plot(truth.t, truth[col] * k, "k", lw=2, label="truth (full VLM)")
        for name, d in pm.items():
            ax.plot(d.t, d[col] * k, lw=1, label=name)
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    _legend(axs[0, 0])
    for ax in axs[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"Motion states — {title}")
    return fig


def _state_errors_figure(truth, pm: dict, title: str) -> Figure:
    """Each point-mass filter's motion-state errors (the truth interpolated to its times)
    with its ±1σ band, in the plotted units of STATES (Figs. 13, 15)."""
    fig, axs = subplots(3, 2, figsize=(11, 8), sharex=True)
    for ax, (col, lab, k) in zip(axs.ravel(), STATES, strict=True):
        for name, d in pm.items():
            tr = np.interp(d.t, truth.t, truth[col])
            (line,) = ax.plot(d.t, (d[col] - tr) * k, lw=1, label=name)
            ax.fill_between(d.t, -d[f"sigma_{col}"] * k, d[f"sigma_{col}"] * k,
                            color=line.get_color(), alpha=0.12)  # fmt: skip
        ax.set_ylabel("error " + lab)
        ax.grid(alpha=0.3)
    _legend(axs[0, 0])
    fig.suptitle(f"Motion-state errors (bands ±1σ) — {title}")
    return fig


def _theta_figure(truth, f2: dict, dmg: dict | None, title: str) -> Figure:
    """The estimated number of impaired panels θ of each damage-size filter (``f2``) with
    its ±1σ where logged, and the truth on the filters' lattice (the summary's ``damage``
    entry ``dmg``: 0 before the onset) with ±1 panel (Fig. 20)."""
    fig, ax = subplots(1, 1, figsize=(8, 4))
    for name, d in f2.items():
        (line,) = ax.plot(d.t, d.theta_panels, label=name)
        if "sigma_theta_panels" in d:
            ax.fill_between(d.t, d.theta_panels - d.sigma_theta_panels,
                            d.theta_panels + d.sigma_theta_panels,
                            color=line.get_color(), alpha=0.15)  # fmt: skip
    if dmg is not None:
        # the truth on the filters' lattice: 0 before the onset (or if never injected)
        t = np.asarray(truth.t)
        onset = dmg.get("onset_s")
        true = np.where(t >= onset, dmg["n_panels"], 0) if onset is not None else 0 * t
        ax.plot(t, true, "k--", label=f"truth ({dmg['n_panels'] if onset is not None else 0})")
        ax.fill_between(t, true - 1, true + 1, color="k", alpha=0.07, label="±1 panel")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("impaired panels θ")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle(f"Estimated number of impaired panels (±1σ) — {title}")
    return fig


def _circulation_figure(circ, title: str) -> Figure:
    """The final circulation Γ (m²/s) per panel id: the truth and each filter's (Fig. 21)."""
    fig, ax = subplots(1, 1, figsize=(11, 4))
    ax.plot(circ.panel_id, circ.truth_Gamma_m2ps, "k", lw=2, label="truth (full VLM)")
    for col in circ.columns[2:]:
        ax.plot(circ.panel_id, circ[col], lw=1, label=col.replace("_Gamma_m2ps", ""))
    ax.set_xlabel("panel id")
    ax.set_ylabel("Γ [m²/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle(f"Final circulation vector — {title}")
    return fig


def live_envelope_figure(envelopes: dict, title: str) -> Figure:
    """The live envelope (docs/envelope.md, "Live"): each damage-size filter's minimum
    speed and maximum bank each way over time, the true configuration's dashed."""
    fig, axs = subplots(3, 1, figsize=(9, 9), sharex=True)
    rows = [("v_min_mps", "minimum speed [m/s]"), ("bank_max_left_deg", "max bank left [deg]"),
            ("bank_max_right_deg", "max bank right [deg]")]  # fmt: skip
    first = next(iter(envelopes.values()))
    for ax, (col, lab) in zip(axs, rows, strict=True):
        ax.step(first.t, first[f"true_{col}"], "k--", where="post", lw=2, label="truth")
        for name, d in envelopes.items():
            ax.step(d.t, d[col], where="post", lw=1.2, label=name)
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=8)
    axs[-1].set_xlabel("t [s]")
    fig.suptitle(f"Live envelope from each filter's damage estimate — {title}")
    return fig


def values_and_errors(truth, est: dict, rows: list[tuple[str, str, str]], title: str) -> Figure:
    """Three rows of (values: truth and each estimate; errors: each estimate), in thousands
    of the columns' unit."""
    fig, axs = subplots(len(rows), 2, figsize=(11, 8), sharex=True)
    for i, (col, tcol, lab) in enumerate(rows):
        name, unit = col.rsplit("_", 1)
        axs[i, 0].plot(truth.t, truth[tcol] / 1e3, "k", lw=2, label="truth")
        for label, d in est.items():
            axs[i, 0].plot(d.t, d[col] / 1e3, lw=1, label=label)
            axs[i, 1].plot(d.t, d[f"{name}_err_{unit}"] / 1e3, lw=1, label=label)
        axs[i, 0].set_ylabel(lab)
        axs[i, 1].set_ylabel("error " + lab)
        for ax in axs[i]:
            ax.grid(alpha=0.3)
    _legend(axs[0, 0])
    for ax in axs[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title)
    return fig


def _legend(ax) -> None:
    """A legend if anything on the axes has a label (a run without estimators has none)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)


def subplots(nrows: int, ncols: int, figsize: tuple[float, float], sharex: bool = False):
    """A figure and its axes (pyplot's ``subplots`` without pyplot)."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, sharex=sharex, squeeze=True)


def save_figure(fig: Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def redraw(run_dir: str | Path) -> list[Path]:
    """Draw a run directory's plots again from its files, and list them in its summary
    (the folder stays the run's: a re-run removes them with the rest)."""
    result = RunResult.load(run_dir)
    paths = plot_run(result, run_dir)
    summary = dict(result.summary)
    summary["files"] = sorted(set(summary.get("files", [])) | {p.name for p in paths})
    write_json(Path(run_dir) / "summary.json", summary)
    return paths


if __name__ == "__main__":
    for p in redraw(sys.argv[1]):
        print(p)
