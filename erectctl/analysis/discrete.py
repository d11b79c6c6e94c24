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
   (:func:`~erectctl.analysis.discretize.sample_with_delay`, the modified
   z-transform), K by forward Euler (:func:`control.sample_system` with
   ``"euler"``), the rate estimate between P's theta and K's theta_dot
   (:func:`~erectctl.analysis.discretize.rate_estimate`), the three wired
   into the discrete loop broken at the plant input
   (:func:`~erectctl.analysis.discretize.discretize_loop`,
   :func:`sampled_loop`);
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
the other analysis modules (the discretisation itself is
:mod:`erectctl.analysis.discretize`).
"""

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._validate import check_real
from ..controllers.gainfile import GainSet
from ..controllers.gains import Gains, PIDGains
from ..controllers.protocol import Controller
from ..model.parameters import Parameters
from ..errors import ParameterError
from ..model.sensors import MEASUREMENT_NAMES, N_MEASUREMENTS, Sensors, true_measurements
from ..simulation.sampled import SAMPLE_TIME_MAX, SAMPLE_TIME_MIN
from .discretize import assemble_loop, check_sample_time, filter_pole
from .frequency import (DEFAULT_OMEGA, LOOPS, close_channels, controller_name,
                        effective_integrators, margin_row, mimo_disk_margin, siso_loops,
                        siso_margins)
from .linear import (checked_hold, check_left_out, held_controller, scaled_jacobian, LinearModel,
                     plant_linear, system_name)
from .operating import DEFAULT_ANGLES_DEG, OUTPUT_SCALE, REDUCED_INDEX, REL_STEP, typical_scales

if TYPE_CHECKING:
    import control
    import pandas as pd

__all__ = ["LoopParts", "linearize_parts", "sampled_loop", "loop_margins", "discrete_margins",
           "discrete_margins_table", "stability_limit", "measurement_noise"]

#: Points per decade of the default frequency grid of the discrete margins.
_PER_DECADE = 100
#: Lowest frequency of the default grid [rad/s] (as the continuous margins').
_OMEGA_LO = 1e-4


# ---------------------------------------------------------------------------
# Arguments
# ---------------------------------------------------------------------------

def _check_sensors(sensors):
    if sensors is None:
        return Sensors()
    if not isinstance(sensors, Sensors):
        raise ParameterError(f"sensors must be an erectctl.Sensors or None, got "
                             f"{type(sensors).__name__}")
    return sensors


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
        :data:`~erectctl.analysis.REDUCED_STATE_NAMES` (scaled: ``si_states``
        of :func:`linearize_parts`); no feedthrough (the sensors read states).
    controller : control.StateSpace
        From the declared measurements to u1_ctrl, u2_ctrl [V], the
        controller's linear states, reference held at the hold.
    angle_deg : float
        Erection angle of the hold [deg].
    u_hold, u_ctrl_at_hold : tuple of float
        The plant's hold commands and the controller's output there [V].
    """

    plant: "control.StateSpace"
    controller: "control.StateSpace"
    angle_deg: float
    u_hold: tuple[float, ...]
    u_ctrl_at_hold: tuple[float, ...]


def _measurement_linear(op, measurements):
    """Plant from (u1, u2) to ``measurements`` at the hold (no feedthrough)."""
    plant = plant_linear(op)
    p = op.params.packed()
    base = np.array(op.x)
    xs = plant.x_scale
    index = np.array([MEASUREMENT_NAMES.index(m) for m in measurements], dtype=int)
    full = np.empty(N_MEASUREMENTS)

    def out(z):
        x = base.copy()
        x[REDUCED_INDEX] = z
        true_measurements(x, p, full)
        return full[index].copy()

    C = scaled_jacobian(out, base[REDUCED_INDEX], REL_STEP * xs)
    return LinearModel(A=plant.A, B=plant.B[:, :2], C=C, D=np.zeros((index.size, 2)),
                   states=plant.states, inputs=("u1", "u2"), outputs=tuple(measurements),
                   x_scale=xs, u_scale=plant.u_scale[:2],
                   y_scale=typical_scales(measurements, OUTPUT_SCALE), op=op)


def _controller_linear(op, ctrl):
    """Controller from its measurements to (u1_ctrl, u2_ctrl), reference held."""
    m = ctrl.keep.size
    q = len(ctrl.measurements)
    ms = typical_scales(ctrl.measurements, OUTPUT_SCALE)
    check_left_out(op, ctrl, np.array(op.x), ctrl.xc0)
    z0 = np.concatenate([ctrl.xc0[ctrl.keep], ctrl.meas0])

    def split(z):
        xc = ctrl.xc0.copy()
        xc[ctrl.keep] = z[:m]
        return xc, z[m:]

    def rhs(z):
        return ctrl.law(*split(z))[1][ctrl.keep]

    def out(z):
        return ctrl.law(*split(z))[0]

    steps = REL_STEP * np.concatenate([ctrl.scales, ms])
    jf = scaled_jacobian(rhs, z0, steps)
    jg = scaled_jacobian(out, z0, steps)
    return LinearModel(A=jf[:, :m].reshape(m, m), B=jf[:, m:].reshape(m, q),
                   C=jg[:, :m].reshape(2, m), D=jg[:, m:].reshape(2, q), states=ctrl.names,
                   inputs=tuple(ctrl.measurements), outputs=("u1_ctrl", "u2_ctrl"),
                   x_scale=ctrl.scales, u_scale=ms,
                   y_scale=typical_scales(("u1_ctrl", "u2_ctrl"), OUTPUT_SCALE), op=op,
                   u_ctrl=out(z0), xc=ctrl.xc0.copy())


def _parts(theta0, controller, params, gains, nominal, weights):
    if controller is None:
        raise ParameterError("a loop needs a controller: the plant alone has no loop")
    op = checked_hold(theta0, controller, params, nominal)
    ctrl = held_controller(controller, op, gains, nominal=nominal, weights=weights)
    outputs = tuple(ctrl.measurements)
    if "theta_dot" in outputs and "theta" not in outputs:
        outputs += ("theta",)                 # what a rate estimate differentiates
    return _measurement_linear(op, outputs), _controller_linear(op, ctrl)


def linearize_parts(theta0: float, controller: str | Controller,
                    params: Parameters | None = None, *,
                    gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
                    nominal: Parameters | None = None,
                    weights: ArrayLike | None = None, si_states: bool = False) -> LoopParts:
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
    params, gains, nominal, weights, si_states
        As in :func:`erectctl.analysis.linearize` (states scaled unless
        ``si_states``).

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
    return LoopParts(plant=P.statespace(name=system_name(f"plant to measurements at "
                                                          f"{deg:.6g} deg"),
                                        si_states=si_states),
                     controller=K.statespace(name=system_name(f"{controller_name(controller)} at "
                                                               f"{deg:.6g} deg"),
                                             si_states=si_states),
                     angle_deg=deg, u_hold=tuple(float(v) for v in P.op.u),
                     u_ctrl_at_hold=tuple(float(v) for v in K.u_ctrl))


# ---------------------------------------------------------------------------
# 2. The sampled loop (the discretisation: erectctl.analysis.discretize)
# ---------------------------------------------------------------------------

def _rate_filter_of(sensors):
    return None if sensors.rate_sensor else sensors.rate_filter


def _sampled_from(P, K, T, tau, sensors, reduce):
    """The scaled discrete loop of the linear parts P, K (LinearModel)."""
    if reduce:
        Ak, Bk, Ck, Dk, xsk, sk = effective_integrators(K)
    else:
        Ak, Bk, Ck, Dk, xsk, sk = K.A, K.B, K.C, K.D, K.x_scale, list(K.states)
    ysp, ms = P.y_scale, K.u_scale
    Ps = (P.A * P.x_scale[None, :] / P.x_scale[:, None], P.B / P.x_scale[:, None],
          P.C * P.x_scale[None, :] / ysp[:, None], P.x_scale, P.states, P.outputs, ysp)
    Ks = (Ak * xsk[None, :] / xsk[:, None], Bk * ms[None, :] / xsk[:, None],
          Ck * xsk[None, :], Dk * ms[None, :], xsk, tuple(sk), K.inputs, ms)
    return assemble_loop(Ps, Ks, T, delay=tau, rate_filter=_rate_filter_of(sensors))


def sampled_loop(theta0: float, controller: str | Controller, sample_time: float, *,
                 delay: float = 0.0, sensors: Sensors | None = None,
                 params: Parameters | None = None,
                 gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
                 nominal: Parameters | None = None,
                 weights: ArrayLike | None = None,
                 si_states: bool = False) -> "control.StateSpace":
    """The sampled-data loop at the hold of ``theta0``, broken at the plant input.

    :func:`linearize_parts` discretized by
    :func:`~erectctl.analysis.discretize.discretize_loop`: the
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
    params, gains, nominal, weights, si_states
        As in :func:`erectctl.analysis.linearize`.

    Returns
    -------
    control.StateSpace
        dt = T; inputs u1, u2 [V] (plant input); outputs u1_ctrl, u2_ctrl
        [V]; states the 14 plant states, u1_prev, u2_prev (tau > 0),
        theta_prev, theta_dot_est (rate estimate), the controller's
        (deviations from the hold, each divided by its typical magnitude:
        ``si_states`` of :func:`erectctl.analysis.linearize`).  Closing the
        loop is u = u_ctrl.

    Examples
    --------
    >>> import numpy as np
    >>> G = sampled_loop(np.radians(30.0), "RISE-TAS", 1e-3, delay=0.5e-3)
    >>> G.dt, G.nstates
    (0.001, 17)
    """
    T, tau = check_sample_time(sample_time, delay)
    sensors = _check_sensors(sensors)
    P, K = _parts(theta0, controller, params, gains, nominal, weights)
    loop = _sampled_from(P, K, T, tau, sensors, reduce=False)
    return loop.statespace(name=system_name(f"{controller_name(controller)} sampled loop at "
                                             f"{math.degrees(P.op.theta0):.6g} deg, "
                                             f"T = {T * 1e3:.6g} ms"), si_states=si_states)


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


def _margins_of(G, T, omega, loops=tuple(LOOPS)):
    """Closed-loop stability and the margins of the scaled loop G = (A, B, C, D) at dt T.

    ``loops``: the names of :data:`LOOPS` to compute, already checked.
    """
    A, B, C, D = G
    Acl = close_channels(G, [0, 1])[0]
    cl = np.linalg.eigvals(Acl)
    if T:
        radius = float(np.max(np.abs(cl))) if cl.size else 0.0
        stable = radius < 1.0
    else:
        radius = math.nan
        stable = bool(np.all(cl.real < 0.0))
    margins = {name: siso_margins(m, omega, closed_stable=stable, dt=T)
               for name, m in siso_loops(G).items() if name in loops}
    return {"closed_loop_stable": stable, "closed_loop_spectral_radius": radius,
            "closed_loop_eigenvalues": cl, "loops": margins,
            "mimo": mimo_disk_margin((A, -B, C, -D), omega, dt=T)}


def loop_margins(loop: "control.StateSpace",
                 omega: ArrayLike | None = None) -> dict[str, Any]:
    """Margins of a loop broken at the plant input, continuous or discrete.

    The margins of :func:`erectctl.analysis.margins` for any two-channel
    system G from the plant input (u1, u2) to the controller's commands
    (closing the loop is u = G u), e.g. :func:`sampled_loop` or
    :func:`~erectctl.analysis.discretize.discretize_loop` of a user's own plant and
    controller.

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
        w = DEFAULT_OMEGA if omega is None else np.asarray(omega, dtype=float)
    return _margins_of(G, T, w)


def _discrete(P, K, T, tau, sensors, omega, loops=tuple(LOOPS)):
    loop = _sampled_from(P, K, T, tau, sensors, reduce=True)
    out = _margins_of((loop.A, loop.B, loop.C, loop.D), T, _omega(T, omega), loops)
    out.update(sample_time=T, delay=tau, nyquist=math.pi / T,
               rate_estimate=(not sensors.rate_sensor) and "theta_dot" in K.inputs,
               rate_filter=None if sensors.rate_sensor else sensors.rate_filter)
    return out


def discrete_margins(theta0: float, controller: str | Controller, sample_time: float, *,
                     delay: float = 0.0, sensors: Sensors | None = None,
                     params: Parameters | None = None, omega: ArrayLike | None = None,
                     loops: Sequence[str] | None = None,
                     gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
                     nominal: Parameters | None = None,
                     weights: ArrayLike | None = None) -> dict[str, Any]:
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
    T, tau = check_sample_time(sample_time, delay)
    sensors = _check_sensors(sensors)
    loops = _check_loops(loops)
    P, K = _parts(theta0, controller, params, gains, nominal, weights)
    out = _discrete(P, K, T, tau, sensors, omega, loops)
    out.update(angle_deg=math.degrees(P.op.theta0), controller=controller_name(controller),
               u_hold=[float(v) for v in P.op.u], u_ctrl_at_hold=[float(v) for v in K.u_ctrl])
    return out


def _rows(m, deg, name):
    rows = []
    for loop, v in m["loops"].items():
        rows.append({
            "angle_deg": float(deg), "controller": name, "loop": loop,
            "sample_time": m["sample_time"], "delay": m["delay"], **margin_row(v),
            "closed_loop_stable": m["closed_loop_stable"],
            "closed_loop_spectral_radius": m["closed_loop_spectral_radius"],
        })
    return rows


def discrete_margins_table(angles: Sequence[float] = DEFAULT_ANGLES_DEG,
                           controller: str | Controller = "RISE-NN-TAS",
                           sample_time: float | Sequence[float] = 1e-3, *,
                           delay: float | Callable[[float], float] = 0.0,
                           sensors: Sensors | None = None,
                           params: Parameters | None = None, as_frame: bool = True,
                           omega: ArrayLike | None = None,
                           gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
                           nominal: Parameters | None = None, weights: ArrayLike | None = None
                           ) -> "pd.DataFrame | list[dict[str, Any]]":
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
    plan = [check_sample_time(T, delay(T) if callable(delay) else delay) for T in times]
    sensors = _check_sensors(sensors)
    rows = []
    for deg in angles:
        P, K = _parts(math.radians(float(deg)), controller, params, gains, nominal, weights)
        for T, tau in plan:
            rows += _rows(_discrete(P, K, T, tau, sensors, omega), deg,
                          controller_name(controller))
    if not as_frame:
        return rows
    import pandas as pd
    return pd.DataFrame(rows)


def _critical(P, K, T, tau, sensors):
    """The closed-loop eigenvalue of largest modulus of the sampled loop."""
    loop = _sampled_from(P, K, T, tau, sensors, reduce=True)
    Acl = close_channels((loop.A, loop.B, loop.C, loop.D), [0, 1])[0]
    ev = np.linalg.eigvals(Acl)
    return ev[np.argmax(np.abs(ev))]


def stability_limit(theta0: float, controller: str | Controller, delay_fraction: float = 0.5,
                    *, sensors: Sensors | None = None, params: Parameters | None = None,
                    t_min: float = 1e-4, t_max: float = 0.1, per_decade: int = 12,
                    rtol: float = 1e-3,
                    gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
                    nominal: Parameters | None = None,
                    weights: ArrayLike | None = None) -> dict[str, Any]:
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
    frac = check_real("delay_fraction", delay_fraction, lo=0.0, hi=1.0)
    t_min = check_real("t_min", t_min, lo=SAMPLE_TIME_MIN, hi=SAMPLE_TIME_MAX, unit="s")
    t_max = check_real("t_max", t_max, lo=t_min, hi=SAMPLE_TIME_MAX, lo_open=True, unit="s")
    sensors = _check_sensors(sensors)
    P, K = _parts(theta0, controller, params, gains, nominal, weights)

    def stable(T):
        return abs(_critical(P, K, T, frac * T, sensors)) < 1.0

    out = {"angle_deg": math.degrees(P.op.theta0), "controller": controller_name(controller),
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

def measurement_noise(theta0: float, controller: str | Controller, sample_time: float, *,
                      delay: float = 0.0, sensors: Sensors | None = None,
                      params: Parameters | None = None,
                      gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
                      nominal: Parameters | None = None,
                      weights: ArrayLike | None = None) -> dict[str, Any]:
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

    T, tau = check_sample_time(sample_time, delay)
    sensors = _check_sensors(sensors)
    P, K = _parts(theta0, controller, params, gains, nominal, weights)
    loop = _sampled_from(P, K, T, tau, sensors, reduce=True)
    Acl = loop.A + loop.B @ loop.C                 # v = u_ctrl
    stable = bool(np.max(np.abs(np.linalg.eigvals(Acl))) < 1.0)
    Bt = loop.B @ loop.Dn + loop.Bn
    by: dict[str, tuple[float, ...]]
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
        a = filter_pole(T, sensors.rate_filter)
        c = (1.0 - a) / T
        th = sensors.theta
        rate = float(math.sqrt((th.noise_sd ** 2 + th.resolution ** 2 / 12.0)
                               * 2.0 * c ** 2 / (1.0 + a)))
    return {"u_rms": tuple(float(x) for x in np.sqrt(total)), "by_sensor": by,
            "rate_estimate_rms": rate, "closed_loop_stable": stable,
            "sample_time": T, "delay": tau,
            "angle_deg": math.degrees(P.op.theta0), "controller": controller_name(controller)}
