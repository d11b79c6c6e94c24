"""python-control blocks: the plant, its sources, the reference, the controllers.

Blocks are thin adapters: their update and output functions call the
numba-compiled equations of :mod:`erectctl.model` and
:mod:`erectctl.controllers` with packed parameter vectors.  Each block
keeps its parameters under its own key of the ``params`` dict (the block's
name), because python-control merges the ``params`` of all interconnected
blocks into one flat dict.

Plant block::

                 +-------------------------------+
    u1 [V]  ---->|                               |----> theta, theta_dot, xp1, xp2, ...
    u2 [V]  ---->|  plant(params)  (24 states)   |----> P_Z1, P_F1, P_Z2, P_F2, F1, F2
    d [N m] ---->|                               |----> sync_error, twist, ...
                 +-------------------------------+

Layer: blocks (the python-control adapters).  Imports the model and
controllers layers and python-control; nothing here integrates or analyses.
"""

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    import control
else:
    from ._lazy import control
from .controllers.gainfile import GainSet
from .controllers.allocation import allocation_law
from .controllers.flow import flow_law
from .controllers.gains import (C_EPS_STAGE, C_K3, C_K4, C_NN_N, C_NOMINAL, check_controller,
                                paper_controller_vector)
from .controllers.gains import Gains, PIDGains
from .controllers.nn import RBFNetwork
from .controllers.nominal import resolve_models
from .controllers.paper import RISE_TAS_MEASUREMENTS, paper_controller
from .controllers.protocol import REFERENCE_NAMES, Controller
from .controllers.rise import rise_law
from .controllers.trajectory import OUTPUTS as _TRAJECTORY_OUTPUTS
from .controllers.trajectory import Trajectory, TrajectorySpec, build_trajectory, reference_from
from .errors import ParameterError
from .model.dynamics import INPUT_NAMES, OUTPUT_NAMES, STATE_NAMES, plant_outputs, plant_rhs
from .model.equilibrium import packed_parameters, rest_state
from .model.parameters import Parameters, resolve_parameters

__all__ = ["plant", "disturbance", "trajectory", "controller", "backstepping", "allocation",
           "flow", "closed_loop", "closed_loop_initial_state"]


def plant(params: Parameters | None = None, name: str = "plant") -> "control.NonlinearIOSystem":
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
        Inputs ``u1``, ``u2`` [V] and ``d`` [N m]; the 24 states of
        :data:`erectctl.model.dynamics.STATE_NAMES`; the outputs of
        :data:`erectctl.model.dynamics.OUTPUT_NAMES` (angles [rad], extensions [m],
        pressures [Pa], forces [N], moments [N m]).  No output depends on an
        input directly.

    Examples
    --------
    >>> import control, numpy as np, erectctl
    >>> sys = erectctl.plant()
    >>> T = np.linspace(0, 1, 11)
    >>> resp = control.input_output_response(sys, T, [5.0, 5.0, 0.0], erectctl.rest_state())
    """
    params = resolve_parameters(params)

    def updfcn(t: float, x: np.ndarray, u: np.ndarray, blockparams: dict[str, Any]) -> np.ndarray:
        p = packed_parameters(blockparams.get(name), name)
        return plant_rhs(t, x, u[0], u[1], u[2], p)

    def outfcn(t: float, x: np.ndarray, u: np.ndarray, blockparams: dict[str, Any]) -> np.ndarray:
        p = packed_parameters(blockparams.get(name), name)
        return plant_outputs(x, p)

    return control.nlsys(updfcn, outfcn, inputs=list(INPUT_NAMES), outputs=list(OUTPUT_NAMES),
                         states=list(STATE_NAMES), name=name, params={name: params})


def disturbance(params: Parameters | None = None,
                name: str = "dist") -> "control.NonlinearIOSystem":
    """The external moment d(t) = amplitude sin(omega t) of Section 4 as a block.

    Returns
    -------
    control.NonlinearIOSystem
        No inputs, no states, one output ``d`` [N m].
    """
    dist = resolve_parameters(params).disturbance

    def outfcn(t: float, x: np.ndarray, u: np.ndarray, blockparams: dict[str, Any]) -> np.ndarray:
        dp = blockparams.get(name, dist)
        return np.array([dp.amplitude * math.sin(dp.omega * t)])

    return control.nlsys(None, outfcn, inputs=0, outputs=["d"], name=name,
                         params={name: dist})


def trajectory(case: int = 1, params: Parameters | None = None, name: str = "traj",
               theta0: float = 0.0) -> "control.NonlinearIOSystem":
    """Reference trajectory of an erection case as a python-control block.

    The block has no inputs and no states; its outputs are ``x1d`` [rad],
    ``dx1d`` [rad/s], ``ddx1d`` [rad/s^2] and ``dddx1d`` [rad/s^3], so it
    connects by signal name (``'traj.x1d'``) in :func:`control.interconnect`.

    Parameters
    ----------
    case : int, optional
        1 (slow, default) or 2 (fast).
    params : Parameters, optional
        Package parameters supplying the load data
        (:meth:`erectctl.controllers.trajectory.TrajectorySpec.for_case`).
    name : str, optional
        Block name.
    theta0 : float, optional
        Initial angle [rad] the reference starts from
        (:func:`erectctl.controllers.trajectory.reference_from`).

    Returns
    -------
    control.NonlinearIOSystem

    Examples
    --------
    >>> import numpy as np, control, erectctl
    >>> traj = erectctl.trajectory(case=2)
    >>> resp = control.input_output_response(traj, np.linspace(0.0, 5.0, 6))
    >>> resp.outputs.shape
    (4, 6)
    """
    plan = build_trajectory(TrajectorySpec.for_case(case, params))
    knots, coeffs, theta_end = plan.knots, plan.coeffs, plan.spec.theta_end
    theta0 = float(theta0)

    def outfcn(t: float, x: np.ndarray, u: np.ndarray, blockparams: dict[str, Any]) -> np.ndarray:
        return reference_from(float(t), knots, coeffs, theta0, theta_end)

    return control.nlsys(None, outfcn, inputs=0, outputs=list(_TRAJECTORY_OUTPUTS), name=name)


# ---------------------------------------------------------------------------
# Controllers (paper Sections 3-4) as blocks.
# ---------------------------------------------------------------------------

def controller(controller: str | Controller,
               gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
               nominal: Parameters | None = None, *,
               centres: RBFNetwork | ArrayLike | None = None, name: str = "ctrl",
               traj: Trajectory | None = None) -> "control.NonlinearIOSystem":
    """A controller as a :class:`control.NonlinearIOSystem`.

    The block of any :class:`~erectctl.controllers.protocol.Controller`: its
    update and output functions call the controller's compiled law, the one
    the compiled engine runs.

    Parameters
    ----------
    controller : {"RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC"} or Controller
        One of the paper's controllers by name
        (:func:`erectctl.controllers.paper.paper_controller`), or any
        :class:`Controller`.
    gains : Gains or PIDGains, optional
        Gains of a paper controller given by name (default: the paper's).
    nominal : Parameters, optional
        Nominal model of a paper controller given by name (default
        :func:`erectctl.nominal_parameters` of the default plant).
    centres : RBFNetwork or array_like (n, 4), optional
        RBF network (:class:`~erectctl.controllers.nn.RBFNetwork`) or bare centres of
        RISE-NN-TAS given by name (default: the paper's five).
    name : str
        Block name and key of its parameter vector in ``params``.
    traj : Trajectory, optional
        The planned reference, from which a stage-change compensation of a
        paper controller derives its pre-build time
        (:func:`erectctl.controllers.gains.controller_vector`).

    Returns
    -------
    control.NonlinearIOSystem
        Inputs: the reference x1d, dx1d, ddx1d, dddx1d, then the controller's
        measurements (e.g. theta, theta_dot, P_Z1, P_F1, P_Z2, P_F2 for the
        RISE family; theta, theta_dot, xp1, xp2 for PID-CC); outputs: u1, u2
        [V] and the controller's diagnostics (the RISE family: F_t, F_t_dot,
        z1, z2, nn_thrust, alpha3, alpha4, z3, z4); its states by name;
        ``params={name: parameter vector}``.

    See Also
    --------
    backstepping, allocation, flow : the paper's three blocks of Fig. 9, separately.
    """
    if isinstance(controller, Controller):
        if gains is not None or centres is not None or nominal is not None:
            raise ParameterError(f"controller {controller.name!r} carries its own parameters; "
                                 f"gains, nominal and centres apply to a paper controller "
                                 f"given by name")
        ctrl = controller
    else:
        check_controller(controller)
        ctrl = paper_controller(controller, gains, nominal, centres=centres, traj=traj)
    return _controller_block(ctrl, name)


def _controller_block(ctrl: Controller, name: str) -> "control.NonlinearIOSystem":
    """The python-control block of the :class:`Controller` ``ctrl``."""
    law, n_out, n_states = ctrl.law, ctrl.n_outputs, ctrl.n_states
    n_ref = len(REFERENCE_NAMES)

    def evaluate(t: float, x: np.ndarray, u: np.ndarray,
                 params: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        y = np.empty(n_out)
        dxc = np.empty(n_states)
        law(float(t), np.array(x, dtype=float), np.array(u[:n_ref], dtype=float),
            np.array(u[n_ref:], dtype=float), np.array(params[name], dtype=float), y, dxc)
        return y, dxc

    def upd(t: float, x: np.ndarray, u: np.ndarray, params: dict[str, Any]) -> np.ndarray:
        return evaluate(t, x, u, params)[1]

    def out(t: float, x: np.ndarray, u: np.ndarray, params: dict[str, Any]) -> np.ndarray:
        return evaluate(t, x, u, params)[0]

    return control.nlsys(upd if n_states else None, out,
                         inputs=list(REFERENCE_NAMES + ctrl.measurements),
                         outputs=list(ctrl.outputs), states=list(ctrl.states) or None,
                         name=name, params={name: np.array(ctrl.parameters)})


def backstepping(kind: str, gains: Gains | None = None,
                 nominal: Parameters | None = None, *,
                 centres: RBFNetwork | ArrayLike | None = None,
                 name: str = "ctrl") -> "control.NonlinearIOSystem":
    """The backstepping thrust of a model-based controller (Eqs. 21-36) as a block.

    The first of the paper's three blocks of Fig. 9, for users who wire the
    loop by hand: ``backstepping`` -> :func:`allocation` -> :func:`flow`.
    :func:`controller` is the whole controller in one block.

    Parameters
    ----------
    kind : {"RISE-NN-TAS", "RISE-TAS", "RFC-TAS"}
    gains, nominal, centres, name
        As in :func:`controller`.

    Returns
    -------
    control.NonlinearIOSystem
        Inputs x1d, dx1d, ddx1d, dddx1d, theta, theta_dot, P_Z1, P_F1, P_Z2,
        P_F2; outputs F_t [N], F_t_dot [N/s], z1 [rad], z2 [rad/s],
        nn_thrust [N]; states rise_integral [rad/s^2], v0_end and v0_base
        [m/s] (impact-speed memories of the nominal stops) and the network
        weights W1..Wn.
    """
    check_controller(kind)
    if kind == "PID-CC":
        raise ParameterError("PID-CC has no backstepping block; use erectctl.controller")
    nominal = resolve_models(None, nominal)[1]
    cp = paper_controller_vector(kind, gains, nominal, centres=centres)
    n = int(cp[C_NN_N])
    states = ["rise_integral", "v0_end", "v0_base"] + [f"W{j + 1}" for j in range(n)]

    def upd(t: float, x: np.ndarray, u: np.ndarray, params: dict[str, Any]) -> np.ndarray:
        return rise_law(x, u[0:4], u[4:10], params[name])[1]

    def out(t: float, x: np.ndarray, u: np.ndarray, params: dict[str, Any]) -> np.ndarray:
        return rise_law(x, u[0:4], u[4:10], params[name])[0]

    return control.nlsys(upd, out, inputs=list(REFERENCE_NAMES + RISE_TAS_MEASUREMENTS),
                         outputs=["F_t", "F_t_dot", "z1", "z2", "nn_thrust"], states=states,
                         name=name, params={name: cp})


def allocation(nominal: Parameters | None = None,
               name: str = "alloc") -> "control.NonlinearIOSystem":
    """The thrust-allocation law of Eq. 37 as a block.

    Inputs F_t [N], F_t_dot [N/s]; outputs alpha3, alpha4 [N], alpha3_dot,
    alpha4_dot [N/s], split so that alpha3 l1 = alpha4 l2 with the nominal
    centre of mass.
    """
    nominal = resolve_models(None, nominal)[1]
    arms = np.array([nominal.twist.l1, nominal.twist.l2])

    def out(t: float, x: np.ndarray, u: np.ndarray, params: dict[str, Any]) -> np.ndarray:
        l1, l2 = params[name]
        return allocation_law(u[0], u[1], l1, l2)

    return control.nlsys(None, out, inputs=["F_t", "F_t_dot"],
                         outputs=["alpha3", "alpha4", "alpha3_dot", "alpha4_dot"],
                         name=name, params={name: arms})


def flow(gains: Gains | None = None, nominal: Parameters | None = None,
         name: str = "flow") -> "control.NonlinearIOSystem":
    """Flows and pump commands of Eqs. 46-49 for both cylinders as a block.

    Inputs alpha3, alpha4, alpha3_dot, alpha4_dot, theta, theta_dot, P_Z1,
    P_F1, P_Z2, P_F2; outputs u1, u2 [V] and the thrust errors z3, z4 [N].
    """
    nominal = resolve_models(None, nominal)[1]
    cp = paper_controller_vector("RISE-TAS", gains, nominal)

    def out(t: float, x: np.ndarray, u: np.ndarray, params: dict[str, Any]) -> np.ndarray:
        c = params[name]
        pn = c[C_NOMINAL:]
        u1, z3 = flow_law(u[0], u[2], c[C_K3], u[4], u[5], u[6], u[7], pn, c[C_EPS_STAGE])
        u2, z4 = flow_law(u[1], u[3], c[C_K4], u[4], u[5], u[8], u[9], pn, c[C_EPS_STAGE])
        return np.array([u1, u2, z3, z4])

    return control.nlsys(None, out, inputs=["alpha3", "alpha4", "alpha3_dot", "alpha4_dot"]
                         + list(RISE_TAS_MEASUREMENTS), outputs=["u1", "u2", "z3", "z4"],
                         name=name,
                         params={name: cp})


def closed_loop(controller: str | Controller, case: int = 1, *,
                params: Parameters | None = None, nominal: Parameters | None = None,
                gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
                centres: RBFNetwork | ArrayLike | None = None, disturbance_on: bool = True,
                name: str = "loop") -> "control.InterconnectedSystem":
    """The closed loop of Figure 9 built with :func:`control.interconnect`.

    Block diagram::

        traj --x1d..dddx1d--> ctrl --u1, u2--> plant --theta, theta_dot, P_Z1.., xp1, xp2--+
                               ^                 ^                                          |
                               |                 +-- d -- dist                              |
                               +------------- the controller's measurements ----------------+

    Signals are connected by name.  The reference starts at the rest angle
    of :func:`rest_state` (see
    :func:`erectctl.controllers.trajectory.reference_from`).

    Parameters
    ----------
    controller : {"RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC"} or Controller
    case : {1, 2}
        Erection case of Section 4.
    params : Parameters, optional
        True plant parameters.
    nominal : Parameters, optional
        The model of a paper controller given by name and of the trajectory
        planner (default: :func:`erectctl.controllers.nominal.nominal_parameters`
        of ``params``).
    gains, centres
        See :func:`controller`.
    disturbance_on : bool
        Include d(t) of Section 4.
    name : str

    Returns
    -------
    control.InterconnectedSystem
        No inputs; outputs: the plant's, x1d, dx1d, and the controller's
        (u1, u2 and its diagnostics).  Initial state:
        :func:`closed_loop_initial_state`.
    """
    params, nominal = resolve_models(params, nominal)
    # the planner is part of the controller: it knows the nominal model only
    plan = build_trajectory(TrajectorySpec.for_case(case, nominal))
    if isinstance(controller, Controller):
        if gains is not None or centres is not None:
            raise ParameterError(f"controller {controller.name!r} carries its own parameters; "
                                 f"gains and centres apply to a paper controller given by name")
        ctrl = controller
    else:
        check_controller(controller)
        ctrl = paper_controller(controller, gains, nominal, centres=centres, traj=plan)
    theta0 = rest_state(params)[0]
    blocks = [trajectory(case, nominal, "traj", theta0=theta0), _controller_block(ctrl, "ctrl"),
              plant(params, "plant")]
    if disturbance_on:
        blocks.append(disturbance(params, "dist"))
    outlist = ([f"plant.{o}" for o in OUTPUT_NAMES] + ["traj.x1d", "traj.dx1d"]
               + [f"ctrl.{o}" for o in ctrl.outputs])
    outputs = list(OUTPUT_NAMES) + ["x1d", "dx1d"] + list(ctrl.outputs)
    ignore_inputs = [] if disturbance_on else ["plant.d"]
    return control.interconnect(blocks, inplist=[], outlist=outlist, outputs=outputs,
                                name=name, ignore_inputs=ignore_inputs)


def closed_loop_initial_state(sys: "control.InterconnectedSystem",
                              params: Parameters | None = None,
                              controller: Controller | None = None) -> np.ndarray:
    """Initial state of :func:`closed_loop`: the plant at rest, the controller at its ``x0``.

    Parameters
    ----------
    sys : control.InterconnectedSystem
        The loop of :func:`closed_loop`.
    params : Parameters, optional
        Its plant parameters.
    controller : Controller, optional
        Its controller (for a non-zero ``x0``; default zeros).
    """
    params = resolve_parameters(params)
    x0 = np.zeros(sys.nstates)
    x_plant = rest_state(params)
    for i, state in enumerate(STATE_NAMES):
        x0[sys.state_index[f"plant_{state}"]] = x_plant[i]
    if controller is not None:
        for state, value in zip(controller.states, np.asarray(controller.x0)):
            x0[sys.state_index[f"ctrl_{state}"]] = value
    return x0
