"""Command-line entries of robust digital tuning: ``erectctl tune`` and
``erectctl tune-report``.

:func:`commands` returns the :class:`erectctl.cli.Command` entries that
:mod:`erectctl.cli` appends to its registry.  The work is done by
:func:`erectctl.tune.run` and :func:`erectctl.reports.tuning.write_tuning_report`
(``tune-report``: 0 written, 2 a folder that holds no complete study or a bad
``--out``, 1 the write failed); for ``tune`` this module parses, prints and sets the exit
status: 0 done; 2 a bad spec, arguments, ``--pick`` or study folder (another
spec's study, this spec's without ``--resume``, a folder another process is
writing), found before any trial; 1 a run or write failed; 130 on Ctrl-C,
with one line: the complete trials are kept in ``DIR/study.db`` and
``--resume`` continues the study (a Ctrl-C that arrives while the pool forks
a worker, where Python cannot raise it, stops the study after that trial).

Examples
--------
Shell::

    erectctl tune tunes/rise_tas.toml --out /data/rise_tas --workers 2
    erectctl tune tunes/rise_tas.toml --out /data/rise_tas --resume    # after a stop
    erectctl tune tunes/pid_cc.toml --out /data/pid --scheduler tcp://10.0.0.5:8786
    erectctl tune spec.toml --out /data/pareto --resume --pick 17      # a Pareto design
    erectctl tune-report reports/tunes/pid_cc reports/tunes/rise_tas \
        reports/tunes/rise_nn_tas --out reports/tuning.md             # the fair table
"""

import argparse
import json
import pathlib
import sys

from ..reports.format import format_gain
from .common import (EXIT_INTERRUPTED, PROG, Command, UsageError, add_folders_report_arguments,
                     check_interrupt, check_out, set_interrupted, write_folders_report)

__all__ = ["commands"]


def _count(text, least):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"{text!r} must be at least {least}")
    return value


def _arguments(parser):
    parser.add_argument("spec", type=pathlib.Path, metavar="SPEC.toml",
                        help="the tuning spec (docs/tuning.md)")
    parser.add_argument("--out", type=pathlib.Path, required=True, metavar="DIR",
                        help="study folder: study.db (optuna, SQLite), gains.toml, "
                             "summary.json, report.html")
    parser.add_argument("--workers", type=lambda t: _count(t, 1), default=None, metavar="N",
                        help="local worker processes (default: every core)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="evaluate the runs on the Dask cluster of this scheduler "
                             "(tcp://host:port) instead of local processes")
    parser.add_argument("--resume", action="store_true",
                        help="continue the study in DIR (a trial a kill left running is "
                             "evaluated again)")
    parser.add_argument("--pick", type=lambda t: _count(t, 0), default=None, metavar="N",
                        help="validate trial N (e.g. one of the Pareto front) too and write "
                             "its gains to gains.toml")
    parser.add_argument("--json", action="store_true",
                        help="print summary.json plus out, wall_s, computed, executor as one "
                             "JSON object")
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress bar on stderr")


def _fmt(v, unit=""):
    return "-" if v is None else f"{v:.4g}{unit}"


def _print_summary(res, stream):
    s = res.summary
    st, best = s["study"], s["best"]
    print(f"tune {s['tune']['controller']}: {st['complete']} trials complete "
          f"({st['feasible']} feasible, {st['failed']} failed), {res.computed} computed in "
          f"{res.wall_s:.1f} s on {res.executor}", file=stream)
    print(f"  best: trial {best['trial']} ({'feasible' if best['feasible'] else 'NOT feasible'})"
          f" " + ", ".join(f"{k} = {format_gain(v, 6)}" for k, v in best["gains"].items()),
          file=stream)
    for k, v in best["objectives"].items():
        print(f"    {k}: {_fmt(v)}", file=stream)
    for key, label in (("validation", "tuned"), ("picked_validation", "picked"),
                       ("paper_gains_validation", "paper gains")):
        v = s.get(key)
        if v is None:
            continue
        yld = "-" if v["yield"] is None else f"{100 * v['yield']:.1f} %"
        print(f"  held-out {label:<12} yield {yld:>7} of {v['runs']} runs; tracking M_e "
              f"p50/p95/max {_fmt(v['tracking']['p50'])}/{_fmt(v['tracking']['p95'])}/"
              f"{_fmt(v['tracking']['max'])} deg, sync {_fmt(v['sync']['p50'])}/"
              f"{_fmt(v['sync']['p95'])}/{_fmt(v['sync']['max'])} mm", file=stream)
    for _key, path in res.paths.items():
        if path.is_file():
            print(f"wrote {path}", file=stream)


def _note(line):
    print(f"{PROG}: note: {line}", file=sys.stderr, flush=True)


def _unraisable(info):
    """A Ctrl-C that Python could not raise (it came inside a hook, e.g. the logging
    module's at-fork handler as the pool forks a worker) is kept, not printed: the study
    stops after the trial in progress (``check_interrupt`` after each trial)."""
    if isinstance(info.exc_value, KeyboardInterrupt):
        set_interrupted(True)
        return
    sys.__unraisablehook__(info)


def _run(args):
    from ..campaign.executors import check_scheduler_address
    from ..tune import load_tune_spec, run
    from ..tune.study import OUTPUT_NAMES
    if not args.spec.is_file():
        raise UsageError(f"tune spec {args.spec}: no such file")
    if args.scheduler is not None:
        check_scheduler_address(args.scheduler, "--scheduler")
    spec = load_tune_spec(args.spec)
    check_out(args.out, OUTPUT_NAMES)
    previous = sys.unraisablehook
    sys.unraisablehook = _unraisable
    try:
        res = run(spec, out=args.out, workers=args.workers, scheduler=args.scheduler,
                  resume=args.resume, pick=args.pick, progress=not args.no_progress,
                  on_note=_note, on_trial=lambda *_told: check_interrupt(),
                  command=" ".join([PROG] + sys.argv[1:]))
        check_interrupt()               # one that came during the validation
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; the complete trials are kept in {args.out / 'study.db'} "
              f"(continue the study with --resume)", file=sys.stderr)
        set_interrupted(False)          # this line is the one: main prints no other
        return EXIT_INTERRUPTED
    finally:
        sys.unraisablehook = previous
    if args.json:
        print(json.dumps(dict(res.summary, out=str(res.out), wall_s=res.wall_s,
                              computed=res.computed, executor=res.executor,
                              notes=list(res.notes)), allow_nan=False))
    else:
        _print_summary(res, sys.stdout)
    return 0


#: The report of ``erectctl tune-report`` without ``--out``.
DEFAULT_REPORT = pathlib.Path("reports") / "tuning.md"


def _report_arguments(parser):
    add_folders_report_arguments(
        parser, folders_help="study folders (erectctl tune --out), in the report's order",
        out_help="the report Markdown", default=DEFAULT_REPORT)


def _report(args):
    from ..reports.tuning import write_tuning_report
    return write_folders_report(args, write_tuning_report, what="study")


def commands():
    """The :class:`erectctl.cli.Command` entries of this module."""
    return [
        Command(
            name="tune",
            help="tune a controller's gains on a campaign's scenario set (optuna)",
            description="Search the gains of SPEC.toml's design with optuna (TPE, CMA-ES or "
                        "NSGA-II) on the campaign's uncertain plant, faults, sample time, "
                        "delay and sensors (the same samples for every trial), under its "
                        "constraints; the study is kept in DIR/study.db and --resume "
                        "continues it after any stop.  The chosen design and the paper's "
                        "gains are validated on held-out samples and the nominal plant: "
                        "DIR/gains.toml (for every --gains), DIR/summary.json, "
                        "DIR/report.html.  The spec format is in docs/tuning.md.",
            add_arguments=_arguments,
            run=_run),
        Command(
            name="tune-report",
            help="write the fair table of tuning studies (reports/tuning.md)",
            description="Read each study folder's summary.json and study.db and write one "
                        "Markdown report: per controller the tuned design's held-out "
                        "validation beside the paper gains' (yield, tracking and sync M_e "
                        "p50/p95/max, relief openings, the nominal plant), the budget and "
                        "the search's tolerance, and the verdict against a held-out yield "
                        "of 95 %: met, or which check fails for which share of the held-out "
                        "samples, computed from those numbers.  A folder without a study's "
                        "summary is refused (status 2).",
            add_arguments=_report_arguments,
            run=_report),
    ]
