"""The comparison's discussion: where and why the runs differ from the paper.

:func:`discussion` measures, on the runs of each case, the facts the report
lists under "Discussion": the ratios to the paper's tables, where the
largest errors and pump commands are, the transients at the events, the
network's fit, what a diverged run does and what the controllers do once the
reference has stopped.  Every sentence is computed from the runs.

Layer: reports.  Imports the model, controllers and analysis layers and
:mod:`erectctl.reports.runs`.
"""

import math
from collections.abc import Sequence

import numpy as np

from ..analysis.uncertainty import run_states
from ..controllers.gains import CONTROLLER_NAMES, Gains
from ..controllers.nominal import nominal_stop_force, nominal_thrust
from ..model.kinematics import cylinder_extension
from .format import ERROR_UNITS, KN, sig4
from .runs import (
    NN_SKIP,
    PAPER_TABLE_NUMBERS,
    PAPER_TABLES,
    SATURATION_WINDOW,
    TAS_CONTROLLERS,
    TRANSIENT_WINDOW,
    correlation,
    event_times,
    lumped_uncertainty,
    nn_correlation,
    rise_integral_thrust,
    rms,
    transient_ratios,
    window_mask,
)
from .runs import CaseRuns
from .studies import diverged, end_stop_reach

__all__ = ["discussion"]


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


def _ratio_items(runs):
    """Our M_e over the paper's, per error kind."""
    items = []
    for kind in ("tracking", "sync"):
        paper = PAPER_TABLES[(runs.case, kind)]
        text = ", ".join(f"{name} {getattr(r, kind).Me / paper[name][0]:.3g}x"
                         for name, r in runs.results.items())
        items.append(f"Our {kind} M_e [{ERROR_UNITS[kind]}] over the paper's Table "
                     f"{PAPER_TABLE_NUMBERS[(runs.case, kind)]} value: {text}.")
    return items


def _synchronisation_items(runs):
    """The TAS controllers' sync M_e against the paper's and PID-CC's (all four ran)."""
    res, case = runs.results, runs.case
    if not all(name in res for name in CONTROLLER_NAMES):
        return []
    tas = [res[name].sync.Me for name in TAS_CONTROLLERS]
    paper_tas = [PAPER_TABLES[(case, "sync")][name][0] for name in TAS_CONTROLLERS]
    items = [
        f"The paper's three TAS controllers have nearly equal sync M_e (max/min "
        f"{max(paper_tas) / min(paper_tas):.3g}); ours differ by max/min "
        f"{max(tas) / min(tas):.3g} ("
        + ", ".join(f"{n} {sig4(v)} mm" for n, v in zip(TAS_CONTROLLERS, tas)) + ")."]
    mus = {name: res[name].sync.mu for name in CONTROLLER_NAMES}
    lowest = min(mus, key=mus.get)
    items.append(
        f"Sync mu is lowest for {lowest} ("
        + ", ".join(f"{n} {sig4(v)}" for n, v in mus.items())
        + " mm); in the paper's table PID-CC has the lowest mu and the highest M_e "
          "and sigma.")
    pid = res["PID-CC"].sync.Me
    return items + [_sync_excess_text(runs, name) for name in TAS_CONTROLLERS
                    if res[name].sync.Me >= pid and not diverged(res[name])]


def _in_position_text(runs, name):
    """Why a run's in-position transient is not visible; "" if it is (or not reached)."""
    r = runs.results[name]
    tr = transient_ratios(r, runs.params)
    ev = event_times(r, runs.params)
    if tr["in position"].visible or not math.isfinite(ev.in_position) or diverged(r):
        return ""
    s, t = r.signals, r.t
    v_stage = float(np.interp(ev.stage_change, t, s["xp1_dot"])) * 1e3
    v_pos = float(np.interp(ev.in_position, t, s["xp1_dot"])) * 1e3
    reach = end_stop_reach(r, runs.params) * 1e6
    touch = (f"its second stage never touches the end stop (it stops "
             f"{sig4(-reach)} um short)" if reach < 0.0 else
             f"its second stage presses up to {sig4(reach)} um into the end stop")
    return (f"{name}: the in-position transient is not visible (ratio "
            f"{sig4(tr['in position'].ratio)}); cylinder 1 comes within 1 mm of its end "
            f"stop at {sig4(v_pos)} mm/s against {sig4(v_stage)} mm/s at the stage change "
            f"(the reference comes to rest at 90 deg, where the full stroke ends), and "
            f"{touch}.")


def _case_items(runs):
    """The discussion's sentences of one case, in the report's order."""
    res = runs.results
    items = _ratio_items(runs) + _synchronisation_items(runs)
    items += [_sync_text(runs, name) for name in res]
    items += [_controller_text(runs, name) for name in res]
    items += [text for text in (_in_position_text(runs, name) for name in res) if text]
    items += [_divergence_text(runs, name) for name in res if diverged(res[name])]
    if "RISE-NN-TAS" in res and not diverged(res["RISE-NN-TAS"]):
        items += _network_text(runs)
    items += [text for text in (_hold_text(runs, name) for name in res
                                if not diverged(res[name])) if text]
    return items


def discussion(all_runs: Sequence[CaseRuns]) -> dict[int, list[str]]:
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
    return {runs.case: _case_items(runs) for runs in all_runs}
