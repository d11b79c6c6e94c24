"""python-control blocks of the plant and its sources.

Blocks are thin adapters: their update and output functions call the
numba-compiled equations of :mod:`erectctl.dynamics` with the packed
parameter vector.  Each block keeps its parameters under its own key of the
``params`` dict (the block's name), because python-control merges the
``params`` of all interconnected blocks into one flat dict.

Plant block::

                 +-------------------------------+
    u1 [V]  ---->|                               |----> theta, theta_dot, xp1, xp2, ...
    u2 [V]  ---->|  plant(params)  (22 states)   |----> P_Z1, P_F1, P_Z2, P_F2, F1, F2
    d [N m] ---->|                               |----> sync_error, twist, ...
                 +-------------------------------+
"""

import math

import numpy as np

from . import layout as L
from ._lazy import control
from .controllers import (C_EPS_STAGE, C_K3, C_K4, C_NN_N, C_NOMINAL, CONTROLLER_NAMES, Gains,
                          PIDGains, allocation_law, controller_vector, flow_law, pid_cc_law,
                          pid_vector, rise_law)
from .dynamics import (INPUT_NAMES, N_STATES, OUTPUT_NAMES, STATE_NAMES, cylinder_offset,
                       plant_outputs, plant_rhs)
from .errors import ParameterError
from .nominal import nominal_parameters
from .parameters import Parameters

__all__ = ["plant", "disturbance", "rest_state", "static_balance", "packed_parameters",
           "controller",
           "allocation", "flow", "closed_loop", "closed_loop_initial_state"]


def packed_parameters(value, key="plant"):
    """The packed parameter vector from a :class:`Parameters` or a vector.

    Parameters
    ----------
    value : Parameters or array_like or None
        None gives the defaults.
    key : str
        Name used in error messages.
    """
    if value is None:
        return Parameters()._packed
    if isinstance(value, Parameters):
        return value._packed
    arr = np.asarray(value, dtype=float)
    if arr.shape != (L.N_PARAMS,):
        raise ParameterError(f"params[{key!r}] must be an erectctl.Parameters or a packed "
                             f"vector of length {L.N_PARAMS}, got shape {arr.shape}")
    return arr


def plant(params=None, name="plant"):
    """The nonlinear plant as a :class:`control.NonlinearIOSystem`.

    Parameters
    ----------
    params : Parameters, optional
        Physical parameters (defaults: Table 1 plus docs/model.md).
    name : str
        System name; also the key of its parameters in the ``params`` dict
        (``params={name: Parameters(...)}`` overrides them in a simulation).

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``u1``, ``u2`` [V] and ``d`` [N m]; the 22 states of
        :data:`erectctl.dynamics.STATE_NAMES`; the outputs of
        :data:`erectctl.dynamics.OUTPUT_NAMES` (angles [rad], extensions [m],
        pressures [Pa], forces [N], moments [N m]).  No output depends on an
        input directly.

    Examples
    --------
    >>> import control, numpy as np, erectctl
    >>> sys = erectctl.plant()
    >>> T = np.linspace(0, 1, 11)
    >>> resp = control.input_output_response(sys, T, [5.0, 5.0, 0.0], erectctl.rest_state())
    """
    params = Parameters() if params is None else params
    if not isinstance(params, Parameters):
        raise ParameterError(f"params must be an erectctl.Parameters, got {type(params).__name__}")

    def updfcn(t, x, u, blockparams):
        p = packed_parameters(blockparams.get(name), name)
        return plant_rhs(t, x, u[0], u[1], u[2], p)

    def outfcn(t, x, u, blockparams):
        p = packed_parameters(blockparams.get(name), name)
        return plant_outputs(x, p)

    return control.nlsys(updfcn, outfcn, inputs=list(INPUT_NAMES), outputs=list(OUTPUT_NAMES),
                         states=list(STATE_NAMES), name=name, params={name: params})


def disturbance(params=None, name="dist"):
    """The external moment d(t) = amplitude sin(omega t) of Section 4 as a block.

    Returns
    -------
    control.NonlinearIOSystem
        No inputs, no states, one output ``d`` [N m].
    """
    params = Parameters() if params is None else params
    dist = params.disturbance

    def outfcn(t, x, u, blockparams):
        dp = blockparams.get(name, dist)
        return np.array([dp.amplitude * math.sin(dp.omega * t)])

    return control.nlsys(None, outfcn, inputs=0, outputs=["d"], name=name,
                         params={name: dist})


def rest_state(params=None):
    """The state at rest at theta = 0 that every simulation starts from.

    The pump commands are zero and the circuit has settled: both chambers of
    each cylinder sit at the charge pressure (the shuttle and make-up valves
    hold them there, leakage has equalised them), all velocities are zero,
    and the load rests on the first stages' retracted stops, which carry
    what the charge pressure does not; the second stages sit on their seats.
    The static balance of the erection, the two twists and the two sleeves is
    solved for theta, omega1, omega2, s1, s2 (theta comes out a few 1e-4 rad
    below zero: the Hertz stops are compliant).  The impact-speed memories
    start at zero (resting contacts use the floor ``collision.v0_min``).

    Parameters
    ----------
    params : Parameters, optional

    Returns
    -------
    ndarray, shape (22,)
    """
    params = Parameters() if params is None else params
    P = params.fluid.P_charge
    try:
        return static_balance(params, P, P, theta_guess=-2e-3, s_guess=-2e-3)
    except ParameterError as exc:
        raise ParameterError(f"no rest state on the retracted stops for these parameters: "
                             f"{exc}") from None


def static_balance(params, P_Z, P_F, theta_guess, s_guess):
    """The mechanical equilibrium of the plant at given chamber pressures.

    Zero velocities and impact-speed memories; the erection angle, the two
    twists and the two first-stage positions are solved (MINPACK ``hybr`` on
    the accelerations weighted by their inertias) so that every acceleration
    vanishes.  Used by :func:`rest_state` (charge pressure, retracted stops)
    and for holds on the end stops.

    Parameters
    ----------
    params : Parameters
    P_Z, P_F : float
        Piston- and rod-side pressures of both cylinders [Pa].
    theta_guess : float
        Starting erection angle [rad].
    s_guess : float
        Starting first-stage position of both cylinders [m].

    Returns
    -------
    ndarray, shape (22,)

    Raises
    ------
    ParameterError
        If no equilibrium is found near the guess (residual above 1e-6).
    """
    from scipy.optimize import root

    p = packed_parameters(params)
    base = np.zeros(N_STATES)
    for k in range(2):
        o = cylinder_offset(k)
        base[o + 2], base[o + 3] = P_Z, P_F
    free = [0, 2, 4, cylinder_offset(0), cylinder_offset(1)]
    accel = [1, 3, 5, cylinder_offset(0) + 1, cylinder_offset(1) + 1]
    offset = np.array([theta_guess, 0.0, 0.0, s_guess, s_guess])
    scale = np.array([1e-3, 1e-4, 1e-4, 1e-3, 1e-3])
    inertia = np.array([params.load.J, params.twist.J1, params.twist.J2,
                        params.cylinder.m_stage, params.cylinder.m_stage]) * 1e-4

    def residual(z):
        x = base.copy()
        x[free] = offset + z * scale
        return plant_rhs(0.0, x, 0.0, 0.0, 0.0, p)[accel] * inertia

    sol = root(residual, np.zeros(5), method="hybr", options={"xtol": 1e-13})
    x = base.copy()
    x[free] = offset + sol.x * scale
    err = np.max(np.abs(plant_rhs(0.0, x, 0.0, 0.0, 0.0, p)[accel]))
    if err > 1e-6:
        raise ParameterError(f"static residual {err:.3g} ({sol.message})")
    return x


# ---------------------------------------------------------------------------
# Controllers (paper Sections 3-4) as blocks.
# ---------------------------------------------------------------------------

_REF = ["x1d", "dx1d", "ddx1d", "dddx1d"]
_MEAS = ["theta", "theta_dot", "P_Z1", "P_F1", "P_Z2", "P_F2"]


def _controller_vector(name, gains, nominal, centres):
    gains = Gains() if gains is None else gains
    return controller_vector(gains, nominal, centres=centres,
                             use_network=name == "RISE-NN-TAS", robust=name != "RFC-TAS")


def _check_name(name):
    if name not in CONTROLLER_NAMES:
        raise ParameterError(f"unknown controller {name!r}; choose one of "
                             f"{', '.join(CONTROLLER_NAMES)}")


def controller(kind, gains=None, nominal=None, centres=None, name="ctrl"):
    """A controller of the paper as a :class:`control.NonlinearIOSystem`.

    Parameters
    ----------
    kind : {"RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC"}
    gains : Gains or PIDGains, optional
        Defaults: the paper's gains.
    nominal : Parameters, optional
        The controller's nominal model (default
        :func:`erectctl.nominal.nominal_parameters` of the default plant).
    centres : array_like (n, 4), optional
        RBF centres for RISE-NN-TAS (default: the paper's five).
    name : str
        Block name and key of its parameter vector in ``params``.

    Returns
    -------
    control.NonlinearIOSystem
        Model-based kinds: inputs x1d, dx1d, ddx1d, dddx1d, theta, theta_dot,
        P_Z1, P_F1, P_Z2, P_F2; outputs F_t [N], F_t_dot [N/s], z1 [rad],
        z2 [rad/s], nn_thrust [N]; states rise_integral [rad/s^2], v0_end and
        v0_base [m/s] (impact-speed memories of the nominal stops) and the
        network weights W1..Wn.  Feed F_t to :func:`allocation` and
        the alphas to :func:`flow`.  PID-CC: inputs x1d, dx1d, theta,
        theta_dot, xp1, xp2; outputs u1, u2 [V], e [rad], e_sync [rad];
        states int_e1, int_e2 [rad s].
    """
    _check_name(kind)
    nominal = nominal_parameters() if nominal is None else nominal
    if kind == "PID-CC":
        gains = PIDGains() if gains is None else gains
        cp = pid_vector(gains, nominal)

        def pid_upd(t, x, u, params):
            return pid_cc_law(x, u[0:2], u[2], u[3], u[4], u[5], params[name])[1]

        def pid_out(t, x, u, params):
            return pid_cc_law(x, u[0:2], u[2], u[3], u[4], u[5], params[name])[0]

        return control.nlsys(pid_upd, pid_out, inputs=["x1d", "dx1d", "theta", "theta_dot",
                                                       "xp1", "xp2"],
                             outputs=["u1", "u2", "e", "e_sync"], states=["int_e1", "int_e2"],
                             name=name, params={name: cp})
    cp = _controller_vector(kind, gains, nominal, centres)
    n = int(cp[C_NN_N])
    states = ["rise_integral", "v0_end", "v0_base"] + [f"W{j + 1}" for j in range(n)]

    def upd(t, x, u, params):
        return rise_law(x, u[0:4], u[4:10], params[name])[1]

    def out(t, x, u, params):
        return rise_law(x, u[0:4], u[4:10], params[name])[0]

    return control.nlsys(upd, out, inputs=_REF + _MEAS,
                         outputs=["F_t", "F_t_dot", "z1", "z2", "nn_thrust"], states=states,
                         name=name, params={name: cp})


def allocation(nominal=None, name="alloc"):
    """The thrust-allocation law of Eq. 37 as a block.

    Inputs F_t [N], F_t_dot [N/s]; outputs alpha3, alpha4 [N], alpha3_dot,
    alpha4_dot [N/s], split so that alpha3 l1 = alpha4 l2 with the nominal
    centre of mass.
    """
    nominal = nominal_parameters() if nominal is None else nominal
    arms = np.array([nominal.twist.l1, nominal.twist.l2])

    def out(t, x, u, params):
        l1, l2 = params[name]
        return allocation_law(u[0], u[1], l1, l2)

    return control.nlsys(None, out, inputs=["F_t", "F_t_dot"],
                         outputs=["alpha3", "alpha4", "alpha3_dot", "alpha4_dot"],
                         name=name, params={name: arms})


def flow(gains=None, nominal=None, name="flow"):
    """Flows and pump commands of Eqs. 46-49 for both cylinders as a block.

    Inputs alpha3, alpha4, alpha3_dot, alpha4_dot, theta, theta_dot, P_Z1,
    P_F1, P_Z2, P_F2; outputs u1, u2 [V] and the thrust errors z3, z4 [N].
    """
    nominal = nominal_parameters() if nominal is None else nominal
    cp = _controller_vector("RISE-TAS", gains, nominal, None)

    def out(t, x, u, params):
        c = params[name]
        pn = c[C_NOMINAL:]
        u1, z3 = flow_law(u[0], u[2], c[C_K3], u[4], u[5], u[6], u[7], pn, c[C_EPS_STAGE])
        u2, z4 = flow_law(u[1], u[3], c[C_K4], u[4], u[5], u[8], u[9], pn, c[C_EPS_STAGE])
        return np.array([u1, u2, z3, z4])

    return control.nlsys(None, out, inputs=["alpha3", "alpha4", "alpha3_dot", "alpha4_dot"]
                         + _MEAS, outputs=["u1", "u2", "z3", "z4"], name=name,
                         params={name: cp})


def closed_loop(kind, case=1, params=None, nominal=None, gains=None, centres=None,
                disturbance_on=True, name="loop"):
    """The closed loop of Figure 9 built with :func:`control.interconnect`.

    Block diagram (model-based kinds; PID-CC drives the plant directly)::

        traj --x1d..dddx1d--> ctrl --F_t--> alloc --alpha--> flow --u1,u2--> plant
                               ^                              ^                |
                               +---- theta, theta_dot, P_Z1..P_F2 -------------+
                                              dist --d--> plant

    Signals are connected by name.  The reference starts at the rest angle
    of :func:`rest_state` (see :func:`erectctl.trajectory.reference_from`).

    Parameters
    ----------
    kind : {"RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC"}
    case : {1, 2}
        Erection case of Section 4.
    params : Parameters, optional
        True plant parameters.
    nominal : Parameters, optional
        The controller's model (default: :func:`erectctl.nominal.nominal_parameters`
        of ``params``).
    gains, centres
        See :func:`controller`.
    disturbance_on : bool
        Include d(t) of Section 4.
    name : str

    Returns
    -------
    control.InterconnectedSystem
        No inputs; outputs: the plant's, the reference, u1, u2 and the
        controller's diagnostics.  Initial state: :func:`closed_loop_initial_state`.
    """
    from .trajectory import trajectory
    _check_name(kind)
    params = Parameters() if params is None else params
    nominal = nominal_parameters(params) if nominal is None else nominal
    theta0 = rest_state(params)[0]
    blocks = [trajectory(case, params, "traj", theta0=theta0),
              controller(kind, gains, nominal, centres, name="ctrl")]
    extra = ["ctrl.e", "ctrl.e_sync"] if kind == "PID-CC" else [
        "ctrl.F_t", "ctrl.nn_thrust", "ctrl.z1", "ctrl.z2", "flow.z3", "flow.z4"]
    if kind != "PID-CC":
        blocks += [allocation(nominal, "alloc"), flow(gains, nominal, "flow")]
    blocks.append(plant(params, "plant"))
    if disturbance_on:
        blocks.append(disturbance(params, "dist"))
    ctrl_u = "ctrl" if kind == "PID-CC" else "flow"
    outlist = ([f"plant.{o}" for o in OUTPUT_NAMES] + ["traj.x1d", "traj.dx1d",
               f"{ctrl_u}.u1", f"{ctrl_u}.u2"] + extra)
    outputs = list(OUTPUT_NAMES) + ["x1d", "dx1d", "u1", "u2"] + [e.split(".")[1] for e in extra]
    ignore_inputs = [] if disturbance_on else ["plant.d"]
    ignore_outputs = ["traj.ddx1d", "traj.dddx1d"] if kind == "PID-CC" else []
    return control.interconnect(blocks, inplist=[], outlist=outlist, outputs=outputs,
                                name=name, ignore_inputs=ignore_inputs,
                                ignore_outputs=ignore_outputs)


def closed_loop_initial_state(sys, params=None):
    """Initial state of :func:`closed_loop`: the plant at rest, controller states zero."""
    params = Parameters() if params is None else params
    x0 = np.zeros(sys.nstates)
    x_plant = rest_state(params)
    for i, state in enumerate(STATE_NAMES):
        x0[sys.state_index[f"plant_{state}"]] = x_plant[i]
    return x0
