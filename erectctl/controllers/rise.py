"""The control laws of Section 3 and Section 4, written once as compiled functions.

Every law is a plain numba function of (state, reference, measurements,
parameter vector); the python-control blocks of :mod:`erectctl.controllers`
and the fused compiled simulator both call these.  Notation follows the
paper: z1 = x1 - x1d, z2 = z1_dot + k1 z1 (Eq. 22), F_t the total virtual
thrust (Eq. 36), alpha3/alpha4 its allocation (Eq. 37), Q1/Q2 the flows
(Eqs. 46-47) and u1/u2 the pump commands (Eqs. 48-49).

Normalisation of the gains (docs/model.md, "Controller normalisation").
The paper's gains are read in the r-dynamics divided by the nominal
Jbar0(x1) = J0 / tau(x1): the robust and RISE terms and the network output
enter the thrust multiplied by Jbar0,

    F_t = -F_d - Jbar0(x1) [W_hat^T h + (k_r + k_s) z2 + I],
    I_dot = (k_r + k_s) k2 z2 + beta sgn(z2),

so k_r, k_s [1/s], beta [rad/s^3] and the network output [rad/s^2] are
commensurate with k1, k2 [1/s] (``Gains.nn_units = "si"`` reads the network
output as a thrust [N] instead, F_t = -F_d - W_hat^T h - Jbar0 [(k_r + k_s) z2
+ I], the literal Eq. 36); with z3~ = z3 / Jbar0 the Lyapunov matrix of
Eq. 60 holds for these very numbers, up to the term -(Jbar0_dot/Jbar0) z3~^2
that the scaling adds (|Jbar0_dot/Jbar0| <= 0.065 1/s against k3 = 30 1/s:
close, not exact; docs/model.md Section 9).  k3, k4 [1/s] act on the thrust
errors directly.

The derivative of F_t needed by the flows (alpha3_dot, alpha4_dot) is its
computable part: everything is differentiated analytically along the
reference (C^3), the measured theta_dot, the network's known rates, and the
nominal model's estimate of theta_ddot from the measured pressures; what
differs between that estimate and the true acceleration is left to the
robust terms.  The rate of the nominal stop force is left to them too: its
computable part (:func:`nominal_stop_force_rate`) is a feedback of the
contact stiffness (~1e8 N/m per cylinder) on the measured rate, which drives
the pumps into saturation and chatter at the end stop (docs/model.md gives
the measurement).  No measured signal is differentiated numerically.
"""

import numpy as np

from .._jit import njit
from ..model import packing as L
from ..model.collision import impact_memory_rate
from ..model.kinematics import extension_and_lever_arm
from ..model.smoothing import smooth_sign, smooth_step
from .compensation import (in_position_compensation, stage_change_compensation,
                           uses_event_terms, uses_paper_term)
from .gains import (C_BETA, C_CENTRES, C_COLL_LAMBDA, C_COLL_MODE, C_COLL_TP, C_EPS_SIGN,
                    C_EPS_STAGE, C_GAMMA, C_K1, C_K2, C_KR, C_KS, C_NN_N, C_NN_OFFSET,
                    C_NN_SCALE, C_NN_UNITS, C_NN_WIDTH, C_NOMINAL)
from .nn import N_INPUT, network_input, network_input_rate, rbf_features, rbf_features_rate
from .nominal import (area_thrust, nominal_acceleration_at, nominal_areas,
                      nominal_end_stop_force_at, nominal_retracted_stop_force_at,
                      reference_thrust_at)

__all__ = ["rise_law", "rise_law_at", "rise_state_size", "RISE_FIXED_STATES",
           "anti_windup_factor", "apply_anti_windup"]

#: Controller states of the model-based laws before the network weights:
#: [RISE integral I [rad/s^2], end-stop and retracted-stop impact-speed
#: memories [m/s]].
RISE_FIXED_STATES = 3


@njit
def rise_state_size(n_neurons: int) -> int:
    """Number of states of a model-based law with ``n_neurons`` weights."""
    return RISE_FIXED_STATES + n_neurons



@njit
def rise_law(xc: np.ndarray, ref: np.ndarray, meas: np.ndarray,
             cp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Backstepping with RISE and (optionally) the RBF network, Eqs. 21-36.

    The network sees the scaled input of :func:`~erectctl.controllers.nn.network_input`
    (offset and scale from the controller vector); the collision compensation
    follows the mode ``C_COLL_MODE``
    (:class:`~erectctl.controllers.compensation.CollisionCompensation`): off,
    our reading of the paper's F_0N term (end stop along the reference,
    retracted stop at the measured angle), the stage-change pre-build and the
    in-position unloading of :mod:`erectctl.controllers.compensation`, or
    both.

    Parameters
    ----------
    xc : ndarray
        Controller state [I, v0_end, v0_base, W_1..W_n] (:func:`rise_state_size`).
    ref : ndarray (4,)
        [x1d, dx1d, ddx1d, dddx1d] [rad, rad/s, rad/s^2, rad/s^3].
    meas : ndarray (6,)
        [theta, theta_dot, P_Z1, P_F1, P_Z2, P_F2] [rad, rad/s, Pa x 4].
    cp : ndarray
        Controller parameter vector (layout ``C_*``).

    Returns
    -------
    out : ndarray (5,)
        [F_t [N], F_t_dot [N/s], z1 [rad], z2 [rad/s], network thrust
        Jbar0 W_hat^T h [N]].
    dxc : ndarray
        Controller state derivative.
    """
    pn = cp[C_NOMINAL:]
    xp, tau, dtau = extension_and_lever_arm(meas[0], pn[L.MECH_L1:L.MECH_L6 + 1])
    out, dxc, _rate = rise_law_at(xc, ref, meas, cp, xp, tau, dtau,
                                  nominal_areas(xp, pn, cp[C_EPS_STAGE]))
    return out, dxc


@njit
def rise_law_at(xc, ref, meas, cp, xp, tau, dtau, areas):
    """:func:`rise_law` with the nominal kinematics of the measured angle given.

    ``xp, tau, dtau`` are :func:`erectctl.model.kinematics.extension_and_lever_arm`
    of ``meas[0]`` in the nominal geometry (of ``cp``) and ``areas`` the
    tuple of :func:`erectctl.controllers.nominal.nominal_areas` at ``xp``
    (with ``cp``'s eps_stage), computed once by a law that also needs them
    for the flows (:func:`erectctl.controllers.flow.flow_law_at`).  Returns
    (out, dxc) as :func:`rise_law` and the thrust rate of the integral actions
    Jbar0 (I_dot + W_hat_dot^T h) [N/s], which F_t_dot contains with a minus
    sign (:func:`apply_anti_windup` uses it).
    """
    pn = cp[C_NOMINAL:]
    k1, k2, kr, ks, beta = cp[C_K1], cp[C_K2], cp[C_KR], cp[C_KS], cp[C_BETA]
    gamma, eps_sign, eps_stage = cp[C_GAMMA], cp[C_EPS_SIGN], cp[C_EPS_STAGE]
    n = int(cp[C_NN_N])
    theta, theta_dot = meas[0], meas[1]
    xp_d, tau_d, dtau_d = extension_and_lever_arm(ref[0], pn[L.MECH_L1:L.MECH_L6 + 1])
    x3 = area_thrust(areas, meas[2], meas[3])
    x4 = area_thrust(areas, meas[4], meas[5])

    z1 = theta - ref[0]
    z1_dot = theta_dot - ref[1]
    z2 = z1_dot + k1 * z1

    rate = tau * theta_dot
    f_end = nominal_end_stop_force_at(xp, rate, xc[1], pn)
    f_base = nominal_retracted_stop_force_at(xp, rate, xc[2], pn)
    acc = nominal_acceleration_at(theta, theta_dot, tau, x3, x4, f_end - f_base, pn)
    mode = cp[C_COLL_MODE]
    if uses_paper_term(mode):
        F0N_comp = nominal_end_stop_force_at(xp_d, tau_d * ref[1], xc[1], pn) - f_base
    else:
        F0N_comp = 0.0
    z2_dot = acc - ref[2] + k1 * z1_dot

    J0 = pn[L.LOAD_J]
    Jb = J0 / tau
    Jb_dot = -J0 * dtau / (tau * tau) * theta_dot

    nn = 0.0
    nn_dot = 0.0
    adapt_dot = 0.0
    dxc = np.empty(RISE_FIXED_STATES + n)
    if n > 0:
        offset = cp[C_NN_OFFSET:C_NN_OFFSET + N_INPUT]
        scale = cp[C_NN_SCALE:C_NN_SCALE + N_INPUT]
        chi = network_input(ref[0], ref[1], ref[2], offset, scale)
        chi_dot = network_input_rate(ref[1], ref[2], ref[3], scale)
        centres = cp[C_CENTRES:C_NOMINAL]
        width = cp[C_NN_WIDTH]
        h = rbf_features(chi, centres, width, n)
        hd = rbf_features_rate(chi, chi_dot, h, centres, width, n)
        for j in range(n):
            w = xc[RISE_FIXED_STATES + j]
            w_dot = gamma * h[j] * z2
            dxc[RISE_FIXED_STATES + j] = w_dot
            nn += w * h[j]
            nn_dot += w_dot * h[j] + w * hd[j]
            adapt_dot += w_dot * h[j]

    sgn = smooth_sign(z2, eps_sign)
    integral = xc[0]
    integral_dot = (kr + ks) * k2 * z2 + beta * sgn
    thrust_d, thrust_d_dot = reference_thrust_at(ref, tau_d, dtau_d, pn)
    if cp[C_NN_UNITS] == 0.0:
        # normalised: the network output [rad/s^2] enters multiplied by Jbar0
        robust = nn + (kr + ks) * z2 + integral
        robust_dot = nn_dot + (kr + ks) * z2_dot + integral_dot
        Ft = thrust_d + 2.0 * F0N_comp - Jb * robust
        Ft_dot = thrust_d_dot - Jb_dot * robust - Jb * robust_dot
        nn_thrust = Jb * nn
        integral_rate = Jb * (integral_dot + adapt_dot)
    else:
        # SI (the literal Eq. 36): the network output is a thrust [N]
        robust = (kr + ks) * z2 + integral
        robust_dot = (kr + ks) * z2_dot + integral_dot
        Ft = thrust_d + 2.0 * F0N_comp - Jb * robust - nn
        Ft_dot = thrust_d_dot - Jb_dot * robust - Jb * robust_dot - nn_dot
        nn_thrust = nn
        integral_rate = Jb * integral_dot + adapt_dot
    if uses_event_terms(mode):
        comp, comp_dot = stage_change_compensation(ref, thrust_d, thrust_d_dot,
                                                   cp[C_COLL_LAMBDA], cp[C_COLL_TP],
                                                   eps_stage, pn)
        Ft += comp + in_position_compensation(f_end)
        Ft_dot += comp_dot

    dxc[0] = integral_dot
    d_end = xp - pn[L.CYL_stroke1] - pn[L.CYL_stroke2]
    dxc[1] = impact_memory_rate(d_end, rate, xc[1], pn[L.COL_tau_v0], pn[L.COL_eps_d])
    dxc[2] = impact_memory_rate(-xp, -rate, xc[2], pn[L.COL_tau_v0], pn[L.COL_eps_d])
    out = np.empty(5)
    out[0], out[1], out[2], out[3], out[4] = Ft, Ft_dot, z1, z2, nn_thrust
    return out, dxc, integral_rate


@njit
def anti_windup_factor(u1: float, u2: float, z2: float, u_max: float, width: float) -> float:
    """Fraction of the integral actions' rates that the anti-windup removes (ours).

    Not in the paper, whose law has no anti-windup: conditional integration
    ("freeze", ``Gains(anti_windup="freeze")``).  While the larger pump
    command u (of u1, u2, by magnitude) is beyond the nominal limit u_max,
    the RISE integral I and the network weights stop integrating in the
    direction that winds them up.  All of I_dot = (k_r + k_s) k2 z2 +
    beta sgn(z2) and W_j_dot = Gamma h_j z2 (h_j > 0) have the sign of z2,
    and a larger I or W^T h lowers F_t and so u (Eqs. 36, 37, 46-49): they
    wind up when z2 u < 0, and then the fraction removed is

        f = sm(|u| - u_max, width / 3),

    with sm the :func:`~erectctl.model.smoothing.smooth_step` of width
    width / 3 [V], so f < 0.25 % below u_max - width and f > 99.75 % above
    u_max + width.  When z2 u >= 0 (unwinding, or no saturation) f = 0: the
    paper's law.  The rates are continuous in z2 because they vanish with it.

    Justification: beyond u_max the plant's pump saturates, so the extra
    command the integrals ask for has no effect on the motion; without the
    freeze they integrate the error of the saturated interval (the stage
    change of the fast erection needs ~2.8x the pump's flow) and command
    1e5 V afterwards.

    Parameters
    ----------
    u1, u2 : float
        Pump commands of the unfrozen law [V].
    z2 : float
        Filtered tracking error of Eq. 22 [rad/s].
    u_max : float
        Nominal pump command limit [V].
    width : float
        Half-width of the band around u_max [V] (> 0).

    Returns
    -------
    float
        f in [0, 1) [-].
    """
    u = u1 if abs(u1) >= abs(u2) else u2
    if u * z2 >= 0.0:
        return 0.0
    return smooth_step(abs(u) - u_max, width / 3.0)


@njit
def apply_anti_windup(out, dxc, rate, f):
    """Remove the fraction ``f`` of :func:`anti_windup_factor` from the integral actions.

    Scales the rates of the RISE integral and of the network weights in
    ``dxc`` (of :func:`rise_law_at`) by 1 - f, in place, and adds to
    ``out[1]`` (F_t_dot [N/s]) the part f ``rate`` of the integral actions'
    thrust rate ``rate`` [N/s] (the third value of :func:`rise_law_at`)
    removed, so that the F_t_dot fed to the flows is the derivative of F_t
    along the frozen states.  The impact-speed memories are untouched.
    """
    g = 1.0 - f
    dxc[0] *= g
    for i in range(RISE_FIXED_STATES, dxc.shape[0]):
        dxc[i] *= g
    out[1] += f * rate


