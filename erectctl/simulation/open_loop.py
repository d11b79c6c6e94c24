"""Open-loop runs of the plant with python-control.

:func:`simulate_open_loop` drives the plant with constant pump commands from
:func:`erectctl.rest_state` through :func:`control.input_output_response`
and returns an :class:`OpenLoopResult` with the key events of the erection
(:class:`OpenLoopEvents`).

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

Layer: simulation.  Imports the model, controllers and blocks layers.

Examples
--------
>>> from erectctl.simulation import simulate_open_loop
>>> res = simulate_open_loop(t_final=2.0, n_points=21, disturbance=False)
>>> res.outputs["theta"].shape
(21,)
"""

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import control
    import pandas as pd
    from matplotlib.figure import Figure
else:
    from .._lazy import control
from ..figures import open_loop_figure
from ..blocks import disturbance as _disturbance_block
from ..blocks import plant as _plant_block
from ..model.dynamics import OUTPUT_NAMES, STATE_NAMES
from ..model.equilibrium import rest_state
from ..model.parameters import Parameters, resolve_parameters
from .._validate import check_bool, check_duration, check_real
from .limits import T_FINAL_MAX, U_LIMIT, check_samples
from .diagnostics import RunEvent, RunWarning, diagnose
from .diagnostics import ok as _ok
from .tolerances import OPEN_LOOP_RTOL, plant_atol

__all__ = ["simulate_open_loop", "OpenLoopResult", "OpenLoopEvents", "EVENT_MARGIN",
           "first_crossing"]

#: Distance before a stop at which a stage counts as having reached it [m].
EVENT_MARGIN = 1e-3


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
    def from_outputs(cls, t: np.ndarray, outputs: Mapping[str, np.ndarray],
                     params: Parameters) -> "OpenLoopEvents":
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
        stage_t: list[float]
        stage_a: list[float]
        pos_t: list[float]
        pos_a: list[float]
        stage_t, stage_a, pos_t, pos_a = [], [], [], []
        for k in (1, 2):
            s = outputs[f"s{k}"]
            q = outputs[f"xp{k}"] - s
            for signal, level, times, angles in (
                    (s, cyl.stroke1 - EVENT_MARGIN, stage_t, stage_a),
                    (q, cyl.stroke2 - EVENT_MARGIN, pos_t, pos_a)):
                tc = first_crossing(t, signal, level)
                times.append(tc)
                angles.append(float(np.interp(tc, t, theta)) if math.isfinite(tc)
                              else math.nan)
        chambers = ("P_Z1", "P_F1", "P_Z2", "P_F2")
        peaks = [float(np.max(outputs[c])) for c in chambers]
        which = int(np.argmax(peaks))
        i_max = int(np.argmax(outputs[chambers[which]]))
        return cls(tuple(stage_t), tuple(stage_a), tuple(pos_t), tuple(pos_a),
                   peaks[which], float(t[i_max]), chambers[which])


def first_crossing(t, signal, level):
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
    diagnostics : tuple of RunEvent and RunWarning
        Lift-off, relief valve open, pumps saturated, pressure near
        cavitation, the load not lifting (not fatal: an open-loop run has no
        target), the integrator stopping early (fatal), in time order
        (:func:`erectctl.simulation.diagnostics.diagnose`).
    """

    t: np.ndarray
    outputs: dict[str, np.ndarray]
    states: np.ndarray
    events: OpenLoopEvents
    u1: float
    u2: float
    disturbance: bool
    params: Parameters = field(repr=False)
    diagnostics: tuple[RunEvent | RunWarning, ...] = ()

    @property
    def warnings(self) -> tuple[RunWarning, ...]:
        """The :class:`~erectctl.simulation.diagnostics.RunWarning` records of the run."""
        return tuple(r for r in self.diagnostics if isinstance(r, RunWarning))

    @property
    def ok(self) -> bool:
        """True if the run has no fatal warning (the integrator reached the end)."""
        return _ok(self.diagnostics)

    def to_pandas(self) -> "pd.DataFrame":
        """The outputs as a :class:`pandas.DataFrame` indexed by time [s]."""
        import pandas as pd
        return pd.DataFrame(self.outputs, index=pd.Index(self.t, name="time"))

    @property
    def time(self) -> np.ndarray:
        """The time grid [s] (python-control's name for ``t``)."""
        return self.t

    def to_time_response(self) -> "control.TimeResponseData":
        """The run as a :class:`control.TimeResponseData` (outputs and states by name)."""
        outputs = np.vstack([self.outputs[name] for name in OUTPUT_NAMES])
        return control.TimeResponseData(
            self.t, outputs, self.states, inputs=np.vstack([np.full_like(self.t, self.u1),
                                                            np.full_like(self.t, self.u2)]),
            output_labels=list(OUTPUT_NAMES), state_labels=list(STATE_NAMES),
            input_labels=["u1", "u2"], issiso=False, title="open loop")

    def plot(self, path: str | os.PathLike[str] | None = None) -> "Figure":
        """Draw the run and mark its events: :func:`erectctl.figures.open_loop_figure`.

        ``path`` (optional): where to save the figure (format from the
        suffix).  Returns the :class:`matplotlib.figure.Figure` (Agg canvas).
        """
        return open_loop_figure(self, path)



def simulate_open_loop(u1: float = 4.0, u2: float = 4.0, t_final: float = 40.0, *,
                       params: Parameters | None = None, disturbance: bool = True,
                       n_points: int = 2001) -> OpenLoopResult:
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
    ParameterError
        Before any work: a command that is not a finite number in
        [-:data:`~erectctl.simulation.limits.U_LIMIT`, U_LIMIT] V, a
        ``t_final`` outside (0, :data:`~erectctl.simulation.limits.T_FINAL_MAX`]
        s, ``n_points`` not an integer in [2,
        :data:`~erectctl.simulation.limits.N_SAMPLES_MAX`], ``params`` that is
        not a :class:`erectctl.Parameters`, or a ``disturbance`` that is not a
        bool.  (:class:`ParameterError` is a :class:`ValueError`.)

    Notes
    -----
    An integrator that stops early does not raise: the result holds the
    samples it reached and a fatal ``integration_failed`` warning
    (``result.ok`` is False).

    Examples
    --------
    >>> res = simulate_open_loop(t_final=25.0)                  # doctest: +SKIP
    >>> round(math.degrees(res.events.stage_change_angle[0]))   # doctest: +SKIP
    51
    """
    u1 = check_real("u1", u1, lo=-U_LIMIT, hi=U_LIMIT, unit="V")
    u2 = check_real("u2", u2, lo=-U_LIMIT, hi=U_LIMIT, unit="V")
    t_final = check_duration("t_final", t_final, T_FINAL_MAX)
    n_points = check_samples("n_points", n_points)
    params = resolve_parameters(params)
    disturbance = check_bool("disturbance", disturbance)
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
        system, T, U, x0, t_eval=T, solve_ivp_method="LSODA", ignore_errors=True,
        solve_ivp_kwargs={"rtol": OPEN_LOOP_RTOL, "atol": plant_atol()})
    outputs = {name: np.asarray(resp.outputs[i]) for i, name in enumerate(OUTPUT_NAMES)}
    t = np.asarray(resp.time)
    failure = None if resp.success else (float(t[-1]), f"{resp.message} (LSODA)")
    events = OpenLoopEvents.from_outputs(t, outputs, params)
    diagnostics = diagnose(t, outputs, params, (u1, u2), failure=failure)
    return OpenLoopResult(t=t, outputs=outputs, states=np.asarray(resp.states),
                          events=events, u1=float(u1), u2=float(u2),
                          disturbance=bool(disturbance), params=params,
                          diagnostics=diagnostics)


