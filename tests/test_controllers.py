"""The control laws of erectctl.controllers against hand-derived cases.

Every expected value is recomputed here from the paper's equations and the
nominal :class:`erectctl.Parameters` (areas, volumes, inertia, friction), not
taken from the laws' own helpers: the thrust allocation of Eq. 37, the flows
and pump commands of Eqs. 46-49 (and the thrust-error dynamics of Eq. 51 they
are designed to produce), the cross-coupled PID of Section 4, and the virtual
thrust, RISE integral and network adaptation of Eqs. 22, 25, 33 and 36 in the
normalisation of the controllers' module docstring.
"""

import math

import numpy as np
import pytest

import erectctl
from erectctl import Gains, ParameterError, PIDGains
from erectctl import controllers as ctl
from erectctl.model.kinematics import cylinder_extension, lever_arm
from erectctl.controllers.compensation import (CollisionCompensation, stage_change_compensation,
                                               stage_prebuild_time)
from erectctl.controllers.nn import paper_centres
from erectctl.controllers.trajectory import TrajectorySpec, build_trajectory

NOMINAL = erectctl.nominal_parameters()
#: The paper's nominal circuit (Eq. 15 three-way valve), for the tests of Eqs. 46-49 as printed.
NOMINAL_IDEAL = NOMINAL.replace(fluid={"circuit": "ideal"})
GEO = NOMINAL.mechanism.geometry
MODEL_BASED = ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS")
RNG = np.random.default_rng(20220816)


def _vector(kind, gains=None):
    """The packed parameter vector of a model-based law, as the blocks build it."""
    gains = Gains() if gains is None else gains
    return ctl.controller_vector(gains, NOMINAL, use_network=kind == "RISE-NN-TAS",
                                 robust=kind != "RFC-TAS")


def _n_weights(kind):
    return len(paper_centres()) if kind == "RISE-NN-TAS" else 0


def _reference_thrust_by_hand(x, xd, xdd):
    """Jbar0(x1d) ddx1d + f21 + B0 f22 + A_f0 f23 at the reference (Eq. 25) [N]."""
    load = NOMINAL.load
    tau = lever_arm(x, GEO)[0]
    gravity = load.m * load.g * load.L8 * math.cos(load.beta2 + x)
    coulomb = load.A_f * math.tanh(xd / load.eps_f)
    return (load.J * xdd + gravity + load.B * xd + coulomb) / tau


def _measurement(theta, theta_dot, pressures=(12e6, 1.5e6, 11e6, 1.4e6)):
    return np.array([theta, theta_dot, *pressures])


# -- thrust allocation (Eq. 37) ---------------------------------------------------------

@pytest.mark.parametrize("Ft, Ft_dot, l1, l2", [tuple(row) for row in np.column_stack([
    RNG.uniform(-5e5, 5e5, 6), RNG.uniform(-1e6, 1e6, 6), RNG.uniform(0.2, 3.0, 6),
    RNG.uniform(0.2, 3.0, 6)])])
def test_allocation_balances_moments_and_sums_to_total(Ft, Ft_dot, l1, l2):
    a3, a4, a3_dot, a4_dot = ctl.allocation_law(Ft, Ft_dot, l1, l2)
    # no net moment about the centre of mass, and the total thrust is kept
    assert a3 * l1 == pytest.approx(a4 * l2, rel=1e-14, abs=1e-9)
    assert a3 + a4 == pytest.approx(Ft, rel=1e-14, abs=1e-9)
    # the split is a constant ratio, so the rates split the same way
    assert a3_dot * l1 == pytest.approx(a4_dot * l2, rel=1e-14, abs=1e-9)
    assert a3_dot + a4_dot == pytest.approx(Ft_dot, rel=1e-14, abs=1e-9)
    # the cylinder nearer the centre of mass carries more thrust
    assert (abs(a3) > abs(a4)) == (l1 < l2)


# -- flows and pump commands (Eqs. 46-49, 51) -------------------------------------------

def _stage_areas_and_volumes(xp):
    """A_Z, A_F (Eq. 13) and the continuous chamber volumes at extension xp [m]."""
    c = NOMINAL.cylinder
    V0Z, V0F = c.V0Z + c.V_line, c.V0F + c.V_line
    if xp <= c.stroke1:
        return c.A1Z, c.A1F, V0Z + c.A1Z * xp, V0F - c.A1F * xp
    q = xp - c.stroke1
    return (c.A2Z, c.A2F, V0Z + c.A1Z * c.stroke1 + c.A2Z * q,
            V0F - c.A1F * c.stroke1 - c.A2F * q)


@pytest.mark.parametrize("theta_deg, theta_dot", [
    (30.0, 0.08),     # first stage, extending
    (30.0, -0.05),    # first stage, retracting
    (70.0, 0.12),     # second stage, extending
    (70.0, -0.03),    # second stage, retracting
])
@pytest.mark.parametrize("k", [30.0, 5.0])
def test_flow_law_matches_eqs_46_to_48(theta_deg, theta_dot, k):
    theta = math.radians(theta_deg)
    PZ, PF = 13.5e6, 1.2e6
    alpha, alpha_dot = 1.1e5, -2.0e4
    c, fl, pump = NOMINAL_IDEAL.cylinder, NOMINAL_IDEAL.fluid, NOMINAL_IDEAL.pump
    xp = cylinder_extension(theta, GEO)
    assert abs(xp - c.stroke1) > 0.1            # away from the smoothed switch
    xp_dot = lever_arm(theta, GEO)[0] * theta_dot
    AZ, AF, VZ, VF = _stage_areas_and_volumes(xp)
    sm_pos, sm_neg = (1.0, 0.0) if xp_dot > 0 else (0.0, 1.0)
    f31 = AZ / VZ + AF / VF
    f32 = (AZ ** 2 / VZ + AF ** 2 / VF) * xp_dot
    f33 = f31 * (PZ - PF)
    f34 = -xp_dot * (AZ - AF) * fl.replenish * (AZ / VZ * sm_neg - AF / VF * sm_pos)
    z = AZ * PZ - AF * PF - alpha
    be = fl.beta_e
    Q = (f32 * be + f33 * fl.C_t * be + f34 * be + alpha_dot - k * z) / (f31 * be)
    u_expected = (Q + pump.C_p * (PZ - PF)) / (pump.D_p * pump.k_w / 60.0)

    u, z_law = ctl.flow_law(alpha, alpha_dot, k, theta, theta_dot, PZ, PF, NOMINAL_IDEAL._packed,
                            Gains().eps_stage)
    assert z_law == pytest.approx(z, rel=1e-12)
    assert u == pytest.approx(u_expected, rel=1e-10)

    # Eq. 51: with that flow, the nominal pressure dynamics (Eq. 18, Eq. 17 pump)
    # give d(A_Z P_Z - A_F P_F)/dt = alpha_dot - k z3.
    Qp = pump.D_p * pump.k_w / 60.0 * u - pump.C_p * (PZ - PF)
    leak = fl.C_t * (PZ - PF)
    mismatch = fl.replenish * xp_dot * (AZ - AF)
    dPZ = be / VZ * (Qp - AZ * xp_dot - leak + mismatch * sm_neg)
    dPF = be / VF * (-Qp + AF * xp_dot + leak + mismatch * sm_pos)
    dx3 = AZ * dPZ - AF * dPF
    assert dx3 == pytest.approx(alpha_dot - k * z, rel=1e-8, abs=1e-6 * abs(k * z))


@pytest.mark.parametrize("offset", [-1.5, -0.3, 0.0, 0.4, 2.0])
def test_flow_law_through_the_smoothed_stage_switch(offset):
    """Within eps_stage of x_p = l_s the areas of Eq. 13 change along the stroke, and
    with the smoothed areas and volumes recomputed here (A = A_2 + (A_1 - A_2) sm(l_s - x_p),
    s = softplus(x_p) - q, q = softplus(x_p - l_s)) the commanded flow still gives
    d(A_Z P_Z - A_F P_F)/dt = alpha_dot - k z3 (Eq. 51), area rate included."""
    c, fl, pump = NOMINAL_IDEAL.cylinder, NOMINAL_IDEAL.fluid, NOMINAL_IDEAL.pump
    eps = Gains().eps_stage
    theta = _theta_at(c.stroke1 + offset * eps)
    theta_dot, PZ, PF, alpha, alpha_dot, k = 0.06, 12.0e6, 1.3e6, 1.2e5, 3.0e4, 30.0
    xp = cylinder_extension(theta, GEO)
    xp_dot = lever_arm(theta, GEO)[0] * theta_dot
    sm = 0.5 * (1.0 + math.tanh((c.stroke1 - xp) / eps))
    dsm = -(1.0 - math.tanh((c.stroke1 - xp) / eps) ** 2) / (2.0 * eps)
    AZ, AF = c.A2Z + (c.A1Z - c.A2Z) * sm, c.A2F + (c.A1F - c.A2F) * sm
    dAZ, dAF = (c.A1Z - c.A2Z) * dsm, (c.A1F - c.A2F) * dsm
    q = eps * math.log1p(math.exp((xp - c.stroke1) / eps))
    s = eps * math.log1p(math.exp(xp / eps)) - q if xp < 30 * eps else xp - q
    VZ = c.V0Z + c.V_line + c.A1Z * s + c.A2Z * q
    VF = c.V0F + c.V_line - c.A1F * s - c.A2F * q
    u, z = ctl.flow_law(alpha, alpha_dot, k, theta, theta_dot, PZ, PF, NOMINAL_IDEAL._packed, eps)
    assert z == pytest.approx(AZ * PZ - AF * PF - alpha, rel=1e-9)
    Qp = pump.D_p * pump.k_w / 60.0 * u - pump.C_p * (PZ - PF)
    leak = fl.C_t * (PZ - PF)
    mismatch = fl.replenish * xp_dot * (AZ - AF)
    dPZ = fl.beta_e / VZ * (Qp - AZ * xp_dot - leak)
    dPF = fl.beta_e / VF * (-Qp + AF * xp_dot + leak + mismatch)
    dx3 = AZ * dPZ - AF * dPF + (dAZ * PZ - dAF * PF) * xp_dot
    assert dx3 == pytest.approx(alpha_dot - k * z, rel=1e-6, abs=1e-6 * abs(alpha_dot))


def _theta_at(xp):
    """The erection angle at which the nominal cylinder extension is xp [m] (bisection)."""
    lo, hi = 0.0, math.pi / 2
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if cylinder_extension(mid, GEO) < xp else (lo, mid)
    return 0.5 * (lo + hi)


def test_flow_law_more_thrust_demand_means_more_pump_command():
    theta, theta_dot = math.radians(30.0), 0.08
    args = (theta, theta_dot, 13.5e6, 1.2e6, NOMINAL._packed, Gains().eps_stage)
    u_lo, _ = ctl.flow_law(1.0e5, 0.0, 30.0, *args)
    u_hi, _ = ctl.flow_law(1.2e5, 0.0, 30.0, *args)
    assert u_hi > u_lo


# -- PID with cross-coupling (Section 4) ------------------------------------------------

@pytest.mark.parametrize("d1, d2, int1, int2", [
    (2e-3, -1e-3, 0.0, 0.0), (-4e-3, 1e-3, 1e-3, -2e-3), (0.0, 0.0, 5e-4, 5e-4)])
def test_pid_cc_law_by_hand(d1, d2, int1, int2):
    g = PIDGains(kP=40.0, kI=80.0, kD=0.7, kC=1.5)
    cp = ctl.pid_vector(g, NOMINAL)
    theta, theta_dot = math.radians(40.0), 0.06
    ref = np.array([theta + 1.5e-3, 0.065])
    xp = cylinder_extension(theta, GEO)
    tau = lever_arm(theta, GEO)[0]
    xp1, xp2 = xp + d1, xp + d2
    e = ref[0] - theta
    e1, e2 = e - d1 / tau, e - d2 / tau                 # each cylinder's own angle error
    s1 = e1 + g.kC * (e1 - e2)
    s2 = e2 + g.kC * (e2 - e1)
    e_dot = ref[1] - theta_dot
    out, dxc = ctl.pid_cc_law(np.array([int1, int2]), ref, theta, theta_dot, xp1, xp2, cp)
    assert out[0] == pytest.approx(g.kP * s1 + g.kI * int1 + g.kD * e_dot, rel=1e-12)
    assert out[1] == pytest.approx(g.kP * s2 + g.kI * int2 + g.kD * e_dot, rel=1e-12)
    assert out[2] == pytest.approx(e, rel=1e-12)
    assert out[3] == pytest.approx(e1 - e2, rel=1e-12, abs=1e-15)
    np.testing.assert_allclose(dxc, [s1, s2], rtol=1e-12)
    if int1 == int2 and d1 != d2:
        # the cylinder that is ahead is slowed relative to the other one
        assert (out[0] < out[1]) == (d1 > d2)


# -- virtual thrust, RISE and network (Eqs. 22, 25, 33, 36) -----------------------------

REF_MID = np.array([math.radians(35.0), 0.07, 0.02, -0.004])


@pytest.mark.parametrize("kind", MODEL_BASED)
def test_zero_error_thrust_is_the_nominal_reference_thrust(kind):
    cp = _vector(kind)
    xc = np.zeros(ctl.rise_state_size(_n_weights(kind)))
    meas = _measurement(REF_MID[0], REF_MID[1])
    out, _dxc = ctl.rise_law(xc, REF_MID, meas, cp)
    Ft, _Ft_dot, z1, z2, nn_thrust = out
    assert z1 == 0.0 and z2 == 0.0 and nn_thrust == 0.0
    xp = cylinder_extension(REF_MID[0], GEO)
    assert 0.1 < xp < NOMINAL.cylinder.stroke1 + NOMINAL.cylinder.stroke2 - 0.1  # mid-stroke
    assert Ft == pytest.approx(_reference_thrust_by_hand(*REF_MID[:3]), rel=1e-12)


# -- collision compensation (controllers/compensation.py) -------------------------------

def _planned(case):
    return build_trajectory(TrajectorySpec.for_case(case, NOMINAL))


@pytest.mark.parametrize("case", [1, 2])
def test_paper_end_stop_term_is_zero_along_the_planned_reference(case):
    """Our reading of the paper's F_0N evaluates the end stop along the reference: the
    planned reference ends exactly at full stroke, so that part is identically zero at
    every sample (the issue's finding); the paper and off modes then differ only
    where the load sits on the retracted stop."""
    traj = _planned(case)
    pn = NOMINAL._packed
    t = np.linspace(0.0, traj.duration + 2.0, 4001)
    R = traj(t)
    f_end = np.array([ctl.nominal_end_stop_force(R[0, i], R[1, i], 0.0, pn)
                      for i in range(t.size)])
    assert np.all(f_end == 0.0)
    c = NOMINAL.cylinder
    assert cylinder_extension(R[0, -1], GEO) == pytest.approx(c.stroke1 + c.stroke2, abs=1e-9)
    theta = math.radians(60.0)                       # mid stroke: no stop acts
    ref = np.array([theta, 0.05, 0.0, 0.0])
    outs = [ctl.rise_law(np.zeros(3), ref, _measurement(theta, 0.05),
                         _vector("RISE-TAS", Gains(collision=m)))[0][0]
            for m in ("off", "paper")]
    assert outs[0] == outs[1]


def test_collision_mode_is_a_typed_option():
    assert Gains().collision is CollisionCompensation.PAPER
    assert Gains(collision="off").collision is CollisionCompensation.OFF
    assert Gains(collision=CollisionCompensation.FULL).collision == "full"
    with pytest.raises(ParameterError, match="gains.collision"):
        Gains(collision="reference")
    with pytest.raises(ParameterError, match="stage_lambda"):
        Gains(stage_lambda=-0.1)


def test_in_position_term_unloads_the_end_stop():
    """Mode "events": pressed into the end stop (at rest, 0.05 deg past full stroke)
    the nominal stop's force at the measured angle is taken off the thrust,
    -2 K_b0 delta^n, so that pushing further lowers the demand (negative feedback)."""
    theta = math.radians(90.05)
    ref = np.array([math.pi / 2, 0.0, 0.0, 0.0])
    meas = _measurement(theta, 0.0)
    base = ctl.rise_law(np.zeros(3), ref, meas, _vector("RISE-TAS", Gains(collision="off")))[0]
    comp = ctl.rise_law(np.zeros(3), ref, meas,
                        _vector("RISE-TAS", Gains(collision="events")))[0]
    c, col = NOMINAL.cylinder, NOMINAL.collision
    delta = cylinder_extension(theta, GEO) - c.stroke1 - c.stroke2
    assert delta > 0.0
    stop = col.K_b * delta ** col.n
    assert comp[0] - base[0] == pytest.approx(-2.0 * stop, rel=1e-9)
    assert comp[1] == base[1]                        # its rate is left to the robust terms


def test_stage_change_term_acts_before_the_switch_with_its_exact_rate():
    """The pre-build of the stage stop's reaction ramps up during the last T_p before
    the reference reaches the stage change, is lam (A1Z/A2Z - 1) F_d just before it,
    vanishes after it, and its analytic rate matches a finite difference."""
    traj = _planned(1)
    pn = NOMINAL._packed
    lam = 0.5
    t_pre = stage_prebuild_time(traj, NOMINAL, lam)
    assert 0.01 < t_pre < 1.0
    t = np.linspace(0.0, traj.duration, 200001)
    R = traj(t)
    xp = np.array([cylinder_extension(x, GEO) for x in R[0]])
    t_sc = t[int(np.argmax(xp >= NOMINAL.cylinder.stroke1))]
    ts = np.linspace(t_sc - 3.0 * t_pre, t_sc + 0.2, 8001)
    Rs = traj(ts)
    comp, rate, thrust = (np.empty(ts.size) for _ in range(3))
    for i in range(ts.size):
        ref = np.ascontiguousarray(Rs[:, i])
        thrust[i], th_dot = ctl.reference_thrust(ref, pn)
        comp[i], rate[i] = stage_change_compensation(ref, thrust[i], th_dot, lam, t_pre,
                                                     Gains().eps_stage, pn)
    c = NOMINAL.cylinder
    full = lam * (c.A1Z / c.A2Z - 1.0) * thrust
    assert abs(comp[0]) < 1e-3 * abs(full[0])                   # 3 T_p before: nothing
    before = ts < t_sc - 0.01
    assert np.max(comp[before] / full[before]) > 0.9            # ramped up to the full term
    after = ts > t_sc + 0.05
    assert np.all(np.abs(comp[after]) < 1e-6 * np.abs(full[after]))   # gone after the switch
    num = np.gradient(comp, ts)
    inner = slice(5, -5)
    assert np.max(np.abs(num[inner] - rate[inner])) < 2e-2 * np.max(np.abs(rate))


def test_derived_prebuild_time_is_filled_in_from_the_trajectory():
    g = Gains(collision="events", stage_lambda=0.3)
    traj = _planned(2)
    cp = ctl.controller_vector(g, NOMINAL, use_network=False, traj=traj)
    assert cp[ctl.C_COLL_TP] == pytest.approx(stage_prebuild_time(traj, NOMINAL, 0.3))
    assert stage_prebuild_time(traj, NOMINAL, 0.6) == pytest.approx(
        2.0 * stage_prebuild_time(traj, NOMINAL, 0.3))          # T_p proportional to lam
    assert ctl.controller_vector(g, NOMINAL, use_network=False)[ctl.C_COLL_TP] == 0.0
    fixed = Gains(collision="events", stage_prebuild_time=0.2)
    assert ctl.controller_vector(fixed, NOMINAL, traj=traj)[ctl.C_COLL_TP] == 0.2


@pytest.mark.parametrize("kind", MODEL_BASED)
@pytest.mark.parametrize("dz2", [1e-4, -3e-4])
def test_thrust_feedback_on_z2_is_minus_jbar0_times_kr_plus_ks(kind, dz2):
    g = Gains()
    cp = _vector(kind, g)
    xc = np.zeros(ctl.rise_state_size(_n_weights(kind)))
    xc[0] = 0.3                                   # any RISE integral
    if kind == "RISE-NN-TAS":
        xc[3:] = RNG.normal(0.0, 0.5, _n_weights(kind))
    base = ctl.rise_law(xc, REF_MID, _measurement(REF_MID[0], REF_MID[1]), cp)[0]
    moved = ctl.rise_law(xc, REF_MID, _measurement(REF_MID[0], REF_MID[1] + dz2), cp)[0]
    assert moved[3] - base[3] == pytest.approx(dz2, rel=1e-9)
    kr = 0.0 if kind == "RFC-TAS" else g.k_r
    jbar0 = NOMINAL.load.J / lever_arm(REF_MID[0], GEO)[0]
    assert moved[0] - base[0] == pytest.approx(-jbar0 * (kr + g.k_s) * dz2, rel=1e-6)


@pytest.mark.parametrize("kind", MODEL_BASED)
@pytest.mark.parametrize("z2", [0.02, -5e-3, 1e-4])
def test_rise_integral_rate(kind, z2):
    g = Gains()
    cp = _vector(kind, g)
    xc = np.zeros(ctl.rise_state_size(_n_weights(kind)))
    _out, dxc = ctl.rise_law(xc, REF_MID, _measurement(REF_MID[0], REF_MID[1] + z2), cp)
    kr, beta = (0.0, 0.0) if kind == "RFC-TAS" else (g.k_r, g.beta)
    expected = (kr + g.k_s) * g.k2 * z2 + beta * math.tanh(z2 / g.eps_sign)
    assert dxc[0] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("z2", [0.01, -0.004])
def test_network_output_and_adaptation_law(z2):
    g = Gains()
    cp = _vector("RISE-NN-TAS", g)
    centres = paper_centres()
    W = RNG.normal(0.0, 0.2, len(centres))
    xc = np.concatenate([[0.0, 0.0, 0.0], W])
    meas = _measurement(REF_MID[0], REF_MID[1] + z2)
    out, dxc = ctl.rise_law(xc, REF_MID, meas, cp)
    chi = np.array([1.0, REF_MID[0], REF_MID[1], REF_MID[2]])
    h = np.exp(-np.sum((chi - centres) ** 2, axis=1) / (2.0 * g.nn_width ** 2))
    jbar0 = NOMINAL.load.J / lever_arm(REF_MID[0], GEO)[0]
    assert out[4] == pytest.approx(jbar0 * W @ h, rel=1e-12)
    np.testing.assert_allclose(dxc[3:], g.gamma * h * z2, rtol=1e-12)   # Eq. 33
    # the adaptation opposes the error: running ahead (z2 > 0) lowers the thrust
    after = ctl.rise_law(xc + 1e-3 * dxc, REF_MID, meas, cp)[0]
    assert np.sign(after[0] - out[0]) == -np.sign(z2)


def test_rfc_tas_has_no_robust_gains_and_the_others_the_papers():
    for kind in MODEL_BASED:
        cp = erectctl.controller(kind).params["ctrl"]
        if kind == "RFC-TAS":
            assert cp[ctl.C_KR] == 0.0 and cp[ctl.C_BETA] == 0.0
        else:
            assert cp[ctl.C_KR] == 20.0 and cp[ctl.C_BETA] == 5.0
        assert (cp[ctl.C_K1], cp[ctl.C_K2], cp[ctl.C_K3], cp[ctl.C_K4]) == (10, 10, 30, 30)
        assert cp[ctl.C_NN_N] == (5 if kind == "RISE-NN-TAS" else 0)
    ctrl = erectctl.controller("RFC-TAS")
    assert ctrl.state_labels == ["rise_integral", "v0_end", "v0_base"]


# -- errors ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["RISE-NN", "pid-cc", "", "LQR"])
def test_unknown_controller_name(name):
    with pytest.raises(ParameterError, match="unknown controller"):
        erectctl.controller(name)
    with pytest.raises(ParameterError, match="unknown controller"):
        erectctl.simulate(name, 1)


@pytest.mark.parametrize("gains", [dict(k1=-1.0), dict(k1=float("nan")), dict(k3=0.0),
                                   dict(k_r=-20.0), dict(beta=float("inf")),
                                   dict(eps_sign=0.0)])
def test_bad_gains(gains):
    name = next(iter(gains))
    with pytest.raises(ParameterError, match=f"gains.{name}"):
        Gains(**gains)


@pytest.mark.parametrize("gains", [dict(kP=-40.0), dict(kI=float("nan")), dict(kC=-1.0)])
def test_bad_pid_gains(gains):
    with pytest.raises(ParameterError, match=f"pid.{next(iter(gains))}"):
        PIDGains(**gains)


@pytest.mark.parametrize("theta_deg", [20.0, 70.0])
def test_flow_law_charged_circuit(theta_deg):
    """Charged nominal circuit (ours): each chamber's terms are weighted by its free
    fraction w = 1 / (1 + beta g / (V k)), g the conductance of the check valve and
    shuttle openings tying it to the charge circuit.  With the piston side high the rod
    side is tied (w_F ~ 0) and the flow is Q ~ A_Z x_p_dot + C_t dP + V_Z (alpha_dot - k z)
    / (beta A_Z): holding P_F, d(A_Z P_Z)/dt is alpha_dot - k z3 but for the rod side's
    small share w_F A_F / V_F of f31."""
    theta, theta_dot, k = math.radians(theta_deg), 0.05, 30.0
    fl, pump = NOMINAL.fluid, NOMINAL.pump
    PZ, PF = 4.0e6, fl.P_charge - 2e5
    alpha, alpha_dot = 1.0e5, 1.0e4
    xp = cylinder_extension(theta, GEO)
    xp_dot = lever_arm(theta, GEO)[0] * theta_dot
    AZ, AF, VZ, VF = _stage_areas_and_volumes(xp)
    def sm(x):
        return 0.5 * (1.0 + math.tanh(x / fl.eps_p))

    gZ = fl.G_charge * sm(fl.P_charge - PZ) + fl.G_shuttle * sm(PF - PZ - fl.P_shift)
    gF = fl.G_charge * sm(fl.P_charge - PF) + fl.G_shuttle * sm(PZ - PF - fl.P_shift)
    wZ, wF = 1 / (1 + fl.beta_e * gZ / (VZ * k)), 1 / (1 + fl.beta_e * gF / (VF * k))
    assert wZ > 0.999 and wF < 0.05
    f1 = wZ * AZ / VZ + wF * AF / VF
    f2 = (wZ * AZ ** 2 / VZ + wF * AF ** 2 / VF) * xp_dot
    z = AZ * PZ - AF * PF - alpha
    be = fl.beta_e
    Q = (f2 * be + f1 * (PZ - PF) * fl.C_t * be + alpha_dot - k * z) / (f1 * be)
    u, z_law = ctl.flow_law(alpha, alpha_dot, k, theta, theta_dot, PZ, PF, NOMINAL._packed,
                            Gains().eps_stage)
    assert z_law == pytest.approx(z, rel=1e-12)
    assert u == pytest.approx((Q + pump.C_p * (PZ - PF)) / (pump.D_p * pump.k_w / 60.0),
                              rel=1e-10)
    Qp = pump.D_p * pump.k_w / 60.0 * u - pump.C_p * (PZ - PF)
    dPZ = be / VZ * (Qp - AZ * xp_dot - fl.C_t * (PZ - PF))
    # exactly: the tied rod side's share wF of f1 is what the piston side misses
    share = wZ * AZ / VZ / f1
    expected = share * (alpha_dot - k * z) + be * AZ / VZ * wF * AF * (AF - AZ) * xp_dot / (VF * f1)
    assert AZ * dPZ == pytest.approx(expected, rel=1e-8)
    assert share > 0.8
