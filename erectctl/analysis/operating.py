"""Holds of the plant: the load at rest at an erection angle, or passing it in steady motion.

:func:`operating_point` finds the static hold of the plant at an erection
angle with :func:`control.find_operating_point` (:class:`OperatingPoint`);
:func:`motion_point` the same balance with the load passing the angle at a
constant erection rate (the operating point of the in-motion linear models).
The typical magnitudes of every signal at a hold, which set the
finite-difference steps and the scaling of the linear models, are defined
here.

Layer: analysis.  Imports the model, controllers and blocks layers.
"""

import math
import re
import warnings
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    import control
else:
    from .._lazy import control   # the analysis layer imports python-control
from ..blocks import plant as plant_block
from ..errors import OperatingPointError
from ..model.dynamics import (INPUT_NAMES, N_STATES, OUTPUT_NAMES, STATE_NAMES,
                              charge_offset, cylinder_offset,
                              plant_outputs, plant_rhs)
from ..model.kinematics import cylinder_extension, lever_arm
from ..model.parameters import Parameters, resolve_parameters

__all__ = ["OperatingPoint", "NamedVector", "operating_point", "motion_point",
           "REDUCED_STATE_NAMES", "VELOCITY_INDEX",
           "DEFAULT_ANGLES_DEG", "STATE_SCALE", "INPUT_SCALE", "OUTPUT_SCALE", "REL_STEP",
           "REDUCED_INDEX", "MEMORY_INDEX", "typical_scales", "scaled_state_labels"]

# ---------------------------------------------------------------------------
# Typical magnitudes: the scale of each variable at a hold.  They set the
# finite-difference steps (a fixed fraction of the scale), the state scaling of
# the realisations used for frequency responses, and the residual test of a
# hold.  Positions and angles are set by the Hertz penetrations (1e-4..1e-3 m)
# and the twist (1e-5..1e-4 rad) they move, velocities by the widths of the
# smoothed Coulomb and valve shapes (eps_f, eps_v, eps_sm ~ 1e-3), pressures
# by their size.
# ---------------------------------------------------------------------------

#: Typical magnitude of each state, by name without the cylinder / neuron index.
STATE_SCALE = {
    "theta": 1e-3, "theta_dot": 1e-3,                  # [rad], [rad/s]
    "omega": 1e-4, "omega_dot": 1e-3,                  # [rad], [rad/s]
    "s": 1e-3, "s_dot": 1e-3,                          # [m], [m/s]
    "P_Z": 1e7, "P_F": 1e7, "P_c": 1e6,                # [Pa]
    "v0_base": 0.1, "v0_stage": 0.1, "v0_seat": 0.1, "v0_end": 0.1,   # [m/s]
    "rise_integral": 1.0,                              # [rad/s^2]
    "W": 1.0,                                          # [rad/s^2]
    "int_e": 1e-2,                                     # [rad s]
}
#: Typical magnitude of each input: the pump commands and the external moment.
INPUT_SCALE = {"u1": 1.0, "u2": 1.0, "d": 1e4}        # [V], [V], [N m]
#: Typical magnitude of each output and measurement.
OUTPUT_SCALE = {
    "theta": 1e-3, "theta_dot": 1e-3, "xp": 1e-3, "xp_dot": 1e-3, "P_Z": 1e7, "P_F": 1e7,
    "F": 1e5, "sync_error": 1e-3, "twist": 1e-4, "internal_moment": 1e4, "s": 1e-3,
    "F_N": 1e5, "u_ctrl": 1.0,
}
#: Central-difference step as a fraction of the typical magnitude [-].
REL_STEP = 1e-6

#: Plant states of the linear models: all but the eight impact-speed memories.
REDUCED_STATE_NAMES = tuple(n for n in STATE_NAMES if not n.startswith("v0_"))
#: Indices in the plant state of :data:`REDUCED_STATE_NAMES`.
REDUCED_INDEX = np.array([STATE_NAMES.index(n) for n in REDUCED_STATE_NAMES])
#: Indices in the plant state of the eight impact-speed memories.
MEMORY_INDEX = np.array([i for i, n in enumerate(STATE_NAMES) if n.startswith("v0_")])

#: Erection angles of the default margins table [deg].
DEFAULT_ANGLES_DEG = (5.0, 15.0, 30.0, 45.0, 60.0, 75.0, 85.0)


def _scale_of(name, table):
    """The typical magnitude of signal ``name``; cylinder/neuron indices are ignored."""
    if name in table:
        return table[name]
    return table[re.sub(r"\d", "", name)]


def typical_scales(names, table):
    """The typical magnitudes of the signals ``names`` from ``table`` (:data:`STATE_SCALE`,
    :data:`INPUT_SCALE` or :data:`OUTPUT_SCALE`), as an array (SI units)."""
    return np.array([_scale_of(n, table) for n in names])


def _scale_text(scale):
    """``scale`` as short text: '1e7', '1e-3' for a power of ten, else ``:g``."""
    k = math.log10(scale)
    return f"1e{round(k)}" if abs(k - round(k)) < 1e-12 else f"{scale:g}"


def scaled_state_labels(states, x_scale):
    """The labels of states divided by their typical magnitudes.

    A state ``name`` of scale s becomes ``"name/s"`` (``"P_Z1/1e7"``: the
    pressure P_Z1 [Pa] divided by 1e7 Pa; ``"x_p1/1e-3"``: the extension
    [m] divided by 1 mm); a state of scale 1 keeps its name.  These are the
    states of every :class:`control.StateSpace` the analysis layer returns
    (:meth:`erectctl.analysis.linear.LinearModel.statespace`).

    Parameters
    ----------
    states : sequence of str
        The states' names (SI units).
    x_scale : array_like
        Their typical magnitudes [SI units of each state], positive.

    Returns
    -------
    list of str
    """
    return [n if s == 1.0 else f"{n}/{_scale_text(float(s))}"
            for n, s in zip(states, np.asarray(x_scale, dtype=float))]


# ---------------------------------------------------------------------------
# Holds
# ---------------------------------------------------------------------------


class NamedVector(np.ndarray):
    """A read-only float vector whose entries can also be read by name.

    ``v[2]``, ``v[1:3]`` and numpy operations behave as on a plain array (and
    return plain arrays); ``v["P_Z1"]`` returns the entry of that name as a
    float.  :meth:`as_dict` gives ``{name: value}``.
    """

    def __new__(cls, values, names):
        arr = np.array(values, dtype=float).view(cls)
        if arr.shape != (len(names),):
            raise ValueError(f"{len(names)} names for an array of shape {arr.shape}")
        arr._names = tuple(names)
        arr._index = {n: i for i, n in enumerate(names)}
        arr.setflags(write=False)
        return arr

    def __array_finalize__(self, obj):
        self._names = getattr(obj, "_names", ())
        self._index = getattr(obj, "_index", {})

    def __array_wrap__(self, obj, context=None, return_scalar=False):
        out = np.asarray(obj)
        return out[()] if return_scalar else out

    def __getitem__(self, key):
        if isinstance(key, str):
            try:
                return float(np.asarray(self)[self._index[key]])
            except KeyError:
                raise KeyError(f"{key!r} is not one of {', '.join(self._names)}") from None
        return np.asarray(self)[key]

    @property
    def names(self):
        """The names of the entries, in order."""
        return self._names

    def keys(self):
        """The names of the entries (as a dict's keys)."""
        return self._names

    def as_dict(self):
        """``{name: value}``."""
        return dict(zip(self._names, (float(v) for v in np.asarray(self))))


class OperatingPoint(control.OperatingPoint):
    """A hold of the plant: the load at rest at an erection angle.

    A :class:`control.OperatingPoint`, so that python-control takes it
    where it takes its own (``control.linearize(erectctl.plant(), op)``):
    ``op.states`` is the state, ``op.inputs`` the inputs (u1, u2, d) and
    ``op.outputs`` the outputs of :func:`erectctl.plant`, each an array
    that can also be read by signal name (``op.outputs["P_Z1"]``).

    Attributes
    ----------
    theta0 : float
        Erection angle of the hold [rad].
    x : ndarray, shape (24,)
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
    states, inputs, outputs : NamedVector
        ``x``, [u1, u2, d] and ``y`` by :data:`erectctl.STATE_NAMES`,
        :data:`erectctl.INPUT_NAMES` and :data:`erectctl.OUTPUT_NAMES`.
    """

    def __init__(self, theta0: float, x: ArrayLike, u: ArrayLike, *, d: float, y: ArrayLike,
                 stage: int, residual: float, params: Parameters) -> None:
        x = NamedVector(x, STATE_NAMES)
        u = np.array(u, dtype=float)
        u.setflags(write=False)
        inputs = NamedVector([u[0], u[1], d], INPUT_NAMES)
        super().__init__(x, inputs, NamedVector(y, OUTPUT_NAMES))
        self.theta0 = float(theta0)
        self.u = u
        self.d = float(d)
        self.stage = int(stage)
        self.residual = float(residual)
        self.params = params

    @property
    def x(self) -> np.ndarray:
        """The plant state (the same array as ``states``)."""
        return self.states

    @property
    def y(self) -> np.ndarray:
        """The plant outputs (the same array as ``outputs``)."""
        return self.outputs

    def __repr__(self):
        return (f"OperatingPoint(theta0={self.theta0!r}, stage={self.stage}, "
                f"u={self.u.tolist()!r}, residual={self.residual:.3g})")


# The module-level index tables use the Python body of the jitted
# cylinder_offset: calling the dispatcher would compile it at import.
_offset = getattr(cylinder_offset, "py_func", cylinder_offset)

#: States fixed at a hold: theta, all velocities, twists and memories.
_HOLD_FIXED = [0, 1, 2, 3, 4, 5] + [_offset(k) + j for k in (0, 1)
                                    for j in (1, 4, 5, 6, 7)]
#: The velocity states (erection rate, twist rates, sleeve rates): zero at a hold.
VELOCITY_INDEX = np.array([1, 3, 5] + [_offset(k) + 1 for k in (0, 1)])
#: The charge pressures: solved with their rates (P_charge where the lines draw
#: nothing from the charge circuits; below it where a valve tail does).
_HOLD_CHARGE = [getattr(charge_offset, "py_func", charge_offset)(k) for k in (0, 1)]
#: Derivatives solved for: erection and twist-1 accelerations, sleeve
#: accelerations, the four pressure rates and the two charge-pressure rates.  The
#: twist-2 acceleration is the same unbalance as twist 1 (times sin psi instead
#: of cos psi) and is checked afterwards; the remaining derivatives vanish
#: identically at zero velocity.
_HOLD_DERIVS = [1, 3] + [_offset(k) + j for k in (0, 1) for j in (1, 2, 3)] + _HOLD_CHARGE
#: Free variables: stage positions, pressures and charge pressures (states), then u1, u2.
_HOLD_FREE = [_offset(k) + j for k in (0, 1) for j in (0, 2, 3)] + _HOLD_CHARGE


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
        x[charge_offset(k)] = fl.P_charge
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
    scale[0], scale[1] = STATE_SCALE["theta_dot"], mgl / ld.J
    scale[2], scale[3] = STATE_SCALE["omega_dot"], mgl / tw.J1
    scale[4], scale[5] = STATE_SCALE["omega_dot"], mgl / tw.J2
    xp = float(cylinder_extension(x[0], params.mechanism.geometry))
    for k in range(2):
        o = cylinder_offset(k)
        s, q = x[o], xp - x[o]
        VZ = cyl.V0Z + cyl.V_line + cyl.A1Z * s + cyl.A2Z * q
        VF = cyl.V0F + cyl.V_line - cyl.A1F * s - cyl.A2F * q
        scale[o] = STATE_SCALE["s_dot"]
        scale[o + 1] = fl.P_relief * cyl.A1Z / cyl.m_stage
        scale[o + 2] = fl.beta_e * q1v / VZ
        scale[o + 3] = fl.beta_e * q1v / VF
        scale[o + 4:o + 8] = col.v0_min / col.tau_v0
        scale[charge_offset(k)] = fl.beta_e * q1v / params.charge.volume
    return scale


def _solve_balance(x0, u0, params):
    """The balance of :func:`operating_point` from the guess (x0, u0): (x, u1 u2, message).

    :func:`control.find_operating_point` on :func:`erectctl.plant` with d = 0:
    the states of ``_HOLD_FIXED`` (angle, velocities, twists, memories) kept
    at their values in ``x0``, the derivatives ``_HOLD_DERIVS`` set to zero by
    the stage positions, pressures, charge pressures and u1, u2.
    """
    free_scale = np.concatenate([typical_scales([STATE_NAMES[i] for i in _HOLD_FREE],
                                                STATE_SCALE), [0.1, 0.1]])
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
    return (np.array(sol.states, dtype=float), np.array(sol.inputs, dtype=float)[:2],
            sol.result.message)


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


def operating_point(theta0: float, params: Parameters | None = None) -> "OperatingPoint":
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

    theta0 = _check_angle(theta0)
    params = resolve_parameters(params)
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

    p = params.packed()
    x, u, message = _solve_balance(x0, u0, params)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
        raise OperatingPointError(f"no hold found at theta0 = {deg:.3f} deg ({message})")
    dx = plant_rhs(0.0, x, u[0], u[1], 0.0, p)
    residual = float(np.max(np.abs(dx) / _rate_scales(x, params)))
    if not residual < 1e-9 or x[0] != theta0:
        raise OperatingPointError(
            f"no hold found at theta0 = {deg:.3f} deg: the best point leaves a scaled "
            f"state derivative of {residual:.3g} (largest in "
            f"{STATE_NAMES[int(np.argmax(np.abs(dx) / _rate_scales(x, params)))]}; "
            f"{message})")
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


#: Derivatives that a steady passage sets to zero: those solved for and the
#: twist-2 acceleration (checked, as at a hold).
_MOTION_ROWS = _HOLD_DERIVS + [5]


def _starved_guess(x, params):
    """``x`` with the low lines and charge circuits of a saturated charge supply.

    The guess from which :func:`motion_point` starts when the charge pump
    cannot replace what the lines draw: each rod side just below the tank
    pressure (P_min - eps_p / 20, where its anti-cavitation check conducts)
    and each charge circuit a tenth of the way from P_min to P_charge.
    """
    fl = params.fluid
    x = x.copy()
    for k in range(2):
        o = cylinder_offset(k)
        x[o + 3] = fl.P_min - fl.eps_p / 20.0
        x[charge_offset(k)] = fl.P_min + 0.1 * (fl.P_charge - fl.P_min)
    return x


def motion_point(theta0: float, theta_dot: float,
                 params: Parameters | None = None) -> "OperatingPoint":
    """The plant passing erection angle ``theta0`` in steady motion at ``theta_dot``.

    The balance of :func:`operating_point` with the load moving: theta =
    theta0 and the erection rate theta_dot held, no twist, each moving stage
    at its rod's speed (below the stage change the first stages move with
    the rods and the second stages stay seated; above it the reverse), the
    impact-speed memories zero (no stop is struck); the erection and twist
    accelerations, the sleeve accelerations, the four pressure rates and the
    two charge-pressure rates are zero.  The stage positions, the pressures,
    the charge pressures and the pump commands u1, u2 that do this are found
    by :func:`control.find_operating_point` as at a hold.  What moving
    changes is the flow balance: the pumps deliver the displaced flows, the
    Coulomb frictions act at full amplitude, and the charge circuit must
    replace what the piston sides take beyond what the rod sides return
    ((A_Z - A_F) x_p_dot).  When that exceeds the charge pump's flow the
    charge relief closes, the charge pressure falls and the rest comes from
    the tank through the anti-cavitation checks, with the rod sides below
    P_min (the limited supply at the paper's speeds; read it with
    :func:`erectctl.model.dynamics.charge_circuit_flows`).

    Parameters
    ----------
    theta0 : float
        Erection angle [rad], in (0, pi/2).
    theta_dot : float
        Erection rate [rad/s], finite; 0 gives :func:`operating_point`.
    params : Parameters, optional
        Physical parameters (default :class:`erectctl.Parameters`).

    Returns
    -------
    OperatingPoint
        ``x`` has the erection rate and the sleeve rates of the passage;
        ``residual`` is the largest of the zeroed derivatives, each divided by
        the typical rate of its state (the position rows are the velocities,
        and the memories relax towards the speeds; neither is an equilibrium).

    Raises
    ------
    OperatingPointError
        As :func:`operating_point` for the angle and the hold; if the
        passage needs a pump command at the pump limit or a piston pressure
        at the relief pressure; if no balance is found whose scaled residual
        is below 1e-9 (from the hold's pressures or from a saturated charge
        supply's, ``_starved_guess``).
    """
    theta_dot = float(theta_dot)
    if not math.isfinite(theta_dot):
        raise OperatingPointError(f"theta_dot = {theta_dot!r} rad/s is not finite")
    hold = operating_point(theta0, params)
    if theta_dot == 0.0:
        return hold
    params, theta0 = hold.params, hold.theta0
    fl, pump = params.fluid, params.pump
    deg = math.degrees(theta0)
    tau = float(lever_arm(theta0, params.mechanism.geometry)[0])
    x0 = np.array(hold.x)
    x0[1] = theta_dot
    for k in range(2):
        x0[cylinder_offset(k) + 1] = tau * theta_dot if hold.stage == 1 else 0.0
    gain = pump.D_p * pump.k_w / 60.0
    area = params.cylinder.A1Z if hold.stage == 1 else params.cylinder.A2Z
    u0 = np.array(hold.u) + area * tau * theta_dot / gain
    p = params.packed()
    scales = _rate_scales(x0, params)[_MOTION_ROWS]
    best = None
    for guess in (x0, _starved_guess(x0, params)):
        x, u, message = _solve_balance(guess, u0, params)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
            continue
        dx = plant_rhs(0.0, x, u[0], u[1], 0.0, p)
        residual = float(np.max(np.abs(dx[_MOTION_ROWS]) / scales))
        if best is None or residual < best[0]:
            best = (residual, x, u, message)
        if residual < 1e-9:
            break
    if best is None or not best[0] < 1e-9:
        raise OperatingPointError(
            f"no steady passage found at theta0 = {deg:.3f} deg, theta_dot = "
            f"{theta_dot:.4g} rad/s" + ("" if best is None else
                                        f": the best point leaves a scaled derivative of "
                                        f"{best[0]:.3g} ({best[3]})"))
    residual, x, u, _message = best
    if np.max(x[[cylinder_offset(k) + 2 for k in (0, 1)]]) >= fl.P_relief:
        raise OperatingPointError(
            f"no steady passage at theta0 = {deg:.3f} deg, theta_dot = {theta_dot:.4g} rad/s: "
            f"a piston side reaches the relief pressure {fl.P_relief * 1e-6:.3f} MPa")
    if np.max(np.abs(u)) >= pump.u_max - 5.0 * pump.eps_u:
        raise OperatingPointError(
            f"no steady passage at theta0 = {deg:.3f} deg, theta_dot = {theta_dot:.4g} rad/s: "
            f"the pump command {np.max(np.abs(u)):.3f} V reaches the pump limit "
            f"pump.u_max = {pump.u_max} V")
    return OperatingPoint(theta0=theta0, x=x, u=u, d=0.0, y=plant_outputs(x, p),
                          stage=hold.stage, residual=residual, params=params)
