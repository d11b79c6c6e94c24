"""Run a tuning study: :func:`run` (the study itself is :mod:`erectctl.tune.study`, the
validation and the files :mod:`erectctl.tune.validate`).

Layer: tune.
"""

import os
import pathlib
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from .._io import FolderLock, check_output_dir
from ..campaign.executors import make_executor
from ..errors import ParameterError
from .spec import TuneSpec, load_tune_spec
from .study import (GAINS_FILE, OUTPUT_NAMES, REPORT_FILE, STUDY_FILE, SUMMARY_FILE,
                    check_study, complete_trials, open_study, optimize, picked_trial, recover)
from .validate import write_outputs

__all__ = ["run", "TuneResult"]


@dataclass(frozen=True, eq=False)
class TuneResult:
    """What :func:`run` did.

    Attributes
    ----------
    summary : dict
        The content of ``summary.json``.
    out : pathlib.Path
    computed : int
        Trials evaluated by this call.
    wall_s : float
    executor : str
    notes : tuple of str
    """

    summary: dict
    out: pathlib.Path
    computed: int
    wall_s: float
    executor: str
    notes: tuple = ()

    @property
    def paths(self) -> dict[str, pathlib.Path]:
        return {"study": self.out / STUDY_FILE, "gains": self.out / GAINS_FILE,
                "summary": self.out / SUMMARY_FILE, "report": self.out / REPORT_FILE}


def run(spec: "str | os.PathLike[str] | Mapping[str, Any] | TuneSpec", *,
        out: "str | os.PathLike[str]", workers: int | None = None,
        scheduler: Any = None, resume: bool = False, pick: int | None = None,
        progress: bool = True, report: bool = True,
        on_trial: Callable[..., Any] | None = None,
        on_note: Callable[[str], Any] | None = None,
        command: str | None = None) -> "TuneResult":
    """Run a tuning study, validate its design and write ``DIR``'s files.

    Parameters
    ----------
    spec : str, path-like, dict or TuneSpec
        The tuning spec (:func:`erectctl.tune.load_tune_spec`).
    out : path-like
        The study folder (created): ``study.db``, ``gains.toml``,
        ``summary.json``, ``report.html``.
    workers : int, optional
        Local worker processes (default: every core).
    scheduler : str or distributed.Client, optional
        Evaluate the runs on this Dask cluster instead.
    resume : bool
        Continue the study already in ``out`` (same spec; ``trials`` may be
        raised).  Without it, a folder that holds a study is refused.
    pick : int, optional
        The number of a complete trial (e.g. one of the Pareto front) to
        validate and write to ``gains.toml`` instead of the best.
    progress : bool
        A tqdm bar on stderr with the best value so far.
    report : bool
        Write ``report.html`` (default True).
    on_trial : callable, optional
        ``on_trial(number, objectives, constraints)`` after each trial is told.
    on_note : callable, optional
        ``on_note(line)`` for each note.
    command : str, optional
        The command line the folder's lock names.

    Returns
    -------
    TuneResult

    Raises
    ------
    ParameterError
        A bad spec, ``pick``, workers or scheduler, or a folder of another
        study (or of this one without ``resume``); nothing is computed then.
    erectctl._io.FolderLockedError
        Another process is writing ``out``.
    """
    start = time.perf_counter()
    spec = load_tune_spec(spec)
    if pick is not None and (isinstance(pick, bool) or not isinstance(pick, int) or pick < 0):
        raise ParameterError(f"pick = {pick!r} must be the number of a trial (an integer >= 0)")
    out = pathlib.Path(out)
    check_output_dir(out, OUTPUT_NAMES, what="--out")
    executor = make_executor(workers, scheduler)
    notes = list(executor.notes)

    def note(line):
        notes.append(line)
        if on_note is not None:
            on_note(line)

    for line in notes:
        if on_note is not None:
            on_note(line)
    with FolderLock(out, command) as lock:
        if lock.note:
            note(lock.note)
        study = open_study(out, spec)
        check_study(study, spec, resume, out)
        recover(study, note)
        if pick is not None and len(complete_trials(study)) >= spec.trials:
            picked_trial(study, pick)       # the study is done: checked before computing
        where = executor.describe()
        computed = optimize(spec, study, executor, progress=progress, on_trial=on_trial)
        summary = write_outputs(spec, study, executor=executor, out=out, pick=pick,
                                report=report)
    return TuneResult(summary=summary, out=out, computed=computed,
                      wall_s=time.perf_counter() - start, executor=where, notes=tuple(notes))
