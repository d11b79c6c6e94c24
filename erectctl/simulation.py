"""Simulations of the erection mechanism with python-control.

This module holds the runs that go through :func:`control.input_output_response`
and the result objects they return:

* :func:`simulate_open_loop` and :class:`OpenLoopResult` -- the plant driven by
  constant pump commands from :func:`erectctl.rest_state`, with the key
  events of the erection (:class:`OpenLoopEvents`) and a summary figure;
* :func:`plant_atol` -- the per-state absolute tolerances used by the runs.

Open-loop block diagram (``disturbance=True``)::

                      +-----------+
                      |   dist    |  d(t) = amplitude sin(omega t) [N m]
                      +-----+-----+
                            | d
                            v
    u1 [V] (constant) +-----------+
    ----------------->|           |----> theta, theta_dot, xp1, xp2, ...
    u2 [V] (constant) |   plant   |----> P_Z1, P_F1, P_Z2, P_F2, F1, F2, ...
    ----------------->|           |----> sync_error, s1, s2, F_N1, F_N2
                      +-----------+

Examples
--------
>>> from erectctl.simulation import simulate_open_loop
>>> res = simulate_open_loop(t_final=2.0, n_points=21, disturbance=False)
>>> res.outputs["theta"].shape
(21,)
"""

import math
from dataclasses import dataclass, field

import numpy as np

from ._lazy import control
from .blocks import disturbance as _disturbance_block
from .blocks import plant as _plant_block
from .blocks import rest_state
from .dynamics import OUTPUT_NAMES, STATE_NAMES
from .parameters import Parameters

__all__ = ["simulate_open_loop", "OpenLoopResult", "OpenLoopEvents", "plant_atol",
           "EVENT_MARGIN", "simulate", "SimulationResult", "Metrics", "RESULT_SIGNALS",
           "ENGINES", "DT_OUT", "SETTLE", "closed_loop_problem", "ClosedLoopProblem"]

#: Distance before a stop at which a stage counts as having reached it [m].
EVENT_MARGIN = 1e-3

#: Absolute tolerance of each kind of plant state, keyed by its name without
#: the cylinder index (see :func:`plant_atol`).
_ATOL = {
    "theta": 1e-9,          # [rad]
    "theta_dot": 1e-8,      # [rad/s]
    "omega1": 1e-9,         # [rad]
    "omega1_dot": 1e-8,     # [rad/s]
    "omega2": 1e-9,         # [rad]
    "omega2_dot": 1e-8,     # [rad/s]
    "s": 1e-9,              # [m]
    "s_dot": 1e-8,          # [m/s]
    "P_Z": 0.1,             # [Pa]
    "P_F": 0.1,             # [Pa]
    "v0_base": 1e-8,        # [m/s]
    "v0_stage": 1e-8,       # [m/s]
    "v0_seat": 1e-8,        # [m/s]
    "v0_end": 1e-8,         # [m/s]
}

_RTOL = 1e-7


def plant_atol(state_names=STATE_NAMES):
    """Absolute integration tolerance of each plant state.

    The states span eleven decades (pressures ~1e6 Pa, twist angles ~1e-4 rad,
    contact penetrations ~1e-4 m), so one scalar ``atol`` is either too loose
    for the small states or wastes steps on the large ones.  The values are
    chosen so that the absolute error is negligible against what each state
    does in the model:

    * pressures ``P_Z``, ``P_F``: 0.1 [Pa].  They never fall below the
      anti-cavitation pressure (1e5 Pa), where ``rtol = 1e-7`` alone already
      gives 0.01 Pa; 0.1 Pa on the largest area (2.7e-2 m^2) is a force error
      of 3 mN against thrusts of 1e5 N.
    * positions ``s`` and angles ``theta``, ``omega1``, ``omega2``: 1e-9 [m]
      or [rad], well below the Hertz penetrations (1e-5..1e-3 m) and the
      twist (1e-5..1e-3 rad) that must be resolved.
    * rates ``s_dot``, ``theta_dot``, ``omega*_dot``: 1e-8 [m/s] or [rad/s].
    * impact-speed memories ``v0_*``: 1e-8 [m/s]; they are floored at
      ``collision.v0_min`` (0.1 m/s) where they act, so this is 1e-7
      relative, like ``rtol``.

    Parameters
    ----------
    state_names : sequence of str
        Names of the states, as in :data:`erectctl.STATE_NAMES`; a trailing
        cylinder index (``P_Z1``) is ignored.

    Returns
    -------
    ndarray
        One tolerance per state, in the units of the state.

    Raises
    ------
    ValueError
        If a state name has no tolerance.
    """
    atol = np.empty(len(state_names))
    for i, name in enumerate(state_names):
        key = name if name in _ATOL else name.rstrip("0123456789")
        if key not in _ATOL:
            raise ValueError(f"no absolute tolerance for state {name!r}; "
                             f"known: {', '.join(_ATOL)}")
        atol[i] = _ATOL[key]
    return atol


@dataclass(frozen=True)
class OpenLoopEvents:
    """Key instants of an open-loop erection.

    A stage "reaches" a stop when it comes within :data:`EVENT_MARGIN` of it;
    the instant is interpolated linearly between output samples.  Entries are
    NaN when the event does not happen within the simulated time.

    Attributes
    ----------
    stage_change_time : tuple of float
        Per cylinder, the first time [s] the first stage reaches its extended
        stop, ``s_k >= stroke1 - EVENT_MARGIN`` (the stage change).
    stage_change_angle : tuple of float
        Erection angle theta [rad] at those instants.
    in_position_time : tuple of float
        Per cylinder, the first time [s] the second stage reaches its extended
        stop, ``xp_k - s_k >= stroke2 - EVENT_MARGIN`` (load in position).
    in_position_angle : tuple of float
        Erection angle theta [rad] at those instants.
    max_pressure : float
        Largest chamber pressure of either cylinder [Pa] (absolute).
    max_pressure_time : float
        When it occurs [s].
    max_pressure_chamber : str
        Which output it is (``'P_Z1'``, ``'P_F1'``, ``'P_Z2'`` or ``'P_F2'``).
    """

    stage_change_time: tuple
    stage_change_angle: tuple
    in_position_time: tuple
    in_position_angle: tuple
    max_pressure: float
    max_pressure_time: float
    max_pressure_chamber: str

    @classmethod
    def from_outputs(cls, t, outputs, params):
        """Find the events in sampled plant outputs.

        Parameters
        ----------
        t : ndarray
            Sample times [s].
        outputs : dict of str to ndarray
            Plant outputs by name (:data:`erectctl.OUTPUT_NAMES`).
        params : Parameters
            The parameters of the run (for the strokes).
        """
        cyl = params.cylinder
        theta = outputs["theta"]
        stage_t, stage_a, pos_t, pos_a = [], [], [], []
        for k in (1, 2):
            s = outputs[f"s{k}"]
            q = outputs[f"xp{k}"] - s
            for signal, level, times, angles in (
                    (s, cyl.stroke1 - EVENT_MARGIN, stage_t, stage_a),
                    (q, cyl.stroke2 - EVENT_MARGIN, pos_t, pos_a)):
                tc = _first_crossing(t, signal, level)
                times.append(tc)
                angles.append(float(np.interp(tc, t, theta)) if math.isfinite(tc)
                              else math.nan)
        chambers = ("P_Z1", "P_F1", "P_Z2", "P_F2")
        peaks = [float(np.max(outputs[c])) for c in chambers]
        which = int(np.argmax(peaks))
        i_max = int(np.argmax(outputs[chambers[which]]))
        return cls(tuple(stage_t), tuple(stage_a), tuple(pos_t), tuple(pos_a),
                   peaks[which], float(t[i_max]), chambers[which])


def _first_crossing(t, signal, level):
    """First time [s] ``signal >= level``, linearly interpolated; NaN if never."""
    above = np.flatnonzero(signal >= level)
    if above.size == 0:
        return math.nan
    i = int(above[0])
    if i == 0:
        return float(t[0])
    y0, y1 = signal[i - 1], signal[i]
    return float(t[i - 1] + (level - y0) / (y1 - y0) * (t[i] - t[i - 1]))


@dataclass(frozen=True, eq=False)
class OpenLoopResult:
    """Response of the plant to constant pump commands.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times [s].
    outputs : dict of str to ndarray
        Each plant output of :data:`erectctl.OUTPUT_NAMES` sampled at ``t``
        (SI units: [rad], [rad/s], [m], [m/s], [Pa], [N], [N m]).
    states : ndarray, shape (N_STATES, n)
        The plant state at ``t``, one row per :data:`erectctl.STATE_NAMES`
        (python-control's layout: states by time).
    events : OpenLoopEvents
        Stage change, in-position instants and peak pressure.
    u1, u2 : float
        The pump commands [V].
    disturbance : bool
        Whether d(t) acted.
    params : Parameters
        The parameters of the run.
    """

    t: np.ndarray
    outputs: dict
    states: np.ndarray
    events: OpenLoopEvents
    u1: float
    u2: float
    disturbance: bool
    params: Parameters = field(repr=False)

    def to_pandas(self):
        """The outputs as a :class:`pandas.DataFrame` indexed by time [s]."""
        import pandas as pd
        return pd.DataFrame(self.outputs, index=pd.Index(self.t, name="time"))

    def plot(self, path=None):
        """Draw the open-loop response and mark its events.

        Six panels over the whole run -- erection angle [deg], erection rate
        [deg/s], chamber pressures [MPa], thrusts F1, F2 [kN], synchronization
        error x_p1 - x_p2 [mm] and inter-stage contact forces F_N1, F_N2 [kN]
        -- with the stage-change and in-position instants as labelled vertical
        lines, and two rows zooming +-1 s around the stage change and the
        in-position instant (contact forces, pressures, erection rate).

        Parameters
        ----------
        path : str or path-like, optional
            If given, the figure is saved there (format from the suffix).

        Returns
        -------
        matplotlib.figure.Figure
            Drawn with the Agg canvas; no display is needed.
        """
        fig = _open_loop_figure(self)
        if path is not None:
            fig.savefig(path, dpi=120)
        return fig


def simulate_open_loop(u1=4.0, u2=4.0, t_final=40.0, params=None, disturbance=True,
                       n_points=2001):
    """Simulate the plant from rest under constant pump commands.

    The plant :func:`erectctl.plant` starts from :func:`erectctl.rest_state`
    and is integrated by :func:`control.input_output_response` with LSODA
    (the stops make it stiff), ``rtol = 1e-7`` and the per-state ``atol`` of
    :func:`plant_atol`, sampled on a uniform grid.

    Parameters
    ----------
    u1, u2 : float
        Pump commands of cylinders 1 and 2 [V], held constant.
    t_final : float
        Duration [s].
    params : Parameters, optional
        Physical parameters; defaults to :class:`erectctl.Parameters`.
    disturbance : bool
        If True, the external moment d(t) of ``params.disturbance`` (the
        :func:`erectctl.disturbance` block, wired to ``plant.d``) acts;
        otherwise d = 0.
    n_points : int
        Number of samples on ``[0, t_final]``.

    Returns
    -------
    OpenLoopResult

    Raises
    ------
    ValueError
        For a non-finite command, a non-positive or non-finite ``t_final`` or
        fewer than two points.
    ParameterError
        If ``params`` is not a :class:`erectctl.Parameters`.
    RuntimeError
        If the integrator fails.

    Examples
    --------
    >>> res = simulate_open_loop(t_final=25.0)                  # doctest: +SKIP
    >>> round(math.degrees(res.events.stage_change_angle[0]))   # doctest: +SKIP
    51
    """
    for name, value in (("u1", u1), ("u2", u2)):
        if not math.isfinite(value):
            raise ValueError(f"{name} = {value!r} must be a finite pump command [V]")
    if not (math.isfinite(t_final) and t_final > 0.0):
        raise ValueError(f"t_final = {t_final!r} must be a positive duration [s]")
    if int(n_points) != n_points or n_points < 2:
        raise ValueError(f"n_points = {n_points!r} must be an integer >= 2")
    params = Parameters() if params is None else params
    plant = _plant_block(params)
    x0 = rest_state(params)
    T = np.linspace(0.0, float(t_final), int(n_points))
    if disturbance:
        dist = _disturbance_block(params)
        system = control.interconnect(
            [plant, dist], connections=[["plant.d", "dist.d"]],
            inplist=["plant.u1", "plant.u2"], inputs=["u1", "u2"],
            outlist=[f"plant.{name}" for name in OUTPUT_NAMES], outputs=list(OUTPUT_NAMES),
            name="open_loop")
        U = np.vstack([np.full_like(T, u1), np.full_like(T, u2)])
    else:
        system = plant
        U = np.vstack([np.full_like(T, u1), np.full_like(T, u2), np.zeros_like(T)])
    resp = control.input_output_response(
        system, T, U, x0, t_eval=T, solve_ivp_method="LSODA",
        solve_ivp_kwargs={"rtol": _RTOL, "atol": plant_atol()})
    outputs = {name: np.asarray(resp.outputs[i]) for i, name in enumerate(OUTPUT_NAMES)}
    t = np.asarray(resp.time)
    events = OpenLoopEvents.from_outputs(t, outputs, params)
    return OpenLoopResult(t=t, outputs=outputs, states=np.asarray(resp.states),
                          events=events, u1=float(u1), u2=float(u2),
                          disturbance=bool(disturbance), params=params)


# -- figure ---------------------------------------------------------------------

_MPA, _KN, _MM = 1e-6, 1e-3, 1e3
_ZOOM = 1.0   # half width of the stage-change zoom [s]


def _panels():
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


def _draw(ax, t, outputs, curves, mask=None):
    sel = slice(None) if mask is None else mask
    for name, scale, label in curves:
        ax.plot(t[sel], outputs[name][sel] * scale, label=label,
                color=_COLORS.get(name, "C0"), linewidth=1.0)
    if len(curves) > 1:
        ax.legend(loc="best", fontsize="small", ncol=2)
    ax.grid(True, alpha=0.3)


def _mark(ax, times, style):
    for tc in times:
        if math.isfinite(tc):
            ax.axvline(tc, **style)


def _open_loop_figure(res):
    """The summary figure of an :class:`OpenLoopResult` (Agg canvas)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ev, t, out = res.events, res.t, res.outputs
    fig = Figure(figsize=(13.0, 19.0), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(5, 1, height_ratios=[1.0, 1.0, 1.0, 1.1, 1.1])
    top = grid[0:3].subgridspec(3, 2)
    panels = _panels()
    axes = []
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
    return fig


# ---------------------------------------------------------------------------
# Closed-loop simulation: the paper's comparison (Section 4).
# ---------------------------------------------------------------------------

#: Absolute tolerances of the controller states [their units].
_CTRL_ATOL = {"rise_integral": 1e-8, "v0_end": 1e-8, "v0_base": 1e-8, "int_e1": 1e-9,
              "int_e2": 1e-9}
_W_ATOL = 1e-8
#: Typical magnitudes for the Jacobian increments of the compiled engine.
_TYP = {"theta": 1.0, "theta_dot": 0.1, "omega1": 1e-3, "omega1_dot": 1e-2,
        "omega2": 1e-3, "omega2_dot": 1e-2, "s": 1.0, "s_dot": 0.1, "P_Z": 1e7,
        "P_F": 1e7, "v0_base": 0.1, "v0_stage": 0.1, "v0_seat": 0.1, "v0_end": 0.1,
        "rise_integral": 1.0, "int_e1": 0.1, "int_e2": 0.1}
#: Default sampling interval of the recorded series [s].
DT_OUT = 5e-3
#: Time after the end of the reference that a run goes on for [s].
SETTLE = 2.0
#: Series every :class:`SimulationResult` holds, whatever the engine.
RESULT_SIGNALS = OUTPUT_NAMES + ("x1d", "dx1d", "u1", "u2", "F_t", "nn_thrust",
                                 "tracking_error")
ENGINES = ("compiled", "control")


@dataclass(frozen=True)
class Metrics:
    """M_e, mu and sigma of Eqs. 69-71 for one error signal.

    Attributes
    ----------
    Me : float
        Maximal absolute error.
    mu : float
        Mean absolute error.
    sigma : float
        Standard deviation of the absolute error about mu.
    unit : str
    """

    Me: float
    mu: float
    sigma: float
    unit: str

    @classmethod
    def of(cls, error, unit):
        """The metrics of the sampled ``error`` (already in ``unit``)."""
        a = np.abs(np.asarray(error, dtype=float))
        mu = float(np.mean(a))
        return cls(Me=float(np.max(a)), mu=mu, sigma=float(np.sqrt(np.mean((a - mu) ** 2))),
                   unit=unit)

    def as_dict(self):
        return {"Me": self.Me, "mu": self.mu, "sigma": self.sigma, "unit": self.unit}


@dataclass(frozen=True)
class SimulationResult:
    """A closed-loop run, the same type from both engines.

    Attributes
    ----------
    controller : str
    case : int
    engine : str
    t : ndarray
        Uniform time grid [s].
    signals : dict
        :data:`RESULT_SIGNALS` -> ndarray, SI units (``tracking_error`` =
        theta - x1d [rad], ``sync_error`` = x_p1 - x_p2 [m]; u1, u2 are the
        commanded values before the pumps' saturation).
    tracking, sync : Metrics
        Eqs. 69-71 of the tracking error [deg] and synchronisation error [mm]
        over the whole run.
    wall_s : float
        Wall time of the integration [s].
    n_rhs : int
        Right-hand-side evaluations.
    t_end : float
        End of the reference [s].
    """

    controller: str
    case: int
    engine: str
    t: np.ndarray
    signals: dict
    tracking: Metrics
    sync: Metrics
    wall_s: float
    n_rhs: int
    t_end: float
    states: np.ndarray = field(repr=False, default=None)

    def to_pandas(self):
        """The series as a :class:`pandas.DataFrame` indexed by time, like
        python-control's ``TimeResponseData.to_pandas``."""
        import pandas as pd
        data = {"time": self.t}
        data.update(self.signals)
        return pd.DataFrame(data).set_index("time")

    def summary(self):
        """A JSON-ready dict (the ``results`` entries of ``erectctl simulate --json``)."""
        return {"controller": self.controller, "engine": self.engine,
                "tracking": self.tracking.as_dict(), "sync": self.sync.as_dict(),
                "wall_s": self.wall_s, "n_rhs": self.n_rhs}


def _atol_for(state_names):
    plant_names = [n[len("plant_"):] if n.startswith("plant_") else n for n in state_names]
    out = np.empty(len(plant_names))
    for i, name in enumerate(plant_names):
        bare = name[len("ctrl_"):] if name.startswith("ctrl_") else name
        if bare in _CTRL_ATOL:
            out[i] = _CTRL_ATOL[bare]
        elif bare.startswith("W") and bare[1:].isdigit():
            out[i] = _W_ATOL
        else:
            out[i] = plant_atol([bare])[0]
    return out


def _typ_for(state_names):
    out = np.empty(len(state_names))
    for i, name in enumerate(state_names):
        bare = name.rstrip("0123456789") if name not in _TYP else name
        out[i] = _TYP.get(bare, 1.0)
    return out


def _result(kind, case, engine, t, signals, wall, n_rhs, t_end, states):
    signals = dict(signals)
    signals["tracking_error"] = signals["theta"] - signals["x1d"]
    return SimulationResult(
        controller=kind, case=case, engine=engine, t=t, signals=signals,
        tracking=Metrics.of(np.degrees(signals["tracking_error"]), "deg"),
        sync=Metrics.of(signals["sync_error"] * 1e3, "mm"), wall_s=wall, n_rhs=n_rhs,
        t_end=t_end, states=states)


def _check_run(kind, case):
    """Refuse an unknown controller or case before any work is done."""
    from .blocks import _check_name
    from .errors import ParameterError
    _check_name(kind)
    if case not in (1, 2):
        raise ParameterError(f"case = {case!r} is not one of [1, 2]")


def _loop_setup(kind, case, params, nominal, gains, centres):
    from .blocks import _controller_vector
    from .controllers import PIDGains, pid_vector
    from .nominal import nominal_parameters
    from .trajectory import TrajectorySpec, build_trajectory
    _check_run(kind, case)
    params = Parameters() if params is None else params
    nominal = nominal_parameters(params) if nominal is None else nominal
    traj = build_trajectory(TrajectorySpec.for_case(case, params))
    if kind == "PID-CC":
        cp = pid_vector(PIDGains() if gains is None else gains, nominal)
    else:
        cp = _controller_vector(kind, gains, nominal, centres)
    return params, nominal, traj, cp


def _controller_states(kind, cp):
    from .controllers import C_NN_N
    if kind == "PID-CC":
        return ["int_e1", "int_e2"]
    return ["rise_integral", "v0_end", "v0_base"] + [f"W{j + 1}" for j in range(int(cp[C_NN_N]))]


@dataclass(frozen=True)
class ClosedLoopProblem:
    """The fused closed loop of one run, ready for a compiled integrator.

    Attributes
    ----------
    x0 : ndarray
        Initial state: :func:`erectctl.rest_state` then zero controller states.
    p : ndarray
        Vector of :func:`erectctl.fused.pack_closed_loop`.
    names : list of str
        State names (plant, then controller).
    traj : erectctl.trajectory.Trajectory
    cp : ndarray
        Controller parameter vector.
    params, nominal : Parameters
    """

    x0: np.ndarray
    p: np.ndarray
    names: list
    traj: object
    cp: np.ndarray
    params: Parameters
    nominal: Parameters


def closed_loop_problem(kind, case=1, params=None, nominal=None, gains=None, centres=None,
                        disturbance=True):
    """Set up the fused closed loop of ``kind`` on ``case`` (see :func:`simulate`)."""
    from . import fused
    params, nominal, traj, cp = _loop_setup(kind, case, params, nominal, gains, centres)
    x_plant = rest_state(params)
    names = list(STATE_NAMES) + _controller_states(kind, cp)
    x0 = np.concatenate([x_plant, np.zeros(len(names) - len(STATE_NAMES))])
    code = fused.KIND_PID if kind == "PID-CC" else fused.KIND_MODEL_BASED
    p = fused.pack_closed_loop(code, params._packed, cp, traj.knots, traj.coeffs, x_plant[0],
                               traj.spec.theta_end, disturbance)
    return ClosedLoopProblem(x0=x0, p=p, names=names, traj=traj, cp=cp, params=params,
                             nominal=nominal)


def _simulate_compiled(kind, case, params, nominal, gains, centres, t_final, rtol, dt,
                       disturbance, solver):
    import time

    from . import fused
    from .errors import ParameterError
    from .integrators import METHODS, precompile, solve
    _check_run(kind, case)
    if solver not in METHODS:
        raise ParameterError(f"solver = {solver!r} is not a method of the compiled engine "
                             f"({', '.join(sorted(METHODS))}); scipy's methods go with "
                             f"engine='control'")
    # with a cold numba cache, compile the integrator on the other core
    # while this process compiles the model
    precompile(solver)
    prob = closed_loop_problem(kind, case, params, nominal, gains, centres, disturbance)
    x0, p, names, traj = prob.x0, prob.p, prob.names, prob.traj
    t_final = traj.duration + SETTLE if t_final is None else t_final
    t = np.arange(0.0, t_final + 0.5 * dt, dt)
    start = time.perf_counter()
    res = solve(fused.closed_loop_rhs, x0, p, t, method=solver, rtol=rtol,
                atol=_atol_for(names), typ=_typ_for(names))
    wall = time.perf_counter() - start
    if not res.success:
        raise RuntimeError(f"compiled integration of {kind}, case {case} failed: {res.message}")
    series = fused.closed_loop_series(t, res.x, p)
    cols = list(OUTPUT_NAMES) + list(fused.SIGNAL_NAMES)
    signals = {name: series[:, cols.index(name)].copy() for name in RESULT_SIGNALS
               if name != "tracking_error"}
    return _result(kind, case, "compiled", t, signals, wall, res.n_rhs, traj.duration, res.x)


def _simulate_control(kind, case, params, nominal, gains, centres, t_final, rtol, dt,
                      disturbance, solver):
    import time

    from .blocks import closed_loop, closed_loop_initial_state
    params, nominal, traj, _cp = _loop_setup(kind, case, params, nominal, gains, centres)
    sys = closed_loop(kind, case, params, nominal, gains, centres, disturbance_on=disturbance)
    x0 = closed_loop_initial_state(sys, params)
    t_final = traj.duration + SETTLE if t_final is None else t_final
    t = np.arange(0.0, t_final + 0.5 * dt, dt)
    calls = [0]
    base_rhs = sys._rhs

    def counted_rhs(tt, x, u):
        calls[0] += 1
        return base_rhs(tt, x, u)

    # input_output_response reports no evaluation count; count them on this
    # (private, freshly built) system instance.
    sys._rhs = counted_rhs
    start = time.perf_counter()
    resp = control.input_output_response(
        sys, t, 0, x0, solve_ivp_method=solver,
        solve_ivp_kwargs={"rtol": rtol, "atol": _atol_for(sys.state_labels)})
    wall = time.perf_counter() - start
    if not resp.success:
        raise RuntimeError(f"python-control integration of {kind}, case {case} failed: "
                           f"{resp.message}")
    out = {name: resp.outputs[i] for i, name in enumerate(resp.output_labels)}
    zeros = np.zeros_like(t)
    signals = {name: np.asarray(out.get(name, zeros), dtype=float) for name in RESULT_SIGNALS
               if name != "tracking_error"}
    return _result(kind, case, "control", t, signals, wall, calls[0], traj.duration,
                   np.asarray(resp.states).T)


def simulate(controller, case=1, engine="compiled", params=None, nominal=None, gains=None,
             centres=None, t_final=None, rtol=1e-6, dt=DT_OUT, disturbance=True, solver=None):
    """Simulate one controller on one erection case of Section 4.

    Parameters
    ----------
    controller : {"RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC"}
    case : {1, 2}
        Slow (1) or fast (2) erection.
    engine : {"compiled", "control"}
        ``"compiled"``: the fused closed loop (:mod:`erectctl.fused`)
        integrated by a compiled method of :mod:`erectctl.integrators`;
        ``"control"``: :func:`control.input_output_response` on
        :func:`erectctl.closed_loop` with a scipy solver.  Both use the same
        equation functions, ``rtol`` and per-state ``atol``.
    params : Parameters, optional
        True plant.
    nominal : Parameters, optional
        The controllers' model (default: the stated errors of
        :mod:`erectctl.nominal`).
    gains : Gains or PIDGains, optional
    centres : array_like, optional
        RBF centres (RISE-NN-TAS).
    t_final : float, optional
        Horizon [s]; default: end of the reference plus :data:`SETTLE`.
    rtol : float
        Relative tolerance.
    dt : float
        Sampling interval of the series and of the metrics [s].
    disturbance : bool
        Include d(t) = 5e4 sin t N m.
    solver : str, optional
        Integration method.  Compiled engine: ``"bdf"`` (default; variable-order
        NDF/BDF of Shampine & Reichelt, the algorithm of scipy's ``BDF``, with
        the Jacobian reused across steps), ``"dopri5"`` (Dormand & Prince 5(4))
        or ``"rodas4"`` (L-stable Rosenbrock), all with error control and
        dense output; control engine: a
        :func:`scipy.integrate.solve_ivp` method, default ``"LSODA"``
        (stiff-capable, switching between Adams and BDF).

    Returns
    -------
    SimulationResult
    """
    if engine not in ENGINES:
        from .errors import ParameterError
        raise ParameterError(f"engine = {engine!r} is not one of {list(ENGINES)}")
    if engine == "compiled":
        solver = "bdf" if solver is None else solver
        run = _simulate_compiled
    else:
        solver = "LSODA" if solver is None else solver
        run = _simulate_control
    return run(controller, case, params, nominal, gains, centres, t_final, rtol, dt,
               disturbance, solver)
