"""A campaign's report (docs/campaigns.md): per case and filter, success rates with Wilson
95 % intervals, medians and 95th percentiles of convergence times and errors, and plots."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from testbed.common.errors import InputError
from testbed.common.jsonio import write_json
from testbed.experiment import identification_report as ident
from testbed.experiment.campaign import read_campaign_info, row_problem, value_text
from testbed.experiment.intervals import wilson

if TYPE_CHECKING:
    from matplotlib.figure import Figure

# a plot draws one curve (or box) per case up to this many cases, else one per estimator
# over all runs: 76 cases' legend hid the axes (and tight_layout gave up)
MAX_CASES_PLOTTED = 8


def _case_label(row: dict, varied: list[str]) -> str:
    parts = []
    for key in varied:
        col = "scenario" if key == "scenario" else f"value.{key}"
        if col in row:
            v = row[col]
            if isinstance(v, dict):  # a table (a damage): its set values, not its repr
                v = " ".join(str(x) if isinstance(x, str) else f"{k}={x:.4g}"
                             for k, x in v.items() if x is not None)  # fmt: skip
            parts.append(f"{key}={v:.4g}" if isinstance(v, float) else f"{key}={v}")
    return ", ".join(parts) or str(row.get("scenario", "all"))


def _plotted_groups(ok, varied: list[str]) -> list[tuple[str, Any]]:
    """(name, rows) of each case, or one ("all N runs", rows) when there are more than
    ``MAX_CASES_PLOTTED`` cases."""
    cases = [(_case_label(g.iloc[0].to_dict(), varied), g)
             for _, g in ok.groupby("case_id", sort=False)]  # fmt: skip
    if len(cases) > MAX_CASES_PLOTTED:
        return [(f"all {len(ok)} runs", ok)]
    return cases


def _labels(results, figure: str) -> list[str]:
    """The filter labels with a column ``LABEL<figure>`` (a label may hold dots: the
    column's name less the figure's, not its first part)."""
    return sorted({c.removesuffix(figure) for c in results.columns if c.endswith(figure)})


def report_rows(results, varied: list[str], within_s: float) -> list[dict[str, Any]]:
    """One dict per case and filter (module docstring). ``results``: the campaign's rows
    (a DataFrame)."""
    import numpy as np  # noqa: PLC0415

    labels = _labels(results, ".diverged")
    out = []
    for _, group in results.groupby("case_id", sort=False):
        first = group.iloc[0].to_dict()
        ok = group[group["status"] == "completed"]
        for label in labels:
            if f"{label}.diverged" not in group or group[f"{label}.diverged"].isna().all():
                continue
            n = len(ok)
            div = int(ok[f"{label}.diverged"].fillna(False).astype(bool).sum())
            rec: dict[str, Any] = {
                "case": _case_label(first, varied), "filter": label, "runs": len(group),
                "failed": int((group["status"] != "completed").sum()), "completed": n,
                "diverged": div, "diverged_ci95": wilson(div, n),
            }  # fmt: skip
            tc = f"{label}.t_converge_s"
            if tc in ok and f"{label}.theta_final" in ok:
                t = ok[tc].astype(float)
                k = int(((t <= within_s) & t.notna()).sum())
                conv = t.dropna().to_numpy()
                rec.update({
                    f"within_1_panel_by_{within_s:g}s": k,
                    "within_ci95": wilson(k, n),
                    "t_converge_median_s": float(np.median(conv)) if conv.size else None,
                    "t_converge_p95_s": float(np.percentile(conv, 95)) if conv.size else None,
                })  # fmt: skip
            tb = f"{label}.t_within_bound_s"  # the bound max(1 panel, 10 % of the true size)
            if tb in ok:
                t = ok[tb].astype(float)
                k = int(((t <= within_s) & t.notna()).sum())
                rec[f"within_bound_by_{within_s:g}s"] = k
                rec["within_bound_ci95"] = wilson(k, n)
            for comp in "LDS":
                col = f"{label}.rms_force_error_N.{comp}"
                if col in ok and ok[col].notna().any():
                    v = ok[col].astype(float).dropna().to_numpy()
                    rec[f"{comp}_rms_median_N"] = float(np.median(v))
                    rec[f"{comp}_rms_p95_N"] = float(np.percentile(v, 95))
                col = f"{label}.rms_force_error_steady_N.{comp}"
                if col in ok and ok[col].notna().any():
                    rec[f"{comp}_rms_steady_mean_N"] = float(ok[col].astype(float).mean())
            # the live envelope from t_converge + 5 s on: the largest error's median and
            # 95th percentile over the runs (minimum speed %, bank each way deg)
            pairs = (
                ("envelope_v_min_pct", ("v_min_pct",)),
                ("envelope_bank_deg", ("bank_left_deg", "bank_right_deg")),
            )
            for key, cols in pairs:
                names = [f"{label}.envelope.max_after_converged.{c}" for c in cols]
                if all(c in ok for c in names) and ok[names].notna().any().any():
                    v = ok[names].astype(float).abs().max(axis=1).dropna().to_numpy()
                    rec[f"{key}_median"] = float(np.median(v))
                    rec[f"{key}_p95"] = float(np.percentile(v, 95))
            if f"{label}.nees_state_mean" in ok:
                rec["nees_state_mean"] = float(ok[f"{label}.nees_state_mean"].astype(float).mean())
            out.append(rec)
    return out


def _fmt(v: Any) -> str:
    if v is None:
        return "–"
    if isinstance(v, tuple):
        return f"[{v[0]:.2f}, {v[1]:.2f}]"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def write_report(out: str | Path) -> Path:
    """``report.md``, ``report.json`` and the plots (``report-*.png``) of a campaign folder;
    returns the Markdown file."""
    out = Path(out)
    info = read_campaign_info(out)  # the schema campaign.json is written with
    results = _read_results(out)
    rows = report_rows(results, info["varied"], info["within_s"])
    write_json(out / "report.json", rows)  # strict JSON: a NaN figure is null
    lines = [*_summary_lines(results, rows, info), *_steady_lines(rows, info),
             *_envelope_lines(rows)]  # fmt: skip
    failed = results[results["status"] != "completed"]
    if len(failed):
        lines += ["", "Runs that did not complete:", ""]
        for _, r in failed.iterrows():
            lines.append(f"- {r['scenario']} seed {r['seed']} ({r['run_id']}): {r['status']}: "
                         f"{r.get('error')}")  # fmt: skip
    plots = _plots(out, results, rows, info)
    # identifiers (F4): the confusion matrix and isolation (docs/identification.md)
    identified = ident.identification_summary(results)
    if identified:
        write_json(out / "report-identification.json", identified)
        lines += ident.identification_lines(identified)
        plots += ident.identification_plots(out, identified)
    lines += ["", *(f"![{p.stem}]({p.name})" for p in plots)]
    md = out / "report.md"
    md.write_text("\n".join(lines) + "\n")
    return md


def _read_results(out: Path):  # noqa: ANN202 (a pandas DataFrame; pandas is imported lazily)
    """The folder's ``results.parquet``, every row checked against the rows' own schema;
    InputError for an unreadable or empty table or a row this code did not write."""
    import pandas as pd  # noqa: PLC0415

    try:
        results = pd.read_parquet(out / "results.parquet")
    except (OSError, ValueError) as exc:  # pyarrow's ArrowInvalid is a ValueError
        raise InputError(f"{out / 'results.parquet'}: unreadable ({exc}); re-run the "
                         "campaign into this folder to gather its rows "
                         "again") from None  # fmt: skip
    if results.empty:  # (rows without a case_id: named by the rows' check below)
        raise InputError(f"{out / 'results.parquet'}: no finished run yet (re-run the "
                         "campaign into this folder to continue it)")  # fmt: skip
    for k, rec in enumerate(results.to_dict(orient="records")):  # the rows' own schema
        problem = row_problem(rec)
        if problem is not None:
            raise InputError(f"{out / 'results.parquet'}: row {k + 1} (run "
                             f"{rec.get('run_id')!r}) is not a campaign row ({problem}); "
                             "re-run the campaign into this folder to gather its rows "
                             "again")  # fmt: skip
    return results


def _summary_lines(results, rows: list[dict], info: dict) -> list[str]:
    """The report's title and its table per case and filter: runs, convergence within ±1
    panel and within the bound max(1 panel, 10 %) by ``within_s``, divergences, times and
    lift errors."""
    within = f"within_1_panel_by_{info['within_s']:g}s"
    bound = f"within_bound_by_{info['within_s']:g}s"
    head = ["case", "filter", "runs", "failed", within, "within_ci95", bound, "diverged",
            "t_converge_median_s", "t_converge_p95_s", "L_rms_median_N", "L_rms_p95_N"]  # fmt: skip
    lines = [f"# Campaign report: {info['source']}", "",
             f"{len(results)} runs; Wilson 95 % intervals; convergence = within ±1 panel of "
             f"θ_true and staying, by {info['within_s']:g} s after the onset; the bound = "
             "within max(1 panel, 10 % of θ_true) and staying, by then.", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]  # fmt: skip
    return lines + ["| " + " | ".join(_fmt(r.get(h)) for h in head) + " |" for r in rows]


def _steady_lines(rows: list[dict], info: dict) -> list[str]:
    """The steady-state table (means over the completed runs from ``steady_after_s`` on),
    none if no row has steady figures."""
    if not any("L_rms_steady_mean_N" in r for r in rows):
        return []
    within = f"within_1_panel_by_{info['within_s']:g}s"
    steady = info.get("settings", {}).get("steady_after_s", 10.0)
    cols = ["case/filter", "L rms kN", "D rms kN", "S rms kN", "NEES",
            f"within ±1 panel by {info['within_s']:g} s", "t_conv median s"]  # fmt: skip
    lines = ["", f"Steady state (t ≥ {steady:g} s; means over the completed runs):", "",
             "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]  # fmt: skip
    for r in rows:
        if "L_rms_steady_mean_N" not in r:
            continue
        k = r.get(within)
        cells = [f"{r['case']}/{r['filter']}",
                 *(f"{r[f'{c}_rms_steady_mean_N'] / 1e3:.2f}" for c in "LDS"),
                 f"{r.get('nees_state_mean', float('nan')):.1f}",
                 "–" if k is None else f"{k}/{r['completed']}",
                 _fmt(r.get("t_converge_median_s"))]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _envelope_lines(rows: list[dict]) -> list[str]:
    """The live envelope's table (the largest error from convergence + 5 s on), none if no
    row has envelope figures."""
    if not any("envelope_v_min_pct_median" in r for r in rows):
        return []
    cols = ["case/filter", "v_min error % median", "p95", "bank error ° median", "p95"]
    lines = ["", "Live envelope from the estimate (the largest error from convergence "
             "+ 5 s on, per run; docs/envelope.md):", "",
             "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]  # fmt: skip
    for r in rows:
        if "envelope_v_min_pct_median" not in r:
            continue
        cells = [f"{r['case']}/{r['filter']}",
                 *(_fmt(r.get(f"envelope_{k}_{q}")) for k in ("v_min_pct", "bank_deg")
                   for q in ("median", "p95"))]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def import_report_modules() -> None:
    """Import what gathering the rows and the report need — pandas with pyarrow's parquet
    writer (~0.5 s), matplotlib with its Agg backend (~0.5–1 s) — for a caller that has
    idle time before :func:`write_report`, e.g. while a campaign's workers run, so that
    the gathering and the report after the last run do not pay for them (the calling
    process of a campaign resolved elsewhere has imported none of them)."""
    import matplotlib  # noqa: PLC0415
    import pandas  # noqa: F401, PLC0415
    import pyarrow.parquet  # noqa: F401, PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401, PLC0415


def _plots(out: Path, results, rows: list[dict], info: dict) -> list[Path]:
    """Convergence-time CDFs, force-error distributions and, over a two-key grid, a heat
    map of the first damage-size filter's success rate."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")

    varied = info["varied"]
    ok = results[results["status"] == "completed"]
    made: list[Path] = []
    fig = _convergence_figure(ok, varied, info["within_s"])
    _save(fig, out / "report-convergence.png", made)
    _save(_lift_error_figure(ok, varied), out / "report-errors.png", made)
    _save(_success_heatmap(ok, rows, varied, info), out / "report-heatmap.png", made)
    return made


def _save(fig: Figure | None, path: Path, made: list[Path]) -> None:
    """Write a report figure (none: nothing to draw) to ``path``, listed in ``made``, and
    close it."""
    import matplotlib.pyplot as plt  # noqa: PLC0415

    if fig is None:
        return
    fig.tight_layout()
    made.append(path)
    fig.savefig(made[-1], dpi=110)
    plt.close(fig)


def _convergence_figure(ok, varied: list[str], within_s: float) -> Figure | None:
    """The fraction of each case's completed runs (``ok``) within ±1 panel by each time
    from the onset (s), per damage-size filter; None without a convergence column."""
    import matplotlib.pyplot as plt  # noqa: PLC0415
    import numpy as np  # noqa: PLC0415

    labels = _labels(ok, ".t_converge_s")
    if not labels:
        return None
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, group in _plotted_groups(ok, varied):
        for label in labels:
            t = np.sort(group[f"{label}.t_converge_s"].astype(float).dropna().to_numpy())
            if t.size:
                frac = np.arange(1, t.size + 1) / len(group)
                ax.step(np.r_[0.0, t], np.r_[0.0, frac], where="post",
                        label=f"{name} / {label}")  # fmt: skip
    ax.axvline(within_s, color="0.5", lw=0.8, ls="--")
    ax.set(xlabel="time from the onset to within ±1 panel (s)", ylabel="fraction of runs",
           ylim=(0, 1.02), title="Convergence-time distribution")  # fmt: skip
    if ax.get_legend_handles_labels()[0]:  # no run converged: nothing to label
        ax.legend(fontsize=7)
    return fig


def _lift_error_figure(ok, varied: list[str]) -> Figure | None:
    """Box plots of the lift error's RMS (kN) per case and filter over the completed runs
    ``ok``; None where no completed run has one (e.g. every run failed)."""
    import matplotlib.pyplot as plt  # noqa: PLC0415

    cols = [c for c in ok.columns if c.endswith(".rms_force_error_N.L")]
    data, names = [], []
    for case, group in _plotted_groups(ok, varied) if cols else []:
        for c in cols:
            v = group[c].astype(float).dropna().to_numpy() / 1e3
            if v.size:
                data.append(v)
                names.append(f"{case}\n{c.removesuffix('.rms_force_error_N.L')}")
    if not data:
        return None
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.boxplot(data, tick_labels=names)
    ax.set(ylabel="lift error RMS (kN)", title="Lift-error distribution")
    ax.tick_params(axis="x", labelsize=6, rotation=30)
    return fig


def _grid_index(values: list, v: Any) -> int | None:
    """The index of a run's value ``v`` among a grid key's ``values`` (compared as given,
    else as :func:`value_text`), None if not among them."""
    if v in values:
        return values.index(v)
    texts = [value_text(x) for x in values]
    return texts.index(value_text(v)) if value_text(v) in texts else None


def _success_heatmap(ok, rows: list[dict], varied: list[str], info: dict) -> Figure | None:
    """Over a grid of two scalar keys, the fraction of each cell's completed runs (``ok``)
    in which the first damage-size filter with a success figure in ``rows`` is within ±1
    panel by ``within_s`` from the onset; None for any other campaign."""
    import matplotlib.pyplot as plt  # noqa: PLC0415
    import numpy as np  # noqa: PLC0415

    grid = info["settings"].get("grid", {})
    grid_keys = [k for k in varied if k != "scenario" and k in grid]
    within = f"within_1_panel_by_{info['within_s']:g}s"
    with_theta = [r for r in rows if within in r]
    # a heat map over two scalar grid keys (a table-valued grid, e.g. whole [damage]
    # tables, comes back from the parquet as merged structs, an array-valued one — [[damage]]
    # clusters — as JSON text: no axis to draw)
    scalar = all(not isinstance(v, dict | list) for k in grid_keys for v in grid[k])
    if not (len(grid_keys) == 2 and with_theta and scalar):
        return None
    label = with_theta[0]["filter"]
    kx, ky = grid_keys
    xs, ys = list(grid[kx]), list(grid[ky])
    rate = np.full((len(ys), len(xs)), np.nan)
    for _, group in ok.groupby("case_id", sort=False):
        g0 = group.iloc[0]
        # a key whose values are of several kinds is text in the results (value_text)
        i, j = _grid_index(ys, g0.get(f"value.{ky}")), _grid_index(xs, g0.get(f"value.{kx}"))
        if i is None or j is None:  # a run of an earlier grid in the same folder
            continue
        t = group[f"{label}.t_converge_s"].astype(float)
        rate[i, j] = float(((t <= info["within_s"]) & t.notna()).mean())
    fig, ax = plt.subplots(figsize=(6, 4))
    im = ax.imshow(rate, vmin=0, vmax=1, cmap="viridis", origin="lower", aspect="auto")
    ax.set_xticks(range(len(xs)), [str(x) for x in xs])
    ax.set_yticks(range(len(ys)), [str(y) for y in ys])
    ax.set(xlabel=kx, ylabel=ky, title=f"{label}: within ±1 panel by {info['within_s']:g} s")
    fig.colorbar(im, ax=ax, label="fraction of runs")
    return fig
