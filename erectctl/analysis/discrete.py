"""Linear models and margins of the sampled-data loop: a digital controller at sample time T.

The digital controller of ``simulate(..., sample_time=T, delay=tau)`` reads
its measurements at t_k = k T, evaluates its law with the reference held,
steps its states by forward Euler, xc_{k+1} = xc_k + T dxc_k, and its command
y_k = (u1, u2) drives the plant from t_k + tau to t_{k+1} + tau (zero-order
hold with a computation delay 0 <= tau <= T).  Without a rate sensor its
``theta_dot`` is the encoder's filtered difference.  Its linear model at a
hold:

1. the plant P, from u = (u1, u2) to the controller's declared measurements,
   and the controller K, from the measurements to (u1_ctrl, u2_ctrl) with
   its linear states, linearized *separately* (:func:`linearize_parts`;
   wired back, K P is the continuous loop of
   :func:`erectctl.analysis.linearize`);
2. P sampled exactly with the zero-order hold and the input delay tau
   (:func:`sample_with_delay`, the modified z-transform), K by forward Euler
   (:func:`control.sample_system` with ``"euler"``), the rate estimate
   between P's theta and K's theta_dot (:func:`rate_estimate`), the three
   wired into the discrete loop broken at the plant input
   (:func:`discretize_loop`, :func:`sampled_loop`);
3. its margins on the unit circle up to the Nyquist frequency pi / T
   (:func:`discrete_margins`, :func:`discrete_margins_table`,
   :func:`loop_margins`) and the sample time at which the closed loop loses
   stability (:func:`stability_limit`).

Sensor noise, bias and quantization do not enter a linear model (they are
not linear in the signal: a bias shifts the hold, noise is an input, the
quantizer has no slope); only the rate estimate, a linear filter, does.

Loop broken at the plant input, one sample period::

    v_k (plant input)  --> ZOH, delay tau --> plant P --> sample at t_k --> y_k
    u_ctrl_k <-- controller K (Euler) <-- [rate estimate on theta] <-- y_k

Closing the loop is v_k = u_ctrl_k (positive unit feedback), as in
:func:`erectctl.analysis.linearize`; the negative-feedback loop transfer
function is L(z) = -G(z).  G has no feedthrough: the controller reads y_k
before its command of step k reaches the plant.

Layer: analysis.  Imports the model, controllers and simulation layers and
the other analysis modules.
"""

import math
from dataclasses import dataclass

import numpy as np

from .._lazy import control
from .._validate import check_real
from ..errors import ParameterError
from ..model.sensors import MEASUREMENT_NAMES, N_MEASUREMENTS, Sensors, true_measurements
from ..simulation.sampled import SAMPLE_TIME_MAX, SAMPLE_TIME_MIN
from .frequency import (LOOPS, _close, _effective_integrators, _loops, _margin_row, _mimo_disk,
                        _name, _siso_margins)
from .linear import (_checked_hold, _check_left_out, _held_controller, _jacobian, _Linear,
                     _plant_linear, _system_name)
from .operating import (_INPUT_SCALE, _OUTPUT_SCALE, _REDUCED, _REL_STEP, DEFAULT_ANGLES_DEG,
                        _scales)

__all__ = ["LoopParts", "linearize_parts", "sample_with_delay", "rate_estimate",
           "discretize_loop", "sampled_loop", "loop_margins", "discrete_margins",
           "discrete_margins_table", "stability_limit", "measurement_noise"]

#: Points per decade of the default frequency grid of the discrete margins.
_PER_DECADE = 100
#: Lowest frequency of the default grid [rad/s] (as the continuous margins').
_OMEGA_LO = 1e-4


# ---------------------------------------------------------------------------
# Arguments
# ---------------------------------------------------------------------------

def _check_sampling(sample_time, delay):
    """T and tau checked against the bounds of the sampled runs (``simulate``)."""
    T = check_real("sample_time", sample_time, SAMPLE_TIME_MIN, SAMPLE_TIME_MAX, unit="s")
    tau = check_real("delay", delay, 0.0, T, unit="s")
    return T, tau


def _check_sensors(sensors):
    if sensors is None:
        return Sensors()
    if not isinstance(sensors, Sensors):
        raise ParameterError(f"sensors must be an erectctl.Sensors or None, got "
                             f"{type(sensors).__name__}")
    return sensors


def _filter_pole(sample_time, rate_filter):
    """a = exp(-T / rate_filter) of the rate estimate's low-pass (0 for rate_filter = 0)."""
    return 0.0 if rate_filter == 0.0 else math.exp(-sample_time / rate_filter)


# ---------------------------------------------------------------------------
# 1. Plant and controller, separately
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class LoopParts:
    """The plant and the controller of a loop, linearized separately at one hold.

    Attributes
    ----------
    plant : control.StateSpace
        From u1, u2 [V] to the controller's declared measurements (SI units,
        :data:`erectctl.MEASUREMENT_NAMES`; and theta, last, if the
        controller reads theta_dot but not theta: a rate estimate
        differentiates it), the 14 states of
        :data:`~erectctl.analysis.REDUCED_STATE_NAMES`; no feedthrough (the
        sensors read states).
    controller : control.StateSpace
        From the declared measurements to u1_ctrl, u2_ctrl [V], the
        controller's linear states, reference held at the hold.
    angle_deg : float
        Erection angle of the hold [deg].
    u_hold, u_ctrl_at_hold : tuple of float
        The plant's hold commands and the controller's output there [V].
    """

    plant: object
    controller: object
    angle_deg: float
    u_hold: tuple
    u_ctrl_at_hold: tuple


def _measurement_linear(op, measurements):
    """Plant from (u1, u2) to ``measurements`` at the hold (no feedthrough)."""
    plant = _plant_linear(op)
    p = op.params.packed()
    base = np.array(op.x)
    xs = plant.x_scale
    index = np.array([MEASUREMENT_NAMES.index(m) for m in measurements], dtype=int)
    full = np.empty(N_MEASUREMENTS)

    def out(z):
        x = base.copy()
        x[_REDUCED] = z
        true_measurements(x, p, full)
        return full[index].copy()

    C = _jacobian(out, base[_REDUCED], _REL_STEP * xs)
    return _Linear(A=plant.A, B=plant.B[:, :2], C=C, D=np.zeros((index.size, 2)),
                   states=plant.states, inputs=("u1", "u2"), outputs=tuple(measurements),
                   x_scale=xs, u_scale=plant.u_scale[:2],
                   y_scale=_scales(measurements, _OUTPUT_SCALE), op=op)


def _controller_linear(op, ctrl):
    """Controller from its measurements to (u1_ctrl, u2_ctrl), reference held."""
    m = ctrl.keep.size
    q = len(ctrl.measurements)
    ms = _scales(ctrl.measurements, _OUTPUT_SCALE)
    _check_left_out(op, ctrl, np.array(op.x), ctrl.xc0)
    z0 = np.concatenate([ctrl.xc0[ctrl.keep], ctrl.meas0])

    def split(z):
        xc = ctrl.xc0.copy()
        xc[ctrl.keep] = z[:m]
        return xc, z[m:]

    def rhs(z):
        return ctrl.law(*split(z))[1][ctrl.keep]

    def out(z):
        return ctrl.law(*split(z))[0]

    steps = _REL_STEP * np.concatenate([ctrl.scales, ms])
    jf = _jacobian(rhs, z0, steps)
    jg = _jacobian(out, z0, steps)
    return _Linear(A=jf[:, :m].reshape(m, m), B=jf[:, m:].reshape(m, q),
                   C=jg[:, :m].reshape(2, m), D=jg[:, m:].reshape(2, q), states=ctrl.names,
                   inputs=tuple(ctrl.measurements), outputs=("u1_ctrl", "u2_ctrl"),
                   x_scale=ctrl.scales, u_scale=ms,
                   y_scale=_scales(("u1_ctrl", "u2_ctrl"), _OUTPUT_SCALE), op=op,
                   u_ctrl=out(z0), xc=ctrl.xc0.copy())


def _parts(theta0, controller, params, gains, nominal, weights):
    if controller is None:
        raise ParameterError("a loop needs a controller: the plant alone has no loop")
    op = _checked_hold(theta0, controller, params, nominal)
    ctrl = _held_controller(controller, op, gains, nominal, weights)
    outputs = tuple(ctrl.measurements)
    if "theta_dot" in outputs and "theta" not in outputs:
        outputs += ("theta",)                 # what a rate estimate differentiates
    return _measurement_linear(op, outputs), _controller_linear(op, ctrl)


def linearize_parts(theta0, controller, params=None, *, gains=None, nominal=None,
                    weights=None):
    """The plant and the controller of a loop, linearized separately at a hold.

    The Jacobians are those of :func:`erectctl.analysis.linearize` (the same
    scaled central differences, the same hold and controller state), split
    at the measurements: P from u to what the controller reads, K from what
    it reads to its commands.  Their series connection K P is the loop
    ``linearize(theta0, controller)`` (a test).

    Parameters
    ----------
    theta0 : float
        Erection angle of the hold [rad].
    controller : str or Controller
    params, gains, nominal, weights
        As in :func:`erectctl.analysis.linearize`.

    Returns
    -------
    LoopParts

    Examples
    --------
    >>> import numpy as np
    >>> parts = linearize_parts(np.radians(30.0), "PID-CC")
    >>> parts.plant.output_labels
    ['theta', 'theta_dot', 'xp1', 'xp2']
    >>> parts.controller.input_labels == parts.plant.output_labels
    True
    """
    P, K = _parts(theta0, controller, params, gains, nominal, weights)
    deg = math.degrees(P.op.theta0)
    return LoopParts(plant=P.statespace(name=_system_name(f"plant to measurements at "
                                                          f"{deg:.6g} deg")),
                     controller=K.statespace(name=_system_name(f"{_name(controller)} at "
                                                               f"{deg:.6g} deg")),
                     angle_deg=deg, u_hold=tuple(float(v) for v in P.op.u),
                     u_ctrl_at_hold=tuple(float(v) for v in K.u_ctrl))


# ---------------------------------------------------------------------------
# 2. Discretisation
# ---------------------------------------------------------------------------

def _zoh_delay(A, B, T, tau):
    """Phi, Gamma0, Gamma1 of x_{k+1} = Phi x_k + Gamma0 u_k + Gamma1 u_{k-1}.

    u_k acts on [t_k + tau, t_{k+1} + tau): Gamma0 = int_0^{T-tau} e^{As} ds B,
    Gamma1 = e^{A(T-tau)} int_0^tau e^{As} ds B, both from the exponential of
    the block matrix [[A, B], [0, 0]] (scipy's expm).
    """
    from scipy.linalg import expm

    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E1 = expm(M * (T - tau))
    if tau == 0.0:
        return E1[:n, :n], E1[:n, n:], np.zeros((n, m))
    E2 = expm(M * tau)
    return E1[:n, :n] @ E2[:n, :n], E1[:n, n:], E1[:n, :n] @ E2[:n, n:]


def sample_with_delay(sys, sample_time, delay=0.0, *, name=None):
    """A continuous system sampled with a zero-order hold and an input delay.

    The input sequence v_k is held from t_k + tau to t_{k+1} + tau, and the
    output is sampled at t_k.  Exact (the modified z-transform) for any
    0 <= tau <= T: with tau > 0 the state is augmented with the previous
    input,

        x_{k+1} = Phi x_k + Gamma1 v_{k-1} + Gamma0 v_k,
        y_k     = C x_k + D v_{k-1},

    Phi = e^{AT}, Gamma0 = int_0^{T-tau} e^{As} ds B,
    Gamma1 = e^{A(T-tau)} int_0^tau e^{As} ds B.  At tau = 0 it is
    ``control.sample_system(sys, T, "zoh")``; at tau = T a one-sample delay
    of it.

    Parameters
    ----------
    sys : control.StateSpace
        Continuous-time system.
    sample_time : float
        T [s], within the bounds of the sampled runs
        (:data:`erectctl.simulation.sampled.SAMPLE_TIME_MIN` .. ``SAMPLE_TIME_MAX``).
    delay : float
        tau [s], in [0, T].
    name : str, optional

    Returns
    -------
    control.StateSpace
        dt = T; states those of ``sys`` then ``<input>_prev`` (tau > 0).
    """
    T, tau = _check_sampling(sample_time, delay)
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
    Phi, G0, G1 = _zoh_delay(A, B, T, tau)
    states, inputs = list(sys.state_labels), list(sys.input_labels)
    if tau == 0.0:
        Ad, Bd, Cd, Dd = Phi, G0, C, D
    else:
        n, m = B.shape
        Ad = np.block([[Phi, G1], [np.zeros((m, n)), np.zeros((m, m))]])
        Bd = np.vstack([G0, np.eye(m)])
        Cd = np.hstack([C, D])
        Dd = np.zeros_like(D)
        states = states + [f"{u}_prev" for u in inputs]
    return control.ss(Ad, Bd, Cd, Dd, T, states=states, inputs=inputs,
                      outputs=list(sys.output_labels), name=name)


def _rate_matrices(T, rate_filter, gain=1.0):
    """The rate estimate as (A, B, C, D) from theta to theta_dot_est, states (theta_prev, est).

    est_k = a est_{k-1} + c (theta_k - theta_{k-1}), c = (1 - a) / T;
    ``gain`` multiplies c (the ratio of the theta and theta_dot scales).
    """
    a = _filter_pole(T, rate_filter)
    c = gain * (1.0 - a) / T
    A = np.array([[0.0, 0.0], [-c, a]])
    B = np.array([[1.0], [c]])
    C = np.array([[-c, a]])
    D = np.array([[c]])
    return A, B, C, D


def rate_estimate(sample_time, rate_filter):
    """The encoder's filtered difference, the rate a controller gets without a rate sensor.

    raw_k = (theta_k - theta_{k-1}) / T, est_k = a est_{k-1} + (1 - a) raw_k,
    a = exp(-T / rate_filter) (a = 0 for rate_filter = 0): the transfer
    function (1 - a)/T (1 - z^-1) / (1 - a z^-1) from theta to theta_dot,
    which tends to s / (1 + rate_filter s) as T -> 0.

    Parameters
    ----------
    sample_time : float
        T [s].
    rate_filter : float
        Time constant of the low-pass [s], >= 0.

    Returns
    -------
    control.StateSpace
        Input ``theta`` [rad], output ``theta_dot`` [rad/s], states
        ``theta_prev`` [rad] and ``theta_dot_est`` [rad/s] (the previous
        sample and estimate), dt = T.
    """
    T, _tau = _check_sampling(sample_time, 0.0)
    rate_filter = check_real("rate_filter", rate_filter, 0.0, math.inf, hi_open=True, unit="s")
    A, B, C, D = _rate_matrices(T, rate_filter)
    return control.ss(A, B, C, D, T, states=["theta_prev", "theta_dot_est"],
                      inputs=["theta"], outputs=["theta_dot"], name="rate estimate")


@dataclass(frozen=True, eq=False)
class _Sampled:
    """The discrete loop broken at the plant input, in scaled states, and its scales."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple
    x_scale: np.ndarray
    T: float
    channels: tuple = ()
    Bn: np.ndarray = None
    Dn: np.ndarray = None
    channel_scale: np.ndarray = None

    def statespace(self, name=None):
        xs = self.x_scale
        A = self.A * xs[:, None] / xs[None, :]
        return control.ss(A, self.B * xs[:, None], self.C / xs[None, :], self.D, self.T,
                          states=list(self.states), inputs=["u1", "u2"],
                          outputs=["u1_ctrl", "u2_ctrl"], name=name)


def _assemble(P, K, T, tau, rate_filter):
    """The discrete loop of plant P and controller K, both (A, B, C, D, ...) in scaled form.

    ``P``: (A, B, C, x_scale, states, outputs, y_scale) from u to the
    measurements (C for all of :data:`MEASUREMENT_NAMES` it has, scaled by
    y_scale); ``K``: (A, B, C, D, x_scale, states, inputs, input scales) from
    the scaled measurements (``inputs``) to the commands.  ``rate_filter`` None: K's
    theta_dot is P's theta_dot; a number: the rate estimate on P's theta.
    """
    Ap, Bp, Cp, xsp, sp, yp, ysp = P
    Ak, Bk, Ck, Dk, xsk, sk, ik, isk = K
    n, m = Bp.shape
    Phi, G0, G1 = _zoh_delay(Ap, Bp, T, tau)
    if tau > 0.0:
        Aa = np.block([[Phi, G1], [np.zeros((m, n)), np.zeros((m, m))]])
        Ba = np.vstack([G0, np.eye(m)])
        Ca = np.hstack([Cp, np.zeros((Cp.shape[0], m))])
        sa = tuple(sp) + ("u1_prev", "u2_prev")
        xsa = np.concatenate([xsp, _scales(("u1", "u2"), _INPUT_SCALE)])
    else:
        Aa, Ba, Ca, sa, xsa = Phi, G0, Cp, tuple(sp), np.asarray(xsp)
    na = Aa.shape[0]
    row = {name: Ca[i] for i, name in enumerate(yp)}
    estimate = rate_filter is not None and "theta_dot" in ik
    if estimate:
        if "theta" not in row:
            raise ParameterError("the rate estimate needs the plant's theta output")
        s_th, s_td = ysp[list(yp).index("theta")], isk[list(ik).index("theta_dot")]
        Af, Bf, Cf, Df = _rate_matrices(T, rate_filter, gain=s_th / s_td)
        nf, sf, xsf = 2, ("theta_prev", "theta_dot_est"), np.array([s_th, s_td])
    else:
        Af, Bf, Cf, Df = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1))
        nf, sf, xsf = 0, (), np.zeros(0)
    q = len(ik)
    # The readings: what the sensors deliver (theta feeds the rate estimate).
    channels = [n for n in ik if not (estimate and n == "theta_dot")]
    if estimate and "theta" not in channels:
        channels.append("theta")
    Mx, Mf = np.zeros((q, na)), np.zeros((q, nf))
    Nm, Nf = np.zeros((q, len(channels))), np.zeros((nf, len(channels)))
    for i, name in enumerate(ik):
        if estimate and name == "theta_dot":
            Mx[i] = Df[0, 0] * row["theta"]
            Mf[i] = Cf[0]
            Nm[i, channels.index("theta")] = Df[0, 0]
        else:
            if name not in row:
                raise ParameterError(f"the controller reads {name!r}, which the plant model "
                                     f"does not output")
            Mx[i] = row[name]
            Nm[i, channels.index(name)] = 1.0
    if estimate:
        Nf[:, channels.index("theta")] = Bf[:, 0]
    nk = Ak.shape[0]
    Akd, Bkd = np.eye(nk) + T * Ak, T * Bk          # forward Euler
    A = np.block([
        [Aa, np.zeros((na, nf)), np.zeros((na, nk))],
        [Bf @ row["theta"][None, :] if estimate else np.zeros((nf, na)), Af,
         np.zeros((nf, nk))],
        [Bkd @ Mx, Bkd @ Mf, Akd]])
    B = np.vstack([Ba, np.zeros((nf + nk, m))])
    C = np.hstack([Dk @ Mx, Dk @ Mf, Ck])
    yscale = dict(zip(yp, ysp))
    return _Sampled(A=A, B=B, C=C, D=np.zeros((Ck.shape[0], m)),
                    states=sa + sf + tuple(sk), x_scale=np.concatenate([xsa, xsf, xsk]), T=T,
                    channels=tuple(channels),
                    Bn=np.vstack([np.zeros((na, len(channels))), Nf, Bkd @ Nm]), Dn=Dk @ Nm,
                    channel_scale=np.array([yscale[c] for c in channels]))


def discretize_loop(plant, controller, sample_time, delay=0.0, rate_filter=None, *,
                    name=None):
    """The discrete loop of a continuous plant and controller, broken at the plant input.

    The plant is sampled with the zero-order hold and the input delay
    (:func:`sample_with_delay`), the controller by forward Euler
    (x_{k+1} = (I + T A) x_k + T B y_k, :func:`control.sample_system` with
    ``"euler"``), and the controller's inputs are wired to the plant's
    outputs of the same name, except ``theta_dot`` when ``rate_filter`` is
    given: then it is :func:`rate_estimate` on the plant's ``theta``.

    Parameters
    ----------
    plant : control.StateSpace
        Continuous, from the commands (two inputs) to named measurements; no
        feedthrough.
    controller : control.StateSpace
        Continuous, from measurements (named as the plant's outputs) to the
        two commands.
    sample_time : float
        T [s].
    delay : float
        Computation delay tau [s], in [0, T].
    rate_filter : float or None
        None: the controller's theta_dot is the plant's (a rate sensor).  A
        time constant [s]: the rate estimate with that low-pass.
    name : str, optional

    Returns
    -------
    control.StateSpace
        dt = T, inputs ``u1``, ``u2`` (the plant input), outputs ``u1_ctrl``,
        ``u2_ctrl``; states the plant's, ``u1_prev``, ``u2_prev`` (tau > 0),
        ``theta_prev``, ``theta_dot_est`` (rate estimate), the controller's.
        Closing the loop is u = u_ctrl (positive feedback).

    Raises
    ------
    ParameterError
        For a plant with feedthrough, a controller input the plant does not
        output, or sizes that do not fit.
    """
    T, tau = _check_sampling(sample_time, delay)
    if rate_filter is not None:
        rate_filter = check_real("rate_filter", rate_filter, 0.0, math.inf, hi_open=True,
                                 unit="s")
    for what, sys in (("plant", plant), ("controller", controller)):
        if not sys.isctime():                  # dt = 0, or None for a static gain
            raise ParameterError(f"the {what} must be a continuous-time system, got dt = "
                                 f"{sys.dt}")
    Dp = np.asarray(plant.D, dtype=float)
    if np.any(Dp != 0.0):
        raise ParameterError("the plant must have no feedthrough (its measurements read "
                             "states)")
    if plant.ninputs != controller.noutputs:
        raise ParameterError(f"the plant has {plant.ninputs} inputs and the controller "
                             f"{controller.noutputs} outputs")
    P = (np.asarray(plant.A, float), np.asarray(plant.B, float), np.asarray(plant.C, float),
         np.ones(plant.nstates), tuple(plant.state_labels), tuple(plant.output_labels),
         np.ones(plant.noutputs))
    K = (np.asarray(controller.A, float).reshape(controller.nstates, controller.nstates),
         np.asarray(controller.B, float).reshape(controller.nstates, controller.ninputs),
         np.asarray(controller.C, float).reshape(controller.noutputs, controller.nstates),
         np.asarray(controller.D, float), np.ones(controller.nstates),
         tuple(controller.state_labels), tuple(controller.input_labels),
         np.ones(controller.ninputs))
    loop = _assemble(P, K, T, tau, rate_filter)
    st = control.ss(loop.A, loop.B, loop.C, loop.D, T, states=list(loop.states),
                    inputs=list(plant.input_labels),
                    outputs=list(controller.output_labels), name=name)
    return st


def _rate_filter_of(sensors):
    return None if sensors.rate_sensor else sensors.rate_filter


def _sampled_from(P, K, T, tau, sensors, reduce):
    """The scaled discrete loop of the linear parts P, K (_Linear)."""
    if reduce:
        Ak, Bk, Ck, Dk, xsk, sk = _effective_integrators(K)
    else:
        Ak, Bk, Ck, Dk, xsk, sk = K.A, K.B, K.C, K.D, K.x_scale, list(K.states)
    ysp, ms = P.y_scale, K.u_scale
    Ps = (P.A * P.x_scale[None, :] / P.x_scale[:, None], P.B / P.x_scale[:, None],
          P.C * P.x_scale[None, :] / ysp[:, None], P.x_scale, P.states, P.outputs, ysp)
    Ks = (Ak * xsk[None, :] / xsk[:, None], Bk * ms[None, :] / xsk[:, None],
          Ck * xsk[None, :], Dk * ms[None, :], xsk, tuple(sk), K.inputs, ms)
    return _assemble(Ps, Ks, T, tau, _rate_filter_of(sensors))


def sampled_loop(theta0, controller, sample_time, delay=0.0, sensors=None, params=None, *,
                 gains=None, nominal=None, weights=None):
    """The sampled-data loop at the hold of ``theta0``, broken at the plant input.

    :func:`linearize_parts` discretized by :func:`discretize_loop`: the
    plant with the zero-order hold and the delay, the controller by forward
    Euler, and, when ``sensors`` has no rate sensor and the controller reads
    theta_dot, the rate estimate with ``sensors.rate_filter``.

    Parameters
    ----------
    theta0 : float
        Erection angle of the hold [rad].
    controller : str or Controller
    sample_time : float
        T [s], within the bounds of the sampled runs
        (:data:`erectctl.simulation.sampled.SAMPLE_TIME_MIN` .. ``SAMPLE_TIME_MAX``).
    delay : float
        Computation delay tau [s], in [0, T].
    sensors : Sensors, optional
        Default: ideal sensors with a rate sensor.  Only whether a rate
        sensor is fitted and ``rate_filter`` enter the linear model.
    params, gains, nominal, weights
        As in :func:`erectctl.analysis.linearize`.

    Returns
    -------
    control.StateSpace
        dt = T; inputs u1, u2 [V] (plant input); outputs u1_ctrl, u2_ctrl
        [V]; states the 14 plant states, u1_prev, u2_prev (tau > 0),
        theta_prev, theta_dot_est (rate estimate), the controller's (SI
        units, deviations from the hold).  Closing the loop is u = u_ctrl.

    Examples
    --------
    >>> import numpy as np
    >>> G = sampled_loop(np.radians(30.0), "RISE-TAS", 1e-3, delay=0.5e-3)
    >>> G.dt, G.nstates
    (0.001, 17)
    """
    T, tau = _check_sampling(sample_time, delay)
    sensors = _check_sensors(sensors)
    P, K = _parts(theta0, controller, params, gains, nominal, weights)
    loop = _sampled_from(P, K, T, tau, sensors, reduce=False)
    return loop.statespace(name=_system_name(f"{_name(controller)} sampled loop at "
                                             f"{math.degrees(P.op.theta0):.6g} deg, "
                                             f"T = {T * 1e3:.6g} ms"))


# ---------------------------------------------------------------------------
# 3. Margins
# ---------------------------------------------------------------------------

def _omega(T, omega):
    """The frequency grid [rad/s] up to the Nyquist frequency pi / T (included)."""
    nyq = math.pi / T
    if omega is None:
        decades = math.log10(nyq / _OMEGA_LO)
        omega = np.logspace(math.log10(_OMEGA_LO), math.log10(nyq),
                            max(int(round(_PER_DECADE * decades)) + 1, 2))
    omega = np.asarray(omega, dtype=float)
    omega = omega[(omega > 0.0) & (omega <= nyq)]
    return np.unique(np.append(omega, nyq))


def _check_loops(loops):
    loops = tuple(LOOPS) if loops is None else tuple(loops)
    unknown = [lp for lp in loops if lp not in LOOPS]
    if unknown or not loops:
        raise ParameterError(f"unknown loop(s) {unknown or loops!r}; choose from {list(LOOPS)}")
    return loops


def _margins_of(G, T, omega, loops=None):
    """Closed-loop stability and the margins of the scaled loop G = (A, B, C, D) at dt T."""
    A, B, C, D = G
    Acl = _close(A, B, C, D, [0, 1])[0]
    cl = np.linalg.eigvals(Acl)
    if T:
        radius = float(np.max(np.abs(cl))) if cl.size else 0.0
        stable = radius < 1.0
    else:
        radius = math.nan
        stable = bool(np.all(cl.real < 0.0))
    want = _check_loops(loops)
    loops = {name: _siso_margins(*m, omega, stable, dt=T) for name, m in _loops(G).items()
             if name in want}
    return {"closed_loop_stable": stable, "closed_loop_spectral_radius": radius,
            "closed_loop_eigenvalues": cl, "loops": loops,
            "mimo": _mimo_disk(A, -B, C, -D, omega, dt=T)}


def loop_margins(loop, omega=None):
    """Margins of a loop broken at the plant input, continuous or discrete.

    The margins of :func:`erectctl.analysis.margins` for any two-channel
    system G from the plant input (u1, u2) to the controller's commands
    (closing the loop is u = G u), e.g. :func:`sampled_loop` or
    :func:`discretize_loop` of a user's own plant and controller.

    Parameters
    ----------
    loop : control.StateSpace
        2 inputs, 2 outputs; continuous (dt = 0) or discrete (dt = T > 0).
    omega : array_like, optional
        Frequencies [rad/s]; discrete: clipped to the Nyquist frequency pi/T,
        which is always included (default 1e-4 rad/s .. pi/T, 100 per
        decade; continuous: that of :func:`~erectctl.analysis.margins`).

    Returns
    -------
    dict
        ``closed_loop_stable``, ``closed_loop_spectral_radius`` (discrete;
        largest |z| of the closed loop), ``closed_loop_eigenvalues``,
        ``loops`` (u1, u2, common, differential: the dict of
        :func:`~erectctl.analysis.margins`) and ``mimo``.
    """
    from .frequency import _OMEGA

    if loop.ninputs != 2 or loop.noutputs != 2:
        raise ParameterError(f"the loop must have 2 inputs and 2 outputs, got "
                             f"{loop.ninputs} and {loop.noutputs}")
    dt = loop.dt
    if dt is True or dt is None:
        raise ParameterError("the loop's sample time must be given (dt = 0 or dt = T > 0)")
    T = float(dt)
    G = tuple(np.asarray(M, dtype=float) for M in (loop.A, loop.B, loop.C, loop.D))
    if T:
        w = _omega(T, omega)
    else:
        w = _OMEGA if omega is None else np.asarray(omega, dtype=float)
    return _margins_of(G, T, w)


def _discrete(P, K, T, tau, sensors, omega, loops=None):
    loop = _sampled_from(P, K, T, tau, sensors, reduce=True)
    out = _margins_of((loop.A, loop.B, loop.C, loop.D), T, _omega(T, omega), loops)
    out.update(sample_time=T, delay=tau, nyquist=math.pi / T,
               rate_estimate=(not sensors.rate_sensor) and "theta_dot" in K.inputs,
               rate_filter=None if sensors.rate_sensor else sensors.rate_filter)
    return out


def discrete_margins(theta0, controller, sample_time, delay=0.0, sensors=None, params=None, *,
                     omega=None, loops=None, gains=None, nominal=None, weights=None):
    """Stability margins of the sampled-data loop at the hold of angle ``theta0``.

    The margins of :func:`erectctl.analysis.margins` (loop-at-a-time at u1
    and u2, common and differential mode; classical and symmetric disk
    margins) of the discrete loop of :func:`sampled_loop`, on the unit circle
    z = e^{j w T} for w up to the Nyquist frequency pi / T, and the
    closed-loop eigenvalue test |z| < 1.

    Parameters
    ----------
    theta0 : float
        Erection angle of the hold [rad].
    controller : str or Controller
    sample_time : float
        T [s].
    delay : float
        Computation delay tau [s], in [0, T].
    sensors : Sensors, optional
        Default: ideal, with a rate sensor (see :func:`sampled_loop`).
    params : Parameters, optional
    omega : array_like, optional
        Frequencies [rad/s] (default 1e-4 rad/s .. pi/T, 100 per decade, pi/T
        included), refined around lightly damped poles.
    loops : sequence of str, optional
        The loops of :data:`~erectctl.analysis.LOOPS` to compute (default all).
    gains, nominal, weights
        As in :func:`erectctl.analysis.linearize`.

    Returns
    -------
    dict
        The keys of :func:`erectctl.analysis.margins` (``angle_deg``,
        ``controller``, ``closed_loop_stable``, ``loops``, ``mimo``,
        ``u_hold``, ``u_ctrl_at_hold``), ``closed_loop_spectral_radius``
        (largest |z| of the closed loop) instead of
        ``closed_loop_max_real``, and ``sample_time`` [s], ``delay`` [s],
        ``nyquist`` [rad/s], ``rate_estimate`` (bool: the controller's
        theta_dot is the encoder's filtered difference), ``rate_filter`` [s]
        or None.  Crossovers are in rad/s, at most pi / T; a phase crossover
        at pi / T (where the response of a discrete loop is real) counts.

    Notes
    -----
    For RISE-NN-TAS the integral and the network weights are merged into
    their one observable combination first (as in
    :func:`~erectctl.analysis.margins`).  As T -> 0 (and tau -> 0) the
    margins tend to the continuous ones, with an error of first order in T:
    the hold lags by T/2 and the delay by tau, about w_c (T/2 + tau) [rad]
    of phase at the crossover w_c, and forward Euler adds a lag w T / 2 to
    the controller's integrators.
    """
    T, tau = _check_sampling(sample_time, delay)
    sensors = _check_sensors(sensors)
    loops = _check_loops(loops)
    P, K = _parts(theta0, controller, params, gains, nominal, weights)
    out = _discrete(P, K, T, tau, sensors, omega, loops)
    out.update(angle_deg=math.degrees(P.op.theta0), controller=_name(controller),
               u_hold=[float(v) for v in P.op.u], u_ctrl_at_hold=[float(v) for v in K.u_ctrl])
    return out


def _rows(m, deg, name):
    rows = []
    for loop, v in m["loops"].items():
        rows.append({
            "angle_deg": float(deg), "controller": name, "loop": loop,
            "sample_time": m["sample_time"], "delay": m["delay"], **_margin_row(v),
            "closed_loop_stable": m["closed_loop_stable"],
            "closed_loop_spectral_radius": m["closed_loop_spectral_radius"],
        })
    return rows


def discrete_margins_table(angles=DEFAULT_ANGLES_DEG, controller="RISE-NN-TAS",
                           sample_time=1e-3, delay=0.0, sensors=None, params=None, *,
                           as_frame=True, omega=None, gains=None, nominal=None,
                           weights=None):
    """The :func:`discrete_margins` of one controller over erection angles and sample times.

    Parameters
    ----------
    angles : sequence of float
        Erection angles [deg].
    controller : str or Controller
    sample_time : float or sequence of float
        T [s]; several share each hold's linearization.
    delay : float or callable
        tau [s], or ``delay(T)`` giving it per sample time (e.g.
        ``lambda T: T / 2``).
    sensors : Sensors, optional
    params, omega, gains, nominal, weights
        As in :func:`discrete_margins`.
    as_frame : bool
        True (default): a :class:`pandas.DataFrame`; False: a list of dicts.

    Returns
    -------
    pandas.DataFrame or list of dict
        One row per angle, sample time and loop: the columns of
        :func:`erectctl.analysis.margins_table` and ``sample_time`` [s],
        ``delay`` [s], ``closed_loop_spectral_radius`` [-].
    """
    times = np.atleast_1d(np.asarray(sample_time, dtype=float)).tolist()
    plan = [_check_sampling(T, delay(T) if callable(delay) else delay) for T in times]
    sensors = _check_sensors(sensors)
    rows = []
    for deg in angles:
        P, K = _parts(math.radians(float(deg)), controller, params, gains, nominal, weights)
        for T, tau in plan:
            rows += _rows(_discrete(P, K, T, tau, sensors, omega), deg, _name(controller))
    if not as_frame:
        return rows
    import pandas as pd
    return pd.DataFrame(rows)


def _critical(P, K, T, tau, sensors):
    """The closed-loop eigenvalue of largest modulus of the sampled loop."""
    loop = _sampled_from(P, K, T, tau, sensors, reduce=True)
    Acl = _close(loop.A, loop.B, loop.C, loop.D, [0, 1])[0]
    ev = np.linalg.eigvals(Acl)
    return ev[np.argmax(np.abs(ev))]


def stability_limit(theta0, controller, delay_fraction=0.5, sensors=None, params=None, *,
                    t_min=1e-4, t_max=0.1, per_decade=12, rtol=1e-3, gains=None,
                    nominal=None, weights=None):
    """The shortest sample time at which the sampled loop is unstable.

    The sample time T is raised from ``t_min`` on a logarithmic grid
    (``per_decade`` points per decade) with the delay tau = delay_fraction T
    until the closed loop has an eigenvalue on or outside the unit circle;
    the first such T is then refined by bisection to ``rtol``.  Stability
    need not be monotonic in T; this is the *first* loss on the way up.

    Parameters
    ----------
    theta0 : float
        Erection angle of the hold [rad].
    controller : str or Controller
    delay_fraction : float
        tau / T, in [0, 1].
    sensors : Sensors, optional
    params, gains, nominal, weights
        As in :func:`erectctl.analysis.linearize`.
    t_min, t_max : float
        Range of the search [s].
    per_decade : int
        Grid points per decade.
    rtol : float
        Relative width of the final bracket.

    Returns
    -------
    dict
        ``sample_time`` [s]: the limit (inf if the loop is stable up to
        ``t_max``; ``t_min`` or below it if unstable already there: then
        ``stable_at_t_min`` is False), ``bracket`` (last stable, first
        unstable T) [s], ``mode_frequency`` [rad/s]: |arg z| / T of the
        eigenvalue that leaves the unit circle (0: a real one; NaN if none
        did), ``angle_deg``, ``controller``, ``delay_fraction``.
    """
    frac = check_real("delay_fraction", delay_fraction, 0.0, 1.0)
    t_min = check_real("t_min", t_min, SAMPLE_TIME_MIN, SAMPLE_TIME_MAX, unit="s")
    t_max = check_real("t_max", t_max, t_min, SAMPLE_TIME_MAX, lo_open=True, unit="s")
    sensors = _check_sensors(sensors)
    P, K = _parts(theta0, controller, params, gains, nominal, weights)

    def stable(T):
        return abs(_critical(P, K, T, frac * T, sensors)) < 1.0

    out = {"angle_deg": math.degrees(P.op.theta0), "controller": _name(controller),
           "delay_fraction": frac, "stable_at_t_min": stable(t_min)}
    if not out["stable_at_t_min"]:
        return dict(out, sample_time=t_min, bracket=(0.0, t_min), mode_frequency=math.nan)
    n = max(int(math.ceil(per_decade * math.log10(t_max / t_min))), 1)
    grid = t_min * (t_max / t_min) ** (np.arange(1, n + 1) / n)
    lo = t_min
    for T in grid:
        if not stable(T):
            hi = float(T)
            break
        lo = float(T)
    else:
        return dict(out, sample_time=math.inf, bracket=(lo, math.inf), mode_frequency=math.nan)
    while hi - lo > rtol * hi:
        mid = math.sqrt(lo * hi)
        if stable(mid):
            lo = mid
        else:
            hi = mid
    z = _critical(P, K, hi, frac * hi, sensors)
    return dict(out, sample_time=hi, bracket=(lo, hi),
                mode_frequency=abs(float(np.angle(z))) / hi)


# ---------------------------------------------------------------------------
# 4. Sensor noise through the closed loop
# ---------------------------------------------------------------------------

def measurement_noise(theta0, controller, sample_time, delay=0.0, sensors=None, params=None,
                      *, gains=None, nominal=None, weights=None):
    """The noise the sensors put on the pump commands, through the closed sampled loop.

    Each reading of each sensor the controller uses is taken as the true
    value plus white noise of variance noise_sd^2 + resolution^2 / 12 (the
    quantization error as uniform white noise, Widrow's model), independent
    between sensors and samples; the encoder's noise also drives the rate
    estimate when there is no rate sensor.  The closed loop of
    :func:`sampled_loop` carries it to the commands; the variances come from
    the discrete Lyapunov equation (:func:`scipy.linalg.solve_discrete_lyapunov`).

    This is a small-signal statement about a *moving* loop: at rest the
    encoder reads a constant count and its quantization error is a constant
    offset, not noise, and the model needs the angle to cross several
    counts between samples for the error to be white.  Biases shift the hold
    and are not noise; they are left out.  The linear model takes the
    slope of every smoothed term (for the RISE laws the sign term's
    beta / eps_sign), so where the noise on an argument exceeds a smoothing
    width the true response is smaller (the term saturates) and the figure
    is an upper estimate.

    Parameters
    ----------
    theta0 : float
        Erection angle of the hold [rad].
    controller : str or Controller
    sample_time, delay : float
        T and tau [s].
    sensors : Sensors, optional
        Default ideal sensors (no noise: zero).
    params, gains, nominal, weights
        As in :func:`erectctl.analysis.linearize`.

    Returns
    -------
    dict
        ``u_rms``: (u1, u2) [V] RMS of the commands; ``by_sensor``: sensor
        name -> (u1, u2) RMS [V] of its share (the squares add up to
        ``u_rms``); ``rate_estimate_rms`` [rad/s]: the RMS of the rate
        estimate's own noise (open loop, from the encoder alone; None with a
        rate sensor); ``closed_loop_stable`` (if not, the noise grows
        without bound: ``u_rms`` is inf for every noisy sensor);
        ``sample_time``, ``delay`` [s]; ``angle_deg``, ``controller``.

    Raises
    ------
    ParameterError
        For bad arguments.
    """
    from scipy.linalg import solve_discrete_lyapunov

    T, tau = _check_sampling(sample_time, delay)
    sensors = _check_sensors(sensors)
    P, K = _parts(theta0, controller, params, gains, nominal, weights)
    loop = _sampled_from(P, K, T, tau, sensors, reduce=True)
    Acl = loop.A + loop.B @ loop.C                 # v = u_ctrl
    stable = bool(np.max(np.abs(np.linalg.eigvals(Acl))) < 1.0)
    Bt = loop.B @ loop.Dn + loop.Bn
    by, total = {}, np.zeros(2)
    for j, name in enumerate(loop.channels):
        s = getattr(sensors, name)
        var = (s.noise_sd ** 2 + s.resolution ** 2 / 12.0) / loop.channel_scale[j] ** 2
        if var == 0.0:
            by[name] = (0.0, 0.0)
            continue
        if not stable:                             # no stationary variance
            by[name] = (math.inf, math.inf)
            total += math.inf
            continue
        b = Bt[:, j:j + 1]
        W = solve_discrete_lyapunov(Acl, var * (b @ b.T))
        d = loop.Dn[:, j:j + 1]
        v = np.diag(loop.C @ W @ loop.C.T + var * (d @ d.T)).clip(min=0.0)
        by[name] = tuple(float(x) for x in np.sqrt(v))
        total += v
    rate = None
    if not sensors.rate_sensor and "theta_dot" in K.inputs:
        a = _filter_pole(T, sensors.rate_filter)
        c = (1.0 - a) / T
        th = sensors.theta
        rate = float(math.sqrt((th.noise_sd ** 2 + th.resolution ** 2 / 12.0)
                               * 2.0 * c ** 2 / (1.0 + a)))
    return {"u_rms": tuple(float(x) for x in np.sqrt(total)), "by_sensor": by,
            "rate_estimate_rms": rate, "closed_loop_stable": stable,
            "sample_time": T, "delay": tau,
            "angle_deg": math.degrees(P.op.theta0), "controller": _name(controller)}
