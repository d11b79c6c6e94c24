"""Limit cycles predicted by describing functions, and measured in runs.

The loops are smooth at a hold, but two non-smooth elements act on them in
motion: the Coulomb friction of the load and of the cylinder seals, and the
pumps' command saturation.  Each is split off as a nonlinearity N around a
linear part H taken from the loop linearized at a hold, and the harmonic
balance 1 + N(A) H(jw) = 0, with N python-control's numerical describing
function of the model's own (smoothed) nonlinearity
(:func:`control.describing_function`), gives the amplitude A and frequency
w of any limit cycle, or none.  Both nonlinearities are single valued, so N
is real and the balance lives on the phase crossovers of H, where it is
solved exactly (brentq) rather than by intersecting sampled curves:

* **Coulomb friction.**  The linear part is the closed loop (controller,
  reference held at the hold) from a moment d opposing the erection to the
  erection rate theta_dot, linearized with the Coulomb terms removed (their
  slope at zero speed is a viscous damping that only exists for speeds
  below the smoothing widths).  The nonlinearity is the friction moment they
  produce for common-mode motion, x_p1_dot = x_p2_dot = tau theta_dot:
  f(theta_dot) = A_f S_f(theta_dot) + tau (F_c1 + F_c2) S_v(tau theta_dot),
  with the model's own smoothed shapes.  A is the amplitude of theta_dot
  [rad/s]; the angle swings by A / w [rad].
* **Pump saturation.**  The linear part is the loop broken at the common
  pump command (:func:`erectctl.analysis.margins`' "common" loop); the
  nonlinearity is the saturation at the margin the hold leaves,
  u_max - |u_hold|.  A limit cycle needs -1/N(A) (the real axis left of -1)
  to meet H: only a loop with a gain margin below 1 can.

A predicted cycle is stable (the one a run would show) if a slightly larger
amplitude leaves the quasi-linear loop 1 + N(A) H stable and a slightly
smaller one unstable (Loeb's criterion, checked on the eigenvalues).
:func:`oscillation` measures the amplitude and frequency of a simulated
signal for the comparison.

Layer: analysis.
"""

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._lazy import control
from ..controllers.gainfile import GainSet
from ..controllers.gains import Gains, PIDGains
from ..controllers.protocol import Controller
from .._validate import check_real
from ..controllers.nominal import resolve_models
from ..errors import OperatingPointError, ParameterError
from ..model.kinematics import lever_arm
from ..model.parameters import Parameters, resolve_parameters
from .frequency import MODE_T, MODE_TINV, close_channels, scaled_realisation
from .linear import linear_model
from .operating import REDUCED_STATE_NAMES

__all__ = ["friction_loop", "friction_nonlinearity", "LimitCycle", "limit_cycles",
           "limit_cycle_table", "describing_locus", "loop_mode", "oscillation",
           "NONLINEARITIES"]

#: The nonlinearities :func:`limit_cycles` knows.
NONLINEARITIES = ("coulomb", "saturation")
#: Relative amplitude step of Loeb's stability check [-].
_LOEB_STEP = 0.05


def _without_coulomb(params):
    return params.replace(load={"A_f": 0.0}, cylinder={"Fc1": 0.0, "Fc2": 0.0})


def friction_nonlinearity(theta0, params=None, speed=0.0):
    """The common-mode Coulomb friction moment about a speed, at the angle ``theta0``.

    Parameters
    ----------
    theta0 : float
        Angle [rad] (it sets the lever arm tau).
    params : Parameters, optional
    speed : float
        The erection rate about which the motion oscillates [rad/s]: 0 at a
        hold, the reference's speed in motion.

    Returns
    -------
    f : callable
        The increment f(speed + x) - f(speed) of the friction moment [N m] as a
        function of the oscillation x of theta_dot [rad/s], built from the
        model's smoothed shapes (widths ``load.eps_f`` and ``cylinder.eps_v``).
        In motion the friction switches only when the oscillation reaches
        the speed, which is what makes the cycle stick-slip.
    amplitude : float
        A_f + tau (F_c1 + F_c2) [N m].
    """
    params = resolve_parameters(params)
    tau = float(lever_arm(float(theta0), params.mechanism.geometry)[0])
    ld, cyl = params.load, params.cylinder
    Fc = cyl.Fc1 + cyl.Fc2
    v0 = float(speed)

    def moment(v):
        return ld.A_f * np.tanh(v / ld.eps_f) + tau * Fc * np.tanh(tau * v / cyl.eps_v)

    base = moment(v0)

    def f(x):
        return moment(v0 + np.asarray(x, dtype=float)) - base

    return f, ld.A_f + tau * Fc


def friction_loop(theta0, controller, params=None, *, gains=None, nominal=None):
    """The closed loop from a moment opposing the erection to theta_dot, without Coulomb.

    Parameters
    ----------
    theta0 : float
        Hold angle [rad].
    controller : str or Controller
    params : Parameters, optional
        The plant (its Coulomb terms are removed here).
    gains, nominal
        Of a paper controller by name; the nominal model defaults to
        :func:`erectctl.nominal_parameters` of the full ``params`` (the
        controller keeps what it believes).

    Returns
    -------
    control.StateSpace
        SISO, input ``d`` [N m] (opposing erection), output ``theta_dot``
        [rad/s]; positive feedback of the friction moment closes it
        (d = f(theta_dot)).
    """
    params, nominal = resolve_models(params, nominal)
    bare = _without_coulomb(params)
    loop = linear_model(theta0, controller, bare, gains=gains, nominal=nominal)
    plant = linear_model(theta0, None, bare)
    A, B, C, D = scaled_realisation((loop.A, loop.B, loop.C, loop.D), loop.x_scale)
    Ac, _Bc, _Cc, _Dc = close_channels((A, B, C, D), [0, 1])
    n_plant = len(REDUCED_STATE_NAMES)
    b_d = np.zeros(A.shape[0])
    b_d[:n_plant] = plant.B[:, 2] / loop.x_scale[:n_plant]
    c = np.zeros((1, A.shape[0]))
    i = REDUCED_STATE_NAMES.index("theta_dot")
    c[0, i] = loop.x_scale[i]
    return control.ss(Ac, b_d[:, None], c, np.zeros((1, 1)), inputs=["d"],
                      outputs=["theta_dot"],
                      name=f"friction loop at {math.degrees(theta0):g} deg".replace(".", "_"))


@dataclass(frozen=True)
class LimitCycle:
    """A limit cycle predicted by the harmonic balance.

    Attributes
    ----------
    nonlinearity : str
        ``"coulomb"`` or ``"saturation"``.
    amplitude : float
        Amplitude of the nonlinearity's input: theta_dot [rad/s] (Coulomb)
        or the common pump command [V] (saturation).
    frequency : float
        [rad/s].
    angle_amplitude_deg : float
        Amplitude of the angle oscillation [deg] (Coulomb: amplitude / frequency).
    stable : bool
        Loeb's criterion: True where a run would settle on it.
    """

    nonlinearity: str
    amplitude: float
    frequency: float
    angle_amplitude_deg: float
    stable: bool

    @property
    def frequency_hz(self) -> float:
        """[Hz]."""
        return self.frequency / (2.0 * math.pi)


def _phase_crossovers(H, omega):
    """Frequencies where H(jw) crosses the negative real axis [rad/s] (refined by brentq)."""
    from scipy.optimize import brentq

    def im(w):
        return float(np.imag(np.asarray(H(1j * w)).ravel()[0]))

    h = np.asarray(H(1j * omega)).ravel()
    found = []
    for k in np.flatnonzero(np.sign(h.imag[:-1]) != np.sign(h.imag[1:])):
        w = brentq(im, omega[k], omega[k + 1], xtol=1e-12 * omega[k])
        if np.real(np.asarray(H(1j * w)).ravel()[0]) < 0.0:
            found.append(w)
    return found


def _harmonic_balance(H, F, amplitudes, omega):
    """Solutions (A, w) of 1 + N(A) H(jw) = 0 for a single-valued nonlinearity F.

    Its describing function N (:func:`control.describing_function`) is
    real, so the balance needs H(jw) on the negative real axis: at each
    phase crossover w_k, the amplitudes with N(A) = -1 / H(jw_k) are found
    on the grid ``amplitudes`` and refined by brentq.
    """
    from scipy.optimize import brentq

    crossovers = _phase_crossovers(H, omega)
    if not crossovers:
        return []
    n = np.array([_df(F, a) for a in amplitudes])
    found = []
    for w in crossovers:
        target = -1.0 / float(np.real(np.asarray(H(1j * w)).ravel()[0]))
        g = n - target
        for k in np.flatnonzero(np.sign(g[:-1]) * np.sign(g[1:]) < 0):
            a = brentq(lambda x: _df(F, x) - target, amplitudes[k], amplitudes[k + 1],
                       xtol=1e-10 * amplitudes[k])
            found.append((float(a), float(w)))
    return found


def _df(F, amplitude):
    """The (real, for a single-valued F) describing function of F at ``amplitude``."""
    return float(np.real(np.asarray(control.describing_function(F, amplitude)).ravel()[0]))


def _quasi_linear_stable(H, gain):
    """Is the loop of the SISO ``H`` closed through the static gain ``gain`` (negative
    feedback) stable?"""
    A, B, C, D = H.A, H.B, H.C, H.D
    Acl = A - B @ np.atleast_2d(gain / (1.0 + gain * D[0, 0])) @ C
    return bool(np.all(np.linalg.eigvals(Acl).real < 0.0))


def _loeb_stable(H, F, amplitude):
    """Loeb's criterion: a slightly larger amplitude decays, a slightly smaller one grows."""
    return (_quasi_linear_stable(H, _df(F, amplitude * (1.0 + _LOEB_STEP)))
            and not _quasi_linear_stable(H, _df(F, amplitude * (1.0 - _LOEB_STEP))))


def _coulomb_parts(theta0, controller, params, gains, nominal, speed):
    """H (negative feedback), the nonlinearity, its amplitude grid and A_f + tau F_c."""
    L = friction_loop(theta0, controller, params, gains=gains, nominal=nominal)
    f, amp = friction_nonlinearity(theta0, params, speed)
    # positive feedback d = f(theta_dot): negative feedback of H = -L
    H = -L
    eps = min(params.load.eps_f, params.cylinder.eps_v)
    low = abs(speed) * (1.0 + 1e-6) if speed > 0.0 else 0.3 * eps
    return H, f, np.geomspace(low, 10.0, 400), amp


def _saturation_parts(theta0, controller, params, gains, nominal, speed):
    """H (negative feedback), the saturation, its amplitude grid and the margin [V]."""
    lin = linear_model(theta0, controller, params, gains=gains, nominal=nominal)
    A, B, C, D = scaled_realisation((lin.A, lin.B, lin.C, lin.D), lin.x_scale)
    # common mode, loop broken at u_c: G = break-point system, L = -G
    Bm, Cm, Dm = B @ MODE_T, MODE_TINV @ C, MODE_TINV @ D @ MODE_T
    A2, B2, C2, D2 = close_channels((A, Bm, Cm, Dm), [1])
    H = control.ss(A2, B2, -C2, -D2)
    margin = params.pump.u_max - float(np.max(np.abs(lin.op.u)))
    sat = control.saturation_nonlinearity(margin)
    return H, sat, np.geomspace(margin * 1.0001, 1e3 * margin, 400), margin


_PARTS = {"coulomb": _coulomb_parts, "saturation": _saturation_parts}


def _cycles(nonlinearity, theta0, controller, params, gains, nominal, omega, speed):
    H, F, amplitudes, _level = _PARTS[nonlinearity](theta0, controller, params, gains,
                                                    nominal, speed)
    found = []
    for a, w in _harmonic_balance(H, F, amplitudes, omega):
        angle = math.degrees(a / w) if nonlinearity == "coulomb" else math.nan
        found.append(LimitCycle(nonlinearity, a, w, angle, _loeb_stable(H, F, a)))
    return found


def _check_call(nonlinearity, params, omega, speed):
    if nonlinearity not in NONLINEARITIES:
        raise ParameterError(f"nonlinearity = {nonlinearity!r} is not one of "
                             f"{list(NONLINEARITIES)}")
    params = resolve_parameters(params)
    omega = np.logspace(-2.0, 3.0, 4000) if omega is None else np.asarray(omega, float)
    return params, omega, check_real("speed", speed, lo=0.0, unit="rad/s")


def limit_cycles(theta0: float, controller: str | Controller, params: Parameters | None = None, *,
                 nonlinearity: str = "coulomb", speed: float = 0.0,
                 gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
                 nominal: Parameters | None = None,
                 omega: ArrayLike | None = None) -> list[LimitCycle]:
    """The limit cycles the describing function predicts at the hold of ``theta0``.

    Parameters
    ----------
    theta0 : float
        Hold angle [rad], in (0, pi/2).
    controller : str or Controller
    params : Parameters, optional
    nonlinearity : {"coulomb", "saturation"}
    speed : float
        Coulomb only: the erection rate the oscillation rides on [rad/s]
        (0: at the hold; the reference's speed at theta0: in motion).
    gains, nominal
        Of a paper controller given by name (``gains``: a
        :class:`erectctl.GainSet` or the controller's gains dataclass).
    omega : array_like, optional
        Frequencies searched for phase crossovers [rad/s] (default 4000
        points from 1e-2 to 1e3 rad/s).

    Returns
    -------
    list of LimitCycle
        Empty if the harmonic balance has no solution.

    Raises
    ------
    OperatingPointError
        If there is no hold at theta0.
    ParameterError
        For an unknown nonlinearity.
    """
    params, omega, speed = _check_call(nonlinearity, params, omega, speed)
    return _cycles(nonlinearity, float(theta0), controller, params, gains, nominal, omega,
                   speed)


def describing_locus(theta0: float, controller: str | Controller,
                     params: Parameters | None = None, *, nonlinearity: str = "coulomb",
                     speed: float = 0.0,
                     gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
                     nominal: Parameters | None = None,
                     omega: ArrayLike | None = None) -> dict[str, Any]:
    """The two loci of the harmonic balance: H(jw) and -1/N(A), with the cycles they give.

    Parameters
    ----------
    As :func:`limit_cycles`.

    Returns
    -------
    dict
        ``omega`` [rad/s] (the search grid, refined around each cycle's
        frequency) and ``H`` (complex, the linear part on ``omega``);
        ``amplitude`` (the amplitude grid of the nonlinearity's input: theta_dot
        [rad/s] or u_c [V]) and ``minus_inverse_N`` (-1/N(A), real; inf where
        N = 0); ``cycles`` (:func:`limit_cycles`); ``nonlinearity``; ``level``
        (A_f + tau F_c [N m], or the saturation margin [V]).
    """
    params, omega, speed = _check_call(nonlinearity, params, omega, speed)
    H, F, amplitudes, level = _PARTS[nonlinearity](float(theta0), controller, params, gains,
                                                   nominal, speed)
    n = np.array([_df(F, a) for a in amplitudes])
    with np.errstate(divide="ignore"):
        inv = np.where(n != 0.0, -1.0 / np.where(n != 0.0, n, 1.0), -np.inf)
    found = _cycles(nonlinearity, float(theta0), controller, params, gains, nominal, omega,
                    speed)
    # the crossings are sharp resonances: sample H densely around each
    dense = [np.linspace(0.9 * c.frequency, 1.1 * c.frequency, 801) for c in found]
    omega = np.unique(np.concatenate([omega] + dense))
    return {"omega": omega, "H": np.asarray(H(1j * omega)).ravel(), "amplitude": amplitudes,
            "minus_inverse_N": inv, "cycles": found, "nonlinearity": nonlinearity,
            "level": level}


def loop_mode(theta0: float, controller: str | Controller, frequency: float, *,
              params: Parameters | None = None,
              gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
              nominal: Parameters | None = None) -> complex:
    """The eigenvalue of the friction loop (no Coulomb) nearest j ``frequency``.

    The loop's own mode at a predicted cycle's frequency: its real part says
    whether, with the friction not switching (N = 0), an oscillation there
    grows (> 0) or decays.

    Parameters
    ----------
    theta0 : float
        Hold angle [rad].
    controller : str or Controller
    frequency : float
        [rad/s].
    params, gains, nominal
        As :func:`friction_loop`.

    Returns
    -------
    complex
        The eigenvalue [1/s] with non-negative imaginary part.
    """
    L = friction_loop(theta0, controller, params, gains=gains, nominal=nominal)
    ev = np.linalg.eigvals(L.A)
    ev = ev[ev.imag >= 0.0]
    return complex(ev[int(np.argmin(np.abs(ev - 1j * float(frequency))))])


def limit_cycle_table(angles_deg: Sequence[float], controllers: Sequence[str | Controller],
                      params: Parameters | None = None, *,
                      nonlinearities: Sequence[str] = NONLINEARITIES,
                      omega: ArrayLike | None = None,
                      gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
                      speed: Callable[..., float] | None = None) -> list[dict[str, Any]]:
    """Rows of the predicted limit cycles over angles, controllers and nonlinearities.

    Parameters
    ----------
    angles_deg : sequence of float
        Hold angles [deg].
    controllers : sequence of str or Controller
    params : Parameters, optional
    nonlinearities : sequence of str
        Of :data:`NONLINEARITIES`.
    omega : array_like, optional
        As :func:`limit_cycles`.
    gains : GainSet, optional
        The gains of the paper's controllers (default: the paper's).
    speed : callable, optional
        ``speed(angle_deg)`` -> the erection rate the Coulomb cycle rides on
        [rad/s] (default 0: at the hold); the saturation rows ignore it.

    Returns
    -------
    list of dict
        ``controller``, ``angle_deg``, ``nonlinearity``, ``speed`` [rad/s],
        ``cycles`` (the :class:`LimitCycle` list; empty: none predicted) or
        ``error`` (no hold).
    """
    params = resolve_parameters(params)
    rows = []
    for name in controllers:
        for deg in angles_deg:
            for nl in nonlinearities:
                v = float(speed(float(deg))) if (speed is not None and nl == "coulomb") else 0.0
                row = {"controller": getattr(name, "name", name), "angle_deg": float(deg),
                       "nonlinearity": nl, "speed": v}
                try:
                    row["cycles"] = limit_cycles(math.radians(float(deg)), name, params,
                                                 nonlinearity=nl, omega=omega, speed=v,
                                                 gains=gains)
                except OperatingPointError as exc:
                    row["error"] = str(exc)
                rows.append(row)
    return rows


def oscillation(t: ArrayLike, signal: ArrayLike,
                mask: ArrayLike | None = None) -> tuple[float, float]:
    """Dominant frequency [Hz] and amplitude of a sampled signal.

    The mean and linear trend are removed; the frequency is the largest
    peak of the spectrum (Hann window, parabolic interpolation between
    bins), the amplitude half the spread between the 2nd and 98th
    percentiles of the detrended signal.

    Returns
    -------
    (float, float)
        Frequency [Hz] and amplitude [unit of ``signal``]; NaN, NaN for
        fewer than 32 samples.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(signal, dtype=float)
    if mask is not None:
        t, y = t[np.asarray(mask)], y[np.asarray(mask)]
    if y.size < 32:
        return math.nan, math.nan
    y = y - np.polyval(np.polyfit(t - t[0], y, 1), t - t[0])
    dt = float(np.median(np.diff(t)))
    spec = np.abs(np.fft.rfft(y * np.hanning(y.size)))
    k = 1 + int(np.argmax(spec[1:]))
    shift = 0.0
    if 1 <= k < spec.size - 1:
        a, b, c = np.log(spec[k - 1:k + 2] + 1e-300)
        den = a - 2.0 * b + c
        shift = 0.5 * (a - c) / den if den != 0.0 else 0.0
    freq = (k + shift) / (y.size * dt)
    lo, hi = np.percentile(y, [2.0, 98.0])
    return float(freq), float(0.5 * (hi - lo))
