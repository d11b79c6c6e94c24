"""Runs of the paper's comparison and the quantities its report reads off them.

:func:`run_case` runs the controllers on an erection case with
:func:`erectctl.simulate` (:class:`CaseRuns`); :func:`event_times`,
:func:`transient_ratios`, :func:`lumped_uncertainty`,
:func:`rise_integral_thrust` and :func:`nn_correlation` measure the runs.
The paper's Tables 2-5 and the thresholds of the report's checks are
defined here.

Layer: reports.  Imports the simulation and analysis layers.
"""

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..analysis.uncertainty import residual_series, run_states
from ..controllers.gainfile import GainSet
from ..errors import ParameterError
from ..controllers.gains import CONTROLLER_NAMES, Gains, PIDGains
from ..controllers.nn import RBFNetwork
from ..controllers.nominal import nominal_inertia, resolve_models
from ..controllers.protocol import Controller
from ..model.parameters import Parameters, resolve_parameters
from ..model.sensors import Sensors
from ..simulation import OpenLoopEvents, SimulationResult, simulate
from .tables import PAPER_TABLE_NUMBERS, PAPER_TABLES

__all__ = [
    "PAPER_TABLES", "PAPER_TABLE_NUMBERS", "PAPER_FIGURES", "FIGURE_NAMES",
    "TRANSIENT_WINDOW", "TRANSIENT_FACTOR", "NN_SKIP", "NN_CORRELATION_MIN",
    "SATURATION_WINDOW", "CaseRuns", "Events",
    "Transient", "run_case", "event_times",
    "transient_ratios", "lumped_uncertainty", "rise_integral_thrust", "nn_correlation",
    "TAS_CONTROLLERS", "window_mask", "correlation", "rms", "paper_figure_ref",
]

#: Names of the figures :func:`write_figures` draws (files ``case<n>_<name>.png``).
FIGURE_NAMES = ("tracking", "tracking_errors", "sync_errors", "nn_estimate", "inputs")

#: The paper's figure for each case and figure name (case 2 has no Figures 13-14).
PAPER_FIGURES = {1: {"tracking": 10, "tracking_errors": 11, "sync_errors": 12,
                     "nn_estimate": 13, "inputs": 14},
                 2: {"tracking": 15, "tracking_errors": 16, "sync_errors": 17}}

#: Half width of the window around an event instant [s].
TRANSIENT_WINDOW = 1.0
#: Transient ratio from which a transient counts as visible [-].
TRANSIENT_FACTOR = 5.0
#: Start of the interval over which the network fit is measured [s].
NN_SKIP = 2.0
#: Correlation from which the network estimate counts as following [-].
NN_CORRELATION_MIN = 0.7
#: Half width of the window around the largest synchronisation error in which
#: the pump commands are inspected by :func:`discussion` [s].
SATURATION_WINDOW = 0.5


#: The controllers with the paper's tracking-and-synchronisation allocation.
TAS_CONTROLLERS = ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS")


def window_mask(t, centre, half):
    """Samples of ``t`` within ``half`` of ``centre`` [s] (boolean array)."""
    return np.abs(t - centre) <= half


def correlation(a, b):
    """Pearson's r of two series; NaN if fewer than three samples or one is constant."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.size < 3 or np.std(a) == 0.0 or np.std(b) == 0.0:
        return math.nan
    return float(np.corrcoef(a, b)[0, 1])


def rms(x):
    """Root mean square of ``x``; NaN for an empty series."""
    return float(np.sqrt(np.mean(np.square(x)))) if np.size(x) else math.nan




# ---------------------------------------------------------------------------
# Runs
# ---------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class CaseRuns:
    """The runs of one erection case and the models they used.

    Attributes
    ----------
    case : int
        Erection case of Section 4 (1 slow, 2 fast).
    results : dict
        Controller name -> :class:`erectctl.SimulationResult`, in run order.
    params : Parameters
        The true plant of the runs.
    nominal : Parameters
        The controllers' nominal model.
    engine : str
        ``"compiled"`` or ``"control"``.
    gains : GainSet or None
        The gains of the runs (None: the paper's).
    sampling : dict or None
        ``{"sample_time", "delay", "sensors"}`` of sampled-data runs
        ([s], [s], :class:`erectctl.Sensors`); None: continuous controllers.
    """

    case: int
    results: dict[str, SimulationResult]
    params: Parameters
    nominal: Parameters
    engine: str
    gains: GainSet | None = None
    sampling: dict[str, Any] | None = None


def run_case(case: int, controllers: Sequence[str | Controller] = CONTROLLER_NAMES, *,
             params: Parameters | None = None, nominal: Parameters | None = None,
             engine: str = "compiled", t_final: float | None = None,
             progress: Callable[[str], None] | None = None,
             gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
             centres: RBFNetwork | ArrayLike | None = None, sample_time: float | None = None,
             delay: float = 0.0, sensors: Sensors | None = None) -> CaseRuns:
    """Simulate controllers on one erection case.

    Parameters
    ----------
    case : {1, 2}
    controllers : sequence of str or Controller
        Names from :data:`erectctl.CONTROLLER_NAMES`, or a user's
        :class:`erectctl.Controller` (run with its own parameters: ``gains``
        and ``centres`` are for the paper's; results under its name).
    params : Parameters, optional
        True plant (default: :class:`erectctl.Parameters`).
    nominal : Parameters, optional
        The controllers' model (default:
        :func:`erectctl.nominal_parameters` of ``params``, as in
        :func:`erectctl.simulate`).
    engine : {"compiled", "control"}
    t_final : float, optional
        Horizon [s] (default: end of the reference plus
        :data:`erectctl.simulation.SETTLE`).
    progress : callable, optional
        Called with one line of text when each run starts and finishes.
    gains : GainSet, optional
        Gains of every controller (:class:`erectctl.GainSet`, e.g. from a gain
        file); default: the paper's.
    centres : RBFNetwork or array_like, optional
        RISE-NN-TAS's hidden layer (default the paper's; see
        :func:`erectctl.analysis.network.network_choice`).
    sample_time, delay, sensors : optional
        Run the controllers sampled every ``sample_time`` [s] with a
        computation delay ``delay`` [s] and ``sensors`` (as in
        :func:`erectctl.simulate`); default: continuous controllers.

    Returns
    -------
    CaseRuns
    """
    if gains is not None and not isinstance(gains, GainSet):
        raise ParameterError(f"gains must be an erectctl.GainSet (one set for every "
                             f"controller), got {type(gains).__name__}")
    params, nominal = resolve_models(params, nominal)
    results: dict[str, SimulationResult] = {}
    for ctrl in controllers:
        own = isinstance(ctrl, Controller)
        name = ctrl.name if isinstance(ctrl, Controller) else ctrl
        if name in results:
            raise ParameterError(f"two controllers named {name!r}; the runs are kept by name")
        if progress is not None:
            progress(f"case {case}: {name} started")
        res = simulate(ctrl, case, engine=engine, params=params, nominal=nominal,
                       gains=None if own else gains, t_final=t_final,
                       centres=centres if name == "RISE-NN-TAS" and not own else None,
                       sample_time=sample_time, delay=delay, sensors=sensors)
        results[name] = res
        if progress is not None:
            progress(f"case {case}: {name} finished in {res.wall_s:.1f} s "
                     f"(tracking M_e {res.tracking.Me:.4g} deg, sync M_e {res.sync.Me:.4g} mm)")
    sampling = (None if sample_time is None else
                {"sample_time": sample_time, "delay": delay, "sensors": sensors})
    return CaseRuns(case=case, results=results, params=params, nominal=nominal, engine=engine,
                    gains=gains, sampling=sampling)


# ---------------------------------------------------------------------------
# Events, transients, lumped uncertainty
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Events:
    """Event instants of a closed-loop run [s]; NaN if not reached.

    Attributes
    ----------
    stage_change : float
        First instant either first stage reaches its extended stop.
    in_position : float
        First instant either second stage reaches its extended stop.
    """

    stage_change: float
    in_position: float


def event_times(result: SimulationResult, params: Parameters | None = None) -> Events:
    """The stage-change and in-position instants of a run (see the module docstring).

    Parameters
    ----------
    result : SimulationResult
    params : Parameters, optional
        The true plant of the run (for the strokes).

    Returns
    -------
    Events
    """
    params = resolve_parameters(params)
    ev = OpenLoopEvents.from_outputs(result.t, result.signals, params)

    def first(times):
        finite = [x for x in times if math.isfinite(x)]
        return min(finite) if finite else math.nan

    return Events(stage_change=first(ev.stage_change_time),
                  in_position=first(ev.in_position_time))


@dataclass(frozen=True)
class Transient:
    """The tracking-error transient around one event.

    Attributes
    ----------
    time : float
        Event instant [s] (NaN if not reached).
    peak : float
        Largest |theta - x1d| within +-window of it [deg].
    baseline : float
        Median |theta - x1d| outside the windows of both events [deg].
    ratio : float
        peak / baseline [-] (NaN if the event is not reached).
    """

    time: float
    peak: float
    baseline: float
    ratio: float

    @property
    def visible(self) -> bool:
        """True if the ratio is at least :data:`TRANSIENT_FACTOR`."""
        return math.isfinite(self.ratio) and self.ratio >= TRANSIENT_FACTOR


def transient_ratios(result: SimulationResult, params: Parameters | None = None,
                     window: float = TRANSIENT_WINDOW) -> dict[str, Transient]:
    """Transient ratios of the tracking error at the stage change and in position.

    Parameters
    ----------
    result : SimulationResult
    params : Parameters, optional
    window : float
        Half width of the windows [s].

    Returns
    -------
    dict
        ``{"stage change": Transient, "in position": Transient}``.
    """
    ev = event_times(result, params)
    t = result.t
    err = np.abs(np.degrees(result.signals["tracking_error"]))
    inside = np.zeros(t.shape, dtype=bool)
    masks = {}
    for what, tc in (("stage change", ev.stage_change), ("in position", ev.in_position)):
        mask = np.abs(t - tc) <= window if math.isfinite(tc) else np.zeros(t.shape, dtype=bool)
        masks[what] = (tc, mask)
        inside |= mask
    baseline = float(np.median(err[~inside])) if np.any(~inside) else math.nan
    out = {}
    for what, (tc, mask) in masks.items():
        if not np.any(mask):
            out[what] = Transient(time=tc, peak=math.nan, baseline=baseline, ratio=math.nan)
            continue
        peak = float(np.max(err[mask]))
        ratio = peak / baseline if baseline > 0.0 else math.inf
        out[what] = Transient(time=tc, peak=peak, baseline=baseline, ratio=ratio)
    return out


def lumped_uncertainty(result: SimulationResult, params: Parameters | None = None,
                       nominal: Parameters | None = None, *,
                       gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
                       disturbance: bool = True) -> np.ndarray:
    """The lumped uncertainty Delta_d (Eq. 27) the network is meant to learn [N].

    Evaluated along a model-based run as the thrust-equivalent of the
    acceleration the nominal model does not explain,

        Delta_d(t) = Jbar0(x1) [theta_ddot_true - theta_ddot_nominal],

    where theta_ddot_true is the plant's acceleration at the recorded state
    (:func:`erectctl.model.dynamics.plant_rhs`, with the run's d(t)) and
    theta_ddot_nominal what the controller's nominal model predicts from the
    measured angle, rate and chamber pressures and its own stop model
    (:func:`erectctl.controllers.nominal_acceleration`, the estimate the
    RISE law uses).  Equivalently: the thrust the nominal model would need
    for the motion that actually happened minus the thrust the cylinders
    produced (nominal areas times measured pressures).  It has the sign of
    Delta_d in Eq. 24 and of the network output W_hat^T h: negative when the
    true plant needs more thrust than the nominal model believes.  It
    contains everything the nominal model lacks along the actual state --
    inertia, gravity and friction errors, seal friction, the twist, the
    disturbance and the stops' mismatch.

    Parameters
    ----------
    result : SimulationResult
        A run of RISE-NN-TAS, RISE-TAS or RFC-TAS.
    params : Parameters, optional
        Its true plant (default :class:`erectctl.Parameters`).
    nominal : Parameters, optional
        Its nominal model (default :func:`erectctl.nominal_parameters` of
        ``params``).
    gains : Gains, optional
        Its gains (for the smoothed stage switch; default :class:`erectctl.Gains`).
    disturbance : bool
        Whether d(t) acted in the run.

    Returns
    -------
    ndarray
        Delta_d at each sample of ``result.t`` [N].

    Raises
    ------
    ValueError
        For a PID-CC run (it has no nominal model of the dynamics).
    """
    params, nominal = resolve_models(params, nominal)
    residual = residual_series(result, params, nominal, gains=gains, disturbance=disturbance)
    pn = nominal.packed()
    theta = run_states(result, params, nominal)[0][:, 0]
    return np.array([nominal_inertia(th, pn)[0] for th in theta]) * residual


def rise_integral_thrust(result: SimulationResult, params: Parameters | None = None,
                         nominal: Parameters | None = None) -> np.ndarray:
    """Jbar0(x1) times the RISE integral I of a model-based run [N].

    The other integral-like compensation in F_t (Eq. 36): F_t contains
    -Jbar0 (W_hat^T h + I) besides the feedback on z2, so the network's
    thrust and this one together compensate the lumped uncertainty.
    """
    params, nominal = resolve_models(params, nominal)
    plant, ctrl = run_states(result, params, nominal)
    pn = nominal.packed()
    return np.array([nominal_inertia(th, pn)[0] for th in plant[:, 0]]) * ctrl[:, 0]


def nn_correlation(result: SimulationResult, actual: np.ndarray,
                   skip: float = NN_SKIP) -> float:
    """Correlation of the network's thrust with ``actual`` over skip <= t <= t_end.

    Parameters
    ----------
    result : SimulationResult
        A RISE-NN-TAS run.
    actual : ndarray
        The lumped uncertainty at the samples of the run [N].
    skip : float
        Start of the interval [s].

    Returns
    -------
    float
        Pearson's correlation coefficient; NaN if fewer than three samples
        are in the interval or either signal is constant there.
    """
    mask = (result.t >= skip) & (result.t <= result.t_end)
    return correlation(np.asarray(actual, dtype=float)[mask],
                        result.signals["nn_thrust"][mask])


def paper_figure_ref(case, name):
    """`` (cf. paper Fig. n)`` for the paper's figure of ``name`` in ``case``, else ``""``."""
    number = PAPER_FIGURES.get(case, {}).get(name)
    return f" (cf. paper Fig. {number})" if number else ""
