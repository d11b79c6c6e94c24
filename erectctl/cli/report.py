"""Command-line entry of the frequency-domain report: ``erectctl report``.

:func:`commands` returns the :class:`erectctl.cli.Command` entry that
:mod:`erectctl.cli` appends to its registry.  The import of :mod:`erectctl.cli`
happens inside the functions, so either module can be imported first.  The
work is done by :func:`erectctl.reports.frequency.build_frequency_report`.

Examples
--------
Shell::

    erectctl report                                   # reports/frequency_domain.{html,md}
    erectctl report --out /tmp/rep --angles 15,60 --controllers RISE-TAS --no-time-domain
    erectctl report --gains my_gains.toml              # every section with these gains
    erectctl report --out /tmp/mine --controller examples/pi_cross_coupling.py:PI_CC \
        --controller RISE-TAS                          # your controller beside a paper one
"""

import argparse
import pathlib
import sys

from .analysis import angle_deg
from .common import (CONTROLLER_CHOICES, CONTROLLER_HELP, CONTROLLER_METAVAR, DEFAULT_ANGLES,
                     EXIT_OK, Command, UsageError, add_gains_option, check_interrupt,
                     check_out, controller_argument, duration, load_controller_option,
                     load_gains, load_params)

__all__ = ["commands", "DEFAULT_REPORT_DIR"]

#: Where ``erectctl report`` writes unless ``--out`` says otherwise.
DEFAULT_REPORT_DIR = pathlib.Path("reports")


def _progress(line):
    print(f"erectctl: {line}", file=sys.stderr, flush=True)


def _angle_list(text):
    items = [s.strip() for s in text.split(",")]
    if not items or any(not s for s in items):
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of angles")
    return tuple(angle_deg(s) for s in items)


def _controller_list(text):
    items = [s.strip() for s in text.split(",")]
    bad = [s for s in items if s not in CONTROLLER_CHOICES and ":" not in s]
    if bad:
        raise argparse.ArgumentTypeError(f"unknown controller(s) {', '.join(bad) or repr(text)}; "
                                         f"choose from {', '.join(CONTROLLER_CHOICES)}, or "
                                         f"give your own as FILE.py:OBJ or module:OBJ")
    return tuple(controller_argument(s) for s in items)


def _controllers(args):
    """The report's controllers: ``--controllers`` then each ``--controller``, loaded.

    Neither given: the paper's four.  A user's reference is imported here
    (:func:`erectctl.cli.common.load_controller_option`), before any work.
    """
    named = [("--controllers", t) for t in args.controllers or ()] + [
        ("--controller", t) for t in args.controller or ()]
    if not named:
        return CONTROLLER_CHOICES
    out = []
    for option, text in named:
        ctrl = load_controller_option(text, option)
        if ctrl in out:
            raise UsageError(f"{option}: controller {text} is named twice")
        out.append(ctrl)
    return tuple(out)


def _report_arguments(parser):
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_REPORT_DIR, metavar="DIR",
                        help="directory of frequency_domain.html and frequency_domain.md; the "
                             "Markdown's figures go to DIR/frequency (created if missing; "
                             "default: %(default)s/)")
    parser.add_argument("--angles", type=_angle_list, default=DEFAULT_ANGLES,
                        metavar="DEG[,DEG...]",
                        help="erection angles of the holds [deg], each in (0, 90) "
                             f"(default: {','.join(str(a) for a in DEFAULT_ANGLES)})")
    parser.add_argument("--controllers", type=_controller_list, default=None,
                        metavar="NAME[,NAME...]",
                        help="controllers to analyse and run, comma-separated (default: the "
                             "paper's four); each as --controller takes it")
    parser.add_argument("--controller", type=controller_argument, action="append",
                        default=None, metavar=CONTROLLER_METAVAR,
                        help=f"a controller to analyse and run, repeatable, after those of "
                             f"--controllers: {CONTROLLER_HELP}.  Yours goes through every "
                             f"section that applies to it with its own parameters (Bode, "
                             f"measured loops, margins, sampled margins, limit cycles, runs); "
                             f"Section 4 (Lambda of Eq. 60, the RISE controllers' condition) "
                             f"says it does not apply, and one without a state at a hold is "
                             f"left out of Sections 2-3c with the reason")
    parser.add_argument("--no-time-domain", action="store_true",
                        help="leave out the closed-loop runs of the erection cases")
    parser.add_argument("--no-estimates", action="store_true",
                        help="leave out the loops measured on the nonlinear closed loop "
                             "(Section 2b: two compiled runs per controller, loop and "
                             "setting)")
    parser.add_argument("--params", metavar="FILE.toml", type=pathlib.Path,
                        help="plant parameters in TOML (missing fields take the defaults)")
    add_gains_option(parser)
    # Shorter horizon for tests and quick looks; not part of the documented interface.
    parser.add_argument("--t-final", type=duration, default=None,
                        help=argparse.SUPPRESS)


def _run_report(args):
    from ..reports.frequency import FIGURE_DIR, HTML_NAME, MARKDOWN_NAME
    check_out(args.out, [HTML_NAME, MARKDOWN_NAME, f"{FIGURE_DIR}/bode_plant.png"])
    params = load_params(args.params)
    gains = load_gains(args.gains)
    controllers = _controllers(args)
    from ..reports.frequency import build_frequency_report
    rep = build_frequency_report(args.out, angles=args.angles, controllers=controllers,
                                 include_time_domain=not args.no_time_domain,
                                 include_estimates=not args.no_estimates,
                                 t_final=args.t_final, params=params, gains=gains,
                                 gains_source=args.gains, progress=_progress,
                                 command="erectctl report", before_writing=check_interrupt)
    print(f"wrote {rep.html}")
    print(f"wrote {rep.markdown} ({len(rep.figures)} figures in "
          f"{rep.markdown.parent / 'frequency'})")
    print(f"built in {rep.wall_s:.1f} s")
    return EXIT_OK


def commands():
    """The :class:`erectctl.cli.Command` entries of this module."""
    return [
        Command(
            name="report",
            help="write reports/frequency_domain.html and .md (linear design report)",
            description="Build the frequency-domain design report: holds at the erection "
                        "angles, Bode diagrams of the plant and of each controller's loop, "
                        "loop-at-a-time and disk margins, sampled-data margins, the limit "
                        "cycles the describing functions predict beside the runs' oscillation, the "
                        "Lambda check of Eq. 60 with "
                        "feasibility maps, a linear-versus-nonlinear step check and the "
                        "time-domain comparison of the controllers: the paper's four, "
                        "or those of --controllers and --controller, which also take your "
                        "own erectctl.Controller (FILE.py:OBJ, module:OBJ).  Writes one "
                        "self-contained HTML file (figures embedded) and a Markdown twin "
                        "with its figures in DIR/frequency.  Takes a few minutes with the "
                        "defaults; progress goes to stderr.",
            add_arguments=_report_arguments,
            run=_run_report),
    ]
