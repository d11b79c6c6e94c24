"""Checks of the values of a campaign spec, each naming the spec's key.

:func:`key_fail` raises :class:`erectctl.ParameterError` as
``campaign spec: <key>: <why>``; the other checks return the value or fail
so.  The spec modules (:mod:`~erectctl.campaign.spec`,
:mod:`~erectctl.campaign.uncertain`) read every TOML value through them;
:func:`key_checked` runs a check of :mod:`erectctl._validate` or
:mod:`erectctl.simulation.limits` with its message prefixed the same way.

Layer: campaign.  Imports the base layer only.
"""

import math
import re

from ..errors import ParameterError

__all__ = ["key_fail", "type_name", "key_number", "key_checked", "key_integer", "key_boolean",
           "key_string", "key_table", "key_known", "key_name", "quoted", "NAME"]

#: A name of a scenario, variant or fault: letters, digits, ``_ . + -``.
NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.+-]*$")


def key_fail(key, why):
    """Raise :class:`~erectctl.ParameterError` ``campaign spec: <key>: <why>``."""
    raise ParameterError(f"campaign spec: {key}: {why}")


def type_name(value):
    """The TOML kind of ``value`` in words ("a number", "a table", ...), for messages."""
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(value), type(value).__name__)


def key_number(key, value, *, lo=-math.inf, hi=math.inf, lo_open=False, hi_open=False):
    """``value`` as a finite float in [lo, hi] (open ends by ``lo_open`` / ``hi_open``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        key_fail(key, f"expected a number, got {type_name(value)} ({value!r})")
    value = float(value)
    if not math.isfinite(value):
        key_fail(key, f"{value!r} is not finite")
    if (value <= lo if lo_open else value < lo) or (value >= hi if hi_open else value > hi):
        left, right = "(" if lo_open else "[", ")" if hi_open else "]"
        key_fail(key, f"{value!r} is outside {left}{lo:g}, {hi:g}{right}")
    return value


def key_checked(check, key, *args, **kwargs):
    """``check(key, *args, **kwargs)`` of :mod:`erectctl._validate` or
    :mod:`erectctl.simulation.limits`, its error prefixed as the spec's."""
    try:
        return check(key, *args, **kwargs)
    except ParameterError as exc:
        raise ParameterError(f"campaign spec: {exc}") from None


def key_integer(key, value, lo=None):
    """``value`` if it is a TOML integer (not a boolean), at least ``lo`` when given."""
    if isinstance(value, bool) or not isinstance(value, int):
        key_fail(key, f"expected an integer, got {type_name(value)} ({value!r})")
    if lo is not None and value < lo:
        key_fail(key, f"{value!r} must be >= {lo}")
    return value


def key_boolean(key, value):
    """``value`` if it is true or false."""
    if not isinstance(value, bool):
        key_fail(key, f"expected true or false, got {type_name(value)} ({value!r})")
    return value


def key_string(key, value, choices=None):
    """``value`` if it is a string, one of ``choices`` when given."""
    if not isinstance(value, str):
        key_fail(key, f"expected a string, got {type_name(value)} ({value!r})")
    if choices is not None and value not in choices:
        key_fail(key, f"{value!r} is not one of {', '.join(map(repr, choices))}")
    return value


def key_table(key, value):
    """``value`` if it is a TOML table."""
    if not isinstance(value, dict):
        key_fail(key, f"expected a table, got {type_name(value)}")
    return value


def key_known(key, table, known):
    """Fail on the first key of ``table`` that is not in ``known``, naming it and ``known``."""
    unknown = sorted(set(table) - set(known))
    if unknown:
        where = f"{key}." if key else ""
        key_fail(where + unknown[0], f"unknown key; known here: {', '.join(known)}")


def key_name(key, value):
    """``value`` if it is a name (:data:`NAME`)."""
    if not NAME.match(value):
        key_fail(key, f"{value!r} is not a name (letters, digits, _ . + -)")
    return value


def quoted(name):
    """``name`` as a TOML key: quoted when it holds a dot (``"load.m"``)."""
    return f'"{name}"' if "." in name else name
