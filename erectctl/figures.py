"""Figures: matplotlib drawing of the package's results, apart from the numerics.

Every function takes results the numerical layers computed (an open-loop
run, a margins table, frequency responses, a feasibility map) and draws
them on an Agg canvas, so that no display is needed; none of them computes
a model quantity.  The public plotting entry points of the numerical layers
(:meth:`erectctl.simulation.OpenLoopResult.plot`,
:func:`erectctl.analysis.plot_margins`, :func:`erectctl.analysis.bode_by_angle`,
:func:`erectctl.analysis.plot_feasibility`) compute and then call these.

Figures given a ``path`` are saved with :func:`erectctl._io.save_figure`
(a temporary in the same directory renamed into place), so that an
interrupted save leaves the old file, never a truncated one.

Layer: adapters (beside :mod:`erectctl.blocks`).  Imports numpy, matplotlib
and the base layer's :mod:`erectctl._io` only; any layer from simulation up
may use it.
"""

import math
import os
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ._io import save_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["agg_figure", "NOTEBOOK_DPI", "open_loop_figure", "plot_margins", "bode_figure",
           "feasibility_figure", "energy_flow_figure", "sampled_margins_figure",
           "describing_function_figure"]


_FIGURE_CLASS = None
#: Resolution of the PNG a notebook shows [dpi].
NOTEBOOK_DPI = 90


def _figure_class() -> type:
    """A :class:`matplotlib.figure.Figure` that shows itself as a PNG in a notebook.

    The package's figures are not managed by pyplot, so Jupyter's inline
    backend does not display them; ``_repr_png_`` makes IPython (and any
    rich display) render them wherever they are the value of a cell.
    """
    global _FIGURE_CLASS
    if _FIGURE_CLASS is None:
        import io

        from matplotlib.figure import Figure

        class DisplayFigure(Figure):
            """A Figure on the Agg canvas that renders as PNG in IPython."""

            def _repr_png_(self) -> bytes:
                buf = io.BytesIO()
                self.savefig(buf, format="png", dpi=NOTEBOOK_DPI)
                return buf.getvalue()

        _FIGURE_CLASS = DisplayFigure
    return _FIGURE_CLASS


def agg_figure(**kwargs: Any) -> "Figure":
    """A :class:`matplotlib.figure.Figure` on the Agg canvas, constrained layout.

    Keyword arguments go to :class:`~matplotlib.figure.Figure` (e.g.
    ``figsize``).  No display is needed to draw or save it, and in a
    notebook it shows as an image when it is a cell's value.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    fig = _figure_class()(layout="constrained", **kwargs)
    FigureCanvasAgg(fig)
    return fig


# ---------------------------------------------------------------------------
# Open-loop run
# ---------------------------------------------------------------------------

_MPA, _KN, _MM = 1e-6, 1e-3, 1e3
_ZOOM = 1.0   # half width of the stage-change zoom [s]


def _panels() -> list[tuple[str, str, list[tuple[str, float, str]]]]:
    """(title, y label, [(output, scale, label)]) of each panel of the figure."""
    deg = math.degrees(1.0)
    return [
        ("Erection angle", "theta [deg]", [("theta", deg, "theta")]),
        ("Erection rate", "dtheta/dt [deg/s]", [("theta_dot", deg, "dtheta/dt")]),
        ("Chamber pressures (absolute)", "pressure [MPa]",
         [("P_Z1", _MPA, "P_Z1"), ("P_F1", _MPA, "P_F1"),
          ("P_Z2", _MPA, "P_Z2"), ("P_F2", _MPA, "P_F2")]),
        ("Cylinder thrusts", "thrust [kN]", [("F1", _KN, "F1"), ("F2", _KN, "F2")]),
        ("Synchronization error", "x_p1 - x_p2 [mm]", [("sync_error", _MM, "x_p1 - x_p2")]),
        ("Inter-stage contact forces", "contact force [kN]",
         [("F_N1", _KN, "F_N1"), ("F_N2", _KN, "F_N2")]),
    ]


_COLORS = {"P_Z1": "C0", "P_F1": "C1", "P_Z2": "C2", "P_F2": "C3",
           "F1": "C0", "F2": "C2", "F_N1": "C0", "F_N2": "C2"}
_STAGE_STYLE = dict(color="crimson", linestyle="--", linewidth=1.0)
_POSITION_STYLE = dict(color="darkviolet", linestyle=":", linewidth=1.3)


def _draw(ax: Any, t: np.ndarray, outputs: Mapping[str, np.ndarray],
          curves: list[tuple[str, float, str]], mask: np.ndarray | None = None) -> None:
    sel = slice(None) if mask is None else mask
    for name, scale, label in curves:
        ax.plot(t[sel], outputs[name][sel] * scale, label=label,
                color=_COLORS.get(name, "C0"), linewidth=1.0)
    if len(curves) > 1:
        ax.legend(loc="best", fontsize="small", ncol=2)
    ax.grid(True, alpha=0.3)


def _mark(ax: Any, times: Sequence[float], style: Mapping[str, Any]) -> None:
    for tc in times:
        if math.isfinite(tc):
            ax.axvline(tc, **style)


def open_loop_figure(res: Any, path: str | os.PathLike[str] | None = None) -> "Figure":
    """The summary figure of an open-loop run (:class:`erectctl.simulation.OpenLoopResult`).

    Six panels over the whole run -- erection angle [deg], erection rate
    [deg/s], chamber pressures [MPa], thrusts F1, F2 [kN], synchronization
    error x_p1 - x_p2 [mm] and inter-stage contact forces F_N1, F_N2 [kN]
    -- with the stage-change and in-position instants as labelled vertical
    lines, and two rows zooming +-1 s around the stage change and the
    in-position instant (contact forces, pressures, erection rate).

    Parameters
    ----------
    res : OpenLoopResult
    path : str or path-like, optional
        If given, the figure is saved there (format from the suffix).

    Returns
    -------
    matplotlib.figure.Figure
        Drawn on the Agg canvas; no display is needed.
    """
    ev, t, out = res.events, res.t, res.outputs
    fig = agg_figure(figsize=(13.0, 19.0))
    grid = fig.add_gridspec(5, 1, height_ratios=[1.0, 1.0, 1.0, 1.1, 1.1])
    top = grid[0:3].subgridspec(3, 2)
    panels = _panels()
    axes: list[Any] = []
    for i, (title, ylabel, curves) in enumerate(panels):
        ax = fig.add_subplot(top[i // 2, i % 2], sharex=axes[0] if axes else None)
        _draw(ax, t, out, curves)
        _mark(ax, ev.stage_change_time, _STAGE_STYLE)
        _mark(ax, ev.in_position_time, _POSITION_STYLE)
        ax.set_title(title)
        ax.set_ylabel(ylabel)
        if i >= 4:
            ax.set_xlabel("time [s]")
        axes.append(ax)
    ax0 = axes[0]
    ax0.set_xlim(t[0], t[-1])
    for times, angles, what, style, dy in (
            (ev.stage_change_time, ev.stage_change_angle, "stage change", _STAGE_STYLE, 0.30),
            (ev.in_position_time, ev.in_position_angle, "in position", _POSITION_STYLE, 0.10)):
        if math.isfinite(times[0]):
            ax0.annotate(f"{what}\nt = {times[0]:.2f} s\ntheta = {math.degrees(angles[0]):.1f} deg",
                         xy=(times[0], math.degrees(angles[0])), xycoords="data",
                         xytext=(-8, 0), textcoords="offset points", ha="right",
                         va="center" if dy > 0.2 else "top", fontsize="small",
                         color=style["color"],
                         arrowprops=dict(arrowstyle="-", color=style["color"], lw=0.5))
    if math.isfinite(ev.max_pressure_time):
        axes[2].text(0.98, 0.84, f"max {ev.max_pressure_chamber}: "
                     f"{ev.max_pressure * _MPA:.2f} MPa ({ev.max_pressure_time:.1f} s)",
                     transform=axes[2].transAxes, ha="right", va="top", fontsize="small")

    zoom = [panels[5], panels[2], panels[1]]
    for row, (what, times, style) in enumerate((
            ("stage change", ev.stage_change_time, _STAGE_STYLE),
            ("in position", ev.in_position_time, _POSITION_STYLE))):
        cells = grid[3 + row].subgridspec(1, len(zoom))
        tc = next((x for x in times if math.isfinite(x)), math.nan)
        if not math.isfinite(tc):
            ax = fig.add_subplot(cells[0, :])
            ax.set_axis_off()
            ax.text(0.5, 0.5, f"{what}: not reached within {t[-1]:g} s", ha="center",
                    va="center", transform=ax.transAxes)
            continue
        mask = (t >= tc - _ZOOM) & (t <= tc + _ZOOM)
        for j, (title, ylabel, curves) in enumerate(zoom):
            ax = fig.add_subplot(cells[0, j])
            _draw(ax, t, out, curves, mask)
            _mark(ax, times, style)
            ax.set_xlim(tc - _ZOOM, tc + _ZOOM)
            ax.set_title(f"{title}\n{what} at {tc:.2f} s, +-{_ZOOM:g} s", fontsize="medium")
            ax.set_ylabel(ylabel)
            ax.set_xlabel("time [s]")

    dist = res.params.disturbance
    d_text = (f"d(t) = {dist.amplitude:g} sin({dist.omega:g} t) N m" if res.disturbance
              else "d = 0")
    fig.suptitle(f"Open-loop erection from rest: u1 = {res.u1:g} V, u2 = {res.u2:g} V, "
                 f"{d_text}\n(dashed: stage change, dotted: in position)")
    if path is not None:
        save_figure(fig, path, dpi=120)
    return fig


# ---------------------------------------------------------------------------
# Margins and Bode diagrams by erection angle
# ---------------------------------------------------------------------------

def _rows_of(table: Any) -> list[dict[str, Any]]:
    if hasattr(table, "to_dict"):
        return table.to_dict("records")
    return list(table)


_LOOP_STYLE = {"u1": dict(color="C0", marker="o"), "u2": dict(color="C1", marker="s"),
               "common": dict(color="C2", marker="^"),
               "differential": dict(color="C3", marker="v")}


def plot_margins(table: Any, path: str | os.PathLike[str] | None = None) -> "Figure":
    """Draw a margins table (:func:`erectctl.analysis.margins_table`) against the erection angle.

    Four panels: disk margin alpha [-], classical phase margin [deg],
    disk-based phase margin [deg] and gain-crossover frequency [rad/s], one
    line per loop; points where the closed loop is unstable are drawn
    hollow.

    Parameters
    ----------
    table : pandas.DataFrame or list of dict
        The output of :func:`erectctl.analysis.margins_table`.
    path : str or path-like, optional
        If given, the figure is saved there (format from the suffix).

    Returns
    -------
    matplotlib.figure.Figure
        Drawn on the Agg canvas; no display is needed.
    """
    rows = _rows_of(table)
    if not rows:
        raise ValueError("plot_margins needs a non-empty margins table")
    fig = agg_figure(figsize=(11.0, 7.5))
    axes = fig.subplots(2, 2, sharex=True)
    panels = (("disk_margin", "disk margin alpha [-]", False),
              ("phase_margin_deg", "phase margin [deg]", False),
              ("disk_phase_margin_deg", "disk-based phase margin [deg]", False),
              ("gain_crossover", "gain crossover [rad/s]", True))
    loops = [lp for lp in _LOOP_STYLE if any(r["loop"] == lp for r in rows)]
    for ax, (key, label, log) in zip(axes.flat, panels):
        for lp in loops:
            sel = sorted((r for r in rows if r["loop"] == lp), key=lambda r: r["angle_deg"])
            ang = np.array([r["angle_deg"] for r in sel])
            val = np.array([r[key] for r in sel], dtype=float)
            ok = np.array([bool(r["closed_loop_stable"]) for r in sel])
            style = _LOOP_STYLE.get(lp, {})
            ax.plot(ang, np.where(np.isfinite(val), val, np.nan), label=lp, **style)
            if np.any(~ok):
                ax.plot(ang[~ok], val[~ok], linestyle="none", marker=style.get("marker", "o"),
                        markerfacecolor="white", color=style.get("color"))
        if log:
            ax.set_yscale("log")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("erection angle theta0 [deg]")
    axes[0, 0].legend(title="loop broken at", fontsize="small")
    fig.suptitle(f"Loop-at-a-time margins of {rows[0]['controller']} at holds "
                 f"(loop broken at the plant input)")
    if path is not None:
        save_figure(fig, path, dpi=120)
    return fig


def _sampled_margins_by_angle(rows: Sequence[Mapping[str, Any]]
                              ) -> tuple[list[float], np.ndarray, np.ndarray, np.ndarray]:
    """(angles, smallest alpha, common-mode PM, closed loop stable) of one controller's rows."""
    angles = sorted({r["angle_deg"] for r in rows})
    at = {a: [r for r in rows if r["angle_deg"] == a] for a in angles}
    alpha = np.array([min(r["disk_margin"] for r in at[a]) for a in angles])
    pm = np.array([next((r["phase_margin_deg"] for r in at[a] if r["loop"] == "common"),
                        math.nan) for a in angles], dtype=float)
    ok = np.array([all(bool(r["closed_loop_stable"]) for r in at[a]) for a in angles])
    return angles, alpha, pm, ok


def _plot_sampled_case(row: Sequence[Any], rows: Sequence[Mapping[str, Any]], label: str,
                       i: int) -> None:
    """One case's lines (hollow markers where unstable) on a controller's two panels."""
    angles, alpha, pm, ok = _sampled_margins_by_angle(rows)
    style = dict(color=f"C{i}", marker="osd^v"[i % 5])
    for ax, val in zip(row, (alpha, pm)):
        ax.plot(angles, np.where(np.isfinite(val), val, np.nan), label=label, **style)
        if np.any(~ok):
            ax.plot(np.array(angles)[~ok], val[~ok], linestyle="none",
                    marker=style["marker"], markerfacecolor="white",
                    color=style["color"])


def sampled_margins_figure(cases: Mapping[str, Any],
                           path: str | os.PathLike[str] | None = None) -> "Figure":
    """Margins of continuous and sampled loops against the erection angle.

    One row of two panels per controller: the smallest disk margin alpha
    over the four loops [-] and the common-mode phase margin [deg], one line
    per case (e.g. continuous, 1 kHz, 500 Hz); hollow markers where the
    closed loop is unstable.

    Parameters
    ----------
    cases : dict
        Label -> margins rows (:func:`erectctl.analysis.margins_table` or
        :func:`erectctl.analysis.discrete_margins_table` of one sample
        time), any number of controllers.
    path : str or path-like, optional
        If given, the figure is saved there.

    Returns
    -------
    matplotlib.figure.Figure
    """
    cases = {label: _rows_of(rows) for label, rows in cases.items()}
    names = list(dict.fromkeys(r["controller"] for rows in cases.values() for r in rows))
    if not names:
        raise ValueError("sampled_margins_figure needs non-empty margins tables")
    fig = agg_figure(figsize=(11.0, 2.9 * len(names) + 0.6))
    axes = np.atleast_2d(fig.subplots(len(names), 2, sharex=True, squeeze=False))
    for row, name in zip(axes, names):
        for i, (label, rows) in enumerate(cases.items()):
            _plot_sampled_case(row, [r for r in rows if r["controller"] == name], label, i)
        row[0].set_ylabel(f"{name}\nsmallest alpha [-]")
        row[1].set_ylabel("common-mode PM [deg]")
        for ax in row:
            ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("erection angle theta0 [deg]")
    axes[0, 0].legend(fontsize="small")
    fig.suptitle("Continuous and sampled-data loops: smallest disk margin and common-mode "
                 "phase margin")
    if path is not None:
        save_figure(fig, path, dpi=120)
    return fig


def bode_figure(data: Any, path: str | os.PathLike[str] | None = None) -> "Figure":
    """Bode diagrams by erection angle from :func:`erectctl.analysis.bode_data`.

    One column per panel of ``data`` (magnitude [dB] above, phase [deg]
    below), one colour per erection angle; for loop transfer functions the
    0 dB and -180 deg lines are drawn.

    Parameters
    ----------
    data : erectctl.analysis.BodeData
    path : str or path-like, optional
        If given, the figure is saved there.

    Returns
    -------
    matplotlib.figure.Figure
    """
    omega, panels, controller = data.omega, data.panels, data.controller
    fig = agg_figure(figsize=(5.5 * len(panels), 7.0))
    axes = np.atleast_2d(fig.subplots(2, len(panels), sharex=True, squeeze=False))
    colors = [f"C{i % 10}" for i in range(len(data.angles))]
    for deg, color, curves in zip(data.angles, colors, data.curves):
        for j, h in enumerate(curves):
            axes[0, j].semilogx(omega, 20.0 * np.log10(np.abs(h)), color=color,
                                label=f"{float(deg):g} deg")
            axes[1, j].semilogx(omega, np.degrees(np.unwrap(np.angle(h))), color=color)
    for j, title in enumerate(panels):
        axes[0, j].set_title(title)
        axes[0, j].set_ylabel("magnitude [dB]")
        axes[1, j].set_ylabel("phase [deg]")
        axes[1, j].set_xlabel("frequency [rad/s]")
        for ax in axes[:, j]:
            ax.grid(True, which="both", alpha=0.3)
        if controller is not None:
            axes[0, j].axhline(0.0, color="k", lw=0.6)
            axes[1, j].axhline(-180.0, color="k", lw=0.6)
    axes[0, 0].legend(title="hold at", fontsize="small")
    what = "plant alone" if controller is None else f"{controller}, loop broken at u"
    fig.suptitle(f"Bode diagrams by erection angle ({what})")
    if path is not None:
        save_figure(fig, path, dpi=120)
    return fig


# ---------------------------------------------------------------------------
# Feasibility of Lambda
# ---------------------------------------------------------------------------

def feasibility_figure(X: np.ndarray, Y: np.ndarray, kappa: np.ndarray, *, gain_x: str,
                       gain_y: str, fixed: Mapping[str, float], kappa_fixed: float,
                       path: str | os.PathLike[str] | None = None) -> "Figure":
    """Figure of where Lambda of Eq. 60 is positive definite over two gains.

    Filled contours of kappa_min(Lambda) [1/s], the boundary kappa_min = 0
    as a thick line, the infeasible region hatched, and the chosen gains
    marked.

    Parameters
    ----------
    X, Y, kappa : ndarray
        The grids and kappa_min of :func:`erectctl.analysis.feasibility_map`.
    gain_x, gain_y : str
        Names of the two gains on the axes.
    fixed : dict
        All gains of the marked point [1/s].
    kappa_fixed : float
        kappa_min at the marked point [1/s].
    path : str or path-like, optional
        If given, the figure is saved there.

    Returns
    -------
    matplotlib.figure.Figure
    """
    kap = kappa
    fig = agg_figure(figsize=(7.0, 5.5))
    ax = fig.subplots()
    lim = float(np.max(np.abs(kap)))
    cs = ax.contourf(X, Y, kap, levels=np.linspace(-lim, lim, 41), cmap="RdBu")
    fig.colorbar(cs, ax=ax, label="kappa_min(Lambda) [1/s]")
    if np.any(kap > 0) and np.any(kap <= 0):
        ax.contour(X, Y, kap, levels=[0.0], colors="k", linewidths=2.0)
        ax.contourf(X, Y, kap, levels=[kap.min() - 1.0, 0.0], colors="none", hatches=["//"])
    ax.plot(fixed[gain_x], fixed[gain_y], marker="*", markersize=14, color="gold",
            markeredgecolor="k", linestyle="none",
            label=f"chosen gains: kappa_min = {kappa_fixed:.3g}")
    ax.set_xlabel(f"{gain_x} [1/s]")
    ax.set_ylabel(f"{gain_y} [1/s]")
    others = ", ".join(f"{g} = {fixed[g]:g}" for g in fixed if g not in (gain_x, gain_y))
    ax.set_title(f"Lambda of Eq. 60 positive definite (unhatched)\n{others}")
    ax.legend(loc="upper left", fontsize="small")
    if path is not None:
        save_figure(fig, path, dpi=120)
    return fig


# ---------------------------------------------------------------------------
# Energy flow of a run (power audit)
# ---------------------------------------------------------------------------

def energy_flow_figure(t: np.ndarray, grouped: Mapping[str, np.ndarray], stored: np.ndarray, *,
                       pump_work: float, residual: float,
                       path: str | os.PathLike[str] | None = None, title: str = "") -> "Figure":
    """Energy flow of a run: cumulative work of each group of elements and the
    stored energy (top), the work of each group over the run (bottom).

    Parameters
    ----------
    t : ndarray
        Times [s].
    grouped : dict
        {group: cumulative work [J] along t}
        (:meth:`erectctl.analysis.energy.PowerBalance.grouped`).
    stored : ndarray
        E(t) - E(0) [J].
    pump_work : float
        Work of the main pumps [J] (for the residual's label).
    residual : float
        Largest |E(t) - E(0) - integrated power| / pump_work [-].
    path : str or path-like, optional
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = agg_figure(figsize=(9.0, 8.0))
    ax, bx = fig.subplots(2, 1)
    totals = {}
    for name, w in grouped.items():
        w = np.asarray(w, dtype=float)
        totals[name] = float(w[-1])
        if np.max(np.abs(w)) > 1e-3 * pump_work:
            ax.plot(t, w * 1e-3, label=name)
    ax.plot(t, np.asarray(stored) * 1e-3, "k", lw=2, label="stored energy E(t) - E(0)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("work [kJ]")
    ax.grid(True)
    ax.legend(fontsize=7)
    ax.set_title(title or "energy flow")
    names = [n for n in totals if abs(totals[n]) > 0.0]
    bx.barh(names, [totals[n] * 1e-3 for n in names],
            color=["tab:green" if totals[n] > 0 else "tab:red" for n in names])
    bx.axvline(0, color="k", lw=0.5)
    bx.set_xlabel(f"work over the run [kJ] (balance residual {100 * residual:.2g} % of the "
                  f"{pump_work * 1e-3:.0f} kJ of pump work)")
    bx.tick_params(axis="y", labelsize=7)
    if path is not None:
        save_figure(fig, path, dpi=90)
    return fig


# ---------------------------------------------------------------------------
# Describing function: H(jw) against -1/N(A)
# ---------------------------------------------------------------------------

def describing_function_figure(panels: Mapping[str, Mapping[str, Any]],
                               path: str | os.PathLike[str] | None = None) -> "Figure":
    """The harmonic balance drawn: the linear part H(jw) and the locus -1/N(A).

    One panel per locus of :func:`erectctl.analysis.describing_locus`: H(jw)
    on the complex plane, zoomed on its crossings of the negative real axis,
    -1/N(A) on that axis (N is real for a single-valued nonlinearity), and
    each predicted limit cycle marked where they meet (filled: stable by
    Loeb's criterion; hollow: unstable).

    Parameters
    ----------
    panels : dict
        Title -> locus (the dict :func:`erectctl.analysis.describing_locus` returns).
    path : str or path-like, optional
        If given, the figure is saved there.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not panels:
        raise ValueError("describing_function_figure needs at least one locus")
    fig = agg_figure(figsize=(5.6 * len(panels), 4.8))
    axes = np.atleast_1d(fig.subplots(1, len(panels), squeeze=False)[0])
    for ax, (title, loc) in zip(axes, panels.items()):
        h, w = loc["H"], loc["omega"]
        inv = loc["minus_inverse_N"]
        finite = np.isfinite(inv)
        cross = [complex(np.interp(c.frequency, w, h.real), 0.0) for c in loc["cycles"]]
        # zoom on the crossings of the negative real axis (else on the whole of H)
        neg = np.flatnonzero((np.sign(h.imag[:-1]) != np.sign(h.imag[1:])) & (h.real[:-1] < 0))
        ref = max([abs(z) for z in cross] + [abs(float(h.real[k])) for k in neg] + [0.0])
        ref = ref if ref > 0.0 else float(np.max(np.abs(h)))
        ax.plot(h.real, h.imag, color="C0", label="H(jw), w > 0")
        ax.plot(h.real, -h.imag, color="C0", linestyle=":", linewidth=0.8)
        if np.any(finite):
            ax.plot(inv[finite], np.zeros(np.count_nonzero(finite)), color="C3", linewidth=3.0,
                    alpha=0.6, label="-1/N(A)")
        unit = "rad/s" if loc["nonlinearity"] == "coulomb" else "V"
        for i, (c, z) in enumerate(zip(loc["cycles"], cross)):
            ax.plot(z.real, 0.0, marker="o", markersize=11 - 4 * (i % 2), color="k",
                    markerfacecolor="k" if c.stable else "white", linestyle="none",
                    label=(f"{c.frequency_hz:.4g} Hz, A = {c.amplitude:.3g} {unit}, "
                           f"{'stable' if c.stable else 'unstable'}"))
        ax.set_xlim(-2.5 * ref, 1.0 * ref)
        ax.set_ylim(-1.75 * ref, 1.75 * ref)
        ax.axhline(0.0, color="k", linewidth=0.5)
        ax.axvline(0.0, color="k", linewidth=0.5)
        ax.set_title(title, fontsize="medium")
        what = "[(rad/s)/(N m)]" if loc["nonlinearity"] == "coulomb" else "[-]"
        ax.set_xlabel(f"Re H {what}")
        ax.set_ylabel(f"Im H {what}")
        ax.ticklabel_format(style="sci", scilimits=(-2, 3))
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small", loc="upper left")
    fig.suptitle("Harmonic balance 1 + N(A) H(jw) = 0: H(jw) against -1/N(A)")
    if path is not None:
        save_figure(fig, path, dpi=120)
    return fig
