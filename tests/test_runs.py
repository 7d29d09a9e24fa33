"""Scenario files, end-to-end runs, logs and the ``testbed run`` command.

The full-length paper cases are ``slow``; CI runs a short version of each built-in scenario.
"""

import json
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from testbed.cli import main
from testbed.common.errors import InputError
from testbed.common.resources import scenario_dir
from testbed.experiment.scenario import builtin_scenarios, load_scenario, read_scenario
from testbed.experiment.simulate import RunInterrupted, simulate

BASE = (scenario_dir() / "flyable-tip.toml").read_text()


def scenario_file(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def run_scenario(scn, out_dir, progress=False, plots=True):
    """A run that writes its files; returns the in-memory summary."""
    return simulate(scn, out_dir=out_dir, progress=progress, plots=plots).summary


def test_builtins_load():
    assert set(builtin_scenarios()) >= {
        "paper-tip",
        "paper-hole",
        "flyable-tip",
        "flyable-hole",
        "sixdof-tip",
        "sixdof-hole",
        "sixdof-undamaged",
    }
    # each keeps its own name (it names the default output folder runs/NAME)
    for name in builtin_scenarios():
        assert load_scenario(name).name == name
    s = load_scenario("paper-tip")
    assert s.mass == 45941.0 and s.thrust_max == 5791.0
    assert s.speed == pytest.approx(130 * 0.514444, rel=1e-5)
    assert [f.label for f in s.filters] == ["F1-heavy", "F1-light", "F2", "F2-dvlm"]


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        ("mass_kg = 45941.0", "mass_kg = 45941.0\nwingspan = 3", "unknown key 'wingspan'"),
        ("mass_kg = 45941.0", 'mass_kg = "heavy"', "expected float"),
        ("strips = 3", "strips = 30", "1..20"),
        ('kind = "tip"', 'kind = "crack"', "damage kind"),
        ("rate_hz = 20.0", "rate_hz = 200.0", "above the truth rate"),
        ("rate_hz = 20.0", "rate_hz = 30.0", "whole multiple"),
        ('formulation = "F2"\nmethod = "exact"', 'formulation = "F3"', "formulation 'F3'"),
        ('method = "exact"', 'method = "magic"', "method 'magic'"),
        ("mass_kg = 45941.0", "mass_kg = -1.0", "expected 1..1e+07"),
        ("altitude_m = 3000.0", "altitude_m = 30000.0", "ISA"),
        ('throttle = "level"', "throttle = 1.5", "0..1"),
    ],
)
def test_bad_scenarios_fail_before_running(tmp_path, old, new, words):
    text = BASE.replace(old, new, 1)
    assert text != BASE
    path = scenario_file(tmp_path, text)
    with pytest.raises(InputError) as e:
        run_scenario(read_scenario(path), tmp_path / "out")
    assert words in str(e.value)
    assert str(path) in str(e.value) and e.value.line is not None
    assert not (tmp_path / "out").exists()  # nothing ran


def test_hole_outside_the_wing_is_an_error(tmp_path):
    text = BASE.replace(
        'kind = "tip"\nsurface = "Wing"\nside = "right"\nstrips = 3',
        'kind = "hole"\nsurface = "Wing"\nside = "right"\ncentre_strip = 30.0\n'
        "centre_chord = 3.0\nsize = 1.5",
    )
    with pytest.raises(InputError, match="outside"):
        run_scenario(read_scenario(scenario_file(tmp_path, text)), tmp_path / "out")


@pytest.mark.parametrize("name", ["paper-tip", "paper-hole", "flyable-tip", "flyable-hole"])
def test_short_run_of_each_builtin(tmp_path, name):
    scn = replace(load_scenario(name), duration=3.0)
    summary = run_scenario(scn, tmp_path, progress=False, plots=(name == "flyable-tip"))
    assert summary["status"] == "completed"
    for f in ("truth.csv", "measurements.csv", "circulation_final.csv", "summary.json"):
        assert (tmp_path / f).is_file()
    truth = pd.read_csv(tmp_path / "truth.csv")
    assert {"t", "V_mps", "gamma_rad", "h_m", "L_N", "D_N", "S_N"} <= set(truth.columns)
    assert len(truth) == 301 and truth.t.iloc[-1] == pytest.approx(3.0)
    meas = pd.read_csv(tmp_path / "measurements.csv")
    assert len(meas) == 61  # 20 Hz
    for label in ("F1-heavy", "F1-light", "F2", "F2-dvlm"):
        est = pd.read_csv(tmp_path / f"estimates_{label}.csv")
        assert len(est) == 61 and {"L_N", "sigma_V_mps", "nis"} <= set(est.columns)
        m = summary["filters"][label]
        for key in ("rms_state_error", "rms_force_error_N", "nis_mean", "nees_state_mean",
                    "diverged", "wall_s_per_step"):  # fmt: skip
            assert key in m
        assert not m["diverged"]
    assert {"theta_true", "theta_final", "t_converge_s"} <= set(summary["filters"]["F2"])
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["filters"].keys() == summary["filters"].keys()
    if name == "flyable-tip":
        for png in ("states.png", "state_errors.png", "forces.png", "theta.png",
                    "circulation.png", "inputs.png"):  # fmt: skip
            assert (tmp_path / png).stat().st_size > 10_000


def test_flyable_trim_holds_level_flight_without_damage(tmp_path):
    # no damage, no probing inputs: the trimmed aircraft must stay level
    text = BASE.split("[damage]")[0] + (
        '[inputs]\ndesign = "explicit"\nalpha = { base_deg = 6.0 }\n'
        "[simulation]\nduration_s = 20.0\n"
    )
    summary = run_scenario(read_scenario(scenario_file(tmp_path, text)), tmp_path / "o",
                           progress=False, plots=False)  # fmt: skip
    truth = pd.read_csv(tmp_path / "o" / "truth.csv")
    assert summary["initial_speed_mps"] == pytest.approx(139.0, abs=0.5)
    # trimmed: L = W, T = D, so the state does not move (RK4 round-off only)
    assert np.ptp(truth.h_m) < 1e-6 and np.ptp(truth.V_mps) < 1e-8


def test_interrupted_run_keeps_its_logs(tmp_path, monkeypatch):
    import testbed.experiment.simulate as run_mod

    calls = {"n": 0}
    original = run_mod.Sensors.measure

    def measure(self, state, rates):
        calls["n"] += 1
        if calls["n"] == 41:  # 2 s into the run
            raise KeyboardInterrupt
        return original(self, state, rates)

    monkeypatch.setattr(run_mod.Sensors, "measure", measure)
    scn = replace(load_scenario("flyable-hole"), duration=10.0)
    with pytest.raises(RunInterrupted) as e:
        run_scenario(scn, tmp_path, progress=False, plots=False)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["interrupted"] and summary["status"] == "interrupted"
    assert len(e.value.result.estimates["F2"]) == 40  # the in-memory result has them too
    truth = pd.read_csv(tmp_path / "truth.csv")
    assert 2.0 <= truth.t.iloc[-1] < 2.1
    assert len(pd.read_csv(tmp_path / "estimates_F2.csv")) == 40


def test_cli_run(tmp_path, capsys):
    code = main(["run", "paper-hole", "--out", str(tmp_path), "--duration", "2",
                 "--seed", "7", "--no-plots"])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0 and "F2" in out and "completed" in out
    assert json.loads((tmp_path / "summary.json").read_text())["seed"] == 7


def test_cli_run_unknown_scenario(capsys):
    assert main(["run", "no-such-case"]) == 2
    assert "built-ins" in capsys.readouterr().err


def test_f2_exact_converges_on_a_short_flyable_run(tmp_path):
    # the acceptance criterion, short version: within ±1 panel by 10 s and staying there
    scn = load_scenario("flyable-tip")
    scn = replace(scn, duration=12.0, filters=tuple(f for f in scn.filters if f.label == "F2"))
    m = run_scenario(scn, tmp_path, progress=False, plots=False)["filters"]["F2"]
    assert m["t_converge_s"] is not None and m["t_converge_s"] <= 10.0
    assert abs(m["theta_final"] - 15.0) <= 1.0
    assert 1.0 < m["nees_state_mean"] < 20.0  # consistent: ~6 for 6 states


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper-tip", "paper-hole", "flyable-tip", "flyable-hole"])
def test_full_length_builtin(tmp_path, name):
    summary = run_scenario(load_scenario(name), tmp_path, progress=False)
    assert summary["status"] == "completed"
    assert not any(m["diverged"] for m in summary["filters"].values())
    assert summary["wall_s"] < 30.0


def test_redrawn_plots_stay_the_runs_files(tmp_path):
    from testbed.experiment.plots import redraw

    scn = replace(load_scenario("flyable-hole"), duration=1.0)
    simulate(scn, out_dir=tmp_path, plots=False)
    pngs = {p.name for p in redraw(tmp_path)}
    assert "theta.png" in pngs
    listed = json.loads((tmp_path / "summary.json").read_text())["files"]
    assert pngs <= set(listed)
    simulate(scn, out_dir=tmp_path, plots=False)  # no --force needed: the folder is the run's
    assert not any(p.suffix == ".png" for p in tmp_path.iterdir())


def test_final_circulation_has_every_point_mass_filter(tmp_path):
    """circulation_final.csv: the truth's circulation and each point-mass filter's (the
    estimator interface must not drop them)."""
    scn = replace(load_scenario("flyable-tip"), duration=2.0)
    result = simulate(scn)
    cols = set(result.circulation.columns)
    assert {"truth_Gamma_m2ps", *(f"{f.label}_Gamma_m2ps" for f in scn.filters)} <= cols, cols
    assert np.isfinite(result.circulation.to_numpy()).all()
