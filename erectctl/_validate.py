"""Checks of arguments and fields, with errors that name the argument, the value and the bound.

Each check returns the value converted to its plain Python type or raises
:class:`erectctl.ParameterError` (a :class:`ValueError`) whose message names
the argument, the value given and the bound it breaks, e.g.
``t_final = 1e+09 s is outside (0, 600] s``.  The public entry points
(:func:`erectctl.simulate`, :func:`erectctl.simulation.simulate_open_loop`,
:func:`erectctl.analysis.linearize`, the command line) call them before any
work, so that a bad argument fails at once, not after a compile or as a
traceback from deep inside numpy.

Layer: base (the standard library only).
"""

import math
import numbers

from .errors import ParameterError

__all__ = ["check_real", "check_field", "check_duration", "check_step", "check_int",
           "check_bool", "check_choice", "check_str", "interval_text", "number_text"]


def interval_text(lo, hi, lo_open=False, hi_open=False):
    """The interval from ``lo`` to ``hi`` as the messages write it, e.g. ``(0, 600]``."""
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def number_text(x):
    """A float as the messages write it: ``%g`` when that is exact, else its repr."""
    short = f"{x:g}"
    return short if float(short) == x else repr(x)


def _shown(value):
    """``value`` for a message: huge integers by their order of magnitude, long reprs cut."""
    if isinstance(value, numbers.Integral) and not isinstance(value, bool) \
            and abs(int(value)) >= 10**15:
        return f"~{'-' if value < 0 else ''}1e{int(math.log10(abs(int(value))))} (an integer)"
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _unit(unit):
    return f" {unit}" if unit and unit != "-" else ""


def check_real(name, value, *, lo=-math.inf, hi=math.inf, lo_open=False, hi_open=False,
               unit="", what=""):
    """``value`` as a finite float in the interval from ``lo`` to ``hi``.

    The one check of a real number in the package: arguments of the public
    functions, fields of the parameter, gain and sensor dataclasses.  Its
    messages name the argument, the value given and the bound, e.g.
    ``t_final = 1e+09 s is outside (0, 600] s`` or
    ``load.m = -1 kg is outside (0, inf) kg (mass of the load)``.

    Parameters
    ----------
    name : str
        The argument's name (a field as ``group.field``), for the message.
    value : object
        A real number (not a bool, a string or an array); numpy scalars count.
    lo, hi : float
        Bounds; ``lo_open`` / ``hi_open`` exclude them.
    unit : str
        Unit of the value, for the message ("-" or "" for none).
    what : str
        What the value means, appended to the message in parentheses.

    Returns
    -------
    float

    Raises
    ------
    ParameterError
    """
    rng = ("" if lo == -math.inf and hi == math.inf and not (lo_open or hi_open)
           else " in " + interval_text(lo, hi, lo_open, hi_open))
    note = f" ({what})" if what else ""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name} = {_shown(value)} has type {type(value).__name__}; "
                             f"expected a finite real number{rng}{_unit(unit)}{note}")
    try:
        x = float(value)
    except (OverflowError, ValueError):
        x = math.nan
    if not math.isfinite(x):
        raise ParameterError(f"{name} = {_shown(value)} is not a finite number; expected a finite "
                             f"real number{rng}{_unit(unit)}{note}")
    if (x < lo or x > hi or (lo_open and x == lo) or (hi_open and x == hi)):
        raise ParameterError(f"{name} = {number_text(x)}{_unit(unit)} is outside{rng[3:]}"
                             f"{_unit(unit)}{note}")
    return x


def check_field(name, value, meta):
    """``value`` checked against a dataclass field's metadata (``lo``, ``hi``, ``lo_open``,
    ``hi_open``, ``unit``, ``doc``): :func:`check_real` with those bounds."""
    return check_real(name, value, lo=meta["lo"], hi=meta["hi"], lo_open=meta["lo_open"],
                      hi_open=meta["hi_open"], unit=meta.get("unit", ""),
                      what=meta.get("doc", ""))


def check_duration(name, value, maximum, unit="s"):
    """``value`` as a duration in (0, ``maximum``] [s]."""
    return check_real(name, value, lo=0.0, hi=maximum, lo_open=True, unit=unit)


def check_step(name, value, minimum, maximum):
    """``value`` as a step in [``minimum``, ``maximum``] [s] (``minimum`` > 0)."""
    return check_real(name, value, lo=minimum, hi=maximum, unit="s")


def check_int(name, value, lo, hi):
    """``value`` as an int in [lo, hi] (integral floats such as 2001.0 are accepted)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name} = {value!r} has type {type(value).__name__}; expected "
                             f"an integer in [{lo}, {hi}]")
    if isinstance(value, numbers.Integral):
        n = int(value)
    else:
        x = float(value)
        if not (math.isfinite(x) and x == int(x)):
            raise ParameterError(f"{name} = {value!r} is not an integer; expected one in "
                                 f"[{lo}, {hi}]")
        n = int(x)
    if not lo <= n <= hi:
        raise ParameterError(f"{name} = {_shown(n)} is outside [{lo}, {hi}]")
    return n


def check_bool(name, value):
    """``value`` as a bool (``True``, ``False``, numpy's bools; not 0, 1 or strings)."""
    kind = type(value)
    if isinstance(value, bool) or (kind.__module__ == "numpy"
                                   and kind.__name__ in ("bool", "bool_")):
        return bool(value)
    raise ParameterError(f"{name} = {value!r} has type {type(value).__name__}; expected "
                         f"True or False")


def check_choice(name, value, choices):
    """``value`` if it is one of ``choices`` (compared by equality, same type)."""
    for choice in choices:
        if type(value) is type(choice) and value == choice:
            return value
    raise ParameterError(f"{name} = {value!r} is not one of {list(choices)}")


def check_str(name, value, allow_none=False):
    """``value`` if it is a string (or None with ``allow_none``)."""
    if value is None and allow_none:
        return None
    if not isinstance(value, str):
        raise ParameterError(f"{name} = {value!r} has type {type(value).__name__}; expected "
                             f"a string")
    return value
