"""The identification part of a campaign's report (docs/identification.md, "Campaigns"):
for each identifier (a filter whose rows have ``<label>.identified.kind``), the confusion
matrix of true against identified families with rates and Wilson 95 % intervals, the
success rate by true family, time-to-isolate distributions, size and station errors."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from testbed.experiment.intervals import wilson
from testbed.experiment.names import safe_label


@dataclass(frozen=True)
class IsolationCriteria:
    """What counts as identified (docs/identification.md, "Campaigns"): the right kind,
    surface and side by ``within_s`` after the onset and staying; the size within
    max(``size_panels``, ``size_fraction`` × true) panels (not judged for a control
    loss, whose size is the control's); a hole's station within ``station_m``."""

    within_s: float = 5.0
    size_panels: float = 1.0
    size_fraction: float = 0.1
    station_m: float = 0.75


def size_bound(size_true: float, panels: float = 1.0, fraction: float = 0.1) -> float:
    """The bound on a damage size's error (panels on the filters' lattice): max(``panels``,
    ``fraction`` × the true size) — the acceptance's "within max(1 panel, 10 %)"
    (docs/identification.md, "Campaigns"); F3's ``t_within_bound_s`` and F4's size are
    judged by it."""
    return max(panels, fraction * abs(size_true))


def _family(kind: Any, surface: Any, side: Any) -> str:
    if kind in (None, "none") or (isinstance(kind, float) and math.isnan(kind)):
        return "none"
    side = None if side is None or (isinstance(side, float) and math.isnan(side)) else side
    return f"{kind} {surface}" + (f" {side}" if side else "")


def _value(row: dict, key: str) -> Any:
    v = row.get(key)
    return None if isinstance(v, float) and math.isnan(v) else v


def judge(row: dict, label: str, c: IsolationCriteria) -> dict[str, Any]:
    """One run's verdict for one identifier: true and identified families, success, the
    time to isolate (s from the onset; the family's ``identified_since_s``), size and
    station errors."""
    injected = bool(_value(row, "damage.injected"))
    true = _family(_value(row, "damage.kind") if injected else None,
                   _value(row, "damage.surface"), _value(row, "damage.side"))  # fmt: skip
    got = _family(_value(row, f"{label}.identified.kind"),
                  _value(row, f"{label}.identified.surface"),
                  _value(row, f"{label}.identified.side"))  # fmt: skip
    out: dict[str, Any] = {"true": true, "identified": got, "t_isolate_s": None,
                           "size_error": None, "station_error_m": None}  # fmt: skip
    if true == "none":
        out["success"] = got == "none"
        return out
    onset = _value(row, "damage.onset_s")
    since = _value(row, f"{label}.identified_since_s")
    if got == true and since is not None and onset is not None:
        out["t_isolate_s"] = max(0.0, since - onset)
    size_true = _value(row, "damage.size_panels") or 0.0
    size = _value(row, f"{label}.identified.size_panels")
    if size is not None:
        out["size_error"] = size - size_true
    st_true, st = _value(row, "damage.station_m"), _value(row, f"{label}.identified.station_m")
    if st_true is not None and st is not None:
        out["station_error_m"] = st - st_true
    ok = got == true and out["t_isolate_s"] is not None and out["t_isolate_s"] <= c.within_s
    kind = _value(row, "damage.kind")
    if ok and kind != "control":
        ok = out["size_error"] is not None and abs(out["size_error"]) <= size_bound(
            size_true, c.size_panels, c.size_fraction
        )
    if ok and kind == "hole":
        ok = out["station_error_m"] is not None and abs(out["station_error_m"]) <= c.station_m
    out["success"] = bool(ok)
    return out


def identification_summary(results, c: IsolationCriteria | None = None) -> dict[str, dict]:
    """Per identifier label: ``confusion`` {true: {identified: count}}, ``by_family``
    {true: {runs, success, rate, ci95, t_isolate_median_s, size_abs_error_median,
    station_abs_error_median_m}}, ``overall`` (damaged runs) and ``false_identifications``
    (undamaged runs with an answer other than "none"). ``results``: the campaign's rows."""
    import numpy as np  # noqa: PLC0415

    c = c or IsolationCriteria()
    ok = results[results["status"] == "completed"]
    labels = sorted({col.removesuffix(".identified.kind") for col in ok.columns
                     if col.endswith(".identified.kind")})  # fmt: skip
    out: dict[str, dict] = {}
    for label in labels:
        verdicts = [judge(r, label, c) for r in ok.to_dict("records")]
        confusion: dict[str, dict[str, int]] = {}
        for v in verdicts:
            confusion.setdefault(v["true"], {}).setdefault(v["identified"], 0)
            confusion[v["true"]][v["identified"]] += 1
        by_family = {}
        for fam in sorted(confusion):
            vs = [v for v in verdicts if v["true"] == fam]
            k = sum(v["success"] for v in vs)
            ti = [v["t_isolate_s"] for v in vs if v["t_isolate_s"] is not None]
            se = [abs(v["size_error"]) for v in vs if v["size_error"] is not None]
            st = [abs(v["station_error_m"]) for v in vs if v["station_error_m"] is not None]
            by_family[fam] = {
                "runs": len(vs), "success": k, "rate": k / len(vs), "ci95": wilson(k, len(vs)),
                "t_isolate_median_s": float(np.median(ti)) if ti else None,
                "size_abs_error_median": float(np.median(se)) if se else None,
                "station_abs_error_median_m": float(np.median(st)) if st else None,
            }  # fmt: skip
        damaged = [v for v in verdicts if v["true"] != "none"]
        undamaged = [v for v in verdicts if v["true"] == "none"]
        k = sum(v["success"] for v in damaged)
        false = sum(not v["success"] for v in undamaged)
        out[label] = {
            "confusion": confusion,
            "by_family": by_family,
            "overall": {"runs": len(damaged), "success": k,
                        "rate": k / len(damaged) if damaged else None,
                        "ci95": wilson(k, len(damaged))},
            "false_identifications": {"runs": len(undamaged), "false": false,
                                      "ci95": wilson(false, len(undamaged))},
            "t_isolate_s": [v["t_isolate_s"] for v in damaged],
        }  # fmt: skip
    return out


def identification_lines(summary: dict[str, dict]) -> list[str]:
    """The report's Markdown section."""
    lines: list[str] = []
    for label, s in summary.items():
        o, f = s["overall"], s["false_identifications"]
        lines += ["", f"## Identification: {label}", ""]
        if not s["by_family"]:
            lines.append("No completed run to judge.")
            continue
        if o["runs"]:
            lines.append(f"Damaged runs identified (kind, surface, side within 5 s and staying; "
                         f"size, station): {o['success']}/{o['runs']} = {o['rate']:.1%}, "
                         f"Wilson 95 % {o['ci95'][0]:.1%}..{o['ci95'][1]:.1%}.")  # fmt: skip
        if f["runs"]:
            lines.append(f"Undamaged runs with a false identification: {f['false']}/{f['runs']} "
                         f"(Wilson 95 % {f['ci95'][0]:.1%}..{f['ci95'][1]:.1%}).")  # fmt: skip
        cols = ["true family", "runs", "identified", "rate", "95 % interval",
                "t isolate median s", "size error median (abs)",
                "station error median (abs) m"]  # fmt: skip
        lines += ["", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        for fam, b in s["by_family"].items():
            cells = [fam, str(b["runs"]), str(b["success"]), f"{b['rate']:.0%}",
                     f"{b['ci95'][0]:.0%}..{b['ci95'][1]:.0%}",
                     *("–" if b[k] is None else f"{b[k]:.2f}" for k in
                       ("t_isolate_median_s", "size_abs_error_median",
                        "station_abs_error_median_m"))]  # fmt: skip
            lines.append("| " + " | ".join(cells) + " |")
    return lines


def identification_plots(out: Path, summary: dict[str, dict]) -> list[Path]:
    """The confusion matrix (``report-confusion-<label>.png``) and the time-to-isolate CDF
    (``report-isolation.png``)."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    import numpy as np  # noqa: PLC0415

    made = []
    for label, s in summary.items():
        conf = s["confusion"]
        if not conf:  # no completed run: nothing to draw (the report lists the runs)
            continue
        rows = sorted(conf)
        cols = sorted({g for r in conf.values() for g in r} | set(rows))
        m = np.array([[conf[r].get(g, 0) for g in cols] for r in rows], dtype=float)
        frac = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
        # room for the labels (the columns' rotated 60°) and the title, even for one row
        text = 0.075 * max(len(f) for f in cols)  # inches
        fig, ax = plt.subplots(figsize=(1.0 + text + 0.55 * len(cols),
                                        1.2 + text + 0.45 * len(rows)))  # fmt: skip
        ax.imshow(frac, cmap="Blues", vmin=0, vmax=1)
        for i in range(len(rows)):
            for j in range(len(cols)):
                if m[i, j]:
                    ax.text(j, i, f"{int(m[i, j])}", ha="center", va="center", fontsize=8,
                            color="white" if frac[i, j] > 0.5 else "black")  # fmt: skip
        ax.set_xticks(range(len(cols)), cols, rotation=60, ha="right", fontsize=8)
        ax.set_yticks(range(len(rows)), rows, fontsize=8)
        ax.set_xlabel("identified")
        ax.set_ylabel("true")
        ax.set_title(f"{label}: true vs identified family (runs)")
        fig.tight_layout()
        path = out / f"report-confusion-{safe_label(label)}.png"  # (a label may hold a /)
        fig.savefig(path, dpi=110)
        plt.close(fig)
        made.append(path)
    damaged = {label: s["t_isolate_s"] for label, s in summary.items() if s["t_isolate_s"]}
    if not damaged:  # an undamaged campaign: no time to isolate to draw
        return made
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for label, times in damaged.items():
        t = np.sort([v for v in times if v is not None])
        ax.step(np.concatenate([[0.0], t]), np.arange(len(t) + 1) / len(times), where="post",
                label=label)  # fmt: skip
    ax.axvline(5.0, color="grey", lw=0.8, ls="--")
    ax.set_xlabel("time from the onset to the right family, staying (s)")
    ax.set_ylabel("fraction of damaged runs")
    ax.legend()
    fig.tight_layout()
    path = out / "report-isolation.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    made.append(path)
    return made
