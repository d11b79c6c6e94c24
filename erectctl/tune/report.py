"""``report.html`` of a tuning study: its numbers computed as data, then rendered.

:func:`report_data` gathers every number of the report from the study, the
summary and the held-out runs (the history of the objectives, the Pareto
front, the parameter importances of ``optuna.importance``, the held-out
distributions of the tuned and the paper's gains, the loop's frequency
response with each); :func:`render_report` turns that data into a
:class:`erectctl.reports.document.Document` (tables, and matplotlib figures
drawn on :class:`matplotlib.figure.Figure`, no pyplot state), and
:func:`build_report_html` is the two in a row.

Layer: tune.
"""

import math

import numpy as np

from ..controllers.gainfile import GainSet
from ..controllers.nominal import nominal_parameters
from ..reports.document import Document, render_html
from ..reports.format import format_gain, format_number
from ..controllers.protocol import Controller
from .evaluate import baseline_design, loop_arguments, loop_sensors
from .spec import controller_name
from .study import complete_trials, feasible, pareto_front

__all__ = ["report_data", "render_report", "build_report_html", "loop_response",
           "BODE_LOOPS", "MIN_IMPORTANCE_TRIALS"]

#: Loops drawn in the Bode figure.
BODE_LOOPS = ("common", "differential")
#: Fewest complete trials with finite objectives for the parameter importances.
MIN_IMPORTANCE_TRIALS = 4


def _bode_angle(spec):
    m = spec.constraints.margins
    return float(m.angles_deg[len(m.angles_deg) // 2]) if m is not None else 45.0


def loop_response(spec, gains, angle_deg, omega=None):
    """The loop transfer functions L of :data:`BODE_LOOPS` at the hold of ``angle_deg``.

    The sampled-data loop (:func:`erectctl.analysis.sampled_loop`, the
    campaign's sample time, delay and sensors) when the campaign is sampled,
    else the continuous one (:func:`erectctl.analysis.bode_data`), both in
    motion, on the nominal plant.

    Returns
    -------
    (ndarray, dict)
        Frequencies [rad/s] and {loop: complex response}.
    """
    from ..analysis.frequency import bode_data, siso_loops
    camp = spec.campaign
    nominal = nominal_parameters(camp.base)
    ctrl, g = loop_arguments(spec, gains)
    theta0 = math.radians(angle_deg)
    if not camp.sampled:
        data = bode_data(ctrl, [angle_deg], camp.base, loops=BODE_LOOPS,
                         omega=omega, gains=g, nominal=nominal)
        return data.omega, dict(zip(BODE_LOOPS, data.curves[0]))
    from ..analysis.discrete import sampled_loop
    T = camp.sample_time
    G = sampled_loop(theta0, ctrl, T, delay=camp.delay or 0.0,
                     sensors=loop_sensors(camp), params=camp.base, gains=g, nominal=nominal)
    nyq = math.pi / T
    w = np.logspace(-3.0, math.log10(nyq), 600) if omega is None else np.asarray(omega)
    z = np.exp(1j * w * T)
    out = {}
    loops = siso_loops(tuple(np.asarray(M, dtype=float) for M in (G.A, G.B, G.C, G.D)))
    for name in BODE_LOOPS:
        A, B, C, D = loops[name]
        eye = np.eye(A.shape[0])
        out[name] = np.array([(C @ np.linalg.solve(zk * eye - A, B) + D)[0, 0] for zk in z])
    return w, out


def _importances(spec, trials):
    """{parameter: importance} of the first objective (PED-ANOVA), or the reason none."""
    import optuna
    ok = [t for t in trials if math.isfinite(t.user_attrs["objectives"][0])]
    if len(spec.design) < 2:
        return None, "one design variable: nothing to rank"
    if len(ok) < MIN_IMPORTANCE_TRIALS:
        return None, (f"{len(ok)} complete trial(s) with a finite objective; the importances "
                      f"need {MIN_IMPORTANCE_TRIALS}")
    copy = optuna.create_study(directions=["minimize"])
    for t in ok:
        copy.add_trial(optuna.trial.create_trial(
            params=t.params, distributions=t.distributions,
            value=t.user_attrs["objectives"][0]))
    # PED-ANOVA: deterministic, and needs no scikit-learn (fANOVA does)
    evaluator = optuna.importance.PedAnovaImportanceEvaluator()
    imp = optuna.importance.get_param_importances(copy, evaluator=evaluator)
    return {k: float(v) for k, v in imp.items()}, None


def report_data(spec, study, summary, *, held_rows, gains):
    """Every number of the report (see the module docstring), as plain data."""
    trials = complete_trials(study)
    history = [{"index": t.user_attrs["design_index"], "number": t.number,
                "objectives": list(t.user_attrs["objectives"]), "feasible": feasible(t)}
               for t in trials]
    front = ([t.number for t in pareto_front(trials)] if len(spec.objectives) > 1 else [])
    importances, why = _importances(spec, trials)
    angle = _bode_angle(spec)
    bode = {}
    for label, g in (("tuned", gains), ("paper", baseline_design(spec))):
        w, resp = loop_response(spec, g, angle)
        bode[label] = {"omega": w, "loops": resp}
    held = {label: {"tracking_Me": np.array([r["tracking_Me"] for r in rows], float),
                    "sync_Me": np.array([r["sync_Me"] for r in rows], float)}
            for label, rows in held_rows.items()}
    return {"spec": spec, "summary": summary, "history": history, "front": front,
            "importances": importances, "importances_note": why, "bode_angle": angle,
            "bode": bode, "held": held,
            "thresholds": spec.campaign.thresholds.as_dict()}


def _fmt(v, digits=3):
    return "-" if v is None else format_number(v, digits)


def _validation_rows(summary):
    rows = []
    for key, label in (("validation", "tuned"), ("picked_validation", "picked"),
                       ("paper_gains_validation", "paper gains")):
        v = summary.get(key)
        if v is None:
            continue
        nominal = v["nominal"][0] if v["nominal"] else {}
        yld = "-" if v["yield"] is None else f"{100 * v['yield']:.1f} %"
        rows.append([label, v["runs"], yld, _fmt(v["tracking"]["p50"]),
                     _fmt(v["tracking"]["p95"]), _fmt(v["tracking"]["max"]),
                     _fmt(v["sync"]["p50"]), _fmt(v["sync"]["p95"]), _fmt(v["sync"]["max"]),
                     "-" if v["relief_open"] is None else f"{100 * v['relief_open']:.1f} %",
                     _fmt(nominal.get("tracking_Me")), _fmt(nominal.get("sync_Me"))])
    return rows


def _history_figure(data):
    from matplotlib.figure import Figure
    spec = data["spec"]
    n = len(spec.objectives)
    fig = Figure(figsize=(8.0, 2.6 * n + 0.6))
    axes = fig.subplots(n, 1, squeeze=False)[:, 0]
    for j, (ax, obj) in enumerate(zip(axes, spec.objectives)):
        idx = np.array([h["index"] for h in data["history"]])
        val = np.array([h["objectives"][j] for h in data["history"]], float)
        ok = np.array([h["feasible"] for h in data["history"]], bool)
        fin = np.isfinite(val)
        ax.plot(idx[ok & fin], val[ok & fin], "o", ms=4, label="feasible")
        ax.plot(idx[~ok & fin], val[~ok & fin], "x", ms=4, color="0.5", label="infeasible")
        best = np.minimum.accumulate(np.where(ok & fin, val, np.inf))
        if np.isfinite(best).any():
            ax.step(idx, best, where="post", color="C3", label="best feasible so far")
        ax.set_ylabel(obj.label)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("design index (complete trial)")
    fig.tight_layout()
    return fig


def _pareto_figure(data):
    from matplotlib.figure import Figure
    spec = data["spec"]
    fig = Figure(figsize=(6.0, 4.5))
    ax = fig.subplots()
    h = data["history"]
    x = np.array([t["objectives"][0] for t in h], float)
    y = np.array([t["objectives"][1] for t in h], float)
    ok = np.array([t["feasible"] for t in h], bool)
    on = np.array([t["number"] in data["front"] for t in h], bool)
    ax.plot(x[~ok], y[~ok], "x", color="0.6", label="infeasible")
    ax.plot(x[ok & ~on], y[ok & ~on], "o", ms=4, color="C0", label="feasible")
    order = np.argsort(x[on])
    ax.plot(x[on][order], y[on][order], "o-", color="C3", label="Pareto front")
    ax.set_xlabel(spec.objectives[0].label)
    ax.set_ylabel(spec.objectives[1].label)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def _importance_figure(data):
    from matplotlib.figure import Figure
    imp = data["importances"]
    fig = Figure(figsize=(6.0, 0.5 * len(imp) + 1.2))
    ax = fig.subplots()
    names = list(imp)[::-1]
    ax.barh(names, [imp[n] for n in names])
    ax.set_xlabel(f"importance for {data['spec'].objectives[0].label} (PED-ANOVA)")
    fig.tight_layout()
    return fig


def _held_figure(data):
    from matplotlib.figure import Figure
    fig = Figure(figsize=(9.0, 3.4))
    axes = fig.subplots(1, 2)
    limits = {"tracking_Me": data["thresholds"].get("tracking_Me_deg"),
              "sync_Me": data["thresholds"].get("sync_Me_mm")}
    for ax, (metric, unit) in zip(axes, (("tracking_Me", "deg"), ("sync_Me", "mm"))):
        labels, series = [], []
        for label, d in data["held"].items():
            v = d[metric]
            labels.append(label)
            series.append(v[np.isfinite(v)])
        ax.boxplot(series, tick_labels=labels, showfliers=True)
        if limits[metric] is not None:
            ax.axhline(limits[metric], color="C3", ls="--", lw=1, label="threshold")
            ax.legend(fontsize=8)
        ax.set_ylabel(f"{metric} [{unit}]")
    fig.tight_layout()
    return fig


def _bode_figure(data):
    from matplotlib.figure import Figure
    fig = Figure(figsize=(9.0, 5.5))
    axes = fig.subplots(2, len(BODE_LOOPS), sharex=True, squeeze=False)
    for j, loop in enumerate(BODE_LOOPS):
        reference = None
        for label, style in (("paper", "--"), ("tuned", "-")):
            w = data["bode"][label]["omega"]
            L = data["bode"][label]["loops"][loop]
            phase = np.degrees(np.unwrap(np.angle(L)))
            if reference is None:
                reference = phase
            else:       # the branch of the unwrapped phase nearest the paper gains' curve
                phase = phase + 360.0 * np.round(np.mean(reference - phase) / 360.0)
            axes[0, j].semilogx(w, 20 * np.log10(np.abs(L)), style, label=label)
            axes[1, j].semilogx(w, phase, style, label=label)
        axes[0, j].set_title(f"L at {loop}, {data['bode_angle']:g} deg")
        axes[0, j].axhline(0.0, color="0.6", lw=0.8)
        axes[1, j].axhline(-180.0, color="0.6", lw=0.8)
        axes[1, j].set_xlabel("omega [rad/s]")
        axes[0, j].legend(fontsize=8)
    axes[0, 0].set_ylabel("|L| [dB]")
    axes[1, 0].set_ylabel("phase of L [deg]")
    fig.tight_layout()
    return fig


def render_report(data):
    """The :class:`~erectctl.reports.document.Document` of :func:`report_data`."""
    spec, s = data["spec"], data["summary"]
    doc = Document()
    doc.h(1, f"Tuning of {controller_name(spec.controller)}: {spec.name}")
    st = s["study"]
    camp = spec.campaign
    sampled = (f"sampled at {camp.sample_time:g} s, delay {camp.delay or 0.0:g} s"
               if camp.sampled else "continuous controller")
    doc.p(f"{st['complete']} complete trials of {spec.trials} ({st['failed']} failed or "
          f"interrupted, {st['feasible']} feasible), sampler `{spec.sampler}` with seed "
          f"{spec.seed}; each trial ran {camp.n_runs} runs ({camp.samples} samples, "
          f"{sampled}); held-out validation on {s['validation']['samples']} samples of seed "
          f"{s['validation']['seed']}.  Design variables: "
          + ", ".join(d.describe() for d in spec.design) + ".")
    best = s["best"]
    doc.h(2, "Chosen design")
    base = baseline_design(spec)
    given = (base.parameter if isinstance(base, Controller)
             else lambda k: getattr(base.for_controller(spec.controller), k))
    doc.table(["gain", "tuned", "paper" if isinstance(base, GainSet) else "given"],
              [[k, format_gain(v), format_gain(given(k))] for k, v in best["gains"].items()],
              caption=f"trial {best['trial']} (design {best['design_index']}), "
                      f"{'feasible' if best['feasible'] else 'NOT feasible'}; gains.toml "
                      f"holds the {s['gains_file']} design")
    doc.table(["objective", "value"], [[k, _fmt(v, 4)] for k, v in best["objectives"].items()])
    if best["constraints"]:
        doc.table(["constraint", "value (<= 0: met)"],
                  [[k, _fmt(v, 4)] for k, v in best["constraints"].items()])
    doc.h(2, "Held-out validation")
    doc.table(["gains", "runs", "yield", "tracking p50", "p95", "max [deg]", "sync p50",
               "p95", "max [mm]", "relief open", "nominal tracking [deg]", "nominal sync [mm]"],
              _validation_rows(s), caption="the held-out samples and the nominal plant")
    tuned_y, paper_y = s["validation"]["yield"], s["paper_gains_validation"]["yield"]
    if tuned_y is not None and paper_y is not None:
        if tuned_y == paper_y:
            doc.p(f"The tuned design and the paper's gains have the same held-out yield, "
                  f"{100 * tuned_y:.1f} %.")
        else:
            verb = "raises" if tuned_y > paper_y else "lowers"
            doc.p(f"The tuned design {verb} the held-out yield from {100 * paper_y:.1f} % "
                  f"(paper gains) to {100 * tuned_y:.1f} %.")
    doc.figure("held_out", _held_figure(data),
               "held-out M_e of every run, tuned against paper gains (dashed: threshold)")
    doc.h(2, "Optimization")
    doc.figure("history", _history_figure(data), "objective values by design index")
    if len(spec.objectives) > 1:
        doc.figure("pareto", _pareto_figure(data),
                   f"the first two objectives; {len(data['front'])} trials on the feasible "
                   f"Pareto front")
    if data["importances"] is not None:
        doc.figure("importances", _importance_figure(data),
                   "parameter importances (optuna.importance, PED-ANOVA)")
    else:
        doc.p(f"Parameter importances: none ({data['importances_note']}).")
    doc.h(2, "Loop")
    doc.figure("bode", _bode_figure(data),
               f"loop transfer function at the hold of {data['bode_angle']:g} deg, in motion, "
               f"nominal plant ({sampled}): tuned (solid) against paper gains (dashed)")
    return doc


def build_report_html(spec, study, summary, *, held_rows, gains):
    """The self-contained HTML of the report."""
    doc = render_report(report_data(spec, study, summary, held_rows=held_rows, gains=gains))
    return render_html(doc, f"erectctl tuning {spec.name}")
