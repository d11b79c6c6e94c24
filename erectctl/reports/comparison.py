"""The paper's comparison (Zhu et al. 2022, Section 4): tables, figures and checks.

This module runs the four controllers on an erection case with
:func:`erectctl.simulate`, and turns the runs into

* the performance tables of the paper's Tables 2-5 (:func:`format_tables`,
  :func:`summary_json`), tracking error theta - x1d in [deg] and
  synchronisation error x_p1 - x_p2 in [mm] (the paper states no units; we
  read its tables in the same units and say so wherever they are shown);
* the figures of the paper's Figures 10-17 (:func:`write_figures`);
* an automatic check of the paper's claims (:func:`check_claims`) and a
  discussion of where and why the runs differ from the paper, computed from
  the runs (:func:`discussion`);
* the Markdown report ``reports/paper_comparison.md`` (:func:`write_comparison`,
  or the ``erectctl compare`` command).

No model equation lives here: the lumped uncertainty the network is meant to
learn (:func:`lumped_uncertainty`) is evaluated with the package's own plant
and nominal-model functions along a run.

Definitions used by the checks (chosen before looking at the results):

* **event instants**: the stage change is the first instant either
  cylinder's first stage comes within :data:`erectctl.simulation.EVENT_MARGIN`
  of its extended stop; in position, the same for the second stage
  (:class:`erectctl.simulation.OpenLoopEvents` applied to the closed-loop
  outputs);
* **transient ratio**: the largest |theta - x1d| within
  +-:data:`TRANSIENT_WINDOW` of an event instant divided by the median
  |theta - x1d| over all samples outside the windows of both events; the
  transient is "visible" when the ratio is at least :data:`TRANSIENT_FACTOR`;
* **network fit**: Pearson's correlation coefficient between the network's
  thrust and the lumped uncertainty over :data:`NN_SKIP` <= t <= t_end (the
  weights start at zero); the estimate "follows" when it is at least
  :data:`NN_CORRELATION_MIN`.

Examples
--------
>>> from erectctl import reports
>>> runs = reports.run_case(1, t_final=2.0)              # doctest: +SKIP
>>> print(reports.format_tables(runs))                   # doctest: +SKIP
"""


import math
import pathlib
from dataclasses import dataclass

import numpy as np

from .._io import OutputSet, check_output_dir
from .._version import __version__
from ..controllers.gains import CONTROLLER_NAMES, Gains, PIDGains
from ..controllers.nominal import nominal_stop_force, nominal_thrust
from ..controllers.paper import paper_controller
from ..model.kinematics import cylinder_extension
from ..model.sensors import MEASUREMENT_NAMES, Sensors, realistic_sensors
from ..simulation import DT_OUT, SETTLE
from ..analysis.uncertainty import run_states
from .comparison_figures import ENERGY_FIGURE, figure_files, write_energy_figure, write_figures
from .format import ERROR_LABELS, ERROR_UNITS, INDEX_METRICS, KN, hz, sig4
from .runs import (
    FIGURE_NAMES,
    NN_CORRELATION_MIN,
    NN_SKIP,
    PAPER_TABLE_NUMBERS,
    PAPER_TABLES,
    SATURATION_WINDOW,
    TAS_CONTROLLERS,
    TRANSIENT_FACTOR,
    TRANSIENT_WINDOW,
    correlation,
    event_times,
    lumped_uncertainty,
    nn_correlation,
    paper_figure_ref,
    rise_integral_thrust,
    rms,
    run_case,
    transient_ratios,
    window_mask,
)
from .studies import (COLLISION_CONTROLLERS, COLLISION_LAMBDAS, DIVERGED_DEG, SENSOR_SETS,
                      antiwindup_study, collision_study, diverged, end_stop_reach,
                      energy_audit, network_study, sampled_study)

__all__ = ["Claim", "format_tables", "summary_json", "check_claims", "study_claims",
           "discussion", "build_report", "write_comparison", "REPORT_NAME", "FIGURE_DIR"]

#: File name of the report in its directory.
REPORT_NAME = "paper_comparison.md"
#: Folder of its figures, relative to the report.
FIGURE_DIR = "figures"


def format_tables(runs):
    """The tables of a case like the paper's Tables 2-5, as plain text.

    Parameters
    ----------
    runs : CaseRuns

    Returns
    -------
    str
        Two tables (tracking [deg], synchronisation [mm]) of M_e, mu, sigma.
    """
    lines = []
    how = f"{runs.engine} engine"
    sampling = getattr(runs, "sampling", None)
    if sampling is not None:
        how += (f", controllers sampled every {1e3 * sampling['sample_time']:g} ms with a "
                f"{1e3 * sampling['delay']:g} ms delay, {_sensors_label(sampling['sensors'])}")
    for kind in ("tracking", "sync"):
        unit = ERROR_UNITS[kind]
        number = PAPER_TABLE_NUMBERS[(runs.case, kind)]
        lines.append(f"Case {runs.case}: {ERROR_LABELS[kind]} [{unit}] "
                     f"(cf. paper Table {number}; {how})")
        header = f"{'controller':<13}" + "".join(
            f"{label + ' [' + unit + ']':>16}" for _key, label in INDEX_METRICS)
        lines.append(header)
        lines.append("-" * len(header))
        for name, res in runs.results.items():
            m = getattr(res, kind)
            lines.append(f"{name:<13}" + "".join(f"{sig4(getattr(m, key)):>16}"
                                                 for key, _label in INDEX_METRICS))
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def summary_json(runs):
    """The JSON object of ``erectctl simulate --json`` for one case.

    Returns
    -------
    dict
        ``{"case": n, "engine": ..., "ok": bool, "results":
        [SimulationResult.summary(), ...]}``; ``ok`` is True when every run
        is (no fatal warning: each load lifted and erected, each integration
        reached the end); ``"gains"`` holds the gain set's TOML tables when
        the runs did not use the paper's gains; ``"sampling"`` holds
        ``{"sample_time", "delay"}`` [s] and ``"sensors"`` (each measurement's
        ``{noise_sd, bias, resolution}`` in its unit, or null for a missing
        rate sensor, and ``rate_filter`` [s], ``seed``) of sampled runs.
    """
    results = [res.summary() for res in runs.results.values()]
    out = {"case": runs.case, "engine": runs.engine,
           "ok": all(r["ok"] for r in results), "results": results}
    if getattr(runs, "gains", None) is not None:
        out["gains"] = runs.gains.to_dict()
    if getattr(runs, "sampling", None) is not None:
        out["sampling"] = _sampling_json(runs.sampling)
    return out


def _sensors_label(sens):
    if sens is None or sens == Sensors(seed=sens.seed):
        return "ideal sensors"
    if sens == realistic_sensors(sens.seed):
        return f"realistic sensors (seed {sens.seed})"
    return "user-defined sensors"


def _sampling_json(sampling):
    sens = sampling["sensors"]
    out = {"sample_time": sampling["sample_time"], "delay": sampling["delay"]}
    if sens is not None:
        out["sensors"] = {name: (None if getattr(sens, name) is None else
                                 {k: getattr(getattr(sens, name), k)
                                  for k in ("noise_sd", "bias", "resolution")})
                          for name in MEASUREMENT_NAMES}
        out["sensors"].update(rate_filter=sens.rate_filter, seed=sens.seed)
    return out



# ---------------------------------------------------------------------------
# Claims and discussion
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Claim:
    """One claim of the paper checked against the runs.

    Attributes
    ----------
    case : int
    statement : str
    passed : bool
    evidence : str
        The numbers the verdict rests on.
    """

    case: int
    statement: str
    passed: bool
    evidence: str

    @property
    def verdict(self):
        """``"PASS"`` or ``"FAIL"``."""
        return "PASS" if self.passed else "FAIL"


def check_claims(runs):
    """Check the paper's claims of Section 4 on the runs of one case.

    The claims (each only when the controllers it names were run):

    * tracking M_e, mu and sigma each rank RISE-NN-TAS < RISE-TAS < RFC-TAS < PID-CC;
    * the synchronisation M_e of every TAS controller is below PID-CC's;
    * the stage-change and the in-position transients are visible in the
      tracking errors of every controller (:func:`transient_ratios`);
    * the network's estimate follows the lumped uncertainty
      (:func:`nn_correlation` >= :data:`NN_CORRELATION_MIN`).

    Parameters
    ----------
    runs : CaseRuns

    Returns
    -------
    list of Claim
    """
    res, case, claims = runs.results, runs.case, []
    if all(name in res for name in CONTROLLER_NAMES):
        for key, label in INDEX_METRICS:
            values = [getattr(res[name].tracking, key) for name in CONTROLLER_NAMES]
            ok = all(a < b for a, b in zip(values, values[1:]))
            claims.append(Claim(case, f"tracking {label} ranks RISE-NN-TAS < RISE-TAS < "
                                      f"RFC-TAS < PID-CC", ok,
                                " vs ".join(f"{sig4(v)}" for v in values) + " deg"))
    if "PID-CC" in res and any(name in res for name in TAS_CONTROLLERS):
        pid = res["PID-CC"].sync.Me
        parts, ok = [], True
        for name in TAS_CONTROLLERS:
            if name in res:
                me = res[name].sync.Me
                ok &= me < pid
                parts.append(f"{name} {sig4(me)} {'<' if me < pid else '>='} {sig4(pid)}")
        claims.append(Claim(case, "sync M_e of each TAS controller is below PID-CC's", ok,
                            "; ".join(parts) + " mm"))
    ratios = {name: transient_ratios(r, runs.params) for name, r in res.items()}
    for what in ("stage change", "in position"):
        parts, ok = [], True
        for name, tr in ratios.items():
            x = tr[what]
            ok &= x.visible
            parts.append(f"{name} {sig4(x.ratio)} (t = {sig4(x.time)} s)")
        if parts:
            claims.append(Claim(
                case, f"the {what} transient is visible in the tracking error of every "
                      f"controller (ratio >= {TRANSIENT_FACTOR:g})", ok, "; ".join(parts)))
    if "RISE-NN-TAS" in res:
        r = res["RISE-NN-TAS"]
        actual = lumped_uncertainty(r, runs.params, runs.nominal)
        rho = nn_correlation(r, actual)
        evidence = f"r = {rho:.3f} over {NN_SKIP:g}-{r.t_end:.2f} s"
        if "RISE-TAS" in res:
            # any integrator of z2 follows a slowly varying uncertainty: RISE-TAS's
            # RISE integral, which is no function approximator, is the yardstick
            rt = res["RISE-TAS"]
            m = (rt.t >= NN_SKIP) & (rt.t <= rt.t_end)
            rho_i = correlation(lumped_uncertainty(rt, runs.params, runs.nominal)[m],
                                 rise_integral_thrust(rt, runs.params, runs.nominal)[m])
            evidence += (f"; RISE-TAS's RISE integral, a plain integrator of z2, follows "
                         f"its lumped uncertainty at r = {rho_i:.3f}, so the criterion "
                         f"does not tell a network from an integrator")
        claims.append(Claim(
            case, f"the network estimate follows the lumped uncertainty "
                  f"(correlation >= {NN_CORRELATION_MIN:g} over {NN_SKIP:g} s <= t <= t_end)",
            math.isfinite(rho) and rho >= NN_CORRELATION_MIN, evidence))
    return claims


def study_claims(collision, network):
    """The claims the studies check, per case: the collision compensation lowers the
    event peaks (mode "events" against "off") of RISE-TAS and RISE-NN-TAS, and the
    network beats RISE-TAS with the same integral gain (paper and designed centres,
    tracking M_e, mu and sigma).

    Parameters
    ----------
    collision : CollisionStudy
    network : NetworkStudy

    Returns
    -------
    list of Claim
    """
    claims = []
    lam = collision.default_lambda
    for case in sorted({r.case for r in collision.rows}):
        for field, what in (("stage_change", "stage-change"), ("in_position", "in-position")):
            parts, ok = [], True
            for name in COLLISION_CONTROLLERS:
                try:
                    off = collision.row(case, name, "off")
                    on = collision.row(case, name, "events", lam)
                except KeyError:
                    continue
                a, b = getattr(off, field), getattr(on, field)
                lost = " (the run diverges)" if max(off.Me, on.Me) > DIVERGED_DEG else ""
                # lower by more than 1 % and in runs that track: rounding-level changes
                # and diverged runs do not count as the compensation helping
                ok &= b < 0.99 * a and not lost
                parts.append(f"{name} {sig4(a)} -> {sig4(b)} deg{lost}")
            if parts:
                claims.append(Claim(
                    case, f"the collision compensation lowers the {what} peak of RISE-TAS "
                          f"and RISE-NN-TAS by more than 1 % in runs that track (largest "
                          f"|theta - x1d| within +-{TRANSIENT_WINDOW:g} s; off -> events, "
                          f"lambda = {lam:.3g})",
                    ok, "; ".join(parts)))
    for case in sorted({r.case for r in network.rows}):
        base = network.row(case, "RISE-TAS gain-matched")
        for label in ("RISE-NN-TAS paper centres", "RISE-NN-TAS designed centres"):
            r = network.row(case, label)
            keys = ("Me", "mu", "sigma")
            ok = all(getattr(r.tracking, k) < getattr(base.tracking, k) for k in keys)
            claims.append(Claim(
                case, f"{label} beats RISE-TAS with its integral gain matched to the "
                      f"network's (tracking M_e, mu and sigma)", ok,
                ", ".join(f"{k} {sig4(getattr(r.tracking, k))} vs "
                          f"{sig4(getattr(base.tracking, k))}" for k in keys) + " deg"))
    return claims



def _z2(res, k1):
    s = res.signals
    return s["theta_dot"] - s["dx1d"] + k1 * s["tracking_error"]


def _where(t_max, ev):
    """Where an instant lies relative to the events, in words."""
    for what, tc in (("the stage change", ev.stage_change),
                     ("the in-position instant", ev.in_position)):
        if math.isfinite(tc) and abs(t_max - tc) <= TRANSIENT_WINDOW:
            return f"{1e3 * (t_max - tc):+.0f} ms from {what}"
    return "at start-up" if t_max <= NN_SKIP else "away from both events"


def _sync_text(runs, name):
    """Where a run's largest synchronisation error is and what the pumps do there."""
    r = runs.results[name]
    s, t = r.signals, r.t
    i = int(np.argmax(np.abs(s["sync_error"])))
    near = window_mask(t, t[i], SATURATION_WINDOW)
    u = float(np.max(np.maximum(np.abs(s["u1"][near]), np.abs(s["u2"][near]))))
    u_max = runs.params.pump.u_max
    return (f"{name}: sync M_e {sig4(r.sync.Me)} mm at t = {float(t[i]):.2f} s "
            f"({_where(float(t[i]), event_times(r, runs.params))}); largest pump command "
            f"within +-{SATURATION_WINDOW:g} s of it {sig4(u)} V"
            + (f", beyond the +-{u_max:g} V saturation." if u > u_max else "."))


def _sync_excess_text(runs, name):
    """Why ``name``'s sync M_e reaches PID-CC's: facts around its maximum."""
    res, pid = runs.results[name], runs.results["PID-CC"]
    t, s = res.t, res.signals
    u_max = runs.params.pump.u_max
    sync = np.abs(s["sync_error"]) * 1e3
    i = int(np.argmax(sync))
    t_max = float(t[i])
    ev = event_times(res, runs.params)
    near = window_mask(t, t_max, SATURATION_WINDOW)
    u1, u2 = float(np.max(np.abs(s["u1"][near]))), float(np.max(np.abs(s["u2"][near])))
    over = [f"pump {k}" for k, u in ((1, u1), (2, u2)) if u > u_max]
    dt_stage = t_max - ev.stage_change if math.isfinite(ev.stage_change) else math.nan
    text = (f"{name}'s sync M_e ({sig4(res.sync.Me)} mm) is not below PID-CC's "
            f"({sig4(pid.sync.Me)} mm). It occurs at t = {t_max:.3f} s")
    if math.isfinite(dt_stage) and abs(dt_stage) <= TRANSIENT_WINDOW:
        text += f", {1e3 * dt_stage:+.0f} ms from the stage change (t = {ev.stage_change:.3f} s)"
    text += (f". Within +-{SATURATION_WINDOW:g} s of it the pump commands reach "
             f"|u1| = {sig4(u1)} V and |u2| = {sig4(u2)} V")
    text += (f", so {' and '.join(over)} {'exceed' if len(over) > 1 else 'exceeds'} the "
             f"+-{u_max:g} V saturation and cannot deliver the flows the allocation "
             f"alpha3 l1 = alpha4 l2 asks for." if over
             else f", inside the +-{u_max:g} V range.")
    k1 = Gains().k1
    z2 = np.abs(_z2(res, k1))
    far = ~window_mask(t, t_max, TRANSIENT_WINDOW)
    text += (f" |z2| peaks at {sig4(float(np.max(z2[near])))} rad/s there (median elsewhere "
             f"{sig4(float(np.median(z2[far])))} rad/s)")
    if name == "RISE-NN-TAS":
        nn = s["nn_thrust"][near] * KN
        ft = s["F_t"][near] * KN
        text += (f"; the network's thrust swings between {sig4(float(nn.min()))} and "
                 f"{sig4(float(nn.max()))} kN and the total thrust F_t between "
                 f"{sig4(float(ft.min()))} and {sig4(float(ft.max()))} kN within "
                 f"+-{SATURATION_WINDOW:g} s (adaptation Gamma h z2 with Gamma = "
                 f"{Gains().gamma:g} I is driven by the z2 spike)")
    rest = float(np.max(sync[far])) if np.any(far) else math.nan
    text += (f". Away from that instant (|t - {t_max:.2f}| > {TRANSIENT_WINDOW:g} s) its "
             f"largest sync error is {sig4(rest)} mm, "
             f"{'below' if rest < pid.sync.Me else 'not below'} PID-CC's M_e.")
    if "RISE-TAS" in runs.results and name != "RISE-TAS":
        other = runs.results["RISE-TAS"]
        w = window_mask(other.t, t_max, SATURATION_WINDOW)
        um = max(float(np.max(np.abs(other.signals["u1"][w]))),
                 float(np.max(np.abs(other.signals["u2"][w]))))
        text += (f" RISE-TAS, the same law without the network, stays at |u| <= {sig4(um)} V "
                 f"in the same window.")
    return text



def _thrust_errors(result, nominal, gains=None):
    """z3 + z4 = x3 + x4 - F_t along a model-based run [N] (nominal areas, measured pressures)."""
    gains = Gains() if gains is None else gains
    s, pn = result.signals, nominal.packed()
    geo = nominal.mechanism.geometry
    out = np.empty(result.t.shape)
    for i, theta in enumerate(s["theta"]):
        xp = cylinder_extension(theta, geo)
        out[i] = (nominal_thrust(xp, s["P_Z1"][i], s["P_F1"][i], pn, gains.eps_stage)
                  + nominal_thrust(xp, s["P_Z2"][i], s["P_F2"][i], pn, gains.eps_stage)
                  - s["F_t"][i])
    return out


def _quiet_interval(result, params):
    """Samples between NN_SKIP and the stage-change window (or the end of the reference)."""
    ev = event_times(result, params)
    end = ev.stage_change - TRANSIENT_WINDOW if math.isfinite(ev.stage_change) else result.t_end
    return (result.t >= NN_SKIP) & (result.t <= end)


def _oscillation_text(result, params):
    """Dominant frequency and RMS of the tracking error between start-up and the stage change."""
    m = _quiet_interval(result, params)
    if np.count_nonzero(m) < 16:
        return ""
    e = np.degrees(result.signals["tracking_error"][m])
    e = e - np.mean(e)
    freqs = np.fft.rfftfreq(e.size, result.t[1] - result.t[0])
    f = float(freqs[1 + int(np.argmax(np.abs(np.fft.rfft(e))[1:]))])
    v_min = float(np.min(np.abs(result.signals["xp1_dot"][m])))
    eps_v = params.cylinder.eps_v
    text = (f" Between {NN_SKIP:g} s and the stage change the dominant frequency of its "
            f"tracking error is {f:.3g} Hz (RMS {sig4(rms(e))} deg; d(t) has "
            f"{params.disturbance.omega / (2.0 * math.pi):.3g} Hz) and cylinder 1's rod "
            f"speed goes down to {sig4(1e3 * v_min)} mm/s")
    if v_min < eps_v:
        return text + (f", below the {1e3 * eps_v:g} mm/s width of the seal's Coulomb "
                       f"friction: the rod comes to rest once per cycle, consistent "
                       f"with a stick-slip limit cycle against the seal friction the "
                       f"nominal model lacks.")
    return text + "."


def _controller_text(runs, name):
    """Where the largest tracking error and pump command of a run are."""
    r = runs.results[name]
    e = np.abs(np.degrees(r.signals["tracking_error"]))
    tm = float(r.t[int(np.argmax(e))])
    where = _where(tm, event_times(r, runs.params))
    u = np.maximum(np.abs(r.signals["u1"]), np.abs(r.signals["u2"]))
    j = int(np.argmax(u))
    u_max = runs.params.pump.u_max
    return (f"{name}: tracking M_e {sig4(r.tracking.Me)} deg at t = {tm:.2f} s ({where}); "
            f"largest pump command {sig4(float(u[j]))} V at t = {float(r.t[j]):.2f} s; "
            f"commands beyond +-{u_max:g} V in {100 * float(np.mean(u > u_max)):.2g} % of "
            f"the samples." + _oscillation_text(r, runs.params))


def _hold_text(runs, name):
    """What a controller does once the reference has stopped, if it loads the circuit."""
    r = runs.results[name]
    after = r.t > r.t_end
    if not np.any(after):
        return ""
    s, P = r.signals, runs.params
    p_max = max(float(np.max(s["P_Z1"][after])), float(np.max(s["P_Z2"][after])))
    u_mean = float(np.mean(0.5 * (s["u1"][after] + s["u2"][after])))
    if p_max < 0.9 * P.fluid.P_relief and abs(u_mean) < P.pump.u_max:
        return ""
    text = (f"{name}: after the reference stops (t > {r.t_end:.2f} s) the mean pump "
            f"command is {sig4(u_mean)} V and the piston-side pressure reaches "
            f"{sig4(p_max * 1e-6)} MPa (relief valve at {sig4(P.fluid.P_relief * 1e-6)} MPa); "
            f"the load ends at theta = {math.degrees(s['theta'][-1]):.4f} deg, pressed into "
            f"the compliant end stops.")
    if name != "PID-CC":
        _plant, ctrl = run_states(r, runs.params, runs.nominal)
        theta, theta_dot = float(s["theta"][-1]), float(s["theta_dot"][-1])
        stop = nominal_stop_force(theta, theta_dot, ctrl[-1, 1], ctrl[-1, 2],
                                  runs.nominal.packed())[0]
        Ft = float(s["F_t"][-1])
        text += (f" At the end F_t = {sig4(Ft * KN)} kN; the nominal stop force 2 F_0N at "
                 f"the measured angle is {sig4(2.0 * stop * KN)} kN, while the rods carry "
                 f"F1 + F2 = {sig4((s['F1'][-1] + s['F2'][-1]) * KN)} kN.")
        if abs(Ft - 2.0 * stop) < 0.2 * abs(Ft):
            text += (" The stop term dominates the demanded thrust, so more penetration asks "
                     "for more thrust (Eq. 25 writes F_d, which holds F_0N, as a function of "
                     "x1d, dx1d, ddx1d; here it follows the measured angle).")
    return text


def _network_text(runs):
    """How the network's thrust compares with the lumped uncertainty, and the thrust loop."""
    r = runs.results["RISE-NN-TAS"]
    actual = lumped_uncertainty(r, runs.params, runs.nominal)
    rise = rise_integral_thrust(r, runs.params, runs.nominal)
    z34 = _thrust_errors(r, runs.nominal)
    m = (r.t >= NN_SKIP) & (r.t <= r.t_end)
    if np.count_nonzero(m) < 3:
        return []
    nn = r.signals["nn_thrust"]
    g = Gains()
    slope = float(np.polyfit(actual[m], z34[m], 1)[0])
    ev = event_times(r, runs.params)
    stage = []
    if math.isfinite(ev.stage_change):
        w = window_mask(r.t, ev.stage_change, SATURATION_WINDOW)
        stage = [
            f"RISE-NN-TAS: within +-{SATURATION_WINDOW:g} s of the stage change the lumped "
            f"uncertainty spans {sig4(float(actual[w].min()) * KN)} to "
            f"{sig4(float(actual[w].max()) * KN)} kN while the network's thrust spans "
            f"{sig4(float(nn[w].min()) * KN)} to {sig4(float(nn[w].max()) * KN)} kN: the "
            f"network reacts to the z2 transient of the stage change (its adaptation is "
            f"driven by z2, not by the uncertainty itself) and swings far beyond what it "
            f"is meant to learn."]
    return stage + [
        f"RISE-NN-TAS: the network's thrust correlates with the lumped uncertainty at "
        f"r = {nn_correlation(r, actual):.3f} (network plus RISE integral: "
        f"r = {correlation(actual[m], nn[m] + rise[m]):.3f}) over {NN_SKIP:g} s <= t <= "
        f"t_end; RMS lumped uncertainty {sig4(rms(actual[m]) * KN)} kN, network "
        f"{sig4(rms(nn[m]) * KN)} kN, RISE integral {sig4(rms(rise[m]) * KN)} kN.",
        f"RISE-NN-TAS: network plus RISE integral exceed the lumped uncertainty because the "
        f"thrust loop lags: z3 + z4 = x3 + x4 - F_t has RMS {sig4(rms(z34[m]) * KN)} kN "
        f"(RMS F_t {sig4(rms(r.signals['F_t'][m]) * KN)} kN) and follows the lumped "
        f"uncertainty with slope {slope:.3g} (r = {correlation(actual[m], z34[m]):.3f}); "
        f"(k_r + k_s)/k_3 = {(g.k_r + g.k_s) / g.k3:.3g} is what the flow law leaves, since "
        f"it can only use the computable part of dF_t/dt (the nominal estimate of "
        f"theta_ddot).",
    ]


def _divergence_text(runs, name):
    """What happens when a model-based run loses the reference."""
    r = runs.results[name]
    s, t = r.signals, r.t
    P = runs.params
    ev = event_times(r, P)
    e = np.abs(np.degrees(s["tracking_error"]))
    t_lost = float(t[int(np.argmax(e > 0.5))]) if np.any(e > 0.5) else math.nan
    u = np.maximum(np.abs(s["u1"]), np.abs(s["u2"]))
    sat = t[u > P.pump.u_max]
    t_sat = float(sat[0]) if sat.size else math.nan
    p_f = max(float(s["P_F1"].max()), float(s["P_F2"].max()))
    after = t > ev.stage_change if math.isfinite(ev.stage_change) else np.zeros(t.shape, bool)
    s_min = (min(float(s["s1"][after].min()), float(s["s2"][after].min()))
             if np.any(after) else math.nan)
    text = (f"{name} loses the reference (tracking M_e {sig4(r.tracking.Me)} deg, sync M_e "
            f"{sig4(r.sync.Me)} mm): |theta - x1d| first exceeds 0.5 deg at t = "
            f"{t_lost:.2f} s ({_where(t_lost, ev)}); the pump commands first exceed "
            f"+-{P.pump.u_max:g} V at t = {t_sat:.2f} s and reach {sig4(float(u.max()))} V "
            f"(no anti-windup: the integrators keep integrating while the pumps are "
            f"saturated); the rod-side pressure reaches {sig4(p_f * 1e-6)} MPa (relief at "
            f"{sig4(P.fluid.P_relief * 1e-6)} MPa)")
    if math.isfinite(s_min):
        text += (f" and after the stage change the first stage is driven back off its "
                 f"stop to s = {s_min:.3f} m (l_s = {P.cylinder.stroke1:g} m)")
    return text + "."


def discussion(all_runs):
    """Measured facts on where and why the runs differ from the paper.

    Parameters
    ----------
    all_runs : sequence of CaseRuns

    Returns
    -------
    dict
        Case -> list of Markdown sentences (one bullet each); every number is
        computed from the runs.
    """
    out = {}
    for runs in all_runs:
        res, case, items = runs.results, runs.case, []
        for kind in ("tracking", "sync"):
            paper = PAPER_TABLES[(case, kind)]
            text = ", ".join(f"{name} {getattr(r, kind).Me / paper[name][0]:.3g}x"
                             for name, r in res.items())
            items.append(f"Our {kind} M_e [{ERROR_UNITS[kind]}] over the paper's Table "
                         f"{PAPER_TABLE_NUMBERS[(case, kind)]} value: {text}.")
        if all(name in res for name in CONTROLLER_NAMES):
            tas = [res[name].sync.Me for name in TAS_CONTROLLERS]
            paper_tas = [PAPER_TABLES[(case, "sync")][name][0] for name in TAS_CONTROLLERS]
            items.append(
                f"The paper's three TAS controllers have nearly equal sync M_e (max/min "
                f"{max(paper_tas) / min(paper_tas):.3g}); ours differ by max/min "
                f"{max(tas) / min(tas):.3g} ("
                + ", ".join(f"{n} {sig4(v)} mm" for n, v in zip(TAS_CONTROLLERS, tas)) + ").")
            mus = {name: res[name].sync.mu for name in CONTROLLER_NAMES}
            lowest = min(mus, key=mus.get)
            items.append(
                f"Sync mu is lowest for {lowest} ("
                + ", ".join(f"{n} {sig4(v)}" for n, v in mus.items())
                + " mm); in the paper's table PID-CC has the lowest mu and the highest M_e "
                  "and sigma.")
            pid = res["PID-CC"].sync.Me
            items += [_sync_excess_text(runs, name) for name in TAS_CONTROLLERS
                      if res[name].sync.Me >= pid and not diverged(res[name])]
        items += [_sync_text(runs, name) for name in res]
        items += [_controller_text(runs, name) for name in res]
        for name, r in res.items():
            tr = transient_ratios(r, runs.params)
            ev = event_times(r, runs.params)
            if (tr["in position"].visible or not math.isfinite(ev.in_position)
                    or diverged(r)):
                continue
            s, t = r.signals, r.t
            v_stage = float(np.interp(ev.stage_change, t, s["xp1_dot"])) * 1e3
            v_pos = float(np.interp(ev.in_position, t, s["xp1_dot"])) * 1e3
            reach = end_stop_reach(r, runs.params) * 1e6
            touch = (f"its second stage never touches the end stop (it stops "
                     f"{sig4(-reach)} um short)" if reach < 0.0 else
                     f"its second stage presses up to {sig4(reach)} um into the end stop")
            items.append(
                f"{name}: the in-position transient is not visible (ratio "
                f"{sig4(tr['in position'].ratio)}); cylinder 1 comes within 1 mm of its end "
                f"stop at {sig4(v_pos)} mm/s against {sig4(v_stage)} mm/s at the stage change "
                f"(the reference comes to rest at 90 deg, where the full stroke ends), and "
                f"{touch}.")
        items += [_divergence_text(runs, name) for name in res if diverged(res[name])]
        if "RISE-NN-TAS" in res and not diverged(res["RISE-NN-TAS"]):
            items += _network_text(runs)
        items += [text for text in (_hold_text(runs, name) for name in res
                                    if not diverged(res[name])) if text]
        out[case] = items
    return out



# ---------------------------------------------------------------------------
# The Markdown report
# ---------------------------------------------------------------------------

_FIGURE_CAPTIONS = {
    "tracking": "Reference x1d and erection angle theta [deg] under RISE-NN-TAS, and the "
                "tracking error theta - x1d [deg].",
    "tracking_errors": "Tracking errors theta - x1d [deg] of the four controllers (each "
                       "panel on its own scale).",
    "sync_errors": "Synchronisation errors x_p1 - x_p2 [mm] of the four controllers.",
    "nn_estimate": "Network estimate Jbar0 W_hat^T h [kN] against the lumped uncertainty "
                   "Delta_d = Jbar0(x1) (theta_ddot_true - theta_ddot_nominal) [kN]: the plant's "
                   "acceleration at the recorded state minus the one the controller's nominal "
                   "model predicts from the measured angle, rate and pressures, in thrust "
                   "units (see `erectctl.reports.lumped_uncertainty`).",
    "inputs": "Pump commands u1, u2 [V] of RISE-NN-TAS before the pumps' +-u_max saturation.",
}


def _md_table(runs, kind):
    unit = ERROR_UNITS[kind]
    paper = PAPER_TABLES[(runs.case, kind)]
    head = ["controller"] + [f"{label} ours [{unit}]" if i % 2 == 0 else f"{label} paper"
                             for _key, label in INDEX_METRICS for i in (0, 1)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, r in runs.results.items():
        m = getattr(r, kind)
        cells = [name]
        for k, (key, _label) in enumerate(INDEX_METRICS):
            cells += [sig4(getattr(m, key)), f"{paper[name][k]:.4f}" if name in paper else "-"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _diagnostics_section(runs):
    """Markdown lines: the verdict and the warnings of each run of a case."""
    out = [f"### Run diagnostics, case {runs.case}", "",
           "What `erectctl.simulation.diagnostics` found in each run (thresholds in its "
           "docstring: relief valve within 2 eps_p of cracking, |u| >= u_max, chamber "
           "below P_min + 0.1 MPa); a run is ok when its load lifted, reached the end "
           "angle and the integration reached the end.", ""]
    for name, res in runs.results.items():
        events = [r for r in res.diagnostics if r not in res.warnings]
        when = "; ".join(f"{r.kind.replace('_', ' ')} at {r.time:.2f} s" for r in events)
        verdict = "ok" if res.ok else "**NOT OK**"
        out.append(f"- **{name}**: {verdict}" + (f" ({when})" if when else "")
                   + ("; no warnings." if not res.warnings else "; warnings:"))
        out += [f"  - {'**' + w.kind + '**' if w.fatal else w.kind}: {w.message}"
                for w in res.warnings]
    return out + [""]


def _energy_lines(audit, figure=None):
    """The energy-audit section (a table of every run, the figure, the ideal valve)."""
    out = ["## Energy audit", "",
           "`erectctl.analysis.power_balance` evaluates, at every sample of a run, the power "
           "each element of the plant delivers to the stored energy, from the very flow and "
           "force functions the plant integrates, and the rate of each stored energy "
           "(kinetic, gravity, twist springs, contact springs, oil compression). A flow Q "
           "at pressure P carries h(P) Q, h(P) = beta_e expm1(P/beta_e) (flow work plus "
           "the compression energy it carries). Passive: every element but the main pumps, "
           "the charge circuit, the tank and d(t) must have power <= 0 at every sample "
           "(within 1e-9 of the largest power there); balance: E(t) - E(0) against the "
           "integrated total power, relative to the pump work.", "",
           "| case | controller | pump work [kJ] | work of all sources [kJ] | passive elements "
           "| largest balance error [% of pump work] |", "|---|---|---|---|---|---|"]
    for (case, name), b in audit.balances.items():
        passive = ("all <= 0" if b.passive else
                   "violated: " + ", ".join(f"{k} {sig4(v)}" for k, v in b.violations.items()))
        out.append(f"| {case} | {name} | {b.pump_work * 1e-3:.1f} | {b.supplied * 1e-3:.1f} | "
                   f"{passive} | {100 * b.residual:.2g} |")
    n_ok = sum(b.passive and b.residual < 0.01 for b in audit.balances.values())
    out += ["", f"{n_ok} of {len(audit.balances)} runs are passive at every sample and close "
            f"the balance to < 1 % of the pump work.", ""]
    key = (1, "RISE-NN-TAS")
    if key in audit.balances:
        b = audit.balances[key]
        groups = {name: float(w[-1]) for name, w in b.grouped().items()}
        stored = float(b.energy[-1] - b.energy[0])
        out += ["Energy over the run of RISE-NN-TAS, case 1 [kJ] (positive: delivered to the "
                "stored energy):", "",
                "| " + " | ".join(list(groups) + ["stored energy E(end) - E(0)"]) + " |",
                "|" + "---|" * (len(groups) + 1),
                "| " + " | ".join(f"{v * 1e-3:.1f}" for v in groups.values())
                + f" | {stored * 1e-3:.1f} |", ""]
    if figure is not None:
        out += [f"![Energy flow]({pathlib.PurePath(figure).as_posix()})", "",
                "*Case 1, RISE-NN-TAS: cumulative work of each group of elements and the "
                "stored energy (top); work of each group over the run (bottom).*", ""]
    if audit.ideal is not None:
        share, peak, injected, pump = audit.ideal_facts()
        pc = audit.ideal_params.fluid.P_charge
        out += [f"For contrast, the same run on the paper's ideal three-way valve of Eq. 15 "
                f"(`fluid.circuit = \"ideal\"`, plant and nominal model): P_F1 is above "
                f"{1.05 * pc * 1e-6:.3g} MPa for {100 * share:.0f} % of the run (peak "
                f"{peak * 1e-6:.2f} MPa), and the valve, a flow source that feeds the rod side "
                f"whatever its pressure, delivers {injected * 1e-3:.1f} kJ while its chamber "
                f"is above the charge pressure (pump work {pump * 1e-3:.1f} kJ); the audit "
                f"flags it: " + ", ".join(f"{k} (largest power / largest |power| "
                                          f"{sig4(v)})" for k, v in audit.ideal.violations.items())
                + f"; balance error {100 * audit.ideal.residual:.2g} %.", ""]
    return out


def _collision_lines(study):
    """The collision-compensation section: modes and the lambda sweep."""
    lam_d = study.default_lambda
    out = ["## Collision compensation", "",
           "Largest |theta - x1d| [deg] within +-1 s of lift-off (either first stage 1 mm off "
           "its retracted stop), of the stage change and of the in-position instant, with the "
           "collision compensation (`Gains.collision`) off; `paper`: our reading of the "
           "paper's F_0N term (end stop along the reference, identically zero because the "
           "reference ends at full stroke, and the retracted stop at the measured angle); "
           f"`events`: the stage-change pre-build of lambda = {lam_d:.3g} (derived: "
           "A2Z/(A1Z + A2Z), equal open-loop thrust errors before and after the switch) of the "
           "nominal stage stop's reaction and the in-position unloading -2 F_end at the "
           f"measured angle; `full`: both. Default: `{study.default_mode}`.", "",
           "| case | controller | mode | lift-off | stage change | in position | M_e [deg] | "
           "sync M_e [mm] |", "|---|---|---|---|---|---|---|---|"]
    for r in study.rows:
        if r.mode == "events" and r.lam != lam_d:
            continue
        out.append(f"| {r.case} | {r.controller} | {r.mode} | {sig4(r.lift_off)} | "
                   f"{sig4(r.stage_change)} | {sig4(r.in_position)} | {sig4(r.Me)} | "
                   f"{sig4(r.sync_Me)} |")
    reach = [f"case {r.case} {r.controller} {sig4(-r.end_reach * 1e6)} um short (first "
             f"stage {sig4(r.stage_seat * 1e6)} um into its stop at the end)"
             for r in study.rows if r.mode == study.default_mode and r.end_reach < 0.0
             and r.Me <= DIVERGED_DEG]
    if reach:
        out += ["", "In position the second stage of these runs never touches its end stop, "
                "at its closest: " + "; ".join(reach) + ". The reference ends at the nominal "
                "full stroke l_s + l_2 while the first stage sits pressed into its own stop, "
                "so the in-position unloading has nothing to act on and the in-position "
                "peaks are the tracking loop's."]
    runs = sorted({(r.case, r.controller) for r in study.rows})
    out += ["", "Sensitivity to lambda (mode `events`): stage-change peak [deg], and in "
            "brackets over the peak with the compensation off.", "",
            "| lambda | " + " | ".join(f"case {c} {n}" for c, n in runs) + " |",
            "|" + "---|" * (len(runs) + 1)]
    lams = sorted(set(COLLISION_LAMBDAS) | {lam_d})
    for lam in lams:
        cells = []
        for c, n in runs:
            try:
                r = study.row(c, n, "events", lam)
            except KeyError:
                cells.append("-")
                continue
            off = study.row(c, n, "off")
            cells.append(f"{sig4(r.stage_change)} ({r.stage_change / off.stage_change:.2f})")
        label = f"{lam:.3g}" + (" (derived)" if lam == lam_d else "")
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    best, ratios = study.best_lambda()
    if ratios:
        out += ["", "Over the runs that converge, the largest ratio is "
                + ", ".join(f"{ratios[lam]:.2f} at lambda = {lam:.3g}" for lam in sorted(ratios))
                + f": the best of the sweep is lambda = {best:.3g}"
                + (" (not the default: the default is derived, the sweep is a sensitivity)."
                   if best != lam_d else ", the derived default.")]
    out.append("")
    return out


def _network_lines(study):
    """The network section: diagnostics, the design and the gain-matched comparison."""
    d = study.design
    g = Gains()
    errs = ", ".join(f"{n}: {v[1]:.3g}" for n, v in sorted(d.errors.items()))
    out = ["## The RBF network: diagnostic and gain-matched RISE", "",
           "Feature diagnostic along the references of both cases (every 5 ms, 2 s of "
           "settling included; `erectctl.analysis.diagnose`). With W_hat(0) = 0, "
           "d/dt (W_hat^T h) = Gamma |h|^2 z2 + W_hat^T h_dot: while h barely moves the "
           "network is one more integral of z2 with gain Gamma |h|^2, beside the RISE "
           "integral's (k_r + k_s) k2.", "",
           f"- {study.paper.summary()}.",
           f"- {study.designed.summary()}.", "",
           f"Designed centres (`erectctl.analysis.designed_network`, `erectctl simulate "
           f"--centres designed`): the paper's Section 3.3 procedure on the network input "
           f"scaled to [0, 1] along the references (offset {np.round(d.network.offset, 4).tolist()}, "
           f"scale {np.round(d.network.scale, 4).tolist()}); K-means on it; the number of "
           f"neurons from the validation RMS error [rad/s^2] of a least-squares fit of the "
           f"lumped uncertainty Delta_d / Jbar0 of RISE-TAS runs (even/odd time blocks) - "
           f"{errs} - chosen n = {d.chosen} (smallest within 2 % of the best; the W = 0 "
           f"error is {d.target_rms:.3g}); b = {d.width:.3g} from the mean nearest-neighbour "
           f"spacing; Gamma = {d.gamma:.4g} so that its mean equivalent gain equals the paper "
           f"network's ({study.paper.gain_mean:.4g} 1/s^2).", "",
           f"Gain-matched RISE-TAS: k2 raised from {g.k2:g} to {study.matched_k2:.4g} 1/s, so "
           f"that (k_r + k_s) k2 = {(g.k_r + g.k_s) * study.matched_k2:.4g} 1/s^2 is the RISE "
           f"integral plus the network's mean equivalent gain; nothing else changes.", "",
           "| case | controller | M_e [deg] | mu [deg] | sigma [deg] | sync M_e [mm] | "
           "r(network, Delta_d) | r(network + RISE integral, Delta_d) |",
           "|---|---|---|---|---|---|---|---|"]
    for r in study.rows:
        rn = "-" if not math.isfinite(r.r_network) else f"{r.r_network:.3f}"
        out.append(f"| {r.case} | {r.label} | {sig4(r.tracking.Me)} | {sig4(r.tracking.mu)} | "
                   f"{sig4(r.tracking.sigma)} | {sig4(r.sync.Me)} | {rn} | "
                   f"{r.r_integral:.3f} |")
    out.append("")
    for case in sorted({r.case for r in study.rows}):
        a, b = study.row(case, "RISE-NN-TAS paper centres"), study.row(case, "RISE-TAS gain-matched")
        dev = max(abs(getattr(a.tracking, k) / getattr(b.tracking, k) - 1.0)
                  for k in ("Me", "mu", "sigma"))
        dev_s = abs(a.sync.Me / b.sync.Me - 1.0)
        both = a.tracking.Me > DIVERGED_DEG and b.tracking.Me > DIVERGED_DEG
        text = (f"Case {case}: RISE-NN-TAS with the paper's centres and the gain-matched "
                f"RISE-TAS differ by at most {100 * dev:.2g} % in tracking M_e, mu, sigma and "
                f"{100 * dev_s:.2g} % in sync M_e")
        if both:
            text += (" - both lose the reference the same way: the divergence comes with the "
                     "integral gain winding up while the pumps saturate, not with the network.")
        elif dev < 0.01 and dev_s < 0.01:
            text += " - what the paper network adds to RISE-TAS is integral gain."
        else:
            text += "."
        d_row = study.row(case, "RISE-NN-TAS designed centres")
        better = [k for k in ("Me", "mu", "sigma")
                  if getattr(d_row.tracking, k) < getattr(b.tracking, k)]
        text += (f" The designed network against the gain-matched RISE-TAS: lower in "
                 f"{', '.join(better) if better else 'none'} of (M_e, mu, sigma) "
                 f"({sig4(d_row.tracking.Me)} vs {sig4(b.tracking.Me)}, "
                 f"{sig4(d_row.tracking.mu)} vs {sig4(b.tracking.mu)}, "
                 f"{sig4(d_row.tracking.sigma)} vs {sig4(b.tracking.sigma)} deg).")
        out += [f"- {text}"]
    corner = ((g.k_r + g.k_s) * study.matched_k2) / (g.k_r + g.k_s)
    out += ["", "What a function of the reference can learn here: the best least-squares fit "
            f"of the lumped uncertainty by the designed network leaves "
            f"{min(v[1] for v in d.errors.values()):.3g} of its {d.target_rms:.3g} rad/s^2 RMS "
            "on the validation time blocks (d(t) is a function of time, not of the reference, "
            "and the stage change is an event, not a smooth function of it), while the "
            f"matched integral of z2 follows slow signals up to about {corner:.3g} rad/s "
            "((k_r + k_s) k2 / (k_r + k_s)); the designed network's equivalent gain varies "
            f"along the run ({study.designed.gain_min:.4g} to {study.designed.gain_max:.4g} "
            "1/s^2), because a local neuron integrates only where its feature is large.", ""]
    return out


#: A sensor element "breaks" a controller when its tracking M_e is this many times the
#: ideal sampled loop's, or the run is not ok.
BREAK_FACTOR = 3.0


def _sampled_verdict(r):
    return "ok" if r.ok else "**NOT OK** (" + ", ".join(k.replace("_", " ")
                                                       for k in r.fatal) + ")"


def _sampled_tables(study, case, controllers):
    out = []
    times = study.sample_times
    for kind, unit in (("tracking", "deg"), ("sync", "mm")):
        title = "Tracking error theta - x1d" if kind == "tracking" else \
            "Synchronisation error x_p1 - x_p2"
        head = ["controller", "continuous M_e"] + [f"{hz(T)} {m}" for T in times
                                                  for m in ("M_e", "mu", "sigma")]
        out += [f"*Case {case}. {title} [{unit}], continuous and sampled "
                f"(realistic sensors, delay {study.delay_fraction:g} T).*", "",
                "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for name in controllers:
            cells = [name, sig4(getattr(study.row(case, name, 0), f"{kind}_Me"))]
            for T in times:
                r = study.row(case, name, T)
                cells += [sig4(getattr(r, f"{kind}_{m}")) for m in ("Me", "mu", "sigma")]
            out.append("| " + " | ".join(cells) + " |")
        out.append("")
    verdicts = []
    for name in controllers:
        parts = [f"{hz(T)} {_sampled_verdict(study.row(case, name, T))}" for T in times]
        verdicts.append(f"{name}: " + ", ".join(parts))
    out += [f"Verdicts (run diagnostics), case {case}: " + "; ".join(verdicts) + ".", ""]
    return out


def _breaks_first(study, name):
    """(label, ratio or None) of the single sensor element that degrades ``name`` most on
    the decomposition case and rate, and the ideal sampled row."""
    case, T = study.decomposition_case, study.decomposition_time
    ideal = study.row(case, name, T, "ideal")
    worst, worst_key = None, (-1, -math.inf)
    for label in SENSOR_SETS[1:-1]:
        if label == "encoder + rate estimate":
            continue
        r = study.row(case, name, T, label)
        key = (0 if r.ok else 1, r.tracking_Me / ideal.tracking_Me)
        if key > worst_key:
            worst, worst_key = label, key
    return ideal, worst, worst_key


def _sampled_lines(study, all_runs):
    """The sampled-data section: the tables at each rate, the decomposition and the text."""
    gains = Gains()
    q = 2 * math.pi / 2 ** 17
    T0 = study.decomposition_time
    case0 = study.decomposition_case
    out = ["## Sampled-data control with realistic sensors", "",
           "The four controllers as digital controllers: `erectctl.simulate(..., "
           "sample_time=T, delay=tau, sensors=erectctl.realistic_sensors(seed="
           f"{study.seed}))` with zero-order hold, a computation delay tau = "
           f"{study.delay_fraction:g} T, the plant continuous in between (the same plant, "
           "nominal model, gains and horizon as the continuous runs above). "
           "`realistic_sensors()`: a 17-bit absolute encoder on theta "
           f"({q * 1e6:.1f} urad per count), no rate sensor (theta_dot is the encoder's "
           "difference through a 5 ms low-pass), pressure transducers of 40 MPa full scale "
           "on a 16-bit converter with 0.1 % FS noise, extension transducers of 1 um "
           "resolution and noise (docs/model.md, Section 14). The frequency report's "
           "Section 3b gives the same loops' discrete-time margins at rest.", ""]
    for runs in all_runs:
        names = [n for n in runs.results]
        out += [f"### Case {runs.case}", ""] + _sampled_tables(study, runs.case, names)
    decomp = [n for n in ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS")
              if any(r.controller == n and r.sensors == "ideal" for r in study.rows)]
    if not decomp:
        return out
    out += ["### What breaks first", "",
            f"Case {case0} at {hz(T0)}, delay {study.delay_fraction:g} T: the ideal sampled "
            "loop (exact readings and a rate sensor), each element of the realistic sensors "
            "alone, the encoder with the rate estimate, and all of them. Tracking M_e [deg] / "
            "sync M_e [mm]; a run that is not ok is marked.", ""]
    head = ["controller", "continuous"] + list(SENSOR_SETS)
    out += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name in decomp:
        c = study.row(case0, name, 0)
        cells = [name, f"{sig4(c.tracking_Me)} / {sig4(c.sync_Me)}"]
        for label in SENSOR_SETS:
            r = study.row(case0, name, T0, label)
            cells.append(f"{sig4(r.tracking_Me)} / {sig4(r.sync_Me)}"
                         + ("" if r.ok else " **not ok**"))
        out.append("| " + " | ".join(cells) + " |")
    out.append("")
    items = []
    for name in decomp:
        c = study.row(case0, name, 0)
        ideal, worst, (bad, ratio) = _breaks_first(study, name)
        r = study.row(case0, name, T0, worst)
        both = study.row(case0, name, T0, "encoder + rate estimate")
        real = study.row(case0, name, T0, "realistic")

        def state(row):
            return (f"{sig4(row.tracking_Me)} deg" + ("" if row.ok else " and is not ok ("
                    + ", ".join(k.replace("_", " ") for k in row.fatal) + ")"))

        text = (f"**{name}**: the hold and the delay alone take tracking M_e from "
                f"{sig4(c.tracking_Me)} to {sig4(ideal.tracking_Me)} deg. ")
        both_breaks = (not both.ok) or both.tracking_Me >= BREAK_FACTOR * ideal.tracking_Me
        if bad or ratio >= BREAK_FACTOR:
            text += f"What breaks first is the {worst}: alone it gives {state(r)}."
        elif both_breaks:
            text += (f"No element alone raises it {BREAK_FACTOR:g}-fold (the largest, the "
                     f"{worst}: {sig4(r.tracking_Me)} deg); what breaks it is the encoder "
                     f"through the rate estimate: together they give {state(both)}.")
        else:
            text += (f"No element alone nor the encoder with the rate estimate raises it "
                     f"{BREAK_FACTOR:g}-fold (the largest alone, the {worst}: "
                     f"{sig4(r.tracking_Me)} deg; the two together {sig4(both.tracking_Me)} "
                     "deg).")
        text += f" All the sensors: {state(real)}."
        items.append(text)
    first = next(r for r in all_runs if r.case == case0)
    rate_max = max(float(np.max(np.abs(res.signals["dx1d"]))) for res in first.results.values())
    items.append(
        f"The numbers behind it: one encoder count per period is {q / T0:.3g} rad/s in the "
        f"rate estimate's raw difference, {q / T0 / rate_max:.3g} times the largest "
        f"reference rate ({rate_max:.3g} rad/s) and {q / T0 / gains.eps_sign:.3g} times the "
        f"width of the smoothed sign(z2) (eps_sign = {gains.eps_sign:g} rad/s); the 5 ms "
        "low-pass that averages it lags by 5 ms times the crossover frequency, which the "
        "frequency report's Section 3b puts into the margins.")
    blind = [n for n in decomp
             if not {"xp1", "xp2"} & set(paper_controller(n).measurements)]
    if blind:
        items.append(f"{', '.join(blind)} read no extension transducer (their "
                     "`measurements`), so their 'extensions' column is the ideal one.")
    pid = [runs.case for runs in all_runs if "PID-CC" in runs.results]
    if pid:
        ratios = [study.row(k, "PID-CC", T).tracking_Me / study.row(k, "PID-CC", 0).tracking_Me
                  for k in pid for T in study.sample_times]
        text = (f"PID-CC weighs theta_dot by k_D = {PIDGains().kD:g} and acts on the angle "
                f"and the extensions: its sampled tracking M_e is {min(ratios):.4g} to "
                f"{max(ratios):.4g} times the continuous one")
        if max(abs(r - 1.0) for r in ratios) < 0.05:
            text += ", the hold, the delay and the sensors do not matter to it at these rates"
        items.append(text + ".")
    out += [f"- {item}" for item in items] + [""]
    return out


def _antiwindup_verdict(off, on):
    """One sentence on what the anti-windup changes in one (case, controller)."""
    def fatal(row):
        return ", ".join(k.replace("_", " ") for k in row.fatal) or "not ok"

    head = f"**{on.controller}**, case {on.case}: "
    numbers = (f"tracking M_e {sig4(off.tracking_Me)} -> {sig4(on.tracking_Me)} deg, sync M_e "
               f"{sig4(off.sync_Me)} -> {sig4(on.sync_Me)} mm, pump saturated "
               f"{sig4(off.saturation_s)} -> {sig4(on.saturation_s)} s")
    if not off.ok and on.ok:
        return head + f"the paper's law loses the run ({fatal(off)}); with the freeze it is " \
            f"ok ({numbers})."
    if off.ok and not on.ok:
        return head + f"the freeze loses a run the paper's law keeps ({fatal(on)}; {numbers})."
    if not off.ok:
        return head + f"not ok with or without the freeze ({fatal(off)} / {fatal(on)}; " \
            f"{numbers})."
    ratio = on.tracking_Me / off.tracking_Me if off.tracking_Me > 0 else math.nan
    if not math.isfinite(ratio):
        change = "changes"
    elif ratio > 1.05:
        change = f"raises the tracking M_e {ratio:.3g}-fold"
    elif ratio < 1 / 1.05:
        change = f"lowers the tracking M_e {1 / ratio:.3g}-fold"
    else:
        change = "leaves the tracking M_e within 5 %"
    return head + f"ok either way; the freeze {change} ({numbers})."


def _antiwindup_lines(study):
    """The anti-windup section: the off/on table and one computed sentence per run pair."""
    out = ["## Anti-windup (ours, not the paper's)", "",
           "The paper's law has no anti-windup, and every table above is without it. "
           f"`Gains(anti_windup={study.mode!r})` (docs/model.md Section 9, "
           "`erectctl.controllers.rise.anti_windup_factor`): while the larger pump command "
           f"is beyond the nominal u_max = {study.u_max:g} V (smoothly, over u_max +- "
           f"{study.width:g} V), the RISE integral and the network weights stop integrating "
           "in the direction that winds them up. 'off' is the comparison run above; the "
           "other row is the same run with the option. Pump saturated: the longer of the "
           "two pumps' `pump_saturated` warnings; largest |u|: the largest command they "
           "report.", "",
           "| case | controller | anti-windup | tracking M_e [deg] | sync M_e [mm] | "
           "pump saturated [s] | largest \\|u\\| [V] | ok |",
           "|---|---|---|---|---|---|---|---|"]
    for r in study.rows:
        ok = "yes" if r.ok else "**no** (" + ", ".join(r.fatal) + ")"
        out.append(f"| {r.case} | {r.controller} | {r.anti_windup} | {sig4(r.tracking_Me)} | "
                   f"{sig4(r.sync_Me)} | {sig4(r.saturation_s)} | {sig4(r.u_peak)} | {ok} |")
    out.append("")
    pairs = [(r, study.row(r.case, r.controller, study.mode)) for r in study.rows
             if r.anti_windup != study.mode]
    items = [_antiwindup_verdict(off, on) for off, on in pairs]
    kept = [(off, on) for off, on in pairs if off.ok and on.ok]
    worse = [(off, on) for off, on in kept if on.tracking_Me > 1.05 * off.tracking_Me]
    if kept:
        text = (f"Where the paper's law keeps the run ({len(kept)} of {len(pairs)}), the "
                f"freeze raises the tracking M_e by more than 5 % in {len(worse)}")
        if worse:
            off, on = max(worse, key=lambda p: p[1].tracking_Me / p[0].tracking_Me)
            text += (f" (most: {off.controller} case {off.case}, "
                     f"{on.tracking_Me / off.tracking_Me:.3g}-fold)")
        items.append(text + ("; the option is a trade, not a free improvement."
                             if worse else "."))
    out += [f"- {item}" for item in items] + [""]
    return out


def build_report(all_runs, figures, command="erectctl compare", studies=None):
    """The Markdown text of ``reports/paper_comparison.md``.

    Parameters
    ----------
    all_runs : sequence of CaseRuns
    figures : dict
        case -> {figure name -> path relative to the report}; the key
        ``"energy_flow"`` (if present) -> the energy-flow figure.
    command : str
        The command that generated it (quoted in the header).
    studies : dict, optional
        ``{"energy": EnergyAudit, "collision": CollisionStudy, "network":
        NetworkStudy, "sampled": SampledStudy, "antiwindup": AntiWindupStudy}``
        (:mod:`erectctl.reports.studies`);
        each present one adds its section (and the collision and network
        studies their claims).

    Returns
    -------
    str
    """
    studies = {} if studies is None else studies
    g, pg = Gains(), PIDGains()
    dist = all_runs[0].params.disturbance
    engines = sorted({runs.engine for runs in all_runs})
    out = [
        "# Comparison with Zhu et al. (2022), Section 4",
        "",
        f"Generated by `{command}` (erectctl {__version__}); do not edit by hand. "
        "Every number below is computed from the runs; the paper's values are quoted "
        "from its Tables 2-5.",
        "",
        "## Set-up",
        "",
        "- Plant: `erectctl.Parameters()` (Table 1 plus the values of docs/model.md), "
        f"disturbance d(t) = {dist.amplitude:g} sin({dist.omega:g} t) N m.",
        "- Controllers: the paper's gains (k1 = k2 = "
        f"{g.k1:g}, k3 = k4 = {g.k3:g}, k_r = {g.k_r:g}, beta = {g.beta:g}, Gamma = "
        f"{g.gamma:g} I, b_j = {g.nn_width:g}; k_s = {g.k_s:g}, which the paper does not "
        f"give; RFC-TAS with k_r = beta = 0; PID-CC k_P = {pg.kP:g}, k_I = {pg.kI:g}, "
        f"k_D = {pg.kD:g}, k_C = {pg.kC:g}), in the normalisation of "
        "`erectctl.controllers`; the model-based controllers use the nominal model "
        "`erectctl.nominal_parameters()` (the stated parameter errors of "
        "`erectctl.controllers.nominal`, no seal friction); the trajectory is planned "
        "with that nominal model.",
        f"- Hydraulic circuit: `fluid.circuit = {all_runs[0].params.fluid.circuit!r}` (charge "
        "circuit with check valves, spring-centred shuttle, relief and anti-cavitation "
        "valves; docs/model.md Section 4); the flow law of Eqs. 46-49 uses our chamber "
        "weights for that circuit (docs/model.md Section 9, not the paper's).",
        f"- Collision compensation `{g.collision.value}` (our reading of the paper's F_0N, "
        f"see the collision section); smoothed sign(z2) of width eps_sign = {g.eps_sign:g} "
        "rad/s.",
        f"- Simulation: `erectctl.simulate(..., engine={engines[0]!r})` with its default "
        f"solver and rtol, from rest to "
        f"{SETTLE:g} s after the reference ends, sampled every {1e3 * DT_OUT:g} ms; "
        "M_e, mu, sigma of Eqs. 69-71 over all samples.",
        "- Units: the paper's tables give none. We report the tracking error theta - x1d "
        "in **degrees** and the synchronisation error x_p1 - x_p2 in **millimetres**, and "
        "read the paper's numbers in the same units.",
        "",
    ]
    for runs in all_runs:
        case = runs.case
        out += [f"## Case {case}", ""]
        for kind in ("tracking", "sync"):
            title = "Tracking" if kind == "tracking" else "Synchronisation"
            out += [f"### {title} (paper Table {PAPER_TABLE_NUMBERS[(case, kind)]}), "
                    f"{ERROR_LABELS[kind]} [{ERROR_UNITS[kind]}]", "", _md_table(runs, kind), ""]
        for name in FIGURE_NAMES:
            path = figures.get(case, {}).get(name)
            if path is None:
                continue
            caption = _FIGURE_CAPTIONS[name] + paper_figure_ref(case, name)
            out += [f"![Case {case}: {name}]({pathlib.PurePath(path).as_posix()})", "",
                    f"*Case {case}. {caption}*", ""]
        out += _diagnostics_section(runs)
    if "energy" in studies:
        out += _energy_lines(studies["energy"], figures.get("energy_flow"))
    if "collision" in studies:
        out += _collision_lines(studies["collision"])
    if "network" in studies:
        out += _network_lines(studies["network"])
    if "sampled" in studies:
        out += _sampled_lines(studies["sampled"], all_runs)
    if "antiwindup" in studies:
        out += _antiwindup_lines(studies["antiwindup"])
    out += ["## Checks of the paper's claims", "",
            "Definitions (fixed before the runs): event instants as in "
            "`erectctl.reports.event_times`; transient ratio = largest |theta - x1d| within "
            f"+-{TRANSIENT_WINDOW:g} s of the event / median |theta - x1d| outside the windows "
            f"of both events, visible if >= {TRANSIENT_FACTOR:g}; network fit = correlation "
            f"coefficient of the network's thrust with the lumped uncertainty over "
            f"{NN_SKIP:g} s <= t <= t_end, following if >= {NN_CORRELATION_MIN:g}.", "",
            "| case | claim | verdict | numbers |", "|---|---|---|---|"]
    n_pass = n_all = 0
    claims = [c for runs in all_runs for c in check_claims(runs)]
    if "collision" in studies and "network" in studies:
        claims += study_claims(studies["collision"], studies["network"])
        claims.sort(key=lambda c: c.case)
    for claim in claims:
        n_all += 1
        n_pass += claim.passed
        out.append(f"| {claim.case} | {claim.statement} | **{claim.verdict}** | "
                   f"{claim.evidence} |")
    out += ["", f"{n_pass} of {n_all} checks pass.", "",
            "## Discussion", "",
            "Measured facts on where our runs differ from the paper and why. The "
            "parameters the paper does not give (geometry, second stage, contacts, twist, "
            "seal friction, valves, trajectory) are ours (docs/model.md), as are the "
            "nominal model's errors and the reading of the gains, so absolute values are "
            "not expected to match; the orderings and the mechanisms are what we compare.",
            ""]
    for case, items in discussion(all_runs).items():
        out += [f"### Case {case}", ""] + [f"- {item}" for item in items] + [""]
    return "\n".join(out)


def write_comparison(out_dir="reports", cases=(1, 2), engine="compiled", t_final=None,
                     progress=None, command="erectctl compare", runs=None, studies=True):
    """Run both cases, write the figures and ``paper_comparison.md``.

    Parameters
    ----------
    out_dir : path-like
        Report directory; figures go to ``out_dir/figures``.
    cases : sequence of int
    engine : {"compiled", "control"}
    t_final : float, optional
        Horizon [s] (default: the whole erection plus settling).
    progress : callable, optional
        Called with one line per run started/finished.
    command : str
        Quoted in the report's header.
    runs : sequence of CaseRuns, optional
        Runs already made (one per case, with the default plant); then
        ``cases``, ``engine``, ``t_final`` and ``progress`` are not used (the
        studies still run their own extra runs).
    studies : bool
        Add the energy audit, the collision-compensation study, the network
        study, the sampled-data study and the anti-windup study
        (:mod:`erectctl.reports.studies`; about 75 more runs).

    Returns
    -------
    pathlib.Path
        The report written.

    Raises
    ------
    OutputError
        Before any run, if ``out_dir`` or one of the files cannot be written.
    OSError
        If writing fails; the old report and figures are then left as they were.

    Notes
    -----
    The report and all its figures are one :class:`erectctl._io.OutputSet`:
    nothing is replaced until every figure is drawn and the report
    rendered, and then all are replaced together (the report last).
    """
    out = pathlib.Path(out_dir)
    cases = [r.case for r in runs] if runs is not None else list(cases)
    names = [REPORT_NAME] + [f"{FIGURE_DIR}/{file}" for case in cases
                             for file in figure_files(case)]
    if studies:
        names.append(f"{FIGURE_DIR}/{ENERGY_FIGURE}")
    check_output_dir(out, names)
    fig_dir = out / FIGURE_DIR
    all_runs = list(runs) if runs is not None else [
        run_case(case, engine=engine, t_final=t_final, progress=progress) for case in cases]
    found = {}
    if studies:
        if progress is not None:
            progress("energy audit of every run")
        found["energy"] = energy_audit(all_runs)
        found["collision"] = collision_study(all_runs, progress=progress)
        found["network"] = network_study(all_runs, progress=progress)
        found["sampled"] = sampled_study(all_runs, progress=progress)
        found["antiwindup"] = antiwindup_study(all_runs, progress=progress)
    with OutputSet(out) as output:
        figures = {}
        for runs in all_runs:
            paths = write_figures(runs, fig_dir, output=output)
            figures[runs.case] = {name: p.relative_to(out) for name, p in paths.items()}
        key = (all_runs[0].case, "RISE-NN-TAS")
        if studies and key in found["energy"].balances:
            path = write_energy_figure(found["energy"].balances[key], fig_dir,
                                       f"Case {key[0]}: energy flow of {key[1]}", output=output)
            figures["energy_flow"] = path.relative_to(out)
        path = output.write_text(REPORT_NAME, build_report(all_runs, figures, command=command,
                                                           studies=found))
    return path
