"""Tests of erectctl.analysis.discrete: the linear model of the sampled-data loop.

Each piece is checked against an independent computation: the series
connection of the separately linearized plant and controller against the
loop of ``linearize``; the delayed zero-order hold against
``control.sample_system`` (tau = 0), a one-sample delay (tau = T) and a
piecewise-constant integration of the continuous system; the controller's
Euler step against ``control.sample_system(..., "euler")``; the wiring
against ``control.interconnect``; the rate estimate against its recursion;
the margins against closed forms of a sampled integrator loop; and the
discrete margins of the erection loops against the continuous ones as
T -> 0.
"""

import math

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from erectctl import analysis as an
from erectctl.analysis import discrete as dc
from erectctl.analysis import discretize as dz
from erectctl.analysis.linear import linear_model
from erectctl.errors import ParameterError
from erectctl.model.sensors import Sensor, Sensors, encoder, realistic_sensors
from helpers import dense_response

THETA = math.radians(30.0)


@pytest.fixture(scope="module")
def rise_parts():
    return dc._parts(THETA, "RISE-TAS", None, None, None, None)


@pytest.fixture(scope="module")
def continuous_rise():
    # the sampled loop is linearised at rest (analysis/discrete.py)
    return an.margins(THETA, "RISE-TAS", treatment="at_rest")


def _random_system(seed=0, n=3, m=2, p=2):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) - 2.0 * np.eye(n)
    return control.ss(A, rng.normal(size=(n, m)), rng.normal(size=(p, n)), np.zeros((p, m)),
                      inputs=["u1", "u2"], outputs=["y1", "y2"])


# -- 1. plant and controller separately ------------------------------------------

@pytest.mark.parametrize("name", ["RISE-TAS", "RISE-NN-TAS", "PID-CC"])
def test_parts_wired_back_are_the_loop_of_linearize(name):
    P, K = dc._parts(THETA, name, None, None, None, None)
    loop = linear_model(THETA, name)
    assert P.outputs == K.inputs
    n, m = P.A.shape[0], K.A.shape[0]
    A = np.block([[P.A, np.zeros((n, m))], [K.B @ P.C, K.A]])
    B = np.vstack([P.B, np.zeros((m, 2))])
    C = np.hstack([K.D @ P.C, K.C])
    xs = loop.x_scale                       # compare in scaled coordinates
    for got, ref in ((A * xs[None, :] / xs[:, None], loop.A * xs[None, :] / xs[:, None]),
                     (B / xs[:, None], loop.B / xs[:, None]),
                     (C * xs[None, :], loop.C * xs[None, :])):
        assert np.max(np.abs(got - ref)) <= 1e-6 * np.max(np.abs(ref))
    assert np.all(loop.D == 0.0)
    # The public StateSpaces, through python-control's own series connection.
    parts = an.linearize_parts(THETA, name)
    w = np.logspace(-3, 4, 60)
    # evaluated by a dense solve: python-control's own evaluation (slycot's TB05AD where
    # it is installed) errs by 5e-4 of the peak at 1e-3 rad/s, next to the loop's poles
    # at 0 and 5.9e-4 rad/s (tests/test_realisation.py judges that evaluation)
    H1 = dense_response(control.series(parts.plant, parts.controller), w)
    H2 = dense_response(an.linearize(THETA, name), w)
    assert np.max(np.abs(H1 - H2)) <= 1e-6 * np.max(np.abs(H2))
    assert parts.u_ctrl_at_hold == pytest.approx(loop.u_ctrl, abs=1e-12)


# -- 2. discretisation ------------------------------------------------------------

def test_zero_delay_is_control_sample_system_zoh(rise_parts):
    P = rise_parts[0]
    Ps = P.statespace(scaled=True)
    for T in (1e-3, 2e-3):
        ours = dz.sample_with_delay(Ps, T)
        ref = control.sample_system(Ps, T, "zoh")
        assert ours.nstates == ref.nstates and ours.dt == T
        for a, b in ((ours.A, ref.A), (ours.B, ref.B), (ours.C, ref.C), (ours.D, ref.D)):
            assert np.allclose(a, b, rtol=1e-10, atol=1e-12 * np.max(np.abs(b)))


def test_full_sample_delay_is_one_sample_of_delay(rise_parts):
    Ps = rise_parts[0].statespace(scaled=True)
    T = 2e-3
    ours = dz.sample_with_delay(Ps, T, delay=T)
    zoh = control.sample_system(Ps, T, "zoh")
    assert ours.nstates == Ps.nstates + 2
    assert ours.state_labels[-2:] == ["u1_prev", "u2_prev"]
    z = np.exp(1j * np.linspace(0.01, math.pi, 40))
    for zk in z:
        assert np.allclose(ours(zk), zoh(zk) / zk, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("frac", [0.0, 0.3, 0.5, 1.0])
def test_delayed_hold_matches_the_continuous_system_driven_by_the_held_command(frac):
    """Integrate x' = Ax + Bu with u_k held on [t_k + tau, t_{k+1} + tau)."""
    sys = _random_system(1)
    T, N = 0.05, 12
    tau = frac * T
    v = np.random.default_rng(2).normal(size=(N, 2))
    A, B, C = np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C)
    x = np.zeros(3)
    y_ref = [C @ x]
    for k in range(N - 1):                     # samples y_1 .. y_{N-1}
        prev = v[k - 1] if k > 0 else np.zeros(2)
        pieces = [(k * T, k * T + tau, prev), (k * T + tau, (k + 1) * T, v[k])]
        for t0, t1, u in pieces:
            if t1 > t0:
                x = solve_ivp(lambda t, z, u=u: A @ z + B @ u, (t0, t1), x, method="DOP853",
                              rtol=1e-12, atol=1e-14).y[:, -1]
        y_ref.append(C @ x)
    d = dz.sample_with_delay(sys, T, tau)
    y = control.forced_response(d, np.arange(N) * T, v.T).outputs
    assert np.allclose(y.T, np.array(y_ref), rtol=1e-9, atol=1e-11)


def test_controller_euler_is_control_sample_system_euler(rise_parts):
    Ks = rise_parts[1].statespace()
    T = 1e-3
    ref = control.sample_system(Ks, T, "euler")
    assert np.allclose(ref.A, np.eye(Ks.nstates) + T * Ks.A, rtol=0, atol=1e-15)
    assert np.allclose(ref.B, T * Ks.B) and np.allclose(ref.C, Ks.C)
    assert np.allclose(ref.D, Ks.D)


def test_rate_estimate_is_the_filtered_difference_recursion():
    T, tf = 1e-3, 5e-3
    theta = np.cumsum(np.random.default_rng(3).normal(size=50)) * 1e-4
    a = math.exp(-T / tf)
    est, prev, out = 0.0, theta[0], []
    for th in theta:                           # the engine's convention
        est = a * est + (1 - a) * (th - prev) / T
        prev = th
        out.append(est)
    R = an.rate_estimate(T, tf)
    y = control.forced_response(R, np.arange(theta.size) * T, theta[None, :],
                                X0=[theta[0], 0.0]).outputs
    assert np.allclose(y, out, rtol=1e-12, atol=1e-14)
    # rate_filter = 0: the raw difference; and the T -> 0 limit s / (1 + tf s).
    R0 = an.rate_estimate(T, 0.0)
    assert np.allclose(control.forced_response(R0, np.arange(3) * T, [[0.0, 1.0, 3.0]],
                                               X0=[0.0, 0.0]).outputs, [0.0, 1e3, 2e3])
    w = 10.0
    Rs = an.rate_estimate(1e-5, tf)
    assert Rs(np.exp(1j * w * 1e-5)) == pytest.approx(1j * w / (1 + 1j * w * tf), rel=1e-3)


def test_assembled_loop_is_the_interconnect_of_its_parts():
    """P (ZOH + delay), R (rate estimate), K (Euler) wired by python-control by name."""
    rng = np.random.default_rng(4)
    P = control.ss(rng.normal(size=(3, 3)) - 2 * np.eye(3), rng.normal(size=(3, 2)),
                   rng.normal(size=(3, 3)), np.zeros((3, 2)), inputs=["u1", "u2"],
                   outputs=["theta", "theta_dot", "P_Z1"], name="P")
    K = control.ss(-np.eye(2), rng.normal(size=(2, 3)), rng.normal(size=(2, 2)),
                   rng.normal(size=(2, 3)), inputs=["theta", "theta_dot", "P_Z1"],
                   outputs=["u1_ctrl", "u2_ctrl"], name="K")
    T, tau, tf = 0.01, 0.004, 0.02
    G = dz.discretize_loop(P, K, T, delay=tau, rate_filter=tf)
    Pd = dz.sample_with_delay(P, T, tau, name="Pd")
    Kd = control.sample_system(K, T, "euler", name="Kd")
    Kd = control.ss(Kd.A, Kd.B, Kd.C, Kd.D, T, inputs=["theta", "rate", "P_Z1"],
                    outputs=["u1_ctrl", "u2_ctrl"], name="Kd")
    R = control.ss(an.rate_estimate(T, tf), inputs=["theta"], outputs=["rate"], name="R")
    ref = control.interconnect([Pd, R, Kd], inputs=["u1", "u2"],
                               outputs=["u1_ctrl", "u2_ctrl"], check_unused=False)
    assert G.dt == T and G.nstates == ref.nstates == 3 + 2 + 2 + 2
    for zk in np.exp(1j * np.linspace(0.05, math.pi, 25)):
        assert np.allclose(G(zk), ref(zk), rtol=1e-10, atol=1e-12)
    # With a rate sensor the controller reads the plant's theta_dot.
    G2 = dz.discretize_loop(P, K, T, delay=tau)
    Kd2 = control.sample_system(K, T, "euler", name="Kd2")
    ref2 = control.interconnect([Pd, Kd2], inputs=["u1", "u2"],
                                outputs=["u1_ctrl", "u2_ctrl"], check_unused=False)
    for zk in np.exp(1j * np.linspace(0.05, math.pi, 25)):
        assert np.allclose(G2(zk), ref2(zk), rtol=1e-10, atol=1e-12)


def test_sampled_loop_names_and_sizes():
    G = an.sampled_loop(THETA, "RISE-TAS", 1e-3, delay=0.5e-3, sensors=realistic_sensors())
    assert G.dt == 1e-3 and G.input_labels == ["u1", "u2"]
    assert G.output_labels == ["u1_ctrl", "u2_ctrl"]
    n = len(an.REDUCED_STATE_NAMES)
    assert [s.split("/")[0] for s in G.state_labels[n:]] == [
        "u1_prev", "u2_prev", "theta_prev", "theta_dot_est", "rise_integral"]
    assert np.all(np.asarray(G.D) == 0.0)      # the command of step k acts after y_k is read
    G0 = an.sampled_loop(THETA, "RISE-TAS", 1e-3)
    assert G0.nstates == n + 1                 # no delay states, a rate sensor


# -- 3. margins: closed forms ------------------------------------------------------

def _integrators(k):
    """Two sampled integrators y' = u with proportional control u = -k y per channel."""
    P = control.ss(np.zeros((2, 2)), np.eye(2), np.eye(2), np.zeros((2, 2)),
                   inputs=["u1", "u2"], outputs=["y1", "y2"])
    K = control.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), -k * np.eye(2),
                   inputs=["y1", "y2"], outputs=["u1_ctrl", "u2_ctrl"])
    return P, K


@pytest.mark.parametrize("kT", [0.2, 0.5])
def test_margins_of_a_sampled_integrator_in_closed_form(kT):
    """L(z) = kT / (z - 1): GM = 2 / (kT) at Nyquist, PM = 90 deg - asin(kT / 2)."""
    T = 0.01
    P, K = _integrators(kT / T)
    m = an.loop_margins(dz.discretize_loop(P, K, T))
    assert m["closed_loop_stable"]
    assert m["closed_loop_spectral_radius"] == pytest.approx(1 - kT, abs=1e-12)
    for name in an.LOOPS:
        v = m["loops"][name]
        assert v["gain_margin"] == pytest.approx(2.0 / kT, rel=1e-6)
        assert v["phase_crossover"] == pytest.approx(math.pi / T, rel=1e-6)
        assert v["phase_margin_deg"] == pytest.approx(90.0 - math.degrees(math.asin(kT / 2)),
                                                      abs=1e-3)
        assert v["gain_crossover"] == pytest.approx(2 / T * math.asin(kT / 2), rel=1e-5)
        # disk margin: 1 / max |S - 1/2| over the circle, S = (z - 1) / (z - 1 + kT)
        z = np.exp(1j * np.linspace(1e-6, math.pi, 20001))
        alpha = 1.0 / np.max(np.abs((z - 1) / (z - 1 + kT) - 0.5))
        assert v["disk_margin"] == pytest.approx(alpha, rel=1e-4)


def test_margins_of_a_sampled_integrator_with_a_one_sample_delay():
    """L(z) = kT / (z (z - 1)): GM = 1 / (kT) at w T = pi/3, PM = 90 deg - 3 asin(kT/2)."""
    T, kT = 0.01, 0.3
    P, K = _integrators(kT / T)
    m = an.loop_margins(dz.discretize_loop(P, K, T, delay=T))
    v = m["loops"]["common"]
    assert m["closed_loop_stable"]
    assert v["gain_margin"] == pytest.approx(1.0 / kT, rel=1e-6)
    assert v["phase_crossover"] == pytest.approx(math.pi / (3 * T), rel=1e-6)
    assert v["phase_margin_deg"] == pytest.approx(90 - 3 * math.degrees(math.asin(kT / 2)),
                                                  abs=1e-3)
    # kT > 1: unstable (z^2 - z + kT has roots outside the unit circle).
    P, K = _integrators(1.2 / T)
    m = an.loop_margins(dz.discretize_loop(P, K, T, delay=T))
    assert not m["closed_loop_stable"]
    assert all(v["disk_margin"] == 0.0 for v in m["loops"].values())


def test_general_delay_is_the_modified_z_transform_of_an_integrator():
    """1/s with ZOH and delay tau: ((T - tau) z + tau) / (z (z - 1))."""
    T, tau = 0.01, 0.0037
    P, _K = _integrators(1.0)
    Pd = dz.sample_with_delay(P[0, 0], T, tau)
    for zk in np.exp(1j * np.linspace(0.1, 3.0, 12)):
        assert Pd(zk) == pytest.approx(((T - tau) * zk + tau) / (zk * (zk - 1)), rel=1e-10)


# -- 3. margins of the erection loops -----------------------------------------------

def test_discrete_margins_converge_to_the_continuous_ones(rise_parts, continuous_rise):
    """First order in T: each halving of T halves the gap to the continuous margins."""
    P, K = rise_parts
    errors, wc = [], continuous_rise["loops"]["u1"]["gain_crossover"]
    times = (1e-3, 0.5e-3, 0.25e-3, 0.125e-3)
    for T in times:
        m = dc._discrete(P, K, T, 0.0, Sensors(), None)
        assert m["closed_loop_stable"]
        errors.append([abs(m["loops"][lp][key] - continuous_rise["loops"][lp][key])
                       for lp in an.LOOPS for key in ("phase_margin_deg", "disk_margin")])
    errors = np.array(errors)
    ratios = errors[:-1] / errors[1:]
    assert np.all((ratios > 1.6) & (ratios < 2.4)), ratios
    # at most the hold's and Euler's lag, w_c T, at the last step
    assert np.max(errors[-1, 0::2]) < math.degrees(wc * times[-1])
    alpha = np.array([continuous_rise["loops"][lp]["disk_margin"] for lp in an.LOOPS])
    assert np.max(errors[-1, 1::2] / alpha) < 0.05


def test_zoh_and_delay_cost_about_wc_times_the_lag(rise_parts, continuous_rise):
    """The delay costs w_c tau of phase, the hold (with Euler) about w_c T / 2.

    Exactly so in the common and differential loops (the modes decouple);
    broken at u1 or u2 the other channel, closed, is delayed as well and
    the cost is larger.
    """
    P, K = rise_parts
    T = 0.25e-3
    m0 = dc._discrete(P, K, T, 0.0, Sensors(), None)
    m1 = dc._discrete(P, K, T, T / 2, Sensors(), None)
    for lp in an.LOOPS:
        wc = m0["loops"][lp]["gain_crossover"]
        lag = math.degrees(wc * T / 2)
        hold = continuous_rise["loops"][lp]["phase_margin_deg"] - m0["loops"][lp][
            "phase_margin_deg"]
        delay = m0["loops"][lp]["phase_margin_deg"] - m1["loops"][lp]["phase_margin_deg"]
        if lp in ("common", "differential"):
            assert delay == pytest.approx(lag, rel=0.05)
            assert hold == pytest.approx(lag, rel=0.2)
        else:
            assert 0.95 * lag < delay < 2.5 * lag
            assert 0.8 * lag < hold < 2.5 * lag


def test_discrete_margins_api_and_table():
    s = realistic_sensors()
    m = an.discrete_margins(THETA, "RFC-TAS", 2e-3, delay=1e-3, sensors=s)
    assert m["sample_time"] == 2e-3 and m["delay"] == 1e-3 and m["rate_estimate"]
    assert m["rate_filter"] == s.rate_filter and m["nyquist"] == pytest.approx(math.pi / 2e-3)
    assert m["closed_loop_stable"] and 0 < m["closed_loop_spectral_radius"] < 1
    assert set(m["loops"]) == set(an.LOOPS)
    for v in m["loops"].values():
        assert v["gain_crossover"] <= m["nyquist"]
    rows = an.discrete_margins_table((30.0,), "RFC-TAS", (1e-3, 2e-3), delay=lambda T: T / 2,
                                     sensors=s, as_frame=False)
    assert len(rows) == 8 and {r["sample_time"] for r in rows} == {1e-3, 2e-3}
    same = [r for r in rows if r["sample_time"] == 2e-3 and r["loop"] == "common"][0]
    assert same["phase_margin_deg"] == pytest.approx(
        m["loops"]["common"]["phase_margin_deg"], abs=1e-9)
    one = an.discrete_margins(THETA, "RFC-TAS", 2e-3, delay=1e-3, sensors=s, loops=("common",))
    assert list(one["loops"]) == ["common"]
    assert one["loops"]["common"] == m["loops"]["common"]
    with pytest.raises(ParameterError, match="unknown loop"):
        an.discrete_margins(THETA, "RFC-TAS", 2e-3, loops=("sum",))


def test_stability_limit_brackets_the_loss_of_stability():
    out = an.stability_limit(THETA, "RISE-TAS", 0.5, sensors=None, t_min=1e-3, t_max=0.1)
    lo, hi = out["bracket"]
    assert out["stable_at_t_min"] and lo < hi <= 0.1 and hi - lo <= 1e-3 * hi
    assert out["mode_frequency"] > 0.0
    for T, stable in ((lo, True), (hi, False)):
        assert an.discrete_margins(THETA, "RISE-TAS", T, delay=T / 2, loops=("common",))[
            "closed_loop_stable"] is stable


def test_measurement_noise_adds_up_and_has_the_rate_estimate_in_closed_form():
    s = realistic_sensors()
    out = an.measurement_noise(THETA, "RFC-TAS", 1e-3, delay=0.5e-3, sensors=s)
    parts = np.array(list(out["by_sensor"].values()))
    assert set(out["by_sensor"]) == {"theta", "P_Z1", "P_F1", "P_Z2", "P_F2"}
    assert np.all(parts > 0.0)
    assert np.allclose(np.sqrt((parts ** 2).sum(axis=0)), out["u_rms"])
    q = encoder(17).resolution
    a = math.exp(-1e-3 / s.rate_filter)
    # white noise q^2/12 through (1 - a)/T (1 - 1/z)/(1 - a/z): variance sum of h_k^2
    h = np.concatenate([[1.0], -(1 - a) * a ** np.arange(4000)]) * (1 - a) / 1e-3
    assert out["rate_estimate_rms"] == pytest.approx(q / math.sqrt(12) * np.sqrt(np.sum(h ** 2)),
                                                     rel=1e-9)
    ideal = an.measurement_noise(THETA, "RFC-TAS", 1e-3)
    assert ideal["u_rms"] == (0.0, 0.0) and ideal["rate_estimate_rms"] is None
    assert out["closed_loop_stable"] and ideal["closed_loop_stable"]
    # an unstable sampled loop has no stationary noise
    slow = an.measurement_noise(THETA, "RISE-TAS", 0.1, delay=0.05, sensors=s)
    assert not slow["closed_loop_stable"] and slow["u_rms"] == (math.inf, math.inf)


def test_measurement_noise_against_the_interconnected_parts():
    """The command noise of a loop assembled independently by control.interconnect."""
    from scipy.linalg import solve_discrete_lyapunov

    from erectctl.analysis.frequency import effective_integrators

    T, tau, tf, sd = 2e-3, 1e-3, 2e-3, 1e-4
    s = Sensors(theta=Sensor(noise_sd=sd), theta_dot=None, rate_filter=tf)
    out = an.measurement_noise(THETA, "RFC-TAS", T, delay=tau, sensors=s)
    P, K = dc._parts(THETA, "RFC-TAS", None, None, None, None)
    Ps = P.statespace(scaled=True)
    Pd = dz.sample_with_delay(Ps, T, tau)
    Pd = control.ss(Pd.A, Pd.B, np.asarray(Pd.C) * P.y_scale[:, None], Pd.D, T,
                    inputs=["u1", "u2"], outputs=list(P.outputs), name="P")
    Ak, Bk, Ck, Dk, _xs, _names = effective_integrators(K)
    Kd = control.sample_system(control.ss(Ak, Bk, Ck, Dk), T, "euler")
    read = [{"theta": "theta_m", "theta_dot": "rate_m"}.get(n, n) for n in K.inputs]
    Kd = control.ss(Kd.A, Kd.B, Kd.C, Kd.D, T, inputs=read, outputs=["u1", "u2"], name="K")
    R = control.ss(an.rate_estimate(T, tf), inputs=["theta_m"], outputs=["rate_m"], name="R")
    S = control.summing_junction(["theta", "n"], "theta_m", name="S", dt=T)
    cl = control.interconnect([Pd, Kd, R, S], inputs=["n"], outputs=["u1", "u2"],
                              check_unused=False)
    A, B, C, D = (np.asarray(M) for M in (cl.A, cl.B, cl.C, cl.D))
    W = solve_discrete_lyapunov(A, sd ** 2 * B @ B.T)
    ref = np.sqrt(np.diag(C @ W @ C.T + sd ** 2 * D @ D.T))
    assert np.allclose(out["u_rms"], ref, rtol=1e-6)
    assert out["by_sensor"]["theta"] == pytest.approx(out["u_rms"], rel=1e-12)


@pytest.mark.parametrize("kwargs, match", [
    (dict(sample_time=0.0), r"sample_time = 0 s is outside \[1e-05, 0.1\] s"),
    (dict(sample_time=0.5), "sample_time = 0.5 s is outside"),
    (dict(sample_time=-1e-3), "sample_time"),
    (dict(sample_time=1e-3, delay=2e-3), r"delay = 0.002 s is outside \[0, 0.001\]"),
    (dict(sample_time=1e-3, sensors="realistic"), "sensors must be an erectctl.Sensors"),
    (dict(sample_time=float("nan")), "sample_time"),
])
def test_bad_arguments_raise_before_any_work(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        an.discrete_margins(THETA, "RISE-TAS", **kwargs)


def test_realistic_sensors():
    s = realistic_sensors()
    assert s.theta == encoder(17) and s.theta_dot is None and not s.rate_sensor
    assert s.rate_filter == 5e-3
    for name in ("P_Z1", "P_F1", "P_Z2", "P_F2"):
        sens = getattr(s, name)
        assert sens.resolution == pytest.approx(40e6 / 65536) and sens.noise_sd == 40e3
    assert s.xp1.resolution == s.xp2.resolution == 1e-6
