"""Validation that cannot be tuned to, and the study's files.

The chosen design (:func:`chosen_trial`), the paper's gains (a user's
:class:`~erectctl.Controller`: its own parameters) and a trial the user
picks are each run on held-out samples (:func:`held_out_campaign`: the
tuning's campaign with ``tune.validation_seed`` and ``validation_factor``
times the samples) and on the nominal plant (:func:`nominal_campaign`: the
base plant, no uncertain parameter), through the same executor.
:func:`write_outputs` then writes ``gains.toml`` (a gain file every
``--gains`` reads; not for a user's Controller, whose design is in the
summary), ``summary.json`` and ``report.html`` together
(:class:`erectctl._io.OutputSet`).

``summary.json``::

    {"tune": {spec..., "fingerprint"}, "study": {"trials", "complete", "failed",
     "feasible", "pareto"},
     "best": {"trial", "design_index", "feasible", "gains", "objectives", "constraints"},
     "picked": {...} (with --pick), "gains_file": "best" | "picked",
     "validation": {"samples", "seed", "runs", "passed", "yield", "errors",
                    "tracking": {"p50", "p95", "max"}, "sync": {...},
                    "relief_open", "failed_checks", "rtol", "pump_saturation_share",
                    "objectives",
                    "nominal": {"tracking_Me", "sync_Me", "ok", "passed", "relief_open"}},
     "picked_validation": {...} (with --pick), "paper_gains_validation": {...}}

``failed_checks`` is the share of the held-out runs failing each check
(a threshold, a fatal warning, ``error``); ``rtol`` is CVODE's tolerance of
the validation runs, always the compiled engine's default
(:data:`erectctl.simulation.closed_loop.COMPILED_RTOL`), whatever ``tune.search_rtol``
the trials ran at.  It depends on the spec and the runs only (no timing), so it is the same
whatever the executor.

Layer: tune.
"""

import dataclasses
import json

from .._io import OutputSet, json_safe
from ..campaign.spec import default_chunk
from ..controllers.gainfile import GainSet
from ..simulation.closed_loop import COMPILED_RTOL
from .evaluate import (baseline_design, design_campaign, design_chunks, design_gains,
                       run_design, statistic)
from .study import (GAINS_FILE, REPORT_FILE, SUMMARY_FILE, complete_trials, feasible,
                    pareto_front, picked_trial)

__all__ = ["held_out_campaign", "nominal_campaign", "validate_gains", "chosen_trial",
           "trial_summary", "build_summary", "write_outputs"]


def _with_samples(campaign, **changes):
    spec = dataclasses.replace(campaign, **changes)
    return dataclasses.replace(spec, chunk=default_chunk(spec.n_runs))


def held_out_campaign(spec):
    """The held-out samples: another seed, ``validation_factor`` times the samples."""
    camp = spec.campaign
    return _with_samples(camp, seed=spec.validation_seed,
                         samples=camp.samples * spec.validation_factor)


def nominal_campaign(spec):
    """The nominal plant: the base plant alone (one sample, no uncertain parameter)."""
    return _with_samples(spec.campaign, uncertain=(), correlation=(), samples=1)


def _stats(values):
    return {"p50": statistic(values, "p50"), "p95": statistic(values, "p95"),
            "max": statistic(values, "max")}


def _failed_shares(rows):
    """{check: share of ``rows`` that fail it} (a threshold of ``[thresholds]``, a fatal
    warning's kind, or ``error``), by name; a run may fail several."""
    counts = {}
    for r in rows:
        for name in filter(None, r["failed_checks"].split(";")):
            counts[name] = counts.get(name, 0) + 1
    return {name: counts[name] / len(rows) for name in sorted(counts)}


def validate_gains(spec, gains, executor):
    """The held-out and nominal validation of ``gains``: (summary dict, held-out rows)."""
    held = design_campaign(held_out_campaign(spec), gains)
    rows = run_design(held, design_chunks(held), executor)
    nom = design_campaign(nominal_campaign(spec), gains)
    nominal_rows = run_design(nom, design_chunks(nom), executor)
    n = len(rows)
    passed = sum(1 for r in rows if r["passed"])
    done = [r for r in rows if not r["error"]]
    out = {
        "samples": held.samples, "seed": held.seed, "runs": n, "passed": passed,
        "yield": passed / n if n else None,
        "errors": n - len(done),
        "tracking": _stats([r["tracking_Me"] for r in done]),
        "sync": _stats([r["sync_Me"] for r in done]),
        "relief_open": sum(1 for r in done if r["relief_open"]) / len(done) if done else None,
        "failed_checks": _failed_shares(rows),
        "rtol": COMPILED_RTOL,
        "pump_saturation_share": statistic([r["pump_saturation_share"] for r in done], "max"),
        "objectives": {o.label: statistic([r[o.metric] for r in done], o.statistic)
                       for o in spec.objectives},
        "nominal": [{"case": r["case"], "tracking_Me": r["tracking_Me"],
                     "sync_Me": r["sync_Me"], "ok": bool(r["ok"]),
                     "passed": bool(r["passed"]), "relief_open": bool(r["relief_open"])}
                    for r in nominal_rows],
    }
    return out, rows


def _violation(trial):
    return sum(max(v, 0.0) for v in trial.user_attrs.get("constraints", ()))


def chosen_trial(spec, study):
    """The design the study recommends.

    One objective: the feasible trial of the smallest objective.  Several: of
    the Pareto front of the feasible trials, the one of the smallest first
    objective.  With no feasible trial: the one of the smallest total
    constraint violation (then the smallest first objective).  None when no
    trial is complete.
    """
    done = complete_trials(study)
    if not done:
        return None
    front = pareto_front(done) if len(spec.objectives) > 1 else [t for t in done
                                                                  if feasible(t)]
    if front:
        return min(front, key=lambda t: (t.user_attrs["objectives"][0],
                                         t.user_attrs["design_index"]))
    return min(done, key=lambda t: (_violation(t), t.user_attrs["objectives"][0],
                                    t.user_attrs["design_index"]))


def trial_summary(spec, trial):
    """{trial, design_index, feasible, gains, objectives, constraints} of a trial."""
    names = trial.user_attrs.get("constraint_names", [])
    return {"trial": trial.number, "design_index": trial.user_attrs.get("design_index"),
            "feasible": feasible(trial),
            "gains": {d.name: trial.params[d.name] for d in spec.design},
            "objectives": {o.label: v for o, v in zip(spec.objectives,
                                                      trial.user_attrs["objectives"])},
            "constraints": dict(zip(names, trial.user_attrs.get("constraints", []))),
            "margins": trial.user_attrs.get("margins")}


def build_summary(spec, study, validations, *, best, picked=None):
    """The summary dict (see the module docstring); ``validations``: {key: dict}."""
    from optuna.trial import TrialState
    trials = study.get_trials(deepcopy=False)
    done = complete_trials(study)
    out = {
        "tune": dict(spec.as_dict(), fingerprint=spec.fingerprint()),
        "study": {"trials": len(trials), "complete": len(done),
                  "failed": sum(1 for t in trials if t.state == TrialState.FAIL),
                  "feasible": sum(1 for t in done if feasible(t)),
                  "pareto": ([t.number for t in pareto_front(done)]
                             if len(spec.objectives) > 1 else None)},
        "best": trial_summary(spec, best),
        "gains_file": "picked" if picked is not None else "best",
    }
    if picked is not None:
        out["picked"] = trial_summary(spec, picked)
    out.update(validations)
    return json_safe(out)


def write_outputs(spec, study, *, executor, out, pick=None, report=True):
    """Validate the chosen (and picked) design and the paper's gains; write the files.

    Returns
    -------
    dict
        The summary.
    """
    best = chosen_trial(spec, study)
    if best is None:
        from ..errors import ParameterError
        raise ParameterError("the study has no complete trial to validate")
    picked = picked_trial(study, pick) if pick is not None else None
    validations, held_rows = {}, {}
    best_gains = design_gains(spec, best.params)
    validations["validation"], held_rows["tuned"] = validate_gains(spec, best_gains, executor)
    if picked is not None:
        picked_gains = design_gains(spec, picked.params)
        validations["picked_validation"], held_rows["picked"] = validate_gains(
            spec, picked_gains, executor)
    validations["paper_gains_validation"], held_rows["paper"] = validate_gains(
        spec, baseline_design(spec), executor)
    summary = build_summary(spec, study, validations, best=best, picked=picked)
    chosen_gains = picked_gains if picked is not None else best_gains
    text = json.dumps(summary, indent=1, allow_nan=False) + "\n"
    html = None
    if report:
        from .report import build_report_html
        html = build_report_html(spec, study, summary, held_rows=held_rows, gains=chosen_gains)
    with OutputSet(out) as output:
        if isinstance(chosen_gains, GainSet):     # a user's Controller: its summary only
            output.write_text(GAINS_FILE, chosen_gains.to_toml())
        output.write_text(SUMMARY_FILE, text)
        if html is not None:
            output.write_text(REPORT_FILE, html)
    return summary

