"""Limit cycles by describing functions (erectctl.analysis.describing).

The harmonic balance is checked on a textbook loop whose relay limit cycle
is known in closed form, the friction nonlinearity against the relay's
describing function, and the prediction for the paper's controllers against
what the simulation shows.
"""

import math

import control
import numpy as np
import pytest

import erectctl
from erectctl import ParameterError
from erectctl.analysis import describing as D


def _relay(F, eps):
    return lambda x: F * np.tanh(np.asarray(x, dtype=float) / eps)


def test_harmonic_balance_of_a_relay_around_a_third_order_loop():
    """K / (s (s + 1) (s + 2)) with a relay of height F: w = sqrt 2, A = 4 F K / (6 pi)."""
    K, F = 2.0, 1.0
    H = control.ss(control.tf([K], [1.0, 3.0, 2.0, 0.0]))
    f = _relay(F, 1e-6)
    found = D._harmonic_balance(H, f, np.geomspace(1e-3, 10.0, 300), np.logspace(-1, 1, 500))
    assert len(found) == 1
    a, w = found[0]
    assert w == pytest.approx(math.sqrt(2.0), rel=1e-9)
    assert a == pytest.approx(4.0 * F * K / (6.0 * math.pi), rel=1e-3)
    assert D._loeb_stable(H, f, a)                 # the relay's cycle is the stable one


def test_no_cycle_where_the_loop_never_reaches_minus_180_degrees():
    H = control.ss(control.tf([1.0], [1.0, 1.0]))
    assert D._harmonic_balance(H, _relay(1.0, 1e-6), np.geomspace(1e-3, 10, 50),
                               np.logspace(-2, 2, 200)) == []


def test_friction_at_a_hold_is_a_relay_of_the_summed_frictions(default_params):
    theta0 = math.radians(30.0)
    f, amp = D.friction_nonlinearity(theta0, default_params)
    tau = erectctl.model.kinematics.lever_arm(theta0, default_params.mechanism.geometry)[0]
    p = default_params
    assert amp == pytest.approx(p.load.A_f + tau * (p.cylinder.Fc1 + p.cylinder.Fc2))
    assert f(0.0) == 0.0 and f(1.0) == pytest.approx(amp, rel=1e-6)
    A = 0.5                                           # >> the smoothing widths
    assert D._df(f, A) == pytest.approx(4.0 * amp / (math.pi * A), rel=1e-3)


def test_in_motion_the_friction_does_not_switch_below_the_speed(default_params):
    f, _amp = D.friction_nonlinearity(math.radians(30.0), default_params, speed=0.05)
    assert f(0.0) == 0.0
    assert abs(D._df(f, 0.03)) < 1e-6 * D._df(f, 0.07)    # no switching: almost no DF


def test_bad_arguments():
    with pytest.raises(ParameterError, match="nonlinearity"):
        D.limit_cycles(0.5, "RFC-TAS", nonlinearity="backlash")
    with pytest.raises(ParameterError, match="speed"):
        D.limit_cycles(0.5, "RFC-TAS", speed=-1.0)


def test_oscillation_of_a_known_signal():
    t = np.arange(0.0, 20.0, 5e-3)
    y = 0.3 * np.sin(2 * math.pi * 1.46 * t + 0.4) + 0.01 * t
    f, a = D.oscillation(t, y)
    assert f == pytest.approx(1.46, rel=2e-3)
    assert a == pytest.approx(0.3, rel=0.02)


def _rfc_tas_run_and_prediction(case, params):
    res = erectctl.simulate("RFC-TAS", case, params=params)
    ev = erectctl.reports.event_times(res, params)
    window = (res.t > 2.0) & (res.t < ev.stage_change - 1.0)
    f_sim, a_sim = D.oscillation(res.t, np.degrees(res.signals["tracking_error"]), window)
    theta_mid = float(np.median(res.signals["x1d"][window]))
    speed = float(np.median(res.signals["dx1d"][window]))
    cycles = [c for c in D.limit_cycles(theta_mid, "RFC-TAS", params, speed=speed)
              if c.stable]
    return f_sim, a_sim, theta_mid, speed, cycles


#: The unlimited charge supply (the plant where the cycle's prediction was measured).
UNLIMITED = erectctl.Parameters().replace(charge={"supply": "unlimited"})
LIMITED_CYCLE = (
    "measured, case 2: with the limited charge supply the run still shows the cycle "
    "(1.473 Hz, 0.153 deg) but the describing function finds no stable cycle: its "
    "linear part is taken at a hold, where the charge supply is not saturated, while "
    "in motion it is (P_c ~ 0.17 MPa, the low line fed from tank); taking the linear "
    "part at the steady passage instead (treatment in_motion at the run's 0.065 rad/s, "
    "as the margins are) finds no cycle on either supply, the unlimited supply's "
    "1.479 Hz prediction included, so that is not the fix either")


@pytest.mark.slow
@pytest.mark.parametrize("case, supply", [
    (1, "limited"), (1, "unlimited"), (2, "unlimited"),
    pytest.param(2, "limited", marks=pytest.mark.xfail(strict=True, reason=LIMITED_CYCLE))])
def test_rfc_tas_limit_cycle_is_predicted_where_the_run_shows_it(case, supply):
    """The 1.5 Hz cycle of RFC-TAS: the prediction in motion against the simulation.

    On the charged circuit (docs/model.md) with the unlimited charge supply the run
    shows the cycle in case 2 only (measured: 1.479 Hz, 0.16 deg); in case 1 its error
    follows d(t) (0.159 Hz) and the describing function finds no stable cycle either
    (only an unstable one).  Where the run shows it, the predicted frequency matches.
    With the limited supply it does not in case 2 (LIMITED_CYCLE)."""
    default_params = erectctl.Parameters().replace(charge={"supply": supply})
    f_sim, _a_sim, theta_mid, speed, cycles = _rfc_tas_run_and_prediction(case, default_params)
    shows = f_sim > 1.0                  # far above d(t)'s 0.16 Hz: the 1.5 Hz mode
    assert len(cycles) == (1 if shows else 0)
    assert shows == (case == 2)
    if shows:
        assert cycles[0].frequency_hz == pytest.approx(f_sim, rel=0.05)
    # the controllers without the 1.46 Hz mode have no cycle at the same point
    for name in ("RISE-TAS", "PID-CC"):
        assert D.limit_cycles(theta_mid, name, default_params, speed=speed) == []


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "measured on the charged circuit, case 2: the describing function predicts a "
    "stick-slip cycle at 1.485 Hz and 0.40 deg, the run shows 1.479 Hz and 0.16 deg "
    "(amplitude ratio 2.5, outside 0.5-2): the frequency holds, the amplitude does not, "
    "because in the run the rods never slow below 80 mm/s (40 times the seal friction's "
    "width), so the friction never switches and the oscillation is the loop's own "
    "weakly damped mode (frequency report, Section 3c); on the unlimited charge supply, "
    "where it was measured"))
def test_rfc_tas_limit_cycle_amplitude():
    _f_sim, a_sim, _theta, _speed, cycles = _rfc_tas_run_and_prediction(2, UNLIMITED)
    assert 0.5 < cycles[0].angle_amplitude_deg / a_sim < 2.0
