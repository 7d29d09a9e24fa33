"""The identification part of a campaign's report (docs/identification.md, "Campaigns"):
what counts as identified, the confusion counts and intervals, and the figures."""

from __future__ import annotations

import warnings

import pandas as pd
import pytest

from testbed.experiment.identification_report import (
    IsolationCriteria,
    identification_plots,
    identification_summary,
    judge,
)


def _row(kind="tip", surface="Wing", side="right", size=8, station=None, got=None,
         since=11.0, onset=10.0, **over):  # fmt: skip
    """One campaign row: the truth's damage and F4's answer (the same unless ``got``)."""
    g = {"kind": kind, "surface": surface, "side": side, "size": size, "station": station}
    g.update(got or {})
    return {"status": "completed", "damage.injected": kind != "none", "damage.kind": kind,
            "damage.surface": surface, "damage.side": side, "damage.size_panels": size,
            "damage.station_m": station, "damage.onset_s": onset,
            "F4.identified.kind": g["kind"], "F4.identified.surface": g["surface"],
            "F4.identified.side": g["side"], "F4.identified.size_panels": g["size"],
            "F4.identified.station_m": g["station"], "F4.identified_since_s": since,
            **over}  # fmt: skip


C = IsolationCriteria()


def test_a_tip_within_the_bounds_is_identified_and_its_time_is_from_the_onset():
    v = judge(_row(since=12.5), "F4", C)
    assert v["success"] and v["t_isolate_s"] == pytest.approx(2.5)
    assert (v["true"], v["identified"]) == ("tip Wing right", "tip Wing right")


@pytest.mark.parametrize(
    ("row", "why"),
    [
        (_row(size=8, got={"size": 10}), "2 panels off 8: over max(1, 0.8)"),
        (_row(size=30, got={"size": 33.5}), "3.5 panels off 30: over max(1, 3)"),
        (_row(since=15.5), "settled 5.5 s after the onset"),
        (_row(since=None), "never settled"),
        (_row(got={"side": "left"}), "the wrong side"),
        (_row(kind="hole", size=8, station=5.0, got={"station": 5.8}), "0.8 m off"),
    ],
)
def test_what_does_not_count(row, why):
    assert not judge(row, "F4", C)["success"], why


def test_the_bounds_themselves_count():
    assert judge(_row(size=30, got={"size": 33.0}), "F4", C)["success"]  # 10 % of 30
    assert judge(_row(size=8, got={"size": 9}), "F4", C)["success"]  # 1 panel
    assert judge(_row(kind="hole", station=5.0, got={"station": 5.75}), "F4", C)["success"]


def test_a_lost_control_is_not_judged_on_size():
    row = _row(kind="control", surface="Wing", side="left", size=12, got={"size": 7.5})
    assert judge(row, "F4", C)["success"]


def test_an_undamaged_run_counts_only_when_the_answer_is_none():
    none = _row(kind="none", surface=None, side=None, size=0, since=None)
    assert judge(none, "F4", C)["success"]
    false = _row(kind="none", surface=None, side=None, size=0,
                 got={"kind": "tip", "surface": "Fin", "side": None, "size": 4})  # fmt: skip
    assert not judge(false, "F4", C)["success"]
    assert judge(false, "F4", C)["identified"] == "tip Fin"


def test_summary_counts_the_confusion_and_gives_wilson_intervals():
    rows = [_row(), _row(since=12.0), _row(got={"kind": "hole", "station": 12.6}),
            _row(kind="none", surface=None, side=None, size=0, since=None),
            _row(status="failed")]  # fmt: skip
    s = identification_summary(pd.DataFrame(rows))["F4"]
    assert s["confusion"] == {"tip Wing right": {"tip Wing right": 2, "hole Wing right": 1},
                              "none": {"none": 1}}  # fmt: skip
    o = s["overall"]
    assert (o["runs"], o["success"]) == (3, 2)
    # Wilson's score interval for 2 of 3 at z = 1.96, worked by hand
    assert o["ci95"] == pytest.approx((0.2077, 0.9385), abs=5e-4)
    assert s["false_identifications"]["runs"] == 1 and s["false_identifications"]["false"] == 0
    assert s["by_family"]["tip Wing right"]["t_isolate_median_s"] == pytest.approx(1.5)


def test_plots_of_an_undamaged_campaign_draw_no_empty_isolation_figure(tmp_path):
    rows = [_row(kind="none", surface=None, side=None, size=0, since=None)] * 3
    summary = identification_summary(pd.DataFrame(rows))
    damaged = identification_summary(pd.DataFrame([_row(), _row(since=13.0)]))
    with warnings.catch_warnings():
        # an empty legend warned before, and one row's figure had no room for its labels
        warnings.simplefilter("error")
        made = identification_plots(tmp_path, summary)
        assert [p.name for p in made] == ["report-confusion-F4.png"]
        names = [p.name for p in identification_plots(tmp_path, damaged)]
    assert names == ["report-confusion-F4.png", "report-isolation.png"]


def test_the_size_bound_is_one_panel_or_a_tenth_of_the_true_size():
    from testbed.experiment.identification_report import size_bound

    assert size_bound(8.0) == 1.0 and size_bound(10.0) == 1.0
    assert size_bound(16.0) == pytest.approx(1.6) and size_bound(-20.0) == pytest.approx(2.0)
    # F4's size is judged by it: 16 panels sized 17.5 is inside, 17.7 outside
    assert judge(_row(size=16, got={"size": 17.5}), "F4", C)["success"]
    assert not judge(_row(size=16, got={"size": 17.7}), "F4", C)["success"]


def test_a_size_estimate_enters_the_bound_sooner_than_one_panel_on_a_large_damage():
    """F3's t_within_bound_s: the first time from the onset after which |θ − θ_true| stays
    within max(1 panel, 10 %); t_converge_s: within ±1 panel (16 true: 1.6 against 1)."""
    import numpy as np

    from testbed.experiment.metrics import _theta_summary

    t = np.arange(0.0, 20.0, 0.5)
    th = np.where(t < 10.0, 0.0, np.where(t < 12.0, 10.0, 17.3))  # onset 10 s, 17.3 from 12 s
    true = np.where(t < 10.0, 0.0, 16.0)
    out = _theta_summary(t, th, true, 10.0)
    assert out["t_within_bound_s"] == pytest.approx(2.0) and out["t_converge_s"] is None
    out = _theta_summary(t, np.where(t < 12.0, th, 16.4), true, 10.0)
    assert out["t_within_bound_s"] == pytest.approx(2.0) == out["t_converge_s"]
