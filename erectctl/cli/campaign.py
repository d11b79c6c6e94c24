"""Command-line entries of the robustness campaigns: ``erectctl campaign`` and
``erectctl campaign-overview``.

:func:`commands` returns the :class:`erectctl.cli.Command` entries that
:mod:`erectctl.cli` appends to its registry.  The work is done by
:func:`erectctl.campaign.run` and :func:`erectctl.reports.overview.write_overview`;
this module parses, prints and sets the exit status (0 done, 2 a bad spec,
arguments or campaign folder, or a folder another campaign is writing, all
found before any run and with nothing written; 1 the campaign could not
complete: its finished chunks are kept for ``--resume``; 130 on SIGINT
(Ctrl-C) and 143 on SIGTERM, each with one line ``erectctl: interrupted`` /
``erectctl: terminated`` within a second or two: the local workers are
stopped, not waited for, and a second signal prints nothing more).  Notes
(a stale lock taken over, workers capped at the cores, a chunk that could not
be read back and was recomputed) are lines ``erectctl: note: ...`` on stderr.

Examples
--------
Shell::

    erectctl campaign campaigns/load_uncertainty.toml --out reports/campaigns/load_uncertainty
    erectctl campaign spec.toml --workers 2 --json
    erectctl campaign spec.toml --gains soft.toml --out /data/soft   # every run with these gains
    erectctl campaign spec.toml --scheduler tcp://10.0.0.5:8786 --out /data/c1
    erectctl campaign spec.toml --out /data/c1 --resume     # after an interruption
    erectctl campaign-overview reports/campaigns/load_uncertainty reports/campaigns/faults \
        --out reports/robustness.md                          # the overview of campaigns
"""

import argparse
import contextlib
import json
import logging
import pathlib
import signal
import sys

from .common import (
    EXIT_INTERRUPTED,
    PROG,
    Command,
    UsageError,
    add_folders_report_arguments,
    add_gains_option,
    check_out,
    load_gains,
    write_folders_report,
)

__all__ = ["commands", "DEFAULT_OUT", "DEFAULT_OVERVIEW", "EXIT_TERMINATED"]

#: Exit status on SIGTERM (128 + 15).
EXIT_TERMINATED = 143
#: Loggers of Dask that would print tracebacks of a lost scheduler or worker.
_DASK_LOGGERS = ("distributed", "tornado", "asyncio", "bokeh")

#: Where a campaign goes without ``--out``: reports/campaigns/<spec name>.
DEFAULT_OUT = pathlib.Path("reports") / "campaigns"
#: The overview of ``erectctl campaign-overview`` without ``--out``.
DEFAULT_OVERVIEW = pathlib.Path("reports") / "robustness.md"


def _workers(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be at least 1")
    return value


def _arguments(parser):
    parser.add_argument("spec", type=pathlib.Path, metavar="SPEC.toml",
                        help="the campaign spec (docs/campaigns.md)")
    parser.add_argument("--out", type=pathlib.Path, default=None, metavar="DIR",
                        help=f"campaign folder: results.parquet, summary.json, report.html "
                             f"(default: {DEFAULT_OUT}/<campaign name>)")
    parser.add_argument("--workers", type=_workers, default=None, metavar="N",
                        help="local worker processes (default: every core)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run on the Dask distributed cluster of this scheduler "
                             "(tcp://host:port) instead of local processes")
    add_gains_option(parser)
    parser.add_argument("--resume", action="store_true",
                        help="complete the interrupted campaign in DIR without recomputing "
                             "its finished runs (a chunk that cannot be read is recomputed)")
    parser.add_argument("--force", action="store_true",
                        help="replace a campaign of another spec in DIR (refused without it)")
    parser.add_argument("--json", action="store_true",
                        help="print the summary as one JSON object (summary.json plus out, "
                             "wall_s, computed, executor)")
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress bar on stderr")
    parser.add_argument("--no-report", action="store_true", help=argparse.SUPPRESS)


def _print_summary(res, stream):
    s = res.summary
    scen = {g["scenario"] for g in s["groups"]}
    var = {g["variant"] for g in s["groups"]}
    print(f"campaign {s['campaign']}: {s['runs']} runs, {s['failures']} failed "
          f"({s['errors']} errors); {res.computed} computed in {res.wall_s:.1f} s "
          f"on {res.executor}", file=stream)
    for g in s["groups"]:
        me = g["tracking"]["Me"]
        sy = g["sync"]["Me"]
        label = "/".join(x for x, many in ((g["scenario"], len(scen) > 1),
                                             (g["variant"], len(var) > 1)) if many) or "-"
        tr = "-" if me is None else f"{me['p50']:.3g}/{me['p95']:.3g}/{me['max']:.3g}"
        sc = "-" if sy is None else f"{sy['p50']:.3g}/{sy['p95']:.3g}/{sy['max']:.3g}"
        yld = "-" if g["yield"] is None else f"{100 * g['yield']:.1f} %"
        print(f"  {label:<24} {g['controller']:<12} case {g['case']}  yield {yld:>7}  "
              f"tracking M_e p50/p95/max {tr} deg  sync {sc} mm", file=stream)
    rs = s.get("rank_stability")
    if rs:
        for kind in ("tracking", "sync"):
            f = rs[kind]["fraction"]
            print(f"  paper's {kind} order holds in "
                  f"{'-' if f is None else f'{100 * f:.1f} %'} of {rs[kind]['samples']} samples",
                  file=stream)
    for key, path in res.paths.items():
        if path.is_file():
            print(f"wrote {path}", file=stream)


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised as KeyboardInterrupt is for SIGINT (the campaign stops alike)."""


def _stop(signum, _frame):
    # the first signal stops the campaign; any further one is ignored, so that
    # the workers are stopped and one line printed whatever the operator does
    for other in (signal.SIGINT, signal.SIGTERM):
        signal.signal(other, signal.SIG_IGN)
    raise _Terminated if signum == signal.SIGTERM else KeyboardInterrupt


@contextlib.contextmanager
def _signals_stop_the_campaign():
    """SIGINT and SIGTERM raise in the main thread while the block runs."""
    try:
        old = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:                  # not the main thread: leave the handlers alone
        yield
        return
    try:
        yield
    finally:
        if all(signal.getsignal(s) is _stop for s in old):   # no signal came
            for s, handler in old.items():
                signal.signal(s, handler)


def _quiet_dask():
    """No log output of distributed (a lost scheduler is one line of ours, not 37 of its)."""
    for name in list(logging.root.manager.loggerDict) + list(_DASK_LOGGERS):
        if name.split(".")[0] in _DASK_LOGGERS:
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def _note(line):
    print(f"{PROG}: note: {line}", file=sys.stderr, flush=True)


def _run(args):
    from ..campaign import load_spec, run
    from ..campaign.executors import check_scheduler_address
    if not args.spec.is_file():
        raise UsageError(f"campaign spec {args.spec}: no such file")
    if args.scheduler is not None:
        check_scheduler_address(args.scheduler, "--scheduler")
    spec = load_spec(args.spec)
    if args.gains is not None:
        spec = spec.with_gains(load_gains(args.gains))
    out = args.out if args.out is not None else DEFAULT_OUT / spec.name
    check_out(out, ["results.parquet", "summary.json", "report.html", "report.md",
                    "campaign.json"])
    if args.scheduler is not None:
        try:
            import distributed  # noqa: F401  (its loggers exist once it is imported)
        except ImportError:
            raise UsageError("--scheduler needs dask's distributed package "
                             "(pip install distributed)") from None
        _quiet_dask()
    try:
        with _signals_stop_the_campaign():
            res = run(spec, out, workers=args.workers, scheduler=args.scheduler,
                      resume=args.resume, progress=not args.no_progress,
                      report=not args.no_report, force=args.force, on_note=_note,
                      command=" ".join([PROG] + sys.argv[1:]))
    except _Terminated:
        print(f"{PROG}: terminated; the finished chunks are kept in {out} (complete the "
              f"campaign with --resume)", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; the finished chunks are kept in {out} (complete the "
              f"campaign with --resume)", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:
        raise RuntimeError(f"cannot write to {out}: {exc.strerror or exc}") from None
    if args.json:
        print(json.dumps(dict(res.summary, out=str(res.out), wall_s=res.wall_s,
                              computed=res.computed, executor=res.executor,
                              recomputed_chunks=[{"chunk": c, "why": why}
                                                 for c, why in res.recomputed],
                              notes=list(res.notes))))
    else:
        _print_summary(res, sys.stdout)
    return 0


def _overview_arguments(parser):
    add_folders_report_arguments(
        parser, folders_help="campaign folders (erectctl campaign --out), in the overview's "
                             "order",
        out_help="the overview Markdown", default=DEFAULT_OVERVIEW)


def _overview(args):
    from ..reports.overview import write_overview
    return write_folders_report(args, write_overview, what="campaign")


def commands():
    """The :class:`erectctl.cli.Command` entries of this module."""
    return [
        Command(
            name="campaign",
            help="run a robustness campaign (Monte Carlo, faults) from a TOML spec",
            description="Run every controller of SPEC.toml on every case, sample of the "
                        "uncertain parameters and fault scenario, on local worker processes "
                        "or a Dask cluster; write DIR/results.parquet (one row per run), "
                        "DIR/summary.json (yield, percentiles of M_e, rank stability) and "
                        "DIR/report.html.  A run that fails is recorded, never aborts the "
                        "campaign; --resume completes an interrupted one.  The spec format "
                        "is in docs/campaigns.md.",
            add_arguments=_arguments,
            run=_run),
        Command(
            name="campaign-overview",
            help="write the overview of campaign folders (reports/robustness.md)",
            description="Read each campaign folder's summary.json and results.parquet and "
                        "write one Markdown overview: per campaign the set-up, the yields, "
                        "the M_e percentiles, the rank stability, the metrics against the "
                        "size of a swept fault (fixed against adaptive allocation), links to "
                        "its report and figures, and a list of what a designer should "
                        "conclude, computed from those numbers.  A folder without its "
                        "summary, or with a stale one, is refused (status 2).",
            add_arguments=_overview_arguments,
            run=_overview),
    ]
