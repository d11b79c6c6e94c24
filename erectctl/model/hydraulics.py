"""Pump-controlled hydraulics of one telescopic cylinder (paper Section 2.4, Eqs. 12-18).

The pressure equations generalise Eq. 18 to a cylinder whose two stages each
have their own position: with s the first-stage extension and q the
second-stage extension relative to the first,

    V_Z = V_0Z + A_1Z s + A_2Z q,     V_F = V_0F - A_1F s - A_2F q,

(V_0Z and V_0F include the line volume between pump and chamber),

so the chamber volumes stay continuous through the stage change and the
switch of Eq. 13 (A_1 while the first stage moves, A_2 after) emerges from
the mechanics instead of being imposed at x_p = l_s.  The displaced flows are
A_1Z s_dot + A_2Z q_dot and A_1F s_dot + A_2F q_dot.

Besides the paper's pump (Eq. 17) and leakage, the circuit (fluid.circuit)
is either the one as built ("charged"): charge check valves from a charge
circuit at P_charge into each line below P_charge, a shuttle valve tying the
lower-pressure line to the charge circuit, relief valves to tank and
anti-cavitation checks from tank -- every valve a conductance whose flow has
the sign of its pressure drop (:func:`check_valve_flow`), hence passive --
or the paper's ideal three-way valve of Eq. 15 (``replenish_flows``, a flow
source that is not passive) with a weak shuttle ("ideal").  docs/model.md,
Section 4, says which valve does what.

The charge circuit of each cylinder (charge.supply) is either "limited" (the
default): a node of oil volume V_c at the pressure state P_c, fed by a
constant-speed charge pump (:func:`charge_pump_flow`), drained by its relief
to tank (:func:`charge_relief_flow`, set by :func:`charge_relief_crack` so
that it passes the whole charge flow at P_charge) and optionally buffered by
a gas accumulator (:func:`accumulator_volume`, :func:`accumulator_energy`;
the node's pressure rate is :func:`charge_pressure_rate`); or "unlimited",
the earlier idealisation: a stiff source at P_charge that delivers any flow.

Energy bookkeeping: with the constant-bulk-modulus pressure equation the
stored oil energy is V e(P), e(P) = beta (exp(P/beta) - 1) - P
(:func:`fluid_energy`), and a flow Q entering a chamber at pressure P brings
the power h(P) Q with h(P) = P + e(P) = beta (exp(P/beta) - 1)
(:func:`oil_potential`: flow work plus the compression energy it carries).
A valve passing Q from pressure P_a to P_b therefore delivers
-(h(P_a) - h(P_b)) Q <= 0 whenever Q has the sign of P_a - P_b.
"""

import math

from .._jit import njit
from .smoothing import smooth_clip, smooth_pos, smooth_step

__all__ = ["pump_flow", "pump_displacement_flow", "pump_speed_gain", "chamber_volumes",
           "displaced_flows", "replenish_flows", "check_valve_flow", "charge_flows",
           "tank_flows", "valve_flows", "pressure_rates", "fluid_energy", "oil_potential",
           "charge_pump_flow", "charge_relief_conductance", "charge_relief_crack",
           "charge_relief_flow",
           "accumulator_volume", "accumulator_energy", "charge_pressure_rate"]


@njit
def pump_speed_gain(D_p, k_w):
    """Flow per volt of command D_p k_w / 60 [m^3/(s V)] (k_w is in rpm/V)."""
    return D_p * k_w / 60.0


@njit
def pump_flow(u, dP, D_p, k_w, C_p, u_max, eps_u):
    """Pump flow Q of Eq. 17 [m^3/s] for command ``u`` [V].

    Q = D_p k_w sat(u) / 60 - C_p (P_Z - P_F), with the command smoothly
    saturated at +-u_max (corner width eps_u [V]).
    """
    return pump_displacement_flow(u, D_p, k_w, u_max, eps_u) - C_p * dP


@njit
def pump_displacement_flow(u, D_p, k_w, u_max, eps_u):
    """Displacement flow D_p k_w sat(u) / 60 of the pump, F line to Z line [m^3/s].

    The pump's hydraulic power is (h(P_Z) - h(P_F)) times this flow (negative
    while the load drives the pump as a motor); its leakage C_p (P_Z - P_F)
    is a separate, dissipative path.
    """
    return pump_speed_gain(D_p, k_w) * smooth_clip(u, u_max, eps_u)


@njit
def chamber_volumes(s, q, A1Z, A1F, A2Z, A2F, V0Z, V0F):
    """Piston- and rod-side volumes (V_Z, V_F) [m^3] at stage positions s, q [m].

    V0Z, V0F are the volumes at s = q = 0, lines included.
    """
    return V0Z + A1Z * s + A2Z * q, V0F - A1F * s - A2F * q


@njit
def displaced_flows(s_dot, q_dot, A1Z, A1F, A2Z, A2F):
    """Flows displaced by the pistons (into Z, out of F) [m^3/s] (the A x_p_dot terms)."""
    return A1Z * s_dot + A2Z * q_dot, A1F * s_dot + A2F * q_dot


@njit
def replenish_flows(QdZ, QdF, xp_dot, gain, eps_sm):
    """Drain and replenish flows (Q_c1 into Z, Q_c2 into F) of Eq. 15 [m^3/s].

    Q_c1 = x_p_dot (A_Z - A_F) sm(-x_p_dot), Q_c2 = x_p_dot (A_Z - A_F) sm(x_p_dot),
    with (A_Z - A_F) x_p_dot = QdZ - QdF and sm smoothed with width eps_sm [m/s].
    ``gain`` scales both (1 is the paper's ideal three-way valve).
    """
    mismatch = gain * (QdZ - QdF)
    return mismatch * smooth_step(-xp_dot, eps_sm), mismatch * smooth_step(xp_dot, eps_sm)


@njit
def check_valve_flow(P_up, P_down, G, width):
    """Flow of a smoothed check valve from pressure P_up to P_down [m^3/s].

    Q = G (P_up - P_down) sm((P_up - P_down) / width): a conductance G
    [m^3/(s Pa)] times an opening in (0, 1) that closes over ``width`` [Pa]
    when the drop reverses.  Q always has the sign of P_up - P_down (inside
    the band a little back flow leaks), so the valve is passive: it
    dissipates (h(P_up) - h(P_down)) Q >= 0.
    """
    dp = P_up - P_down
    return G * dp * smooth_step(dp, width)


@njit
def charge_flows(PZ, PF, P_charge, G_charge, G_shuttle, P_shift, eps_p):
    """Flows from the charge circuit into (Z, Z, F, F) [m^3/s]: checks, then shuttle.

    * charge check valves: G_charge (P_charge - P) sm((P_charge - P)/eps_p)
      into each line while it is below P_charge (:func:`check_valve_flow`);
    * shuttle valve (spring centred): the lower-pressure line is connected to
      the charge circuit once the other line is higher by the shift pressure
      P_shift, G_shuttle (P_charge - P) sm((P_other - P - P_shift)/eps_p): oil
      enters it below P_charge and leaves it above (through the charge relief
      to tank); centred, both lines are blocked.

    Returns
    -------
    chk_Z, chk_F, sh_Z, sh_F : float
    """
    chk_z = check_valve_flow(P_charge, PZ, G_charge, eps_p)
    chk_f = check_valve_flow(P_charge, PF, G_charge, eps_p)
    sh_z = G_shuttle * (P_charge - PZ) * smooth_step(PF - PZ - P_shift, eps_p)
    sh_f = G_shuttle * (P_charge - PF) * smooth_step(PZ - PF - P_shift, eps_p)
    return chk_z, chk_f, sh_z, sh_f


@njit
def tank_flows(PZ, PF, P_relief, G_relief, P_min, G_makeup, eps_p):
    """Relief flows to tank and anti-cavitation flows from tank [m^3/s].

    * relief (out of each chamber): G_relief softplus(P - P_relief) at width eps_p;
    * anti-cavitation check from the tank at P_min (into each chamber):
      :func:`check_valve_flow` with G_makeup and width eps_p / 10 (so that it
      is shut at the charge pressure).

    Returns
    -------
    rel_Z, rel_F, mk_Z, mk_F : float
        Relief flows (out, >= 0) and make-up flows (in).
    """
    rel_z = G_relief * smooth_pos(PZ - P_relief, eps_p)
    rel_f = G_relief * smooth_pos(PF - P_relief, eps_p)
    mk_z = check_valve_flow(P_min, PZ, G_makeup, 0.1 * eps_p)
    mk_f = check_valve_flow(P_min, PF, G_makeup, 0.1 * eps_p)
    return rel_z, rel_f, mk_z, mk_f


@njit
def valve_flows(PZ, PF, P_relief, G_relief, P_charge, G_shuttle, P_min, G_makeup, eps_p,
                G_charge, P_shift):
    """Net valve flows into (Z, F) [m^3/s]: charge checks, shuttle, relief, make-up.

    The sum of :func:`charge_flows` and :func:`tank_flows`.
    """
    chk_z, chk_f, sh_z, sh_f = charge_flows(PZ, PF, P_charge, G_charge, G_shuttle, P_shift,
                                            eps_p)
    rel_z, rel_f, mk_z, mk_f = tank_flows(PZ, PF, P_relief, G_relief, P_min, G_makeup, eps_p)
    return chk_z + sh_z - rel_z + mk_z, chk_f + sh_f - rel_f + mk_f


@njit
def pressure_rates(VZ, VF, Q, QdZ, QdF, Qc1, Qc2, QvZ, QvF, leak, beta_e):
    """Chamber pressure rates of Eq. 18 [Pa/s].

    V_Z/beta P_Z_dot = Q + Q_c1 + Q_vZ - QdZ - Q_leak
    V_F/beta P_F_dot = -Q + Q_c2 + Q_vF + QdF + Q_leak

    with the internal leakage Q_leak = C_t (P_Z - P_F) (Z to F) passed in, as
    computed once by :func:`erectctl.model.dynamics.cylinder_flows` (the power
    audit reads the same value).
    """
    dPZ = beta_e / VZ * (Q + Qc1 + QvZ - QdZ - leak)
    dPF = beta_e / VF * (-Q + Qc2 + QvF + QdF + leak)
    return dPZ, dPF


@njit
def fluid_energy(P, V, beta_e):
    """Energy stored by compressing oil to absolute pressure P in volume V [J].

    E = V (beta (exp(P/beta) - 1) - P), which is ~ V P^2 / (2 beta) and is the
    exact potential of V P_dot = -beta V_dot, so that it closes the energy
    balance of the model.
    """
    return V * (beta_e * math.expm1(P / beta_e) - P)


@njit
def oil_potential(P, beta_e):
    """Power per unit flow h(P) = beta (exp(P/beta) - 1) [Pa] of oil entering at P.

    h = P + e(P): the flow work plus the compression energy per unit volume
    e(P) = fluid_energy(P, 1, beta) that the oil carries; with it the stored
    oil energy of :func:`fluid_energy` obeys d(V e)/dt = h(P) Q_in - P V_dot
    exactly along :func:`pressure_rates` (h ~ P (1 + P / (2 beta))).
    """
    return beta_e * math.expm1(P / beta_e)


# ---------------------------------------------------------------------------
# The charge circuit with a flow limit (charge.supply = "limited")
# ---------------------------------------------------------------------------

@njit
def charge_pump_flow(displacement, speed):
    """Flow of the constant-speed charge pump, tank to the charge node [m^3/s].

    displacement [m^3/rev] times speed [rpm] / 60.
    """
    return displacement * speed / 60.0


@njit
def charge_relief_conductance(Q_pump, ratio, P_charge, P_tank):
    """Full-open conductance [m^3/(s Pa)] of a charge relief sized to its pump.

    Fully open at P_charge it passes ``ratio`` times the pump's flow:
    G = ratio Q_pump / (P_charge - P_tank) (ratio > 1, so that it can pass the
    whole charge flow there).
    """
    return ratio * Q_pump / (P_charge - P_tank)


@njit
def charge_relief_crack(Q_pump, G, P_charge, P_tank, width):
    """Opening pressure [Pa] of the charge relief that passes ``Q_pump`` at ``P_charge``.

    A relief setting is quoted at a flow: this one is set so that, with the
    opening of :func:`charge_relief_flow`, G (P_charge - P_tank)
    sm((P_charge - P_crack)/width) = Q_pump, i.e. the node sits exactly at
    P_charge when the whole charge flow goes to tank (at a hold).  Needs
    G (P_charge - P_tank) > Q_pump (checked by the parameters).
    """
    y = Q_pump / (G * (P_charge - P_tank))
    return P_charge - width * math.atanh(2.0 * y - 1.0)


@njit
def charge_relief_flow(P, P_tank, G, P_crack, width):
    """Flow of the charge relief from the node at ``P`` to tank [m^3/s].

    Q = G (P - P_tank) sm((P - P_crack)/width): a pressure-opened valve of
    full-open conductance G [m^3/(s Pa)] whose opening rises from 0 to 1
    around P_crack.  Q has the sign of P - P_tank, so it is passive.
    """
    return G * (P - P_tank) * smooth_step(P - P_crack, width)


@njit
def _power_primitive(P, a):
    """A primitive of P^a [Pa^(a+1)] (log P for a = -1)."""
    if abs(a + 1.0) < 1e-12:
        return math.log(P)
    return P ** (a + 1.0) / (a + 1.0)


@njit
def accumulator_volume(P, V0, P0, n, width):
    """Oil volume in the gas accumulator [m^3] and its slope dV/dP [m^3/Pa].

    Polytropic gas P V_g^n = P0 V0^n (precharge P0 [Pa], gas volume V0 [m^3]
    at precharge, exponent n): above the precharge the oil volume is
    V0 - V_g, whose slope (V0/n) P0^(1/n) P^(-1/n-1) is ramped in linearly
    over ``width`` [Pa] above P0 so that it is continuous (the bladder
    lifting off its poppet); below P0 the accumulator is empty (0, 0).
    V0 = 0 is no accumulator.
    """
    if V0 <= 0.0 or P <= P0:
        return 0.0, 0.0
    m = 1.0 / n
    k = V0 * P0 ** m / n
    P1 = P0 + width
    Pb = min(P, P1)
    vol = k / width * (_power_primitive(Pb, -m) - _power_primitive(P0, -m)
                       - P0 * (_power_primitive(Pb, -m - 1.0) - _power_primitive(P0, -m - 1.0)))
    slope = k * P ** (-m - 1.0) * min((P - P0) / width, 1.0)
    if P > P1:
        vol += k * (_power_primitive(P, -m - 1.0) - _power_primitive(P1, -m - 1.0))
    return vol, slope


@njit
def accumulator_energy(P, V0, P0, n, width):
    """Energy stored in the accumulator's gas at node pressure ``P`` [J].

    The integral of P dV_oil along :func:`accumulator_volume` from the
    precharge, in closed form: (P V_g - P0 V0)/(n - 1) of the polytropic gas
    but for the ramp; its rate is P dV/dP P_dot exactly.
    """
    if V0 <= 0.0 or P <= P0:
        return 0.0
    m = 1.0 / n
    k = V0 * P0 ** m / n
    P1 = P0 + width
    Pb = min(P, P1)
    e = k / width * (_power_primitive(Pb, 1.0 - m) - _power_primitive(P0, 1.0 - m)
                     - P0 * (_power_primitive(Pb, -m) - _power_primitive(P0, -m)))
    if P > P1:
        e += k * (_power_primitive(P, -m) - _power_primitive(P1, -m))
    return e


@njit
def charge_pressure_rate(Q_in, P, V_node, V0, P0, n, width, beta_e):
    """Pressure rate of the charge node [Pa/s] for the net inflow ``Q_in`` [m^3/s].

    (V_node + V_a)/beta P_dot + dV_a/dP P_dot = Q_in: the oil of the node
    (V_node, the accumulator's oil V_a) compresses with the bulk modulus and
    the accumulator's gas gives way (:func:`accumulator_volume`), so that the
    stored energy (V_node + V_a) e(P) + :func:`accumulator_energy` changes at
    h(P) Q_in exactly.
    """
    va, slope = accumulator_volume(P, V0, P0, n, width)
    return Q_in / ((V_node + va) / beta_e + slope)
