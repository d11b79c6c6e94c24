"""Linear models at holds: the plant alone, or a controller's loop opened at the plant input.

:func:`linearize` gives a named :class:`control.StateSpace` from scaled
central-difference Jacobians (steps a fixed fraction of each signal's typical
magnitude, never python-control's absolute 1e-6).

Loop opened at the plant input (``linearize(theta0, controller=...)``)::

                 u1, u2 (plant input)
        -----------------------------+
                                     v
                              +-------------+  theta, theta_dot, P_Z1, ...
                              |    plant    |------------------+
                              +-------------+                  |
                                                               v
    u1_ctrl, u2_ctrl    +------------------------------------------+
    <-------------------|  controller (reference held at theta0)   |
                        +------------------------------------------+

The returned system G maps (u1, u2) to (u1_ctrl, u2_ctrl); closing the loop
means u = u_ctrl, i.e. *positive* unit feedback around G, so the loop
transfer function in the usual negative-feedback convention is L = -G and
the return difference is I + L = I - G.

Layer: analysis.  Imports the model, controllers and blocks layers.
"""

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    import control
else:
    from .._lazy import control
from .._validate import check_real
from ..controllers.gainfile import GainSet
from ..controllers.gains import Gains, PIDGains, check_controller
from ..controllers.nominal import resolve_models
from ..controllers.protocol import Controller
from ..errors import HoldStateError, OperatingPointError, ParameterError
from ..model.dynamics import (OUTPUT_NAMES, charge_circuit_flows, cylinder_offset,
                              plant_outputs, plant_rhs)
from ..model.parameters import Parameters
from ..model.sensors import N_MEASUREMENTS, true_measurements
from ..simulation.closed_loop import resolve_controller
from ..simulation.limits import check_parameters
from .operating import INPUT_SCALE as _INPUT_SCALE, MEMORY_INDEX as _MEMORY
from .operating import OUTPUT_SCALE as _OUTPUT_SCALE, REDUCED_INDEX as _REDUCED
from .operating import REL_STEP as _REL_STEP, STATE_SCALE as _STATE_SCALE
from .operating import REDUCED_STATE_NAMES, OperatingPoint, motion_point, operating_point
from .operating import VELOCITY_INDEX as _VELOCITIES
from .operating import scaled_state_labels, typical_scales as _scales
from .nonsmooth import NonSmooth, check_treatment, nonsmooth_treatment

#: The treatment of :func:`linear_model` before the treatments were named.
AT_REST = NonSmooth("at_rest", 0.0, 0.0, math.nan, 1.0, 1.0, 1.0)

__all__ = ["linearize", "linear_model", "LinearModel", "plant_linear", "held_controller",
           "checked_hold", "check_left_out", "scaled_jacobian", "system_name", "MEAS_INDEX",
           "AT_REST"]

# ---------------------------------------------------------------------------
# Jacobians
# ---------------------------------------------------------------------------

def scaled_jacobian(fun, z0, steps):
    """Central differences of ``fun`` at ``z0``: column j uses the step steps[j]."""
    z0 = np.asarray(z0, dtype=float)
    f0 = np.asarray(fun(z0), dtype=float)
    jac = np.empty((f0.size, z0.size))
    for j in range(z0.size):
        dz = np.zeros_like(z0)
        dz[j] = steps[j]
        jac[:, j] = (np.asarray(fun(z0 + dz)) - np.asarray(fun(z0 - dz))) / (2.0 * steps[j])
    return jac


@dataclass(frozen=True, eq=False)
class LinearModel:
    """A linear model in physical units with the scales of its signals."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple
    inputs: tuple
    outputs: tuple
    x_scale: np.ndarray
    u_scale: np.ndarray
    y_scale: np.ndarray
    op: OperatingPoint
    u_ctrl: np.ndarray | None = None
    xc: np.ndarray | None = None
    nonsmooth: NonSmooth = AT_REST

    def statespace(self, scaled=False, name=None, *, si_states=False):
        """The model as a named :class:`control.StateSpace`.

        Parameters
        ----------
        scaled : bool
            True: inputs, states and outputs all divided by their typical
            magnitudes (``u_scale``, ``x_scale``, ``y_scale``): a
            dimensionless model.  False (default): inputs and outputs in SI
            units.
        name : str, optional
            The system's name.
        si_states : bool
            With ``scaled`` False: True gives the states in SI units too;
            False (default) divides each state by its typical magnitude
            (``x_scale``, labels from :func:`scaled_state_labels`:
            ``"P_Z1/1e7"``).  The transfer function is the same; the scaled
            realisation is the one python-control's algorithms handle
            well.  In SI units the matrix A spans about twenty decades
            (pressures of 1e7 Pa beside positions of 1e-4 m), and where
            slycot is installed python-control evaluates frequency
            responses by its TB05AD without balancing: on 1-1000 rad/s
            the gain of the RISE-TAS loop at 30 deg is then up to 8 % off,
            and that of the loop sampled at 1 kHz with the delay T/2 off by
            a factor of up to 6.9 (tests/test_realisation.py).
        """
        A, B, C, D = self.A, self.B, self.C, self.D
        Tx = self.x_scale
        states = list(self.states)
        if scaled:
            Tu, Ty = self.u_scale, self.y_scale
            A = A * Tx[None, :] / Tx[:, None]
            B = B * Tu[None, :] / Tx[:, None]
            C = C * Tx[None, :] / Ty[:, None]
            D = D * Tu[None, :] / Ty[:, None]
        elif not si_states:
            A = A * Tx[None, :] / Tx[:, None]
            B = B / Tx[:, None]
            C = C * Tx[None, :]
            states = scaled_state_labels(states, Tx)
        return control.ss(A, B, C, D, states=states, inputs=list(self.inputs),
                          outputs=list(self.outputs), name=name)


def plant_linear(op):
    """Jacobians of the plant (reduced state, inputs u1, u2, d) at a hold."""
    p = op.params.packed()
    n = _REDUCED.size
    xs = _scales(REDUCED_STATE_NAMES, _STATE_SCALE)
    us = _scales(("u1", "u2", "d"), _INPUT_SCALE)
    ys = _scales(OUTPUT_NAMES, _OUTPUT_SCALE)
    base = np.array(op.x)
    z0 = np.concatenate([base[_REDUCED], op.inputs])

    def full(z):
        x = base.copy()
        x[_REDUCED] = z[:n]
        return x

    def rhs(z):
        return plant_rhs(0.0, full(z), z[n], z[n + 1], z[n + 2], p)[_REDUCED]

    def out(z):
        return plant_outputs(full(z), p)

    steps = _REL_STEP * np.concatenate([xs, us])
    jf = scaled_jacobian(rhs, z0, steps)
    jg = scaled_jacobian(out, z0, steps)
    return LinearModel(A=jf[:, :n], B=jf[:, n:], C=jg[:, :n], D=jg[:, n:],
                   states=REDUCED_STATE_NAMES, inputs=("u1", "u2", "d"), outputs=OUTPUT_NAMES,
                   x_scale=xs, u_scale=us, y_scale=ys, op=op)


def _memory_decoupled(op):
    """True if no state or output depends on the impact-speed memories.

    At a hold every memory is 0, below the floor collision.v0_min that the
    contact law uses instead, so perturbing it changes nothing else.
    """
    p = op.params.packed()
    base = np.array(op.x)
    f0 = plant_rhs(0.0, base, op.u[0], op.u[1], 0.0, p)[_REDUCED]
    y0 = plant_outputs(base, p)
    h = _REL_STEP * _STATE_SCALE["v0_base"]
    for i in _MEMORY:
        for sign in (1.0, -1.0):
            x = base.copy()
            x[i] += sign * h
            if np.any(plant_rhs(0.0, x, op.u[0], op.u[1], 0.0, p)[_REDUCED] != f0):
                return False
            if np.any(plant_outputs(x, p) != y0):
                return False
    return True


# ---------------------------------------------------------------------------
# Controllers at a hold
# ---------------------------------------------------------------------------


#: Indices in the plant state of the measured signals of the model-based laws:
#: theta, theta_dot, P_Z1, P_F1, P_Z2, P_F2.
# (the Python body of the jitted cylinder_offset: calling it would compile at import)
_offset = getattr(cylinder_offset, "py_func", cylinder_offset)
MEAS_INDEX = np.array([0, 1, _offset(0) + 2, _offset(0) + 3, _offset(1) + 2, _offset(1) + 3])


@dataclass(frozen=True, eq=False)
class _HeldController:
    """A control law evaluated with its reference held at a hold.

    ``evaluate(xc, x)`` returns the pump commands (u1, u2) [V] and the
    controller-state derivative for the full controller state ``xc`` and
    plant state ``x``; ``law(xc, meas)`` the same for the declared
    measurements ``meas`` (``measurements``, their values at the hold
    ``meas0``); ``keep`` lists the controller states of the linear model and
    ``xc0`` the controller state at the hold.
    """

    kind: str
    evaluate: object
    xc0: np.ndarray
    keep: np.ndarray
    names: tuple
    scales: np.ndarray
    all_scales: np.ndarray
    law: object = None
    measurements: tuple = ()
    meas0: np.ndarray | None = None


def _least_squares_hold(op, evaluate, n_states, scales, name):
    """The controller state at which the held law gives the hold's commands and rests.

    Solves u(xc) = op.u, dxc(xc) = 0 in the least-squares sense (MINPACK's
    Levenberg-Marquardt on the scaled states); a residual above 1e-9 of the
    command scale means the controller ``name`` has no equilibrium at this
    hold (:class:`~erectctl.errors.HoldStateError`, saying how to give one).
    """
    from scipy.optimize import least_squares

    if n_states == 0:
        return np.zeros(0)
    target = np.asarray(op.u, dtype=float)

    def residual(z):
        u, dxc = evaluate(z * scales)
        return np.concatenate([u - target, dxc])

    sol = least_squares(residual, np.zeros(n_states), method="lm", xtol=1e-14, ftol=1e-14)
    res = residual(sol.x)
    if not np.all(np.isfinite(res)) or np.max(np.abs(res)) > 1e-9 * max(1.0, np.max(
            np.abs(target))):
        raise HoldStateError(
            f"controller {name!r} has no state at which it holds theta0 = "
            f"{math.degrees(op.theta0):.3f} deg with the hold's commands {target} V "
            f"(residual {np.max(np.abs(res)):.3g} of the least-squares hold), so its loop "
            f"has no linear model there; give the Controller hold_state=f, f(op, evaluate, "
            f"meas0, weights=None) -> its state at the hold op (evaluate(xc) gives (u, dxc) "
            f"there; see erectctl.Controller)")
    return sol.x * scales


def held_controller(controller, op, gains=None, *, nominal=None, weights=None):
    """The controller at the hold ``op`` (reference x1d = theta0, derivatives 0)."""
    params = op.params
    params, nominal = resolve_models(params, nominal)
    ctrl = resolve_controller(controller, params, nominal, gains=gains)
    pp = params.packed()
    ref = np.array([op.theta0, 0.0, 0.0, 0.0])
    index = ctrl.measurement_index
    full = np.empty(N_MEASUREMENTS)

    def law(xc, meas):
        y, dxc = ctrl.evaluate(0.0, xc, ref, meas)
        return y[:2].copy(), dxc

    def evaluate(xc, x):
        true_measurements(np.ascontiguousarray(x, dtype=float), pp, full)
        return law(xc, full[index])

    x_hold = np.array(op.x)
    true_measurements(x_hold, pp, full)
    meas0 = full[index].copy()
    if ctrl.hold_state is not None:
        xc0 = np.asarray(ctrl.hold_state(op, lambda xc: evaluate(xc, x_hold), meas0,
                                         weights=weights), dtype=float)
    else:
        if weights is not None:
            raise ParameterError(f"{ctrl.name} has no network; weights must be None")
        xc0 = _least_squares_hold(op, lambda xc: evaluate(xc, x_hold), ctrl.n_states,
                                  ctrl.state_scales, ctrl.name)
    keep = np.array([ctrl.states.index(s) for s in ctrl.linear_states], dtype=int)
    return _HeldController(kind=ctrl.name, evaluate=evaluate, xc0=xc0, keep=keep,
                           names=tuple(ctrl.linear_states), scales=ctrl.state_scales[keep],
                           all_scales=ctrl.state_scales, law=law,
                           measurements=tuple(ctrl.measurements), meas0=meas0)


def check_left_out(op, ctrl, x0, xc0):
    """The controller states left out of the linear model must not act at the hold.

    They are the nominal stops' impact-speed memories, which at a hold do
    not touch their stops (:class:`~erectctl.errors.HoldStateError` otherwise).
    """
    u0, dxc0 = ctrl.evaluate(xc0, x0)
    for i in sorted(set(range(ctrl.xc0.size)) - set(ctrl.keep.tolist())):
        for sign in (1.0, -1.0):
            xc = xc0.copy()
            xc[i] += sign * _REL_STEP * ctrl.all_scales[i]
            u, dxc = ctrl.evaluate(xc, x0)
            if np.any(u != u0) or np.any(dxc[ctrl.keep] != dxc0[ctrl.keep]):
                raise HoldStateError(
                    f"the states {ctrl.kind} leaves out of its linear model act at theta0 = "
                    f"{math.degrees(op.theta0):.3f} deg; no linear model without them (keep "
                    f"them in the Controller's linear_states)")


def _loop_linear(op, ctrl):
    """Jacobians of the loop opened at the plant input: (u1, u2) -> (u1_ctrl, u2_ctrl)."""
    p = op.params.packed()
    n = _REDUCED.size
    m = ctrl.keep.size
    base = np.array(op.x)
    xs = np.concatenate([_scales(REDUCED_STATE_NAMES, _STATE_SCALE), ctrl.scales])
    us = _scales(("u1", "u2"), _INPUT_SCALE)
    z0 = np.concatenate([base[_REDUCED], ctrl.xc0[ctrl.keep], op.u])

    def split(z):
        x = base.copy()
        x[_REDUCED] = z[:n]
        xc = ctrl.xc0.copy()
        xc[ctrl.keep] = z[n:n + m]
        return x, xc

    def rhs(z):
        x, xc = split(z)
        _u, dxc = ctrl.evaluate(xc, x)
        return np.concatenate([plant_rhs(0.0, x, z[n + m], z[n + m + 1], 0.0, p)[_REDUCED],
                               dxc[ctrl.keep]])

    def out(z):
        x, xc = split(z)
        return ctrl.evaluate(xc, x)[0]

    # The controller states left out (the nominal stops' impact-speed
    # memories) must not act: at a hold the nominal stops are not touched.
    check_left_out(op, ctrl, *split(z0))

    steps = _REL_STEP * np.concatenate([xs, us])
    jf = scaled_jacobian(rhs, z0, steps)
    jg = scaled_jacobian(out, z0, steps)
    k = n + m
    return LinearModel(A=jf[:, :k], B=jf[:, k:], C=jg[:, :k], D=jg[:, k:],
                   states=REDUCED_STATE_NAMES + ctrl.names, inputs=("u1", "u2"),
                   outputs=("u1_ctrl", "u2_ctrl"), x_scale=xs, u_scale=us,
                   y_scale=_scales(("u1_ctrl", "u2_ctrl"), _OUTPUT_SCALE), op=op,
                   u_ctrl=out(z0), xc=ctrl.xc0.copy())


def _check_linearize(theta0, controller, params, nominal):
    """The arguments of :func:`linearize`, checked before any work (ParameterError)."""
    theta0 = check_real("theta0", theta0, unit="rad")
    if controller is not None and not isinstance(controller, Controller):
        check_controller(controller)
    check_parameters("params", params)
    check_parameters("nominal", nominal)
    return theta0


def checked_hold(theta0, controller=None, params=None, nominal=None):
    """The hold at ``theta0`` after the argument checks, its memories checked inert."""
    theta0 = _check_linearize(theta0, controller, params, nominal)
    op = operating_point(theta0, params)
    if not _memory_decoupled(op):
        raise OperatingPointError(
            f"the impact-speed memories act at theta0 = {math.degrees(op.theta0):.3f} deg "
            f"(a stop is being struck); no linear model without them")
    return op


def _charge_state(op):
    """The charge circuits at the operating point ``op`` (:attr:`NonSmooth.charge`)."""
    flows = charge_circuit_flows(np.ascontiguousarray(op.x), op.params.packed())
    return {"lines": float(flows[0].max()), "pump": float(flows[1].max()),
            "relief": float(flows[2].max()), "tank": float(flows[3].max()),
            "rod_pressure": min(op.states["P_F1"], op.states["P_F2"]),
            "charge_pressure": min(op.states["P_c1"], op.states["P_c2"])}


def linear_model(theta0, controller=None, params=None, *, gains=None, nominal=None,
                 weights=None, treatment="at_rest"):
    """The :class:`LinearModel` behind :func:`linearize` (same arguments), unnamed.

    The plant's (``controller`` None) or the loop broken at the plant input
    u, in physical units with the scales of its signals; the analyses built
    on the Jacobians (margins, describing functions, the sampled loop) read
    it instead of a named :class:`control.StateSpace`.  ``treatment`` (one
    of :data:`erectctl.analysis.nonsmooth.TREATMENTS`) says how the
    Coulomb frictions and the sign term enter; the model's ``nonsmooth``
    names it.
    """
    check_treatment(treatment)
    op = checked_hold(theta0, controller, params, nominal)
    if treatment == "at_rest":
        if controller is None:
            return plant_linear(op)
        ctrl = held_controller(controller, op, gains, nominal=nominal, weights=weights)
        return _loop_linear(op, ctrl)
    params, nominal = resolve_models(op.params, nominal)
    ns = nonsmooth_treatment(treatment, op.theta0, params, nominal=nominal,
                             gains=gains if controller is not None else None)
    if treatment == "in_motion":
        # The pressures, charge pressures and commands of the steady passage at
        # the reference's speed: there the valves sit where the motion puts them
        # (with the limited supply the charge relief shut and the rod sides fed
        # from tank), and their slopes are taken there.
        op = motion_point(op.theta0, ns.theta_dot, params)
        ns = replace(ns, charge=_charge_state(op))
    # The Coulomb amplitudes scaled at zero velocity: no amplitude acts there
    # (the hold stays the equilibrium; in motion the passage's pressures and
    # commands are kept), and the slopes are those of ``ns``.
    x = np.array(op.x)
    x[_VELOCITIES] = 0.0
    sp = ns.scaled_parameters(params)
    scaled = OperatingPoint(theta0=op.theta0, x=x, u=op.u, d=op.d, y=plant_outputs(x, sp.packed()),
                            stage=op.stage, residual=op.residual, params=sp)
    if controller is None:
        lin = plant_linear(scaled)
    else:
        ctrl = held_controller(controller, scaled, ns.scaled_gains(controller, gains),
                               nominal=ns.scaled_parameters(nominal), weights=weights)
        lin = _loop_linear(scaled, ctrl)
    return replace(lin, op=op, nonsmooth=ns)


def linearize(theta0: float, controller: str | Controller | None = None,
              params: Parameters | None = None, *,
              gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
              nominal: Parameters | None = None, weights: ArrayLike | None = None,
              treatment: str = "at_rest", si_states: bool = False) -> "control.StateSpace":
    """Linear model at the hold of angle ``theta0``: the plant, or a loop opened at u.

    Parameters
    ----------
    theta0 : float
        Erection angle of the hold [rad], in (0, pi/2) (:func:`operating_point`).
    controller : {None, "RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC"} or Controller
        None linearises the plant alone.  A controller (a paper name or any
        :class:`~erectctl.controllers.protocol.Controller`) linearises its
        loop opened at the plant input, with the reference held at the hold
        (x1d = theta0, its derivatives 0) and the controller state at which
        it gives the hold's commands (the controller's ``hold_state``, or a
        least-squares solve of u = u_hold, dxc = 0).
    params : Parameters, optional
        The plant's parameters.
    gains : Gains or PIDGains, optional
        The controller's gains (default: the paper's).
    nominal : Parameters, optional
        The controller's nominal model (default
        :func:`erectctl.controllers.nominal.nominal_parameters` of ``params``).
    weights : array_like, optional
        Value at which the network weights W_hat of RISE-NN-TAS are frozen
        (default 0, the paper's initial value W_hat(0) = 0).
    treatment : {"at_rest", "in_motion", "excluded"}
        How the smoothed Coulomb frictions and the RISE sign term enter
        (:mod:`erectctl.analysis.nonsmooth`): their slopes at the hold
        (default, the model of a creeping load), at the speed the case-1
        reference has at theta0 (the loop during the erection), or removed.
        The system's name ends with the treatment.
    si_states : bool
        False (default): each state divided by its typical magnitude
        (labels ``"P_Z1/1e7"``, ``"x_p1/1e-3"``: :func:`scaled_state_labels`),
        the realisation python-control's algorithms handle well; True: the
        states in SI units, an ill-conditioned realisation of the same
        transfer function (:meth:`LinearModel.statespace` says by how much
        python-control's frequency responses through slycot then err).

    Returns
    -------
    control.StateSpace
        Plant alone: inputs u1, u2 [V] and d [N m]; the 14 states of
        :data:`REDUCED_STATE_NAMES` (scaled, see ``si_states``); the outputs of
        :data:`erectctl.OUTPUT_NAMES` (theta, sync_error, P_Z1 ... P_F2, F1,
        F2, ...).  With a controller: inputs u1, u2 (plant input) [V];
        states the 14 plant states followed by the controller's
        (rise_integral [rad/s^2] and W1..Wn, or int_e1, int_e2 [rad s]);
        outputs u1_ctrl, u2_ctrl, the commands the controller computes [V].
        Closing the loop is u = u_ctrl (positive unit feedback), so the
        negative-feedback loop transfer function is L = -G.  Deviations from
        the hold; inputs and outputs in SI units, states scaled unless
        ``si_states``.

    Raises
    ------
    OperatingPointError
        If there is no hold at theta0 (see :func:`operating_point`), also
        for theta0 outside (0, pi/2).
    HoldStateError
        (an OperatingPointError) If a Controller object without
        ``hold_state`` has no state at which the held law gives the hold's
        commands and rests: the message names it and says how to give one.
    ParameterError
        Before any work: a theta0 that is not a finite real number, an
        unknown controller, ``params`` or ``nominal`` that are not
        :class:`erectctl.Parameters`, or gains of the wrong kind.

    Notes
    -----
    **Jacobians.** Central differences with a step of 1e-6 times the
    typical magnitude of each variable: 10 Pa on the pressures, 1e-9 m and
    1e-9 m/s on the stage positions and rates, 1e-9 rad and rad/s on the
    angles and rates, 1e-10 rad on the twists, 1e-6 V on the commands.  Not
    :func:`control.linearize`: it takes forward differences (first-order
    error) with one absolute step of 1e-6 in every coordinate, which is
    2e-3 of a Hertz penetration (~5e-4 m) but 1e-13 of a pressure, whose
    column is then set by the rounding of rates whose terms reach 1e6 Pa/s.
    At 30 deg its matrix A differs from these central differences by up to
    3e-3 of a column's largest entry (1e-3 on the stage positions, 4e-4 on
    the pressures) and moves the slow drift pole by 0.4 %; the central
    differences agree with fourth-order ones of other steps to 1e-5.

    **What is left out.** The eight impact-speed memories of the plant (and
    the two of the controllers' nominal stops) are removed: at a hold they
    are zero, below the floor ``collision.v0_min`` that the contact law uses
    instead, so nothing depends on them (checked); they would only add
    unobservable modes.

    **Smoothed terms: the treatment.** Every velocity is zero at a hold,
    where the smoothed Coulomb shapes tanh(v / eps) are steepest.  At rest
    (``treatment="at_rest"``) the model sees the load's Coulomb friction as
    a viscous damping A_f / eps_f = 1.75e6 N m s (22 times B) and each
    seal's as F_c / eps_v (1.25e6 N s/m for cylinder 1, 156 times b_v1),
    the hydraulic mode is then overdamped (real poles); this linear model
    holds for velocities well below eps_f, eps_v: a step of 0.01 V on both
    pumps (x_p_dot ~ 4e-4 m/s) already departs from it by 15-30 %, one of
    2e-4 V (~1e-5 m/s) by about 1 % (tests/test_analysis.py).  During the
    erection the rods move at 80-260 mm/s, 40-130 eps_v: the frictions are
    constant in sign and their slope is that of the smoothed shape at the
    operating speed, which ``treatment="in_motion"`` takes (about 0; the
    hydraulic mode is then a lightly damped pair near 29 rad/s at 30 deg).
    The slopes of the velocity-driven Coulomb and sign terms are the
    factors of :class:`~erectctl.analysis.nonsmooth.NonSmooth`.  The valves
    are pressure-driven, and each treatment takes their slopes at its
    operating point's pressures: at rest and excluded the hold's (reliefs
    closed, charge check and shuttle conducting at the charge pressure); in
    motion those of the steady passage at the reference's speed
    (:func:`~erectctl.analysis.operating.motion_point`, its velocities set
    to 0 and its pump commands kept), where the limited charge supply is
    saturated at the paper's speeds (at 30 deg the charge relief shut,
    the charge circuits at 0.17 MPa, the rod sides at 0.09 MPa fed from
    tank through the anti-cavitation checks).  There the RISE-TAS common
    loop's phase margin is 4.95 deg; taken at the hold's pressures it
    would read 16.92 deg, and the loop measured on the nonlinear closed
    loop reads 4.74 (tests/test_motion.py).

    **Controller terms.**

    * RISE sign term beta sgn(z2): the laws use tanh(z2 / eps_sign), and the
      linear model takes its slope at z2 = 0, beta / eps_sign (5e4 1/s^3 for
      the paper's beta = 5 and the default eps_sign = 1e-4): the slope of the
      *smoothed* sign, at rest and in motion alike (z2, the tracking error,
      is zero on the reference); ``treatment="excluded"`` removes it.  The
      true sign function has no linearisation (its slope at 0 is infinite);
      the figure only describes the implemented law.
    * Network (RISE-NN-TAS): W_hat frozen at ``weights`` (default 0); the
      adaptation W_hat_dot = Gamma h z2 stays in the model as states,
      linearised (h depends on the held reference only, so each weight is
      an integrator of z2 with gain gamma h_j).  The value of ``weights``
      does not change the model: h is constant, and I absorbs W_hat^T h.
    * Pump saturation: inactive (the hold needs about 0.1 V, the passage at
      30 deg 4.3 V, of 10 V); the
      plant's smooth clip has slope 1 there.
    * RISE integral I: a state, set at the hold so that the sum u1 + u2 of
      the controller's commands equals the plant's.  The thrust allocation
      splits F_t with the *nominal* arms l1, l2 and the plant's twist
      balance uses the true ones, so the difference u1 - u2 cannot match as
      well: at 30 deg the controller asks (0.098, 0.007) V where the hold
      takes (0.046, 0.059) V (``margins`` reports both).  The Jacobians are
      taken at the hold regardless; the true closed-loop equilibrium has a
      small twist instead.

    Examples
    --------
    >>> import numpy as np
    >>> from erectctl.analysis import linearize
    >>> sys = linearize(np.radians(30.0))
    >>> sys.ninputs, sys.nstates
    (3, 14)
    >>> loop = linearize(np.radians(30.0), controller="RISE-TAS")
    >>> loop.output_labels
    ['u1_ctrl', 'u2_ctrl']
    """
    lin = linear_model(theta0, controller, params, gains=gains, nominal=nominal,
                       weights=weights, treatment=treatment)
    what = "plant" if controller is None else f"{getattr(controller, 'name', controller)} loop at u"
    return lin.statespace(name=system_name(
        f"{what} at {math.degrees(lin.op.theta0):.6g} deg, {lin.nonsmooth.treatment}"),
        si_states=si_states)


def system_name(text):
    """``text`` as a python-control system name: '.' (its hierarchy separator) becomes ','."""
    return text.replace(".", ",")


# ---------------------------------------------------------------------------
# Frequency domain
# ---------------------------------------------------------------------------

#: Default frequency grid of the margins [rad/s]: the plant's modes lie
#: between 1e-3 rad/s (the leakage drift) and 2e3 rad/s (contacts, oil); the
#: grid is refined around lightly damped poles (:func:`_grid`).
