"""The estimator interface's consistency test, the prior ([prior] apart from [damage]) and
F4, the identifier (docs/estimator-interface.md, docs/prior.md, docs/identification.md)."""

import math
import re
from dataclasses import replace

import numpy as np
import pytest

from testbed.common.errors import InputError
from testbed.common.resources import scenario_dir
from testbed.damage.descriptions import Hole, TipLoss
from testbed.estimation.identifier import IdentifierSettings, LoadBank, hypotheses, log_prior
from testbed.estimation.interface import ConsistencyMonitor, ConsistencySettings, EstimateReport
from testbed.estimation.prior import PriorSpec, prior_rng, told_damage
from testbed.experiment.scenario import read_scenario
from testbed.flight.airframe import AirframeAero, AirState
from testbed.vlm.system import VLMSystem

SIX_TIP = (scenario_dir() / "sixdof-tip.toml").read_text()


def _six_dof_case(damage: str, duration_s: float, filters: str) -> str:
    """The built-in sixdof-tip scenario with another [damage] table (its lines), run length
    and [[filter]] tables."""
    head = SIX_TIP[: SIX_TIP.index("[damage]")]
    tail = SIX_TIP[SIX_TIP.index("[sixdof]") : SIX_TIP.index("[[filter]]")]
    text = head + "[damage]\n" + damage + "\n" + tail + filters
    return text.replace("duration_s = 60.0", f"duration_s = {duration_s}")


def _reports(nis: np.ndarray, rate: float = 50.0):
    return [EstimateReport(k / rate, None, float(v), 6, False) for k, v in enumerate(nis)]


def test_consistency_monitor_quiet_under_its_own_model():
    """χ²(6) innovations for 10 minutes at 50 Hz, 20 seeds: never flagged (the window's
    false-alarm probability is 1e-4, and 1 s of failing windows is needed)."""
    for seed in range(20):
        mon = ConsistencyMonitor(ConsistencySettings(), 50.0, 6)
        for r in _reports(np.random.default_rng(seed).chisquare(6, 30_000)):
            mon.add(r)
        assert mon.consistent, seed


def test_consistency_monitor_flags_a_wrong_model_and_ignores_a_short_transient():
    rng = np.random.default_rng(3)
    nis = rng.chisquare(6, 3000)
    # a right model after a change: 0.2 s of huge NIS, then consistent again (a window
    # holds (limit − E[Y]) n / (c − E[Y]) ≈ 12 clipped samples above its mean)
    spiked = nis.copy()
    spiked[1000:1010] = 1e4
    mon = ConsistencyMonitor(ConsistencySettings(), 50.0, 6)
    for r in _reports(spiked):
        mon.add(r)
    assert mon.consistent
    # a wrong model: innovations 40 % larger in variance from t = 20 s on
    wrong = nis.copy()
    wrong[1000:] *= 1.4
    mon = ConsistencyMonitor(ConsistencySettings(), 50.0, 6)
    for r in _reports(wrong):
        mon.add(r)
    assert not mon.consistent
    assert 20.0 <= mon.inconsistent_since <= 25.0  # within the 5 s window
    # the flag is latched, and a divergence sets it at once
    mon = ConsistencyMonitor(ConsistencySettings(), 50.0, 6)
    mon.add(EstimateReport(1.5, None, math.nan, 6, True))
    assert mon.inconsistent_since == 1.5


def _random_walk_filter(seed: int, slope: float, steps: int = 3000, dt: float = 0.02):
    """Reports of a Kalman filter of a 2-D random walk b (q = 0.01 /s) measured directly
    (R = I): its innovations' NIS and the drift part's slow states and information. The
    measurements carry an unmodelled ramp of ``slope`` per second on the first component
    from 20 s on (0: the filter's model is right)."""
    rng = np.random.default_rng(seed)
    q, b, est, p, info = 0.01 * dt, np.zeros(2), np.zeros(2), np.eye(2), np.zeros((2, 2))
    out = []
    for k in range(steps):
        t = k * dt
        b = b + rng.normal(0.0, math.sqrt(q), 2)
        z = b + rng.normal(0.0, 1.0, 2) + [slope * max(0.0, t - 20.0), 0.0]
        p_prior = p + q * np.eye(2)
        s_inv = np.linalg.inv(p_prior + np.eye(2))
        y = z - est
        gain = p_prior @ s_inv
        est, p = est + gain @ y, (np.eye(2) - gain) @ p_prior
        info = info + (p_prior - p)
        out.append(EstimateReport(t, None, float(y @ s_inv @ y), 2, False,
                                  slow_states=est.copy(), slow_information=info))  # fmt: skip
    return out


def test_consistency_drift_part_is_chi_square_and_flags_a_slow_misfit():
    """The drift part (ConsistencyMonitor's docstring) on a Kalman filter whose model is
    right: never flagged over 20 seeds of 60 s, and dᵀC⁻¹d over 5 s windows averages its
    dimension (2) within 10 %. With a slow unmodelled ramp (0.25 σ/s) that the NIS part
    misses or flags later (the innovations' mean lags by 0.35 σ), the drift part flags it
    within 16 s (at its default drift_alpha, 1e-7)."""
    stats = []
    for seed in range(20):
        reports = _random_walk_filter(seed, 0.0)
        mon = ConsistencyMonitor(ConsistencySettings(), 50.0, 2)
        for r in reports:
            mon.add(r)
        assert mon.consistent, seed
        for a, b in zip(reports[250:], reports, strict=False):
            d = a.slow_states - b.slow_states
            stats.append(d @ np.linalg.solve(a.slow_information - b.slow_information, d))
    assert abs(np.mean(stats) - 2.0) < 0.2
    for seed in range(5):
        reports = _random_walk_filter(seed, 0.25)
        nis_only = ConsistencyMonitor(ConsistencySettings(), 50.0, 2)
        mon = ConsistencyMonitor(ConsistencySettings(), 50.0, 2)
        for r in reports:
            nis_only.add(replace(r, slow_states=None, slow_information=None))
            mon.add(r)
        assert not mon.consistent and mon.inconsistent_by == "drift", seed
        assert 20.0 < mon.inconsistent_since <= 36.0, seed  # measured 24.1–34.7 s (10 seeds)
        assert nis_only.consistent or nis_only.inconsistent_since > mon.inconsistent_since


def test_consistency_moments_match_the_clipped_chi_square():
    """The monitor's E[min(X, c)] against a Monte-Carlo mean (2e6 draws, 3 σ)."""
    mon = ConsistencyMonitor(ConsistencySettings(clip_quantile=0.99), 50.0, 6)
    x = np.minimum(np.random.default_rng(0).chisquare(6, 2_000_000), mon._clip)
    assert abs(x.mean() - mon._mean) < 3 * x.std() / math.sqrt(x.size)


def test_prior_modes_tell_the_estimators(transport_system):
    lattice = transport_system.lattice
    truth = TipLoss("Wing", "right", strips=3).resolve(lattice)
    rng = prior_rng(1, 0)
    assert told_damage(PriorSpec(), truth, lattice, rng) is truth
    assert told_damage(PriorSpec("none"), truth, lattice, rng) is None
    given = told_damage(PriorSpec("given", damage=TipLoss("Wing", "left", strips=3)), truth,
                        lattice, rng)  # fmt: skip
    assert given.size == 15 and set(given.removed) != set(truth.removed)
    # a perfect camera (no errors) reports the truth's panels, tip and hole alike
    exact_report = PriorSpec("approximate", station_sigma_m=0.0, chord_sigma_xc=0.0)
    assert set(told_damage(exact_report, truth, lattice, rng).removed) == set(truth.removed)
    hole = Hole("Wing", "right", 12.5, 3.0, 1.5).resolve(lattice)
    assert set(told_damage(exact_report, hole, lattice, rng).removed) >= set(hole.removed)
    # the wrong kind, always: the tip reported as a hole of its extent
    wrong = told_damage(PriorSpec("approximate", kind_error=1.0), truth, lattice, rng)
    assert wrong.kind == "hole"
    # one seed, one report
    a = told_damage(PriorSpec("approximate"), truth, lattice, prior_rng(7, 0))
    b = told_damage(PriorSpec("approximate"), truth, lattice, prior_rng(7, 0))
    assert np.array_equal(a.removed, b.removed)


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ('[prior]\nmode = "sometimes"\n', "mode = 'sometimes': expected one of"),
        ('[prior]\nmode = "given"\n', "needs the damage told"),
        ('[prior]\nmode = "exact"\nkind_error = 0.2\n', "only for mode = 'approximate'"),
        ('[prior]\nmode = "approximate"\nkind_error = 2\n', "kind_error = 2: expected 0..1"),
        ('[prior]\nmode = "none"\n', "needs a damage location"),
        ('[prior]\nmode = "given"\ndamage = { kind = "tip", surface = "Wing", side = "up", '
         "strips = 2 }\n", "side"),
    ],
)  # fmt: skip
def test_bad_priors_name_the_file_and_line(tmp_path, table, message):
    path = tmp_path / "p.toml"
    path.write_text(SIX_TIP + "\n" + table)
    with pytest.raises(InputError, match=message) as exc:
        scn = read_scenario(path)
        from testbed.experiment.simulate import simulate

        simulate(scn, duration=0.05)
    assert "p.toml" in str(exc.value)


def test_filter_prior_overrides_the_scenario(tmp_path):
    path = tmp_path / "p.toml"
    extra = ('\n[[filter]]\nformulation = "F4"\nlabel = "F4-blind"\nprior = { mode = "none" }\n'
             '\n[prior]\nmode = "approximate"\nstation_sigma_m = 2.0\n')  # fmt: skip
    scn = read_scenario(path if path.write_text(SIX_TIP + extra) else path)
    f4 = next(f for f in scn.filters if f.label == "F4-blind")
    assert f4.prior.mode == "none" and scn.prior.station_sigma_m == 2.0
    assert all(f.prior is None for f in scn.filters if f.label != "F4-blind")


def test_angle_corrections_from_the_scenario(tmp_path):
    """`angle_corrections` in an F3 [[filter]] sets F3's flow-angle corrections and in an F4
    one its reference filter's (the identification scenario has both); off otherwise; a
    non-boolean is refused naming the file, line and key."""
    from conftest import ROOT

    scn = read_scenario(ROOT / "scripts" / "campaigns" / "identify-base.toml")
    f3, f4 = (next(f for f in scn.filters if f.formulation == k) for k in ("F3", "F4"))
    assert f3.settings.angle_corrections and f4.settings.reference.angle_corrections
    assert not f3.settings.angle_in_turbulence  # held in turbulence by default
    path = tmp_path / "a.toml"
    base = SIX_TIP + '\n[[filter]]\nformulation = "F4"\nlabel = "F4-a"\nprior = { mode = "none" }\n'
    path.write_text(base)
    (spec,) = [f for f in read_scenario(path).filters if f.label == "F4-a"]
    assert not spec.settings.reference.angle_corrections
    path.write_text(base + "angle_corrections = 1\n")
    with pytest.raises(InputError, match="angle_corrections") as exc:
        read_scenario(path)
    assert re.search(r"a\.toml:\d+", str(exc.value)), str(exc.value)


def test_control_blends_from_the_scenario(tmp_path, transport_system):
    """`control_blends` in an F4 [[filter]] sets the lost controls' blended members (none
    with an empty list); a weight outside (0, 1) is refused naming the file, line and key."""
    path = tmp_path / "b.toml"
    base = SIX_TIP + '\n[[filter]]\nformulation = "F4"\nlabel = "F4-b"\nprior = { mode = "none" }\n'
    path.write_text(base + "control_blends = []\n")
    spec = next(f for f in read_scenario(path).filters if f.label == "F4-b")
    assert spec.settings.control_blends == ()
    assert not any(h.blend for h in hypotheses(transport_system.lattice, spec.settings))
    path.write_text(base + "control_blends = [0.5, 1.5]\n")
    with pytest.raises(InputError, match="control_blends") as exc:
        read_scenario(path)
    assert re.search(r"b\.toml:\d+", str(exc.value)), str(exc.value)


@pytest.mark.parametrize(
    ("line", "words"),
    [
        ("hole_sizes = [true]", "hole_sizes = [True]: expected a list of diamond sizes"),
        ("hole_sizes = [1.5, 1.5]", "a value is listed twice"),
        ("hole_chord_offsets = [0, 0]", "a value is listed twice"),
        ("refine_hole_chord_offsets = [0.5, 0.5]", "a value is listed twice"),
        ("control_blends = [0.5, 0.5]", "a value is listed twice"),
        ("control_blends = [false]", "control_blends = [False]: expected a list of weights"),
        # no samples to replay: the refinement and the rescoring would be off without a word
        ("refine_buffer_s = 0", "refine_buffer_s = 0 leaves the refinement and the rescoring"),
        ("refine_buffer_s = 0\nrefine_hole_chord_offsets = []", "no samples to replay"),
    ],
)
def test_f4_list_keys_refuse_booleans_and_repeats(tmp_path, line, words):
    """A boolean is not a number (true read as 1 panel before) and a repeated value is
    refused as campaigns refuse a repeated seed; a refinement with no buffer to replay too
    (refine_hole_chord_offsets = [] turns it off): an error at the key's line."""
    base = SIX_TIP + '\n[[filter]]\nformulation = "F4"\nprior = { mode = "none" }\n'
    path = tmp_path / "l.toml"
    path.write_text(base + line + "\n")
    with pytest.raises(InputError) as exc:
        read_scenario(path)
    assert f"l.toml:{base.count(chr(10)) + 1}: " in str(exc.value) and words in str(exc.value)
    if line.startswith("refine_buffer_s"):  # both replays off: nothing to replay for
        path.write_text(base + "refine_buffer_s = 0\nrefine_hole_chord_offsets = []\n"
                        "rescore_from_change = false\n")  # fmt: skip
        assert read_scenario(path).filters[-1].settings.refine_buffer_s == 0.0


def test_f4_chord_offsets_off_every_chord(tmp_path):
    """Offsets that put no hole centre on any surface's chord (the transport's have 5
    panels or fewer: mid chord ± 2) would leave F4 without holes, or its refinement without
    any: an error before the run naming the filter and the key."""
    from testbed.experiment.simulate import simulate

    base = SIX_TIP + '\n[[filter]]\nformulation = "F4"\nprior = { mode = "none" }\n'
    for line in ("hole_chord_offsets = [15]", "refine_hole_chord_offsets = [-9.5, 9.5]"):
        path = tmp_path / "c.toml"
        path.write_text(base + line + "\n")
        with pytest.raises(InputError) as exc:
            simulate(read_scenario(path), duration=0.05, plots=False)
        key = line.split(" =")[0]
        assert f"filter 'F4': {key} = " in str(exc.value), str(exc.value)
        assert "no hole centre on any surface's chord" in str(exc.value)
        assert exc.value.line == base[: base.rindex("[[filter]]")].count("\n") + 1


def test_f4_hole_sizes_that_fit_nowhere_warn_at_the_filter(tmp_path):
    """Diamonds of 5 panels cut a whole chord of every transport surface (5 chordwise
    panels at most): F4 flies without holes, as asked, but says so at its [[filter]] line
    (before: silently)."""
    from testbed.common.errors import InputWarning
    from testbed.experiment.simulate import simulate

    base = SIX_TIP + '\n[[filter]]\nformulation = "F4"\nprior = { mode = "none" }\n'
    path = tmp_path / "h.toml"
    path.write_text(base + "hole_sizes = [5]\n")
    line = base[: base.rindex("[[filter]]")].count("\n") + 1
    with pytest.warns(InputWarning, match=f"h.toml:{line}: filter 'F4': no hole of hole_sizes "
                      r"= \[5.0\] fits this lattice"):  # fmt: skip
        simulate(read_scenario(path), duration=0.05, plots=False)


def test_a_report_certainly_of_the_wrong_kind(transport_system):
    """kind_error = 1 (the approximate report's kind always wrong): F4's prior gives the
    reported kind's families probability 0 (log −∞, as a pruned member's) and shares the
    rest — not a math domain error at the filter's construction."""
    from testbed.estimation.identifier import log_prior

    lattice = transport_system.lattice
    settings = IdentifierSettings()
    hyps = hypotheses(lattice, settings)
    told = Hole("Wing", "right", 10.5, 3.0, 1.5).resolve(lattice)
    lp = log_prior(hyps, PriorSpec("approximate", kind_error=1.0), told, settings, lattice)
    holes = np.array([h.kind == "hole" for h in hyps])
    assert np.isneginf(lp[holes]).all() and np.isfinite(lp[~holes]).all()
    assert np.exp(lp).sum() == pytest.approx(1.0)
    # just below 1 nothing changes: every prior finite, as before
    near = log_prior(hyps, PriorSpec("approximate", kind_error=0.999), told, settings, lattice)
    assert np.isfinite(near).all() and np.exp(near).sum() == pytest.approx(1.0)


def test_hypotheses_cover_every_surface_and_side(transport_system):
    hyps = hypotheses(transport_system.lattice, IdentifierSettings())
    assert hyps[0].kind == "none" and hyps[0].size == 0
    fams = {(h.kind, h.surface, h.side) for h in hyps[1:]}
    for surface, sides in (("Wing", ("left", "right")), ("Htail", ("left", "right")),
                           ("Fin", (None,))):  # fmt: skip
        for side in sides:
            assert {("tip", surface, side), ("hole", surface, side)} <= fams
    assert ("control", "Wing", "right") in fams and ("control", "Fin", None) in fams
    tips = sorted(h.size for h in hyps if h.family == ("tip", "Wing", "right", None))
    assert tips == [5 * k for k in range(1, 11)]  # 1..10 of the 20 strips, 5 panels each

    # every configuration once: a lost control's inert and blended members share the
    # removed panels of another member, nothing else does
    def config(h):
        inert = None if h.inert is None else h.inert[1].tobytes()
        blend = None if h.blend is None else (config(h.blend[0]), config(h.blend[1]), h.blend[2])
        return h.removed.tobytes(), inert, blend

    assert len({config(h) for h in hyps}) == len(hyps)
    plain = [h.removed.tobytes() for h in hyps if h.blend is None]
    assert len(set(plain)) == len(plain)


def _kernel_loads(aero: AirframeAero, removed: np.ndarray, cond: AirState) -> np.ndarray:
    """[F; M] of a configuration by AirframeAero's compiled kernel (the bank's reference)."""
    keep = np.ones(aero.system.n, dtype=bool)
    keep[removed] = False
    basis, cd_area, cd_moment = aero.configuration(keep)
    e = aero.control_vector(cond.deflections)
    return aero.kernel((basis.Q, cd_area, cd_moment), e, cond, False)[0]


def _reference_loads(aero: AirframeAero, h, cond: AirState) -> np.ndarray:
    """A hypothesis's loads computed independently of the bank: a blend as the blend of its
    members' loads; a control that no longer deflects on some panels as a lattice whose
    control normals' rates are zero there, solved afresh."""
    if h.blend is not None:
        a, b, w = h.blend
        return (1.0 - w) * _reference_loads(aero, a, cond) + w * _reference_loads(aero, b, cond)
    if h.inert is None:
        return _kernel_loads(aero, h.removed, cond)
    j, panels = h.inert
    la = aero.system.lattice
    dn = la.controls[j].dnormal.copy()
    dn[panels] = 0.0
    controls = list(la.controls)
    controls[j] = replace(controls[j], dnormal=dn)
    dead = AirframeAero(VLMSystem(replace(la, controls=tuple(controls))))
    return _kernel_loads(dead, h.removed, cond)


def test_load_bank_matches_the_airframe_kernel(transport_system):
    """Every hypothesis's bank loads equal AirframeAero's compiled kernel on its
    configuration (relative 1e-12), at a condition with rates and deflections; a lost
    control's members — the remaining panels inert, the blends between depths — equal a
    lattice without the control's effect there, solved afresh, and the blend of the
    members' loads (relative 1e-10)."""
    aero = AirframeAero(transport_system)
    hyps = hypotheses(transport_system.lattice, IdentifierSettings(hole_sizes=(1.5,)))
    controls = [h for h in hyps if h.kind == "control" and h.surface == "Wing"]
    assert any(h.inert is not None for h in controls) and any(h.blend for h in controls)
    hyps = hyps[::9] + controls
    bank = LoadBank(aero, hyps)
    cond = AirState(131.0, 0.91, 0.07, -0.02, (0.03, -0.01, 0.02),
                    {"elevator": -0.02, "aileron": 0.03, "rudder": 0.01})  # fmt: skip
    loads = bank.loads(cond)
    for h, got in zip(hyps, loads, strict=True):
        ref = _reference_loads(aero, h, cond)
        rtol = 1e-12 if h.inert is None and h.blend is None else 1e-10
        np.testing.assert_allclose(got, ref, rtol=rtol, atol=rtol * 1e3 * np.abs(ref).max())
    # the inert panels matter: a control that still deflects there gives other loads
    h = next(h for h in controls if h.inert is not None)
    assert np.abs(_kernel_loads(aero, h.removed, cond) - bank.one(hyps.index(h), cond)).max() > 1.0


def test_a_pruned_load_bank_is_the_bank_of_its_members(transport_system):
    """F4's pruning slices its bank (LoadBank.subset): the same loads, bit for bit, as a
    bank built afresh over the kept hypotheses, and each member's alone."""
    aero = AirframeAero(transport_system)
    hyps = hypotheses(transport_system.lattice, IdentifierSettings())
    rows = np.array([0, 3, 17, 40, 41, 120, len(hyps) - 1])
    cond = AirState(131.0, 0.91, 0.07, -0.02, (0.03, -0.01, 0.02),
                    {"elevator": -0.02, "aileron": 0.03, "rudder": 0.01})  # fmt: skip
    sliced = LoadBank(aero, hyps).subset(rows)
    fresh = LoadBank(aero, [hyps[k] for k in rows])
    np.testing.assert_array_equal(sliced.loads(cond), fresh.loads(cond))
    for j in range(rows.size):
        np.testing.assert_array_equal(sliced.one(j, cond), fresh.one(j, cond))


def test_holes_that_cut_a_whole_chord_are_left_to_the_tip_families(transport_system):
    """No hole hypothesis takes every chordwise panel of a strip (docs/identification.md):
    on the 4-panel tail and fin chords the 1.5-unit diamonds are left out, the 1-unit kept."""
    from testbed.damage.descriptions import side_cells

    la = transport_system.lattice
    hyps = hypotheses(la, IdentifierSettings())
    for h in hyps:
        if h.kind == "hole":
            grid, _ = side_cells(la, h.surface, h.side or "right")
            assert not any(np.isin(row, h.removed).all() for row in grid), h
    for surface in ("Htail", "Fin"):
        assert {h.size for h in hyps if h.kind == "hole" and h.surface == surface} == {2, 4}


def test_hole_chord_offsets_lay_a_station_by_chord_grid(tmp_path, transport_system):
    """`hole_chord_offsets` moves the holes' centres from mid chord: with −0.5 and 0.5 on
    the wing's 5-panel chord a hole centred at (12.5, 3.5) is a member (4 panels, two
    chordwise in each of two strips) of the same family as the mid-chord holes there (2
    and 8 panels: on a strip edge the unit diamond takes one chordwise panel a strip); centres
    off the chord are left out; a bad list is refused naming the file, line and key."""
    la = transport_system.lattice
    mid = hypotheses(la, IdentifierSettings())
    grid = hypotheses(la, IdentifierSettings(hole_chord_offsets=(-0.5, 0.0, 0.5, 9.0)))
    want = np.sort(Hole("Wing", "right", 12.5, 3.5, 1.5).resolve(la).removed)
    assert want.size == 4
    found = [h for h in grid if h.kind == "hole" and np.array_equal(h.removed, want)]
    assert len(found) == 1 and not any(np.array_equal(h.removed, want) for h in mid)
    same = [h for h in mid if h.kind == "hole" and h.family == found[0].family]
    assert same and {h.size for h in same} == {2, 8}
    assert len({h.family for h in grid}) >= len({h.family for h in mid})
    assert len(grid) == 525  # measured; mid chord alone 203
    path = tmp_path / "o.toml"
    base = SIX_TIP + '\n[[filter]]\nformulation = "F4"\nprior = { mode = "none" }\n'
    path.write_text(base + "refine_hole_chord_offsets = [0.5, 25]\n")
    with pytest.raises(InputError, match="refine_hole_chord_offsets") as exc:
        read_scenario(path)
    assert re.search(r"o\.toml:\d+", str(exc.value)), str(exc.value)
    path.write_text(base + "hole_chord_offsets = []\n")
    with pytest.raises(InputError, match="hole_chord_offsets = \\[\\]"):
        read_scenario(path)


@pytest.mark.slow
def test_f4_refines_a_hole_off_mid_chord(tmp_path):
    """A 4-panel hole behind mid chord (centre strip 12.5, chord 3.5, calm air, seed 5):
    the bank's mid-chord holes alone place it 3.2 m outboard as 5 panels; with the
    refinement at the detection (default) its chordwise neighbours join the bank, replayed,
    and F4 places it within 0.75 m with the right size (measured 0.72 m, 4 panels)."""
    from testbed.experiment.simulate import simulate

    text = _six_dof_case(
        'kind = "hole"\nsurface = "Wing"\nside = "right"\ncentre_strip = 12.5\n'
        "centre_chord = 3.5\nsize = 1.5\nonset_s = 9.0\n", 13.0,
        '[[filter]]\nformulation = "F4"\nprior = { mode = "none" }\n\n[[filter]]\n'
        'formulation = "F4"\nlabel = "F4-mid"\nprior = { mode = "none" }\n'
        "refine_hole_chord_offsets = []\n",
    )  # fmt: skip
    path = tmp_path / "hole.toml"
    path.write_text(text)
    out = simulate(read_scenario(path), seed=5).summary
    true = out["damage"]["family"]
    refined, mid = out["filters"]["F4"], out["filters"]["F4-mid"]
    assert (true["station_m"], true["size_panels"]) == (pytest.approx(8.664), 4)
    for f in (refined, mid):
        assert (f["identified"]["kind"], f["identified"]["side"]) == ("hole", "right")
    assert abs(mid["identified"]["station_m"] - true["station_m"]) > 2.0
    assert abs(refined["identified"]["station_m"] - true["station_m"]) <= 0.75
    assert refined["identified"]["size_panels"] == 4
    (r,) = refined["refined"]
    assert (r["surface"], r["side"]) == ("Wing", "right") and r["hypotheses"] > 50
    assert mid["refined"] == []


@pytest.mark.slow
def test_f4_identifies_a_tip_and_f3_flags_the_wrong_side(tmp_path):
    """Six-DOF truth, the right wing's 3 outer strips lost at 10 s: F4 told nothing
    identifies a right-wing tip loss of 15 ± 1.5 panels within 1 s (measured 0.2 s; 4.4 s
    before the bank's rate predictors restarted with their CUSUMs, docs/identification.md);
    F3 told the left tip is flagged inconsistent within 5 s of the onset; F3 told the truth
    stays consistent."""
    from testbed.experiment.simulate import simulate

    text = SIX_TIP[: SIX_TIP.index("[[filter]]")].replace("duration_s = 60.0", "duration_s = 16.0")
    text += ('[[filter]]\nformulation = "F3"\n\n[[filter]]\nformulation = "F3"\n'
             'label = "F3-left"\nprior = { mode = "given", damage = { kind = "tip", '
             'surface = "Wing", side = "left", strips = 3 } }\n\n'
             '[[filter]]\nformulation = "F4"\nprior = { mode = "none" }\n')  # fmt: skip
    path = tmp_path / "f4.toml"
    path.write_text(text)
    out = simulate(read_scenario(path)).summary["filters"]
    f4 = out["F4"]
    assert f4["identified"]["kind"] == "tip"
    assert (f4["identified"]["surface"], f4["identified"]["side"]) == ("Wing", "right")
    assert abs(f4["identified"]["size_panels"] - 15) <= 1.5
    assert f4["identified_since_s"] - 10.0 <= 1.0
    assert out["F3"]["consistent"] and out["F3"]["inconsistent_since_s"] is None
    assert not out["F3-left"]["consistent"]
    assert 10.0 <= out["F3-left"]["inconsistent_since_s"] <= 15.0


@pytest.mark.slow
def test_f3_detects_a_tail_tip_loss_with_its_bank(tmp_path):
    """A 3-strip horizontal-tail tip loss, which F3's NIS ratio test never detected: the
    bank detector (bank_detect) resets F3's size within 1 s of the onset and F3 ends
    within 1 panel of the 12 lost; without it, F3 stays near 0."""
    from testbed.experiment.simulate import simulate

    text = SIX_TIP[: SIX_TIP.index("[[filter]]")].replace("duration_s = 60.0", "duration_s = 20.0")
    text = text.replace('surface = "Wing"', 'surface = "Htail"')
    text += ('[[filter]]\nformulation = "F3"\nbank_detect = true\n\n[[filter]]\n'
             'formulation = "F3"\nlabel = "F3-nis-only"\n')  # fmt: skip
    path = tmp_path / "htail.toml"
    path.write_text(text)
    out = simulate(read_scenario(path)).summary["filters"]
    assert out["F3"]["theta_true"] == 12
    assert 10.0 <= out["F3"]["change_detected_at_s"][0] <= 11.0
    assert abs(out["F3"]["theta_final"] - 12) <= 1.0
    assert out["F3-nis-only"]["change_detected_at_s"] == []
    assert out["F3-nis-only"]["theta_final"] < 2.0


def test_run_prints_what_f4_identified(capsys, tmp_path):
    """`testbed run sixdof-identify` (shortened): every filter's consistency in the table and
    F4's answer in a line of its own, no traceback."""
    from testbed.cli import main

    code = main(["run", "sixdof-identify", "--duration", "16", "--out", str(tmp_path / "o")])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "consistent" in out and "F3-told-left" in out
    assert "F4 identified: tip Wing right" in out, out


@pytest.mark.slow
def test_f4_rescores_a_late_detection_from_its_change_point(tmp_path):
    """A 2-strip horizontal-tail tip loss in calm air (left, onset 9.3 s, seed 2), detected
    only 3.9 s after the onset: the reference's biases have by then taken part of the
    damage, and with its corrections from just before the detection F4 sizes the loss 4
    panels for 8; rescored from the change point its leading CUSUM estimates (0.44 s
    after the onset), with the corrections from before it, F4 answers 8 panels
    (docs/identification.md, "At the detection")."""
    from testbed.experiment.simulate import simulate

    text = _six_dof_case(
        'kind = "tip"\nsurface = "Htail"\nside = "left"\nstrips = 2\nonset_s = 9.3\n', 18.0,
        '[[filter]]\nformulation = "F4"\nprior = { mode = "none" }\n\n[[filter]]\n'
        'formulation = "F4"\nlabel = "F4-at-detection"\nprior = { mode = "none" }\n'
        "rescore_from_change = false\n",
    )  # fmt: skip
    path = tmp_path / "htail2.toml"
    path.write_text(text)
    out = simulate(read_scenario(path), seed=2).summary["filters"]
    new, old = out["F4"], out["F4-at-detection"]
    for f in (new, old):
        assert (f["identified"]["kind"], f["identified"]["surface"]) == ("tip", "Htail")
        assert f["identified"]["side"] == "left" and f["t_detect_s"] > 2.0
    assert 9.3 <= new["change_at_s"] <= 10.3  # measured 9.74
    assert new["identified"]["size_panels"] == 8
    assert old["identified"]["size_panels"] == 4


def test_rescore_from_change_is_read_from_the_filter(tmp_path):
    """`rescore_from_change` in an F4 [[filter]] is a switch (default on); anything but a
    boolean is refused naming the file, line and key."""
    path = tmp_path / "r.toml"
    base = SIX_TIP + '\n[[filter]]\nformulation = "F4"\nlabel = "F4-r"\nprior = { mode = "none" }\n'
    path.write_text(base)
    assert next(
        f for f in read_scenario(path).filters if f.label == "F4-r"
    ).settings.rescore_from_change
    path.write_text(base + "rescore_from_change = false\n")
    spec = next(f for f in read_scenario(path).filters if f.label == "F4-r")
    assert spec.settings.rescore_from_change is False
    path.write_text(base + 'rescore_from_change = "yes"\n')
    with pytest.raises(InputError, match="rescore_from_change") as exc:
        read_scenario(path)
    assert re.search(r"r\.toml:\d+", str(exc.value)), str(exc.value)


def test_prior_shared_by_kind_or_by_family(transport_system, tmp_path):
    """Told nothing, F4's prior gives "no damage" p_none and shares the rest equally among
    the kinds of damage on each surface and side (``prior_share`` "kind", the default), then
    among a kind's stations and sizes; "family" shares it among the families, so that the
    wing's many hole stations hold most of it (docs/identification.md, "Prior")."""
    lattice = transport_system.lattice
    mass = {}
    for share in ("kind", "family"):
        s = IdentifierSettings(prior_share=share)
        hyps = hypotheses(lattice, s)
        p = np.exp(log_prior(hyps, PriorSpec("none"), None, s, lattice))
        assert p.sum() == pytest.approx(1.0) and p[0] == pytest.approx(s.p_none)
        groups: dict = {}
        families: dict = {}
        for h, q in zip(hyps[1:], p[1:], strict=True):
            groups[h.family[:3]] = groups.get(h.family[:3], 0.0) + q
            families[h.family] = families.get(h.family, 0.0) + q
        mass[share] = (groups, families)
    groups, _ = mass["kind"]
    # tip, hole and lost control on the wing, tail and fin, each side
    assert len(groups) == 15
    assert np.allclose(list(groups.values()), 0.5 / 15)
    _, families = mass["family"]
    assert np.allclose(list(families.values()), 0.5 / len(families))
    holes = sum(q for f, q in families.items() if f[0] == "hole")
    assert holes > 0.4  # of 0.5: the hole stations are most of the families
    path = tmp_path / "s.toml"
    base = SIX_TIP + '\n[[filter]]\nformulation = "F4"\nlabel = "F4-s"\nprior = { mode = "none" }\n'
    path.write_text(base + 'prior_share = "family"\n')
    spec = next(f for f in read_scenario(path).filters if f.label == "F4-s")
    assert spec.settings.prior_share == "family"
    path.write_text(base + 'prior_share = "station"\n')
    with pytest.raises(InputError, match="prior_share") as exc:
        read_scenario(path)
    assert re.search(r"s\.toml:\d+", str(exc.value)), str(exc.value)


@pytest.mark.slow
def test_f4_refines_when_holes_come_to_lead_after_the_detection(tmp_path):
    """The benchmark's middle wing hole (suite v1, calm air, onset 7.7 s): at the detection
    another kind leads, and the holes lead a few samples later, within refine_window_s;
    the refined members then join a bank already scoring (its rows grow mid-run; this
    failed with an IndexError once) and F4 places the hole within 0.75 m."""
    from testbed.experiment.simulate import simulate

    text = _six_dof_case(
        'kind = "hole"\nsurface = "Wing"\nside = "right"\ncentre_strip = 10.5\n'
        "centre_chord = 3.0\nsize = 1.5\nonset_s = 7.7\n", 12.0,
        '[[filter]]\nformulation = "F4"\nprior = { mode = "none" }\n',
    )  # fmt: skip
    path = tmp_path / "hole-middle.toml"
    path.write_text(text)
    out = simulate(read_scenario(path)).summary
    f4, true = out["filters"]["F4"], out["damage"]["family"]
    assert f4["status"] == "ok"
    (r,) = f4["refined"]
    assert f4["detected_at_s"] < r["t_s"] <= f4["detected_at_s"] + 1.0
    assert (f4["identified"]["kind"], f4["identified"]["side"]) == ("hole", "right")
    assert abs(f4["identified"]["station_m"] - true["station_m"]) <= 0.75


@pytest.mark.slow
def test_f3s_bank_detector_stays_armed_after_a_false_detection(tmp_path):
    """A 2-strip fin tip loss at 10.5 s, calm air, seed 9, under the identification
    scenario's inputs (scripts/campaigns/identify-base.toml): the bank detector fires 3.6 s
    before the onset on the undamaged model's own yaw error and F3's size settles near 1
    panel. Armed only below half a panel (``bank_armed_fraction = 0``), it then misses the
    onset and F3, its size lagging, is flagged inconsistent; armed below half the family's
    smallest size (the default, 2 of 4 panels), it detects the onset within 1 s and F3
    stays consistent and ends within the bound (8 panels, the bound 1)."""
    from conftest import ROOT

    from testbed.experiment.simulate import simulate

    base = ROOT / "scripts" / "campaigns" / "identify-base.toml"
    text = base.read_text().replace("seed = 1", "seed = 9")
    text = re.sub(r"\[damage\][^\[]*", '[damage]\nkind = "tip"\nsurface = "Fin"\nside = "right"\n'
                  "strips = 2\nonset_s = 10.5\n\n", text, count=1)  # fmt: skip
    text = text[: text.index('[[filter]]\nformulation = "F4"')]
    # the setting under test alone, in the run as it was measured (before the scenario's
    # flow-angle corrections)
    text = text.replace("\nangle_corrections = true", "")
    text += ('\n[[filter]]\nformulation = "F3"\nlabel = "F3-armed-below-half-a-panel"\n'
             "bank_detect = true\nbank_armed_fraction = 0.0\n")  # fmt: skip
    path = tmp_path / "fin.toml"
    path.write_text(text)
    out = simulate(read_scenario(path), out_dir=tmp_path / "o", plots=False).summary["filters"]
    f3, old = out["F3"], out["F3-armed-below-half-a-panel"]
    assert f3["theta_true"] == 8 and set(out) == {"F3", "F3-armed-below-half-a-panel"}
    assert old["change_detected_at_s"][0] < 8.0 and f3["change_detected_at_s"][0] < 8.0
    assert len(old["change_detected_at_s"]) == 1 and not old["consistent"]
    assert any(10.5 <= t <= 11.5 for t in f3["change_detected_at_s"])
    assert f3["consistent"] and abs(f3["theta_final"] - 8) <= 1.0
