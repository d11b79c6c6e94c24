"""Command-line entry of the frequency response estimate: ``erectctl frest``.

:func:`commands` returns the :class:`erectctl.cli.Command` entry that
:mod:`erectctl.cli` appends to its registry.

Examples
--------
Shell::

    erectctl frest --controller RISE-TAS --angle 30 --loop common --json
    erectctl frest --controller PID-CC --angle 30 --loop differential --motion
    erectctl frest --controller examples/pi_cross_coupling.py:PI_CC --angle 30 --json
"""

import json
import math

from .analysis import angle_deg
from .common import (
    CONTROLLER_HELP,
    CONTROLLER_METAVAR,
    Command,
    add_gains_option,
    add_params_option,
    controller_argument,
    load_controller_option,
    load_gains,
    load_params,
    own_hold_state_is_usage,
    positive_float,
    refuse_for_own_controller,
)

__all__ = ["commands", "frest_report"]

LOOP_CHOICES = ("u1", "u2", "common", "differential")


def frest_report(controller, angle, loop, *, motion=False, amplitude=1e-2, params=None,
                 gains=None):
    """:func:`erectctl.analysis.estimate_frequency_response` as a JSON-able dict.

    Parameters
    ----------
    controller : str or Controller
        A paper controller's name or a user's :class:`erectctl.Controller`.
    angle : float
        Erection angle [deg].
    loop : {"u1", "u2", "common", "differential"}
    motion : bool
    amplitude : float
        Peak of the injection [V].
    params, gains : optional

    Returns
    -------
    dict
        :meth:`~erectctl.analysis.FrequencyResponseEstimate.as_dict` (JSON-safe:
        None for an infinite margin or a crossover outside the lines).
    """
    from ..analysis import estimate_frequency_response
    est = estimate_frequency_response(controller, angle=math.radians(angle), loop=loop,
                                      motion=motion, amplitude=amplitude, params=params,
                                      gains=gains)
    return est.as_dict()


def _fmt(value, unit):
    """A margin or a crossover for the text output; None (infinite or absent) as '-'."""
    return "-" if value is None else f"{value:.4g}{unit}"


def _print(rep):
    where = "in motion along the case-1 reference" if rep["motion"] else "at the hold"
    print(f"{rep['controller']}, loop {rep['loop']}, {rep['angle_deg']:g} deg {where}, "
          f"injection peak {rep['amplitude']:g} V")
    print(f"linear model: {rep['linear_model']}")
    print(f"  {'w [rad/s]':>10}{'est [dB]':>10}{'lin [dB]':>10}{'est [deg]':>11}"
          f"{'lin [deg]':>11}{'coherence':>11}")
    for row in zip(rep["frequencies"], rep["gain_db"], rep["linear_gain_db"], rep["phase_deg"],
                   rep["linear_phase_deg"], rep["coherence"]):
        w, g, gl, p, pl, c = row
        print(f"  {w:>10.4g}{g:>10.2f}{gl:>10.2f}{p:>11.1f}{pl:>11.1f}{c:>11.4f}")
    for label, m in (("estimate", rep["margins"]), ("linear", rep["linear_margins"])):
        print(f"{label:>9}: GM {_fmt(m['gain_margin_db'], ' dB')}, "
              f"PM {_fmt(m['phase_margin_deg'], ' deg')} at "
              f"{_fmt(m['gain_crossover'], ' rad/s')}")
    print(f"rod speed peak {rep['rod_speed_peak']:.3g} m/s (seal friction width eps_v = "
          f"{rep['smoothing_widths']['eps_v']:g} m/s); {rep['wall_time']:.1f} s")


def _arguments(parser):
    parser.add_argument("--controller", type=controller_argument, required=True,
                        metavar=CONTROLLER_METAVAR,
                        help=f"the controller whose loop is measured: {CONTROLLER_HELP}; "
                             f"your own needs a state at the hold (its hold_state, or one "
                             f"where its held law gives the hold's commands and rests), for "
                             f"the linear model the estimate is compared with")
    parser.add_argument("--angle", type=angle_deg, required=True, metavar="DEG",
                        help="erection angle of the hold, or passed in motion [deg], in (0, 90)")
    parser.add_argument("--loop", choices=LOOP_CHOICES, default="common",
                        help="break point at the plant input (default common)")
    parser.add_argument("--motion", action="store_true",
                        help="in motion along the case-1 reference instead of at a hold")
    parser.add_argument("--amplitude", type=positive_float, default=1e-2, metavar="V",
                        help="peak of the injected multisine [V] (default 0.01)")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object instead of text")
    add_params_option(parser)
    add_gains_option(parser)


def _run(args):
    params = load_params(args.params)
    gains = load_gains(args.gains)
    controller = load_controller_option(args.controller)
    refuse_for_own_controller(controller, args.controller, [("--gains", gains is not None)])
    with own_hold_state_is_usage(controller, args.controller):
        rep = frest_report(controller, args.angle, args.loop, motion=args.motion,
                           amplitude=args.amplitude, params=params, gains=gains)
    if args.json:
        print(json.dumps(rep, allow_nan=False))
    else:
        _print(rep)
    return 0


def commands():
    """The :class:`erectctl.cli.Command` entries of this module."""
    return [Command(
        name="frest",
        help="frequency response of a loop measured on the nonlinear closed loop",
        description="Inject a small random-phase multisine at a loop-break point at the "
                    "plant input of the compiled closed loop, at the hold of --angle "
                    "(degrees) or, with --motion, along the case-1 reference as it passes "
                    "--angle; print the estimated loop gain and phase, the coherence, the "
                    "linear model's at the same frequencies (at rest at the hold, in motion "
                    "with --motion) and the margins of both.  --controller takes a paper "
                    "controller or your own erectctl.Controller (FILE.py:OBJ, module:OBJ); "
                    "one without a state at the hold is refused (status 2) with how to give "
                    "it one (hold_state=).",
        add_arguments=_arguments,
        run=_run)]
