"""PID with cross-coupling (PID-CC), the paper's fourth controller (Section 4).

Layer: controllers.  Imports the model layer only.
"""

import numpy as np

from .._jit import njit
from ..model import packing as L
from ..model.kinematics import extension_and_lever_arm
from .gains import P_KC, P_KD, P_KI, P_KP, P_NOMINAL

__all__ = ["pid_cc_law"]


@njit
def pid_cc_law(xc: np.ndarray, ref: np.ndarray, theta: float, theta_dot: float, xp1: float,
               xp2: float, cp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """PID with cross-coupling (Section 4, controller 4).

    Each cylinder's angle-equivalent error e_k = x1d - theta_k, with
    theta_k = theta + (x_pk - x_p(theta)) / tau(theta) the erection angle its
    own extension indicates, is cross-coupled as in Koren's scheme,
    e1* = e1 + k_C (e1 - e2), e2* = e2 + k_C (e2 - e1), and each pump gets
    u_k = k_P e_k* + k_I int e_k* + k_D de_k*/dt.  The derivative uses the
    reference rate and the measured theta_dot (the twist rate is not
    measured, so d(e1 - e2)/dt is omitted; k_D = 0 in the paper anyway).

    Returns
    -------
    out : ndarray (4,)
        [u1 [V], u2 [V], e [rad], e1 - e2 [rad]].
    dxc : ndarray (2,)
        Rates of the two integrals [rad].
    """
    pn = cp[P_NOMINAL:]
    geo = pn[L.MECH_L1:L.MECH_L6 + 1]
    xp, tau, _dtau = extension_and_lever_arm(theta, geo)
    e = ref[0] - theta
    e1 = e - (xp1 - xp) / tau
    e2 = e - (xp2 - xp) / tau
    kc = cp[P_KC]
    s1 = e1 + kc * (e1 - e2)
    s2 = e2 + kc * (e2 - e1)
    e_dot = ref[1] - theta_dot
    out = np.empty(4)
    out[0] = cp[P_KP] * s1 + cp[P_KI] * xc[0] + cp[P_KD] * e_dot
    out[1] = cp[P_KP] * s2 + cp[P_KI] * xc[1] + cp[P_KD] * e_dot
    out[2] = e
    out[3] = e1 - e2
    dxc = np.empty(2)
    dxc[0], dxc[1] = s1, s2
    return out, dxc
