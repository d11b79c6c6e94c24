"""One run of a campaign and one chunk of runs: what a worker process executes.

:func:`run_chunk` runs the tasks of one chunk and returns one compact row per
run (the inputs, the metrics and the verdict; never the series).  Each run
is one :func:`erectctl.simulate` call on the sample's true plant and the
controllers' nominal model, with the scenario's faults; the metrics come
from its :class:`~erectctl.SimulationResult`.  A run that raises is
recorded with its error message (metrics NaN, failed), never raised.

The first call in a process runs a 10 ms warm-up simulation, so that the
compiled functions are loaded from numba's cache before the first measured
run (its time is not in any row's ``wall_s``).

Layer: campaign.  Imports the controllers, simulation and analysis layers.
"""

import math
import time
import traceback

import numpy as np

from ..controllers.gains import Gains
from ..controllers.nominal import nominal_parameters
from ..simulation.closed_loop import simulate
from . import faults as _faults
from .sampling import noise_seed, sample_parameters

__all__ = ["run_task", "run_chunk", "run_metrics", "warm_up", "METRIC_COLUMNS",
           "KEY_COLUMNS", "RISE_FAMILY", "LAMBDA_CONTROLLERS", "columns"]

#: Columns that name a run, in the table's order (``run`` is its index in
#: :meth:`CampaignSpec.tasks`).
KEY_COLUMNS = ("run", "sample", "scenario", "variant", "controller", "case")
#: Columns after the uncertain parameters: (name, dtype).
METRIC_COLUMNS = (
    ("faults", "str"),
    ("tracking_Me", "float"), ("tracking_mu", "float"), ("tracking_sigma", "float"),
    ("sync_Me", "float"), ("sync_mu", "float"), ("sync_sigma", "float"),
    ("peak_pressure_MPa", "float"), ("relief_open", "bool"), ("pump_saturation_s", "float"),
    ("lambda_min", "float"), ("beta_required", "float"), ("beta_required_smooth", "float"),
    ("beta_satisfied_smooth", "float"),
    ("ok", "bool"), ("passed", "bool"), ("failed_checks", "str"), ("error", "str"),
    ("warnings", "str"),
    ("n_rhs", "int"), ("wall_s", "float"),
)
#: Controllers to which the beta condition of Eq. 53 applies.
RISE_FAMILY = ("RISE-NN-TAS", "RISE-TAS")
#: Controllers whose stability proof has the matrix Lambda of Eq. 60.
LAMBDA_CONTROLLERS = ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS")
_PRESSURES = ("P_Z1", "P_F1", "P_Z2", "P_F2")

_state = {"warm": False, "lambda": None}


def columns(spec):
    """Every column of the results table of ``spec``, in order."""
    return list(KEY_COLUMNS) + list(spec.parameter_names) + [c for c, _t in METRIC_COLUMNS]


def warm_up():
    """Load the compiled functions of a run once per process (10 ms of simulated time)."""
    if not _state["warm"]:
        simulate("RISE-TAS", 1, t_final=0.01)
        _state["warm"] = True


def _lambda_min(gains=None):
    """kappa_min of Lambda (Eq. 60) for the model-based gains of ``gains`` (a GainSet;
    None: the paper's), memoised per gain set."""
    g = Gains() if gains is None else gains.rise
    key = (g.k1, g.k2, g.k3, g.k4, g.k_r)
    memo = _state["lambda"]
    if memo is None:
        memo = _state["lambda"] = {}
    if key not in memo:
        from ..analysis.lyapunov import lyapunov_matrix
        memo[key] = lyapunov_matrix(k1=g.k1, k2=g.k2, k3=g.k3, k4=g.k4, kr=g.k_r).kappa_min
    return memo[key]


def run_metrics(result, params):
    """The campaign's metrics of one :class:`~erectctl.SimulationResult`.

    Parameters
    ----------
    result : SimulationResult
    params : Parameters
        The true plant of the run (unused: the run's own diagnostics know it;
        kept for the signature).

    Returns
    -------
    dict
        ``tracking_Me, tracking_mu, tracking_sigma`` [deg], ``sync_*`` [mm]
        (Eqs. 69-71), ``peak_pressure_MPa`` (largest chamber pressure,
        absolute), and from the run's diagnostics
        (:mod:`erectctl.simulation.diagnostics`): ``relief_open`` (a
        ``relief_open`` warning: a chamber within 2 eps_p of
        ``fluid.P_relief``), ``pump_saturation_s`` (the longer of the two
        pumps' ``pump_saturated`` durations), ``ok`` (no fatal warning),
        ``warnings`` (the kinds, ``;``-separated) and ``n_rhs``.
    """
    sig = result.signals
    peak = float(max(np.max(sig[name]) for name in _PRESSURES))
    warnings = result.warnings
    saturated = [w.duration for w in warnings if w.kind == "pump_saturated"]
    return {
        "tracking_Me": result.tracking.Me, "tracking_mu": result.tracking.mu,
        "tracking_sigma": result.tracking.sigma, "sync_Me": result.sync.Me,
        "sync_mu": result.sync.mu, "sync_sigma": result.sync.sigma,
        "peak_pressure_MPa": peak * 1e-6,
        "relief_open": any(w.kind == "relief_open" for w in warnings),
        "pump_saturation_s": float(max(saturated, default=0.0)),
        "ok": bool(result.ok),
        "warnings": ";".join(sorted({w.kind for w in warnings})),
        "n_rhs": int(result.n_rhs),
    }


def _nominal(spec, true, base):
    """The controllers' model: of the scenario's base plant (fixed) or of this sample's
    (truth)."""
    return nominal_parameters(true if spec.nominal == "truth" else base)


def _empty_row(spec, task, values, run_index):
    row = {"run": run_index, "sample": task.sample, "scenario": task.scenario,
           "variant": task.variant, "controller": task.controller, "case": task.case}
    row.update({name: float(v) for name, v in zip(spec.parameter_names, values)})
    for name, kind in METRIC_COLUMNS:
        row[name] = {"float": math.nan, "bool": False, "str": "", "int": 0}[kind]
    return row


def _one_line(exc):
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def run_task(spec, task, values, run_index, *, metrics=None):
    """Run one task and return its row (see :func:`columns`); never raises for a bad run.

    ``metrics``, optional: a module-level function ``metrics(result, true)`` of
    the run's :class:`~erectctl.SimulationResult` and true plant whose dict
    of further metrics is added to the row (e.g. the pump metrics of
    :mod:`erectctl.tune`); an exception it raises makes the run an error.
    """
    start = time.perf_counter()
    row = _empty_row(spec, task, values, run_index)
    scenario = spec.scenario(task.scenario)
    row["faults"] = scenario.describe()
    variant = spec.variant(task.variant)
    gains = variant.resolve_gains(spec.gains)
    if task.controller in LAMBDA_CONTROLLERS:
        row["lambda_min"] = _lambda_min(gains)
    warnings = []
    try:
        base = scenario.base_parameters(spec.base)
        true = sample_parameters(base, spec.parameter_names, values)
        nominal = _nominal(spec, true, base)
        true = _faults.apply_plant_faults(true, scenario.faults)
        nominal = _faults.apply_model_faults(nominal, true, scenario.faults)
        settings = _faults.sensor_settings(scenario.faults, spec.sample_time, spec.delay)
        kwargs = _faults.engine_kwargs(settings, noise_seed(spec.seed, task.sample))
        ctrl, extra = variant.simulate_arguments(spec.controller(task.controller), nominal,
                                                 gains)
        kwargs.update(extra)
        result = simulate(ctrl, task.case, params=true, nominal=nominal, t_final=spec.t_final,
                          **kwargs)
        row.update(run_metrics(result, true))
        if metrics is not None:
            row.update(metrics(result, true))
        warnings += [k for k in row["warnings"].split(";") if k]
        if spec.beta_check and task.controller in RISE_FAMILY:
            try:
                from ..analysis.uncertainty import rise_bound_check
                chk = rise_bound_check(task.controller, task.case, gains=gains, params=true,
                                       nominal=nominal)
                row["beta_required"] = chk.required
                row["beta_required_smooth"] = chk.required_smooth
                row["beta_satisfied_smooth"] = float(chk.satisfied_smooth)
            except Exception as exc:    # a diagnostic: the run itself stands
                warnings.append(f"beta check failed: {_one_line(exc)}".replace(";", ","))
        # a run with a fatal warning (load not lifted, end angle not reached,
        # integrator stopped) fails whatever its metrics
        failed = [w.kind for w in result.warnings if w.fatal] + spec.thresholds.failed(row)
        row["passed"] = not failed
        row["failed_checks"] = ";".join(failed)
    except Exception as exc:
        row["error"] = _one_line(exc)
        frames = traceback.extract_tb(exc.__traceback__)
        if frames:
            where = frames[-1]
            row["error"] += f" (at {where.filename.rsplit('/', 1)[-1]}:{where.lineno})"
        row["passed"] = False
        row["failed_checks"] = "error"
    row["warnings"] = ";".join(warnings)
    row["wall_s"] = time.perf_counter() - start
    return row


def run_chunk(spec, items, metrics=None):
    """Run the tasks of one chunk.

    Parameters
    ----------
    spec : CampaignSpec
    items : list of (run index, Task, values)
    metrics : callable, optional
        Further metrics of each run (see :func:`run_task`).

    Returns
    -------
    list of dict
        One row per task, in the order given.
    """
    warm_up()
    return [run_task(spec, task, values, index, metrics=metrics)
            for index, task, values in items]
