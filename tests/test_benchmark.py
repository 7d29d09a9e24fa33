"""The benchmark (docs/benchmark.md): the suite v1 as data, `testbed benchmark --list` and
`--only`, a third-party estimator (and a broken one) scored beside a built-in, and the
score table reproduced by a re-run and by a killed and resumed benchmark."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from testbed.cli import main
from testbed.common.errors import InputError
from testbed.common.resources import suite_dir
from testbed.experiment.benchmark import estimator_tables, load_suite, run_benchmark, score
from testbed.experiment.campaign import resolve_case
from testbed.experiment.truth import lattice_and_damage

CASES = [
    "wing-tip-5-left", "wing-tip-5-right", "wing-tip-10-left", "wing-tip-10-right",
    "wing-tip-15-left", "wing-tip-15-right", "wing-tip-25-left", "wing-tip-25-right",
    "htail-tip-25", "htail-tip-50", "fin-tip-25", "fin-tip-50", "rudder-loss",
    "aileron-loss-right", "wing-hole-inner", "wing-hole-middle", "wing-hole-outer", "undamaged",
]  # fmt: skip


def test_suite_v1_is_the_gtm_case_set_and_every_case_resolves(tmp_path):
    suite = load_suite("v1")
    assert suite.version == "v1" and [c.name for c in suite.cases] == CASES
    assert suite.turbulence == ("none", "light", "moderate") and suite.seeds == (1,)
    assert len(suite.runs()) == 54
    folder = suite_dir()
    digest = hashlib.sha256((folder / "v1.toml").read_bytes() + b"\0"
                            + (folder / "v1-base.toml").read_bytes()
                            + b"\0truth revision 3").hexdigest()  # fmt: skip
    assert suite.hash == digest[:16]
    # each case's damage on the truth's lattice: the sizes the names promise
    from testbed.experiment.benchmark import case_scenario  # noqa: PLC0415

    sizes = {}
    for case in suite.cases:
        p = tmp_path / f"{case.name}.toml"
        p.write_text(case_scenario(suite, case, "moderate", estimator_tables(["F3"], tmp_path)))
        scn = resolve_case(p, {})
        _, damage, _ = lattice_and_damage(scn)
        sizes[case.name] = damage.size
        assert scn.sixdof.turbulence == "moderate"
    # the wing tips grow with the fraction and are mirror images; the 50 % tail tips are
    # larger than the 25 % ones; the rudder and the aileron remove panels
    assert [sizes[f"wing-tip-{f}-left"] for f in (5, 10, 15, 25)] == [
        sizes[f"wing-tip-{f}-right"] for f in (5, 10, 15, 25)]  # fmt: skip
    tips = [sizes[f"wing-tip-{f}-right"] for f in (5, 10, 15, 25)]
    assert tips == sorted(tips) and len(set(tips)) == 4
    assert sizes["htail-tip-50"] > sizes["htail-tip-25"] > 0
    assert sizes["fin-tip-50"] > sizes["fin-tip-25"] > 0
    assert sizes["rudder-loss"] > 0 and sizes["aileron-loss-right"] > 0


def test_list_only_and_bad_names(capsys):
    assert main(["benchmark", "--list"]) == 0
    out = capsys.readouterr().out
    assert "54 runs" in out and all(c in out for c in CASES)
    suite = load_suite("v1")
    assert [f"{c.name}@{t}" for c, t in suite.select(["fin-tip-25"])] == [
        "fin-tip-25@none", "fin-tip-25@light", "fin-tip-25@moderate"]  # fmt: skip
    assert len(suite.select(["undamaged@light", "rudder-loss"])) == 4
    with pytest.raises(InputError, match="'fin-tip-75': not a case of suite v1"):
        suite.select(["fin-tip-75"])
    with pytest.raises(InputError, match="'undamaged@stormy'"):
        suite.select(["undamaged@stormy"])
    with pytest.raises(InputError, match="suite 'v9': not in the package"):
        load_suite("v9")
    # before: "undamaged@" ran every level; "v1-base" was read as a suite ("unknown key")
    with pytest.raises(InputError, match="'undamaged@': not a case of suite v1"):
        suite.select(["undamaged@"])
    with pytest.raises(InputError, match="suite 'v1-base': not in the package"):
        load_suite("v1-base")


@pytest.mark.parametrize("only", ["", ",", "undamaged,,fin-tip-25"])
def test_an_empty_only_runs_nothing(capsys, tmp_path, only):
    """--only with an empty name (or none at all): exit 2 before anything runs (before: the
    empty names were dropped and an empty --only ran the whole suite, 54 runs)."""
    code = main(["benchmark", "--only", only, "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and f"--only {only!r}: expected case names" in err, err
    assert not (tmp_path / "o").exists()


def test_an_output_folder_that_cannot_take_the_suite(capsys, tmp_path):
    """--out a file, a folder holding another suite's (or suite version's) scores or
    campaign, an unreadable scores.json, an empty label: exit 2 before anything runs, the
    folder untouched."""
    suite = load_suite("v1")
    a_file = tmp_path / "file"
    a_file.write_text("x")
    other = tmp_path / "other"
    other.mkdir()
    scores = {"suite": {"version": "v0", "hash": "0123456789abcdef"}, "estimators": {}}
    (other / "scores.json").write_text(json.dumps(scores))
    killed = tmp_path / "killed"  # a benchmark killed before it scored: its campaign file
    killed.mkdir()
    (killed / "campaign.toml").write_text(f"# testbed benchmark, suite v1 (ffff{suite.hash[4:]})\n")
    garbled = tmp_path / "garbled"
    garbled.mkdir()
    (garbled / "scores.json").write_text("{")
    for out, words in (
        (a_file, f"--out {a_file}: not a folder"),
        (other, f"holds the results of suite v0 (hash 0123456789abcdef), not of suite v1 "
                f"({suite.hash}): give another --out"),
        (killed, f"holds the results of suite v1 (hash ffff{suite.hash[4:]})"),
        (garbled, "its scores.json is not a benchmark's"),
    ):  # fmt: skip
        before = sorted(p.name for p in out.iterdir()) if out.is_dir() else None
        code = main(["benchmark", "--estimator", "F1-light", "--only", "undamaged@none",
                     "--out", str(out), "--quiet"])  # fmt: skip
        err = capsys.readouterr().err
        assert code == 2 and words in err and "Traceback" not in err, err
        assert before is None or sorted(p.name for p in out.iterdir()) == before
    code = main(["benchmark", "--estimator", "=F2", "--out", str(tmp_path / "new")])
    assert code == 2 and "an empty label before '='" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()


SUITE_HEAD = ('version = "vx"\nscenario = "v1-base.toml"\nseeds = [1]\nturbulence = ["none"]\n'
              "within_s = 5.0\n")  # fmt: skip
SUITE_CASE = ('[[case]]\nname = "t"\ndamage = { kind = "tip", surface = "Wing", side = "left", '
              "strips = 2, onset_s = 8.0 }\n")  # fmt: skip
BAD_SUITES = [
    # (old, new, words, line)
    ("within_s = 5.0\n", "within_s = 5.0\ncase = [1]\n", "each [[case]] must be a table", 6),
    ("seeds = [1]", 'seeds = ["1"]', "seeds = ['1']: expected distinct whole numbers", 3),
    ("seeds = [1]", "seeds = [1, 1]", "expected distinct whole numbers", 3),
    # before: accepted, then refused as the generated campaign.toml's seeds, out written
    ("seeds = [1]", "seeds = [2147483648]", "expected distinct whole numbers 0..2147483647", 3),
    # before: "scenario 'suite'", the suite's folder's name
    ('scenario = "v1-base.toml"', 'scenario = ""', "scenario '': no such file beside", 2),
    ('["none"]', '["stormy"]', "expected distinct levels of none, light, moderate", 4),
    ('["none"]', "[]", "turbulence = []", 4),
    ("within_s = 5.0", "within_s = nan", "within_s = nan: expected a finite time > 0", 5),
    ('name = "t"', 'name = "a@b"', "name = 'a@b': expected letters", 7),
    ('version = "vx"', 'version = "v7"', "version = 'v7': expected 'vx', the file's name", 1),
    # before: flown from t = 0 (the scenarios' default onset)
    (", onset_s = 8.0", "", "damage: expected its onset_s", 8),
    # before: flown, the never-injected damage scored as an undamaged run
    ("onset_s = 8.0", "onset_s = 80.0", "case 't': onset_s = 80: expected before the flight's "
                                        "end (18 s, v1-base.toml)", 8),
    # before: the generated scenario's and campaign file's lines, the out folder written
    ('kind = "tip"', 'kind = "tipp"', "case 't': damage kind 'tipp': expected one of", 8),
    ("strips = 2", "strips = 99", "case 't': [damage]: tip loss of 99 strips", 8),
]  # fmt: skip


@pytest.mark.parametrize(("old", "new", "words", "line"), BAD_SUITES,
                         ids=[b[2][:24] for b in BAD_SUITES])  # fmt: skip
def test_a_suite_file_with_bad_entries(capsys, tmp_path, monkeypatch, old, new, words, line):
    """A suite (the package's data, but read as input) with a case that is not a table,
    bad seeds or turbulence levels, a non-finite within_s, a case name that cannot name a
    run, a version other than its file's, a damage without its onset, with an onset after
    the flight's end, or that the scenario reader or the lattice refuses: exit 2 at the
    file's line, nothing written."""
    import testbed.experiment.benchmark as benchmark

    (tmp_path / "v1-base.toml").write_bytes((suite_dir() / "v1-base.toml").read_bytes())
    text = SUITE_HEAD + ("" if "case = [1]" in new else SUITE_CASE)
    (tmp_path / "vx.toml").write_text(text.replace(old, new, 1))
    monkeypatch.setattr(benchmark, "suite_dir", lambda: tmp_path)
    code = main(["benchmark", "--suite", "vx", "--estimator", "F2", "--out",
                 str(tmp_path / "out"), "--quiet"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and f"vx.toml:{line}: " in err and words in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()
    assert main(["benchmark", "--suite", "../suites/v1", "--list"]) == 2  # a name, not a path
    assert "not in the package" in capsys.readouterr().err


BROKEN = """
from testbed.estimation.interface import EstimateReport, Estimator

class Breaks(Estimator):
    stream = "sixdof"
    def __init__(self, label, settings, context):
        pass
    def start(self, sample, inputs):
        return {}
    def step(self, sample, inputs):
        if sample.t > 8.0:
            raise ZeroDivisionError("the user's bug")
        return EstimateReport(sample.t, None, float("nan"), 6, False)
    theta = None
"""
ONLY = "wing-tip-25-right@none,undamaged@light"


def _table(scores):
    """What reproduces: everything but the measured cost."""
    return {k: v for k, v in scores.items() if k != "timing"}


def test_a_benchmark_reproduces_its_table_and_a_killed_one_resumes_to_it(tmp_path, monkeypatch):
    from conftest import ROOT  # noqa: PLC0415

    user = tmp_path / "user"
    user.mkdir()
    (user / "user_breaks.py").write_text(BROKEN)
    (user / "lsq_loads.py").write_text((ROOT / "examples" / "lsq_loads.py").read_text())
    monkeypatch.chdir(user)
    names = ["F3", "LSQ=python:lsq_loads:WindowedLeastSquares", "python:user_breaks:Breaks"]
    suite = load_suite("v1")
    outcome, a = run_benchmark(suite, names, tmp_path / "a", only=ONLY.split(","), workers=2,
                               search=user)  # fmt: skip
    assert outcome.ran == 2 and outcome.failed == 0
    assert a["suite"] == {"version": "v1", "hash": suite.hash, "complete": True, "missing": [],
                          "runs": ONLY.split(",")}  # fmt: skip
    lsq, f3, broken = (a["estimators"][k] for k in ("LSQ", "F3", "Breaks"))
    # the broken one: failed in each run with its error; the others scored
    for r in broken["cases"].values():
        assert r["status"] == "failed" and "ZeroDivisionError: the user's bug" in r["error"]
    assert broken["overall"]["failed"] == 2
    assert lsq["overall"]["failed"] == 0 and f3["overall"]["failed"] == 0
    tip = f3["cases"]["wing-tip-25-right@none"]
    assert tip["t_detect_s"] is not None and 0.0 <= tip["t_detect_s"] < 1.0
    assert lsq["cases"]["wing-tip-25-right@none"]["force_rms_N"] > 0
    assert a["timing"]["F3"]["us_per_sample_median"] > 0
    md = (tmp_path / "a" / "scores.md").read_text()
    assert f"suite v1 (hash {suite.hash})" in md and "| LSQ | 2 (0) |" in md
    assert "| Breaks | 2 (2) |" in md and "ZeroDivisionError" in md
    assert (tmp_path / "a" / "scores-force.png").is_file()
    # scoring the same rows again writes the same table
    again = score(suite, ["F3", "LSQ", "Breaks"], tmp_path / "a")
    assert again == a
    # another estimator set in the same folder: a campaign of its own runs, whose rows do
    # not mix into the first set's scores (nor theirs into its)
    _, other = run_benchmark(suite, ["python:user_breaks:Breaks"], tmp_path / "a",
                             only=["undamaged@light"], workers=1, search=user)  # fmt: skip
    assert list(other["estimators"]) == ["Breaks"]
    assert other["suite"]["runs"] == ["undamaged@light"]
    assert other["estimators"]["Breaks"]["overall"]["runs"] == 1
    # the same benchmark killed (SIGKILL, workers and all) after its first run, then resumed
    out = tmp_path / "b"
    cmd = [sys.executable, "-m", "testbed.cli", "benchmark", "--estimator", *names, "--only",
           ONLY, "--workers", "1", "--out", str(out), "--quiet"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=user, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)  # fmt: skip
    rows = out / "campaign" / "rows"
    t0 = time.time()
    while time.time() - t0 < 300 and not (rows.is_dir() and list(rows.glob("*.json"))):
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    assert len(list(rows.glob("*.json"))) == 1
    assert not (out / "scores.json").exists()
    done = subprocess.run(cmd, cwd=user, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "1 already done, 1 run now" in done.stdout
    b = json.loads((out / "scores.json").read_text())
    assert _table(b) == json.loads(json.dumps(_table(a)))
    main_table = lambda text: text.split("Medians")[0]  # noqa: E731
    assert main_table((out / "scores.md").read_text()) == main_table(md)


def test_an_output_folder_of_something_else(capsys, tmp_path):
    """--out a folder of other files (no benchmark's scores.json or campaign.toml), or one
    where a name the benchmark writes is of the other kind (a folder scores.json, a file
    cases): exit 2 naming it before anything runs, the folder untouched (before: the
    benchmark wrote into the foreign folder; or it ran, then failed writing its scores,
    'Is a directory (.scores.json.tmp)', or stopped on 'File exists (cases)')."""
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "thesis.tex").write_text("x")
    dir_scores = tmp_path / "dir-scores"
    (dir_scores / "scores.json").mkdir(parents=True)
    file_cases = tmp_path / "file-cases"
    file_cases.mkdir()
    (file_cases / "cases").write_text("")
    for out, words in (
        (notes, "not a benchmark's folder (no scores.json or campaign.toml) and it holds "
                "thesis.tex: give another --out"),
        (dir_scores, "its scores.json is a folder, where the benchmark writes its file"),
        (file_cases, "its cases is a file, where the benchmark writes its folder"),
    ):  # fmt: skip
        before = sorted(p.name for p in out.iterdir())
        code = main(["benchmark", "--estimator", "F1-light", "--only", "undamaged@none",
                     "--out", str(out), "--quiet"])  # fmt: skip
        err = capsys.readouterr().err
        assert code == 2 and f"--out {out}: {words}" in err and "Traceback" not in err, err
        assert sorted(p.name for p in out.iterdir()) == before


def test_an_output_folder_that_cannot_be_written(capsys, tmp_path):
    """A read-only --out: exit 2 naming it before any run (before: the runs flown, then
    'Operation not permitted (…/.scores.json.tmp)')."""
    from conftest import read_only  # noqa: PLC0415

    out = tmp_path / "ro"
    out.mkdir()
    with read_only(out):
        code = main(["benchmark", "--estimator", "F1-light", "--only", "undamaged@none",
                     "--out", str(out), "--quiet"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and f"--out {out}: cannot write (" in err and "Traceback" not in err, err
    assert list(out.iterdir()) == []


def test_an_estimator_whose_settings_have_no_defaults(tmp_path):
    """A plugin whose Settings has a field without a default: refused at its --estimator
    (before: at each run's generated scenario, as if the suite were wrong)."""
    (tmp_path / "bench_required.py").write_text(
        "from dataclasses import dataclass\n"
        "from testbed.estimation.interface import Estimator\n"
        "@dataclass\nclass S:\n    gain: float\n"
        "class Req(Estimator):\n    stream = 'sixdof'\n    Settings = S\n"
    )
    try:
        with pytest.raises(InputError, match=r"--estimator 'python:bench_required:Req': gain: "
                           r"required by .*give every field one"):  # fmt: skip
            estimator_tables(["python:bench_required:Req"], tmp_path)
    finally:
        sys.modules.pop("bench_required", None)
