"""The command-line scripts in scripts/ (short runs; the benchmarks are not run here)."""

import importlib.util
import json
import sys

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
    mod.main()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["damage"]["kind"] == "hole" and summary["damage"]["onset_s"] == 2.0
    assert summary["mass_loss"]["areal_mass_kgpm2"] == WING_AREAL_MASS
    assert summary["mass_loss"]["lost_mass_kg"] > 0
    monkeypatch.setattr(sys, "argv", argv[:-3] + ["--mass-loss", "0", "--out", str(out)])
    with pytest.raises(SystemExit, match="expected a positive"):
        mod.main()
