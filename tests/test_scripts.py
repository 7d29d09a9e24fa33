"""The command-line scripts in scripts/ (short runs; the benchmarks are not run here)."""

import importlib.util
import json
import sys

import pandas as pd
import pytest
from conftest import ROOT

from testbed.flight.airframe import WING_AREAL_MASS


def script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_inject_damage_with_mass_loss(tmp_path, monkeypatch, capsys):
    mod = script("inject_damage")
    out = tmp_path / "inject"
    argv = ["inject_damage.py", "--hole", "12.5:3:1.5", "--onset", "2", "--duration", "4",
            "--mass-loss", "--out", str(out)]  # fmt: skip
    monkeypatch.setattr(sys, "argv", argv)
    assert mod.main() == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["damage"]["kind"] == "hole" and summary["damage"]["onset_s"] == 2.0
    assert summary["mass_loss"]["areal_mass_kgpm2"] == WING_AREAL_MASS
    assert summary["mass_loss"]["lost_mass_kg"] > 0
    monkeypatch.setattr(sys, "argv", argv[:-3] + ["--mass-loss", "0", "--out", str(out)])
    with pytest.raises(SystemExit) as e:
        mod.main()
    assert e.value.code == 2 and "--mass-loss" in capsys.readouterr().err


def test_inject_damage_in_turbulence(tmp_path, monkeypatch):
    """--turbulence flies JSBSim's gusts (logged; the airmass-relative rates differ from the
    inertial ones) and F3 runs beside the paper's filters, on the 4x finer truth lattice."""
    mod = script("inject_damage")
    out = tmp_path / "turb"
    argv = ["inject_damage.py", "--tip", "3", "--onset", "1", "--duration", "2",
            "--turbulence", "moderate", "--seed", "5", "--out", str(out)]  # fmt: skip
    monkeypatch.setattr(sys, "argv", argv)
    assert mod.main() == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["turbulence"] == "moderate"
    assert set(summary["filters"]) == {"F1-heavy", "F1-light", "F2", "F3"}
    assert summary["lattices"]["truth"]["n_panels"] == 1184
    truth = pd.read_csv(out / "truth.csv")
    assert len(truth) > 100 and (out / "estimates_F3.csv").is_file()
    assert truth.gust_down_mps.abs().max() > 0.1  # moderate: σ_w ≈ 2.9 m/s at 3000 m
    assert (truth.p_aero_radps - truth.p_radps).abs().max() > 1e-3
    assert (out / "sixdof_measurements.csv").is_file() and (out / "moments.png").is_file()


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--tip", "0"], "--tip 0: tip loss of 0 strips"),
        (["--tip", "1000"], "that side has 1..20 strips"),
        (["--hole", "500:3:1.5"], "--hole 500:3:1.5: hole centre"),
        (["--tip", "20"], "allowed only when asked"),
        (["--tip", "3", "--scenario", "flyable-tip"], "not a six-DOF scenario"),
    ],
)
def test_inject_damage_bad_input(tmp_path, monkeypatch, capsys, args, words):
    mod = script("inject_damage")
    argv = ["inject_damage.py", *args, "--out", str(tmp_path / "o")]
    monkeypatch.setattr(sys, "argv", argv)
    assert mod.main() == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err, err


@pytest.mark.parametrize(
    "args",
    [["--hole", "12.5:3"], ["--hole", "a:b:c"], ["--tip", "3", "--rings", "0"],
     ["--tip", "3", "--seed", "-1"], ["--tip", "3", "--duration", "nan"],
     ["--tip", "3", "--onset", "-5"], ["--tip", "3", "--ramp", "-1"],
     ["--tip", "3", "--mass-loss", "nan"], ["--tip", "3", "--out", ""],
     ["--tip", "3", "--duration", "1e12"], ["--tip", "3", "--turbulence", "stormy"]],
)  # fmt: skip
def test_inject_damage_bad_options(monkeypatch, capsys, args):
    mod = script("inject_damage")
    monkeypatch.setattr(sys, "argv", ["inject_damage.py", *args])
    with pytest.raises(SystemExit) as e:
        mod.main()
    assert e.value.code == 2 and "Traceback" not in capsys.readouterr().err


def test_avl_agreement_on_a_reference_deck(tmp_path, capsys):
    """scripts/avl_agreement.py on a survey made of the reference suite's wing–tail–fin
    cases (AVL 3.40's numbers): the deck agrees; a deck the reader refuses is reported."""
    from conftest import DATA

    ref = json.loads((DATA / "avl_reference.json").read_text())["cases"]
    cases = [c for c in ref if c["geometry"] == "wing_tail.avl"]
    bad = tmp_path / "bad.avl"
    bad.write_text("t\n0\n0 0 0\n1 1 1\n0 0 0\nSURFACE\nW\n4 1\nFOO\n")
    survey = {"decks": [{"deck": str(DATA / "wing_tail.avl"), "cases": cases},
                        {"deck": str(bad), "cases": []}]}  # fmt: skip
    path = tmp_path / "survey.json"
    path.write_text(json.dumps(survey))
    mod = script("avl_agreement")
    assert mod.main([str(path), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows[0]["status"] == "agrees" and max(rows[0]["max_rel"].values()) < 5e-8
    assert rows[1]["status"] == "refused" and "FOO" in rows[1]["detail"]


def test_avl_agreement_st_on_the_program_output(tmp_path, capsys):
    """scripts/avl_agreement.py --st on AVL 3.40's own ST printout (tests/data/avl_st.json,
    the wing–tail–fin at α 3°): every column agrees (worst measured 5.7e-6 of the 1e-3
    tolerance); the exact control derivatives' worst is CYd2 at 0.87 of it (small values:
    the 1e-5 absolute floor)."""
    from conftest import DATA

    ref = json.loads((DATA / "avl_st.json").read_text())["cases"]
    case = next(c for c in ref if c["geometry"] == "wing_tail.avl" and not c["deflections"])
    deck = {"deck": str(DATA / case["geometry"]), "alpha_deg": case["alpha_deg"],
            "beta_deg": case["beta_deg"], "st": case["st"]}  # fmt: skip
    path = tmp_path / "st.json"
    path.write_text(json.dumps({"decks": [deck]}))
    mod = script("avl_agreement")
    assert mod.main([str(path), "--st", "--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["status"] == "agrees" and max(w[0] for w in row["worst"].values()) < 1e-4
    assert set(row["worst"]) == {"a", "b", "p", "q", "r", "d", "Xnp"}
    assert row["exact_controls"][1] == "CYd2"
    assert row["exact_controls"][0] == pytest.approx(0.87, abs=0.01)


def test_envelope_against_jsbsim_brute_force(capsys):
    """scripts/envelope_check.py: the fast envelope's points against the same points found
    with JSBSim trims alone (measured on the paper's tip: minimum speeds 2e-4 %, banks
    0.016°, climbs 1e-5°), and the edge flights: 20 s just inside the control-limited
    minimum speed and an aileron-limited bank stay controlled, just outside saturate."""
    mod = script("envelope_check")
    assert mod.main(["--cases", "tip", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    d = out["cases"][0]["difference"]
    assert abs(d["v_min_aero_mps"]) < 0.01 and abs(d["v_min_control_mps"]) < 0.01  # %
    assert abs(d["bank_max_left_deg"]) < 0.1 and abs(d["bank_max_right_deg"]) < 0.1
    assert abs(d["climb_100_deg"]) < 1e-3 and abs(d["climb_150_deg"]) < 1e-3
    edges = {(e["limit"].split(" ")[0], e["flight"]): e["status"] for e in out["edges"]}
    assert edges[("control-limited", "inside")] == "controlled"
    assert edges[("control-limited", "outside")] == "saturated"
    assert edges[("max", "inside")] == "controlled" and edges[("max", "outside")] == "saturated"
