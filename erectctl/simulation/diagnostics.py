"""What went wrong in a run, read off its sampled series: events and warnings with times.

:func:`diagnose` looks at the erection angle, the chamber pressures and the
pump commands of a run (closed or open loop) and returns, in time order,

* :class:`RunEvent` records: the load lifting off its retracted stops
  (``"lift_off"``) and reaching the end angle of the reference
  (``"end_angle"``);
* :class:`RunWarning` records, each with its first instant, its total
  duration and how often it happened:

  - ``not_lifted`` (fatal when there is a reference to follow, i.e. closed
    loop): theta never rose :data:`LIFT_ANGLE` above its rest angle,
    although the reference did;
  - ``end_angle_not_reached`` (fatal): the run outlasted the reference but
    theta never came within :data:`END_ANGLE_MARGIN` of its end angle;
  - ``integration_failed`` (fatal): the integrator stopped before the end
    of the run (its step size collapsed, or the state became non-finite);
  - ``tracking_lost`` (fatal): the tracking error |theta - x1d| exceeded
    :data:`TRACKING_LOST` (a loop that diverged, e.g. wound up against
    saturated pumps, can still drift up to the end angle);
  - ``relief_open``: a chamber at or above P_relief - :data:`RELIEF_WIDTHS`
    eps_p, where the smoothed relief valve passes about 1 % of a pump's
    full flow;
  - ``pump_saturated``: a pump command at or beyond +-pump.u_max;
  - ``cavitation_margin``: a chamber below fluid.P_min +
    :data:`CAVITATION_MARGIN` (the anti-cavitation valves open at P_min).

A run is :func:`ok` when it has no fatal warning.  The functions are pure:
arrays and parameters in, records out; the instants are those of the
samples (resolution: the sampling interval of the run).

Layer: simulation.  Imports the model layer only.
"""

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

__all__ = ["RunEvent", "RunWarning", "diagnose", "ok", "LIFT_ANGLE", "END_ANGLE_MARGIN",
           "RELIEF_WIDTHS", "CAVITATION_MARGIN", "TRACKING_LOST", "CHAMBERS", "FATAL_KINDS"]

#: Rise of theta above its rest angle from which the load counts as lifted [rad] (0.5 deg).
LIFT_ANGLE = math.radians(0.5)
#: Distance below the reference's end angle within which it counts as reached [rad] (1 deg).
END_ANGLE_MARGIN = math.radians(1.0)
#: The relief valve counts as open from P_relief - RELIEF_WIDTHS * eps_p [-]: there the
#: smoothed valve G softplus((P - P_relief) / eps_p) passes 0.13 G eps_p, about 1 % of a
#: pump's full flow with the default parameters.
RELIEF_WIDTHS = 2.0
#: Margin above fluid.P_min (where the anti-cavitation valves open) below which a
#: chamber counts as near cavitation [Pa].
CAVITATION_MARGIN = 1e5
#: The chamber pressure signals and what they are.
CHAMBERS = {"P_Z1": "piston side of cylinder 1", "P_F1": "rod side of cylinder 1",
            "P_Z2": "piston side of cylinder 2", "P_F2": "rod side of cylinder 2"}
#: Tracking error beyond which a closed-loop run has lost the reference [rad] (5 deg:
#: twice the largest error any controller shows in the paper's Tables 2-5, PID-CC's
#: 2.37 deg in case 2, and 6 % of the 84 deg erection).
TRACKING_LOST = math.radians(5.0)
#: Kinds of warning that make a run fail (when :attr:`RunWarning.fatal`).
FATAL_KINDS = ("not_lifted", "end_angle_not_reached", "integration_failed", "tracking_lost")

_MPA = 1e-6


@dataclass(frozen=True)
class RunEvent:
    """Something that happened in a run, at one instant.

    Attributes
    ----------
    kind : str
        ``"lift_off"`` or ``"end_angle"``.
    time : float
        When [s].
    message : str
        One line for a person.
    """

    kind: str
    time: float
    message: str

    def as_dict(self) -> dict[str, object]:
        """JSON-ready dict."""
        return {"kind": self.kind, "time": self.time, "message": self.message}


@dataclass(frozen=True)
class RunWarning:
    """Something that went wrong in a run, and for how long.

    Attributes
    ----------
    kind : str
        One of the kinds of the module docstring.
    time : float
        First instant [s] (for ``not_lifted``, ``end_angle_not_reached``: the
        end of the run; ``integration_failed``: where it stopped).
    duration : float
        Total time the condition held [s] (0 for the verdicts).
    count : int
        Number of separate intervals it held (1 for the verdicts).
    signal : str
        The signal it concerns (``"theta"``, ``"P_Z1"``, ``"u2"``, ...).
    value : float
        Its extreme over those intervals, in SI units (peak pressure [Pa],
        lowest pressure [Pa], largest |u| [V], largest theta [rad]); NaN if
        none applies.
    message : str
        One line for a person.
    fatal : bool
        True if the run failed (see :data:`FATAL_KINDS`).
    """

    kind: str
    time: float
    duration: float
    count: int
    signal: str
    value: float
    message: str
    fatal: bool = False

    def as_dict(self) -> dict[str, object]:
        """JSON-ready dict (NaN becomes None)."""
        return {"kind": self.kind, "time": self.time, "duration": self.duration,
                "count": self.count, "signal": self.signal,
                "value": self.value if math.isfinite(self.value) else None,
                "message": self.message, "fatal": self.fatal}


def ok(records: Iterable[object]) -> bool:
    """True if ``records`` hold no fatal :class:`RunWarning`."""
    return not any(isinstance(r, RunWarning) and r.fatal for r in records)


# ---------------------------------------------------------------------------
# Detection
# ---------------------------------------------------------------------------

def _weights(t):
    """Time each sample stands for [s] (half the distance to each neighbour)."""
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return np.zeros_like(t)
    w = np.empty_like(t)
    w[1:-1] = 0.5 * (t[2:] - t[:-2])
    w[0] = 0.5 * (t[1] - t[0])
    w[-1] = 0.5 * (t[-1] - t[-2])
    return w


def _intervals(mask):
    """Number of runs of True in ``mask`` and the index of the first sample."""
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return 0, -1
    starts = np.flatnonzero(mask & ~np.concatenate(([False], mask[:-1])))
    return int(starts.size), int(starts[0])


def _span(t, w, mask):
    """(count, first time, total duration) of the True samples of ``mask``."""
    count, first = _intervals(mask)
    if count == 0:
        return 0, math.nan, 0.0
    return count, float(t[first]), float(np.sum(w[mask]))


def _times(count):
    return "once" if count == 1 else f"{count} times"


def _condition(kind, t, w, mask, signal, value, text, fatal=False):
    count, first, duration = _span(t, w, mask)
    if count == 0:
        return None
    return RunWarning(kind=kind, time=first, duration=duration, count=count, signal=signal,
                      value=float(value), fatal=fatal,
                      message=f"{text}: {_times(count)} from t = {first:.3f} s, "
                              f"{duration:.3f} s in total")


def _pressures(t, w, signals, fluid, out):
    relief = fluid.P_relief - RELIEF_WIDTHS * fluid.eps_p
    floor = fluid.P_min + CAVITATION_MARGIN
    for name, where in CHAMBERS.items():
        if name not in signals:
            continue
        p = np.asarray(signals[name], dtype=float)
        high = p >= relief
        if high.any():
            out.append(_condition(
                "relief_open", t, w, high, name, np.max(p[high]),
                f"relief valve of the {where} ({name}) open (pressure >= "
                f"{relief * _MPA:.2f} MPa, peak {np.max(p[high]) * _MPA:.2f} MPa; cracking "
                f"pressure {fluid.P_relief * _MPA:.2f} MPa)"))
        low = p < floor
        if low.any():
            out.append(_condition(
                "cavitation_margin", t, w, low, name, np.min(p[low]),
                f"{where} ({name}) near cavitation (below {floor * _MPA:.2f} MPa, lowest "
                f"{np.min(p[low]) * _MPA:.3f} MPa; the anti-cavitation valves open at "
                f"{fluid.P_min * _MPA:.2f} MPa)"))


def _commands(t, w, commands, u_max, out):
    for k, u in enumerate(commands, start=1):
        u = np.broadcast_to(np.asarray(u, dtype=float), np.shape(t))
        sat = np.abs(u) >= u_max
        if sat.any():
            peak = float(np.max(np.abs(u[sat])))
            out.append(_condition(
                "pump_saturated", t, w, sat, f"u{k}", peak,
                f"pump {k} saturated (|u{k}| >= u_max = {u_max:g} V, largest command "
                f"{peak:.4g} V)"))


def _erection(t, theta, reference, t_end, theta_end, out):
    theta = np.asarray(theta, dtype=float)
    rest = float(theta[0])
    lifted = theta >= rest + LIFT_ANGLE
    t_last = float(t[-1])
    top = float(np.max(theta))
    if lifted.any():
        i = int(np.argmax(lifted))
        out.append(RunEvent("lift_off", float(t[i]),
                            f"the load lifted off its stops at t = {t[i]:.3f} s"))
    else:
        asked = reference is not None and bool(
            np.any(np.asarray(reference, dtype=float) >= rest + LIFT_ANGLE))
        if reference is None or asked:
            why = (f" while the reference rose to {math.degrees(np.max(reference)):.2f} deg"
                   if asked else "")
            out.append(RunWarning(
                kind="not_lifted", time=t_last, duration=0.0, count=1, signal="theta",
                value=top, fatal=asked,
                message=f"the load did not lift: theta stayed within "
                        f"{math.degrees(LIFT_ANGLE):g} deg of its rest angle "
                        f"{math.degrees(rest):.2f} deg (largest {math.degrees(top):.2f} deg) "
                        f"until t = {t_last:.3f} s{why}"))
        return
    if theta_end is None:
        return
    reached = theta >= theta_end - END_ANGLE_MARGIN
    if reached.any():
        i = int(np.argmax(reached))
        out.append(RunEvent("end_angle", float(t[i]),
                            f"the load reached the end angle {math.degrees(theta_end):.2f} deg "
                            f"(within {math.degrees(END_ANGLE_MARGIN):g} deg) at "
                            f"t = {t[i]:.3f} s"))
    elif t_end is not None and t_last >= t_end:
        out.append(RunWarning(
            kind="end_angle_not_reached", time=t_last, duration=0.0, count=1, signal="theta",
            value=top, fatal=True,
            message=f"the load did not reach the end angle {math.degrees(theta_end):.2f} deg: "
                    f"largest theta {math.degrees(top):.2f} deg by t = {t_last:.3f} s (the "
                    f"reference ended at {t_end:.3f} s)"))


def _tracking(t, w, theta, reference, out):
    err = np.abs(np.asarray(theta, dtype=float) - np.asarray(reference, dtype=float))
    lost = err > TRACKING_LOST
    if lost.any():
        peak = float(np.max(err))
        out.append(_condition(
            "tracking_lost", t, w, lost, "theta", peak,
            f"the load lost the reference (|theta - x1d| > "
            f"{math.degrees(TRACKING_LOST):g} deg, largest {math.degrees(peak):.3g} deg)",
            fatal=True))


def diagnose(t, signals, params, commands, *, reference=None, t_end=None, theta_end=None,
             failure=None):
    """The events and warnings of a run, in time order.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times [s] (n >= 1).
    signals : dict of str to ndarray
        At least ``theta`` [rad]; the chamber pressures ``P_Z1``, ``P_F1``,
        ``P_Z2``, ``P_F2`` [Pa] where available.
    params : Parameters
        The true plant of the run (relief, charge and anti-cavitation
        pressures, valve width, pump saturation).
    commands : sequence of two array_like
        The pump commands u1, u2 [V] before the pumps' saturation (arrays of
        shape (n,) or constants).
    reference : ndarray, optional
        The reference x1d [rad] (closed loop); None for an open-loop run.
    t_end : float, optional
        When the reference ends [s].
    theta_end : float, optional
        The reference's end angle [rad].
    failure : tuple (float, str), optional
        (time [s], message) if the integrator stopped at that time.

    Returns
    -------
    tuple of RunEvent and RunWarning
    """
    t = np.asarray(t, dtype=float)
    w = _weights(t)
    out = []
    _erection(t, signals["theta"], reference, t_end, theta_end, out)
    if reference is not None and not any(r.kind == "not_lifted" for r in out):
        _tracking(t, w, signals["theta"], reference, out)
    _pressures(t, w, signals, params.fluid, out)
    _commands(t, w, commands, params.pump.u_max, out)
    if failure is not None:
        when, why = failure
        out.append(RunWarning(kind="integration_failed", time=float(when), duration=0.0,
                              count=1, signal="", value=math.nan, fatal=True,
                              message=f"the integrator stopped at t = {when:.3f} s: {why}"))
    out = [r for r in out if r is not None]
    return tuple(sorted(out, key=lambda r: (r.time, isinstance(r, RunWarning), r.kind)))
