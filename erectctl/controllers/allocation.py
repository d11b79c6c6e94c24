"""Thrust allocation of Eq. 37: the total thrust split by the centre of mass.

Layer: controllers.  Imports nothing of the package but the numba configuration.
"""

import numpy as np

from .._jit import njit

__all__ = ["allocation_law"]


@njit
def allocation_law(Ft: float, Ft_dot: float, l1: float, l2: float) -> np.ndarray:
    """Thrust allocation of Eq. 37: alpha3 l1 = alpha4 l2, alpha3 + alpha4 = F_t.

    Returns
    -------
    ndarray (4,)
        [alpha3, alpha4, alpha3_dot, alpha4_dot] [N, N, N/s, N/s].
    """
    out = np.empty(4)
    a = l2 / (l1 + l2)
    b = l1 / (l1 + l2)
    out[0], out[1], out[2], out[3] = a * Ft, b * Ft, a * Ft_dot, b * Ft_dot
    return out
