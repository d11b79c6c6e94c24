"""Collision compensation of the model-based controllers: where it acts, and the switch.

The paper credits its stage-change and in-position performance to the
compensation of the collision forces F_0N (Section 4).  Our reading of it
(:data:`CollisionCompensation.PAPER`) evaluates the end stop along the
reference, which ends exactly at full stroke, so that part is identically
zero; only the retracted stop at the measured angle acts, at lift-off.  The
terms here act where the paper says, from signals a controller has:

* **stage change** (:func:`stage_change_compensation`): the nominal model's
  stage-change stop.  With the rigid nominal extension the stop's reaction
  on the cylinder is the annulus force it takes over when the first stage
  lands, (A_1Z - A_2Z) P_Z ~ (A_1Z/A_2Z - 1) F at the thrust F: that is the
  area switch of Eq. 13, and the piston pressure must rise by
  F (1/A_2Z - 1/A_1Z) to keep the thrust.  The term asks for a fraction
  lambda of that reaction as extra thrust during the last T_p seconds before
  the reference reaches the stage change, so that part of the pressure rise
  is built before the switch, and removes it across the switch; a function
  of the reference only (like F_d of Eq. 25), with its exact derivative;
* **in position** (:func:`in_position_compensation`): the nominal end-stop
  force at the measured angle taken off the thrust (-2 F_end): pushing into
  the stop lowers the thrust.  The paper's sign, +2 F_0N at the measured
  angle, is a positive feedback that latched RFC-TAS (docs/model.md).

T_p is derived, not tuned (:func:`stage_prebuild_time`), and so is the
default lambda (:func:`derived_stage_lambda`); the comparison report
measures the sensitivity to lambda in closed loop (docs/model.md Section 9).

Layer: controllers.  Imports the model layer and the nominal model.
"""

import enum

import numpy as np

from .._jit import njit
from ..errors import ParameterError
from ..model import packing as L
from ..model.hydraulics import pump_speed_gain
from ..model.kinematics import extension_and_lever_arm
from ..model.smoothing import smooth_step
from .nominal import reference_thrust

__all__ = ["CollisionCompensation", "COLLISION_CODES", "COLL_OFF", "COLL_PAPER",
           "COLL_EVENTS", "COLL_FULL", "uses_paper_term", "uses_event_terms", "collision_mode",
           "stage_change_compensation", "in_position_compensation", "derived_stage_lambda",
           "stage_prebuild_time"]


class CollisionCompensation(str, enum.Enum):
    """Which collision-compensation terms the model-based controllers add to F_t.

    ``OFF``
        No F_0N term in the total thrust F_t.
    ``PAPER``
        Our reading of the paper's term 2 F_0N of Eq. 25: the end stop along
        the reference (identically zero, the reference ends at full stroke)
        and the retracted stop at the measured angle.  It acts at lift-off
        only.
    ``EVENTS``
        The compensation where the paper credits it: the stage-change
        pre-build (:func:`stage_change_compensation`) and the in-position
        unloading (:func:`in_position_compensation`), without the lift-off
        term.
    ``FULL``
        ``PAPER`` and ``EVENTS`` together.
    """

    OFF = "off"
    PAPER = "paper"
    EVENTS = "events"
    FULL = "full"


#: Packed codes of the modes (the controller vector's ``C_COLL_MODE``).
COLL_OFF, COLL_PAPER, COLL_EVENTS, COLL_FULL = 0.0, 1.0, 2.0, 3.0
COLLISION_CODES = {CollisionCompensation.OFF: COLL_OFF,
                   CollisionCompensation.PAPER: COLL_PAPER,
                   CollisionCompensation.EVENTS: COLL_EVENTS,
                   CollisionCompensation.FULL: COLL_FULL}


@njit
def uses_paper_term(mode):
    """Whether the packed ``mode`` includes our reading of the paper's F_0N term."""
    return mode == COLL_PAPER or mode == COLL_FULL


@njit
def uses_event_terms(mode):
    """Whether the packed ``mode`` includes the stage-change and in-position terms."""
    return mode == COLL_EVENTS or mode == COLL_FULL


def collision_mode(value):
    """``value`` (a :class:`CollisionCompensation` or its string) as the enum member.

    Raises
    ------
    ParameterError
        Naming the value and the allowed ones.
    """
    try:
        return CollisionCompensation(value)
    except ValueError:
        allowed = ", ".join(repr(m.value) for m in CollisionCompensation)
        raise ParameterError(f"gains.collision = {value!r} is not one of {allowed}") from None


@njit
def stage_change_compensation(ref, thrust_d, thrust_d_dot, lam, t_pre, eps_stage, pn):
    """Stage-change compensation along the reference: pressure pre-build [N], [N/s].

        dF_t = lam (A1Z/A2Z - 1) F_d(x1d) w(T) S(d),
        T = d / v,  d = l_s - x_p(x1d),  v = tau(x1d) dx1d,
        w = sm(t_pre / 2 - T; t_pre / 4),  S = sm(d; eps_stage),

    (sm = smooth_step; (A1Z/A2Z - 1) F_d is the nominal stage stop's reaction
    at the thrust F_d, see the module docstring): it ramps up during the last
    ``t_pre`` seconds before the reference reaches the stage change and
    vanishes across the switch together with the nominal A1 area.

    Parameters
    ----------
    ref : ndarray (4,)
        Reference [x1d, dx1d, ddx1d, dddx1d].
    thrust_d, thrust_d_dot : float
        Reference thrust -F_d of Eq. 25 [N] and its rate [N/s].
    lam : float
        Fraction of the stage stop's reaction pre-built [-].
    t_pre : float
        Pre-build time T_p [s] (:func:`stage_prebuild_time`).
    eps_stage : float
        Width of the smoothed stage switch [m].
    pn : ndarray
        Nominal packed parameters.

    Returns
    -------
    comp, comp_dot : float
        Extra total thrust [N] and its exact time derivative [N/s].
    """
    if lam <= 0.0 or t_pre <= 0.0:
        return 0.0, 0.0
    geo = pn[L.MECH_L1:L.MECH_L6 + 1]
    xp_d, tau_d, dtau_d = extension_and_lever_arm(ref[0], geo)
    v = tau_d * ref[1]
    if v <= 1e-9:
        return 0.0, 0.0
    v_dot = dtau_d * ref[1] * ref[1] + tau_d * ref[2]
    d = pn[L.CYL_stroke1] - xp_d
    d_dot = -v
    T = d / v
    T_dot = d_dot / v - d * v_dot / (v * v)
    width = 0.25 * t_pre
    w = smooth_step(0.5 * t_pre - T, width)
    th = 2.0 * w - 1.0
    w_dot = -(1.0 - th * th) / (2.0 * width) * T_dot
    S = smooth_step(d, eps_stage)
    th2 = 2.0 * S - 1.0
    S_dot = (1.0 - th2 * th2) / (2.0 * eps_stage) * d_dot
    ratio = lam * (pn[L.CYL_A1Z] / pn[L.CYL_A2Z] - 1.0)
    comp = ratio * thrust_d * w * S
    comp_dot = ratio * (thrust_d_dot * w * S + thrust_d * (w_dot * S + w * S_dot))
    return comp, comp_dot


@njit
def in_position_compensation(f_end):
    """In-position unloading term [N]: -2 F_end at the measured angle.

    The nominal end stop's force at the measured angle (both cylinders)
    taken off the thrust, so that pushing into the stop lowers the thrust
    (negative feedback).  Its rate is left to the robust terms, like the
    other stop rates.
    """
    return -2.0 * f_end


def derived_stage_lambda(nominal):
    """The pre-built fraction lambda = A2Z / (A1Z + A2Z) of the nominal areas [-].

    A pressure rise dP that the flow-limited pump spreads over the switch
    leaves, with a fraction lambda of it built before the switch, an excess
    thrust A1Z lambda dP just before (the first stage still drives) and a
    deficit A2Z (1 - lambda) dP just after (the second stage drives);
    lambda = A2Z / (A1Z + A2Z) makes the two equal, the smallest largest
    thrust error of an open-loop feedforward.  It ignores the tracking loop's
    reaction to the excess, which the report's sweep measures.
    """
    pn = nominal.packed()
    return float(pn[L.CYL_A2Z] / (pn[L.CYL_A1Z] + pn[L.CYL_A2Z]))


def stage_prebuild_time(traj, nominal, lam, flow_share=0.5):
    """Pre-build time T_p of :func:`stage_change_compensation` for one reference [s].

    From the nominal model at the instant the reference reaches the stage
    change (x_p(x1d) = l_s): per-cylinder thrust F_c = F_d / 2, the
    piston-pressure rise dP = F_c (1/A2Z - 1/A1Z), the volume to compress
    lam V_Z(l_s) dP / beta_e, and the pump's spare flow
    Q_spare = D_p k_w u_max / 60 - A1Z v.  The ramp w of the compensation
    peaks at twice its mean rate, so asking at most ``flow_share`` of the
    spare flow gives T_p = 2 lam V_Z dP / (beta_e flow_share Q_spare).
    0 when the reference never reaches the stage change or lam is 0.

    Parameters
    ----------
    traj : erectctl.controllers.trajectory.Trajectory
    nominal : Parameters
    lam : float
        Fraction of the stage stop's reaction pre-built [-].
    flow_share : float
        Share of the spare pump flow the pre-build may use [-].
    """
    if not 0.0 < flow_share <= 1.0:
        raise ParameterError(f"flow_share = {flow_share!r} is outside (0, 1]")
    lam = float(lam)
    if lam <= 0.0:
        return 0.0
    pn = nominal.packed()
    geo = pn[L.MECH_L1:L.MECH_L6 + 1]
    t = np.linspace(0.0, traj.duration, 20001)
    R = traj(t)
    xp = np.array([extension_and_lever_arm(x, geo)[0] for x in R[0]])
    if not np.any(xp >= pn[L.CYL_stroke1]):
        return 0.0
    i = int(np.argmax(xp >= pn[L.CYL_stroke1]))
    ref = np.ascontiguousarray(R[:, i])
    tau = extension_and_lever_arm(ref[0], geo)[1]
    v = tau * ref[1]
    Fc = 0.5 * reference_thrust(ref, pn)[0]
    dP = Fc * (1.0 / pn[L.CYL_A2Z] - 1.0 / pn[L.CYL_A1Z])
    VZ = pn[L.CYL_V0Z] + pn[L.CYL_V_line] + pn[L.CYL_A1Z] * pn[L.CYL_stroke1]
    q_max = pump_speed_gain(pn[L.PUMP_D_p], pn[L.PUMP_k_w]) * pn[L.PUMP_u_max]
    spare = q_max - pn[L.CYL_A1Z] * v
    if spare <= 0.0:
        return 0.0
    return 2.0 * lam * VZ * dP / (pn[L.FLUID_beta_e] * flow_share * spare)
