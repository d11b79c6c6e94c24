"""Equilibria of the plant: the rest state and static balances at given pressures.

Layer: model.  Pure numerics on :func:`erectctl.model.dynamics.plant_rhs`
(scipy's MINPACK); imports nothing above the model layer.
"""

import numpy as np

from ..errors import ParameterError
from . import packing as L
from .dynamics import N_STATES, charge_offset, cylinder_offset, plant_rhs
from .parameters import Parameters, resolve_parameters

__all__ = ["packed_parameters", "rest_state", "static_balance"]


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
        return Parameters().packed()
    if isinstance(value, Parameters):
        return value.packed()
    arr = np.asarray(value, dtype=float)
    if arr.shape != (L.N_PARAMS,):
        raise ParameterError(f"params[{key!r}] must be an erectctl.Parameters or a packed "
                             f"vector of length {L.N_PARAMS}, got shape {arr.shape}")
    return arr


def rest_state(params: Parameters | None = None) -> np.ndarray:
    """The state at rest at theta = 0 that every simulation starts from.

    The pump commands are zero and the circuit has settled: both chambers of
    each cylinder sit at the charge pressure (the shuttle and make-up valves
    hold them there, leakage has equalised them), all velocities are zero,
    the charge circuits are at P_charge (their relief passes the whole
    charge flow there), and the load rests on the first stages' retracted stops, which carry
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
    ndarray, shape (24,)
    """
    params = resolve_parameters(params)
    P = params.fluid.P_charge
    try:
        return static_balance(params, P, P, theta_guess=-2e-3, s_guess=-2e-3)
    except ParameterError as exc:
        raise ParameterError(f"no rest state on the retracted stops for these parameters: "
                             f"{exc}") from None


def static_balance(params: Parameters, P_Z: float, P_F: float, *, theta_guess: float,
                   s_guess: float) -> np.ndarray:
    """The mechanical equilibrium of the plant at given chamber pressures.

    Zero velocities and impact-speed memories, the charge circuits at
    fluid.P_charge (where the limited supply's relief holds them when the
    lines draw nothing); the erection angle, the two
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
    ndarray, shape (24,)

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
        base[charge_offset(k)] = p[L.FLUID_P_charge]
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
