"""The report of a robustness campaign, from its results table, summary and spec.

:func:`build_robustness_report` takes plain data (the results
:class:`pandas.DataFrame`, the ``summary.json`` dict and the spec as a dict,
as :mod:`erectctl.campaign` writes them) and returns a
:class:`~erectctl.reports.document.Document`; ``erectctl.campaign.run``
renders it to a self-contained ``report.html`` and its Markdown twin.
Sections:

1. the campaign: controllers, cases, samples, the uncertain parameters and
   their distributions, the scenarios (faults), the thresholds;
2. yield and metrics per scenario, variant, controller and case;
3. distributions of tracking and synchronisation M_e and of the peak
   pressure per controller and scenario, with the thresholds;
4. yield per scenario (fault);
5. the metrics against the size of a fault: when the scenarios differ in
   one numeric size of one fault kind (:func:`fault_sweeps`, e.g. the
   ``fraction`` of ``com_error``), sync and tracking M_e (p50, p95, max)
   against that size, one line per controller and variant
   (:func:`sweep_rows`): the fixed-against-adaptive allocation figure of
   ``campaigns/com_error.toml``;
6. sensitivity: each metric against each uncertain parameter, per
   controller, and the ranking by Spearman's rank correlation;
7. the worst runs with their parameters, and the errors;
8. the stability conditions where they apply: Lambda of Eq. 60 (a function
   of the gains, the same for every sample) and, when the campaign
   estimated it, the beta condition of Eq. 53 per sample;
9. the rank stability of the paper's order of the controllers.

A variant may run a subset of the campaign's controllers (its
``"controllers"`` in the spec dict): the figures and tables have one series
per controller and variant that ran.

No number is computed here that the table does not hold, but for the
Spearman correlations and the group statistics of the figures.

The overview of several campaigns (``reports/robustness.md``) is
:mod:`erectctl.reports.overview`.

Layer: reports.  Imports the adapters layer (figures), the paper's tables
(:mod:`erectctl.reports.runs`) and the base layer (errors, atomic writes);
never the campaign layer, which calls it.
"""

import math
import warnings

import numpy as np

from ..figures import agg_figure
from .document import Document
from .format import format_optional as _g
from .format import percent as _pct

__all__ = ["build_robustness_report", "sensitivity", "fault_sweeps", "sweep_rows", "series",
           "distribution_text", "completed_runs", "variant_controllers", "sweep_title",
           "METRICS", "WORST_RUNS", "MIN_SWEEP_SIZES"]

#: Metrics of the figures and the sensitivity: column -> (label, unit, threshold key).
METRICS = {
    "tracking_Me": ("tracking M_e", "deg", "tracking_Me_deg"),
    "sync_Me": ("sync M_e", "mm", "sync_Me_mm"),
    "peak_pressure_MPa": ("peak pressure", "MPa", "peak_pressure_MPa"),
}
#: Rows of the worst-runs table.
WORST_RUNS = 10
#: Fewest distinct sizes of one fault that make a sweep (a metric-against-size figure).
MIN_SWEEP_SIZES = 3
_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def distribution_text(u):
    """An uncertain parameter's distribution in words (``u``: one item of ``spec["uncertain"]``)."""
    kind = u["kind"]
    rel = u.get("relative", False)
    unit = "" if rel else f" {u['unit']}"

    def v(key):
        x = u[key]
        return f"{100 * x:+g} %" if rel else f"{x:g}{unit}"

    if kind == "uniform":
        return f"uniform [{v('low')}, {v('high')}]"
    if kind == "normal":
        sd = f"{100 * u['sd']:g} %" if rel else f"{u['sd']:g}{unit}"
        return f"normal (mean {v('mean')}, sd {sd})"
    if kind == "truncnormal":
        sd = f"{100 * u['sd']:g} %" if rel else f"{u['sd']:g}{unit}"
        lo = v("low") if "low" in u else "-inf"
        hi = v("high") if "high" in u else "inf"
        return f"truncated normal (mean {v('mean')}, sd {sd}, within [{lo}, {hi}])"
    return f"log-normal (median {v('median')}, sigma of ln {u['sigma']:g})"


def completed_runs(table):
    """The rows of the results table whose run completed (no error)."""
    return table[table["error"] == ""]


def variant_controllers(spec):
    """{variant name: the controllers it runs, in the campaign's order}."""
    ctl = list(spec["controllers"])
    return {v["name"]: ctl if v.get("controllers") is None
            else [c for c in ctl if c in v["controllers"]] for v in spec["variants"]}


def series(spec):
    """The (controller, variant) pairs that ran, variant-major, and their labels.

    Parameters
    ----------
    spec : dict
        The spec as a dict (``CampaignSpec.as_dict()``).

    Returns
    -------
    list of (str, str, str)
        ``(controller, variant, label)``; the label is the controller's name,
        followed by the variant's in brackets when the campaign has several.
    """
    many = len(spec["variants"]) > 1
    return [(c, v, f"{c} ({v})" if many else c)
            for v, ctl in variant_controllers(spec).items() for c in ctl]


def _log_axis(ax):
    """A log y axis labelled with plain numbers (0.01, 0.1, 1); on an axis that spans
    less than 1.5 decades the minor ticks at 2 and 5 are labelled too."""
    from matplotlib.ticker import FuncFormatter

    def minor(v, _pos):
        lo, hi = ax.get_ylim()
        if lo <= 0 or math.log10(hi / lo) >= 1.5 or v <= 0:
            return ""
        lead = round(v / 10.0 ** math.floor(math.log10(v)))
        return f"{v:g}" if lead in (2, 5) else ""

    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    ax.yaxis.set_minor_formatter(FuncFormatter(minor))


# ---------------------------------------------------------------------------
# Sections
# ---------------------------------------------------------------------------

def _uncertain_tables(doc, spec):
    if not spec["uncertain"]:
        doc.p("No uncertain parameter: every sample is the base plant.")
        return
    rows = [(f"`{u['name']}`", _g(u["nominal"], 6), u["unit"], distribution_text(u))
            for u in spec["uncertain"]]
    doc.table(("parameter", "nominal", "unit", "distribution"), rows,
              caption="Uncertain parameters of the true plant")
    R = np.asarray(spec["correlation"], dtype=float)
    if R.size and not np.allclose(R, np.eye(len(R))):
        names = [u["name"] for u in spec["uncertain"]]
        pairs = [(f"`{names[i]}`", f"`{names[j]}`", _g(R[i, j]))
                 for i in range(len(R)) for j in range(i + 1, len(R)) if R[i, j] != 0]
        doc.table(("parameter", "parameter", "rho"), pairs,
                  caption="Correlations (of the normal scores, Gaussian copula)")


def _variants_table(doc, spec):
    if not (len(spec["variants"]) > 1 or spec["variants"][0]["kwargs"]
            or spec["variants"][0].get("set_gains")):
        return
    runs = variant_controllers(spec)
    doc.table(("variant", "keyword arguments of erectctl.simulate and controller options",
               "gains", "controllers"),
              [(v["name"], ", ".join(f"{k}={x!r}" for k, x in v["kwargs"].items()) or "-",
                ("own gain file" if v.get("gains") else "the campaign's")
                + "".join(f", {k} = {x!r}" for k, x in v.get("set_gains", {}).items()),
                ", ".join(runs[v["name"]])) for v in spec["variants"]],
              caption="Variants (each on every sample and scenario, with its controllers)")


def _thresholds_table(doc, spec):
    th = spec["thresholds"]
    if not th:
        doc.p("No threshold: a run passes when it completes.")
        return
    rows = [(k, str(v).lower() if isinstance(v, bool) else _g(v, 4)) for k, v in th.items()]
    doc.table(("threshold", "value"), rows,
              caption="A run passes when it completes and meets every threshold")


def _campaign_section(doc, table, summary, spec):
    doc.h(2, "1. The campaign")
    ctl = ", ".join(spec["controllers"])
    cases = ", ".join(str(c) for c in spec["cases"])
    nominal = ("the nominal model of the base plant, fixed for every sample"
               if spec["nominal"] == "fixed" else
               "the nominal model of each sample's true plant (following the truth)")
    doc.p(f"Controllers {ctl} on case(s) {cases}; {spec['samples']} samples (seed "
          f"{spec['seed']}) x {len(spec['scenarios'])} scenario(s) x "
          f"{len(spec['variants'])} variant(s): **{summary['runs']} runs**, "
          f"{summary['failures']} failed, of which {summary['errors']} with an error.  "
          f"The controllers use {nominal}.")
    if spec.get("t_final") is not None:
        doc.p(f"Each run is cut at t = {spec['t_final']:g} s.")
    if spec.get("sample_time") is not None:
        doc.p(f"Sampled controller: T = {spec['sample_time']:g} s, measurement delay "
              f"{spec.get('delay') or 0.0:g} s.")
    _uncertain_tables(doc, spec)
    doc.table(("scenario", "faults"), [(s["name"], s["describe"]) for s in spec["scenarios"]],
              caption="Scenarios (each run on every sample)")
    _variants_table(doc, spec)
    _thresholds_table(doc, spec)


def _group_label(g, spec):
    parts = []
    if len(spec["scenarios"]) > 1:
        parts.append(g["scenario"])
    if len(spec["variants"]) > 1:
        parts.append(g["variant"])
    return parts


def _yield_section(doc, summary, spec):
    doc.h(2, "2. Yield and metrics")
    head = []
    if len(spec["scenarios"]) > 1:
        head.append("scenario")
    if len(spec["variants"]) > 1:
        head.append("variant")
    head += ["controller", "case", "runs", "failed", "errors", "yield",
             "tracking M_e p50 / p95 / max [deg]", "sync M_e p50 / p95 / max [mm]",
             "peak pressure p95 / max [MPa]", "failed checks"]
    rows = []
    for g in summary["groups"]:
        tr, sy, pp = g["tracking"]["Me"], g["sync"]["Me"], g["peak_pressure_MPa"]

        def three(st):
            return "-" if st is None else f"{_g(st['p50'])} / {_g(st['p95'])} / {_g(st['max'])}"

        checks = ", ".join(f"{k} {v}" for k, v in g["failed_checks"].items()) or "-"
        rows.append(_group_label(g, spec) + [
            g["controller"], g["case"], g["count"], g["failures"], g["errors"],
            _pct(g["yield"]), three(tr), three(sy),
            "-" if pp is None else f"{_g(pp['p95'], 4)} / {_g(pp['max'], 4)}", checks])
    doc.table(head, rows, caption="Per group: percentiles over the runs that completed; "
                                  "yield = fraction of runs that passed")


def _box_figure(table, spec):
    done = completed_runs(table)
    scen = [s["name"] for s in spec["scenarios"]]
    ctl = series(spec)
    cases = spec["cases"]
    metrics = list(METRICS)
    fig = agg_figure(figsize=(min(12.0, max(6.5, 0.45 * len(scen) * len(ctl) + 3.0)),
                              2.6 * len(metrics) * len(cases)))
    axes = fig.subplots(len(metrics) * len(cases), 1, squeeze=False)[:, 0]
    width = 0.8 / len(ctl)
    th = spec["thresholds"]
    for ci, case in enumerate(cases):
        for mi, metric in enumerate(metrics):
            ax = axes[ci * len(metrics) + mi]
            label, unit, tkey = METRICS[metric]
            for k, (c, var, name) in enumerate(ctl):
                data, pos = [], []
                for i, s in enumerate(scen):
                    v = done[(done["controller"] == c) & (done["variant"] == var)
                             & (done["scenario"] == s)
                             & (done["case"] == case)][metric].to_numpy(float)
                    v = v[np.isfinite(v)]
                    if v.size:
                        data.append(v)
                        pos.append(i + (k - (len(ctl) - 1) / 2) * width)
                if data:
                    bp = ax.boxplot(data, positions=pos, widths=0.9 * width, whis=(5, 95),
                                    sym=".", patch_artist=True, manage_ticks=False,
                                    medianprops={"color": "k"})
                    for box in bp["boxes"]:
                        box.set_facecolor(_COLORS[k % len(_COLORS)])
                        box.set_alpha(0.6)
                    for flier in bp["fliers"]:
                        flier.set_markeredgecolor(_COLORS[k % len(_COLORS)])
                ax.plot([], [], color=_COLORS[k % len(_COLORS)], lw=6, alpha=0.6, label=name)
            if tkey in th:
                ax.axhline(th[tkey], color="k", ls="--", lw=1,
                           label="threshold" if ci == 0 and mi == 0 else None)
            if metric != "peak_pressure_MPa":
                _log_axis(ax)
            ax.set_xticks(range(len(scen)))
            ax.set_xticklabels(scen if len(scen) > 1 else [""], rotation=20 if len(scen) > 4
                               else 0)
            ax.set_xlim(-0.6, len(scen) - 0.4)
            ax.set_ylabel(f"{label} [{unit}]")
            ax.set_title(f"case {case}: {label}", fontsize=10)
            ax.grid(True, axis="y", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside upper center", ncol=min(5, len(labels)),
               fontsize=8)
    return fig


def _distribution_section(doc, table, spec):
    doc.h(2, "3. Distributions")
    doc.figure("distributions", _box_figure(table, spec),
               "Box: quartiles and median; whiskers: 5th and 95th percentiles; dots: the "
               "runs beyond them; dashed: the threshold.  M_e on a log scale.")


def _yield_figure(summary, spec):
    scen = [s["name"] for s in spec["scenarios"]]
    ctl = series(spec)
    cases = spec["cases"]
    fig = agg_figure(figsize=(min(12.0, max(6.0, 0.9 * len(scen) + 3.0)), 2.8 * len(cases)))
    axes = fig.subplots(len(cases), 1, squeeze=False)[:, 0]
    width = 0.8 / len(ctl)
    groups = {(g["scenario"], g["variant"], g["controller"], g["case"]): g
              for g in summary["groups"]}
    for ci, case in enumerate(cases):
        ax = axes[ci]
        for k, (c, variant, name) in enumerate(ctl):
            ys = []
            for s in scen:
                g = groups.get((s, variant, c, case))
                ys.append(np.nan if g is None or g["yield"] is None else 100.0 * g["yield"])
            xs = np.arange(len(scen)) + (k - (len(ctl) - 1) / 2) * width
            ax.bar(xs, ys, width=0.9 * width, color=_COLORS[k % len(_COLORS)], label=name)
        ax.set_xticks(range(len(scen)))
        ax.set_xticklabels(scen, rotation=20 if len(scen) > 4 else 0)
        ax.set_ylim(0, 105)
        ax.set_ylabel("yield [%]")
        ax.set_title(f"case {case}: fraction of runs that pass", fontsize=10)
        ax.grid(True, axis="y", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside upper center", ncol=min(4, len(labels)),
               fontsize=8)
    return fig


def _yield_per_fault_section(doc, summary, spec):
    doc.h(2, "4. Yield per scenario")
    doc.figure("yield", _yield_figure(summary, spec),
               "Yield (fraction of runs that pass the thresholds) per scenario and controller.")


# ---------------------------------------------------------------------------
# Metrics against the size of a fault
# ---------------------------------------------------------------------------

def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _frozen(value):
    return tuple(value) if isinstance(value, list) else value


def fault_sweeps(spec):
    """The fault sizes that the scenarios of ``spec`` sweep.

    A sweep is one numeric key of one fault kind (e.g. ``com_error``'s
    ``fraction``) that takes at least :data:`MIN_SWEEP_SIZES` distinct values
    over the scenarios whose only own fault is of that kind, every other key
    of the fault equal (the same ``cylinder``, say).  Faults that every
    scenario shares (``[faults]``) are not counted.  Scenarios without the
    fault are not on the size axis (their size is whatever the healthy or
    shipped model is); :func:`sweep_rows` lists them apart.

    Parameters
    ----------
    spec : dict
        The spec as a dict (``CampaignSpec.as_dict()``).

    Returns
    -------
    list of dict
        ``{"kind", "key", "fixed": {other key: value}, "points": [(size,
        scenario)], "others": [scenario]}``, the points sorted by size, the
        sweeps by the number of points (most first), then kind and key.
    """
    scen = spec["scenarios"]
    if not scen:
        return []
    shared = [f for f in scen[0]["faults"] if all(f in s["faults"] for s in scen)]
    out = [_sweep(kind, key, fixed, points, scen, shared)
           for (kind, key, fixed), points in _sweep_candidates(scen, shared).items()
           if _is_sweep([size for size, _name in points])]
    out.sort(key=lambda w: (-len(w["points"]), w["kind"], w["key"]))
    return out


def _sweep_candidates(scen, shared):
    """(kind, numeric key, the other keys) -> [(size, scenario)] of the one-fault scenarios."""
    candidates = {}
    for s in scen:
        own = [f for f in s["faults"] if f not in shared]
        if len(own) != 1:
            continue
        fault = own[0]
        for key, value in fault.items():
            if key == "kind" or not _is_number(value):
                continue
            fixed = tuple(sorted((k, _frozen(v)) for k, v in fault.items()
                                 if k not in ("kind", key)))
            candidates.setdefault((fault["kind"], key, fixed), []).append(
                (float(value), s["name"]))
    return candidates


def _is_sweep(sizes):
    return len(set(sizes)) >= MIN_SWEEP_SIZES and len(set(sizes)) == len(sizes)


def _sweep(kind, key, fixed, points, scen, shared):
    on_axis = {name for _size, name in points}
    others = [s["name"] for s in scen
              if s["name"] not in on_axis
              and not any(f not in shared and f["kind"] == kind for f in s["faults"])]
    return {"kind": kind, "key": key,
            "fixed": {k: list(v) if isinstance(v, tuple) else v for k, v in fixed},
            "points": sorted(points), "others": others}


def sweep_rows(summary, spec, sweep):
    """The metrics of every controller and variant at each size of ``sweep``.

    Parameters
    ----------
    summary : dict
        The content of ``summary.json`` (its groups hold the percentiles).
    spec : dict
        The spec as a dict.
    sweep : dict
        One item of :func:`fault_sweeps`.

    Returns
    -------
    list of dict
        ``{"controller", "variant", "label", "case", "size", "scenario",
        "count", "yield", "sync": {p5, p50, p95, max} or None [mm],
        "tracking": {...} or None [deg]}``, per series and case by size;
        then the same for the scenarios without the fault (``size`` None).
    """
    groups = {(g["scenario"], g["variant"], g["controller"], g["case"]): g
              for g in summary["groups"]}
    points = list(sweep["points"]) + [(None, name) for name in sweep["others"]]
    out = []
    for c, variant, label in series(spec):
        for case in spec["cases"]:
            for size, scenario in points:
                g = groups.get((scenario, variant, c, case))
                if g is None:
                    continue
                out.append({"controller": c, "variant": variant, "label": label,
                            "case": int(case), "size": size, "scenario": scenario,
                            "count": g["count"], "yield": g["yield"],
                            "sync": g["sync"]["Me"], "tracking": g["tracking"]["Me"]})
    return out


def sweep_title(sweep):
    """``kind.key (fixed keys)`` of one item of :func:`fault_sweeps`."""
    fixed = ", ".join(f"{k}={v}" for k, v in sweep["fixed"].items())
    return f"{sweep['kind']}.{sweep['key']}" + (f" ({fixed})" if fixed else "")


def _sweep_figure(rows, spec, sweep):
    cases = spec["cases"]
    th = spec["thresholds"]
    fig = agg_figure(figsize=(10.0, 3.4 * len(cases)))
    axes = fig.subplots(len(cases), 2, squeeze=False)
    labels = list(dict.fromkeys(r["label"] for r in rows))
    for ci, case in enumerate(cases):
        for mi, (kind, metric) in enumerate((("sync", "sync_Me"), ("tracking", "tracking_Me"))):
            ax = axes[ci, mi]
            label, unit, tkey = METRICS[metric]
            for k, name in enumerate(labels):
                part = [r for r in rows if r["label"] == name and r["case"] == case
                        and r["size"] is not None and r[kind] is not None]
                if not part:
                    continue
                x = np.array([r["size"] for r in part])
                color = _COLORS[k % len(_COLORS)]
                ax.plot(x, [r[kind]["p50"] for r in part], "o-", color=color, ms=4, lw=1.4,
                        label=name)
                ax.plot(x, [r[kind]["p95"] for r in part], "--", color=color, lw=1.0)
                ax.plot(x, [r[kind]["max"] for r in part], "^", color=color, ms=3,
                        alpha=0.7)
            if tkey in th:
                ax.axhline(th[tkey], color="k", ls=":", lw=1)
            _log_axis(ax)
            ax.set_xlabel(f"{sweep_title(sweep)}")
            ax.set_ylabel(f"{label} [{unit}]")
            ax.set_title(f"case {case}: {label}", fontsize=10)
            ax.grid(True, alpha=0.3)
    handles, names = axes[0, 0].get_legend_handles_labels()
    for style, marker, text in (("-", "o", "p50"), ("--", "", "p95"), ("", "^", "max")):
        handles.append(axes[0, 0].plot([], [], ls=style or "none", marker=marker or None,
                                       color="0.4", ms=4)[0])
        names.append(text)
    fig.legend(handles, names, loc="outside upper center", ncol=min(4, len(names)),
               fontsize=7)
    return fig


def _sweep_section(doc, summary, spec):
    doc.h(2, "5. Metrics against the size of a fault")
    sweeps = fault_sweeps(spec)
    if not sweeps:
        doc.p(f"The scenarios do not sweep the size of one fault (at least "
              f"{MIN_SWEEP_SIZES} sizes of one key of one fault kind): nothing to plot.")
        return
    for n, sweep in enumerate(sweeps):
        rows = sweep_rows(summary, spec, sweep)
        title = sweep_title(sweep)
        name = f"sweep_{sweep['kind']}_{sweep['key']}" + (f"_{n}" if n else "")
        others = (f"; the scenarios without the fault ({', '.join(sweep['others'])}) are in "
                  "the table only" if sweep["others"] else "")
        doc.figure(name, _sweep_figure(rows, spec, sweep),
                   f"Sync and tracking M_e against {title}: one colour per controller and "
                   f"variant; line and dots: the median (p50) over the samples; dashed: the "
                   f"95th percentile; triangles: the largest; dotted: the threshold{others}.")
        table = []
        for r in rows:
            def three(st):
                return ("-" if st is None
                        else f"{_g(st['p50'])} / {_g(st['p95'])} / {_g(st['max'])}")
            table.append((r["label"], r["case"], "-" if r["size"] is None else _g(r["size"], 4),
                          r["scenario"], r["count"], _pct(r["yield"]), three(r["sync"]),
                          three(r["tracking"])))
        doc.table(("controller (variant)" if len(spec["variants"]) > 1 else "controller",
                   "case", title, "scenario", "runs", "yield", "sync M_e p50 / p95 / max [mm]",
                   "tracking M_e p50 / p95 / max [deg]"), table,
                  caption=f"The metrics against {title}, from the summary's groups")


def sensitivity(table, parameters, controllers, metrics=tuple(METRICS)):
    """Spearman's rank correlation of each metric with each uncertain parameter.

    Parameters
    ----------
    table : pandas.DataFrame
        The results table (runs with an error are left out).
    parameters, controllers : sequence of str
    metrics : sequence of str
        Columns of the table.

    Returns
    -------
    list of dict
        ``{"controller", "metric", "parameter", "rho", "p", "n"}``, sorted by
        controller, metric, then |rho| (largest first).
    """
    from scipy.stats import spearmanr
    done = completed_runs(table)
    out = []
    for c in controllers:
        sub = done[done["controller"] == c]
        for metric in metrics:
            rows = []
            for p in parameters:
                x, y = sub[p].to_numpy(float), sub[metric].to_numpy(float)
                ok = np.isfinite(x) & np.isfinite(y)
                rho, pval = math.nan, math.nan
                if np.count_nonzero(ok) >= 3 and np.ptp(x[ok]) > 0 and np.ptp(y[ok]) > 0:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        res = spearmanr(x[ok], y[ok])
                    rho, pval = float(res.statistic), float(res.pvalue)
                rows.append({"controller": c, "metric": metric, "parameter": p, "rho": rho,
                             "p": pval, "n": int(np.count_nonzero(ok))})
            rows.sort(key=lambda r: -abs(r["rho"]) if math.isfinite(r["rho"]) else 1.0)
            out += rows
    return out


def _scatter_figure(table, spec, controller):
    done = completed_runs(table)
    sub = done[done["controller"] == controller]
    params = [u["name"] for u in spec["uncertain"]]
    nominal = {u["name"]: u["nominal"] for u in spec["uncertain"]}
    metrics = list(METRICS)
    # a fixed grid: the constrained layout of a dozen panels costs seconds per figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(2.4 * len(params) + 1.0, 2.1 * len(metrics)))
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(metrics), len(params), squeeze=False)
    fig.subplots_adjust(left=0.9 / (2.4 * len(params) + 1.0), right=0.98, bottom=0.1,
                        top=0.92, wspace=0.3, hspace=0.25)
    scen = [s["name"] for s in spec["scenarios"]]
    th = spec["thresholds"]
    for i, metric in enumerate(metrics):
        label, unit, tkey = METRICS[metric]
        for j, p in enumerate(params):
            ax = axes[i, j]
            for k, s in enumerate(scen):
                part = sub[sub["scenario"] == s]
                x = part[p].to_numpy(float)
                if nominal[p] != 0:
                    x = 100.0 * (x / nominal[p] - 1.0)
                ax.plot(x, part[metric].to_numpy(float), ".", ms=3, alpha=0.6,
                        color=_COLORS[k % len(_COLORS)], label=s if len(scen) > 1 else None)
            if tkey in th:
                ax.axhline(th[tkey], color="k", ls="--", lw=0.8)
            if metric != "peak_pressure_MPa":
                _log_axis(ax)
            if i == len(metrics) - 1:
                ax.set_xlabel(f"{p} [% of nominal]" if nominal[p] != 0 else p, fontsize=8)
            if j == 0:
                ax.set_ylabel(f"{label} [{unit}]", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(True, alpha=0.3)
    if len(scen) > 1:
        axes[0, 0].legend(fontsize=6, loc="best")
    fig.suptitle(f"{controller}: metrics against the uncertain parameters", fontsize=10)
    return fig


def _sensitivity_section(doc, table, spec):
    doc.h(2, "6. Sensitivity")
    params = [u["name"] for u in spec["uncertain"]]
    if not params:
        doc.p("No uncertain parameter: nothing to rank.")
        return
    sens = sensitivity(table, params, spec["controllers"])
    doc.p("Spearman's rank correlation rho between each metric and each uncertain "
          "parameter, over the runs that completed (all scenarios and cases together); "
          "the parameters are ranked by |rho|, and a |rho| near 0 with p > 0.05 means no "
          "monotone influence could be seen in this many samples."
          + ("  Every variant of a controller together." if len(spec["variants"]) > 1
             else ""))
    rows = []
    for c in spec["controllers"]:
        for metric in METRICS:
            ranked = [r for r in sens if r["controller"] == c and r["metric"] == metric]
            cells = ", ".join(f"`{r['parameter']}` {_g(r['rho'], 2)}"
                              + ("" if not math.isfinite(r["p"]) or r["p"] < 0.05 else " (n.s.)")
                              for r in ranked)
            rows.append((c, METRICS[metric][0], cells))
    doc.table(("controller", "metric", "parameters by |rho| (rho; n.s. = p >= 0.05)"), rows,
              caption="Sensitivity ranking")
    for c in spec["controllers"]:
        doc.figure(f"scatter_{c.lower()}", _scatter_figure(table, spec, c),
                   f"{c}: each metric against each uncertain parameter (per cent of its "
                   f"nominal value); one dot per run; dashed: the threshold.")


def _worst_section(doc, table, spec):
    doc.h(2, "7. Worst runs")
    done = completed_runs(table)
    params = [u["name"] for u in spec["uncertain"]]
    nominal = {u["name"]: u["nominal"] for u in spec["uncertain"]}
    many = len(spec["variants"]) > 1
    head = (["sample", "scenario"] + (["variant"] if many else [])
            + ["controller", "case", "tracking M_e [deg]", "sync M_e [mm]", "peak [MPa]",
               "failed checks"] + [f"`{p}` [%]" for p in params])
    for metric in ("tracking_Me", "sync_Me"):
        worst = done.sort_values([metric, "run"], ascending=[False, True]).head(WORST_RUNS)
        rows = []
        for _i, r in worst.iterrows():
            rows.append([r["sample"], r["scenario"]] + ([r["variant"]] if many else [])
                        + [r["controller"], r["case"],
                           _g(r["tracking_Me"]), _g(r["sync_Me"]),
                           _g(r["peak_pressure_MPa"], 4), r["failed_checks"] or "-"]
                        + [_g(100 * (r[p] / nominal[p] - 1.0), 3) if nominal[p] else _g(r[p])
                           for p in params])
        doc.table(head, rows, caption=f"The {len(rows)} runs with the largest "
                                      f"{METRICS[metric][0]} (parameters in per cent off "
                                      "their nominal values)")
    errors = table[table["error"] != ""]
    if len(errors):
        counts = errors.groupby("error", sort=True).size().sort_values(ascending=False)
        doc.table(("error", "runs"), [(e, n) for e, n in counts.head(10).items()],
                  caption=f"{len(errors)} runs ended with an error (recorded, not retried)")
    else:
        doc.p("No run ended with an error.")


def _checks_section(doc, table, spec):
    doc.h(2, "8. Stability conditions")
    lam = table[np.isfinite(table["lambda_min"].to_numpy(float))]
    if len(lam):
        rows = []
        for c in spec["controllers"]:
            v = lam[lam["controller"] == c]["lambda_min"].to_numpy(float)
            if v.size:
                rows.append((c, v.size, _g(v.min(), 4), _g(v.max(), 4),
                             "yes" if np.all(v > 0) else "**no**"))
        doc.table(("controller", "runs", "kappa_min min [1/s]", "max [1/s]", "Lambda > 0"),
                  rows, caption="The matrix Lambda of Eq. 60 depends on the gains k1..k4, k_r "
                                "only, not on the plant: the same for every sample")
    beta = table[np.isfinite(table["beta_required_smooth"].to_numpy(float))]
    if len(beta):
        rows = []
        for c in spec["controllers"]:
            b = beta[beta["controller"] == c]
            if len(b):
                req = b["beta_required_smooth"].to_numpy(float)
                whole = b["beta_required"].to_numpy(float)
                ok = b["beta_satisfied_smooth"].to_numpy(float) > 0.5
                rows.append((c, len(b), _pct(np.mean(ok)), _g(np.median(req)), _g(req.max()),
                             _g(np.median(whole))))
        doc.table(("controller", "samples", "Eq. 53 holds (smooth part)",
                   "required beta p50 [rad/s^3]", "max", "over the whole run, p50"), rows,
                  caption="The beta condition of Eq. 53 estimated per sample "
                          "(erectctl.analysis.rise_bound_check; the paper's beta = 5).  Over "
                          "the whole run the impacts need far more than any constant beta.")
    else:
        doc.p("The beta condition of Eq. 53 was not estimated in this campaign "
              "(`[checks] beta = true` does it per sample, about 0.6 s per run).")


def _rank_section(doc, summary, spec):
    doc.h(2, "9. Rank stability")
    rs = summary.get("rank_stability")
    if not rs:
        doc.p("One controller only (in every variant): no ranking.")
        return
    rows = []
    for kind, label in (("tracking", "tracking M_e"), ("sync", "sync M_e")):
        for g in rs[kind]["groups"]:
            rows.append((label, g["case"], g["scenario"], g["variant"], " < ".join(g["order"]),
                         g["samples"], g["holds"], _pct(g["fraction"])))
    doc.table(("metric", "case", "scenario", "variant", "paper's order", "samples", "holds",
               "fraction"), rows,
              caption="In how many samples the controllers' M_e are in the paper's order "
                      "(Tables 2-5)")
    tr, sy = rs["tracking"], rs["sync"]
    per_variant = [(label, v) for kind, label in (("tracking", "tracking M_e"),
                                                  ("sync", "sync M_e"))
                   for v in rs[kind].get("variants", [])]
    if len({v["variant"] for _label, v in per_variant}) > 1:
        doc.table(("metric", "variant", "controllers", "paper's order", "samples", "holds",
                   "fraction"),
                  [(label, v["variant"], ", ".join(v["controllers"]), " < ".join(v["order"]),
                    v["samples"], v["holds"], _pct(v["fraction"])) for label, v in per_variant],
                  caption="Per variant, over its cases and scenarios: each variant is judged "
                          "on the paper's order of its own controllers")
    if any(len(c) == len(spec["controllers"]) for c in variant_controllers(spec).values()):
        doc.p(f"Over the variants that run every controller of the campaign: the paper's "
              f"tracking order holds in {_pct(tr['fraction'])} of {tr['samples']} samples, "
              f"its synchronisation order in {_pct(sy['fraction'])}.")
    else:
        doc.p("No variant runs every controller of the campaign: the per-variant rows are "
              "the ranking.")


def build_robustness_report(table, summary, spec):
    """The campaign report as a :class:`~erectctl.reports.document.Document`.

    Parameters
    ----------
    table : pandas.DataFrame
        The results table (columns of ``erectctl.campaign.worker.columns``).
    summary : dict
        The content of ``summary.json``.
    spec : dict
        The spec as a dict (``CampaignSpec.as_dict()``).

    Returns
    -------
    Document
    """
    doc = Document(dpi=90)
    doc.h(1, f"Robustness campaign `{spec['name']}`")
    doc.p(f"Generated by `erectctl campaign` from the spec "
          f"(fingerprint {str(summary.get('fingerprint') or '-')[:12]}).  M_e, mu, sigma are "
          "Eqs. 69-71 of the tracking error [deg] and the synchronisation error [mm] over the "
          "whole run; the peak pressure is the largest absolute chamber pressure.")
    _campaign_section(doc, table, summary, spec)
    _yield_section(doc, summary, spec)
    _distribution_section(doc, table, spec)
    _yield_per_fault_section(doc, summary, spec)
    _sweep_section(doc, summary, spec)
    _sensitivity_section(doc, table, spec)
    _worst_section(doc, table, spec)
    _checks_section(doc, table, spec)
    _rank_section(doc, summary, spec)
    return doc
