"""The closed loop fused into one compiled right-hand side.

:func:`closed_loop_rhs` wires, inside numba, the very functions the
python-control blocks call: the reference
(:func:`erectctl.controllers.trajectory.reference_from`), the measured
signals (:func:`erectctl.model.sensors.true_measurements`), the controller's
law (of any :class:`~erectctl.controllers.protocol.Controller`), the
disturbance and the
plant (:func:`erectctl.model.dynamics.plant_rhs`).  No equation is repeated
here; this module only routes signals, exactly as ``control.interconnect``
does in :func:`erectctl.closed_loop`.

Everything the right-hand side needs travels in one float64 vector built by
:func:`pack_closed_loop`; its header (``H_*``) gives the offsets.  An
integrator needs a function of ``(t, x, p)`` only:
:func:`erectctl.simulation.laws.loop_functions` gives it for a controller
(the law registry: disk-cached module-level functions for the registered
laws, closures compiled once per process for any other law).  This module
knows no particular law.

Layer: simulation.
"""

import math

import numpy as np

from .._jit import njit
from ..controllers.trajectory import reference_from
from ..model import packing as L
from ..model.dynamics import (N_STATES, cylinder_kinematics, plant_outputs,
                              plant_outputs_at, plant_rhs, plant_rhs_at)
from ..model.sensors import N_MEASUREMENTS, true_measurements_at

__all__ = ["N_REFERENCE", "pack_closed_loop", "closed_loop_rhs", "closed_loop_signals",
           "closed_loop_series", "signal_names", "rhs_held_plant", "held_series",
           "disturbance_at", "reference_at", "controller_vector_of", "measurement_index_of",
           "plant_vector_of"]

# Header of the packed closed-loop vector.
(H_THETA0, H_THETA_END, H_N_KNOTS, H_PLANT, H_CTRL, H_N_CTRL, H_KNOTS, H_COEFFS, H_DIST_ON,
 H_N_OUT, H_N_MEAS, H_MEAS) = range(12)
_HEADER = 12

#: Length of the reference vector [x1d, dx1d, ddx1d, dddx1d].
N_REFERENCE = 4


def signal_names(controller):
    """Names of the loop signals of :func:`closed_loop_signals` for ``controller``:
    the reference, the controller's outputs, then the disturbance ``d``."""
    return ("x1d", "dx1d", "ddx1d", "dddx1d") + tuple(controller.outputs) + ("d",)


def pack_closed_loop(plant_vector, controller, *, knots, coeffs, theta0, theta_end,
                     disturbance=True):
    """Pack everything :func:`closed_loop_rhs` needs into one float64 vector.

    Parameters
    ----------
    plant_vector : ndarray
        Packed plant parameters.
    controller : Controller
        The controller (its parameter vector, outputs and measurements are packed).
    knots, coeffs : ndarray
        The reference trajectory (:class:`erectctl.controllers.trajectory.Trajectory`).
    theta0, theta_end : float
        Start and end angle of the reference [rad].
    disturbance : bool
        Include d(t).
    """
    knots = np.ascontiguousarray(knots, dtype=float)
    coeffs = np.ascontiguousarray(coeffs, dtype=float)
    cp = np.asarray(controller.parameters, dtype=float)
    meas = controller.measurement_index
    off_meas = _HEADER
    off_plant = off_meas + meas.size
    off_ctrl = off_plant + L.N_PARAMS
    off_knots = off_ctrl + cp.size
    off_coeffs = off_knots + knots.shape[0]
    p = np.zeros(off_coeffs + coeffs.size)
    p[H_THETA0], p[H_THETA_END] = theta0, theta_end
    p[H_N_KNOTS] = knots.shape[0]
    p[H_PLANT], p[H_CTRL], p[H_N_CTRL] = off_plant, off_ctrl, cp.size
    p[H_KNOTS], p[H_COEFFS] = off_knots, off_coeffs
    p[H_DIST_ON] = 1.0 if disturbance else 0.0
    p[H_N_OUT], p[H_N_MEAS], p[H_MEAS] = controller.n_outputs, meas.size, off_meas
    p[off_meas:off_plant] = meas
    p[off_plant:off_ctrl] = plant_vector
    p[off_ctrl:off_knots] = cp
    p[off_knots:off_coeffs] = knots
    p[off_coeffs:] = coeffs.ravel()
    return p


@njit
def plant_vector_of(p):
    """The plant's packed parameters inside the packed loop ``p`` (a view)."""
    op = int(p[H_PLANT])
    return p[op:op + L.N_PARAMS]


@njit
def disturbance_at(t, p):
    """The moment d(t) of the packed loop ``p`` [N m] (0 when it is switched off)."""
    if p[H_DIST_ON] == 0.0:
        return 0.0
    pp = plant_vector_of(p)
    return pp[L.DIST_amplitude] * math.sin(pp[L.DIST_omega] * t)


@njit
def reference_at(t, p):
    """The reference [x1d, dx1d, ddx1d, dddx1d] of the packed loop ``p`` at ``t``."""
    ok, oco, nk = int(p[H_KNOTS]), int(p[H_COEFFS]), int(p[H_N_KNOTS])
    knots = p[ok:ok + nk]
    coeffs = p[oco:oco + nk * 8].reshape((nk, 8))
    return reference_from(t, knots, coeffs, p[H_THETA0], p[H_THETA_END])


@njit
def controller_vector_of(p):
    """The controller's parameter vector inside the packed loop ``p`` (a view)."""
    oc, nc = int(p[H_CTRL]), int(p[H_N_CTRL])
    return p[oc:oc + nc]


@njit
def measurement_index_of(p):
    """Positions in :data:`erectctl.model.sensors.MEASUREMENT_NAMES` of the controller's
    declared measurements, in its order."""
    n, om = int(p[H_N_MEAS]), int(p[H_MEAS])
    idx = np.empty(n, dtype=np.int64)
    for i in range(n):
        idx[i] = int(p[om + i])
    return idx


# The law-generic functions below take the law as an argument.  numba types a
# dispatcher argument by the object's identity, so a disk cache would gain an
# entry per process (and per law) that no later process can use; they are
# compiled in memory (cache=False) and reach the disk cache through the
# module-level specialisations of the law registry (simulation/laws.py), which
# embed them.

@njit(cache=False)
def _loop(t, x, p, law, kin, sig, dxc, work):
    """Route the signals of the loop into ``sig`` and the controller-state rates into ``dxc``.

    ``kin`` is :func:`erectctl.model.dynamics.cylinder_kinematics` of the
    plant state (computed once by the caller, which needs it for the plant
    too); ``sig`` = [reference (4), controller outputs (n_out), d]; ``work``
    is scratch of at least :func:`_work_size` entries (the measurements and
    the controller's output), so that the routing allocates nothing of its own.
    """
    cp = controller_vector_of(p)
    ref = reference_at(t, p)
    xs = x[:N_STATES]
    xc = np.ascontiguousarray(x[N_STATES:])
    n_meas, om = int(p[H_N_MEAS]), int(p[H_MEAS])
    n_out = int(p[H_N_OUT])
    full = work[:N_MEASUREMENTS]
    meas = work[N_MEASUREMENTS:N_MEASUREMENTS + n_meas]
    y = work[N_MEASUREMENTS + n_meas:N_MEASUREMENTS + n_meas + n_out]
    true_measurements_at(xs, kin, full)
    for i in range(n_meas):
        meas[i] = full[int(p[om + i])]
    law(t, xc, ref, meas, cp, y, dxc)
    d = disturbance_at(t, p)
    for i in range(N_REFERENCE):
        sig[i] = ref[i]
    for i in range(n_out):
        sig[N_REFERENCE + i] = y[i]
    sig[N_REFERENCE + n_out] = d


@njit
def _work_size(p):
    """Length of the scratch of :func:`_loop` for the packed loop ``p``."""
    return N_MEASUREMENTS + int(p[H_N_MEAS]) + int(p[H_N_OUT])


@njit(cache=False)
def closed_loop_rhs(t, x, p, law):
    """Derivative of the fused closed-loop state [plant (24) | controller].

    Parameters
    ----------
    t : float
        Time [s].
    x : ndarray
        Plant state followed by the controller state.
    p : ndarray
        Vector from :func:`pack_closed_loop`.
    law : compiled function
        The controller's law (protocol signature); numba specialises this
        function for each law.
    """
    n_out = int(p[H_N_OUT])
    n_sig = N_REFERENCE + n_out + 1
    work = np.empty(n_sig + _work_size(p))
    sig = work[:n_sig]
    dx = np.empty(x.shape[0])
    xs, pp = x[:N_STATES], plant_vector_of(p)
    kin = cylinder_kinematics(xs, pp)
    _loop(t, x, p, law, kin, sig, dx[N_STATES:], work[n_sig:])
    dxs = plant_rhs_at(t, xs, sig[N_REFERENCE], sig[N_REFERENCE + 1], sig[N_REFERENCE + n_out],
                       pp, kin)
    for i in range(N_STATES):
        dx[i] = dxs[i]
    return dx


@njit(cache=False)
def closed_loop_signals(t, x, p, law):
    """The loop's signals (:func:`signal_names`) at one instant."""
    n_out = int(p[H_N_OUT])
    sig = np.empty(N_REFERENCE + n_out + 1)
    dxc = np.empty(x.shape[0] - N_STATES)
    kin = cylinder_kinematics(x[:N_STATES], plant_vector_of(p))
    _loop(t, x, p, law, kin, sig, dxc, np.empty(_work_size(p)))
    return sig


@njit(cache=False)
def closed_loop_series(ts, X, p, law):
    """Plant outputs followed by the loop signals at every sample.

    One pass over the samples, writing into the output array; the scratch
    of the loop's routing is allocated once.

    Returns
    -------
    ndarray, shape (len(ts), N_OUTPUTS + 4 + n_outputs + 1)
        In Fortran order: each signal (column) is contiguous, so that the
        named series of a result are views of it, not copies.
    """
    pp = plant_vector_of(p)
    n_out = int(p[H_N_OUT])
    n_sig = N_REFERENCE + n_out + 1
    n_plant = plant_outputs(X[0, :N_STATES], pp).shape[0]
    out = np.empty((n_plant + n_sig, ts.shape[0])).T
    dxc = np.empty(X.shape[1] - N_STATES)
    work = np.empty(_work_size(p))
    for i in range(ts.shape[0]):
        xs = X[i, :N_STATES]
        kin = cylinder_kinematics(xs, pp)
        y = plant_outputs_at(xs, pp, kin)
        for j in range(n_plant):
            out[i, j] = y[j]
        _loop(ts[i], X[i], p, law, kin, out[i, n_plant:], dxc, work)
    return out


@njit
def rhs_held_plant(t, x, p):
    """The plant alone with its pump commands held in the last two entries of ``p``.

    ``x`` is the plant state; ``p`` a packed loop (:func:`pack_closed_loop`)
    with (u1, u2) appended (:func:`erectctl.simulation.cvode.with_held_inputs`):
    the plant between the samples of a sampled-data controller.
    """
    n = p.shape[0]
    return plant_rhs(t, x, p[n - 2], p[n - 1], disturbance_at(t, p), plant_vector_of(p))


@njit
def held_series(ts, X, p):
    """Plant outputs, the reference and d at every sample of a sampled-data run.

    Returns
    -------
    ndarray, shape (len(ts), N_OUTPUTS + 5): plant outputs, x1d .. dddx1d, d.
    """
    pp = plant_vector_of(p)
    n_plant = plant_outputs(X[0, :N_STATES], pp).shape[0]
    out = np.empty((ts.shape[0], n_plant + N_REFERENCE + 1))
    for i in range(ts.shape[0]):
        y = plant_outputs(X[i, :N_STATES], pp)
        ref = reference_at(ts[i], p)
        for j in range(n_plant):
            out[i, j] = y[j]
        for j in range(N_REFERENCE):
            out[i, n_plant + j] = ref[j]
        out[i, n_plant + N_REFERENCE] = disturbance_at(ts[i], p)
    return out
