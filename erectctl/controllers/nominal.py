"""The controllers' nominal model: what they believe the plant is.

The model-based controllers (RISE-NN-TAS, RISE-TAS, RFC-TAS) compute their
feedforward and flow compensation from a :class:`~erectctl.Parameters` of
their own.  :func:`nominal_parameters` derives it from the true parameters
with the stated errors of :data:`NOMINAL_ERRORS`; in addition the plant
carries what no nominal model contains: the cylinders' seal friction (the
unmodelled f1 of the paper), the shuttle, make-up and relief valves, the
twist dynamics and the disturbance d(t).  The table is reproduced in
docs/model.md.

The equations of the nominal model live here too, each once as a numba
function of the nominal parameter vector ``pn``: the stage-switched areas
and thrust of Eqs. 13 and 19, the inertia Jbar0, the nominal stop forces of
Eq. 5 (F_0N), the acceleration estimate and the reference thrust of Eq. 25.

Layer: controllers.  Imports the model layer only.
"""

import math
from typing import Any

import numpy as np

from .._jit import njit
from ..model import packing as L
from ..model.collision import contact_force, contact_force_rate
from ..model.kinematics import extension_and_lever_arm, lever_arm
from ..model.parameters import Faults, Parameters, check_parameters, resolve_parameters
from ..model.smoothing import smooth_pos, smooth_sign, smooth_step

__all__ = ["NOMINAL_ERRORS", "UNMODELLED", "nominal_parameters", "resolve_models",
           "nominal_areas", "nominal_thrust", "area_thrust", "nominal_inertia",
           "nominal_stop_force", "nominal_end_stop_force", "nominal_end_stop_force_at",
           "nominal_retracted_stop_force", "nominal_retracted_stop_force_at",
           "nominal_stop_force_rate", "nominal_acceleration", "nominal_acceleration_at",
           "reference_thrust", "reference_thrust_at"]

#: (group, field) -> factor applied to the true value to get the nominal one.
NOMINAL_ERRORS = {
    ("load", "J"): 0.90,
    ("load", "m"): 0.92,
    ("load", "B"): 0.70,
    ("load", "A_f"): 0.60,
    ("collision", "K_a"): 0.80,
    ("collision", "K_b"): 0.80,
    ("collision", "C_r"): 0.5 / 0.6,
    ("twist", "l1"): 1.28 / 1.3,
    ("twist", "l2"): 1.12 / 1.1,
}

#: True-plant terms the nominal model sets to zero: (group, field).
UNMODELLED = (
    ("cylinder", "Fc1"), ("cylinder", "Fc2"), ("cylinder", "bv1"), ("cylinder", "bv2"),
)


def nominal_parameters(true: Parameters | None = None,
                       errors: dict[tuple[str, str], float] | None = None) -> Parameters:
    """The controllers' nominal model derived from the true parameters.

    Parameters
    ----------
    true : Parameters, optional
        The plant's parameters (defaults if omitted).
    errors : dict, optional
        ``{(group, field): factor}`` replacing :data:`NOMINAL_ERRORS`.

    Returns
    -------
    Parameters
        Same type as the plant's; the centre of mass keeps l1 + l2 = l; the
        ``faults`` group is reset to the healthy defaults (a fault of the
        true plant is unknown to the controllers).
    """
    true = resolve_parameters(true, "true")
    errors = NOMINAL_ERRORS if errors is None else errors
    changes: dict[str, Any] = {}         # {group: {field: value}}, and a Faults()
    for (group, name), factor in errors.items():
        changes.setdefault(group, {})[name] = getattr(getattr(true, group), name) * factor
    for group, name in UNMODELLED:
        changes.setdefault(group, {})[name] = 0.0
    if "twist" in changes:
        tw = changes["twist"]
        l1 = tw.get("l1", true.twist.l1)
        l2 = tw.get("l2", true.twist.l2)
        tw["l"] = l1 + l2
    if "collision" in changes and "C_r" in changes["collision"]:
        changes["collision"]["C_r"] = min(changes["collision"]["C_r"], 1.0)
    # the controllers do not know about faults: their model is the healthy plant
    changes["faults"] = Faults()
    return true.replace(**changes)


@njit
def nominal_areas(xp: float, pn: np.ndarray, eps_stage: float
                  ) -> tuple[float, float, float, float, float, float]:
    """Stage-dependent areas of Eq. 13 and the nominal stage split at extension xp.

    The switch at x_p = l_s is smoothed with width ``eps_stage`` [m]; the
    stage split s = softplus(x_p) - softplus(x_p - l_s), q = softplus(x_p - l_s)
    keeps the chamber volumes continuous and never below the dead volumes (the
    nominal model has rigid stops, so x_p < 0 on the compliant stops of the
    plant does not shrink its volumes).

    Returns
    -------
    A_Z, A_F : float
        Active piston- and rod-side areas [m^2].
    s, q : float
        Nominal first- and second-stage extensions [m].
    dA_Z, dA_F : float
        Derivatives of the areas with respect to x_p [m].
    """
    ls = pn[L.CYL_stroke1]
    first = smooth_step(ls - xp, eps_stage)
    th = 2.0 * first - 1.0
    dfirst = -(1.0 - th * th) / (2.0 * eps_stage)
    AZ = pn[L.CYL_A2Z] + (pn[L.CYL_A1Z] - pn[L.CYL_A2Z]) * first
    AF = pn[L.CYL_A2F] + (pn[L.CYL_A1F] - pn[L.CYL_A2F]) * first
    q = smooth_pos(xp - ls, eps_stage)
    return (AZ, AF, smooth_pos(xp, eps_stage) - q, q,
            (pn[L.CYL_A1Z] - pn[L.CYL_A2Z]) * dfirst, (pn[L.CYL_A1F] - pn[L.CYL_A2F]) * dfirst)


@njit
def nominal_thrust(xp: float, PZ: float, PF: float, pn: np.ndarray, eps_stage: float) -> float:
    """x3 (or x4) of Eq. 19: A_Z P_Z - A_F P_F with the active stage's areas [N]."""
    return area_thrust(nominal_areas(xp, pn, eps_stage), PZ, PF)


@njit
def area_thrust(areas, PZ, PF):
    """A_Z P_Z - A_F P_F [N] with the areas of :func:`nominal_areas` (its whole tuple)."""
    return areas[0] * PZ - areas[1] * PF


@njit
def nominal_inertia(theta: float, pn: np.ndarray) -> tuple[float, float]:
    """Jbar0 = J0 / tau(theta) [kg m / rad] and dJbar0/dtheta."""
    geo = pn[L.MECH_L1:L.MECH_L6 + 1]
    tau, dtau = lever_arm(theta, geo)
    J = pn[L.LOAD_J]
    return J / tau, -J * dtau / (tau * tau)


@njit
def nominal_end_stop_force_at(xp, rate, v0_end, pn):
    """:func:`nominal_end_stop_force` at a known extension ``xp`` [m] and rate [m/s].

    For a law that has the cylinder kinematics of the angle already
    (:func:`erectctl.controllers.rise.rise_law_at`).
    """
    return contact_force(xp - pn[L.CYL_stroke1] - pn[L.CYL_stroke2], rate, v0_end,
                         pn[L.COL_K_b], pn[L.COL_n], pn[L.COL_zeta], pn[L.COL_v0_min])


@njit
def nominal_retracted_stop_force_at(xp, rate, v0_base, pn):
    """:func:`nominal_retracted_stop_force` at a known extension ``xp`` [m] and rate [m/s]."""
    n = pn[L.COL_n]
    return contact_force(-xp, -rate, v0_base, pn[L.COL_K_a] / 2.0 ** n, n, pn[L.COL_zeta],
                         pn[L.COL_v0_min])


@njit
def nominal_end_stop_force(theta: float, theta_dot: float, v0_end: float,
                           pn: np.ndarray) -> float:
    """Nominal in-position stop force at angle ``theta`` [N], opposing extension.

    One end stop at the nominal full stroke, stiffness K_b, Eq. 5 with the
    nominal exponent and hysteresis coefficient and the remembered impact
    speed ``v0_end`` [m/s].
    """
    geo = pn[L.MECH_L1:L.MECH_L6 + 1]
    xp, tau, _dtau = extension_and_lever_arm(theta, geo)
    return nominal_end_stop_force_at(xp, tau * theta_dot, v0_end, pn)


@njit
def nominal_retracted_stop_force(theta: float, theta_dot: float, v0_base: float,
                                 pn: np.ndarray) -> float:
    """Nominal retracted-stop force at angle ``theta`` [N], supporting the load.

    The first-stage base and the second-stage seat in series at x_p = 0,
    stiffness K_a / 2^n, Eq. 5 with the remembered impact speed ``v0_base``.
    """
    geo = pn[L.MECH_L1:L.MECH_L6 + 1]
    xp, tau, _dtau = extension_and_lever_arm(theta, geo)
    return nominal_retracted_stop_force_at(xp, tau * theta_dot, v0_base, pn)


@njit
def nominal_stop_force(theta: float, theta_dot: float, v0_end: float, v0_base: float,
                       pn: np.ndarray) -> tuple[float, float, float, float]:
    """Nominal stop reaction on each cylinder's thrust at angle ``theta`` [N] (F_0N).

    End-stop force (:func:`nominal_end_stop_force`) minus retracted-stop force
    (:func:`nominal_retracted_stop_force`); positive values oppose extension.
    This is the nominal model's physics, used for its acceleration estimate.

    Returns
    -------
    F0N : float
        End-stop force minus retracted-stop force [N].
    d_end, d_base, rate : float
        Penetrations of the two stops [m] and the extension rate [m/s], for
        :func:`nominal_stop_force_rate`.
    """
    geo = pn[L.MECH_L1:L.MECH_L6 + 1]
    xp, tau, _dtau = extension_and_lever_arm(theta, geo)
    rate = tau * theta_dot
    f = (nominal_end_stop_force_at(xp, rate, v0_end, pn)
         - nominal_retracted_stop_force_at(xp, rate, v0_base, pn))
    return f, xp - pn[L.CYL_stroke1] - pn[L.CYL_stroke2], -xp, rate


@njit
def nominal_stop_force_rate(d_end: float, d_base: float, rate: float, rate_dot: float,
                            v0_end: float, v0_base: float, pn: np.ndarray) -> float:
    """Computable time derivative of :func:`nominal_stop_force` [N/s]."""
    n, zeta, vmin = pn[L.COL_n], pn[L.COL_zeta], pn[L.COL_v0_min]
    r_end = contact_force_rate(d_end, rate, rate_dot, v0_end, pn[L.COL_K_b], n, zeta, vmin)
    r_base = contact_force_rate(d_base, -rate, -rate_dot, v0_base, pn[L.COL_K_a] / 2.0 ** n,
                                n, zeta, vmin)
    return r_end - r_base


@njit
def nominal_acceleration(theta: float, theta_dot: float, x3: float, x4: float, F0N: float,
                         pn: np.ndarray) -> float:
    """The nominal model's estimate of theta_ddot from measured signals [rad/s^2].

    J0 theta_ddot = tau (x3 + x4 - 2 F0N) - m0 g L8 cos(beta2 + theta)
    - B0 theta_dot - A_f0 S_f(theta_dot)  (Eq. 3/19 without d).
    """
    geo = pn[L.MECH_L1:L.MECH_L6 + 1]
    tau, _dtau = lever_arm(theta, geo)
    return nominal_acceleration_at(theta, theta_dot, tau, x3, x4, F0N, pn)


@njit
def nominal_acceleration_at(theta, theta_dot, tau, x3, x4, F0N, pn):
    """:func:`nominal_acceleration` with the lever arm ``tau`` [m] of ``theta`` known."""
    grav = pn[L.LOAD_m] * pn[L.LOAD_g] * pn[L.LOAD_L8] * math.cos(pn[L.LOAD_beta2] + theta)
    fric = pn[L.LOAD_B] * theta_dot + pn[L.LOAD_A_f] * smooth_sign(theta_dot, pn[L.LOAD_eps_f])
    return (tau * (x3 + x4 - 2.0 * F0N) - grav - fric) / pn[L.LOAD_J]


@njit
def reference_thrust(ref: np.ndarray, pn: np.ndarray) -> tuple[float, float]:
    """-F_d of Eq. 25 without the collision term, and its time derivative.

    The thrust the nominal model needs along the reference:
    Jbar0(x1d) ddx1d + f21(x1d) + B0 f22(x1d, dx1d) + A_f0 f23(x1d, dx1d) [N],
    differentiated exactly with dddx1d.
    """
    geo = pn[L.MECH_L1:L.MECH_L6 + 1]
    tau, dtau = lever_arm(ref[0], geo)
    return reference_thrust_at(ref, tau, dtau, pn)


@njit
def reference_thrust_at(ref, tau, dtau, pn):
    """:func:`reference_thrust` with the lever arm ``tau`` [m] of x1d and its derivative
    ``dtau`` [m/rad] known."""
    x, xd, xdd, xddd = ref[0], ref[1], ref[2], ref[3]
    J, B, Af, eps = pn[L.LOAD_J], pn[L.LOAD_B], pn[L.LOAD_A_f], pn[L.LOAD_eps_f]
    mgl = pn[L.LOAD_m] * pn[L.LOAD_g] * pn[L.LOAD_L8]
    c, s = math.cos(pn[L.LOAD_beta2] + x), math.sin(pn[L.LOAD_beta2] + x)
    sf = smooth_sign(xd, eps)
    dsf = (1.0 - sf * sf) / eps
    num = J * xdd + mgl * c + B * xd + Af * sf
    dnum = J * xddd - mgl * s * xd + B * xdd + Af * dsf * xdd
    thrust = num / tau
    dthrust = dnum / tau - num * dtau * xd / (tau * tau)
    return thrust, dthrust


def resolve_models(params: object = None, nominal: object = None, *,
                   names: tuple[str, str] = ("params", "nominal")
                   ) -> tuple[Parameters, Parameters]:
    """The true plant and the controllers' model of an entry point, defaults resolved.

    Every public function that takes ``params=None, nominal=None`` resolves
    them here: ``params`` defaults to :class:`~erectctl.Parameters` (), and
    ``nominal`` to :func:`nominal_parameters` (params), the stated errors of
    :data:`NOMINAL_ERRORS` applied to the true plant.

    Parameters
    ----------
    params, nominal : Parameters, optional
        The true plant and the controllers' nominal model.
    names : tuple of str
        The two arguments' names in the caller, for the error messages.

    Returns
    -------
    params, nominal : Parameters

    Raises
    ------
    ParameterError
        Either is neither None nor a :class:`~erectctl.Parameters`.
    """
    params = resolve_parameters(params, names[0])
    nominal = check_parameters(names[1], nominal)
    return params, (nominal_parameters(params) if nominal is None else nominal)
