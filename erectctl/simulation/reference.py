"""How far a closed-loop run is from its reference solution.

:func:`erectctl.simulation.reference_solution` integrates the fused closed loop with the
compiled engine at tolerances far tighter than either engine's default
(:data:`REFERENCE_RTOL`, the per-state absolute tolerances times
:data:`REFERENCE_ATOL_FACTOR`); :func:`deviation` judges any run of the same
loop against it on every metric of Eqs. 69-71 and on the error signals
themselves, tracking and synchronisation.  The engine-agreement tests
(tests/test_engines.py) and benchmarks/bench_solvers.py, which chose the
defaults of the control engine, judge both engines this way.

Layer: simulation.  Imports :mod:`.results` only.
"""

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .results import SimulationResult

__all__ = ["deviation", "Deviation", "ErrorDeviation", "REFERENCE_RTOL",
           "REFERENCE_ATOL_FACTOR"]

#: Relative tolerance of :func:`~.closed_loop.reference_solution` [-].
REFERENCE_RTOL = 1e-10
#: Factor on the per-state absolute tolerances (:func:`~.tolerances.loop_atol`)
#: in :func:`~.closed_loop.reference_solution` [-].
REFERENCE_ATOL_FACTOR = 1e-2

#: The error signals a run is judged on: (metrics attribute, signal, factor to
#: the metrics' unit).
_ERRORS = (("tracking", "tracking_error", 180.0 / np.pi), ("sync", "sync_error", 1e3))


@dataclass(frozen=True)
class ErrorDeviation:
    """How far one error signal of a run is from the reference's, relative to the
    reference's M_e [-].

    Attributes
    ----------
    Me, mu, sigma : float
        |metric - reference metric| / reference M_e, for the metrics of
        Eqs. 69-71.
    signal : float
        max_t |error(t) - reference error(t)| / reference M_e: the whole
        series, not only its peak.
    """

    Me: float
    mu: float
    sigma: float
    signal: float

    @property
    def worst(self) -> float:
        """The largest of the four [-]."""
        return max(self.Me, self.mu, self.sigma, self.signal)

    def as_dict(self) -> dict[str, float]:
        return {"Me": self.Me, "mu": self.mu, "sigma": self.sigma, "signal": self.signal}


@dataclass(frozen=True)
class Deviation:
    """A run judged against its reference: tracking (theta - x1d) and
    synchronisation (x_p1 - x_p2).

    Attributes
    ----------
    tracking, sync : ErrorDeviation
    """

    tracking: ErrorDeviation
    sync: ErrorDeviation

    @property
    def worst(self) -> float:
        """The largest relative deviation of both errors [-]."""
        return max(self.tracking.worst, self.sync.worst)

    def as_dict(self) -> dict[str, dict[str, float]]:
        return {"tracking": self.tracking.as_dict(), "sync": self.sync.as_dict()}


def deviation(result: SimulationResult, reference: SimulationResult) -> "Deviation":
    """Judge ``result`` against ``reference``, the reference solution of the same run.

    ``reference`` is :func:`~.closed_loop.reference_solution` of the run.

    Every quantity is relative to the reference's M_e of that error, so 0.02
    is 2 % of the reference's peak: the metrics M_e, mu and sigma of Eqs.
    69-71 and the largest difference of the series at the same instants.

    Parameters
    ----------
    result, reference : SimulationResult
        On the same time grid.

    Returns
    -------
    Deviation

    Raises
    ------
    ParameterError
        If either is not a :class:`SimulationResult`, or the grids differ
        (a run that stopped early, another ``dt`` or ``t_final``).
    """
    for name, value in (("result", result), ("reference", reference)):
        if not isinstance(value, SimulationResult):
            raise ParameterError(f"{name} must be a SimulationResult, got "
                                 f"{type(value).__name__}")
    if result.t.shape != reference.t.shape or not np.array_equal(result.t, reference.t):
        raise ParameterError(f"result and reference are on different time grids "
                             f"({result.t.size} samples to {result.t[-1]:g} s against "
                             f"{reference.t.size} to {reference.t[-1]:g} s); judge runs of "
                             f"the same t_final and dt that both reached the end")
    parts = {}
    for attr, signal, factor in _ERRORS:
        got, ref = getattr(result, attr), getattr(reference, attr)
        scale = ref.Me
        if not scale > 0.0:
            raise ParameterError(f"the reference's {attr} M_e is {scale!r}; nothing to judge "
                                 f"against")
        gap = factor * np.max(np.abs(result.signals[signal] - reference.signals[signal]))
        parts[attr] = ErrorDeviation(Me=abs(got.Me - ref.Me) / scale,
                                     mu=abs(got.mu - ref.mu) / scale,
                                     sigma=abs(got.sigma - ref.sigma) / scale,
                                     signal=float(gap) / scale)
    return Deviation(**parts)
