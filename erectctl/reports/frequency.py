"""The frequency-domain design report: holds, Bode diagrams, margins, Lambda, validation.

:func:`build_frequency_report` gathers the linear analysis of
:mod:`erectctl.analysis` and the time-domain comparison of
:mod:`erectctl.reports` into one report, written twice from the same
content:

* ``OUT/frequency_domain.html`` -- one self-contained file, every figure
  embedded as a ``data:image/png;base64`` URI (it can be mailed or archived
  alone);
* ``OUT/frequency_domain.md`` -- the Markdown twin, whose figures are PNG
  files in ``OUT/frequency/``.

Sections:

1. holds at the erection angles (:func:`erectctl.analysis.operating_point`):
   stage, pressures [MPa], pump commands [V];
2. Bode diagrams by angle of the plant (u_c -> theta, u_d -> sync_error) and
   of each controller's loop broken at the plant input
   (:func:`erectctl.analysis.bode_data`), with the loop measured on the
   nonlinear closed loop in motion marked on them;
   2b. the loops measured on the nonlinear closed loop
   (:func:`erectctl.analysis.estimate_frequency_response`) at the hold and in
   motion at :data:`FREST_ANGLE`, against the at-rest and in-motion models,
   their margins against the linear ones and the validation verdict
   (:mod:`erectctl.reports.frequency_estimates`);
3. loop-at-a-time margins at u1, u2, common and differential mode
   (:func:`erectctl.analysis.margins_table`) and their plot against the angle
   (:func:`erectctl.analysis.plot_margins`);
   3b. the same margins of the sampled-data loop at :data:`SAMPLE_TIMES` (1 kHz,
   500 Hz) with :func:`erectctl.model.sensors.realistic_sensors` and a
   computation delay of :data:`DELAY_FRACTION` T
   (:func:`erectctl.analysis.discrete_margins_table`), what the hold, the
   delay and the rate estimate each cost, the rate filter's trade-off, the
   sample time at which each loop loses stability
   (:func:`erectctl.analysis.stability_limit`) and the sensor noise on the
   commands (:func:`erectctl.analysis.measurement_noise`);
   3c. the limit cycles the describing functions predict with the Coulomb
   friction and the pump saturation, beside the oscillation measured in the
   time-domain runs of Section 6 (:mod:`erectctl.reports.cycles`);
4. the matrix Lambda of Eq. 60 for the report's gains
   (:func:`erectctl.analysis.lyapunov_matrix`) and feasibility maps
   (:func:`erectctl.analysis.plot_feasibility`);
5. linear versus nonlinear plant: a common-mode step of
   :data:`VALIDATION_STEP` on both pumps at two holds, the linear model's
   response (:func:`control.forced_response`) against the nonlinear plant's
   (:func:`scipy.integrate.solve_ivp` on :func:`erectctl.model.dynamics.plant_rhs`);
6. the time-domain comparison of the controllers on both erection cases
   (:func:`erectctl.reports.run_case`, :func:`erectctl.reports.plot_errors`).

Every section that depends on the controllers' gains takes them from the
``gains`` of :func:`build_frequency_report` (``erectctl report --gains FILE``),
and the header says which gains were used.

A user's :class:`erectctl.Controller` (``erectctl report --controller
FILE.py:OBJ``) goes through every section that applies to it with its own
parameters: the Bode diagrams, the measured loops, the margins, the
sampled-data margins, the limit cycles and the runs; Section 4 says that
Lambda (the RISE controllers' condition) does not apply, and a controller
without a state at a hold is left out of Sections 2 to 3c with the reason
(:func:`linear_refusals`).

No model equation lives here; every number comes from the package.

Examples
--------
>>> from erectctl.reports.frequency import build_frequency_report
>>> paths = build_frequency_report("/tmp/rep", angles=(15, 60),
...                                controllers=("RISE-TAS",),
...                                include_time_domain=False)   # doctest: +SKIP
>>> paths.html.name                                             # doctest: +SKIP
'frequency_domain.html'
"""

import inspect
import math
import os
import pathlib
import time
from dataclasses import dataclass

import numpy as np

from .. import analysis as an
from .._io import OutputSet, check_output_dir
from .._validate import check_duration
from .._version import __version__
from ..analysis import (
    LAMBDA_GAINS,
    PAPER_LAMBDA_GAINS,
    bode_by_angle,
    bode_data,
    lyapunov_matrix,
    margins_table,
    operating_point,
    plot_feasibility,
    plot_margins,
)
from ..figures import agg_figure, bode_figure
from ..model.dynamics import OUTPUT_NAMES, STATE_NAMES, plant_outputs, plant_rhs
from ..model.parameters import resolve_parameters
from ..simulation.limits import T_FINAL_MAX
from .comparison_figures import plot_errors
from .document import Document, Figure, render_html, render_markdown
from .format import format_number as _g
from .format import slug as _slug
from .format import yes
from ..analysis.frequency import controller_name
from ..analysis.frest import FREST_OUTPUTS
from ..controllers.gainfile import GainSet
from ..controllers.gains import CONTROLLER_NAMES
from ..controllers.protocol import Controller
from ..controllers.reference import describe_controller
from ..errors import HoldStateError, OperatingPointError, ParameterError
from .cycles import section_limit_cycles
from .frequency_estimates import (FREST_ANGLE, frequency_estimates_study, overlay_estimates,
                                  write_estimates_section)
from .runs import PAPER_TABLE_NUMBERS, PAPER_TABLES, run_case
from .sampled_margins import (DELAY_FRACTION, RATE_FILTERS, SAMPLE_TIMES, STABILITY_SEARCH,
                              sampled_margins_study, write_sampled_section)

__all__ = ["build_frequency_report", "FrequencyReport", "linear_step_validation",
           "gain_differences", "linear_refusals", "user_controller_text",
           "StepValidation", "DEFAULT_ANGLES", "VALIDATION_ANGLES", "VALIDATION_STEP",
           "VALIDATION_HORIZON", "HTML_NAME", "MARKDOWN_NAME", "FIGURE_DIR", "SAMPLE_TIMES",
           "DELAY_FRACTION", "RATE_FILTERS", "STABILITY_SEARCH", "FREST_ANGLE"]

#: Erection angles of the report [deg].
DEFAULT_ANGLES = (5, 15, 30, 45, 60, 75, 85)
#: Holds of the linear-versus-nonlinear check [deg] (below and above the
#: stage change near 50.7 deg).
VALIDATION_ANGLES = (15.0, 70.0)
#: Common-mode step on both pump commands [V]: small enough to keep the stage
#: velocities far below the smoothing widths eps_f, eps_v, eps_sm ~ 1e-3 m/s
#: (see :func:`erectctl.analysis.linearize`, Notes).
VALIDATION_STEP = 2e-4
#: Horizon of the step responses [s].
VALIDATION_HORIZON = 1.0
#: File names inside the output directory.
HTML_NAME = "frequency_domain.html"
MARKDOWN_NAME = "frequency_domain.md"
FIGURE_DIR = "frequency"

_DPI = 100
_CASES = (1, 2)


# ---------------------------------------------------------------------------
# Linear versus nonlinear
# ---------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class StepValidation:
    """A step response of the linear model against the nonlinear plant at one hold.

    Attributes
    ----------
    angle_deg : float
        Erection angle of the hold [deg].
    step : float
        Step added to both pump commands at t = 0 [V].
    t : ndarray
        Time grid [s].
    outputs : tuple of str
        The compared outputs (names of :data:`erectctl.OUTPUT_NAMES`).
    linear, nonlinear : dict
        Output name -> deviation from the hold along ``t`` (SI units).
    mismatch : dict
        Output name -> max |nonlinear - linear| / max |linear| [-].
    max_stage_rate : float
        Largest |x_p_dot| of either cylinder in the nonlinear run [m/s].
    """

    angle_deg: float
    step: float
    t: np.ndarray
    outputs: tuple
    linear: dict
    nonlinear: dict
    mismatch: dict
    max_stage_rate: float


def linear_step_validation(angle_deg, step=VALIDATION_STEP, *, horizon=VALIDATION_HORIZON,
                           outputs=("theta", "P_Z1", "F1"), params=None, n_samples=201):
    """Compare the linear plant with the nonlinear one on a common-mode pump step.

    Both pump commands are raised by ``step`` at t = 0 from the hold of
    ``angle_deg``.  The linear response is :func:`control.forced_response`
    of :func:`erectctl.analysis.linearize`; the nonlinear one is
    :func:`scipy.integrate.solve_ivp` (LSODA, rtol 1e-7) on
    :func:`erectctl.model.dynamics.plant_rhs` with d = 0.

    Parameters
    ----------
    angle_deg : float
        Erection angle of the hold [deg], in (0, 90).
    step : float
        Step on u1 and on u2 [V].
    horizon : float
        Simulated time [s].
    outputs : sequence of str
        Outputs to compare (:data:`erectctl.OUTPUT_NAMES`).
    params : Parameters, optional
        The plant's parameters.
    n_samples : int
        Points of the time grid.

    Returns
    -------
    StepValidation

    Raises
    ------
    OperatingPointError
        If there is no hold at ``angle_deg``.
    RuntimeError
        If the nonlinear integration fails.
    """
    import control
    from scipy.integrate import solve_ivp

    unknown = [n for n in outputs if n not in OUTPUT_NAMES]
    if unknown:
        raise ParameterError(f"unknown output(s) {unknown}; choose from {list(OUTPUT_NAMES)}")
    if not (math.isfinite(horizon) and horizon > 0.0):
        raise ParameterError(f"horizon = {horizon!r} must be a positive number [s]")
    params = resolve_parameters(params)
    p = params.packed()
    op = an.operating_point(math.radians(float(angle_deg)), params)
    x0 = np.array(op.x)
    u = op.u + step
    T = np.linspace(0.0, horizon, n_samples)
    atol = np.array([1e-4 if n.startswith("P_") else 1e-12 for n in STATE_NAMES])
    sol = solve_ivp(lambda t, z: plant_rhs(t, x0 + z, u[0], u[1], 0.0, p), (0.0, horizon),
                    np.zeros(len(STATE_NAMES)), method="LSODA", t_eval=T, rtol=1e-7,
                    atol=atol)
    if not sol.success:
        raise RuntimeError(f"nonlinear step at {angle_deg:g} deg failed: {sol.message}")
    y_nl = np.array([plant_outputs(x0 + z, p) for z in sol.y.T]).T - np.array(op.y)[:, None]
    U = np.vstack([np.full((2, T.size), step), np.zeros((1, T.size))])
    y_lin = control.forced_response(an.linearize(op.theta0, params=params), T, U).outputs
    lin, nl, mis = {}, {}, {}
    for name in outputs:
        i = OUTPUT_NAMES.index(name)
        lin[name], nl[name] = y_lin[i], y_nl[i]
        peak = float(np.max(np.abs(y_lin[i])))
        mis[name] = float(np.max(np.abs(y_nl[i] - y_lin[i])) / peak) if peak > 0 else math.inf
    rate = max(float(np.max(np.abs(y_nl[OUTPUT_NAMES.index(n)]))) for n in ("xp1_dot",
                                                                              "xp2_dot"))
    return StepValidation(angle_deg=float(angle_deg), step=float(step), t=T,
                          outputs=tuple(outputs), linear=lin, nonlinear=nl, mismatch=mis,
                          max_stage_rate=rate)


_OUT_SCALE = {"theta": (1e6, "urad"), "P_Z1": (1e-3, "kPa"), "P_Z2": (1e-3, "kPa"),
              "F1": (1e-3, "kN"), "F2": (1e-3, "kN"), "theta_dot": (1e6, "urad/s"),
              "sync_error": (1e6, "um")}




def _plot_validation(checks):
    outputs = checks[0].outputs
    fig = agg_figure(figsize=(4.2 * len(outputs), 3.3 * len(checks)))
    axes = np.atleast_2d(fig.subplots(len(checks), len(outputs), squeeze=False))
    for row, chk in zip(axes, checks):
        for ax, name in zip(row, outputs):
            scale, unit = _OUT_SCALE.get(name, (1.0, "SI"))
            ax.plot(chk.t, chk.linear[name] * scale, color="C0", linewidth=2.2, alpha=0.6,
                    label="linear model")
            ax.plot(chk.t, chk.nonlinear[name] * scale, color="k", linestyle="--",
                    linewidth=1.0, label="nonlinear plant")
            ax.set_title(f"{chk.angle_deg:g} deg: {name} (mismatch "
                         f"{100 * chk.mismatch[name]:.2g} %)", fontsize="medium")
            ax.set_ylabel(f"delta {name} [{unit}]")
            ax.grid(True, alpha=0.3)
        for ax in row:
            ax.set_xlabel("time [s]")
    axes[0, 0].legend(fontsize="small")
    fig.suptitle(f"Step of {checks[0].step:g} V on both pump commands from the hold: "
                 f"deviation from the hold")
    return fig


# ---------------------------------------------------------------------------
# The report
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class FrequencyReport:
    """What :func:`build_frequency_report` wrote.

    Attributes
    ----------
    html : pathlib.Path
        The self-contained HTML report.
    markdown : pathlib.Path
        The Markdown twin.
    figures : tuple of pathlib.Path
        The PNG files of the Markdown twin.
    wall_s : float
        Wall time of the build [s].
    """

    html: pathlib.Path
    markdown: pathlib.Path
    figures: tuple
    wall_s: float


def _check_inputs(angles, controllers, validation_angles):
    angles = tuple(angles)
    if not angles:
        raise ParameterError("angles must name at least one erection angle [deg]")
    for a in tuple(angles) + tuple(validation_angles):
        try:
            v = float(a)
        except (TypeError, ValueError):
            raise ParameterError(f"angle {a!r} is not a number [deg]") from None
        if not (math.isfinite(v) and 0.0 < v < 90.0):
            raise ParameterError(f"angle {a!r} must lie strictly between 0 and 90 [deg]")
    controllers = tuple(controllers)
    if not controllers:
        raise ParameterError("controllers must name at least one controller")
    unknown = [c for c in controllers
               if not isinstance(c, Controller) and c not in CONTROLLER_NAMES]
    if unknown:
        raise ParameterError(f"unknown controller(s) {unknown}; choose from "
                             f"{list(CONTROLLER_NAMES)} or give an erectctl.Controller")
    _check_names(controllers)
    return tuple(float(a) for a in angles), controllers


def _check_names(controllers):
    """Refuse names the report could not keep apart: its tables, dicts and figures are by name."""
    seen = {}
    for c in controllers:
        name = controller_name(c)
        if isinstance(c, Controller) and name in CONTROLLER_NAMES:
            raise ParameterError(f"controller {name!r} (an erectctl.Controller) has the name "
                                 f"of a paper controller, whose gains and paper values the "
                                 f"report would show beside it; give it another name")
        other = seen.get(_slug(name))
        if other is not None:
            what = ("two controllers named" if other == name
                    else f"controllers {other!r} and")
            raise ParameterError(f"{what} {name!r}: the report keeps its tables and figure "
                                 f"files by name (figure name {_slug(name)!r}); give them "
                                 f"distinct names")
        seen[_slug(name)] = name


def _section_holds(doc, angles, params):
    doc.h(2, "1. Holds at the erection angles")
    doc.p("Static holds from `erectctl.analysis.operating_point`: the load at rest at "
          "theta0, the piston pressures carrying the gravity moment with the twist "
          "balanced, the pump commands replacing the leakage.  Stage 1: first stages "
          "moving (below the stage change near 50.7 deg); stage 2: first stages on their "
          "extended stops.")
    rows, good = [], []
    for deg in angles:
        try:
            op = operating_point(math.radians(deg), params)
        except OperatingPointError as exc:
            rows.append([f"{deg:g}", "-", "-", "-", "-", "-", "-", "-", f"no hold: {exc}"])
            continue
        good.append(deg)
        o = op.outputs
        rows.append([f"{deg:g}", str(op.stage)]
                    + [_g(o[n] * 1e-6) for n in ("P_Z1", "P_F1", "P_Z2", "P_F2")]
                    + [_g(op.u[0]), _g(op.u[1]), f"{op.residual:.1e}"])
    doc.table(["theta0 [deg]", "stage", "P_Z1 [MPa]", "P_F1 [MPa]", "P_Z2 [MPa]",
               "P_F2 [MPa]", "u1 [V]", "u2 [V]", "scaled residual [-]"], rows,
              "Holds: piston (Z) and rod (F) pressures, pump commands.")
    return tuple(good)


def _section_bode(doc, angles, controllers, params, gains, estimates):
    doc.h(2, "2. Bode diagrams by erection angle")
    doc.p("Plant alone from the common command u_c = (u1 + u2)/2 to theta and from the "
          "differential command u_d = (u1 - u2)/2 to the synchronisation error "
          "x_p1 - x_p2 (with u1 = u_c + u_d, u2 = u_c - u_d).  Then each controller's "
          "negative-feedback loop transfer function L = -G, broken at the plant input, in "
          "the common (erection) and differential (synchronisation) loops with the other "
          "channel closed; the black lines mark 0 dB and -180 deg.")
    doc.figure("bode_plant", bode_by_angle(None, angles, params=params),
               "Plant: u_c -> theta [rad/V] and u_d -> sync_error [m/V], by hold angle; "
               "model in_motion.")
    for ctrl in controllers:
        name = controller_name(ctrl)
        data = bode_data(ctrl, angles, params, gains=_gains_of(ctrl, gains))
        fig = bode_figure(data)
        marked = ""
        if estimates is not None and name in estimates.controllers:
            overlay_estimates(fig, data, {loop: estimates.estimates[(name, loop, True)]
                                          for loop in estimates.loops},
                              label=f"measured in motion at {estimates.angle_deg:g} deg")
            marked = (f"  Circles: L measured on the nonlinear loop in motion as the "
                      f"reference passes {estimates.angle_deg:g} deg (Section 2b), where the "
                      f"coherence exceeds 0.9.")
        doc.figure(f"bode_{_slug(name)}", fig,
                   f"{name}: loop transfer functions L at the common and differential "
                   f"loops, by hold angle; model in_motion (the Coulomb and sign slopes at "
                   f"the case-1 reference's speed at each angle, the valves at the "
                   f"pressures of that steady passage).{marked}")


def _gains_of(controller, gains):
    """The gains of a paper controller in the report's GainSet (None: the paper's).

    None for an :class:`erectctl.Controller`, which carries its own parameters.
    """
    if gains is None or isinstance(controller, Controller):
        return None
    return gains.for_controller(controller)


def _flat(data, prefix=""):
    out = {}
    for key, value in data.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def gain_differences(gains):
    """The fields of a gain set that differ from the defaults (the paper's gains).

    Parameters
    ----------
    gains : GainSet or None

    Returns
    -------
    list of (str, object, object)
        ``(table.field, value, default)``, in the gain file's order; empty for
        None or the defaults.
    """
    if gains is None:
        return []
    mine, default = _flat(gains.to_dict()), _flat(GainSet().to_dict())
    return [(k, mine[k], default[k]) for k in mine if mine[k] != default[k]]


def _value_text(value):
    return getattr(value, "value", None) or (f"{value:g}" if isinstance(value, float)
                                             else str(value))


def _gains_text(gains, gains_source, users=()):
    """The sentence of the report's header that says which gains it used."""
    diff = gain_differences(gains)
    where = f"the gain file `{gains_source}`" if gains_source else "the gain set given"
    own = ("" if not users else
           f"  {', '.join(c.name for c in users)}: {'its' if len(users) == 1 else 'their'} "
           f"own parameters.")
    if gains is None:
        return "Gains: the paper's (no gain file)." + own
    if not diff:
        return f"Gains: {where}, equal to the paper's in every field." + own
    return (f"Gains: {where}; it differs from the paper's in "
            + ", ".join(f"{k} = {_value_text(v)} (paper: {_value_text(d)})" for k, v, d in diff)
            + ".  Every section that depends on the gains (Bode diagrams, margins, sampled "
            "margins, limit cycles, Lambda, the runs) uses these; the plant sections (holds, "
            "the linear-versus-nonlinear check) have none." + own)


def _section_margins(doc, angles, controllers, params, progress, gains):
    """Section 3: the margins in motion and at rest; returns the at-rest rows.

    The sampled-data section compares with the at-rest rows: the sampled
    loop is linearised at rest (:mod:`erectctl.analysis.discrete`).
    """
    doc.h(2, "3. Stability margins")
    doc.p("Loop-at-a-time margins of `erectctl.analysis.margins_table`: broken at u1 "
          "(u2 closed), at u2 (u1 closed), at the common mode u_c and at the differential "
          "mode u_d.  GM: classical gain margin (inf: the phase never crosses -180 deg; "
          "negative in dB: the gain may only *drop* by that factor); PM: classical phase "
          "margin; w_gc, w_pc: gain and phase crossovers; alpha: symmetric disk margin "
          "with its gain range [g_min, g_max] and phase margin.  The plant has a slow "
          "unstable drift pole (fixed commands, leakage), so the classical margins are "
          "read with the Nyquist criterion; `CL stable` is the eigenvalue test of the "
          "closed loop.  Model: the linear model's treatment of the Coulomb frictions "
          "and the RISE sign term (docs/model.md, Section 14): *in_motion* (the default) "
          "takes their slopes at the speed the case-1 reference has at the angle, the "
          "loop during the erection (rods at 80-260 mm/s, the friction slopes about 0), "
          "and the valves' slopes at the pressures of that steady passage, where the "
          "limited charge supply is saturated at the reference's speeds (the anti-cavitation "
          "checks feed the rod sides from tank); "
          "*at_rest* at zero velocity, where the smoothed seal friction acts as a damper "
          "of 156 times the viscous one -- the model of a creeping load, and optimistic "
          "for the erection.")
    all_rows = {}
    at_rest = {}
    names = [controller_name(c) for c in controllers]
    for ctrl, name in zip(controllers, names):
        t0 = time.perf_counter()
        g = _gains_of(ctrl, gains)
        rows = margins_table(angles, ctrl, params, as_frame=False, gains=g,
                             treatment="in_motion")
        rest = margins_table(angles, ctrl, params, as_frame=False, gains=g,
                             treatment="at_rest")
        all_rows[name], at_rest[name] = rows, rest
        if progress is not None:
            progress(f"margins of {name} at {len(angles)} angles, in motion and at rest, in "
                     f"{time.perf_counter() - t0:.1f} s")
        doc.h(3, f"{name}")
        doc.table(["theta0 [deg]", "model", "loop", "GM [dB]", "PM [deg]", "w_gc [rad/s]",
                   "w_pc [rad/s]", "alpha [-]", "disk gain [g_min, g_max]",
                   "disk PM [deg]", "CL stable"],
                  [[f"{r['angle_deg']:g}", r["treatment"], r["loop"],
                    _g(r["gain_margin_db"], 3),
                    _g(r["phase_margin_deg"], 3), _g(r["gain_crossover"], 3),
                    _g(r["phase_crossover"], 3), _g(r["disk_margin"], 3),
                    f"[{_g(r['disk_gmin'], 3)}, {_g(r['disk_gmax'], 3)}]",
                    _g(r["disk_phase_margin_deg"], 3), yes(r["closed_loop_stable"])]
                   for pair in zip(rows, rest) for r in pair],
                  f"Margins of {name} at the holds, in motion and at rest.")
        doc.table(["theta0 [deg]", "model", "alpha, u1 and u2 together [-]",
                   "alpha, u_c and u_d together [-]", "smallest loop-at-a-time alpha [-]"],
                  _multiloop_rows(rows, rest),
                  f"{name}: multiloop disk margins (`erectctl.analysis.mimo_disk_margin`, "
                  f"slycot's mu bound), both channels perturbed at once, beside the weakest "
                  f"loop broken alone.  The u1, u2 alpha is at most the u1 and the u2 loops' "
                  f"alpha, the u_c, u_d alpha at most the common and the differential loops'; "
                  f"the weakest loop may be in the other coordinates, whose perturbations the "
                  f"set does not contain, so it may lie slightly below.")
        doc.figure(f"margins_{_slug(name)}", plot_margins(rows),
                   f"{name}, in motion: disk margin, phase margins and gain crossover against "
                   f"the hold angle (hollow markers: closed loop unstable).")
    summary = []
    for name in names:
        for model, rows in (("in_motion", all_rows[name]), ("at_rest", at_rest[name])):
            worst = min(rows, key=lambda r: r["disk_margin"])
            unstable = sorted({r["angle_deg"] for r in rows if not r["closed_loop_stable"]})
            multi = min(rows, key=lambda r: r["mimo_disk_margin"])
            summary.append([name, model, _g(worst["disk_margin"], 3),
                            f"{worst['loop']} at {worst['angle_deg']:g} deg",
                            _g(multi["mimo_disk_margin"], 3),
                            f"{multi['angle_deg']:g} deg",
                            ", ".join(f"{a:g}" for a in unstable) or "none"])
    doc.table(["controller", "model", "smallest alpha [-]", "where",
               "smallest multiloop alpha, u1 and u2 together [-]", "where",
               "unstable holds [deg]"],
              summary, "Summary: the weakest loop of each controller and its multiloop disk "
              "margin, in motion and at rest.")
    return at_rest


def _multiloop_rows(rows, rest):
    """One row per angle and model: the multiloop disk margins and the weakest loop's."""
    out = []
    for table in (rows, rest):
        for deg in dict.fromkeys(r["angle_deg"] for r in table):
            at = [r for r in table if r["angle_deg"] == deg]
            weakest = min(at, key=lambda r: r["disk_margin"])
            out.append([f"{deg:g}", at[0]["treatment"], _g(at[0]["mimo_disk_margin"], 3),
                        _g(at[0]["mimo_mode_disk_margin"], 3),
                        f"{_g(weakest['disk_margin'], 3)} ({weakest['loop']})"])
    out.sort(key=lambda row: (float(row[0]), row[1] != "in_motion"))
    return out


def _lambda_gains(gains):
    """k1, k2, k3, k4, kr of the report's gains (the paper's without a gain set)."""
    if gains is None:
        return dict(PAPER_LAMBDA_GAINS)
    r = gains.rise
    return {"k1": r.k1, "k2": r.k2, "k3": r.k3, "k4": r.k4, "kr": r.k_r}


def _section_lambda(doc, gains, controllers):
    doc.h(2, "4. The gain condition Lambda > 0 (Eq. 60)")
    users = [c.name for c in controllers if isinstance(c, Controller)]
    if users:
        doc.p(f"Not for {', '.join(users)}: Lambda is the stability condition of the paper's "
              f"RISE controllers, a matrix of their gains k1, k2, k3, k4, kr, which a user's "
              f"controller does not have.")
        if len(users) == len(controllers):
            return None
    g = _lambda_gains(gains)
    chk = lyapunov_matrix(**{k: g[k] for k in LAMBDA_GAINS})
    whose = "The paper's gains" if g == dict(PAPER_LAMBDA_GAINS) else "The report's gains"
    doc.p(f"{whose}: " + ", ".join(f"{k} = {g[k]:g} 1/s" for k in LAMBDA_GAINS)
          + ".  Lambda in the coordinates z = (z1, z2, r, z3, z4), as printed "
          "(coupling sign +1; the other reading, -1, is congruent and has the same "
          "eigenvalues).")
    labels = ("z1", "z2", "r", "z3", "z4")
    doc.table([""] + list(labels),
              [[lab] + [_g(v) for v in row] for lab, row in zip(labels, chk.matrix)],
              "Lambda [1/s].")
    doc.table(["eigenvalue", "value [1/s]"],
              [[f"kappa_{i + 1}", _g(v, 5)] for i, v in enumerate(chk.eigenvalues)],
              "Eigenvalues of Lambda, ascending.")
    verdict = "positive definite" if chk.positive_definite else "NOT positive definite"
    doc.p(f"**Verdict: Lambda is {verdict}**, kappa_min = {chk.kappa_min:.4g} 1/s.  "
          f"Closed form (`erectctl.analysis.lyapunov_matrix`, Notes): Lambda > 0 iff "
          f"k1 > 0, k3 > 0, k4 > 0, k1 k2 > 1/4 and (kr - (k3 + k4)/4)(k1 k2 - 1/4) > k1/4; "
          f"here kr - (k3 + k4)/4 = {g['kr'] - (g['k3'] + g['k4']) / 4:g} 1/s.")
    which = whose[4:].lower()
    doc.figure("feasibility_kr_k3", plot_feasibility("kr", "k3", gains=g),
               f"kappa_min(Lambda) [1/s] over (kr, k3), the other gains at {which}; "
               f"hatched: Lambda not positive definite; star: {which}.")
    doc.figure("feasibility_k1_k2", plot_feasibility("k1", "k2", gains=g),
               f"kappa_min(Lambda) [1/s] over (k1, k2), the other gains at {which}.")
    return chk


def _section_validation(doc, validation_angles, params):
    doc.h(2, "5. Linear model against the nonlinear plant")
    checks = [linear_step_validation(a, params=params) for a in validation_angles]
    doc.p(f"Both pump commands raised by {VALIDATION_STEP:g} V at t = 0 from the hold; "
          f"horizon {VALIDATION_HORIZON:g} s, 201 samples.  Linear: "
          "`control.forced_response` of `erectctl.analysis.linearize`; nonlinear: LSODA "
          "(rtol 1e-7) on `erectctl.model.dynamics.plant_rhs`.  Mismatch = max |nonlinear - "
          "linear| / max |linear| over the horizon.  The step is kept small because every "
          "velocity is zero at a hold, where the smoothed Coulomb and valve shapes "
          "(widths ~1e-3 m/s) are steepest: a 0.01 V step already departs by 15-30 %.")
    outs = checks[0].outputs
    doc.table(["theta0 [deg]"] + [f"mismatch {n} [%]" for n in outs]
              + ["max |x_p_dot| [m/s]"],
              [[f"{c.angle_deg:g}"] + [_g(100 * c.mismatch[n], 3) for n in outs]
               + [f"{c.max_stage_rate:.2e}"] for c in checks],
              "Linear-versus-nonlinear mismatch.")
    doc.figure("linear_vs_nonlinear", _plot_validation(checks),
               f"Deviation from the hold after a {VALIDATION_STEP:g} V step on both pumps: "
               f"linear model (thick) and nonlinear plant (dashed).")
    return checks


def linear_refusals(controllers, angles, params):
    """Why a user's controller has no linear model at the holds, by name.

    The sections built on the loop's linear model (Bode diagrams, the
    measured loops, margins, sampled-data margins, limit cycles) need the
    controller's state at every hold (:func:`erectctl.analysis.linearize`);
    a :class:`erectctl.Controller` without one is left out of them, and each
    says so with this reason, instead of the report failing.

    Parameters
    ----------
    controllers : sequence of str or Controller
    angles : sequence of float
        The holds [deg].
    params : Parameters

    Returns
    -------
    dict
        Controller name -> the :class:`~erectctl.errors.HoldStateError`'s
        message at the first hold without a state (paper controllers never
        appear).
    """
    out = {}
    for ctrl in controllers:
        if not isinstance(ctrl, Controller):
            continue
        for deg in angles:
            try:
                an.linearize(math.radians(deg), ctrl, params)
            except HoldStateError as exc:
                out[ctrl.name] = str(exc)
                break
    return out


def _not_shown(doc, refused, first=False):
    """One paragraph per controller a section leaves out: the reason (``first``), or where
    Section 2 gives it."""
    for name, why in refused.items():
        doc.p(f"Not shown for {name}: {why}." if first else
              f"Not shown for {name}: its loop has no linear model at the holds (Section 2 "
              f"says why).")


def _estimate_refusals(controllers):
    """Users' controllers whose outputs take the names the estimate's probe adds."""
    out = {}
    for ctrl in controllers:
        clash = sorted(set(FREST_OUTPUTS) & set(getattr(ctrl, "outputs", ())))
        if isinstance(ctrl, Controller) and clash:
            out[ctrl.name] = (f"its outputs {clash} take the names the probe of the estimate "
                              f"adds ({', '.join(FREST_OUTPUTS)}); rename them")
    return out


def _linear_sections(doc, angles, controllers, *, params, gains, runs, include_estimates,
                     progress, step):
    """Sections 2 to 3c, for the controllers whose loop has a linear model at the holds."""
    refused = linear_refusals(controllers, angles, params)
    linear = tuple(c for c in controllers if controller_name(c) not in refused)
    if not linear:
        _section_bode(doc, angles, (), params, gains, None)
        _not_shown(doc, refused, first=True)
        doc.p("Sections 2b, 3, 3b and 3c (the measured loops, the margins, the sampled-data "
              "margins and the limit cycles) are left out: no controller of the report has "
              "a linear model at the holds.")
        return
    by_name = {controller_name(c): _gains_of(c, gains) for c in linear}
    estimates, skipped = None, {}
    if include_estimates:
        skipped = _estimate_refusals(linear)
        probed = tuple(c for c in linear if controller_name(c) not in skipped)
        estimates = frequency_estimates_study(probed, params, gains=by_name,
                                              progress=progress)
        step("frequency responses measured on the nonlinear loop")
    _section_bode(doc, angles, linear, params, gains, estimates)
    _not_shown(doc, refused, first=True)
    if estimates is not None:
        write_estimates_section(doc, estimates)
        _not_shown(doc, refused)
        _not_shown(doc, skipped, first=True)
    step("Bode diagrams")
    continuous = _section_margins(doc, angles, linear, params, progress, gains)
    _not_shown(doc, refused)
    step("margins")
    write_sampled_section(doc, sampled_margins_study(
        angles, linear, params, continuous=continuous, gains=by_name, progress=progress))
    _not_shown(doc, refused)
    step("sampled-data margins")
    section_limit_cycles(doc, angles, linear, params=params, gains=gains, runs=runs)
    _not_shown(doc, refused)
    step("limit cycles")


def user_controller_text(ctrl):
    """The report's paragraph that names a user's controller and what decides its runs.

    Its name, the file its law is defined in (relative to the working
    directory when inside it) with the first 12 hex digits of the file's
    SHA-256, its parameters, measurements and states
    (:func:`erectctl.controllers.reference.describe_controller`).
    """
    d = describe_controller(ctrl)
    law = getattr(ctrl.law, "py_func", ctrl.law)
    try:
        source = inspect.getsourcefile(law)
    except TypeError:
        source = None
    if source is None:
        where = f"its law `{getattr(law, '__name__', 'law')}` has no source file"
    else:
        try:
            here = os.path.relpath(source)
        except ValueError:              # another drive than the working directory's
            here = source
        shown = source if here.startswith("..") else here
        where = f"its law `{law.__name__}` in `{shown}`"
        if d["law_source_sha256"]:
            where += f" (SHA-256 {d['law_source_sha256'][:12]}...)"
    params = ", ".join(f"{k} = {v:g}" for k, v in d["parameters"].items()) or "none"
    return (f"Your controller **{ctrl.name}** (an `erectctl.Controller`): {where}; parameters "
            f"{params}; measurements {', '.join(d['measurements'])}; states "
            f"{', '.join(d['states']) or 'none'}.  It runs with its own parameters (a gain "
            f"file is for the paper's controllers) in every section that applies to it; "
            f"Section 4 (Lambda of Eq. 60, the stability condition of the paper's RISE "
            f"controllers) does not.")


def _time_domain_runs(controllers, t_final, params, gains, progress):
    """The runs of Section 6 (also measured by Section 3c): case -> CaseRuns."""
    return {case: run_case(case, controllers, params=params, t_final=t_final, progress=progress,
                           gains=gains) for case in _CASES}


def _section_time_domain(doc, all_runs, t_final):
    doc.h(2, "6. Time-domain comparison of the controllers")
    horizon = ("the whole erection plus settling" if t_final is None
               else f"a horizon shortened to {t_final:g} s")
    doc.p("`erectctl.reports.run_case` on the erection cases of Section 4 (1 slow, 2 "
          f"fast), {horizon}; M_e, mu, sigma of Eqs. 69-71 over all samples, the tracking "
          "error theta - x1d in deg and the synchronisation error x_p1 - x_p2 in mm, with "
          "the paper's values (read in the same units) beside ours.")
    mine = [n for n in all_runs[_CASES[0]].results if n not in CONTROLLER_NAMES]
    if mine:
        doc.p(f"The paper has no values for {', '.join(mine)} ('-').")
    for case in _CASES:
        runs = all_runs[case]
        doc.h(3, f"Case {case}")
        for kind, unit in (("tracking", "deg"), ("sync", "mm")):
            paper = PAPER_TABLES[(case, kind)]
            rows = []
            for name, res in runs.results.items():
                m = getattr(res, kind)
                ref = paper.get(name)
                rows.append([name] + [_g(getattr(m, k)) for k in ("Me", "mu", "sigma")]
                            + ([f"{v:.4f}" for v in ref] if ref else ["-"] * 3))
            what = "tracking error theta - x1d" if kind == "tracking" else \
                "synchronisation error x_p1 - x_p2"
            doc.table(["controller", f"M_e [{unit}]", f"mu [{unit}]", f"sigma [{unit}]",
                       "M_e paper", "mu paper", "sigma paper"], rows,
                      f"Case {case}: {what} [{unit}] (cf. paper Table "
                      f"{PAPER_TABLE_NUMBERS[(case, kind)]}).")
        doc.figure(f"case{case}_tracking_errors", plot_errors(runs, "tracking"),
                   f"Case {case}: tracking errors theta - x1d [deg] (each panel on its own "
                   f"scale).")
        doc.figure(f"case{case}_sync_errors", plot_errors(runs, "sync"),
                   f"Case {case}: synchronisation errors x_p1 - x_p2 [mm].")
    return all_runs


def build_frequency_report(out="reports", angles=DEFAULT_ANGLES, controllers=CONTROLLER_NAMES,
                           *, include_time_domain=True, validation_angles=VALIDATION_ANGLES,
                           t_final=None, params=None, gains=None, gains_source=None,
                           progress=None, command="erectctl report", before_writing=None,
                           include_estimates=True):
    """Write the frequency-domain report as self-contained HTML and as Markdown.

    Parameters
    ----------
    out : str or path-like
        Output directory (created if missing): ``frequency_domain.html``,
        ``frequency_domain.md`` and the Markdown's figures in ``frequency/``.
    angles : sequence of float
        Erection angles of the holds, Bode diagrams and margins [deg], each in
        (0, 90).  Angles without a hold are listed and left out of the rest.
    controllers : sequence of str or Controller
        Names of :data:`erectctl.CONTROLLER_NAMES`, or users'
        :class:`erectctl.Controller` objects (e.g. from
        :func:`erectctl.controllers.reference.load_controller`), for the
        loops, margins and time-domain runs.  A user's controller runs with
        its own parameters (``gains`` is for the paper's) in every section
        that applies to it; the header names it, its law's file and its
        parameters; Section 4 (Lambda, the RISE controllers' condition) says
        that it does not apply, and where its loop has no linear model at a
        hold (no state there, :func:`linear_refusals`) Sections 2 to 3c say so
        with the reason and leave it out.
    include_time_domain : bool
        Run the controllers on both erection cases and add the comparison.
    validation_angles : sequence of float
        Holds of the linear-versus-nonlinear step [deg].
    t_final : float, optional
        Horizon of the time-domain runs [s] (default: whole erection plus
        settling).
    params : Parameters, optional
        The plant's parameters (default :class:`erectctl.Parameters`).
    gains : GainSet, optional
        The gains of every controller (:class:`erectctl.GainSet`, e.g. from a gain
        file), used by every section that depends on them; default: the paper's.
    gains_source : str or path-like, optional
        Where ``gains`` came from (the gain file), named in the report's header
        with the fields that differ from the paper's.
    progress : callable, optional
        Called with one line of text as sections finish.
    command : str
        Quoted in the report's header.
    before_writing : callable, optional
        Called once everything is computed, before the first file is
        written (the command line checks there for an interrupt).
    include_estimates : bool
        Measure the loops on the nonlinear closed loop at :data:`FREST_ANGLE`
        (Section 2b and the markers of Section 2): two compiled runs per
        controller, loop and setting, about 10-30 s each.

    Returns
    -------
    FrequencyReport

    Raises
    ------
    ParameterError
        For an angle outside (0, 90) deg, an unknown controller, two
        controllers of one name (or of one figure name), a Controller named
        like a paper controller, empty lists,
        a ``t_final`` outside (0, :data:`erectctl.simulation.T_FINAL_MAX`] or
        ``gains`` that are not a :class:`erectctl.GainSet`.
    OutputError
        Before any computation, if ``out`` or one of the files cannot be written.
    OSError
        If writing fails; the old report is then left as it was.

    Notes
    -----
    The HTML file, the Markdown file and the Markdown's figures are one
    :class:`erectctl._io.OutputSet`: all are staged first and replaced
    together (the figures, then the Markdown, then the HTML), so the pair
    always matches and an interrupted build leaves the old report.
    """
    angles, controllers = _check_inputs(angles, controllers, validation_angles)
    params = resolve_parameters(params)
    if gains is not None and not isinstance(gains, GainSet):
        raise ParameterError(f"gains must be an erectctl.GainSet (one set for every "
                             f"controller), got {type(gains).__name__}")
    if t_final is not None:
        t_final = check_duration("t_final", t_final, T_FINAL_MAX)
    out = pathlib.Path(out)
    check_output_dir(out, [HTML_NAME, MARKDOWN_NAME, f"{FIGURE_DIR}/bode_plant.png"])
    t_start = time.perf_counter()

    def step(text):
        if progress is not None:
            progress(f"{text} ({time.perf_counter() - t_start:.1f} s)")

    users = tuple(c for c in controllers if isinstance(c, Controller))
    doc = Document(dpi=_DPI)
    doc.h(1, "Frequency-domain design report")
    doc.p(f"Generated by `{command}` (erectctl {__version__}); do not edit by hand.  Holds "
          f"at {', '.join(f'{a:g}' for a in angles)} deg; controllers "
          f"{', '.join(controller_name(c) for c in controllers)}.  Every number is computed "
          "by the package (`erectctl.analysis`, `erectctl.reports`); SI units unless the "
          "column says otherwise.")
    doc.p(_gains_text(gains, gains_source, users))
    for ctrl in users:
        doc.p(user_controller_text(ctrl))
    good = _section_holds(doc, angles, params)
    step("holds")
    runs = None
    if include_time_domain:
        runs = _time_domain_runs(controllers, t_final, params, gains, progress)
        step("time-domain runs")
    if good:
        _linear_sections(doc, good, controllers, params=params, gains=gains, runs=runs,
                         include_estimates=include_estimates, progress=progress, step=step)
    else:
        doc.p("No hold was found at any of the angles: no Bode diagrams, margins or limit "
              "cycles.")
    _section_lambda(doc, gains, controllers)
    _section_validation(doc, validation_angles, params)
    step("linear-versus-nonlinear check")
    if runs is not None:
        _section_time_domain(doc, runs, t_final)
    wall = time.perf_counter() - t_start
    doc.p(f"Built in {wall:.0f} s.")

    if before_writing is not None:
        before_writing()
    figures = []
    with OutputSet(out) as output:
        for b in doc.blocks:
            if isinstance(b, Figure):
                figures.append(output.write_bytes(f"{FIGURE_DIR}/{b.name}.png", b.png))
        md_path = output.write_text(MARKDOWN_NAME, render_markdown(doc, FIGURE_DIR))
        html_path = output.write_text(HTML_NAME,
                                      render_html(doc, "erectctl frequency-domain report"))
    return FrequencyReport(html=html_path, markdown=md_path, figures=tuple(figures),
                           wall_s=wall)
