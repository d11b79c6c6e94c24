"""Figures of the paper's comparison (the paper's Figures 10-17).

Layer: reports.  Imports :mod:`erectctl.reports.runs`.
"""

import math
import os
import pathlib
from typing import TYPE_CHECKING

import numpy as np

from .._io import OutputSet, check_output_dir, save_figure
from ..figures import agg_figure
from .format import ERROR_UNITS, KN, sig4
from .runs import CaseRuns

if TYPE_CHECKING:
    from matplotlib.figure import Figure
from .runs import (
    FIGURE_NAMES,
    NN_SKIP,
    TRANSIENT_WINDOW,
    event_times,
    lumped_uncertainty,
    nn_correlation,
    paper_figure_ref,
    rise_integral_thrust,
    window_mask,
)

__all__ = ["plot_tracking", "plot_errors", "plot_nn_estimate", "plot_inputs", "write_figures",
           "figure_names", "figure_files", "write_energy_figure", "ENERGY_FIGURE"]

#: File name of the energy-flow figure in the report's figure directory.
ENERGY_FIGURE = "energy_flow.png"

_COLORS = {"RISE-NN-TAS": "C0", "RISE-TAS": "C1", "RFC-TAS": "C2", "PID-CC": "C3"}
_STAGE_STYLE = dict(color="crimson", linestyle="--", linewidth=0.9)
_POSITION_STYLE = dict(color="darkviolet", linestyle=":", linewidth=1.2)


# ---------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------



def _mark_events(ax, ev, label=False):
    for tc, style, what in ((ev.stage_change, _STAGE_STYLE, "stage change"),
                            (ev.in_position, _POSITION_STYLE, "in position")):
        if math.isfinite(tc):
            ax.axvline(tc, label=what if label else None, **style)


def _primary(runs):
    return "RISE-NN-TAS" if "RISE-NN-TAS" in runs.results else next(iter(runs.results))


def _whole_and_stage_change(fig, t, ev, draw, ylabel):
    """Two panels of ``fig``: the whole run and +-TRANSIENT_WINDOW around the stage change.

    ``draw(ax, t_masked, mask)`` plots the curves of one panel; this adds the
    event marks, labels, grid and limits.  Without a stage change the second
    panel repeats the whole run.  Returns the two axes.
    """
    whole = np.ones(t.shape, dtype=bool)
    near = (window_mask(t, ev.stage_change, TRANSIENT_WINDOW) if math.isfinite(ev.stage_change)
            else whole)
    axes = fig.subplots(2, 1)
    for ax, mask in zip(axes, (whole, near)):
        tm = t[mask]
        draw(ax, tm, mask)
        _mark_events(ax, ev)
        ax.set_ylabel(ylabel)
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
        ax.set_xlim(tm[0], tm[-1])
    axes[1].set_title(f"+-{TRANSIENT_WINDOW:g} s around the stage change", fontsize="medium",
                      loc="left")
    return axes[0], axes[1]


def plot_tracking(runs: CaseRuns, controller: str | None = None) -> "Figure":
    """Reference and erection angle under one controller (paper Figs. 10, 15).

    Returns
    -------
    matplotlib.figure.Figure
        Top: x1d and theta [deg]; bottom: theta - x1d [deg], with the event
        instants marked.
    """
    name = _primary(runs) if controller is None else controller
    r = runs.results[name]
    ev = event_times(r, runs.params)
    fig = agg_figure(figsize=(10.0, 7.0))
    ax1, ax2 = fig.subplots(2, 1, sharex=True, height_ratios=[1.6, 1.0])
    ax1.plot(r.t, np.degrees(r.signals["x1d"]), color="k", linestyle="--", linewidth=1.4,
             label="reference x1d")
    ax1.plot(r.t, np.degrees(r.signals["theta"]), color=_COLORS.get(name, "C0"),
             linewidth=1.0, label=f"theta ({name})")
    _mark_events(ax1, ev, label=True)
    ax1.set_ylabel("erection angle [deg]")
    ax1.legend(loc="upper left")
    ax1.grid(True, alpha=0.3)
    ax2.plot(r.t, np.degrees(r.signals["tracking_error"]), color=_COLORS.get(name, "C0"),
             linewidth=0.9)
    _mark_events(ax2, ev)
    ax2.set_ylabel("theta - x1d [deg]")
    ax2.set_xlabel("time [s]")
    ax2.grid(True, alpha=0.3)
    ax2.set_xlim(r.t[0], r.t[-1])
    fig.suptitle(f"Case {runs.case}: tracking under {name}{paper_figure_ref(runs.case, 'tracking')}"
                 f"\ntracking M_e = {sig4(r.tracking.Me)} deg, mu = {sig4(r.tracking.mu)} deg "
                 f"(dashed: stage change, dotted: in position)")
    return fig


def plot_errors(runs: CaseRuns, kind: str) -> "Figure":
    """Tracking or synchronisation errors of every controller (paper Figs. 11-12, 16-17).

    Parameters
    ----------
    runs : CaseRuns
    kind : {"tracking", "sync"}

    Returns
    -------
    matplotlib.figure.Figure
        One panel per controller (own vertical scale), theta - x1d [deg] or
        x_p1 - x_p2 [mm], event instants marked.
    """
    if kind not in ERROR_UNITS:
        raise ValueError(f"kind = {kind!r} is not one of {list(ERROR_UNITS)}")
    signal, scale = (("tracking_error", math.degrees(1.0)) if kind == "tracking"
                     else ("sync_error", 1e3))
    unit = ERROR_UNITS[kind]
    names = list(runs.results)
    fig = agg_figure(figsize=(10.0, 2.0 + 1.9 * len(names)))
    axes = np.atleast_1d(fig.subplots(len(names), 1, sharex=True))
    for ax, name in zip(axes, names):
        r = runs.results[name]
        ax.plot(r.t, r.signals[signal] * scale, color=_COLORS.get(name, "C0"), linewidth=0.9)
        _mark_events(ax, event_times(r, runs.params), label=ax is axes[0])
        m = getattr(r, kind)
        ax.set_title(f"{name}: M_e = {sig4(m.Me)} {unit}, mu = {sig4(m.mu)} {unit}, "
                     f"sigma = {sig4(m.sigma)} {unit}", fontsize="medium", loc="left")
        ax.set_ylabel(("theta - x1d" if kind == "tracking" else "x_p1 - x_p2") + f" [{unit}]")
        ax.grid(True, alpha=0.3)
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("time [s]")
    axes[-1].set_xlim(min(r.t[0] for r in runs.results.values()),
                      max(r.t[-1] for r in runs.results.values()))
    what = "Tracking" if kind == "tracking" else "Synchronisation"
    fig.suptitle(f"Case {runs.case}: {what.lower()} errors of the controllers"
                 f"{paper_figure_ref(runs.case, kind + '_errors')}\n(dashed: stage change, dotted: "
                 f"in position; each panel has its own scale)")
    return fig


def plot_nn_estimate(runs: CaseRuns) -> "Figure":
    """The network's thrust against the lumped uncertainty it learns (paper Fig. 13).

    Returns
    -------
    matplotlib.figure.Figure
        Whole run and +-1 s around the stage change [kN]: the lumped
        uncertainty of :func:`lumped_uncertainty`, the network's thrust
        Jbar0 W_hat^T h, and network plus RISE integral.
    """
    r = runs.results["RISE-NN-TAS"]
    actual = lumped_uncertainty(r, runs.params, runs.nominal)
    rise = rise_integral_thrust(r, runs.params, runs.nominal)
    rho = nn_correlation(r, actual)
    ev = event_times(r, runs.params)
    nn = r.signals["nn_thrust"]
    fig = agg_figure(figsize=(10.0, 8.0))

    def draw(ax, t, mask):
        ax.plot(t, actual[mask] * KN, color="k", linewidth=1.1,
                label="lumped uncertainty Delta_d = Jbar0 (theta_ddot - theta_ddot_nominal)")
        ax.plot(t, nn[mask] * KN, color="C0", linewidth=1.0,
                label="network estimate Jbar0 W_hat^T h")
        ax.plot(t, (nn[mask] + rise[mask]) * KN, color="C1", linewidth=0.7, alpha=0.8,
                label="network + RISE integral Jbar0 (W_hat^T h + I)")

    ax1, _ax2 = _whole_and_stage_change(fig, r.t, ev, draw, "thrust [kN]")
    ax1.legend(loc="lower left", fontsize="small")
    ax1.set_title(f"whole run: correlation network / lumped uncertainty r = {rho:.3f} over "
                  f"{NN_SKIP:g} s <= t <= {r.t_end:.1f} s", fontsize="medium", loc="left")
    fig.suptitle(f"Case {runs.case}: RBF network estimate of the lumped uncertainty, "
                 f"RISE-NN-TAS{paper_figure_ref(runs.case, 'nn_estimate')}\nDelta_d = thrust the "
                 f"nominal model needs for the actual motion - thrust produced")
    return fig


def plot_inputs(runs: CaseRuns, controller: str | None = None) -> "Figure":
    """The pump commands u1, u2 of one controller (paper Fig. 14).

    Returns
    -------
    matplotlib.figure.Figure
        Whole run and +-1 s around the stage change [V], with the pumps'
        saturation +-u_max.
    """
    name = _primary(runs) if controller is None else controller
    r = runs.results[name]
    ev = event_times(r, runs.params)
    u_max = runs.params.pump.u_max
    fig = agg_figure(figsize=(10.0, 7.0))

    def draw(ax, t, mask):
        ax.plot(t, r.signals["u1"][mask], color="C0", linewidth=0.9, label="u1 (cylinder 1)")
        ax.plot(t, r.signals["u2"][mask], color="C2", linewidth=0.9, label="u2 (cylinder 2)")
        for y in (u_max, -u_max):
            ax.axhline(y, color="gray", linestyle="-.", linewidth=0.8)

    ax1, _ax2 = _whole_and_stage_change(fig, r.t, ev, draw, "pump command [V]")
    ax1.legend(loc="upper right", fontsize="small")
    ax1.set_title(f"whole run (dash-dot: pump saturation +-{u_max:g} V; commands shown "
                  f"before saturation)", fontsize="medium", loc="left")
    fig.suptitle(f"Case {runs.case}: control inputs of {name}"
                 f"{paper_figure_ref(runs.case, 'inputs')}")
    return fig


def figure_names(runs):
    """The figures :func:`write_figures` draws for ``runs``, in :data:`FIGURE_NAMES` order.

    The NN estimate needs a RISE-NN-TAS run with its states; the others are
    always drawn.
    """
    return [name for name in FIGURE_NAMES
            if name != "nn_estimate" or ("RISE-NN-TAS" in runs.results
                                         and runs.results["RISE-NN-TAS"].states is not None)]


def figure_files(case, names=FIGURE_NAMES):
    """File names ``case<n>_<name>.png`` of the figures of a case."""
    return [f"case{case}_{name}.png" for name in names]


def write_figures(runs: CaseRuns, out_dir: str | os.PathLike[str], dpi: int = 110,
                  output: OutputSet | None = None) -> dict[str, pathlib.Path]:
    """Draw the figures of one case and save them as PNG files, all or none.

    Figures needing a controller that was not run are skipped: the NN
    estimate needs RISE-NN-TAS; the tracking and input figures use
    RISE-NN-TAS, or the first controller run.

    Parameters
    ----------
    runs : CaseRuns
    out_dir : path-like
        Directory (created if missing).
    dpi : int
    output : erectctl._io.OutputSet, optional
        Stage the files into this set (whose root holds ``out_dir``) and let
        its owner commit them with the rest of a report.  Without it the
        figures are one set of their own: every figure is drawn and staged
        first, then all replace the old ones together, so that an error or
        Ctrl-C while drawing leaves the old figures, never a mix or a
        truncated file.

    Returns
    -------
    dict
        Figure name (:data:`FIGURE_NAMES`) -> path written.
    """
    out = pathlib.Path(out_dir)
    makers = {"tracking": lambda: plot_tracking(runs),
              "tracking_errors": lambda: plot_errors(runs, "tracking"),
              "sync_errors": lambda: plot_errors(runs, "sync"),
              "inputs": lambda: plot_inputs(runs),
              "nn_estimate": lambda: plot_nn_estimate(runs)}
    names = figure_names(runs)
    own = output is None
    if own:
        check_output_dir(out, figure_files(runs.case, names))
        output = OutputSet(out)
    assert output is not None                  # given, or made just above
    paths = {}
    try:
        for name, file in zip(names, figure_files(runs.case, names)):
            rel = (out / file).relative_to(output.root) if not own else file
            paths[name] = output.save_figure(rel, makers[name](), dpi=dpi)
    except BaseException:
        if own:
            output.abort()
        raise
    if own:
        output.commit()
    return paths


def write_energy_figure(balance, out_dir, *, title="", dpi=90, output=None):
    """Draw the energy flow of one run (:func:`erectctl.analysis.plot_power_balance`)
    as ``out_dir/energy_flow.png`` and return the path.

    ``output``: stage it into this :class:`erectctl._io.OutputSet` (whose root
    holds ``out_dir``) instead of writing it at once (atomically).
    """
    from ..analysis.energy import plot_power_balance
    out = pathlib.Path(out_dir)
    fig = plot_power_balance(balance, title=title)
    if output is not None:
        return output.save_figure((out / ENERGY_FIGURE).relative_to(output.root), fig, dpi=dpi)
    check_output_dir(out, [ENERGY_FIGURE])
    return save_figure(fig, out / ENERGY_FIGURE, dpi=dpi)
