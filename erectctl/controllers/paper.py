"""The paper's four controllers, defined through the controller protocol.

RISE-NN-TAS, RISE-TAS and RFC-TAS share one law, :func:`rise_tas_law`: the
backstepping thrust of :func:`erectctl.controllers.rise.rise_law` (with or
without the network, with or without the robust terms, as the controller
vector says), the thrust allocation of Eq. 37 and the flows and pump
commands of Eqs. 46-49.  PID-CC is :func:`pid_cc`.  :func:`paper_controller`
builds the :class:`~erectctl.controllers.protocol.Controller` of each, so
that the blocks, both engines and the linear analysis run them exactly as
they run a user's controller.

Layer: controllers.
"""

import math

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike

from .._jit import njit
from ..errors import OperatingPointError, ParameterError
from ..model import packing as L
from ..model.kinematics import cylinder_extension, extension_and_lever_arm, lever_arm
from ..model.parameters import Parameters
from .adaptive_allocation import AllocationAdaptation, adaptive_allocation_law
from .allocation import allocation_law
from .flow import flow_law_at
from .gainfile import GainSet, coerce_gains
from .gains import (C_AW_MODE, C_AW_WIDTH, C_BETA, C_COLL_LAMBDA, C_COLL_MODE, C_COLL_TP,
                    C_EPS_SIGN, C_EPS_STAGE, C_GAMMA, C_K1, C_K2, C_K3, C_K4, C_KR, C_KS,
                    C_NN_N, C_NN_OFFSET, C_NN_SCALE, C_NN_UNITS, C_NN_WIDTH, C_NOMINAL, P_KC,
                    P_KD, P_KI, P_KP, P_NOMINAL, check_controller, paper_controller_vector,
                    pid_vector)
from .gains import Gains, PIDGains
from .nn import N_INPUT, RBFNetwork
from .nominal import nominal_areas, nominal_inertia, nominal_thrust, resolve_models
from .pid import pid_cc_law
from .protocol import Controller
from .trajectory import Trajectory
from .rise import (RISE_FIXED_STATES, anti_windup_factor, apply_anti_windup, rise_law,
                   rise_law_at)

__all__ = ["rise_tas_law", "rise_tas_adaptive_law", "pid_cc", "paper_controller",
           "RISE_TAS_MEASUREMENTS", "RISE_TAS_OUTPUTS", "RISE_TAS_ADAPTIVE_MEASUREMENTS",
           "RISE_TAS_ADAPTIVE_OUTPUTS", "PID_CC_MEASUREMENTS", "PID_CC_OUTPUTS"]

#: What the model-based laws read: the angle, its rate and the four pressures.
RISE_TAS_MEASUREMENTS = ("theta", "theta_dot", "P_Z1", "P_F1", "P_Z2", "P_F2")
#: Their outputs: the commands, then the diagnostics of Eqs. 22, 36, 37, 46-47.
RISE_TAS_OUTPUTS = ("u1", "u2", "F_t", "F_t_dot", "z1", "z2", "nn_thrust", "alpha3",
                    "alpha4", "z3", "z4")
#: What PID-CC reads: the angle, its rate and the two extensions.
PID_CC_MEASUREMENTS = ("theta", "theta_dot", "xp1", "xp2")
PID_CC_OUTPUTS = ("u1", "u2", "e", "e_sync")

# state scales [rad/s^2], [m/s], [m/s], [rad/s^2]; [rad s]
_RISE_SCALE, _MEMORY_SCALE, _W_SCALE, _INT_SCALE = 1.0, 0.1, 1.0, 1e-2


@njit
def _pump_commands(a3, a3d, a4, a4d, k3, k4, xp_dot, areas, meas, pn):
    """(u1, z3, u2, z4) of Eqs. 46-49 for the allocated thrusts and their rates."""
    u1, z3 = flow_law_at(a3, a3d, k3, xp_dot, areas, meas[2], meas[3], pn)
    u2, z4 = flow_law_at(a4, a4d, k4, xp_dot, areas, meas[4], meas[5], pn)
    return u1, z3, u2, z4


@njit
def rise_tas_law(t, xc, ref, meas, cp, y, dxc):
    """RISE-NN-TAS, RISE-TAS and RFC-TAS: Eqs. 21-37 and 46-49 in one law.

    ``meas`` = [theta, theta_dot, P_Z1, P_F1, P_Z2, P_F2]; ``cp`` the
    vector of :func:`erectctl.controllers.gains.controller_vector`; ``y`` =
    [u1, u2 [V], F_t [N], F_t_dot [N/s], z1 [rad], z2 [rad/s], nn_thrust [N],
    alpha3, alpha4 [N], z3, z4 [N]].

    With ``Gains(anti_windup="freeze")`` (ours, not the paper's) the
    commands of this law decide the fraction of
    :func:`~erectctl.controllers.rise.anti_windup_factor`; when it is
    nonzero the integral actions' rates are scaled
    (:func:`~erectctl.controllers.rise.apply_anti_windup`) and the allocation
    and flows are evaluated again with the F_t_dot of the frozen states.
    """
    pn = cp[C_NOMINAL:]
    # the nominal kinematics of the measured angle, once for the thrust and both flows
    xp, tau, dtau = extension_and_lever_arm(meas[0], pn[L.MECH_L1:L.MECH_L6 + 1])
    areas = nominal_areas(xp, pn, cp[C_EPS_STAGE])
    out, drise, rate = rise_law_at(xc, ref, meas, cp, xp, tau, dtau, areas)
    alpha = allocation_law(out[0], out[1], pn[L.TW_l1], pn[L.TW_l2])
    xp_dot = tau * meas[1]
    u1, z3, u2, z4 = _pump_commands(alpha[0], alpha[2], alpha[1], alpha[3], cp[C_K3],
                                    cp[C_K4], xp_dot, areas, meas, pn)
    if cp[C_AW_MODE] != 0.0:
        f = anti_windup_factor(u1, u2, out[3], pn[L.PUMP_u_max], cp[C_AW_WIDTH])
        if f > 0.0:
            apply_anti_windup(out, drise, rate, f)
            alpha = allocation_law(out[0], out[1], pn[L.TW_l1], pn[L.TW_l2])
            u1, z3, u2, z4 = _pump_commands(alpha[0], alpha[2], alpha[1], alpha[3],
                                            cp[C_K3], cp[C_K4], xp_dot, areas, meas, pn)
    y[0], y[1] = u1, u2
    y[2], y[3], y[4], y[5], y[6] = out[0], out[1], out[2], out[3], out[4]
    y[7], y[8], y[9], y[10] = alpha[0], alpha[1], z3, z4
    for i in range(drise.shape[0]):
        dxc[i] = drise[i]


#: What the model-based laws read with the adaptive allocation: also the extensions.
RISE_TAS_ADAPTIVE_MEASUREMENTS = RISE_TAS_MEASUREMENTS + ("xp1", "xp2")
#: Their outputs: also the adapted share of cylinder 1.
RISE_TAS_ADAPTIVE_OUTPUTS = RISE_TAS_OUTPUTS + ("a_hat",)
#: Entries after the standard controller vector: gamma_a, F_ref, a_min, a_max, width.
_N_ADAPT = 5


@njit
def rise_tas_adaptive_law(t, xc, ref, meas, cp, y, dxc):
    """RISE-NN-TAS / RISE-TAS with the allocation factor adapted online.

    As :func:`rise_tas_law`, with Eq. 37 replaced by
    :func:`erectctl.controllers.adaptive_allocation.adaptive_allocation_law`:
    ``meas`` also has x_p1, x_p2 [m]; the last controller state is a_hat;
    ``cp`` is the standard vector followed by [gamma_a, F_ref, a_min, a_max,
    width]; ``y`` ends with a_hat.  The anti-windup acts as in
    :func:`rise_tas_law`.
    """
    n = cp.shape[0] - _N_ADAPT
    base = cp[:n]
    m = xc.shape[0] - 1
    pn = base[C_NOMINAL:]
    xp, tau, dtau = extension_and_lever_arm(meas[0], pn[L.MECH_L1:L.MECH_L6 + 1])
    areas = nominal_areas(xp, pn, base[C_EPS_STAGE])
    out, drise, rate = rise_law_at(xc[:m], ref, meas[:6], base, xp, tau, dtau, areas)
    a3, a4, a3d, a4d, a_dot = adaptive_allocation_law(
        out[0], out[1], xc[m], meas[6] - meas[7], cp[n], cp[n + 1], cp[n + 2], cp[n + 3],
        cp[n + 4])
    xp_dot = tau * meas[1]
    u1, z3, u2, z4 = _pump_commands(a3, a3d, a4, a4d, base[C_K3], base[C_K4], xp_dot, areas,
                                    meas, pn)
    if base[C_AW_MODE] != 0.0:
        f = anti_windup_factor(u1, u2, out[3], pn[L.PUMP_u_max], base[C_AW_WIDTH])
        if f > 0.0:
            apply_anti_windup(out, drise, rate, f)
            a3, a4, a3d, a4d, a_dot = adaptive_allocation_law(
                out[0], out[1], xc[m], meas[6] - meas[7], cp[n], cp[n + 1], cp[n + 2],
                cp[n + 3], cp[n + 4])
            u1, z3, u2, z4 = _pump_commands(a3, a3d, a4, a4d, base[C_K3], base[C_K4], xp_dot,
                                            areas, meas, pn)
    y[0], y[1] = u1, u2
    y[2], y[3], y[4], y[5], y[6] = out[0], out[1], out[2], out[3], out[4]
    y[7], y[8], y[9], y[10], y[11] = a3, a4, z3, z4, xc[m]
    for i in range(drise.shape[0]):
        dxc[i] = drise[i]
    dxc[m] = a_dot


@njit
def pid_cc(t, xc, ref, meas, cp, y, dxc):
    """PID-CC: ``meas`` = [theta, theta_dot, xp1, xp2]; ``y`` = [u1, u2 [V], e, e_sync [rad]]."""
    out, dint = pid_cc_law(xc, ref, meas[0], meas[1], meas[2], meas[3], cp)
    y[0], y[1], y[2], y[3] = out[0], out[1], out[2], out[3]
    dxc[0], dxc[1] = dint[0], dint[1]


def _rise_hold_state(cp):
    """The hold state of the RISE family: the integral that reproduces the hold's commands."""
    pn = cp[C_NOMINAL:]
    n = int(cp[C_NN_N])

    def hold(op, evaluate, meas, weights=None):
        xc0 = np.zeros(RISE_FIXED_STATES + n)
        if n:
            w = np.zeros(n) if weights is None else np.asarray(weights, dtype=float)
            if w.shape != (n,) or not np.all(np.isfinite(w)):
                raise ParameterError(f"weights must be {n} finite numbers, got {weights!r}")
            xc0[RISE_FIXED_STATES:] = w
        elif weights is not None:
            raise ParameterError("this controller has no network; weights must be None")
        # Start from F_t = x3 + x4 (the thrust the nominal model reads from the
        # measured pressures), then make the sum of the two commands equal the
        # plant's (F_t and its computable derivative are affine in I, so the
        # secant step is exact up to rounding).
        xp = float(cylinder_extension(op.theta0, pn[L.MECH_L1:L.MECH_L6 + 1]))
        x34 = (nominal_thrust(xp, meas[2], meas[3], pn, cp[C_EPS_STAGE])
               + nominal_thrust(xp, meas[4], meas[5], pn, cp[C_EPS_STAGE]))
        ref = np.array([op.theta0, 0.0, 0.0, 0.0])
        out0, _ = rise_law(xc0, ref, meas, cp)
        xc0[0] = (out0[0] - x34) / nominal_inertia(op.theta0, pn)[0]
        target = float(np.sum(op.u))
        for _ in range(2):
            h = 1e-3 * max(1.0, abs(xc0[0]))
            xc1 = xc0.copy()
            xc1[0] += h
            s0 = float(np.sum(evaluate(xc0)[0][:2]))
            s1 = float(np.sum(evaluate(xc1)[0][:2]))
            xc0[0] += (target - s0) * h / (s1 - s0)
        return xc0

    return hold


def _pid_hold_state(ki):
    def hold(op, evaluate, meas, weights=None):
        if weights is not None:
            raise ParameterError("PID-CC has no network; weights must be None")
        if not ki > 0.0:
            raise OperatingPointError("PID-CC with kI = 0 cannot hold the load: only its "
                                      "integral produces the leakage command at zero error")
        return np.array(op.u, dtype=float) / ki

    return hold


def _rest_thrust(nominal):
    """The nominal total thrust that holds the load at theta = 0 [N] (F_ref)."""
    ld, geo = nominal.load, nominal.mechanism.geometry
    tau = float(lever_arm(0.0, geo)[0])
    return ld.m * ld.g * ld.L8 * math.cos(ld.beta2) / tau


def paper_controller(kind: str,
                     gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
                     nominal: Parameters | None = None, *,
                     centres: RBFNetwork | ArrayLike | None = None, allocation: str = "fixed",
                     adaptation: AllocationAdaptation | None = None,
                     traj: Trajectory | None = None) -> Controller:
    """The paper's controller ``kind`` as a :class:`~erectctl.controllers.protocol.Controller`.

    Parameters
    ----------
    kind : {"RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC"}
    gains : Gains, PIDGains, GainSet or dict, optional
        Default: the paper's (:func:`erectctl.controllers.gainfile.coerce_gains`).
    nominal : Parameters, optional
        The controller's nominal model (default
        :func:`erectctl.controllers.nominal.nominal_parameters` of the default plant).
    centres : RBFNetwork or array_like (n, 4), optional
        RBF network or bare centres of RISE-NN-TAS (default: the paper's five).
    allocation : {"fixed", "adaptive"}
        "fixed": Eq. 37 with the nominal centre of mass (the paper);
        "adaptive" (RISE-NN-TAS and RISE-TAS): the allocation factor adapted
        online from the measured synchronisation error
        (:mod:`erectctl.controllers.adaptive_allocation`); the controller
        then also reads x_p1, x_p2, has the state ``a_hat`` and its name
        gets the suffix ``+AA``.
    adaptation : AllocationAdaptation, optional
        Gains of the adaptive allocation (default: the derived ones).
    traj : Trajectory, optional
        The planned reference, for the derived pre-build time of a stage-change
        compensation (:func:`erectctl.controllers.gains.controller_vector`).

    Returns
    -------
    Controller
        ``info`` holds ``kind``, ``gains``, ``nominal`` and ``allocation``.

    Raises
    ------
    ParameterError
        For an unknown kind or gains of the wrong kind.
    """
    if isinstance(kind, Controller):
        return kind
    check_controller(kind)
    if allocation not in ("fixed", "adaptive"):
        raise ParameterError(f"allocation = {allocation!r} is not one of ['fixed', 'adaptive']")
    if allocation == "adaptive" and kind not in ("RISE-NN-TAS", "RISE-TAS"):
        raise ParameterError(f"the adaptive allocation is for RISE-NN-TAS and RISE-TAS, not "
                             f"{kind}")
    if adaptation is not None and allocation != "adaptive":
        raise ParameterError("adaptation gains need allocation='adaptive'")
    nominal = resolve_models(None, nominal)[1]
    gain_set = gains if isinstance(gains, GainSet) else None
    gains = coerce_gains(kind, gains)
    if kind == "PID-CC":
        if centres is not None:
            raise ParameterError("PID-CC has no network; centres must be None")
        assert isinstance(gains, PIDGains)     # coerce_gains gives PID-CC its PIDGains
        cp = pid_vector(gains, nominal)
        return Controller(
            name=kind, law=pid_cc, parameters=cp, parameter_names=_pid_names(cp),
            measurements=PID_CC_MEASUREMENTS, states=("int_e1", "int_e2"),
            outputs=PID_CC_OUTPUTS, state_scales=np.full(2, _INT_SCALE),
            hold_state=_pid_hold_state(gains.kI),
            info={"kind": kind, "gains": gains, "nominal": nominal})
    if centres is not None and kind != "RISE-NN-TAS":
        raise ParameterError(f"{kind} has no network; centres must be None")
    assert isinstance(gains, Gains)            # and the model-based laws their Gains
    cp = paper_controller_vector(kind, gains, nominal, centres=centres, traj=traj)
    n = int(cp[C_NN_N])
    weights = tuple(f"W{j + 1}" for j in range(n))
    states = ("rise_integral", "v0_end", "v0_base") + weights
    scales = [_RISE_SCALE, _MEMORY_SCALE, _MEMORY_SCALE] + [_W_SCALE] * n
    info = {"kind": kind, "gains": gains, "nominal": nominal, "allocation": allocation}
    if allocation == "fixed":
        return Controller(
            name=kind, law=rise_tas_law, parameters=cp, parameter_names=_rise_names(cp),
            measurements=RISE_TAS_MEASUREMENTS, states=states, outputs=RISE_TAS_OUTPUTS,
            state_scales=scales, linear_states=("rise_integral",) + weights,
            hold_state=_rise_hold_state(cp), info=info)
    if adaptation is None:
        adaptation = AllocationAdaptation() if gain_set is None else gain_set.allocation
    if not isinstance(adaptation, AllocationAdaptation):
        raise ParameterError(f"adaptation must be an AllocationAdaptation, got "
                             f"{type(adaptation).__name__}")
    info["adaptation"] = adaptation
    tail = [adaptation.gamma, _rest_thrust(nominal), adaptation.a_min, adaptation.a_max,
            adaptation.width]
    a0 = nominal.twist.l2 / (nominal.twist.l1 + nominal.twist.l2)
    hold = _rise_hold_state(cp)

    def adaptive_hold(op, evaluate, meas, weights=None):
        xc = hold(op, lambda z: evaluate(np.append(z, a0)), meas[:6], weights=weights)
        return np.append(xc, a0)

    return Controller(
        name=f"{kind}+AA", law=rise_tas_adaptive_law, parameters=np.concatenate([cp, tail]),
        parameter_names=_rise_names(cp) + ("gamma_a", "F_ref", "a_min", "a_max",
                                           "a_width"),
        measurements=RISE_TAS_ADAPTIVE_MEASUREMENTS, states=states + ("a_hat",),
        outputs=RISE_TAS_ADAPTIVE_OUTPUTS, x0=np.append(np.zeros(len(states)), a0),
        state_scales=scales + [0.01], linear_states=("rise_integral",) + weights,
        hold_state=adaptive_hold, info=info)


def _vector_names(n, known, nominal_at):
    """Names of a controller vector: the known gain slots, ``c<i>`` elsewhere, then
    ``nominal_<group>_<field>`` for the nominal model from ``nominal_at`` on."""
    names = [known.get(i, f"c{i}") for i in range(nominal_at)]
    names += [f"nominal_{g}_{f}" for g, f in L.PLANT_FIELDS]
    assert len(names) == n
    return tuple(names)


def _rise_names(cp):
    known = {C_K1: "k1", C_K2: "k2", C_K3: "k3", C_K4: "k4", C_KR: "k_r", C_KS: "k_s",
             C_BETA: "beta", C_GAMMA: "gamma", C_EPS_SIGN: "eps_sign",
             C_EPS_STAGE: "eps_stage", C_NN_WIDTH: "nn_width", C_NN_N: "nn_n",
             C_COLL_MODE: "collision", C_COLL_LAMBDA: "stage_lambda",
             C_COLL_TP: "stage_prebuild_time", C_AW_MODE: "anti_windup",
             C_AW_WIDTH: "anti_windup_width", C_NN_UNITS: "nn_units"}
    known.update({C_NN_OFFSET + i: f"nn_offset{i}" for i in range(N_INPUT)})
    known.update({C_NN_SCALE + i: f"nn_scale{i}" for i in range(N_INPUT)})
    return _vector_names(cp.size, known, C_NOMINAL)


def _pid_names(cp):
    return _vector_names(cp.size, {P_KP: "kP", P_KI: "kI", P_KD: "kD", P_KC: "kC"},
                         P_NOMINAL)
