"""The campaign spec: a TOML file parsed and validated into frozen dataclasses.

A campaign runs every (sample, scenario, variant, controller, case) of its
spec.  :func:`load_spec` reads the TOML (a path, TOML text or an already
parsed dict) and returns a :class:`CampaignSpec`; every bad key, type, range,
parameter name or correlation is refused with :class:`erectctl.ParameterError`
naming the key and the reason, before any run.  ``docs/campaigns.md`` is the
reference of the format; in short::

    [campaign]
    controllers = ["RISE-NN-TAS", "PID-CC"]   # or "all"
    cases = [1]
    samples = 200
    seed = 7
    nominal = "fixed"         # fixed (default) | truth: the controllers' model
    # params = "plant.toml"   # base plant (default erectctl.Parameters())
    # t_final = 10.0          # horizon [s] (default: end of the reference + 2 s)
    # sample_time = 1e-3      # sampled controller [s] (default 1 ms with sensor faults)
    # delay = 0.0             # measurement delay [s]
    # chunk = 16              # runs per task sent to a worker

    [uncertain."load.m"]      # any numeric field of erectctl.Parameters
    distribution = "uniform"  # uniform | normal | truncnormal | lognormal
    low = -0.15               # relative = true: fractions of the nominal value
    high = 0.15
    relative = true

    [[correlation]]           # Gaussian copula; rho of the normal scores
    parameters = ["load.m", "load.J"]
    rho = 0.5

    [faults.pressure_noise]   # each fault: its size; on for every sample
    sd = 0.05e6               # [Pa]

    [scenarios.leak1.leakage] # named fault sets, each run on every sample
    cylinder = 1
    factor = 5.0

    [variants.paper]          # named extra keyword arguments of erectctl.simulate
    [variants.adaptive]       # ... or options of the paper's controllers
    allocation = "adaptive"
    controllers = ["RISE-NN-TAS", "RISE-TAS"]   # a subset of campaign.controllers
                              # (default: all of them): the controllers that have it

    [thresholds]              # a run passes when it meets every one given
    tracking_Me_deg = 0.5
    sync_Me_mm = 2.0

    [checks]
    beta = false              # Eq. 53 per sample for the RISE controllers

Layer: campaign.  Imports the model, controllers and simulation layers.
"""

import hashlib
import inspect
import json
import math
import os
import pathlib
import re
import stat
from dataclasses import dataclass, field, fields

import numpy as np

from .._validate import check_bool, check_duration, check_int, check_real, check_str
from ..controllers.gainfile import GainSet
from ..controllers.gains import CONTROLLER_NAMES
from ..errors import ParameterError
from ..model.parameters import (
    GROUPS as _GROUPS,
    MAX_TOML_BYTES,
    Parameters,
    parse_toml,
    read_text_file,
)
from ..simulation.closed_loop import COMPILED_SOLVERS, DT_OUT, SETTLE
from ..simulation.limits import (
    DT_MAX,
    DT_MIN,
    RTOL_MAX,
    RTOL_MIN,
    T_FINAL_MAX,
    check_grid,
)
from ..simulation.sampled import check_sampling
from . import faults as _faults

__all__ = ["CampaignSpec", "Distribution", "Uncertain", "Scenario", "Variant", "Thresholds",
           "Task", "load_spec", "DISTRIBUTIONS", "NOMINAL_MODES", "THRESHOLD_KEYS",
           "DEFAULT_SCENARIO", "DEFAULT_VARIANT", "DEFAULT_SAMPLE_TIME", "MAX_CHUNK",
           "MAX_SAMPLES", "MAX_RUNS", "LOGNORMAL_SIGMA_MAX", "default_chunk",
           "CONTROLLER_OPTIONS"]

#: Distributions of an uncertain parameter and the keys each takes
#: (required, optional).
DISTRIBUTIONS = {
    "uniform": (("low", "high"), ()),
    "normal": (("sd",), ("mean",)),
    "truncnormal": (("sd",), ("mean", "low", "high")),
    "lognormal": (("sigma",), ("median",)),
}
#: The controllers' nominal model: the nominal model of the base plant, or
#: that of each sample's true plant.
NOMINAL_MODES = ("fixed", "truth")
#: Pass/fail thresholds: key -> (type, meaning).
THRESHOLD_KEYS = {
    "tracking_Me_deg": ("float", "largest tracking error M_e [deg]"),
    "sync_Me_mm": ("float", "largest synchronisation error M_e [mm]"),
    "peak_pressure_MPa": ("float", "largest chamber pressure [MPa] (absolute)"),
    "relief_open": ("bool", "false: a run fails when its relief valve opens (a chamber "
                            "within 2 eps_p of fluid.P_relief: the run's relief_open warning)"),
    "pump_saturation_s": ("float", "longest time a pump command spends at |u| >= "
                                   "pump.u_max [s] (the run's pump_saturated warnings)"),
}
#: Name of the one scenario of a spec without ``[scenarios]``.
DEFAULT_SCENARIO = "baseline"
#: Name of the one variant of a spec without ``[variants]``.
DEFAULT_VARIANT = "paper"
#: Controller sample time when a sensor fault is on and none is given [s].
DEFAULT_SAMPLE_TIME = 1e-3
#: Most runs in one task.
MAX_CHUNK = 16
#: Most samples of a campaign, and most runs (samples x scenarios x variants'
#: controllers x cases): checked before anything is allocated (each run's
#: task and row take about 1 kB of the client's memory; 1e6 runs of 0.3-1 s
#: are days of a cluster).
MAX_SAMPLES = 100_000
MAX_RUNS = 1_000_000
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
#: Options of the paper's controllers a variant may set (:func:`erectctl.paper_controller`):
#: ``allocation = "adaptive"`` for the online allocation factor.
CONTROLLER_OPTIONS = ("allocation",)
#: Keyword arguments of erectctl.simulate the campaign sets itself.
_RESERVED_KWARGS = {"controller", "case", "params", "nominal", "t_final", "sample_time",
                    "delay", "sensors", "engine"}
#: Variant keys read as the path of a gain file (relative to the spec's folder).
_GAIN_KEY = "gains"
#: Variant key of the subset of the campaign's controllers that the variant runs.
_CONTROLLERS_KEY = "controllers"
_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.+-]*$")

_TOP_KEYS = ("campaign", "uncertain", "correlation", "faults", "scenarios", "variants",
             "thresholds", "checks")
_CAMPAIGN_KEYS = ("name", "controllers", "cases", "samples", "seed", "nominal", "params",
                  "gains", "t_final", "sample_time", "delay", "chunk")
_CHECK_KEYS = ("beta",)


# ---------------------------------------------------------------------------
# Value checks: each names its key
# ---------------------------------------------------------------------------

def _fail(key, why):
    raise ParameterError(f"campaign spec: {key}: {why}")


def _type_name(value):
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(value), type(value).__name__)


def _number(key, value, lo=-math.inf, hi=math.inf, lo_open=False, hi_open=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        _fail(key, f"expected a number, got {_type_name(value)} ({value!r})")
    value = float(value)
    if not math.isfinite(value):
        _fail(key, f"{value!r} is not finite")
    if (value <= lo if lo_open else value < lo) or (value >= hi if hi_open else value > hi):
        left, right = "(" if lo_open else "[", ")" if hi_open else "]"
        _fail(key, f"{value!r} is outside {left}{lo:g}, {hi:g}{right}")
    return value


def _checked(check, key, *args, **kwargs):
    """``check(key, *args, **kwargs)`` of :mod:`erectctl._validate` or
    :mod:`erectctl.simulation.limits`, its error prefixed as the spec's."""
    try:
        return check(key, *args, **kwargs)
    except ParameterError as exc:
        raise ParameterError(f"campaign spec: {exc}") from None


def _integer(key, value, lo=None):
    if isinstance(value, bool) or not isinstance(value, int):
        _fail(key, f"expected an integer, got {_type_name(value)} ({value!r})")
    if lo is not None and value < lo:
        _fail(key, f"{value!r} must be >= {lo}")
    return value


def _boolean(key, value):
    if not isinstance(value, bool):
        _fail(key, f"expected true or false, got {_type_name(value)} ({value!r})")
    return value


def _string(key, value, choices=None):
    if not isinstance(value, str):
        _fail(key, f"expected a string, got {_type_name(value)} ({value!r})")
    if choices is not None and value not in choices:
        _fail(key, f"{value!r} is not one of {', '.join(map(repr, choices))}")
    return value


def _table(key, value):
    if not isinstance(value, dict):
        _fail(key, f"expected a table, got {_type_name(value)}")
    return value


def _known(key, table, known):
    unknown = sorted(set(table) - set(known))
    if unknown:
        where = f"{key}." if key else ""
        _fail(where + unknown[0], f"unknown key; known here: {', '.join(known)}")


def _name(key, value):
    if not _NAME.match(value):
        _fail(key, f"{value!r} is not a name (letters, digits, _ . + -)")
    return value


def _quoted(name):
    return f'"{name}"' if "." in name else name


# ---------------------------------------------------------------------------
# Distributions and uncertain parameters
# ---------------------------------------------------------------------------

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
    low: float = None
    high: float = None
    mean: float = None
    sd: float = None
    sigma: float = None
    median: float = None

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


def _parameter_field(key, name, base):
    group, _, fname = name.partition(".")
    if group not in _GROUPS or not fname:
        _fail(key, f"{name!r} is not a parameter: expected group.field with group one of "
                   f"{', '.join(_GROUPS)}")
    known = {f.name: f for f in fields(_GROUPS[group])}
    if fname not in known:
        _fail(key, f"{name!r} is not a parameter: {group} has "
                   f"{', '.join(sorted(known))}")
    if name in _DERIVED:
        _fail(key, f"{name} cannot be sampled: it is {_DERIVED[name]}")
    meta = known[fname].metadata
    if "choices" in meta:
        _fail(key, f"{name} is not numeric (one of {', '.join(meta['choices'])})")
    return group, fname, meta, float(getattr(getattr(base, group), fname))


def _distribution(key, table):
    table = _table(key, table)
    if "distribution" not in table:
        _fail(f"{key}.distribution", f"required: one of {', '.join(DISTRIBUTIONS)}")
    kind = _string(f"{key}.distribution", table["distribution"], tuple(DISTRIBUTIONS))
    required, optional = DISTRIBUTIONS[kind]
    _known(key, table, ("distribution", "relative") + required + optional)
    relative = _boolean(f"{key}.relative", table.get("relative", False))
    values = {}
    for name in required:
        if name not in table:
            _fail(f"{key}.{name}", f"required by distribution = {kind!r}")
        values[name] = _number(f"{key}.{name}", table[name])
    for name in optional:
        if name in table:
            values[name] = _number(f"{key}.{name}", table[name])
    if kind == "uniform" and not values["low"] < values["high"]:
        _fail(f"{key}.high", f"must exceed low = {values['low']!r}")
    if kind in ("normal", "truncnormal"):
        if not values["sd"] > 0:
            _fail(f"{key}.sd", f"{values['sd']!r} must be positive")
        if "mean" not in values:
            if not relative:
                _fail(f"{key}.mean", "required when relative = false")
            values["mean"] = 0.0
    if kind == "truncnormal":
        if "low" not in values and "high" not in values:
            _fail(key, "truncnormal needs low, high or both (else use normal)")
        lo, hi = values.get("low", -math.inf), values.get("high", math.inf)
        if not lo < hi:
            _fail(f"{key}.high", f"must exceed low = {lo!r}")
        if not lo < values["mean"] + 6 * values["sd"] or not values["mean"] - 6 * values["sd"] < hi:
            _fail(key, "the truncation interval [low, high] holds no probability: it lies "
                       "more than 6 sd from the mean")
    if kind == "lognormal":
        _checked(check_real, f"{key}.sigma", values["sigma"], lo=0.0,
                 hi=LOGNORMAL_SIGMA_MAX, lo_open=True)
        if "median" not in values:
            if not relative:
                _fail(f"{key}.median", "required when relative = false")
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
        _fail(key, f"the distribution reaches {lo:.6g} .. {hi:.6g} {unit_text(meta)}, outside "
                   f"the allowed range {left}{f_lo:g}, {f_hi:g}{right} of {unc.name} "
                   f"(bounded distributions are checked at their bounds, unbounded ones at "
                   f"the {_TAIL:g} quantiles; use truncnormal or narrower bounds)")


def unit_text(meta):
    return f"[{meta['unit']}]" if meta.get("unit") else ""


def _uncertain(data, base):
    table = _table("uncertain", data.get("uncertain", {}))
    out = []
    for name, spec in table.items():
        key = f"uncertain.{_quoted(name)}"
        group, fname, meta, nominal = _parameter_field(key, name, base)
        if isinstance(spec, dict) and spec.get("relative") is True and nominal == 0.0:
            _fail(f"{key}.relative", f"the nominal value of {name} is 0: give absolute values")
        unc = Uncertain(name=name, group=group, field=fname, nominal=nominal,
                        unit=meta.get("unit", "-"), distribution=_distribution(key, spec))
        _check_support(key, unc, meta)
        out.append(unc)
    return tuple(out)


def _correlation(data, names):
    entries = data.get("correlation", [])
    if isinstance(entries, dict):
        _fail("correlation", "expected an array of tables [[correlation]], got one table")
    if not isinstance(entries, list):
        _fail("correlation", f"expected an array of tables, got {_type_name(entries)}")
    n = len(names)
    R = np.eye(n)
    seen = {}
    for i, entry in enumerate(entries):
        key = f"correlation[{i}]"
        entry = _table(key, entry)
        _known(key, entry, ("parameters", "rho"))
        pair = entry.get("parameters")
        if (not isinstance(pair, list) or len(pair) != 2
                or not all(isinstance(p, str) for p in pair)):
            _fail(f"{key}.parameters", "expected two parameter names, e.g. "
                                       "[\"load.m\", \"load.J\"]")
        for p in pair:
            if p not in names:
                _fail(f"{key}.parameters", f"{p!r} is not an uncertain parameter of this "
                                           f"spec ({', '.join(names) or 'none'})")
        if pair[0] == pair[1]:
            _fail(f"{key}.parameters", f"{pair[0]!r} twice: a parameter is fully correlated "
                                       "with itself")
        if "rho" not in entry:
            _fail(f"{key}.rho", "required")
        rho = _number(f"{key}.rho", entry["rho"], -1.0, 1.0, lo_open=True, hi_open=True)
        a, b = names.index(pair[0]), names.index(pair[1])
        if frozenset((a, b)) in seen:
            _fail(f"{key}.parameters", f"{pair[0]} and {pair[1]} already correlated in "
                                       f"correlation[{seen[frozenset((a, b))]}]")
        seen[frozenset((a, b))] = i
        R[a, b] = R[b, a] = rho
    if n:
        try:
            np.linalg.cholesky(R)
        except np.linalg.LinAlgError:
            eig = float(np.linalg.eigvalsh(R)[0])
            _fail("correlation", f"the correlation matrix of {', '.join(names)} is not "
                                 f"positive definite (smallest eigenvalue {eig:.3g}); these "
                                 "correlations cannot hold together")
    return tuple(tuple(float(v) for v in row) for row in R)


# ---------------------------------------------------------------------------
# Scenarios, variants, thresholds
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Scenario:
    """A named set of faults, run on every sample.

    Attributes
    ----------
    name : str
    faults : tuple of erectctl.campaign.faults.Fault
        The faults that are on: those of ``[faults]`` then the scenario's own
        (a scenario's fault replaces one of the same kind).
    """

    name: str
    faults: tuple

    def describe(self):
        return _faults.describe(self.faults)


@dataclass(frozen=True)
class Variant:
    """A named set of extra keyword arguments of :func:`erectctl.simulate`.

    The ``variant`` column of the results tells them apart (the adaptive
    allocation, for instance, is one variant of the same controller).

    Attributes
    ----------
    name : str
    kwargs : tuple of (str, object)
        Keyword arguments of :func:`erectctl.simulate` and options of the
        paper's controllers (:data:`CONTROLLER_OPTIONS`), sorted by key.
    gains : GainSet or None
        The variant's own gains (None: the campaign's).
    controllers : tuple of str or None
        The controllers the variant runs, a subset of the campaign's in its
        order (None: every controller of the campaign).
    """

    name: str
    kwargs: tuple = ()
    gains: GainSet = None
    controllers: tuple = None

    def runs(self, campaign_controllers):
        """The controllers of ``campaign_controllers`` that this variant runs, in their order."""
        if self.controllers is None:
            return tuple(campaign_controllers)
        return tuple(c for c in campaign_controllers if c in self.controllers)

    def controller_options(self):
        """The options of :func:`erectctl.paper_controller` (e.g. ``allocation``)."""
        return {k: v for k, v in self.kwargs if k in CONTROLLER_OPTIONS}

    def as_kwargs(self):
        """The keyword arguments of :func:`erectctl.simulate` (not the controller's options
        nor the gains, which :meth:`simulate_arguments` places)."""
        return {k: v for k, v in self.kwargs if k not in CONTROLLER_OPTIONS}

    def controller(self, kind, nominal, gains=None):
        """What :func:`erectctl.simulate` gets as its controller: ``kind`` by name, or
        ``paper_controller(kind, gains, nominal, **options)`` when the variant has options."""
        options = self.controller_options()
        if not options:
            return kind
        from ..controllers.paper import paper_controller
        return paper_controller(kind, gains=gains, nominal=nominal, **options)

    def simulate_arguments(self, kind, nominal, gains=None):
        """(controller, keyword arguments) of :func:`erectctl.simulate` for ``kind``.

        ``gains`` (the campaign's) gives way to the variant's own; they go to
        the controller where the variant builds one, to ``simulate`` otherwise.
        """
        gains = self.gains if self.gains is not None else gains
        kwargs = self.as_kwargs()
        ctrl = self.controller(kind, nominal, gains)
        if isinstance(ctrl, str) and gains is not None:
            kwargs["gains"] = gains
        return ctrl, kwargs

    def as_dict(self):
        out = {"name": self.name, "kwargs": dict(self.kwargs)}
        if self.gains is not None:
            out["gains"] = self.gains.to_dict()
        # only when given, so that the fingerprints of specs without it stay
        if self.controllers is not None:
            out["controllers"] = list(self.controllers)
        return out


@dataclass(frozen=True)
class Thresholds:
    """Pass/fail thresholds of one run (None: not checked).

    A run passes when it completed and meets every threshold given:
    tracking and sync M_e, the peak chamber pressure and the pump
    saturation time at or below theirs, and (``relief_open = False``) no
    chamber at the relief-valve cracking pressure.
    """

    tracking_Me_deg: float = None
    sync_Me_mm: float = None
    peak_pressure_MPa: float = None
    relief_open: bool = None
    pump_saturation_s: float = None

    def as_dict(self):
        return {f.name: getattr(self, f.name) for f in fields(self)
                if getattr(self, f.name) is not None}

    def failed(self, row):
        """The thresholds a run's metrics miss (names of :data:`THRESHOLD_KEYS`).

        Parameters
        ----------
        row : dict
            ``tracking_Me`` [deg], ``sync_Me`` [mm], ``peak_pressure_MPa``,
            ``relief_open``, ``pump_saturation_s`` [s].
        """
        out = []
        for key, metric in (("tracking_Me_deg", "tracking_Me"), ("sync_Me_mm", "sync_Me"),
                            ("peak_pressure_MPa", "peak_pressure_MPa"),
                            ("pump_saturation_s", "pump_saturation_s")):
            limit = getattr(self, key)
            # NaN fails too: "not <=" rather than ">"
            if limit is not None and not row[metric] <= limit:
                out.append(key)
        if self.relief_open is False and row["relief_open"]:
            out.append("relief_open")
        return out


def _scenarios(data, common, sampled):
    table = data.get("scenarios")
    if table is None:
        return (Scenario(DEFAULT_SCENARIO, _faults.check_combination("faults", common,
                                                                     sampled)),)
    table = _table("scenarios", table)
    if not table:
        _fail("scenarios", "empty: give at least one [scenarios.<name>] or leave it out")
    out = []
    for name, faults in table.items():
        key = f"scenarios.{name}"
        _name(key, name)
        own = _faults.parse_faults(key, _table(key, faults))
        kinds = {f.kind for f in own}
        merged = tuple(f for f in common if f.kind not in kinds) + own
        out.append(Scenario(name, _faults.check_combination(key, merged, sampled)))
    return tuple(out)


def _gain_file(key, value, folder):
    """The GainSet of the gain file ``value`` (relative to ``folder``)."""
    path = pathlib.Path(_string(key, value))
    if not path.is_absolute():
        path = folder / path
    try:
        _regular_file("gain file", path)
        return GainSet.from_toml(path)
    except ParameterError as exc:
        _fail(key, f"{path}: {exc}")


def _variant_controllers(key, value, controllers):
    """The subset ``value`` of the campaign's ``controllers``, in the campaign's order
    (None: all of them, however written, so that the fingerprint does not depend on it)."""
    if value == "all":
        return None
    if not isinstance(value, list) or not value:
        _fail(key, f"expected a non-empty array of the campaign's controllers or \"all\", got "
                   f"{value!r}")
    for c in value:
        _string(key, c)
        if c not in controllers:
            _fail(key, f"{c!r} is not a controller of the campaign (campaign.controllers: "
                       f"{', '.join(controllers)})")
    if len(set(value)) != len(value):
        _fail(key, "a controller is listed twice")
    subset = tuple(c for c in controllers if c in value)
    return None if subset == tuple(controllers) else subset


def _check_solver(key, value):
    value = check_str(key, value)
    if value not in COMPILED_SOLVERS:
        raise ParameterError(f"{key} = {value!r} is not a method of the compiled engine "
                             f"({', '.join(COMPILED_SOLVERS)}), which every campaign run uses")
    return value


#: Checks of a variant's keyword arguments of erectctl.simulate: the bounds
#: simulate enforces (erectctl.simulation.limits, erectctl._validate).
_VARIANT_CHECKS = {
    "rtol": lambda key, v: check_real(key, v, lo=RTOL_MIN, hi=RTOL_MAX),
    "dt": lambda key, v: check_real(key, v, lo=DT_MIN, hi=DT_MAX, unit="s"),
    "disturbance": check_bool,
    "solver": _check_solver,
}


def _check_variant_grid(key, variant, t_final, cases, base):
    """The output grid of a variant's runs (t_final / dt samples) within simulate's bound;
    without ``t_final``, the horizon of each case (its reference of the base plant's
    nominal model, plus the settling time simulate adds)."""
    dt = dict(variant.kwargs).get("dt")
    if dt is None:
        return
    if t_final is None:
        from ..controllers.nominal import nominal_parameters
        from ..controllers.trajectory import trajectory_duration
        nominal = nominal_parameters(base)
        t_final = max(trajectory_duration(c, nominal) for c in cases) + SETTLE
    _check_grid(f"{key}.dt", t_final, dt)


def _check_grid(key, t_final, dt):
    """simulate's bound on the samples of a run's output grid, the message naming ``key``."""
    try:
        check_grid(t_final, dt)
    except ParameterError as exc:
        _fail(key, str(exc))


def _variants(data, controllers, folder):
    table = data.get("variants")
    if table is None:
        return (Variant(DEFAULT_VARIANT),)
    table = _table("variants", table)
    if not table:
        _fail("variants", "empty: give at least one [variants.<name>] or leave it out")
    from ..simulation.closed_loop import simulate
    accepted = (set(inspect.signature(simulate).parameters) | set(CONTROLLER_OPTIONS)) \
        - _RESERVED_KWARGS
    out = []
    for name, kwargs in table.items():
        key = f"variants.{name}"
        _name(key, name)
        kwargs = dict(_table(key, kwargs))
        gains = None
        if _GAIN_KEY in kwargs:
            gains = _gain_file(f"{key}.{_GAIN_KEY}", kwargs.pop(_GAIN_KEY), folder)
        subset = None
        if _CONTROLLERS_KEY in kwargs:
            subset = _variant_controllers(f"{key}.{_CONTROLLERS_KEY}",
                                          kwargs.pop(_CONTROLLERS_KEY), controllers)
        for k, v in kwargs.items():
            if k in _RESERVED_KWARGS:
                _fail(f"{key}.{k}", "set by the campaign itself, not by a variant")
            if k not in accepted:
                _fail(f"{key}.{k}", f"not a keyword argument of erectctl.simulate or an "
                                    f"option of the paper's controllers (accepted: "
                                    f"{', '.join(sorted(accepted))})")
            if isinstance(v, (dict, list)):
                _fail(f"{key}.{k}", "a variant's values are numbers, strings or booleans")
            if k in _VARIANT_CHECKS:
                kwargs[k] = _checked(_VARIANT_CHECKS[k], f"{key}.{k}", v)
        variant = Variant(name, tuple(sorted(kwargs.items())), gains, subset)
        if variant.controller_options():
            for c in variant.runs(controllers):
                try:
                    variant.controller(c, None, gains)
                except ParameterError as exc:
                    _fail(key, f"not for {c}: {exc} (a variant's controllers = [...] may "
                               f"leave it out)")
        out.append(variant)
    return tuple(out)


def _thresholds(data):
    table = _table("thresholds", data.get("thresholds", {}))
    _known("thresholds", table, tuple(THRESHOLD_KEYS))
    values = {}
    for key, value in table.items():
        kind = THRESHOLD_KEYS[key][0]
        if kind == "bool":
            values[key] = _boolean(f"thresholds.{key}", value)
        else:
            values[key] = _number(f"thresholds.{key}", value, 0.0, lo_open=True)
    return Thresholds(**values)


# ---------------------------------------------------------------------------
# The spec
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Task:
    """One run of a campaign: the key of one row of the results table."""

    sample: int
    scenario: str
    variant: str
    controller: str
    case: int


def default_chunk(n_tasks):
    """Runs per task: about 16 tasks per campaign, at most :data:`MAX_CHUNK` runs each.

    Depends on the number of runs only (never on the workers), so that a
    campaign resumed with other workers has the same chunks.
    """
    return max(1, min(MAX_CHUNK, math.ceil(n_tasks / 16)))


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign spec (see the module docstring and ``docs/campaigns.md``).

    Attributes
    ----------
    name : str
    controllers : tuple of str
    cases : tuple of int
    samples : int
    seed : int
    nominal : {"fixed", "truth"}
    base : Parameters
        The base plant (nominal values of the uncertain parameters).
    t_final : float or None
        Horizon of each run [s] (None: the end of the reference + 2 s).
    sample_time, delay : float or None
        Sampled controller [s] and measurement delay [s] (need the sampled
        engine; see :mod:`erectctl.campaign.faults`).
    chunk : int
        Runs per task.
    uncertain : tuple of Uncertain
    correlation : tuple of tuple of float
        Correlation matrix of the uncertain parameters' normal scores.
    scenarios : tuple of Scenario
    variants : tuple of Variant
    thresholds : Thresholds
    beta_check : bool
        Estimate Eq. 53 (``erectctl.analysis.rise_bound_check``) per sample
        for the RISE controllers.
    gains : GainSet or None
        Gains of every run (``campaign.gains``, a gain file; None: the
        paper's); a variant's own ``gains`` file takes its place there.
    source : str or None
        The file the spec was read from.
    """

    name: str
    controllers: tuple
    cases: tuple
    samples: int
    seed: int
    nominal: str = "fixed"
    base: Parameters = field(default_factory=Parameters)
    t_final: float = None
    sample_time: float = None
    delay: float = None
    chunk: int = None
    uncertain: tuple = ()
    correlation: tuple = ()
    scenarios: tuple = (Scenario(DEFAULT_SCENARIO, ()),)
    variants: tuple = (Variant(DEFAULT_VARIANT),)
    thresholds: Thresholds = field(default_factory=Thresholds)
    beta_check: bool = False
    gains: GainSet = None
    source: str = None

    @property
    def parameter_names(self):
        return tuple(u.name for u in self.uncertain)

    @property
    def n_runs(self):
        per_sample = sum(len(v.runs(self.controllers)) for v in self.variants)
        return self.samples * len(self.scenarios) * per_sample * len(self.cases)

    def variant_controllers(self, name):
        """The controllers that the variant ``name`` runs, in the campaign's order."""
        return self.variant(name).runs(self.controllers)

    @property
    def sampled(self):
        """True when the runs use a sampled controller (sensor faults, sample time, delay)."""
        return self.sample_time is not None

    def tasks(self):
        """Every run, in the table's order: sample, scenario, variant, controller, case
        (the controllers of each variant only)."""
        return [Task(i, s.name, v.name, c, k) for i in range(self.samples)
                for s in self.scenarios for v in self.variants
                for c in v.runs(self.controllers) for k in self.cases]

    def scenario(self, name):
        return next(s for s in self.scenarios if s.name == name)

    def variant(self, name):
        return next(v for v in self.variants if v.name == name)

    def as_dict(self):
        """A JSON-ready description (the report's and summary's copy of the spec)."""
        return {
            "name": self.name, "controllers": list(self.controllers),
            "cases": list(self.cases), "samples": self.samples, "seed": self.seed,
            "nominal": self.nominal, "t_final": self.t_final,
            "sample_time": self.sample_time, "delay": self.delay, "chunk": self.chunk,
            "uncertain": [{"name": u.name, "nominal": u.nominal, "unit": u.unit,
                           **u.distribution.as_dict()} for u in self.uncertain],
            "correlation": [list(r) for r in self.correlation],
            "scenarios": [{"name": s.name, "faults": [f.as_dict() for f in s.faults],
                           "describe": s.describe()} for s in self.scenarios],
            "variants": [v.as_dict() for v in self.variants],
            "thresholds": self.thresholds.as_dict(),
            "checks": {"beta": self.beta_check},
            "base": self.base.as_dict(),
            # only when given, so that the fingerprints of specs without gains stay
            **({} if self.gains is None else {"gains": self.gains.to_dict()}),
        }

    def with_gains(self, gains):
        """This spec with the campaign's gains replaced (``erectctl campaign --gains``)."""
        if gains is not None and not isinstance(gains, GainSet):
            raise ParameterError(f"gains must be an erectctl.GainSet, got "
                                 f"{type(gains).__name__}")
        return _replace(self, gains=gains)

    def fingerprint(self):
        """SHA-256 of everything that decides the results (not the name, file or path)."""
        data = self.as_dict()
        del data["name"]
        text = json.dumps(data, sort_keys=True, default=repr)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _read(source):
    """(parsed TOML dict, source path or None, directory for relative paths).

    Files are read as the parameter files are (:func:`erectctl.model.parameters.read_text_file`
    and ``parse_toml``): UTF-8 only, at most 1 MiB, TOML not nested too deeply.
    """
    if isinstance(source, dict):
        return source, None, pathlib.Path.cwd()
    if isinstance(source, (str, os.PathLike)):
        text_like = isinstance(source, str) and any(c in source for c in "\n=[")
        if not text_like:
            path = pathlib.Path(source)
            _regular_file("campaign spec", path)
            text = read_text_file(path, what="campaign spec")
            where, folder = str(path), path.parent
        else:
            text, where, folder = source, None, pathlib.Path.cwd()
        text = text.removeprefix("\ufeff")    # a UTF-8 byte order mark
        return parse_toml(text, source=f"campaign spec {where or '(text)'}"), where, folder
    raise ParameterError(f"a campaign spec is a path, TOML text or a dict, got "
                         f"{type(source).__name__}")


def _regular_file(what, path):
    """Refuse, without opening it, a path that is not a regular file of at most
    :data:`MAX_TOML_BYTES` (a FIFO or a device would block or never end)."""
    try:
        info = os.stat(path)
    except OSError as exc:
        raise ParameterError(f"cannot read {what} {str(path)!r}: "
                             f"{exc.strerror or exc}") from None
    except ValueError as exc:                       # e.g. a NUL byte in the name
        raise ParameterError(f"cannot read {what} {str(path)!r}: {exc}") from None
    if not stat.S_ISREG(info.st_mode):
        kind = ("a directory" if stat.S_ISDIR(info.st_mode) else "a FIFO"
                if stat.S_ISFIFO(info.st_mode) else "not a regular file")
        raise ParameterError(f"{what} {str(path)!r} is {kind}; expected a TOML file")
    if info.st_size > MAX_TOML_BYTES:
        raise ParameterError(f"{what} {str(path)!r} is larger than {MAX_TOML_BYTES} bytes; "
                             f"a {what} is a short TOML text")


def _base_parameters(value, folder):
    if value is None:
        return Parameters()
    path = pathlib.Path(_string("campaign.params", value))
    if not path.is_absolute():
        path = folder / path
    try:
        _regular_file("parameter file", path)
        return Parameters.from_toml(path)
    except ParameterError as exc:
        _fail("campaign.params", f"{path}: {exc}")


def _campaign(data, folder, where):
    if "campaign" not in data:
        _fail("campaign", "required: the [campaign] table (controllers, cases, samples, seed)")
    table = _table("campaign", data["campaign"])
    _known("campaign", table, _CAMPAIGN_KEYS)
    for key in ("controllers", "cases", "samples", "seed"):
        if key not in table:
            _fail(f"campaign.{key}", "required")
    ctl = table["controllers"]
    if ctl == "all":
        ctl = list(CONTROLLER_NAMES)
    if not isinstance(ctl, list) or not ctl:
        _fail("campaign.controllers", f"expected a non-empty array of controller names or "
                                      f"\"all\", got {ctl!r}")
    for c in ctl:
        _string("campaign.controllers", c, CONTROLLER_NAMES)
    if len(set(ctl)) != len(ctl):
        _fail("campaign.controllers", "a controller is listed twice")
    cases = table["cases"]
    if not isinstance(cases, list) or not cases:
        _fail("campaign.cases", f"expected a non-empty array of cases (1, 2), got {cases!r}")
    for c in cases:
        if isinstance(c, bool) or c not in (1, 2):
            _fail("campaign.cases", f"{c!r} is not a case (1 or 2)")
    if len(set(cases)) != len(cases):
        _fail("campaign.cases", "a case is listed twice")
    name = table.get("name")
    if name is None:
        name = pathlib.Path(where).stem if where else "campaign"
    out = dict(
        name=_name("campaign.name", _string("campaign.name", name)),
        controllers=tuple(ctl), cases=tuple(cases),
        samples=_checked(check_int, "campaign.samples", table["samples"], 1, MAX_SAMPLES),
        seed=_integer("campaign.seed", table["seed"], lo=0),
        nominal=_string("campaign.nominal", table.get("nominal", "fixed"), NOMINAL_MODES),
        base=_base_parameters(table.get("params"), folder),
    )
    if "gains" in table:
        out["gains"] = _gain_file("campaign.gains", table["gains"], folder)
    if "t_final" in table:
        out["t_final"] = _checked(check_duration, "campaign.t_final", table["t_final"],
                                  T_FINAL_MAX)
        _check_grid("campaign.t_final", out["t_final"], DT_OUT)
    for key in ("sample_time", "delay"):
        if key in table:
            out[key] = _checked(check_real, f"campaign.{key}", table[key])
    if "chunk" in table:
        out["chunk"] = _integer("campaign.chunk", table["chunk"], lo=1)
    return out


def load_spec(source):
    """Read and validate a campaign spec.

    Parameters
    ----------
    source : str, os.PathLike, dict or CampaignSpec
        A path to a TOML file (UTF-8), TOML text, the parsed dict, or a spec
        (returned as is).  Paths in the spec (``campaign.params``) are
        relative to the file's folder (to the working directory for text
        and dicts).

    Returns
    -------
    CampaignSpec

    Raises
    ------
    ParameterError
        The first bad key, naming it and the reason: an unreadable or
        non-UTF-8 file, malformed TOML, an unknown key, a wrong type, a value
        out of range, an unknown controller, case or parameter name, a
        distribution reaching outside its parameter's range, a correlation
        matrix that is not positive definite, an invalid fault.
    """
    if isinstance(source, CampaignSpec):
        return source
    data, where, folder = _read(source)
    try:
        return _build(data, where, folder)
    except ParameterError as exc:
        if where:
            raise ParameterError(f"{where}: {exc}") from None
        raise


def _build(data, where, folder):
    if not isinstance(data, dict):
        _fail("(top)", "expected a table")
    _known("", data, _TOP_KEYS)
    camp = _campaign(data, folder, where)
    base = camp["base"]
    uncertain = _uncertain(data, base)
    names = tuple(u.name for u in uncertain)
    correlation = _correlation(data, names)
    common = _faults.parse_faults("faults", _table("faults", data.get("faults", {})))
    scenarios = _scenarios(data, common, set(names))
    if len({s.name for s in scenarios}) != len(scenarios):
        _fail("scenarios", "a scenario name is used twice")
    for s in scenarios:
        _faults.check_against(f"scenarios.{s.name}" if data.get("scenarios") else "faults",
                              s.faults, base)
    variants = _variants(data, camp["controllers"], folder)
    checks = _table("checks", data.get("checks", {}))
    _known("checks", checks, _CHECK_KEYS)
    beta = _boolean("checks.beta", checks.get("beta", False))
    sensor_keys = [f"{'scenarios.' + s.name if 'scenarios' in data else 'faults'}.{f.kind}"
                   for s in scenarios for f in s.faults if f.target == "sensor"]
    sampled_keys = sensor_keys + [f"campaign.{k}" for k in ("sample_time", "delay")
                                  if k in camp]
    if sampled_keys and "sample_time" not in camp:
        camp["sample_time"] = DEFAULT_SAMPLE_TIME
    if camp.get("sample_time") is not None:
        # the bounds erectctl.simulate enforces, before any run
        _checked(lambda _key, st, dl: check_sampling(
            st, dl, None, engine="compiled", names={"sample_time": "campaign.sample_time",
                                             "delay": "campaign.delay"}),
            "campaign.sample_time", camp["sample_time"], camp.get("delay"))
    for variant in variants:
        _check_variant_grid(f"variants.{variant.name}", variant, camp.get("t_final"),
                            camp["cases"], base)
    spec = CampaignSpec(uncertain=uncertain, correlation=correlation, scenarios=scenarios,
                        variants=variants, thresholds=_thresholds(data), beta_check=beta,
                        source=where, **camp)
    if spec.n_runs > MAX_RUNS:
        _fail("campaign.samples", f"{spec.samples} samples give {spec.n_runs} runs (samples x "
                                  f"scenarios x the variants' controllers x cases); at most "
                                  f"{MAX_RUNS} runs in one campaign")
    if spec.chunk is None:
        spec = _replace(spec, chunk=default_chunk(spec.n_runs))
    return spec


def _replace(spec, **changes):
    import dataclasses
    return dataclasses.replace(spec, **changes)
