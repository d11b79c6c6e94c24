"""Command-line interface: ``erectctl <command> [options]``.

Each command is one :class:`Command` in :data:`COMMANDS`: a name, a one-line
help, a function that adds the command's options to its subparser and a
function that runs it with the parsed arguments and returns the exit status.
Each module of this package (:mod:`.plant`, :mod:`.analysis`,
:mod:`.gains`, :mod:`.simulate`, :mod:`.report`, :mod:`.precompile`,
:mod:`.campaign`, :mod:`.tune`) holds one command group and lists it in its ``commands()``;
adding a command means writing its two functions there and its entry in
``commands()``.

Exit status (:data:`~erectctl.cli.common.EXIT_OK` ...): 0 on success; 1 when
a run or a write fails; 2 for bad arguments, a bad parameter file or an
output location that cannot be written, found before any computation; 3 when
a run finished with a fatal warning: its load did not lift or did not reach
the end angle, or the integrator stopped early (``"ok": false`` in
``--json``); 130 on Ctrl-C; 141 when the reader of
stdout went away (``erectctl ... | head``).  Errors are one line
``erectctl: error: ...`` (2) or ``erectctl: <command> failed: ...`` (1) on
stderr, never a traceback; warnings of a run are lines ``erectctl: warning:
...`` on stderr.

Parsing imports nothing but argparse (``erectctl --help`` and a bad argument
take about 0.1 s and never wait for a compile); each command imports the
numerics it needs when it runs.

Examples
--------
Shell::

    erectctl --help
    erectctl plant --open-loop --out reports/
    erectctl plant --open-loop --u1 5 --u2 5 --t-final 25 --params my.toml

Layer: command line, the top.  May import every layer below.
"""

import os
import signal
import sys

from .._version import __version__
from ..errors import OutputError, ParameterError
from . import analysis as _analysis
from . import campaign as _campaign
from . import frest as _frest
from . import gains as _gains
from . import plant as _plant
from . import precompile as _precompile
from . import report as _report
from . import simulate as _simulate
from . import tune as _tune
from .common import (EXIT_BROKEN_PIPE, EXIT_FAILED, EXIT_INTERRUPTED, EXIT_USAGE,
                     PROG, ArgumentParser, Command, UsageError, check_interrupt,
                     matplotlib_config_dir, one_line, set_interrupted)

__all__ = ["main", "build_parser", "Command", "COMMANDS"]

#: Every command, in the order of ``erectctl --help``.
COMMANDS = (_plant.commands() + _analysis.commands() + _frest.commands() + _gains.commands()
            + _simulate.commands() + _report.commands() + _precompile.commands()
            + _campaign.commands() + _tune.commands())


def build_parser():
    """The :class:`argparse.ArgumentParser` of ``erectctl`` with every command."""
    parser = ArgumentParser(
        prog=PROG, description="Dual-cylinder erection mechanism of Zhu et al. (2022): "
                               "plant simulation and analysis on python-control.",
        epilog="Exit status: 0 success, 1 a run or write failed, 2 bad arguments, "
               "parameter file or output location, 3 a run not ok (load did not lift "
               "or erect, integrator stopped), "
               "130 interrupted.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="<command>", required=True)
    for cmd in COMMANDS:
        child = sub.add_parser(cmd.name, help=cmd.help, description=cmd.description)
        cmd.add_arguments(child)
        child.set_defaults(_run=cmd.run)
    return parser


def _on_sigint(_signum, _frame):
    set_interrupted(True)
    raise KeyboardInterrupt


def _install_sigint():
    try:
        return signal.signal(signal.SIGINT, _on_sigint)
    except ValueError:                  # not the main thread: leave the handler alone
        return None


def _run(args):
    try:
        return args._run(args)
    except BrokenPipeError:
        raise
    except (UsageError, ParameterError, OutputError) as exc:
        print(f"{PROG}: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        what = exc.strerror or str(exc)
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        print(f"{PROG}: {args.command} failed: {one_line(what + where)}", file=sys.stderr)
        return EXIT_FAILED
    except (RuntimeError, ValueError, ArithmeticError, MemoryError) as exc:
        print(f"{PROG}: {args.command} failed: {one_line(exc) or type(exc).__name__}",
              file=sys.stderr)
        return EXIT_FAILED


def _quiet_stdout():
    """Point stdout at /dev/null, so that the interpreter's last flush does not fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass


def main(argv=None):
    """Run the command line.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0 success, 1 failed run or write, 2 bad arguments,
        parameters or output location, 3 a run not ok (its load did not
        lift or erect, or the integrator stopped early), 130
        interrupted (one line ``erectctl: interrupted`` on stderr), 141 stdout
        closed by its reader (nothing printed).  ``--help``, ``--version``
        and argument errors raise :class:`SystemExit` with 0 or 2, as
        argparse does.
    """
    previous = _install_sigint()
    set_interrupted(False)
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit:
            sys.stdout.flush()          # --help into a closed pipe fails here, not at exit
            raise
        matplotlib_config_dir()         # HOME not writable: a private folder, not a warning
        status = _run(args)
        check_interrupt()               # an interrupt some library swallowed
        sys.stdout.flush()
        return status
    except KeyboardInterrupt:
        try:
            sys.stdout.flush()
        except (OSError, ValueError):
            pass
        print(f"{PROG}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        _quiet_stdout()
        return EXIT_BROKEN_PIPE
    finally:
        set_interrupted(False)
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
