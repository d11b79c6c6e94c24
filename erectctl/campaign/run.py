"""Run a campaign: :func:`run`.

``run(spec, out)`` validates the spec, draws every sample's values up front
(:mod:`erectctl.campaign.sampling`), splits the runs into chunks of
``spec.chunk`` runs, sends the chunks to the executor
(:mod:`erectctl.campaign.executors`), writes each completed chunk to
``out/chunks/`` (:mod:`erectctl.campaign.store`), and at the end writes
``out/results.parquet`` (every row, sorted by run), ``out/summary.json``
(:mod:`erectctl.campaign.summary`) and ``out/report.html`` with its Markdown
twin ``out/report.md`` and ``out/figures/`` (:mod:`erectctl.reports.robustness`).

The order is that of an operator who must not lose data: the spec is
checked (every bound of :func:`erectctl.simulate`), the executor's
arguments too, the folder is locked (:class:`erectctl._io.FolderLock`: one
writer), checked against the spec (another spec's campaign is refused
without ``force``) and its usable chunks read back, the Dask scheduler is
reached, and only then is anything written; nothing of an earlier campaign
is removed before what replaces it is on disk.

Layer: campaign, above reports and below the command line.
"""

import json
import math
import os
import pathlib
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ParameterError
from .executors import make_executor
from .sampling import sample_values
from .spec import CampaignSpec, load_spec
from .store import CampaignStore, atomic_write
from .summary import summarize
from .worker import METRIC_COLUMNS, columns

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["run", "CampaignResult", "build_table", "write_report", "SUMMARY", "REPORT_HTML",
           "REPORT_MD", "FIGURE_DIR"]

SUMMARY = "summary.json"
REPORT_HTML = "report.html"
REPORT_MD = "report.md"
FIGURE_DIR = "figures"


@dataclass(frozen=True, eq=False)
class CampaignResult:
    """What :func:`run` did.

    Attributes
    ----------
    table : pandas.DataFrame
        The results table (one row per run, sorted by run).
    summary : dict
        The content of ``summary.json``.
    out : pathlib.Path
    computed : int
        Runs computed by this call (the others came from an earlier,
        interrupted call that ``resume`` completed).
    wall_s : float
        Wall time of the call [s].
    executor : str
        Where the runs ran.
    recomputed : tuple of (int, str)
        (chunk id, why) of the chunks of an earlier call that could not be
        read back (e.g. truncated) and were computed again.
    notes : tuple of str
        What the call noted on the way (a stale lock taken over, workers
        capped, chunks recomputed), one line each.
    """

    table: "pd.DataFrame"
    summary: dict[str, object]
    out: pathlib.Path
    computed: int
    wall_s: float
    executor: str
    recomputed: tuple[tuple[int, str], ...] = ()
    notes: tuple[str, ...] = ()

    @property
    def paths(self) -> dict[str, pathlib.Path]:
        return {"results": self.out / "results.parquet", "summary": self.out / SUMMARY,
                "report": self.out / REPORT_HTML, "markdown": self.out / REPORT_MD}


def build_table(spec, rows):
    """The results :class:`pandas.DataFrame` of ``rows``, columns and dtypes fixed, sorted."""
    import pandas as pd
    cols = columns(spec)
    frame = pd.DataFrame.from_records(rows, columns=cols)
    dtypes = {"run": "int64", "sample": "int64", "scenario": "str", "variant": "str",
              "controller": "str", "case": "int64"}
    dtypes.update({name: "float64" for name in spec.parameter_names})
    dtypes.update({name: {"float": "float64", "bool": "bool", "str": "str",
                          "int": "int64"}[kind] for name, kind in METRIC_COLUMNS})
    frame = frame.astype(dtypes)
    return frame.sort_values("run", kind="stable").reset_index(drop=True)


def _chunks(spec, values):
    """{chunk id: [(run index, task, values)]} of every run, in run order."""
    items = [(i, task, tuple(float(v) for v in values[task.sample]))
             for i, task in enumerate(spec.tasks())]
    size = spec.chunk
    return {cid: items[cid * size:(cid + 1) * size]
            for cid in range(math.ceil(len(items) / size))}


def _progress_bar(enabled, total, initial):
    if not enabled:
        return None
    from tqdm import tqdm

    class Bar(tqdm):
        # no monitor thread: the local pool forks its workers only from a
        # process with one thread
        monitor_interval = 0

    return Bar(total=total, initial=initial, unit="run", file=sys.stderr, dynamic_ncols=True,
               desc="campaign", smoothing=0.1)


def write_report(table, summary, spec_dict, out):
    """Write ``out/report.html``, ``out/report.md`` and ``out/figures/*.png``.

    One :class:`erectctl._io.OutputSet`: the figures, the Markdown and the
    HTML replace an earlier report all together or not at all; figures of an
    earlier report that this one does not have are removed afterwards.
    """
    from .._io import OutputSet
    from ..reports.document import Figure, render_html, render_markdown
    from ..reports.robustness import build_robustness_report
    out = pathlib.Path(out)
    doc = build_robustness_report(table, summary, spec_dict)
    names = set()
    title = f"erectctl robustness campaign {spec_dict['name']}"
    with OutputSet(out) as output:
        for block in doc.blocks:
            if isinstance(block, Figure):
                output.write_bytes(f"{FIGURE_DIR}/{block.name}.png", block.png)
                names.add(f"{block.name}.png")
        output.write_text(REPORT_MD, render_markdown(doc, FIGURE_DIR))
        output.write_text(REPORT_HTML, render_html(doc, title))
    for stale in (out / FIGURE_DIR).glob("*.png"):   # of an earlier campaign in this folder
        if stale.name not in names:
            stale.unlink()


def run(spec: str | os.PathLike[str] | Mapping[str, object] | CampaignSpec,
        out: str | os.PathLike[str], *, workers: int | None = None,
        scheduler: object = None, resume: bool = False, progress: bool = True,
        report: bool = True, on_chunk: Callable[[int, list[dict[str, object]]], None] | None = None,
        force: bool = False, on_note: Callable[[str], None] | None = None,
        command: str | None = None) -> CampaignResult:
    """Run a robustness campaign and write its table, summary and report.

    Parameters
    ----------
    spec : str, path-like, dict or CampaignSpec
        The campaign spec (:func:`erectctl.campaign.load_spec`).
    out : path-like
        The campaign folder (created).  A campaign of the same spec there is
        computed again (its files replaced one by one as the new ones are
        written) unless ``resume``; one of another spec is refused unless
        ``force``.
    workers : int, optional
        Local worker processes (default: every core; more than the cores
        this process may use are capped, with a note).
    scheduler : str or distributed.Client, optional
        Run on this Dask cluster instead (``"tcp://host:port"``).
    resume : bool
        Complete the campaign already in ``out`` (same spec): only the runs
        of missing (or unreadable) chunks are computed.
    progress : bool
        A progress bar on stderr (runs done, failures, rate).
    report : bool
        Write ``report.html`` / ``report.md`` (default True).
    on_chunk : callable, optional
        ``on_chunk(chunk_id, rows)`` after each chunk is written (a hook for
        tests and monitors; an exception it raises stops the campaign, the
        chunks written so far are kept for ``resume``).
    force : bool
        Replace a campaign of another spec in ``out``.
    on_note : callable, optional
        ``on_note(line)`` for each note as it arises (also in
        :attr:`CampaignResult.notes`).
    command : str, optional
        The command line named by the folder's lock (default ``sys.argv``).

    Returns
    -------
    CampaignResult

    Raises
    ------
    ParameterError
        A bad spec, workers or scheduler address, or a folder of another
        campaign (without ``force``); nothing is written then.
    erectctl._io.FolderLockedError
        Another process is writing ``out`` (the message names it).
    RuntimeError
        The executor failed (a worker died, the scheduler is unreachable);
        the chunks done are kept.
    """
    start = time.perf_counter()
    spec = load_spec(spec)
    executor = make_executor(workers, scheduler)
    notes = []

    def note(line):
        notes.append(line)
        if on_note is not None:
            on_note(line)

    for line in executor.notes:
        note(line)
    store = CampaignStore(out)
    with store.lock(command) as lock:
        if lock.note:
            note(lock.note)
        res = _run_locked(spec, store, executor, resume=resume, force=force,
                          progress=progress, report=report, on_chunk=on_chunk, note=note)
    table, summary, computed, where, recomputed = res
    return CampaignResult(table=table, summary=summary, out=store.out, computed=computed,
                          wall_s=time.perf_counter() - start, executor=where,
                          recomputed=recomputed, notes=tuple(notes))


def _run_locked(spec, store, executor, *, resume, force, progress, report, on_chunk, note):
    """The campaign in its locked folder: (table, summary, computed, where, recomputed)."""
    cols = columns(spec)
    chunks = _chunks(spec, sample_values(spec))
    plan = store.plan(spec, cols, chunks, resume=resume, force=force)
    for cid, why in plan.bad:
        note(f"chunk {cid} ({store.chunk_path(cid).relative_to(store.out)}) {why}: "
             f"recomputed")
    spec_dict = dict(spec.as_dict(), fingerprint=spec.fingerprint())
    computed = 0
    if plan.complete:                    # the whole table is already there
        where = "earlier run"          # its manifest stays as it is
        table = store.read_results()
    else:
        todo = {cid: items for cid, items in chunks.items() if cid not in plan.done}
        where = executor.describe() if todo else "earlier run"   # reaches the scheduler
        store.start(spec, cols)
        table, computed = _compute(spec, store, executor, todo, plan.done, progress,
                                   on_chunk)
    # summary.json depends on the spec and the results only (no timing), so
    # that it is identical whatever the executor and the workers
    summary = summarize(table, spec_dict)
    atomic_write(store.out / SUMMARY, json.dumps(summary, indent=1, allow_nan=False) + "\n")
    if report:
        write_report(table, summary, spec_dict, store.out)
    return table, summary, computed, where, plan.bad


def _compute(spec, store, executor, todo, done, progress, on_chunk):
    """Run the chunks ``todo``, store each, write the final table: (table, runs computed)."""
    initial = sum(len(frame) for frame in done.values())
    bar = _progress_bar(progress, spec.n_runs, initial)
    failures = sum(int(np.count_nonzero(~f["passed"].to_numpy(bool))) for f in done.values())
    computed = 0
    results = executor.run(spec, todo)
    new_rows = []           # this call's rows (those of earlier chunks are in done)
    try:
        for cid, rows in results:
            store.write_chunk(cid, build_table(spec, rows))
            new_rows += rows
            computed += len(rows)
            failures += sum(1 for r in rows if not r["passed"])
            if bar is not None:
                bar.set_postfix(failures=failures, refresh=False)
                bar.update(len(rows))        # draws the bar with the failures up to date
            if on_chunk is not None:
                on_chunk(cid, rows)
    except (ParameterError, KeyboardInterrupt):
        raise
    except Exception as exc:
        if isinstance(exc, RuntimeError) and str(exc).startswith("cannot reach"):
            raise
        raise RuntimeError(f"the campaign stopped after {computed} runs: "
                           f"{type(exc).__name__}: {' '.join(str(exc).split())}; the chunks "
                           f"done are kept in {store.chunk_dir} (run again with --resume)"
                           ) from exc
    finally:
        results.close()            # stops the workers now, also on an interruption
        if bar is not None:
            bar.close()
    for frame in done.values():
        new_rows += frame.to_dict("records")
    table = build_table(spec, new_rows)
    store.write_results(table)
    return table, computed
