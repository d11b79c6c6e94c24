"""Section 3c of the frequency-domain report: limit cycles predicted and measured.

The describing functions of :mod:`erectctl.analysis.describing` predict the
limit cycles of each controller's loop with the Coulomb friction (at rest
and riding on the reference's speed) and with the pump saturation as the
nonlinearity; :func:`measure_run` measures the oscillation of a run of the
report's time-domain section in the window where a cycle can live (the
first-stage erection at a steady reference speed, :data:`WINDOW_START` s
after the start to :data:`WINDOW_BEFORE_STAGE_CHANGE` s before the stage
change), and :func:`section_limit_cycles` writes the prediction beside the
measurement with a verdict whose numbers are all computed here.

Layer: reports.
"""

import math
from dataclasses import dataclass

import numpy as np

from .. import analysis as an
from ..analysis.frequency import controller_name
from ..controllers.protocol import Controller
from ..controllers.nominal import nominal_parameters
from ..controllers.trajectory import TrajectorySpec, build_trajectory
from ..errors import OperatingPointError
from ..figures import describing_function_figure
from .format import format_number as _g
from .runs import event_times

__all__ = ["MeasuredOscillation", "measure_run", "reference_speed", "section_limit_cycles",
           "WINDOW_START", "WINDOW_BEFORE_STAGE_CHANGE", "FREQUENCY_MATCH", "AMPLITUDE_BAND",
           "STAGE_WINDOW", "SWITCH_FACTOR"]

#: Start of the measuring window after the run's start [s]: past the lift-off
#: from the retracted stops and the reference's acceleration.
WINDOW_START = 2.0
#: End of the measuring window before the stage change [s]: the stage change's
#: transient (and the pumps' saturation there) stays out.
WINDOW_BEFORE_STAGE_CHANGE = 1.0
#: A run shows a predicted cycle if its dominant frequency is within this
#: relative distance of the prediction [-].
FREQUENCY_MATCH = 0.1
#: Amplitude ratios (predicted / measured) counted as a match [-].
AMPLITUDE_BAND = (0.5, 2.0)
#: The friction counts as switching where the slower rod comes within this
#: many smoothing widths eps_v of rest [-].
SWITCH_FACTOR = 3.0
#: Half width of the window around the stage change where the pump commands
#: are measured [s].
STAGE_WINDOW = 1.0
#: Angle at which the RFC-TAS loci are drawn when there is no run [deg].
_LOCUS_ANGLE = 23.5


@dataclass(frozen=True)
class MeasuredOscillation:
    """The oscillation of one run in its measuring window.

    Attributes
    ----------
    case : int
    controller : str
    t_start, t_stop : float
        The window [s] (NaN if empty).
    n_samples : int
        Samples in the window.
    angle_deg : float
        Median reference angle x1d over the window [deg].
    speed : float
        Median reference speed dx1d over the window [rad/s].
    frequency_hz, amplitude_deg : float
        :func:`erectctl.analysis.oscillation` of the tracking error theta - x1d
        [Hz, deg].
    rate_frequency_hz, rate_amplitude : float
        The same of the rate error theta_dot - dx1d [Hz, rad/s].
    rate_first, rate_last : float
        Amplitude of the rate error in the first and the last third of the
        window [rad/s].
    min_theta_dot : float
        Smallest theta_dot in the window [rad/s].
    min_rod_speed : float
        Smallest |x_p_dot| of either cylinder in the window [m/s].
    stage_change : float
        Stage-change instant [s] (NaN if not reached).
    stage_command : float
        Largest |u1|, |u2| within :data:`STAGE_WINDOW` of the stage change [V]
        (NaN if not reached).
    saturated_time : float
        Time with |u1| or |u2| at or beyond ``pump.u_max`` over the run [s].
    """

    case: int
    controller: str
    t_start: float
    t_stop: float
    n_samples: int
    angle_deg: float
    speed: float
    frequency_hz: float
    amplitude_deg: float
    rate_frequency_hz: float
    rate_amplitude: float
    rate_first: float
    rate_last: float
    min_theta_dot: float
    min_rod_speed: float
    stage_change: float
    stage_command: float
    saturated_time: float

    @property
    def measured(self):
        """True if the window holds enough samples for :func:`erectctl.analysis.oscillation`."""
        return math.isfinite(self.frequency_hz)

    @property
    def decay_rate(self):
        """Rate at which the rate error's amplitude decays over the window [1/s]
        (negative: it grows; NaN if not measured)."""
        if not (self.measured and self.rate_first > 0.0 and self.rate_last > 0.0):
            return math.nan
        span = 2.0 * (self.t_stop - self.t_start) / 3.0
        return math.log(self.rate_first / self.rate_last) / span


def measure_run(result, params, case, controller):
    """Measure the oscillation of a run in the window of the module docstring.

    Parameters
    ----------
    result : SimulationResult
    params : Parameters
        The run's plant.
    case : int
    controller : str

    Returns
    -------
    MeasuredOscillation
    """
    t, s = result.t, result.signals
    ev = event_times(result, params)
    end = (ev.stage_change if math.isfinite(ev.stage_change) else float(t[-1])) \
        - WINDOW_BEFORE_STAGE_CHANGE
    w = (t > WINDOW_START) & (t < end)
    u = np.maximum(np.abs(s["u1"]), np.abs(s["u2"]))
    dt = np.diff(t, append=t[-1])
    sat = float(np.sum(dt[u >= params.pump.u_max]))
    near = np.abs(t - ev.stage_change) <= STAGE_WINDOW
    stage_u = float(np.max(u[near])) if np.any(near) else math.nan
    nan = math.nan
    if np.count_nonzero(w) < 32:
        return MeasuredOscillation(case, controller, nan, nan, int(np.count_nonzero(w)), nan, nan,
                                   nan, nan, nan, nan, nan, nan, nan, nan, ev.stage_change,
                                   stage_u, sat)
    tw = t[w]
    rate = s["theta_dot"] - s["dx1d"]
    f, a = an.oscillation(t, np.degrees(s["tracking_error"]), w)
    fr, ar = an.oscillation(t, rate, w)
    third = (tw[-1] - tw[0]) / 3.0
    first = an.oscillation(t, rate, w & (t < tw[0] + third))[1]
    last = an.oscillation(t, rate, w & (t > tw[-1] - third))[1]
    rod = float(min(np.min(np.abs(s["xp1_dot"][w])), np.min(np.abs(s["xp2_dot"][w]))))
    return MeasuredOscillation(
        case, controller, float(tw[0]), float(tw[-1]), int(tw.size),
        math.degrees(float(np.median(s["x1d"][w]))), float(np.median(s["dx1d"][w])), f, a, fr,
        ar, first, last, float(np.min(s["theta_dot"][w])), rod, ev.stage_change, stage_u, sat)


def reference_speed(case, params):
    """The reference's speed as a function of its angle, for one erection case.

    Parameters
    ----------
    case : int
    params : Parameters
        The plant (the reference is planned on its nominal model, as in
        :func:`erectctl.simulate`).

    Returns
    -------
    callable
        ``speed(angle_deg)`` -> dx1d [rad/s] where x1d first reaches the angle.
    """
    plan = build_trajectory(TrajectorySpec.for_case(case, nominal_parameters(params)))
    ts = np.linspace(0.0, plan.duration, 4001)
    ref = np.asarray(plan(ts))
    x, v = np.maximum.accumulate(ref[0]), ref[1]
    keep = np.concatenate([[True], np.diff(x) > 0.0])

    def speed(angle_deg):
        return float(max(np.interp(math.radians(angle_deg), x[keep], v[keep]), 0.0))

    return speed


# ---------------------------------------------------------------------------
# Formatting
# ---------------------------------------------------------------------------

def _cycle_text(c):
    kind = "stable" if c.stable else "unstable"
    if c.nonlinearity == "coulomb":
        return (f"{_g(c.frequency_hz, 4)} Hz, {_g(c.angle_amplitude_deg, 3)} deg, "
                f"{_g(c.amplitude, 3)} rad/s, {kind}")
    return f"{_g(c.frequency_hz, 4)} Hz, u_c {_g(c.amplitude, 3)} V, {kind}"


def _cycles_text(cycles):
    return "; ".join(_cycle_text(c) for c in cycles) if cycles else "none"


def _ratio(a, b):
    return a / b if (math.isfinite(a) and math.isfinite(b) and b != 0.0) else math.nan


# ---------------------------------------------------------------------------
# The section
# ---------------------------------------------------------------------------

def _laws(controllers, gains):
    """Name -> (the controller to analyse, its gains): a Controller object carries its own."""
    return {controller_name(c): (c, None if isinstance(c, Controller) else gains)
            for c in controllers}


def _hold_table(doc, angles, laws, params, speeds):
    rows = []
    for name, (ctrl, gains) in laws.items():
        for deg in angles:
            th = math.radians(deg)
            cells = [name, f"{deg:g}"]
            try:
                cells.append(_cycles_text(an.limit_cycles(th, ctrl, params, gains=gains)))
                for case in sorted(speeds):
                    v = speeds[case](deg)
                    cells.append(f"v = {_g(v, 3)}: " + _cycles_text(
                        an.limit_cycles(th, ctrl, params, speed=v, gains=gains)))
                cells.append(_cycles_text(an.limit_cycles(th, ctrl, params,
                                                          nonlinearity="saturation",
                                                          gains=gains)))
            except OperatingPointError as exc:
                cells += [f"no hold: {exc}"] + ["-"] * (len(speeds) + 1)
            rows.append(cells)
    doc.table(["controller", "theta0 [deg]", "Coulomb at rest"]
              + [f"Coulomb in motion, case {c} (v [rad/s])" for c in sorted(speeds)]
              + ["pump saturation"], rows,
              "Predicted limit cycles at the holds: frequency [Hz], amplitude of theta [deg] "
              "and of theta_dot [rad/s] (Coulomb) or of the common command u_c [V] "
              "(saturation), and Loeb's verdict; in motion, the Coulomb friction rides on the "
              "reference's speed v where it passes the angle.")


def _run_rows(runs, params, laws):
    """(measured, predicted stable cycles, all predicted cycles) for each case and controller
    of ``laws`` (:func:`_laws`)."""
    out = []
    for case in sorted(runs):
        for name, res in runs[case].results.items():
            if name not in laws:
                continue
            ctrl, gains = laws[name]
            m = measure_run(res, params, case, name)
            cycles = []
            if m.measured:
                try:
                    cycles = an.limit_cycles(math.radians(m.angle_deg), ctrl, params,
                                             speed=m.speed, gains=gains)
                except OperatingPointError:
                    cycles = None
            out.append((m, cycles))
    return out


def _shown(m, cycles):
    """The stable predicted cycle the run shows (its rate error's frequency matches), or None."""
    for c in cycles or []:
        if c.stable and abs(_ratio(m.rate_frequency_hz, c.frequency_hz) - 1.0) <= FREQUENCY_MATCH:
            return c
    return None


def _run_table(doc, pairs):
    rows = []
    for m, cycles in pairs:
        if not m.measured:
            rows.append([f"{m.case}", m.controller, f"{m.n_samples} samples"] + ["-"] * 10)
            continue
        stable = [c for c in cycles or [] if c.stable]
        pred = ("no hold" if cycles is None else _cycles_text(stable) if stable else
                "none" + (f" (unstable: {_cycles_text(cycles)})" if cycles else ""))
        c = stable[0] if stable else None
        rows.append([f"{m.case}", m.controller, f"{m.t_start:.1f}-{m.t_stop:.1f}",
                     f"{_g(m.angle_deg, 3)}, {_g(m.speed, 3)}", pred,
                     f"{_g(m.frequency_hz, 4)}, {_g(m.amplitude_deg, 3)}",
                     f"{_g(m.rate_frequency_hz, 4)}, {_g(m.rate_amplitude, 3)}",
                     _g(_ratio(c.frequency_hz, m.rate_frequency_hz), 3) if c else "-",
                     _g(_ratio(c.angle_amplitude_deg, m.amplitude_deg), 3) if c else "-",
                     _g(_ratio(c.amplitude, m.rate_amplitude), 3) if c else "-",
                     f"{_g(m.rate_first, 3)} -> {_g(m.rate_last, 3)}",
                     _g(1e3 * m.min_rod_speed, 3), _g(m.min_theta_dot, 3)])
    doc.table(["case", "controller", "window [s]", "x1d [deg], dx1d [rad/s]",
               "predicted stable cycle in motion", "tracking error: f [Hz], amplitude [deg]",
               "rate error: f [Hz], amplitude [rad/s]", "f ratio pred/run",
               "theta amplitude ratio pred/run", "theta_dot amplitude ratio pred/run",
               "rate error amplitude, first -> last third [rad/s]",
               "slowest rod [mm/s]", "smallest theta_dot [rad/s]"], rows,
              "The runs of Section 6 in their measuring window against the Coulomb cycle "
              "predicted at the window's median reference angle and speed.")


def _saturation_table(doc, pairs, params):
    rows = [[f"{m.case}", m.controller, _g(m.stage_change, 4), _g(m.stage_command, 3),
             _g(m.saturated_time, 3)] for m, _c in pairs]
    doc.table(["case", "controller", "stage change [s]",
               f"largest |u| within +-{STAGE_WINDOW:g} s of it [V]",
               f"time at |u| >= u_max = {params.pump.u_max:g} V [s]"], rows,
              "The pumps' saturation in the runs.")


def _no_cycle_text(m, cycles, params):
    """No stable cycle predicted: what the run's oscillation is instead."""
    return (f"{m.controller}, case {m.case}: no stable cycle predicted at "
            f"{_g(m.angle_deg, 3)} deg and "
            f"{_g(m.speed, 3)} rad/s" + (f" (only an unstable one at "
                                        f"{_g(cycles[0].frequency_hz, 4)} Hz)"
                                        if cycles else "")
            + f"; the run's tracking error oscillates at {_g(m.frequency_hz, 4)} Hz "
            f"({_g(m.amplitude_deg, 3)} deg; d(t) has "
            f"{_g(params.disturbance.omega / (2.0 * math.pi), 3)} Hz), its rate "
            f"error at {_g(m.rate_frequency_hz, 4)} Hz ({_g(m.rate_amplitude, 3)} "
            f"rad/s, {_g(m.rate_first, 3)} -> {_g(m.rate_last, 3)} rad/s from the "
            f"first to the last third of the window).")


def _mode_text(m, mode):
    """The loop's mode linearized at the hold against the run's decay."""
    zeta = -mode.real / abs(mode)
    decay = m.decay_rate
    text = (f".  Linearized at the hold without Coulomb that mode is {_g(mode.real, 3)} "
            f"+- {_g(mode.imag, 4)}j 1/s (damping ratio {_g(zeta, 2)}")
    if mode.real > 0.0:
        text += ": unstable, so the balance has it grow to the switching amplitude)"
    else:
        text += ")"
    if math.isfinite(decay):
        trend = "decays" if decay > 0 else "grows"
        text += (f"; in the run it {trend}, from {_g(m.rate_first, 3)} to "
                 f"{_g(m.rate_last, 3)} rad/s between the first and the last third of the "
                 f"window ({_g(abs(decay), 3)} 1/s)")
        if decay > 0 and mode.real > 0.0:
            text += (f": a damping ratio of {_g(abs(zeta), 2)} is small enough for the "
                     f"difference between the loop at rest and the loop in motion to flip "
                     f"its sign, while the frequency, set by the phase crossover, stays")
    return text + "."


def _amplitude_miss_text(m, c, ra, eps_v):
    """Why the amplitude of a cycle the run shows misses: does the friction switch?"""
    lo, hi = AMPLITUDE_BAND
    text = (f", outside {lo:g}-{hi:g}: the frequency holds, the amplitude misses by a "
            f"factor {_g(ra, 3)}.  Why: in motion the friction switches only when "
            f"theta_dot falls to zero, so the balance puts the cycle's theta_dot amplitude "
            f"at {c.amplitude / m.speed:.4f} times the reference speed v = {_g(m.speed, 3)} "
            f"rad/s, i.e. theta swings by about v/w = "
            f"{_g(math.degrees(m.speed / c.frequency), 3)} deg.  The run's rate error is "
            f"{_g(m.rate_amplitude / m.speed, 2)} v: theta_dot stays at or above "
            f"{_g(m.min_theta_dot, 3)} rad/s and the slower rod at or above "
            f"{_g(1e3 * m.min_rod_speed, 3)} mm/s, {_g(m.min_rod_speed / eps_v, 3)} times "
            f"the seal friction's width eps_v = {_g(1e3 * eps_v, 3)} mm/s")
    if m.min_rod_speed > SWITCH_FACTOR * eps_v and m.min_theta_dot > 0.0:
        return text + (f", so the friction never switches in the window: what the run shows "
                       f"at {_g(m.rate_frequency_hz, 4)} Hz is not the stick-slip cycle but "
                       f"the loop's own mode there")
    return text + (", so the friction does switch: the cycle is stick-slip, and the "
                   "describing function, which keeps only the fundamental of a far from "
                   "sinusoidal motion, misses its amplitude")


def _shown_text(m, c, params, laws):
    """A stable predicted cycle the run shows: prediction against measurement."""
    rf = _ratio(c.frequency_hz, m.rate_frequency_hz)
    ra = _ratio(c.angle_amplitude_deg, m.amplitude_deg)
    text = (f"{m.controller}, case {m.case}: predicted {_g(c.frequency_hz, 4)} Hz and "
            f"{_g(c.angle_amplitude_deg, 3)} "
            f"deg ({_g(c.amplitude, 3)} rad/s of theta_dot), measured "
            f"{_g(m.rate_frequency_hz, 4)} Hz and {_g(m.amplitude_deg, 3)} deg "
            f"({_g(m.rate_amplitude, 3)} rad/s): frequency ratio {rf:.4f}, amplitude "
            f"ratio {_g(ra, 3)}")
    lo, hi = AMPLITUDE_BAND
    if lo <= ra <= hi:
        return text + ": the prediction holds."
    ctrl, gains = laws[m.controller]
    mode = an.loop_mode(math.radians(m.angle_deg), ctrl, c.frequency,
                        params=params, gains=gains)
    return text + _amplitude_miss_text(m, c, ra, params.cylinder.eps_v) + _mode_text(m, mode)


def _run_verdict(m, cycles, params, laws):
    """The verdict of one measured run; "" when there is nothing to say."""
    c = _shown(m, cycles)
    if c is not None:
        return _shown_text(m, c, params, laws)
    stable = [x for x in cycles or [] if x.stable]
    if stable:
        return (f"{m.controller}, case {m.case}: a stable cycle is predicted at "
                f"{_g(stable[0].frequency_hz, 4)} Hz, but the run's rate error "
                f"oscillates at {_g(m.rate_frequency_hz, 4)} Hz: the run does not show "
                f"it.")
    if m.controller == "RFC-TAS" or cycles:
        return _no_cycle_text(m, cycles, params)
    return ""


def _verdict(pairs, params, laws):
    """The verdict paragraph: prediction against run, with the reasons of a miss."""
    measured = [(m, cycles) for m, cycles in pairs if m.measured]
    parts = [text for text in (_run_verdict(m, cycles, params, laws)
                               for m, cycles in measured) if text]
    quiet = {}
    for m, cycles in measured:
        if _shown(m, cycles) is None and not cycles and m.controller != "RFC-TAS":
            quiet.setdefault(m.controller, []).append(m)
    if quiet:
        parts.append("No cycle at all is predicted for " + "; ".join(
            f"{n} (rate error in its windows at "
            + ", ".join(f"{_g(m.rate_frequency_hz, 3)} Hz, {_g(m.rate_amplitude, 2)} rad/s"
                        for m in ms) + ")" for n, ms in quiet.items()) + ".")
    return "  ".join(parts)


def section_limit_cycles(doc, angles, controllers, *, params, gains=None, runs=None):
    """Write Section 3c into ``doc``.

    Parameters
    ----------
    doc : Document
    angles : sequence of float
        Hold angles [deg] (with a hold).
    controllers : sequence of str or Controller
        Paper controllers by name, or users' :class:`erectctl.Controller`
        objects (analysed with their own parameters, kept under their names).
    params : Parameters
    gains : GainSet, optional
        The gains of the report's paper controllers (default: the paper's).
    runs : dict, optional
        Case -> :class:`erectctl.reports.CaseRuns` of the time-domain section;
        None: the simulated side is not run.

    Returns
    -------
    list of (MeasuredOscillation, list of LimitCycle)
        The runs' measurements and their in-motion predictions (empty without runs).
    """
    doc.h(2, "3c. Limit cycles: describing-function prediction against the runs")
    doc.p("`erectctl.analysis.limit_cycles`: the loop linearized at a hold is the linear part "
          "H, a non-smooth element split off as the nonlinearity N (python-control's "
          "numerical `describing_function` of the model's own smoothed shape), and the "
          "harmonic balance 1 + N(A) H(jw) = 0 gives each limit cycle's amplitude A and "
          "frequency w, solved exactly on H's crossings of the negative real axis (N is real "
          "for single-valued nonlinearities).  Coulomb: H is the closed loop from a moment "
          "opposing the erection to theta_dot with the Coulomb terms removed, N the load's "
          "and seals' friction for common-mode motion, at rest or riding on the reference's "
          "speed (then it switches only once theta_dot falls to zero).  Saturation: H is the "
          "loop broken at the common pump command u_c, N the saturation at the margin "
          "u_max - |u_hold| the hold leaves.  A cycle is stable (the one a run settles on) by "
          "Loeb's criterion on the quasi-linear loop's eigenvalues.")
    speeds = {case: reference_speed(case, params) for case in (1, 2)}
    laws = _laws(controllers, gains)
    _hold_table(doc, angles, laws, params, speeds)
    if runs is None:
        if "RFC-TAS" not in laws or isinstance(laws["RFC-TAS"][0], Controller):
            doc.p("The simulated side was not run (`--no-time-domain`): the table above gives "
                  "the predictions only.")
            return []
        loc = an.describing_locus(math.radians(_LOCUS_ANGLE), "RFC-TAS", params,
                                  speed=speeds[2](_LOCUS_ANGLE), gains=gains)
        at = {f"RFC-TAS at {_LOCUS_ANGLE:g} deg, in motion (case 2 reference)": loc}
        doc.figure("describing_rfc_tas", describing_function_figure(at),
                   "RFC-TAS: the Coulomb friction loop H(jw) and -1/N(A) in motion at the case 2 "
                   "reference's speed; markers: the predicted cycles (filled: stable).")
        doc.p("The simulated side was not run (`--no-time-domain`): the table above gives the "
              "predictions only; the report built with the time-domain runs measures their "
              "oscillation beside them.")
        return []
    pairs = _run_rows(runs, params, laws)
    doc.p(f"The runs of Section 6, measured with `erectctl.analysis.oscillation` in the window "
          f"from {WINDOW_START:g} s (past the lift-off from the retracted stops) to "
          f"{WINDOW_BEFORE_STAGE_CHANGE:g} s before the stage change (its transient and the "
          "pumps' saturation there left out): the first-stage erection at a nearly steady "
          "reference speed, where a stick-slip cycle would ride on the motion.  The "
          "prediction is made at the window's median reference angle and speed.  The "
          "tracking error gives the angle's amplitude (its dominant frequency may be d(t)'s), "
          "the rate error theta_dot - dx1d the cycle's frequency and theta_dot's amplitude; "
          "amplitudes are half the 2-98 percentile spread after removing a linear trend.")
    _run_table(doc, pairs)
    panels = {}
    for m, cycles in pairs:
        if m.controller == "RFC-TAS" and m.measured and cycles is not None \
                and not isinstance(laws["RFC-TAS"][0], Controller):
            panels[f"RFC-TAS, case {m.case}: {_g(m.angle_deg, 3)} deg, v = {_g(m.speed, 3)} "
                   f"rad/s"] = an.describing_locus(math.radians(m.angle_deg), "RFC-TAS",
                                                   params, speed=m.speed, gains=gains)
    if panels:
        doc.figure("describing_rfc_tas", describing_function_figure(panels),
                   "RFC-TAS: the Coulomb friction loop H(jw) and -1/N(A) at each run's window "
                   "(median reference angle and speed); markers: the predicted cycles "
                   "(filled: stable).")
    _saturation_table(doc, pairs, params)
    measured = [m for m, _c in pairs if m.measured]
    verdict = _verdict(pairs, params, laws)
    if not measured:
        doc.p("**Verdict:** no run reaches the measuring window (the horizon ends before "
              f"{WINDOW_START:g} s + 32 samples or before the stage change): nothing to "
              "compare the predictions with.")
    else:
        doc.p("**Verdict.**  " + (verdict or "No controller has a stable cycle predicted and "
                                  "RFC-TAS is not among the runs."))
    saturated = [m for m, _c in pairs if m.saturated_time > 0.0]
    if saturated:
        worst = max(saturated, key=lambda m: m.saturated_time)
        doc.p(f"Pump saturation: {len(saturated)} of {len(pairs)} runs reach u_max, longest "
              f"{worst.controller} in case {worst.case} ({_g(worst.saturated_time, 3)} s in "
              f"all; {_g(worst.stage_command, 3)} V commanded at the stage change).  The "
              "describing function predicts a saturation cycle only where H crosses the real "
              "axis left of -1 (a gain margin below 1); the table of the holds lists them, and a "
              "transient through the saturation at the stage change is not a cycle.")
    else:
        doc.p("Pump saturation: no run reaches u_max.")
    return pairs

