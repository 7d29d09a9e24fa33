"""Campaigns (testbed.experiment.campaign; docs/campaigns.md): the file's checks, the runs'
expansion and stable ids, and end to end on a Dask LocalCluster — resume, a failing run,
results independent of the worker count, and a SIGTERM half-way."""

import json
import math
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from testbed.common.errors import InputError, InputWarning
from testbed.experiment.campaign import (
    execute_run,
    issue_run_warnings,
    load_campaign,
    row_problem,
    run_campaign,
    run_key,
)
from testbed.experiment.campaign_report import wilson, write_report

SMALL = """scenario = ["flyable-tip", "flyable-hole"]
seeds = 2
filters = ["F2"]
[overrides]
"simulation.duration_s" = 4
"""


def write(tmp_path, text, name="c.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ('scenario = "flyable-tip"\nseeds = 2\nbogus = 1\n', 3, "unknown key 'bogus'"),
        ('scenario = "nope"\nseeds = 2\n', 1, "not a built-in"),
        ('scenario = "flyable-tip"\nseeds = 0\n', 2, "count 1..100000"),
        ('scenario = "flyable-tip"\nseeds = [1, 1]\n', 2, "listed twice"),
        ('scenario = "flyable-tip"\nseeds = 2\nfilters = ["F9"]\n', 3, "not among"),
        ('scenario = "flyable-tip"\nseeds = 2\n[grid]\n"simulation.duration_s" = []\n', 4,
         "non-empty list"),
        ('scenario = "flyable-tip"\nseeds = 2\n[overrides]\n"simulation.bogus" = 3\n', 4,
         "unknown key 'bogus'"),
        ('scenario = "flyable-tip"\nseeds = 2\n[grid]\n"initial.altitude_m" = [3000, -9e9]\n', 4,
         "altitude_m"),
        ('scenario = "flyable-tip"\nseeds = 2\n[random]\ndraws = 2\n"initial.altitude_m" = '
         '{ uniform = [5, 1] }\n', 5, "lo < hi"),
        ('scenario = "flyable-tip"\nseeds = 2\n[random]\ndraws = 2\n"x.y" = { poisson = [1] }\n',
         5, "expected one of"),
        # before: read and ignored (each run's seed is one of seeds), or the same runs twice
        ('scenario = "flyable-tip"\nseeds = 2\n[overrides]\nseed = 5\n', 4,
         "overrides 'seed': each run's noise seed is one of the campaign's seeds"),
        ('scenario = "flyable-tip"\nseeds = 2\n[grid]\nseed = [1, 2]\n', 4, "grid 'seed'"),
        # before: two runs of one id, run twice (at once on two workers) into one row
        ('scenario = "flyable-tip"\nseeds = 2\n[grid]\n"simulation.duration_s" = [4, 5, 4.0]\n',
         4, "grid 'simulation.duration_s': the value 4.0 is listed twice"),
        ('scenario = "flyable-tip"\nseeds = 2\n[grid]\ndamage = [{ kind = "tip", surface = '
         '"Wing", side = "left", strips = 2 }, { kind = "tip", surface = "Wing", side = '
         '"left", strips = 2 }]\n', 4, "is listed twice"),
        ('scenario = "flyable-tip"\nseeds = 2\nfilters = ["F2", "F2"]\n', 3,
         "filters: 'F2' is listed twice"),
        # an unquoted dotted key is TOML's table of its own (before: as an override it
        # replaced the scenario's whole [simulation]; in [grid] 'expected a non-empty list')
        ('scenario = "flyable-tip"\nseeds = 2\n[overrides]\nsimulation.duration_s = 4\n', 4,
         'overrides: simulation.duration_s = … unquoted is TOML\'s dotted key, a table '
         "'simulation' of its own (it would replace the scenario's whole [simulation]): quote "
         'the scenario key, "simulation.duration_s" = …'),
        ('scenario = "flyable-tip"\nseeds = 2\n[grid]\nx = [1]\ninitial . altitude_m = [3000]\n',
         5, '"initial.altitude_m" = …'),
        ('scenario = "flyable-tip"\nseeds = 2\n[random]\ndraws = 2\ndamage.strips = { choice '
         "= [2, 3] }\n", 5, "random: damage.strips = … unquoted"),
        # a told damage the lattice refuses: before anything runs (before: each run failed)
        ('scenario = "flyable-tip"\nseeds = 2\n[grid]\nprior = [{ mode = "given", damage = '
         '{ kind = "tip", surface = "Fin", side = "left", strips = 1 } }]\n', 4,
         "filter 'F1-heavy': the prior's damage: unknown surface 'Fin'"),
    ],
)  # fmt: skip
def test_campaign_file_errors_name_the_line(tmp_path, text, line, words):
    with pytest.raises(InputError) as e:
        load_campaign(write(tmp_path, text))
    assert words in str(e.value) and e.value.line == line, str(e.value)


def test_runs_are_the_product_with_stable_ids(tmp_path):
    text = ('scenario = ["flyable-tip", "flyable-hole"]\nseeds = [3, 5]\n[grid]\n'
            '"simulation.duration_s" = [4, 5, 6]\n[random]\ndraws = 2\nseed = 4\n'
            '"initial.altitude_m" = { uniform = [2500, 3500] }\n')  # fmt: skip
    c = load_campaign(write(tmp_path, text))
    assert len(c.tasks) == 2 * 3 * 2 * 2
    assert c.varied == ("scenario", "simulation.duration_s", "initial.altitude_m")
    again = load_campaign(write(tmp_path, text))
    assert [t.run_id for t in again.tasks] == [t.run_id for t in c.tasks]
    assert len({t.run_id for t in c.tasks}) == len(c.tasks)
    more = load_campaign(write(tmp_path, text.replace("[3, 5]", "[3, 5, 7]")))
    assert {t.run_id for t in c.tasks} < {t.run_id for t in more.tasks}
    assert len(more.tasks) - len(c.tasks) == 2 * 3 * 2


def test_a_repeated_random_draw_is_a_case_of_its_own(tmp_path):
    """`choice` draws repeat values (six draws of two): each draw keeps its own runs, with
    ids stable on a re-read, and the first occurrence of a value keeps the id it has in a
    campaign where it is not repeated."""
    text = ('scenario = "flyable-tip"\nseeds = [3]\n[random]\ndraws = 6\nseed = 1\n'
            '"damage.strips" = { choice = [2, 3] }\n')  # fmt: skip
    c = load_campaign(write(tmp_path, text))
    values = [t.values["damage.strips"] for t in c.tasks]
    assert len(set(values)) == 2 and len(c.tasks) == 6
    assert len({t.run_id for t in c.tasks}) == 6 and len({t.case_id for t in c.tasks}) == 6
    again = load_campaign(write(tmp_path, text))
    assert [t.run_id for t in again.tasks] == [t.run_id for t in c.tasks]
    once = load_campaign(write(tmp_path, text.replace("draws = 6", "draws = 1")))
    first = next(t for t in c.tasks if t.values == once.tasks[0].values)
    assert once.tasks[0].run_id == first.run_id


def test_a_runs_warnings_are_in_its_row_and_issued_once(tmp_path, recwarn):
    """The onset after the run's end: the worker's run records the warning in its row
    (not printed there), the calling process issues it once for two runs."""
    text = ('scenario = "flyable-tip"\nseeds = 2\n[overrides]\n"simulation.duration_s" = 1\n'
            '"damage.onset_s" = 5\n')  # fmt: skip
    rows = [execute_run(t) for t in load_campaign(write(tmp_path, text)).tasks]
    assert not [w for w in recwarn if issubclass(w.category, InputWarning)]
    assert all("onset_s = 5 s is not before the run's end" in r["warnings"] for r in rows)
    assert all(r["status"] == "completed" and row_problem(r) is None for r in rows)
    issued: set[str] = set()
    with pytest.warns(InputWarning) as shown:
        for r in rows:
            issue_run_warnings(r, issued)
    assert len(shown) == 1 and rows[0]["run_id"] in str(shown[0].message)


def test_wilson_interval():
    """Wilson (1927): 0 of 10 → [0, 0.278], 10 of 10 → [0.722, 1], 5 of 10 → [0.237, 0.763]."""
    assert wilson(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)


def _metrics(frame):
    drop = [c for c in frame.columns if c == "worker" or "wall_s" in c or "real_time" in c]
    return frame.drop(columns=drop).sort_values("run_id").reset_index(drop=True)


def test_campaign_end_to_end_on_a_local_cluster(tmp_path):
    """2 cases × 2 seeds on 2 workers, then on 1: the same rows (worker count does not
    change results); a re-run does nothing new; the report has the cases."""
    c = load_campaign(write(tmp_path, SMALL))
    two = run_campaign(c, tmp_path / "two", workers=2)
    assert (two.total, two.ran, two.failed) == (4, 4, 0)
    one = run_campaign(c, tmp_path / "one", workers=1)
    a = pd.read_parquet(two.results)
    b = pd.read_parquet(one.results)
    assert len(a) == 4 and set(a["status"]) == {"completed"}
    pd.testing.assert_frame_equal(_metrics(a), _metrics(b))
    again = run_campaign(c, tmp_path / "two", workers=2)
    assert (again.skipped, again.ran) == (4, 0) and again.wall_s < 0.5 * two.wall_s
    md = write_report(tmp_path / "two").read_text()
    assert "scenario=flyable-tip" in md and "| F2 |" in md
    assert (tmp_path / "two" / "report-convergence.png").is_file()


def test_a_failing_run_is_a_row(tmp_path):
    """A run whose trim cannot converge (a six-DOF speed below the stall, on purpose) is one
    row with its error."""
    text = ('scenario = "sixdof-tip"\nseeds = 1\n[overrides]\n"simulation.duration_s" = 2\n'
            '[grid]\n"initial.speed_kt" = [60.0]\n')  # fmt: skip
    out = run_campaign(load_campaign(write(tmp_path, text)), tmp_path / "f", workers=1)
    rows = pd.read_parquet(out.results)
    assert len(rows) == 1 and rows["status"][0] == "no_trim" and "no trim" in rows["error"][0]
    assert out.failed == 1


def test_a_sixdof_row_has_the_tracking_and_the_trim(tmp_path):
    """A six-DOF run's row carries the inner loop's tracking and the trim, the summary's
    figures as `testbed run` prints them (the same run flown alone, compared exactly)."""
    from testbed.experiment.scenario import load_scenario
    from testbed.experiment.simulate import simulate

    text = 'scenario = "sixdof-tip"\nseeds = 1\n[overrides]\n"simulation.duration_s" = 2\n'
    out = run_campaign(load_campaign(write(tmp_path, text)), tmp_path / "six", workers=1)
    row = pd.read_parquet(out.results).iloc[0]
    alone = simulate(load_scenario("sixdof-tip", {"simulation.duration_s": 2.0}),
                     seed=int(row["seed"]), plots=False).summary  # fmt: skip
    for key in ("rms_phi_error_deg", "rms_alpha_error_deg", "rms_beta_error_deg"):
        assert row[f"tracking.{key}"] == alone["tracking"][key] > 0.0
    assert row["trim.alpha_deg"] == alone["trim"]["alpha_deg"]
    assert row["trim.deflections_deg.elevator"] == alone["trim"]["deflections_deg"]["elevator"]


def test_sigterm_half_way_then_resume(tmp_path):
    """SIGTERM to `testbed campaign` while runs are in flight: the finished rows stay; the
    re-run completes the campaign with no duplicate and no missing row."""
    text = SMALL.replace("seeds = 2", "seeds = 6").replace("= 4\n", "= 8\n")
    camp = write(tmp_path, text)
    out = tmp_path / "k"
    cmd = [sys.executable, "-m", "testbed.cli", "campaign", str(camp), "--out", str(out),
           "--workers", "1", "--quiet"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    rows = out / "rows"
    t0 = time.time()
    while time.time() - t0 < 120 and len(list(rows.glob("*.json")) if rows.is_dir() else []) < 2:
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=120)
    assert proc.returncode == 143
    first = len(list(rows.glob("*.json")))
    assert 2 <= first < 12
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    final = pd.read_parquet(out / "results.parquet")
    assert len(final) == 12 and final["run_id"].is_unique
    assert f"{first} already done" in done.stdout
    assert json.loads((out / "campaign.json").read_text())["runs"] == 12
    assert not [p for p in rows.iterdir() if p.name.startswith(".")]  # no torn files left
    assert os.path.getsize(out / "results.parquet") > 0


def test_the_monte_carlo_campaign_files_load():
    """scripts/campaigns/ (the README's Monte-Carlo table): 2 scenarios × 20 seeds each."""
    from conftest import ROOT

    for name in ("monte-carlo-flyable", "monte-carlo-paper"):
        c = load_campaign(ROOT / "scripts" / "campaigns" / f"{name}.toml")
        assert len(c.tasks) == 40 and c.varied == ("scenario",)
        assert c.settings["steady_after_s"] == 10.0 and c.within_s == 10.0
    live = load_campaign(ROOT / "scripts" / "campaigns" / "envelope-live.toml")
    assert len(live.tasks) == 48 and live.within_s == 3.0
    onsets = {t.values["damage.onset_s"] for t in live.tasks}
    assert len(onsets) == 4 and all(8.0 <= o <= 12.0 for o in onsets)


def test_shared_systems_change_no_result():
    """Runs in one process share their geometry's VLM system (a campaign worker's reuse):
    a run after others gives the summary a fresh process gives."""
    from testbed.experiment.scenario import load_scenario
    from testbed.experiment.simulate import simulate
    from testbed.experiment.truth import _cached_system

    def summary(name, seed):
        s = simulate(load_scenario(name, {"simulation.duration_s": 5}), seed=seed).summary
        return json.dumps({k: v for k, v in s["filters"].items()}, sort_keys=True, default=str)

    def clean(text):
        d = json.loads(text)
        return {f: {k: v for k, v in m.items() if "wall" not in k} for f, m in d.items()}

    _cached_system.cache_clear()
    fresh = summary("flyable-hole", 4)
    summary("flyable-tip", 1)
    again = summary("flyable-hole", 4)
    assert _cached_system.cache_info().hits >= 2
    assert clean(fresh) == clean(again)


def test_a_killed_worker_loses_no_run(tmp_path):
    """A worker process killed (SIGKILL) in mid-campaign: its run is done again elsewhere
    and every run has one completed row."""
    import threading

    text = SMALL.replace('_s" = 4', '_s" = 30').replace("seeds = 2", "seeds = 4")
    c = load_campaign(write(tmp_path, text))
    assert len(c.tasks) == 8
    out = tmp_path / "kill"
    result = {}
    th = threading.Thread(target=lambda: result.update(o=run_campaign(c, out, workers=2)))
    th.start()
    rows, t0, killed = out / "rows", time.time(), None
    while time.time() - t0 < 120 and killed is None:
        done = sorted(rows.glob("*.json")) if rows.is_dir() else []
        if done:  # the worker process that wrote the first row (its nanny restarts it)
            killed = int(json.loads(done[0].read_text())["worker"].rsplit(":", 1)[1])
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.1)
    th.join(timeout=300)
    assert killed is not None and result["o"].ran == 8
    final = pd.read_parquet(out / "results.parquet")
    assert len(final) == 8 and final["run_id"].is_unique
    assert set(final["status"]) == {"completed"}


def test_two_key_grid_report_has_a_heat_map(tmp_path):
    text = ('scenario = "flyable-hole"\nseeds = 1\nfilters = ["F2"]\n[overrides]\n'
            '"simulation.duration_s" = 4\n[grid]\n"filter.2.q_param" = [0.01, 0.02]\n'
            '"initial.altitude_m" = [2800.0, 3200.0]\n')  # fmt: skip
    c = load_campaign(write(tmp_path, text))
    assert len(c.tasks) == 4 and c.varied == ("filter.2.q_param", "initial.altitude_m")
    run_campaign(c, tmp_path / "g", workers=1)
    write_report(tmp_path / "g")
    rows = json.loads((tmp_path / "g" / "report.json").read_text())
    assert len(rows) == 4 and {r["filter"] for r in rows} == {"F2"}
    assert (tmp_path / "g" / "report-heatmap.png").is_file()


def test_a_grid_of_onsets_with_never_gathers_and_maps(tmp_path):
    """A grid (or [random] choice) mixing onset times and "never": the results file holds
    the varied column as text and the heat map finds every cell (before: a pyarrow
    ArrowTypeError traceback when gathering the rows, the campaign's results never
    written)."""
    from testbed.experiment.campaign_report import _success_heatmap  # noqa: PLC0415

    text = ('scenario = "flyable-tip"\nseeds = 1\nfilters = ["F2"]\n[overrides]\n'
            '"simulation.duration_s" = 1\n[grid]\n"damage.onset_s" = [0.5, "never"]\n'
            '"damage.strips" = [2, 3]\n')  # fmt: skip
    outcome = run_campaign(load_campaign(write(tmp_path, text)), tmp_path / "g", workers=1)
    assert outcome.ran == 4 and outcome.failed == 0
    table = pd.read_parquet(tmp_path / "g" / "results.parquet")
    assert sorted(table["value.damage.onset_s"]) == ["0.5", "0.5", "never", "never"]
    assert set(table["value.damage.strips"]) == {2, 3}  # one kind: as it was
    md = write_report(tmp_path / "g").read_text()
    assert "damage.onset_s=never, damage.strips=2 | F2 |" in md, md
    assert "damage.onset_s=0.5, damage.strips=3 | F2 |" in md, md
    info = json.loads((tmp_path / "g" / "campaign.json").read_text())
    rows = json.loads((tmp_path / "g" / "report.json").read_text())
    fig = _success_heatmap(table[table["status"] == "completed"], rows, info["varied"], info)
    cells = fig.axes[0].images[0].get_array().filled(float("nan"))
    assert cells.shape == (2, 2) and not pd.isna(cells).any(), cells  # each cell found


def test_an_existing_scheduler(tmp_path):
    """--scheduler: the campaign runs on a cluster it did not start (and leaves it up)."""
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:  # fmt: skip
        text = SMALL.replace('"flyable-tip", ', "")
        out = run_campaign(load_campaign(write(tmp_path, text)), tmp_path / "s",
                           scheduler=cluster.scheduler_address)  # fmt: skip
        assert (out.ran, out.failed) == (2, 0)
        assert len(cluster.scheduler.workers) == 1  # still up


def test_cli_campaign_prints_the_dashboard(tmp_path):
    """`testbed campaign` prints the Dask dashboard's address, the summary line, and writes
    the report; a second call resumes (nothing to run)."""
    camp = write(tmp_path, SMALL.replace('"flyable-tip", ', ""))
    cmd = [sys.executable, "-m", "testbed.cli", "campaign", str(camp), "--out",
           str(tmp_path / "o"), "--workers", "1"]  # fmt: skip
    first = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert first.returncode == 0, first.stderr
    assert "dashboard: http://" in first.stderr and "2 run now" in first.stdout
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert again.returncode == 0 and "2 already done, 0 run now" in again.stdout
    assert (tmp_path / "o" / "report.md").is_file()


def test_a_single_run_runs_in_this_process(tmp_path):
    """One run to do: no cluster (it could only start later), the run in the calling
    process; the same row as on a worker, but for the worker, the timings and round-off."""
    one = SMALL.replace('"flyable-tip", ', "").replace("seeds = 2", "seeds = 1")
    c = load_campaign(write(tmp_path, one))
    here = run_campaign(c, tmp_path / "here", workers=2)
    assert (here.ran, here.dashboard) == (1, None)
    row = pd.read_parquet(here.results)
    assert row["worker"][0].endswith(f":{os.getpid()}")
    two = SMALL.replace('"flyable-tip", ', "")  # the same run and one more: a cluster
    there = run_campaign(load_campaign(write(tmp_path, two, "d.toml")), tmp_path / "there",
                         workers=1)  # fmt: skip
    rows = pd.read_parquet(there.results)
    assert there.dashboard is None or there.dashboard.startswith("http")
    same = rows[rows["run_id"] == row["run_id"][0]]
    assert len(same) == 1 and not same["worker"].iloc[0].endswith(f":{os.getpid()}")
    keep = [k for k in row.columns if k != "worker" and "wall" not in k and "real_time" not in k]
    # a one-row table keeps a missing value as None where a longer one has NaN; the
    # numbers agree to round-off: the workers' BLAS runs one thread (Dask's default
    # environment), this process's its default (measured: 1e-14 relative)
    a, b = ({k: v for k, v in f[keep].iloc[0].to_dict().items() if not pd.isna(v)}
            for f in (row, same))  # fmt: skip
    assert a.keys() == b.keys()
    for k, v in a.items():
        assert v == (pytest.approx(b[k], rel=1e-12) if isinstance(v, float) else b[k]), k


def test_a_grid_of_nested_tables_and_cluster_arrays(tmp_path):
    """A grid over whole tables that nest (a [prior] with the damage it tells) or over
    [[damage]] arrays: the runs' rows hold such a value as its JSON text, so the results
    file and the report read back what the campaign wrote (before: "not a campaign row",
    after every run had flown)."""
    told = {"mode": "given", "damage": {"kind": "tip", "surface": "Wing", "side": "left",
                                        "strips": 1}}  # fmt: skip
    clusters = [{"kind": "tip", "surface": "Wing", "side": side, "strips": 3}
                for side in ("left", "right")]  # fmt: skip
    text = ('scenario = "flyable-tip"\nseeds = 1\nfilters = ["F2"]\n[overrides]\n'
            '"simulation.duration_s" = 1\n[grid]\n'
            'prior = [{ mode = "given", damage = { kind = "tip", surface = "Wing", '
            'side = "left", strips = 1 } }]\n'
            'damage = [[{ kind = "tip", surface = "Wing", side = "left", strips = 3 }, '
            '{ kind = "tip", surface = "Wing", side = "right", strips = 3 }]]\n')  # fmt: skip
    outcome = run_campaign(load_campaign(write(tmp_path, text)), tmp_path / "out")
    assert (outcome.ran, outcome.failed) == (1, 0)
    row = pd.read_parquet(outcome.results).iloc[0]
    assert json.loads(row["value.prior"]) == told
    assert json.loads(row["value.damage"]) == clusters
    write_report(tmp_path / "out")  # reads the rows back
    assert " | F2 | 1 | 0 | " in (tmp_path / "out" / "report.md").read_text()  # 1 run, 0 failed


def test_damaged_folders_fail_clearly(tmp_path):
    """A campaign folder whose files were damaged: the report says which file and what to
    do (no traceback); a row this code did not write is done again; a malformed scheduler
    address is refused before connecting."""
    c = load_campaign(write(tmp_path, 'scenario = "flyable-tip"\nseeds = 1\nfilters = ["F2"]\n'
                            '[overrides]\n"simulation.duration_s" = 3\n'))  # fmt: skip
    out = tmp_path / "out"
    first = run_campaign(c, out, workers=1)
    (out / "rows" / "zzzz.json").write_text("[1, 2, 3]")  # foreign or hand-edited
    row = next((out / "rows").glob("*.json"))
    bad = json.loads(row.read_text())
    bad["status"] = 5
    row.write_text(json.dumps(bad))
    with pytest.warns(InputWarning, match="not a row this code writes") as caught:
        again = run_campaign(c, out, workers=1)
    assert {str(w.message).split(":")[0] for w in caught} == {
        str(out / "rows" / "zzzz.json"),
        str(row),
    }
    assert (again.ran, again.skipped) == (1, 0) and first.total == 1
    (out / "results.parquet").write_bytes(b"PAR1 truncated")
    with pytest.raises(InputError, match=r"results.parquet: unreadable"):
        write_report(out)
    pd.DataFrame({"x": []}).to_parquet(out / "results.parquet")
    with pytest.raises(InputError, match="no finished run"):
        write_report(out)
    (out / "campaign.json").write_text("xx")
    with pytest.raises(InputError, match=r"campaign.json: unreadable"):
        write_report(out)
    with pytest.raises(InputError, match="scheduler address"):
        run_campaign(c, tmp_path / "s", scheduler="notanaddress")


def test_a_row_whose_seed_was_edited_is_done_again(tmp_path):
    """A row whose seed (or case) was edited by hand no longer names its run: taken as
    done, the run of its file's name would never be flown and the results would hold a
    seed no run had. It is left out with a warning, and the run is done again."""
    c = load_campaign(write(tmp_path, 'scenario = "flyable-tip"\nseeds = 1\nfilters = ["F2"]\n'
                            '[overrides]\n"simulation.duration_s" = 1\n'))  # fmt: skip
    out = tmp_path / "out"
    run_campaign(c, out, workers=1)
    row = next((out / "rows").glob("*.json"))
    edited = json.loads(row.read_text())
    edited["seed"] += 1
    row.write_text(json.dumps(edited))
    with pytest.warns(InputWarning, match=r"is not that of its case_id .* and seed") as caught:
        again = run_campaign(c, out, workers=1)
    assert [str(w.message).split(":")[0] for w in caught] == [str(row)]
    assert (again.ran, again.skipped) == (1, 0)
    assert json.loads(row.read_text())["seed"] == edited["seed"] - 1


def test_a_row_with_an_infinite_figure_is_done_again(tmp_path):
    """A row file whose figure was edited to JSON's 1e999 (which Python reads as inf; this
    code writes a non-finite figure as null): not a row this code writes, left out with a
    warning and the run done again (before: taken as done, its inf in the results)."""
    c = load_campaign(write(tmp_path, 'scenario = "flyable-tip"\nseeds = 1\nfilters = ["F2"]\n'
                            '[overrides]\n"simulation.duration_s" = 1\n'))  # fmt: skip
    out = tmp_path / "out"
    run_campaign(c, out, workers=1)
    row = next((out / "rows").glob("*.json"))
    text = row.read_text()
    figure = json.loads(text)["F2.theta_final"]
    row.write_text(text.replace(f'"F2.theta_final": {json.dumps(figure)}',
                                '"F2.theta_final": 1e999'))  # fmt: skip
    assert json.loads(row.read_text())["F2.theta_final"] == math.inf
    with pytest.warns(InputWarning, match=r"'F2.theta_final' is inf: expected a finite"):
        again = run_campaign(c, out, workers=1)
    assert (again.ran, again.skipped) == (1, 0)
    assert math.isfinite(pd.read_parquet(again.results)["F2.theta_final"].iloc[0])


def test_a_run_with_no_level_flight_writes_a_row_this_code_reads(tmp_path):
    """A live envelope whose true minimum speeds are +inf (no level trim at any speed of a
    15..16 m/s map): the run's row holds them as null, as summary.json does, so that it is
    a row this code reads back (before: +inf in the row, written as JSON's Infinity, the
    row refused and the campaign's gather an error, the run done again at every call)."""
    c = load_campaign(write(tmp_path, 'scenario = "c172-tip"\nseeds = 1\nfilters = ["F3"]\n'
                            '[overrides]\n"simulation.duration_s" = 1\n"damage.onset_s" = 0.5\n'
                            '"envelope.speeds_mps" = [15.0, 16.0]\n'))  # fmt: skip
    row = execute_run(c.tasks[0])
    assert row["status"] == "completed" and row["envelope.true.v_min_limit"] == "no trim"
    assert row["envelope.true.v_min_mps"] is None
    assert row_problem(json.loads(json.dumps(row)), row["run_id"]) is None
    out = tmp_path / "out"
    done = run_campaign(c, out, workers=1)
    assert (done.ran, done.failed) == (1, 0)
    assert pd.read_parquet(done.results)["envelope.true.v_min_mps"].isna().all()
    again = run_campaign(c, out, workers=1)
    assert (again.ran, again.skipped) == (0, 1)


def test_a_row_whose_value_table_holds_an_infinity_is_refused():
    """A table-valued grid entry's numbers are finite (a scenario refuses ``onset_s = inf``):
    a row whose value table was edited to hold inf is not one this code writes (before:
    accepted, the table's numbers the only ones left unchecked)."""
    row = {"run_id": run_key("c", 1), "case_id": "c", "scenario": "s", "seed": 1,
           "status": "completed", "wall_s": 1.0, "error": None,
           "value.damage": {"kind": "tip", "strips": 2, "onset_s": 10.0, "x": None}}  # fmt: skip
    assert row_problem(row, row["run_id"]) is None
    why = row_problem({**row, "value.damage": {**row["value.damage"], "onset_s": -math.inf}})
    assert why is not None and "'onset_s' is not a finite number" in why, why


def test_report_has_the_live_envelope_errors():
    """The live envelope's per-run largest errors become the report's median and 95th
    percentile per case and filter (the larger of the two banks per run)."""
    from testbed.experiment.campaign_report import report_rows

    e = "F3.envelope.max_after_converged"
    rows = pd.DataFrame({
        "case_id": ["a"] * 4, "status": ["completed"] * 4, "scenario": ["sixdof-tip"] * 4,
        "F3.diverged": [False] * 4,
        f"{e}.v_min_pct": [0.1, 0.2, 0.3, None],
        f"{e}.bank_left_deg": [0.05, -0.4, 0.1, None],
        f"{e}.bank_right_deg": [0.2, 0.1, -0.1, None],
    })  # fmt: skip
    (r,) = report_rows(rows, [], 10.0)
    assert r["envelope_v_min_pct_median"] == pytest.approx(0.2)
    assert r["envelope_bank_deg_median"] == pytest.approx(0.2)  # max |·| per run: .2 .4 .1
    assert r["envelope_bank_deg_p95"] == pytest.approx(0.38)


def _worker_view():
    import sys as worker_sys

    warm = worker_sys.modules.get("testbed.experiment.campaign_warm")
    return (os.environ.get("OPENBLAS_NUM_THREADS"), hash("testbed campaign"),
            getattr(warm, "WARM", None), os.getppid())  # fmt: skip


def test_forked_workers_start_warm_in_a_spawned_workers_environment():
    """LocalCluster workers are forked from a process that imported the testbed and flew the
    warm-up run: each starts warm, with the one BLAS thread and the string hashes (Dask's
    fixed hash seed) that a worker spawned by Dask's nanny has."""
    import dask
    import distributed  # noqa: F401 (its configuration)

    from testbed.experiment.campaign import campaign_client

    spawned = subprocess.run([sys.executable, "-c", "print(hash('testbed campaign'))"],
                             env={**os.environ, "PYTHONHASHSEED": "6640"}, capture_output=True,
                             text=True, check=True)  # fmt: skip
    # the nanny's: its configuration's value unless this environment sets one
    nanny = dask.config.get("distributed.nanny.pre-spawn-environ")
    blas = os.environ.get("OPENBLAS_NUM_THREADS", str(nanny["OPENBLAS_NUM_THREADS"]))
    with campaign_client(2) as (client, _):
        client.wait_for_workers(2)
        views = list(client.run(_worker_view).values())
    assert len(views) == 2
    for threads, hashed, warm, parent in views:
        assert (threads, hashed, warm) == (blas, int(spawned.stdout), True)
        assert parent != os.getpid()  # forked by the forkserver, not by this process


def test_the_workers_environment_is_known_before_distributed_is_imported():
    """The forkserver starts before this process imports distributed: the environment it
    gets from Dask's configuration then is the one read once distributed is imported."""
    code = ("import sys\n"
            "from testbed.experiment.campaign import _nanny_environ\n"
            "before = _nanny_environ()\n"
            "assert 'distributed' not in sys.modules\n"
            "import distributed\n"
            "print(before == _nanny_environ(), before['OPENBLAS_NUM_THREADS'])\n")  # fmt: skip
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "3"}  # the nanny keeps a value set here
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          check=True)  # fmt: skip
    assert done.stdout.split() == ["True", "3"]


def test_a_campaign_resolved_in_a_fork_of_the_warmed_process(tmp_path, monkeypatch):
    """`testbed campaign` resolves a new campaign of several runs in a process forked from
    the warmed one (load_campaign_forked): the same runs as load_campaign here, from a
    relative path in this process's working folder; its warnings issued here and its
    InputError whole (file, line, reason)."""
    from conftest import AIRCRAFT

    from testbed.common.resources import scenario_dir
    from testbed.experiment.campaign import load_campaign_forked, prestart_workers

    assert prestart_workers()
    monkeypatch.chdir(tmp_path)
    hinge = "0.0       0.0    0.0   5.796  0.0   20     0.0\n"  # a flap on one section
    avl = (AIRCRAFT / "paper-wing.avl").read_text()
    (tmp_path / "flap.avl").write_text(avl.replace(hinge, hinge + "CONTROL\nflap 1.0 0.7 0 0 "
                                                   "0 1\n", 1))  # fmt: skip
    scn = (scenario_dir() / "flyable-tip.toml").read_text()
    (tmp_path / "s.toml").write_text(scn.replace('"paper-wing"', '"flap.avl"'))
    write(tmp_path, SMALL.replace('"flyable-tip", "flyable-hole"', '"s.toml", "flyable-hole"'))
    with pytest.warns(InputWarning, match="'flap' moves no panel") as here:
        expected = load_campaign("c.toml")
    with pytest.warns(InputWarning, match="'flap' moves no panel") as there:
        assert load_campaign_forked("c.toml").result() == expected
    assert [str(w.message) for w in there] == [str(w.message) for w in here]
    write(tmp_path, SMALL + '[grid]\n"damage.side" = ["left", "middle"]\n', "bad.toml")
    with pytest.raises(InputError) as forked:
        load_campaign_forked("bad.toml").result()
    with pytest.raises(InputError) as local:
        load_campaign("bad.toml")
    assert (forked.value.source, forked.value.line) == ("bad.toml", 7)
    assert (str(forked.value), forked.value.reason) == (str(local.value), local.value.reason)


def test_plots_of_many_cases_draw_one_curve_per_estimator():
    """Up to MAX_CASES_PLOTTED cases a plot has a curve per case, labelled by the varied
    values (a damage table by its set values, not its repr); beyond, one over all runs."""
    from testbed.experiment.campaign_report import MAX_CASES_PLOTTED, _plotted_groups

    damage = {"kind": "tip", "surface": "Wing", "side": "left", "strips": 1, "centre": None}
    rows = pd.DataFrame({"case_id": [0, 0, 1], "value.damage": [damage] * 3,
                         "value.seed": [1.0, 2.0, 3.5]})  # fmt: skip
    groups = _plotted_groups(rows, ["damage"])
    assert [name for name, _ in groups] == ["damage=tip Wing left strips=1"] * 2
    assert [len(g) for _, g in groups] == [2, 1]
    many = pd.DataFrame({"case_id": range(MAX_CASES_PLOTTED + 1), "value.seed": 1.0})
    ((name, rows),) = _plotted_groups(many, ["seed"])
    assert name == f"all {MAX_CASES_PLOTTED + 1} runs" and len(rows) == MAX_CASES_PLOTTED + 1


def _report_folder(path, rows):
    """A campaign folder by hand: its campaign.json (one scenario, no grid) and the rows."""
    path.mkdir()
    info = {
        "source": "c.toml",
        "varied": [],
        "within_s": 10.0,
        "runs": len(rows),
        "settings": {"overrides": {}, "grid": {}, "seeds": [1, 2], "steady_after_s": 10.0},
    }
    (path / "campaign.json").write_text(json.dumps(info))
    pd.DataFrame(rows).to_parquet(path / "results.parquet")
    return path


def test_a_report_of_runs_without_a_lift_error_draws_no_error_plot(tmp_path):
    """Every run stopped (status other than completed) or none with a lift error: the
    report lists them and draws no lift-error box plot (before: matplotlib's 'number of
    labels (0) must match' traceback)."""
    row = {"run_id": "a", "case_id": "c", "scenario": "flyable-tip", "seed": 1,
           "status": "no_trim", "error": "no trim", "wall_s": 1.0, "F2.diverged": False,
           "F2.rms_force_error_N.L": 12e3}  # fmt: skip
    out = _report_folder(tmp_path / "stopped", [row, {**row, "run_id": "b", "seed": 2}])
    md = write_report(out).read_text()
    assert "flyable-tip seed 2 (b): no_trim: no trim" in md
    assert not (out / "report-errors.png").exists() and "report-errors" not in md
    nan = {**row, "status": "completed", "error": None, "F2.rms_force_error_N.L": None}
    out = _report_folder(tmp_path / "nan", [nan, {**nan, "run_id": "b", "seed": 2}])
    assert "| flyable-tip | F2 | 2 | 0 |" in write_report(out).read_text()
    assert not (out / "report-errors.png").exists()


_F4_ROW = {"run_id": "a", "case_id": "c", "scenario": "sixdof-tip", "seed": 1,
           "status": "completed", "error": None, "wall_s": 1.0, "damage.injected": True,
           "damage.onset_s": 10.0, "damage.kind": "tip", "damage.surface": "Wing",
           "damage.side": "right", "damage.size_panels": 3, "damage.station_m": 15.0,
           "F4.v2.diverged": False, "F4.v2.t_converge_s": 1.0, "F4.v2.theta_final": 3.0,
           "F4.v2.rms_force_error_N.L": 1e3, "F4.v2.identified.kind": "tip",
           "F4.v2.identified.surface": "Wing", "F4.v2.identified.side": "right",
           "F4.v2.identified.size_panels": 3.0, "F4.v2.identified.station_m": 15.1,
           "F4.v2.identified_since_s": 11.0}  # fmt: skip


def test_a_label_with_dots_is_reported_whole(tmp_path):
    """A filter label may hold dots ("F4.v2"): the report takes the label as the column's
    name less the figure's (before: 'F4', then a KeyError traceback on 'F4.t_converge_s')."""
    out = _report_folder(tmp_path / "dots", [_F4_ROW, {**_F4_ROW, "run_id": "b", "seed": 2}])
    md = write_report(out).read_text()
    assert "| sixdof-tip | F4.v2 | 2 | 0 | 2 |" in md and "## Identification: F4.v2" in md
    assert (out / "report-confusion-F4_v2.png").is_file()


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("F4.identified.size_panels", "big", "expected a number"),
        ("F4.identified_since_s", "later", "expected a number"),
        ("F4.identified.station_m", "x", "expected a number"),
        ("damage.onset_s", "never", "expected a number"),
        ("damage.size_panels", "x", "expected a number"),
        ("F4.identified.kind", 3, "expected text"),
        ("damage.surface", 1.5, "expected text"),
        ("damage.injected", "no", "expected true or false"),
        ("F4.diverged", 3.5, "expected true or false"),  # before: counted as diverged
        ("wall_s", math.inf, "expected the run's seconds"),
        # before: accepted, and the report's medians and the benchmark's scores inf or NaN
        ("F4.identified.size_panels", math.inf, "expected a finite number"),
        ("F4.t_converge_s", -math.inf, "expected a finite number"),
        # a text or true/false key holding inf: what it should hold (before: "expected a
        # finite number", as if a number were wanted)
        ("damage.surface", math.inf, "expected text"),
        ("damage.injected", -math.inf, "expected true or false"),
    ],
)  # fmt: skip
def test_identification_figures_of_the_wrong_type_name_the_row(tmp_path, key, value, expected):
    """A hand-edited results.parquet whose identification figures or true damage are of the
    wrong type: an error naming the file, the row and the key (before: a TypeError
    traceback from a subtraction, or silently: kind 3 judged as a family "3 Wing right",
    "no" as injected)."""
    row = {k.replace("F4.v2.", "F4.", 1): v for k, v in _F4_ROW.items()}
    out = _report_folder(tmp_path / "bad", [{**row, key: value}])
    with pytest.raises(InputError, match=rf"results.parquet: row 1 \(run 'a'\).*'{key}'.*"
                                         rf"{expected}"):  # fmt: skip
        write_report(out)


def test_an_identifier_without_a_completed_run_is_said_so(tmp_path):
    """Every run of an identifier stopped: its section says there is nothing to judge and
    no confusion matrix is drawn (before: numpy's AxisError traceback drawing it)."""
    rows = [{**_F4_ROW, "status": "no_trim"}, {**_F4_ROW, "run_id": "b", "status": "no_trim"}]
    md = write_report(_report_folder(tmp_path / "stopped", rows)).read_text()
    assert "## Identification: F4.v2\n\nNo completed run to judge." in md
    assert not (tmp_path / "stopped" / "report-confusion-F4_v2.png").exists()


def test_rows_without_a_case_id_are_named(tmp_path):
    """A results.parquet whose rows lack the case_id column: the first row's problem is
    named (before: 'no finished run yet', which its rows contradict)."""
    row = {k: v for k, v in _F4_ROW.items() if k != "case_id"}
    with pytest.raises(InputError, match=r"row 1 \(run 'a'\).*'case_id' is missing"):
        write_report(_report_folder(tmp_path / "nocase", [row]))


def test_a_report_of_a_folder_whose_rows_were_removed_keeps_its_results(tmp_path, capsys):
    """testbed campaign-report on a folder whose rows/ was emptied (a copy kept for its
    results file): the report is of results.parquet as it is (before: the empty rows/ was
    gathered over it, the results lost, then 'no finished run yet')."""
    from testbed.cli import main

    out = _report_folder(tmp_path / "kept", [_F4_ROW, {**_F4_ROW, "run_id": "b", "seed": 2}])
    (out / "rows").mkdir()
    before = (out / "results.parquet").read_bytes()
    assert main(["campaign-report", str(out)]) == 0, capsys.readouterr().err
    assert (out / "results.parquet").read_bytes() == before
    assert "| sixdof-tip | F4.v2 | 2 | 0 |" in (out / "report.md").read_text()


def test_no_heat_map_over_a_grid_of_cluster_arrays(tmp_path):
    """A two-key grid whose one key is [[damage]] cluster arrays (rows hold them as JSON
    text): no heat map (before: one drawn with every cell empty and the arrays' reprs as
    overlapping tick labels)."""
    clusters = [[{"kind": "tip", "surface": "Wing", "side": "left", "strips": 1}],
                [{"kind": "tip", "surface": "Wing", "side": "right", "strips": 2}]]  # fmt: skip
    rows = [{"run_id": f"r{i}{j}", "case_id": f"c{i}{j}", "scenario": "flyable-tip", "seed": 1,
             "status": "completed", "error": None, "wall_s": 1.0,
             "value.damage": json.dumps(c, sort_keys=True), "value.initial.altitude_m": h,
             "F2.diverged": False, "F2.t_converge_s": 2.0, "F2.theta_final": 3.0}
            for i, c in enumerate(clusters) for j, h in enumerate([3000, 3500])]  # fmt: skip
    out = _report_folder(tmp_path / "grid", rows)
    info = json.loads((out / "campaign.json").read_text())
    info["varied"] = ["damage", "initial.altitude_m"]
    info["settings"]["grid"] = {"damage": clusters, "initial.altitude_m": [3000, 3500]}
    (out / "campaign.json").write_text(json.dumps(info))
    md = write_report(out).read_text()
    assert md.count("| F2 | 1 | 0 | 1 |") == 4 and not (out / "report-heatmap.png").exists()


def test_a_label_with_a_slash_names_its_plot_safely(tmp_path):
    """An identifier labelled "F4/x": its confusion matrix is report-confusion-F4_x.png, as
    its estimates file is estimates_F4_x.csv (before: 'No such file or directory
    (report-confusion-F4/x.png)')."""
    row = {k.replace("F4.v2.", "F4/x.", 1): v for k, v in _F4_ROW.items()}
    out = _report_folder(tmp_path / "slash", [row])
    assert "## Identification: F4/x" in write_report(out).read_text()
    assert (out / "report-confusion-F4_x.png").is_file()
