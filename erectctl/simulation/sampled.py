"""Sampled-data runs: a digital controller every T, the plant continuous in between.

At each sample instant t_k = k T (computed from the integer k: the clock
does not drift) the controller

1. reads its declared measurements through its sensors
   (:class:`erectctl.model.sensors.Sensors`: bias, white noise of the
   given standard deviation per reading, quantization); where no rate
   sensor is fitted, its ``theta_dot`` is the encoder's difference
   (theta_k - theta_{k-1}) / T through a first-order low-pass
   est_k = a est_{k-1} + (1 - a) raw_k, a = exp(-T / rate_filter);
2. evaluates its law with the reference at t_k and updates its state by
   forward Euler, xc_{k+1} = xc_k + T dxc_k (the law's own discretisation:
   as T -> 0 the run tends to the continuous loop);
3. holds its command (u1, u2) from t_k + tau until t_{k+1} + tau
   (zero-order hold with a computation delay 0 <= tau <= T; before the
   first command the pumps are at rest, u = 0).

Between those instants CVODE integrates the plant alone
(:func:`erectctl.simulation.fused.rhs_held_plant`) with the held commands in
slots of its parameter vector, stopping exactly at every switch
(``CVodeSetStopTime``) and carried across it without a restart: the state
is continuous there and only the right-hand side jumps, which CVODE's error
test meets by shorter steps (at most :data:`MAX_ERR_TEST_FAILS` failed tests
in one step), keeping its step size, order history and Jacobian (the last
Jacobian is handed back once after each jump of the commands).  With
0 < tau < T the sample instant is no switch: the state read there is CVODE's
interpolant.  Error of this scheme at the default rtol 1e-6
(``benchmarks/bench_sampled.py``, case 1, 1 kHz, tau = T/2, realistic
sensors, against the same run at rtol 1e-10): tracking and sync M_e within
1e-5 (relative) for PID-CC; for RISE-TAS within 2.1 % and 4.6 %, where the
rtol 1e-8..1e-12 references themselves spread by 1.3 % and 2.8 % (the
encoder's count through the rate estimate makes its loop a discontinuous
map, which amplifies any integration difference).  It costs PID-CC a quarter of the restarting
scheme's RHS evaluations; RISE-TAS, whose commands chatter, about the same.
An output time within :data:`TIME_TOLERANCE` (relative) of a
switch, where ``t_k + tau`` and the output grid round to neighbouring floats,
is recorded at the switch (CVODE cannot step across 1e-16 s).  The whole
loop runs in numba (:func:`sampled_loop`, specialised per law by the law
registry :mod:`erectctl.simulation.laws`), no Python
per sample.

Layer: simulation.
"""

import math
from dataclasses import dataclass

import numpy as np

from .._jit import njit
from ..errors import ParameterError
from ..model.dynamics import N_STATES
from ..model.sensors import N_MEASUREMENTS, Sensors, sensor_reading, true_measurements
from . import fused
from .cvcall import (cv_advance, cv_num_steps, cv_params, cv_reuse_jacobian,
                     cv_set_stop_time, cv_state, jac_into, rhs_into, sample_time, with_held_inputs)
from .cvode import CvodeSolver, register_callbacks
from .sundials import CV_TOO_MUCH_WORK

__all__ = ["SampledRun", "run_sampled", "check_sampling", "sampled_loop", "SAMPLE_TIME_MIN",
           "SAMPLE_TIME_MAX", "TIME_TOLERANCE", "MAX_ERR_TEST_FAILS"]

#: Bounds of the sample time [s].
SAMPLE_TIME_MIN = 1e-5
SAMPLE_TIME_MAX = 0.1
#: An output time closer than this times max(1, |t|) [s] to a hold switch is taken at it.
TIME_TOLERANCE = 1e-12
#: CVODE's limit of error test failures in one step (its default, 7, is too few to
#: shrink the step across a jump of the held commands at rtol below about 1e-8).
MAX_ERR_TEST_FAILS = 20
_THETA, _THETA_DOT = 0, 1


def check_sampling(sample_time_s, delay=0.0, sensors=None, *, engine="compiled", names=None):
    """Validate the sampling arguments of :func:`erectctl.simulate`.

    Returns (sample_time, delay, sensors) with the defaults filled in
    (ideal sensors with a rate sensor).  ``names`` maps ``"sample_time"``
    and ``"delay"`` to the names the messages use (the command line's
    ``--sample-time``, ``--delay``); default: the keyword arguments' own.

    Raises
    ------
    ParameterError
        Naming the argument and its bound.
    """
    names = {} if names is None else names
    st, dl = names.get("sample_time", "sample_time"), names.get("delay", "delay")
    if sample_time_s is None:
        if delay not in (0, 0.0, None):
            raise ParameterError(f"{dl} = {delay!r} needs a {st} (a continuous "
                                 f"controller has no computation delay)")
        if sensors is not None:
            raise ParameterError(f"sensors need a {st}: noise and quantization make "
                                 "the readings piecewise constant, which only a sampled "
                                 "controller has")
        return None, 0.0, None
    if engine != "compiled":
        raise ParameterError(f"{st} runs on engine='compiled' (the python-control "
                             f"blocks are continuous-time), got engine={engine!r}")
    T = _finite(st, sample_time_s)
    if not SAMPLE_TIME_MIN <= T <= SAMPLE_TIME_MAX:
        raise ParameterError(f"{st} = {T!r} s is outside [{SAMPLE_TIME_MIN:g}, "
                             f"{SAMPLE_TIME_MAX:g}] s")
    tau = _finite(dl, 0.0 if delay is None else delay)
    if not 0.0 <= tau <= T:
        raise ParameterError(f"{dl} = {tau!r} s is outside [0, {st} = {T:g}] s")
    sensors = Sensors() if sensors is None else sensors
    if not isinstance(sensors, Sensors):
        raise ParameterError(f"sensors must be an erectctl.Sensors, got "
                             f"{type(sensors).__name__}")
    return T, tau, sensors


def _finite(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer,
                                                         np.floating)):
        raise ParameterError(f"{name} = {value!r} must be a number [s]")
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f"{name} = {value!r} must be finite [s]")
    return value


@njit
def _read(full, r, sens, rate_sensor, a, T, k, state):
    """Sensor readings ``r`` of the true values ``full`` at sample ``k``.

    ``sens[i] = (noise_sd, bias, resolution)``; ``state = [theta_prev,
    rate_estimate]`` carries the encoder difference filter.
    """
    for i in range(N_MEASUREMENTS):
        if i == _THETA_DOT and not rate_sensor:
            continue
        noise = sens[i, 0] * np.random.standard_normal() if sens[i, 0] > 0.0 else 0.0
        r[i] = sensor_reading(full[i], sens[i, 1], noise, sens[i, 2])
    if not rate_sensor:
        raw = 0.0 if k == 0 else (r[_THETA] - state[0]) / T
        state[1] = a * state[1] + (1.0 - a) * raw
        state[0] = r[_THETA]
        r[_THETA_DOT] = state[1]


@njit
def _record(j, y, xc, yk, u, X, XC, Y, U):
    for i in range(y.shape[0]):
        X[j, i] = y[i]
    for i in range(xc.shape[0]):
        XC[j, i] = xc[i]
    for i in range(yk.shape[0]):
        Y[j, i] = yk[i]
    U[j, 0], U[j, 1] = u[0], u[1]


@njit
def _segment(h, a_t, b_t, stop, u, t_out, j, xc_k, yk, X, XC, Y, U, max_steps):
    """Integrate the plant over [a_t, b_t) with the commands ``u`` held.

    CVODE goes on from where it is, with its step size, order and Jacobian
    (no restart: the state is continuous at ``a_t``, only the right-hand
    side jumps there, which the error test meets by shorter steps).  It
    never steps past ``stop`` (the next switch of the commands, ``b_t`` or
    later), records every output time in [a_t, b_t) and ends with the state
    at ``b_t``: stopped there if ``stop == b_t``, else interpolated.  An
    output time within :data:`TIME_TOLERANCE` of ``a_t`` is recorded at
    ``a_t``.  Returns (flag, next output row).
    """
    y = cv_state(h)
    ph = cv_params(h)
    nh = ph.shape[0]
    if ph[nh - 2] != u[0] or ph[nh - 1] != u[1]:
        ph[nh - 2], ph[nh - 1] = u[0], u[1]
        cv_reuse_jacobian(h)
    m = t_out.shape[0]
    while j < m and t_out[j] < b_t:
        if t_out[j] - a_t > TIME_TOLERANCE * max(1.0, abs(a_t)):
            if max_steps - cv_num_steps(h) <= 0:
                return CV_TOO_MUCH_WORK, j
            cv_set_stop_time(h, stop)
            flag = cv_advance(h, t_out[j])
            if flag < 0:
                return flag, j
        _record(j, y, xc_k, yk, u, X, XC, Y, U)
        j += 1
    cv_set_stop_time(h, stop)
    flag = cv_advance(h, b_t)
    return (flag if flag < 0 else 0), j


@njit(cache=False)  # takes the law as an argument: see the note in fused.py
def sampled_loop(h, law, p, xc0, T, tau, n_samples, t_out, X, XC, Y, U, sens, rate_sensor,
                 a, seed, max_steps):
    """The sampled-data loop (module docstring); fills the rows of the output grid.

    ``h`` is the handle of a solver of :func:`erectctl.simulation.fused.rhs_held_plant`;
    ``p`` the packed loop without the held slots (for the law's inputs);
    the solver's own ``cv_params(h)`` ends with the two held commands.
    Returns (flag, rows filled, samples done).  The law registry
    (:mod:`erectctl.simulation.laws`) specialises it for each law, as
    ``loop(h, p, xc0, T, tau, n_samples, t_out, X, XC, Y, U, sens,
    rate_sensor, a, seed, max_steps)``.
    """
    np.random.seed(seed)
    y = cv_state(h)
    pp = fused.plant_vector_of(p)
    cp = fused.controller_vector_of(p)
    idx = fused.measurement_index_of(p)
    xc = xc0.copy()
    xc_k = xc0.copy()
    yk = np.zeros(Y.shape[1])
    dxc = np.empty(xc.shape[0])
    full = np.empty(N_MEASUREMENTS)
    r = np.empty(N_MEASUREMENTS)
    meas = np.empty(idx.shape[0])
    filt = np.zeros(2)
    held = np.zeros(2)            # the pumps at rest before the first command
    new = np.zeros(2)
    j = 0
    for k in range(n_samples):
        tk = sample_time(0.0, T, k)
        t_next = sample_time(0.0, T, k + 1)
        true_measurements(y, pp, full)
        _read(full, r, sens, rate_sensor, a, T, k, filt)
        for i in range(idx.shape[0]):
            meas[i] = r[idx[i]]
        for i in range(xc.shape[0]):
            xc_k[i] = xc[i]
        law(tk, xc_k, fused.reference_at(tk, p), meas, cp, yk, dxc)
        for i in range(xc.shape[0]):
            xc[i] = xc_k[i] + T * dxc[i]
        new[0], new[1] = yk[0], yk[1]
        if tau == 0.0:
            flag, j = _segment(h, tk, t_next, t_next, new, t_out, j, xc_k, yk, X, XC, Y, U,
                               max_steps)
            held[0], held[1] = new[0], new[1]
        elif tau < T:             # switch at t_k + tau only: t_k+1 is read by interpolation
            flag, j = _segment(h, tk, tk + tau, tk + tau, held, t_out, j, xc_k, yk, X, XC,
                               Y, U, max_steps)
            if flag < 0:
                return flag, j, k
            flag, j = _segment(h, tk + tau, t_next, t_next + tau, new, t_out, j, xc_k, yk,
                               X, XC, Y, U, max_steps)
            held[0], held[1] = new[0], new[1]
        else:                     # tau = T: the command acts from t_k+1 on
            flag, j = _segment(h, tk, t_next, t_next, held, t_out, j, xc_k, yk, X, XC, Y,
                               U, max_steps)
            held[0], held[1] = new[0], new[1]
        if flag < 0:
            return flag, j, k
    t_end = sample_time(0.0, T, n_samples)
    while j < t_out.shape[0] and t_out[j] <= t_end:
        _record(j, y, xc, yk, held, X, XC, Y, U)
        j += 1
    return 0, j, n_samples


# the plant between samples: its CVODE callbacks at module level, cached on disk

def _rhs_c_held_plant(t, y, ydot, ud):
    return rhs_into(fused.rhs_held_plant, t, y, ydot, ud)


def _jac_c_held_plant(t, y, fy, jac, ud, tmp1, tmp2, tmp3):
    return jac_into(fused.rhs_held_plant, t, y, fy, jac, ud)


register_callbacks(fused.rhs_held_plant, _rhs_c_held_plant, _jac_c_held_plant)


@dataclass(frozen=True, eq=False)
class SampledRun:
    """What :func:`run_sampled` returns to :func:`erectctl.simulate`.

    Attributes: ``t`` (the output grid reached), ``X`` plant states, ``XC``
    controller states (those the last sample used), ``Y`` the controller's
    outputs of the last sample, ``U`` the commands acting on the plant (the
    held ones), ``flag`` CVODE's, ``samples`` done, ``stats`` of the solver.
    """

    t: np.ndarray
    X: np.ndarray
    XC: np.ndarray
    Y: np.ndarray
    U: np.ndarray
    flag: int
    samples: int
    stats: dict


def run_sampled(prob, t_out, *, sample_time_s, delay, sensors, rtol, atol_plant,
                max_steps=5_000_000):
    """Run the loop of ``prob`` (:func:`erectctl.simulation.closed_loop.closed_loop_problem`)
    sampled every ``sample_time_s`` [s] with computation delay ``delay`` [s].

    Parameters
    ----------
    prob : ClosedLoopProblem
        Its ``functions.sampled`` is the law's specialisation of :func:`sampled_loop`.
    t_out : ndarray
        Output grid [s], from 0.
    sample_time_s, delay : float
        T and tau [s] (validated by :func:`check_sampling`).
    sensors : Sensors
    rtol : float
        Relative tolerance of CVODE.
    atol_plant : ndarray
        Absolute tolerances of the plant states.
    max_steps : int
        CVODE's step budget for the whole run.

    Returns
    -------
    SampledRun
    """
    ctrl = prob.controller
    T, tau = float(sample_time_s), float(delay)
    n_samples = int(math.ceil(t_out[-1] / T - 1e-9))
    ph, _slot = with_held_inputs(prob.p, [0.0, 0.0])
    x0 = prob.x0[:N_STATES].copy()
    m = t_out.shape[0]
    X = np.full((m, N_STATES), np.nan)
    XC = np.full((m, ctrl.n_states), np.nan)
    Y = np.full((m, ctrl.n_outputs), np.nan)
    U = np.full((m, 2), np.nan)
    sens = sensors.packed()
    a = math.exp(-T / sensors.rate_filter) if sensors.rate_filter > 0.0 else 0.0
    loop = prob.functions.sampled
    with CvodeSolver(fused.rhs_held_plant, N_STATES, jac="fd") as solver:
        solver.start(0.0, x0, ph, rtol=rtol, atol=atol_plant, max_steps=max_steps,
                     max_err_test_fails=MAX_ERR_TEST_FAILS)
        flag, rows, samples = loop(solver.handle, np.ascontiguousarray(prob.p),
                                   np.array(ctrl.x0), T, tau, n_samples,
                                   np.ascontiguousarray(t_out), X, XC, Y, U, sens,
                                   sensors.rate_sensor, a, int(sensors.seed), int(max_steps))
        solver.check_callbacks()
        stats = solver.stats()
    return SampledRun(t_out[:rows], X[:rows], XC[:rows], Y[:rows], U[:rows], int(flag),
                      int(samples), stats)
