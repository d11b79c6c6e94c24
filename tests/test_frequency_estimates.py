"""Section 2b of the frequency report (erectctl.reports.frequency_estimates).

The verdict of issue 19's validation is computed from the estimate's
numbers: these tests give the judge synthetic estimates whose truth is
known (an agreeing loop, a relay past its smoothing width, a drifting hold,
a time-varying loop) and check the verdict and that each reason carries the
number that explains it; then that the study estimates every loop once, and
that the figure overlay puts the estimate's lines on the linear model's.
The real estimates' agreement is tests/test_frest.py's.
"""

import dataclasses
import math

import numpy as np
import pytest

from erectctl.analysis import bode_data
from erectctl.analysis.frest import FrequencyResponseEstimate, default_frequencies
from erectctl.figures import bode_figure
from erectctl.reports import frequency_estimates as fe

W = default_frequencies()
EPS_V = 2e-3


def _estimate(*, gain_db=0.0, phase_deg=0.0, coherence=1.0, motion=False, rod_speed=1e-5,
              drift=0.0, angle_range=(29.999, 30.001), loop="common", controller="RISE-TAS"):
    """An estimate whose response is the model's times 10^(gain/20) e^(j phase) per line."""
    lin = (100.0 / (1j * W)) * np.exp(-1j * W / 500.0)
    err = 10.0 ** (np.broadcast_to(gain_db, W.shape) / 20.0) * np.exp(
        1j * np.radians(np.broadcast_to(phase_deg, W.shape)))
    nan = {"gain_margin_db": math.nan, "phase_margin_deg": math.nan, "gain_crossover": math.nan,
           "phase_crossover": math.nan, "stability_margin": math.nan, "lines": W.size,
           "disk_margin": math.nan, "open_loop_unstable_poles": 0}
    return FrequencyResponseEstimate(
        controller=controller, loop=loop, angle_deg=30.0, motion=motion, amplitude=1e-2,
        frequencies=W, response=lin * err, coherence=np.broadcast_to(coherence, W.shape),
        linear_response=lin, linear_model="synthetic", margins=nan, linear_margins=nan,
        linear_margins_on_lines=nan, coherence_min=0.9, window=(10.0, 28.85),
        angle_range_deg=angle_range, rod_speed_peak=rod_speed,
        smoothing_widths={"eps_v": EPS_V, "eps_f": 1e-3}, u_peak=1e-3, drift=drift,
        settle=3.0, transient=2, wall_time=1.0)


def _band():
    return (W >= fe.BAND[0]) & (W <= fe.BAND[1])


def test_an_estimate_within_the_tolerance_agrees():
    a = fe.agreement(_estimate(gain_db=0.9, phase_deg=-4.9))
    assert a.agrees and a.reasons == ()
    assert a.band_lines == a.coherent_lines == int(_band().sum())
    assert a.max_gain_error_db == pytest.approx(0.9)
    assert a.max_phase_error_deg == pytest.approx(4.9)
    assert a.treatment == "at_rest"


def test_lines_outside_the_band_are_not_judged():
    gain = np.where(_band(), 0.0, 6.0)            # 6 dB off only above 100 rad/s
    assert fe.agreement(_estimate(gain_db=gain)).agrees


def test_an_estimate_without_lines_in_the_band_does_not_agree_and_says_why():
    a = fe.agreement(_estimate(), band=(2000.0, 3000.0))
    assert not a.agrees and a.band_lines == 0 and math.isnan(a.max_gain_error_db)
    (reason,) = a.reasons
    assert "no excited line lies in 2000-3000 rad/s" in reason


def test_a_relay_past_its_width_is_named_with_the_rod_speed():
    """Coherent but 2 dB off, rods at 0.95 eps_v: the friction's amplitude dependence."""
    gain = np.where((W > 20) & (W < 70), 2.0, 0.0)
    a = fe.agreement(_estimate(gain_db=gain, rod_speed=0.95 * EPS_V))
    assert not a.agrees
    assert a.max_gain_error_db == pytest.approx(2.0)
    (reason,) = a.reasons
    assert "amplitude dependence" in reason and "0.95 eps_v" in reason
    assert "0.0019 m/s" in reason


def test_an_unexplained_error_is_said_to_be_unexplained():
    a = fe.agreement(_estimate(phase_deg=np.where(W == 9.0, 7.0, 0.0)))
    (reason,) = a.reasons
    assert "not explained" in reason and "7.0 deg at 9 rad/s" in reason


def test_incoherent_lines_at_a_drifting_hold_name_the_drift():
    coh = np.where(W < 4.0, 0.5, 1.0)
    a = fe.agreement(_estimate(coherence=coh, drift=3e-4))
    assert not a.agrees and a.coherent_lines == a.band_lines - int(((W < 4) & _band()).sum())
    (reason,) = a.reasons
    assert "below coherence 0.9" in reason and "drifts by 0.0003 rad" in reason


def test_a_motion_estimate_quotes_the_models_variation_along_the_record():
    gain = np.where(W == 31.0, 3.0, 0.0)
    est = _estimate(gain_db=gain, motion=True, angle_range=(21.4, 39.1))
    variation = {"frequency": 31.0, "angles": (21.4, 39.1), "gain_db": (8.0, 14.0),
                 "phase_deg": (-100.0, -120.0)}
    a = fe.agreement(est, variation=variation)
    assert not a.agrees and a.treatment == "in_motion" and a.worst_frequency == 31.0
    (reason,) = a.reasons
    assert "21.4-39.1 deg" in reason and "8.00 and 14.00 dB" in reason
    assert "outside that range" not in reason     # 13.2 dB: inside 8..14 dB
    far = dict(variation, gain_db=(-20.0, -19.0))
    (reason,) = fe.agreement(est, variation=far).reasons
    assert "outside that range" in reason and "unexplained" in reason


def test_a_motion_line_beyond_the_models_range_says_what_the_smaller_probe_shows():
    """Outside the range of the frozen-time models: amplitude dependence if a smaller
    probe reads otherwise, else the return difference at which the probe reaches u."""
    gain = np.where(W == 31.0, 3.0, 0.0)
    est = _estimate(gain_db=gain, motion=True, angle_range=(21.4, 39.1))
    g31 = float(est.gain_db[W == 31.0][0])
    base = {"frequency": 31.0, "angles": (21.4, 39.1), "gain_db": (-20.0, -19.0),
            "phase_deg": (-100.0, -120.0), "return_difference_db": 62.3}
    same = dict(base, small_probe={"amplitude": 2e-3, "gain_db": g31 + 0.1})
    (reason,) = fe.agreement(est, variation=same).reasons
    assert "unexplained" not in reason and "not amplitude dependence" in reason
    assert "with a 2 mV probe the line reads" in reason and "|1 + L| of the model is 62.3 dB" \
        in reason and "62 dB below the injection" in reason
    other = dict(base, small_probe={"amplitude": 2e-3, "gain_db": g31 + 5.0})
    (reason,) = fe.agreement(est, variation=other).reasons
    assert "amplitude dependence, a relay or a valve" in reason


def test_the_study_runs_the_smaller_probe_only_where_the_models_do_not_explain(monkeypatch):
    calls = []
    gain = np.where(W == 31.0, 60.0, 0.0)       # 70 dB: above the real models (~47 dB)

    def fake(name, *, angle, loop, motion, amplitude, coherence_min, params, gains):
        calls.append((loop, motion, amplitude))
        return dataclasses.replace(_estimate(loop=loop, motion=motion, controller=name,
                                             gain_db=gain if motion else 0.0,
                                             angle_range=(29.0, 31.0)), amplitude=amplitude)

    monkeypatch.setattr(fe, "estimate_frequency_response", fake)
    study = fe.frequency_estimates_study(("RISE-TAS",), None, gains={"RISE-TAS": None},
                                         loops=("common",))
    small = [c for c in calls if c[2] != fe.FREST_AMPLITUDE]
    assert small == [("common", True, pytest.approx(fe.SMALL_PROBE * fe.FREST_AMPLITUDE))]
    v = study.variation[("RISE-TAS", "common", True)]
    assert v["small_probe"]["amplitude"] == pytest.approx(2e-3)
    (reason,) = study.agreements[("RISE-TAS", "common", True)].reasons
    assert "not amplitude dependence" in reason


def test_the_study_estimates_each_loop_and_setting_once(monkeypatch):
    calls = []

    def fake(name, *, angle, loop, motion, amplitude, coherence_min, params, gains):
        calls.append((name, loop, motion))
        assert angle == pytest.approx(math.radians(fe.FREST_ANGLE))
        assert amplitude == fe.FREST_AMPLITUDE and coherence_min == fe.COHERENCE_MIN
        return _estimate(loop=loop, motion=motion, controller=name)

    monkeypatch.setattr(fe, "estimate_frequency_response", fake)
    study = fe.frequency_estimates_study(("RISE-TAS",), None, gains={"RISE-TAS": None})
    assert sorted(calls) == sorted(set(calls))
    assert set(calls) == {("RISE-TAS", lp, m) for lp in fe.FREST_LOOPS for m in fe.SETTINGS}
    assert all(a.agrees for a in study.agreements.values())
    text = " ".join(fe.validation_statement(study))
    assert text.count("**agrees**") == len(fe.FREST_LOOPS)
    assert "Not in this report, so not validated here: PID-CC." in text


def test_the_overlay_puts_each_estimate_on_its_panel():
    data = bode_data("RISE-TAS", [15.0, 30.0], loops=("common",), omega=np.logspace(0, 3, 200),
                     treatment="at_rest")
    fig = bode_figure(data)
    h30 = data.curves[1][0]
    # the estimate is the 30 deg model itself at the lines
    exact = bode_data("RISE-TAS", [30.0], loops=("common",), omega=W,
                      treatment="at_rest").curves[0][0]
    est = dataclasses.replace(_estimate(), response=exact, linear_response=exact)
    n_lines = len(fig.axes[0].lines)
    fe.overlay_estimates(fig, data, {"common": est}, label="measured")
    gain_line, phase_line = fig.axes[0].lines[n_lines], fig.axes[1].lines[-1]
    np.testing.assert_allclose(gain_line.get_ydata(), 20 * np.log10(np.abs(exact)))
    # the phase sits on the unwrapped 30 deg line, not wrapped into (-180, 180]
    model = np.interp(np.log(W), np.log(data.omega), np.degrees(np.unwrap(np.angle(h30))))
    inside = (W >= 1.0) & (W <= 1000.0)
    assert np.max(np.abs(phase_line.get_ydata()[inside] - model[inside])) < 5.0
