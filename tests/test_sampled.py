"""Sampled-data runs (erectctl.simulation.sampled): a digital controller on the plant.

They converge to the continuous loop as the sample time goes to zero (first
order: forward Euler and the zero-order hold), the commands switch exactly at
t_k + tau, the sensors act as configured (quantization, noise with a seed,
the encoder's rate estimate), and bad arguments are refused.
"""

import json
import math

import numpy as np
import pytest

import erectctl
from erectctl import ParameterError, Sensor, Sensors, encoder
from helpers import run_cli

CASE = 1
HORIZON = 6.0          # [s]: lift-off and the constant-power phase


@pytest.fixture(scope="module")
def continuous():
    return erectctl.simulate("RISE-TAS", CASE, t_final=HORIZON)


def _gap(a, b):
    return float(np.max(np.abs(a.signals["tracking_error"] - b.signals["tracking_error"])))


def test_converges_to_the_continuous_loop_as_T_goes_to_zero(continuous):
    """Measured on the charged circuit: the gap falls from 6.7e-4 rad at T = 1 ms to
    2.2e-6 at 0.5 ms and 4.7e-7 at 0.25 ms (1.7e-7 at 62.5 us, the integration error of
    the two runs at rtol 1e-6: 3.8e-7 and 5e-8 with CVODE restarted at every switch); for
    T >= 1 ms it is set at lift-off (t ~ 0.5 s)."""
    periods = (1e-3, 5e-4, 2.5e-4)
    gaps = [_gap(erectctl.simulate("RISE-TAS", CASE, t_final=HORIZON, sample_time=T),
                 continuous) for T in periods]
    assert gaps[0] > gaps[1] > gaps[2]
    assert gaps[2] < 1e-6                                            # [rad]


@pytest.mark.xfail(strict=True, reason=(
    "measured on the charged circuit (eps_sign = 1e-4, v0_min = 3 mm/s): gap / T is "
    "0.43, 0.28, 0.67 rad/s at T = 4, 2, 1 ms (a lift-off transient of the sampled loop, "
    "t ~ 0.5 s) and 4.3e-3, 1.9e-3, 2.3e-3, 2.8e-3 rad/s at 0.5, 0.25, 0.125, 0.0625 ms "
    "(the integration error at rtol 1e-6 below 0.25 ms): "
    "the run converges, but not at a constant first-order rate in this range (on the "
    "earlier ideal-valve plant: 0.039, 0.040, 0.041 rad/s at 4, 2, 1 ms)"))
def test_converges_at_first_order(continuous):
    periods = (4e-3, 2e-3, 1e-3)
    gaps = [_gap(erectctl.simulate("RISE-TAS", CASE, t_final=HORIZON, sample_time=T),
                 continuous) for T in periods]
    assert gaps[0] > gaps[1] > gaps[2]
    slopes = [g / T for g, T in zip(gaps, periods)]
    assert max(slopes) / min(slopes) < 1.1


@pytest.mark.parametrize("law, track_rel", [("PID-CC", 0.01), ("RISE-TAS", 0.05)])
def test_carried_integrator_agrees_with_a_tight_tolerance_run(law, track_rel):
    """CVODE carried across the hold switches (no restart: only the right-hand side
    jumps) at the default rtol = 1e-6 gives the tracking and sync M_e of the same run at
    rtol = 1e-10 within the error documented in erectctl.simulation.sampled: 1 %, and 5 %
    on the RISE-TAS tracking M_e, which its noisy readings make sensitive (measured over
    3 s: 3e-5 and 4e-6 for PID-CC, 4.5 % and 0.2 % for RISE-TAS)."""
    kw = dict(t_final=3.0, sample_time=1e-3, delay=5e-4,
              sensors=erectctl.realistic_sensors())
    run = erectctl.simulate(law, CASE, **kw)
    ref = erectctl.simulate(law, CASE, rtol=1e-10, **kw)
    assert run.ok and ref.ok
    assert run.tracking.Me == pytest.approx(ref.tracking.Me, rel=track_rel)
    assert run.sync.Me == pytest.approx(ref.sync.Me, rel=0.01)


def test_commands_switch_exactly_at_the_sample_instants_plus_the_delay():
    T, tau = 2e-3, 5e-4
    res = erectctl.simulate("PID-CC", CASE, t_final=0.5, sample_time=T, delay=tau, dt=1e-4)
    u = res.signals["u1"]
    steps = np.flatnonzero(np.diff(u) != 0.0) + 1       # first sample of each new value
    t_switch = res.t[steps]
    phase = np.mod(t_switch - tau, T)
    # on a 0.1 ms grid a switch at t_k + tau shows at the first sample at or after it
    assert np.all((phase < 1e-4 + 1e-12) | (phase > T - 1e-12))
    assert res.signals["u1"][0] == 0.0                 # pumps at rest before the first command


def test_output_times_that_round_onto_a_switch_are_recorded_there():
    """T = 2 ms, tau = 1 ms on the default output grid: the grid's t = 1 s and the
    sample clock's 500 T round to neighbouring floats, a step CVODE refuses (it stopped
    there with CV_TOO_CLOSE).  The run completes and is continuous in the delay: a delay
    1e-9 s longer gives the same run to the integrator's error (CVODE is carried across the
    switches, so its step sequence depends on where they are: 1.02e-7 m on xp1 ~ 8 mm with
    the limited charge supply, 13 rtol = 1e-6 of it (4e-8 m before its fast charge
    pressures joined the step sequence); with a restart at every switch it was below
    1e-8 m)."""
    T = 2e-3
    a = erectctl.simulate("PID-CC", CASE, t_final=1.5, sample_time=T, delay=1e-3)
    b = erectctl.simulate("PID-CC", CASE, t_final=1.5, sample_time=T, delay=1e-3 + 1e-9)
    assert not [w for w in a.warnings if w.kind == "integration_failed"]
    assert a.t_end == pytest.approx(1.5) or a.t[-1] == pytest.approx(1.5)
    assert a.tracking.Me == pytest.approx(b.tracking.Me, rel=1e-5)
    assert np.max(np.abs(a.signals["xp1"] - b.signals["xp1"])) < 2e-7


def test_a_one_sample_delay_shifts_the_commands_by_one_sample():
    T = 2e-3
    a = erectctl.simulate("PID-CC", CASE, t_final=0.2, sample_time=T, delay=0.0, dt=T)
    b = erectctl.simulate("PID-CC", CASE, t_final=0.2, sample_time=T, delay=T, dt=T)
    # the first command is identical (same plant state at t = 0); with tau = T it acts
    # one sample later
    assert a.signals["u1"][0] != 0.0 and b.signals["u1"][0] == 0.0
    assert b.signals["u1"][1] == pytest.approx(a.signals["u1"][0], rel=1e-12)


def test_sensors_act_and_the_seed_repeats_a_noisy_run():
    T = 1e-3
    noisy = Sensors(theta=encoder(17), theta_dot=None, rate_filter=5e-3,
                    P_Z1=Sensor(noise_sd=2e4), P_Z2=Sensor(noise_sd=2e4), seed=3)
    a = erectctl.simulate("RISE-TAS", CASE, t_final=2.0, sample_time=T, sensors=noisy)
    b = erectctl.simulate("RISE-TAS", CASE, t_final=2.0, sample_time=T, sensors=noisy)
    np.testing.assert_array_equal(a.signals["theta"], b.signals["theta"])
    other = erectctl.simulate("RISE-TAS", CASE, t_final=2.0, sample_time=T,
                              sensors=Sensors(theta=encoder(17), theta_dot=None,
                                              rate_filter=5e-3, P_Z1=Sensor(noise_sd=2e4),
                                              P_Z2=Sensor(noise_sd=2e4), seed=4))
    assert not np.array_equal(a.signals["u1"], other.signals["u1"])
    ideal = erectctl.simulate("RISE-TAS", CASE, t_final=2.0, sample_time=T)
    assert not np.array_equal(a.signals["u1"], ideal.signals["u1"])
    assert a.ok


def test_a_coarse_encoder_without_rate_sensor_shows_in_the_commands():
    """A 10-bit encoder and no rate sensor: the readings are whole counts, and the rate
    estimate (raw difference, one count / T = 6 rad/s) moves the RISE commands."""
    T = 1e-3
    coarse = Sensors(theta=encoder(10), theta_dot=None, rate_filter=0.0)
    res = erectctl.simulate("RISE-TAS", CASE, t_final=1.0, sample_time=T, sensors=coarse)
    fine = erectctl.simulate("RISE-TAS", CASE, t_final=1.0, sample_time=T)
    count = 2 * math.pi / 2 ** 10
    theta_read = res.signals["z1"][:-1] + res.signals["x1d"][:-1]   # z1 = theta_m - x1d
    assert np.max(np.abs(theta_read / count - np.round(theta_read / count))) < 1e-6
    assert np.max(np.abs(res.signals["u1"] - fine.signals["u1"])) > 0.3      # [V] (0.69)
    # PID-CC does not notice: its angle-equivalent errors use x_p(theta_m), whose
    # quantization cancels that of theta_m to first order (the extensions carry it)
    pid = erectctl.simulate("PID-CC", CASE, t_final=1.0, sample_time=T, sensors=coarse)
    pid_fine = erectctl.simulate("PID-CC", CASE, t_final=1.0, sample_time=T)
    assert np.max(np.abs(pid.signals["u1"] - pid_fine.signals["u1"])) < 0.01


def test_a_users_controller_runs_sampled():
    from helpers import load_module
    ctrl = load_module("examples/pi_cross_coupling.py", "user_pi_cc_sampled").pi_cross_coupling()
    cont = erectctl.simulate(ctrl, CASE, t_final=3.0)
    res = erectctl.simulate(ctrl, CASE, t_final=3.0, sample_time=5e-4)
    assert _gap(res, cont) < 0.05 * np.max(np.abs(cont.signals["tracking_error"]))


@pytest.mark.parametrize("kwargs, match", [
    (dict(sample_time=1e-3, engine="control"), "engine='compiled'"),
    (dict(sample_time=0.0), "sample_time"),
    (dict(sample_time=float("nan")), "sample_time"),
    (dict(sample_time=1.0), "sample_time"),
    (dict(sample_time=1e-3, delay=2e-3), "delay"),
    (dict(sample_time=1e-3, delay=-1e-4), "delay"),
    (dict(delay=1e-3), "needs a sample_time"),
    (dict(sensors=Sensors()), "need a sample_time"),
    (dict(sample_time=1e-3, sensors={"theta": 1}), "erectctl.Sensors"),
    (dict(sample_time="1 ms"), "number"),
])
def test_bad_sampling_arguments(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        erectctl.simulate("RISE-TAS", CASE, t_final=0.1, **kwargs)


def test_the_cli_runs_a_sampled_controller_with_realistic_sensors(capsys):
    """``erectctl simulate --sample-time --delay --sensors realistic --json`` is the Python
    run with the same arguments, and says how it was sampled."""
    status, out, _err = run_cli(["simulate", "--case", "1", "--controller", "RISE-TAS",
                                 "--t-final", "1", "--sample-time", "1e-3", "--delay", "5e-4",
                                 "--sensors", "realistic", "--seed", "4", "--json"], capsys)
    data = json.loads(out)
    ref = erectctl.simulate("RISE-TAS", CASE, t_final=1.0, sample_time=1e-3, delay=5e-4,
                            sensors=erectctl.realistic_sensors(4))
    assert status in (0, 3)
    assert data["results"][0]["tracking"]["Me"] == pytest.approx(ref.tracking.Me, rel=1e-12)
    assert data["sampling"]["sample_time"] == 1e-3 and data["sampling"]["delay"] == 5e-4
    assert data["sampling"]["sensors"]["theta_dot"] is None          # no rate sensor
    assert data["sampling"]["sensors"]["theta"]["resolution"] == pytest.approx(
        2 * math.pi / 2 ** 17)


@pytest.mark.parametrize("argv, match", [
    (["--delay", "1e-3"], "--delay needs --sample-time"),
    (["--sensors", "realistic"], "--sensors needs --sample-time"),
    (["--sample-time", "1"], "--sample-time = 1.0 s is outside"),
    (["--sample-time", "1e-3", "--delay", "2e-3"], "--delay = 0.002 s is outside"),
    (["--sample-time", "1e-3", "--engine", "control"], "engine='compiled'"),
    (["--sample-time", "1e-3", "--seed", "-1"], "--seed = -1"),
])
def test_the_cli_refuses_bad_sampling_options(argv, match, capsys):
    status, out, err = run_cli(["simulate", "--case", "1", "--controller", "PID-CC", "--json"]
                               + argv, capsys)
    assert status == 2 and out == "" and match in err and len(err.strip().splitlines()) == 1


def test_realistic_sensors_press_the_load_into_the_end_stops_unless_the_law_unloads_them():
    """The reference ends at 90 deg, the full stroke.  Continuous and with ideal sensors
    RISE-TAS stops short of the extended stops (docs/model.md, Section 9); at 1 kHz with
    realistic_sensors() its paper-gain run passes the full stroke after the reference's
    end, presses into the stops and opens a relief valve there, which the in-position
    unloading of collision 'full' prevents (docs/tuning.md, "What the design space must
    hold")."""
    kw = dict(sample_time=1e-3, delay=5e-4, sensors=erectctl.realistic_sensors())
    full_stroke = erectctl.Parameters().cylinder.stroke1 + erectctl.Parameters().cylinder.stroke2
    paper = erectctl.simulate("RISE-TAS", CASE, **kw)
    unloaded = erectctl.simulate("RISE-TAS", CASE, gains=erectctl.Gains(collision="full"), **kw)
    after = paper.t > paper.t_end
    assert np.max(paper.signals["xp1"][after]) > full_stroke
    assert np.max(paper.signals["theta"][after]) > math.radians(90.0)
    relief = [w.time for w in paper.warnings if w.kind == "relief_open"]
    assert relief and min(relief) > paper.t_end
    assert not [w for w in unloaded.warnings if w.kind == "relief_open"]
    assert unloaded.ok and unloaded.tracking.Me < 0.5 and unloaded.sync.Me < 2.0
    assert paper.tracking.Me > 0.5 and paper.sync.Me > 2.0
