"""Tests of erectctl.analysis: holds, linear models, margins, Lambda and the RISE bound.

Each linear result is checked against an independent computation: the
static balance for the holds, fourth-order finite differences with other
steps for the Jacobians, scipy's LSODA on the nonlinear right-hand side for
the step responses, the fused closed-loop right-hand side for the loops,
textbook loops for the margins and the Schur-complement criterion for
Lambda.
"""

import json
import math

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import erectctl
from erectctl import analysis as an
from erectctl.analysis import linear as an_linear
from erectctl.analysis import frequency as an_frequency
from erectctl.model import kinematics
from erectctl.simulation import fused
from erectctl.simulation.laws import loop_functions
from erectctl.controllers.gains import paper_controller_vector
from erectctl.controllers.paper import paper_controller
from erectctl.controllers import C_EPS_SIGN, Gains, PIDGains
from erectctl.model.dynamics import OUTPUT_NAMES, STATE_NAMES, plant_outputs, plant_rhs
from erectctl.controllers.nominal import nominal_parameters
from erectctl.controllers.trajectory import TrajectorySpec, build_trajectory
from helpers import run_cli as _run

ANGLES = (15.0, 30.0, 70.0)          # [deg], away from the stops and the stage change


@pytest.fixture(scope="module")
def holds():
    return {deg: an.operating_point(math.radians(deg)) for deg in ANGLES + (85.0,)}


# -- holds -----------------------------------------------------------------------

@pytest.mark.parametrize("deg", ANGLES + (85.0,))
def test_hold_is_an_equilibrium_with_the_static_pressures(holds, deg, default_params):
    op = holds[deg]
    p = default_params
    assert op.theta0 == math.radians(deg) and op.x[0] == op.theta0
    vel = [STATE_NAMES.index(n) for n in ("theta_dot", "omega1", "omega1_dot", "omega2",
                                          "omega2_dot", "s_dot1", "s_dot2")]
    assert np.all(op.x[vel] == 0.0)
    assert np.all(op.x[[i for i, n in enumerate(STATE_NAMES) if n.startswith("v0_")]] == 0.0)
    dx = plant_rhs(0.0, np.array(op.x), op.u[0], op.u[1], 0.0, p._packed)
    # Every derivative vanishes against the size of its terms.
    assert abs(dx[1]) * p.load.J < 1e-6 * p.load.m * p.load.g * p.load.L8
    assert abs(dx[3]) * p.twist.J1 < 1e-6 and abs(dx[5]) * p.twist.J2 < 1e-6   # [N m]
    for k in (1, 2):
        assert abs(dx[STATE_NAMES.index(f"s_dot{k}")]) * p.cylinder.m_stage < 1e-6   # [N]
        for ch in ("P_Z", "P_F"):
            assert abs(dx[STATE_NAMES.index(f"{ch}{k}")]) < 1e-3                    # [Pa/s]
    # Static balance, computed here from the kinematics alone.
    geo = p.mechanism.geometry
    xp = kinematics.cylinder_extension(op.theta0, geo)
    tau = kinematics.lever_arm(op.theta0, geo)[0]
    cyl, fl = p.cylinder, p.fluid
    below = xp < cyl.stroke1
    AZ, AF = (cyl.A1Z, cyl.A1F) if below else (cyl.A2Z, cyl.A2F)
    assert op.stage == (1 if below else 2)
    total = p.load.m * p.load.g * p.load.L8 * math.cos(p.load.beta2 + op.theta0) / tau
    y = op.outputs
    assert y["F1"] + y["F2"] == pytest.approx(total, rel=1e-9)
    assert y["F1"] * p.twist.l1 == pytest.approx(y["F2"] * p.twist.l2, rel=1e-9)
    gain = p.pump.D_p * p.pump.k_w / 60.0
    for k, Fk in ((1, total * p.twist.l2 / p.twist.l), (2, total * p.twist.l1 / p.twist.l)):
        assert y[f"P_F{k}"] == pytest.approx(fl.P_charge, rel=1e-5)      # shuttle valve
        assert y[f"P_Z{k}"] == pytest.approx((Fk + AF * y[f"P_F{k}"]) / AZ, rel=1e-9)
        leak = (fl.C_t + p.pump.C_p) * (y[f"P_Z{k}"] - y[f"P_F{k}"]) / gain
        # near 90 deg the hold's P_Z - P_F approaches the shuttle's shift pressure: the
        # half-open shuttle and the rod side's check valve then share the leakage flow
        open_ = y[f"P_Z{k}"] - y[f"P_F{k}"] > fl.P_shift + 5 * fl.eps_p
        assert op.u[k - 1] == pytest.approx(leak, rel=1e-4 if open_ else 1e-2)
        s = y[f"s{k}"]
        assert (s > xp and s < cyl.stroke1) if below else (s > cyl.stroke1)


def test_heavier_load_needs_higher_pressure_and_command():
    light = an.operating_point(math.radians(30.0))
    heavy = an.operating_point(math.radians(30.0),
                               erectctl.Parameters().replace(load={"m": 12_000.0}))
    assert heavy.outputs["P_Z1"] > light.outputs["P_Z1"]
    assert np.all(heavy.u > light.u)


@pytest.mark.parametrize("theta0", [0.0, -0.1, math.pi / 2, 2.0, math.nan, 30.0])
def test_no_hold_outside_the_erection_range(theta0):
    with pytest.raises(erectctl.OperatingPointError, match=r"outside the erection range"):
        an.operating_point(theta0)


def test_no_hold_when_the_relief_valve_would_open():
    low = erectctl.Parameters().replace(fluid={"P_relief": 2.5e6})
    with pytest.raises(erectctl.OperatingPointError, match="relief pressure"):
        an.operating_point(math.radians(30.0), low)
    # Near the top the gravity thrust is small enough for the same valve.
    op = an.operating_point(math.radians(85.0), low)
    assert op.outputs["P_Z2"] < 2.5e6
    with pytest.raises(erectctl.OperatingPointError):
        an.linearize(math.radians(30.0), params=low)


# -- Jacobians -------------------------------------------------------------------

def _typical(name):
    """Test-local magnitudes of the states (independent of the module's table)."""
    base = name.rstrip("12") if name.startswith(("s", "P_")) else name
    return {"theta": 1e-3, "theta_dot": 1e-3, "omega1": 1e-4, "omega1_dot": 1e-3,
            "omega2": 1e-4, "omega2_dot": 1e-3, "s": 1e-3, "s_dot": 1e-3,
            "P_Z": 1e7, "P_F": 1e7, "rise_integral": 1.0, "int_e": 1e-2}.get(
                base, 1.0)


def _fd4(fun, z0, steps):
    """Fourth-order central differences (-f(+2h) + 8 f(+h) - 8 f(-h) + f(-2h)) / 12h."""
    cols = []
    for j, h in enumerate(steps):
        e = np.zeros_like(z0)
        e[j] = h
        cols.append((-fun(z0 + 2 * e) + 8 * fun(z0 + e) - 8 * fun(z0 - e)
                     + fun(z0 - 2 * e)) / (12.0 * h))
    return np.array(cols).T


def _assert_close_scaled(J, ref, row_scale, col_scale, rtol=1e-3):
    Js = J * col_scale[None, :] / row_scale[:, None]
    Rs = ref * col_scale[None, :] / row_scale[:, None]
    floor = 1e-5 * np.max(np.abs(Rs))          # rounding of the small-step differences
    bad = np.abs(Js - Rs) > rtol * np.abs(Rs) + floor
    assert not bad.any(), f"{bad.sum()} entries differ, worst at {np.argwhere(bad)[0]}"


@pytest.mark.parametrize("deg", ANGLES)
@pytest.mark.parametrize("factor", [3e-5, 3e-7])
def test_plant_jacobians_match_independent_finite_differences(holds, deg, factor,
                                                              default_params):
    op = holds[deg]
    sys = an.linearize(op.theta0, si_states=True)
    assert sys.input_labels == ["u1", "u2", "d"] and sys.output_labels == list(OUTPUT_NAMES)
    idx = [STATE_NAMES.index(n) for n in sys.state_labels]
    p = default_params._packed
    xt = np.array([_typical(n) for n in sys.state_labels])
    ut = np.array([1.0, 1.0, 1e4])
    yt = np.array([1e7 if n.startswith("P_") else 1e5 if n.startswith(("F", "internal"))
                   else 1e-3 for n in OUTPUT_NAMES])
    n = len(idx)
    z0 = np.concatenate([np.array(op.x)[idx], op.inputs])

    def full(z):
        x = np.array(op.x)
        x[idx] = z[:n]
        return x

    steps = factor * np.concatenate([xt, ut])
    F = _fd4(lambda z: plant_rhs(0.0, full(z), z[n], z[n + 1], z[n + 2], p)[idx], z0, steps)
    G = _fd4(lambda z: plant_outputs(full(z), p), z0, steps)
    scale = np.concatenate([xt, ut])
    _assert_close_scaled(np.hstack([sys.A, sys.B]), F, xt, scale)
    _assert_close_scaled(np.hstack([sys.C, sys.D]), G, yt, scale)


def _held_loop_rhs(kind, op):
    """The closed loop with the reference held at op.theta0, via erectctl.simulation.fused."""
    params = op.params
    nominal = nominal_parameters(params)
    ctrl = paper_controller(kind, PIDGains() if kind == "PID-CC" else Gains(), nominal)
    tr = build_trajectory(TrajectorySpec.for_case(1, params))
    # theta0 = theta_end makes the shifted reference constant at theta_end.
    p = fused.pack_closed_loop(params.packed(), ctrl, knots=tr.knots, coeffs=tr.coeffs,
                               theta0=op.theta0, theta_end=op.theta0, disturbance=False)
    rhs = loop_functions(ctrl).rhs
    return lambda x: rhs(0.0, x, p)


@pytest.mark.parametrize("kind", ["RISE-NN-TAS", "RFC-TAS", "PID-CC"])
def test_loop_closed_matches_the_fused_closed_loop(holds, kind):
    op = holds[30.0]
    lin = an_linear.linear_model(op.theta0, kind)
    sys = an.linearize(op.theta0, controller=kind, si_states=True)
    assert sys.input_labels == ["u1", "u2"]
    assert sys.output_labels == ["u1_ctrl", "u2_ctrl"]
    A_cl = sys.A + sys.B @ sys.C                  # u = u_ctrl: positive unit feedback
    rhs = _held_loop_rhs(kind, op)
    plant_idx = [STATE_NAMES.index(n) for n in sys.state_labels if n in STATE_NAMES]
    ctrl_names = [n for n in sys.state_labels if n not in STATE_NAMES]
    ctrl_idx = ({"int_e1": 0, "int_e2": 1} if kind == "PID-CC" else
                {"rise_integral": 0, **{f"W{j}": 2 + j for j in range(1, 6)}})
    idx = plant_idx + [len(STATE_NAMES) + ctrl_idx[c] for c in ctrl_names]
    x_full = np.concatenate([np.array(op.x), lin.xc])
    z0 = x_full[idx]

    def f(z):
        x = x_full.copy()
        x[idx] = z
        return rhs(x)[idx]

    xt = np.array([_typical(nm) for nm in sys.state_labels])
    _assert_close_scaled(A_cl, _fd4(f, z0, 3e-5 * xt), xt, xt)


def test_rise_sign_term_is_linearised_with_the_smoothed_slope(holds):
    op = holds[30.0]
    g = Gains()
    for kind, slope in (("RISE-TAS", (g.k_r + g.k_s) * g.k2 + g.beta / g.eps_sign),
                        ("RFC-TAS", g.k_s * g.k2)):
        sys = an.linearize(op.theta0, controller=kind, si_states=True)
        i = sys.state_labels.index("rise_integral")
        j = sys.state_labels.index("theta_dot")
        k = sys.state_labels.index("theta")
        # I_dot = (k_r + k_s) k2 z2 + beta tanh(z2 / eps), z2 = theta_dot + k1 (theta - theta0)
        assert sys.A[i, j] == pytest.approx(slope, rel=1e-6)
        assert sys.A[i, k] == pytest.approx(g.k1 * slope, rel=1e-6)
    assert paper_controller_vector("RISE-TAS", g, nominal_parameters())[C_EPS_SIGN] == \
        g.eps_sign


def test_network_weights_do_not_change_the_loop(holds):
    op = holds[30.0]
    a = an.linearize(op.theta0, controller="RISE-NN-TAS")
    b = an.linearize(op.theta0, controller="RISE-NN-TAS", weights=[0.3, -0.2, 0.1, 0.5, -1.0])
    np.testing.assert_allclose(b.A, a.A, rtol=1e-6, atol=1e-9 * np.abs(a.A).max())
    np.testing.assert_allclose(b.C, a.C, rtol=1e-6, atol=1e-9 * np.abs(a.C).max())


# -- linear versus nonlinear -----------------------------------------------------

#: Step size [V].  The linear range at a hold is narrow: every velocity is 0,
#: where the smoothed three-way valve sm(x_p_dot / eps_sm) (eps_sm = 1e-3 m/s)
#: switches; 2e-4 V drives x_p_dot ~ 1e-5 m/s.  (0.01 V already gives 15-30 %.)
STEP = 2e-4
HORIZON = 1.0                                  # [s]


@pytest.mark.parametrize("deg", ANGLES)
@pytest.mark.parametrize("mode, du, outputs", [
    ("common", (1.0, 1.0), ("theta", "theta_dot", "P_Z1", "P_Z2", "F1")),
    ("differential", (1.0, -1.0), ("sync_error", "twist", "P_Z1", "P_Z2", "F2")),
])
def test_step_response_matches_the_nonlinear_plant(holds, deg, mode, du, outputs,
                                                    default_params):
    op = holds[deg]
    p = default_params._packed
    x0 = np.array(op.x)
    du = STEP * np.array(du)
    u = op.u + du
    T = np.linspace(0.0, HORIZON, 201)
    atol = np.array([1e-4 if n.startswith("P_") else 1e-12 for n in STATE_NAMES])
    sol = solve_ivp(lambda t, z: plant_rhs(t, x0 + z, u[0], u[1], 0.0, p), (0.0, HORIZON),
                    np.zeros(len(STATE_NAMES)), method="LSODA", t_eval=T, rtol=1e-7,
                    atol=atol)
    assert sol.success
    y_nl = np.array([plant_outputs(x0 + z, p) for z in sol.y.T]).T - np.array(op.y)[:, None]
    lin = control.forced_response(an.linearize(op.theta0), T,
                                  np.vstack([np.outer(du, np.ones(T.size)),
                                             np.zeros((1, T.size))]))
    for name in outputs:
        i = OUTPUT_NAMES.index(name)
        peak = np.max(np.abs(lin.outputs[i]))
        assert peak > 0.0
        assert np.max(np.abs(y_nl[i] - lin.outputs[i])) <= 0.02 * peak, name
    # The step stayed in the linear range it was chosen for.
    assert np.max(np.abs(y_nl[OUTPUT_NAMES.index("xp1_dot")])) < 0.05 * 1e-3


# -- margins ---------------------------------------------------------------------

def test_disk_margin_of_a_textbook_loop():
    # L = 25 / (s^3 + 10 s^2 + 10 s + 10): balanced disk-based gain margin
    # [0.6273, 1.5942] (MathWorks, diskmargin reference page), i.e.
    # alpha = 2 (1.5942 - 1)/(1.5942 + 1) = 0.458 and phase margin 2 atan(alpha/2).
    L = control.ss(control.tf(25.0, [1.0, 10.0, 10.0, 10.0]))
    m = an_frequency.siso_margins((L.A, L.B, L.C, L.D), np.logspace(-2, 2, 2001),
                                   closed_stable=True)
    gmin, gmax = m["disk_gain_margin"]
    assert gmin == pytest.approx(0.6273, abs=2e-4)
    assert gmax == pytest.approx(1.5942, abs=2e-4)
    assert m["disk_margin"] == pytest.approx(2 * 0.5942 / 2.5942, rel=1e-3)
    assert m["disk_phase_margin_deg"] == pytest.approx(
        math.degrees(2 * math.atan(0.5942 / 2.5942)), rel=1e-3)
    # Classical margins: the phase crosses -180 deg at sqrt(10) rad/s, |L| = 25/90 there.
    assert m["phase_crossover"] == pytest.approx(math.sqrt(10.0), rel=1e-4)
    assert m["gain_margin"] == pytest.approx(90.0 / 25.0, rel=1e-4)
    w = np.logspace(-2, 2, 4001)
    S_minus_T = np.abs(1.0 - 2.0 / (1.0 + 25.0 / ((1j * w) ** 3 + 10 * (1j * w) ** 2
                                                   + 10 * 1j * w + 10))) / 2.0
    assert m["disk_margin"] == pytest.approx(1.0 / S_minus_T.max(), rel=1e-3)


def test_loop_at_a_time_of_the_spinning_satellite():
    # Doyle's spinning satellite with K = I: each loop, the other closed, is 1/s.
    A = np.array([[0.0, 10.0], [-10.0, 0.0]])
    B, C, D = np.eye(2), np.array([[1.0, 10.0], [-10.0, 1.0]]), np.zeros((2, 2))
    loops = an_frequency.siso_loops((A, B, -C, -D))          # break-point system G = -L
    w = np.logspace(-2, 3, 51)
    for name in ("u1", "u2"):
        Ai, Bi, Ci, Di = loops[name]
        H = an_frequency._response(Ai, Bi, Ci, Di, w)[0, 0]
        np.testing.assert_allclose(H, 1.0 / (1j * w), rtol=1e-9)
        m = an_frequency.siso_margins((Ai, Bi, Ci, Di), w, closed_stable=True)
        assert m["disk_margin"] == pytest.approx(2.0, rel=1e-6)
        assert m["phase_margin_deg"] == pytest.approx(90.0, abs=1e-3)
        assert m["gain_margin"] == math.inf


@pytest.mark.parametrize("treatment", ["at_rest", "in_motion"])
def test_margins_of_a_loop_are_consistent(holds, treatment):
    m = an.margins(holds[30.0].theta0, "RISE-TAS", treatment=treatment)
    assert m["treatment"] == treatment
    assert m["closed_loop_stable"] and m["closed_loop_max_real"] < 0.0
    assert set(m["loops"]) == {"u1", "u2", "common", "differential"}
    for v in m["loops"].values():
        assert v["phase_margin_deg"] > 0.0 and v["disk_margin"] > 0.0
        # The disk covers simultaneous gain and phase changes: it is inside the
        # classical margins.
        assert v["disk_phase_margin_deg"] <= v["phase_margin_deg"] + 1e-6
        # the disk's gain range lies inside the classical one: below the gain
        # margin when the gain may rise, above it when it may only drop (GM < 1)
        gmin, gmax = v["disk_gain_margin"]
        if v["gain_margin"] >= 1.0:
            assert gmax <= v["gain_margin"] * (1 + 1e-6)
        else:
            assert gmin >= v["gain_margin"] * (1 - 1e-6)
        # inf |1 + L| <= 1 as L -> 0; the grid ends at 1e5 rad/s, where the in-motion
        # differential loop's |1 + L| still reads 1 + 1.04e-5 (it nears 1 from above)
        assert 0.0 < v["stability_margin"] <= 1.0 + 1e-4
    # both channels perturbed at once tolerate no more than either alone
    # (tests/test_mimo_disk.py; 1e-3: the two pole-refined grids)
    for key, loops in (("mimo", ("u1", "u2")), ("mimo_mode", ("common", "differential"))):
        assert 0.0 < m[key]["disk_margin"] <= min(
            m["loops"][lp]["disk_margin"] for lp in loops) * (1.0 + 1e-3)
    assert sum(m["u_ctrl_at_hold"]) == pytest.approx(sum(m["u_hold"]), rel=1e-6)


def test_margins_table_and_figures(tmp_path):
    table = an.margins_table(angles=(15.0, 70.0), controller="PID-CC")
    assert list(table["angle_deg"].unique()) == [15.0, 70.0]
    assert set(table["loop"]) == {"u1", "u2", "common", "differential"}
    fig = an.plot_margins(table, tmp_path / "margins.png")
    assert (tmp_path / "margins.png").stat().st_size > 0 and len(fig.axes) == 4
    an.bode_by_angle(None, angles=(15.0, 70.0), path=tmp_path / "bode.png")
    assert (tmp_path / "bode.png").stat().st_size > 0


# -- Lambda (Eq. 60) -------------------------------------------------------------

def test_lambda_of_the_paper_is_positive_definite():
    c = an.lyapunov_matrix(**an.PAPER_LAMBDA_GAINS)
    assert c.positive_definite and c.kappa_min > 0.0
    assert c.kappa_min == pytest.approx(np.linalg.eigvalsh(c.matrix)[0])
    assert c.matrix.shape == (5, 5) and np.array_equal(c.matrix, c.matrix.T)
    np.linalg.cholesky(c.matrix)              # succeeds only for a positive definite matrix


@pytest.mark.parametrize("gains", [
    dict(k1=0.1, k2=0.1, k3=30, k4=30, kr=20),        # k1 k2 < 1/4
    dict(k1=10, k2=10, k3=30, k4=30, kr=14),          # kr below (k3 + k4)/4 = 15
])
def test_lambda_of_bad_gains_is_not(gains):
    c = an.lyapunov_matrix(**gains)
    assert not c.positive_definite and c.kappa_min < 0.0
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.cholesky(c.matrix)


def test_lambda_sign_flip_keeps_the_eigenvalues():
    rng = np.random.default_rng(0)
    for g in rng.uniform(0.05, 40.0, size=(50, 5)):
        k = dict(zip(an.LAMBDA_GAINS, g))
        plus, minus = an.lyapunov_matrix(**k), an.lyapunov_matrix(**k, coupling_sign=-1)
        np.testing.assert_allclose(plus.eigenvalues, minus.eigenvalues, rtol=1e-10,
                                   atol=1e-10)
        assert plus.matrix[2, 3] == -minus.matrix[2, 3]


def test_lambda_agrees_with_the_schur_criterion():
    rng = np.random.default_rng(1)
    for k1, k2, k3, k4, kr in rng.uniform(0.05, 30.0, size=(400, 5)):
        c = k1 * k2 - 0.25
        schur = k1 > 0 and c > 0 and (kr - (k3 + k4) / 4.0) * c > k1 / 4.0
        assert an.lyapunov_matrix(k1=k1, k2=k2, k3=k3, k4=k4, kr=kr).positive_definite == schur


def test_feasibility_map(tmp_path):
    kr = np.linspace(0.0, 40.0, 81)
    k3 = np.linspace(1.0, 60.0, 60)
    X, Y, kap = an.feasibility_map("kr", "k3", x_values=kr, y_values=k3)
    assert X.shape == Y.shape == kap.shape == (60, 81)
    for i in (0, 17, 59):
        for j in (0, 40, 80):
            g = dict(an.PAPER_LAMBDA_GAINS, kr=X[i, j], k3=Y[i, j])
            assert kap[i, j] == pytest.approx(an.lyapunov_matrix(**g).kappa_min, abs=1e-12)
    with pytest.raises(erectctl.ParameterError):
        an.feasibility_map("k1", "k1", x_values=kr, y_values=k3)
    with pytest.raises(erectctl.ParameterError):
        an.feasibility_map("k1", "beta", x_values=kr, y_values=k3)
    an.plot_feasibility("k1", "k2", path=tmp_path / "lambda.png")
    assert (tmp_path / "lambda.png").stat().st_size > 0


# -- the RISE bound (Eq. 53) -----------------------------------------------------

def test_bound_estimates_of_known_signals():
    t = np.arange(0.0, 20.0, 1e-3)
    a, w = 0.3, 2.0
    s = an.bound_estimates(t, a * np.sin(w * t), 0.1 * np.cos(3 * t))
    assert s[0] == pytest.approx(a, rel=1e-4)
    assert s[1] == pytest.approx(0.1, rel=1e-4)
    assert s[2] == pytest.approx(a * w, rel=1e-3)
    assert s[3] == pytest.approx(0.3, rel=1e-3)


def test_rise_bound_from_a_closed_loop_erection(default_params):
    r = an.rise_bound_check("RISE-TAS")
    assert r.beta == 5.0 and r.k2 == 10.0
    assert r.required == pytest.approx(r.sigma[0] + r.sigma[1] + (r.sigma[2] + r.sigma[3]) / 10)
    assert r.sigma[1] == 0.0 and r.sigma[3] == 0.0            # no network: N_B = 0
    # The impacts only add to the bounds.
    assert all(a >= b for a, b in zip(r.sigma, r.sigma_smooth))
    # d(t) = A sin(w t) alone puts A w / J into N_d = delta_dot.
    dist = default_params.disturbance
    assert r.sigma_smooth[0] >= 0.9 * dist.amplitude * dist.omega / default_params.load.J
    assert r.events["lift_off"] < r.events["stage_change_1"] < r.events["in_position"]


# -- command line ----------------------------------------------------------------



def test_cli_linearize_plant_json(capsys):
    status, out, _ = _run(["linearize", "--angle", "30", "--json"], capsys)
    assert status == 0
    rep = json.loads(out)
    assert rep["angle_deg"] == 30.0 and rep["controller"] is None
    poles = np.array(rep["poles"])
    assert poles.shape == (16, 2)                 # 14 + the two charge pressures
    assert rep["treatment"] == "in_motion"        # the command line's default
    sys = an.linearize(math.radians(30.0), treatment="in_motion")
    ref = np.sort_complex(np.linalg.eigvals(sys.A))
    # eigenvalues are accurate to rounding times the spectral radius, whatever the
    # realisation (the CLI's and this one differ by a diagonal similarity)
    np.testing.assert_allclose(np.sort_complex(poles[:, 0] + 1j * poles[:, 1]), ref,
                               rtol=1e-9, atol=1e-12 * np.max(np.abs(ref)))
    assert all(len(z) == 2 for z in rep["zeros"]) and rep["margins"] == {}


def test_cli_linearize_loop_json(capsys):
    status, out, _ = _run(["linearize", "--angle", "70", "--controller", "RISE-TAS",
                           "--json"], capsys)
    assert status == 0
    rep = json.loads(out)
    assert set(rep["margins"]["loops"]) == {"u1", "u2", "common", "differential"}
    assert rep["margins"]["closed_loop_stable"] is True
    assert all(re < 0 for re, _im in rep["closed_loop_poles"])


@pytest.mark.parametrize("argv, status", [
    (["check-gains"], 0),
    (["check-gains", "--k1", "0.1", "--k2", "0.1"], 1),
    (["check-gains", "--kr", "14"], 1),
])
def test_cli_check_gains_exit_status(argv, status, capsys):
    code, out, _ = _run(argv + ["--json"], capsys)
    assert code == status
    rep = json.loads(out)
    assert rep["positive_definite"] is (status == 0)
    assert (rep["kappa_min"] > 0) is (status == 0)
    assert np.array(rep["matrix"]).shape == (5, 5)
    code, out, _ = _run(argv, capsys)
    assert code == status and "eigenvalues" in out


@pytest.mark.parametrize("argv", [
    ["check-gains", "--k1", "-1"],
    ["check-gains", "--k2", "abc"],
    ["check-gains", "--kr", "nan"],
    ["linearize"],
    ["linearize", "--angle", "95"],
    ["linearize", "--angle", "0"],
    ["linearize", "--angle", "30", "--controller", "LQR"],
])
def test_cli_bad_arguments_exit_2(argv, capsys):
    status, out, err = _run(argv, capsys)
    assert status == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "error:" in lines[0]


def test_cli_linearize_without_a_hold_fails_with_status_1(tmp_path, capsys):
    path = tmp_path / "low_relief.toml"
    path.write_text("[fluid]\nP_relief = 2.5e6\n")
    status, out, err = _run(["linearize", "--angle", "30", "--params", str(path)], capsys)
    assert status == 1 and out == ""
    assert "relief" in err and len(err.strip().splitlines()) == 1


# -- python-control interoperability ---------------------------------------------------

def test_operating_point_is_a_python_control_operating_point(holds):
    """control.linearize takes erectctl's hold as it takes its own operating point."""
    op = an.operating_point(math.radians(30.0))
    assert isinstance(op, control.OperatingPoint)
    x0, u0 = op                                   # unpacks like python-control's
    np.testing.assert_array_equal(x0, op.x)
    np.testing.assert_array_equal(u0, [op.u[0], op.u[1], 0.0])
    assert op.outputs["P_Z1"] == op.y[OUTPUT_NAMES.index("P_Z1")]    # readable by name
    assert op.states["theta"] == op.theta0
    lin = control.linearize(erectctl.plant(), op)
    assert (lin.nstates, lin.ninputs, lin.noutputs) == (24, 3, 19)
    i = STATE_NAMES.index("theta")
    assert lin.A[i, STATE_NAMES.index("theta_dot")] == pytest.approx(1.0, rel=1e-6)
    assert np.all(lin.D == 0.0)                     # no feedthrough, at this point too
    # (its absolute 1e-6 steps are why erectctl.analysis.linearize scales them)
