"""Command-line entries of the linear analysis: ``linearize`` and ``check-gains``.

:func:`commands` returns the :class:`erectctl.cli.Command` entries that
:mod:`erectctl.cli` appends to its registry.  The import of :mod:`erectctl.cli`
happens inside the functions, so either module can be imported first.

Examples
--------
Shell::

    erectctl linearize --angle 30
    erectctl linearize --angle 30 --controller RISE-NN-TAS --json
    erectctl linearize --angle 30 --controller examples/pi_cross_coupling.py:PI_CC
    erectctl check-gains --k1 0.1 --k2 0.1      # exit status 1: not positive definite
"""

import argparse
import json
import math

from .._io import json_safe
from .common import (CONTROLLER_HELP, CONTROLLER_METAVAR, PAPER_LAMBDA_GAINS, Command,
                     UsageError, add_gains_option, add_params_option, controller_argument,
                     finite_float, load_controller_option, load_gains, load_params,
                     own_hold_state_is_usage, positive_float, refuse_for_own_controller)

__all__ = ["commands", "linearize_report", "check_gains_report", "TREATMENT_CHOICES",
           "LAMBDA_CHOICES"]

#: The choices of --treatment: :data:`erectctl.analysis.nonsmooth.TREATMENTS`,
#: spelled here so that the command line starts without the analysis layer
#: (tests/test_motion.py checks that they agree).
TREATMENT_CHOICES = ("in_motion", "at_rest", "excluded")
#: The controllers whose stability proof has the matrix Lambda of Eq. 60 (those of
#: ``check-gains``): :data:`erectctl.campaign.worker.LAMBDA_CONTROLLERS`, spelled here
#: for the same reason (tests/test_user_controllers.py checks that they agree).
LAMBDA_CHOICES = ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS")


# -- argument types ----------------------------------------------------------------

def angle_deg(text):
    value = finite_float(text)
    if not 0.0 < value < 90.0:
        raise argparse.ArgumentTypeError(f"{text!r} must lie strictly between 0 and 90 [deg]")
    return value


def _nonnegative_float(text):
    value = finite_float(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f"{text!r} must not be negative")
    return value


# -- erectctl linearize ------------------------------------------------------------

def linearize_report(angle_deg, controller=None, params=None, *, gains=None,
                     treatment="in_motion"):
    """Poles, zeros and margins at a hold: :func:`erectctl.analysis.frequency.hold_summary`.

    ``controller`` is None (the plant alone), a paper name or an
    :class:`erectctl.Controller` (the report's ``controller`` entry is then
    its name).  ``treatment`` names the linear model's treatment of the
    Coulomb and sign terms (:mod:`erectctl.analysis.nonsmooth`; default in
    motion); the report's ``treatment`` and ``model`` entries say which it
    used.
    """
    from ..analysis.frequency import hold_summary
    from ..controllers.protocol import Controller
    rep = hold_summary(angle_deg, controller, params, gains=gains, treatment=treatment)
    if isinstance(controller, Controller):
        rep["controller"] = controller.name
    return rep


def _fmt_complex(pair):
    re, im = pair
    if im == 0.0:
        return f"{re:.6g}"
    return f"{re:.6g} {'+' if im > 0 else '-'} {abs(im):.6g}j"


def _fmt_margin(v, unit=""):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "inf" if v == math.inf else "-"
    return f"{v:.4g}{unit}"


def _print_linearize(rep):
    hold = rep["hold"]
    what = "plant alone" if rep["controller"] is None else \
        f"{rep['controller']}, loop broken at the plant input"
    print(f"hold at theta0 = {rep['angle_deg']:g} deg ({what}); stage {hold['stage']}")
    print(f"  linear model: {rep['model']['label']}")
    print(f"  u1 = {hold['u1']:.5g} V, u2 = {hold['u2']:.5g} V; "
          f"P_Z1 = {hold['P_Z1'] * 1e-6:.4f} MPa, P_Z2 = {hold['P_Z2'] * 1e-6:.4f} MPa, "
          f"P_F = {hold['P_F1'] * 1e-6:.4f} MPa")
    print(f"poles ({len(rep['poles'])}) [1/s]:")
    for pair in rep["poles"]:
        print(f"  {_fmt_complex(pair)}")
    print(f"zeros ({len(rep['zeros'])}), {rep['zeros_of']} [1/s]:")
    for pair in rep["zeros"]:
        print(f"  {_fmt_complex(pair)}")
    if rep["controller"] is None:
        print("margins: none (no controller: no loop to break)")
        return
    m = rep["margins"]
    print(f"closed loop {'stable' if m['closed_loop_stable'] else 'UNSTABLE'} "
          f"(largest real part {m['closed_loop_max_real']:.4g} 1/s)")
    print(f"  {'loop':<13}{'GM [dB]':>9}{'PM [deg]':>10}{'w_gc [rad/s]':>14}"
          f"{'w_pc [rad/s]':>14}{'disk alpha':>12}{'disk PM [deg]':>15}")
    for name, v in m["loops"].items():
        print(f"  {name:<13}{_fmt_margin(v['gain_margin_db']):>9}"
              f"{_fmt_margin(v['phase_margin_deg']):>10}{_fmt_margin(v['gain_crossover']):>14}"
              f"{_fmt_margin(v['phase_crossover']):>14}{_fmt_margin(v['disk_margin']):>12}"
              f"{_fmt_margin(v['disk_phase_margin_deg']):>15}")
    for key in ("mimo", "mimo_mode"):
        mimo = m[key]
        print(f"multiloop disk margin ({mimo['channels']} together): alpha = "
              f"{mimo['disk_margin']:.4g}, gain [{mimo['disk_gain_margin'][0]:.4g}, "
              f"{mimo['disk_gain_margin'][1]:.4g}], phase "
              f"{mimo['disk_phase_margin_deg']:.4g} deg")


def _linearize_arguments(parser):
    parser.add_argument("--angle", type=angle_deg, required=True, metavar="DEG",
                        help="erection angle of the hold [deg], in (0, 90)")
    parser.add_argument("--controller", type=controller_argument, default=None,
                        metavar=CONTROLLER_METAVAR,
                        help=f"open this controller's loop at the plant input (default: the "
                             f"plant alone): {CONTROLLER_HELP}; a Controller without "
                             f"hold_state is held at the least-squares state that gives the "
                             f"hold's commands")
    parser.add_argument("--treatment", choices=TREATMENT_CHOICES, default="in_motion",
                        help="the Coulomb frictions and the RISE sign term: their slopes at "
                             "the speed the case-1 reference has at the angle, the valves at "
                             "the pressures of that steady passage (in_motion, default), at "
                             "zero velocity (at_rest), or removed (excluded)")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object instead of text")
    add_params_option(parser)
    add_gains_option(parser)


def _run_linearize(args):
    params = load_params(args.params)
    gains = load_gains(args.gains)
    if gains is not None and args.controller is None:
        raise UsageError("--gains needs --controller (the plant alone has no gains)")
    controller = None if args.controller is None else load_controller_option(args.controller)
    refuse_for_own_controller(controller, args.controller, [("--gains", gains is not None)])
    with own_hold_state_is_usage(controller, args.controller):
        rep = linearize_report(args.angle, controller, params, gains=gains,
                               treatment=args.treatment)
    if args.json:
        print(json.dumps(json_safe(rep), allow_nan=False))
    else:
        _print_linearize(rep)
    return 0


# -- erectctl check-gains ----------------------------------------------------------

def check_gains_report(*, k1, k2, k3, k4, kr):
    """Lambda of Eq. 60, its eigenvalues and the verdict as a JSON-able dict."""
    from ..analysis import lyapunov_matrix
    c = lyapunov_matrix(k1=k1, k2=k2, k3=k3, k4=k4, kr=kr)
    return {"gains": c.gains, "matrix": c.matrix.tolist(),
            "eigenvalues": [float(v) for v in c.eigenvalues], "kappa_min": c.kappa_min,
            "positive_definite": c.positive_definite}


def _check_gains_arguments(parser):
    for name in ("k1", "k2", "k3", "k4"):
        parser.add_argument(f"--{name}", type=positive_float, metavar="1/s", default=None,
                            help=f"gain {name} [1/s] (default: the gain file's, else the "
                                 f"paper's {PAPER_LAMBDA_GAINS[name]:g})")
    parser.add_argument("--kr", type=_nonnegative_float, metavar="1/s", default=None,
                        help=f"robust gain k_r [1/s] (default: the gain file's, else the "
                             f"paper's {PAPER_LAMBDA_GAINS['kr']:g})")
    parser.add_argument("--controller", type=controller_argument, default=None,
                        metavar=CONTROLLER_METAVAR,
                        help=f"the controller whose gains are checked: one of "
                             f"{', '.join(LAMBDA_CHOICES)} (they share Lambda); the check "
                             f"does not apply to PID-CC nor to your own controller (status "
                             f"2, pointing to 'erectctl linearize')")
    add_gains_option(parser)
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object instead of text")


def _check_applies(text):
    """Refuse ``--controller`` values whose stability proof has no Lambda (Eq. 60)."""
    if text is None or text in LAMBDA_CHOICES:
        return
    ctrl = load_controller_option(text)
    what = (f"controller {ctrl.name!r} of {text}" if not isinstance(ctrl, str) else ctrl)
    raise UsageError(f"check-gains does not apply to {what}: Lambda of Eq. 60 is the "
                     f"stability condition of the RISE controllers "
                     f"({', '.join(LAMBDA_CHOICES)}); for its loop's margins use "
                     f"'erectctl linearize --angle DEG --controller {text}'")


def _lambda_gains(args):
    """k1, k2, k3, k4, k_r: the flags, else the gain file's [rise] table, else the paper's."""
    gains = load_gains(args.gains)
    values = dict(PAPER_LAMBDA_GAINS)
    if gains is not None:
        r = gains.rise
        values.update(k1=r.k1, k2=r.k2, k3=r.k3, k4=r.k4, kr=r.k_r)
    for name in values:
        if getattr(args, name) is not None:
            values[name] = getattr(args, name)
    return values


def _run_check_gains(args):
    _check_applies(args.controller)
    g = _lambda_gains(args)
    rep = check_gains_report(**{k: g[k] for k in ("k1", "k2", "k3", "k4", "kr")})
    if args.json:
        print(json.dumps(json_safe(rep), allow_nan=False))
    else:
        g = rep["gains"]
        print("Lambda of Eq. 60 for " + ", ".join(f"{k} = {v:g}" for k, v in g.items())
              + " [1/s]:")
        for row in rep["matrix"]:
            print("  [" + " ".join(f"{v:9.4g}" for v in row) + " ]")
        print("eigenvalues [1/s]: " + " ".join(f"{v:.6g}" for v in rep["eigenvalues"]))
        verdict = "positive definite" if rep["positive_definite"] else \
            "NOT positive definite"
        print(f"kappa_min = {rep['kappa_min']:.6g} 1/s: Lambda is {verdict}")
    return 0 if rep["positive_definite"] else 1


def commands():
    """The :class:`erectctl.cli.Command` entries of this module."""
    return [
        Command(
            name="linearize",
            help="linear model at a hold: poles, zeros and margins",
            description="Find the hold of the plant at --angle (degrees), linearise the "
                        "plant (or, with --controller, the loop broken at the plant input, "
                        "reference held) and print its poles, its transmission zeros and "
                        "the loop-at-a-time, common/differential-mode and disk margins. "
                        "--treatment says how the Coulomb frictions and the sign term "
                        "enter (default: in motion along the case-1 reference).",
            add_arguments=_linearize_arguments,
            run=_run_linearize),
        Command(
            name="check-gains",
            help="the Lambda condition of Eq. 60 for a set of gains",
            description="Build the matrix Lambda of Eq. 60 from k1, k2, k3, k4, k_r "
                        "(defaults: the paper's) and print it, its eigenvalues and whether "
                        "it is positive definite.  Exit status 0 if it is, 1 if not.  The "
                        "condition belongs to the RISE controllers (RISE-NN-TAS, RISE-TAS, "
                        "RFC-TAS): --controller PID-CC or your own controller is refused "
                        "(status 2); 'erectctl linearize --controller' gives their margins.",
            add_arguments=_check_gains_arguments,
            run=_run_check_gains),
    ]
