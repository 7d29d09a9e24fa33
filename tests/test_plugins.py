"""Estimators from outside the package (docs/estimator-interface.md, "Your own estimator"):
loading by ``python:`` path and entry point, strict settings, containment of a broken
estimator, the loop's freedom from per-formulation branches, and the example in
examples/ (run here, so in CI)."""

import ast
import json
import re
import sys
import textwrap

import numpy as np
import pytest
from conftest import ROOT

from testbed.common.errors import InputError
from testbed.common.resources import scenario_dir
from testbed.estimation.factory import FORMULATIONS
from testbed.experiment.campaign import load_campaign, run_campaign
from testbed.experiment.scenario import read_scenario
from testbed.experiment.simulate import simulate

# a user's estimators, in a folder of their own (never the package): one that works and
# the four ways of breaking the interface the loop must contain
PLUGIN_SOURCE = '''
import math, time
from dataclasses import dataclass, field
from typing import Literal
import numpy as np
from testbed.estimation.interface import (DamageEstimate, EstimateReport, Estimator)


@dataclass(frozen=True)
class MeanSettings:
    gain: float = 0.5
    mode: str = "plain"
    fail_at_s: float = 1.0

    def __post_init__(self):
        if not 0.0 < self.gain <= 1.0:
            raise ValueError(f"gain = {self.gain}: expected 0..1")


class RunningMean(Estimator):
    """Smooths the point-mass measurement; its 'loads' are none (a point-mass stream)."""
    stream = "pointmass"
    Settings = MeanSettings

    def __init__(self, label, settings, context):
        self.settings, self.context, self.mean = settings, context, None

    def start(self, sample, inputs):
        self.mean = np.array(sample.values)
        return {"channels": list(self.context.channels["pointmass"])}

    def step(self, sample, inputs):
        self.mean += self.settings.gain * (sample.values - self.mean)
        return self.report(sample)

    def report(self, sample):
        return EstimateReport(sample.t, None, 9.0, 9, False, detected=sample.t > 1.5,
                              damage=DamageEstimate("tip", "Wing", "right", 15.0, 14.2, 0.9))

    @property
    def theta(self):
        return None


class Raises(RunningMean):
    def step(self, sample, inputs):
        if sample.t >= self.settings.fail_at_s:
            raise RuntimeError("boom")
        return super().step(sample, inputs)


class ReturnsNaN(RunningMean):
    def report(self, sample):
        return EstimateReport(sample.t, float("nan"), 1.0, 9, False)


class WrongShape(RunningMean):
    def report(self, sample):
        return EstimateReport(sample.t, None, 1.0, 9, False, loads=np.zeros(3))


class WrongSlowStates(RunningMean):
    def report(self, sample):
        return EstimateReport(sample.t, None, 1.0, 9, False, slow_states=np.zeros(3),
                              slow_information=np.eye(2))  # fmt: skip


class Slow(RunningMean):
    def step(self, sample, inputs):
        time.sleep(0.06)  # 1.2 s per simulated second at 20 Hz, against a limit of 0.5
        return super().step(sample, inputs)


class Diverges(RunningMean):
    def report(self, sample):
        gone = sample.t > 1.0
        return EstimateReport(sample.t, math.nan if gone else 0.0, math.inf if gone else 1.0,
                              9, gone)


class NotAnEstimator:
    pass


class OldVersion(RunningMean):
    interface_version = 0


class TextVersion(RunningMean):
    interface_version = "1"


@dataclass(frozen=True)
class TypedSettings:
    mode: Literal["fast", "slow"] = "fast"
    gains: dict[str, float] = field(default_factory=dict)
    window: tuple = ()


class Typed(RunningMean):
    Settings = TypedSettings


@dataclass(frozen=True)
class UnreadableSettings:
    x: "Unknown" = 1.0


class UnreadableTypes(RunningMean):
    Settings = UnreadableSettings


class SettingsInstance(RunningMean):
    Settings = MeanSettings()


class TextFlag(RunningMean):
    needs_location = "no"
'''

BASE = """
name = "plugins"
seed = 3

[aircraft]
geometry = "paper-wing"
mass_kg = 45941.0
thrust_max_N = 60000.0
parasite_cd = 0.02

[initial]
altitude_m = 3000.0
trim_speed = true

[damage]
kind = "tip"
surface = "Wing"
side = "right"
strips = 3
onset_s = 1.0

[simulation]
duration_s = 3.0
truth_rate_hz = 100.0

[sensors]
rate_hz = 20.0

[[filter]]
formulation = "F2"
method = "exact"
"""


def plugin_filter(cls: str, label: str, extra: str = "") -> str:
    return (f'\n[[filter]]\nformulation = "python:user_estimators:{cls}"\nlabel = "{label}"\n'
            f"{extra}")  # fmt: skip


@pytest.fixture
def user_dir(tmp_path, monkeypatch):
    """A scenario folder holding the user's module (dropped from sys.modules after)."""
    (tmp_path / "user_estimators.py").write_text(PLUGIN_SOURCE)
    yield tmp_path
    sys.modules.pop("user_estimators", None)


def scenario(folder, text, name="s.toml"):
    p = folder / name
    p.write_text(text)
    return p


def test_a_plugin_runs_beside_the_builtins_and_broken_ones_are_contained(user_dir, monkeypatch):
    monkeypatch.setenv("TESTBED_MAX_ESTIMATOR_S_PER_S", "0.5")
    plugins = (plugin_filter("RunningMean", "mean", "gain = 1\n")
               + plugin_filter("Raises", "raises") + plugin_filter("ReturnsNaN", "nan")
               + plugin_filter("WrongShape", "shape") + plugin_filter("Slow", "slow")
               + plugin_filter("WrongSlowStates", "slow-states")
               + plugin_filter("Diverges", "diverges"))  # fmt: skip
    scn = read_scenario(scenario(user_dir, BASE + plugins))
    out = user_dir / "run"
    result = simulate(scn, out_dir=out, plots=False)
    s = result.summary
    assert s["status"] == "completed"
    f = s["filters"]
    mean = f["mean"]
    assert mean["status"] == "ok"
    # the resolved settings, defaults included; an int accepted for a float
    assert mean["settings"] == {"gain": 1.0, "mode": "plain", "fail_at_s": 1.0}
    assert mean["channels"][0] == "V"
    assert mean["detected_at_s"] == pytest.approx(1.55) and mean["t_detect_s"] == pytest.approx(
        0.55
    )
    assert mean["identified"]["kind"] == "tip" and mean["identified_since_s"] == 0.05
    # gain 1: the mean is the measurement; the log says what the reports said
    est = result.estimates["mean"]
    assert len(est) == len(result.measurements)
    assert est["size_panels"].iloc[1:].eq(15.0).all() and est["nis"].iloc[1:].eq(9.0).all()
    # a constant NIS of 9 on 9 channels: the same monitor as the built-ins judges it (its
    # clipped mean, 8.4 here, against the limit)
    test = mean["consistency_test"]
    assert test["window_samples"] == 100
    assert mean["consistent"] == (9.0 <= test["mean_limit"])
    # each broken one: failed, with its error and time, the others untouched
    assert f["raises"]["status"] == "failed" and f["raises"]["failed_at_s"] == 1.0
    assert "RuntimeError: boom" in f["raises"]["error"]
    assert "Traceback" in f["raises"]["traceback"]
    assert f["nan"]["status"] == "failed" and "theta = nan" in f["nan"]["error"]
    assert f["nan"]["failed_at_s"] == 0.05
    assert f["shape"]["status"] == "failed" and "shape (3,)" in f["shape"]["error"]
    assert f["slow-states"]["status"] == "failed"
    assert "expected (k,) and (k, k)" in f["slow-states"]["error"]
    assert f["slow"]["status"] == "failed" and "too slow" in f["slow"]["error"]
    assert 1.0 < f["slow"]["failed_at_s"] < 1.3
    # one that says it diverged (its θ NaN from then on) is diverged, not failed
    assert f["diverges"]["status"] == "diverged" and f["diverges"]["diverged_at_s"] == 1.05
    assert f["diverges"]["consistent"] is False
    assert f["diverges"]["inconsistent_since_s"] == pytest.approx(1.05)
    written = json.loads((out / "summary.json").read_text())
    assert written["filters"]["raises"]["error"] == f["raises"]["error"]
    # the raising one's log stops where it failed
    assert result.estimates["raises"]["t"].max() == pytest.approx(0.95)
    # F2 flies exactly as it does alone
    alone = simulate(read_scenario(scenario(user_dir, BASE, "alone.toml")), plots=False)
    np.testing.assert_array_equal(result.estimates["F2"].to_numpy(),
                                  alone.estimates["F2"].to_numpy())  # fmt: skip


@pytest.mark.parametrize(
    "extra, words",
    [
        ('formulation = "python:user_estimators:RunningMean"\nlabel = "m"\ngains = 1\n',
         ["s.toml:36", "gains: unknown key", "gain, mode, fail_at_s"]),
        ('formulation = "python:user_estimators:RunningMean"\nlabel = "m"\ngain = "big"\n',
         ["s.toml:36", "gain = 'big': expected float"]),
        ('formulation = "python:user_estimators:RunningMean"\nlabel = "m"\ngain = 2.0\n',
         ["s.toml:36", "gain = 2.0: expected 0..1"]),
        ('formulation = "python:user_estimators:RunningMean"\nlabel = "m"\nmode = 3\n',
         ["s.toml:36", "mode = 3: expected str"]),
        ('formulation = "python:user_estimators:NotAnEstimator"\n',
         ["s.toml:34", "not a subclass of testbed.estimation.interface.Estimator"]),
        ('formulation = "python:user_estimators:OldVersion"\n', ["interface version 0"]),
        ('formulation = "python:user_estimators:Missing"\n',
         ["s.toml:34", "cannot import it", "AttributeError"]),
        ('formulation = "python:nowhere_at_all:Missing"\n', ["ModuleNotFoundError"]),
        ('formulation = "python:user_estimators.RunningMean"\n', ["a colon before the class"]),
        # before: "cannot import it (ValueError: invalid format: ':RunningMean'", and
        # "<module 'user_estimators' …> is not a subclass of …Estimator"
        ('formulation = "python::RunningMean"\n', ["s.toml:34", "a colon before the class"]),
        ('formulation = "python:user_estimators:"\n', ["s.toml:34", "a colon before the class"]),
        ('formulation = "F9"\n', ["'F9'", "F1-heavy", "python:package.module:Class",
                                  "testbed.estimators"]),
        ('formulation = "python:user_estimators:RunningMean"\npython_path = "nope"\n',
         ["python_path 'nope': no such folder"]),
        # before: accepted silently (a Literal or dict field was not checked)
        ('formulation = "python:user_estimators:Typed"\nlabel = "m"\nmode = "medium"\n',
         ["s.toml:36", "mode = 'medium': expected Literal['fast', 'slow']"]),
        ('formulation = "python:user_estimators:Typed"\nlabel = "m"\ngains = 3\n',
         ["s.toml:36", "gains = 3: expected dict[str, float]"]),
        ('formulation = "python:user_estimators:Typed"\nlabel = "m"\ngains = { a = "b" }\n',
         ["s.toml:36", "expected dict[str, float]"]),
        # before: a NameError traceback
        ('formulation = "python:user_estimators:UnreadableTypes"\n',
         ["s.toml:34", "the types of its Settings' fields cannot be read", "NameError"]),
        # before: "'MeanSettings' object is not callable"
        ('formulation = "python:user_estimators:SettingsInstance"\n',
         ["s.toml:34", "Settings = MeanSettings(", "expected a dataclass (the class, not an "
          "instance)"]),
        # before: silently a located estimator ("no" is true)
        ('formulation = "python:user_estimators:TextFlag"\n',
         ["s.toml:34", "needs_location = 'no': expected True or False"]),
        # before: "written for estimator interface version 1, this testbed has 1"
        ('formulation = "python:user_estimators:TextVersion"\n',
         ["s.toml:34", "interface version '1', this testbed has 1"]),
    ],
)  # fmt: skip
def test_plugin_settings_and_loading_errors_name_file_line_and_key(user_dir, extra, words):
    text = BASE + "\n[[filter]]\n" + extra
    assert text.splitlines()[33].startswith("formulation")  # the lines the messages cite
    with pytest.raises(InputError) as err:
        read_scenario(scenario(user_dir, text))
    msg = str(err.value)
    assert "s.toml" in msg
    for w in words:
        assert w in msg, msg


def test_construction_errors_name_label_and_class_before_the_run(user_dir):
    (user_dir / "user_bad_init.py").write_text(textwrap.dedent("""
        from testbed.estimation.interface import Estimator
        class Bad(Estimator):
            stream = "pointmass"
            def __init__(self, label, settings, context):
                raise ValueError("no six-DOF channels")
            def start(self, s, i): return {}
            def step(self, s, i): return None
            theta = None
    """))  # fmt: skip
    text = BASE + plugin_filter("RunningMean", "ok")
    text = text.replace("user_estimators:RunningMean", "user_bad_init:Bad")
    scn = read_scenario(scenario(user_dir, text))
    with pytest.raises(InputError) as err:
        simulate(scn, out_dir=user_dir / "run", plots=False)
    assert ("filter 'ok' (python:user_bad_init:Bad): its construction failed: ValueError: "
            "no six-DOF channels") in str(err.value)  # fmt: skip
    # at the line of its [[filter]] table
    assert err.value.line == text[: text.rindex("[[filter]]")].count("\n") + 1
    assert f"s.toml:{err.value.line}: " in str(err.value)
    sys.modules.pop("user_bad_init", None)


HOSTILE_SOURCE = """
import sys
from dataclasses import dataclass
from testbed.estimation.interface import DamageEstimate, EstimateReport, Estimator

@dataclass(frozen=True)
class Checked:
    width: float = 1.0
    def __post_init__(self):
        assert self.width > 0

class Base(Estimator):
    stream = "pointmass"
    def __init__(self, label, settings, context): pass
    def start(self, sample, inputs): return {}
    def step(self, sample, inputs): return EstimateReport(sample.t, None, 1.0, 9, False)
    theta = None

class Asserts(Base):
    Settings = Checked

class ExitsInStep(Base):
    def step(self, sample, inputs): sys.exit(5)

class StartsWithAnObject(Base):
    def start(self, sample, inputs): return {"model": object()}

class Answers(Base):  # an answer whose probability is text: the summary cannot hold it
    def step(self, sample, inputs):
        answer = DamageEstimate("tip", "Wing", "right", 3.0, 12.0, "sure")
        return EstimateReport(sample.t, None, 1.0, 9, False, damage=answer)
"""


def test_a_plugin_that_asserts_or_exits_is_reported_not_a_traceback(tmp_path):
    """Whatever a plugin raises — an AssertionError in its settings' checks, SystemExit at
    import — is a scenario error at its [[filter]]; SystemExit in a step, a start() whose
    dict the summary cannot hold (JSON) or an answer with a probability that is not one
    fails that estimator alone, the run completing."""
    (tmp_path / "user_hostile.py").write_text(HOSTILE_SOURCE)
    try:
        text = BASE + plugin_filter("Asserts", "a", "width = -1.0\n")
        text = text.replace("user_estimators", "user_hostile")
        line = text[: text.rindex("[[filter]]")].count("\n") + 1
        with pytest.raises(InputError) as err:
            read_scenario(scenario(tmp_path, text))
        assert f"s.toml:{line}: settings of python:user_hostile:Asserts: AssertionError" in str(
            err.value
        )
        broken = (plugin_filter("ExitsInStep", "exits") + plugin_filter("Answers", "answers")
                  + plugin_filter("StartsWithAnObject", "object"))  # fmt: skip
        scn = read_scenario(scenario(tmp_path, BASE + broken.replace("user_estimators",
                                                                      "user_hostile")))  # fmt: skip
        f = simulate(scn, duration=0.5, out_dir=tmp_path / "run", plots=False).summary["filters"]
        assert f["exits"]["status"] == "failed" and f["exits"]["error"] == "SystemExit: 5"
        assert f["object"]["status"] == "failed" and f["object"]["failed_at_s"] == 0.0
        assert "start() returned a dict that is not JSON" in f["object"]["error"]
        assert f["answers"]["status"] == "failed" and f["answers"]["failed_at_s"] == 0.05
        assert "damage probability = 'sure': expected 0..1" in f["answers"]["error"]
        assert f["F2"]["status"] == "ok"
        assert json.loads((tmp_path / "run" / "summary.json").read_text())["status"] == "completed"
    finally:
        sys.modules.pop("user_hostile", None)
    (tmp_path / "user_exits.py").write_text("import sys\nsys.exit(3)\n")
    text = (BASE + plugin_filter("Base", "b")).replace("user_estimators", "user_exits")
    with pytest.raises(InputError, match=r"cannot import it \(SystemExit: 3;"):
        read_scenario(scenario(tmp_path, text, "exit.toml"))


HUGE_SOURCE = """
import numpy as np
from testbed.estimation.interface import EstimateReport, Estimator

class Base(Estimator):
    stream = "pointmass"
    def __init__(self, label, settings, context): pass
    def start(self, sample, inputs): return {}
    def step(self, sample, inputs): return self.answer(sample.t)
    theta = None

class HugeTheta(Base):
    def answer(self, t): return EstimateReport(t, 1e300, 1.0, 9, False)

class HugeNis(Base):
    def answer(self, t): return EstimateReport(t, None, 1e308, 9, False)

class HugeLoads(Base):
    def answer(self, t): return EstimateReport(t, None, 1.0, 9, False, loads=np.full(6, 1e200))
"""


def test_finite_reports_too_large_to_score_fail_the_estimator(tmp_path):
    """A θ, NIS or loads finite but so large that their squares overflow (1e300 panels):
    that estimator fails with the bound in its error, the run completing (before: "ok",
    numpy's overflow RuntimeWarning printed raw from the scoring code and the figure null)."""
    import warnings  # noqa: PLC0415

    (tmp_path / "user_huge.py").write_text(HUGE_SOURCE)
    try:
        broken = "".join(plugin_filter(c, c) for c in ("HugeTheta", "HugeNis", "HugeLoads"))
        scn = read_scenario(scenario(tmp_path, BASE + broken.replace("user_estimators",
                                                                      "user_huge")))  # fmt: skip
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            f = simulate(scn, duration=1.5, plots=False).summary["filters"]
    finally:
        sys.modules.pop("user_huge", None)
    for label, words in (("HugeTheta", "theta = 1e+300: expected a finite number (within "
                          "±1e+150) or None"), ("HugeNis", "nis = 1e+308: expected a number "
                          "0..1e+150"), ("HugeLoads", "beyond ±1e+150")):  # fmt: skip
        assert f[label]["status"] == "failed" and words in f[label]["error"], f[label]
    assert f["F2"]["status"] == "ok"


def test_python_path_is_relative_to_the_scenario_file(tmp_path):
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "user_estimators_pp.py").write_text(PLUGIN_SOURCE)
    text = BASE + plugin_filter("RunningMean", "m", 'python_path = "../lib"\n')
    text = text.replace("user_estimators:", "user_estimators_pp:")
    sub = tmp_path / "scenarios"
    sub.mkdir()
    scn = read_scenario(scenario(sub, text))
    assert scn.filters[1].plugin.cls.__module__ == "user_estimators_pp"
    assert scn.filters[1].stream == "pointmass"
    sys.modules.pop("user_estimators_pp", None)


def test_entry_point_names_resolve_lazily_and_a_name_offered_twice_is_an_error(
    tmp_path, monkeypatch
):
    site = tmp_path / "site"
    for dist, target in (("userpkg_a", "user_ep_mod:RunningMean"),
                         ("userpkg_b", "user_ep_mod:Raises")):  # fmt: skip
        info = site / f"{dist}-1.0.dist-info"
        info.mkdir(parents=True)
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 1.0\n")
        name = "mean" if dist == "userpkg_a" else "twice"
        (info / "entry_points.txt").write_text(f"[testbed.estimators]\n{name} = {target}\n"
                                               f"twice = {target}\n")  # fmt: skip
    (site / "user_ep_mod.py").write_text(PLUGIN_SOURCE)
    monkeypatch.syspath_prepend(str(site))
    scn = read_scenario(scenario(tmp_path, BASE + '\n[[filter]]\nformulation = "mean"\n'))
    assert scn.filters[1].plugin.provider == "entry point mean = user_ep_mod:RunningMean"
    with pytest.raises(InputError, match="'twice': offered twice, by user_ep_mod:"):
        read_scenario(scenario(tmp_path, BASE + '\n[[filter]]\nformulation = "twice"\n'))
    sys.modules.pop("user_ep_mod", None)


def test_a_plugin_runs_in_a_campaign_on_workers(user_dir):
    scenario(user_dir, BASE + plugin_filter("RunningMean", "mean"))
    camp = user_dir / "c.toml"
    camp.write_text('scenario = "s.toml"\nseeds = [1, 2]\n')
    outcome = run_campaign(load_campaign(camp), user_dir / "out", workers=1)
    assert outcome.ran == 2 and outcome.failed == 0
    import pandas as pd  # noqa: PLC0415

    rows = pd.read_parquet(outcome.results)
    assert (rows["mean.status"] == "ok").all()
    assert (rows["mean.identified.kind"] == "tip").all()
    assert rows["mean.settings.gain"].eq(0.5).all()


# -- the loop's shape --------------------------------------------------------------------
LOOP = ROOT / "testbed" / "experiment" / "simulate.py"


def test_the_run_loop_has_no_per_formulation_branches():
    tree = ast.parse(LOOP.read_text(encoding="utf-8"))
    names = set(FORMULATIONS) | {"F1"}
    constants = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
                 and isinstance(n.value, str) and n.value in names]  # fmt: skip
    assert constants == []
    # it never decides by what an estimator is (its formulation appears in a message only)
    decisions = [ast.unparse(n) for n in ast.walk(tree)
                 if isinstance(n, ast.Compare | ast.Subscript | ast.Dict | ast.Match)]  # fmt: skip
    decisions += [ast.unparse(n.test) for n in ast.walk(tree) if isinstance(n, ast.If | ast.IfExp)]
    assert [d for d in decisions if "formulation" in d or "log_kind" in d] == []
    imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                for a in n.names}  # fmt: skip
    for cls in ("PointMassEstimator", "SixDofEstimator", "DamageIdentifier", "DamageEKF",
                "SixDofDamageEKF", "BUILDERS"):  # fmt: skip
        assert cls not in imported
    modules = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert not modules & {
        "testbed.estimation.builtin",
        "testbed.estimation.identifier",
        "testbed.estimation.filters",
        "testbed.estimation.sixdof_filter",
    }
    isinstance_targets = [
        ast.unparse(n.args[1])
        for n in ast.walk(tree)
        if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "isinstance"
    ]
    assert all("Estimator" not in t or t == "EstimateReport" for t in isinstance_targets)


# -- the example (examples/) ----------------------------------------------------------------
EXAMPLE = ROOT / "examples" / "lsq-loads.toml"


def test_the_example_estimator_flies_detects_and_fits_the_loads(tmp_path):
    result = simulate(read_scenario(EXAMPLE), plots=False)
    s = result.summary
    lsq, f3 = s["filters"]["LSQ"], s["filters"]["F3"]
    assert s["status"] == "completed" and lsq["status"] == "ok"
    assert lsq["provider"] == "python:lsq_loads:WindowedLeastSquares"
    assert lsq["settings"]["window_s"] == 4.0
    # measured: detected at 8.06 s (onset 8 s); L, D, S RMS 4.8, 0.59, 0.90 kN; l, m, n
    # 67, 67, 105 kN·m (F3 told the damage: 2.9, 0.07, 0.20 kN; 30, 11, 3.5 kN·m)
    assert 8.0 <= lsq["detected_at_s"] <= 8.3
    rf, rm = lsq["rms_force_error_N"], lsq["rms_moment_error_Nm"]
    assert rf["L"] < 10e3 and rf["D"] < 1.5e3 and rf["S"] < 2e3
    assert max(rm.values()) < 250e3
    assert f3["theta_final"] == pytest.approx(15.0, abs=1.0)
    # undamaged: no detection
    text = EXAMPLE.read_text().replace("onset_s = 8.0", 'onset_s = "never"')
    p = ROOT / "examples" / "_undamaged_test.toml"
    try:
        p.write_text(text)
        calm = simulate(read_scenario(p), plots=False).summary["filters"]["LSQ"]
    finally:
        p.unlink()
    assert calm["detected_at_s"] is None
    assert calm["rms_force_error_N"]["L"] < 10e3


def test_builtin_scenarios_name_no_plugin():
    for p in scenario_dir().glob("*.toml"):
        assert "python:" not in p.read_text()


def test_literal_and_dict_settings_of_the_declared_type_are_taken(user_dir):
    text = BASE + ('\n[[filter]]\nformulation = "python:user_estimators:Typed"\nlabel = "m"\n'
                   'mode = "slow"\ngains = { a = 1.0, b = 2 }\nwindow = [1, 2]\n')  # fmt: skip
    (spec,) = [f for f in read_scenario(scenario(user_dir, text)).filters if f.label == "m"]
    assert spec.settings.mode == "slow" and spec.settings.gains == {"a": 1.0, "b": 2.0}
    assert type(spec.settings.gains["b"]) is float  # a float field takes an integer as one
    assert spec.settings.window == (1, 2)  # before: "window = [1, 2]: expected tuple"


def test_a_run_with_plugins_draws_its_plots(user_dir, tmp_path):
    """`testbed run` draws its plots (as the CLI does) with plugins in the run: on a
    point-mass truth beside F2, one without θ and one reporting θ (its log has no σ); on the
    six-DOF truth the example (before: an AttributeError traceback on sigma_theta_panels
    after every such run, and a KeyError on the point-mass truth's missing moments)."""
    text = BASE + plugin_filter("RunningMean", "mean") + plugin_filter("Diverges", "theta")
    result = simulate(read_scenario(scenario(user_dir, text)), duration=1.0,
                      out_dir=tmp_path / "pm", plots=True)  # fmt: skip
    files = result.summary["files"]
    assert {"theta.png", "forces.png", "states.png"} <= set(files)
    assert "moments.png" not in files and (tmp_path / "pm" / "theta.png").is_file()
    six = simulate(read_scenario(EXAMPLE), duration=0.5, out_dir=tmp_path / "six", plots=True)
    assert {"moments.png", "forces.png"} <= set(six.summary["files"])


ODD_SOURCE = """
import numpy as np
from testbed.estimation.interface import DamageEstimate, EstimateReport, Estimator

class Base(Estimator):
    stream = "pointmass"
    def __init__(self, label, settings, context): pass
    def start(self, sample, inputs): return {}
    theta = None

class TextDetected(Base):
    def step(self, s, i): return EstimateReport(s.t, None, 1.0, 9, False, detected="no")

class TextDiverged(Base):
    def step(self, s, i): return EstimateReport(s.t, None, 1.0, 9, "no")

class NegativeSize(Base):
    def step(self, s, i):
        return EstimateReport(s.t, None, 1.0, 9, False,
                              damage=DamageEstimate("tip", "Wing", "right", -3.0, 1.0, 0.5))

class EmptyKind(Base):
    def step(self, s, i):
        return EstimateReport(s.t, None, 1.0, 9, False,
                              damage=DamageEstimate("", "Wing", "right", 3.0, 1.0, 0.5))

class TextLoads(Base):
    def step(self, s, i):
        return EstimateReport(s.t, None, 1.0, 9, False, loads=["1"] * 6)

class TextSlowStates(Base):
    def step(self, s, i):
        return EstimateReport(s.t, None, 1.0, 9, False, slow_states=["a", "b"],
                              slow_information=np.eye(2))

class NoSlowStates(Base):  # k = 0: a drift test of nothing
    def step(self, s, i):
        return EstimateReport(s.t, None, 1.0, 9, False, slow_states=np.zeros(0),
                              slow_information=np.zeros((0, 0)))

class NumpyScalars(Base):  # numpy's bools, integers and floats are numbers and flags too
    def step(self, s, i):
        return EstimateReport(np.float64(s.t), np.float32(2.0), np.float32(1.0), np.int64(9),
                              np.bool_(False), detected=np.bool_(s.t > 0.2))

class NumpyDiverges(Base):  # diverged as numpy's True: diverged, not failed, its θ NaN
    def step(self, s, i):
        gone = np.bool_(s.t > 0.2)
        return EstimateReport(s.t, float("nan") if gone else 0.0, 1.0, 9, gone)
"""


def test_a_plugins_flags_and_numbers_are_checked_by_type(tmp_path):
    """detected/diverged/changed must be True or False (numpy's too), n_innovation a whole
    number (numpy's too), a DamageEstimate's kind text and its size >= 0 (before: "no"
    failed the estimator with "could not convert string to float: 'no'", numpy's int64 and
    float32 were refused as not whole numbers or numbers, numpy's True for diverged failed
    the estimator on its NaN θ instead of marking it diverged, a negative size and an empty
    kind were scored, loads of text failed with numpy's 'isfinite not supported')."""
    (tmp_path / "user_odd.py").write_text(ODD_SOURCE)
    try:
        names = ["TextDetected", "TextDiverged", "NegativeSize", "EmptyKind", "NumpyScalars",
                 "NumpyDiverges", "TextLoads", "TextSlowStates", "NoSlowStates"]  # fmt: skip
        text = BASE + "".join(plugin_filter(n, n, 'prior = { mode = "none" }\n') for n in names)
        scn = read_scenario(scenario(tmp_path, text.replace("user_estimators", "user_odd")))
        f = simulate(scn, duration=0.5, plots=False).summary["filters"]
    finally:
        sys.modules.pop("user_odd", None)
    assert f["TextDetected"]["error"] == "EstimatorFault: detected = 'no': expected True or False"
    assert f["TextDiverged"]["error"] == "EstimatorFault: diverged = 'no': expected True or False"
    assert "expected a DamageEstimate of finite size >= 0" in f["NegativeSize"]["error"]
    assert "expected a DamageEstimate" in f["EmptyKind"]["error"]
    assert f["NumpyScalars"]["status"] == "ok" and f["NumpyScalars"]["detected_at_s"] == 0.25
    assert f["NumpyDiverges"]["status"] == "diverged" and f["F2"]["status"] == "ok"
    assert f["NumpyDiverges"]["diverged_at_s"] == 0.25
    # before: "TypeError: ufunc 'isfinite' not supported for the input types"; k = 0 taken
    assert "slow_states of <U1 and slow_information of float64: expected numbers" in f[
        "TextSlowStates"]["error"]  # fmt: skip
    assert "expected (k,) and (k, k), k >= 1" in f["NoSlowStates"]["error"]
    assert (
        "loads = ['1', '1', '1', '1', '1', '1']: expected 6 finite numbers"
        in f["TextLoads"]["error"]
    )


SIZED_SOURCE = """
import math
from testbed.estimation.interface import EstimateReport, Estimator

class Base(Estimator):
    stream = "sixdof"
    sized = True
    needs_location = True
    def __init__(self, label, settings, context): self.t = 0.0
    def start(self, sample, inputs): return {}
    def step(self, s, i):
        self.t = s.t
        return EstimateReport(s.t, self.theta, 1.0, 6, False)
    theta = 2.0

class ThetaMethod(Base):
    def step(self, s, i): return EstimateReport(s.t, 2.0, 1.0, 6, False)
    def theta(self): return 2.0

class ThetaRaises(Base):
    def step(self, s, i): return EstimateReport(s.t, 2.0, 1.0, 6, False)
    @property
    def theta(self): raise RuntimeError("theta boom")

class ThetaNaN(Base):
    def step(self, s, i): return EstimateReport(s.t, 2.0, 1.0, 6, False)
    theta = math.nan

class Diverges(Base):  # says it diverged, its θ NaN from then on: no estimate to fly
    @property
    def theta(self): return math.nan if self.t > 0.5 else 2.0
    def step(self, s, i):
        self.t = s.t
        return EstimateReport(s.t, self.theta, 1.0, 6, self.t > 0.5)

class ReadOnlyLabel(Base):
    @property
    def label(self): return "mine"

class Unsized(Base):  # told nothing, no θ to fly: its theta and circulation are its own
    sized = False
    needs_location = False
    def step(self, s, i): return EstimateReport(s.t, None, 1.0, 6, False)
    @property
    def theta(self): raise RuntimeError("unsized theta boom")
    def circulation(self, u): raise RuntimeError("circulation boom")
    def configuration(self): raise RuntimeError("configuration boom")
"""


def _sixdof_live(folder, plugins):
    """sixdof-tip for 2 s, the damage at 1 s, the live envelope every second, with the
    plugins of user_sized."""
    text = (scenario_dir() / "sixdof-tip.toml").read_text()
    text = re.sub(r"duration_s = [0-9.]+", "duration_s = 2.0", text)
    text = re.sub(r"onset_s = [0-9.]+", "onset_s = 1.0", text)
    text = re.sub(r"\[envelope\][^\[]*", "", text)
    text = text[: text.index("[[filter]]")] + "[envelope]\nlive = true\nevery_s = 1.0\n"
    text += "".join(f'\n[[filter]]\nformulation = "python:user_sized:{c}"\nlabel = "{c}"\n'
                    for c in plugins)  # fmt: skip
    return scenario(folder, text)


def test_a_sized_plugins_theta_is_checked_where_the_live_envelope_reads_it(tmp_path):
    """A sized plugin whose theta property is a method, raises or is NaN fails alone, the
    run and the live envelope going on; one that diverges (θ NaN) pauses its envelope track
    (before: each a traceback from the live envelope's refresh — 'float() argument must
    be ... not method', the plugin's RuntimeError, 'cannot convert float NaN to
    integer'). A plugin told nothing is not flown by the envelope as F4 is, and its own
    theta, circulation and configuration are not the interface's (before: tracebacks, the
    envelope and the final circulation calling them). A plugin whose label the loop cannot
    set is a scenario error (before: an AttributeError traceback)."""
    (tmp_path / "user_sized.py").write_text(SIZED_SOURCE)
    try:
        scn = read_scenario(_sixdof_live(tmp_path, ["ThetaMethod", "ThetaRaises", "ThetaNaN",
                                                    "Diverges", "Unsized"]))  # fmt: skip
        result = simulate(scn, plots=False)
        with pytest.raises(InputError, match="ReadOnlyLabel.*the run loop sets its label"):
            simulate(read_scenario(_sixdof_live(tmp_path, ["ReadOnlyLabel"])), plots=False)
    finally:
        sys.modules.pop("user_sized", None)
    f = result.summary["filters"]
    assert result.summary["status"] == "completed" and result.summary["envelope"]
    assert "its theta property is <bound method" in f["ThetaMethod"]["error"]
    assert f["ThetaRaises"]["error"] == "RuntimeError: theta boom"
    assert "its theta property is nan: expected a finite number" in f["ThetaNaN"]["error"]
    assert f["Diverges"]["status"] == "diverged"
    assert f["Unsized"]["status"] == "ok" and "Unsized" not in result.summary["envelope"]["filters"]
    assert "Unsized_Gamma_m2ps" not in result.circulation
    assert all(f[k]["failed_at_s"] == 0.0 for k in ("ThetaMethod", "ThetaRaises", "ThetaNaN"))
