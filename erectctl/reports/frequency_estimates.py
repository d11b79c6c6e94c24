"""Section 2b of the frequency-domain report: the loop measured on the nonlinear closed loop.

:func:`frequency_estimates_study` runs
:func:`erectctl.analysis.estimate_frequency_response` once per controller,
loop (:data:`FREST_LOOPS`) and setting -- at the hold of :data:`FREST_ANGLE`
(compared with the at-rest linear model) and in motion along the case-1
reference as it passes that angle (compared with the in-motion model) -- and
keeps every estimate in a :class:`FrequencyEstimates`, from which the
section's figures, its table of estimated against linear margins and its
validation statement are all read (each estimate is two compiled
closed-loop runs; none is repeated).  :func:`agreement` judges one estimate
against the criterion of issue 19 (within :data:`TOLERANCE` wherever the
coherence exceeds :data:`COHERENCE_MIN`, over :data:`BAND`) and, where it
fails, says why with the numbers of the run; :func:`validation_statement` is
the one place those numbers become the report's verdict;
:func:`overlay_estimates` puts the estimates on a Bode figure of the linear
model, and :func:`write_estimates_section` writes the section.

Layer: reports.  Imports the analysis layer and the adapters (figures).
"""

import math
import time
from dataclasses import dataclass

import numpy as np

from ..analysis import bode_data, estimate_frequency_response
from ..analysis.frequency import controller_name
from ..figures import agg_figure
from .format import format_number as _g
from .format import slug

__all__ = ["FrequencyEstimates", "Agreement", "frequency_estimates_study", "agreement",
           "validation_statement", "overlay_estimates", "write_estimates_section",
           "FREST_ANGLE", "FREST_LOOPS", "FREST_AMPLITUDE", "VALIDATED", "BAND", "TOLERANCE",
           "COHERENCE_MIN", "SETTINGS", "SMALL_PROBE"]

#: Erection angle of the estimates [deg] (the hold, and the angle the
#: reference passes in motion).
FREST_ANGLE = 30.0
#: Loops estimated (:data:`erectctl.analysis.LOOPS`).
FREST_LOOPS = ("common", "differential")
#: Peak of the injected multisine [V]: the default of
#: :func:`~erectctl.analysis.estimate_frequency_response`, above the
#: integrator's noise floor and small for the friction at the hold.
FREST_AMPLITUDE = 1e-2
#: The controllers whose agreement issue 19 asks for.
VALIDATED = ("RISE-TAS", "PID-CC")
#: Band of the validation [rad/s].
BAND = (1.0, 100.0)
#: Largest gain [dB] and phase [deg] difference of an agreeing line.
TOLERANCE = (1.0, 5.0)
#: Coherence above which a line is judged [-].
COHERENCE_MIN = 0.9
#: The settings: motion False (at the hold, the at-rest model) and True (in
#: motion, the in-motion model).
SETTINGS = (False, True)


@dataclass(frozen=True)
class Agreement:
    """One estimate judged against its linear model over :data:`BAND`.

    Attributes
    ----------
    controller, loop : str
    motion : bool
    treatment : str
        The linear model compared with (``at_rest`` or ``in_motion``).
    band_lines, coherent_lines : int
        Lines in the band, and those with coherence above
        :data:`COHERENCE_MIN`.
    max_gain_error_db, max_phase_error_deg : float
        Largest |estimate - model| over the coherent lines [dB], [deg]
        (NaN without coherent lines).
    worst_frequency : float
        The line of the largest normalised error, or of the least coherence
        when no line is coherent [rad/s].
    agrees : bool
        Every line of the band coherent and within :data:`TOLERANCE`.
    reasons : tuple of str
        Where it does not agree, why, with the numbers of the run.
    """

    controller: str
    loop: str
    motion: bool
    treatment: str
    band_lines: int
    coherent_lines: int
    max_gain_error_db: float
    max_phase_error_deg: float
    worst_frequency: float
    agrees: bool
    reasons: tuple


@dataclass(frozen=True, eq=False)
class FrequencyEstimates:
    """Every number of Section 2b.

    Attributes
    ----------
    angle_deg, amplitude : float
        :data:`FREST_ANGLE` [deg] and :data:`FREST_AMPLITUDE` [V] as used.
    controllers, loops : tuple of str
    estimates : dict
        (controller, loop, motion) -> FrequencyResponseEstimate.
    agreements : dict
        (controller, loop, motion) -> :class:`Agreement`.
    models : dict
        (controller, motion) -> BodeData of the matching linear model at
        ``angle_deg`` on a dense grid (the lines of the figures).
    variation : dict
        (controller, loop, True) -> the in-motion model's response at the
        worst line at the least and largest angle of the record,
        ``{"frequency": w, "angles": (lo, hi), "gain_db": (.., ..),
        "phase_deg": (.., ..), "return_difference_db": |1 + L| of the model
        at w [dB]}`` (how much the loop varies along the record); where the
        estimate lies outside that range, also ``"small_probe"``: the
        ``amplitude`` [V] and ``gain_db`` at w of a second estimate with
        :data:`SMALL_PROBE` times the probe (amplitude dependence or not).
    wall_s : float
        Time of the study [s].
    """

    angle_deg: float
    amplitude: float
    controllers: tuple
    loops: tuple
    estimates: dict
    agreements: dict
    models: dict
    variation: dict
    wall_s: float


def _treatment(motion):
    return "in_motion" if motion else "at_rest"


def _band(est, band):
    return (est.frequencies >= band[0]) & (est.frequencies <= band[1])


def _reasons(est, *, band, tolerance, coherence_min, variation):
    """Why ``est`` does not agree with its model, each reason with its numbers."""
    inside = _band(est, band)
    if not inside.any():
        return (f"no excited line lies in {band[0]:g}-{band[1]:g} rad/s (lines "
                f"{est.frequencies.min():g}-{est.frequencies.max():g} rad/s)",)
    out = []
    w, coh = est.frequencies[inside], est.coherence[inside]
    dg, dp = np.abs(est.gain_error_db[inside]), np.abs(est.phase_error_deg[inside])
    low = coh <= coherence_min
    lo, hi = est.angle_range_deg
    span = est.window[1] - est.window[0]
    if low.any():
        k = int(np.argmin(coh))
        text = (f"{int(low.sum())} of {w.size} lines below coherence {coherence_min:g} "
                f"(least {coh[k]:.3g} at {w[k]:g} rad/s): ")
        if est.motion:
            text += (f"what is not periodic in the record, the loop varying as the erection "
                     f"passes {lo:.1f}-{hi:.1f} deg in {span:.1f} s")
        elif abs(est.drift) > 1e-5:
            text += f"the hold drifts by {est.drift:.2g} rad over the record"
        else:
            text += (f"the integrator's noise floor (the probe's share at the plant input "
                     f"peaks at {est.u_peak:.2g} V)")
        out.append(text)
    bad = ~low & ((dg > tolerance[0]) | (dp > tolerance[1]))
    if not bad.any():
        return tuple(out)
    k = int(np.flatnonzero(bad)[np.argmax((dg / tolerance[0] + dp / tolerance[1])[bad])])
    text = (f"{_lines(int(bad.sum()))} off by more than {tolerance[0]:g} dB or "
            f"{tolerance[1]:g} deg (worst {dg[k]:.2f} dB, {dp[k]:.1f} deg at {w[k]:g} "
            f"rad/s): ")
    ratio = est.rod_speed_peak / est.smoothing_widths["eps_v"]
    if est.motion and variation:
        (a0, a1), (g0, g1), (p0, p1) = (variation["angles"], variation["gain_db"],
                                        variation["phase_deg"])
        gc, pc = est.linear_gain_db[inside][k], est.linear_phase_deg[inside][k]
        text += (f"the estimate averages a time-varying loop over {lo:.1f}-{hi:.1f} deg; "
                 f"there the in-motion model reads {g0:.2f} and {g1:.2f} dB, {p0:.1f} and "
                 f"{p1:.1f} deg at {variation['frequency']:g} rad/s (at {a0:.1f} and "
                 f"{a1:.1f} deg), against {gc:.2f} dB, {pc:.1f} deg at {est.angle_deg:g} deg")
        g_est = est.gain_db[inside][k]
        if not min(g0, g1, gc) - tolerance[0] <= g_est <= max(g0, g1, gc) + tolerance[0]:
            text += (f"; the estimate's {g_est:.2f} dB lies outside that range, so the "
                     f"variation of the frozen-time model alone does not explain this line")
            text += _beyond_variation(est, variation, tolerance, gc, k, inside)
    elif ratio > 0.1:
        text += (f"the rods reach {est.rod_speed_peak:.3g} m/s = {ratio:.2f} eps_v, where "
                 f"the smoothed Coulomb friction (a relay of width eps_v) leaves its slope "
                 f"at v = 0 (amplitude dependence of the relay)")
    else:
        text += (f"not explained by the friction (rods at {ratio:.2g} eps_v) nor by a drift "
                 f"({est.drift:.2g} rad over the record)")
    out.append(text)
    return tuple(out)


def _beyond_variation(est, variation, tolerance, g_model, k, inside):
    """Why a motion line lies outside the range of the frozen-time models, from the numbers
    of the smaller probe (``variation["small_probe"]``) and the model's |1 + L|."""
    probe = variation.get("small_probe")
    if probe is None:
        return " (unexplained here)"
    g_est, w = est.gain_db[inside][k], variation["frequency"]
    g_small = probe["gain_db"]
    amp = f"{1e3 * probe['amplitude']:.3g} mV"
    if abs(g_small - g_est) > tolerance[0]:
        return (f"; with a {amp} probe the line reads {g_small:.2f} dB against "
                f"{g_est:.2f} dB at {1e3 * est.amplitude:.3g} mV: amplitude dependence, "
                f"a relay or a valve switching within the probe's reach")
    rd = variation["return_difference_db"]
    return (f"; it is not amplitude dependence (with a {amp} probe the line reads "
            f"{g_small:.2f} dB), and the model is taken at the passage's own operating "
            f"point (pressures and charge state of the steady motion); at {w:g} rad/s "
            f"|1 + L| of the model is {rd:.1f} dB, so the probe reaches the plant input "
            f"{rd:.0f} dB below the injection (the model's |L| there {g_model:.2f} dB), and "
            f"at that level "
            f"the estimate reads the motion along the record, which a frozen-time model "
            f"leaves out: the linear model cannot be checked there by this estimate")


def _lines(n):
    return f"{n} coherent line{'' if n == 1 else 's'}"


def agreement(est, *, band=BAND, tolerance=TOLERANCE, coherence_min=COHERENCE_MIN,
              variation=None):
    """Judge one estimate against the linear model it is compared with.

    Parameters
    ----------
    est : FrequencyResponseEstimate
    band : tuple of float
        Frequencies judged [rad/s].
    tolerance : tuple of float
        Largest gain [dB] and phase [deg] difference of an agreeing line.
    coherence_min : float
        A line is judged when its coherence exceeds this [-].
    variation : dict, optional
        The in-motion model at the record's ends (:class:`FrequencyEstimates`),
        quoted when a motion estimate disagrees.

    Returns
    -------
    Agreement
    """
    inside = _band(est, band)
    coh = est.coherence[inside]
    good = coh > coherence_min
    dg, dp = np.abs(est.gain_error_db[inside]), np.abs(est.phase_error_deg[inside])
    if good.any():
        score = np.where(good, dg / tolerance[0] + dp / tolerance[1], -np.inf)
        worst = float(est.frequencies[inside][int(np.argmax(score))])
        max_dg, max_dp = float(dg[good].max()), float(dp[good].max())
    else:
        worst = float(est.frequencies[inside][int(np.argmin(coh))]) if coh.size else math.nan
        max_dg = max_dp = math.nan
    agrees = bool(coh.size and good.all() and max_dg <= tolerance[0]
                  and max_dp <= tolerance[1])
    reasons = () if agrees else _reasons(est, band=band, tolerance=tolerance,
                                         coherence_min=coherence_min, variation=variation)
    return Agreement(controller=est.controller, loop=est.loop, motion=est.motion,
                     treatment=_treatment(est.motion), band_lines=int(coh.size),
                     coherent_lines=int(good.sum()), max_gain_error_db=max_dg,
                     max_phase_error_deg=max_dp, worst_frequency=worst, agrees=agrees,
                     reasons=reasons)


def _variation(controller, est, w, params, gains, small=None):
    """The in-motion model at the record's least and largest angle, at line ``w``; its
    |1 + L| there at the record's centre [dB]; and, given ``small`` (an estimate with a
    smaller probe), that estimate's gain at ``w`` [dB]."""
    lo, hi = est.angle_range_deg
    curves = bode_data(controller, [lo, hi], params, loops=(est.loop,), omega=np.array([w]),
                       gains=gains, treatment="in_motion").curves
    H = [c[0][0] for c in curves]
    line = int(np.argmin(np.abs(est.frequencies - w)))
    out = {"frequency": float(w), "angles": (float(lo), float(hi)),
           "gain_db": tuple(float(20.0 * np.log10(abs(h))) for h in H),
           "phase_deg": tuple(float(np.degrees(np.angle(h))) for h in H),
           "return_difference_db": float(20.0 * np.log10(abs(1.0 + est.linear_response[line])))}
    if small is not None:
        out["small_probe"] = {"amplitude": float(small.amplitude),
                              "gain_db": float(small.gain_db[line])}
    return out


#: The smaller probe of a motion estimate that the frozen-time models do not explain,
#: as a fraction of the study's amplitude [-] (2 mV at the default 10 mV).
SMALL_PROBE = 0.2


#: Dense grid of the figures' model lines [rad/s].
_MODEL_OMEGA = np.logspace(-0.5, 3.3, 400)


def frequency_estimates_study(controllers, params, *, gains, angle_deg=FREST_ANGLE,
                              loops=FREST_LOOPS, amplitude=FREST_AMPLITUDE, progress=None):
    """Estimate every loop of every controller at the hold and in motion, once.

    Parameters
    ----------
    controllers : sequence of str or Controller
        Names of :data:`erectctl.CONTROLLER_NAMES` or users'
        :class:`erectctl.Controller` objects (kept under their names).
    params : Parameters
    gains : dict
        Controller name -> its gains (None: the paper's; None for a
        Controller object, which carries its own parameters).
    angle_deg : float
        Angle of the hold and of the motion record's centre [deg].
    loops : sequence of str
        Loops of :data:`erectctl.analysis.LOOPS`.
    amplitude : float
        Peak of the injection [V].
    progress : callable, optional
        Called with one line of text after each estimate.

    Returns
    -------
    FrequencyEstimates
    """
    start = time.perf_counter()
    estimates, agreements, models, variation = {}, {}, {}, {}
    names = []
    for ctrl in controllers:
        name = controller_name(ctrl)
        names.append(name)
        g = gains.get(name)
        for motion in SETTINGS:
            models[(name, motion)] = bode_data(ctrl, [angle_deg], params, loops=tuple(loops),
                                               omega=_MODEL_OMEGA, gains=g,
                                               treatment=_treatment(motion))
            for loop in loops:
                key = (name, loop, motion)
                est = estimate_frequency_response(
                    ctrl, angle=math.radians(angle_deg), loop=loop, motion=motion,
                    amplitude=amplitude, coherence_min=COHERENCE_MIN, params=params, gains=g)
                estimates[key] = est
                first = agreement(est)
                if motion and not first.agrees and math.isfinite(first.worst_frequency):
                    variation[key] = _variation(ctrl, est, first.worst_frequency, params, g)
                    first = agreement(est, variation=variation[key])
                    if "(unexplained here)" in " ".join(first.reasons):
                        small = estimate_frequency_response(
                            ctrl, angle=math.radians(angle_deg), loop=loop, motion=motion,
                            amplitude=SMALL_PROBE * amplitude, coherence_min=COHERENCE_MIN,
                            params=params, gains=g)
                        variation[key] = _variation(ctrl, est, first.worst_frequency,
                                                    params, g, small=small)
                        first = agreement(est, variation=variation[key])
                agreements[key] = first
                if progress is not None:
                    where = "in motion" if motion else "at the hold"
                    progress(f"frequency response of {name} at {loop}, {where}, estimated in "
                             f"{est.wall_time:.1f} s")
    return FrequencyEstimates(angle_deg=float(angle_deg), amplitude=float(amplitude),
                              controllers=tuple(names), loops=tuple(loops),
                              estimates=estimates, agreements=agreements, models=models,
                              variation=variation, wall_s=time.perf_counter() - start)


def _setting(motion):
    return "in motion (case-1 reference)" if motion else "at the hold"


def validation_statement(study):
    """The verdict of issue 19's validation, computed from the study's numbers.

    One sentence per controller of :data:`VALIDATED` in the study (at the
    hold, every loop), then one per other estimate that disagrees, each with
    its reasons.
    """
    lo, hi = BAND
    crit = (f"within {TOLERANCE[0]:g} dB and {TOLERANCE[1]:g} deg wherever the coherence "
            f"exceeds {COHERENCE_MIN:g}, from {lo:g} to {hi:g} rad/s")
    parts = []
    for name in VALIDATED:
        if name not in study.controllers:
            continue
        for loop in study.loops:
            a = study.agreements[(name, loop, False)]
            head = (f"{name}, {loop} loop, at the {study.angle_deg:g} deg hold, "
                    f"{1e3 * study.amplitude:g} mV")
            if a.agrees:
                parts.append(f"{head}: **agrees** with the at-rest model {crit} (all "
                             f"{a.band_lines} lines coherent; largest differences "
                             f"{a.max_gain_error_db:.2g} dB, {a.max_phase_error_deg:.2g} "
                             f"deg).")
            else:
                parts.append(f"{head}: **does not agree** with the at-rest model {crit}: "
                             + "; ".join(a.reasons) + ".")
    missing = [n for n in VALIDATED if n not in study.controllers]
    if missing:
        parts.append(f"Not in this report, so not validated here: {', '.join(missing)}.")
    for key, a in study.agreements.items():
        if a.agrees or (key[0] in VALIDATED and not key[2]):
            continue
        parts.append(f"{a.controller}, {a.loop} loop, {_setting(a.motion)}, against the "
                     f"{a.treatment} model: does not agree; " + "; ".join(a.reasons) + ".")
    return parts


def _coherent(est):
    return est.coherence > COHERENCE_MIN


def _aligned_phase(est, omega, phase_line):
    """The estimate's phase [deg] shifted by whole turns onto an unwrapped model line."""
    model = np.interp(np.log(est.frequencies), np.log(omega), phase_line)
    return est.phase_deg + 360.0 * np.round((model - est.phase_deg) / 360.0)


def overlay_estimates(fig, data, estimates, *, label):
    """Mark the coherent lines of estimates on a Bode figure of the linear model.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        A figure of :func:`erectctl.figures.bode_figure` (its first 2 n axes
        are the magnitude row, then the phase row, of the n panels of
        ``data``).
    data : BodeData
        The data the figure was drawn from.
    estimates : dict
        Loop name -> FrequencyResponseEstimate; panels ``"L at LOOP"`` of
        ``data`` get the estimate of LOOP, where the coherence exceeds
        :data:`COHERENCE_MIN`, its phase put on the unwrapped line of the
        nearest angle.
    label : str
        Legend entry of the markers.
    """
    n = len(data.panels)
    for j, panel in enumerate(data.panels):
        est = estimates.get(panel.removeprefix("L at "))
        if est is None:
            continue
        i = int(np.argmin([abs(a - est.angle_deg) for a in data.angles]))
        line = np.degrees(np.unwrap(np.angle(data.curves[i][j])))
        ok = _coherent(est)
        ax_g, ax_p = fig.axes[j], fig.axes[n + j]
        ax_g.plot(est.frequencies[ok], est.gain_db[ok], "o", mfc="none", mec="k", ms=6,
                  mew=1.3, label=label if j == 0 else None)
        ax_p.plot(est.frequencies[ok], _aligned_phase(est, data.omega, line)[ok], "o",
                  mfc="none", mec="k", ms=6, mew=1.3)
    fig.axes[0].legend(fontsize="small")


_STYLE = {False: ("C0", "o", "at-rest model", "estimate at the hold"),
          True: ("C3", "s", "in-motion model", "estimate in motion")}


def _comparison_figure(study, name):
    """Both models at the angle (lines) and both estimates (markers) of one controller."""
    loops = study.loops
    fig = agg_figure(figsize=(5.5 * len(loops), 7.0))
    axes = np.atleast_2d(fig.subplots(2, len(loops), sharex=True, squeeze=False))
    for motion in SETTINGS:
        color, marker, model_label, est_label = _STYLE[motion]
        data = study.models[(name, motion)]
        for j, loop in enumerate(loops):
            h = data.curves[0][j]
            line = np.degrees(np.unwrap(np.angle(h)))
            axes[0, j].semilogx(data.omega, 20.0 * np.log10(np.abs(h)), color=color,
                                label=model_label)
            axes[1, j].semilogx(data.omega, line, color=color)
            est = study.estimates[(name, loop, motion)]
            ok = _coherent(est)
            phase = _aligned_phase(est, data.omega, line)
            axes[0, j].plot(est.frequencies[ok], est.gain_db[ok], marker, color=color,
                            ms=5, label=f"{est_label} (coherence > {COHERENCE_MIN:g})")
            axes[1, j].plot(est.frequencies[ok], phase[ok], marker, color=color, ms=5)
            axes[0, j].plot(est.frequencies[~ok], est.gain_db[~ok], marker, mfc="none",
                            mec=color, ms=5, alpha=0.5,
                            label=f"{est_label}, coherence <= {COHERENCE_MIN:g}")
            axes[1, j].plot(est.frequencies[~ok], phase[~ok], marker, mfc="none", mec=color,
                            ms=5, alpha=0.5)
    for j, loop in enumerate(loops):
        axes[0, j].set_title(f"L at {loop}")
        axes[0, j].set_ylabel("magnitude [dB]")
        axes[1, j].set_ylabel("phase [deg]")
        axes[1, j].set_xlabel("frequency [rad/s]")
        axes[0, j].axhline(0.0, color="k", lw=0.6)
        axes[1, j].axhline(-180.0, color="k", lw=0.6)
        for ax in axes[:, j]:
            ax.grid(True, which="both", alpha=0.3)
            ax.axvspan(*BAND, color="0.9", zorder=0)
    axes[0, 0].legend(fontsize="x-small")
    fig.suptitle(f"{name} at {study.angle_deg:g} deg: L measured on the nonlinear loop "
                 f"({1e3 * study.amplitude:g} mV multisine) against the linear models "
                 f"(grey: the validation band)")
    return fig


def _margin_cells(m):
    return [_g(m["gain_margin_db"], 3), _g(m["phase_margin_deg"], 3),
            _g(m["gain_crossover"], 4)]


def _margin_rows(study):
    rows = []
    for name in study.controllers:
        for motion in SETTINGS:
            for loop in study.loops:
                est = study.estimates[(name, loop, motion)]
                a = study.agreements[(name, loop, motion)]
                rows.append([name, _setting(motion), loop, a.treatment,
                             f"{int(est.margins['lines'])} of {est.frequencies.size}"]
                            + _margin_cells(est.margins)
                            + _margin_cells(est.linear_margins_on_lines)
                            + _margin_cells(est.linear_margins)
                            + [f"{a.coherent_lines} of {a.band_lines}",
                               _g(a.max_gain_error_db, 2), _g(a.max_phase_error_deg, 2),
                               "yes" if a.agrees else "**no**"])
    return rows


def write_estimates_section(doc, study):
    """Write Section 2b from ``study`` (:func:`frequency_estimates_study`)."""
    doc.h(2, "2b. The loops measured on the nonlinear closed loop")
    doc.p(f"`erectctl.analysis.estimate_frequency_response` (docs/frest.md): a "
          f"{1e3 * study.amplitude:g} mV random-phase multisine on odd harmonics is added at "
          f"the loop's break point in the compiled closed loop, and L(jw) = -C/U is read from "
          f"the cross spectra with the injection; the same loop without the probe is "
          f"subtracted.  At the {study.angle_deg:g} deg hold the estimate is compared with "
          f"the *at_rest* linear model (the rods stay inside the friction's smoothing "
          f"width); in motion along the case-1 reference, the record centred on "
          f"{study.angle_deg:g} deg, with the *in_motion* model at that angle.  Markers "
          f"only where the coherence exceeds {COHERENCE_MIN:g} (hollow: below); the "
          f"in-motion estimates are also marked on the Bode figures of Section 2.  The "
          f"plant's figure has none: the estimate measures loops.  {len(study.estimates)} "
          f"estimates in {study.wall_s:.0f} s, each computed once for the figures, the table "
          f"and the verdict.")
    for name in study.controllers:
        doc.figure(f"frest_{slug(name)}", _comparison_figure(study, name),
                   f"{name}: estimated L at the {study.angle_deg:g} deg hold (circles, "
                   f"against the at_rest model) and in motion (squares, against the "
                   f"in_motion model).")
    doc.table(["controller", "setting", "loop", "model", "lines in margins",
               "GM est [dB]", "PM est [deg]", "w_gc est [rad/s]",
               "GM lin, lines [dB]", "PM lin, lines [deg]", "w_gc lin, lines [rad/s]",
               "GM lin [dB]", "PM lin [deg]", "w_gc lin [rad/s]",
               f"coherent in {BAND[0]:g}-{BAND[1]:g} rad/s", "max |dG| [dB]",
               "max |dP| [deg]", "agrees"],
              _margin_rows(study),
              f"Margins of the estimate (from the lines with coherence >= {COHERENCE_MIN:g}) "
              f"against the linear model named in `model`: read on the same lines and the "
              f"same way (lin, lines) and by `erectctl.analysis.margins` on its dense grid "
              f"(lin).  GM inf: no phase crossover; negative: the gain may only drop; '-': "
              f"the crossover is not among the coherent lines.  Last columns: the "
              f"validation criterion (within {TOLERANCE[0]:g} dB and {TOLERANCE[1]:g} deg).")
    doc.h(3, "Validation")
    for text in validation_statement(study):
        doc.p(text)
