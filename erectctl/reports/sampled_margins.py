"""Section 3b of the frequency-domain report: the sampled-data loop.

:func:`sampled_margins_study` computes every number of the section into a
:class:`SampledMargins` (discrete-time margins at :data:`SAMPLE_TIMES` with
:func:`erectctl.model.sensors.realistic_sensors` and a computation delay of
:data:`DELAY_FRACTION` T, the sample time at which each loop loses
stability, the sensor noise on the commands, the costs of hold, delay and
rate estimate one by one, the rate filter's trade-off);
:func:`sampled_verdict` is the one place its numbers become prose, and
:func:`write_sampled_section` writes the section into a
:class:`~erectctl.reports.document.Document`.

Layer: reports.  Imports the analysis layer and the adapters (figures).
"""

import math
import time
from dataclasses import dataclass

from .. import analysis as an
from ..analysis.frequency import controller_name
from ..figures import sampled_margins_figure
from ..model.sensors import MEASUREMENT_UNITS, SENSOR_FIELDS, Sensors, realistic_sensors
from .format import format_number as _g
from .format import hz, ms, yes

__all__ = ["SampledMargins", "sampled_margins_study", "sampled_verdict",
           "write_sampled_section", "summary_row", "margin_at", "SAMPLE_TIMES",
           "DELAY_FRACTION", "RATE_FILTERS", "STABILITY_SEARCH"]

#: Sample times of the sampled-data margins [s] (1 kHz and 500 Hz).
SAMPLE_TIMES = (1e-3, 2e-3)
#: Computation delay of the sampled-data margins as a fraction of T: the
#: command is applied half a period after the sample (docs/model.md).
DELAY_FRACTION = 0.5
#: Time constants of the rate-filter trade-off [s].
RATE_FILTERS = (1e-3, 2e-3, 5e-3, 10e-3)
#: Range of the search for the sample time at which a loop loses stability [s]
#: (from the report's shortest sample time up).
STABILITY_SEARCH = (1e-3, 0.1)


@dataclass(frozen=True, eq=False)
class SampledMargins:
    """The numbers of Section 3b.

    Attributes
    ----------
    controllers : tuple of str
    angles : tuple of float
        The holds [deg].
    times : tuple of float
        The sample times [s] (:data:`SAMPLE_TIMES`).
    delay_fraction : float
        Computation delay / T [-].
    sensors : Sensors
        The realistic sensors of the sampled loops.
    continuous, sampled : dict
        Controller -> margins rows of the continuous loop and of the sampled
        loops at every sample time (:func:`erectctl.analysis.discrete_margins_table`).
    limits : dict
        Controller -> :func:`erectctl.analysis.stability_limit` at each hold
        with the realistic sensors and delay; ``"<controller> ideal"`` -> with a
        rate sensor and no delay.
    noise : dict
        Controller -> :func:`erectctl.analysis.measurement_noise` at each hold
        at the shortest sample time.
    tradeoff_angle : float
        The hold of the step-by-step costs and of the rate-filter trade-off [deg].
    steps : tuple of str
        Labels of the step-by-step costs.
    step_pm : dict
        (controller, T) -> common-mode phase margins [deg] with a rate sensor
        and no delay, with a rate sensor and the delay.
    filters : tuple of tuple
        (controller, rate filter [s], common margins dict, noise dict) at
        :data:`RATE_FILTERS`.
    """

    controllers: tuple
    angles: tuple
    times: tuple
    delay_fraction: float
    sensors: object
    continuous: dict
    sampled: dict
    limits: dict
    noise: dict
    tradeoff_angle: float
    steps: tuple
    step_pm: dict
    filters: tuple

    def at(self, name, T):
        """The sampled margins rows of ``name`` at sample time ``T``."""
        return [r for r in self.sampled[name] if r["sample_time"] == T]

    def first_limit(self, key):
        """The hold whose loop loses stability at the shortest sample time (``limits[key]``)."""
        return min(self.limits[key], key=lambda m: m["sample_time"])


def margin_at(rows, deg, loop):
    """The margins row of ``loop`` at the hold ``deg`` [deg]."""
    return next(r for r in rows if r["angle_deg"] == deg and r["loop"] == loop)


def _tradeoff_angle(angles):
    return min(angles, key=lambda a: abs(a - 30.0))


def _limits(ctrl, angles, frac, sensors, params, gains):
    name = controller_name(ctrl)
    limits = {}
    for key, f, sens in ((name, frac, sensors), (name + " ideal", 0.0, Sensors())):
        limits[key] = [dict(an.stability_limit(math.radians(a), ctrl, f, sensors=sens,
                                               params=params, t_min=STABILITY_SEARCH[0],
                                               t_max=STABILITY_SEARCH[1], per_decade=6,
                                               gains=gains),
                            angle_deg=a)
                       for a in angles]
    return limits


def _filter_sensors(sensors, tf):
    return Sensors(**{k: getattr(sensors, k) for k in ("theta", "P_Z1", "P_F1", "P_Z2",
                                                       "P_F2", "xp1", "xp2")},
                   theta_dot=None, rate_filter=tf)


def sampled_margins_study(angles, controllers, params, *, continuous, gains, progress=None):
    """Compute Section 3b.

    Parameters
    ----------
    angles : sequence of float
        The holds [deg] (each with an operating point).
    controllers : sequence of str or Controller
        Paper controllers by name or users' :class:`erectctl.Controller`
        objects (kept under their names).
    params : Parameters
        The plant.
    continuous : dict
        Controller name -> margins rows of the continuous loop (Section 3).
    gains : dict
        Controller name -> its gains (None: the paper's, or a Controller's own).
    progress : callable, optional
        Called with one line of text per controller.

    Returns
    -------
    SampledMargins
    """
    sensors = realistic_sensors()
    frac = DELAY_FRACTION
    times = tuple(SAMPLE_TIMES)
    sampled, limits, noise = {}, {}, {}
    names = tuple(controller_name(c) for c in controllers)
    for ctrl, name in zip(controllers, names):
        t0 = time.perf_counter()
        g = gains[name]
        sampled[name] = an.discrete_margins_table(angles, ctrl, times, delay=lambda T: frac * T,
                                                  sensors=sensors, params=params,
                                                  as_frame=False, gains=g)
        limits.update(_limits(ctrl, angles, frac, sensors, params, g))
        noise[name] = [dict(an.measurement_noise(math.radians(a), ctrl, times[0],
                                                 delay=frac * times[0], sensors=sensors,
                                                 params=params, gains=g),
                            angle_deg=a) for a in angles]
        if progress is not None:
            progress(f"sampled-data margins of {name} at {len(angles)} angles in "
                     f"{time.perf_counter() - t0:.1f} s")
    deg = _tradeoff_angle(angles)
    th = math.radians(deg)
    steps = ("rate sensor, tau = 0", f"rate sensor, tau = {frac:g} T",
             f"realistic (rate estimate), tau = {frac:g} T")
    step_pm = {}
    for ctrl, name in zip(controllers, names):
        for T in times:
            step_pm[name, T] = [
                an.discrete_margins(th, ctrl, T, delay=f * T, sensors=Sensors(), params=params,
                                    loops=("common",),
                                    gains=gains[name])["loops"]["common"]["phase_margin_deg"]
                for f in (0.0, frac)]
    filters = []
    for ctrl, name in zip(controllers, names):
        for tf in RATE_FILTERS:
            sens = _filter_sensors(sensors, tf)
            T = times[0]
            m = an.discrete_margins(th, ctrl, T, delay=frac * T, sensors=sens, params=params,
                                    loops=("common",),
                                    gains=gains[name])
            n = an.measurement_noise(th, ctrl, T, delay=frac * T, sensors=sens, params=params,
                                     gains=gains[name])
            filters.append((name, tf, m["loops"]["common"], n))
    return SampledMargins(controllers=names, angles=tuple(angles), times=times,
                          delay_fraction=frac, sensors=sensors,
                          continuous={n: continuous[n] for n in names}, sampled=sampled,
                          limits=limits, noise=noise, tradeoff_angle=deg, steps=steps,
                          step_pm=step_pm, filters=tuple(filters))


# ---------------------------------------------------------------------------
# The summary row: what sampling costs and where it breaks first
# ---------------------------------------------------------------------------

def _worst_cell(rows):
    worst = min(rows, key=lambda r: r["disk_margin"])
    return f"{_g(worst['disk_margin'], 3)} ({worst['loop']}, {worst['angle_deg']:g} deg)"


def _loss_cell(cont, rows):
    pairs = [(r0, margin_at(rows, r0["angle_deg"], r0["loop"])) for r0 in cont]
    bad = sorted({r["angle_deg"] for _r0, r in pairs if not r["closed_loop_stable"]})
    loss = [(r0["phase_margin_deg"] - r["phase_margin_deg"], r0) for r0, r in pairs
            if r["closed_loop_stable"]]
    loss = [x for x in loss if math.isfinite(x[0])]
    cell = []
    if loss:
        big, r0 = max(loss, key=lambda x: x[0])
        cell.append(f"{_g(big, 3)} ({r0['loop']}, {r0['angle_deg']:g} deg)")
    if bad:
        cell.append("unstable at " + ", ".join(f"{a:g}" for a in bad) + " deg")
    return "; ".join(cell) or "-"


def _limit_cell(lim):
    if not lim["stable_at_t_min"]:
        return f"<= {ms(lim['sample_time'])} ({lim['angle_deg']:g} deg)"
    where = ("" if math.isinf(lim["sample_time"])
             else f" ({lim['angle_deg']:g} deg, mode {_g(lim['mode_frequency'], 3)} rad/s)")
    return ms(lim["sample_time"]) + where


def _noise_cell(noise):
    quiet = [m for m in noise if m["closed_loop_stable"]]
    if not quiet:
        return "- (unstable)"
    loud = max(quiet, key=lambda m: max(m["u_rms"]))
    return f"{_g(max(loud['u_rms']), 3)} ({loud['angle_deg']:g} deg)"


def summary_row(study, name):
    """The cells of ``name`` in the table of what sampling costs."""
    return ([name, _worst_cell(study.continuous[name])]
            + [_worst_cell(study.at(name, T)) for T in study.times]
            + [_loss_cell(study.continuous[name], study.at(name, T)) for T in study.times]
            + [_limit_cell(study.first_limit(name)),
               _limit_cell(study.first_limit(name + " ideal")),
               _noise_cell(study.noise[name])])


# ---------------------------------------------------------------------------
# The verdict: what the numbers say
# ---------------------------------------------------------------------------

def _pm_drop_text(study):
    T1 = study.times[0]
    parts = []
    for name in study.controllers:
        common = [(margin_at(study.continuous[name], r["angle_deg"], "common")
                   ["phase_margin_deg"] - r["phase_margin_deg"])
                  for r in study.at(name, T1)
                  if r["loop"] == "common" and r["closed_loop_stable"]]
        common = [x for x in common if math.isfinite(x)]
        if common:
            lo, hi = _g(min(common), 3), _g(max(common), 3)
            parts.append(f"{name} {lo} deg" if lo == hi else f"{name} {lo} to {hi} deg")
    if not parts:
        return ""
    return (f"At {hz(T1)} with the realistic sensors the common-mode phase margin drops by "
            + ", ".join(parts) + " over the holds where the sampled loop is stable.  ")


def _limit_text(study):
    lim, name = min(((study.first_limit(n), n) for n in study.controllers),
                    key=lambda x: x[0]["sample_time"])
    if math.isinf(lim["sample_time"]):
        return f"No loop loses stability for T up to {STABILITY_SEARCH[1] * 1e3:g} ms."
    if not lim["stable_at_t_min"]:
        return (f"{name} is unstable already at T = {ms(lim['sample_time'])} ms at the "
                f"{lim['angle_deg']:g} deg hold.")
    ideal = study.first_limit(name + " ideal")
    wc = margin_at(study.continuous[name], lim["angle_deg"], "common")["gain_crossover"]
    return (f"As T grows, {name} breaks first: at the {lim['angle_deg']:g} deg hold "
            f"its sampled loop is unstable from T = {ms(lim['sample_time'])} ms "
            f"({hz(lim['sample_time'])}; the eigenvalue leaving the unit circle "
            f"oscillates at {_g(lim['mode_frequency'], 3)} rad/s, the continuous "
            f"common-mode crossover there is {_g(wc, 3)} rad/s), against "
            f"{ms(ideal['sample_time'])} ms with a rate sensor and no delay.")


def _unstable_text(study):
    unstable = [(n, T) for n in study.controllers for T in study.times
                if any(not r["closed_loop_stable"] for r in study.at(n, T))]
    if unstable:
        return "  Unstable sampled loops: " + ", ".join(f"{n} at {hz(T)}"
                                                       for n, T in unstable) + "."
    return (f"  Every sampled loop at {' and '.join(hz(T) for T in study.times)} is "
            "stable at every hold.")


def sampled_verdict(study):
    """One paragraph of what the numbers of Section 3b say."""
    return (_pm_drop_text(study) + _limit_text(study) + _unstable_text(study)
            + "  These are margins at rest: at a hold the smoothed Coulomb friction acts as "
            "a strong viscous damping and the network sees the held reference; a sampled "
            "run along the erection can lose stability where no hold does (docs/model.md, "
            "Section 14).")


# ---------------------------------------------------------------------------
# Writer
# ---------------------------------------------------------------------------

_INTRO = (
    "The controller as a digital one (`simulate(..., sample_time=T, delay=tau)`): it "
    "reads its measurements at t_k = k T, steps its states by forward Euler, and its "
    "command is held from t_k + tau to t_{{k+1}} + tau, here with tau = {frac:g} T.  "
    "Its linear model (`erectctl.analysis.sampled_loop`, docs/model.md): the plant "
    "and the controller linearized separately at the hold, at rest (the Coulomb and sign "
    "slopes at zero velocity; 'continuous' below is Section 3's at_rest model), the "
    "plant sampled exactly "
    "with the zero-order hold and the delay (modified z-transform), the controller by "
    "forward Euler and, with no rate sensor, the encoder's filtered difference "
    "(1 - a)/T (1 - 1/z)/(1 - a/z), a = exp(-T / rate_filter), in front of its "
    "theta_dot input.  Margins as in Section 3 on the unit circle z = exp(j w T) up "
    "to the Nyquist frequency pi/T; a discrete loop's response is real at pi/T, so "
    "every loop has a finite gain margin there (it grows by 6 dB per halving of T).  "
    "The sensors are `erectctl.model.sensors.realistic_sensors()` (below; sources in "
    "docs/model.md).  Their noise, bias and quantization do not enter a linear model "
    "(a quantizer has no slope, a bias shifts the hold, noise is an input): only "
    "the missing rate sensor, i.e. the rate estimate, changes the margins; the "
    "noise is carried to the commands separately at the end of this section.")


def _sensor_rows(sensors):
    rows = []
    for name, unit in zip(SENSOR_FIELDS, MEASUREMENT_UNITS):
        sn = getattr(sensors, name)
        if sn is None:
            rows.append([name, "-", "-", "-", f"no rate sensor: filtered encoder difference, "
                                              f"low-pass {sensors.rate_filter * 1e3:g} ms"])
        else:
            rows.append([name, unit, _g(sn.resolution), _g(sn.noise_sd), _g(sn.bias)])
    return rows


def _write_controller_margins(doc, study, name):
    times, frac = study.times, study.delay_fraction
    at = {T: study.at(name, T) for T in times}
    doc.h(3, f"{name}: continuous, {' and '.join(hz(T) for T in times)}")
    body = []
    for r0 in study.continuous[name]:
        d = [margin_at(at[T], r0["angle_deg"], r0["loop"]) for T in times]
        body.append([f"{r0['angle_deg']:g}", r0["loop"]]
                    + [" / ".join(_g(r["phase_margin_deg"], 3) for r in [r0] + d)]
                    + [" / ".join(_g(r["disk_margin"], 3) for r in [r0] + d)]
                    + [" / ".join(_g(r["gain_margin_db"], 3) for r in d)]
                    + [" / ".join(_g(r["gain_crossover"], 3) for r in [r0] + d)]
                    + [" / ".join(yes(r["closed_loop_stable"]) for r in d)])
    lab = " / ".join(["cont"] + [hz(T) for T in times])
    labd = " / ".join(hz(T) for T in times)
    doc.table(["theta0 [deg]", "loop", f"PM [deg] {lab}", f"alpha [-] {lab}",
               f"GM [dB] {labd}", f"w_gc [rad/s] {lab}", f"CL stable {labd}"], body,
              f"{name}: margins of the continuous loop and of the sampled loops "
              f"(tau = {frac:g} T, realistic sensors).")


def _write_summary(doc, study):
    times, frac = study.times, study.delay_fraction
    doc.table(["controller", "smallest alpha, continuous"]
              + [f"smallest alpha, {hz(T)}" for T in times]
              + [f"largest PM loss [deg], {hz(T)}" for T in times]
              + [f"unstable from T [ms], realistic, tau = {frac:g} T",
                 "unstable from T [ms], rate sensor, tau = 0",
                 f"command noise RMS [V] at {hz(times[0])} (largest)"],
              [summary_row(study, name) for name in study.controllers],
              "What sampling costs: the weakest loop continuous and sampled, the largest "
              "loss of phase margin, the shortest sample time at which the closed loop has "
              "an eigenvalue outside the unit circle (search from "
              f"{STABILITY_SEARCH[0] * 1e3:g} to {STABILITY_SEARCH[1] * 1e3:g} ms; inf: "
              "stable throughout) with the frequency |arg z|/T of the escaping mode, "
              "and the largest RMS of the pump commands from the sensors' noise.")


def _write_steps(doc, study):
    deg, frac = study.tradeoff_angle, study.delay_fraction
    body = []
    for name in study.controllers:
        c = margin_at(study.continuous[name], deg, "common")
        for T in study.times:
            body.append([name, hz(T), _g(c["phase_margin_deg"], 3)]
                        + [_g(pm, 3) for pm in study.step_pm[name, T]]
                        + [_g(margin_at(study.at(name, T), deg, "common")["phase_margin_deg"],
                              3),
                           _g(math.degrees(c["gain_crossover"] * T * (0.5 + frac)), 3)])
    doc.table(["controller", "rate", "continuous"] + list(study.steps)
              + ["w_gc (T/2 + tau) [deg]"], body,
              f"Common-mode phase margin [deg] at {deg:g} deg, step by step: the hold and "
              f"Euler alone, then the delay, then the rate estimate in place of a rate "
              f"sensor; the last column is the first-order phase lag of hold and delay at "
              f"the continuous crossover.")


def _write_filters(doc, study):
    deg, frac = study.tradeoff_angle, study.delay_fraction
    used = study.sensors.rate_filter
    body = [[name, f"{tf * 1e3:g}" + (" (used)" if tf == used else ""),
             _g(common["phase_margin_deg"], 3), _g(common["disk_margin"], 3),
             ("- (reads no theta_dot)" if n["rate_estimate_rms"] is None
              else _g(n["rate_estimate_rms"], 3)),
             _g(max(n["u_rms"]), 3) if n["closed_loop_stable"] else "- (unstable)"]
            for name, tf, common, n in study.filters]
    doc.table(["controller", "rate filter [ms]", "common PM [deg]", "common alpha [-]",
               "rate estimate noise RMS [rad/s]", "command noise RMS [V]"], body,
              f"The rate estimate's low-pass at {deg:g} deg, {hz(study.times[0])}, "
              f"tau = {frac:g} T: "
              "margin against the encoder's quantization noise in the estimate and on the "
              "commands (white-noise model of the 17-bit encoder, linear small-signal "
              "propagation: an upper estimate where a smoothed term saturates).")


def write_sampled_section(doc, study):
    """Write Section 3b of ``study`` (:class:`SampledMargins`) into ``doc``."""
    frac = study.delay_fraction
    doc.h(2, "3b. Sampled-data control: discrete-time margins")
    doc.p(_INTRO.format(frac=frac))
    doc.table(["signal", "unit", "resolution", "noise sd", "bias"],
              _sensor_rows(study.sensors), "Realistic sensors of the sampled loop (SI units).")
    for name in study.controllers:
        _write_controller_margins(doc, study, name)
    _write_summary(doc, study)
    _write_steps(doc, study)
    _write_filters(doc, study)
    names = study.controllers
    doc.figure("sampled_margins", sampled_margins_figure(
        {"continuous": [r for n in names for r in study.continuous[n]]}
        | {f"{hz(T)}, tau = {frac:g} T": [r for n in names for r in study.at(n, T)]
           for T in study.times}),
        f"Smallest disk margin over the four loops and common-mode phase margin, continuous "
        f"and sampled (realistic sensors, tau = {frac:g} T), against the hold angle.")
    doc.p(sampled_verdict(study))
