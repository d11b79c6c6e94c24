"""Number formats and labels shared by the report writers.

Every report turns its numbers into text through these functions, so that
one quantity reads the same in the paper comparison, the frequency-domain
report and the campaign reports.  They format; they compute nothing.

Layer: reports.  Imports nothing of the package.
"""

import enum
import math
import re

__all__ = ["format_number", "format_optional", "format_gain", "sig4", "hz", "ms", "yes",
           "percent", "slug", "KN", "ERROR_UNITS", "ERROR_LABELS", "INDEX_METRICS"]

#: Newtons to kilonewtons [kN/N].
KN = 1e-3
#: Unit of each error kind of Eqs. 69-71 as the reports give it.
ERROR_UNITS = {"tracking": "deg", "sync": "mm"}
#: What each error kind is.
ERROR_LABELS = {"tracking": "tracking error theta - x1d",
                "sync": "synchronisation error x_p1 - x_p2"}
#: The indexes of Eqs. 69-71: (attribute of a metric, label).
INDEX_METRICS = (("Me", "M_e"), ("mu", "mu"), ("sigma", "sigma"))


def format_number(value, digits=4):
    """A float for a table: ``inf``, ``-`` for NaN, else ``digits`` significant digits."""
    v = float(value)
    if math.isnan(v):
        return "-"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.{digits}g}"


def format_optional(value, digits=3):
    """:func:`format_number` of ``value``, ``-`` for None (a statistic not computed)."""
    return "-" if value is None else format_number(value, digits)


def format_gain(value, digits=4):
    """A gain's value: an option (``collision = "full"``, a string or an enum) as its
    name, a number with ``digits`` significant digits, ``-`` for None."""
    if isinstance(value, enum.Enum):
        value = value.value
    if value is None:
        return "-"
    return value if isinstance(value, str) else f"{float(value):.{digits}g}"


def sig4(value):
    """Four significant digits, ``n/a`` for NaN or inf (the comparison's tables)."""
    return f"{value:.4g}" if math.isfinite(value) else "n/a"


def hz(T):
    """The rate of sample time ``T`` [s] as ``1 kHz`` or ``500 Hz``."""
    f = 1.0 / T
    return f"{f / 1e3:.3g} kHz" if f >= 1e3 else f"{f:.3g} Hz"


def ms(T):
    """A time [s] in milliseconds (three significant digits), ``inf`` for inf."""
    return "inf" if math.isinf(T) else f"{T * 1e3:.3g}"


def yes(flag):
    """``yes``, or a bold ``no`` that stands out in a table."""
    return "yes" if flag else "**no**"


def percent(value):
    """A fraction as ``12.3 %``; ``-`` for None."""
    return "-" if value is None else f"{100.0 * value:.1f} %"


_NOT_SLUG = re.compile(r"[^a-z0-9]+")


def slug(name):
    """A controller's name as a file-name part: lower case, runs of other characters as ``_``.

    ``"RISE-NN-TAS"`` -> ``"rise_nn_tas"``; a user's name of any characters
    (``"my law/v2"`` -> ``"my_law_v2"``) gives a safe figure name; ``"controller"``
    for a name with no letter or digit.
    """
    return _NOT_SLUG.sub("_", str(name).lower()).strip("_") or "controller"
