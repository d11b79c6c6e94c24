"""The optuna study of a tuning: ask, evaluate, tell, resume.

:func:`erectctl.tune.run` validates the spec, checks ``DIR`` and takes its
lock (:class:`erectctl._io.FolderLock`: one writer), opens the optuna study in
``DIR/study.db`` (SQLite: its history opens with optuna's own tools,
``optuna.load_study(study_name="tune", storage="sqlite:///DIR/study.db")``),
and :func:`optimize` asks, evaluates and tells one trial at a time until
``spec.trials`` trials are complete; the runs of each trial go to the campaign executors
(local processes or Dask) in parallel.  Then the chosen design, the paper's
gains and a picked Pareto trial are validated on held-out samples and on the
nominal plant (:mod:`erectctl.tune.validate`) and ``DIR`` gets
``gains.toml``, ``summary.json`` and ``report.html``.

Determinism and resume.  The sampler of the k-th complete trial is made
afresh with a seed drawn from (``tune.seed``, k), so the k-th design depends
on the seed and the k - 1 designs before it only: a study stopped (Ctrl-C,
SIGTERM, ``kill -9``) and resumed asks the same designs as one that ran
through.  A trial left RUNNING by a kill is marked FAIL on resume (the
study's user attribute ``interrupted_trials`` lists their numbers) and its
design index is asked again, so no design is lost and none is counted twice:
the complete trials carry the design indices 0 .. trials - 1 once each.  The
runs are deterministic, so the objective values do not depend on the executor.

Constraints. TPE and NSGA-II get them as optuna constraints
(``optuna.trial.Trial.set_constraint``, one per name of
:meth:`~erectctl.tune.spec.Constraints.names`; also kept in the user
attribute ``constraints``): a feasible trial beats an infeasible one,
infeasible ones rank by their total violation. CMA-ES has no constraints in
optuna: it gets a penalty, each objective plus :data:`PENALTY` times the sum
of the positive constraint values (the user attribute ``objectives`` keeps
the values without it). A design that fails ``lambda_positive`` is not
simulated: its objectives are inf (CMA-ES: :data:`PENALTY` times (1 + the
violation)) and its other constraint values 1.

Layer: tune.  Imports the campaign layer and below; optuna, tqdm.
"""

import math
import pathlib
import sys
import numpy as np

from .._io import deferred_signals
from ..campaign.sampling import sample_values
from ..errors import ParameterError
from .evaluate import (constraint_values, design_chunks, design_gains, margin_value,
                       objective_values, run_design, trial_campaign, warm_up)

__all__ = ["optimize", "STUDY_NAME", "STUDY_FILE", "GAINS_FILE", "SUMMARY_FILE",
           "REPORT_FILE", "OUTPUT_NAMES", "PENALTY", "open_study", "complete_trials",
           "feasible", "pareto_front", "trial_seed", "make_sampler", "picked_trial", "check_study",
           "recover"]

STUDY_NAME = "tune"
STUDY_FILE = "study.db"
GAINS_FILE = "gains.toml"
SUMMARY_FILE = "summary.json"
REPORT_FILE = "report.html"
OUTPUT_NAMES = (STUDY_FILE, GAINS_FILE, SUMMARY_FILE, REPORT_FILE)
#: The CMA-ES penalty per unit of constraint violation.
PENALTY = 1e3
#: The constraint value of a constraint that was not evaluated (design not simulated).
_NOT_RUN = 1.0


def trial_seed(seed, index):
    """The sampler seed of the ``index``-th complete trial of a study of ``seed``."""
    ss = np.random.SeedSequence(int(seed), spawn_key=(int(index),))
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def make_sampler(spec, index):
    """The optuna sampler of the ``index``-th complete trial (see the module docstring)."""
    import optuna
    seed = trial_seed(spec.seed, index)
    if spec.sampler == "tpe":
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=spec.startup_trials)
    if spec.sampler == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=seed, population_size=spec.population)
    return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)


def _distributions(spec):
    import optuna
    return {d.name: (optuna.distributions.CategoricalDistribution(d.choices) if d.categorical
                     else optuna.distributions.FloatDistribution(d.low, d.high, log=d.log))
            for d in spec.design}


def open_study(out, spec=None):
    """The optuna study of the folder ``out`` (created with ``spec``'s directions if new)."""
    import optuna
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = f"sqlite:///{pathlib.Path(out).resolve() / STUDY_FILE}"
    if spec is None:
        return optuna.load_study(study_name=STUDY_NAME, storage=storage)
    return optuna.create_study(study_name=STUDY_NAME, storage=storage,
                               directions=spec.directions, load_if_exists=True)


def complete_trials(study):
    """The complete trials, by design index."""
    from optuna.trial import TrialState
    done = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    return sorted(done, key=lambda t: t.user_attrs.get("design_index", t.number))


def feasible(trial):
    """True if every constraint value of ``trial`` is <= 0."""
    return all(v <= 0.0 for v in trial.user_attrs.get("constraints", ()))


def _dominates(a, b):
    return all(x <= y for x, y in zip(a, b)) and any(x < y for x, y in zip(a, b))


def pareto_front(trials):
    """The feasible trials that no other feasible trial dominates (by their objectives)."""
    ok = [t for t in trials if feasible(t) and all(math.isfinite(v)
                                                   for v in t.user_attrs["objectives"])]
    return [t for t in ok if not any(_dominates(o.user_attrs["objectives"],
                                                t.user_attrs["objectives"]) for o in ok)]


def recover(study, note):
    """Mark the trials a killed run left RUNNING as FAIL (their designs are asked again)."""
    from optuna.trial import TrialState
    stale = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
    for t in stale:
        study.tell(t.number, state=TrialState.FAIL)       # by number: another process's trial
    if stale:
        done = study.user_attrs.get("interrupted_trials", [])
        study.set_user_attr("interrupted_trials", sorted(done + [t.number for t in stale]))
        note(f"{len(stale)} trial(s) left running by an interrupted study "
             f"({', '.join(str(t.number) for t in stale)}) marked failed; their designs "
             f"are evaluated again")


def check_study(study, spec, resume, out):
    fp = study.user_attrs.get("fingerprint")
    if fp is None:
        if study.get_trials(deepcopy=False):
            raise ParameterError(f"{out / STUDY_FILE} holds a study not made by erectctl tune")
        study.set_user_attr("fingerprint", spec.fingerprint())
        study.set_user_attr("spec", spec.as_dict())
        return
    if fp != spec.fingerprint():
        raise ParameterError(f"{out / STUDY_FILE} holds the study of another spec (its "
                             f"fingerprint {fp[:12]} is not {spec.fingerprint()[:12]}); use "
                             f"another --out")
    if not resume:
        raise ParameterError(f"{out / STUDY_FILE} holds a study of this spec already; "
                             f"--resume continues it (or use another --out)")


def _evaluate(spec, params, values, executor):
    """(objective values, constraints dict, rows or None, margin rows) of one design."""
    gains = design_gains(spec, params)
    cons = constraint_values(spec, None, gains)
    if cons.get("lambda_positive", -1.0) > 0.0:
        full = {name: cons.get(name, _NOT_RUN) for name in spec.constraints.names()}
        return [math.inf] * len(spec.objectives), full, None, []
    margin, margin_rows = (None, [])
    if spec.constraints.margins is not None:
        margin, margin_rows = margin_value(spec, gains)
    campaign = trial_campaign(spec, gains)
    rows = run_design(campaign, design_chunks(campaign, values), executor)
    cons = constraint_values(spec, rows, gains, margin)
    return objective_values(spec, rows), cons, rows, margin_rows


def _told_values(spec, objectives, cons):
    """What the sampler is told: the objectives, with the CMA-ES penalty."""
    if spec.sampler != "cmaes":
        return list(objectives)
    violation = sum(max(v, 0.0) for v in cons.values())
    if not all(math.isfinite(v) for v in objectives):
        return [PENALTY * (1.0 + violation)] * len(objectives)
    return [v + PENALTY * violation for v in objectives]


def _best_label(spec, study):
    done = complete_trials(study)
    ok = [t for t in done if feasible(t)]
    if len(spec.objectives) == 1:
        if not ok:
            return "none feasible"
        return f"{min(t.user_attrs['objectives'][0] for t in ok):.4g}"
    return f"{len(pareto_front(done))} on the front"


def _progress_bar(enabled, total, initial):
    if not enabled:
        return None
    from tqdm import tqdm

    class Bar(tqdm):
        monitor_interval = 0     # no monitor thread: the local pool forks its workers

    return Bar(total=total, initial=initial, unit="trial", file=sys.stderr,
               dynamic_ncols=True, desc="tune", smoothing=0.1)


def _record(trial, names, objectives, cons, rows, margin_rows, *, optuna_constraints):
    """Keep a design's evaluation in its trial: user attributes and (TPE, NSGA-II) optuna
    constraints; CMA-ES, which ignores them, gets the penalty instead."""
    trial.set_user_attr("objectives", [float(v) for v in objectives])
    trial.set_user_attr("constraints", [float(cons[n]) for n in names])
    trial.set_user_attr("constraint_names", list(names))
    for name in names if optuna_constraints else ():
        trial.set_constraint(name, float(cons[name]))
    if rows is not None:
        trial.set_user_attr("runs", len(rows))
        trial.set_user_attr("passed", sum(1 for r in rows if r["passed"]))
    if margin_rows:
        trial.set_user_attr("margins", [{k: (None if isinstance(v, float)
                                             and not math.isfinite(v) else v)
                                         for k, v in r.items()} for r in margin_rows])


def optimize(spec, study, executor, *, progress, on_trial):
    """Ask, evaluate and tell until ``spec.trials`` trials are complete: trials computed."""
    values = sample_values(spec.campaign)          # common random numbers: drawn once
    dists = _distributions(spec)
    names = spec.constraints.names()
    done = len(complete_trials(study))
    if done < spec.trials:
        warm_up(spec)                              # the forked workers start warm
    bar = _progress_bar(progress, spec.trials, min(done, spec.trials))
    computed = 0
    try:
        while done < spec.trials:
            study.sampler = make_sampler(spec, done)
            trial = study.ask(dists)
            trial.set_user_attr("design_index", done)
            objectives, cons, rows, margin_rows = _evaluate(spec, trial.params, values,
                                                            executor)
            _record(trial, names, objectives, cons, rows, margin_rows,
                    optuna_constraints=spec.sampler != "cmaes")
            study.tell(trial, _told_values(spec, objectives, cons))
            done += 1
            computed += 1
            if bar is not None:
                bar.set_postfix(best=_best_label(spec, study), refresh=False)
                bar.update(1)
            if on_trial is not None:
                on_trial(trial.number, objectives, cons)
    except BaseException:
        # an interrupt or a failure, wherever it came: the trial in progress is failed
        # now, its design asked again on resume.  Best effort: an interrupt inside a
        # storage call can leave this connection unusable, and then resume does it
        with deferred_signals():
            try:
                recover(study, lambda _line: None)
            except Exception:            # noqa: BLE001 - the interrupt is what propagates
                pass
        raise
    finally:
        if bar is not None:
            bar.close()
    return computed


def picked_trial(study, pick):
    """The complete trial number ``pick`` of ``study``.

    Raises
    ------
    ParameterError
        No such trial, or not complete.
    """
    from optuna.trial import TrialState
    trials = study.get_trials(deepcopy=False)
    if pick >= len(trials) or trials[pick].state != TrialState.COMPLETE:
        raise ParameterError(f"--pick {pick}: no complete trial {pick} in the study "
                             f"({len(complete_trials(study))} complete)")
    return trials[pick]

