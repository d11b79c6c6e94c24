"""Results of closed-loop runs: the series, the metrics of Eqs. 69-71 and the diagnostics.

Layer: simulation.  Imports the model layer and :mod:`.diagnostics`.
"""

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..model.dynamics import OUTPUT_NAMES
from .diagnostics import RunEvent, RunWarning, diagnose

if TYPE_CHECKING:
    import control
    import pandas as pd
from .diagnostics import ok as _ok

__all__ = ["Metrics", "SimulationResult", "RESULT_SIGNALS", "make_result"]

#: Series every :class:`SimulationResult` holds, whatever the engine.
RESULT_SIGNALS = OUTPUT_NAMES + ("x1d", "dx1d", "u1", "u2", "F_t", "nn_thrust",
                                 "tracking_error")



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
    def of(cls, error: ArrayLike, unit: str) -> "Metrics":
        """The metrics of the sampled ``error`` (already in ``unit``)."""
        a = np.abs(np.asarray(error, dtype=float))
        mu = float(np.mean(a))
        return cls(Me=float(np.max(a)), mu=mu, sigma=float(np.sqrt(np.mean((a - mu) ** 2))),
                   unit=unit)

    def as_dict(self) -> dict[str, float | str]:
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
    states : ndarray, shape (len(t), n_states)
        The state at ``t`` (plant, then controller).
    state_names : tuple of str
        Their names (controller states as the controller names them; the
        control engine prefixes ``plant_`` and ``ctrl_``, as python-control does).
    diagnostics : tuple of RunEvent and RunWarning
        What happened in the run and what went wrong, in time order
        (:func:`erectctl.simulation.diagnostics.diagnose`): lift-off and
        end angle, relief valve open, pumps saturated, pressure near
        cavitation, the load not lifting or not erecting, the integrator
        stopping early.
    """

    controller: str
    case: int
    engine: str
    t: np.ndarray
    signals: dict[str, np.ndarray]
    tracking: Metrics
    sync: Metrics
    wall_s: float
    n_rhs: int
    t_end: float
    states: np.ndarray | None = field(repr=False, default=None)
    state_names: tuple[str, ...] | None = field(repr=False, default=None)
    diagnostics: tuple[RunEvent | RunWarning, ...] = ()

    @property
    def warnings(self) -> tuple[RunWarning, ...]:
        """The :class:`~erectctl.simulation.diagnostics.RunWarning` records of the run."""
        return tuple(r for r in self.diagnostics if isinstance(r, RunWarning))

    @property
    def ok(self) -> bool:
        """True if the run has no fatal warning (the load lifted, erected when the run
        outlasted the reference, and the integrator reached the end)."""
        return _ok(self.diagnostics)

    def to_pandas(self) -> "pd.DataFrame":
        """The series as a :class:`pandas.DataFrame` indexed by time, like
        python-control's ``TimeResponseData.to_pandas``."""
        import pandas as pd
        data = {"time": self.t}
        data.update(self.signals)
        return pd.DataFrame(data).set_index("time")

    @property
    def time(self) -> np.ndarray:
        """The time grid [s] (python-control's name for ``t``)."""
        return self.t

    @property
    def output_labels(self) -> list[str]:
        """Names of the series, in the order of :meth:`to_time_response`'s outputs."""
        return list(self.signals)

    def to_time_response(self) -> "control.TimeResponseData":
        """The run as a :class:`control.TimeResponseData` (outputs by name, states if kept).

        Everything python-control does with a response (``plot``,
        ``to_pandas``, indexing by signal name) then applies.  States are
        python-control's layout, (states, time).
        """
        from .._lazy import control
        outputs = np.vstack([np.asarray(v, dtype=float) for v in self.signals.values()])
        states = None if self.states is None else np.asarray(self.states).T
        labels = None if states is None or self.state_names is None else list(self.state_names)
        return control.TimeResponseData(self.t, outputs, states,
                                        output_labels=self.output_labels,
                                        state_labels=labels, issiso=False,
                                        title=f"{self.controller}, case {self.case}")

    def summary(self) -> dict[str, object]:
        """A JSON-ready dict (the ``results`` entries of ``erectctl simulate --json``).

        ``ok``, ``events`` and ``warnings`` are the diagnostics
        (``RunEvent.as_dict``, ``RunWarning.as_dict``).
        """
        return {"controller": self.controller, "engine": self.engine, "ok": self.ok,
                "tracking": self.tracking.as_dict(), "sync": self.sync.as_dict(),
                "wall_s": self.wall_s, "n_rhs": self.n_rhs, "t_final": float(self.t[-1]),
                "events": [r.as_dict() for r in self.diagnostics
                           if not isinstance(r, RunWarning)],
                "warnings": [r.as_dict() for r in self.warnings]}


def make_result(*, kind, case, engine, t, signals, wall, n_rhs, t_end, states,
                state_names=None, params=None, theta_end=None, failure=None):
    """The :class:`SimulationResult` of a run; adds ``tracking_error``, the metrics and,
    given the true plant ``params``, the diagnostics.

    ``theta_end``: the reference's end angle [rad]; ``failure``: (time [s],
    message) if the integrator stopped early (the series then end there).
    """
    signals = dict(signals)
    signals["tracking_error"] = signals["theta"] - signals["x1d"]
    diagnostics = () if params is None else diagnose(
        t, signals, params, (signals["u1"], signals["u2"]), reference=signals["x1d"],
        t_end=t_end, theta_end=theta_end, failure=failure)
    return SimulationResult(
        controller=kind, case=case, engine=engine, t=t, signals=signals,
        tracking=Metrics.of(np.degrees(signals["tracking_error"]), "deg"),
        sync=Metrics.of(signals["sync_error"] * 1e3, "mm"), wall_s=wall, n_rhs=n_rhs,
        t_end=t_end, states=states,
        state_names=None if state_names is None else tuple(state_names),
        diagnostics=diagnostics)


