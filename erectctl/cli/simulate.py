"""Command-line entries of the closed-loop runs: ``erectctl simulate`` and ``erectctl compare``.

:func:`commands` returns the :class:`erectctl.cli.Command` entries that
:mod:`erectctl.cli` appends to its registry.  The import of :mod:`erectctl.cli`
happens inside the functions, so either module can be imported first.  The
work is done by :mod:`erectctl.reports`; this module only parses, loads the
parameter files and prints.

Examples
--------
Shell::

    erectctl simulate --case 1                         # tables + erectctl-output/case1_*.png
    erectctl simulate --case 2 --controller RISE-TAS --json
    erectctl simulate --case 1 --params plant.toml --nominal model.toml --out /tmp/figs
    erectctl simulate --case 1 --gains my_gains.toml   # gains from 'erectctl gains --write'
    erectctl simulate --case 1 --controller RISE-NN-TAS --centres designed
    erectctl simulate --case 1 --sample-time 1e-3 --delay 5e-4 --sensors realistic
    erectctl simulate --case 1 --controller examples/pi_cross_coupling.py:PI_CC --json
    erectctl compare --out reports/                    # reports/paper_comparison.md
    erectctl compare --strict                          # status 3 if one of its runs is not ok
"""

import argparse
import json
import pathlib
import sys

from .common import (CENTRES_CHOICES, CONTROLLER_CHOICES, CONTROLLER_HELP, CONTROLLER_METAVAR,
                     DEFAULT_OUTPUT_DIR, ENGINE_CHOICES, EXIT_NOT_ERECTED, EXIT_OK, Command,
                     UsageError, add_gains_option, check_interrupt, check_out,
                     controller_argument, duration, finite_float, load_controller_option,
                     load_gains, load_params, print_diagnostics, refuse_for_own_controller)

__all__ = ["commands", "compare_status", "assumption_entries", "DEFAULT_FIGURE_DIR",
           "DEFAULT_REPORT_DIR"]

#: Where ``erectctl simulate`` writes its figures unless ``--out`` says otherwise:
#: not a tracked folder (``erectctl compare`` writes the committed reports/figures/).
DEFAULT_FIGURE_DIR = DEFAULT_OUTPUT_DIR
#: Where ``erectctl compare`` writes the report (figures in its ``figures/``).
DEFAULT_REPORT_DIR = pathlib.Path("reports")

_ALL = "all"
#: Sensor sets of ``--sensors``: exact readings with a rate sensor, or
#: :func:`erectctl.realistic_sensors`.
SENSOR_CHOICES = ("ideal", "realistic")
_FIGURES = ("tracking", "tracking_errors", "sync_errors", "nn_estimate", "inputs")


def _progress(line):
    print(f"erectctl: {line}", file=sys.stderr, flush=True)


def _add_common(parser):
    parser.add_argument("--engine", choices=ENGINE_CHOICES, default="compiled",
                        help="'compiled': fused closed loop and compiled BDF (fast); "
                             "'control': control.input_output_response on "
                             "erectctl.closed_loop (default: %(default)s)")
    # Shorter horizon for tests and quick looks; not part of the documented interface.
    parser.add_argument("--t-final", type=duration, default=None,
                        help=argparse.SUPPRESS)


# -- erectctl simulate ---------------------------------------------------------------

def _simulate_arguments(parser):
    parser.add_argument("--case", type=int, choices=(1, 2), default=1,
                        help="erection case of Section 4: 1 slow, 2 fast (default: %(default)s)")
    parser.add_argument("--controller", type=_controller_or_all, default=_ALL,
                        metavar=CONTROLLER_METAVAR,
                        help=f"controller to run, or 'all' for the four of the paper "
                             f"(default: %(default)s): {CONTROLLER_HELP}; --gains and "
                             f"--centres are for the paper's controllers")
    parser.add_argument("--params", metavar="FILE.toml", type=pathlib.Path,
                        help="true plant parameters in TOML (missing fields take the "
                             "defaults); the controllers keep their nominal model")
    parser.add_argument("--nominal", metavar="FILE.toml", type=pathlib.Path,
                        help="the controllers' nominal model in TOML (default: "
                             "erectctl.nominal_parameters() of the default plant)")
    add_gains_option(parser)
    parser.add_argument("--centres", choices=CENTRES_CHOICES, default="paper",
                        help="RISE-NN-TAS's hidden layer: 'paper' (the paper's centres, "
                             "b = 10, unscaled input) or 'designed' (K-means on the scaled "
                             "input along the references, widths from the centre spacing, "
                             "Gamma matched on the mean equivalent integral gain; two extra "
                             "runs) (default: %(default)s)")
    _add_common(parser)
    sampled = parser.add_argument_group(
        "sampled-data control", "run the controllers as digital controllers (compiled engine)")
    sampled.add_argument("--sample-time", type=finite_float, default=None, metavar="S",
                         help="sample time T [s] of the controllers (zero-order hold), in "
                              "[1e-5, 0.1]; default: continuous controllers")
    sampled.add_argument("--delay", type=finite_float, default=None, metavar="S",
                         help="computation delay [s], in [0, T] (default: 0)")
    sampled.add_argument("--sensors", choices=SENSOR_CHOICES, default=None,
                         help="'ideal': exact readings and a rate sensor (default); "
                              "'realistic': erectctl.realistic_sensors() (17-bit encoder, no "
                              "rate sensor, 16-bit pressure transducers with noise, 1 um "
                              "extensions)")
    sampled.add_argument("--seed", type=int, default=0,
                         help="seed of the sensors' noise (default: %(default)s)")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object {case, engine, ok, results: [{controller, "
                             "ok, tracking {Me, mu, sigma, unit}, sync {...}, events, warnings, "
                             "wall_s, ...}]} instead of the tables; figures only with an "
                             "explicit --out")
    parser.add_argument("--out", type=pathlib.Path, default=None, metavar="DIR",
                        help=f"directory for the figures case<N>_*.png (created if missing; "
                             f"default: {DEFAULT_FIGURE_DIR}/)")


def _controller_or_all(text):
    return text if text == _ALL else controller_argument(text)


def _controllers(args):
    """The controllers of ``--controller``: paper names, or the one user Controller."""
    if args.controller == _ALL:
        return CONTROLLER_CHOICES
    ctrl = load_controller_option(args.controller)
    refuse_for_own_controller(ctrl, args.controller, [("--gains", args.gains is not None),
                                                      ("--centres", args.centres != "paper")])
    return (ctrl,)


def _load_models(args):
    """(true plant, nominal model) of ``--params`` and ``--nominal``."""
    params = load_params(args.params)
    if args.nominal is None:
        from ..controllers.nominal import nominal_parameters
        return params, nominal_parameters()
    return params, load_params(args.nominal)


def _sampling(args):
    """(sample_time, delay, sensors) of the sampled-data options, checked before any run."""
    if args.sample_time is None:
        for option, value in (("--delay", args.delay), ("--sensors", args.sensors)):
            if value is not None:
                raise UsageError(f"{option} needs --sample-time (a continuous controller has "
                                 "no computation delay and exact readings)")
        return None, 0.0, None
    if args.seed < 0:
        raise UsageError(f"--seed = {args.seed} must be a non-negative integer")
    from ..errors import ParameterError
    from ..model.sensors import Sensors, realistic_sensors
    from ..simulation.sampled import check_sampling
    sensors = (realistic_sensors(args.seed) if args.sensors == "realistic"
               else Sensors(seed=args.seed))
    try:
        T, tau, sensors = check_sampling(args.sample_time, args.delay, sensors,
                                         engine=args.engine,
                                         names={"sample_time": "--sample-time",
                                                "delay": "--delay"})
    except ParameterError as exc:
        raise UsageError(str(exc)) from None
    return T, tau, sensors


def _status(runs, stream):
    """Print the warnings of every run; EXIT_NOT_ERECTED if one is not ok."""
    status = EXIT_OK
    for name, res in runs.results.items():
        print_diagnostics(f"case {runs.case}, {name}", res, stream)
        if not res.ok:
            status = EXIT_NOT_ERECTED
    return status


def _run_simulate(args):
    out_dir = DEFAULT_FIGURE_DIR if args.out is None else args.out
    figures = args.out is not None or not args.json
    if figures:
        check_out(out_dir, [f"case{args.case}_{name}.png" for name in _FIGURES])
    params, nominal = _load_models(args)
    gains = load_gains(args.gains)
    sample_time, delay, sensors = _sampling(args)
    names = _controllers(args)
    from ..analysis.network import network_choice
    from ..reports import format_tables, run_case, summary_json, write_figures
    centres = None
    if args.centres != "paper" and "RISE-NN-TAS" in names:
        import dataclasses

        from ..controllers.gainfile import GainSet
        _progress(f"designing the network ({args.centres} centres)")
        gains = GainSet() if gains is None else gains
        centres, rise = network_choice(args.centres, params, nominal, gains.rise)
        gains = dataclasses.replace(gains, rise=rise)
    runs = run_case(args.case, names, params=params, nominal=nominal, engine=args.engine,
                    t_final=args.t_final, progress=_progress, gains=gains, centres=centres,
                    sample_time=sample_time, delay=delay, sensors=sensors)
    check_interrupt()
    paths = write_figures(runs, out_dir) if figures else {}
    status = _status(runs, sys.stderr)
    if args.json:
        print(json.dumps(summary_json(runs), allow_nan=False))
        stream = sys.stderr
    else:
        print(format_tables(runs), end="")
        stream = sys.stdout
    for path in paths.values():
        print(f"wrote {path}", file=stream)
    return status


# -- erectctl compare ----------------------------------------------------------------

def _compare_arguments(parser):
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_REPORT_DIR, metavar="DIR",
                        help="directory of paper_comparison.md; figures go to DIR/figures "
                             "(created if missing; default: %(default)s/)")
    parser.add_argument("--assumption-specs", type=pathlib.Path, default=pathlib.Path("campaigns"),
                        metavar="DIR",
                        help="folder of the assumption campaign specs (assumptions_*.toml), "
                             "whose results in OUT/campaigns/<name>/ make the section 'What "
                             "our assumptions decide' (default: %(default)s/; none there: no "
                             "section)")
    parser.add_argument("--strict", action="store_true",
                        help="exit with status 3 when one of the eight runs (four "
                             "controllers, two cases) is not ok; default: status 0 once the "
                             "report is written, which records the runs that are not ok")
    _add_common(parser)


def _fatal_kinds(result):
    """The kinds of the fatal warnings of a run (why it is not ok), sorted."""
    return sorted({w.kind for w in result.warnings if w.fatal})


def compare_status(all_runs, path, strict=False):
    """The exit status of ``erectctl compare`` once its report is written, and its summary.

    The report is the product of ``compare``: a run of the eight that is not
    ok (e.g. RISE-NN-TAS losing the reference in case 2 on the default
    plant) is one of its findings, recorded in the report, so the status is
    :data:`EXIT_OK` and one line on stderr lists those runs; ``strict`` (the
    ``--strict`` option, for a check that every run erects) makes it
    :data:`EXIT_NOT_ERECTED`.

    Parameters
    ----------
    all_runs : sequence of CaseRuns
        The runs of the report (:func:`erectctl.reports.run_case`).
    path : path-like
        The report written.
    strict : bool
        Status 3 when a run is not ok.

    Returns
    -------
    status : int
    summary : str or None
        The stderr line naming the runs that are not ok and why (the kinds
        of their fatal warnings), or None when every run is ok.
    """
    failed = [f"case {runs.case} {name} ({', '.join(_fatal_kinds(res)) or 'not ok'})"
              for runs in all_runs for name, res in runs.results.items() if not res.ok]
    if not failed:
        return EXIT_OK, None
    total = sum(len(runs.results) for runs in all_runs)
    status = EXIT_NOT_ERECTED if strict else EXIT_OK
    summary = (f"erectctl compare: {len(failed)} of {total} runs not ok, recorded in {path}: "
               f"{'; '.join(failed)} (exit status {status}"
               f"{'' if strict else '; --strict makes it 3'})")
    return status, summary


def assumption_entries(spec_dir, out):
    """The assumption campaigns of ``spec_dir`` (``assumptions_*.toml``) and the state of
    their folders ``out/campaigns/<name>/``.

    Returns
    -------
    list of dict
        ``{"name", "spec", "folder", "state"}`` (state: ``ok`` when the folder's
        ``campaign.json`` has the spec's fingerprint, ``stale`` when another,
        ``missing`` without one), sorted by name.

    Raises
    ------
    ParameterError
        A spec that does not load (naming it and the key).
    """
    import json

    from ..campaign.spec import load_spec
    from ..reports.assumptions import ASSUMPTION_PREFIX
    entries = []
    for path in sorted(pathlib.Path(spec_dir).glob(f"{ASSUMPTION_PREFIX}*.toml")):
        spec = load_spec(path)
        folder = pathlib.Path(out) / "campaigns" / spec.name
        manifest = folder / "campaign.json"
        state = "missing"
        if manifest.is_file():
            try:
                found = json.loads(manifest.read_text(encoding="utf-8")).get("fingerprint")
            except (OSError, ValueError):
                found = None
            state = "ok" if found == spec.fingerprint() else "stale"
        entries.append({"name": spec.name, "spec": path, "folder": folder, "state": state})
    return entries


def _run_compare(args):
    command = "erectctl compare"
    if args.engine != "compiled":
        command += f" --engine {args.engine}"
    if args.t_final is not None:
        command += f" --t-final {args.t_final:g}"
    check_out(args.out, [])             # the folder at once, before the reports' imports
    from ..reports.comparison import FIGURE_DIR, REPORT_NAME
    from ..reports.comparison_figures import ENERGY_FIGURE, figure_files
    check_out(args.out, [REPORT_NAME, f"{FIGURE_DIR}/{ENERGY_FIGURE}"]
              + [f"{FIGURE_DIR}/{f}" for case in (1, 2) for f in figure_files(case)])
    from ..reports import run_case, write_comparison
    # the specs are checked before the runs: a bad one costs nothing
    assumptions = assumption_entries(args.assumption_specs, args.out)
    all_runs = [run_case(case, engine=args.engine, t_final=args.t_final, progress=_progress)
                for case in (1, 2)]
    check_interrupt()
    path = write_comparison(args.out, command=command, runs=all_runs, progress=_progress,
                            assumptions=assumptions or None)
    for runs in all_runs:
        _status(runs, sys.stderr)
    status, summary = compare_status(all_runs, path, strict=args.strict)
    if summary is not None:
        print(summary, file=sys.stderr)
    print(f"wrote {path}")
    return status


def commands():
    """The :class:`erectctl.cli.Command` entries of this module."""
    return [
        Command(
            name="simulate",
            help="run the paper's controllers (or your own) on an erection case",
            description="Simulate RISE-NN-TAS, RISE-TAS, RFC-TAS and PID-CC (or one of "
                        "them, or your own erectctl.Controller given as --controller "
                        "FILE.py:OBJ or package.module:OBJ) on case 1 or 2 of Section 4.  "
                        "Prints the tracking [deg] and synchronisation [mm] indexes M_e, "
                        "mu, sigma like the paper's "
                        "Tables 2-5 and writes figures like its Figures 10-17 to DIR "
                        "(default: erectctl-output/); --json prints one JSON object "
                        "instead.  Progress and the warnings of each run (relief valve, "
                        "pump saturation, cavitation margin, a load that did not lift or "
                        "erect) go to stderr.  Exit status 3 if a run is not ok.",
            add_arguments=_simulate_arguments,
            run=_run_simulate),
        Command(
            name="compare",
            help="write reports/paper_comparison.md (our runs beside Tables 2-5)",
            description="Run the four controllers on both cases, write the figures to "
                        "DIR/figures and DIR/paper_comparison.md: our indexes beside the "
                        "paper's Tables 2-5, the figures, PASS/FAIL checks of the paper's "
                        "claims, the warnings of each run and a discussion of the "
                        "differences.  Takes a few minutes; progress of every run, also "
                        "of the studies, goes to stderr.  Exit status 0 once the report is "
                        "written, also when some of its eight runs are not ok (the report "
                        "records them and one stderr line lists them); with --strict, 3 "
                        "if one of them is not ok.",
            add_arguments=_compare_arguments,
            run=_run_compare),
    ]
