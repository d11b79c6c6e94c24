"""The campaign spec: a TOML file parsed and validated into frozen dataclasses.

A campaign runs every (sample, scenario, variant, controller, case) of its
spec.  :func:`load_spec` reads the TOML (a path, TOML text or an already
parsed dict) and returns a :class:`CampaignSpec`; every bad key, type, range,
parameter name or correlation is refused with :class:`erectctl.ParameterError`
naming the key and the reason, before any run.  ``docs/campaigns.md`` is the
reference of the format; in short::

    [campaign]
    controllers = ["RISE-NN-TAS", "PID-CC"]   # or "all"; or your own Controller as
                              # "my_law.py:OBJ" (relative to the spec's folder) or
                              # "package.module:OBJ"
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
    [scenarios.umax9.plant]   # ... or changes of the base plant (fields of Parameters)
    "pump.u_max" = 9.0

    [variants.paper]          # named extra keyword arguments of erectctl.simulate
    [variants.adaptive]       # ... or options of the paper's controllers
    allocation = "adaptive"
    controllers = ["RISE-NN-TAS", "RISE-TAS"]   # a subset of campaign.controllers
                              # (default: all of them): the controllers that have it
    [variants.gamma500]       # ... or gains: a gain file (a path) or changes of the
    gains = {gamma = 500}     # campaign's gains (fields of [rise], or rise/pid/allocation tables)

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
import stat
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from .._validate import check_bool, check_duration, check_int, check_real, check_str
from ..controllers.gainfile import GAIN_TABLES, GainSet
from ..controllers.gains import CONTROLLER_NAMES
from ..controllers.protocol import Controller
from ..controllers.reference import (absolute_reference, describe_controller, is_reference,
                                     load_controller)
from ..errors import ParameterError
from ..model.parameters import (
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
from .keys import (key_boolean, key_checked, key_fail, key_integer, key_known, key_name,
                   key_number, key_string, key_table, quoted, type_name)
from .sampling import sample_parameters
from .uncertain import (DISTRIBUTIONS, LOGNORMAL_SIGMA_MAX, Distribution, Uncertain,
                        parameter_field, parse_correlation, parse_uncertain)

__all__ = ["CampaignSpec", "Distribution", "Uncertain", "Scenario", "Variant", "Thresholds",
           "Task", "load_spec", "DISTRIBUTIONS", "NOMINAL_MODES", "THRESHOLD_KEYS",
           "DEFAULT_SCENARIO", "DEFAULT_VARIANT", "DEFAULT_SAMPLE_TIME", "MAX_CHUNK",
           "MAX_SAMPLES", "MAX_RUNS", "LOGNORMAL_SIGMA_MAX", "default_chunk",
           "CONTROLLER_OPTIONS", "PLANT_KEY", "changed_gains", "read_spec_source"]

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
#: Scenario key of the table of changes of the base plant ("group.field" = value).
PLANT_KEY = "plant"
#: The gain table whose fields a variant's inline ``gains = {field = value}`` names
#: (other tables by name: ``gains = {pid = {kP = 50}}``).
_FLAT_GAIN_TABLE = "rise"

_TOP_KEYS = ("campaign", "uncertain", "correlation", "faults", "scenarios", "variants",
             "thresholds", "checks")
_CAMPAIGN_KEYS = ("name", "controllers", "cases", "samples", "seed", "nominal", "params",
                  "gains", "t_final", "sample_time", "delay", "chunk")
_CHECK_KEYS = ("beta",)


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
    plant : tuple of (str, float)
        Changes of the base plant (``[scenarios.<name>.plant]``: dotted field
        names of :class:`erectctl.Parameters` and their values, sorted): the
        scenario's runs sample their true plant around this base, and the
        controllers' fixed nominal model is that of this base (a value we
        chose, changed, rather than a fault the controllers do not know).
    """

    name: str
    faults: tuple
    plant: tuple = ()

    def describe(self):
        changes = [f"{k}={v:g}" for k, v in self.plant]
        if not self.faults and changes:
            return "; ".join(changes)
        return "; ".join(changes + [_faults.describe(self.faults)])

    def base_parameters(self, base):
        """The scenario's base plant: ``base`` with :attr:`plant` set."""
        if not self.plant:
            return base
        return sample_parameters(base, [k for k, _v in self.plant], [v for _k, v in self.plant])

    def as_dict(self):
        out = {"name": self.name, "faults": [f.as_dict() for f in self.faults],
               "describe": self.describe()}
        # only when given, so that the fingerprints of specs without it stay
        if self.plant:
            out["plant"] = dict(self.plant)
        return out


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
    gain_changes : tuple of ((str, str), object)
        Gains changed on top of the campaign's (``gains = {gamma = 500}``):
        ((table, field), value), sorted; applied by :meth:`resolve_gains` at
        run time, so that ``erectctl campaign --gains FILE`` changes the gains
        they are applied to.
    """

    name: str
    kwargs: tuple[tuple[str, object], ...] = ()
    gains: GainSet | None = None
    controllers: tuple[str, ...] | None = None
    gain_changes: tuple = ()

    def resolve_gains(self, gains=None):
        """The gains of this variant's runs, given the campaign's ``gains`` (a GainSet or
        None: the paper's): its own gain file, or ``gains``, with :attr:`gain_changes`."""
        gains = self.gains if self.gains is not None else gains
        if not self.gain_changes:
            return gains
        return changed_gains(gains, self.gain_changes)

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
        gains = self.resolve_gains(gains)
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
        if self.gain_changes:
            out["set_gains"] = {f"{t}.{f}": v for (t, f), v in self.gain_changes}
        return out


def changed_gains(gains, changes):
    """``gains`` (a GainSet; None: the paper's) with ``changes``, ((table, field), value)
    pairs, set (validated as a gain file is)."""
    data = (GainSet() if gains is None else gains).to_dict()
    for (table, name), value in changes:
        data[table][name] = value
    return GainSet.from_dict(data, "gains")


def _gain_changes(key, table):
    """((table, field), value) pairs of a variant's inline gain table, sorted: a key
    naming a gain table (rise, pid, allocation) holds a table of its fields; any other
    key is a field of [rise] (the model-based controllers' gains)."""
    table = key_table(key, table)
    if not table:
        key_fail(key, "empty: give gain = value entries (e.g. gains = {gamma = 500}) or "
                      "leave it out")
    changes = []
    for name, value in table.items():
        if name in GAIN_TABLES:
            for field_name, v in key_table(f"{key}.{name}", value).items():
                changes.append(((name, field_name), v))
        else:
            changes.append(((_FLAT_GAIN_TABLE, name), value))
    for (t, f), v in changes:
        if isinstance(v, (dict, list)):
            key_fail(f"{key}.{f}" if t == _FLAT_GAIN_TABLE else f"{key}.{t}.{f}",
                     f"a gain is a number or a string, got {type_name(v)}")
    changes.sort(key=lambda c: c[0])
    try:
        changed_gains(None, changes)
    except ParameterError as exc:
        key_fail(key, str(exc))
    return tuple(changes)


@dataclass(frozen=True)
class Thresholds:
    """Pass/fail thresholds of one run (None: not checked).

    A run passes when it completed and meets every threshold given:
    tracking and sync M_e, the peak chamber pressure and the pump
    saturation time at or below theirs, and (``relief_open = False``) no
    chamber at the relief-valve cracking pressure.
    """

    tracking_Me_deg: float | None = None
    sync_Me_mm: float | None = None
    peak_pressure_MPa: float | None = None
    relief_open: bool | None = None
    pump_saturation_s: float | None = None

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


def _plant_changes(key, table, base, sampled):
    """The sorted ((name, value), ...) of a scenario's ``plant`` table, each a numeric,
    non-derived field of Parameters that is not uncertain, and valid together."""
    table = key_table(key, table)
    if not table:
        key_fail(key, "empty: give \"group.field\" = value entries or leave it out")
    changes = []
    for name, value in table.items():
        where = f"{key}.{quoted(name)}"
        group, _fname, _meta, _value = parameter_field(where, name, base)
        if group == "faults":
            key_fail(where, "the fault factors are set by the scenario's faults (leakage, "
                            "pump, pump_stuck), not by plant")
        if name in sampled:
            key_fail(where, "an uncertain parameter of this spec: it cannot also be set")
        changes.append((name, key_number(where, value)))
    changes.sort()
    try:
        sample_parameters(base, [k for k, _v in changes], [v for _k, v in changes])
    except ParameterError as exc:
        key_fail(key, f"gives an invalid plant: {exc}")
    return tuple(changes)


def _scenarios(data, common, sampled, base):
    table = data.get("scenarios")
    if table is None:
        return (Scenario(DEFAULT_SCENARIO, _faults.check_combination("faults", common,
                                                                     sampled)),)
    table = key_table("scenarios", table)
    if not table:
        key_fail("scenarios", "empty: give at least one [scenarios.<name>] or leave it out")
    out = []
    for name, faults in table.items():
        key = f"scenarios.{name}"
        key_name(key, name)
        faults = dict(key_table(key, faults))
        plant = ()
        if PLANT_KEY in faults:
            plant = _plant_changes(f"{key}.{PLANT_KEY}", faults.pop(PLANT_KEY), base, sampled)
        own = _faults.parse_faults(key, faults)
        kinds = {f.kind for f in own}
        merged = tuple(f for f in common if f.kind not in kinds) + own
        out.append(Scenario(name, _faults.check_combination(key, merged, sampled), plant))
    return tuple(out)


def _gain_file(key, value, folder):
    """The GainSet of the gain file ``value`` (relative to ``folder``)."""
    path = pathlib.Path(key_string(key, value))
    if not path.is_absolute():
        path = folder / path
    try:
        _regular_file("gain file", path)
        return GainSet.from_toml(path)
    except ParameterError as exc:
        key_fail(key, f"{path}: {exc}")


def _variant_controllers(key, value, controllers):
    """The subset ``value`` of the campaign's ``controllers``, in the campaign's order
    (None: all of them, however written, so that the fingerprint does not depend on it)."""
    if value == "all":
        return None
    if not isinstance(value, list) or not value:
        key_fail(key, f"expected a non-empty array of the campaign's controllers or \"all\", got "
                   f"{value!r}")
    for c in value:
        key_string(key, c)
        if c not in controllers:
            key_fail(key, f"{c!r} is not a controller of the campaign (campaign.controllers: "
                       f"{', '.join(controllers)})")
    if len(set(value)) != len(value):
        key_fail(key, "a controller is listed twice")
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
        key_fail(key, str(exc))


def _variants(data, controllers, folder):
    table = data.get("variants")
    if table is None:
        return (Variant(DEFAULT_VARIANT),)
    table = key_table("variants", table)
    if not table:
        key_fail("variants", "empty: give at least one [variants.<name>] or leave it out")
    from ..simulation.closed_loop import simulate
    accepted = (set(inspect.signature(simulate).parameters) | set(CONTROLLER_OPTIONS)) \
        - _RESERVED_KWARGS
    out = []
    for name, kwargs in table.items():
        key = f"variants.{name}"
        key_name(key, name)
        kwargs = dict(key_table(key, kwargs))
        gains, changes = None, ()
        if isinstance(kwargs.get(_GAIN_KEY), dict):
            changes = _gain_changes(f"{key}.{_GAIN_KEY}", kwargs.pop(_GAIN_KEY))
        elif _GAIN_KEY in kwargs:
            gains = _gain_file(f"{key}.{_GAIN_KEY}", kwargs.pop(_GAIN_KEY), folder)
        subset = None
        if _CONTROLLERS_KEY in kwargs:
            subset = _variant_controllers(f"{key}.{_CONTROLLERS_KEY}",
                                          kwargs.pop(_CONTROLLERS_KEY), controllers)
        for k, v in kwargs.items():
            if k in _RESERVED_KWARGS:
                key_fail(f"{key}.{k}", "set by the campaign itself, not by a variant")
            if k not in accepted:
                key_fail(f"{key}.{k}", f"not a keyword argument of erectctl.simulate or an "
                                    f"option of the paper's controllers (accepted: "
                                    f"{', '.join(sorted(accepted))})")
            if isinstance(v, (dict, list)):
                key_fail(f"{key}.{k}", "a variant's values are numbers, strings or booleans")
            if k in _VARIANT_CHECKS:
                kwargs[k] = key_checked(_VARIANT_CHECKS[k], f"{key}.{k}", v)
        variant = Variant(name, tuple(sorted(kwargs.items())), gains, subset, changes)
        if variant.controller_options():
            for c in variant.runs(controllers):
                try:
                    variant.controller(c, None, variant.resolve_gains(None))
                except ParameterError as exc:
                    key_fail(key, f"not for {c}: {exc} (a variant's controllers = [...] may "
                               f"leave it out)")
        out.append(variant)
    return tuple(out)


def _thresholds(data):
    table = key_table("thresholds", data.get("thresholds", {}))
    key_known("thresholds", table, tuple(THRESHOLD_KEYS))
    values = {}
    for key, value in table.items():
        kind = THRESHOLD_KEYS[key][0]
        if kind == "bool":
            values[key] = key_boolean(f"thresholds.{key}", value)
        else:
            values[key] = key_number(f"thresholds.{key}", value, lo=0.0, lo_open=True)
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
    user_controllers : tuple of (str, str, dict)
        For each user controller of ``controllers`` (a reference
        ``FILE.py:OBJ`` or ``module:OBJ``, :mod:`erectctl.controllers.reference`):
        the reference as written (its label in the results), the reference
        each worker imports (the file made absolute) and its
        :func:`~erectctl.controllers.reference.describe_controller`.
    """

    name: str
    controllers: tuple[str, ...]
    cases: tuple[int, ...]
    samples: int
    seed: int
    nominal: str = "fixed"
    base: Parameters = field(default_factory=Parameters)
    t_final: float | None = None
    sample_time: float | None = None
    delay: float | None = None
    chunk: int | None = None
    uncertain: tuple[Uncertain, ...] = ()
    correlation: tuple[tuple[float, ...], ...] = ()
    scenarios: tuple[Scenario, ...] = (Scenario(DEFAULT_SCENARIO, ()),)
    variants: tuple[Variant, ...] = (Variant(DEFAULT_VARIANT),)
    thresholds: Thresholds = field(default_factory=Thresholds)
    beta_check: bool = False
    gains: GainSet | None = None
    source: str | None = None
    user_controllers: tuple[tuple[str, str, str], ...] = ()

    def controller(self, label: str) -> str | Controller:
        """What a run of the controller ``label`` simulates: the paper name, or the user's
        :class:`~erectctl.controllers.protocol.Controller` imported in this process (by
        reference, never pickled: a worker imports the file itself, once)."""
        for text, ref, _description in self.user_controllers:
            if text == label:
                return load_controller(ref)
        return label

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(u.name for u in self.uncertain)

    @property
    def n_runs(self) -> int:
        per_sample = sum(len(v.runs(self.controllers)) for v in self.variants)
        return self.samples * len(self.scenarios) * per_sample * len(self.cases)

    def variant_controllers(self, name: str) -> tuple[str, ...]:
        """The controllers that the variant ``name`` runs, in the campaign's order."""
        return self.variant(name).runs(self.controllers)

    @property
    def sampled(self) -> bool:
        """True when the runs use a sampled controller (sensor faults, sample time, delay)."""
        return self.sample_time is not None

    def tasks(self) -> list[Task]:
        """Every run, in the table's order: sample, scenario, variant, controller, case
        (the controllers of each variant only)."""
        return [Task(i, s.name, v.name, c, k) for i in range(self.samples)
                for s in self.scenarios for v in self.variants
                for c in v.runs(self.controllers) for k in self.cases]

    def scenario(self, name: str) -> Scenario:
        return next(s for s in self.scenarios if s.name == name)

    def variant(self, name: str) -> Variant:
        return next(v for v in self.variants if v.name == name)

    def as_dict(self) -> dict[str, object]:
        """A JSON-ready description (the report's and summary's copy of the spec)."""
        return {
            "name": self.name, "controllers": list(self.controllers),
            "cases": list(self.cases), "samples": self.samples, "seed": self.seed,
            "nominal": self.nominal, "t_final": self.t_final,
            "sample_time": self.sample_time, "delay": self.delay, "chunk": self.chunk,
            "uncertain": [{"name": u.name, "nominal": u.nominal, "unit": u.unit,
                           **u.distribution.as_dict()} for u in self.uncertain],
            "correlation": [list(r) for r in self.correlation],
            "scenarios": [s.as_dict() for s in self.scenarios],
            "variants": [v.as_dict() for v in self.variants],
            "thresholds": self.thresholds.as_dict(),
            "checks": {"beta": self.beta_check},
            "base": self.base.as_dict(),
            # only when given, so that the fingerprints of specs without gains stay
            **({} if self.gains is None else {"gains": self.gains.to_dict()}),
            # likewise for user controllers (their parameters and law source decide runs)
            **({} if not self.user_controllers else {"user_controllers": {
                text: description for text, _ref, description in self.user_controllers}}),
        }

    def with_gains(self, gains: GainSet) -> "CampaignSpec":
        """This spec with the campaign's gains replaced (``erectctl campaign --gains``)."""
        if gains is not None and not isinstance(gains, GainSet):
            raise ParameterError(f"gains must be an erectctl.GainSet, got "
                                 f"{type(gains).__name__}")
        return _replace(self, gains=gains)

    def fingerprint(self) -> str:
        """SHA-256 of everything that decides the results (not the name, file or path)."""
        data = self.as_dict()
        del data["name"]
        text = json.dumps(data, sort_keys=True, default=repr)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


def read_spec_source(source: object, what: str = "campaign spec"
                     ) -> tuple[dict[str, Any], str | None, pathlib.Path]:
    """(parsed TOML dict, source path or None, directory for relative paths) of a spec.

    ``source`` is a dict (taken as is), TOML text (a string with a newline,
    ``=`` or ``[``) or a path.  Files are read as the parameter files are
    (:func:`erectctl.model.parameters.read_text_file` and ``parse_toml``):
    a regular file only, UTF-8 only, at most 1 MiB, TOML not nested too
    deeply.  ``what`` names the spec in the messages (the campaign's, the
    tuning's: :func:`erectctl.tune.load_tune_spec`).
    """
    if isinstance(source, dict):
        return source, None, pathlib.Path.cwd()
    if isinstance(source, (str, os.PathLike)):
        text_like = isinstance(source, str) and any(c in source for c in "\n=[")
        if not text_like:
            path = pathlib.Path(source)
            _regular_file(what, path)
            text = read_text_file(path, what=what)
            where, folder = str(path), path.parent
        else:
            text, where, folder = str(source), None, pathlib.Path.cwd()
        text = text.removeprefix("\ufeff")    # a UTF-8 byte order mark
        return parse_toml(text, source=f"{what} {where or '(text)'}"), where, folder
    raise ParameterError(f"a {what} is a path, TOML text or a dict, got "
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
    path = pathlib.Path(key_string("campaign.params", value))
    if not path.is_absolute():
        path = folder / path
    try:
        _regular_file("parameter file", path)
        return Parameters.from_toml(path)
    except ParameterError as exc:
        key_fail("campaign.params", f"{path}: {exc}")


def _user_controller(key, text, folder):
    """(reference, absolute reference, description) of a user controller of the spec."""
    try:
        ctrl = load_controller(text, base=folder)
        ref = absolute_reference(text, base=folder)
    except ParameterError as exc:
        key_fail(key, str(exc))
    return text, ref, describe_controller(ctrl)


def _controller_list(ctl, folder):
    """(labels, user controllers) of ``campaign.controllers``: paper names or references."""
    if ctl == "all":
        ctl = list(CONTROLLER_NAMES)
    if not isinstance(ctl, list) or not ctl:
        key_fail("campaign.controllers", f"expected a non-empty array of controller names or "
                                      f"\"all\", got {ctl!r}")
    users = []
    for c in ctl:
        if is_reference(c):
            users.append(_user_controller("campaign.controllers", c, folder))
        else:
            key_string("campaign.controllers", c, CONTROLLER_NAMES)
    if len(set(ctl)) != len(ctl):
        key_fail("campaign.controllers", "a controller is listed twice")
    return tuple(ctl), tuple(users)


def _campaign(data, folder, where):
    if "campaign" not in data:
        key_fail("campaign", "required: the [campaign] table (controllers, cases, samples, seed)")
    table = key_table("campaign", data["campaign"])
    key_known("campaign", table, _CAMPAIGN_KEYS)
    for key in ("controllers", "cases", "samples", "seed"):
        if key not in table:
            key_fail(f"campaign.{key}", "required")
    ctl, users = _controller_list(table["controllers"], folder)
    cases = table["cases"]
    if not isinstance(cases, list) or not cases:
        key_fail("campaign.cases", f"expected a non-empty array of cases (1, 2), got {cases!r}")
    for c in cases:
        if isinstance(c, bool) or c not in (1, 2):
            key_fail("campaign.cases", f"{c!r} is not a case (1 or 2)")
    if len(set(cases)) != len(cases):
        key_fail("campaign.cases", "a case is listed twice")
    name = table.get("name")
    if name is None:
        name = pathlib.Path(where).stem if where else "campaign"
    out = dict(
        name=key_name("campaign.name", key_string("campaign.name", name)),
        controllers=ctl, cases=tuple(cases),
        samples=key_checked(check_int, "campaign.samples", table["samples"], 1, MAX_SAMPLES),
        seed=key_integer("campaign.seed", table["seed"], lo=0),
        nominal=key_string("campaign.nominal", table.get("nominal", "fixed"), NOMINAL_MODES),
        base=_base_parameters(table.get("params"), folder),
        user_controllers=users,
    )
    if "gains" in table:
        out["gains"] = _gain_file("campaign.gains", table["gains"], folder)
    if "t_final" in table:
        out["t_final"] = key_checked(check_duration, "campaign.t_final", table["t_final"],
                                  T_FINAL_MAX)
        _check_grid("campaign.t_final", out["t_final"], DT_OUT)
    for key in ("sample_time", "delay"):
        if key in table:
            out[key] = key_checked(check_real, f"campaign.{key}", table[key])
    if "chunk" in table:
        out["chunk"] = key_integer("campaign.chunk", table["chunk"], lo=1)
    return out


def load_spec(source: str | os.PathLike[str] | Mapping[str, object] | CampaignSpec
              ) -> CampaignSpec:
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
    data, where, folder = read_spec_source(source)
    try:
        return _build(data, where, folder)
    except ParameterError as exc:
        if where:
            raise ParameterError(f"{where}: {exc}") from None
        raise


def _build(data, where, folder):
    if not isinstance(data, dict):
        key_fail("(top)", "expected a table")
    key_known("", data, _TOP_KEYS)
    camp = _campaign(data, folder, where)
    base = camp["base"]
    uncertain = parse_uncertain(data, base)
    names = tuple(u.name for u in uncertain)
    correlation = parse_correlation(data, names)
    common = _faults.parse_faults("faults", key_table("faults", data.get("faults", {})))
    scenarios = _scenarios(data, common, set(names), base)
    if len({s.name for s in scenarios}) != len(scenarios):
        key_fail("scenarios", "a scenario name is used twice")
    for s in scenarios:
        _faults.check_against(f"scenarios.{s.name}" if data.get("scenarios") else "faults",
                              s.faults, s.base_parameters(base))
    variants = _variants(data, camp["controllers"], folder)
    checks = key_table("checks", data.get("checks", {}))
    key_known("checks", checks, _CHECK_KEYS)
    beta = key_boolean("checks.beta", checks.get("beta", False))
    sensor_keys = [f"{'scenarios.' + s.name if 'scenarios' in data else 'faults'}.{f.kind}"
                   for s in scenarios for f in s.faults if f.target == "sensor"]
    sampled_keys = sensor_keys + [f"campaign.{k}" for k in ("sample_time", "delay")
                                  if k in camp]
    if sampled_keys and "sample_time" not in camp:
        camp["sample_time"] = DEFAULT_SAMPLE_TIME
    if camp.get("sample_time") is not None:
        # the bounds erectctl.simulate enforces, before any run
        key_checked(lambda _key, st, dl: check_sampling(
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
        key_fail("campaign.samples", f"{spec.samples} samples give {spec.n_runs} runs (samples x "
                                  f"scenarios x the variants' controllers x cases); at most "
                                  f"{MAX_RUNS} runs in one campaign")
    if spec.chunk is None:
        spec = _replace(spec, chunk=default_chunk(spec.n_runs))
    return spec


def _replace(spec, **changes):
    import dataclasses
    return dataclasses.replace(spec, **changes)
