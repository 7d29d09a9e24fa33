"""Bad input of every kind (docs/limits.md): each case must end with exit status 2, no
traceback, and a message that names the culprit (the file and line, or the option, and what
was expected). Valid edge inputs (CRLF, tabs, a byte-order mark) must work. The faults
(SIGTERM mid-run, loss of control, leaving the atmosphere, a re-run into a used folder) are
at the end."""

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
import warnings
from dataclasses import replace

import pandas as pd
import pytest
from conftest import AIRCRAFT, ROOT

import testbed as tb
from testbed.cli import main
from testbed.common.errors import InputWarning
from testbed.common.resources import scenario_dir

WING_TOML = (AIRCRAFT / "paper-wing.toml").read_text()
WING_AVL = (AIRCRAFT / "paper-wing.avl").read_text()
SCENARIO = (scenario_dir() / "flyable-tip.toml").read_text()
SHORT = SCENARIO.replace("duration_s = 60.0", "duration_s = 1.0")


def cli(capsys, *argv):
    """(exit status, stdout, stderr) of one in-process CLI call; argparse's SystemExit
    counts as its status."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as e:
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err


def edit(text, old, new):
    assert old in text, old
    return text.replace(old, new, 1)


def line_of(text, needle):
    """The 1-based line of ``needle``'s first occurrence in ``text``."""
    return text[: text.index(needle)].count("\n") + 1


def run_text(capsys, path, text):
    """The scenario ``text`` written to ``path`` and flown (``testbed run --quiet --no-plots``,
    the output beside it): (path, (exit status, stdout, stderr))."""
    path.write_text(text)
    return path, cli(capsys, "run", path, "--quiet", "--no-plots", "--out", path.parent / "o")


# -- geometry files: (file name, content (str or bytes), words the message must contain)
GEOMETRY = [
    ("latin1.toml", WING_TOML.replace("Paper wing", "Ailé").encode("latin-1"), "not UTF-8"),
    ("latin1.avl", WING_AVL.replace("Paper wing", "Ailé").encode("latin-1"), "not UTF-8"),
    ("empty.toml", "", "missing key"),
    ("empty.avl", "", "empty file"),
    ("syntax.toml", edit(WING_TOML, "area_m2 = 108.8", "area_m2 = = 108.8"), "TOML syntax"),
    ("hugechord.toml", edit(WING_TOML, "chord_m = 5.796", "chord_m = 1e300"), "chord"),
    ("negchord.toml", edit(WING_TOML, "chord_m = 5.796", "chord_m = -1.0"), "chord_m = -1.0"),
    (
        "farle.toml",
        edit(WING_TOML, "le_m = [0.0, 0.0, 0.0]", "le_m = [1e200, 0.0, 0.0]"),
        "leading edge",
    ),
    ("nochord.toml", edit(WING_TOML, "panels = 5,", "panels = 0,"), "expected"),
    ("nospan.toml", edit(WING_TOML, "panels = 20,", "panels = 0,"), "expected"),
    ("huge.toml", edit(WING_TOML, "panels = 20,", "panels = 100000,"), "GiB"),
    (
        "unknownkey.toml",
        edit(WING_TOML, "mach = 0.0", "mach = 0.0\nwingspan = 3"),
        "unknown key 'wingspan'",
    ),
    ("noarea.toml", edit(WING_TOML, "area_m2 = 108.8\n", ""), "area_m2"),
    ("zeroarea.toml", edit(WING_TOML, "area_m2 = 108.8", "area_m2 = 0.0"), "area_m2"),
    ("nanarea.toml", edit(WING_TOML, "area_m2 = 108.8", "area_m2 = nan"), "finite"),
    ("nomach.avl", edit(WING_AVL, "#Mach\n0.0\n", ""), "Mach line seems to be missing"),
    ("keyword.avl", edit(WING_AVL, "YDUPLICATE", "WOBBLE"), "WOBBLE"),
    (
        "word.avl",
        edit(WING_AVL, "0.0       0.0    0.0   5.796", "0.0 0.0 0.0 five"),
        "'five' is not a number",
    ),
    ("nan.avl", edit(WING_AVL, "0.0       0.0    0.0   5.796", "0.0 0.0 0.0 nan"), "not finite"),
    ("truncated.avl", WING_AVL[: WING_AVL.index("7.747733")], "unexpected end of file"),
    ("onesection.avl", WING_AVL[: WING_AVL.rindex("SECTION")], "expected at least 2"),
    ("mach2.avl", edit(WING_AVL, "#Mach\n0.0", "#Mach\n2.0"), "Mach"),
    ("wrong.txt", WING_TOML, "extension"),
    # two coincident surfaces: a singular system, refused when factorised (the
    # solver's warnings must not pile up: they once took the run to 5 GiB)
    ("twice.toml", WING_TOML + WING_TOML[WING_TOML.index("[[surface]]") :], "singular"),
    (
        "mirrorcross.toml",
        edit(WING_TOML, "mirror_y = 0.0", "mirror_y = 5.0"),
        "crosses its mirror plane",
    ),
    ("spacing.avl", edit(WING_AVL, "5        0.0", "5        7.0"), "-3..3"),
    (
        "zerowidth.toml",
        edit(WING_TOML, "le_m = [7.747733, 14.44, 0.0]", "le_m = [7.747733, 1e-7, 0.0]"),
        "same spanwise station",
    ),
    (
        "negscale.toml",
        edit(WING_TOML, "mirror_y = 0.0", "mirror_y = 0.0\nscale = [-1, 1, 1]"),
        "positive factors",
    ),
    (
        "negscale.avl",
        edit(WING_AVL, "YDUPLICATE", "SCALE\n-1 1 1\nYDUPLICATE"),
        "positive x factor",
    ),
]


@pytest.mark.parametrize(("name", "content", "words"), GEOMETRY, ids=[g[0] for g in GEOMETRY])
def test_bad_geometry_file(capsys, tmp_path, name, content, words):
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    code, out, err = cli(capsys, "aero", path, "--json")
    assert code == 2 and out == "" and "Traceback" not in err, err
    assert words in err and name in err, err


# -- command-line values: (arguments after `testbed aero paper-wing`, words)
AERO_OPTIONS = [
    (["--alpha", "95"], "--alpha"),
    (["--alpha", "nan"], "--alpha"),
    (["--beta", "-inf"], "--beta"),
    (["--pb2v", "1e300"], "--pb2v"),
    (["--qc2v", "2"], "-1..1"),
    (["--rb2v", "x"], "--rb2v"),
    (["--sweeps", "1000000000"], "0..1000"),
    (["--rings", "1000000"], "0..100"),
    (["--rings", "-1"], "--rings"),
    (["--remove-panels", "0,5"], "panel id 0 is outside 1..200"),
    (["--remove-panels", "5-3"], "backwards"),
    (["--remove-panels", ""], "empty"),
    (["--remove-panels", "1,,2"], "not a panel id"),
    (["--remove-panels", "1-200"], "every panel"),
    (["--remove-panels", "101-200"], "allowed only when asked"),
    (["--hole", "Wing:right:12.5:3:1e9"], "allowed only when asked"),
    (["--hole", "Wing:right:30:3:1.5"], "strips 1..20"),
    (["--hole", "Wing:up:12.5:3:1.5"], "'up'"),
    (["--hole", "Wing:right:12.5:3"], "--hole"),
    (["--hole", "Wing:right:a:3:1.5"], "numbers"),
    (["--tip-loss", "Wing:right:0"], "1..20"),
    (["--tip-loss", "Wing:right:abc"], "'abc'"),
    (["--tip-loss", "Wing:right:150%"], "span_fraction"),
    (["--tip-loss", "Fin:right:3"], "'Fin'"),
    (["--control", "flap=10"], "unknown control 'flap'"),
    (["--control", "aileron"], "NAME=DEG"),
    (["--control", "=3"], "empty control name"),
    # before: the last kept, silently (the table printed both)
    (["--control", "flap=5", "--control", "flap=-5"], "'flap' given twice (5 and -5)"),
    (["--design", "d=1", "--design", "d=2"], "argument --design: 'd' given twice"),
    (["--method", "magic"], "--method"),
    (["--qc2v", "-1e300"], "-1..1"),  # a negative number with an exponent, as a value
]


@pytest.mark.parametrize(
    ("args", "words"), AERO_OPTIONS, ids=[" ".join(a[0]) for a in AERO_OPTIONS]
)
def test_bad_aero_option(capsys, args, words):
    code, out, err = cli(capsys, "aero", "paper-wing", *args)
    assert code == 2 and out == "" and "Traceback" not in err, err
    assert words in err, err


@pytest.mark.parametrize(("args", "words"), [
    (["--cl-max", "Wing=1.5", "--cl-max", "Wing=1.6"], "'Wing' given twice (1.5 and 1.6)"),
    # before: "expected NAME=DEG, e.g. aileron=5", "95 deg is outside -90..90 deg"
    (["--cl-max", "Wing"], "'Wing': expected SURFACE=CL, e.g. Wing=1.5"),
    (["--cl-max", "=1.5"], "'=1.5': empty surface name"),
    (["--cl-max", "Wing=95"], "c_l,max of 'Wing' = 95.0: expected a number 0.1..5"),
])  # fmt: skip
def test_bad_cl_max(capsys, monkeypatch, args, words):
    import testbed.api

    def never(*a, **k):
        raise AssertionError("the envelope was computed")

    monkeypatch.setattr(testbed.api, "flight_envelope", never)
    code, out, err = cli(capsys, "envelope", "transport", "--json", *args)
    assert code == 2 and out == "" and "Traceback" not in err and words in err, err


def test_control_that_moves_no_panel(capsys, tmp_path):
    # a control on a single section spans no panel: a warning on reading, an error when
    # deflected (a deflection that would change nothing is not silently accepted)
    # (the TOML reader refuses sections = [1, 1] outright; AVL decks do this)
    text = edit(
        WING_AVL,
        "0.0       0.0    0.0   5.796  0.0   20     0.0\n",
        "0.0       0.0    0.0   5.796  0.0   20     0.0\nCONTROL\nflap 1.0 0.7 0 0 0 1\n",
    )
    path = tmp_path / "flap.avl"
    path.write_text(text)
    code, out, err = cli(capsys, "aero", path, "--alpha", "2")
    assert code == 0 and "warning: " in err and "'flap' moves no panel" in err, err
    code, out, err = cli(capsys, "aero", path, "--control", "flap=10")
    assert code == 2 and "'flap' moves no panel" in err and "Traceback" not in err


def test_control_hinged_at_the_trailing_edge_moves_nothing(capsys, tmp_path):
    text = edit(
        WING_AVL,
        "0.0       0.0    0.0   5.796  0.0   20     0.0\n",
        "0.0       0.0    0.0   5.796  0.0   20     0.0\nCONTROL\nflap 1.0 1.0 0 0 0 1\n",
    )
    text = text + "CONTROL\nflap 1.0 1.0 0 0 0 1\n"
    path = tmp_path / "hinge1.avl"
    path.write_text(text)
    code, out, err = cli(capsys, "aero", path, "--control", "flap=10")
    assert code == 2 and "'flap' moves no panel" in err


def test_negative_values_with_exponents_are_values(capsys):
    code, out, _ = cli(capsys, "aero", "paper-wing", "--alpha", "-1e1", "--json")
    assert code == 0 and json.loads(out)["alpha_deg"] == -10.0


def test_unwritable_standard_output():
    run = subprocess.run(f"{sys.executable} -m testbed panels paper-wing > /dev/full",
                         shell=True, capture_output=True, text=True, cwd=ROOT)  # fmt: skip
    assert run.returncode == 2 and "No space left on device (writing the output)" in run.stderr
    assert "Traceback" not in run.stderr
    closed = subprocess.run(f"{sys.executable} -m testbed aero paper-wing --json >&-",
                            shell=True, capture_output=True, text=True, cwd=ROOT)  # fmt: skip
    assert closed.returncode == 2 and "standard output is closed" in closed.stderr


def test_empty_and_missing_geometry_paths(capsys, tmp_path):
    for arg, words in (("", "empty path"), (tmp_path / "none.toml", "not found"),
                       (tmp_path, "folder"), ("no-such-wing", "built-in")):  # fmt: skip
        code, out, err = cli(capsys, "aero", arg)
        assert code == 2 and words in err and "Traceback" not in err, (arg, err)


def test_a_pipe_given_as_an_input_file_is_refused(tmp_path):
    """A named pipe (or a device) where an input file is expected: refused at once, naming
    it (before: a campaign file that was a FIFO blocked the command forever, reading it)."""
    fifo = tmp_path / "c.toml"
    os.mkfifo(fifo)
    run = subprocess.run([sys.executable, "-m", "testbed", "campaign", str(fifo), "--quiet"],
                         capture_output=True, text=True, cwd=tmp_path, timeout=60)  # fmt: skip
    assert run.returncode == 2 and "Traceback" not in run.stderr, run.stderr
    assert f"{fifo}: not a regular file" in run.stderr, run.stderr


# -- scenario files: (old text, new text, words)
SCENARIOS = [
    ("seed = 1", "seed = -1", "seed = -1"),
    ("seed = 1", 'seed = "one"', "expected int"),
    ("truth_rate_hz = 100.0", "truth_rate_hz = 1e9", "truth_rate_hz"),
    ("duration_s = 1.0", "duration_s = 1e12", "TESTBED_MAX_DURATION_S"),
    ("duration_s = 1.0", "duration_s = -5.0", "positive"),
    ("mass_kg = 45941.0", 'mass_kg = "heavy"', "expected float"),
    ("mass_kg = 45941.0", "mass_kg = nan", "finite"),
    ("altitude_m = 3000.0", "altitude_m = 30000.0", "ISA"),
    ("altitude_m = 3000.0", "altitude_m = -500.0", "-400..19900"),  # the edge: no room
    ('throttle = "level"', "throttle = 1.5", "0..1"),
    ("rate_hz = 20.0", "rate_hz = 30.0", "whole multiple"),
    ("rate_hz = 20.0", "rate_hz = 200.0", "above the truth rate"),
    ("[sensors]", "[sensors]\nsigma = [1, 2]", "9 numbers from 1e-9 to 1e6"),
    ("[sensors]", "[sensor]", "unknown key 'sensor'"),
    ('geometry = "paper-wing"', 'geometry = "nowhere.toml"', "no such file"),
    ('geometry = "paper-wing"', 'geometry = ""', "empty"),
    ('formulation = "F1-heavy"', 'formulation = "F9"', "formulation 'F9'"),
    ('method = "exact"', 'method = "magic"', "method 'magic'"),
    ("strips = 3", "strips = 30", "1..20"),
    ("strips = 3", "strips = 20", "allowed only when asked"),
    (
        'kind = "tip"\nsurface = "Wing"\nside = "right"\nstrips = 3',
        'kind = "panels"\nids = "0,5"',
        "ids start at 1",
    ),
    (
        'kind = "tip"\nsurface = "Wing"\nside = "right"\nstrips = 3',
        'kind = "panels"\nids = "190-201"',
        "outside 1..200",
    ),
    (  # before: an OverflowError traceback expanding the range (a long one: memory)
        'kind = "tip"\nsurface = "Wing"\nside = "right"\nstrips = 3',
        'kind = "panels"\nids = "1-99999999999999999999"',
        "beyond any lattice's",
    ),
    (
        'kind = "tip"\nsurface = "Wing"\nside = "right"\nstrips = 3',
        'kind = "hole"\nsurface = "Wing"\nside = "right"\ncentre_strip = 12.5\n'
        "centre_chord = 3.0\nsize = 1e9",
        "allowed only when asked",
    ),
    (  # before: 'damage size -1 outside 0..0', naming no file (its ordering reached nothing)
        'kind = "tip"\nsurface = "Wing"\nside = "right"\nstrips = 3',
        'kind = "hole"\nsurface = "Wing"\nside = "right"\ncentre_strip = 12.5\n'
        "centre_chord = 3.0\nsize = 1.5\nmax_size = nan",
        "hole max_size = nan: expected a number at least its size 1.5",
    ),
    ("rings = 2", "rings = 0", "rings"),
    ('design = "information-enhancing"', 'design = "random"', "design"),
]


@pytest.mark.parametrize(("old", "new", "words"), SCENARIOS, ids=[s[1][:30] for s in SCENARIOS])
def test_bad_scenario_file(capsys, tmp_path, old, new, words):
    path = tmp_path / "bad.toml"
    path.write_text(edit(SHORT, old, new))
    out_dir = tmp_path / "out"
    code, out, err = cli(capsys, "run", path, "--out", out_dir, "--quiet", "--no-plots")
    assert code == 2 and "Traceback" not in err, err
    assert words in err and "bad.toml" in err, err
    assert not out_dir.exists()  # nothing ran


@pytest.mark.parametrize("table", ["prior", "simulation", "sensors"])
def test_an_array_of_tables_where_a_table_is_expected_names_its_line(capsys, tmp_path, table):
    """[[prior]] for [prior]: the error at its header's line (before: the file alone, as the
    line map keeps an array's elements only)."""
    text = (SHORT + "\n[[prior]]\nmode = 'exact'\n" if table == "prior"
            else edit(SHORT, f"[{table}]", f"[[{table}]]"))  # fmt: skip
    path, (code, out, err) = run_text(capsys, tmp_path / "bad.toml", text)
    line = line_of(text, f"[[{table}]]")
    assert code == 2 and "Traceback" not in err, err
    assert f"bad.toml:{line}: key '{table}' = " in err and "expected a table, got an array" in err


def test_an_onset_after_the_runs_end_is_a_warning_at_its_line(capsys, tmp_path):
    """onset_s beyond the flight: the run flies undamaged, and says so (before: silently)."""
    text = edit(SHORT, "onset_s = 0.0", "onset_s = 2.0")
    path, (code, out, err) = run_text(capsys, tmp_path / "late.toml", text)
    line = line_of(text, "onset_s = 2.0")
    assert code == 0, err
    assert f"warning: {path}:{line}: onset_s = 2 s is not before the run's end (1 s)" in err, err
    code, out, err = cli(capsys, "run", path, "--quiet", "--no-plots", "--out", tmp_path / "o2",
                         "--duration", "2.5")  # fmt: skip
    assert code == 0 and "warning" not in err, err


@pytest.mark.parametrize(("old", "new", "speed"), [
    ('geometry = "paper-wing"', 'geometry = "paper-wing"\nlength_unit = "in"', "5473"),
    ("mass_kg = 45941.0", "mass_kg = 10.0", "2.051"),
])  # fmt: skip
def test_a_trimmed_speed_outside_the_lattices_range(capsys, tmp_path, old, new, speed):
    """trim_speed = true: the trimmed speed is checked as a given speed_mps is (before: the
    paper wing read in inches trimmed at 5473 m/s and flew, silently)."""
    text = edit(SHORT, old, new)
    path, (code, out, err) = run_text(capsys, tmp_path / "fast.toml", text)
    line = line_of(text, "trim_speed = true")
    assert code == 2 and "Traceback" not in err, err
    assert (
        f"fast.toml:{line}: trim_speed: the speed at which alpha = 6 deg holds the weight is "
        in err
    )
    assert f"{speed} m/s, outside 10..400 m/s" in err and f"fast.toml:{line}: " in err, err


@pytest.mark.parametrize(("old", "new", "words"), [
    ("gamma_deg = 0.0", "gamma_deg = -10.0", "gamma = -10 deg takes -0.2113 × thrust_max_N"),
    ("thrust_max_N = 242000.0", "thrust_max_N = 1000.0", "gamma = 0 deg takes 27.51 ×"),
])  # fmt: skip
def test_a_level_throttle_outside_0_to_1(capsys, tmp_path, old, new, words):
    """throttle = "level" is checked as a given throttle is (before: a 10° descent flew at
    throttle -0.21, a 1 kN engine at 27.5 times its thrust, silently)."""
    text = edit(SHORT, old, new)
    path, (code, out, err) = run_text(capsys, tmp_path / "thr.toml", text)
    line = line_of(text, 'throttle = "level"')
    assert code == 2 and "Traceback" not in err, err
    assert f"thr.toml:{line}: throttle = 'level': holding the speed at {words}" in err, err
    assert "outside 0..1" in err


def test_six_dof_keys(capsys, tmp_path):
    six = (scenario_dir() / "sixdof-tip.toml").read_text()
    for old, new, words in (
        ('filter_inputs = "measured"', 'filter_inputs = "psychic"', "filter_inputs"),
        ('filter_inputs = "measured"', 'filter_inputs = "measured"\nbank_limit_deg = 500',
         "bank_limit_deg"),
        ('filter_inputs = "measured"', 'filter_inputs = "measured"\nalpha_limits_deg = [5, 1]',
         "alpha_limits_deg"),
        ("dt_s = 0.01", "dt_s = 1e-9", "dt_s"),
        ("mass_kg = 45941.0", "mass_kg = 1.0", "weighs 45941 kg"),
        ("altitude_m = 3000.0", "altitude_m = 0.0", "on the ground"),
        ("gamma_deg = 0.0", "gamma_deg = 60.0", "gamma 60 deg"),
    ):  # fmt: skip
        path = tmp_path / "six.toml"
        path.write_text(edit(six, old, new))
        code, out, err = cli(capsys, "run", path, "--quiet", "--out", tmp_path / "o")
        assert code == 2 and words in err and "six.toml" in err and "Traceback" not in err


def test_six_dof_sensor_and_turbulence_keys(capsys, tmp_path):
    """Unknown or out-of-range turbulence, truth lattice, sensor and F3 settings: an error
    naming the file and the line of the offending key, before anything flies."""
    six = (scenario_dir() / "sixdof-tip.toml").read_text()
    rate = "[sixdof_sensors]\nrate_hz = 50.0"
    for old, new, words in (
        ('turbulence = "none"', 'turbulence = "stormy"', "moderate"),
        ("truth_refine = [2, 2]", "truth_refine = [2, 0]", "truth_refine"),
        ('turbulence = "none"', 'turbulence = "none"\nbandwidths_radps = { phi = -1.0 }',
         "bandwidths_radps.phi = -1 rad/s"),
        ('turbulence = "none"', 'turbulence = "none"\nbandwidths_radps = { phi = 20 }',
         "<= 12"),
        ('turbulence = "none"', 'turbulence = "none"\nbandwidths_radps = { roll = 5.0 }',
         "bandwidths_radps"),
        ('turbulence = "none"', 'turbulence = "none"\nbandwidths_radps = 5.0',
         "bandwidths_radps"),
        ("rate_hz = 50.0", "rate_hz = 30.0", "whole number of truth steps"),
        (rate, rate + "\n[sixdof_sensors.alpha]\nsigma_deg = -1", "sigma"),
        (rate, rate + "\n[sixdof_sensors.alpha]\nlag_s = 10", "lag_s"),
        (rate, rate + "\n[sixdof_sensors.alpha]\nsigma_m = 1", "unknown key"),
        (rate, rate + "\ngyro = { sigma_degps = 1 }", "unknown key"),
        ('formulation = "F3"', 'formulation = "F3"\nmethod = "dvlm"', "unknown key"),
        ('formulation = "F3"', 'formulation = "F3"\nq_param = -1', "q_param"),
        (rate, rate + "\n[sixdof_sensors.h_baro]\nsigma_m = 20000", "sigma_m"),
        (rate, rate + "\n[sixdof_sensors.V]\nbias_mps = 1e9", "bias_mps"),
        ("truth_refine = [2, 2]", "truth_refine = [8, 8]", "GiB"),
        ('formulation = "F3"', 'formulation = "F3"\nlabel = " "', "label is empty"),
        ("duration_s = 60.0", "duration_s = 60.0\ntruth_rate_hz = 200.0", "dt_s"),
        ("onset_s = 10.0", 'onset_s = "Never"', '"never"'),
        # the point-mass trim's keys (before: ignored, the six-DOF truth trimming its own)
        ("altitude_m = 3000.0", "altitude_m = 3000.0\nthrottle = 0.3",
         "throttle sets the point-mass truth's; the six-DOF truth trims its own"),
        (rate, rate + "\n[inputs]\nalpha = { base_deg = 3.0 }",
         "flies the information-enhancing design around its own trim α, not base_deg"),
    ):  # fmt: skip
        text = edit(six, old, new)
        # the offending key is the edit's last line
        line = text[: text.index(new) + len(new)].count("\n") + 1
        path = tmp_path / "six.toml"
        path.write_text(text)
        code, out, err = cli(capsys, "run", path, "--quiet", "--out", tmp_path / "o")
        assert code == 2 and words in err and "Traceback" not in err, (new, err)
        assert f"six.toml:{line}" in err, (new, line, err)


@pytest.mark.parametrize(("keys", "inert", "why"), [
    ("detect = false\nbank_detect = true\nholdoff_s = 1.0", ["holdoff_s", "bank_detect"],
     "detect = false: no change is detected"),
    ("bank_threshold = 20.0\nrewind_s = 2.0", ["bank_threshold", "rewind_s"],
     "bank_detect = false: the bank detector is off"),
    ("q_angle = 1e-7\nhold_angle_at_change = true", ["q_angle", "hold_angle_at_change"],
     "angle_corrections = false: the filter has no flow-angle corrections"),
])  # fmt: skip
def test_f3_keys_that_their_switch_makes_change_nothing(tmp_path, keys, inert, why):
    """An F3 key that acts only through a switch that is off — the detector's with detect =
    false, the bank detector's without bank_detect, the flow-angle corrections' without
    angle_corrections —: a warning at its line (before: read and silently unused, the bank
    detector never built with detect = false); a switch turned off, or the keys with their
    switch on, warn of nothing."""
    six = (scenario_dir() / "sixdof-tip.toml").read_text()
    text = edit(six, 'formulation = "F3"', f'formulation = "F3"\n{keys}')
    path = tmp_path / "inert.toml"
    path.write_text(text)
    with pytest.warns(InputWarning) as caught:
        tb.load_scenario(path)
    said = [str(w.message) for w in caught if "changes nothing" in str(w.message)]
    assert said == [f"{path}:{line_of(text, key + ' =')}: filter 'F3': {key} changes nothing "
                    f"with {why}" for key in inert]  # fmt: skip
    switched = {"detect = false\n": "", "bank_threshold": "bank_detect = true\nbank_threshold",
                "q_angle": "angle_corrections = true\nq_angle"}  # fmt: skip
    on = next(k for k in switched if k in keys)
    path.write_text(edit(text, on, switched[on]))
    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)
        tb.load_scenario(path)
        path.write_text(edit(six, 'formulation = "F3"', 'formulation = "F3"\nbank_detect = false'
                             "\nhold_angle_at_change = false"))  # fmt: skip
        tb.load_scenario(path)


def test_a_live_envelope_interval_without_the_live_envelope(tmp_path):
    """[envelope] every_s with live = false: a warning at its line (before: silently
    unused); with live = true none."""
    six = (scenario_dir() / "sixdof-tip.toml").read_text()
    text = six + "\n[envelope]\nlive = false\nevery_s = 1.0\n"
    path = tmp_path / "env.toml"
    path.write_text(text)
    with pytest.warns(InputWarning, match=f"env.toml:{line_of(text, 'every_s')}: every_s "
                      "changes nothing with live = false"):  # fmt: skip
        tb.load_scenario(path)
    path.write_text(text.replace("live = false", "live = true"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)
        assert tb.load_scenario(path).envelope.every == 1.0


# [[damage]] clusters and a prior's damage are resolved on the lattice after the file is read:
# the error still names the line of the table at fault
SHORT_DAMAGE = SHORT[SHORT.index("[damage]") : SHORT.index("[inputs]")]
LEFT_TIP = 'kind = "tip"\nsurface = "Wing"\nside = "left"\nstrips = 2\n'
CLUSTERS = [
    # (the second cluster, words, whether the line is the second cluster's)
    (LEFT_TIP.replace('"left"', '"middle"'), "side 'middle'", True),
    (LEFT_TIP.replace("strips = 2", "strips = 30"), "that side has 1..20 strips", True),
    # repeats the first (the right tip): it adds nothing
    (LEFT_TIP.replace('"left"', '"right"'), "cluster 2 of [[damage]] removes no panel", False),
]


@pytest.mark.parametrize(("second", "words", "own_line"), CLUSTERS,
                         ids=["side", "strips", "repeated"])  # fmt: skip
def test_damage_cluster_errors_name_the_cluster_line(capsys, tmp_path, second, words, own_line):
    clusters = SHORT_DAMAGE.replace("[damage]", "[[damage]]") + "[[damage]]\n" + second + "\n"
    text = SHORT.replace(SHORT_DAMAGE, clusters)
    first = text.index("[[damage]]")
    at = text.index("[[damage]]", first + 1) if own_line else first
    path, (code, out, err) = run_text(capsys, tmp_path / "clusters.toml", text)
    assert code == 2 and words in err and "Traceback" not in err, err
    assert f"clusters.toml:{text[:at].count(chr(10)) + 1}: [damage]" in err, err


def test_damage_clusters_that_together_remove_a_whole_side(capsys, tmp_path):
    """Each cluster alone keeps part of the right wing, their union none of it: refused
    unless a cluster says allow_whole (as a single table that removes the whole side)."""
    halves = ('[[damage]]\nkind = "panels"\nids = "101-150"\n'
              '[[damage]]\nkind = "panels"\nids = "151-200"\n')  # fmt: skip
    text = SHORT.replace(SHORT_DAMAGE, halves)
    path, (code, out, err) = run_text(capsys, tmp_path / "halves.toml", text)
    line = line_of(text, "[[damage]]")
    assert code == 2 and f"halves.toml:{line}: [damage]: the damage removes every panel" in err
    path.write_text(text.replace('ids = "151-200"', 'ids = "151-200"\nallow_whole = true'))
    assert tb.load_scenario(path).damage.resolve(tb.build_lattice(tb.load_geometry(
        "paper-wing"))).removed.size == 100  # fmt: skip


def test_prior_damage_errors_name_the_prior_line(capsys, tmp_path):
    told = '{ kind = "tip", surface = "Canard", side = "left", strips = 3 }'
    for text, key in (
        (SHORT + f"\n[prior]\nmode = \"given\"\ndamage = {told}\n", "damage = {"),
        (edit(SHORT, 'formulation = "F1-heavy"',
              f'formulation = "F1-heavy"\nprior = {{ mode = "given", damage = {told} }}'),
         "prior = {"),
    ):  # fmt: skip
        path, (code, out, err) = run_text(capsys, tmp_path / "prior.toml", text)
        line = line_of(text, key)
        assert code == 2 and "Traceback" not in err, err
        assert f"prior.toml:{line}: filter 'F1-heavy': the prior's damage: unknown surface" in err


def test_an_approximate_report_that_does_not_fit_names_its_sigma(capsys, tmp_path):
    """A station σ far beyond the wing: seed 3's draw cuts the tip at the root (the whole
    side). The error says the report was drawn, with which σ, at the [prior] table."""
    text = edit(SHORT, "seed = 1", "seed = 3") + (
        '\n[prior]\nmode = "approximate"\nstation_sigma_m = 1000\n'
    )
    path, (code, out, err) = run_text(capsys, tmp_path / "approx.toml", text)
    line = line_of(text, "[prior]")
    assert code == 2 and "Traceback" not in err, err
    assert (f"approx.toml:{line}: filter 'F1-heavy': the prior's approximate report, drawn "
            "with station_sigma_m = 1000: the damage removes every panel") in err, err  # fmt: skip


def test_truth_panels_own_where_the_truth_flies_the_filters_lattice(tmp_path):
    """A lost control's truth_panels = "own" on a point-mass truth (or truth_refine [1, 1])
    changes nothing: a warning at its line, not silence; on a finer truth lattice none."""
    control = 'kind = "control"\ncontrol = "aileron"\nside = "right"\ntruth_panels = "own"\n'
    text = SHORT.replace(SHORT_DAMAGE, "[damage]\n" + control + "\n")
    text = edit(text, 'geometry = "paper-wing"', 'geometry = "transport"')
    path = tmp_path / "own.toml"
    path.write_text(text)
    line = text.splitlines().index('truth_panels = "own"') + 1
    with pytest.warns(InputWarning, match=f"own.toml:{line}: truth_panels = 'own' changes "
                      "nothing here"):  # fmt: skip
        tb.load_scenario(path)
    six = (scenario_dir() / "sixdof-tip.toml").read_text()
    six = six[: six.index("[damage]")] + "[damage]\n" + control + six[six.index("\n[sixdof]") :]
    path.write_text(six)
    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)
        assert tb.load_scenario(path).sixdof.truth_refine == (2, 2)


def test_section_cd_of_a_surface_the_deck_lacks(tmp_path):
    """[aircraft.profile] section_cd names surfaces: a name the deck has not (a typo, a
    lower-case "wing") is an error at its line, as [envelope] cl_max's (before: ignored,
    the deck's surface flying without profile drag)."""
    six = (scenario_dir() / "sixdof-tip.toml").read_text()
    for table in ("{ Canard = 0.01 }", "{ wing = 0.0065, Htail = 0.008, Fin = 0.008 }"):
        text = edit(
            six,
            "thrust_max_N = 242000.0\n",
            f"thrust_max_N = 242000.0\n[aircraft.profile]\nsection_cd = {table}\n",
        )
        path = tmp_path / "cd.toml"
        path.write_text(text)
        with pytest.raises(tb.InputError) as e:
            tb.load_scenario(path)
        line = text.splitlines().index(f"section_cd = {table}") + 1
        assert e.value.line == line and "section_cd: no surface" in str(e.value)
        assert "(surfaces: Wing, Htail, Fin)" in str(e.value)


def test_f3_theta0_beyond_the_ordering(capsys, tmp_path):
    """theta0 is checked against the damage's growth ordering once the lattice is known."""
    six = (scenario_dir() / "sixdof-tip.toml").read_text()
    path = tmp_path / "six.toml"
    path.write_text(edit(six, 'formulation = "F3"', 'formulation = "F3"\ntheta0 = 1e6'))
    code, out, err = cli(capsys, "run", path, "--quiet", "--out", tmp_path / "o")
    assert code == 2 and "theta0 = 1e+06 outside" in err and "0..30 panels" in err, err
    assert "six.toml" in err and "Traceback" not in err


def test_api_scenarios_checked_like_files():
    """Scenarios built in Python get the file parser's checks at simulate() (InputError or
    ValueError at construction, never a traceback from inside the loop or a silent skip)."""
    import dataclasses
    import math

    import testbed as tb

    six = tb.load_scenario("sixdof-tip")
    f3 = tuple(f for f in six.filters if f.formulation == "F3")
    with pytest.raises(tb.InputError, match="need a damage"):
        tb.simulate(dataclasses.replace(six, damage=None, filters=f3), duration=0.1)
    with pytest.raises(tb.InputError, match="onset nan"):
        tb.simulate(dataclasses.replace(six, damage_onset=math.nan), duration=0.1)
    with pytest.raises(tb.InputError, match="whole number"):
        cfg = tb.SixDofSensorConfig(30.0)
        tb.simulate(dataclasses.replace(six, sixdof_sensors=cfg, filters=f3), duration=0.1)
    with pytest.raises(tb.InputError, match=r"dt = nan"):
        dataclasses.replace(six.sixdof, dt=math.nan)
    with pytest.raises(ValueError, match="substeps"):
        tb.FilterSpec.default("F3", substeps=0)
    with pytest.raises(ValueError, match="theta0"):
        tb.FilterSpec.default("F3", theta0=-5.0)
    # no [sixdof_sensors]: F3 runs on the default suite (not silently dropped)
    r = tb.simulate(dataclasses.replace(six, sixdof_sensors=None, filters=f3), duration=0.1)
    assert set(r.summary["filters"]) == {"F3"}


def test_f3_needs_the_six_dof_truth(capsys, tmp_path):
    path = tmp_path / "pm.toml"
    text = (scenario_dir() / "paper-tip.toml").read_text() + '\n[[filter]]\nformulation = "F3"\n'
    path.write_text(text)
    code, out, err = cli(capsys, "run", path, "--quiet")
    assert code == 2 and "needs the six-DOF truth" in err and "pm.toml:" in err, err


def test_non_utf8_scenario(capsys, tmp_path):
    path = tmp_path / "latin.toml"
    path.write_bytes(SHORT.replace("Paper case 1", "Cas numéro 1").encode("latin-1"))
    line = line_of(SHORT, "Paper case 1")
    code, out, err = cli(capsys, "run", path, "--quiet")
    assert code == 2 and "not UTF-8" in err and f"latin.toml:{line}:" in err


# -- command-line values of run and compare
def test_bad_run_options(capsys, tmp_path):
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    cases = [
        (["--out", ""], "empty path"),
        (["--out", a_file], "not a folder"),
        (["--out", a_file / "below"], "cannot write"),
        (["--out", "/proc/no-such-dir"], "cannot write"),
        (["--duration", "0"], "--duration"),
        (["--duration", "1e12"], "--duration"),
        (["--duration", "5000"], "TESTBED_MAX_DURATION_S"),
        (["--duration", "3600"], "0.001..600"),
        (["--seed", "-1"], "--seed"),
        (["--seed", "1.5"], "--seed"),
    ]
    for args, words in cases:
        code, out, err = cli(capsys, "run", "flyable-tip", "--quiet", "--no-plots", *args)
        assert code == 2 and words in err and "Traceback" not in err, (args, err)
    code, out, err = cli(capsys, "run", "no-such-case")
    assert code == 2 and "built-ins" in err
    code, out, err = cli(capsys, "compare", "flyable-tip", "--out", tmp_path / "c")
    assert code == 2 and "six-DOF" in err


def test_limits_from_the_environment(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("TESTBED_MAX_LOG_MB", "0.01")
    code, out, err = cli(capsys, "run", "flyable-tip", "--out", tmp_path / "o", "--quiet")
    assert code == 2 and "MiB" in err and "TESTBED_MAX_LOG_MB" in err
    monkeypatch.setenv("TESTBED_MAX_LOG_MB", "lots")
    code, out, err = cli(capsys, "run", "flyable-tip", "--quiet", "--duration", "2")
    assert code == 2 and "TESTBED_MAX_LOG_MB='lots'" in err and "--duration" not in err


def test_output_folder_holding_other_files(capsys, tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("my notes")
    args = ["run", "flyable-tip", "--duration", "0.5", "--quiet", "--no-plots", "--out", out]
    code, _, err = cli(capsys, *args)
    assert code == 2 and "notes.txt" in err and "--force" in err
    code, _, err = cli(capsys, *args, "--force")
    assert code == 0 and (out / "notes.txt").read_text() == "my notes"  # never touched


def test_json_output_is_strict(capsys):
    code, out, _ = cli(capsys, "aero", "paper-wing", "--alpha", "0", "--json")

    def refuse(name):
        raise ValueError(name)

    data = json.loads(out, parse_constant=refuse)  # no NaN or Infinity tokens
    assert code == 0 and data["e_span"] is None  # undefined at zero lift


def test_broken_pipe_is_quiet():
    cmd = f"{sys.executable} -m testbed panels paper-wing | head -2"
    run = subprocess.run(cmd, shell=True, capture_output=True, text=True, cwd=ROOT)
    assert len(run.stdout.splitlines()) == 2 and "Traceback" not in run.stderr, run.stderr


# -- valid edge inputs
@pytest.mark.parametrize(
    "transform",
    [
        lambda t: t.replace("\n", "\r\n"),
        lambda t: t.replace("= ", "=\t"),
        lambda t: "\ufeff" + t,
        lambda t: "\ufeff# a comment first\n" + t,
    ],
    ids=["crlf", "tabs", "bom", "bom-comment"],
)
def test_valid_edge_inputs(capsys, tmp_path, transform):
    ref = tb.aero("paper-wing", alpha_deg=4)["CL"]
    toml = tmp_path / "w.toml"
    toml.write_bytes(transform(WING_TOML).encode("utf-8"))
    avl = tmp_path / "w.avl"
    avl.write_bytes(transform(WING_AVL.replace(" ", "\t")).encode("utf-8"))
    for path in (toml, avl):
        assert tb.aero(path, alpha_deg=4)["CL"] == pytest.approx(ref, rel=1e-12)
    scn = tmp_path / "s.toml"
    scn.write_bytes(transform(SHORT).encode("utf-8"))
    code, out, err = cli(capsys, "run", scn, "--out", tmp_path / "run", "--quiet", "--no-plots")
    assert code == 0, err


# -- faults
def test_sigterm_mid_run_keeps_everything(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "testbed", "run", "flyable-tip", "--out", str(out),
           "--no-plots", "--quiet"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:  # wait until the loop is writing estimates
        est = out / "estimates_F2.csv"
        if est.is_file() and est.stat().st_size > 20_000:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143 and "Traceback" not in err, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and summary["status"] == "interrupted"
    assert summary["signal"] == "SIGTERM" and 0 < summary["t_end_s"] < 60
    meas = pd.read_csv(out / "measurements.csv")
    for name in summary["files"]:
        if name.endswith(".csv"):
            table = pd.read_csv(out / name)  # every CSV parses
            if name.startswith("estimates_"):
                assert len(table) == len(meas)  # no measurement step half-written
    truth = pd.read_csv(out / "truth.csv")
    assert truth.t.iloc[-1] == pytest.approx(summary["t_end_s"])


def test_sigkill_loses_at_most_one_measurement_step(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "testbed", "run", "flyable-tip", "--out", str(out),
           "--no-plots", "--quiet"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        est = out / "estimates_F2.csv"
        if est.is_file() and est.stat().st_size > 20_000:
            break
        time.sleep(0.05)
    # let the loop run on for a moment, then kill it without a chance to clean up
    time.sleep(0.3)
    proc.kill()
    proc.wait(timeout=30)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "running" and "estimates_F2.csv" in summary["files"]
    meas = pd.read_csv(out / "measurements.csv")
    est = pd.read_csv(out / "estimates_F2.csv")
    t_meas = meas.t.iloc[-1]
    truth = pd.read_csv(out / "truth.csv")
    # the rows flushed so far reach the last complete measurement step
    assert abs(len(est) - len(meas)) <= 1 and truth.t.iloc[-1] >= t_meas - 0.05


def test_loss_of_control_ends_the_run(tmp_path):
    scn = replace(tb.load_scenario("sixdof-tip"), duration=30.0,
                  damage=tb.TipLoss("Wing", "right", span_fraction=0.6))  # fmt: skip
    r = tb.simulate(scn, out_dir=tmp_path)
    s = r.summary
    assert s["status"] == "lost_control" and "at t = " in s["reason"], s["reason"]
    assert s["t_end_s"] < 30.0
    assert all(m["status"].startswith("stopped with the run") or m["status"] == "diverged"
               for m in s["filters"].values())  # fmt: skip
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["status"] == "lost_control"


def test_leaving_the_atmosphere_ends_the_run(tmp_path, capsys):
    # the paper's unbalanced preset started low dives through the ISA floor (-500 m)
    path = tmp_path / "low.toml"
    path.write_text(edit((scenario_dir() / "paper-tip.toml").read_text(),
                         "altitude_m = 3000.0", "altitude_m = 100.0"))  # fmt: skip
    code, _, err = cli(capsys, "run", path, "--out", tmp_path / "o", "--quiet", "--no-plots")
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert code == 1 and summary["status"] == "out_of_range" and "ISA" in summary["reason"]
    assert "out_of_range" in err


def test_no_trim_is_a_status(tmp_path, capsys):
    path = tmp_path / "slow.toml"
    path.write_text(edit((scenario_dir() / "sixdof-tip.toml").read_text(),
                         "speed_kt = 250.0", "speed_kt = 90.0"))  # fmt: skip
    code, _, err = cli(capsys, "run", path, "--out", tmp_path / "o", "--quiet")
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert code == 2 and summary["status"] == "no_trim"
    assert "no trim at 46.3 m/s" in summary["reason"] and "converged." not in summary["reason"]


def test_rerun_into_the_same_folder_leaves_nothing_stale(tmp_path):
    out = tmp_path / "run"
    scn = replace(tb.load_scenario("flyable-tip"), duration=0.5)
    tb.simulate(scn, out_dir=out, plots=False)
    assert (out / "estimates_F2-dvlm.csv").is_file()
    fewer = replace(scn, filters=scn.filters[:3])
    r = tb.simulate(fewer, out_dir=out, plots=False)
    assert not (out / "estimates_F2-dvlm.csv").exists()
    assert sorted(p.name for p in out.iterdir()) == r.summary["files"]


def test_force_never_overwrites_a_file_of_a_run_name(capsys, tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "truth.csv").write_text("my own truth")
    code, _, err = cli(capsys, "run", "flyable-tip", "--duration", "0.5", "--quiet", "--out",
                       out, "--force")  # fmt: skip
    assert code == 2 and "truth.csv" in err and "overwrite" in err
    assert (out / "truth.csv").read_text() == "my own truth"


def test_compare_without_a_trim_is_a_clear_error(capsys, tmp_path):
    path = tmp_path / "slow.toml"
    path.write_text(edit((scenario_dir() / "sixdof-tip.toml").read_text(),
                         "speed_kt = 250.0", "speed_kt = 60.0"))  # fmt: skip
    code, _, err = cli(capsys, "compare", path, "--out", tmp_path / "c", "--duration", "1")
    assert code == 2 and "no_trim" in err and "Traceback" not in err
    # the folder stays the comparison's: the next one may use it
    code, _, err = cli(capsys, "compare", path, "--out", tmp_path / "c", "--duration", "1")
    assert code == 2 and "no run wrote" not in err


def test_api_guards(tmp_path):
    scn = tb.load_scenario("flyable-tip")
    with pytest.raises(tb.InputError, match="share an estimates file"):
        tb.simulate(replace(scn, filters=(tb.FilterSpec.default("F2", "F2 a"),
                                          tb.FilterSpec.default("F2", "F2_a"))))  # fmt: skip
    with pytest.raises(tb.InputError, match="positive time"):
        tb.simulate(replace(scn, duration=-5.0))
    spec = tb.FilterSpec("x", "F1-light")  # the formulation's own defaults
    assert spec.settings == tb.FilterSpec.default("F1-light").settings


# -- the newer surface (issue 22): airfoil and body contours, polars, campaign files,
# folders and reports, scheduler addresses and output paths. Each message names the file
# and line, or the option, of the fault; no traceback.
def _naca_contour(n=21):
    """A NACA 2412 contour from the trailing edge over the upper surface and back (41
    points), as a Selig airfoil file has it."""
    import math

    xs = [0.5 * (1 - math.cos(math.pi * i / (n - 1))) for i in range(n)]
    up, lo = [], []
    for x in xs:
        yt = 0.6 * (0.2969 * math.sqrt(x) - 0.126 * x - 0.3516 * x**2 + 0.2843 * x**3
                    - 0.1015 * x**4)  # fmt: skip
        yc = 0.125 * (0.8 * x - x * x) if x < 0.4 else 0.02 / 0.36 * (0.2 + 0.8 * x - x * x)
        up.append((x, yc + yt))
        lo.append((x, yc - yt))
    return up[::-1] + lo[1:]


FOIL = _naca_contour()
BODY = [(12 * (0.5 + 0.5 * math.cos(math.pi * i / 20)), 0.8 * math.sin(math.pi * i / 20))
        for i in range(21)]  # fmt: skip
BODY = BODY + [(x, -y) for x, y in BODY[-2::-1]]
SCRAMBLED = [FOIL[0], *(FOIL[k] for k in (7, 30, 2, 18, 25, 11, 39, 4, 33, 21, 9, 15)),
             *FOIL[13:14], *FOIL[26:29], FOIL[-1]]  # fmt: skip


def _points(pts, head="contour\n"):
    return head + "".join(f"{x!r} {y!r}\n" for x, y in pts)


def _deck(foil=None, inline=None, cdcl=None, body=None):
    """A one-wing deck: AFILE ``foil``, inline AIRFOIL points or a CDCL line on both
    sections, and a body of shape file ``body``."""
    s = "Hostile\n0.0\n0 0 0.0\n10.0 1.0 10.0\n0.25 0 0\n"
    if body is not None:
        s += f"BODY\nFuselage\n12 1.0\nSCALE\n1 1 1\nBFILE\n{body}\n"
    s += "SURFACE\nWing\n6 1.0 8 1.0\nYDUPLICATE\n0.0\n"
    for y in (0.0, 5.0):
        s += f"SECTION\n0.0 {y} 0.0 1.0 0.0\n"
        if foil:
            s += f"AFILE\n{foil}\n"
        if inline:
            s += "AIRFOIL\n" + "".join(f"{x!r} {z!r}\n" for x, z in inline)
        if cdcl:
            s += f"CDCL\n{cdcl}\n"
    return s


def _line_of(points, k, head_lines=1):
    """The file line of point k (0-based) of an airfoil file with ``head_lines`` first."""
    return head_lines + k + 1


CONTOURS = [  # (name, points, words, the point whose line the message names)
    ("tripled", FOIL[:10] + [FOIL[10]] * 3 + FOIL[11:], "three times", 12),
    ("every-point-twice", [p for p in FOIL for _ in range(2)], "repeated", 1),
    ("first-repeated", [FOIL[0], *FOIL], "repeated", 1),
    ("last-repeated", [*FOIL, FOIL[-1]], "repeated", 41),
    ("scrambled", SCRAMBLED, "turns back", 3),
    ("two-swapped", FOIL[:5] + [FOIL[6], FOIL[5]] + FOIL[7:], "turns back", 6),
    ("from-leading-edge", FOIL[20:] + FOIL[1:21], "trailing edge", 0),
    ("upper-surface-only", FOIL[:21], "trailing edge", 20),
    ("wound-twice", FOIL + FOIL[1:], "turns back", 40),
    ("one-x", [(0.5, y) for _, y in FOIL], "no chordwise extent", None),
    ("huge", [(x * 1e300, y) for x, y in FOIL], "within ±1e+06", 0),
    ("corner-stretch-of-2", FOIL[:2] + [FOIL[1]] + FOIL[2:], "between corners", 1),
]


@pytest.mark.parametrize(("name", "points", "words", "k"), CONTOURS[:9],
                         ids=[c[0] for c in CONTOURS[:9]])  # fmt: skip
def test_inline_airfoil_that_is_not_a_contour(capsys, tmp_path, name, points, words, k):
    (tmp_path / "wing.avl").write_text(_deck(inline=points))
    code, _, err = cli(capsys, "aero", tmp_path / "wing.avl", "--alpha", "4")
    first = _deck(inline=points).splitlines().index("AIRFOIL") + 2  # the first point's line
    assert code == 2 and words in err and f"wing.avl:{first + k}:" in err, err


BODIES = [
    ("body-first-repeated", [BODY[0], *BODY], "repeated", 1),
    ("body-one-x", [(3.0, y) for _, y in BODY], "no chordwise extent", None),
    ("body-every-point-twice", [p for p in BODY for _ in range(2)], "repeated", 1),
    ("body-from-the-nose", BODY[20:] + BODY[1:21], "trailing edge", 0),
    ("body-three-points", BODY[:3], "at least 4", None),
]


SHAPE_FILES = [("foil", *c) for c in CONTOURS] + [("body", *c) for c in BODIES]


@pytest.mark.parametrize(("kind", "name", "points", "words", "k"), SHAPE_FILES,
                         ids=[c[1] for c in SHAPE_FILES])  # fmt: skip
def test_shape_file_that_is_not_a_contour(capsys, tmp_path, kind, name, points, words, k):
    """An airfoil file (AFILE) or a body file (BFILE) whose points are not a contour."""
    (tmp_path / f"{kind}.dat").write_text(_points(points))
    deck = _deck(foil="foil.dat") if kind == "foil" else _deck(body="body.dat")
    (tmp_path / "wing.avl").write_text(deck)
    code, out, err = cli(capsys, "aero", tmp_path / "wing.avl", "--alpha", "4")
    where = f"{kind}.dat" + ("" if k is None else f":{_line_of(points, k)}:")
    assert code == 2 and words in err and where in err and "Traceback" not in err, err
    assert out == ""  # no CL printed


def test_valid_contours_still_fly(capsys, tmp_path):
    """A closed trailing edge, a clockwise file, millimetres off the origin, a doubled
    point (AVL's corner) and a body: accepted; the first three give the same lift."""
    cls = []
    for name, pts in (("closed", FOIL), ("cw", FOIL[::-1]),
                      ("mm", [(1000 * x + 50, 1000 * y) for x, y in FOIL]),
                      ("corner", FOIL[:10] + [FOIL[10]] * 2 + FOIL[11:])):  # fmt: skip
        (tmp_path / f"{name}.dat").write_text(_points(pts))
        (tmp_path / f"{name}.avl").write_text(_deck(foil=f"{name}.dat"))
        code, out, err = cli(capsys, "aero", tmp_path / f"{name}.avl", "--alpha", "4", "--json")
        assert code == 0, err
        cls.append(json.loads(out)["CL"])
    assert cls[1] == pytest.approx(cls[0], rel=1e-9) and cls[2] == pytest.approx(cls[0], rel=1e-6)
    (tmp_path / "fus.dat").write_text(_points(BODY))
    (tmp_path / "body.avl").write_text(_deck(body="fus.dat"))
    assert cli(capsys, "aero", tmp_path / "body.avl", "--alpha", "4")[0] == 0


def test_body_without_bfile_is_named(capsys, tmp_path):
    deck = _deck(body="x.dat").replace("BFILE\nx.dat\n", "")
    (tmp_path / "wing.avl").write_text(deck)
    code, _, err = cli(capsys, "aero", tmp_path / "wing.avl")
    line = deck.splitlines().index("BODY") + 1
    assert code == 2 and f"wing.avl:{line}: body 'Fuselage' has no BFILE" in err, err


POLARS = [
    ("-1.0 0.02 0.0 1e300 1.0 0.02", "CD <= 2"),
    ("-1e6 0.02 0.0 0.01 1.0 0.02", "|CL| <= 10"),
    ("-1.0 3.0 0.0 0.01 1.0 0.02", "CD <= 2"),
    ("-1.0 0.02 0.0 0.01 12.0 0.02", "|CL| <= 10"),
]


@pytest.mark.parametrize(("cdcl", "words"), POLARS, ids=[p[0] for p in POLARS])
def test_polar_beyond_a_section(capsys, tmp_path, cdcl, words):
    deck = _deck(cdcl=cdcl)
    (tmp_path / "wing.avl").write_text(deck)
    code, out, err = cli(capsys, "aero", tmp_path / "wing.avl", "--alpha", "4")
    line = deck.splitlines().index(cdcl) + 1
    assert code == 2 and words in err and f"wing.avl:{line}: CDCL" in err and out == "", err


# -- campaign files: every run resolved and counted before anything starts
CAMPAIGN = 'scenario = "flyable-tip"\nseeds = 1\nfilters = ["F2"]\n[overrides]\n' \
           '"simulation.duration_s" = 1\n'  # fmt: skip
CAMPAIGN_FILES = [  # (text, the line named, words)
    ('scenario = ["flyable-tip", "flyable-tip"]\nseeds = 1\n', 1, "listed twice"),
    (f'scenario = ["flyable-tip", "{scenario_dir() / "flyable-tip.toml"}"]\nseeds = 1\n', 1,
     "listed twice"),
    (CAMPAIGN + '[grid]\n"damage.side" = ["left", "middle"]\n', 7, "side 'middle'"),
    (CAMPAIGN + '"damage.surface" = "Canard"\n', 6, "unknown surface 'Canard'"),
    (CAMPAIGN + '[grid]\n"damage.strips" = [3, 99]\n', 7, "tip loss of 99 strips"),
    (CAMPAIGN + "[report]\nsteady_after_s = inf\n", 7, "steady_after_s = inf"),
    (CAMPAIGN + "[report]\nwithin_s = nan\n", 7, "within_s = nan"),
    (CAMPAIGN + '[grid]\n' + "".join(f'"x.k{i}" = [{", ".join(map(str, range(24)))}]\n'
                                     for i in range(7)),  # 24⁷ = 4.6e9 combinations
     6, "more than the limit of 1000000 runs"),
    ('scenario = "sub"\nseeds = 1\n', 1, "is a folder"),
]  # fmt: skip


@pytest.mark.parametrize(("text", "line", "words"), CAMPAIGN_FILES,
                         ids=[f"campaign-{i}" for i in range(len(CAMPAIGN_FILES))])  # fmt: skip
def test_bad_campaign_file_fails_before_any_run(capsys, tmp_path, text, line, words):
    (tmp_path / "sub").mkdir()
    (tmp_path / "c.toml").write_text(text)
    out = tmp_path / "out"
    code, _, err = cli(capsys, "campaign", tmp_path / "c.toml", "--out", out, "--workers", "1")
    assert code == 2 and words in err and f"c.toml:{line}:" in err and "Traceback" not in err
    assert not out.exists()  # nothing started, nothing written


@pytest.fixture(scope="module")
def campaign_folder(tmp_path_factory):
    """A finished two-run campaign folder, made without a cluster: each run's row as a
    worker returns it, stored and gathered as a campaign stores them."""
    from testbed.experiment.campaign import CampaignStore, execute_run, load_campaign

    base = tmp_path_factory.mktemp("campaign")
    (base / "c.toml").write_text(CAMPAIGN.replace("seeds = 1", "seeds = 2"))
    c = load_campaign(base / "c.toml")
    store = CampaignStore(base / "done")
    store.prepare(c)
    for task in c.tasks:
        store.write_row(execute_run(task))
    store.gather()
    return base / "done"


def _copy(folder, tmp_path):
    import shutil

    return shutil.copytree(folder, tmp_path / "copy")


def _edit_row(folder, edit):
    row_file = sorted((folder / "rows").glob("*.json"))[0]
    row = json.loads(row_file.read_text())
    edit(row)
    row_file.write_text(json.dumps(row))
    return row_file


ROW_EDITS = [  # what the row holds instead, the words of the warning
    ("id-and-status-only", lambda r: [r.pop(k) for k in list(r) if k not in ("run_id", "status")],
     "'case_id' is missing"),
    ("figure-as-text", lambda r: r.update({"F2.t_converge_s": "fast"}), "'F2.t_converge_s'"),
    ("force-error-as-text", lambda r: r.update({"F2.rms_force_error_N.L": "1e3"}),
     "'F2.rms_force_error_N.L'"),
    ("seed-as-text", lambda r: r.update(seed="1"), "'seed' is '1'"),
    ("figure-a-list", lambda r: r.update({"F2.theta_final": [1, 2]}), "single value"),
    ("another-run-id", lambda r: r.update(run_id="abc"), "not the file's name"),
    # before: gathered (a seed beyond int64 then stopped it on an OverflowError traceback)
    ("seed-beyond-any", lambda r: r.update(seed=10**30), "'seed' is 10000000000000000000000"),
    ("seed-negative", lambda r: r.update(seed=-5), "'seed' is -5: expected 0..9223372036854775807"),
    ("warnings-a-number", lambda r: r.update(warnings=5), "'warnings' is 5: expected text"),
    ("wall-negative", lambda r: r.update(wall_s=-1.0), "'wall_s' is -1.0"),
    # before: read by the benchmark as none (its µs per sample, moment RMS), silently
    ("step-time-as-text", lambda r: r.update({"F2.wall_s_per_step": "slow"}),
     "'F2.wall_s_per_step' is 'slow': expected a number"),
    ("moment-error-as-text", lambda r: r.update({"F2.rms_moment_error_Nm.l": "big"}),
     "'F2.rms_moment_error_Nm.l' is 'big': expected a number"),
    ("filter-status-a-number", lambda r: r.update({"F2.status": 5}),
     "'F2.status' is 5: expected text"),
]  # fmt: skip


@pytest.mark.parametrize(("name", "edit", "words"), ROW_EDITS, ids=[e[0] for e in ROW_EDITS])
def test_a_row_this_code_did_not_write_is_left_out(capsys, tmp_path, campaign_folder, name,
                                                    edit, words):  # fmt: skip
    folder = _copy(campaign_folder, tmp_path)
    row_file = _edit_row(folder, edit)
    code, out, err = cli(capsys, "campaign-report", folder)
    assert code == 0 and f"warning: {row_file}" in err and words in err, err
    assert json.loads((folder / "report.json").read_text())[0]["runs"] == 1  # the good one


@pytest.mark.parametrize(("key", "value", "kinds"), [
    ("F2.nis_mean", "lots", "'lots' (text)"), ("F2.consistent", "yes", "'yes' (text)"),
    ("theta_true", "x", "'x' (text)"), ("F2.formulation", 5, "5 (number)"),
])  # fmt: skip
def test_rows_that_disagree_on_a_columns_kind_name_the_files(capsys, tmp_path, campaign_folder,
                                                             key, value, kinds):  # fmt: skip
    """A row whose figure the report does not check is of another kind than the other
    rows' (text for a number, a number for text): exit 2 naming the column and each
    kind's row file, nothing written (before: a pyarrow ArrowInvalid traceback)."""
    folder = _copy(campaign_folder, tmp_path)
    row_file = _edit_row(folder, lambda r: r.update({key: value}))
    other = next(p for p in (folder / "rows").glob("*.json") if p != row_file)
    before = (folder / "results.parquet").read_bytes()
    code, out, err = cli(capsys, "campaign-report", folder)
    assert code == 2 and "Traceback" not in err, err
    assert f"{folder / 'rows'}: {key!r} is of several kinds" in err, err
    assert f"{row_file} {kinds}" in err and str(other) in err, err
    assert (folder / "results.parquet").read_bytes() == before
    assert not (folder / "report.md").exists()


def test_a_stub_row_is_run_again(tmp_path, campaign_folder):
    from testbed.experiment.campaign import CampaignStore

    folder = _copy(campaign_folder, tmp_path)
    row_file = _edit_row(folder, lambda r: [r.pop(k) for k in list(r)
                                            if k not in ("run_id", "status")])  # fmt: skip
    from testbed.common.errors import InputWarning

    with pytest.warns(InputWarning, match="case_id"):
        done = CampaignStore(folder).finished()
    assert row_file.stem not in done and len(done) == 1


INFO_EDITS = [
    ("within-as-text", lambda i: i.update(within_s="ten"), "within_s is 'ten'"),
    ("varied-a-number", lambda i: i.update(varied=3), "varied is 3"),
    ("settings-a-list", lambda i: i.update(settings=[1]), "settings is [1]"),
    ("grid-value-not-a-list", lambda i: i["settings"].update(grid={"damage.side": "left"}),
     "settings.grid"),
    ("steady-negative", lambda i: i["settings"].update(steady_after_s=-5),
     "settings.steady_after_s is -5"),
    ("not-an-object", None, "not a JSON object"),
]  # fmt: skip


@pytest.mark.parametrize(("name", "edit", "words"), INFO_EDITS, ids=[e[0] for e in INFO_EDITS])
def test_campaign_json_of_the_wrong_form(capsys, tmp_path, campaign_folder, name, edit, words):
    folder = _copy(campaign_folder, tmp_path)
    info = json.loads((folder / "campaign.json").read_text())
    if edit is None:
        info = [1, 2]
    else:
        edit(info)
    (folder / "campaign.json").write_text(json.dumps(info))
    before = (folder / "report.md").read_bytes() if (folder / "report.md").exists() else None
    code, _, err = cli(capsys, "campaign-report", folder)
    assert code == 2 and f"{folder / 'campaign.json'}: unreadable" in err and words in err, err
    after = (folder / "report.md").read_bytes() if (folder / "report.md").exists() else None
    assert after == before


def test_campaign_json_is_strict_and_a_foreign_table_refused(capsys, tmp_path, campaign_folder):
    def refuse(name):
        raise ValueError(name)

    json.loads((campaign_folder / "campaign.json").read_text(), parse_constant=refuse)
    folder = _copy(campaign_folder, tmp_path)
    import shutil

    shutil.rmtree(folder / "rows")
    table = pd.read_parquet(folder / "results.parquet")
    table["F2.t_converge_s"] = "fast"
    table.to_parquet(folder / "results.parquet")
    code, _, err = cli(capsys, "campaign-report", folder)
    assert code == 2 and "results.parquet: row 1" in err and "'F2.t_converge_s'" in err, err


def test_out_at_a_folder_that_is_not_a_campaign_folder(capsys, tmp_path):
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    for name, content in (("report.md", "my report\n"), ("campaign.json", '{"mine": 1}\n')):
        mine = tmp_path / name.replace(".", "-")
        mine.mkdir()
        (mine / name).write_text(content)
        code, _, err = cli(capsys, "campaign", tmp_path / "c.toml", "--out", mine)
        assert code == 2 and f"--out {mine}: not a campaign folder" in err and name in err
        assert "--force" in err and (mine / name).read_text() == content
        assert sorted(p.name for p in mine.iterdir()) == [name]
    code, _, err = cli(capsys, "campaign-report", tmp_path / "report-md")
    assert code == 2 and "no campaign.json" in err


@pytest.mark.parametrize("name", ["results.parquet", "report.md", "report.json", "rows",
                                  "row"])  # fmt: skip
def test_a_name_the_campaign_writes_of_the_other_kind(capsys, tmp_path, campaign_folder, name):
    """A folder where the campaign writes a file (results.parquet, report.md, a row), or a
    file where it writes rows/: exit 2 naming it before any run (before: the pending run
    flown, then 'Is a directory (….report.json.tmp)' naming a temporary file, or 'File
    exists (rows)'); campaign-report refuses a folder at a name it writes."""
    import shutil

    folder = _copy(campaign_folder, tmp_path)
    target = sorted((folder / "rows").glob("*.json"))[0] if name == "row" else folder / name
    if target.is_dir():
        shutil.rmtree(target)
        target.write_text("x")
    else:
        target.unlink(missing_ok=True)
        target.mkdir()
    (tmp_path / "c3.toml").write_text(CAMPAIGN.replace("seeds = 1", "seeds = 3"))
    rows = sorted(folder.glob("rows/*"))
    code, _, err = cli(capsys, "campaign", tmp_path / "c3.toml", "--out", folder, "--quiet",
                       "--workers", "1")  # fmt: skip
    kind = "a file, where a campaign writes its folder" if name == "rows" else (
        "a folder, where a campaign writes its file")  # fmt: skip
    assert code == 2 and f"--out {folder}" in err and f"its {target.name} is {kind}" in err, err
    assert sorted(folder.glob("rows/*")) == rows  # the third run was not flown
    if name in ("report.md", "report.json"):
        code, _, err = cli(capsys, "campaign-report", folder)
        assert code == 2 and f"{folder}: its {name} is a folder" in err, err


def test_keep_logs_where_logs_is_a_file(capsys, tmp_path, campaign_folder):
    """--keep-logs into a campaign folder whose logs is a file: exit 2 naming it before any
    run (before: each pending run failed, its row saying 'cannot write there (Not a
    directory)'); without --keep-logs the file is left alone."""
    folder = _copy(campaign_folder, tmp_path)
    (folder / "logs").write_text("mine")
    (tmp_path / "c3.toml").write_text(CAMPAIGN.replace("seeds = 1", "seeds = 3"))
    rows = sorted(folder.glob("rows/*"))
    code, _, err = cli(capsys, "campaign", tmp_path / "c3.toml", "--out", folder, "--quiet",
                       "--workers", "1", "--keep-logs")  # fmt: skip
    assert code == 2 and f"--out {folder}: its logs is a file, where --keep-logs writes its " \
        "folder logs" in err and "Traceback" not in err, err  # fmt: skip
    assert sorted(folder.glob("rows/*")) == rows and (folder / "logs").read_text() == "mine"


@pytest.mark.parametrize("which", ["folder", "rows"])
def test_a_campaign_folder_that_cannot_be_written(capsys, tmp_path, campaign_folder, which):
    """A read-only campaign folder (or its rows/): exit 2 naming it before any run, and
    campaign-report refuses a folder it cannot write its report in (before: 'Operation not
    permitted (….campaign.json.tmp)', a temporary file's name; a read-only rows/ failed
    after the run, writing its row)."""
    from conftest import read_only  # noqa: PLC0415

    folder = _copy(campaign_folder, tmp_path)
    (tmp_path / "c3.toml").write_text(CAMPAIGN.replace("seeds = 1", "seeds = 3"))
    rows = sorted(folder.glob("rows/*"))
    with read_only(folder if which == "folder" else folder / "rows"):
        code, _, err = cli(capsys, "campaign", tmp_path / "c3.toml", "--out", folder, "--quiet",
                           "--workers", "1")  # fmt: skip
        where = f"--out {folder}" + ("" if which == "folder" else " (rows/)")
        assert code == 2 and f"{where}: cannot write (" in err and "Traceback" not in err, err
        if which == "folder":
            code, _, err = cli(capsys, "campaign-report", folder)
            assert code == 2 and f"{folder}: cannot write (" in err, err
    assert sorted(folder.glob("rows/*")) == rows  # the third run was not flown


def test_out_that_cannot_be_made(capsys, tmp_path):
    """An --out below a file, or where no folder can be made: an error naming --out before
    any scenario is read or any worker starts (before: the OSError's bare text)."""
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    a_file = tmp_path / "file"
    a_file.write_text("x")
    for out, words in ((a_file / "sub" / "dir", f"--out {a_file / 'sub'}: cannot write: "
                        f"{a_file} is a file, not a folder"),
                       ("/proc/no/such", "--out /proc/no: cannot write (")):  # fmt: skip
        code, _, err = cli(capsys, "campaign", tmp_path / "c.toml", "--out", out, "--quiet")
        assert code == 2 and words in err and "Traceback" not in err, err


SCHEDULERS = [
    ("", "expected a Dask scheduler address"),
    ("  ", "expected a Dask scheduler address"),
    ("tcp://127.0.0.1:99999", "port 99999 is outside 1..65535"),
    ("tcp://127.0.0.1:0", "port 0 is outside"),
    ("127.0.0.1:8786", "expected a Dask scheduler address"),
]


@pytest.mark.parametrize(("address", "words"), SCHEDULERS, ids=[repr(s[0]) for s in SCHEDULERS])
def test_scheduler_address_checked_before_connecting(capsys, tmp_path, address, words):
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    out = tmp_path / "out"
    code, _, err = cli(capsys, "campaign", tmp_path / "c.toml", "--out", out,
                       "--scheduler", address)  # fmt: skip
    assert code == 2 and f"--scheduler {address!r}" in err and words in err, err
    assert not out.exists()


def test_write_avl_keeps_a_foreign_body_file(capsys, tmp_path):
    (tmp_path / "fus.dat").write_text(_points(BODY))
    (tmp_path / "body.avl").write_text(_deck(body="fus.dat"))
    mine = tmp_path / "out.body1.dat"
    mine.write_text("my own body\n")
    code, _, err = cli(capsys, "write-avl", tmp_path / "body.avl", "--out", tmp_path / "out.avl")
    assert code == 2 and f"{mine}: exists" in err and "--force" in err, err
    assert mine.read_text() == "my own body\n" and not (tmp_path / "out.avl").exists()
    code, _, err = cli(capsys, "write-avl", tmp_path / "body.avl", "--out", tmp_path / "out.avl",
                       "--force")  # fmt: skip
    assert code == 0 and mine.read_text() != "my own body\n"


@pytest.mark.parametrize("where", ["missing-folder", "proc", "folder"])
def test_plot_path_checked_before_the_envelope(capsys, tmp_path, monkeypatch, where):
    import testbed.api

    def never(*a, **k):
        raise AssertionError("the envelope was computed")

    monkeypatch.setattr(testbed.api, "flight_envelope", never)
    plot = {"missing-folder": tmp_path / "no" / "e.png", "proc": "/proc/e.png",
            "folder": tmp_path / "d.png"}[where]  # fmt: skip
    (tmp_path / "d.png").mkdir()
    code, _, err = cli(capsys, "envelope", "paper-wing", "--plot", plot)
    assert code == 2 and f"--plot {plot}" in err and "Traceback" not in err, err


def test_scenario_path_that_is_a_folder(capsys, tmp_path):
    folder = tmp_path / "case.toml"
    folder.mkdir()
    for cmd in (["run", folder, "--quiet"], ["export-jsbsim", folder, "--out", tmp_path / "x"]):
        code, _, err = cli(capsys, *cmd)
        assert code == 2 and f"scenario {str(folder)!r}: is a folder" in err, err


@pytest.mark.parametrize("keyword", ["AFILE", "BFILE"])
def test_airfoil_or_body_file_that_is_a_folder(capsys, tmp_path, keyword):
    (tmp_path / "shape.dat").mkdir()
    deck = _deck(foil="shape.dat") if keyword == "AFILE" else _deck(body="shape.dat")
    (tmp_path / "wing.avl").write_text(deck)
    code, _, err = cli(capsys, "aero", tmp_path / "wing.avl")
    line = deck.splitlines().index("shape.dat") + 1
    assert code == 2 and f"wing.avl:{line}: {keyword}:" in err and "is a folder" in err, err


C172 = (scenario_dir() / "c172-tip.toml").read_text()
# JSBSim model and deck pairs that do not fit (docs/aircraft.md): (old, new, words, key)
BAD_PAIRS = [
    ('rudder = "fcs/rudder-pos-rad"\n', "", "control 'rudder' of the deck c172.avl has no "
     "mapping", "[sixdof.controls]"),
    ('aileron = "fcs/right-aileron-pos-rad"', 'aileron = "fcs/aileron-pos-rad"',
     "no property 'fcs/aileron-pos-rad'", 'aileron = "fcs/aileron-pos-rad"'),
    ('rudder = "fcs/rudder-pos-rad"', 'rudder = "fcs/rudder-pos-rad"\nslat = "fcs/slat-pos-rad"',
     "'slat': the deck c172.avl has no such control", 'slat = "fcs/slat-pos-rad"'),
    ('length_unit = "in"', 'length_unit = "ft"', "differs from the JSBSim model 'c172p'",
     'length_unit = "ft"'),
    ("geometry_origin_m = [0.72009, 0.0, 1.50876]", "geometry_origin_m = [30.0, 0.0, 1.5]",
     "put the deck off the model", "geometry_origin_m = [30.0, 0.0, 1.5]"),
    # the user's file named, not the cached callback variant's
    ('aircraft = "c172p"', 'aircraft = "c172p"\njsbsim_root = "jroot"',
     "jroot/aircraft/c172p/c172p.xml: the model has no engines", 'aircraft = "c172p"'),
    # a position JSBSim names in degrees read as radians (57 times the deflection)
    ('rudder = "fcs/rudder-pos-rad"', 'rudder = "fcs/rudder-pos-deg"',
     "'fcs/rudder-pos-deg' is in deg but the binding reads it in rad: give unit = \"deg\"",
     'rudder = "fcs/rudder-pos-deg"'),
    # a normalised position (no unit) read as radians: 57.3 deg at 1 (before: it flew,
    # the inner loop inverting whatever the lattice read, with the aileron's travel 2.9
    # times the surface's on JSBSim's A320)
    ('aileron = "fcs/right-aileron-pos-rad"', 'aileron = "fcs/right-aileron-pos-norm"',
     "'fcs/right-aileron-pos-norm' is a normalised position",
     'aileron = "fcs/right-aileron-pos-norm"'),
    # a position not named fcs/NAME-pos-…: at its control's line (before: at [sixdof]'s
    # aircraft, the message naming no control)
    ('elevator = "fcs/elevator-pos-rad"', 'elevator = ""',
     "control 'elevator': position '': not fcs/NAME-pos-", 'elevator = ""'),
]  # fmt: skip


@pytest.mark.parametrize(("old", "new", "words", "line"), BAD_PAIRS,
                         ids=[p[2][:28] for p in BAD_PAIRS])  # fmt: skip
def test_bad_model_and_deck_pair(capsys, tmp_path, old, new, words, line):
    """A deck and JSBSim model that do not fit: an unmapped control, a property the model
    lacks, a control the deck lacks, a unit or an origin that puts the deck off the model,
    a model without engines (a user's copy of the c172p in its jsbsim_root): exit status
    2, no traceback, the message names the file, the line of the key and what is wrong."""
    import xml.etree.ElementTree as ET

    from testbed.flight.jsbsim_model import find_model

    src = find_model("c172p").xml
    tree = ET.parse(src)
    prop = tree.getroot().find("propulsion")
    for engine in prop.findall("engine"):
        prop.remove(engine)
    (tmp_path / "jroot" / "aircraft" / "c172p").mkdir(parents=True)
    tree.write(tmp_path / "jroot" / "aircraft" / "c172p" / "c172p.xml")
    path = tmp_path / "bad.toml"
    text = edit(C172, old, new).replace("duration_s = 40.0", "duration_s = 1.0")
    path.write_text(text)
    code, out, err = cli(capsys, "run", path, "--out", tmp_path / "out", "--quiet", "--no-plots")
    assert code == 2 and "Traceback" not in err, err
    assert words in err and f"bad.toml:{text.splitlines().index(line) + 1}:" in err, err
    assert not (tmp_path / "out").exists()


def test_a_broken_model_file_in_jsbsim_root(capsys, tmp_path):
    """A user's model cut short, or with a metric that is not a number: the scenario's
    [sixdof] aircraft line and the model file's own line (the parser's), no traceback."""
    from testbed.flight.jsbsim_model import find_model

    model = find_model("c172p").xml.read_text()
    folder = tmp_path / "jroot" / "aircraft" / "c172p"
    folder.mkdir(parents=True)
    text = edit(C172, 'aircraft = "c172p"', 'aircraft = "c172p"\njsbsim_root = "jroot"')
    path = tmp_path / "bad.toml"
    path.write_text(text)
    line = text.splitlines().index('aircraft = "c172p"') + 1
    cut = model[: model.index("</metrics>")]
    for xml, words in ((cut, f"c172p.xml:{cut.count(chr(10)) + 1}: not a readable JSBSim model"),
                       (re.sub(r"<wingspan([^>]*)>[^<]*<", r"<wingspan\1> wide <", model),
                        "c172p.xml: <wingspan> = 'wide': expected a finite number")):  # fmt: skip
        (folder / "c172p.xml").write_text(xml)
        code, out, err = cli(capsys, "run", path, "--out", tmp_path / "o", "--quiet")
        assert code == 2 and "Traceback" not in err, err
        assert f"bad.toml:{line}: " in err and words in err, err


def test_a_model_reading_a_property_only_its_host_program_sets(capsys, tmp_path):
    """A model whose system reads a property nothing in JSBSim defines (as JSBSim's own
    fokker100's pushback system reads FlightGear's /sim/model/pushback/position-norm, and
    JSBSim's run_ic raises): the property is declared at 0 and the run flies, with one
    warning at the scenario's [sixdof] aircraft line naming it (before: an error asking
    for a copy of the model that declares it; before that, JSBSim's LogExceptionError as a
    traceback from the controls' calibration)."""
    xml, path = _c172p_with_system(
        tmp_path,
        '  <switch name="systems/tow/linked">\n   <default value="0"/>\n'
        '   <test value="1">\n    /sim/model/tow/position-norm gt 0.95\n   </test>\n'
        "  </switch>\n", duration=1.0)  # fmt: skip
    text = path.read_text()
    line = text.splitlines().index('aircraft = "c172p"') + 1
    code, out, err = cli(capsys, "run", path, "--out", tmp_path / "out", "--quiet", "--no-plots")
    assert code == 0, err
    warned = [w for w in err.splitlines() if "declared at 0" in w]
    assert len(warned) == 1, err
    where = f"bad.toml:{line}: {xml}: "
    assert where + "the model reads 1 property no JSBSim" in warned[0], warned
    assert "/sim/model/tow/position-norm" in warned[0]
    assert "does not exist" not in out + err
    assert (tmp_path / "out" / "truth.csv").is_file()


def test_a_campaign_row_whose_tracking_or_trim_is_not_a_number():
    """A row's tracking.* and trim.* (the six-DOF truth's, as testbed run prints them) are
    numbers or none: a row with text there is not one this code writes (before: taken,
    and the text carried into results.parquet, where every row was edited alike)."""
    from testbed.experiment.campaign import row_problem, run_key

    row = {"run_id": run_key("c", 1), "case_id": "c", "scenario": "s", "seed": 1,
           "status": "completed", "wall_s": 1.0, "error": None,
           "tracking.rms_phi_error_deg": 0.4, "trim.throttle": 0.6,
           "trim.deflections_deg.elevator": -1.5,
           "tracking.max_abs_phi_error_deg_from_onset_plus_5s": None}  # fmt: skip
    assert row_problem(row, row["run_id"]) is None
    for key in ("tracking.rms_phi_error_deg", "trim.throttle", "trim.deflections_deg.elevator"):
        why = row_problem({**row, key: "abc"}, row["run_id"])
        assert why == f"{key!r} is 'abc': expected a number", why


def test_an_unsettled_governor_at_a_trim_trial_is_no_trim(capsys, tmp_path, monkeypatch):
    """A governed propeller that does not settle at one of the six-DOF trim solver's trials
    (JSBSim's pc7 at 250 m/s, 3000 m: a trial throttle of 27.6, the governor in a limit
    cycle there) is the run's no_trim, naming the trial, not an error naming a throttle
    the user never gave as "the initial condition's" (emulated here on the c172p: its
    start_engines fails at every throttle off the thrust table's 0.05 steps)."""
    from testbed.flight.jsbsim_host import EnginesNotSettled, JSBSimHost

    set_throttle, start_engines = JSBSimHost.set_throttle, JSBSimHost.start_engines

    def remember(self, eta):
        self.trial = eta
        set_throttle(self, eta)

    def unsettled(self):
        eta = getattr(self, "trial", 1.0)
        if abs(20.0 * eta - round(20.0 * eta)) > 1e-9:  # a trim's trial
            exc = EnginesNotSettled(f"{self.source}: the engines' thrust did not settle")
            exc.thrust_N = (0.0,)
            raise exc
        start_engines(self)

    monkeypatch.setattr(JSBSimHost, "set_throttle", remember)
    monkeypatch.setattr(JSBSimHost, "start_engines", unsettled)
    path = tmp_path / "c172.toml"
    path.write_text(C172.replace("duration_s = 40.0", "duration_s = 1.0"))
    code, out, err = cli(capsys, "run", path, "--out", tmp_path / "out", "--quiet", "--no-plots")
    assert code == 2, err
    assert "c172.toml: no trim at 51.4 m/s, 1500 m: at one of the trim solver's trials, " in err, (
        err
    )
    assert "c172p.xml: the engines' thrust did not settle" in err


def _c172p_with_system(tmp_path, body, duration=2.0):
    """A JSBSim root under ``tmp_path`` holding a copy of the c172p with the system
    ``body`` (a channel's elements), and the C172 scenario flying it for ``duration`` s."""
    from testbed.flight.jsbsim_model import find_model

    folder = tmp_path / "jroot" / "aircraft" / "c172p"
    (folder / "Systems").mkdir(parents=True)
    model = find_model("c172p").xml.read_text()
    at = model.index("<flight_control")
    (folder / "c172p.xml").write_text(model[:at] + '<system file="x"/>\n' + model[at:])
    (folder / "Systems" / "x.xml").write_text(
        '<?xml version="1.0"?>\n<system name="x">\n <channel name="X">\n' + body
        + " </channel>\n</system>\n")  # fmt: skip
    text = edit(C172, 'aircraft = "c172p"', 'aircraft = "c172p"\njsbsim_root = "jroot"')
    text = text.replace("duration_s = 40.0", f"duration_s = {duration}")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return folder / "c172p.xml", path


def test_a_model_reading_a_host_property_only_after_the_start(capsys, tmp_path):
    """A property no JSBSim model defines, read only from t = 1 s (a channel whose
    ``execute`` a switch on the time turns on): the declaration at start-up's run_ic does
    not see it, and the flight's run() raises. An error naming the model and the property,
    exit 2 (before: JSBSim's LogExceptionError as a traceback out of JSBSimHost.step)."""
    xml, path = _c172p_with_system(tmp_path, (
        '  <switch name="systems/x/on"><default value="0"/>\n'
        '   <test value="1">simulation/sim-time-sec gt 1.0</test></switch>\n </channel>\n'
        ' <channel name="Late" execute="systems/x/on">\n'
        '  <fcs_function name="systems/x/f"><function><property>/sim/late/a</property>'
        "</function></fcs_function>\n"))  # fmt: skip
    code, out, err = cli(capsys, "run", path, "--out", tmp_path / "out", "--quiet", "--no-plots")
    assert code == 2, err
    assert "Traceback" not in err
    line = [w for w in err.splitlines() if w.startswith("testbed run: error:")]
    assert len(line) == 1, err
    assert f"{xml}: at t = 1.0" in line[0] and "reads /sim/late/a, which no JSBSim" in line[0]


@pytest.mark.parametrize("seeds", [1, 2])  # one run here, two on the cluster
def test_a_campaign_issues_a_model_warning_once(capsys, tmp_path, seeds):
    """A campaign of a scenario whose model reads a property no JSBSim model defines: the
    warning once, as the campaign is read (before: again from the first run, "(run ...,
    seed 1; each warning shown once per campaign call)", the run's not known to be the
    same as the reading's)."""
    _, path = _c172p_with_system(tmp_path, (
        '  <fcs_function name="systems/x/f"><function><property>/sim/x/a</property>'
        "</function></fcs_function>\n"))  # fmt: skip
    camp = tmp_path / "camp.toml"
    camp.write_text(f'scenario = "bad.toml"\nseeds = {seeds}\nfilters = ["F2"]\n[overrides]\n'
                    '"simulation.duration_s" = 0.5\n')  # fmt: skip
    code, out, err = cli(capsys, "campaign", camp, "--out", tmp_path / "c", "--workers", "1",
                         "--quiet")  # fmt: skip
    assert code == 0, err
    warned = [w for w in err.splitlines() if "/sim/x/a" in w]
    assert len(warned) == 1, err


def test_a_pilot_throttle_of_an_engine_the_model_does_not_have(tmp_path):
    """The one-engine c172p reading FlightGear's pilot throttle of engine 5: declared at 0,
    and nothing sets it (the host sets the pilot throttles of the model's engines). The
    warning says so (before: "the pilot throttle among them set to the throttle")."""
    from testbed.experiment.scenario import read_scenario

    _, path = _c172p_with_system(tmp_path, (
        '  <fcs_function name="systems/x/f"><function>'
        "<property>/controls/engines/engine[5]/throttle</property></function>"
        "</fcs_function>\n"))  # fmt: skip
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        read_scenario(path)
    texts = [str(w.message) for w in caught if issubclass(w.category, InputWarning)]
    assert len(texts) == 1, texts
    assert "/controls/engines/engine[5]/throttle" in texts[0]
    assert "set to the throttle" not in texts[0]
    assert "engine 5 held at 0: the model has 1 engine" in texts[0]


def test_a_model_whose_engines_do_not_push_at_full_throttle(tmp_path):
    """JSBSim's fokker50 as the jsbsim package ships it, at 200 kt: its PW125BX turboprops,
    started by JSBSim's steady state, are left below idle with their torque limiter
    (<ielumaxtorque>, 640 ft·lb) holding the throttle, their windmilling propellers
    dragging: the thrust at full throttle, measured for [aircraft] thrust_max_N, is
    negative. A warning at the [sixdof] aircraft line names it and the engines' state
    (before: thrust_max -10.1 kN taken silently, then "no trim ... the solver did not
    converge ... max residual inf"); the export, which needs no trim, still reads it."""
    from testbed.experiment.scenario import read_scenario

    text = edit(C172, 'aircraft = "c172p"', 'aircraft = "fokker50"')
    # the c172 deck's reference point (14.85 in) on the fokker50's AERORP (497.1 in, 0, 0)
    placed = 'geometry_origin_m = [12.24915, 0.0, 0.0]\nmetrics_mismatch = "accept"'
    text = edit(text, "geometry_origin_m = [0.72009, 0.0, 1.50876]", placed)
    text = edit(text, "speed_kt = 100.0", "speed_kt = 200.0")
    path = tmp_path / "f50.toml"
    path.write_text(text)
    line = text.splitlines().index('aircraft = "fokker50"') + 1
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scn = read_scenario(path)
    said = [str(w.message) for w in caught if "full-throttle thrust" in str(w.message)]
    assert len(said) == 1, [str(w.message) for w in caught]
    assert said[0].startswith(f"{path}:{line}: aircraft = 'fokker50': the engines' full-throttle")
    assert re.search(r"engines started, is -\d+\.\d kN, not positive \(engine 0 \(PW125BX\): "
                     r"N1 [\d.]+ %, [\d.]+ hp, its torque limiter \(<ielumaxtorque>\) holding",
                     said[0]), said[0]  # fmt: skip
    assert scn.thrust_max < 0.0


def test_panels_plot_into_a_folder_and_a_root_without_aircraft(capsys, tmp_path):
    """testbed panels --plot naming a folder says it is one (before: 'expected a .png, .pdf
    or .svg file name' of a name ending .png); --jsbsim-root without an aircraft/ folder is
    refused as [sixdof] jsbsim_root is (before: silently ignored, the model found
    elsewhere)."""
    (tmp_path / "d.png").mkdir()
    code, _, err = cli(capsys, "panels", "paper-wing", "--plot", tmp_path / "d.png")
    assert code == 2 and f"--plot {tmp_path / 'd.png'}: is a folder" in err, err
    (tmp_path / "root").mkdir()
    code, _, err = cli(capsys, "panels", "transport", "--plot", tmp_path / "p.png", "--aircraft",
                       "transport", "--jsbsim-root", tmp_path / "root")  # fmt: skip
    assert code == 2 and f"--jsbsim-root {tmp_path / 'root'}: no aircraft/ folder" in err, err
    assert not (tmp_path / "p.png").exists()


@pytest.mark.parametrize("command", ["panels", "envelope"])
def test_an_empty_aircraft_name_is_refused(capsys, tmp_path, command):
    """--aircraft '' (before: taken as no --aircraft — panels drew no model, envelope flew
    the default transport — silently)."""
    code, out, err = cli(capsys, command, "paper-wing", "--plot", tmp_path / "p.png",
                         "--aircraft", "")  # fmt: skip
    assert code == 2 and "argument --aircraft: empty name" in err and "Traceback" not in err, err
    assert not (tmp_path / "p.png").exists()


@pytest.mark.parametrize("cmd", [
    ("run",), ("aero",), ("panels",),
])  # fmt: skip
def test_a_pipe_or_device_given_as_a_scenario_or_geometry_says_so(capsys, tmp_path, cmd):
    """A path that exists but is not a regular file (a FIFO, /dev/null) is named as such,
    not as missing (before: 'no such file' / 'not found')."""
    fifo = tmp_path / "in.toml"
    os.mkfifo(fifo)
    for path in (fifo, "/dev/null"):
        code, out, err = cli(capsys, *cmd, path)
        assert code == 2 and "Traceback" not in err, err
        assert "not a regular file (a pipe or a device)" in err, err
        assert "no such file" not in err and "not found" not in err, err


def test_envelope_of_a_deck_on_a_jsbsim_package_model_points_to_a_scenario(capsys):
    """testbed envelope DECK --aircraft NAME flies a built-in model only (the deck unplaced,
    its controls unbound); a JSBSim package model (the A320) is refused saying that a
    scenario places and binds it (before: only 'not among the built-in aircraft')."""
    code, _, err = cli(capsys, "envelope", "transport", "--aircraft", "A320")
    assert code == 2 and "any other JSBSim model needs a scenario" in err, err
    assert "Traceback" not in err
