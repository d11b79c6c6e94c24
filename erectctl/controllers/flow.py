"""Flows and pump commands of Eqs. 46-49: the thrust loop of each cylinder.

Layer: controllers.  Imports the model layer and the nominal model.
"""

import numpy as np

from .._jit import njit
from ..model import packing as L
from ..model.hydraulics import chamber_volumes, pump_speed_gain
from ..model.kinematics import extension_and_lever_arm
from ..model.smoothing import smooth_step
from .nominal import nominal_areas

__all__ = ["flow_law", "flow_law_at"]


@njit
def flow_law(alpha: float, alpha_dot: float, k: float, theta: float, theta_dot: float,
             PZ: float, PF: float, pn: np.ndarray, eps_stage: float) -> tuple[float, float]:
    """Flow (Eqs. 46-47) and pump command (Eqs. 48-49) of one cylinder.

    Q = (f31 beta)^-1 (f32 beta + f33 C_t beta + f34 beta + alpha_dot - k z - A_dot),
    z = x - alpha, u = (Q + C_p (P_Z - P_F)) / (D_p k_w / 60).

    A_dot = (dA_Z/dx_p P_Z - dA_F/dx_p P_F) x_p_dot is the computable rate of
    the stage-switched areas of Eq. 13, which the paper's derivation of x3_dot
    (Eq. 45) omits because it treats the areas as constants; without it the
    area switch appears to the loop as a thrust drop corrected only by k z.

    The f terms follow the nominal model's circuit (``fluid.circuit``):

    * "ideal" (the paper, Eqs. 46-47 as printed): both chambers respond to
      the pump flow and the three-way valve of Eq. 15 feeds the mismatch,
      f31 = A_Z/V_Z + A_F/V_F, f32 = (A_Z^2/V_Z + A_F^2/V_F) x_p_dot,
      f33 = f31 (P_Z - P_F) and f34 the replenish term;
    * "charged" (ours, not the paper's; docs/model.md Section 7): the check
      valves and the shuttle tie the lower-pressure line to the charge
      circuit, so that chamber's pressure barely follows the pump flow.
      Each chamber's terms are weighted by its free fraction
      w = 1 / (1 + beta g / (V k)), with g the conductance of the valve
      openings tying it to the charge circuit (check valve below P_charge,
      shuttle once the other line is higher by P_shift): the chamber follows
      the pump at the thrust-loop rate k only while its valves' time
      constant V / (beta g) is longer than 1 / k.  Then
      f31 = w_Z A_Z/V_Z + w_F A_F/V_F, f32 = (w_Z A_Z^2/V_Z + w_F A_F^2/V_F)
      x_p_dot, f33 = f31 (P_Z - P_F), f34 = 0; with the piston side high,
      Q ~ A_Z x_p_dot + C_t (P_Z - P_F) + V_Z (alpha_dot - k z - A_dot) /
      (beta A_Z).  The paper's f31 counts the tied rod chamber as free and so
      gives the thrust loop as little as 9 % of k near the end of the stroke,
      which goes unstable in motion (docs/model.md gives the measurement).

    Returns
    -------
    u : float
        Pump command [V] (the plant saturates it).
    z : float
        Thrust error z3 (or z4) [N].
    """
    xp, tau, _dtau = extension_and_lever_arm(theta, pn[L.MECH_L1:L.MECH_L6 + 1])
    return flow_law_at(alpha, alpha_dot, k, tau * theta_dot, nominal_areas(xp, pn, eps_stage),
                       PZ, PF, pn)


@njit
def flow_law_at(alpha, alpha_dot, k, xp_dot, areas, PZ, PF, pn):
    """:func:`flow_law` at the nominal extension rate ``xp_dot`` [m/s] and stage areas.

    ``areas`` is the tuple of :func:`erectctl.controllers.nominal.nominal_areas`
    at the nominal extension of the measured angle, and ``xp_dot = tau
    theta_dot`` (:func:`erectctl.model.kinematics.extension_and_lever_arm` of
    ``pn``'s geometry): a law computes them once for the thrust and both
    cylinders' flows.  Returns (u, z) as :func:`flow_law`.
    """
    AZ, AF, s, q, dAZ, dAF = areas
    VZ, VF = chamber_volumes(s, q, pn[L.CYL_A1Z], pn[L.CYL_A1F], pn[L.CYL_A2Z],
                             pn[L.CYL_A2F], pn[L.CYL_V0Z] + pn[L.CYL_V_line],
                             pn[L.CYL_V0F] + pn[L.CYL_V_line])
    beta_e, Ct = pn[L.FLUID_beta_e], pn[L.FLUID_C_t]
    dP = PZ - PF
    if pn[L.FLUID_circuit] == L.CIRCUIT_IDEAL:
        wZ = 1.0
        wF = 1.0
        eps_sm = pn[L.FLUID_eps_sm]
        f4 = -xp_dot * (AZ - AF) * pn[L.FLUID_replenish] * (
            AZ / VZ * smooth_step(-xp_dot, eps_sm) - AF / VF * smooth_step(xp_dot, eps_sm))
    else:
        eps_p, Pc, Ps = pn[L.FLUID_eps_p], pn[L.FLUID_P_charge], pn[L.FLUID_P_shift]
        Gc, Gs = pn[L.FLUID_G_charge], pn[L.FLUID_G_shuttle]
        # conductance tying each chamber to the charge circuit (check + shuttle openings)
        gZ = Gc * smooth_step(Pc - PZ, eps_p) + Gs * smooth_step(PF - PZ - Ps, eps_p)
        gF = Gc * smooth_step(Pc - PF, eps_p) + Gs * smooth_step(PZ - PF - Ps, eps_p)
        # free fraction: the chamber follows the pump flow at the thrust-loop rate k
        # only while its valves' time constant V / (beta g) exceeds 1 / k
        wZ = 1.0 / (1.0 + beta_e * gZ / (VZ * k))
        wF = 1.0 / (1.0 + beta_e * gF / (VF * k))
        f4 = 0.0
    f1 = wZ * AZ / VZ + wF * AF / VF
    f2 = (wZ * AZ * AZ / VZ + wF * AF * AF / VF) * xp_dot
    f3 = f1 * dP
    z = AZ * PZ - AF * PF - alpha
    area_rate = (dAZ * PZ - dAF * PF) * xp_dot
    Q = (f2 * beta_e + f3 * Ct * beta_e + f4 * beta_e + alpha_dot - k * z - area_rate) / (
        f1 * beta_e)
    u = (Q + pn[L.PUMP_C_p] * dP) / pump_speed_gain(pn[L.PUMP_D_p], pn[L.PUMP_k_w])
    return u, z
