"""Shared pieces of the command line: the parser, the command record, argument types.

Parsing needs nothing but argparse: the lists of choices the parser offers
(controllers, engines, the default angles and gains) are literal copies of
the package's, so that ``erectctl --help`` and a bad argument answer at once
without importing numpy, numba or python-control (``tests/test_cli.py``
checks that the copies equal the originals and that parsing imports no
numerics).  The numerics are imported by each command's ``run`` function.

Layer: command line.
"""

import argparse
import contextlib
import math
import os
import pathlib
import re
import sys
from dataclasses import dataclass
from typing import Callable

__all__ = ["PROG", "Command", "ArgumentParser", "UsageError", "one_line", "finite_float",
           "positive_float", "duration", "volts", "add_params_option", "load_params",
           "add_gains_option", "load_gains",
           "refuse_for_own_controller", "own_hold_state_is_usage",
           "check_out", "add_folders_report_arguments", "write_folders_report",
           "interrupted", "check_interrupt", "EXIT_OK", "EXIT_FAILED",
           "EXIT_USAGE", "EXIT_NOT_ERECTED", "EXIT_INTERRUPTED", "EXIT_BROKEN_PIPE",
           "set_interrupted",
           "CONTROLLER_CHOICES", "CENTRES_CHOICES", "ENGINE_CHOICES", "T_FINAL_MAX", "U_LIMIT",
           "DEFAULT_ANGLES", "PAPER_LAMBDA_GAINS", "DEFAULT_OUTPUT_DIR", "print_diagnostics",
           "matplotlib_config_dir", "controller_argument", "load_controller_option",
           "CONTROLLER_METAVAR", "CONTROLLER_HELP"]

PROG = "erectctl"

#: Exit statuses of ``erectctl`` (README, "Command line").
EXIT_OK = 0
EXIT_FAILED = 1          # a run or a write failed (one line on stderr)
EXIT_USAGE = 2           # bad arguments, parameter file or output location (nothing computed)
EXIT_NOT_ERECTED = 3     # a run finished with a fatal warning ("ok": false): the load did
                         # not lift or reach the end angle, or the integrator stopped early
EXIT_INTERRUPTED = 130   # Ctrl-C (SIGINT): one line on stderr, no output written
EXIT_BROKEN_PIPE = 141   # stdout closed by the reader (128 + SIGPIPE), quietly

# Copies of the package's lists, so that parsing imports no numerics; the tests
# check them against erectctl.CONTROLLER_NAMES, erectctl.simulation.ENGINES,
# erectctl.simulation.T_FINAL_MAX, erectctl.simulation.limits.U_LIMIT,
# erectctl.reports.frequency.DEFAULT_ANGLES and erectctl.analysis.PAPER_LAMBDA_GAINS.
CONTROLLER_CHOICES = ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC")
#: RISE-NN-TAS's hidden layers (erectctl.analysis.network.CENTRES_CHOICES).
CENTRES_CHOICES = ("paper", "designed")
ENGINE_CHOICES = ("compiled", "control")
T_FINAL_MAX = 600.0
U_LIMIT = 1e3
DEFAULT_ANGLES = (5, 15, 30, 45, 60, 75, 85)
PAPER_LAMBDA_GAINS = {"k1": 10.0, "k2": 10.0, "k3": 30.0, "k4": 30.0, "kr": 20.0}

#: Where commands whose output is not a committed report write by default
#: (``erectctl simulate``, ``erectctl plant``): in the working directory, never
#: a tracked folder of the repository (``.gitignore`` lists it).
DEFAULT_OUTPUT_DIR = pathlib.Path("erectctl-output")


class ArgumentParser(argparse.ArgumentParser):
    """An argparse parser whose errors are a single line on stderr (status 2)."""

    def error(self, message):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {one_line(message)} "
                              f"(see '{self.prog} --help')\n")


_UNPRINTABLE = re.compile(r"[^\S ]|[\x00-\x1f\x7f-\x9f\u200b-\u200f\u202a-\u202e\u2066-\u2069]")


def one_line(message, limit=2000):
    """``message`` on one line: whitespace runs become one space, control and
    bidirectional characters are escaped, and the text is cut at ``limit``."""
    text = " ".join(str(message).split())
    text = _UNPRINTABLE.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), text)
    return text if len(text) <= limit else text[:limit - 3] + "..."


class UsageError(Exception):
    """Bad input detected after parsing (e.g. a bad parameter file); status 2."""


@dataclass(frozen=True)
class Command:
    """One subcommand of the command line.

    Parameters
    ----------
    name : str
        The word after ``erectctl``.
    help : str
        One line shown by ``erectctl --help``.
    description : str
        Paragraph shown by ``erectctl <name> --help``.
    add_arguments : callable
        ``add_arguments(parser)`` adds the command's options.
    run : callable
        ``run(args) -> int`` executes it and returns the exit status.
    """

    name: str
    help: str
    description: str
    add_arguments: Callable
    run: Callable


# -- interrupts --------------------------------------------------------------------

_INTERRUPT = {"received": False}


def interrupted():
    """True once SIGINT arrived during :func:`erectctl.cli.main` (even if a library
    swallowed the KeyboardInterrupt it raised)."""
    return _INTERRUPT["received"]


def set_interrupted(received):
    """Record whether SIGINT arrived (the handler of :func:`erectctl.cli.main` sets it,
    ``main`` clears it before and after a command)."""
    _INTERRUPT["received"] = bool(received)


def check_interrupt():
    """Raise KeyboardInterrupt if SIGINT arrived; commands call it before writing
    or printing their results, so that an interrupt a library swallowed still stops them."""
    if _INTERRUPT["received"]:
        raise KeyboardInterrupt


# -- argument types ----------------------------------------------------------------

def finite_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive_float(text):
    value = finite_float(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"{text!r} must be positive")
    return value


def duration(text):
    """A duration in (0, T_FINAL_MAX] [s]."""
    value = finite_float(text)
    if not 0.0 < value <= T_FINAL_MAX:
        raise argparse.ArgumentTypeError(f"{text!r} must lie in (0, {T_FINAL_MAX:g}] [s]")
    return value


def volts(text):
    """A pump command in [-U_LIMIT, U_LIMIT] [V]."""
    value = finite_float(text)
    if not -U_LIMIT <= value <= U_LIMIT:
        raise argparse.ArgumentTypeError(f"{text!r} must lie in [{-U_LIMIT:g}, {U_LIMIT:g}] [V]")
    return value


#: The metavar of every ``--controller`` option.
CONTROLLER_METAVAR = "NAME|FILE.py:OBJ|module:OBJ"
#: What every ``--controller`` option accepts (appended to its help).
CONTROLLER_HELP = (f"a paper controller ({', '.join(CONTROLLER_CHOICES)}) or your own "
                   "erectctl.Controller as FILE.py:OBJ (path relative to the working "
                   "directory) or package.module:OBJ")


def controller_argument(text):
    """A ``--controller`` value: a paper name, or a reference ``target:OBJ`` (checked when
    the command runs: loading it imports the user's code, which parsing never does)."""
    if text in CONTROLLER_CHOICES or ":" in text:
        return text
    raise argparse.ArgumentTypeError(
        f"unknown controller {text!r}; choose from {', '.join(CONTROLLER_CHOICES)}, or give "
        f"your own as FILE.py:OBJ or package.module:OBJ")


def load_controller_option(text, option="--controller"):
    """The paper name or the :class:`erectctl.Controller` that ``text`` names.

    Through :func:`erectctl.controllers.reference.load_controller`, the one
    resolver of controller references.

    Raises
    ------
    UsageError
        One line naming ``option``, the reference and what is wrong (a file
        that fails to import, a missing name, an object that is not a
        Controller).
    """
    from ..controllers.reference import load_controller
    from ..errors import ParameterError
    try:
        return load_controller(text)
    except ParameterError as exc:
        raise UsageError(f"{option}: {exc}") from None


def refuse_for_own_controller(controller, text, options):
    """Refuse the paper controllers' options for a user's :class:`erectctl.Controller`.

    ``options`` are (option, given) pairs; a Controller (not a paper name, not
    None) with any option given is a :class:`UsageError` naming the option and
    the controller, which carries its own parameters.
    """
    if controller is None or isinstance(controller, str):
        return
    for option, given in options:
        if given:
            raise UsageError(f"{option} is for the paper's controllers; controller "
                             f"{controller.name!r} of {text} carries its own parameters")


@contextlib.contextmanager
def own_hold_state_is_usage(controller, text):
    """Inside: a user's Controller without a state at the hold is a usage error.

    :class:`erectctl.errors.HoldStateError` of a user's ``controller`` (given
    as ``--controller text``) becomes one :class:`UsageError` line (exit 2):
    the controller lacks what a linear model needs, found before any
    simulation.  For a paper controller it propagates.
    """
    from ..errors import HoldStateError
    try:
        yield
    except HoldStateError as exc:
        if controller is None or isinstance(controller, str):
            raise
        raise UsageError(f"--controller {text}: {exc}") from None


def add_params_option(parser):
    parser.add_argument("--params", metavar="FILE.toml", type=pathlib.Path,
                        help="parameter set in TOML (missing fields take the defaults; "
                             "see erectctl.Parameters.to_toml)")


def load_params(path):
    """The :class:`erectctl.Parameters` of ``--params`` (defaults if None).

    Raises
    ------
    UsageError
        If the file cannot be read, is not UTF-8 text (a binary file), is
        too large, is not well-formed TOML (also: nested too deeply) or does
        not describe a valid parameter set; the message names the file and,
        where there is one, the field.
    """
    from ..errors import ParameterError
    from ..model.parameters import Parameters, parse_toml, read_text_file
    if path is None:
        return Parameters()
    try:
        text = read_text_file(path)
        data = parse_toml(text, str(path))
    except ParameterError as exc:
        raise UsageError(str(exc)) from None
    try:
        return Parameters.from_dict(data)
    except ParameterError as exc:
        raise UsageError(f"{path}: {exc}") from None
    except (TypeError, ValueError, ArithmeticError, RecursionError) as exc:
        # anything the checks of Parameters did not foresee is still a bad file
        raise UsageError(f"{path}: not a valid parameter set: {exc}") from None


def add_gains_option(parser):
    parser.add_argument("--gains", metavar="FILE.toml", type=pathlib.Path,
                        help="gain file in TOML ([rise], [pid], [allocation]; missing fields "
                             "take the paper's gains; 'erectctl gains --write FILE' writes "
                             "the template)")


def load_gains(path):
    """The :class:`erectctl.controllers.gainfile.GainSet` of ``--gains`` (None if no file).

    Raises
    ------
    UsageError
        As :func:`load_params`, for a gain file.
    """
    if path is None:
        return None
    from ..controllers.gainfile import GainSet
    from ..errors import ParameterError
    try:
        return GainSet.from_toml(path)
    except ParameterError as exc:
        raise UsageError(str(exc)) from None
    except (TypeError, ValueError, ArithmeticError, RecursionError) as exc:
        raise UsageError(f"{path}: not a valid gain file: {exc}") from None


def check_out(path, names, option="--out"):
    """Check the output directory ``path`` and the files ``names`` in it before any work.

    Raises
    ------
    UsageError
        Naming ``option`` and what is wrong (:func:`erectctl._io.check_output_dir`).
    """
    from .._io import check_output_dir
    from ..errors import OutputError
    try:
        check_output_dir(path, names, what=option)
    except OutputError as exc:
        raise UsageError(str(exc)) from None
    return path


def add_folders_report_arguments(parser, *, folders_help, out_help, default):
    """The arguments of a command that reports on output folders: ``DIR...`` and
    ``--out FILE`` (``default`` without it)."""
    parser.add_argument("folders", type=pathlib.Path, nargs="+", metavar="DIR",
                        help=folders_help)
    parser.add_argument("--out", type=pathlib.Path, default=default, metavar="FILE",
                        help=f"{out_help} (default: {default})")


def write_folders_report(args, write, *, what):
    """Write the report of ``args.folders`` into ``args.out`` with ``write(folders, out)``.

    Each folder must exist (``what`` names it in the error) and ``args.out`` be
    writable before any folder is read; an OS error while writing is one line.

    Returns
    -------
    int
        The exit status, 0.
    """
    for folder in args.folders:
        if not folder.is_dir():
            raise UsageError(f"{what} folder {folder}: no such folder")
    check_out(args.out.parent if str(args.out.parent) else pathlib.Path("."), [args.out.name])
    try:
        path = write(args.folders, args.out)
    except OSError as exc:
        raise RuntimeError(f"cannot write {args.out}: {exc.strerror or exc}") from None
    print(f"wrote {path}")
    return 0


def print_diagnostics(label, result, stream):
    """Print the warnings of a run on ``stream``: ``erectctl: warning: <label>: ...``."""
    for w in result.warnings:
        level = "error" if w.fatal else "warning"
        print(f"{PROG}: {level}: {label}: {one_line(w.message)}", file=stream)


# -- matplotlib without a writable HOME ----------------------------------------------

def _matplotlib_default_dir():
    """matplotlib's configuration (and cache) folder when ``MPLCONFIGDIR`` is not set."""
    if sys.platform.startswith(("linux", "freebsd")):
        xdg = os.environ.get("XDG_CONFIG_HOME", "")
        base = xdg if os.path.isabs(xdg) else os.path.join(os.path.expanduser("~"), ".config")
        return os.path.join(base, "matplotlib")
    if sys.platform == "win32":
        return None                     # matplotlib's own choice (%LOCALAPPDATA%)
    return os.path.join(os.path.expanduser("~"), ".matplotlib")


def _can_write_below(path):
    """True when ``path`` is a writable folder or could be made (probes, creates nothing)."""
    while not os.path.lexists(path):
        parent = os.path.dirname(path)
        if parent == path:
            return False
        path = parent
    return os.path.isdir(path) and os.access(path, os.W_OK | os.X_OK)


def matplotlib_config_dir():
    """Point ``MPLCONFIGDIR`` at a private folder when matplotlib's default is not writable.

    Without a writable HOME, matplotlib makes a temporary folder at every
    import, prints a warning about ``MPLCONFIGDIR`` and rebuilds its font
    cache.  Called by :func:`erectctl.cli.main` before a command runs (never
    for ``--help``): where ``MPLCONFIGDIR`` is unset and matplotlib's folder
    cannot be made or written, it becomes the private
    ``$TMPDIR/erectctl-<uid>/matplotlib`` (:func:`erectctl._jit.private_temp_dir`:
    0700, owned by this user), which later runs reuse; where that cannot be
    made either, a temporary folder removed at exit (as matplotlib would make,
    without its two lines of warning).  Nothing changes when no folder at all
    can be made (matplotlib then decides).

    Returns
    -------
    str or None
        The folder set, or None when nothing was changed.
    """
    if os.environ.get("MPLCONFIGDIR") or "matplotlib" in sys.modules:
        return None
    default = _matplotlib_default_dir()
    if default is None:
        return None
    if _can_write_below(default):
        return None
    from .._jit import private_temp_dir
    path = private_temp_dir("matplotlib")
    if path is None:                    # what matplotlib does then, without its warning
        import atexit
        import shutil
        import tempfile
        try:
            path = tempfile.mkdtemp(prefix="erectctl-matplotlib-")
        except OSError:
            return None
        atexit.register(shutil.rmtree, path, True)
    os.environ["MPLCONFIGDIR"] = path
    return path
