"""The uncertain parameters of a campaign spec: distributions and correlation.

``[uncertain."group.field"]`` tables become :class:`Uncertain` (a field of
:class:`erectctl.Parameters` with its :class:`Distribution`, absolute or
relative to the base plant's value), checked against the field's bounds out
to the 1e-9 quantiles; ``[[correlation]]`` tables become the correlation
matrix of the Gaussian copula (:mod:`erectctl.campaign.sampling`).

Layer: campaign.  Imports the base, model and controllers layers.
"""

import math
from dataclasses import dataclass, fields

import numpy as np

from .._validate import check_real
from ..model.parameters import GROUPS as _GROUPS
from .keys import (key_boolean, key_checked, key_fail, key_known, key_number, key_string,
                   key_table, quoted, type_name)

__all__ = ["Distribution", "Uncertain", "DISTRIBUTIONS", "LOGNORMAL_SIGMA_MAX", "unit_text",
           "parse_uncertain", "parse_correlation", "parameter_field"]

#: Distributions of an uncertain parameter and the keys each takes
#: (required, optional).
DISTRIBUTIONS = {
    "uniform": (("low", "high"), ()),
    "normal": (("sd",), ("mean",)),
    "truncnormal": (("sd",), ("mean", "low", "high")),
    "lognormal": (("sigma",), ("median",)),
}
#: Largest ``sigma`` of a lognormal distribution (of ln value): at the 1e-9
#: quantiles (6 sigma) the values span a factor exp(12 sigma), 2.6e10 at
#: sigma = 2; beyond, a "sample" is no longer a plant of the same kind.
LOGNORMAL_SIGMA_MAX = 2.0
#: Probability cut of the quantiles that bound an unbounded distribution
#: when its range is checked against the parameter's (about 6 sigma).
_TAIL = 1e-9
#: Parameters that cannot be sampled: derived from others.
_DERIVED = {"mechanism.L6": "derived so that x_p(0) = 0",
            "cylinder.stroke2": "derived so that the full stroke ends at 90 deg",
            "twist.l": "derived as twist.l1 + twist.l2 (sample those)"}


@dataclass(frozen=True)
class Distribution:
    """The distribution of one uncertain parameter.

    Attributes
    ----------
    kind : {"uniform", "normal", "truncnormal", "lognormal"}
    relative : bool
        True: ``low``, ``high``, ``mean``, ``sd`` and ``median`` are fractions
        of the nominal value v0, and the parameter is v0 (1 + X); ``sigma``
        (lognormal) is always the standard deviation of ln(value).
    low, high : float or None
        Bounds (uniform; truncnormal, optional: -inf, +inf).
    mean, sd : float or None
        Mean and standard deviation (normal, truncnormal); mean defaults to 0
        with ``relative``.
    sigma, median : float or None
        lognormal: ln(value) ~ N(ln(median), sigma^2); median defaults to 0
        with ``relative`` (a median equal to the nominal value).
    """

    kind: str
    relative: bool = False
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    sd: float | None = None
    sigma: float | None = None
    median: float | None = None

    def frozen(self, nominal):
        """The scipy.stats frozen distribution of the parameter's value.

        Parameters
        ----------
        nominal : float
            The nominal value v0 (used with ``relative``).
        """
        from scipy import stats

        def absolute(x):
            return nominal * (1.0 + x) if self.relative else x

        if self.kind == "uniform":
            lo, hi = sorted((absolute(self.low), absolute(self.high)))
            return stats.uniform(loc=lo, scale=hi - lo)
        if self.kind == "lognormal":
            median = absolute(self.median)
            return stats.lognorm(s=self.sigma, scale=median)
        scale = abs(nominal) * self.sd if self.relative else self.sd
        mean = absolute(self.mean)
        if self.kind == "normal":
            return stats.norm(loc=mean, scale=scale)
        lo = -math.inf if self.low is None else absolute(self.low)
        hi = math.inf if self.high is None else absolute(self.high)
        if self.relative and nominal < 0:
            lo, hi = hi, lo
        return stats.truncnorm(a=(lo - mean) / scale, b=(hi - mean) / scale, loc=mean,
                               scale=scale)

    def as_dict(self):
        return {f.name: getattr(self, f.name) for f in fields(self)
                if getattr(self, f.name) is not None}


@dataclass(frozen=True)
class Uncertain:
    """One uncertain parameter: ``group.field`` of :class:`erectctl.Parameters`.

    Attributes
    ----------
    name : str
        Dotted name, e.g. ``"load.m"``.
    group, field : str
    nominal : float
        Its value in the base plant [SI].
    unit : str
    distribution : Distribution
    """

    name: str
    group: str
    field: str
    nominal: float
    unit: str
    distribution: Distribution

    def frozen(self):
        """The scipy.stats frozen distribution of the value."""
        return self.distribution.frozen(self.nominal)


def parameter_field(key, name, base):
    """(group, field, metadata, base value) of the numeric, non-derived field ``name``
    (``"group.field"``) of :class:`erectctl.Parameters`; refused naming ``key`` otherwise."""
    group, _, fname = name.partition(".")
    if group not in _GROUPS or not fname:
        key_fail(key, f"{name!r} is not a parameter: expected group.field with group one of "
                   f"{', '.join(_GROUPS)}")
    known = {f.name: f for f in fields(_GROUPS[group])}
    if fname not in known:
        key_fail(key, f"{name!r} is not a parameter: {group} has "
                   f"{', '.join(sorted(known))}")
    if name in _DERIVED:
        key_fail(key, f"{name} cannot be sampled: it is {_DERIVED[name]}")
    meta = known[fname].metadata
    if "choices" in meta:
        key_fail(key, f"{name} is not numeric (one of {', '.join(meta['choices'])})")
    return group, fname, meta, float(getattr(getattr(base, group), fname))


def _distribution(key, table):
    table = key_table(key, table)
    if "distribution" not in table:
        key_fail(f"{key}.distribution", f"required: one of {', '.join(DISTRIBUTIONS)}")
    kind = key_string(f"{key}.distribution", table["distribution"], tuple(DISTRIBUTIONS))
    required, optional = DISTRIBUTIONS[kind]
    key_known(key, table, ("distribution", "relative") + required + optional)
    relative = key_boolean(f"{key}.relative", table.get("relative", False))
    values = {}
    for name in required:
        if name not in table:
            key_fail(f"{key}.{name}", f"required by distribution = {kind!r}")
        values[name] = key_number(f"{key}.{name}", table[name])
    for name in optional:
        if name in table:
            values[name] = key_number(f"{key}.{name}", table[name])
    if kind == "uniform" and not values["low"] < values["high"]:
        key_fail(f"{key}.high", f"must exceed low = {values['low']!r}")
    if kind in ("normal", "truncnormal"):
        if not values["sd"] > 0:
            key_fail(f"{key}.sd", f"{values['sd']!r} must be positive")
        if "mean" not in values:
            if not relative:
                key_fail(f"{key}.mean", "required when relative = false")
            values["mean"] = 0.0
    if kind == "truncnormal":
        if "low" not in values and "high" not in values:
            key_fail(key, "truncnormal needs low, high or both (else use normal)")
        lo, hi = values.get("low", -math.inf), values.get("high", math.inf)
        if not lo < hi:
            key_fail(f"{key}.high", f"must exceed low = {lo!r}")
        if not lo < values["mean"] + 6 * values["sd"] or not values["mean"] - 6 * values["sd"] < hi:
            key_fail(key, "the truncation interval [low, high] holds no probability: it lies "
                       "more than 6 sd from the mean")
    if kind == "lognormal":
        key_checked(check_real, f"{key}.sigma", values["sigma"], lo=0.0,
                 hi=LOGNORMAL_SIGMA_MAX, lo_open=True)
        if "median" not in values:
            if not relative:
                key_fail(f"{key}.median", "required when relative = false")
            values["median"] = 0.0
    return Distribution(kind=kind, relative=relative, **values)


def _check_support(key, unc, meta):
    """Refuse a distribution whose values leave the parameter's allowed range."""
    dist = unc.frozen()
    lo, hi = (float(v) for v in dist.support())
    # an end that is not a bound of the spec (normal, log-normal: 0 is never reached)
    if unc.distribution.kind in ("normal", "lognormal") or not math.isfinite(lo):
        lo = float(dist.ppf(_TAIL))
    if unc.distribution.kind in ("normal", "lognormal") or not math.isfinite(hi):
        hi = float(dist.isf(_TAIL))
    f_lo, f_hi = meta["lo"], meta["hi"]
    bad_lo = lo <= f_lo if meta["lo_open"] else lo < f_lo
    bad_hi = hi >= f_hi if meta["hi_open"] else hi > f_hi
    if bad_lo or bad_hi:
        left, right = "(" if meta["lo_open"] else "[", ")" if meta["hi_open"] else "]"
        key_fail(key, f"the distribution reaches {lo:.6g} .. {hi:.6g} {unit_text(meta)}, outside "
                   f"the allowed range {left}{f_lo:g}, {f_hi:g}{right} of {unc.name} "
                   f"(bounded distributions are checked at their bounds, unbounded ones at "
                   f"the {_TAIL:g} quantiles; use truncnormal or narrower bounds)")


def unit_text(meta):
    return f"[{meta['unit']}]" if meta.get("unit") else ""


def parse_uncertain(data, base):
    table = key_table("uncertain", data.get("uncertain", {}))
    out = []
    for name, spec in table.items():
        key = f"uncertain.{quoted(name)}"
        group, fname, meta, nominal = parameter_field(key, name, base)
        if isinstance(spec, dict) and spec.get("relative") is True and nominal == 0.0:
            key_fail(f"{key}.relative", f"the nominal value of {name} is 0: give absolute values")
        unc = Uncertain(name=name, group=group, field=fname, nominal=nominal,
                        unit=meta.get("unit", "-"), distribution=_distribution(key, spec))
        _check_support(key, unc, meta)
        out.append(unc)
    return tuple(out)


def parse_correlation(data, names):
    entries = data.get("correlation", [])
    if isinstance(entries, dict):
        key_fail("correlation", "expected an array of tables [[correlation]], got one table")
    if not isinstance(entries, list):
        key_fail("correlation", f"expected an array of tables, got {type_name(entries)}")
    n = len(names)
    R = np.eye(n)
    seen = {}
    for i, entry in enumerate(entries):
        key = f"correlation[{i}]"
        entry = key_table(key, entry)
        key_known(key, entry, ("parameters", "rho"))
        pair = entry.get("parameters")
        if (not isinstance(pair, list) or len(pair) != 2
                or not all(isinstance(p, str) for p in pair)):
            key_fail(f"{key}.parameters", "expected two parameter names, e.g. "
                                       "[\"load.m\", \"load.J\"]")
        for p in pair:
            if p not in names:
                key_fail(f"{key}.parameters", f"{p!r} is not an uncertain parameter of this "
                                           f"spec ({', '.join(names) or 'none'})")
        if pair[0] == pair[1]:
            key_fail(f"{key}.parameters", f"{pair[0]!r} twice: a parameter is fully correlated "
                                       "with itself")
        if "rho" not in entry:
            key_fail(f"{key}.rho", "required")
        rho = key_number(f"{key}.rho", entry["rho"], lo=-1.0, hi=1.0, lo_open=True,
                         hi_open=True)
        a, b = names.index(pair[0]), names.index(pair[1])
        if frozenset((a, b)) in seen:
            key_fail(f"{key}.parameters", f"{pair[0]} and {pair[1]} already correlated in "
                                       f"correlation[{seen[frozenset((a, b))]}]")
        seen[frozenset((a, b))] = i
        R[a, b] = R[b, a] = rho
    if n:
        try:
            np.linalg.cholesky(R)
        except np.linalg.LinAlgError:
            eig = float(np.linalg.eigvalsh(R)[0])
            key_fail("correlation", f"the correlation matrix of {', '.join(names)} is not "
                                 f"positive definite (smallest eigenvalue {eig:.3g}); these "
                                 "correlations cannot hold together")
    return tuple(tuple(float(v) for v in row) for row in R)
