"""One design judged on the scenario set: its runs, objectives and constraints.

A design (the values of the spec's design variables) becomes a
:class:`~erectctl.GainSet` (:func:`design_gains`: the paper's gains with the
design's fields replaced), the campaign spec of the tuning with those gains
(:func:`design_campaign`), and its runs go through the campaign executors
(:func:`run_design`: local processes or Dask, the campaign's own worker) on
the samples drawn once for the study (:func:`erectctl.campaign.sampling.sample_values`:
the same plant samples and sensor-noise seeds for every trial, common random
numbers).  Each run's row is the campaign's, with the pump metrics of
:func:`pump_metrics` added.

:func:`objective_values` and :func:`constraint_values` reduce the rows to
the numbers the optimizer sees.  Constraint values follow optuna's
convention: a design is feasible when every value is <= 0, and a positive
value is how far it misses:

=====================  ====================================================
``lambda_positive``    -kappa_min(Lambda of Eq. 60) [1/s]; checked first:
                       a design that fails it is not simulated
``beta_bound``         share of samples whose smoothed Eq. 53 bound exceeds
                       beta (or was not estimated)
``margins``            largest shortfall of the gain margin [dB] or the
                       phase margin [deg] below its bound, over the angles
                       and loops; :data:`UNSTABLE_MARGIN` for a hold whose
                       closed loop is unstable
``pump_saturation``    largest share of a run's time at |u| >= u_max minus
                       the bound
``peak_pressure``      largest chamber pressure of any run [MPa] minus the
                       bound
``relief_open``        share of runs that open a relief valve
``run_ok``             share of runs with an error or a fatal warning
``passes``             the bound minus the share of runs that meet every
                       threshold of the campaign's ``[thresholds]``
=====================  ====================================================

Layer: tune.  Imports the campaign, analysis, controllers and model layers.
"""

import dataclasses
import math

import numpy as np

from ..campaign.faults import engine_kwargs, sensor_settings
from ..campaign.sampling import sample_values
from ..controllers.gainfile import GainSet
from ..controllers.nominal import nominal_parameters
from ..controllers.protocol import Controller
from .spec import OBJECTIVE_METRICS, controller_campaign

__all__ = ["pump_metrics", "design_gains", "baseline_design", "loop_arguments",
           "design_campaign", "trial_campaign", "design_chunks", "run_design",
           "objective_values", "constraint_values", "lambda_value", "margin_value",
           "statistic", "UNSTABLE_MARGIN", "loop_sensors", "warm_up"]

#: The constraint value of a hold whose closed loop is unstable [dB or deg].
UNSTABLE_MARGIN = 1000.0


def pump_metrics(result, true):
    """The pump metrics of one run (the ``metrics`` hook of the campaign worker).

    Parameters
    ----------
    result : SimulationResult
    true : Parameters
        The run's true plant.

    Returns
    -------
    dict
        ``pump_rms`` [V]: sqrt of the time mean of (u1^2 + u2^2) / 2;
        ``pump_energy`` [J]: the hydraulic work the two main pumps deliver
        (the positive part of their power, :func:`erectctl.analysis.power_balance`);
        ``pump_saturation_share`` [-]: the share of the run's time at which a
        pump command is at or beyond ``pump.u_max``.
    """
    from ..analysis.energy import power_balance
    t = np.asarray(result.t, dtype=float)
    u1 = np.asarray(result.signals["u1"], dtype=float)
    u2 = np.asarray(result.signals["u2"], dtype=float)
    span = float(t[-1] - t[0]) if t.size > 1 else 0.0
    if span > 0.0:
        rms = math.sqrt(float(np.trapezoid(0.5 * (u1 ** 2 + u2 ** 2), t)) / span)
        at_limit = (np.maximum(np.abs(u1), np.abs(u2)) >= true.pump.u_max).astype(float)
        share = float(np.trapezoid(at_limit, t)) / span
    else:
        rms, share = math.nan, math.nan
    energy = power_balance(result, true).pump_work if result.states is not None else math.nan
    return {"pump_rms": rms, "pump_energy": float(energy), "pump_saturation_share": share}


def design_gains(spec, params, base=None):
    """The design ``params`` ({variable: value}) as what the runs use (a variable's
    ``also`` gains take its value).

    A paper controller: its :class:`~erectctl.GainSet`, ``base`` (default the
    paper's) with the design's fields of the tuned controller's table
    replaced.  A user's :class:`~erectctl.Controller`: the controller with
    those parameters (:meth:`~erectctl.Controller.replace`).
    """
    params = dict(params)
    for d in spec.design:
        if d.name in params:
            params.update({a: params[d.name] for a in d.also})
    if isinstance(spec.controller, Controller):
        return spec.controller.replace(**{k: _value(v) for k, v in params.items()})
    base = GainSet() if base is None else base
    if spec.controller == "PID-CC":
        return GainSet(rise=base.rise, pid=_replace(base.pid, params),
                       allocation=base.allocation)
    return GainSet(rise=_replace(base.rise, params), pid=base.pid, allocation=base.allocation)


def _value(v):
    """A design variable's value as the gain takes it: an option's string as is, a
    number as a float."""
    return v if isinstance(v, str) else float(v)


def _replace(obj, params):
    return dataclasses.replace(obj, **{k: _value(v) for k, v in params.items()})


def baseline_design(spec):
    """What the tuned design is validated against: the paper's gains, or the user's
    :class:`~erectctl.Controller` with its own parameters."""
    return spec.controller if isinstance(spec.controller, Controller) else GainSet()


def design_campaign(campaign, design):
    """The campaign spec of one design (a GainSet or a Controller, :func:`design_gains`)."""
    if isinstance(design, Controller):
        return controller_campaign(campaign, design)
    return campaign.with_gains(design)


def trial_campaign(spec, design):
    """The campaign of a trial's runs of ``design``: :func:`design_campaign` of the
    tuning's campaign, every run at CVODE's ``tune.search_rtol`` when the spec sets one.

    The validation (:mod:`erectctl.tune.validate`) uses :func:`design_campaign` and so
    runs at the engine's default tolerance whatever the search's.
    """
    camp = design_campaign(spec.campaign, design)
    if spec.search_rtol is None:
        return camp
    variants = tuple(dataclasses.replace(
        v, kwargs=tuple(sorted(dict(v.kwargs, rtol=spec.search_rtol).items())))
        for v in camp.variants)
    return dataclasses.replace(camp, variants=variants)


def loop_arguments(spec, design):
    """(controller, gains) of the loop analysis functions for a design."""
    if isinstance(design, Controller):
        return design, None
    return spec.controller, design.for_controller(spec.controller)


def warm_up(spec):
    """Load (or compile) in this process what a run of the study needs: one run of 10 ms
    of the tuned controller with the campaign's sample time, delay and sensors, and the
    pump metrics of it.

    The local executor forks its workers from this process for every trial, so
    they start with these functions loaded instead of each loading them again.
    """
    from ..simulation.closed_loop import simulate
    camp = spec.campaign
    kwargs = engine_kwargs(sensor_settings(camp.scenarios[0].faults, camp.sample_time,
                                           camp.delay), 0)
    result = simulate(spec.controller, camp.cases[0], params=camp.base, t_final=0.01,
                      **kwargs)
    pump_metrics(result, camp.base)


def design_chunks(campaign, values=None):
    """{chunk id: [(run index, Task, values)]} of every run of ``campaign``.

    ``values``: the samples' values (:func:`erectctl.campaign.sampling.sample_values`,
    drawn once for every trial); default drawn here.
    """
    values = sample_values(campaign) if values is None else values
    items = [(i, task, tuple(float(v) for v in values[task.sample]))
             for i, task in enumerate(campaign.tasks())]
    size = campaign.chunk
    return {cid: items[cid * size:(cid + 1) * size]
            for cid in range((len(items) + size - 1) // size)}


def run_design(campaign, chunks, executor):
    """The rows of every run of ``campaign`` (sorted by run), through ``executor``."""
    rows = []
    results = executor.run(campaign, chunks, metrics=pump_metrics)
    try:
        for _cid, part in results:
            rows += part
    finally:
        results.close()
    return sorted(rows, key=lambda r: r["run"])


def statistic(values, name):
    """``name`` (p50, p95, max, mean) of the finite ``values``; inf when none is finite."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.inf
    if name == "max":
        return float(np.max(v))
    if name == "mean":
        return float(np.mean(v))
    return float(np.percentile(v, {"p50": 50.0, "p95": 95.0}[name]))


def objective_values(spec, rows):
    """The objective values of a design (in the order of ``spec.objectives``)."""
    return [statistic([r[OBJECTIVE_METRICS[o.metric][0]] for r in rows], o.statistic)
            for o in spec.objectives]


def lambda_value(gains):
    """-kappa_min of Lambda (Eq. 60) for the RISE table of ``gains`` [1/s]."""
    from ..analysis.lyapunov import lyapunov_matrix
    g = gains.rise
    return -lyapunov_matrix(k1=g.k1, k2=g.k2, k3=g.k3, k4=g.k4, kr=g.k_r).kappa_min


def loop_sensors(campaign):
    """The sensors of the sampled controller of the campaign's first scenario (None when
    the campaign's controller is continuous): what the discrete margins see of them."""
    settings = sensor_settings(campaign.scenarios[0].faults, campaign.sample_time,
                               campaign.delay)
    if settings is None:
        return None
    return engine_kwargs(settings, 0)["sensors"]


def margin_value(spec, gains):
    """The margins constraint value of a design and the margins it met.

    The margins of :func:`erectctl.analysis.discrete_margins` (sampled
    campaign: its sample time, delay and sensors; its model is linearized at
    the hold, at rest) or of :func:`erectctl.analysis.margins` (continuous:
    the in-motion model, its default) on the nominal plant at each angle of
    ``spec.constraints.margins``.

    Returns
    -------
    (float, list of dict)
        The value (<= 0: met) and one row per (angle, loop): ``angle_deg``,
        ``loop``, ``gain_margin_db``, ``phase_margin_deg``, ``stable``.
    """
    from ..analysis.discrete import discrete_margins
    from ..analysis.frequency import margins
    req = spec.constraints.margins
    camp = spec.campaign
    nominal = nominal_parameters(camp.base)
    ctrl, g = loop_arguments(spec, gains)
    worst = -math.inf
    rows = []
    for deg in req.angles_deg:
        theta0 = math.radians(deg)
        if camp.sampled:
            m = discrete_margins(theta0, ctrl, camp.sample_time,
                                 delay=camp.delay or 0.0, sensors=loop_sensors(camp),
                                 params=camp.base, gains=g, nominal=nominal,
                                 loops=req.loops)
        else:
            m = margins(theta0, ctrl, camp.base, gains=g, nominal=nominal)
        stable = bool(m["closed_loop_stable"])
        for lp in req.loops:
            v = m["loops"][lp]
            gm, pm = v["gain_margin_db"], v["phase_margin_deg"]
            rows.append({"angle_deg": deg, "loop": lp, "gain_margin_db": gm,
                         "phase_margin_deg": pm, "stable": stable})
            if not stable:
                worst = max(worst, UNSTABLE_MARGIN)
                continue
            for have, need in ((gm, req.gain_margin_db), (pm, req.phase_margin_deg)):
                if need is None:
                    continue
                short = need - have if not math.isnan(have) else UNSTABLE_MARGIN
                worst = max(worst, min(short, UNSTABLE_MARGIN))
    return float(worst), rows


def constraint_values(spec, rows, gains, margin=None):
    """{name: value} of the constraints of a design (<= 0: met), in the order of
    :meth:`Constraints.names`.

    ``rows``: its runs (None when it was not simulated); ``margin``: the value of
    :func:`margin_value` when the spec has the margins constraint.
    """
    c = spec.constraints
    out = {}
    if c.lambda_positive:
        out["lambda_positive"] = lambda_value(gains)
    if rows is None:
        return out
    n = max(len(rows), 1)
    if c.beta_bound:
        beta = gains.rise.beta
        short = sum(1 for r in rows if not r["beta_required_smooth"] <= beta)
        out["beta_bound"] = short / n
    if c.margins is not None:
        out["margins"] = margin
    if c.pump_saturation is not None:
        share = statistic([r["pump_saturation_share"] for r in rows], "max")
        out["pump_saturation"] = min(share, 1.0) - c.pump_saturation
    if c.peak_pressure is not None:
        out["peak_pressure"] = statistic([r["peak_pressure_MPa"] for r in rows],
                                         "max") - c.peak_pressure
    if c.relief_open is False:
        out["relief_open"] = sum(1 for r in rows if r["relief_open"]) / n
    if c.run_ok:
        out["run_ok"] = sum(1 for r in rows if r["error"] or not r["ok"]) / n
    if c.passes is not None:
        out["passes"] = c.passes - sum(1 for r in rows if r["passed"]) / n
    return out
