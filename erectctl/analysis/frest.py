"""Frequency response estimated on the nonlinear closed loop (frequency response estimation).

:func:`estimate_frequency_response` injects a periodic random-phase
multisine at a loop-break point at the plant input of the *compiled*
closed loop (:func:`erectctl.simulate`), at a hold or in motion along the
case-1 reference, and estimates the loop transfer function L(jw) from the
spectra of the injection, the plant input and the controller output
(:mod:`scipy.signal`).  Beside it, the linear model's L(jw) at the same
frequencies and the margins of both (:class:`FrequencyResponseEstimate`).

The break points and the sign are those of :func:`erectctl.analysis.margins`
(:data:`erectctl.analysis.LOOPS`): with the injection r the plant input is
u = c + T_ch r, where c is the controller's output and T_ch the column of
the broken channel (u1: (1, 0); u2: (0, 1); common: (1, 1);
differential: (1, -1), since u1 = u_c + u_d, u2 = u_c - u_d), the other
channel stays closed, and the loop transfer function is
L(jw) = -C(jw) / U(jw) with U and C the broken channel's coordinate of u
and c (u1; u2; (u1 + u2)/2; (u1 - u2)/2).

Layer: analysis.  Imports the controllers and simulation layers and the
frequency analysis of this package.
"""

import math
import time
import warnings
from dataclasses import dataclass, field

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._io import json_safe
from .._jit import njit
from .._lazy import control
from .._validate import check_bool, check_choice, check_int, check_real
from ..controllers.gainfile import GainSet
from ..controllers.gains import Gains, PIDGains
from ..controllers.nominal import resolve_models
from ..controllers.protocol import Controller
from ..controllers.trajectory import TrajectorySpec, build_trajectory
from ..errors import HoldStateError, ParameterError
from ..model.equilibrium import rest_state
from ..model.parameters import Parameters
from ..simulation.closed_loop import resolve_controller, simulate
from .frequency import LOOPS, bode_data, margins

__all__ = [
    "FREST_OUTPUTS",
    "FrequencyResponseEstimate",
    "default_frequencies",
    "estimate_frequency_response",
    "injection_controller",
    "loop_estimate",
]

#: The extra outputs of the wrapped controller: the controller's own commands
#: c1, c2 [V] and the injection r [V].
FREST_OUTPUTS = ("frest_c1", "frest_c2", "frest_r")
#: Injection direction T_ch on (u1, u2) and measured coordinate of each loop.
_DIRECTION = {"u1": (1.0, 0.0), "u2": (0.0, 1.0), "common": (1.0, 1.0),
              "differential": (1.0, -1.0)}
_COORDINATE = {"u1": (1.0, 0.0), "u2": (0.0, 1.0), "common": (0.5, 0.5),
               "differential": (0.5, -0.5)}
#: Samples per period of the multisine.
_SAMPLES_PER_PERIOD = 8192
#: Highest line as a fraction of the sampling Nyquist frequency.
_NYQUIST_FRACTION = 0.25
#: Largest injection peak [V] (a small-signal probe; the pumps saturate at 10 V).
AMPLITUDE_MAX = 2.0
#: Longest settling time between the ramp and the injection, and longest
#: default transient of the injection [s].
SETTLE_MAX = 120.0
#: Closed-loop time constants of the default transient [-] (e^-9 ~ 1e-4).
_SETTLE_TAUS = 9.0


def _settling_time(max_real):
    """Nine time constants of the linear closed loop's slowest pole [s], in [3, 120]."""
    if not max_real < 0.0:
        return 3.0
    return min(max(_SETTLE_TAUS / -max_real, 3.0), SETTLE_MAX)


#: Number of entries of the injection block of the wrapped law before the lines.
_HEAD = 8


def default_frequencies(resolution=1.0, top=1000.0, count=25):
    """Odd harmonics of ``resolution``, about log-spaced from ``resolution`` to ``top``.

    Parameters
    ----------
    resolution : float
        Base frequency w0 [rad/s]; the period of the multisine is 2 pi / w0.
    top : float
        Highest line [rad/s].
    count : int
        Number of log-spaced targets (lines that round to the same odd
        harmonic are merged).

    Returns
    -------
    ndarray
        Frequencies [rad/s], odd multiples of ``resolution``.
    """
    k = np.logspace(0.0, math.log10(top / resolution), count)
    odd = 2.0 * np.round((k - 1.0) / 2.0) + 1.0
    return np.unique(odd) * resolution


@njit
def _septic(tau):
    """Septic smooth step s(tau) on [0, 1] and its first three derivatives (zero at both ends)."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0, 0.0
    t2 = tau * tau
    t3 = t2 * tau
    t4 = t3 * tau
    s = t4 * (35.0 - 84.0 * tau + 70.0 * t2 - 20.0 * t3)
    ds = t3 * (140.0 - 420.0 * tau + 420.0 * t2 - 140.0 * t3)
    dds = t2 * (420.0 - 1680.0 * tau + 2100.0 * t2 - 840.0 * t3)
    ddds = tau * (840.0 - 5040.0 * tau + 8400.0 * t2 - 4200.0 * t3)
    return s, ds, dds, ddds


@njit
def _injection_reference(t, ref, head, out):
    """The reference the wrapped law passes on: the run's own, or a ramp to a hold.

    ``head`` = [hold, theta_start, theta_hold, t_ramp, ...]: with hold = 1 the
    reference is the septic ramp from theta_start to theta_hold over t_ramp
    [s] and then constant (speed, acceleration and jerk continuous); with
    hold = 0 it is ``ref`` itself.  Written into ``out``.
    """
    if head[0] == 0.0:
        for i in range(4):
            out[i] = ref[i]
        return
    th0, th1, tr = head[1], head[2], head[3]
    s, ds, dds, ddds = _septic(t / tr)
    d = th1 - th0
    out[0] = th0 + d * s
    out[1] = d * ds / tr
    out[2] = d * dds / (tr * tr)
    out[3] = d * ddds / (tr * tr * tr)


@njit
def _multisine(t, head, lines):
    """The injection r(t) [V]: sum_k a_k sin(w_k (t - t_on) + phi_k) from t_on = head[4].

    ``lines`` = [w_1..w_K, a_1..a_K, phi_1..phi_K]; zero before t_on.
    """
    t_on = head[4]
    if t < t_on:
        return 0.0
    n = lines.size // 3
    r = 0.0
    for k in range(n):
        r += lines[n + k] * math.sin(lines[k] * (t - t_on) + lines[2 * n + k])
    return r


_WRAPPED: dict[object, Any] = {}


def _wrapped_law(inner):
    """The compiled law of the injection wrapper of ``inner`` (one per inner law and size)."""
    key = (inner.law, inner.parameters.size, inner.n_outputs)
    law = _WRAPPED.get(key)
    if law is not None:
        return law
    law_in = inner.law
    n_in = inner.parameters.size
    n_out = inner.n_outputs

    @njit(cache=False)
    def wrapped(t, xc, ref, meas, cp, y, dxc):
        head = cp[n_in:n_in + _HEAD]
        held = np.empty(4)
        _injection_reference(t, ref, head, held)
        law_in(t, xc, held, meas, cp[:n_in].copy(), y, dxc)
        r = _multisine(t, head, cp[n_in + _HEAD:])
        y[n_out] = y[0]
        y[n_out + 1] = y[1]
        y[n_out + 2] = r
        y[0] += head[5] * r
        y[1] += head[6] * r

    _WRAPPED[key] = wrapped
    return wrapped


def injection_controller(inner, *, loop, frequencies, amplitudes, phases, t_on, hold=None):
    """``inner`` wrapped so that it injects a multisine at the loop-break point ``loop``.

    Parameters
    ----------
    inner : Controller
        The controller whose loop is probed.
    loop : {"u1", "u2", "common", "differential"}
    frequencies, amplitudes, phases : array_like
        Lines of the multisine: w_k [rad/s], a_k [V], phi_k [rad].
    t_on : float
        Time the injection starts [s].
    hold : tuple of float, optional
        (theta_start [rad], theta_hold [rad], t_ramp [s]): the law sees a
        septic ramp from theta_start to theta_hold and then the held angle
        instead of the run's reference.  None: the run's reference.

    Returns
    -------
    Controller
        Same measurements and states as ``inner``; outputs those of
        ``inner`` (u1, u2 now include the injection) followed by
        :data:`FREST_OUTPUTS`.
    """
    loop = check_choice("loop", loop, tuple(LOOPS))
    b1, b2 = _DIRECTION[loop]
    head = np.zeros(_HEAD)
    if hold is not None:
        head[:4] = (1.0,) + tuple(float(v) for v in hold)
    head[4], head[5], head[6] = float(t_on), b1, b2
    lines = np.concatenate([np.asarray(v, dtype=float).ravel()
                            for v in (frequencies, amplitudes, phases)])
    cp = np.concatenate([inner.parameters, head, lines])
    clash = sorted(set(FREST_OUTPUTS) & set(inner.outputs))
    if clash:
        raise ParameterError(f"controller {inner.name!r} has outputs {clash}, the names the "
                             f"frequency response estimate adds; rename them")
    return Controller(f"{inner.name}+frest", _wrapped_law(inner), parameters=cp,
                      measurements=inner.measurements, states=inner.states,
                      outputs=tuple(inner.outputs) + FREST_OUTPUTS, x0=inner.x0,
                      state_scales=inner.state_scales, linear_states=inner.linear_states,
                      info={"inner": inner, "loop": loop})


@dataclass(frozen=True, eq=False)
class FrequencyResponseEstimate:
    """A loop transfer function estimated on the nonlinear loop, and the linear model's.

    Attributes
    ----------
    controller, loop : str
        The controller's name and the loop (:data:`erectctl.analysis.LOOPS`).
    angle_deg : float
        Erection angle of the hold, or the angle the reference passes [deg].
    motion : bool
        False: at a hold; True: in motion along the case-1 reference.
    amplitude : float
        Peak of the injected multisine [V].
    frequencies : ndarray
        The excited lines [rad/s].
    response : ndarray of complex
        Estimated L(jw) = -C/U [-].
    gain_db, phase_deg : ndarray
        Its gain [dB] and phase [deg], in (-180, 180].
    coherence : ndarray
        The smaller of the magnitude-squared coherences r -> u and r -> c
        of the broken channel, over the measured periods [-].
    linear_response, linear_gain_db, linear_phase_deg : ndarray
        The linear model's L(jw) at the same frequencies.
    linear_model : str
        Which linear model: the label of its treatment of the Coulomb and
        sign terms (:attr:`erectctl.analysis.nonsmooth.NonSmooth.label`),
        at rest at a hold, in motion along the reference.
    margins : dict
        Of the estimate, from :func:`control.stability_margins` on a
        :func:`control.frd` of the lines whose coherence reaches
        ``coherence_min``: ``gain_margin_db`` [dB], ``phase_margin_deg``
        [deg], ``gain_crossover``, ``phase_crossover`` [rad/s] (NaN when not
        within the lines), ``stability_margin`` (least |1 + L| on those
        lines), ``lines`` (how many were used), ``band`` [rad/s].
    linear_margins : dict
        Of the linear model: :func:`erectctl.analysis.margins` of the loop
        (its dense, pole-refined grid).
    linear_margins_on_lines : dict
        Of the linear model read like the estimate (same lines, same FRD),
        so that the two differ only by the response.
    coherence_min : float
        Coherence a line needs to enter the estimate's margins [-].
    window : tuple of float
        Start and end of the measured record [s].
    transient : int
        Periods of injection discarded before the record.
    angle_range_deg : tuple of float
        Least and largest erection angle over the record [deg].
    rod_speed_peak : float
        Largest |x_p1_dot|, |x_p2_dot| over the record [m/s].
    smoothing_widths : dict
        ``eps_v`` (seal friction) [m/s] and ``eps_f`` (load friction) [rad/s]
        of the plant, against which ``rod_speed_peak`` and the erection rate
        are read.
    u_peak : float
        Largest excursion of the broken channel's plant input from its
        drift over the record [V].
    drift : float
        Change of the erection angle over the record, trend of its period
        means [rad] (the hold drift; in motion, the motion itself).
    settle : float
        Time between the end of the ramp to the hold and the injection [s]
        (0 in motion).
    wall_time : float
        Time the estimate took, simulation included [s].
    """

    controller: str
    loop: str
    angle_deg: float
    motion: bool
    amplitude: float
    frequencies: np.ndarray
    response: np.ndarray
    coherence: np.ndarray
    linear_response: np.ndarray
    linear_model: str
    margins: dict
    linear_margins: dict
    linear_margins_on_lines: dict
    coherence_min: float
    window: tuple
    angle_range_deg: tuple
    rod_speed_peak: float
    smoothing_widths: dict
    u_peak: float
    drift: float
    settle: float
    transient: int
    wall_time: float
    gain_db: np.ndarray = field(init=False)
    phase_deg: np.ndarray = field(init=False)
    linear_gain_db: np.ndarray = field(init=False)
    linear_phase_deg: np.ndarray = field(init=False)

    def __post_init__(self):
        for name, H in (("", self.response), ("linear_", self.linear_response)):
            object.__setattr__(self, f"{name}gain_db", 20.0 * np.log10(np.abs(H)))
            object.__setattr__(self, f"{name}phase_deg", np.degrees(np.angle(H)))
        for name in ("frequencies", "response", "coherence", "linear_response", "gain_db",
                     "phase_deg", "linear_gain_db", "linear_phase_deg"):
            value = np.array(getattr(self, name))
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def gain_error_db(self) -> np.ndarray:
        """Estimated minus linear gain [dB]."""
        return self.gain_db - self.linear_gain_db

    @property
    def phase_error_deg(self) -> np.ndarray:
        """Estimated minus linear phase, wrapped into (-180, 180] [deg]."""
        return np.degrees(np.angle(self.response / self.linear_response))

    def as_dict(self) -> dict[str, object]:
        """A JSON-able dict: arrays as lists, non-finite floats as None.

        None stands for an infinite margin or a crossover outside the lines,
        as in the ``--json`` of ``erectctl linearize``.
        """
        out = {"controller": self.controller, "loop": self.loop, "angle_deg": self.angle_deg,
               "motion": self.motion, "amplitude": self.amplitude,
               "linear_model": self.linear_model, "coherence_min": self.coherence_min}
        for name in ("frequencies", "gain_db", "phase_deg", "coherence", "linear_gain_db",
                     "linear_phase_deg"):
            out[name] = [float(v) for v in getattr(self, name)]
        out["margins"] = dict(self.margins)
        out["linear_margins"] = dict(self.linear_margins)
        out["linear_margins_on_lines"] = dict(self.linear_margins_on_lines)
        out["window"] = list(self.window)
        out["angle_range_deg"] = list(self.angle_range_deg)
        out["rod_speed_peak"] = self.rod_speed_peak
        out["smoothing_widths"] = dict(self.smoothing_widths)
        out["u_peak"] = self.u_peak
        out["drift"] = self.drift
        out["settle"] = self.settle
        out["transient"] = self.transient
        out["wall_time"] = self.wall_time
        return json_safe(out)


def _check_frequencies(frequencies, resolution, dt):
    w = np.asarray(frequencies, dtype=float).ravel() if frequencies is not None else None
    if w is None:
        return default_frequencies(resolution)
    if w.size == 0 or not np.all(np.isfinite(w)) or np.any(w <= 0.0):
        raise ParameterError(f"frequencies = {frequencies!r} must be one or more positive "
                             f"finite numbers [rad/s]")
    k = w / resolution
    if np.any(np.abs(k - np.round(k)) > 1e-9 * k):
        bad = float(w[np.argmax(np.abs(k - np.round(k)))])
        raise ParameterError(f"frequencies: {bad:g} rad/s is not an integer multiple of "
                             f"resolution = {resolution:g} rad/s (the multisine is periodic "
                             f"in 2 pi / resolution)")
    top = _NYQUIST_FRACTION * math.pi / dt
    if w.max() > top:
        raise ParameterError(f"frequencies: {w.max():g} rad/s is above {top:g} rad/s, "
                             f"{_NYQUIST_FRACTION:g} of the Nyquist frequency of the record")
    if np.unique(np.round(k)).size != k.size:
        raise ParameterError("frequencies must not repeat a line")
    return np.sort(np.round(k) * resolution)


def _lines(w, resolution, amplitude, seed):
    """Equal-amplitude lines with random phases, scaled so that max |r| = ``amplitude``.

    The peak is taken over one period sampled 16 times per cycle of the
    highest line; of 20 random phase sets the one of least peak is kept.
    Returns (amplitudes [V], phases [rad]).
    """
    rng = np.random.default_rng(seed)
    tt = np.linspace(0.0, 2.0 * math.pi / resolution, int(16 * w.max() / resolution) + 64,
                     endpoint=False)
    best = None
    for _ in range(20):
        phi = rng.uniform(0.0, 2.0 * math.pi, w.size)
        peak = float(np.max(np.abs(np.sin(np.outer(tt, w) + phi).sum(axis=1))))
        if best is None or peak < best[0]:
            best = (peak, phi)
    peak, phi = best
    return np.full(w.size, amplitude / peak), phi


def _trend(x, n, periods, dt):
    """The straight line through the period means of ``x`` (the drift), sampled like ``x``."""
    means = x[:n * periods].reshape(periods, n).mean(axis=1)
    mids = (np.arange(periods) + 0.5) * n * dt
    slope, intercept = np.polyfit(mids, means, 1)
    return intercept + slope * dt * np.arange(x.size)


def loop_estimate(r, u, c, *, dt, period_samples, lines):
    """L(jw) = -S_rc / S_ru and the coherence from whole periods of a periodic injection.

    Parameters
    ----------
    r, u, c : array_like
        The injection, the broken channel's plant input and controller
        output [V], sampled every ``dt`` over a whole number of periods.
    dt : float
        Sampling interval [s].
    period_samples : int
        Samples per period of the injection.
    lines : array_like of int
        The excited harmonics (DFT bins of one period).

    Returns
    -------
    response : ndarray of complex
        L at the lines [-].
    coherence : ndarray
        The smaller of the coherences r -> u and r -> c at the lines [-].
    u : ndarray
        ``u`` with its drift removed (the line through its period means) [V].

    Notes
    -----
    The straight line through the period means of u and of c (a drift,
    which is not periodic) is removed first; the spectra are Welch's with a
    rectangular window of one period, no overlap and no further detrending
    (:func:`scipy.signal.csd`, :func:`scipy.signal.coherence`).
    """
    from scipy import signal

    n = int(period_samples)
    periods = len(r) // n
    if periods < 2 or len(r) != periods * n or len(u) != len(r) or len(c) != len(r):
        raise ParameterError(f"r, u and c must be the same whole number (at least 2) of "
                             f"periods of {n} samples; got {len(r)}, {len(u)}, {len(c)}")
    r, u, c = (np.asarray(x, dtype=float) for x in (r, u, c))
    u = u - _trend(u, n, periods, dt)
    c = c - _trend(c, n, periods, dt)
    opts = {"fs": 1.0 / dt, "window": "boxcar", "nperseg": n, "noverlap": 0, "detrend": False}
    _f, s_ru = signal.csd(r, u, **opts)
    _f, s_rc = signal.csd(r, c, **opts)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # bins the injection does not excite divide 0 by 0; only the lines are read
        _f, coh_u = signal.coherence(r, u, **opts)
        _f, coh_c = signal.coherence(r, c, **opts)
    k = np.asarray(lines, dtype=int)
    return -s_rc[k] / s_ru[k], np.minimum(coh_u[k], coh_c[k]), u


def _frd_margins(H, w, mask):
    """Margins of the FRD of the lines ``mask`` of the response H at w [rad/s]."""
    n = int(np.count_nonzero(mask))
    out = {"gain_margin_db": math.nan, "phase_margin_deg": math.nan,
           "gain_crossover": math.nan, "phase_crossover": math.nan,
           "stability_margin": math.nan, "lines": n,
           "band": [float(w[mask].min()), float(w[mask].max())] if n else [math.nan] * 2}
    if n < 2:
        return out
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, _sm, wpc, wgc, _wms = control.stability_margins(control.frd(H[mask], w[mask]))
    gm = float(gm)
    out.update(gain_margin_db=(20.0 * math.log10(gm) if 0.0 < gm < math.inf else
                               (math.inf if gm == math.inf else math.nan)),
               phase_margin_deg=float(pm), gain_crossover=float(wgc),
               phase_crossover=float(wpc),
               stability_margin=float(np.min(np.abs(1.0 + H[mask]))))
    return out


def _check_arguments(angle, loop, motion, amplitude, resolution, periods, settle,
                     coherence_min, rtol, seed):
    angle = check_real("angle", angle, lo=0.0, hi=math.pi / 2, lo_open=True, hi_open=True,
                       unit="rad")
    loop = check_choice("loop", loop, tuple(LOOPS))
    motion = check_bool("motion", motion)
    amplitude = check_real("amplitude", amplitude, lo=0.0, hi=AMPLITUDE_MAX, lo_open=True, unit="V")
    resolution = check_real("resolution", (2.0 if motion else 1.0) if resolution is None
                            else resolution, lo=0.05, hi=50.0, unit="rad/s")
    periods = check_int("periods", (2 if motion else 3) if periods is None else periods, 2, 20)
    settle = check_real("settle", settle, lo=0.0, hi=SETTLE_MAX, unit="s")
    coherence_min = check_real("coherence_min", coherence_min, lo=0.0, hi=1.0, lo_open=True,
                               hi_open=True)
    rtol = check_real("rtol", rtol, lo=1e-12, hi=1e-4)
    seed = check_int("seed", seed, 0, 2**32 - 1)
    return angle, loop, motion, amplitude, resolution, periods, settle, coherence_min, rtol, seed


def _timeline(traj, angle, params, *, motion, period, periods, transient, settle, dt):
    """(hold, t_on, t_final): the wrapper's hold ramp (or None) and the injection window [s]."""
    if not motion:
        th_start = float(rest_state(params)[0])
        t_ramp = 35.0 / 16.0 * (angle - th_start) / traj.spec.omega_max
        t_on = math.ceil((t_ramp + settle) / dt) * dt
        return (th_start, angle, t_ramp), t_on, t_on + (periods + transient) * period
    from scipy.optimize import brentq
    t_end = traj.duration
    if not float(traj(t_end)[0]) > angle:
        raise ParameterError(f"angle = {angle:g} rad is not passed by the case-1 reference")
    t_pass = brentq(lambda t: float(traj(t)[0]) - angle, 0.0, t_end, xtol=1e-9)
    t_on = math.floor((t_pass - (0.5 * periods + transient) * period) / dt) * dt
    t_final = t_on + (periods + transient) * period
    if t_on < 0.0 or t_final > t_end:
        raise ParameterError(
            f"periods = {periods} of 2 pi / resolution = {period:g} s ({transient} more for "
            f"the transient) centred on t = {t_pass:.3f} s, where the case-1 reference passes "
            f"{math.degrees(angle):g} deg, do not fit in the reference's [0, {t_end:.3f}] s; "
            f"lower periods or raise resolution")
    return None, t_on, t_final


def estimate_frequency_response(controller: str | Controller, *, angle: float,
                                loop: str = "common", motion: bool = False,
                                amplitude: float = 1e-2,
                                frequencies: ArrayLike | None = None,
                                resolution: float | None = None, periods: int | None = None,
                                transient: int | None = None, settle: float = 3.0,
                                baseline: bool = True, coherence_min: float = 0.9,
                                params: Parameters | None = None,
                                nominal: Parameters | None = None,
                                gains: (Gains | PIDGains | GainSet | Mapping[str, object]
                                        | None) = None,
                                rtol: float = 1e-8, seed: int = 0) -> FrequencyResponseEstimate:
    """The loop transfer function L(jw) measured on the compiled nonlinear closed loop.

    A periodic multisine r(t) is added at the plant input, at the break
    point ``loop`` of :func:`erectctl.analysis.margins`, in the closed loop
    of :func:`erectctl.simulate` (compiled engine); L(jw) = -C(jw)/U(jw) is
    estimated from the cross spectra of r with the broken channel's
    coordinate u of the plant input and c of the controller output
    (:func:`scipy.signal.csd`), and compared with the linear model's L at
    the same frequencies: at a hold the at-rest model, in motion the
    in-motion one (:mod:`erectctl.analysis.nonsmooth`).

    Parameters
    ----------
    controller : {"RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC"} or Controller
        A paper controller by name, or a user's
        :class:`~erectctl.controllers.protocol.Controller` (e.g. from
        :func:`erectctl.controllers.reference.load_controller`), run with its
        own parameters (``gains`` must then be None) and compared with the
        linear model of its loop, which needs its state at the hold
        (``hold_state``, or the least-squares state of
        :func:`erectctl.analysis.linearize`).
    angle : float
        Erection angle [rad], in (0, pi/2): of the hold, or (``motion``) the
        angle around whose passage the record is centred.
    loop : {"u1", "u2", "common", "differential"}
        The break point (:data:`erectctl.analysis.LOOPS`).
    motion : bool
        False: at a hold -- the controller sees a reference that ramps from
        the rest state to ``angle`` (a septic smooth step at the case-1
        reference's peak speed) and then stays there; the injection starts
        ``settle`` s after the ramp.  True: along the case-1 reference, the
        record centred on the time it passes ``angle``.
    amplitude : float
        Peak of the injection r [V], in (0, ``AMPLITUDE_MAX``].  The
        default 0.01 V is above the integrator's noise floor on every line
        (at 1 mV RISE-TAS's 1 rad/s line, where |1 + L| ~ 2500 leaves about
        4e-8 V at the plant input, has coherence 0.64 and errs by 4 dB) and
        keeps the rods below 0.1 eps_v at the 30 deg hold (RISE-TAS 8e-6 m/s,
        PID-CC 2e-4 m/s).
    frequencies : array_like, optional
        The lines [rad/s], integer multiples of ``resolution``, at most a
        quarter of the record's Nyquist frequency (default
        :func:`default_frequencies`: odd harmonics, log-spaced up to 1000 rad/s).
    resolution : float, optional
        Base frequency w0 [rad/s], in [0.05, 50]: the multisine's period is
        2 pi / w0 (default 1 at a hold, 2 in motion, so that the record of a
        motion spans about 30 deg of erection rather than 60).
    periods : int, optional
        Measured periods, in [2, 20] (default 3 at a hold, 2 in motion).
    transient : int, optional
        Periods of injection discarded before the record, in [1, 100]: the
        loop's response to the start of the injection must have died out
        (default: at a hold, the periods that cover nine time constants of
        the slowest pole of the linear closed loop -- 8 of 6.3 s for PID-CC
        at 30 deg, whose -0.19 +- 0.94j decays in 5.3 s, 2 for RISE-TAS;
        in motion 1, the record must stay near the angle).
    settle : float
        Time between the end of the ramp and the start of the injection at a
        hold [s], in [0, 120]; the ``transient`` periods follow, so the
        record starts settle + transient periods after the ramp.
    baseline : bool
        True (default): run the same loop a second time without the
        injection and subtract its u and c from the probed run's before the
        spectra, so that what the probe did not cause (the transient of the
        ramp, the motion's own commands) is removed, not only its trend.
    coherence_min : float
        Coherence a line needs to enter the estimate's margins, in (0, 1).
    params, nominal, gains
        As in :func:`erectctl.simulate`.
    rtol : float
        Relative tolerance of the integrator (default 1e-8: the probe moves
        the pressures by 1e3-1e4 Pa on 1e7 Pa).
    seed : int
        Seed of the random phases.

    Returns
    -------
    FrequencyResponseEstimate

    Raises
    ------
    ParameterError
        Before any simulation, for any argument outside its range (the
        message names it and the bound), frequencies that are not multiples
        of ``resolution``, or a motion record that does not fit in the
        reference; for a Controller whose outputs take the names of
        :data:`FREST_OUTPUTS`.
    HoldStateError
        Before any simulation, for a Controller that has no state at the
        hold of ``angle`` (no ``hold_state`` and no state at which the held
        law gives the hold's commands and rests): the message says how to
        give one (``hold_state=f``).
    RuntimeError
        If the run stops early (the integrator fails).

    Notes
    -----
    **Signal.** A random-phase multisine with equal amplitudes on odd
    harmonics of w0 (log-spaced), the phases drawn from ``seed``, the best
    of 20 draws for the crest factor.  All lines in one record (a stepped
    sine needs one settling per frequency); periodic, so a rectangular
    window over whole periods has no leakage and each line sits on one DFT
    bin; odd harmonics, so second-order distortion (a friction or valve
    asymmetry) falls on even lines, not on the excited ones.  The record is
    sampled with 8192 samples per period.

    **Estimator.** L = -S_rc / S_ru, the cross spectra averaged over the
    measured periods; r is known exactly, so noise or distortion
    uncorrelated with r does not bias it.  Before the spectra, the run
    without injection is subtracted (``baseline``): the simulation is
    deterministic, so this removes the ramp's transient and, in motion,
    the commands that follow the reference, to the extent that the loop
    superposes; then the straight line through the period means of u and c
    (a drift left over) is removed.

    **Coherence.** The smaller of the coherences r -> u and r -> c
    (:func:`scipy.signal.coherence`, rectangular window, one period per
    segment).  It is lowered by what is not periodic in the period of the
    multisine: drift left after the trend, time variation in motion, limit
    cycles.  Odd-order distortion of the excited lines is periodic and does
    *not* lower it; it shows as amplitude dependence of the estimate (run
    two amplitudes).

    **Assumptions.** The loop is the continuous-time loop of the compiled
    engine, with the disturbance moment d(t) off (it would sit on the
    1 rad/s line); the probe is small enough for the pumps not to saturate
    (``u_peak`` tells); at a hold the reference is held constant, so the
    estimate is of the same loop as :func:`erectctl.analysis.linearize`'s,
    and it agrees with that at-rest linear model only while the rod speeds
    stay well inside the smoothing widths of the Coulomb terms
    (``rod_speed_peak`` against ``smoothing_widths``).  In motion the loop
    is time-varying; the estimate averages it over the record
    (``angle_range_deg``), and the linear model it is compared with is the
    in-motion one at the centre of the record (the Coulomb slopes at the
    reference's speed there, :mod:`erectctl.analysis.nonsmooth`).
    """
    start = time.perf_counter()
    (angle, loop, motion, amplitude, resolution, periods, settle, coherence_min, rtol,
     seed) = _check_arguments(angle, loop, motion, amplitude, resolution, periods, settle,
                              coherence_min, rtol, seed)
    baseline = check_bool("baseline", baseline)
    if transient is not None:
        transient = check_int("transient", transient, 1, 100)
    period = 2.0 * math.pi / resolution
    dt = period / _SAMPLES_PER_PERIOD
    w = _check_frequencies(frequencies, resolution, dt)
    params, nominal = resolve_models(params, nominal)
    traj = build_trajectory(TrajectorySpec.for_case(1, nominal))
    inner = resolve_controller(controller, params, nominal, gains=gains, traj=traj)
    deg = math.degrees(angle)
    # The paper's laws by name, so that the treatment reaches their gains and
    # nominal model (a Controller object keeps its own).
    treatment = "in_motion" if motion else "at_rest"
    by_name = controller if isinstance(controller, str) else inner
    try:
        lin_all = margins(angle, by_name, params, nominal=nominal, gains=gains,
                          treatment=treatment)
    except HoldStateError as exc:
        raise HoldStateError(f"the frequency response estimate needs the linear model of "
                             f"the loop at the hold (it is compared with it and sets the "
                             f"transient): {exc}") from None
    if transient is None:
        transient = 1 if motion else math.ceil(
            _settling_time(lin_all["closed_loop_max_real"]) / period)
    hold, t_on, t_final = _timeline(traj, angle, params, motion=motion, period=period,
                                    periods=periods, transient=transient, settle=settle,
                                    dt=dt)
    amps, phases = _lines(w, resolution, amplitude, seed)
    n = _SAMPLES_PER_PERIOD
    i0 = round(t_on / dt) + transient * n
    sl = slice(i0, i0 + periods * n)
    coord = _COORDINATE[loop]

    def record(line_amplitudes):
        probe = injection_controller(inner, loop=loop, frequencies=w,
                                     amplitudes=line_amplitudes, phases=phases, t_on=t_on,
                                     hold=hold)
        run = simulate(probe, case=1, params=params, nominal=nominal, t_final=t_final,
                       dt=dt, rtol=rtol, disturbance=False)
        # The run is judged against the case-1 reference, which a hold leaves and
        # a motion record does not finish: only the integrator's failure counts.
        failed = [wn.message for wn in run.warnings if wn.kind == "integration_failed"]
        if failed:
            raise RuntimeError("the probed run failed: " + "; ".join(failed))
        sig = run.signals
        return (run, np.asarray(sig["frest_r"][sl]),
                coord[0] * sig["u1"][sl] + coord[1] * sig["u2"][sl],
                coord[0] * sig["frest_c1"][sl] + coord[1] * sig["frest_c2"][sl])

    run, r, u, c = record(amps)
    if baseline:
        _run0, _r0, u0, c0 = record(np.zeros_like(amps))
        u, c = u - u0, c - c0
    s = run.signals
    H, coherence, u = loop_estimate(r, u, c, dt=dt, period_samples=n,
                                    lines=np.round(w / resolution).astype(int))
    lin = bode_data(by_name, [deg], params, loops=(loop,), omega=w, nominal=nominal,
                    gains=gains, treatment=treatment).curves[0][0]
    lin_margins = lin_all["loops"][loop]
    mask = coherence >= coherence_min
    theta = np.asarray(s["theta"][sl])
    speed = max(float(np.max(np.abs(s["xp1_dot"][sl]))), float(np.max(np.abs(s["xp2_dot"][sl]))))
    drift = _trend(theta, n, periods, dt)
    return FrequencyResponseEstimate(
        controller=inner.name, loop=loop, angle_deg=deg, motion=motion, amplitude=amplitude,
        frequencies=w, response=H, coherence=coherence, linear_response=np.asarray(lin),
        linear_model=lin_all["model"]["label"], margins=_frd_margins(H, w, mask),
        linear_margins={key: lin_margins[key] for key in (
            "gain_margin_db", "phase_margin_deg", "gain_crossover", "phase_crossover",
            "stability_margin", "disk_margin", "open_loop_unstable_poles")},
        linear_margins_on_lines=_frd_margins(np.asarray(lin), w, mask),
        coherence_min=coherence_min, window=(float(run.time[sl][0]), float(run.time[sl][-1])),
        angle_range_deg=(math.degrees(float(theta.min())), math.degrees(float(theta.max()))),
        rod_speed_peak=speed,
        smoothing_widths={"eps_v": float(params.cylinder.eps_v),
                          "eps_f": float(params.load.eps_f)},
        u_peak=float(np.max(np.abs(u))), drift=float(drift[-1] - drift[0]),
        settle=0.0 if motion else float(settle), transient=int(transient),
        wall_time=time.perf_counter() - start)
