"""The lumped uncertainty and the RISE gain condition of Eq. 53.

:func:`acceleration_residual` is the one place that computes what the
nominal model does not explain of the erection acceleration;
:func:`rise_bound_check` estimates the bounds of Eq. 53 from a closed-loop
run (:class:`RiseBoundCheck`, :func:`bound_estimates`).

Layer: analysis.  Imports the model, controllers and simulation layers.
"""

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .._jit import njit
from ..controllers.gains import (C_BETA, C_CENTRES, C_EPS_STAGE, C_K2, C_NN_N, C_NN_OFFSET,
                                 C_NN_SCALE, C_NN_WIDTH, C_NOMINAL)
from ..controllers.gainfile import GainSet, coerce_gains
from ..controllers.gains import Gains, PIDGains
from ..controllers.nn import (N_INPUT, network_input, network_input_rate, rbf_features,
                              rbf_features_rate)
from ..controllers.nominal import (nominal_acceleration, nominal_stop_force, nominal_thrust,
                                   resolve_models)
from ..errors import ParameterError
from ..model import packing as L
from ..model.dynamics import N_STATES, OUTPUT_NAMES, cylinder_offset, plant_rhs
from ..model.kinematics import cylinder_extension
from ..model.parameters import Parameters, resolve_parameters
from ..simulation.closed_loop import closed_loop_problem
from ..simulation.fused import signal_names
from .linear import MEAS_INDEX

__all__ = ["acceleration_residual", "residual_series", "run_states", "bound_estimates",
           "RiseBoundCheck", "rise_bound_check"]

_PZ1, _PF1, _PZ2, _PF2 = (int(i) for i in MEAS_INDEX[2:])


@njit
def acceleration_residual(t: float, x: np.ndarray, u1: float, u2: float, d: float,
                          v0_end: float, v0_base: float, pp: np.ndarray, pn: np.ndarray,
                          eps_stage: float) -> float:
    """What the nominal model does not explain of the erection acceleration [rad/s^2].

    ``theta_ddot`` of the true plant (:func:`erectctl.model.dynamics.plant_rhs`)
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
    x : ndarray, shape (24,)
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


def run_states(result, params=None, nominal=None):
    """(plant states (n, 22), controller states (n, m)) of a run, in their own order.

    The compiled engine stores the fused state (plant, then controller); the
    python-control engine's states are reordered by name.
    """
    from ..blocks import closed_loop
    from ..model.dynamics import STATE_NAMES
    params, nominal = resolve_models(params, nominal)
    X = np.asarray(result.states, dtype=float)
    if result.engine == "compiled":
        return X[:, :N_STATES], X[:, N_STATES:]
    sys_ = closed_loop(result.controller, result.case, params=params, nominal=nominal)
    idx = sys_.state_index
    plant = X[:, [idx[f"plant_{name}"] for name in STATE_NAMES]]
    ctrl = [label for label in sys_.state_labels if label.startswith("ctrl_")]
    return plant, X[:, [idx[label] for label in ctrl]]


def residual_series(result, params=None, nominal=None, *, gains=None, disturbance=True):
    """:func:`acceleration_residual` at every sample of a model-based run [rad/s^2].

    The lumped uncertainty in the controller's normalisation (the units of
    the network output); :func:`erectctl.reports.runs.lumped_uncertainty`
    multiplies it by Jbar0.

    Parameters
    ----------
    result : SimulationResult
        A run of RISE-NN-TAS, RISE-TAS or RFC-TAS.
    params, nominal : Parameters, optional
        Its true plant and nominal model (defaults as :func:`erectctl.simulate`).
    gains : Gains or GainSet, optional
        Its gains (for the smoothed stage switch).
    disturbance : bool
        Whether d(t) acted in the run.

    Raises
    ------
    ValueError
        For a PID-CC run (it has no nominal model of the dynamics).
    """
    if result.controller == "PID-CC":
        raise ValueError("the lumped uncertainty needs a model-based controller's run, "
                         "got PID-CC")
    params, nominal = resolve_models(params, nominal)
    gains = coerce_gains(result.controller, gains)
    plant, ctrl = run_states(result, params, nominal)
    pp, pn = params.packed(), nominal.packed()
    sig, t = result.signals, np.asarray(result.t, dtype=float)
    dist = params.disturbance
    d = dist.amplitude * np.sin(dist.omega * t) if disturbance else np.zeros_like(t)
    out = np.empty(t.shape)
    for i in range(t.size):
        x = np.ascontiguousarray(plant[i])
        out[i] = acceleration_residual(t[i], x, sig["u1"][i], sig["u2"][i], d[i], ctrl[i, 1],
                                       ctrl[i, 2], pp, pn, gains.eps_stage)
    return out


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
    scipy's LSODA on :func:`erectctl.simulation.fused.closed_loop_rhs`, from
    :func:`erectctl.rest_state` with zero controller state, the reference of
    the erection ``case`` shifted to start at the rest angle.

    Returns (t, X, series, problem, t_ref_end) with X of shape (n_states, n_samples)
    and series the columns of :func:`erectctl.simulation.fused.closed_loop_series`.
    """
    from scipy.integrate import solve_ivp


    prob = closed_loop_problem(kind, case, params=params, nominal=nominal,
                               gains=coerce_gains(kind, gains), disturbance=disturbance)
    traj, p, x0 = prob.traj, prob.p, prob.x0
    t_final = traj.duration + 1.0
    sol = solve_ivp(prob.rhs, (0.0, t_final), x0, method="LSODA", rtol=1e-7, atol=1e-9,
                    dense_output=True)
    if sol.status != 0:
        raise RuntimeError(f"closed-loop simulation of {kind} failed: {sol.message}")
    t = np.arange(0.0, t_final, dt)
    X = sol.sol(t)
    series = prob.functions.series(t, np.ascontiguousarray(X.T), p)
    return t, X, series, prob, traj.duration


def _savgol_derivative(y, dt, window):
    """First derivative of uniformly sampled ``y`` by a cubic Savitzky-Golay filter."""
    from scipy.signal import savgol_filter
    n = max(5, int(round(window / dt)) | 1)
    return savgol_filter(y, n, 3, deriv=1, delta=dt, mode="interp")


def bound_estimates(t: ArrayLike, n_d: ArrayLike, n_b: ArrayLike | None = None, *,
                    mask: ArrayLike | None = None,
                    window: float = 0.05) -> tuple[float, float, float, float]:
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
    ideal_weights: np.ndarray | None = None


def _first_time(t, cond):
    idx = np.flatnonzero(cond)
    return float(t[idx[0]]) if idx.size else math.nan


def rise_bound_check(controller: str = "RISE-NN-TAS", case: int = 1,
                     gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None, *,
                     params: Parameters | None = None, nominal: Parameters | None = None,
                     disturbance: bool = True, exclude: float = 2.0, window: float = 0.05,
                     dt: float = 1e-3) -> RiseBoundCheck:
    """Estimate sigma_1..sigma_4 from a closed-loop erection and test Eq. 53.

    The closed loop is simulated from rest along the reference of ``case``
    (scipy's LSODA on :func:`erectctl.simulation.fused.closed_loop_rhs`, in one helper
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
        The erection case of :class:`erectctl.controllers.trajectory.TrajectorySpec`.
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

    With the defaults (case 1, d(t) on) RISE-TAS gives sigma = (0.23, 0,
    0.23, 0) away from the impacts, so beta >= 0.26 would do and beta = 5
    meets Eq. 53 there; over the whole erection the impacts give
    sigma_1 = 5.95 rad/s^3 and sigma_3 = 553 rad/s^4, which would need
    beta >= 61.3: no constant beta of this size covers the impacts.  (On the
    earlier plant -- the ideal Eq. 15 valve, v0_min = 0.1 m/s, the planner on
    the true mass -- the same check gave sigma_1 = 8.13, sigma_3 = 547.3 and
    beta >= 62.9.)
    """
    params = resolve_parameters(params)
    if controller not in ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS"):
        raise ParameterError(f"rise_bound_check needs a model-based controller "
                             f"(RISE-NN-TAS, RISE-TAS, RFC-TAS), got {controller!r}")

    gains = coerce_gains(controller, gains)
    t, X, series, prob, t_ref = _closed_loop_run(controller, case, gains, params, nominal,
                                                 disturbance, dt)
    cp = prob.cp
    pp, pn = params.packed(), cp[C_NOMINAL:]
    n = int(cp[C_NN_N])
    geo = pn[L.MECH_L1:L.MECH_L6 + 1]
    cols = list(OUTPUT_NAMES) + list(signal_names(prob.controller))
    ref_at, i_u1, i_u2, i_d = (cols.index(s) for s in ("x1d", "u1", "u2", "d"))
    centres, width = cp[C_CENTRES:C_NOMINAL], cp[C_NN_WIDTH]
    offset = cp[C_NN_OFFSET:C_NN_OFFSET + N_INPUT]
    scale = cp[C_NN_SCALE:C_NN_SCALE + N_INPUT]
    delta = np.empty(t.size)
    H = np.zeros((t.size, n))
    Hd = np.zeros((t.size, n))
    for i in range(t.size):
        x = X[:, i]
        sig = series[i, ref_at:]
        delta[i] = acceleration_residual(t[i], x[:N_STATES], series[i, i_u1], series[i, i_u2],
                                         series[i, i_d], x[N_STATES + 1], x[N_STATES + 2], pp,
                                         pn, cp[C_EPS_STAGE])
        if n:
            chi = network_input(sig[0], sig[1], sig[2], offset, scale)
            chi_dot = network_input_rate(sig[1], sig[2], sig[3], scale)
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
