"""Robust digital tuning: gains that hold on the machine as a campaign samples it.

A tuning study searches the gains of one controller with optuna (TPE, CMA-ES,
or NSGA-II for several objectives) on a campaign's scenario set (uncertain
plant, faults, sample time, delay, sensors), each trial's runs on the
campaign executors with the same samples and noise seeds for every trial;
the study lives in SQLite (``DIR/study.db``) and resumes after any stop.  The
chosen design and the paper's gains are then validated on held-out samples
and on the nominal plant, and ``DIR`` gets ``gains.toml``, ``summary.json``
and ``report.html``.

Modules
-------
spec
    The TOML spec (:func:`load_tune_spec`, :class:`TuneSpec`).
evaluate
    One design: its gains, runs, objectives and constraint values.
study
    The optuna study: samplers, ask/evaluate/tell, resume after a kill.
validate
    Held-out and nominal validation, ``summary.json``, ``gains.toml``.
report
    ``report.html``.
runner
    :func:`run`: all of the above in a locked folder.

Examples
--------
>>> from erectctl import tune
>>> res = tune.run("tunes/rise_tas.toml", out="/tmp/rise_tas")    # doctest: +SKIP
>>> res.summary["validation"]["yield"]                             # doctest: +SKIP

Layer: tune, above campaign and below the command line.
"""

from .runner import TuneResult, run
from .spec import TuneSpec, load_tune_spec

__all__ = ["run", "TuneResult", "TuneSpec", "load_tune_spec"]
