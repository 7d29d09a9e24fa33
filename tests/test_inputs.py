"""The probing inputs: the information-enhancing design and the components ``[inputs] added``
puts on top of it (testbed.flight.inputs, docs/file-formats.md)."""

import math

import numpy as np
import pytest

from testbed.common.errors import InputError
from testbed.common.resources import scenario_dir
from testbed.experiment.scenario import default_inputs, load_scenario, read_scenario
from testbed.experiment.truth import make_truth
from testbed.flight.inputs import information_enhancing

BASE = (scenario_dir() / "flyable-tip.toml").read_text()
ADDED = (
    'design = "information-enhancing"\nadded = { alpha = { sinusoids = [{ amplitude_deg = 1.5, '
    "period_s = 4.0 }] }, beta = { sinusoids = [{ amplitude_deg = 2.0, period_s = 3.0, "
    "phase_deg = 90.0 }], steps = [{ time_s = 5.0, size_deg = 0.5 }] } }"
)


def _scenario(tmp_path, inputs: str):
    text = BASE.replace('design = "information-enhancing"', inputs, 1)
    assert text != BASE
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


def test_added_components_sit_on_top_of_the_design(tmp_path):
    """u(t) = the design's u(t) + the added sinusoids and steps, evaluated by hand."""
    scn = read_scenario(_scenario(tmp_path, ADDED))
    speed, throttle = 139.0, 0.4
    plain = information_enhancing(scn.alpha0, throttle, speed)
    added = default_inputs(scn, speed, throttle)
    for t in np.linspace(0.0, 20.0, 41):
        d = added(t) - plain(t)
        beta = math.radians(2.0) * math.sin(2 * math.pi * t / 3.0 + math.pi / 2)
        beta += math.radians(0.5) if t >= 5.0 else 0.0
        expected = [math.radians(1.5) * math.sin(2 * math.pi * t / 4.0), beta, 0.0, 0.0]
        np.testing.assert_allclose(d, expected, rtol=0, atol=1e-15)
    # the design's own channels are kept (base α, their sinusoids)
    assert added.alpha.base == plain.alpha.base
    assert added.alpha.sinusoids[0] == plain.alpha.sinusoids[0]


def test_without_added_components_the_design_is_unchanged(tmp_path):
    scn = read_scenario(_scenario(tmp_path, 'design = "information-enhancing"\n'))
    assert scn.inputs_added is None
    a, b = default_inputs(scn, 139.0, 0.4), information_enhancing(scn.alpha0, 0.4, 139.0)
    assert a == b


def test_the_six_dof_truth_flies_the_added_components_around_its_trim():
    """The six-DOF truth's commands: the design around its own trim α, plus the added."""
    scn = load_scenario(
        "sixdof-undamaged",
        {"inputs": {"added": {"alpha": {"sinusoids": [{"amplitude_deg": 1.0, "period_s": 4.0}]}}},
         "simulation": {"duration_s": 2.0}},
    )  # fmt: skip
    truth = make_truth(scn)
    trim = truth.trim
    plain = information_enhancing(trim.alpha, trim.throttle, trim.speed)
    for t in (0.0, 0.7, 1.0, 1.9):
        d = truth.inputs(t) - plain(t)
        assert d[0] == pytest.approx(math.radians(1.0) * math.sin(2 * math.pi * t / 4.0), abs=1e-15)
        assert d[1:] == pytest.approx([0.0, 0.0, 0.0], abs=0.0)


@pytest.mark.parametrize(
    ("inputs", "words"),
    [
        ('design = "information-enhancing"\nadded = { alpha = { base_deg = 2.0 } }',
         "has no base"),
        ('design = "information-enhancing"\nadded = { gamma = { steps = [] } }',
         "unknown key 'gamma'"),
        ('design = "information-enhancing"\nadded = { alpha = { sinusoids = [{ amplitude_deg '
         "= 40.0, period_s = 4.0 }] } }", "at most 30 deg"),
        ('design = "information-enhancing"\nadded = { beta = { sinusoids = [{ amplitude_deg '
         "= 1.0 }] } }", "period_s"),
        ('design = "information-enhancing"\nadded = { phi = { sinusoids = [{ amplitude_deg '
         "= 60.0, period_s = 8.0 }], steps = [{ time_s = 3.0, size_deg = 15.0 }] } }",
         "with the design's ±10 deg reaches 85.0 deg: expected at most 80 deg"),
        ('design = "explicit"\nadded = { alpha = { steps = [] } }',
         "only with design = 'information-enhancing'"),
        ('design = "information-enhancing"\nadded = 3', "expected"),
        # (before: the reach written out in 309 digits)
        ('design = "information-enhancing"\nadded = { beta = { sinusoids = [{ amplitude_deg '
         "= 1e308, period_s = 3.0 }] } }", "the beta channel reaches 1e+308 deg: expected"),
    ],
)  # fmt: skip
def test_bad_added_components_are_errors_at_their_line(tmp_path, inputs, words):
    path = _scenario(tmp_path, inputs)
    with pytest.raises(InputError) as e:
        read_scenario(path)
    assert words in str(e.value)
    assert str(path) in str(e.value) and e.value.line is not None


EXPLICIT = 'design = "explicit"\nalpha = { base_deg = 6.0 }\neta = '


@pytest.mark.parametrize(
    ("inputs", "words"),
    [
        # before: the plain amplitude (size) was ignored beside the one in degrees
        ('design = "information-enhancing"\nadded = { alpha = { sinusoids = [{ amplitude = 0.5, '
         "amplitude_deg = 1.0, period_s = 4.0 }] } }",
         "amplitude in inputs.added.alpha.sinusoids.0: angles are given in degrees: use "
         "amplitude_deg"),
        ('design = "information-enhancing"\nadded = { beta = { steps = [{ time_s = 1.0, '
         "size_deg = 1.0, size = 3.0 }] } }", "size in inputs.added.beta.steps.0"),
        # before: the throttle's base_deg was ignored and its base silently 1.0
        (EXPLICIT + "{ base_deg = 0.5 }", "base_deg in inputs.eta: the throttle is a fraction: "
         "use base"),
        (EXPLICIT + "{ base = 0.5, sinusoids = [{ amplitude = 0.1, amplitude_deg = 0.1, "
         "period_s = 3.0 }] }", "amplitude_deg in inputs.eta.sinusoids.0"),
    ],
)  # fmt: skip
def test_a_value_in_the_other_unit_is_an_error_not_ignored(tmp_path, inputs, words):
    text = BASE.replace('design = "information-enhancing"\nalpha = { base_deg = 6.0 }', inputs, 1)
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(InputError) as e:
        read_scenario(path)
    # at the line of the channel (the inputs' last)
    line = text.count("\n", 0, text.index(inputs) + len(inputs)) + 1
    assert words in str(e.value) and e.value.line == line, str(e.value)


@pytest.mark.parametrize("key", ["sinusoids", "steps"])
def test_the_designs_alpha_takes_its_base_only(tmp_path, key):
    """The information-enhancing design with [inputs.alpha] sinusoids or steps: an error
    pointing at [inputs] added (before: they were dropped, α flying the design alone)."""
    extra = ("sinusoids = [{ amplitude_deg = 2.0, period_s = 4.0 }]" if key == "sinusoids"
             else "steps = [{ time_s = 1.0, size_deg = 2.0 }]")  # fmt: skip
    path = tmp_path / "s.toml"
    path.write_text(BASE.replace("alpha = { base_deg = 6.0 }",
                                 f"alpha = {{ base_deg = 6.0, {extra} }}", 1))  # fmt: skip
    with pytest.raises(InputError) as e:
        read_scenario(path)
    assert f"alpha {key}: the information-enhancing design takes α's base_deg only" in str(e.value)
    assert "[inputs] added" in str(e.value) and e.value.line == BASE.count("\n", 0, BASE.index(
        "alpha = { base_deg")) + 1  # fmt: skip


def test_an_alpha_table_without_base_deg_keeps_the_designs_alpha(tmp_path):
    """The information-enhancing design's [inputs.alpha] gives only its base α: a table
    without base_deg keeps the design's 6°, as no table does (before: 0°, and the trim at
    α = 0 failed naming no line); base_deg = 4 gives 4°."""
    line = "alpha = { base_deg = 6.0 }"
    assert line in BASE
    scns = []
    for alpha in ("alpha = {}", "", "alpha = { base_deg = 4.0 }"):
        path = tmp_path / f"s{len(scns)}.toml"
        path.write_text(BASE.replace(line, alpha, 1))
        scns.append(read_scenario(path))
    assert scns[0].alpha0 == pytest.approx(math.radians(6.0)) == scns[1].alpha0
    assert scns[2].alpha0 == pytest.approx(math.radians(4.0))
