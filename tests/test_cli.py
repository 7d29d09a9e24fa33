"""``testbed aero`` and ``testbed panels`` as a user runs them (docs/cli.md)."""

import json
import subprocess
import sys

import pytest
from conftest import AIRCRAFT

from testbed.cli import main

WING = str(AIRCRAFT / "paper-wing.avl")


def run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_aero_json_has_contract_keys(capsys):
    code, out, _ = run(capsys, "aero", WING, "--alpha", "6", "--json")
    assert code == 0
    d = json.loads(out)
    for k in ("CL", "CD", "CY", "Cl", "Cm", "Cn", "CDi_trefftz", "n_panels", "n_removed", "method"):
        assert k in d
    assert d["n_panels"] == 200 and d["n_removed"] == 0 and d["method"] == "full"
    assert 0.4 < d["CL"] < 0.55


def test_aero_remove_panels_and_methods_agree(capsys):
    res = {}
    for m in ("full", "exact", "dvlm"):
        code, out, _ = run(
            capsys,
            "aero",
            WING,
            "--alpha",
            "6",
            "--remove-panels",
            "186-200",
            "--method",
            m,
            "--rings",
            "2",
            "--json",
        )
        assert code == 0
        res[m] = json.loads(out)
        assert res[m]["n_removed"] == 15 and res[m]["method"] == m
    assert res["exact"]["CL"] == pytest.approx(res["full"]["CL"], rel=1e-10)
    assert res["dvlm"]["CL"] != res["full"]["CL"]


def test_aero_table_output(capsys):
    code, out, _ = run(capsys, "aero", WING, "--alpha", "4", "--beta", "2")
    assert code == 0 and "CL" in out and "Cn" in out and "CDi_trefftz" in out
    # an AVL deck carries no length unit (b737.avl is in feet): none is printed for it
    assert "(the deck's length unit; Sref in its square)" in out and "m^2" not in out
    code, out, _ = run(capsys, "aero", "paper-wing", "--alpha", "4")
    assert code == 0 and "m^2, Cref" in out  # a TOML geometry is in metres


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--remove-panels", "0-3"], "outside 1..200"),
        (["--remove-panels", "5-2"], "backwards"),
        (["--remove-panels", "12,x"], "'x'"),
        (["--remove-panels", "1-200"], "every panel"),
        (["--control", "flap=3"], "unknown control 'flap'"),
    ],
)
def test_aero_bad_input_is_a_clear_error(capsys, args, words):
    code, out, err = run(capsys, "aero", WING, *args)
    assert code == 2 and out == ""
    assert words in err


@pytest.mark.parametrize("args", [["--alpha", "95"], ["--beta", "nan"], ["--pb2v", "inf"]])
def test_aero_bad_numbers_rejected_by_parser(capsys, args):
    with pytest.raises(SystemExit) as e:
        main(["aero", WING, *args])
    assert e.value.code == 2


def test_panels_json_lists_every_panel(capsys):
    code, out, _ = run(capsys, "panels", WING, "--json")
    rows = json.loads(out)
    assert code == 0 and len(rows) == 200
    r = rows[152]
    assert r["id"] == 153 and r["strip"] == 31 and r["chord_index"] == 3
    assert r["surface"] == "Wing" and r["area"] > 0 and len(r["centroid"]) == 3


def test_module_entry_point_runs():
    out = subprocess.run(
        [sys.executable, "-m", "testbed", "aero", WING, "--alpha", "6", "--json"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert json.loads(out)["n_panels"] == 200


def test_aero_tip_loss_and_hole_options(capsys):
    code, out, _ = run(capsys, "aero", WING, "--hole", "Wing:right:12.5:3:1.5", "--json")
    assert code == 0 and json.loads(out)["removed"] == "153,157-159,162-164,168"
    code, out, _ = run(capsys, "aero", WING, "--tip-loss", "Wing:right:3", "--json")
    assert code == 0 and json.loads(out)["removed"] == "186-200"
    code, out, _ = run(capsys, "aero", WING, "--tip-loss", "Wing:right:15%", "--json")
    assert code == 0 and json.loads(out)["removed"] == "186-200"
    # the transport's fin (ids 265-296, 8 strips of 4) is not mirrored: it has no side
    code, out, _ = run(capsys, "aero", "transport", "--tip-loss", "Fin::2", "--json")
    assert code == 0 and json.loads(out)["removed"] == "289-296"
    code, out, _ = run(capsys, "aero", "transport", "--hole", "Fin::4:2:1", "--json")
    assert code == 0 and json.loads(out)["removed"] == "274,277-279,282"


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--tip-loss", "Wing:up:3"], "side 'up'"),
        (["--tip-loss", "Fin:right:3"], "unknown surface 'Fin'"),
        (["--tip-loss", "Wing:right"], "SURFACE:SIDE"),
        (["--tip-loss", "Wing::3"], "surface 'Wing' has two sides"),
        (["--hole", "Wing:right:40:3:1"], "outside"),
        (["--hole", "Wing:right:a:3:1"], "numbers"),
    ],
)
def test_aero_bad_damage_options(capsys, args, words):
    code, out, err = run(capsys, "aero", WING, *args)
    assert code == 2 and words in err


def test_aero_design_values(capsys):
    """--design sets an AVL DESIGN variable (deg): 'twist' (weights 1 and -1.5) changes the
    loads; the DESIGN-free values are the reference deck's at 0; an unknown name exits 2."""
    from conftest import DATA

    deck = str(DATA / "design_wing.avl")
    base = json.loads(run(capsys, "aero", deck, "--alpha", "4", "--json")[1])
    code, out, _ = run(capsys, "aero", deck, "--alpha", "4", "--design", "twist=2", "--json")
    assert code == 0 and json.loads(out)["CL"] != pytest.approx(base["CL"], rel=1e-3)
    code, _, err = run(capsys, "aero", deck, "--design", "flap=1")
    assert code == 2 and "design variable 'flap'" in err and "Traceback" not in err


def test_aero_derivatives(capsys):
    """--derivatives adds AVL's ST set to --json and a table to the text output."""
    from conftest import DATA

    deck = str(DATA / "wing_tail.avl")
    code, out, _ = run(capsys, "aero", deck, "--alpha", "3", "--derivatives", "--json")
    d = json.loads(out)["derivatives"]
    assert code == 0 and d["controls"] == ["elevator", "rudder"]
    assert {"CLa", "Cmq", "Cnb", "Cld2", "Xnp"} <= set(d)
    code, out, _ = run(capsys, "aero", deck, "--alpha", "3", "--derivatives")
    assert code == 0 and "Xnp" in out and "d1 = elevator" in out


def test_write_avl(capsys, tmp_path):
    """write-avl writes a deck that reads back with the same loads; it refuses to overwrite
    without --force and names an unwritable --out."""
    out = tmp_path / "wing.avl"
    code, printed, _ = run(capsys, "write-avl", "paper-wing", "--out", str(out))
    assert code == 0 and printed.strip() == str(out) and out.exists()
    a = json.loads(run(capsys, "aero", "paper-wing", "--alpha", "4", "--json")[1])
    b = json.loads(run(capsys, "aero", str(out), "--alpha", "4", "--json")[1])
    assert b["CL"] == pytest.approx(a["CL"], rel=1e-12) and b["n_panels"] == a["n_panels"]
    code, _, err = run(capsys, "write-avl", "paper-wing", "--out", str(out))
    assert code == 2 and "exists" in err and "--force" in err
    assert run(capsys, "write-avl", "paper-wing", "--out", str(out), "--force")[0] == 0
    code, _, err = run(capsys, "write-avl", "paper-wing", "--out", str(tmp_path / "no" / "w.avl"))
    assert code == 2 and "cannot write" in err and "Traceback" not in err


def test_image_plane_deck_and_mirror_symmetry(capsys):
    """An iYsym = 1 deck runs as AVL runs it (image plane: zero side force in sideslip);
    damage on it is refused with the way out; --mirror-symmetry flies the whole aircraft."""
    from conftest import DATA

    deck = str(DATA / "ysym_half.avl")
    code, out, _ = run(capsys, "aero", deck, "--alpha", "4", "--beta", "5", "--json")
    assert code == 0 and json.loads(out)["CY"] == 0.0
    code, _, err = run(capsys, "aero", deck, "--tip-loss", "Wing:right:2")
    assert code == 2 and "--mirror-symmetry" in err and "Traceback" not in err
    code, out, _ = run(capsys, "aero", deck, "--alpha", "4", "--beta", "5", "--mirror-symmetry",
                       "--tip-loss", "Wing:right:2", "--json")  # fmt: skip
    assert code == 0 and json.loads(out)["CY"] != 0.0 and json.loads(out)["n_removed"] > 0


def test_write_avl_damaged(capsys, tmp_path):
    """write-avl with a tip loss writes the truncated wing (fewer panels, the damaged
    loads); a hole, which AVL cannot express, exits 2 with the reason."""
    out = tmp_path / "tip.avl"
    assert run(capsys, "write-avl", "paper-wing", "--tip-loss", "Wing:right:3", "--out",
               str(out))[0] == 0  # fmt: skip
    a = json.loads(run(capsys, "aero", "paper-wing", "--alpha", "4", "--tip-loss",
                       "Wing:right:3", "--json")[1])  # fmt: skip
    b = json.loads(run(capsys, "aero", str(out), "--alpha", "4", "--json")[1])
    assert b["n_panels"] == 185 and b["CL"] == pytest.approx(a["CL"], rel=1e-11)
    code, _, err = run(capsys, "write-avl", "paper-wing", "--hole", "Wing:right:12.5:3:1.5",
                       "--out", str(tmp_path / "h.avl"))  # fmt: skip
    assert code == 2 and "hole" in err and not (tmp_path / "h.avl").exists()


def test_aero_imports_neither_numba_nor_scipy():
    """Start-up (README, scripts/bench_startup.py): a plain `testbed aero` solve on the paper
    wing loads neither numba nor scipy (the numpy pair formulas and solve serve it)."""
    code = ("import sys, io, contextlib; from testbed.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()): main(['aero', 'paper-wing', "
            "'--alpha', '4', '--derivatives', '--json'])\n"
            "print(sorted(m for m in ('numba', 'scipy') if m in sys.modules))")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_panels_damage_and_plot(capsys, tmp_path):
    """panels with a damage option flags the removed panels (JSON ``removed``, a * in the
    listing) and --plot draws the lattice; a plot name that is not an image file exits 2."""
    code, out, _ = run(capsys, "panels", WING, "--tip-loss", "Wing:right:3", "--json")
    rows = json.loads(out)
    gone = [r["id"] for r in rows if r["removed"]]
    assert code == 0 and len(gone) == 15 and gone == list(range(186, 201))
    png = tmp_path / "lattice.png"
    code, out, _ = run(capsys, "panels", WING, "--remove-panels", "1-4", "--plot", str(png))
    assert code == 0 and f"plot: {png}" in out and "4 removed" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    code, _, err = run(capsys, "panels", WING, "--plot", str(tmp_path / "x.txt"))
    assert code == 2 and ".png, .pdf or .svg" in err and "Traceback" not in err
    # a plot that cannot be written: refused before anything is listed (--json too)
    for args in ([], ["--json"]):
        code, out, err = run(capsys, "panels", WING, "--plot", str(tmp_path / "no" / "a.png"),
                             *args)  # fmt: skip
        assert code == 2 and out == "" and "Traceback" not in err, err
        assert f"--plot {tmp_path / 'no' / 'a.png'}: cannot write: the folder" in err, err


def test_lattice_plot_colours():
    """The picture's colours: removed panels red, control panels their control's colour
    (the transport: 24 aileron, 32 elevator, 16 rudder panels), the rest grey."""
    from testbed.experiment.lattice_plot import CONTROL_COLOURS, INTACT, REMOVED, panel_colours
    from testbed.vlm.lattice import build_lattice
    from testbed.vlm.readers import load_geometry

    la = build_lattice(load_geometry("transport"))
    colours, legend = panel_colours(la, [0, 1])
    assert colours[:2] == [REMOVED, REMOVED]
    counts = {c: colours.count(c) for c in set(colours)}
    names = [c.name for c in la.controls]
    assert names == ["aileron", "elevator", "rudder"]
    assert [counts[CONTROL_COLOURS[k]] for k in range(3)] == [24, 32, 16]
    assert counts[INTACT] == la.n_panels - 72 - 2 and len(legend) == 5


def test_compare_tracking_table():
    """compare prints its tracking figures as a table, not a dict; None reads n/a."""
    from testbed.cli import format_tracking

    text = format_tracking({"max_abs_phi_error_deg_from_onset_plus_5s": 1.23456,
                            "rms_alpha_error_deg": 0.1, "rms_beta_error_deg": None,
                            "rms_phi_error_deg": 0.5})  # fmt: skip
    lines = text.splitlines()
    assert "{" not in text and len(lines) == 5
    assert lines[1].split()[-1] == "1.235" and lines[-1].endswith("n/a")


def test_panels_plot_marks_a_jsbsim_model(capsys, tmp_path):
    """--aircraft marks the model's points on the picture (the transport's AERORP at the
    deck's reference point, its CG, two thrusters, three gear contacts); without --plot, or
    a model found nowhere, exits 2 naming what is wrong."""
    from testbed.experiment.lattice_plot import model_points
    from testbed.flight.jsbsim_model import find_model, read_model

    pts = model_points(read_model(find_model("transport").xml))
    assert pts["aerorp"].tolist() == [[4.2115, 0.0, 0.0]] and pts["cg"].tolist() == [[5, 0, -0.5]]
    assert pts["thrusters"].shape == (2, 3) and pts["contacts"].shape == (3, 3)
    png = tmp_path / "m.png"
    code, out, _ = run(capsys, "panels", "transport", "--plot", str(png), "--aircraft", "737")
    assert code == 0 and png.stat().st_size > 20_000
    code, _, err = run(capsys, "panels", "transport", "--aircraft", "737")
    assert code == 2 and "give --plot" in err
    code, _, err = run(capsys, "panels", "transport", "--plot", str(png), "--aircraft", "nope")
    assert code == 2 and "no JSBSim model found" in err and "Traceback" not in err


def test_the_loss_line_names_the_lattices_gap():
    """`testbed run`'s loss line: the truth's loss against the filters', in per cent, and
    the caution beyond 10 % (a +15 % gap in CL, by hand); none for a zero loss."""
    from testbed.cli import _loss_line

    loss = {"filters": {"CL": -0.0100, "Cl": 0.0020}, "truth": {"CL": -0.0115, "Cl": 0.0021}}
    line = _loss_line(loss, [2, 2])
    assert "CL -0.01000 / -0.01150 (+15.0 %)" in line and "Cl +0.00200 / +0.00210 (+5.0 %)" in line
    assert "more than 10 % apart" in line
    loss["truth"]["CL"] = -0.0105
    assert "more than 10 % apart" not in _loss_line(loss, [2, 2])
    loss["filters"]["Cl"] = 0.0
    assert _loss_line(loss, [2, 2]).endswith("Cl +0.00000 / +0.00210")  # no ratio of a zero
