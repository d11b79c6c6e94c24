"""Linear analysis around erection holds and the stability conditions of the paper.

Four groups of functions:

* holds -- :func:`operating_point` finds the static hold of the plant at an
  erection angle with :func:`control.find_operating_point`
  (:class:`OperatingPoint`);
* linear models -- :func:`linearize` gives the plant alone, or a
  controller's loop opened at the plant input, as a named
  :class:`control.StateSpace`, with scaled central-difference Jacobians;
* frequency domain -- :func:`margins` (loop-at-a-time, common/differential
  mode, disk margins), :func:`margins_table`, :func:`plot_margins` and
  :func:`bode_by_angle`;
* the conditions of the stability proof -- the matrix Lambda of Eq. 60
  (:func:`lyapunov_matrix`, :class:`LambdaCheck`, :func:`feasibility_map`,
  :func:`plot_feasibility`) and the RISE gain condition of Eq. 53 estimated
  from a closed-loop simulation (:func:`rise_bound_check`,
  :class:`RiseBoundCheck`).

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

Angles: :func:`operating_point`, :func:`linearize` and :func:`margins` take
the erection angle in radians (like every state of the package);
:func:`margins_table`, :func:`plot_margins`, :func:`bode_by_angle` and the
command line take lists of angles in degrees, because they are report
facing.

Examples
--------
>>> import numpy as np
>>> from erectctl import analysis
>>> op = analysis.operating_point(np.radians(30.0))
>>> bool(op.residual < 1e-9)
True
>>> analysis.lyapunov_matrix(10, 10, 30, 30, 20).positive_definite
True
"""

import math
import re
import warnings
from dataclasses import dataclass, field

import numpy as np

from . import layout as L
from ._jit import njit
from ._lazy import control
from .blocks import _controller_vector
from .controllers import (C_BETA, C_CENTRES, C_EPS_STAGE, C_K2, C_K3, C_K4, C_NN_N,
                          C_NN_WIDTH, C_NOMINAL, CONTROLLER_NAMES, Gains, PIDGains,
                          allocation_law, flow_law, nominal_acceleration, nominal_inertia,
                          nominal_stop_force, nominal_thrust, pid_cc_law, pid_vector,
                          rise_law)
from .dynamics import (N_STATES, OUTPUT_NAMES, STATE_NAMES, cylinder_kinematics,
                       cylinder_offset, plant_outputs, plant_rhs)
from .errors import OperatingPointError, ParameterError
from .kinematics import cylinder_extension, lever_arm
from .nominal import nominal_parameters
from .parameters import Parameters

__all__ = [
    "OperatingPoint", "operating_point", "linearize", "margins", "margins_table",
    "plot_margins", "bode_by_angle", "LambdaCheck", "lyapunov_matrix", "feasibility_map",
    "plot_feasibility", "RiseBoundCheck", "rise_bound_check", "bound_estimates",
    "acceleration_residual", "REDUCED_STATE_NAMES", "LOOPS", "LAMBDA_GAINS",
    "PAPER_LAMBDA_GAINS", "DEFAULT_ANGLES_DEG",
]

# ---------------------------------------------------------------------------
# Typical magnitudes: the scale of each variable at a hold.  They set the
# finite-difference steps (a fixed fraction of the scale), the state scaling of
# the realisations used for frequency responses, and the residual test of a
# hold.  Positions and angles are set by the Hertz penetrations (1e-4..1e-3 m)
# and the twist (1e-5..1e-4 rad) they move, velocities by the widths of the
# smoothed Coulomb and valve shapes (eps_f, eps_v, eps_sm ~ 1e-3), pressures
# by their size.
# ---------------------------------------------------------------------------

_STATE_SCALE = {
    "theta": 1e-3, "theta_dot": 1e-3,                  # [rad], [rad/s]
    "omega": 1e-4, "omega_dot": 1e-3,                  # [rad], [rad/s]
    "s": 1e-3, "s_dot": 1e-3,                          # [m], [m/s]
    "P_Z": 1e7, "P_F": 1e7,                            # [Pa]
    "v0_base": 0.1, "v0_stage": 0.1, "v0_seat": 0.1, "v0_end": 0.1,   # [m/s]
    "rise_integral": 1.0,                              # [rad/s^2]
    "W": 1.0,                                          # [rad/s^2]
    "int_e": 1e-2,                                     # [rad s]
}
_INPUT_SCALE = {"u1": 1.0, "u2": 1.0, "d": 1e4}        # [V], [V], [N m]
_OUTPUT_SCALE = {
    "theta": 1e-3, "theta_dot": 1e-3, "xp": 1e-3, "xp_dot": 1e-3, "P_Z": 1e7, "P_F": 1e7,
    "F": 1e5, "sync_error": 1e-3, "twist": 1e-4, "internal_moment": 1e4, "s": 1e-3,
    "F_N": 1e5, "u_ctrl": 1.0,
}
#: Central-difference step as a fraction of the typical magnitude [-].
_REL_STEP = 1e-6

#: Plant states of the linear models: all but the eight impact-speed memories.
REDUCED_STATE_NAMES = tuple(n for n in STATE_NAMES if not n.startswith("v0_"))
_REDUCED = np.array([STATE_NAMES.index(n) for n in REDUCED_STATE_NAMES])
_MEMORY = np.array([i for i, n in enumerate(STATE_NAMES) if n.startswith("v0_")])

#: Erection angles of the default margins table [deg].
DEFAULT_ANGLES_DEG = (5.0, 15.0, 30.0, 45.0, 60.0, 75.0, 85.0)


def _scale_of(name, table):
    """The typical magnitude of signal ``name``; cylinder/neuron indices are ignored."""
    if name in table:
        return table[name]
    return table[re.sub(r"\d", "", name)]


def _scales(names, table):
    return np.array([_scale_of(n, table) for n in names])


# ---------------------------------------------------------------------------
# Holds
# ---------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class OperatingPoint:
    """A hold of the plant: the load at rest at an erection angle.

    Attributes
    ----------
    theta0 : float
        Erection angle of the hold [rad].
    x : ndarray, shape (22,)
        Plant state (:data:`erectctl.STATE_NAMES`): theta = theta0, every
        velocity, both twists and every impact-speed memory zero; stage
        positions [m] and pressures [Pa] from the balance.
    u : ndarray, shape (2,)
        Pump commands (u1, u2) that replace the leakage [V].
    d : float
        External moment, 0 [N m].
    y : ndarray, shape (19,)
        Plant outputs (:data:`erectctl.OUTPUT_NAMES`) at the hold.
    stage : int
        1 below the stage change (first stages moving, second stages seated),
        2 above it (first stages on their extended stops).
    residual : float
        Largest state derivative, each divided by the typical rate of its
        state (:func:`operating_point`, Notes) [-].
    params : Parameters
        The plant's parameters.
    """

    theta0: float
    x: np.ndarray
    u: np.ndarray
    d: float
    y: np.ndarray
    stage: int
    residual: float
    params: Parameters = field(repr=False)

    def __post_init__(self):
        for name in ("x", "u", "y"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def outputs(self):
        """The outputs as a dict ``{name: value}`` (SI units)."""
        return dict(zip(OUTPUT_NAMES, (float(v) for v in self.y)))

    @property
    def states(self):
        """The state as a dict ``{name: value}`` (SI units)."""
        return dict(zip(STATE_NAMES, (float(v) for v in self.x)))

    @property
    def inputs(self):
        """The plant inputs [u1, u2, d] as an array [V, V, N m]."""
        return np.array([self.u[0], self.u[1], self.d])


#: States fixed at a hold: theta, all velocities, twists and memories.
_HOLD_FIXED = [0, 1, 2, 3, 4, 5] + [cylinder_offset(k) + j for k in (0, 1)
                                    for j in (1, 4, 5, 6, 7)]
#: Derivatives solved for: erection and twist-1 accelerations, sleeve
#: accelerations and the four pressure rates.  The twist-2 acceleration is the
#: same unbalance as twist 1 (times sin psi instead of cos psi) and is checked
#: afterwards; the remaining derivatives vanish identically at zero velocity.
_HOLD_DERIVS = [1, 3] + [cylinder_offset(k) + j for k in (0, 1) for j in (1, 2, 3)]
#: Free variables: stage positions and pressures (states), then u1, u2.
_HOLD_FREE = [cylinder_offset(k) + j for k in (0, 1) for j in (0, 2, 3)]


def _static_hold(theta0, params):
    """The hold from the static balance, for the initial guess and the checks.

    The gravity moment is shared by the two thrusts so that the twist is
    balanced (F1 l1 = F2 l2), the rod sides sit at the charge pressure and the
    active areas are those of the moving stage; the sleeve force rests on the
    seat (stage 1) or the extended stop (stage 2), whose Hertz penetration
    gives s.  Returns (x, u, stage, thrusts, piston pressures).
    """
    geo = params.mechanism.geometry
    cyl, fl, ld, tw, col = (params.cylinder, params.fluid, params.load, params.twist,
                            params.collision)
    xp = float(cylinder_extension(theta0, geo))
    tau = float(lever_arm(theta0, geo)[0])
    thrust = ld.m * ld.g * ld.L8 * math.cos(ld.beta2 + theta0) / tau
    forces = (thrust * tw.l2 / tw.l, thrust * tw.l1 / tw.l)
    stage = 1 if xp < cyl.stroke1 else 2
    AZ, AF = (cyl.A1Z, cyl.A1F) if stage == 1 else (cyl.A2Z, cyl.A2F)
    K = col.K_a if stage == 1 else col.K_b
    gain = params.pump.D_p * params.pump.k_w / 60.0
    x = np.zeros(N_STATES)
    x[0] = theta0
    u = np.zeros(2)
    pz = []
    for k, Fk in enumerate(forces):
        o = cylinder_offset(k)
        PZ = (Fk + AF * fl.P_charge) / AZ
        sleeve = (cyl.A1Z - cyl.A2Z) * PZ - (cyl.A1F - cyl.A2F) * fl.P_charge
        delta = (max(sleeve, 0.0) / K) ** (1.0 / col.n)
        x[o] = xp + delta if stage == 1 else cyl.stroke1 + delta
        x[o + 2], x[o + 3] = PZ, fl.P_charge
        u[k] = (fl.C_t + params.pump.C_p) * (PZ - fl.P_charge) / gain
        pz.append(PZ)
    return x, u, stage, np.array(forces), np.array(pz)


def _rate_scales(x, params):
    """Typical magnitude of each state derivative at a hold (residual test).

    Kinematic rows: the velocity scales; accelerations: the gravity moment
    over the inertia, or the largest pressure force over the sleeve mass;
    pressure rates: the compression rate beta_e Q / V of the flow Q that one
    volt of command delivers; memories: v0_min / tau_v0.
    """
    ld, tw, cyl, fl, col = params.load, params.twist, params.cylinder, params.fluid, \
        params.collision
    mgl = ld.m * ld.g * ld.L8
    q1v = params.pump.D_p * params.pump.k_w / 60.0
    scale = np.empty(N_STATES)
    scale[0], scale[1] = _STATE_SCALE["theta_dot"], mgl / ld.J
    scale[2], scale[3] = _STATE_SCALE["omega_dot"], mgl / tw.J1
    scale[4], scale[5] = _STATE_SCALE["omega_dot"], mgl / tw.J2
    xp = float(cylinder_extension(x[0], params.mechanism.geometry))
    for k in range(2):
        o = cylinder_offset(k)
        s, q = x[o], xp - x[o]
        VZ = cyl.V0Z + cyl.V_line + cyl.A1Z * s + cyl.A2Z * q
        VF = cyl.V0F + cyl.V_line - cyl.A1F * s - cyl.A2F * q
        scale[o] = _STATE_SCALE["s_dot"]
        scale[o + 1] = fl.P_relief * cyl.A1Z / cyl.m_stage
        scale[o + 2] = fl.beta_e * q1v / VZ
        scale[o + 3] = fl.beta_e * q1v / VF
        scale[o + 4:o + 8] = col.v0_min / col.tau_v0
    return scale


def _check_angle(theta0):
    try:
        theta0 = float(theta0)
    except (TypeError, ValueError):
        raise OperatingPointError(f"theta0 = {theta0!r} is not a number [rad]") from None
    if not (math.isfinite(theta0) and 0.0 < theta0 < math.pi / 2):
        raise OperatingPointError(
            f"theta0 = {theta0!r} rad ({math.degrees(theta0):.4g} deg) is outside the "
            f"erection range (0, 90) deg: at 0 and 90 deg the load rests on the stops, "
            f"which is no hydraulic hold (angles are in radians)")
    return theta0


def _check_params(params):
    params = Parameters() if params is None else params
    if not isinstance(params, Parameters):
        raise ParameterError(f"params must be an erectctl.Parameters, got "
                             f"{type(params).__name__}")
    return params


def operating_point(theta0, params=None):
    """The hold of the plant at erection angle ``theta0``.

    The load rests at theta0 with zero erection rate, no twist
    (omega1 = omega2 = 0), zero stage velocities and zero impact-speed
    memories; the piston pressures carry the gravity moment, shared so that
    the twist is balanced (F1 l1 = F2 l2); the shuttle valve ties each rod
    side to the charge pressure; the pump commands replace the leakage
    (C_t + C_p)(P_Z - P_F).  The stage positions s1, s2 (resting on the
    second-stage seat below the stage change, on the first-stage extended
    stop above it), the four pressures and u1, u2 are found by
    :func:`control.find_operating_point` on :func:`erectctl.plant` with d = 0,
    starting from the static balance.

    Parameters
    ----------
    theta0 : float
        Erection angle [rad], in (0, pi/2).
    params : Parameters, optional
        Physical parameters (default :class:`erectctl.Parameters`).

    Returns
    -------
    OperatingPoint

    Raises
    ------
    OperatingPointError
        If theta0 is outside (0, 90) deg, if the pressure the hold needs
        reaches the relief pressure (the relief valve would have to pass the
        pump flow, which is no hold) or falls to the charge pressure, if the
        command it needs saturates the pump, or if the solver finds no point
        whose scaled residual is below 1e-9.

    Notes
    -----
    ``find_operating_point`` solves 8 equations -- the erection and twist-1
    accelerations, the two sleeve accelerations and the four pressure rates --
    for 8 unknowns (s1, s2, the four pressures, u1, u2); MINPACK's ``hybr`` is
    given the scale of every unknown (``diag``), because they mix 1e-3 m,
    1e7 Pa and 1e-1 V.  The result is accepted when every one of the 22 state
    derivatives, divided by the typical rate of its state (gravity moment
    over inertia for the accelerations, pressure force over the sleeve mass,
    beta_e times the flow of one volt of command over the chamber volume for
    the pressure rates), is below 1e-9, and theta equals theta0 exactly.

    Examples
    --------
    >>> import numpy as np
    >>> from erectctl.analysis import operating_point
    >>> op = operating_point(np.radians(15.0))
    >>> op.stage
    1
    >>> bool(abs(op.outputs["P_F1"] - 1.0e6) < 1.0)
    True
    """
    from .blocks import plant as plant_block

    theta0 = _check_angle(theta0)
    params = _check_params(params)
    fl, pump = params.fluid, params.pump
    x0, u0, _stage, _forces, pz = _static_hold(theta0, params)
    deg = math.degrees(theta0)
    if pz.max() >= fl.P_relief:
        raise OperatingPointError(
            f"no hold at theta0 = {deg:.3f} deg: the piston side of cylinder "
            f"{int(np.argmax(pz)) + 1} needs {pz.max() * 1e-6:.3f} MPa, at or above the "
            f"relief pressure fluid.P_relief = {fl.P_relief * 1e-6:.3f} MPa; the relief "
            f"valve would pass the pump flow and the load would sink")
    if pz.min() <= fl.P_charge:
        raise OperatingPointError(
            f"no hold at theta0 = {deg:.3f} deg: the gravity thrust needs a piston "
            f"pressure of only {pz.min() * 1e-6:.3f} MPa, not above the charge pressure "
            f"fluid.P_charge = {fl.P_charge * 1e-6:.3f} MPa; the rod side would be the high "
            f"side (a hold with the pump reversed, not modelled here)")
    if np.max(np.abs(u0)) >= pump.u_max - 5.0 * pump.eps_u:
        raise OperatingPointError(
            f"no hold at theta0 = {deg:.3f} deg: replacing the leakage needs "
            f"{np.max(np.abs(u0)):.3f} V, beyond the pump limit pump.u_max = {pump.u_max} V")

    p = params._packed
    free_scale = np.concatenate([_scales([STATE_NAMES[i] for i in _HOLD_FREE], _STATE_SCALE),
                                 [0.1, 0.1]])
    sys = plant_block(params)
    with warnings.catch_warnings():
        # find_operating_point counts the (unconstrained) outputs as
        # constraints when the output indices are left at their default.
        warnings.filterwarnings("ignore", message="number of constraints",
                                category=UserWarning)
        sol = control.find_operating_point(
            sys, x0, np.array([u0[0], u0[1], 0.0]), ix=_HOLD_FIXED, iu=[2],
            idx=_HOLD_DERIVS, return_result=True, root_method="hybr",
            root_kwargs={"options": {"diag": 1.0 / free_scale, "xtol": 1e-13}})
    x = np.array(sol.states, dtype=float)
    u = np.array(sol.inputs, dtype=float)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
        raise OperatingPointError(f"no hold found at theta0 = {deg:.3f} deg "
                                  f"({sol.result.message})")
    dx = plant_rhs(0.0, x, u[0], u[1], 0.0, p)
    residual = float(np.max(np.abs(dx) / _rate_scales(x, params)))
    if not residual < 1e-9 or x[0] != theta0:
        raise OperatingPointError(
            f"no hold found at theta0 = {deg:.3f} deg: the best point leaves a scaled "
            f"state derivative of {residual:.3g} (largest in "
            f"{STATE_NAMES[int(np.argmax(np.abs(dx) / _rate_scales(x, params)))]}; "
            f"{sol.result.message})")
    for k in range(2):
        o = cylinder_offset(k)
        if x[o + 2] >= fl.P_relief:
            raise OperatingPointError(
                f"no hold at theta0 = {deg:.3f} deg: P_Z{k + 1} = {x[o + 2] * 1e-6:.3f} MPa "
                f"reaches the relief pressure {fl.P_relief * 1e-6:.3f} MPa")
    if np.max(np.abs(u)) >= pump.u_max - 5.0 * pump.eps_u:
        raise OperatingPointError(f"no hold at theta0 = {deg:.3f} deg: the pump command "
                                  f"{np.max(np.abs(u)):.3f} V saturates")
    y = plant_outputs(x, p)
    # Stage from the solution: first stage pressed into its extended stop.
    stage = 2 if x[cylinder_offset(0)] > params.cylinder.stroke1 else 1
    return OperatingPoint(theta0=theta0, x=x, u=u[:2], d=0.0, y=y, stage=stage,
                          residual=residual, params=params)


# ---------------------------------------------------------------------------
# Jacobians
# ---------------------------------------------------------------------------

def _jacobian(fun, z0, steps):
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
class _Linear:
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
    u_ctrl: np.ndarray = None
    xc: np.ndarray = None

    def statespace(self, scaled=False, name=None):
        A, B, C, D = self.A, self.B, self.C, self.D
        if scaled:
            Tx, Tu, Ty = self.x_scale, self.u_scale, self.y_scale
            A = A * Tx[None, :] / Tx[:, None]
            B = B * Tu[None, :] / Tx[:, None]
            C = C * Tx[None, :] / Ty[:, None]
            D = D * Tu[None, :] / Ty[:, None]
        return control.ss(A, B, C, D, states=list(self.states), inputs=list(self.inputs),
                          outputs=list(self.outputs), name=name)


def _plant_linear(op):
    """Jacobians of the plant (reduced state, inputs u1, u2, d) at a hold."""
    p = op.params._packed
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
    jf = _jacobian(rhs, z0, steps)
    jg = _jacobian(out, z0, steps)
    return _Linear(A=jf[:, :n], B=jf[:, n:], C=jg[:, :n], D=jg[:, n:],
                   states=REDUCED_STATE_NAMES, inputs=("u1", "u2", "d"), outputs=OUTPUT_NAMES,
                   x_scale=xs, u_scale=us, y_scale=ys, op=op)


def _memory_decoupled(op):
    """True if no state or output depends on the impact-speed memories.

    At a hold every memory is 0, below the floor collision.v0_min that the
    contact law uses instead, so perturbing it changes nothing else.
    """
    p = op.params._packed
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

_MEAS_INDEX = np.array([0, 1, cylinder_offset(0) + 2, cylinder_offset(0) + 3,
                        cylinder_offset(1) + 2, cylinder_offset(1) + 3])
_PZ1, _PF1, _PZ2, _PF2 = (int(i) for i in _MEAS_INDEX[2:])


@njit
def acceleration_residual(t, x, u1, u2, d, v0_end, v0_base, pp, pn, eps_stage):
    """What the nominal model does not explain of the erection acceleration [rad/s^2].

    ``theta_ddot`` of the true plant (:func:`erectctl.dynamics.plant_rhs`)
    minus the nominal model's estimate from the measured angle, rate and
    chamber pressures with its own stop model
    (:func:`erectctl.controllers.nominal_acceleration`, the estimate the RISE
    law uses): the lumped uncertainty in the controller's normalisation
    (divided by Jbar0).  Shared by :func:`rise_bound_check` and
    :func:`erectctl.reports.lumped_uncertainty`.

    Parameters
    ----------
    t : float
        Time [s].
    x : ndarray, shape (22,)
        Plant state.
    u1, u2 : float
        Pump commands [V].
    d : float
        External moment [N m].
    v0_end, v0_base : float
        The controller's remembered impact speeds of its stop model [m/s].
    pp, pn : ndarray
        Packed true and nominal parameters.
    eps_stage : float
        Width of the controller's smoothed stage switch [m].
    """
    acc = plant_rhs(t, x, u1, u2, d, pp)[1]
    xp = cylinder_extension(x[0], pn[L.MECH_L1:L.MECH_L6 + 1])
    x3 = nominal_thrust(xp, x[_PZ1], x[_PF1], pn, eps_stage)
    x4 = nominal_thrust(xp, x[_PZ2], x[_PF2], pn, eps_stage)
    f0n = nominal_stop_force(x[0], x[1], v0_end, v0_base, pn)[0]
    return acc - nominal_acceleration(x[0], x[1], x3, x4, f0n, pn)


@dataclass(frozen=True, eq=False)
class _HeldController:
    """A control law evaluated with its reference held at a hold.

    ``evaluate(xc, x)`` returns the pump commands (u1, u2) [V] and the
    controller-state derivative for the full controller state ``xc`` and
    plant state ``x``; ``keep`` lists the controller states of the linear
    model and ``xc0`` the controller state at the hold.
    """

    kind: str
    evaluate: object
    xc0: np.ndarray
    keep: np.ndarray
    names: tuple
    scales: np.ndarray


def _held_controller(kind, op, gains=None, nominal=None, weights=None):
    """The controller ``kind`` at the hold ``op`` (reference x1d = theta0, derivatives 0)."""
    if kind not in CONTROLLER_NAMES:
        raise ParameterError(f"unknown controller {kind!r}; choose one of "
                             f"{', '.join(CONTROLLER_NAMES)}")
    params = op.params
    nominal = nominal_parameters(params) if nominal is None else nominal
    pp = params._packed
    x_hold = np.array(op.x)
    if kind == "PID-CC":
        gains = PIDGains() if gains is None else gains
        if not isinstance(gains, PIDGains):
            raise ParameterError(f"PID-CC needs erectctl.controllers.PIDGains, got "
                                 f"{type(gains).__name__}")
        if not gains.kI > 0.0:
            raise OperatingPointError("PID-CC with kI = 0 cannot hold the load: only its "
                                      "integral produces the leakage command at zero error")
        cp = pid_vector(gains, nominal)
        ref = np.array([op.theta0, 0.0])

        def evaluate(xc, x):
            xp1, xp2, _a, _b, _c, _d, _e, _f = cylinder_kinematics(x, pp)
            out, dxc = pid_cc_law(xc, ref, x[0], x[1], xp1, xp2, cp)
            return out[:2].copy(), dxc

        xc0 = np.array(op.u) / gains.kI
        return _HeldController(kind=kind, evaluate=evaluate, xc0=xc0, keep=np.arange(2),
                               names=("int_e1", "int_e2"),
                               scales=np.full(2, _STATE_SCALE["int_e"]))

    gains = Gains() if gains is None else gains
    if not isinstance(gains, Gains):
        raise ParameterError(f"{kind} needs erectctl.controllers.Gains, got "
                             f"{type(gains).__name__}")
    cp = _controller_vector(kind, gains, nominal, None)
    n = int(cp[C_NN_N])
    pn = cp[C_NOMINAL:]
    ref = np.array([op.theta0, 0.0, 0.0, 0.0])

    def evaluate(xc, x):
        meas = x[_MEAS_INDEX]
        out, dxc = rise_law(xc, ref, meas, cp)
        alpha = allocation_law(out[0], out[1], pn[L.TW_l1], pn[L.TW_l2])
        u1, _z3 = flow_law(alpha[0], alpha[2], cp[C_K3], x[0], x[1], meas[2], meas[3], pn,
                           cp[C_EPS_STAGE])
        u2, _z4 = flow_law(alpha[1], alpha[3], cp[C_K4], x[0], x[1], meas[4], meas[5], pn,
                           cp[C_EPS_STAGE])
        return np.array([u1, u2]), dxc

    xc0 = np.zeros(3 + n)
    if n:
        w = np.zeros(n) if weights is None else np.asarray(weights, dtype=float)
        if w.shape != (n,) or not np.all(np.isfinite(w)):
            raise ParameterError(f"weights must be {n} finite numbers, got {weights!r}")
        xc0[3:] = w
    elif weights is not None:
        raise ParameterError(f"{kind} has no network; weights must be None")
    # The RISE integral at the hold: start from F_t = x3 + x4 (the thrust the
    # nominal model reads from the measured pressures), then make the sum of
    # the two commands equal the plant's (F_t and its computable derivative
    # are affine in I, so the secant step is exact up to rounding).
    meas = x_hold[_MEAS_INDEX]
    xp = float(cylinder_extension(op.theta0, pn[L.MECH_L1:L.MECH_L6 + 1]))
    x34 = (nominal_thrust(xp, meas[2], meas[3], pn, cp[C_EPS_STAGE])
           + nominal_thrust(xp, meas[4], meas[5], pn, cp[C_EPS_STAGE]))
    out0, _ = rise_law(xc0, ref, meas, cp)
    xc0[0] = (out0[0] - x34) / nominal_inertia(op.theta0, pn)[0]
    target = float(np.sum(op.u))
    for _ in range(2):
        h = 1e-3 * max(1.0, abs(xc0[0]))
        xc1 = xc0.copy()
        xc1[0] += h
        s0 = float(np.sum(evaluate(xc0, x_hold)[0]))
        s1 = float(np.sum(evaluate(xc1, x_hold)[0]))
        xc0[0] += (target - s0) * h / (s1 - s0)
    names = ("rise_integral",) + tuple(f"W{j + 1}" for j in range(n))
    keep = np.array([0] + list(range(3, 3 + n)))
    scales = np.array([_STATE_SCALE["rise_integral"]] + [_STATE_SCALE["W"]] * n)
    return _HeldController(kind=kind, evaluate=evaluate, xc0=xc0, keep=keep, names=names,
                           scales=scales)


def _loop_linear(op, ctrl):
    """Jacobians of the loop opened at the plant input: (u1, u2) -> (u1_ctrl, u2_ctrl)."""
    p = op.params._packed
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
    x0, xc0 = split(z0)
    u0, dxc0 = ctrl.evaluate(xc0, x0)
    for i in sorted(set(range(ctrl.xc0.size)) - set(ctrl.keep.tolist())):
        for sign in (1.0, -1.0):
            xc = xc0.copy()
            xc[i] += sign * _REL_STEP * _STATE_SCALE["v0_base"]
            u, dxc = ctrl.evaluate(xc, x0)
            if np.any(u != u0) or np.any(dxc[ctrl.keep] != dxc0[ctrl.keep]):
                raise OperatingPointError(
                    f"the nominal stops of {ctrl.kind} act at theta0 = "
                    f"{math.degrees(op.theta0):.3f} deg; no linear model without them")

    steps = _REL_STEP * np.concatenate([xs, us])
    jf = _jacobian(rhs, z0, steps)
    jg = _jacobian(out, z0, steps)
    k = n + m
    return _Linear(A=jf[:, :k], B=jf[:, k:], C=jg[:, :k], D=jg[:, k:],
                   states=REDUCED_STATE_NAMES + ctrl.names, inputs=("u1", "u2"),
                   outputs=("u1_ctrl", "u2_ctrl"), x_scale=xs, u_scale=us,
                   y_scale=_scales(("u1_ctrl", "u2_ctrl"), _OUTPUT_SCALE), op=op,
                   u_ctrl=out(z0), xc=ctrl.xc0.copy())


def _linear_model(theta0, controller=None, params=None, gains=None, nominal=None,
                  weights=None):
    op = operating_point(theta0, params)
    if not _memory_decoupled(op):
        raise OperatingPointError(
            f"the impact-speed memories act at theta0 = {math.degrees(op.theta0):.3f} deg "
            f"(a stop is being struck); no linear model without them")
    if controller is None:
        return _plant_linear(op)
    return _loop_linear(op, _held_controller(controller, op, gains, nominal, weights))


def linearize(theta0, controller=None, params=None, *, gains=None, nominal=None,
              weights=None):
    """Linear model at the hold of angle ``theta0``: the plant, or a loop opened at u.

    Parameters
    ----------
    theta0 : float
        Erection angle of the hold [rad], in (0, pi/2) (:func:`operating_point`).
    controller : {None, "RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC"}
        None linearises the plant alone.  A name linearises that controller's
        loop opened at the plant input, with the reference held at the hold
        (x1d = theta0, its derivatives 0).
    params : Parameters, optional
        The plant's parameters.
    gains : Gains or PIDGains, optional
        The controller's gains (default: the paper's).
    nominal : Parameters, optional
        The controller's nominal model (default
        :func:`erectctl.nominal.nominal_parameters` of ``params``).
    weights : array_like, optional
        Value at which the network weights W_hat of RISE-NN-TAS are frozen
        (default 0, the paper's initial value W_hat(0) = 0).

    Returns
    -------
    control.StateSpace
        Plant alone: inputs u1, u2 [V] and d [N m]; the 14 states of
        :data:`REDUCED_STATE_NAMES`; the outputs of
        :data:`erectctl.OUTPUT_NAMES` (theta, sync_error, P_Z1 ... P_F2, F1,
        F2, ...).  With a controller: inputs u1, u2 (plant input) [V];
        states the 14 plant states followed by the controller's
        (rise_integral [rad/s^2] and W1..Wn, or int_e1, int_e2 [rad s]);
        outputs u1_ctrl, u2_ctrl, the commands the controller computes [V].
        Closing the loop is u = u_ctrl (positive unit feedback), so the
        negative-feedback loop transfer function is L = -G.  Deviations from
        the hold, SI units.

    Raises
    ------
    OperatingPointError
        If there is no hold at theta0 (see :func:`operating_point`).
    ParameterError
        For an unknown controller or gains of the wrong kind.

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

    **Smoothed terms at zero velocity.** Every velocity is zero at a hold,
    where the smoothed Coulomb shapes tanh(v / eps) are steepest: the model
    sees the load's Coulomb friction as a viscous damping A_f / eps_f and
    each seal's as F_c / eps_v (both about 20 times the true viscous
    coefficients), and the three-way valve of Eq. 15 half open either way.
    The linear model holds for velocities well below eps_f, eps_v and
    eps_sm = 1e-3 m/s: a step of 0.01 V on both pumps (x_p_dot ~ 4e-4 m/s)
    already departs from it by 15-30 %, one of 2e-4 V (~1e-5 m/s) by about
    1 % (tests/test_analysis.py).

    **Controller terms.**

    * RISE sign term beta sgn(z2): the laws use tanh(z2 / eps_sign), and the
      linear model takes its slope at z2 = 0, beta / eps_sign (5000 1/s^3 for
      the paper's beta = 5 and eps_sign = 1e-3): the slope of the *smoothed*
      sign.  The true sign function has no linearisation (its slope at 0 is
      infinite); the figure only describes the implemented law.
    * Network (RISE-NN-TAS): W_hat frozen at ``weights`` (default 0); the
      adaptation W_hat_dot = Gamma h z2 stays in the model as states,
      linearised (h depends on the held reference only, so each weight is
      an integrator of z2 with gain gamma h_j).  The value of ``weights``
      does not change the model: h is constant, and I absorbs W_hat^T h.
    * Pump saturation: inactive (the hold needs about 0.1 V of 10 V); the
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
    lin = _linear_model(theta0, controller, params, gains, nominal, weights)
    what = "plant" if controller is None else f"{controller} loop at u"
    return lin.statespace(name=f"{what} at {math.degrees(lin.op.theta0):.6g} deg")


# ---------------------------------------------------------------------------
# Frequency domain
# ---------------------------------------------------------------------------

#: Default frequency grid of the margins [rad/s]: the plant's modes lie
#: between 1e-3 rad/s (the leakage drift) and 2e3 rad/s (contacts, oil); the
#: grid is refined around lightly damped poles (:func:`_grid`).
_OMEGA = np.logspace(-4.0, 5.0, 901)

#: The loops of :func:`margins`: name -> (coordinates, channel broken).
LOOPS = {
    "u1": ("cylinder", 0),
    "u2": ("cylinder", 1),
    "common": ("mode", 0),
    "differential": ("mode", 1),
}
#: u = T v with v = (u_c, u_d): u1 = u_c + u_d, u2 = u_c - u_d.
_MODE_T = np.array([[1.0, 1.0], [1.0, -1.0]])
_MODE_TINV = 0.5 * _MODE_T


def _close(A, B, C, D, closed):
    """Close the channels ``closed`` of the square system with u_c = y_c (positive).

    Returns (A, B, C, D) from the remaining inputs to the remaining outputs.
    """
    m = B.shape[1]
    c = np.asarray(closed, dtype=int)
    o = np.array([i for i in range(m) if i not in set(c.tolist())], dtype=int)
    M = np.linalg.inv(np.eye(c.size) - D[np.ix_(c, c)])
    Bc, Cc = B[:, c], C[c, :]
    A2 = A + Bc @ M @ Cc
    B2 = B[:, o] + Bc @ M @ D[np.ix_(c, o)]
    C2 = C[o, :] + D[np.ix_(o, c)] @ M @ Cc
    D2 = D[np.ix_(o, o)] + D[np.ix_(o, c)] @ M @ D[np.ix_(c, o)]
    return A2, B2, C2, D2


def _effective_integrators(lin):
    """Matrices of ``lin`` with the controller's integrators merged into one.

    At a held reference the RISE integral I and the network weights W_hat
    act on the loop only through I + h^T W_hat (h is constant), so their
    columns in [A; C] are multiples of one vector: in an orthonormal basis
    whose first vector is c = (1, h) / |(1, h)| the other n coordinates have
    zero columns -- they are driven by z2 but seen by nothing (unobservable
    integrators: the split between I and the network is not determined at a
    hold).  They are dropped, which leaves every transfer function unchanged;
    the kept coordinate is named ``I_eff``.  Without a network, or if the
    columns are not of rank one, the matrices are returned unchanged.

    Returns (A, B, C, D, x_scale, state names).
    """
    names = list(lin.states)
    block = [i for i, s in enumerate(names) if s == "rise_integral" or re.fullmatch(r"W\d+", s)]
    A, B, C, D, xs = lin.A, lin.B, lin.C, lin.D, lin.x_scale
    if len(block) < 2:
        return A, B, C, D, xs, names
    cols = np.vstack([A[:, block], C[:, block]])
    _u, sv, vt = np.linalg.svd(cols)
    if not sv[1] <= 1e-6 * sv[0]:
        return A, B, C, D, xs, names
    n = A.shape[0]
    T = np.eye(n)
    T[np.ix_(block, block)] = vt.T
    A2, B2, C2 = T.T @ A @ T, T.T @ B, C @ T
    keep = [i for i in range(n) if i not in block[1:]]
    names = [names[i] for i in keep]
    names[block[0]] = "I_eff"
    xs = xs[keep].copy()
    return A2[np.ix_(keep, keep)], B2[keep, :], C2[:, keep], D, xs, names


def _scaled(A, B, C, D, xs):
    """The realisation in states divided by their typical magnitude (same transfer)."""
    return (A * xs[None, :] / xs[:, None], B / xs[:, None], C * xs[None, :], D)


def _disk(alpha):
    """Gain interval [-] and phase margin [deg] of a symmetric (skew 0) disk margin alpha.

    The disk D(alpha) = {(1 + a d) / (1 - a d), |d| <= 1}, a = alpha / 2,
    meets the real axis at gmin = (1 - a)/(1 + a) and gmax = (1 + a)/(1 - a)
    and covers phases up to 2 atan(a).  For alpha >= 2 the disk is a half
    plane: every gain reduction (gmin = 0) and increase, and 90 deg.
    """
    if not alpha > 0.0:
        return (1.0, 1.0), 0.0
    a = 0.5 * alpha
    if a >= 1.0:
        return (0.0, math.inf), 90.0
    return ((1.0 - a) / (1.0 + a), (1.0 + a) / (1.0 - a)), math.degrees(2.0 * math.atan(a))


def _response(A, B, C, D, omega):
    """Frequency response C (jw - A)^-1 B + D, shape (n_out, n_in, n_omega)."""
    n = A.shape[0]
    M = 1j * omega[:, None, None] * np.eye(n)[None, :, :] - A[None, :, :]
    X = np.linalg.solve(M, np.broadcast_to(B, (omega.size,) + B.shape))
    H = np.einsum("ij,wjk->wik", C, X) + D[None, :, :]
    return np.moveaxis(H, 0, -1)


def _grid(omega, *pole_sets):
    """``omega`` refined around every lightly damped pole, so no resonance is missed."""
    extra = []
    lo, hi = omega[0], omega[-1]
    for poles in pole_sets:
        for p in poles:
            w = abs(p)
            if not lo < w < hi or p.imag <= 0.0:
                continue
            zeta = min(max(-p.real / w, 1e-4), 0.5)
            extra.append(w * (1.0 + zeta * np.linspace(-6.0, 6.0, 61)))
    grid = np.concatenate([omega] + extra)
    return np.unique(grid[(grid >= lo) & (grid <= hi)])


def _siso_margins(A, B, C, D, omega, closed_stable):
    """Classical and disk margins of the SISO negative-feedback loop L = (A, B, C, D)."""
    ol = np.linalg.eigvals(A)
    cl = np.linalg.eigvals(A - B @ C / (1.0 + D[0, 0]))
    w = _grid(omega, ol, cl)
    H = _response(A, B, C, D, w)[0, 0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, _sm, w180, wc, _wms = control.stability_margins(control.frd(H, w))
        dm, _dgm, _dpm = control.disk_margins(control.ss(A, B, C, D), w, skew=0.0)
    alpha = float(dm) if closed_stable else 0.0
    (gmin, gmax), dpm = _disk(alpha)
    scale = max(1.0, float(np.max(np.abs(ol))))
    gm = float(gm)
    return {
        "gain_margin": gm,
        "gain_margin_db": 20.0 * math.log10(gm) if 0.0 < gm < math.inf else
        (math.inf if gm == math.inf else -math.inf),
        "phase_margin_deg": float(pm),
        "phase_crossover": float(w180),
        "gain_crossover": float(wc),
        "stability_margin": float(np.min(np.abs(1.0 + H))),
        "disk_margin": alpha,
        "disk_gain_margin": [gmin, gmax],
        "disk_phase_margin_deg": dpm,
        "open_loop_unstable_poles": int(np.sum(ol.real > 1e-9 * scale)),
    }


def _mimo_disk(A, B, C, D, omega):
    """Multiloop disk margin of L = (A, B, C, D), or the reason it is skipped."""
    try:
        import slycot  # noqa: F401
    except ImportError:
        return {"skipped": "slycot is not importable: control.disk_margins needs its "
                           "mu upper bound (AB13MD) for MIMO loops"}
    dm, _dgm, _dpm = control.disk_margins(control.ss(A, B, C, D), omega, skew=0.0)
    (gmin, gmax), dpm = _disk(float(dm))
    return {"disk_margin": float(dm), "disk_gain_margin": [gmin, gmax],
            "disk_phase_margin_deg": dpm}


def _loop_matrices(theta0, controller, params, gains, nominal, weights):
    lin = _linear_model(theta0, controller, params, gains, nominal, weights)
    A, B, C, D, xs, names = _effective_integrators(lin)
    A, B, C, D = _scaled(A, B, C, D, xs)
    return lin, (A, B, C, D), names


def _loops(G):
    """The SISO negative-feedback loops of :data:`LOOPS` from the break-point system G."""
    A, B, C, D = G
    out = {}
    for name, (coords, ch) in LOOPS.items():
        if coords == "mode":
            Bm, Cm, Dm = B @ _MODE_T, _MODE_TINV @ C, _MODE_TINV @ D @ _MODE_T
        else:
            Bm, Cm, Dm = B, C, D
        A1, B1, C1, D1 = _close(A, Bm, Cm, Dm, [1 - ch])
        out[name] = (A1, -B1, C1, -D1)
    return out


def margins(theta0, controller, params=None, *, omega=None, gains=None, nominal=None,
            weights=None):
    """Stability margins of a controller's loop at the hold of angle ``theta0``.

    The loop is broken at the plant input (see :func:`linearize`), and the
    negative-feedback loop transfer function is L = -G.  Margins of four
    single loops, each broken with the other channel closed:

    * ``u1``: broken at u1, u2 closed; ``u2``: broken at u2, u1 closed;
    * ``common``: broken at u_c = (u1 + u2)/2 with u_d closed -- the
      erection (tracking) loop;
    * ``differential``: broken at u_d = (u1 - u2)/2 with u_c closed -- the
      synchronisation loop (u1 = u_c + u_d, u2 = u_c - u_d).

    Parameters
    ----------
    theta0 : float
        Erection angle of the hold [rad].
    controller : {"RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC"}
    params : Parameters, optional
    omega : array_like, optional
        Frequency grid [rad/s] (default 1e-4 .. 1e5 rad/s, 901 points), refined
        around every lightly damped open- and closed-loop pole.
    gains, nominal, weights
        As in :func:`linearize`.

    Returns
    -------
    dict
        ``angle_deg``, ``controller``; ``closed_loop_stable`` and
        ``closed_loop_max_real`` [1/s] (largest real part of the closed-loop
        poles); ``loops``: for each of ``u1``, ``u2``, ``common``,
        ``differential`` a dict with ``gain_margin`` [-] and
        ``gain_margin_db`` [dB] (inf when the phase never crosses -180 deg;
        below 1, i.e. negative in dB, when the crossing nearest to unit
        gain is at low frequency where |L| > 1: then it is the factor by
        which the gain may *drop*),
        ``phase_margin_deg`` [deg], ``phase_crossover`` and
        ``gain_crossover`` [rad/s] (NaN when absent), ``stability_margin``
        (least distance of L(jw) to -1), ``disk_margin`` (the symmetric disk
        margin alpha = 1 / max_w |S - T|/2, 0 if the closed loop is
        unstable), ``disk_gain_margin`` [gmin, gmax] [-],
        ``disk_phase_margin_deg`` [deg] and ``open_loop_unstable_poles``;
        ``mimo``: the multiloop disk margin, or ``{"skipped": reason}``
        without slycot; ``u_hold`` and ``u_ctrl_at_hold``: the plant's hold
        commands and the controller's output there [V].

    Notes
    -----
    Classical margins come from :func:`control.stability_margins` on the
    frequency response over ``omega`` (its polynomial method would go
    through a transfer function of order ~20 whose poles span six decades);
    disk margins from :func:`control.disk_margins` (skew 0, the SISO loops
    need no slycot).  Open-loop unstable poles (with fixed commands the plant
    drifts, a real pole near +1e-3 1/s, see :func:`linearize`) make the
    classical margins need a Nyquist reading; ``closed_loop_stable`` is the
    eigenvalue test.  For RISE-NN-TAS the RISE integral and the weights act
    only through I + h^T W_hat at a held reference; the combinations nothing
    sees (unobservable integrators) are removed first.
    """
    omega = _OMEGA if omega is None else np.asarray(omega, dtype=float)
    if controller is None:
        raise ParameterError("margins need a controller: the plant alone has no loop")
    lin, G, _names = _loop_matrices(theta0, controller, params, gains, nominal, weights)
    A, B, C, D = G
    Acl = _close(A, B, C, D, [0, 1])[0]
    cl = np.linalg.eigvals(Acl)
    stable = bool(np.all(cl.real < 0.0))
    loops = {name: _siso_margins(*m, omega, stable) for name, m in _loops(G).items()}
    return {
        "angle_deg": math.degrees(lin.op.theta0),
        "controller": controller,
        "closed_loop_stable": stable,
        "closed_loop_max_real": float(cl.real.max()),
        "loops": loops,
        "mimo": _mimo_disk(A, -B, C, -D, omega),
        "u_hold": [float(v) for v in lin.op.u],
        "u_ctrl_at_hold": [float(v) for v in lin.u_ctrl],
    }


def _table_rows(angles, controller, params, gains, nominal, weights, omega):
    rows = []
    for deg in angles:
        m = margins(math.radians(float(deg)), controller, params, omega=omega, gains=gains,
                    nominal=nominal, weights=weights)
        for loop, v in m["loops"].items():
            rows.append({
                "angle_deg": float(deg), "controller": controller, "loop": loop,
                "gain_margin_db": v["gain_margin_db"],
                "phase_margin_deg": v["phase_margin_deg"],
                "gain_crossover": v["gain_crossover"],
                "phase_crossover": v["phase_crossover"],
                "stability_margin": v["stability_margin"],
                "disk_margin": v["disk_margin"],
                "disk_gmin": v["disk_gain_margin"][0],
                "disk_gmax": v["disk_gain_margin"][1],
                "disk_phase_margin_deg": v["disk_phase_margin_deg"],
                "open_loop_unstable_poles": v["open_loop_unstable_poles"],
                "closed_loop_stable": m["closed_loop_stable"],
            })
    return rows


def margins_table(angles=DEFAULT_ANGLES_DEG, controller="RISE-NN-TAS", params=None, *,
                  as_frame=True, omega=None, gains=None, nominal=None, weights=None):
    """The :func:`margins` of one controller over a list of erection angles.

    Parameters
    ----------
    angles : sequence of float
        Erection angles [deg] (each in (0, 90); avoid the stage change near
        50.7 deg, where the hold switches stops).
    controller : str
        One of :data:`erectctl.controllers.CONTROLLER_NAMES`.
    params : Parameters, optional
    as_frame : bool
        True (default) returns a :class:`pandas.DataFrame`, False a list of
        dicts.
    omega, gains, nominal, weights
        As in :func:`margins`.

    Returns
    -------
    pandas.DataFrame or list of dict
        One row per angle and loop (``u1``, ``u2``, ``common``,
        ``differential``): ``angle_deg`` [deg], ``controller``, ``loop``,
        ``gain_margin_db`` [dB], ``phase_margin_deg`` [deg],
        ``gain_crossover`` and ``phase_crossover`` [rad/s],
        ``stability_margin`` [-], ``disk_margin`` (alpha) [-], ``disk_gmin``,
        ``disk_gmax`` [-], ``disk_phase_margin_deg`` [deg],
        ``open_loop_unstable_poles``, ``closed_loop_stable``.
    """
    rows = _table_rows(angles, controller, params, gains, nominal, weights, omega)
    if not as_frame:
        return rows
    import pandas as pd
    return pd.DataFrame(rows)


def _figure(**kwargs):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(layout="constrained", **kwargs)
    FigureCanvasAgg(fig)
    return fig


def _rows_of(table):
    if hasattr(table, "to_dict"):
        return table.to_dict("records")
    return list(table)


_LOOP_STYLE = {"u1": dict(color="C0", marker="o"), "u2": dict(color="C1", marker="s"),
               "common": dict(color="C2", marker="^"),
               "differential": dict(color="C3", marker="v")}


def plot_margins(table, path=None):
    """Draw a :func:`margins_table` against the erection angle.

    Four panels: disk margin alpha [-], classical phase margin [deg],
    disk-based phase margin [deg] and gain-crossover frequency [rad/s], one
    line per loop; points where the closed loop is unstable are drawn
    hollow.

    Parameters
    ----------
    table : pandas.DataFrame or list of dict
        The output of :func:`margins_table`.
    path : str or path-like, optional
        If given, the figure is saved there (format from the suffix).

    Returns
    -------
    matplotlib.figure.Figure
        Drawn on the Agg canvas; no display is needed.
    """
    rows = _rows_of(table)
    if not rows:
        raise ValueError("plot_margins needs a non-empty margins table")
    fig = _figure(figsize=(11.0, 7.5))
    axes = fig.subplots(2, 2, sharex=True)
    panels = (("disk_margin", "disk margin alpha [-]", False),
              ("phase_margin_deg", "phase margin [deg]", False),
              ("disk_phase_margin_deg", "disk-based phase margin [deg]", False),
              ("gain_crossover", "gain crossover [rad/s]", True))
    loops = [lp for lp in LOOPS if any(r["loop"] == lp for r in rows)]
    for ax, (key, label, log) in zip(axes.flat, panels):
        for lp in loops:
            sel = sorted((r for r in rows if r["loop"] == lp), key=lambda r: r["angle_deg"])
            ang = np.array([r["angle_deg"] for r in sel])
            val = np.array([r[key] for r in sel], dtype=float)
            ok = np.array([bool(r["closed_loop_stable"]) for r in sel])
            style = _LOOP_STYLE.get(lp, {})
            ax.plot(ang, np.where(np.isfinite(val), val, np.nan), label=lp, **style)
            if np.any(~ok):
                ax.plot(ang[~ok], val[~ok], linestyle="none", marker=style.get("marker", "o"),
                        markerfacecolor="white", color=style.get("color"))
        if log:
            ax.set_yscale("log")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("erection angle theta0 [deg]")
    axes[0, 0].legend(title="loop broken at", fontsize="small")
    fig.suptitle(f"Loop-at-a-time margins of {rows[0]['controller']} at holds "
                 f"(loop broken at the plant input)")
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


def bode_by_angle(controller, angles=DEFAULT_ANGLES_DEG, path=None, params=None, *,
                  loops=("common", "differential"), omega=None, gains=None, nominal=None,
                  weights=None):
    """Bode diagrams of the loops of ``controller`` at several holds.

    Parameters
    ----------
    controller : str or None
        A controller name: the negative-feedback loop transfer functions L
        of :func:`margins` (``loops`` picks which).  None: the plant alone,
        from the common command u_c to theta and from the differential
        command u_d to the synchronisation error.
    angles : sequence of float
        Erection angles [deg].
    path : str or path-like, optional
        If given, the figure is saved there.
    params : Parameters, optional
    loops : sequence of str
        Loops of :data:`LOOPS` to draw (controller only).
    omega : array_like, optional
        Frequencies [rad/s] (default 1e-3 .. 1e4 rad/s).
    gains, nominal, weights
        As in :func:`linearize`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    omega = np.logspace(-3.0, 4.0, 1401) if omega is None else np.asarray(omega, float)
    if controller is None:
        panels = ("u_c -> theta [rad/V]", "u_d -> sync_error [m/V]")
    else:
        unknown = [lp for lp in loops if lp not in LOOPS]
        if unknown:
            raise ValueError(f"unknown loop(s) {unknown}; choose from {list(LOOPS)}")
        panels = tuple(f"L at {lp}" for lp in loops)
    fig = _figure(figsize=(5.5 * len(panels), 7.0))
    axes = np.atleast_2d(fig.subplots(2, len(panels), sharex=True, squeeze=False))
    colors = [f"C{i % 10}" for i in range(len(angles))]
    for deg, color in zip(angles, colors):
        theta0 = math.radians(float(deg))
        if controller is None:
            lin = _linear_model(theta0, None, params)
            A, B, C, D = _scaled(lin.A, lin.B, lin.C, lin.D, lin.x_scale)
            iy = [OUTPUT_NAMES.index("theta"), OUTPUT_NAMES.index("sync_error")]
            Bm = B[:, :2] @ _MODE_T
            H = _response(A, Bm, C[iy, :], D[np.ix_(iy, [0, 1])] @ _MODE_T, omega)
            curves = (H[0, 0], H[1, 1])
        else:
            _lin, G, _n = _loop_matrices(theta0, controller, params, gains, nominal, weights)
            sis = _loops(G)
            curves = tuple(_response(*sis[lp], omega)[0, 0] for lp in loops)
        for j, h in enumerate(curves):
            axes[0, j].semilogx(omega, 20.0 * np.log10(np.abs(h)), color=color,
                                label=f"{float(deg):g} deg")
            axes[1, j].semilogx(omega, np.degrees(np.unwrap(np.angle(h))), color=color)
    for j, title in enumerate(panels):
        axes[0, j].set_title(title)
        axes[0, j].set_ylabel("magnitude [dB]")
        axes[1, j].set_ylabel("phase [deg]")
        axes[1, j].set_xlabel("frequency [rad/s]")
        for ax in axes[:, j]:
            ax.grid(True, which="both", alpha=0.3)
        if controller is not None:
            axes[0, j].axhline(0.0, color="k", lw=0.6)
            axes[1, j].axhline(-180.0, color="k", lw=0.6)
    axes[0, 0].legend(title="hold at", fontsize="small")
    what = "plant alone" if controller is None else f"{controller}, loop broken at u"
    fig.suptitle(f"Bode diagrams by erection angle ({what})")
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


# ---------------------------------------------------------------------------
# The matrix Lambda of Eq. 60
# ---------------------------------------------------------------------------

#: The gains that enter Lambda, in the order of :func:`lyapunov_matrix`.
LAMBDA_GAINS = ("k1", "k2", "k3", "k4", "kr")
#: The paper's values (Section 4) [1/s].
PAPER_LAMBDA_GAINS = {"k1": 10.0, "k2": 10.0, "k3": 30.0, "k4": 30.0, "kr": 20.0}


@dataclass(frozen=True, eq=False)
class LambdaCheck:
    """The matrix Lambda of Eq. 60 and its definiteness.

    Attributes
    ----------
    matrix : ndarray, shape (5, 5)
        Lambda in the coordinates z = (z1, z2, r, z3, z4).
    eigenvalues : ndarray, shape (5,)
        Its eigenvalues, ascending [1/s].
    kappa_min : float
        The smallest eigenvalue kappa_min(Lambda) of Eq. 61 [1/s].
    positive_definite : bool
        kappa_min > 0.
    gains : dict
        k1, k2, k3, k4, kr [1/s].
    coupling_sign : int
        +1 for Lambda as printed (+k3/2, +k4/2 in the r row), -1 for the
        opposite sign.
    """

    matrix: np.ndarray
    eigenvalues: np.ndarray
    kappa_min: float
    positive_definite: bool
    gains: dict
    coupling_sign: int


def _lambda_matrices(k1, k2, k3, k4, kr, sign):
    """Lambda for broadcastable gain arrays, shape (..., 5, 5)."""
    k1, k2, k3, k4, kr = np.broadcast_arrays(*(np.asarray(g, dtype=float)
                                               for g in (k1, k2, k3, k4, kr)))
    M = np.zeros(k1.shape + (5, 5))
    M[..., 0, 0], M[..., 1, 1], M[..., 2, 2], M[..., 3, 3], M[..., 4, 4] = k1, k2, kr, k3, k4
    M[..., 0, 1] = M[..., 1, 0] = -0.5
    M[..., 1, 2] = M[..., 2, 1] = -0.5
    M[..., 2, 3] = M[..., 3, 2] = 0.5 * sign * k3
    M[..., 2, 4] = M[..., 4, 2] = 0.5 * sign * k4
    return M


def _gain_value(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"gain {name} = {value!r} is not a number [1/s]") from None
    if not math.isfinite(v):
        raise ParameterError(f"gain {name} = {value!r} is not finite [1/s]")
    return v


def lyapunov_matrix(k1, k2, k3, k4, kr, coupling_sign=1):
    """The matrix Lambda of Eq. 60 for the given gains, and whether it is positive definite.

    With z = (z1, z2, r, z3, z4), Eq. 59 reads V_dot = -z^T Lambda z
    - k_s r^2 + r N_tilde, so Lambda > 0 is the gain condition of the
    stability proof::

        [ k1   -1/2   0      0      0    ]
        [-1/2   k2   -1/2    0      0    ]
        [ 0    -1/2   kr   s k3/2  s k4/2]
        [ 0     0   s k3/2   k3     0    ]
        [ 0     0   s k4/2   0      k4   ]

    Parameters
    ----------
    k1, k2, k3, k4, kr : float
        The gains [1/s], in the normalisation of :mod:`erectctl.controllers`.
    coupling_sign : {1, -1}
        s above: +1 is Lambda as printed.  -z^T Lambda z with s = +1 gives the
        -k3 r z3 - k4 r z4 of Eq. 59 exactly; s = -1 is the other reading
        (shared/notes/reading-the-paper.md).  They are congruent by
        diag(1, 1, 1, -1, -1) -- flipping the sign of (z3, z4) -- so they
        have the same eigenvalues.

    Returns
    -------
    LambdaCheck

    Raises
    ------
    ParameterError
        For a gain that is not a finite number or a coupling_sign other than
        +1 or -1.

    Notes
    -----
    Eliminating z3, z4 (Schur complement of diag(k3, k4)), Lambda > 0 if and
    only if k3 > 0, k4 > 0, k1 > 0, k1 k2 > 1/4 and
    (kr - (k3 + k4)/4)(k1 k2 - 1/4) > k1/4: the thrust-error couplings use
    up (k3 + k4)/4 of kr.  The paper's gains leave kr - 15 = 5.

    Examples
    --------
    >>> from erectctl.analysis import lyapunov_matrix
    >>> check = lyapunov_matrix(10, 10, 30, 30, 20)
    >>> check.positive_definite, round(check.kappa_min, 4)
    (True, 3.1828)
    >>> lyapunov_matrix(0.1, 0.1, 30, 30, 20).positive_definite
    False
    """
    gains = {name: _gain_value(name, v) for name, v in zip(LAMBDA_GAINS, (k1, k2, k3, k4, kr))}
    if coupling_sign not in (1, -1):
        raise ParameterError(f"coupling_sign = {coupling_sign!r} must be +1 or -1")
    M = _lambda_matrices(*(gains[g] for g in LAMBDA_GAINS), coupling_sign)
    eig = np.linalg.eigvalsh(M)
    M.setflags(write=False)
    eig.setflags(write=False)
    return LambdaCheck(matrix=M, eigenvalues=eig, kappa_min=float(eig[0]),
                       positive_definite=bool(eig[0] > 0.0), gains=gains,
                       coupling_sign=int(coupling_sign))


def _check_gain_name(name):
    if name not in LAMBDA_GAINS:
        raise ParameterError(f"unknown gain {name!r}; Lambda depends on "
                             f"{', '.join(LAMBDA_GAINS)}")


def feasibility_map(gain_x, gain_y, x_values, y_values, gains=None, coupling_sign=1):
    """kappa_min(Lambda) over a grid of two gains, the others fixed.

    Parameters
    ----------
    gain_x, gain_y : str
        Two different names of :data:`LAMBDA_GAINS`.
    x_values, y_values : array_like
        Values of gain_x and gain_y [1/s].
    gains : dict, optional
        The fixed gains (default :data:`PAPER_LAMBDA_GAINS`); entries for
        gain_x and gain_y are ignored.
    coupling_sign : {1, -1}
        As in :func:`lyapunov_matrix`.

    Returns
    -------
    X, Y : ndarray, shape (len(y_values), len(x_values))
        The grid (``numpy.meshgrid`` layout).
    kappa_min : ndarray, same shape
        The smallest eigenvalue of Lambda [1/s]; Lambda > 0 where positive.
    """
    _check_gain_name(gain_x)
    _check_gain_name(gain_y)
    if gain_x == gain_y:
        raise ParameterError(f"gain_x and gain_y must differ, both are {gain_x!r}")
    fixed = dict(PAPER_LAMBDA_GAINS)
    if gains is not None:
        unknown = sorted(set(gains) - set(LAMBDA_GAINS))
        if unknown:
            raise ParameterError(f"unknown gain(s) {', '.join(unknown)}; Lambda depends "
                                 f"on {', '.join(LAMBDA_GAINS)}")
        fixed.update({k: _gain_value(k, v) for k, v in gains.items()})
    xv = np.asarray(x_values, dtype=float).ravel()
    yv = np.asarray(y_values, dtype=float).ravel()
    if xv.size == 0 or yv.size == 0 or not (np.all(np.isfinite(xv))
                                            and np.all(np.isfinite(yv))):
        raise ParameterError("x_values and y_values must be non-empty and finite")
    X, Y = np.meshgrid(xv, yv)
    args = {k: np.full(X.shape, v) for k, v in fixed.items()}
    args[gain_x], args[gain_y] = X, Y
    M = _lambda_matrices(*(args[g] for g in LAMBDA_GAINS), coupling_sign)
    return X, Y, np.linalg.eigvalsh(M)[..., 0]


def plot_feasibility(gain_x="kr", gain_y="k3", x_values=None, y_values=None, gains=None,
                     path=None):
    """Figure of where Lambda > 0 over two gains of the user's choice.

    Filled contours of kappa_min(Lambda) [1/s], the boundary kappa_min = 0
    as a thick line, the infeasible region hatched, and the chosen (default:
    the paper's) gains marked.

    Parameters
    ----------
    gain_x, gain_y : str
        Names of :data:`LAMBDA_GAINS`.
    x_values, y_values : array_like, optional
        Grids [1/s] (default 0 .. 2.5 times the fixed value, 201 points).
    gains : dict, optional
        The fixed gains and the marked point (default the paper's).
    path : str or path-like, optional
        If given, the figure is saved there.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fixed = dict(PAPER_LAMBDA_GAINS)
    if gains is not None:
        fixed.update(gains)
    if x_values is None:
        x_values = np.linspace(0.0, 2.5 * fixed.get(gain_x, 1.0), 201)
    if y_values is None:
        y_values = np.linspace(0.0, 2.5 * fixed.get(gain_y, 1.0), 201)
    X, Y, kap = feasibility_map(gain_x, gain_y, x_values, y_values, gains=fixed)
    fig = _figure(figsize=(7.0, 5.5))
    ax = fig.subplots()
    lim = float(np.max(np.abs(kap)))
    cs = ax.contourf(X, Y, kap, levels=np.linspace(-lim, lim, 41), cmap="RdBu")
    fig.colorbar(cs, ax=ax, label="kappa_min(Lambda) [1/s]")
    if np.any(kap > 0) and np.any(kap <= 0):
        ax.contour(X, Y, kap, levels=[0.0], colors="k", linewidths=2.0)
        ax.contourf(X, Y, kap, levels=[kap.min() - 1.0, 0.0], colors="none", hatches=["//"])
    check = lyapunov_matrix(*(fixed[g] for g in LAMBDA_GAINS))
    ax.plot(fixed[gain_x], fixed[gain_y], marker="*", markersize=14, color="gold",
            markeredgecolor="k", linestyle="none",
            label=f"chosen gains: kappa_min = {check.kappa_min:.3g}")
    ax.set_xlabel(f"{gain_x} [1/s]")
    ax.set_ylabel(f"{gain_y} [1/s]")
    others = ", ".join(f"{g} = {fixed[g]:g}" for g in LAMBDA_GAINS if g not in (gain_x, gain_y))
    ax.set_title(f"Lambda of Eq. 60 positive definite (unhatched)\n{others}")
    ax.legend(loc="upper left", fontsize="small")
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


# ---------------------------------------------------------------------------
# The RISE gain condition of Eq. 53, estimated from a closed-loop run
# ---------------------------------------------------------------------------

#: Distance from a stop at which a stage counts as having left or reached it [m]
#: (as :data:`erectctl.simulation.EVENT_MARGIN`).
_EVENT_MARGIN = 1e-3
#: Relative singular-value cut of the least-squares "ideal" network weights.
_IDEAL_RCOND = 1e-4


def _closed_loop_run(kind, case, gains, params, nominal, disturbance, dt):
    """Simulate the closed loop from rest; samples every ``dt`` [s].

    The one place that runs a closed-loop simulation for this module:
    scipy's LSODA on :func:`erectctl.fused.closed_loop_rhs`, from
    :func:`erectctl.rest_state` with zero controller state, the reference of
    the erection ``case`` shifted to start at the rest angle.

    Returns (t, X, p, cp, t_ref_end) with X of shape (n_states, n_samples).
    """
    from scipy.integrate import solve_ivp

    from . import fused
    from .simulation import closed_loop_problem

    prob = closed_loop_problem(kind, case, params, nominal, Gains() if gains is None else gains,
                               None, disturbance)
    traj, cp, p, x0 = prob.traj, prob.cp, prob.p, prob.x0
    t_final = traj.duration + 1.0
    sol = solve_ivp(lambda t, x: fused.closed_loop_rhs(t, x, p), (0.0, t_final), x0,
                    method="LSODA", rtol=1e-7, atol=1e-9, dense_output=True)
    if sol.status != 0:
        raise RuntimeError(f"closed-loop simulation of {kind} failed: {sol.message}")
    t = np.arange(0.0, t_final, dt)
    return t, sol.sol(t), p, cp, traj.duration


def _savgol_derivative(y, dt, window):
    """First derivative of uniformly sampled ``y`` by a cubic Savitzky-Golay filter."""
    from scipy.signal import savgol_filter
    n = max(5, int(round(window / dt)) | 1)
    return savgol_filter(y, n, 3, deriv=1, delta=dt, mode="interp")


def bound_estimates(t, n_d, n_b=None, mask=None, window=0.05):
    """Estimates of the bounds sigma_1..sigma_4 of Property 1 (Eq. 44) from signals.

    Parameters
    ----------
    t : array_like
        Uniform sample times [s].
    n_d : array_like
        Samples of N_d(t) [rad/s^3] (normalised units).
    n_b : array_like, optional
        Samples of N_B(t) [rad/s^3] (default zero: no network).
    mask : array_like of bool, optional
        Samples over which the maxima are taken (default all).
    window : float
        Length of the cubic Savitzky-Golay filter that estimates the time
        derivatives [s].

    Returns
    -------
    tuple of float
        (sigma_1, sigma_2, sigma_3, sigma_4) = max |N_d|, max |N_B|,
        max |N_d_dot|, max |N_B_dot| over the mask [rad/s^3, rad/s^3,
        rad/s^4, rad/s^4].  They are sample maxima of one run: lower
        estimates of the true bounds, which hold over every admissible
        trajectory.
    """
    t = np.asarray(t, dtype=float)
    n_d = np.asarray(n_d, dtype=float)
    n_b = np.zeros_like(n_d) if n_b is None else np.asarray(n_b, dtype=float)
    if t.ndim != 1 or t.size < 7 or n_d.shape != t.shape or n_b.shape != t.shape:
        raise ValueError("bound_estimates needs 1-D t, n_d (and n_b) of one length >= 7")
    dt = float(np.mean(np.diff(t)))
    if not np.allclose(np.diff(t), dt, rtol=1e-6, atol=1e-12):
        raise ValueError("bound_estimates needs uniformly sampled t")
    mask = np.ones(t.shape, bool) if mask is None else np.asarray(mask, bool)
    dd = _savgol_derivative(n_d, dt, window)
    db = _savgol_derivative(n_b, dt, window)

    def peak(y):
        return float(np.max(np.abs(y[mask]))) if np.any(mask) else 0.0

    return peak(n_d), peak(n_b), peak(dd), peak(db)


@dataclass(frozen=True, eq=False)
class RiseBoundCheck:
    """The condition beta >= sigma_1 + sigma_2 + (sigma_3 + sigma_4) / k2 of Eq. 53.

    Attributes
    ----------
    controller : str
    beta, k2 : float
        The controller's RISE gain [rad/s^3] and k2 [1/s].
    sigma : tuple of float
        (sigma_1, sigma_2, sigma_3, sigma_4) over the whole erection, lift-off
        and stage change included, up to the in-position instant.
    required : float
        sigma_1 + sigma_2 + (sigma_3 + sigma_4) / k2 [rad/s^3].
    satisfied : bool
        beta >= required.
    sigma_smooth, required_smooth, satisfied_smooth
        The same with ``exclude`` seconds removed around lift-off and each
        stage change (the impacts, where the lumped uncertainty is not
        differentiable in any useful sense).
    t : ndarray
        Sample times [s] of the run.
    residual : ndarray
        delta(t) = true theta_ddot - the nominal model's theta_ddot from the
        measured signals [rad/s^2]: the J0/tau-normalised lumped uncertainty.
    n_d, n_b : ndarray
        The estimated N_d(t) and N_B(t) [rad/s^3].
    mask_smooth : ndarray of bool
        Samples of the smooth part.
    events : dict
        Instants [s] of lift-off, the stage changes and in-position.
    ideal_weights : ndarray or None
        The least-squares weights W taken as the ideal ones (RISE-NN-TAS).
    """

    controller: str
    beta: float
    k2: float
    sigma: tuple
    required: float
    satisfied: bool
    sigma_smooth: tuple
    required_smooth: float
    satisfied_smooth: bool
    t: np.ndarray = field(repr=False)
    residual: np.ndarray = field(repr=False)
    n_d: np.ndarray = field(repr=False)
    n_b: np.ndarray = field(repr=False)
    mask_smooth: np.ndarray = field(repr=False)
    events: dict = field(default_factory=dict)
    ideal_weights: np.ndarray = None


def _first_time(t, cond):
    idx = np.flatnonzero(cond)
    return float(t[idx[0]]) if idx.size else math.nan


def rise_bound_check(controller="RISE-NN-TAS", case=1, gains=None, params=None, *,
                     nominal=None, disturbance=True, exclude=2.0, window=0.05, dt=1e-3):
    """Estimate sigma_1..sigma_4 from a closed-loop erection and test Eq. 53.

    The closed loop is simulated from rest along the reference of ``case``
    (scipy's LSODA on :func:`erectctl.fused.closed_loop_rhs`, in one helper
    of this module).  From the simulated (not measured) signals:

    * delta(t) = theta_ddot - theta_ddot_0, the true erection acceleration
      (the plant's right-hand side) minus the nominal model's
      (:func:`erectctl.controllers.nominal_acceleration` from theta,
      theta_dot, the pressures and the nominal stop force): the lumped
      uncertainty W^T h + eps - Delta of Eq. 35 in the controller's
      normalisation (divided by Jbar0), in [rad/s^2];
    * RISE-TAS: N_B = 0 and N_d = delta_dot;
    * RISE-NN-TAS: the ideal weights W are taken as the least-squares fit
      delta ~ W^T h(chi(t)) over the smooth part of the run, so
      N_d = delta_dot - W^T h_dot and N_B = (W - W_hat(t))^T h_dot, with
      W_hat(t) the simulated weights (the fit is truncated at singular
      values below 1e-4 of the largest: the five Gaussians of width 10 are
      nearly collinear);
    * the time derivatives (delta_dot, N_d_dot, N_B_dot) by cubic
      Savitzky-Golay filters of length ``window``.

    Parameters
    ----------
    controller : {"RISE-NN-TAS", "RISE-TAS", "RFC-TAS"}
        RFC-TAS has beta = 0 and fails trivially.
    case : {1, 2}
        The erection case of :class:`erectctl.trajectory.TrajectorySpec`.
    gains : Gains, optional
        Default the paper's (beta = 5, k2 = 10).
    params : Parameters, optional
    nominal : Parameters, optional
    disturbance : bool
        Whether d(t) acts (default True, as in the paper).
    exclude : float
        Half width [s] of the windows cut around lift-off and the stage
        changes for the smooth estimate (default 2 s: the impacts ring the
        closed loop's 60-90 rad/s modes for about 1.5 s); everything after
        the in-position instant is left out of both estimates (the load
        rests on its stops).
    window : float
        Length of the derivative filters [s].
    dt : float
        Sample interval [s].

    Returns
    -------
    RiseBoundCheck

    Notes
    -----
    These are estimates, in three ways: the maxima are over one simulated
    erection, not over all admissible trajectories (the bounds of Property
    1 must hold for all, so the true sigma are at least these); the
    derivatives are filtered finite differences, whose peaks at the impacts
    depend on ``window``; and the split of the network part into W^T h and
    eps uses least-squares weights, one choice of the "ideal" W.

    With the defaults (case 1, d(t) on) RISE-TAS gives sigma = (0.26, 0,
    1.03, 0) away from the impacts, so beta >= 0.37 would do and beta = 5
    meets Eq. 53 there; over the whole erection the stage-change impact
    gives sigma_1 = 8.1 rad/s^3 and sigma_3 = 555 rad/s^4, which would need
    beta >= 64: no constant beta of this size covers the impacts.
    """
    params = _check_params(params)
    if controller not in ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS"):
        raise ParameterError(f"rise_bound_check needs a model-based controller "
                             f"(RISE-NN-TAS, RISE-TAS, RFC-TAS), got {controller!r}")
    from .fused import SIGNAL_NAMES, closed_loop_signals
    from .nn import network_input, rbf_features, rbf_features_rate

    gains = Gains() if gains is None else gains
    t, X, p, cp, t_ref = _closed_loop_run(controller, case, gains, params, nominal,
                                          disturbance, dt)
    pp, pn = params._packed, cp[C_NOMINAL:]
    n = int(cp[C_NN_N])
    geo = pn[L.MECH_L1:L.MECH_L6 + 1]
    i_u1, i_u2, i_d = (SIGNAL_NAMES.index(s) for s in ("u1", "u2", "d"))
    centres, width = cp[C_CENTRES:C_NOMINAL], cp[C_NN_WIDTH]
    delta = np.empty(t.size)
    H = np.zeros((t.size, n))
    Hd = np.zeros((t.size, n))
    for i in range(t.size):
        x = X[:, i]
        sig = closed_loop_signals(t[i], x, p)
        delta[i] = acceleration_residual(t[i], x[:N_STATES], sig[i_u1], sig[i_u2], sig[i_d],
                                         x[N_STATES + 1], x[N_STATES + 2], pp, pn,
                                         cp[C_EPS_STAGE])
        if n:
            chi = network_input(sig[0], sig[1], sig[2])
            chi_dot = np.array([0.0, sig[1], sig[2], sig[3]])
            H[i] = rbf_features(chi, centres, width, n)
            Hd[i] = rbf_features_rate(chi, chi_dot, H[i], centres, width, n)

    xp_all = np.array([cylinder_extension(th, geo) for th in X[0]])
    cyl = params.cylinder
    s1, s2 = X[cylinder_offset(0)], X[cylinder_offset(1)]
    events = {
        "lift_off": max(_first_time(t, s1 > _EVENT_MARGIN), _first_time(t, s2 > _EVENT_MARGIN)),
        "stage_change_1": _first_time(t, s1 >= cyl.stroke1 - _EVENT_MARGIN),
        "stage_change_2": _first_time(t, s2 >= cyl.stroke1 - _EVENT_MARGIN),
        "in_position": _first_time(t, xp_all - np.minimum(s1, s2)
                                   >= cyl.stroke2 - _EVENT_MARGIN),
    }
    end = events["in_position"] if math.isfinite(events["in_position"]) else t_ref
    run = t < end
    smooth = run.copy()
    for key in ("lift_off", "stage_change_1", "stage_change_2"):
        tc = events[key]
        if math.isfinite(tc):
            smooth &= np.abs(t - tc) > exclude
    if math.isfinite(events["lift_off"]):
        smooth &= t > events["lift_off"]

    delta_dot = _savgol_derivative(delta, dt, window)
    ideal = None
    if n:
        # The Gaussians (width 10, centres within +-1) are nearly collinear:
        # truncate the fit at 1e-4 of the largest singular value.
        ideal, *_ = np.linalg.lstsq(H[smooth], delta[smooth], rcond=_IDEAL_RCOND)
        w_hat = X[N_STATES + 3:N_STATES + 3 + n].T
        n_d = delta_dot - Hd @ ideal
        n_b = np.sum((ideal[None, :] - w_hat) * Hd, axis=1)
    else:
        n_d = delta_dot
        n_b = np.zeros_like(delta)
    beta, k2 = float(cp[C_BETA]), float(cp[C_K2])
    sig_all = bound_estimates(t, n_d, n_b, mask=run, window=window)
    sig_smooth = bound_estimates(t, n_d, n_b, mask=smooth, window=window)
    req = sig_all[0] + sig_all[1] + (sig_all[2] + sig_all[3]) / k2
    req_s = sig_smooth[0] + sig_smooth[1] + (sig_smooth[2] + sig_smooth[3]) / k2
    return RiseBoundCheck(controller=controller, beta=beta, k2=k2, sigma=sig_all,
                          required=req, satisfied=bool(beta >= req), sigma_smooth=sig_smooth,
                          required_smooth=req_s, satisfied_smooth=bool(beta >= req_s), t=t,
                          residual=delta, n_d=n_d, n_b=n_b, mask_smooth=smooth,
                          events=events, ideal_weights=ideal)
