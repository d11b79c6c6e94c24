"""Online adaptation of the allocation factor (the paper's future work, Section 5).

Eq. 37 splits the total thrust F_t between the cylinders so that the
moments about the centre of mass cancel: alpha3 = a F_t, alpha4 = (1 - a) F_t
with a = l2 / (l1 + l2).  The centre of mass is hard to know; with a wrong a
the load twists and the cylinders run apart.  Here a is a state, adapted
from the synchronisation error e_s = x_p1 - x_p2 that the extension
transducers measure:

    a_hat_dot = -gamma_a e_s F_t / F_ref,

the gradient of e_s^2 / 2 (e_s is proportional to F_t (a_hat - a*) once the
twist has settled), normalised by a reference thrust F_ref so that gamma_a
[1/(m s)] does not depend on the load.  A smooth projection keeps a_hat in
[a_min, a_max].  docs/model.md ("Adaptive allocation") gives the stability
argument: with the twist settled, (a_hat - a*) decays at the rate
gamma_a l^2 F_t^2 / (K_eff F_ref); for rates well below the twist mode the
twist can be treated as settled (singular perturbation).

Layer: controllers.
"""

import math
from dataclasses import dataclass, field, fields

from .._jit import njit
from .._validate import check_field
from ..errors import ParameterError
from ..model.smoothing import smooth_step

__all__ = ["adaptive_allocation_law", "AllocationAdaptation"]


@njit
def adaptive_allocation_law(Ft, Ft_dot, a_hat, e_sync, gamma, F_ref, a_min, a_max, width):
    """Thrust split with the adapted allocation factor, and the factor's rate.

    Parameters
    ----------
    Ft, Ft_dot : float
        Total virtual thrust [N] and its computable rate [N/s] (Eq. 36).
    a_hat : float
        Adapted share of cylinder 1, alpha3 / F_t [-] (the true one is l2 / l).
    e_sync : float
        Measured synchronisation error x_p1 - x_p2 [m].
    gamma : float
        Adaptation gain gamma_a [1/(m s)].
    F_ref : float
        Reference thrust of the normalisation [N], > 0.
    a_min, a_max : float
        Bounds of the projection [-].
    width : float
        Width of the smoothed projection [-].

    Returns
    -------
    alpha3, alpha4 : float
        Thrusts demanded of cylinders 1 and 2 [N].
    alpha3_dot, alpha4_dot : float
        Their rates [N/s], including the rate of a_hat.
    a_hat_dot : float
        Rate of the allocation factor [1/s].
    """
    rate = -gamma * e_sync * Ft / F_ref
    if rate > 0.0:
        rate *= smooth_step(a_max - a_hat, width)
    else:
        rate *= smooth_step(a_hat - a_min, width)
    alpha3 = a_hat * Ft
    alpha4 = (1.0 - a_hat) * Ft
    alpha3_dot = a_hat * Ft_dot + rate * Ft
    alpha4_dot = (1.0 - a_hat) * Ft_dot - rate * Ft
    return alpha3, alpha4, alpha3_dot, alpha4_dot, rate


def _spec(default, unit, doc, lo, hi=math.inf, lo_open=True):
    return field(default=default, metadata=dict(unit=unit, doc=doc, lo=lo, hi=hi,
                                                lo_open=lo_open, hi_open=True))


@dataclass(frozen=True)
class AllocationAdaptation:
    """Gains of the adaptive allocation (:func:`adaptive_allocation_law`).

    The default gain follows from the design rule of docs/model.md
    ("Adaptive allocation"): an adaptation rate of 0.5 1/s at the rest
    thrust, 60 times slower than the twist mode (31 rad/s) and 60 times
    faster than the erection (31 s), so gamma_a = 0.5 K_eff / (l^2 F_ref)
    = 11 1/(m s) for the default plant, rounded to 10.
    """

    gamma: float = _spec(10.0, "1/(m s)", "adaptation gain gamma_a", 0.0, lo_open=False)
    a_min: float = _spec(0.25, "-", "lower bound of the adapted share of cylinder 1", 0.0,
                         1.0)
    a_max: float = _spec(0.75, "-", "upper bound of the adapted share of cylinder 1", 0.0,
                         1.0)
    width: float = _spec(1e-3, "-", "width of the smoothed projection onto [a_min, a_max]",
                         0.0, 0.1)

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, check_field(f"allocation.{f.name}",
                                                         getattr(self, f.name), f.metadata))
        if not self.a_min < self.a_max:
            raise ParameterError(f"allocation.a_min = {self.a_min!r} must be below "
                                 f"allocation.a_max = {self.a_max!r}")
