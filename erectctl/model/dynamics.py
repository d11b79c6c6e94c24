"""Equations of motion of the whole plant (paper Eqs. 3, 5, 9, 12-18), written once.

State vector (24 entries, names in :data:`STATE_NAMES`):

===== ============== =========================================================
 0    theta           erection angle [rad]
 1    theta_dot       erection rate [rad/s]
 2,3  omega1(_dot)    twist angle omega1 of Eq. 9 [rad] and rate [rad/s]
 4,5  omega2(_dot)    twist angle omega2 of Eq. 9 [rad] and rate [rad/s]
 6+8k s               first-stage extension of cylinder k+1 [m]
 7+8k s_dot           its rate [m/s]
 8+8k P_Z             piston-side pressure (absolute) [Pa]
 9+8k P_F             rod-side pressure (absolute) [Pa]
10+8k v0_base         impact-speed memory, first stage on its retracted stop [m/s]
11+8k v0_stage        ... first stage on its extended stop (the stage change) [m/s]
12+8k v0_seat         ... second stage on its seat in the first stage [m/s]
13+8k v0_end          ... second stage on its extended stop (in position) [m/s]
22+k  P_c             pressure (absolute) of cylinder k+1's charge circuit [Pa]
===== ============== =========================================================

The charge pressures P_c1, P_c2 are states of the limited supply
(charge.supply = "limited"); with the "unlimited" idealisation the circuit
uses fluid.P_charge instead, and the unused state relaxes to P_charge (it
starts there, so its rate is zero) and stores no energy.

Each cylinder k has its own extension x_pk = x_p(theta) -/+ l_k xi with the
twist xi = omega1 cos(psi) + omega2 sin(psi) (Eq. 7 projected on the thrust
line), sees its own rod speed, and its net thrust F_k - F_rk drives both the
erection (Eq. 3) and the twist (Eq. 9).  The second stage rides with the
load; its extension relative to the first stage is q = x_pk - s.
"""

import math

import numpy as np

from . import packing as L
from .._jit import njit
from .collision import contact_energy, contact_force, impact_memory_rate
from .hydraulics import (accumulator_energy, accumulator_volume, chamber_volumes,
                         charge_flows, charge_pressure_rate, charge_pump_flow,
                         charge_relief_conductance, charge_relief_crack,
                         charge_relief_flow, displaced_flows,
                         fluid_energy, oil_potential, pressure_rates, pump_displacement_flow,
                         replenish_flows, tank_flows)
from .kinematics import extension_and_lever_arm
from .smoothing import smooth_sign

__all__ = ["STATE_NAMES", "OUTPUT_NAMES", "INPUT_NAMES", "N_STATES", "N_OUTPUTS",
           "plant_rhs", "plant_rhs_at", "plant_outputs", "plant_outputs_at", "plant_energy",
           "cylinder_kinematics",
           "gravity_moment", "cylinder_offset", "charge_offset", "charge_pressure",
           "charge_node_energy", "charge_circuit_flows", "cylinder_flows", "plant_powers",
           "plant_storage_rates", "POWER_NAMES", "STORAGE_NAMES", "N_POWERS", "N_STORAGE"]

INPUT_NAMES = ("u1", "u2", "d")
_CYL_STATES = ("s", "s_dot", "P_Z", "P_F", "v0_base", "v0_stage", "v0_seat", "v0_end")
STATE_NAMES = ("theta", "theta_dot", "omega1", "omega1_dot", "omega2", "omega2_dot") + tuple(
    f"{name}{k}" for k in (1, 2) for name in _CYL_STATES) + ("P_c1", "P_c2")
OUTPUT_NAMES = ("theta", "theta_dot", "xp1", "xp2", "xp1_dot", "xp2_dot",
                "P_Z1", "P_F1", "P_Z2", "P_F2", "F1", "F2", "sync_error", "twist",
                "internal_moment", "s1", "s2", "F_N1", "F_N2")
N_STATES = len(STATE_NAMES)
N_OUTPUTS = len(OUTPUT_NAMES)

#: Index of the first state of cylinder k (k = 0, 1).
_CYL0 = 6
_NCYL = 8
#: Index of the charge pressure of cylinder 1 (cylinder 2's follows it).
_CHG0 = _CYL0 + 2 * _NCYL


@njit
def cylinder_offset(k):
    """Index in the state vector of the first state of cylinder k (0 or 1)."""
    return _CYL0 + _NCYL * k


@njit
def charge_offset(k):
    """Index in the state vector of the charge pressure P_c of cylinder k (0 or 1)."""
    return _CHG0 + k


@njit
def charge_pressure(k, x, p):
    """Pressure [Pa] of cylinder k's charge circuit that the valves see.

    The state P_c of the limited supply, or fluid.P_charge with the
    "unlimited" idealisation (charge.supply).
    """
    if p[L.CHG_supply] == L.SUPPLY_UNLIMITED:
        return p[L.FLUID_P_charge]
    return x[_CHG0 + k]


@njit
def _charge_relief(p):
    """Full-open conductance [m^3/(s Pa)] and opening pressure [Pa] of the charge
    relief (:func:`charge_relief_conductance`, :func:`charge_relief_crack`)."""
    q = charge_pump_flow(p[L.CHG_displacement], p[L.CHG_speed])
    G = charge_relief_conductance(q, p[L.CHG_relief_ratio], p[L.FLUID_P_charge],
                                  p[L.FLUID_P_min])
    return G, charge_relief_crack(q, G, p[L.FLUID_P_charge], p[L.FLUID_P_min],
                                  p[L.FLUID_eps_p])


@njit
def _accumulator(p):
    """(gas volume, precharge, exponent, ramp width) of a charge accumulator.

    The ramp width is eps_p / 10, as for the anti-cavitation checks: the
    accumulator's capacitance comes in over 10 kPa above its precharge.
    """
    return (p[L.CHG_acc_volume], p[L.CHG_acc_precharge], p[L.CHG_acc_exponent],
            0.1 * p[L.FLUID_eps_p])


@njit
def charge_node_energy(Pc, p):
    """Energy stored in one charge circuit at pressure ``Pc`` [J]: its oil
    (node volume plus the accumulator's oil) and the accumulator's gas."""
    V0, P0, n, w = _accumulator(p)
    va = accumulator_volume(Pc, V0, P0, n, w)[0]
    return (fluid_energy(Pc, p[L.CHG_volume] + va, p[L.FLUID_beta_e])
            + accumulator_energy(Pc, V0, P0, n, w))


@njit
def gravity_moment(theta, p):
    """Gravity moment m g L8 cos(beta2 + theta) of Eq. 3 [N m]."""
    return p[L.LOAD_m] * p[L.LOAD_g] * p[L.LOAD_L8] * math.cos(p[L.LOAD_beta2] + theta)


@njit
def cylinder_kinematics(x, p):
    """Extensions and rates of both cylinders and the lever arm.

    Returns
    -------
    xp1, xp2 : float
        Extensions [m].
    xp1_dot, xp2_dot : float
        Rates [m/s].
    tau, dtau : float
        Lever arm dx_p/dtheta [m/rad] and its derivative [m/rad^2].
    xi, xi_dot : float
        Twist along the thrust line [rad] and its rate [rad/s].
    """
    geo = p[L.MECH_L1:L.MECH_L6 + 1]
    theta, theta_dot = x[0], x[1]
    cpsi, spsi = math.cos(p[L.TW_psi]), math.sin(p[L.TW_psi])
    xi = x[2] * cpsi + x[4] * spsi
    xi_dot = x[3] * cpsi + x[5] * spsi
    xp, tau, dtau = extension_and_lever_arm(theta, geo)
    l1, l2 = p[L.TW_l1], p[L.TW_l2]
    return (xp - l1 * xi, xp + l2 * xi, tau * theta_dot - l1 * xi_dot,
            tau * theta_dot + l2 * xi_dot, tau, dtau, xi, xi_dot)


@njit
def _contacts(s, s_dot, q, q_dot, v0b, v0s, v0q, v0e, p):
    """Forces [N] of the four stops of one cylinder and their memory rates."""
    Ka, Kb, n, zeta, vmin = (p[L.COL_K_a], p[L.COL_K_b], p[L.COL_n], p[L.COL_zeta],
                             p[L.COL_v0_min])
    tau_v, eps_d = p[L.COL_tau_v0], p[L.COL_eps_d]
    d_base, d_stage = -s, s - p[L.CYL_stroke1]
    d_seat, d_end = -q, q - p[L.CYL_stroke2]
    n_base = contact_force(d_base, -s_dot, v0b, Ka, n, zeta, vmin)
    n_stage = contact_force(d_stage, s_dot, v0s, Kb, n, zeta, vmin)
    n_seat = contact_force(d_seat, -q_dot, v0q, Ka, n, zeta, vmin)
    n_end = contact_force(d_end, q_dot, v0e, Kb, n, zeta, vmin)
    r_base = impact_memory_rate(d_base, -s_dot, v0b, tau_v, eps_d)
    r_stage = impact_memory_rate(d_stage, s_dot, v0s, tau_v, eps_d)
    r_seat = impact_memory_rate(d_seat, -q_dot, v0q, tau_v, eps_d)
    r_end = impact_memory_rate(d_end, q_dot, v0e, tau_v, eps_d)
    return n_base, n_stage, n_seat, n_end, r_base, r_stage, r_seat, r_end


@njit
def _seal_friction(k, xp_dot, p):
    """Seal friction F_rk of cylinder k (0 or 1) [N]: Coulomb (smoothed) + viscous."""
    if k == 0:
        Fc, bv = p[L.CYL_Fc1], p[L.CYL_bv1]
    else:
        Fc, bv = p[L.CYL_Fc2], p[L.CYL_bv2]
    return Fc * smooth_sign(xp_dot, p[L.CYL_eps_v]) + bv * xp_dot


#: Entries of the flow vector of :func:`cylinder_flows` [m^3/s] (and, last, the
#: volumes [m^3]).
F_PUMP, F_PUMP_LEAK, F_LEAK, F_CHK_Z, F_CHK_F, F_SH_Z, F_SH_F = 0, 1, 2, 3, 4, 5, 6
F_REL_Z, F_REL_F, F_MK_Z, F_MK_F, F_QC1, F_QC2, F_QD_Z, F_QD_F, F_VZ, F_VF = range(7, 17)
F_CPUMP, F_CRELIEF = 17, 18
N_FLOWS = 19


@njit
def cylinder_flows(k, s, q, s_dot, q_dot, xp_dot, PZ, PF, Pc, u, p):
    """Every flow of cylinder ``k``'s circuit (0 or 1), from the element functions [m^3/s].

    ``Pc`` is the pressure of its charge circuit (:func:`charge_pressure`).
    Returns an array indexed by the ``F_*`` constants: pump displacement flow
    (F to Z), pump leakage and cylinder leakage (Z to F), charge checks and
    shuttle (into Z, F, from the charge circuit), reliefs (out of Z, F),
    anti-cavitation checks (into Z, F), the ideal valve's Q_c1, Q_c2 (Eq. 15,
    zero in the charged circuit), the displaced flows A s_dot (into Z, out of
    F), the chamber volumes V_Z, V_F [m^3], the charge pump's flow (tank to
    the charge circuit) and the charge relief's (charge circuit to tank),
    both zero with the unlimited supply.  :func:`_cylinder` and :func:`plant_powers` both
    read it, so the power audit uses the very flows the pressures integrate.
    """
    A1Z, A1F, A2Z, A2F = p[L.CYL_A1Z], p[L.CYL_A1F], p[L.CYL_A2Z], p[L.CYL_A2F]
    f = np.empty(N_FLOWS)
    f[F_VZ], f[F_VF] = chamber_volumes(s, q, A1Z, A1F, A2Z, A2F, p[L.CYL_V0Z] + p[L.CYL_V_line],
                                       p[L.CYL_V0F] + p[L.CYL_V_line])
    QdZ, QdF = displaced_flows(s_dot, q_dot, A1Z, A1F, A2Z, A2F)
    f[F_QD_Z], f[F_QD_F] = QdZ, QdF
    dP = PZ - PF
    # faults: factors on this cylinder's pump displacement and internal leakage
    # (FAULT_leak2 = FAULT_leak1 + 1, FAULT_pump2 = FAULT_pump1 + 1)
    f[F_PUMP] = pump_displacement_flow(u, p[L.PUMP_D_p] * p[L.FAULT_pump1 + k], p[L.PUMP_k_w],
                                       p[L.PUMP_u_max], p[L.PUMP_eps_u])
    f[F_PUMP_LEAK] = p[L.PUMP_C_p] * dP
    f[F_LEAK] = p[L.FLUID_C_t] * p[L.FAULT_leak1 + k] * dP
    f[F_CHK_Z], f[F_CHK_F], f[F_SH_Z], f[F_SH_F] = charge_flows(
        PZ, PF, Pc, p[L.FLUID_G_charge], p[L.FLUID_G_shuttle],
        p[L.FLUID_P_shift], p[L.FLUID_eps_p])
    if p[L.CHG_supply] == L.SUPPLY_UNLIMITED:
        f[F_CPUMP] = f[F_CRELIEF] = 0.0
    else:
        f[F_CPUMP] = charge_pump_flow(p[L.CHG_displacement], p[L.CHG_speed])
        G, crack = _charge_relief(p)
        f[F_CRELIEF] = charge_relief_flow(Pc, p[L.FLUID_P_min], G, crack, p[L.FLUID_eps_p])
    f[F_REL_Z], f[F_REL_F], f[F_MK_Z], f[F_MK_F] = tank_flows(
        PZ, PF, p[L.FLUID_P_relief], p[L.FLUID_G_relief], p[L.FLUID_P_min], p[L.FLUID_G_makeup],
        p[L.FLUID_eps_p])
    f[F_QC1], f[F_QC2] = replenish_flows(QdZ, QdF, xp_dot, p[L.FLUID_replenish],
                                         p[L.FLUID_eps_sm])
    return f


@njit
def charge_circuit_flows(x, p):
    """Flows of both cylinders' charge circuits at state ``x`` [m^3/s].

    Returns an array (4, 2), column k for cylinder k + 1: the flow the charge
    circuit gives the lines (charge checks plus shuttle), its pump's, its
    relief's (to tank) and the make-up the anti-cavitation checks take from
    tank (what the charge circuit does not give), from :func:`cylinder_flows`
    (the flows the pressures integrate; the pump command does not enter them).
    """
    out = np.empty((4, 2))
    xp1, xp2, v1, v2, _tau, _dtau, _xi, _xid = cylinder_kinematics(x, p)
    xps, vs = (xp1, xp2), (v1, v2)
    for k in range(2):
        o = _CYL0 + _NCYL * k
        s, s_dot = x[o], x[o + 1]
        f = cylinder_flows(k, s, xps[k] - s, s_dot, vs[k] - s_dot, vs[k], x[o + 2], x[o + 3],
                           charge_pressure(k, x, p), 0.0, p)
        out[0, k] = f[F_CHK_Z] + f[F_CHK_F] + f[F_SH_Z] + f[F_SH_F]
        out[1, k] = f[F_CPUMP]
        out[2, k] = f[F_CRELIEF]
        out[3, k] = f[F_MK_Z] + f[F_MK_F]
    return out


@njit
def _cylinder(k, x, xp, xp_dot, u, p, dx):
    """Write the state rates of cylinder k into dx; return (thrust, friction, F_N)."""
    o = _CYL0 + _NCYL * k
    s, s_dot, PZ, PF = x[o], x[o + 1], x[o + 2], x[o + 3]
    A1Z, A1F, A2Z, A2F = p[L.CYL_A1Z], p[L.CYL_A1F], p[L.CYL_A2Z], p[L.CYL_A2F]
    q, q_dot = xp - s, xp_dot - s_dot
    n_base, n_stage, n_seat, n_end, r_b, r_s, r_q, r_e = _contacts(
        s, s_dot, q, q_dot, x[o + 4], x[o + 5], x[o + 6], x[o + 7], p)
    thrust = A2Z * PZ - A2F * PF + n_seat - n_end
    sleeve = (A1Z - A2Z) * PZ - (A1F - A2F) * PF + n_base - n_stage - n_seat + n_end
    Pc = charge_pressure(k, x, p)
    f = cylinder_flows(k, s, q, s_dot, q_dot, xp_dot, PZ, PF, Pc, u, p)
    Q = f[F_PUMP] - f[F_PUMP_LEAK]
    QvZ = f[F_CHK_Z] + f[F_SH_Z] - f[F_REL_Z] + f[F_MK_Z]
    QvF = f[F_CHK_F] + f[F_SH_F] - f[F_REL_F] + f[F_MK_F]
    dPZ, dPF = pressure_rates(f[F_VZ], f[F_VF], Q, f[F_QD_Z], f[F_QD_F], f[F_QC1], f[F_QC2],
                              QvZ, QvF, f[F_LEAK], p[L.FLUID_beta_e])
    dx[o] = s_dot
    dx[o + 1] = sleeve / p[L.CYL_m_stage]
    dx[o + 2] = dPZ
    dx[o + 3] = dPF
    dx[o + 4] = r_b
    dx[o + 5] = r_s
    dx[o + 6] = r_q
    dx[o + 7] = r_e
    if p[L.CHG_supply] == L.SUPPLY_UNLIMITED:
        # not used by the valves: relaxes to P_charge at the node's relief rate, so
        # that the linear models carry no spurious integrator (it starts there)
        dx[_CHG0 + k] = (p[L.FLUID_P_charge] - x[_CHG0 + k]) * p[L.FLUID_beta_e] \
            * _charge_relief(p)[0] / p[L.CHG_volume]
    else:
        q_node = (f[F_CPUMP] - f[F_CRELIEF] - f[F_CHK_Z] - f[F_CHK_F] - f[F_SH_Z]
                  - f[F_SH_F])
        V0, P0, n, w = _accumulator(p)
        dx[_CHG0 + k] = charge_pressure_rate(q_node, Pc, p[L.CHG_volume], V0, P0, n, w,
                                             p[L.FLUID_beta_e])
    return thrust, _seal_friction(k, xp_dot, p), n_stage + n_end


@njit
def _cylinders(x, xp1, xp2, xp1_dot, xp2_dot, u1, u2, p, dx):
    """Both cylinders (rates into dx): net thrusts, thrusts, frictions and F_N of each.

    A loop over k rather than two calls with the constants 0 and 1, which
    numba would type as two literals and compile :func:`_cylinder` twice.
    """
    # float(): a tuple indexed by a loop variable must be homogeneous, and
    # the commands may come in as integers
    xp, xpd, u = (xp1, xp2), (xp1_dot, xp2_dot), (float(u1), float(u2))
    f = np.empty(6)
    for k in range(2):
        f[k], f[2 + k], f[4 + k] = _cylinder(k, x, xp[k], xpd[k], u[k], p, dx)
    return f[0] - f[2], f[1] - f[3], f[0], f[1], f[2], f[3], f[4], f[5]


@njit
def plant_rhs(t, x, u1, u2, d, p):
    """State derivative of the plant.

    Parameters
    ----------
    t : float
        Time [s] (the plant is time invariant; kept for the (t, x, u) convention).
    x : ndarray, shape (24,)
        State, see :data:`STATE_NAMES`.
    u1, u2 : float
        Pump commands [V].
    d : float
        External moment d(t) of Eq. 3 [N m] (opposing erection when positive).
    p : ndarray
        Packed parameters (:func:`erectctl.model.packing.pack`).

    Returns
    -------
    ndarray, shape (24,)
    """
    return plant_rhs_at(t, x, u1, u2, d, p, cylinder_kinematics(x, p))


@njit
def plant_rhs_at(t, x, u1, u2, d, p, kin):
    """:func:`plant_rhs` with ``kin``, the tuple of :func:`cylinder_kinematics` at ``x``,
    given (a fused loop computes it once for the measurements and the plant)."""
    dx = np.empty(N_STATES)
    xp1, xp2, xp1_dot, xp2_dot, tau, _dtau, _xi, _xi_dot = kin
    net1, net2 = _cylinders(x, xp1, xp2, xp1_dot, xp2_dot, u1, u2, p, dx)[:2]
    theta_dot = x[1]
    moment = (tau * (net1 + net2) - gravity_moment(x[0], p) - p[L.LOAD_B] * theta_dot
              - p[L.LOAD_A_f] * smooth_sign(theta_dot, p[L.LOAD_eps_f]) - d)
    unbalance = net2 * p[L.TW_l2] - net1 * p[L.TW_l1]
    psi = p[L.TW_psi]
    dx[0] = theta_dot
    dx[1] = moment / p[L.LOAD_J]
    dx[2] = x[3]
    dx[3] = (unbalance * math.cos(psi) - p[L.TW_K_w1] * x[2] - p[L.TW_c_w1] * x[3]) / p[L.TW_J1]
    dx[4] = x[5]
    dx[5] = (unbalance * math.sin(psi) - p[L.TW_K_w2] * x[4] - p[L.TW_c_w2] * x[5]) / p[L.TW_J2]
    return dx


@njit
def plant_outputs(x, p):
    """Measured and derived signals, in the order of :data:`OUTPUT_NAMES`.

    They depend on the state only (no feedthrough of u or d), so the plant
    closes loops without algebraic loops.
    """
    return plant_outputs_at(x, p, cylinder_kinematics(x, p))


@njit
def plant_outputs_at(x, p, kin):
    """:func:`plant_outputs` with ``kin``, the tuple of :func:`cylinder_kinematics` at
    ``x``, given."""
    y = np.empty(N_OUTPUTS)
    scratch = np.empty(N_STATES)
    xp1, xp2, xp1_dot, xp2_dot, _tau, _dtau, xi, _xi_dot = kin
    _n1, _n2, F1, F2, Fr1, Fr2, FN1, FN2 = _cylinders(x, xp1, xp2, xp1_dot, xp2_dot, 0.0, 0.0,
                                                       p, scratch)
    o1, o2 = _CYL0, _CYL0 + _NCYL
    y[0], y[1] = x[0], x[1]
    y[2], y[3], y[4], y[5] = xp1, xp2, xp1_dot, xp2_dot
    y[6], y[7], y[8], y[9] = x[o1 + 2], x[o1 + 3], x[o2 + 2], x[o2 + 3]
    y[10], y[11] = F1, F2
    y[12] = xp1 - xp2
    y[13] = xi
    y[14] = (F2 - Fr2) * p[L.TW_l2] - (F1 - Fr1) * p[L.TW_l1]
    y[15], y[16] = x[o1], x[o2]
    y[17], y[18] = FN1, FN2
    return y


@njit
def plant_energy(x, p):
    """Total stored energy [J]: kinetic, gravity, twist springs, contacts, oil and
    the charge circuits of the limited supply (their oil and accumulator gas,
    :func:`charge_node_energy`).

    Conserved by :func:`plant_rhs` when friction, damping, leakage, valves,
    replenishment, pumps and the disturbance are off (the energy-balance test).
    """
    xp1, xp2, _a, _b, _tau, _dtau, _xi, _xid = cylinder_kinematics(x, p)
    e = 0.5 * p[L.LOAD_J] * x[1] ** 2 + 0.5 * p[L.TW_J1] * x[3] ** 2 \
        + 0.5 * p[L.TW_J2] * x[5] ** 2
    e += p[L.LOAD_m] * p[L.LOAD_g] * p[L.LOAD_L8] * math.sin(p[L.LOAD_beta2] + x[0])
    e += 0.5 * p[L.TW_K_w1] * x[2] ** 2 + 0.5 * p[L.TW_K_w2] * x[4] ** 2
    Ka, Kb, n = p[L.COL_K_a], p[L.COL_K_b], p[L.COL_n]
    for k in range(2):
        o = _CYL0 + _NCYL * k
        xp = xp1 if k == 0 else xp2
        s, q = x[o], xp - x[o]
        e += 0.5 * p[L.CYL_m_stage] * x[o + 1] ** 2
        e += contact_energy(-s, Ka, n) + contact_energy(s - p[L.CYL_stroke1], Kb, n)
        e += contact_energy(-q, Ka, n) + contact_energy(q - p[L.CYL_stroke2], Kb, n)
        VZ, VF = chamber_volumes(s, q, p[L.CYL_A1Z], p[L.CYL_A1F], p[L.CYL_A2Z],
                                 p[L.CYL_A2F], p[L.CYL_V0Z] + p[L.CYL_V_line],
                                 p[L.CYL_V0F] + p[L.CYL_V_line])
        e += fluid_energy(x[o + 2], VZ, p[L.FLUID_beta_e])
        e += fluid_energy(x[o + 3], VF, p[L.FLUID_beta_e])
        if p[L.CHG_supply] != L.SUPPLY_UNLIMITED:
            e += charge_node_energy(x[_CHG0 + k], p)
    return e


# ---------------------------------------------------------------------------
# Power audit: the power of every element and the rates of the stored energies.
# ---------------------------------------------------------------------------

#: Per-cylinder elements of :func:`plant_powers` (suffix 1, 2), then the global ones.
_CYL_POWERS = ("pump", "pump_leak", "cyl_leak", "charge_check", "shuttle", "relief",
               "makeup", "ideal_valve", "charge_supply", "tank", "seal", "contact",
               "charge_pump", "charge_relief")
POWER_NAMES = tuple(f"{n}{k}" for n in _CYL_POWERS for k in (1, 2)) + (
    "load_friction", "twist_damping", "disturbance")
N_POWERS = len(POWER_NAMES)
#: Stored energies whose rates :func:`plant_storage_rates` returns.
STORAGE_NAMES = ("kinetic", "gravity", "twist_spring", "contact_elastic", "oil",
                 "charge_circuit")
N_STORAGE = len(STORAGE_NAMES)


@njit
def _contact_elastic(s, s_dot, q, q_dot, p):
    """Elastic parts K delta^n of the four stop forces of one cylinder and the
    penetration rates (base, stage, seat, end) (Eq. 5 with zeta = 0)."""
    Ka, Kb, n, vmin = p[L.COL_K_a], p[L.COL_K_b], p[L.COL_n], p[L.COL_v0_min]
    d_base, d_stage = -s, s - p[L.CYL_stroke1]
    d_seat, d_end = -q, q - p[L.CYL_stroke2]
    e = np.empty(4)
    r = np.empty(4)
    e[0] = contact_force(d_base, -s_dot, vmin, Ka, n, 0.0, vmin)
    e[1] = contact_force(d_stage, s_dot, vmin, Kb, n, 0.0, vmin)
    e[2] = contact_force(d_seat, -q_dot, vmin, Ka, n, 0.0, vmin)
    e[3] = contact_force(d_end, q_dot, vmin, Kb, n, 0.0, vmin)
    r[0], r[1], r[2], r[3] = -s_dot, s_dot, -q_dot, q_dot
    return e, r


@njit
def plant_powers(t, x, u1, u2, d, p):
    """Power [W] that each element of the plant delivers to the stored energy.

    Indexed as :data:`POWER_NAMES`.  Passive elements (leakage, valves,
    friction, contact damping, twist damping, the charge relief) are <= 0;
    the sources are the pumps (hydraulic power (h(P_Z) - h(P_F)) Q_disp,
    negative while the load drives them), the charge pumps ((h(P_c) -
    h(P_min)) Q_charge_pump, limited supply), the charge supply (the
    unlimited idealisation: h(P_charge) times the net flow it gives the
    lines, negative into its relief; with the limited supply only the Eq. 15
    flows, which stay an ideal source), the tank (h(P_min) times what it
    gives: make-up and charge-pump suction in, relief flows out) and the
    disturbance (-d theta_dot).  The charge circuits' oil and gas are a
    stored energy (``charge_circuit`` of :func:`plant_storage_rates`), from
    which the charge checks and the shuttle feed the lines.  ``ideal_valve``
    is the Eq. 15 flow source taken as a valve from the charge circuit:
    -(h(P_c) - h(P)) Q_c, which is positive (not passive) whenever it feeds a
    chamber above the charge pressure.
    The sum equals the sum of :func:`plant_storage_rates` (the balance).
    Flows and forces come from the functions plant_rhs uses
    (:func:`cylinder_flows`, the contact and friction laws).
    """
    out = np.zeros(N_POWERS)
    xp1, xp2, xp1_dot, xp2_dot, _tau, _dtau, _xi, _xid = cylinder_kinematics(x, p)
    beta = p[L.FLUID_beta_e]
    ht = oil_potential(p[L.FLUID_P_min], beta)
    unlimited = p[L.CHG_supply] == L.SUPPLY_UNLIMITED
    u = (float(u1), float(u2))
    xps, xpds = (xp1, xp2), (xp1_dot, xp2_dot)
    for k in range(2):
        o = _CYL0 + _NCYL * k
        s, s_dot, PZ, PF = x[o], x[o + 1], x[o + 2], x[o + 3]
        q, q_dot = xps[k] - s, xpds[k] - s_dot
        Pc = charge_pressure(k, x, p)
        f = cylinder_flows(k, s, q, s_dot, q_dot, xpds[k], PZ, PF, Pc, u[k], p)
        hz, hf, hc = oil_potential(PZ, beta), oil_potential(PF, beta), oil_potential(Pc, beta)
        c = (hc - hz, hc - hf)
        out[0 + k] = (hz - hf) * f[F_PUMP]
        out[2 + k] = -(hz - hf) * f[F_PUMP_LEAK]
        out[4 + k] = -(hz - hf) * f[F_LEAK]
        out[6 + k] = -c[0] * f[F_CHK_Z] - c[1] * f[F_CHK_F]
        out[8 + k] = -c[0] * f[F_SH_Z] - c[1] * f[F_SH_F]
        out[10 + k] = -(hz - ht) * f[F_REL_Z] - (hf - ht) * f[F_REL_F]
        out[12 + k] = -(ht - hz) * f[F_MK_Z] - (ht - hf) * f[F_MK_F]
        out[14 + k] = -c[0] * f[F_QC1] - c[1] * f[F_QC2]
        if unlimited:
            out[16 + k] = hc * (f[F_CHK_Z] + f[F_CHK_F] + f[F_SH_Z] + f[F_SH_F] + f[F_QC1]
                                + f[F_QC2])
        else:
            out[16 + k] = hc * (f[F_QC1] + f[F_QC2])
        out[18 + k] = ht * (f[F_MK_Z] + f[F_MK_F] - f[F_REL_Z] - f[F_REL_F] + f[F_CPUMP]
                            - f[F_CRELIEF])
        out[20 + k] = -_seal_friction(k, xpds[k], p) * xpds[k]
        forces = _contacts(s, s_dot, q, q_dot, x[o + 4], x[o + 5], x[o + 6], x[o + 7], p)
        elastic, rates = _contact_elastic(s, s_dot, q, q_dot, p)
        diss = 0.0
        for j in range(4):
            diss -= (forces[j] - elastic[j]) * rates[j]
        out[22 + k] = diss
        out[24 + k] = (hc - ht) * f[F_CPUMP]
        out[26 + k] = -(hc - ht) * f[F_CRELIEF]
    theta_dot = x[1]
    out[28] = -(p[L.LOAD_B] * theta_dot
                + p[L.LOAD_A_f] * smooth_sign(theta_dot, p[L.LOAD_eps_f])) * theta_dot
    out[29] = -p[L.TW_c_w1] * x[3] ** 2 - p[L.TW_c_w2] * x[5] ** 2
    out[30] = -d * theta_dot
    return out


@njit
def plant_storage_rates(x, dx, p):
    """Rates [W] of the stored energies of :func:`plant_energy` along ``dx``.

    Indexed as :data:`STORAGE_NAMES`: kinetic, gravity, twist springs,
    contact springs, oil of the chambers and the charge circuits (their oil
    and accumulator gas, :func:`charge_node_energy`), each the chain rule of
    its term of plant_energy with the state rate dx (plant_rhs), so that
    sum(plant_powers) - sum(plant_storage_rates) = 0 checks the audit.
    """
    out = np.zeros(N_STORAGE)
    xp1, xp2, xp1_dot, xp2_dot, _tau, _dtau, _xi, _xid = cylinder_kinematics(x, p)
    out[0] = p[L.LOAD_J] * x[1] * dx[1] + p[L.TW_J1] * x[3] * dx[3] + p[L.TW_J2] * x[5] * dx[5]
    out[1] = gravity_moment(x[0], p) * x[1]
    out[2] = p[L.TW_K_w1] * x[2] * x[3] + p[L.TW_K_w2] * x[4] * x[5]
    beta = p[L.FLUID_beta_e]
    xps, xpds = (xp1, xp2), (xp1_dot, xp2_dot)
    for k in range(2):
        o = _CYL0 + _NCYL * k
        s, s_dot = x[o], x[o + 1]
        q, q_dot = xps[k] - s, xpds[k] - s_dot
        out[0] += p[L.CYL_m_stage] * s_dot * dx[o + 1]
        elastic, rates = _contact_elastic(s, s_dot, q, q_dot, p)
        for j in range(4):
            out[3] += elastic[j] * rates[j]
        VZ, VF = chamber_volumes(s, q, p[L.CYL_A1Z], p[L.CYL_A1F], p[L.CYL_A2Z], p[L.CYL_A2F],
                                 p[L.CYL_V0Z] + p[L.CYL_V_line], p[L.CYL_V0F] + p[L.CYL_V_line])
        QdZ, QdF = displaced_flows(s_dot, q_dot, p[L.CYL_A1Z], p[L.CYL_A1F], p[L.CYL_A2Z],
                                   p[L.CYL_A2F])
        for P, V, V_dot, P_dot in ((x[o + 2], VZ, QdZ, dx[o + 2]), (x[o + 3], VF, -QdF, dx[o + 3])):
            # d/dt [V e(P)] with e(P) = fluid_energy(P, 1, beta), e'(P) = expm1(P / beta)
            out[4] += V_dot * fluid_energy(P, 1.0, beta) + V * math.expm1(P / beta) * P_dot
        if p[L.CHG_supply] == L.SUPPLY_UNLIMITED:
            continue
        Pc, Pc_dot = x[_CHG0 + k], dx[_CHG0 + k]
        V0, P0, n, w = _accumulator(p)
        va, slope = accumulator_volume(Pc, V0, P0, n, w)
        # oil: d/dt [(V_c + V_a) e(P_c)]; gas: P_c dV_a/dt (accumulator_energy)
        out[5] += (slope * fluid_energy(Pc, 1.0, beta)
                   + (p[L.CHG_volume] + va) * math.expm1(Pc / beta) + Pc * slope) * Pc_dot
    return out
