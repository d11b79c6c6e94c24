"""The fair comparison of tuning studies: ``reports/tuning.md``.

:func:`write_tuning_report` (``erectctl tune-report``) reads the study
folders that ``erectctl tune`` wrote (:func:`load_study`: ``summary.json``,
and ``study.db`` for the constraints the trials missed), computes every
number of the report as data first (:func:`tuning_numbers`), then renders it
(:func:`build_tuning_report`, Markdown through
:class:`~erectctl.reports.document.Document`).  Per study: the tuned design's
held-out validation beside the paper gains' (yield, tracking and sync M_e
p50/p95/max, relief openings, the nominal plant), the budget (trials x
samples, sampler, the search's CVODE rtol and the validation's), and the
verdict against the issue's target (held-out yield >= :data:`YIELD_TARGET`):
met, or which check fails for which share of the held-out samples, and which
constraint the study's trials could not meet.  Every sentence is computed
from these numbers.

Layer: reports.  Imports the base layer (errors, atomic writes) and optuna
(to read ``study.db``); never the tune layer, whose files it reads.
"""

import json
import os
import pathlib

from .document import Document, render_markdown
from .format import format_gain
from .format import format_optional as _g
from .format import percent as _pct

__all__ = ["load_study", "tuning_numbers", "build_tuning_report", "write_tuning_report",
           "YIELD_TARGET", "CHECK_LABELS", "STUDY_FILES"]

#: The issue's target: the held-out yield each tuned controller must reach.
YIELD_TARGET = 0.95
#: Files of a study folder the report reads (``study.db`` when present).
STUDY_FILES = ("summary.json", "study.db")
#: What a failed check of a held-out run means (names of the campaign's thresholds,
#: ``error``; a fatal warning's kind is given as it is).
CHECK_LABELS = {
    "tracking_Me_deg": "tracking M_e above {tracking_Me_deg:g} deg",
    "sync_Me_mm": "sync M_e above {sync_Me_mm:g} mm",
    "relief_open": "a relief valve opens",
    "peak_pressure_MPa": "peak pressure above {peak_pressure_MPa:g} MPa",
    "pump_saturation_s": "pumps saturated longer than {pump_saturation_s:g} s",
    "error": "the run raised an error",
    "tracking_lost": "the load loses the reference (tracking_lost)",
}
#: What a constraint of a trial means (the tuning spec's ``[constraints]``).
CONSTRAINT_LABELS = {
    "lambda_positive": "Lambda of Eq. 60 positive definite",
    "beta_bound": "beta above the Eq. 53 bound",
    "margins": "in-motion margins",
    "pump_saturation": "pump saturation share",
    "peak_pressure": "peak chamber pressure",
    "relief_open": "no relief opening",
    "run_ok": "every run completes",
    "passes": "share of runs meeting the thresholds",
}
_VALIDATIONS = ("validation", "paper_gains_validation")


def _fail(folder, why):
    from ..errors import ParameterError
    raise ParameterError(f"tuning study {folder}: {why}")


def load_study(folder):
    """The summary of the study folder ``folder`` and its trials' constraint values.

    Parameters
    ----------
    folder : path-like
        A folder written by ``erectctl tune --out`` (``summary.json``;
        ``study.db`` is read when present).

    Returns
    -------
    dict
        ``{"folder", "name", "summary", "trials"}``: ``trials`` is one
        ``{"constraints": {name: value}, "simulated": bool}`` per complete
        trial (empty without ``study.db``).

    Raises
    ------
    ParameterError
        No ``summary.json``, one that does not parse, or one that is not a
        tuning study's (no ``tune``, ``study``, ``best``, ``validation``,
        ``paper_gains_validation``).
    """
    folder = pathlib.Path(folder)
    path = folder / "summary.json"
    if not path.is_file():
        _fail(folder, "no summary.json (run erectctl tune --out on it first)")
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        _fail(folder, f"cannot read summary.json: {exc}")
    missing = [k for k in ("tune", "study", "best") + _VALIDATIONS
               if not isinstance(summary, dict) or k not in summary]
    if missing:
        _fail(folder, f"summary.json is not a tuning study's (no {', '.join(missing)})")
    return {"folder": folder, "name": folder.name, "summary": summary,
            "trials": _trials(folder / "study.db")}


def _trials(db):
    """{constraints, simulated} of each complete trial of the optuna study in ``db``."""
    if not db.is_file():
        return []
    import optuna
    from optuna.trial import TrialState
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.load_study(study_name="tune", storage=f"sqlite:///{db.resolve()}")
    out = []
    for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        names = t.user_attrs.get("constraint_names", [])
        out.append({"constraints": dict(zip(names, t.user_attrs.get("constraints", []))),
                    "objectives": list(t.user_attrs.get("objectives", [])),
                    "simulated": "runs" in t.user_attrs})
    return out


#: The objective metrics whose thresholds the trade-off of a study compares.
_TRADE = (("tracking_Me", "tracking_Me_deg"), ("sync_Me", "sync_Me_mm"))


def _tradeoff(summary, trials, thresholds):
    """How the study's trials met the tracking and the sync threshold, each alone.

    Over the trials that met every constraint but ``passes`` and whose two
    objectives are the tracking and the sync M_e (a statistic of each over the
    study's runs, compared with the threshold of one run): how many had the
    tracking objective within its threshold and the least sync objective among
    them, the same the other way round, and how many had both.  None when the
    study's objectives or thresholds are not these.
    """
    objectives = summary["tune"].get("objectives", [])
    metrics = [o["metric"] for o in objectives]
    index = {}
    for metric, key in _TRADE:
        if metric not in metrics or thresholds.get(key) is None:
            return None
        index[metric] = metrics.index(metric)
    ok = [t for t in trials if t["simulated"] and t["objectives"]
          and all(v <= 0.0 for k, v in t["constraints"].items() if k != "passes")]
    (m1, k1), (m2, k2) = _TRADE
    a = [t["objectives"][index[m1]] for t in ok]
    b = [t["objectives"][index[m2]] for t in ok]
    first = [y for x, y in zip(a, b) if x <= thresholds[k1]]
    second = [x for x, y in zip(a, b) if y <= thresholds[k2]]
    return {"trials": len(ok),
            "statistics": {m: objectives[index[m]]["statistic"] for m in index},
            "tracking_ok": len(first), "sync_at_least": min(first) if first else None,
            "sync_ok": len(second), "tracking_at_least": min(second) if second else None,
            "both": sum(1 for x, y in zip(a, b)
                        if x <= thresholds[k1] and y <= thresholds[k2])}


def _row(v):
    """The numbers of one validation (held-out and nominal) of the report."""
    nominal = v.get("nominal") or []
    return {"yield": v["yield"], "passed": v["passed"], "runs": v["runs"],
            "errors": v["errors"], "tracking": dict(v["tracking"]), "sync": dict(v["sync"]),
            "relief_open": v["relief_open"], "failed_checks": dict(v.get("failed_checks", {})),
            "rtol": v.get("rtol"), "samples": v["samples"], "seed": v["seed"],
            "nominal_passed": sum(1 for r in nominal if r["passed"]),
            "nominal_runs": len(nominal)}


def _failing(row, thresholds):
    """[{check, label, share}] of the checks the held-out runs fail, most often first."""
    out = []
    for name, share in row["failed_checks"].items():
        label = CHECK_LABELS.get(name, name)
        try:
            label = label.format(**thresholds)
        except (KeyError, ValueError):
            label = name
        out.append({"check": name, "label": label, "share": share})
    return sorted(out, key=lambda f: (-f["share"], f["check"]))


def _constraint_shares(trials):
    """({constraint: share of the trials checked for it that miss it}, {constraint: its
    smallest value over those trials}, share of the trials that were simulated)."""
    if not trials:
        return {}, {}, None
    names = sorted({n for t in trials for n in t["constraints"]})
    shares, least = {}, {}
    for name in names:
        checked = [t for t in trials if name == "lambda_positive" or t["simulated"]]
        if checked:
            values = [t["constraints"][name] for t in checked]
            shares[name] = sum(1 for v in values if v > 0.0) / len(checked)
            least[name] = min(values)
    return shares, least, sum(1 for t in trials if t["simulated"]) / len(trials)


def _budget(summary):
    tune = summary["tune"]
    camp = tune["campaign"]
    val = summary["validation"]
    return {"trials": summary["study"]["complete"], "spec_trials": tune["trials"],
            "samples": camp["samples"], "sampler": tune["sampler"],
            "population": tune["population"] if tune["sampler"] == "nsga2" else None,
            "search_rtol": tune.get("search_rtol"), "validation_rtol": val.get("rtol"),
            "held_out": val["samples"], "validation_seed": val["seed"],
            "sample_time": camp.get("sample_time"), "delay": camp.get("delay")}


def tuning_numbers(studies, *, base=None):
    """Every number of the report, as data.

    Parameters
    ----------
    studies : sequence of dict
        :func:`load_study` of each study, in the report's order.
    base : path-like, optional
        The folder of the report (links to the studies' ``report.html`` are
        relative to it).

    Returns
    -------
    dict
        ``{"target", "studies": [{"name", "controller", "report", "budget",
        "thresholds", "best", "tuned", "paper", "verdict", "search"}],
        "equal_budgets", "meets", "fails"}`` (``equal_budgets``: every study
        has the same trials, samples, sampler, tolerances, held-out samples
        and thresholds); ``verdict`` is ``{"meets",
        "paper_meets", "failing", "gain"}`` (``failing``: the checks the
        tuned design's held-out runs fail and for which share; ``gain``: the
        tuned yield minus the paper gains'); ``search`` is ``{"complete",
        "feasible", "simulated", "constraints", "least"}`` (the share of the
        trials checked for each constraint that miss it, and its smallest
        value over them, and ``tradeoff``: over the trials that met every
        constraint but ``passes``, how many met the tracking threshold and
        their least sync objective, the other way round, and how many met
        both; None unless the objectives are the tracking and the sync M_e).
    """
    out = []
    for st in studies:
        s = st["summary"]
        thresholds = dict(s["tune"]["campaign"].get("thresholds", {}))
        tuned, paper = _row(s["validation"]), _row(s["paper_gains_validation"])
        shares, least, simulated = _constraint_shares(st["trials"])
        report = pathlib.Path(st["folder"]) / "report.html"
        link = None
        if report.is_file():
            where = pathlib.Path(base if base is not None else ".").resolve()
            link = pathlib.Path(os.path.relpath(report.resolve(), where)).as_posix()
        meets = tuned["yield"] is not None and tuned["yield"] >= YIELD_TARGET
        out.append({
            "name": st["name"], "controller": s["tune"]["controller"], "report": link,
            "budget": _budget(s), "thresholds": thresholds,
            "best": {"trial": s["best"]["trial"], "feasible": s["best"]["feasible"],
                     "gains": dict(s["best"]["gains"]),
                     "tied": {d["name"]: list(d["also"]) for d in s["tune"].get("design", [])
                              if d.get("also")},
                     "objectives": dict(s["best"]["objectives"]),
                     "constraints": dict(s["best"]["constraints"])},
            "tuned": tuned, "paper": paper,
            "verdict": {"meets": meets,
                        "paper_meets": paper["yield"] is not None
                        and paper["yield"] >= YIELD_TARGET,
                        "failing": _failing(tuned, thresholds),
                        "paper_failing": _failing(paper, thresholds),
                        "gain": (None if tuned["yield"] is None or paper["yield"] is None
                                 else tuned["yield"] - paper["yield"])},
            "search": {"complete": s["study"]["complete"], "feasible": s["study"]["feasible"],
                       "simulated": simulated, "constraints": shares, "least": least,
                       "tradeoff": _tradeoff(s, st["trials"], thresholds)},
        })
    keys = ("trials", "samples", "sampler", "population", "search_rtol", "held_out",
            "validation_rtol")
    budgets = {tuple(st["budget"][k] for k in keys) + tuple(sorted(st["thresholds"].items()))
               for st in out}
    return {"target": YIELD_TARGET, "studies": out, "equal_budgets": len(budgets) <= 1,
            "meets": [st["controller"] for st in out if st["verdict"]["meets"]],
            "fails": [st["controller"] for st in out if not st["verdict"]["meets"]]}


def _three(stats, digits=3):
    return " / ".join(_g(stats[k], digits) for k in ("p50", "p95", "max"))


def _yield_cell(row):
    return f"{_pct(row['yield'])} ({row['passed']}/{row['runs']})"


_SAMPLER_NAMES = {"tpe": "TPE", "cmaes": "CMA-ES", "nsga2": "NSGA-II"}


def _rtol(value):
    if value is None:
        return "the engine's default CVODE rtol"
    mantissa, exponent = f"{value:.0e}".split("e")
    return f"CVODE rtol {mantissa}e{int(exponent)}"


def _budget_text(b):
    pop = f", population {b['population']}" if b["population"] is not None else ""
    rate = ""
    if b["sample_time"] is not None:
        rate = (f"; the controller sampled every {1e3 * b['sample_time']:g} ms, delay "
                f"{1e3 * (b['delay'] or 0.0):g} ms")
    sampler = _SAMPLER_NAMES.get(b["sampler"], b["sampler"])
    return (f"{b['trials']} trials x {b['samples']} samples ({sampler}{pop}), "
            f"the trials at {_rtol(b['search_rtol'])}; validated at "
            f"{_rtol(b['validation_rtol'])} on {b['held_out']} held-out samples (seed "
            f"{b['validation_seed']}) and the nominal plant{rate}")


def _thresholds_text(thresholds):
    parts = []
    for name, value in thresholds.items():
        if name == "relief_open":
            parts.append("no relief opening" if value is False else "relief openings allowed")
        else:
            parts.append(CHECK_LABELS.get(name, name).format(**thresholds)
                         .replace(" above ", " at most "))
    return ", ".join(parts) if parts else "none"


def _share_list(failing):
    return "; ".join(f"{f['label']} in {_pct(f['share'])}" for f in failing)


def _verdict_text(st, target):
    v, t, p = st["verdict"], st["tuned"], st["paper"]
    head = (f"**{st['controller']}**: held-out yield {_pct(t['yield'])} ({t['passed']}/"
            f"{t['runs']}) with the tuned gains, {_pct(p['yield'])} with the paper's")
    if v["gain"] is not None:
        head += f" ({'+' if v['gain'] >= 0 else ''}{100.0 * v['gain']:.1f} points)"
    if v["meets"]:
        text = f"{head}: meets the target of {_pct(target)}."
    else:
        text = f"{head}: **misses** the target of {_pct(target)}."
        if v["failing"]:
            text += f" The tuned design's held-out runs fail: {_share_list(v['failing'])}."
        if v["paper_failing"]:
            text += f" The paper gains' fail: {_share_list(v['paper_failing'])}."
    search = st["search"]
    missed = {k: s for k, s in search["constraints"].items() if s > 0.0}
    if search["feasible"] == 0 and missed:
        always = [CONSTRAINT_LABELS.get(k, k) for k, s in missed.items() if s >= 1.0]
        text += (f" No trial of the study was feasible (0 of {search['complete']}); the "
                 f"share of the trials checked for each constraint that missed it: "
                 + ", ".join(f"{CONSTRAINT_LABELS.get(k, k)} {_pct(s)}"
                             for k, s in sorted(missed.items(), key=lambda kv: -kv[1])))
        text += "."
        if always:
            names = " and ".join(f'"{a}"' for a in always)
            text += (f"  No design tried met {names} on the study's "
                     f"{st['budget']['samples']} samples: in this search space and budget, "
                     f"{'that constraint is' if len(always) == 1 else 'those are'} what the "
                     f"target runs into.")
            relief = search["least"].get("relief_open")
            if relief is not None and relief > 0.0:
                text += (f" The fewest relief openings of any trial: in {_pct(relief)} of "
                         f"its runs.")
    elif not v["meets"]:
        text += (f" {search['feasible']} of {search['complete']} trials met every "
                 f"constraint of the search.")
    trade = search.get("tradeoff")
    if not v["meets"] and trade is not None and trade["trials"]:
        text += " " + _tradeoff_text(trade, st["thresholds"])
    return text


def _tradeoff_text(trade, thresholds):
    stat = trade["statistics"]
    limits = {"tracking_Me": (thresholds["tracking_Me_deg"], "deg", "tracking"),
              "sync_Me": (thresholds["sync_Me_mm"], "mm", "sync")}

    def alone(metric, other, count, least):
        limit, unit, word = limits[metric]
        _, other_unit, other_word = limits[other]
        if not count:
            return f"none had a {stat[metric]} {word} M_e within {limit:g} {unit}"
        return (f"{count} had a {stat[metric]} {word} M_e within {limit:g} {unit}, with a "
                f"{stat[other]} {other_word} M_e of {_g(least)} {other_unit} at least")

    text = (f"Of the {trade['trials']} trials that met every other constraint, "
            + alone("tracking_Me", "sync_Me", trade["tracking_ok"], trade["sync_at_least"])
            + "; "
            + alone("sync_Me", "tracking_Me", trade["sync_ok"], trade["tracking_at_least"]))
    if trade["both"] == 0:
        return text + (": on the study's samples no design met the two thresholds together, "
                       "the tracking and the sync M_e trade against each other.")
    return text + f"; {trade['both']} met both."


def build_tuning_report(numbers):
    """The report of :func:`tuning_numbers` as a
    :class:`~erectctl.reports.document.Document` (it computes nothing)."""
    doc = Document()
    target = numbers["target"]
    studies = numbers["studies"]
    doc.h(1, "Tuned controllers on the machine as sampled")
    doc.p("Generated by `erectctl tune-report` from the summary.json and study.db of "
          + ", ".join(f"`{st['name']}`" for st in studies)
          + " (`erectctl tune`, docs/tuning.md).  Every design, tuned or the paper's, "
          "is judged on held-out samples the study never saw, at the engine's default "
          "tolerance, against the thresholds of its spec; a run passes when it meets "
          "every threshold and completes.")
    doc.h(2, "Budget")
    if numbers["equal_budgets"] and studies:
        doc.p(f"The same budget for every study: {_budget_text(studies[0]['budget'])}.")
        doc.p(f"A run passes with {_thresholds_text(studies[0]['thresholds'])}, completing.")
    else:
        doc.p("**The budgets differ**, so the comparison is not fair: "
              + "; ".join(f"{st['controller']}: {_budget_text(st['budget'])}"
                          for st in studies) + ".")
    doc.h(2, "Held-out validation: tuned against the paper's gains")
    rows = []
    for st in studies:
        for label, row in (("tuned", st["tuned"]), ("paper gains", st["paper"])):
            rows.append([st["controller"], label, _yield_cell(row), _three(row["tracking"]),
                         _three(row["sync"]), _pct(row["relief_open"]),
                         f"{row['nominal_passed']}/{row['nominal_runs']}"])
    doc.table(["controller", "gains", "yield", "tracking M_e p50 / p95 / max [deg]",
               "sync M_e p50 / p95 / max [mm]", "relief opens", "nominal passes"], rows,
              caption="yield: share of held-out runs that pass; relief opens: share of "
                      "held-out runs in which a relief valve opens.")
    doc.h(2, f"Verdict: held-out yield >= {_pct(target)}")
    for st in studies:
        doc.p(_verdict_text(st, target))
    if numbers["meets"] and numbers["fails"]:
        doc.p(f"{', '.join(numbers['meets'])} reach the target; "
              f"{', '.join(numbers['fails'])} do not.")
    elif numbers["meets"]:
        doc.p(f"Every tuned controller reaches the target ({', '.join(numbers['meets'])}).")
    else:
        doc.p(f"No tuned controller reaches the target ({', '.join(numbers['fails'])}).")
    doc.h(2, "The tuned designs")
    for st in studies:
        b = st["best"]
        tied = b.get("tied", {})
        gains = ", ".join(" = ".join([k, *tied.get(k, [])]) + f" = {format_gain(v)}"
                          for k, v in b["gains"].items())
        link = f" ([report]({st['report']}))" if st["report"] else ""
        labels = list(b["objectives"])
        state = "feasible" if b["feasible"] else (
            f"not feasible: with no feasible trial the study takes the least total "
            f"constraint violation, then the smallest {labels[0]}"
            + (f" ({', '.join(labels[1:])} does not enter the choice)" if labels[1:] else ""))
        search = st["search"]
        sim = ""
        if search["simulated"] is not None and search["simulated"] < 1.0:
            sim = (f"; {_pct(search['simulated'])} of the trials were simulated (the others "
                   f"failed a constraint checked before any run)")
        doc.p(f"**{st['controller']}**{link}: trial {b['trial']}, {state}: {gains}.  "
              f"{search['feasible']} of {search['complete']} trials feasible{sim}.")
    return doc


def write_tuning_report(folders, out):
    """Write the Markdown report of the study folders ``folders`` to ``out``, atomically.

    Parameters
    ----------
    folders : sequence of path-like
        Study folders (``erectctl tune --out``), in the report's order.
    out : path-like
        The Markdown file (e.g. ``reports/tuning.md``); links to the studies'
        reports are relative to its folder.

    Returns
    -------
    pathlib.Path
        ``out``.

    Raises
    ------
    ParameterError
        No folder, or a folder that is no complete study (:func:`load_study`).
    """
    from .._io import atomic_write_text, check_output_dir
    from ..errors import ParameterError
    if not folders:
        raise ParameterError("tuning report: no study folder given")
    out = pathlib.Path(out)
    check_output_dir(out.parent if str(out.parent) else pathlib.Path("."), [out.name],
                     what="--out")
    studies = [load_study(f) for f in folders]
    numbers = tuning_numbers(studies, base=out.parent)
    text = render_markdown(build_tuning_report(numbers), "figures")
    return atomic_write_text(out, text.rstrip("\n") + "\n")
