"""The tuning spec: a TOML file parsed and validated into a frozen :class:`TuneSpec`.

A tuning spec is a campaign spec (``[campaign]``, ``[uncertain.*]``,
``[[correlation]]``, ``[faults.*]``, ``[scenarios.*]``, ``[thresholds]``:
parsed by :func:`erectctl.campaign.load_spec` itself, so a design is judged
on the machine as a campaign samples it) plus four tables of its own::

    [tune]
    controller = "RISE-TAS"    # a paper controller (resolve_controller; in a dict given
                               # to the Python API also an erectctl.Controller)
    trials = 200
    seed = 2
    sampler = "tpe"            # tpe | cmaes | nsga2 (default: tpe, nsga2 for several objectives)
    # startup_trials = 10      # TPE's random trials before its model
    # population = 24          # NSGA-II's population
    # validation_seed = 5      # held-out samples (default: campaign.seed + 1)
    # validation_factor = 5    # held-out samples = factor x campaign.samples
    # search_rtol = 1e-3       # CVODE's rtol of the trials' runs (default: the engine's);
                               # the validation always runs at the engine's default

    [design."k2"]              # a field of erectctl.Gains (PIDGains for PID-CC; a
                               # Controller's parameter)
    low = 5.0
    high = 40.0
    log = true

    # also = ["k4"]            # the same value for these gains (a symmetric pair)

    [design."collision"]       # or a choice among values: the option fields of
    choices = ["paper", "full"]  # erectctl.Gains (collision, anti_windup, nn_units) take
                               # nothing else; a number may take choices too

    [objectives]               # each minimised over the runs of a trial
    tracking_Me = "p95"        # p50 | p95 | max | mean (deg)
    # sync_Me = "p95"          # (mm)
    # pump_rms = "mean"        # RMS pump command (V)
    # pump_energy = "mean"     # hydraulic work of the two pumps (J)

    [constraints]
    lambda_positive = true     # kappa_min(Lambda of Eq. 60) > 0 (RISE family)
    # beta_bound = true        # beta >= the Eq. 53 bound of every sample (checks.beta)
    # pump_saturation = 0.05   # largest share of a run's time a pump command is at u_max
    # peak_pressure = 20.0     # largest chamber pressure of any run [MPa] (relief: 21)
    # relief_open = false      # no run opens a relief valve
    # run_ok = true            # every run completes without a fatal warning (default true)
    # passes = 0.95            # at least this share of the runs meets every [thresholds]
    # [constraints.margins]    # the loop's margins (in motion; discrete, at rest, if sampled)
    # angles_deg = [20.0, 45.0, 70.0]
    # gain_margin_db = 6.0
    # phase_margin_deg = 30.0
    # loops = ["common", "differential"]

The campaign's ``controllers``, ``gains`` and ``[variants]`` are the
tuning's to set and are refused in a tuning spec.  Every bad key, type or
value is refused with :class:`erectctl.ParameterError` naming the key, the
value and the bound, before any run.

Layer: tune (above campaign).  Imports the campaign, controllers and model layers.
"""

import dataclasses
import hashlib
import json
import math
import os
import pathlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .._validate import check_int
from ..campaign.keys import (key_boolean, key_checked, key_integer, key_known, key_number,
                             key_string, key_table)
from ..campaign.spec import DEFAULT_VARIANT, CampaignSpec, Variant, load_spec, read_spec_source
from ..controllers.gains import CONTROLLER_NAMES, Gains, PIDGains
from ..controllers.protocol import Controller
from ..controllers.reference import is_reference, load_controller
from ..errors import ParameterError
from ..simulation.limits import RTOL_MAX, RTOL_MIN

__all__ = ["TuneSpec", "DesignVariable", "Objective", "Constraints", "MarginConstraint",
           "load_tune_spec", "resolve_controller", "controller_name", "design_fields",
           "ControllerVariant", "controller_campaign", "SAMPLERS",
           "OBJECTIVE_METRICS", "STATISTICS", "MAX_TRIALS", "TUNE_KEYS", "LAMBDA_FAMILY"]

#: optuna samplers by name.
SAMPLERS = ("tpe", "cmaes", "nsga2")
#: Objective metrics: name -> (row column, unit, meaning).
OBJECTIVE_METRICS = {
    "tracking_Me": ("tracking_Me", "deg", "largest tracking error M_e of a run"),
    "sync_Me": ("sync_Me", "mm", "largest synchronisation error M_e of a run"),
    "pump_rms": ("pump_rms", "V", "RMS of the two pump commands over a run"),
    "pump_energy": ("pump_energy", "J", "hydraulic work the two pumps deliver over a run"),
}
#: Statistics of an objective over the runs of a trial.
STATISTICS = ("p50", "p95", "max", "mean")
#: Most trials of one study.
MAX_TRIALS = 100_000
#: Keys of ``[tune]``.
TUNE_KEYS = ("controller", "trials", "seed", "sampler", "startup_trials", "population",
             "validation_seed", "validation_factor", "search_rtol")
#: Controllers whose gains enter Lambda of Eq. 60 (and, for the first two, Eq. 53's beta).
LAMBDA_FAMILY = ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS")
_BETA_FAMILY = ("RISE-NN-TAS", "RISE-TAS")
_OWN_TABLES = ("tune", "design", "objectives", "constraints")
_CONSTRAINT_KEYS = ("lambda_positive", "beta_bound", "pump_saturation", "peak_pressure",
                    "relief_open", "run_ok", "passes", "margins")
_MARGIN_KEYS = ("angles_deg", "gain_margin_db", "phase_margin_deg", "loops")
_MARGIN_LOOPS = ("u1", "u2", "common", "differential")
#: Fields of the gain dataclasses that no design may tune (``None`` means derived).
_NOT_TUNABLE = ("stage_lambda",)


def _fail(key, why):
    raise ParameterError(f"tune spec: {key}: {why}")


def _key(check, key, *args, **kwargs):
    """A check of :mod:`erectctl.campaign.keys` on a key of the tuning's own tables, its
    message ``tune spec: <key>: ...``."""
    try:
        return check(key, *args, **kwargs)
    except ParameterError as exc:
        raise ParameterError(f"tune spec: {str(exc).removeprefix('campaign spec: ')}") from None


def _number(key, value, *, lo=-math.inf, lo_open=False, hi=math.inf):
    return _key(key_number, key, value, lo=lo, lo_open=lo_open, hi=hi)


def _integer(key, value, lo, hi=None):
    if hi is None:
        return _key(key_integer, key, value, lo=lo)
    return _key(lambda k, v: key_checked(check_int, k, v, lo, hi), key, value)


def _boolean(key, value):
    return _key(key_boolean, key, value)


def _table(key, value):
    return _key(key_table, key, value)


def _known(key, table, known):
    _key(key_known, key, table, known)


def _choice(key, value, choices):
    return _key(key_string, key, value, choices)


@dataclass(frozen=True)
class DesignVariable:
    """One gain to tune: its name and its range (bounds and scale) or its choices.

    Attributes
    ----------
    name : str
        A field of :class:`erectctl.Gains` (RISE family) or
        :class:`erectctl.PIDGains` (PID-CC), or a parameter of a
        :class:`~erectctl.Controller`.
    low, high : float or None
        Bounds, in the field's unit (low < high); None for a choice.
    log : bool
        Sampled on a log scale (low > 0).
    choices : tuple or None
        The values a categorical variable takes (an option field such as
        ``collision``, or a number restricted to a few values); None for a
        range.
    also : tuple of str
        Other gains that take the same value (``k4`` with ``k3``: the two
        cylinders' thrust gains of a symmetric machine), not tuned apart.
    """

    name: str
    low: float | None
    high: float | None
    log: bool = False
    choices: tuple | None = None
    also: tuple = ()

    @property
    def categorical(self) -> bool:
        return self.choices is not None

    def describe(self) -> str:
        """The variable's range or choices, as the reports print it."""
        tied = "".join(f" (= `{a}`)" for a in self.also)
        if self.choices is not None:
            return f"`{self.name}`{tied} in {{{', '.join(map(str, self.choices))}}}"
        return (f"`{self.name}`{tied} in [{self.low:g}, {self.high:g}]"
                f"{' (log)' if self.log else ''}")

    def as_dict(self):
        out = {"name": self.name, "low": self.low, "high": self.high, "log": self.log}
        if self.categorical:
            out["choices"] = list(self.choices)
        if self.also:
            out["also"] = list(self.also)
        return out


@dataclass(frozen=True)
class Objective:
    """One objective: a statistic of a metric over the runs of a trial, minimised.

    Attributes
    ----------
    metric : str
        A key of :data:`OBJECTIVE_METRICS`.
    statistic : str
        One of :data:`STATISTICS`.
    """

    metric: str
    statistic: str

    @property
    def label(self):
        return f"{self.statistic} {self.metric} [{OBJECTIVE_METRICS[self.metric][1]}]"

    def as_dict(self):
        return {"metric": self.metric, "statistic": self.statistic,
                "unit": OBJECTIVE_METRICS[self.metric][1]}


@dataclass(frozen=True)
class MarginConstraint:
    """Margins of the loop at holds along the reference, at or above a bound.

    Attributes
    ----------
    angles_deg : tuple of float
        Erection angles of the holds [deg], each in (0, 90).
    gain_margin_db, phase_margin_deg : float or None
        Lower bounds [dB], [deg] (None: not checked).
    loops : tuple of str
        Loops of :func:`erectctl.analysis.margins` that must meet them.
    """

    angles_deg: tuple
    gain_margin_db: float | None = None
    phase_margin_deg: float | None = None
    loops: tuple = ("common", "differential")

    def as_dict(self):
        return {"angles_deg": list(self.angles_deg), "gain_margin_db": self.gain_margin_db,
                "phase_margin_deg": self.phase_margin_deg, "loops": list(self.loops)}


@dataclass(frozen=True)
class Constraints:
    """The constraints of a design (each None or False: not checked).

    Attributes
    ----------
    lambda_positive : bool
        kappa_min of Lambda (Eq. 60) > 0; checked before the runs (a design
        that fails it is not simulated).
    beta_bound : bool
        beta at or above the smoothed Eq. 53 bound of every sample
        (:func:`erectctl.analysis.rise_bound_check`, the campaign's
        ``checks.beta``).
    pump_saturation : float or None
        Largest share of a run's time that a pump command is at or beyond
        ``pump.u_max`` [-].
    peak_pressure : float or None
        Largest chamber pressure of any run [MPa] (absolute): below the
        relief valves' cracking pressure (``fluid.P_relief``, 21 MPa) it
        keeps them closed with a margin, and its value grades a design by how
        far it misses, where ``relief_open`` counts runs.
    relief_open : bool or None
        False: no run may open a relief valve.
    run_ok : bool
        Every run completes without error or fatal warning.
    passes : float or None
        Least share of the runs that meet every threshold of the campaign's
        ``[thresholds]`` (the share that the validation's yield counts) [-].
    margins : MarginConstraint or None
    """

    lambda_positive: bool = False
    beta_bound: bool = False
    pump_saturation: float | None = None
    peak_pressure: float | None = None
    relief_open: bool | None = None
    run_ok: bool = True
    passes: float | None = None
    margins: MarginConstraint | None = None

    def names(self):
        """The names of the constraint values, in the order of the study's constraints."""
        out = []
        if self.lambda_positive:
            out.append("lambda_positive")
        if self.beta_bound:
            out.append("beta_bound")
        if self.margins is not None:
            out.append("margins")
        if self.pump_saturation is not None:
            out.append("pump_saturation")
        if self.peak_pressure is not None:
            out.append("peak_pressure")
        if self.relief_open is False:
            out.append("relief_open")
        if self.run_ok:
            out.append("run_ok")
        if self.passes is not None:
            out.append("passes")
        return tuple(out)

    def as_dict(self):
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["margins"] = None if self.margins is None else self.margins.as_dict()
        return out


@dataclass(frozen=True)
class TuneSpec:
    """A validated tuning spec (see the module docstring).

    Attributes
    ----------
    controller : str or Controller
    trials : int
    seed : int
        The sampler's seed.
    sampler : str
    design : tuple of DesignVariable
    objectives : tuple of Objective
    constraints : Constraints
    campaign : CampaignSpec
        The scenario set of every trial (its one controller the tuned one).
    startup_trials, population : int
    validation_seed, validation_factor : int
    search_rtol : float or None
        CVODE's relative tolerance of every run of the trials (None: the
        engine's default); the validation runs at the engine's default.
    source : str or None
    """

    controller: str
    trials: int
    seed: int
    sampler: str
    design: tuple
    objectives: tuple
    constraints: Constraints
    campaign: CampaignSpec
    startup_trials: int = 10
    population: int = 24
    validation_seed: int | None = None
    validation_factor: int = 5
    search_rtol: float | None = None
    source: str | None = None

    @property
    def name(self) -> str:
        return self.campaign.name

    @property
    def directions(self) -> list[str]:
        return ["minimize"] * len(self.objectives)

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready description (summary.json's copy of the spec)."""
        own: dict[str, Any] = ({} if isinstance(self.controller, str) else
               {"parameters": dict(zip(self.controller.parameter_names,
                                       map(float, self.controller.parameters)))})
        return {"controller": controller_name(self.controller), **own,
                "trials": self.trials, "seed": self.seed,
                "sampler": self.sampler, "startup_trials": self.startup_trials,
                "population": self.population, "validation_seed": self.validation_seed,
                "validation_factor": self.validation_factor,
                "search_rtol": self.search_rtol,
                "design": [d.as_dict() for d in self.design],
                "objectives": [o.as_dict() for o in self.objectives],
                "constraints": self.constraints.as_dict(),
                "campaign": self.campaign.as_dict()}

    def fingerprint(self) -> str:
        """SHA-256 of what decides the trials (not ``trials``: a study may be extended)."""
        data = self.as_dict()
        del data["trials"]
        del data["campaign"]["name"]
        text = json.dumps(data, sort_keys=True, default=repr)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class ControllerVariant(Variant):
    """The one variant of a tuning of a user's :class:`~erectctl.Controller`: every run
    simulates ``controller`` (with the design's parameters).

    Attributes
    ----------
    controller_object : Controller
    """

    controller_object: object = None

    def simulate_arguments(self, kind, nominal, gains=None):
        """(the controller, the keyword arguments of :func:`erectctl.simulate`)."""
        return self.controller_object, self.as_kwargs()

    def as_dict(self):
        ctrl = self.controller_object
        return dict(super().as_dict(), controller=ctrl.name,
                    parameters=dict(zip(ctrl.parameter_names, map(float, ctrl.parameters))))


def controller_campaign(campaign, controller):
    """``campaign`` with ``controller`` (a :class:`~erectctl.Controller`) as its one
    controller: its runs simulate that object."""
    return dataclasses.replace(campaign, controllers=(controller.name,),
                               variants=(ControllerVariant(DEFAULT_VARIANT,
                                                           controller_object=controller),))


def resolve_controller(value: "str | Controller", *,
                       base: "str | os.PathLike[str] | None" = None) -> "str | Controller":
    """The controller a spec's ``tune.controller`` names (the one place it is resolved).

    Parameters
    ----------
    value : str or Controller
        A paper controller's name; a user's controller as ``FILE.py:NAME``
        or ``package.module:NAME`` (:func:`erectctl.controllers.reference.load_controller`,
        a relative path taken from ``base``); or (Python API: a spec given
        as a dict) an :class:`erectctl.Controller`.  A user's controller's
        parameters are the design variables.
    base : path-like, optional
        The folder of the spec file.

    Returns
    -------
    str or Controller

    Raises
    ------
    ParameterError
        For anything else, naming the value and the choices.
    """
    if isinstance(value, Controller):
        return value
    if is_reference(value):
        try:
            return load_controller(value, base=base)
        except ParameterError as exc:
            raise ParameterError(f"tune.controller: {exc}") from None
    return _choice("tune.controller", value, CONTROLLER_NAMES)


def controller_name(controller):
    """The name of a paper controller or of a :class:`~erectctl.Controller`."""
    return controller.name if isinstance(controller, Controller) else controller


def design_fields(controller):
    """{field: metadata} of the gains of ``controller`` that a design may tune: the
    numbers (metadata with a ``unit``) and the options (metadata with ``choices``,
    tuned by choice only); of a :class:`~erectctl.Controller`: its parameters, with
    no metadata."""
    if isinstance(controller, Controller):
        return {name: {} for name in controller.parameter_names}
    cls = PIDGains if controller == "PID-CC" else Gains
    return {f.name: f.metadata for f in dataclasses.fields(cls)
            if f.name not in _NOT_TUNABLE and ("unit" in f.metadata or "choices" in f.metadata)}


def _check_bound(controller, key, name, value):
    """Refuse a bound outside the gain's own range (the dataclass's check, renamed; a
    :class:`~erectctl.Controller` checks its parameters where its law probes them)."""
    if isinstance(controller, Controller):
        try:
            controller.replace(**{name: value})
        except ParameterError as exc:
            _fail(key, f"{value!r}: {exc}")
        return
    cls = PIDGains if controller == "PID-CC" else Gains
    try:
        cls(**{name: value})
    except ParameterError as exc:
        _fail(key, f"{value!r}: {exc}")


def _design(data, controller):
    table = _table("design", data.get("design", {}))
    if not table:
        _fail("design", "required: at least one [design.\"<gain>\"] table")
    known = design_fields(controller)
    out = []
    tied = {}
    for name, spec in table.items():
        key = f'design."{name}"'
        if name not in known:
            _fail(key, f"{name!r} is not a gain of {controller_name(controller)} to tune; known: "
                       f"{', '.join(known)}")
        spec = _table(key, spec)
        _known(key, spec, ("low", "high", "log", "choices", "also"))
        also = _also(key, name, spec.get("also", []), known, table, tied)
        if "choices" in spec or "choices" in known[name]:
            var = _categorical(key, name, {k: v for k, v in spec.items() if k != "also"},
                               known[name], controller)
            for a in also:
                for i, value in enumerate(var.choices):
                    _check_bound(controller, f"{key}.choices[{i}]", a, value)
            out.append(dataclasses.replace(var, also=also))
            continue
        for k in ("low", "high"):
            if k not in spec:
                _fail(f"{key}.{k}", "required")
        low = _number(f"{key}.low", spec["low"])
        high = _number(f"{key}.high", spec["high"])
        if not high > low:
            _fail(f"{key}.high", f"{high!r} must be > low = {low!r}")
        log = _boolean(f"{key}.log", spec.get("log", False))
        if log and low <= 0.0:
            _fail(f"{key}.low", f"{low!r} must be > 0 with log = true")
        for gain in (name, *also):
            _check_bound(controller, f"{key}.low", gain, low)
            _check_bound(controller, f"{key}.high", gain, high)
        out.append(DesignVariable(name, low, high, log, also=also))
    return tuple(out)


def _also(key, name, value, known, table, tied):
    """The gains ``also`` ties to ``name``: numbers, known, tuned nowhere else."""
    if not isinstance(value, list) or not all(isinstance(a, str) for a in value):
        _fail(f"{key}.also", f"{value!r} must be a list of gain names")
    for i, a in enumerate(value):
        where = f"{key}.also[{i}]"
        if a not in known:
            _fail(where, f"{a!r} is not a gain of the controller; known: {', '.join(known)}")
        if a == name or a in table:
            _fail(where, f"{a!r} is a design variable of its own")
        if a in tied:
            _fail(where, f"{a!r} is tied to {tied[a]!r} already")
        if "choices" in known[a] or "choices" in known[name]:
            _fail(where, f"{a!r}: only numbers are tied, not options")
        tied[a] = name
    return tuple(value)


def _categorical(key, name, spec, meta, controller):
    """A ``choices`` design variable: every choice checked as the gain's own value."""
    option = "choices" in meta
    if "choices" not in spec:
        _fail(f"{key}.choices", f"required: {name!r} is an option, tuned by choice among "
                                f"{', '.join(map(repr, meta['choices']))}")
    for k in ("low", "high", "log"):
        if k in spec:
            _fail(f"{key}.{k}", "a design variable has choices or a range, not both")
    choices = spec["choices"]
    if not isinstance(choices, list) or not choices:
        _fail(f"{key}.choices", f"{choices!r} must be a non-empty list")
    out = []
    for i, value in enumerate(choices):
        where = f"{key}.choices[{i}]"
        if option:
            _choice(where, value, tuple(meta["choices"]))
        else:
            value = _number(where, value)
            _check_bound(controller, where, name, value)
        if value in out:
            _fail(where, f"{value!r} is given twice")
        out.append(value)
    return DesignVariable(name, None, None, False, tuple(out))


def _objectives(data):
    table = _table("objectives", data.get("objectives", {}))
    if not table:
        _fail("objectives", f"required: at least one of {', '.join(OBJECTIVE_METRICS)}")
    _known("objectives", table, tuple(OBJECTIVE_METRICS))
    return tuple(Objective(m, _choice(f"objectives.{m}", s, STATISTICS))
                 for m, s in table.items())


def _margins(table):
    table = _table("constraints.margins", table)
    _known("constraints.margins", table, _MARGIN_KEYS)
    angles = table.get("angles_deg")
    if not isinstance(angles, list) or not angles:
        _fail("constraints.margins.angles_deg", f"expected a non-empty array of angles [deg], "
                                                f"got {angles!r}")
    out = []
    for a in angles:
        a = _number("constraints.margins.angles_deg", a)
        if not 0.0 < a < 90.0:
            _fail("constraints.margins.angles_deg", f"{a!r} is outside (0, 90) deg")
        out.append(a)
    gm = table.get("gain_margin_db")
    pm = table.get("phase_margin_deg")
    if gm is None and pm is None:
        _fail("constraints.margins", "give gain_margin_db, phase_margin_deg or both")
    gm = None if gm is None else _number("constraints.margins.gain_margin_db", gm, lo=0.0)
    pm = None if pm is None else _number("constraints.margins.phase_margin_deg", pm, lo=0.0)
    if pm is not None and pm >= 180.0:
        _fail("constraints.margins.phase_margin_deg", f"{pm!r} must be < 180")
    loops = table.get("loops", ["common", "differential"])
    if not isinstance(loops, list) or not loops:
        _fail("constraints.margins.loops", f"expected a non-empty array of {_MARGIN_LOOPS}")
    for lp in loops:
        _choice("constraints.margins.loops", lp, _MARGIN_LOOPS)
    return MarginConstraint(tuple(out), gm, pm, tuple(dict.fromkeys(loops)))


def _constraints(data, controller):
    table = _table("constraints", data.get("constraints", {}))
    _known("constraints", table, _CONSTRAINT_KEYS)
    out = {}
    for key in ("lambda_positive", "beta_bound", "run_ok"):
        if key in table:
            out[key] = _boolean(f"constraints.{key}", table[key])
    if out.get("lambda_positive") and controller not in LAMBDA_FAMILY:
        _fail("constraints.lambda_positive", f"Lambda of Eq. 60 is a condition of "
                                             f"{', '.join(LAMBDA_FAMILY)}, not of "
                                             f"{controller_name(controller)}")
    if out.get("beta_bound") and controller not in _BETA_FAMILY:
        _fail("constraints.beta_bound", f"the beta condition of Eq. 53 is one of "
                                        f"{', '.join(_BETA_FAMILY)}, not of "
                                        f"{controller_name(controller)}")
    if "pump_saturation" in table:
        share = _number("constraints.pump_saturation", table["pump_saturation"], lo=0.0)
        if share >= 1.0:
            _fail("constraints.pump_saturation", f"{share!r} is a share of time: must be < 1")
        out["pump_saturation"] = share
    if "peak_pressure" in table:
        out["peak_pressure"] = _number("constraints.peak_pressure", table["peak_pressure"],
                                       lo=0.0, lo_open=True)
    if "relief_open" in table:
        value = _boolean("constraints.relief_open", table["relief_open"])
        out["relief_open"] = None if value else False
    if "passes" in table:
        out["passes"] = _number("constraints.passes", table["passes"], lo=0.0, lo_open=True,
                                hi=1.0)
    if "margins" in table:
        out["margins"] = _margins(table["margins"])
    return Constraints(**out)


def _search_rtol(value):
    """``tune.search_rtol``: None, or a relative tolerance within simulate's bounds."""
    if value is None:
        return None
    return _number("tune.search_rtol", value, lo=RTOL_MIN, hi=RTOL_MAX)


def _tune_table(data):
    if "tune" not in data:
        _fail("tune", "required: the [tune] table (controller, trials, seed)")
    table = _table("tune", data["tune"])
    _known("tune", table, TUNE_KEYS)
    for key in ("controller", "trials", "seed"):
        if key not in table:
            _fail(f"tune.{key}", "required")
    return table


def _campaign_tables(data, controller, folder):
    """The campaign spec dict of the tuning: its tables, the tuned controller added."""
    camp = {k: v for k, v in data.items() if k not in _OWN_TABLES}
    if "variants" in camp:
        _fail("variants", "a tuning runs the one design of each trial; leave [variants] out")
    table = dict(_table("campaign", camp.get("campaign", {})))
    for key in ("controllers", "gains"):
        if key in table:
            _fail(f"campaign.{key}", "set by the tuning (tune.controller, the design); "
                                     "leave it out")
    # a user's Controller runs as the campaign's one variant (erectctl.tune.evaluate); the
    # campaign parser knows the paper's names only, so it checks the tables with one of them
    table["controllers"] = [controller if isinstance(controller, str) else CONTROLLER_NAMES[0]]
    params = table.get("params")
    if isinstance(params, str) and not pathlib.Path(params).is_absolute():
        table["params"] = str(folder / params)     # relative to the spec's folder
    camp["campaign"] = table
    return camp


def load_tune_spec(source: "str | os.PathLike[str] | Mapping[str, Any] | TuneSpec") -> "TuneSpec":
    """Read and validate a tuning spec.

    Parameters
    ----------
    source : str, os.PathLike, dict or TuneSpec
        A path to a TOML file, TOML text, the parsed dict, or a spec
        (returned as is).

    Returns
    -------
    TuneSpec

    Raises
    ------
    ParameterError
        The first bad key, naming it, the value and the bound.
    """
    if isinstance(source, TuneSpec):
        return source
    data, where, folder = read_spec_source(source, "tune spec")
    try:
        return _build(data, where, folder)
    except ParameterError as exc:
        if where:
            raise ParameterError(f"{where}: {exc}") from None
        raise


def _build(data, where, folder):
    if not isinstance(data, dict):
        _fail("(top)", "expected a table")
    table = _tune_table(data)
    controller = resolve_controller(table["controller"], base=folder)
    campaign = load_spec(_campaign_tables(data, controller, folder))
    if isinstance(controller, Controller):
        campaign = controller_campaign(campaign, controller)
    if where and campaign.name == "campaign":
        campaign = dataclasses.replace(campaign, name=pathlib.Path(where).stem)
    objectives = _objectives(data)
    constraints = _constraints(data, controller)
    if constraints.beta_bound and not campaign.beta_check:
        campaign = dataclasses.replace(campaign, beta_check=True)
    sampler = table.get("sampler", "nsga2" if len(objectives) > 1 else "tpe")
    sampler = _choice("tune.sampler", sampler, SAMPLERS)
    if sampler == "cmaes" and len(objectives) > 1:
        _fail("tune.sampler", "'cmaes' optimises one objective; use 'nsga2' or 'tpe' for "
                              f"{len(objectives)} objectives")
    vseed = table.get("validation_seed", campaign.seed + 1)
    vseed = _integer("tune.validation_seed", vseed, 0)
    if vseed == campaign.seed:
        _fail("tune.validation_seed", f"{vseed!r} is campaign.seed: the held-out samples must "
                                      f"be others")
    return TuneSpec(
        controller=controller,
        trials=_integer("tune.trials", table["trials"], 1, MAX_TRIALS),
        seed=_integer("tune.seed", table["seed"], 0),
        sampler=sampler, design=_design(data, controller), objectives=objectives,
        constraints=constraints, campaign=campaign,
        startup_trials=_integer("tune.startup_trials", table.get("startup_trials", 10), 1),
        population=_integer("tune.population", table.get("population", 24), 2),
        validation_seed=vseed,
        validation_factor=_integer("tune.validation_factor",
                                   table.get("validation_factor", 5), 1, 100),
        search_rtol=_search_rtol(table.get("search_rtol")),
        source=where)
