"""Discretisation of continuous linear systems and loops: zero-order hold, delay, Euler.

* :func:`sample_with_delay`: a continuous system sampled exactly with the
  zero-order hold and an input delay 0 <= tau <= T (the modified
  z-transform);
* :func:`rate_estimate`: the encoder's filtered difference, the rate a
  digital controller gets without a rate sensor;
* :func:`discretize_loop` (:func:`assemble_loop` on scaled matrices): a
  continuous plant and controller wired into the discrete loop broken at
  the plant input -- the plant by the zero-order hold and the delay, the
  controller by forward Euler, the rate estimate between the plant's theta
  and the controller's theta_dot.

Nothing here knows the erection mechanism: the systems are any
:class:`control.StateSpace` with named signals.  The sampled-data loop of
the paper's controllers at a hold, its margins and its noise are
:mod:`erectctl.analysis.discrete`.

Layer: analysis.  Imports the simulation layer (the bounds of the sampled
runs) and the typical magnitudes of :mod:`erectctl.analysis.operating`.
"""

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import control
else:
    from .._lazy import control
from .._validate import check_real
from ..errors import ParameterError
from ..simulation.sampled import SAMPLE_TIME_MAX, SAMPLE_TIME_MIN
from .operating import INPUT_SCALE, scaled_state_labels, typical_scales

__all__ = ["check_sample_time", "filter_pole", "sample_with_delay", "rate_estimate",
           "DiscreteLoop", "assemble_loop", "discretize_loop"]


def check_sample_time(sample_time, delay=0.0):
    """T [s] and tau [s] checked against the bounds of the sampled runs (``simulate``).

    T in [:data:`~erectctl.simulation.sampled.SAMPLE_TIME_MIN`,
    :data:`~erectctl.simulation.sampled.SAMPLE_TIME_MAX`], tau in [0, T];
    returns (T, tau) as floats or raises :class:`erectctl.ParameterError`.
    """
    T = check_real("sample_time", sample_time, lo=SAMPLE_TIME_MIN, hi=SAMPLE_TIME_MAX,
                   unit="s")
    tau = check_real("delay", delay, lo=0.0, hi=T, unit="s")
    return T, tau


def filter_pole(sample_time, rate_filter):
    """a = exp(-T / rate_filter) of the rate estimate's low-pass (0 for rate_filter = 0).

    ``sample_time`` T and ``rate_filter`` [s].
    """
    return 0.0 if rate_filter == 0.0 else math.exp(-sample_time / rate_filter)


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


def sample_with_delay(sys: "control.StateSpace", sample_time: float, delay: float = 0.0, *,
                      name: str | None = None) -> "control.StateSpace":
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
    T, tau = check_sample_time(sample_time, delay)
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
    a = filter_pole(T, rate_filter)
    c = gain * (1.0 - a) / T
    A = np.array([[0.0, 0.0], [-c, a]])
    B = np.array([[1.0], [c]])
    C = np.array([[-c, a]])
    D = np.array([[c]])
    return A, B, C, D


def rate_estimate(sample_time: float, rate_filter: float) -> "control.StateSpace":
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
    T, _tau = check_sample_time(sample_time)
    rate_filter = check_real("rate_filter", rate_filter, lo=0.0, hi_open=True, unit="s")
    A, B, C, D = _rate_matrices(T, rate_filter)
    return control.ss(A, B, C, D, T, states=["theta_prev", "theta_dot_est"],
                      inputs=["theta"], outputs=["theta_dot"], name="rate estimate")


@dataclass(frozen=True, eq=False)
class DiscreteLoop:
    """A discrete loop broken at the plant input, in scaled states, and its scales.

    Attributes
    ----------
    A, B, C, D : ndarray
        The loop from the plant input (u1, u2) to the commands (u1_ctrl,
        u2_ctrl), in states divided by ``x_scale``; closing it is u = u_ctrl.
    states : tuple of str
    x_scale : ndarray
        Typical magnitude of each state (SI units).
    T : float
        Sample time [s].
    channels : tuple of str
        The sensor readings that enter the controller (theta for a rate
        estimate in place of theta_dot).
    Bn, Dn : ndarray
        How a reading's error (scaled by ``channel_scale``) enters the state
        and the commands.
    channel_scale : ndarray
        Typical magnitude of each reading.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple
    x_scale: np.ndarray
    T: float
    channels: tuple = ()
    Bn: np.ndarray | None = None
    Dn: np.ndarray | None = None
    channel_scale: np.ndarray | None = None

    def statespace(self, name=None, *, si_states=False):
        """The loop as a named discrete :class:`control.StateSpace`, inputs and outputs in SI units.

        ``si_states`` False (default): each state divided by its typical
        magnitude (``x_scale``; labels from
        :func:`~erectctl.analysis.operating.scaled_state_labels`), the
        realisation python-control's algorithms handle well; True: the
        states in SI units (see :meth:`erectctl.analysis.linear.LinearModel.statespace`).
        """
        if not si_states:
            return control.ss(self.A, self.B, self.C, self.D, self.T,
                              states=scaled_state_labels(self.states, self.x_scale),
                              inputs=["u1", "u2"], outputs=["u1_ctrl", "u2_ctrl"], name=name)
        xs = self.x_scale
        A = self.A * xs[:, None] / xs[None, :]
        return control.ss(A, self.B * xs[:, None], self.C / xs[None, :], self.D, self.T,
                          states=list(self.states), inputs=["u1", "u2"],
                          outputs=["u1_ctrl", "u2_ctrl"], name=name)


def assemble_loop(P, K, sample_time, *, delay, rate_filter):
    """The discrete loop of plant P and controller K, both (A, B, C, D, ...) in scaled form.

    The plant is sampled with the zero-order hold and the input delay
    ``delay`` [s], the controller by forward Euler at ``sample_time`` [s]
    (both already checked: :func:`check_sample_time`).

    ``P``: (A, B, C, x_scale, states, outputs, y_scale) from u to the
    measurements (C for all of :data:`erectctl.MEASUREMENT_NAMES` it has, scaled by
    y_scale); ``K``: (A, B, C, D, x_scale, states, inputs, input scales) from
    the scaled measurements (``inputs``) to the commands.  ``rate_filter`` None: K's
    theta_dot is P's theta_dot; a number: the rate estimate on P's theta.
    Returns a :class:`DiscreteLoop`.
    """
    T, tau = sample_time, delay
    Ap, Bp, Cp, xsp, sp, yp, ysp = P
    Ak, Bk, Ck, Dk, xsk, sk, ik, isk = K
    n, m = Bp.shape
    Phi, G0, G1 = _zoh_delay(Ap, Bp, T, tau)
    if tau > 0.0:
        Aa = np.block([[Phi, G1], [np.zeros((m, n)), np.zeros((m, m))]])
        Ba = np.vstack([G0, np.eye(m)])
        Ca = np.hstack([Cp, np.zeros((Cp.shape[0], m))])
        sa = tuple(sp) + ("u1_prev", "u2_prev")
        xsa = np.concatenate([xsp, typical_scales(("u1", "u2"), INPUT_SCALE)])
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
    return DiscreteLoop(A=A, B=B, C=C, D=np.zeros((Ck.shape[0], m)),
                        states=sa + sf + tuple(sk), x_scale=np.concatenate([xsa, xsf, xsk]),
                        T=T, channels=tuple(channels),
                        Bn=np.vstack([np.zeros((na, len(channels))), Nf, Bkd @ Nm]),
                        Dn=Dk @ Nm, channel_scale=np.array([yscale[c] for c in channels]))


def discretize_loop(plant: "control.StateSpace", controller: "control.StateSpace",
                    sample_time: float, *, delay: float = 0.0,
                    rate_filter: float | None = None,
                    name: str | None = None) -> "control.StateSpace":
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
    T, tau = check_sample_time(sample_time, delay)
    if rate_filter is not None:
        rate_filter = check_real("rate_filter", rate_filter, lo=0.0, hi_open=True, unit="s")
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
    loop = assemble_loop(P, K, T, delay=tau, rate_filter=rate_filter)
    st = control.ss(loop.A, loop.B, loop.C, loop.D, T, states=list(loop.states),
                    inputs=list(plant.input_labels),
                    outputs=list(controller.output_labels), name=name)
    return st
