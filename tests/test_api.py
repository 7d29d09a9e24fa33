"""The public API (docs/api.md) as a researcher uses it: loads of a damaged wing, one run in
memory, the same run's files, and the pieces a script builds a run from."""

import json
import os
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from conftest import AIRCRAFT

import testbed as tb
from testbed.cli import main


def test_aero_equals_the_cli_json(capsys):
    wing = tb.load_geometry("paper-wing")
    api = tb.aero(wing, alpha_deg=6, damage=tb.TipLoss("Wing", "right", strips=3),
                  method="exact")  # fmt: skip
    argv = ["aero", str(AIRCRAFT / "paper-wing.toml"), "--alpha", "6", "--remove-panels",
            "186-200", "--method", "exact", "--json"]  # fmt: skip
    assert main(argv) == 0
    cli = json.loads(capsys.readouterr().out)
    assert api.keys() == cli.keys()
    for key, value in cli.items():
        if key != "geometry":  # the input as given: a path here, the file the object read
            assert api[key] == value, key
    assert api["n_removed"] == 15 and api["removed"] == "186-200"


def test_panel_set_takes_ids_or_a_list_string():
    sys = tb.VLMSystem(tb.build_lattice(tb.load_geometry("paper-wing")))
    text = tb.aero(sys, alpha_deg=4, damage=tb.PanelSet("153,157-159,162-164,168"))
    ids = tb.aero(sys, alpha_deg=4, damage=tb.PanelSet([153, 157, 158, 159, 162, 163, 164, 168]))
    hole = tb.aero(sys, alpha_deg=4, damage=tb.Hole("Wing", "right", 12.5, 3, 1.5))
    assert text == ids and text["CL"] == hole["CL"] and text["n_removed"] == 8
    with pytest.raises(tb.InputError, match="outside 1..200"):
        tb.aero(sys, damage=tb.PanelSet("190-201"))


def test_load_geometry_built_in_names_and_errors():
    assert tb.load_geometry("paper-wing").title == tb.load_geometry(
        AIRCRAFT / "paper-wing.toml").title  # fmt: skip
    assert len(tb.load_geometry("transport").surfaces) == 3
    with pytest.raises(tb.InputError, match="built-in"):
        tb.load_geometry("no-such-wing")


def test_simulate_in_memory_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = tb.simulate(tb.load_scenario("flyable-tip"), duration=2, seed=3)
    assert list(tmp_path.iterdir()) == []  # out_dir=None: no file anywhere here
    assert isinstance(r.truth, pd.DataFrame) and len(r.truth) == 201  # 100 Hz, both ends
    assert len(r.measurements) == 41 and set(r.estimates) == {"F1-heavy", "F1-light", "F2",
                                                             "F2-dvlm"}  # fmt: skip
    assert all(len(e) == 41 for e in r.estimates.values())
    assert r.summary["seed"] == 3 and r.summary["status"] == "completed" and r.out_dir is None
    assert r.summary["filters"]["F2"]["theta_final"] == r.estimates["F2"].theta_panels.iloc[-1]
    assert len(r.circulation) == 200


def test_files_hold_what_the_memory_holds(tmp_path):
    scn = replace(tb.load_scenario("flyable-hole"), duration=1.5)
    r = tb.simulate(scn, out_dir=tmp_path, plots=False)
    back = tb.RunResult.load(tmp_path)
    assert back.summary == json.loads(json.dumps(r.summary))  # summary.json, NaN as null
    for mem, disk in [(r.truth, back.truth), (r.measurements, back.measurements),
                      (r.circulation, back.circulation)] + [
                      (r.estimates[k], back.estimates[k]) for k in r.estimates]:  # fmt: skip
        assert list(mem.columns) == list(disk.columns)
        np.testing.assert_allclose(disk.to_numpy(), mem.to_numpy(), rtol=1e-11, atol=1e-300)


def test_a_scenario_built_in_python(tmp_path):
    # the researcher's path: a built-in scenario, one F2 filter with its default tuning
    f2 = tb.FilterSpec.default("F2", method="exact", rings=2)
    assert f2.settings.q_param == 0.02 and f2.settings.sigma0_param is None  # F2's defaults
    scn = replace(tb.load_scenario("flyable-tip"), filters=(f2,), duration=6.0)
    m = tb.simulate(scn, seed=5).summary["filters"]["F2"]
    assert m["theta_true"] == 15 and m["ordering_length"] == 30
    assert 0.0 <= m["theta_final"] <= 30.0 and not m["diverged"]
    with pytest.raises(ValueError, match="formulation 'F9'"):
        tb.FilterSpec.default("F9")
    with pytest.raises(tb.InputError, match="duration"):
        tb.simulate(scn, duration=-1)


def test_scenario_defaults_are_the_factory_defaults():
    scn = tb.load_scenario("paper-tip")
    for spec in scn.filters:
        default = tb.FilterSpec.default(spec.formulation).settings
        assert spec.settings == default, spec.label  # the files set no tuning keys


def test_readme_example_runs(tmp_path, monkeypatch):
    # the README's API example, verbatim up to the duration
    monkeypatch.chdir(tmp_path)
    wing = tb.load_geometry("paper-wing")
    tip = tb.TipLoss("Wing", "right", strips=3)
    loads = tb.aero(wing, alpha_deg=6, damage=tip, method="exact")
    r = tb.simulate("flyable-tip", seed=3, duration=4)
    f2 = r.summary["filters"]["F2"]
    clean = tb.aero(wing, alpha_deg=6)["CL"]
    assert 0.9 * clean < loads["CL"] < clean  # the tip's strips carry a few % of the lift
    assert f2["theta_true"] == 15 and r.estimates["F2"].theta_panels.size == 81
    assert not os.listdir(tmp_path)
