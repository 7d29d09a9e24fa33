"""Run metrics (docs/simulation.md, "Outputs"): each filter's estimate-log row against the
truth — state, loads, the true parameter values — and the summary's per-filter figures
(RMS state and force errors, NIS and NEES means, divergence, θ convergence).

NEES is computed for the 6 motion states and the parameter block separately
(:func:`testbed.estimation.filters.nees`); steps where a covariance block is not positive
definite leave NEES undefined and out of the means (counted in ``nees_undefined_steps``).
"""

from __future__ import annotations

import math

import numpy as np

from testbed.estimation.filters import DamageEKF, DamageSizeParameters, nees
from testbed.estimation.identifier import describe
from testbed.estimation.identifier import family_label as _family_label
from testbed.estimation.interface import EstimateReport, Estimator, InputFrame
from testbed.estimation.sixdof_filter import N_STATE as F3_N_STATE
from testbed.estimation.sixdof_filter import SixDofDamageEKF
from testbed.experiment.identification_report import size_bound
from testbed.experiment.scenario import Scenario
from testbed.experiment.truth import Sample, SixDofSample, Truth
from testbed.flight.airframe import wind_components
from testbed.flight.pointmass import N_STATE, STATE_NAMES, STATE_UNITS

F4_COLUMNS = [
    "t", "detected", "family", "size_panels", "station_m", "probability", "p_none",
    "L_N", "D_N", "S_N", "L_err_N", "D_err_N", "S_err_N",
    "l_Nm", "m_Nm", "n_Nm", "l_err_Nm", "m_err_Nm", "n_err_Nm", "nis",
]  # fmt: skip
F3_COLUMNS = [
    "t", "p_radps", "q_radps", "r_radps", "sigma_p_radps", "sigma_q_radps", "sigma_r_radps",
    "theta_panels", "sigma_theta_panels", "bias_X_N", "bias_Y_N", "bias_Z_N", "bias_l_Nm",
    "bias_m_Nm", "bias_n_Nm", "k_elevator", "k_aileron", "k_rudder", "L_N", "D_N", "S_N",
    "L_err_N", "D_err_N", "S_err_N",
    "l_Nm", "m_Nm", "n_Nm", "l_err_Nm", "m_err_Nm", "n_err_Nm", "nis", "nees_state",
    "diverged",
]  # fmt: skip
# F3's flow-angle corrections (SixDofFilterSettings.angle_corrections), after its columns
F3_ANGLE_COLUMNS = ["dCZ_alpha_prad", "dCm_alpha_prad", "dCY_beta_prad", "dCl_beta_prad",
                    "dCn_beta_prad"]  # fmt: skip

# a plugin's estimate log (docs/estimator-interface.md, "Your own estimator"): what its
# reports say, its loads against the truth's (L, D, S from its body-axis force at the true
# α, β)
REPORT_COLUMNS = [
    "t", "theta_panels", "theta_true_panels", "nis", "n_innovation", "diverged", "changed",
    "detected", "size_panels", "station_m", "probability",
    "X_N", "Y_N", "Z_N", "l_Nm", "m_Nm", "n_Nm", "L_N", "D_N", "S_N",
    "L_err_N", "D_err_N", "S_err_N", "l_err_Nm", "m_err_Nm", "n_err_Nm",
]  # fmt: skip
_NAN6 = [math.nan] * 6


class Record:
    """Per-filter rows for the estimate logs and the running metrics for summary.json."""

    def __init__(self, scenario: Scenario, truth: Truth):
        self.scenario = scenario
        self.truth = truth
        self.aero = truth.aero
        self.acc: dict[str, dict[str, list]] = {}
        self._rows: dict[str, tuple[np.ndarray, ...]] = {}

    def _acc(self, name: str, keys: tuple[str, ...]) -> dict[str, list]:
        """The running metrics' lists of an estimator (made at its first row)."""
        a = self.acc.get(name)
        if a is None:
            a = self.acc[name] = {k: [] for k in keys}
        return a

    def theta_true(self, t: float) -> float:
        """The true damage size on the filters' lattice at time t (panels)."""
        ta = self.aero
        return float(ta.damage.size) if ta.damage is not None and ta.at(t) is ta.damaged else 0.0

    def columns(self, est: Estimator) -> list[str]:
        """The estimate log's columns of an estimator."""
        if _log_kind(est) == "identifier":
            return list(F4_COLUMNS)
        if _log_kind(est) == "report":
            return list(REPORT_COLUMNS)
        if est.stream == "sixdof":
            angles = F3_ANGLE_COLUMNS if est.filter.x.size > F3_N_STATE else []
            return list(F3_COLUMNS) + angles
        return self._columns_pm(est.filter)

    def innovation_size(self, est: Estimator) -> int:
        """The dimension of the estimator's innovation (its consistency test's χ² degrees
        of freedom)."""
        kind = _log_kind(est)
        if kind == "report":  # a plugin's reports give it (0: at its first report)
            return 0
        return 6 if kind == "identifier" else int(est.filter.R.shape[0])

    def row_identifier(self, est, t: float, six: SixDofSample) -> list[float]:
        """F4's estimate row: its answer (the family's index in the summary's
        ``families``), the no-damage probability and its model's loads against the truth's."""
        fm = est.model_loads(six.air)
        lds = wind_components(*fm[0:3].tolist(), six.air.alpha, six.air.beta)
        f_err = [a - b for a, b in zip(lds, six.lds, strict=True)]
        m_err = (fm[3:6] - six.loads[3:6]).tolist()
        a = self._acc(est.label, ("t", "f", "m", "nis"))
        a["t"].append(t)
        a["f"].append(f_err)
        a["m"].append(m_err)
        a["nis"].append(est.nis)
        ans = est.answer
        fam = est.families.index(ans["key"]) if ans["kind"] != "none" else -1
        post = est.posterior()
        station = ans["station_m"] if ans["station_m"] is not None else math.nan
        return [t, float(est.detected_at is not None), fam, ans["size_panels"], station,
                ans["probability"], float(post[0]), *lds, *f_err, *fm[3:6].tolist(), *m_err,
                est.nis]  # fmt: skip

    def row_report(self, est: Estimator, t: float, frame: InputFrame, sample: Sample,
                   report: EstimateReport | None) -> list[float]:  # fmt: skip
        """A plugin's estimate row (:data:`REPORT_COLUMNS`) from its report (None at its
        first sample: NaN but the time), its loads against the truth's."""
        a = self._acc(est.label, ("t", "f", "m", "nis", "th", "th_true", "detected", "damage"))
        th_true = self.theta_true(t)
        a["t"].append(t)
        a["th_true"].append(th_true)
        if report is None:
            a["f"].append([math.nan] * 3)
            a["m"].append([math.nan] * 3)
            a["nis"].append(math.nan)
            a["th"].append(math.nan)
            a["detected"].append(False)
            a["damage"].append(None)
            return [t, math.nan, th_true, *[math.nan] * 8, *_NAN6, *[math.nan] * 9]
        six = sample.sixdof
        loads = _NAN6 if report.loads is None else [float(v) for v in report.loads]
        lds, f_err, m_err = [math.nan] * 3, [math.nan] * 3, [math.nan] * 3
        if report.loads is not None:
            alpha, beta = (six.air.alpha, six.air.beta) if six is not None else frame.measured[0:2]
            lds = list(wind_components(*loads[0:3], float(alpha), float(beta)))
            true_lds = six.lds if six is not None else sample.forces
            f_err = [x - y for x, y in zip(lds, true_lds, strict=True)]
            if six is not None:
                m_err = [x - float(y) for x, y in zip(loads[3:6], six.loads[3:6], strict=True)]
        d = report.damage
        th = math.nan if report.theta is None else float(report.theta)
        a["f"].append(f_err)
        a["m"].append(m_err)
        a["nis"].append(float(report.nis))
        a["th"].append(th)
        a["detected"].append(bool(report.detected))
        a["damage"].append(d)
        if report.diverged and "diverged_at" not in a:
            a["diverged_at"] = t
        return [t, th, th_true, float(report.nis), float(report.n_innovation),
                float(report.diverged), float(report.changed), float(report.detected),
                math.nan if d is None else float(d.size_panels),
                math.nan if d is None or d.station_m is None else float(d.station_m),
                math.nan if d is None else float(d.probability),
                *loads, *lds, *f_err, *m_err]  # fmt: skip

    def row(self, est: Estimator, t: float, frame: InputFrame, sample: Sample,
            report: EstimateReport | None = None) -> list:  # fmt: skip
        """The estimate log's row of an estimator at a sample of its stream (``report``:
        what it returned at this sample; None at its first)."""
        if _log_kind(est) == "report":
            return self.row_report(est, t, frame, sample, report)
        if _log_kind(est) == "identifier":
            return self.row_identifier(est, t, sample.sixdof)
        if est.stream == "sixdof":
            return self.row6(est.filter, t, sample.sixdof)
        return self.row_pm(est.filter, t, frame.measured, (sample.x, sample.forces))

    def row6(self, ekf: SixDofDamageEKF, t: float, six: SixDofSample) -> list[float]:
        """F3's estimate row: its state, and its model's loads at the true condition (the
        estimate of what the airframe makes) against the true loads."""
        fm = ekf.model_loads(six.air)
        lds = wind_components(*fm[0:3].tolist(), six.air.alpha, six.air.beta)
        f_err = [a - b for a, b in zip(lds, six.lds, strict=True)]
        m_err = (fm[3:6] - six.loads[3:6]).tolist()
        th_true = self.theta_true(t)
        nees_s, nees_p = ekf.nees(np.asarray(six.rates), th_true)
        a = self._acc(ekf.name, ("t", "f", "m", "nis", "nees", "th", "th_true", "nees_p"))
        a["t"].append(t)
        a["f"].append(f_err)
        a["m"].append(m_err)
        a["nis"].append(ekf.nis)
        a["nees"].append(nees_s)
        a["th"].append(ekf.theta)
        a["th_true"].append(th_true)
        a["nees_p"].append(nees_p)
        x, sig = ekf.x.tolist(), ekf.sigma.tolist()
        return [t, *x[0:3], *sig[0:3], x[3], sig[3], *x[4:13], *lds, *f_err,
                *fm[3:6].tolist(), *m_err, ekf.nis, nees_s, ekf.diverged,
                *x[F3_N_STATE:]]  # fmt: skip

    def _columns_pm(self, ekf: DamageEKF) -> list[str]:
        names = [f"{n}_{u}" for n, u in zip(STATE_NAMES, STATE_UNITS, strict=True)]
        cols = ["t", *names, *[f"sigma_{n}" for n in names], "L_N", "D_N", "S_N",
                "L_err_N", "D_err_N", "S_err_N", "nis", "nees_state"]  # fmt: skip
        if ekf.params.n_params == 1:
            cols += ["theta_panels", "sigma_theta_panels"]
        else:
            cols += ["dGamma_rms_m2ps", "dGamma_err_rms_m2ps"]
        return cols + ["diverged"]

    def _true_param(
        self, ekf: DamageEKF, x_true: np.ndarray, u: np.ndarray, t: float
    ) -> np.ndarray:
        params = ekf.params
        ta = self.aero
        truth_aero = ta.at(t)
        if isinstance(params, DamageSizeParameters):
            return np.array([float(ta.damage.size) if truth_aero is ta.damaged else 0.0])
        # δΓ_true = Γ_truth − Γ_ref on the filter's panels (rows of G cached per filter)
        aero = params.aero
        rows = self._rows.get(ekf.name)
        if rows is None:  # (clean, damaged, reference)
            rows = self._rows[ekf.name] = tuple(
                b.G[aero.panels] for b in (ta.clean.basis, ta.damaged.basis, aero.reference)
            )
        s = ta.system
        speed, alpha, beta = float(x_true[0]), float(u[0]), float(u[1])
        z_truth = s.steady_unknowns(alpha, beta, truth_aero.controls)
        z_ref = (z_truth if aero.controls == truth_aero.controls
                 else s.steady_unknowns(alpha, beta, aero.controls))  # fmt: skip
        g_truth = rows[1] if truth_aero is ta.damaged else rows[0]
        return speed * (g_truth @ z_truth - rows[2] @ z_ref)

    def row_pm(self, ekf: DamageEKF, t: float, u: np.ndarray, truth) -> list[float]:
        x_true, f_true = truth
        xe = ekf.x
        sig = ekf.sigma.tolist()
        forces = ekf.forces(u)
        err = [float(a - b) for a, b in zip(forces, f_true, strict=True)]
        e = xe[:N_STATE] - x_true
        e[2] = math.remainder(e[2], 2 * math.pi)
        th_true = self._true_param(ekf, x_true, u, t)
        th = xe[N_STATE:]
        nees_s, nees_p = nees(ekf.P, e, th - th_true)
        a = self._acc(ekf.name, ("t", "e", "f", "nis", "nees", "th", "th_true", "nees_p"))
        a["t"].append(t)
        a["e"].append(e)
        a["f"].append(err)
        a["nis"].append(ekf.nis)
        a["nees"].append(nees_s)
        a["th"].append(th.copy())
        a["th_true"].append(th_true)
        a["nees_p"].append(nees_p)
        row = [t, *xe[:N_STATE].tolist(), *sig[:N_STATE], *map(float, forces), *err, ekf.nis,
               nees_s]  # fmt: skip
        if th.size == 1:
            row += [float(th[0]), sig[N_STATE]]
        else:
            d = th - th_true
            row += [math.sqrt(float(th @ th) / th.size), math.sqrt(float(d @ d) / th.size)]
        return row + [ekf.diverged]

    def summary(self, runs: list, status: str, t_end: float) -> dict:
        """The run's summary: its common items and each estimator's entry (its set-up
        ``info``, the figures of its log, its consistency). ``runs``: the estimators that
        ran, each with ``estimator``, ``info``, ``wall`` (s) and ``monitor``."""
        scn, truth = self.scenario, self.truth
        damage = truth.aero.damage
        out: dict = {
            "scenario": scn.name,
            "description": scn.description,
            "source": scn.source,
            "seed": scn.seed,
            "truth": truth.kind,
            "status": status,
            "interrupted": status == "interrupted",
            "duration_s": truth.duration,
            "t_end_s": t_end,
            "initial_speed_mps": truth.speed0,
            "initial_throttle": truth.throttle0,
            "damage": None if damage is None else {
                "kind": damage.kind, "n_panels": damage.size,
                "panels": [int(i) + 1 for i in np.sort(damage.removed)],
                "onset_s": scn.damage_onset if math.isfinite(scn.damage_onset) else None,
                "injected": math.isfinite(scn.damage_onset),
                "family": describe(damage, truth.aero.system.lattice),
            },
            "filters": {},
        }  # fmt: skip
        for run in runs:
            est = run.estimator
            a = self.acc.get(est.label)
            if run.failure is not None and (not a or _log_kind(est) != "report"):
                # failed before its first row, or a built-in whose figures need its filter
                out["filters"][est.label] = {**run.info, "formulation": est.formulation,
                                             **run.failure}  # fmt: skip
                continue
            if not a:
                continue
            if _log_kind(est) == "report":
                m = self._summary_report(est, a, run.info, run.wall, status, t_end)
                if run.failure is not None:
                    m.update(run.failure)
            elif _log_kind(est) == "identifier":
                m = self._summary_identifier(est, a, run.info, run.wall)
            else:
                summarise = self._summary6 if est.stream == "sixdof" else self._summary_pm
                m = summarise(est.filter, a, run.info, run.wall, status, t_end)
            if run.monitor is not None:
                m.update(run.monitor.summary())
            out["filters"][est.label] = m
        return out

    def _summary_pm(self, ekf: DamageEKF, a: dict, info: dict, wall: float, status: str,
                    t_end: float) -> dict:  # fmt: skip
        """A point-mass filter's summary figures (docs/simulation.md, "Outputs")."""
        onset = self.scenario.damage_onset
        e = np.array(a["e"])
        f = np.array(a["f"])
        t = np.array(a["t"])
        m: dict = dict(info)
        m["rms_state_error"] = {
            f"{n}_{u}": float(np.sqrt(np.mean(e[:, k] ** 2)))
            for k, (n, u) in enumerate(zip(STATE_NAMES, STATE_UNITS, strict=True))
        }
        m["rms_force_error_N"] = _rms_after(t, f, onset, "LDS")
        m["rms_force_error_whole_run_N"] = _rms_after(t, f, -math.inf, "LDS")
        m["nis_mean"] = _finite_mean(a["nis"][1:])
        m["nees_state_mean"] = _finite_mean(a["nees"])
        m["nees_param_mean"] = _finite_mean(a["nees_p"])
        # steps where a covariance block was not positive definite (NEES undefined,
        # left out of the means above)
        m["nees_undefined_steps"] = int(np.isnan(a["nees"]).sum() + np.isnan(a["nees_p"]).sum())
        # what the filter saw: its own divergence, or a run that ended early
        if ekf.diverged:
            m["status"] = "diverged"
        elif status == "completed":
            m["status"] = "ok"
        else:
            m["status"] = f"stopped with the run ({status} at {t_end:.2f} s)"
        m["diverged"] = ekf.diverged
        m["diverged_at_s"] = ekf.diverged_at
        m["divergence_reason"] = ekf.divergence_reason
        m["covariance_floor_events"] = ekf.floor_events
        n_upd = max(len(t) - 1, 1)
        m["wall_s_per_step"] = wall / n_upd
        if ekf.params.n_params == 1:
            th = np.array(a["th"])[:, 0]
            true = np.array(a["th_true"])[:, 0]
            m.update(_theta_summary(t, th, true, onset))
        return m

    def _summary_report(self, est: Estimator, a: dict, info: dict, wall: float, status: str,
                        t_end: float) -> dict:  # fmt: skip
        """A plugin's summary entry (docs/estimator-interface.md, "Your own estimator"): its
        resolved settings, its loads' RMS errors from the onset, its θ's figures (if it
        reports θ), when it detected and what it identified (if it says)."""
        onset = self.scenario.damage_onset
        t = np.array(a["t"])
        m: dict = {"formulation": est.formulation, **info}
        m["provider"] = getattr(est, "provider", None)
        m["settings"] = getattr(est, "resolved_settings", None)
        f, mo = np.array(a["f"]), np.array(a["m"])
        # the samples where it reported loads (none at its first, nor while it warms up)
        has_f, has_m = np.isfinite(f).all(axis=1), np.isfinite(mo).all(axis=1)
        m["rms_force_error_N"] = (_rms_after(t[has_f], f[has_f], onset, "LDS")
                                  if has_f.any() else None)  # fmt: skip
        m["rms_moment_error_Nm"] = (_rms_after(t[has_m], mo[has_m], onset, "lmn")
                                    if has_m.any() else None)  # fmt: skip
        m["nis_mean"] = _finite_mean(a["nis"][1:])
        th = np.array(a["th"])
        if t.size > 1 and np.isfinite(th[1:]).all():
            m.update(_theta_summary(t[1:], th[1:], np.array(a["th_true"])[1:], onset))
        det = [tt for tt, d in zip(a["t"], a["detected"], strict=True) if d]
        m["detected_at_s"] = det[0] if det else None
        m["t_detect_s"] = None if not det or not math.isfinite(onset) else det[0] - onset
        damages = a["damage"]
        if any(d is not None for d in damages):
            last = damages[-1]
            m["identified"] = (last.as_dict() if last is not None
                               else {"kind": "none", "surface": None, "side": None,
                                     "station_m": None, "size_panels": 0.0,
                                     "probability": math.nan})  # fmt: skip
            key = lambda d: None if d is None else (d.kind, d.surface, d.side)  # noqa: E731
            since = None
            for tt, d in zip(reversed(a["t"]), reversed(damages), strict=True):
                if key(d) != key(last):
                    break
                since = tt
            m["identified_since_s"] = since
            damage = self.truth.aero.damage
            m["size_true_panels"] = damage.size if damage is not None and np.isfinite(onset) else 0
        m["status"] = ("ok" if status == "completed"
                       else f"stopped with the run ({status} at {t_end:.2f} s)")  # fmt: skip
        diverged = a.get("diverged_at")
        m["diverged"] = diverged is not None
        m["diverged_at_s"] = diverged
        m["divergence_reason"] = None if diverged is None else "the estimator reported it"
        if diverged is not None:
            m["status"] = "diverged"
        m["wall_s_per_step"] = wall / max(len(t) - 1, 1)
        return m

    def _summary_identifier(self, est, a: dict, info: dict, wall: float) -> dict:
        """F4's summary entry (docs/identification.md, "Outputs")."""
        onset = self.scenario.damage_onset
        t = np.array(a["t"])
        m: dict = dict(info)
        m["identified"] = est.identified()
        m["identified_since_s"] = est.identified_since
        m["detected_at_s"] = est.detected_at
        m["change_at_s"] = est.change_at  # the onset the detecting CUSUM estimates
        m["t_detect_s"] = (None if est.detected_at is None or not math.isfinite(onset)
                           else est.detected_at - onset)  # fmt: skip
        damage = self.truth.aero.damage
        injected = damage is not None and math.isfinite(onset)
        m["size_true_panels"] = damage.size if injected else 0
        m["top_families"] = [{"family": f, "probability": p} for f, p in est.top(5)]
        m["calibration"] = est.calibration
        m["families"] = [_family_label(f) for f in est.families]
        m["refined"] = est.refined
        m["pruned"] = est.pruned
        m["rms_force_error_N"] = _rms_after(t, np.array(a["f"]), onset, "LDS")
        m["rms_moment_error_Nm"] = _rms_after(t, np.array(a["m"]), onset, "lmn")
        m["nis_mean"] = _finite_mean(a["nis"][1:])
        ref = est.reference
        m["diverged"] = bool(ref.diverged)
        m["diverged_at_s"] = ref.diverged_at
        m["divergence_reason"] = ref.divergence_reason
        m["status"] = "diverged" if ref.diverged else "ok"
        m["wall_s_per_step"] = wall / max(len(t) - 1, 1)
        return m

    def _summary6(self, ekf: SixDofDamageEKF, a: dict, info: dict, wall: float, status: str,
                  t_end: float) -> dict:  # fmt: skip
        """F3's summary figures (docs/simulation.md, "Outputs")."""
        onset = self.scenario.damage_onset
        t = np.array(a["t"])
        m: dict = dict(info)
        m["rms_force_error_N"] = _rms_after(t, np.array(a["f"]), onset, "LDS")
        m["rms_moment_error_Nm"] = _rms_after(t, np.array(a["m"]), onset, "lmn")
        m["rms_force_error_whole_run_N"] = _rms_after(t, np.array(a["f"]), -math.inf, "LDS")
        m["nis_mean"] = _finite_mean(a["nis"][1:])
        m["nees_state_mean"] = _finite_mean(a["nees"])
        m["nees_state_dimension"] = 3
        m["nees_param_mean"] = _finite_mean(a["nees_p"])
        m.update(_theta_summary(t, np.array(a["th"]), np.array(a["th_true"]), onset))
        m["theta_max_after_5s"] = float(np.max(np.array(a["th"])[t >= t[0] + 5.0], initial=0.0))
        m["status"] = ("diverged" if ekf.diverged else "ok" if status == "completed"
                       else f"stopped with the run ({status} at {t_end:.2f} s)")  # fmt: skip
        m["diverged"] = ekf.diverged
        m["diverged_at_s"] = ekf.diverged_at
        m["divergence_reason"] = ekf.divergence_reason
        m["covariance_floor_events"] = ekf.floor_events
        m["change_detected_at_s"] = list(ekf.resets)
        m["detected_at_s"] = float(ekf.resets[0]) if ekf.resets else None  # its first change
        m["final_bias"] = dict(zip(("X_N", "Y_N", "Z_N", "l_Nm", "m_Nm", "n_Nm"),
                                   ekf.x[4:10].tolist(), strict=True))  # fmt: skip
        m["wall_s_per_step"] = wall / max(len(t) - 1, 1)
        return m


def _log_kind(est: Estimator) -> str:
    """What an estimator's log holds: "identifier" (F4), else its stream's filter rows."""
    return getattr(est, "log_kind", est.stream)


def _rms_after(t: np.ndarray, err: np.ndarray, onset: float, keys: str) -> dict[str, float]:
    """RMS of each error column from the damage onset to the end (the whole run if the
    onset is not inside it), keyed by ``keys``."""
    after = t >= onset if np.isfinite(onset) and (t >= onset).any() else np.ones(t.size, bool)
    e = err[after]
    return {k: float(np.sqrt(np.mean(e[:, j] ** 2))) for j, k in enumerate(keys)}


def _theta_summary(t: np.ndarray, th: np.ndarray, true: np.ndarray, onset: float) -> dict:
    """A damage-size estimate's figures: the true and final θ, its RMS error and the times
    from the onset to entering for good ±1 panel of the truth (``t_converge_s``) and the
    size bound max(1 panel, 10 % of the true size) (``t_within_bound_s``; None: never, or
    no onset)."""
    out = {
        "theta_true": float(true[-1]),
        "theta_final": float(th[-1]),
        "theta_rms_error": float(np.sqrt(np.mean((th - true) ** 2))),
        "t_converge_s": None,
        "t_within_bound_s": None,
    }
    if np.isfinite(onset):
        after = t >= onset
        target = float(true[-1])
        for key, band in (("t_converge_s", 1.0), ("t_within_bound_s", size_bound(target))):
            tc = converge_time(t[after], th[after], target, band)
            out[key] = None if tc is None else tc - onset  # time from the damage onset
    return out


def _finite_mean(values: list[float]) -> float | None:
    """Mean of the finite values (None if there are none: e.g. a filter that diverged at
    once)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else None


def converge_time(t: np.ndarray, value: np.ndarray, target: float, band: float):
    """First time after which |value − target| ≤ band for the rest of the run (None: never)."""
    if len(t) == 0:
        return None
    outside = np.abs(value - target) > band
    if not outside.any():
        return float(t[0])
    last = int(np.flatnonzero(outside)[-1])
    return None if last == len(t) - 1 else float(t[last + 1])
