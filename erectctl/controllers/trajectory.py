"""Reference erection trajectory x1d(t): constant power, jerk-limited, C^3.

The load is erected from theta = 0 to ``theta_end`` = pi/2 [rad] as fast as
four caps allow: the hydraulic power P = M_g(x1d) dx1d with the gravity moment
M_g(theta) = m g L8 cos(beta2 + theta) [N m], the speed, the acceleration and
the jerk.  The profile is

1. ``ramp``:  acceleration rises from rest to a_max and drops again so that
   the motion joins the constant-power curve with matching speed,
   acceleration and jerk;
2. ``power``: dx1d = P_max / M_g(x1d), which has the closed form
   sin(beta2 + x1d) = sin(beta2 + theta_1) + P_max (t - t_1) / (m g L8);
3. ``leave``: the acceleration falls from its constant-power value to zero,
   the speed reaching omega_max (or a lower peak, if the power cap leaves no
   room for omega_max before braking);
4. ``cruise`` at omega_max (if there is room);
5. ``brake``: a jerk-limited stop at theta_end.

Every change of acceleration is a cubic in time whose end values and end
slopes (jerks) match its neighbours, so the jerk is continuous and the
profile is C^3 (Assumption 1 of Zhu et al. 2022).  The result is stored as a
piecewise septic (degree 7) Hermite polynomial that matches x1d and its first
three derivatives at every knot; the polynomial pieces of the plan are
reproduced exactly and the constant-power phase is subdivided finely.
:func:`reference_eval` evaluates it from compiled code.  The construction and
the chosen jerk caps are documented in ``docs/trajectory.md``; the
python-control block of a trajectory is :func:`erectctl.blocks.trajectory`.

Layer: controllers (the reference is part of the controller).  Imports
nothing above the model layer.

Examples
--------
>>> import numpy as np
>>> from erectctl.controllers.trajectory import reference, trajectory_duration
>>> T = trajectory_duration(1)
>>> reference(np.array([0.0, T]), case=1)[0]
array([0.        , 1.57079633])
"""

import functools
import math
from dataclasses import dataclass, field, fields

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq

from .._jit import njit
from .._validate import check_real
from ..errors import ParameterError
from ..model.parameters import Parameters

__all__ = ["TrajectorySpec", "Trajectory", "build_trajectory", "reference_eval",
           "reference_from",
           "reference", "trajectory_duration", "CASE_LIMITS",
           "OUTPUTS"]

#: Output names of the reference block, in the order of :func:`reference_eval`.
OUTPUTS = ("x1d", "dx1d", "ddx1d", "dddx1d")

#: Caps of the two erection cases of the paper, Section 5: omega_max [rad/s]
#: and a_max [rad/s^2] are the paper's peak values; P_max [W] and j_max
#: [rad/s^3] are this package's choices (see ``docs/trajectory.md``).
CASE_LIMITS = {
    1: dict(omega_max=0.094, a_max=0.033, j_max=0.05, P_max=18e3),
    2: dict(omega_max=0.133, a_max=0.045, j_max=0.1, P_max=25e3),
}

#: Longest knot interval inside the constant-power phase [s].
_POWER_STEP = 0.1
#: Phases shorter than this are dropped from the knots [s].
_MIN_PIECE = 1e-9
#: The constant-power phase is left before its jerk reaches this share of j_max.
_JERK_MARGIN = 0.99


def _spec_field(default, unit, doc, lo=0.0, hi=math.inf, hi_open=True):
    return field(default=default, metadata=dict(unit=unit, doc=doc, lo=lo, hi=hi,
                                                hi_open=hi_open))


@dataclass(frozen=True)
class TrajectorySpec:
    """Caps and load data that define the reference trajectory.

    Parameters
    ----------
    omega_max : float
        Speed cap [rad/s].
    a_max : float
        Acceleration cap, both signs [rad/s^2].
    j_max : float
        Jerk cap, both signs [rad/s^3].
    P_max : float
        Cap on the lifting power M_g(x1d) dx1d [W].
    m : float
        Mass of the load [kg].
    g : float
        Gravitational acceleration [m/s^2].
    L8 : float
        Distance from the pivot O to the centre of mass G [m].
    beta2 : float
        Angle COG [rad]; must keep M_g = m g L8 cos(beta2 + theta) positive
        on [0, theta_end], i.e. lie in (-pi/2, pi/2 - theta_end).
    theta_end : float
        Final erection angle, in (0, pi/2] [rad].

    Raises
    ------
    ParameterError
        If a value is not a finite real number inside its range; the message
        names the field (``trajectory.<name>``), the value and the range.

    See Also
    --------
    build_trajectory, TrajectorySpec.for_case
    """

    omega_max: float = _spec_field(CASE_LIMITS[1]["omega_max"], "rad/s", "speed cap")
    a_max: float = _spec_field(CASE_LIMITS[1]["a_max"], "rad/s^2", "acceleration cap")
    j_max: float = _spec_field(CASE_LIMITS[1]["j_max"], "rad/s^3", "jerk cap")
    P_max: float = _spec_field(CASE_LIMITS[1]["P_max"], "W", "lifting-power cap")
    m: float = _spec_field(10_000.0, "kg", "mass of the load")
    g: float = _spec_field(9.81, "m/s^2", "gravitational acceleration")
    L8: float = _spec_field(4.4, "m", "distance GO from the pivot to the centre of mass")
    beta2: float = _spec_field(-0.15, "rad", "angle COG; M_g must stay positive",
                               lo=-math.pi / 2)
    theta_end: float = _spec_field(math.pi / 2, "rad", "final erection angle",
                                   hi=math.pi / 2, hi_open=False)

    def __post_init__(self):
        for f in fields(self):
            if f.name == "beta2":
                continue
            meta = f.metadata
            self._check(f.name, meta["lo"], meta["hi"], meta["hi_open"], meta["unit"])
        self._check("beta2", -math.pi / 2, math.pi / 2 - self.theta_end, True, "rad")

    def _check(self, name, lo, hi, hi_open, unit):
        object.__setattr__(self, name, check_real(f"trajectory.{name}", getattr(self, name),
                                                  lo=lo, hi=hi, lo_open=True, hi_open=hi_open,
                                                  unit=unit))

    @classmethod
    def for_case(cls, case, params=None):
        """Spec of erection case 1 (slow) or 2 (fast) of the paper.

        Parameters
        ----------
        case : int
            1 or 2; selects the caps in :data:`CASE_LIMITS`.
        params : Parameters, optional
            Package parameters; ``params.load.m``, ``params.load.g``,
            ``params.load.L8`` and ``params.load.beta2`` replace the default
            load data.

        Returns
        -------
        TrajectorySpec

        Raises
        ------
        ParameterError
            If ``case`` is not 1 or 2.
        """
        if isinstance(case, bool) or case not in CASE_LIMITS:
            raise ParameterError(f"trajectory.case = {case!r} is not one of "
                                 f"{sorted(CASE_LIMITS)}")
        kwargs = dict(CASE_LIMITS[case])
        if params is not None:
            load = params.load
            kwargs.update(m=load.m, g=load.g, L8=load.L8, beta2=load.beta2)
        return cls(**kwargs)

    def gravity_moment(self, theta):
        """Gravity moment M_g = m g L8 cos(beta2 + theta) [N m] at ``theta`` [rad]."""
        return self.m * self.g * self.L8 * np.cos(self.beta2 + np.asarray(theta))


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A planned reference trajectory, as a piecewise septic polynomial.

    Build it with :func:`build_trajectory`.  ``coeffs[i, k]`` is the
    coefficient of (t - knots[i])^k on [knots[i], knots[i+1]); the last row is
    the constant rest state after ``t_end``.  Before t = 0 the profile is at
    rest at 0.

    Parameters
    ----------
    spec : TrajectorySpec
        The caps the profile was planned for.
    knots : ndarray, shape (n + 1,)
        Increasing knot times [s]; knots[0] = 0 and knots[-1] = t_end.
    coeffs : ndarray, shape (n + 1, 8)
        Polynomial coefficients [rad/s^k].
    t_end : float
        Time at which theta_end is reached and the motion stops [s].
    phases : tuple of (str, float, float)
        Name, start time [s] and end time [s] of each phase of the plan.
    peak_speed : float
        Largest speed of the plan [rad/s]; below ``spec.omega_max`` only if
        the power cap leaves no room to reach it.

    See Also
    --------
    build_trajectory, reference_eval
    """

    spec: TrajectorySpec
    knots: np.ndarray
    coeffs: np.ndarray
    t_end: float
    phases: tuple
    peak_speed: float

    @property
    def duration(self):
        """Time from rest at 0 to rest at theta_end [s]."""
        return self.t_end

    @property
    def reaches_omega_max(self):
        """True if the peak speed is ``spec.omega_max`` (to 1e-9 relative)."""
        return self.peak_speed >= self.spec.omega_max * (1.0 - 1e-9)

    def power(self, t):
        """Lifting power M_g(x1d) dx1d [W] at the times ``t`` [s]."""
        x, v = self(t)[:2]
        return self.spec.gravity_moment(x) * v

    def __call__(self, t):
        """Evaluate [x1d, dx1d, ddx1d, dddx1d] at the times ``t``.

        Parameters
        ----------
        t : float or array_like
            Time(s) [s].

        Returns
        -------
        ndarray, shape (4,) for scalar ``t``, else (4, len(t))
            Angle [rad], speed [rad/s], acceleration [rad/s^2], jerk [rad/s^3].
        """
        t_arr = np.asarray(t, dtype=float)
        if t_arr.ndim == 0:
            return reference_eval(float(t_arr), self.knots, self.coeffs)
        return _reference_many(np.ascontiguousarray(t_arr.ravel()), self.knots,
                               self.coeffs)


@njit
def reference_eval(t, knots, coeffs):
    """Reference [x1d, dx1d, ddx1d, dddx1d] at one time, for compiled callers.

    Parameters
    ----------
    t : float
        Time [s].
    knots : ndarray, shape (n + 1,)
        Knot times [s] of a :class:`Trajectory`.
    coeffs : ndarray, shape (n + 1, 8)
        Polynomial coefficients of the same :class:`Trajectory`.

    Returns
    -------
    ndarray, shape (4,)
        Angle [rad], speed [rad/s], acceleration [rad/s^2] and jerk
        [rad/s^3]; [0, 0, 0, 0] before t = 0 and [theta_end, 0, 0, 0] after
        the end.
    """
    out = np.empty(4)
    if t < knots[0]:
        out[0] = coeffs[0, 0]
        out[1] = 0.0
        out[2] = 0.0
        out[3] = 0.0
        return out
    lo = 0
    hi = knots.shape[0] - 1
    if t >= knots[hi]:
        lo = hi
    else:
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if knots[mid] <= t:
                lo = mid
            else:
                hi = mid
    tau = t - knots[lo]
    x = coeffs[lo, 7]
    v = 7.0 * coeffs[lo, 7]
    a = 42.0 * coeffs[lo, 7]
    j = 210.0 * coeffs[lo, 7]
    for k in range(6, -1, -1):
        c = coeffs[lo, k]
        x = x * tau + c
        if k >= 1:
            v = v * tau + k * c
        if k >= 2:
            a = a * tau + k * (k - 1) * c
        if k >= 3:
            j = j * tau + k * (k - 1) * (k - 2) * c
    out[0] = x
    out[1] = v
    out[2] = a
    out[3] = j
    return out


@njit
def reference_from(t, knots, coeffs, theta0, theta_end):
    """The reference rescaled to start at the initial angle ``theta0`` [rad].

    x1d* = theta0 + (theta_end - theta0) / theta_end * x1d, its derivatives
    scaled alike: still C^3, still ends at rest at ``theta_end``, and starts at
    rest where the load rests (slightly below zero on the compliant stops), so
    that no tracking error is present at t = 0.
    """
    r = reference_eval(t, knots, coeffs)
    k = (theta_end - theta0) / theta_end
    r[0] = theta0 + k * r[0]
    r[1] *= k
    r[2] *= k
    r[3] *= k
    return r


@njit
def _reference_many(ts, knots, coeffs):
    out = np.empty((4, ts.shape[0]))
    for i in range(ts.shape[0]):
        r = reference_eval(ts[i], knots, coeffs)
        for j in range(4):
            out[j, i] = r[j]
    return out


# --- planning -------------------------------------------------------------------

def _ramp_alpha(a0, j0, a1, j1, T):
    """Coefficients of the cubic a(s) with a(0)=a0, a'(0)=j0, a(T)=a1, a'(T)=j1."""
    return (a0, j0, (3.0 * (a1 - a0) / T - 2.0 * j0 - j1) / T,
            (2.0 * (a0 - a1) / T + j0 + j1) / T ** 2)


def _ramp_peak_jerk(a0, j0, a1, j1, T):
    _, c1, c2, c3 = _ramp_alpha(a0, j0, a1, j1, T)
    peak = max(abs(j0), abs(j1))
    if c3 != 0.0:
        s = -c2 / (3.0 * c3)
        if 0.0 < s < T:
            peak = max(peak, abs(c1 + 2.0 * c2 * s + 3.0 * c3 * s * s))
    return peak


def _ramp_duration(a0, j0, a1, j1, j_max):
    """Duration [s] of the cubic change of acceleration whose peak jerk is j_max."""
    if a0 == a1:
        return 0.0
    if max(abs(j0), abs(j1)) >= j_max:
        raise _infeasible(f"an acceleration change {a0:g} -> {a1:g} rad/s^2 that starts "
                          f"or ends with jerk {max(abs(j0), abs(j1)):g} rad/s^3 breaks "
                          "the jerk cap")

    def excess(T):
        return _ramp_peak_jerk(a0, j0, a1, j1, T) - j_max

    lo = hi = 1.5 * abs(a1 - a0) / j_max
    while excess(lo) <= 0.0:
        lo *= 0.5
    while excess(hi) > 0.0:
        hi *= 2.0
    return brentq(excess, lo, hi, xtol=1e-14, rtol=1e-15)


def _infeasible(why):
    return ParameterError(f"trajectory: {why}; these caps admit no profile of the "
                          "planned shape (see docs/trajectory.md)")


class _Piece:
    """One phase of the plan: a cubic acceleration or the constant-power arc."""

    def __init__(self, name, T, alpha=None, arc=None):
        self.name, self.T, self.alpha, self.arc = name, T, alpha, arc

    @classmethod
    def ramp(cls, name, a0, j0, a1, j1, j_max):
        """Acceleration a0 -> a1 (jerk j0 -> j1) as fast as j_max allows."""
        T = _ramp_duration(a0, j0, a1, j1, j_max)
        alpha = _ramp_alpha(a0, j0, a1, j1, T) if T > 0.0 else (a0, j0, 0.0, 0.0)
        return cls(name, T, alpha=alpha)

    @classmethod
    def const(cls, name, a, T):
        return cls(name, T, alpha=(a, 0.0, 0.0, 0.0))

    def state(self, s, x0, v0):
        """(x, v, a, j) at local time ``s`` from the start state (x0, v0)."""
        if self.arc is not None:
            sin0, k, beta2 = self.arc
            return _arc_state(sin0 + k * s, k, beta2)
        c0, c1, c2, c3 = self.alpha
        x = x0 + s * (v0 + s * (c0 / 2 + s * (c1 / 6 + s * (c2 / 12 + s * c3 / 20))))
        v = v0 + s * (c0 + s * (c1 / 2 + s * (c2 / 3 + s * c3 / 4)))
        return x, v, c0 + s * (c1 + s * (c2 + s * c3)), c1 + s * (2 * c2 + 3 * s * c3)

    def peak_speed(self, x0, v0):
        """Largest speed over the piece [rad/s] (where a = 0, or at an end)."""
        times = [0.0, self.T]
        if self.arc is None:
            times += [r.real for r in np.roots(self.alpha[::-1])
                      if abs(r.imag) < 1e-12 and 0.0 < r.real < self.T]
        return max(self.state(s, x0, v0)[1] for s in times)


def _arc_state(sin_phi, k, beta2):
    """(x, v, a, j) on the constant-power arc, phi = beta2 + x, k = P_max/(m g L8)."""
    c2 = 1.0 - sin_phi * sin_phi
    c = math.sqrt(c2)
    return (math.asin(sin_phi) - beta2, k / c, k * k * sin_phi / (c2 * c),
            k ** 3 * (1.0 + 2.0 * sin_phi * sin_phi) / (c2 * c2 * c))


def _run(pieces, x0=0.0, v0=0.0):
    """End state (x, v) of a chain of pieces started at (x0, v0)."""
    for p in pieces:
        x0, v0, _, _ = p.state(p.T, x0, v0)
    return x0, v0


def _s_curve(dv, spec, name, sign):
    """Jerk-limited change of speed by sign * dv between two states of zero acceleration."""
    a = min(spec.a_max, math.sqrt(dv * spec.j_max / 1.5))
    first = _Piece.ramp(name, 0.0, 0.0, sign * a, 0.0, spec.j_max)
    pieces = [first, _Piece.const(name, sign * a, dv / a - first.T)]
    return pieces + [_Piece.ramp(name, sign * a, 0.0, 0.0, 0.0, spec.j_max)]


def _stop_distance(v, spec):
    """Angle [rad] used to brake from v to rest (the S-curve is point-symmetric)."""
    return v * sum(p.T for p in _s_curve(v, spec, "brake", -1.0)) / 2.0


def _plan_without_power(spec, v_cap):
    """Rest-to-rest S-curve whose cruise speed v_cap never meets the power cap."""
    room = spec.theta_end - 2.0 * _stop_distance(v_cap, spec)
    if room > 0.0:
        v_peak, cruise = v_cap, [_Piece.const("cruise", 0.0, room / v_cap)]
    else:
        v_peak = brentq(lambda v: 2.0 * _stop_distance(v, spec) - spec.theta_end,
                        1e-12 * v_cap, v_cap, xtol=1e-16, rtol=1e-15)
        cruise = []
    return (_s_curve(v_peak, spec, "ramp", 1.0) + cruise
            + _s_curve(v_peak, spec, "brake", -1.0))


def _startup(spec, arc):
    """Pieces from rest to the arc state ``arc`` = (x, v, a, j), with a C^3 join."""
    _, v1, a1, j1 = arc

    def pieces_for(a_top, hold):
        up = _Piece.ramp("ramp", 0.0, 0.0, a_top, 0.0, spec.j_max)
        join = _Piece.ramp("ramp", a_top, 0.0, a1, j1, spec.j_max)
        return [up, _Piece.const("ramp", a_top, hold), join]

    def gain(a_top):
        return _run(pieces_for(a_top, 0.0))[1]

    if gain(spec.a_max) <= v1:
        return pieces_for(spec.a_max, (v1 - gain(spec.a_max)) / spec.a_max)
    a_top = brentq(lambda a: gain(a) - v1, max(a1, 0.0) + 1e-9 * spec.a_max,
                   spec.a_max, xtol=1e-16, rtol=1e-15)
    return pieces_for(a_top, 0.0)


def _plan(spec):
    """Pieces of the profile: ramp, power, leave, cruise and brake."""
    k = spec.P_max / (spec.m * spec.g * spec.L8)
    beta2, theta_end, j_max = spec.beta2, spec.theta_end, spec.j_max
    if k / math.cos(beta2) >= spec.omega_max:
        lowest = k / math.cos(min(max(-beta2, 0.0), theta_end) + beta2)
        return _plan_without_power(spec, min(spec.omega_max, lowest))

    def arc(theta):
        return _arc_state(math.sin(beta2 + theta), k, beta2)

    theta_cap = min(math.acos(k / spec.omega_max) - beta2, theta_end)
    for index, cap in ((2, spec.a_max), (3, _JERK_MARGIN * j_max)):
        if arc(theta_cap)[index] > cap:
            rise = max(-beta2, 0.0)
            if arc(rise)[index] > cap:
                raise _infeasible("the constant-power arc itself breaks the "
                                  "acceleration or jerk cap")
            theta_cap = brentq(lambda th: arc(th)[index] - cap, rise, theta_cap,
                               xtol=1e-15)

    def join_miss(theta1):
        return _run(_startup(spec, arc(theta1)))[0] - theta1

    theta_hi = min(1e-3, theta_cap)
    while join_miss(theta_hi) > 0.0:
        if theta_hi >= theta_cap:
            raise _infeasible("the start-up cannot reach the constant-power arc")
        theta_hi = min(2.0 * theta_hi, theta_cap)
    theta1 = brentq(join_miss, 0.0, theta_hi, xtol=1e-15, rtol=1e-15)
    _, _, a1, j1 = arc(theta1)
    if abs(a1) > spec.a_max or j1 > _JERK_MARGIN * j_max:
        raise _infeasible("the constant-power arc breaks the acceleration or jerk cap "
                          "where the start-up joins it")

    def leave(theta_l):
        x_l, v_l, a_l, j_l = arc(theta_l)
        piece = _Piece.ramp("leave", a_l, j_l, 0.0, 0.0, j_max)
        return piece, _run([piece], x_l, v_l)

    def overshoot(theta_l):
        _, (x_e, v_e) = leave(theta_l)
        return x_e + _stop_distance(v_e, spec) - theta_end

    def speed_excess(theta_l):
        return leave(theta_l)[1][1] - spec.omega_max

    theta_rise = max(theta1, -beta2)
    if theta_rise >= theta_cap or overshoot(theta_rise) > 0.0:
        raise _infeasible("theta_end is too close to brake from the rising part of the "
                          "constant-power arc")
    theta_l = theta_cap
    if speed_excess(theta_cap) >= 0.0:
        theta_l = brentq(speed_excess, theta_rise, theta_cap, xtol=1e-15, rtol=1e-15)
    cruising = overshoot(theta_l) < 0.0
    if not cruising:
        theta_l = brentq(overshoot, theta_rise, theta_l, xtol=1e-15, rtol=1e-15)
    elif speed_excess(theta_cap) < 0.0:
        raise _infeasible("the acceleration or jerk cap ends the constant-power arc "
                          "before omega_max is reached")

    sin1 = math.sin(beta2 + theta1)
    power = _Piece("power", (math.sin(beta2 + theta_l) - sin1) / k, arc=(sin1, k, beta2))
    piece, (x_e, v_peak) = leave(theta_l)
    pieces = _startup(spec, arc(theta1)) + [power, piece]
    if cruising:
        room = theta_end - _stop_distance(v_peak, spec) - x_e
        pieces.append(_Piece.const("cruise", 0.0, room / v_peak))
    return pieces + _s_curve(v_peak, spec, "brake", -1.0)


_HERMITE = np.linalg.inv(np.array([[1.0, 1.0, 1.0, 1.0],
                                   [4.0, 5.0, 6.0, 7.0],
                                   [12.0, 20.0, 30.0, 42.0],
                                   [24.0, 60.0, 120.0, 210.0]]))


def _septic_coeffs(knots, states):
    """Coefficients of the C^3 piecewise septic through (x, v, a, j) at the knots."""
    h = np.diff(knots)
    x0, v0, a0, j0 = states[:-1].T
    x1, v1, a1, j1 = states[1:].T
    rhs = np.stack([x1 - (x0 + h * (v0 + h * (a0 / 2 + h * j0 / 6))),
                    (v1 - (v0 + h * (a0 + h * j0 / 2))) * h,
                    (a1 - (a0 + h * j0)) * h ** 2,
                    (j1 - j0) * h ** 3])
    high = (_HERMITE @ rhs) / h ** np.arange(4, 8)[:, None]
    coeffs = np.zeros((len(knots), 8))
    coeffs[:-1, 0], coeffs[:-1, 1], coeffs[:-1, 2], coeffs[:-1, 3] = x0, v0, a0 / 2, j0 / 6
    coeffs[:-1, 4:] = high.T
    coeffs[-1, 0] = states[-1, 0]
    return coeffs


@functools.lru_cache(maxsize=32)
def build_trajectory(spec):
    """Plan the constant-power, jerk-limited C^3 trajectory for ``spec``.

    Parameters
    ----------
    spec : TrajectorySpec
        Caps and load data.

    Returns
    -------
    Trajectory
        The piecewise-septic profile (cached per spec; its arrays are
        read-only).

    Raises
    ------
    ParameterError
        If the caps admit no profile of this shape (e.g. a jerk cap so low
        that the constant-power arc itself exceeds it).

    See Also
    --------
    reference, trajectory
    """
    times, states, phases = [0.0], [(0.0, 0.0, 0.0, 0.0)], []
    t, x, v, v_peak = 0.0, 0.0, 0.0, 0.0
    for p in _plan(spec):
        if p.T < _MIN_PIECE:
            continue
        v_peak = max(v_peak, p.peak_speed(x, v))
        n = math.ceil(p.T / _POWER_STEP) if p.arc is not None else 1
        for i in range(1, n + 1):
            states.append(p.state(p.T * i / n, x, v))
            times.append(t + p.T * i / n)
        if phases and phases[-1][0] == p.name:
            phases[-1] = (p.name, phases[-1][1], t + p.T)
        else:
            phases.append((p.name, t, t + p.T))
        t += p.T
        x, v = states[-1][0], states[-1][1]
    states[-1] = (spec.theta_end, 0.0, 0.0, 0.0)
    knots = np.array(times)
    coeffs = _septic_coeffs(knots, np.array(states))
    knots.setflags(write=False)
    coeffs.setflags(write=False)
    return Trajectory(spec=spec, knots=knots, coeffs=coeffs, t_end=float(knots[-1]),
                      phases=tuple(phases), peak_speed=float(v_peak))


def reference(t: ArrayLike, case: int = 1, params: Parameters | None = None) -> np.ndarray:
    """Reference [x1d, dx1d, ddx1d, dddx1d] of erection case 1 or 2.

    Parameters
    ----------
    t : float or array_like
        Time(s) [s].
    case : int, optional
        1 (slow, default) or 2 (fast).
    params : Parameters, optional
        Package parameters supplying the load data (see
        :meth:`TrajectorySpec.for_case`).

    Returns
    -------
    ndarray, shape (4,) for scalar ``t``, else (4, len(t))
        Angle [rad], speed [rad/s], acceleration [rad/s^2], jerk [rad/s^3].
    """
    return build_trajectory(TrajectorySpec.for_case(case, params))(t)


def trajectory_duration(case, params=None):
    """Duration [s] of the erection of case 1 or 2 (rest at 0 to rest at pi/2)."""
    return build_trajectory(TrajectorySpec.for_case(case, params)).duration
