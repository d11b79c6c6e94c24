"""The frequency response estimated on the nonlinear loop (erectctl.analysis.frest).

First the estimator alone on a linear loop whose L(jw) is known exactly, so
that an estimator bug cannot hide behind the plant's nonlinearity; then the
issue-19 validation: RISE-TAS and PID-CC at the 30 deg hold, at a small
injection, agree with the at-rest linear model within 1 dB and 5 deg
wherever the coherence is above 0.9, from 1 to 100 rad/s.
"""

import json
import math

import numpy as np
import pytest

from erectctl import ParameterError
from erectctl.analysis import estimate_frequency_response
from erectctl.analysis.frest import default_frequencies, loop_estimate

ANGLE = math.radians(30.0)
#: The validation band of issue 19 [rad/s].
BAND = default_frequencies()[default_frequencies() <= 100.0]


def _linear_loop_signals(L, w, amplitude, dt, n, periods, drift):
    """u, c of the loop u = c + r, c = -L u for the multisine r, by control.forced_response."""
    import control
    t = np.arange((periods + 1) * n) * dt
    rng = np.random.default_rng(1)
    phi = rng.uniform(0, 2 * np.pi, w.size)
    r = amplitude * np.sin(np.outer(t, w) + phi).sum(axis=1)
    S = control.feedback(1, L)                    # U / R = 1 / (1 + L)
    u = control.forced_response(S, t, r).outputs
    c = u - r
    keep = slice(n, None)                         # one period for the transient
    ramp = drift * t[keep]
    return r[keep], u[keep] + ramp, c[keep] + 0.5 * ramp


def test_estimator_recovers_a_known_linear_loop_despite_a_drift():
    import control
    # a stable loop (GM 7 dB, PM 51 deg) with an integrator, a lag and a
    # lightly damped mode: |L| from +26 dB at 1 rad/s down past -30 dB,
    # phase through -180 deg
    s = control.tf("s")
    L = 20 * (s / 20 + 1) / (s * (s / 5 + 1) * (s**2 / 60**2 + 0.2 * s / 60 + 1))
    assert np.max(control.poles(control.feedback(L, 1)).real) < 0.0
    w0, n, periods = 1.0, 8192, 3
    dt = 2 * np.pi / w0 / n
    w = default_frequencies(w0, top=200.0, count=12)
    r, u, c = _linear_loop_signals(L, w, 1e-3, dt, n, periods, drift=1e-4)
    H, coh, _u = loop_estimate(r, u, c, dt=dt, period_samples=n,
                               lines=np.round(w / w0).astype(int))
    exact = L(1j * w)
    assert np.max(np.abs(20 * np.log10(np.abs(H / exact)))) < 0.02
    assert np.max(np.abs(np.degrees(np.angle(H / exact)))) < 0.2
    assert np.all(coh > 0.999)
    # without the trend removal the drift would corrupt the lowest lines
    assert np.abs(H[0] / exact[0] - 1) < 2e-3


def test_estimator_sign_is_the_negative_feedback_loop():
    """c = +u (a loop L = -1): the estimate must be -1, not +1."""
    n, dt = 1024, 2 * np.pi / 1024
    t = np.arange(2 * n) * dt
    r = np.sin(3 * t) + np.sin(7 * t)
    u = 2 * r
    H, _coh, _u = loop_estimate(r, u, u, dt=dt, period_samples=n, lines=[3, 7])
    np.testing.assert_allclose(H, [-1.0, -1.0], atol=1e-9)


def _agreement(est):
    """(gain error [dB], phase error [deg], coherence) on the band 1..100 rad/s."""
    band = (est.frequencies >= 1.0) & (est.frequencies <= 100.0)
    return est.gain_error_db[band], est.phase_error_deg[band], est.coherence[band]


@pytest.fixture(scope="module")
def pid_estimate():
    return estimate_frequency_response("PID-CC", angle=ANGLE, loop="common", amplitude=1e-3,
                                       frequencies=BAND)


def test_pid_cc_estimate_matches_the_at_rest_model_at_a_small_amplitude(pid_estimate):
    est = pid_estimate
    dg, dp, coh = _agreement(est)
    good = coh > 0.9
    assert good.all()                              # every line 1..100 rad/s coherent
    assert np.max(np.abs(dg[good])) < 1.0
    assert np.max(np.abs(dp[good])) < 5.0
    # why it may: the rods stay far inside the seal friction's smoothing
    # width, so the smoothed Coulomb slope at v = 0 is the matching model
    assert est.rod_speed_peak < 0.1 * est.smoothing_widths["eps_v"]
    assert abs(est.drift) < 1e-6                   # the hold does not drift [rad]
    assert est.angle_range_deg[1] - est.angle_range_deg[0] < 1e-3
    # the injection's start rings in PID-CC's slowest closed-loop pole
    # (-0.19 +- 0.94j at 30 deg, 5.3 s): nine time constants are discarded
    assert est.transient * 2 * np.pi / 1.0 >= 9.0 / 0.19


def test_pid_cc_gain_margin_of_the_estimate_is_the_linear_one(pid_estimate):
    """The phase crosses -180 deg near 29 rad/s, inside the lines: both read ~43.9 dB."""
    m, lin = pid_estimate.margins, pid_estimate.linear_margins
    assert m["lines"] == pid_estimate.frequencies.size
    assert abs(m["gain_margin_db"] - lin["gain_margin_db"]) < 0.5
    assert abs(m["phase_crossover"] - lin["phase_crossover"]) < 1.0


@pytest.fixture(scope="module")
def rise_estimate():
    return estimate_frequency_response("RISE-TAS", angle=ANGLE, loop="common",
                                       frequencies=BAND)


@pytest.mark.parametrize("which", ["rise_estimate", "pid_estimate"])
def test_issue_19_validation_by_the_reports_judge(which, request):
    """RISE-TAS at 10 mV and PID-CC at 1 mV, the 30 deg hold: the report's verdict is 'agrees'.

    The criterion of issue 19 as the frequency report applies it
    (erectctl.reports.frequency_estimates.agreement): within 1 dB and 5 deg
    wherever the coherence exceeds 0.9, from 1 to 100 rad/s, against the
    at-rest model; every line of the band must be coherent.
    """
    from erectctl.reports.frequency_estimates import agreement
    est = request.getfixturevalue(which)
    a = agreement(est)
    assert a.treatment == "at_rest" and est.linear_model.startswith("at rest")
    assert a.band_lines == BAND.size == a.coherent_lines
    assert a.agrees, a.reasons
    assert a.max_gain_error_db < 1.0 and a.max_phase_error_deg < 5.0
    assert est.rod_speed_peak < 0.1 * est.smoothing_widths["eps_v"]


@pytest.mark.parametrize("loop", ["u1", "u2", "differential"])
def test_every_break_point_matches_the_margins_loop(loop):
    """Injection direction and measured coordinate of each loop are those of LOOPS.

    A wrong sign or a missing 1/2 in (u1 - u2)/2 would show as 180 deg or
    6 dB on every line.
    """
    est = estimate_frequency_response("PID-CC", angle=ANGLE, loop=loop, frequencies=BAND)
    dg, dp, coh = _agreement(est)
    assert np.all(coh > 0.9)
    assert np.max(np.abs(dg)) < 1.0
    assert np.max(np.abs(dp)) < 5.0


def test_rise_tas_via_the_command_line_json(capsys):
    from erectctl.cli import main
    status = main(["frest", "--controller", "RISE-TAS", "--angle", "30", "--loop", "common",
                   "--json"])
    assert status == 0
    rep = json.loads(capsys.readouterr().out)
    for key in ("frequencies", "gain_db", "phase_deg", "coherence", "linear_gain_db",
                "linear_phase_deg", "margins", "linear_margins", "linear_model"):
        assert key in rep
    assert rep["linear_model"].startswith("at rest")
    w = np.array(rep["frequencies"])
    band = (w >= 1.0) & (w <= 100.0)
    coh = np.array(rep["coherence"])[band]
    dg = (np.array(rep["gain_db"]) - np.array(rep["linear_gain_db"]))[band]
    dp = (np.array(rep["phase_deg"]) - np.array(rep["linear_phase_deg"]))[band]
    dp = (dp + 180.0) % 360.0 - 180.0
    good = coh > 0.9
    assert good.all()
    assert np.max(np.abs(dg)) < 1.0
    assert np.max(np.abs(dp)) < 5.0
    assert rep["amplitude"] == 1e-2
    assert rep["rod_speed_peak"] < 0.1 * rep["smoothing_widths"]["eps_v"]
    # the crossover (~221 rad/s) is within the default lines: both phase margins
    pm, pm_lin = rep["margins"]["phase_margin_deg"], rep["linear_margins"]["phase_margin_deg"]
    assert abs(pm - pm_lin) < 1.0


def test_pid_cc_departs_from_the_at_rest_model_once_the_rods_reach_the_friction_width(
        pid_estimate):
    """Amplitude dependence of the smoothed Coulomb friction (a relay of width eps_v).

    At 0.1 V the rods reach about eps_v = 2 mm/s, where tanh(v / eps_v) is no
    longer its slope at v = 0: the seal friction damps less than the at-rest
    model's F_c / eps_v and the estimate departs from it (about 1.3 dB and
    6 deg between 30 and 60 rad/s), while at 1 mV it agrees within 0.1 dB.
    """
    big = estimate_frequency_response("PID-CC", angle=ANGLE, loop="common", amplitude=0.1,
                                      frequencies=BAND)
    eps_v = big.smoothing_widths["eps_v"]
    assert big.rod_speed_peak > 0.5 * eps_v > 10 * pid_estimate.rod_speed_peak
    dg_small = _agreement(pid_estimate)[0]
    dg_big, _dp, coh = _agreement(big)
    assert np.all(coh > 0.9)                      # periodic: a distortion, not noise
    assert np.max(np.abs(dg_big)) > 0.5 > 5 * np.max(np.abs(dg_small))


@pytest.mark.parametrize("kwargs, field", [
    ({"angle": 30.0}, "angle"),                     # degrees by mistake
    ({"angle": ANGLE, "amplitude": 0.0}, "amplitude"),
    ({"angle": ANGLE, "loop": "both"}, "loop"),
    ({"angle": ANGLE, "frequencies": [1.5]}, "frequencies"),
    ({"angle": ANGLE, "frequencies": [5000.0]}, "frequencies"),
    ({"angle": ANGLE, "periods": 1}, "periods"),
    ({"angle": ANGLE, "coherence_min": 1.0}, "coherence_min"),
    ({"angle": math.radians(5.0), "motion": True}, "periods"),  # record before t = 0
])
def test_bad_arguments_name_the_field(kwargs, field):
    with pytest.raises(ParameterError, match=field):
        estimate_frequency_response("PID-CC", **kwargs)


def test_cli_bad_angle_is_a_usage_error(capsys):
    from erectctl.cli import main
    with pytest.raises(SystemExit) as exc:
        main(["frest", "--controller", "RISE-TAS", "--angle", "95"])
    assert exc.value.code == 2
