"""Equations of motion of the whole plant (erectctl.model.dynamics).

* Energy: with every dissipative and active term off, plant_energy is a
  conserved quantity of plant_rhs (integrated through contacts that make and
  break), and its rate along plant_rhs (chain rule, finite-difference
  gradient) is zero; switching on one dissipative term at a time gives the
  rate minus that term's dissipated power.
* Statics: hold states built by hand from the force balance (thrust shared so
  that F1 l1 = F2 l2, active stage area, rod side at the charge pressure,
  stage positions from the Hertz penetrations) have zero accelerations, and
  control.find_operating_point on erectctl.plant() finds the same hold.
* Structure: the twist is driven by the thrust unbalance F2 l2 - F1 l1, the
  disturbance opposes erection, the outputs are what they say.
"""

import math
import warnings

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import erectctl
from erectctl import Parameters
from erectctl.model import dynamics as dyn
from erectctl.model import kinematics as kin
from erectctl.model import packing as L
from erectctl.model.collision import contact_force
from erectctl.model.equilibrium import static_balance

DEFAULT = Parameters()

#: Everything that dissipates or injects energy switched off (C_r = 1: zeta = 0).
CONSERVATIVE = dict(
    load={"B": 0.0, "A_f": 0.0},
    cylinder={"Fc1": 0.0, "Fc2": 0.0, "bv1": 0.0, "bv2": 0.0},
    fluid={"C_t": 0.0, "G_shuttle": 0.0, "G_makeup": 0.0, "G_relief": 0.0, "replenish": 0.0,
           "G_charge": 0.0},
    pump={"C_p": 0.0},
    twist={"c_w1": 0.0, "c_w2": 0.0},
    collision={"C_r": 1.0},
)
CONS = DEFAULT.replace(**CONSERVATIVE)

O1, O2 = dyn.cylinder_offset(0), dyn.cylinder_offset(1)
S, SD, PZ, PF, V0B, V0S, V0Q, V0E = range(8)   # offsets inside a cylinder's block


def idx(name):
    return dyn.STATE_NAMES.index(name)


def stage_change_angle(params):
    return kin.theta_from_extension(params.cylinder.stroke1, params.mechanism.geometry,
                                    math.radians(50.0))


def hold_state(params, theta):
    """Static hold at theta built from the force balance (no solver).

    Zero velocities and twist; rod sides at the charge pressure; thrusts shared
    so that F1 l1 = F2 l2 with F1 + F2 = m g L8 cos(beta2 + theta) / tau; piston
    pressures from the active stage's areas; the sleeve sits on the seat (first
    stage) or on the stage stop (second stage) with the Hertz penetration that
    carries the sleeve's own pressure force.
    """
    cyl, col = params.cylinder, params.collision
    geo = params.mechanism.geometry
    Pc = params.fluid.P_charge
    xp = kin.cylinder_extension(theta, geo)
    tau = kin.lever_arm(theta, geo)[0]
    F = params.load.m * params.load.g * params.load.L8 * math.cos(params.load.beta2 + theta) / tau
    tw = params.twist
    nets = (F * tw.l2 / tw.l, F * tw.l1 / tw.l)
    x = np.zeros(dyn.N_STATES)
    x[0] = theta
    second = xp > cyl.stroke1
    for k in range(2):
        o = dyn.cylinder_offset(k)
        if second:
            Pz = (nets[k] + cyl.A2F * Pc) / cyl.A2Z
        else:
            Pz = (nets[k] + cyl.A1F * Pc) / cyl.A1Z
        sleeve = (cyl.A1Z - cyl.A2Z) * Pz - (cyl.A1F - cyl.A2F) * Pc   # > 0: pushes it out
        if second:   # held back by the extended stop of the first stage
            s = cyl.stroke1 + (sleeve / col.K_b) ** (1.0 / col.n)
        else:        # the seated second stage holds it back: q = xp - s = -penetration
            s = xp + (sleeve / col.K_a) ** (1.0 / col.n)
        x[o + S], x[o + PZ], x[o + PF] = s, Pz, Pc
        x[dyn.charge_offset(k)] = Pc          # the charge circuits at P_charge
    return x


def end_stop_state(params, P_Z):
    """Full stroke: both stages on their extended stops, piston sides at P_Z, rod sides
    at the charge pressure; theta, the twists and the sleeves solved for statics."""
    return static_balance(params, P_Z, params.fluid.P_charge, theta_guess=math.pi / 2 + 1e-3,
                          s_guess=params.cylinder.stroke1 + 1e-3)


def perturbed(x, **values):
    y = x.copy()
    for name, v in values.items():
        y[idx(name)] = v
    return y


# -- state layout ---------------------------------------------------------------------

def test_state_names():
    per_cyl = ("s", "s_dot", "P_Z", "P_F", "v0_base", "v0_stage", "v0_seat", "v0_end")
    expected = ("theta", "theta_dot", "omega1", "omega1_dot", "omega2", "omega2_dot") + tuple(
        f"{n}{k}" for k in (1, 2) for n in per_cyl) + ("P_c1", "P_c2")
    assert dyn.STATE_NAMES == expected
    assert dyn.N_STATES == len(expected) == 24
    assert (dyn.charge_offset(0), dyn.charge_offset(1)) == (idx("P_c1"), idx("P_c2"))
    assert (O1, O2) == (idx("s1"), idx("s2"))
    assert dyn.INPUT_NAMES == ("u1", "u2", "d")
    assert dyn.plant_rhs(0.0, erectctl.rest_state(), 0.0, 0.0, 0.0, DEFAULT.packed()).shape == (24,)


# -- energy ------------------------------------------------------------------------------

def _fd_step(name, value):
    """Steps for the energy gradient: small for positions (contact energies are stiff),
    large where the energy is quadratic or flat (rounding of the ~1e5 J total)."""
    if name.startswith("P_"):
        return 1e-4 * abs(value)
    if name.startswith("v0"):
        return 1e-2
    if "_dot" in name:
        return 1e-3
    return 5e-7


def energy_gradient(x, pk):
    """Gradient of plant_energy, 4th-order central differences."""
    g = np.zeros_like(x)
    for i in range(x.size):
        h = _fd_step(dyn.STATE_NAMES[i], x[i])
        e = []
        for k in (-2, -1, 1, 2):
            y = x.copy()
            y[i] += k * h
            e.append(dyn.plant_energy(y, pk))
        g[i] = (e[0] - 8 * e[1] + 8 * e[2] - e[3]) / (12 * h)
    return g


def power_balance(x, pk, u1=0.0, u2=0.0, d=0.0):
    """(dE/dt along plant_rhs, scale = sum of |terms|)."""
    terms = energy_gradient(x, pk) * dyn.plant_rhs(0.0, x, u1, u2, d, pk)
    return terms.sum(), np.abs(terms).sum()


def _moving(x):
    """Give a hold/rest state velocities in every direction and some twist."""
    y = x.copy()
    y[idx("theta_dot")] = 0.05
    y[idx("omega1")], y[idx("omega1_dot")] = 1e-4, 0.05
    y[idx("omega2")], y[idx("omega2_dot")] = -5e-5, -0.04
    y[O1 + SD] += 0.02     # the sleeves slide relative to the second stages
    y[O2 + SD] -= 0.01
    y[O1 + PZ] *= 1.2
    y[O2 + PF] *= 1.1
    for o in (O1, O2):
        y[o + V0B:o + V0E + 1] = [0.25, 0.2, 0.15, 0.3]
    return y


def _test_states(params):
    rest = erectctl.rest_state(params)
    return {
        "rest": _moving(rest),                                   # on the base stops and seats
        "first-stage": _moving(hold_state(params, math.radians(30.0))),   # on the seats
        "second-stage": _moving(hold_state(params, math.radians(65.0))),  # on the stage stops
        "full-stroke": _moving(end_stop_state(params, 6e6)),   # on stage and end stops
    }


STATE_KEYS = ["rest", "first-stage", "second-stage", "full-stroke"]


@pytest.fixture(scope="module")
def cons_states():
    return _test_states(CONS)


@pytest.mark.parametrize("key", STATE_KEYS)
def test_power_balance_conservative(key, cons_states):
    dEdt, scale = power_balance(cons_states[key], CONS.packed())
    assert scale > 1e3
    assert abs(dEdt) < 1e-8 * scale, (dEdt, scale)


def _contact_dissipation(x, params):
    """Power lost in the four stops of each cylinder: sum (F - K delta^n) delta_dot."""
    pk = params.packed()
    col, cyl = params.collision, params.cylinder
    zeta = pk[L.COL_zeta]
    xp1, xp2, xd1, xd2 = dyn.cylinder_kinematics(x, pk)[:4]
    total = 0.0
    for o, xp, xd in ((O1, xp1, xd1), (O2, xp2, xd2)):
        s, sd = x[o + S], x[o + SD]
        q, qd = xp - s, xd - sd
        stops = [(-s, -sd, x[o + V0B], col.K_a), (s - cyl.stroke1, sd, x[o + V0S], col.K_b),
                 (-q, -qd, x[o + V0Q], col.K_a), (q - cyl.stroke2, qd, x[o + V0E], col.K_b)]
        for delta, rate, v0, k in stops:
            if delta > 0:
                f = contact_force(delta, rate, v0, k, col.n, zeta, col.v0_min)
                total += (f - k * delta ** col.n) * rate
    return total


def _rates(x, params):
    pk = params.packed()
    xp1, xp2, xd1, xd2 = dyn.cylinder_kinematics(x, pk)[:4]
    return xd1, xd2


DISSIPATION = {
    "B": (dict(load={"B": 8e4}),
          lambda x, p: p.load.B * x[idx("theta_dot")] ** 2),
    "A_f": (dict(load={"A_f": 3500.0}),
            lambda x, p: p.load.A_f * math.tanh(x[idx("theta_dot")] / p.load.eps_f)
            * x[idx("theta_dot")]),
    "c_w1": (dict(twist={"c_w1": 2.5e4}),
             lambda x, p: p.twist.c_w1 * x[idx("omega1_dot")] ** 2),
    "c_w2": (dict(twist={"c_w2": 3.1e4}),
             lambda x, p: p.twist.c_w2 * x[idx("omega2_dot")] ** 2),
    "bv1": (dict(cylinder={"bv1": 8000.0}),
            lambda x, p: p.cylinder.bv1 * _rates(x, p)[0] ** 2),
    "Fc2": (dict(cylinder={"Fc2": 1800.0}),
            lambda x, p: p.cylinder.Fc2 * math.tanh(_rates(x, p)[1] / p.cylinder.eps_v)
            * _rates(x, p)[1]),
    "contacts": (dict(collision={"C_r": 0.6}), _contact_dissipation),
}


@pytest.mark.parametrize("key", STATE_KEYS)
@pytest.mark.parametrize("term", list(DISSIPATION))
def test_power_balance_one_dissipative_term(term, key, cons_states):
    change, loss = DISSIPATION[term]
    groups = {g: dict(CONSERVATIVE.get(g, {}), **v) for g, v in change.items()}
    params = CONS.replace(**groups)
    x = cons_states[key]
    expected = -loss(x, params)
    assert expected < 0.0     # the state really exercises the term
    dEdt, scale = power_balance(x, params.packed())
    assert abs(dEdt - expected) < 1e-8 * scale + 1e-6 * abs(expected), (dEdt, expected)


def test_power_balance_disturbance():
    """The external moment d does work -d theta_dot."""
    x = _test_states(CONS)["first-stage"]
    d = 5e4
    dEdt, scale = power_balance(x, CONS.packed(), d=d)
    assert dEdt == pytest.approx(-d * x[idx("theta_dot")], rel=1e-6, abs=1e-8 * scale)


def _integrate_energy(params, x0, t_end, extra=None):
    pk = params.packed()
    if extra is None:
        def rhs(t, y):
            return dyn.plant_rhs(t, y, 0.0, 0.0, 0.0, pk)
    else:
        def rhs(t, y):
            dx = dyn.plant_rhs(t, y[:-1], 0.0, 0.0, 0.0, pk)
            return np.append(dx, extra(y[:-1]))
        x0 = np.append(x0, 0.0)
    sol = solve_ivp(rhs, (0.0, t_end), x0, method="DOP853", rtol=1e-10, atol=1e-12)
    assert sol.success, sol.message
    return sol


def _energy_cases():
    rest = erectctl.rest_state(CONS)
    # load kicked upwards while sitting on its stops, pressure raised: it stays in
    # contact (base stops and seats) with the oil spring swinging P_Z by +-20 MPa
    rest_kick = perturbed(rest, theta_dot=0.05, P_Z1=3e6, P_Z2=2.5e6)
    # 1 mm of stroke below the stage change, erecting at 0.1 rad/s: the sleeves hit
    # their extended stops and the second stages leave their seats and come back
    near = hold_state(CONS, stage_change_angle(CONS) - 0.001 / 3.1)
    near_kick = perturbed(near, theta_dot=0.1)
    # at full stroke, pressed onto the end stops and knocked back off them
    end_kick = perturbed(end_stop_state(CONS, 6e6), theta_dot=-0.05)
    return {"rest-kick": (rest_kick, 0.15), "stage-change-kick": (near_kick, 0.25),
            "end-stop-kick": (end_kick, 0.15)}


@pytest.fixture(scope="module")
def conservative_runs():
    return {k: (x0, _integrate_energy(CONS, x0, t)) for k, (x0, t) in _energy_cases().items()}


@pytest.mark.parametrize("case", ["rest-kick", "stage-change-kick", "end-stop-kick"])
def test_energy_is_conserved(case, conservative_runs):
    x0, sol = conservative_runs[case]
    pk = CONS.packed()
    E = np.array([dyn.plant_energy(y, pk) for y in sol.y.T])
    kinetic0 = 0.5 * CONS.load.J * x0[1] ** 2
    assert np.max(np.abs(E - E[0])) < 1e-8 * kinetic0
    # the run really exchanges energy with the oil and the stops
    thetadot = sol.y[1]
    assert np.ptp(thetadot) > 0.8 * abs(x0[1])


def test_stage_change_kick_makes_and_breaks_contacts(conservative_runs):
    """Guards the energy test: the contacts it is meant to exercise do engage."""
    _x0, sol = conservative_runs["stage-change-kick"]
    pk = CONS.packed()
    for k, o in enumerate((O1, O2)):
        s = sol.y[o + S]
        xp = np.array([dyn.cylinder_kinematics(y, pk)[k] for y in sol.y.T])
        q = xp - s
        assert s.max() > CONS.cylinder.stroke1     # hit the stage stop
        assert q.max() > 1e-3 and q.min() < 0.0    # seat: left and touched
        assert np.any(np.diff(np.sign(q)) > 0) and np.any(np.diff(np.sign(q)) < 0)


def test_end_stop_kick_engages_the_end_stops(conservative_runs):
    _x0, sol = conservative_runs["end-stop-kick"]
    pk = CONS.packed()
    for k, o in enumerate((O1, O2)):
        xp = np.array([dyn.cylinder_kinematics(y, pk)[k] for y in sol.y.T])
        q = xp - sol.y[o + S]
        assert q.max() > CONS.cylinder.stroke2                  # in the end stop ...
        assert sol.y[o + S].max() > CONS.cylinder.stroke1       # ... and the stage stop


def test_energy_decreases_by_the_viscous_work():
    """With only B on, E(t) + integral of B theta_dot^2 stays constant."""
    params = CONS.replace(load={"B": 8e4, "A_f": 0.0})
    x0, t_end = _energy_cases()["rest-kick"]
    pk = params.packed()
    sol = _integrate_energy(params, x0, t_end, extra=lambda x: params.load.B * x[1] ** 2)
    E = np.array([dyn.plant_energy(y[:-1], pk) for y in sol.y.T])
    W = sol.y[-1]
    kinetic0 = 0.5 * params.load.J * x0[1] ** 2
    assert W[-1] > 1e-3 * kinetic0                 # something was dissipated
    assert np.max(np.abs(E + W - E[0])) < 1e-8 * kinetic0
    assert np.all(np.diff(E) <= 1e-9 * kinetic0)    # and energy never grows


# -- statics -------------------------------------------------------------------------------

HOLD_DEG = [10.0, 30.0, 45.0, 60.0, 80.0]


@pytest.mark.parametrize("deg", HOLD_DEG)
def test_static_hold(deg):
    p = DEFAULT
    pk = p.packed()
    theta = math.radians(deg)
    x = hold_state(p, theta)
    dx = dyn.plant_rhs(0.0, x, 0.0, 0.0, 0.0, pk)
    grav = dyn.gravity_moment(theta, pk)
    assert grav == pytest.approx(p.load.m * p.load.g * p.load.L8 * math.cos(p.load.beta2 + theta))
    # the erection, the two twists and the two sleeves are in equilibrium
    assert abs(dx[idx("theta_dot")]) < 1e-10 * grav / p.load.J
    assert abs(dx[idx("omega1_dot")]) < 1e-10 * grav / p.twist.J1
    assert abs(dx[idx("omega2_dot")]) < 1e-10 * grav / p.twist.J2
    sleeve_scale = x[O1 + PZ] * p.cylinder.A1Z / p.cylinder.m_stage
    for o in (O1, O2):
        assert abs(dx[o + SD]) < 1e-9 * sleeve_scale
        assert dx[o + S] == 0.0
    # tau (F1 + F2 - frictions) = m g L8 cos(beta2 + theta), with the output thrusts
    y = dyn.plant_outputs(x, pk)
    out = dict(zip(dyn.OUTPUT_NAMES, y))
    tau = kin.lever_arm(theta, p.mechanism.geometry)[0]
    assert tau * (out["F1"] + out["F2"]) == pytest.approx(grav, rel=1e-10)
    # thrust shared as F1 l1 = F2 l2, and the active stage's areas carry it
    assert out["F1"] * p.twist.l1 == pytest.approx(out["F2"] * p.twist.l2, rel=1e-10)
    assert abs(out["internal_moment"]) < 1e-9 * out["F1"] * p.twist.l1
    cyl = p.cylinder
    second = deg > math.degrees(stage_change_angle(p))
    AZ, AF = (cyl.A2Z, cyl.A2F) if second else (cyl.A1Z, cyl.A1F)
    for k, o in enumerate((O1, O2)):
        assert out[f"F{k + 1}"] == pytest.approx(AZ * x[o + PZ] - AF * x[o + PF], rel=1e-10)
        if second:   # the sleeve rests on its extended stop
            assert out[f"F_N{k + 1}"] > 0.0
        else:
            assert out[f"F_N{k + 1}"] == 0.0


@pytest.mark.parametrize("deg", [10.0, 45.0, 80.0])
def test_piston_pressure_step_off_the_hold(deg):
    """A piston-pressure step dP on both cylinders: the load feels the second-stage
    piston at once (tau 2 A2Z dP / J) and the sleeves the annulus difference
    ((A1Z - A2Z) dP / m_stage); the contacts only follow as positions change."""
    p = DEFAULT
    pk = p.packed()
    x = hold_state(p, math.radians(deg))
    tau = kin.lever_arm(math.radians(deg), p.mechanism.geometry)[0]
    cyl = p.cylinder
    for dP in (-1e4, 1e4):
        y = x.copy()
        y[O1 + PZ] += dP
        y[O2 + PZ] += dP
        dx = dyn.plant_rhs(0.0, y, 0.0, 0.0, 0.0, pk)
        grav = dyn.gravity_moment(x[0], pk) / p.load.J
        assert dx[idx("theta_dot")] == pytest.approx(tau * 2 * cyl.A2Z * dP / p.load.J,
                                                     rel=1e-6, abs=1e-9 * grav)
        for o in (O1, O2):
            assert dx[o + SD] == pytest.approx((cyl.A1Z - cyl.A2Z) * dP / cyl.m_stage, rel=1e-6)


@pytest.mark.parametrize("deg", [30.0, 70.0])
def test_find_operating_point_hold(deg):
    """control.find_operating_point on erectctl.plant(): theta and all velocities fixed,
    twist fixed at zero, d = 0; pressures, stage positions and u1, u2 free."""
    p = DEFAULT
    sys = erectctl.plant(p)
    x_hand = hold_state(p, math.radians(deg))
    guess = x_hand.copy()
    for o in (O1, O2):             # a deliberately rough guess
        guess[o + S] += 1e-3
        guess[o + PZ] *= 1.05
        guess[o + PF] *= 0.9
    free = [O1 + S, O1 + PZ, O1 + PF, O2 + S, O2 + PZ, O2 + PF]
    fixed = [i for i in range(dyn.N_STATES) if i not in free]
    # omega2_ddot = 0 is the same condition as omega1_ddot = 0 (unbalance = 0)
    derivs = [idx("theta_dot"), idx("omega1_dot"), O1 + SD, O1 + PZ, O1 + PF,
              O2 + SD, O2 + PZ, O2 + PF]
    with warnings.catch_warnings():
        # python-control counts all outputs as constraints when output_indices is
        # omitted, though it does not use them without y0
        warnings.filterwarnings("ignore", message="number of constraints")
        op = control.find_operating_point(sys, guess, [0.0, 0.0, 0.0], input_indices=[2],
                                          state_indices=fixed, deriv_indices=derivs,
                                          root_kwargs={"options": {"xtol": 1e-12}},
                                          return_result=True)
    assert op.result.success, op.result.message
    x, u = op.states, op.inputs
    assert u[2] == 0.0
    dx = dyn.plant_rhs(0.0, x, u[0], u[1], u[2], p.packed())
    grav = dyn.gravity_moment(x[0], p.packed())
    assert abs(dx[idx("theta_dot")]) < 1e-6 * grav / p.load.J
    assert abs(dx[idx("omega1_dot")]) < 1e-6 * grav / p.twist.J1
    assert abs(dx[idx("omega2_dot")]) < 1e-6 * grav / p.twist.J2
    for o in (O1, O2):
        assert abs(dx[o + SD]) < 1e-3
        assert abs(dx[o + PZ]) < 1.0 and abs(dx[o + PF]) < 1.0     # Pa/s
    charge = [idx("P_c1"), idx("P_c2")]
    assert np.all(np.abs(dx[charge]) < 1.0)     # Pa/s: the relief passes the charge flow
    others = [i for i in range(dyn.N_STATES)
              if i not in derivs and i != idx("omega2_dot") and i not in charge]
    assert np.all(dx[others] == 0.0)   # positions and impact memories at rest
    # it is the hold built by hand from the force balance
    for o in (O1, O2):
        assert x[o + S] == pytest.approx(x_hand[o + S], abs=1e-8)
        assert x[o + PZ] == pytest.approx(x_hand[o + PZ], rel=1e-6)
        assert x[o + PF] == pytest.approx(p.fluid.P_charge, rel=1e-6)
    # the pumps just make up the leakage (internal + pump): u = (C_t + C_p) dP / (D_p k_w / 60)
    gain = p.pump.D_p * p.pump.k_w / 60.0
    for k, o in enumerate((O1, O2)):
        leak = (p.fluid.C_t + p.pump.C_p) * (x[o + PZ] - x[o + PF])
        assert u[k] == pytest.approx(leak / gain, rel=1e-4)
        assert 0.0 < u[k] < 0.1


def test_rest_state_is_static():
    p = DEFAULT
    x = erectctl.rest_state(p)
    dx = dyn.plant_rhs(0.0, x, 0.0, 0.0, 0.0, p.packed())
    grav = dyn.gravity_moment(x[0], p.packed())
    assert abs(dx[idx("theta_dot")]) < 1e-9 * grav / p.load.J
    assert np.all(np.abs(dx[[idx("omega1_dot"), idx("omega2_dot")]]) < 1e-9 * grav / p.twist.J1)
    for o in (O1, O2):
        assert abs(dx[o + SD]) < 1e-6
        assert abs(dx[o + PZ]) < 1e-3 and abs(dx[o + PF]) < 1e-3
        assert x[o + PZ] == x[o + PF] == p.fluid.P_charge
        assert x[o + S] < 0.0        # pressed into the retracted stop
    # resting on compliant stops: slightly below zero, by millimetres of stroke
    assert -0.01 < x[0] < 0.0
    assert np.all(x[[idx("theta_dot"), idx("omega1_dot"), idx("omega2_dot"),
                     O1 + SD, O2 + SD]] == 0.0)


# -- structure -----------------------------------------------------------------------------

def test_equal_thrusts_twist_the_load():
    """l1 != l2: equal thrusts F give the unbalance F (l2 - l1), split on the two twists
    by cos(psi), sin(psi)."""
    p = DEFAULT
    pk = p.packed()
    x = hold_state(p, math.radians(30.0))
    for name in ("s", "P_Z", "P_F"):       # make cylinder 2 a copy of cylinder 1
        x[idx(name + "2")] = x[idx(name + "1")]
    out = dict(zip(dyn.OUTPUT_NAMES, dyn.plant_outputs(x, pk)))
    F = out["F1"]
    assert out["F2"] == F
    unbalance = F * (p.twist.l2 - p.twist.l1)
    assert abs(unbalance) > 1e3
    assert out["internal_moment"] == pytest.approx(unbalance, rel=1e-12)
    dx = dyn.plant_rhs(0.0, x, 0.0, 0.0, 0.0, pk)
    assert dx[idx("omega1_dot")] == pytest.approx(unbalance * math.cos(p.twist.psi) / p.twist.J1,
                                                  rel=1e-12)
    assert dx[idx("omega2_dot")] == pytest.approx(unbalance * math.sin(p.twist.psi) / p.twist.J2,
                                                  rel=1e-12)


def test_twist_moves_the_cylinders_apart():
    """x_p1 = x_p - l1 xi, x_p2 = x_p + l2 xi with xi = omega1 cos psi + omega2 sin psi."""
    p = DEFAULT
    pk = p.packed()
    x = perturbed(hold_state(p, 0.7), omega1=2e-3, omega2=-1e-3, omega1_dot=0.01,
                  omega2_dot=0.02, theta_dot=0.03)
    xp1, xp2, xd1, xd2, tau, _dtau, xi, xid = dyn.cylinder_kinematics(x, pk)
    cpsi, spsi = math.cos(p.twist.psi), math.sin(p.twist.psi)
    xp = kin.cylinder_extension(0.7, p.mechanism.geometry)
    assert xi == pytest.approx(2e-3 * cpsi - 1e-3 * spsi, rel=1e-14)
    assert xid == pytest.approx(0.01 * cpsi + 0.02 * spsi, rel=1e-14)
    assert xp1 == pytest.approx(xp - p.twist.l1 * xi, rel=1e-14)
    assert xp2 == pytest.approx(xp + p.twist.l2 * xi, rel=1e-14)
    assert xd1 == pytest.approx(tau * 0.03 - p.twist.l1 * xid, rel=1e-14)
    assert xd2 == pytest.approx(tau * 0.03 + p.twist.l2 * xid, rel=1e-14)
    out = dict(zip(dyn.OUTPUT_NAMES, dyn.plant_outputs(x, pk)))
    assert out["sync_error"] == pytest.approx(xp1 - xp2, rel=1e-14)
    assert out["sync_error"] == pytest.approx(-p.twist.l * xi, rel=1e-12)
    assert out["twist"] == xi


def test_disturbance_opposes_erection():
    p = DEFAULT
    pk = p.packed()
    x = hold_state(p, math.radians(30.0))
    a0 = dyn.plant_rhs(0.0, x, 0.0, 0.0, 0.0, pk)
    a1 = dyn.plant_rhs(0.0, x, 0.0, 0.0, 5e4, pk)
    assert a1[idx("theta_dot")] - a0[idx("theta_dot")] == pytest.approx(-5e4 / p.load.J,
                                                                        rel=1e-10)
    assert np.array_equal(np.delete(a1, idx("theta_dot")), np.delete(a0, idx("theta_dot")))


def test_viscous_and_coulomb_load_friction():
    p = DEFAULT
    pk = p.packed()
    x = hold_state(p, math.radians(30.0))
    for w in (0.05, -0.05, 1e-4):
        a = dyn.plant_rhs(0.0, perturbed(x, theta_dot=w), 0.0, 0.0, 0.0, pk)
        b = dyn.plant_rhs(0.0, perturbed(x, theta_dot=w), 0.0, 0.0, 0.0,
                          p.replace(load={"B": 0.0, "A_f": 0.0}).packed())
        friction = p.load.B * w + p.load.A_f * math.tanh(w / p.load.eps_f)
        assert (b - a)[idx("theta_dot")] == pytest.approx(friction / p.load.J, rel=1e-9)


def test_pump_command_drives_the_piston_side():
    """u > 0 fills Z and empties F: dP_Z/dt up by beta Q / V_Z, dP_F/dt down by beta Q / V_F."""
    p = DEFAULT
    pk = p.packed()
    x = hold_state(p, math.radians(30.0))
    a0 = dyn.plant_rhs(0.0, x, 0.0, 0.0, 0.0, pk)
    a1 = dyn.plant_rhs(0.0, x, 2.0, 0.0, 0.0, pk)
    Q = p.pump.D_p * p.pump.k_w / 60.0 * 2.0
    cyl = p.cylinder
    xp = kin.cylinder_extension(x[0], p.mechanism.geometry)
    s = x[O1 + S]
    line = getattr(cyl, "V_line", 0.0)    # pump-line volume, where modelled
    VZ = cyl.V0Z + line + cyl.A1Z * s + cyl.A2Z * (xp - s)
    VF = cyl.V0F + line - cyl.A1F * s - cyl.A2F * (xp - s)
    beta = p.fluid.beta_e
    assert (a1 - a0)[O1 + PZ] == pytest.approx(beta * Q / VZ, rel=1e-9)
    assert (a1 - a0)[O1 + PF] == pytest.approx(-beta * Q / VF, rel=1e-9)
    # the other cylinder does not see u1
    assert np.array_equal(a1[O2:O2 + 8], a0[O2:O2 + 8])


def test_integer_commands_are_the_float_commands():
    """plant_rhs takes pump commands as any real number, integers included."""
    pk = DEFAULT.packed()
    x = hold_state(DEFAULT, math.radians(30.0))
    np.testing.assert_array_equal(dyn.plant_rhs(0.0, x, 2, 0, 0, pk),
                                  dyn.plant_rhs(0.0, x, 2.0, 0.0, 0.0, pk))


@pytest.mark.parametrize("k", [0, 1])
def test_pump_fault_scales_the_displacement_flow_of_its_cylinder(k):
    """faults.pump_k scales pump k's displacement flow only; 0 = a stuck pump."""
    x = hold_state(DEFAULT, math.radians(30.0))
    u = (2.0, 0.0) if k == 0 else (0.0, 2.0)
    o, other = (O1, O2) if k == 0 else (O2, O1)
    healthy = DEFAULT.packed()
    for factor in (0.5, 0.0):
        faulty = DEFAULT.replace(faults={f"pump{k + 1}": factor}).packed()
        d_healthy = dyn.plant_rhs(0.0, x, *u, 0.0, healthy) - dyn.plant_rhs(0.0, x, 0.0, 0.0,
                                                                         0.0, healthy)
        d_faulty = dyn.plant_rhs(0.0, x, *u, 0.0, faulty) - dyn.plant_rhs(0.0, x, 0.0, 0.0,
                                                                       0.0, faulty)
        assert d_faulty[o + PZ] == pytest.approx(factor * d_healthy[o + PZ], rel=1e-9, abs=1e-6)
        assert d_faulty[o + PF] == pytest.approx(factor * d_healthy[o + PF], rel=1e-9, abs=1e-6)
        # at u = 0 the fault changes nothing, and the other cylinder never sees it
        np.testing.assert_array_equal(dyn.plant_rhs(0.0, x, 0.0, 0.0, 0.0, faulty),
                                      dyn.plant_rhs(0.0, x, 0.0, 0.0, 0.0, healthy))
        np.testing.assert_array_equal(dyn.plant_rhs(0.0, x, *u, 0.0, faulty)[other:other + 8],
                                      dyn.plant_rhs(0.0, x, *u, 0.0, healthy)[other:other + 8])


@pytest.mark.parametrize("k", [0, 1])
def test_leak_fault_scales_the_internal_leakage_of_its_cylinder(k):
    """faults.leak_k multiplies C_t of cylinder k: the leakage term C_t (P_Z - P_F) grows."""
    x = hold_state(DEFAULT, math.radians(30.0))
    o, other = (O1, O2) if k == 0 else (O2, O1)
    factor = 5.0
    no_leak = DEFAULT.replace(fluid={"C_t": 0.0}).packed()
    healthy = dyn.plant_rhs(0.0, x, 0.0, 0.0, 0.0, DEFAULT.packed())
    faulty = dyn.plant_rhs(0.0, x, 0.0, 0.0, 0.0,
                           DEFAULT.replace(faults={f"leak{k + 1}": factor}).packed())
    base = dyn.plant_rhs(0.0, x, 0.0, 0.0, 0.0, no_leak)
    for i in (PZ, PF):
        assert faulty[o + i] - base[o + i] == pytest.approx(factor * (healthy[o + i] - base[o + i]),
                                                            rel=1e-6)
    np.testing.assert_array_equal(faulty[other:other + 8], healthy[other:other + 8])


def test_the_nominal_model_knows_no_fault():
    faulty = DEFAULT.replace(faults={"leak1": 3.0, "pump2": 0.0})
    assert erectctl.nominal_parameters(faulty).faults == erectctl.Faults()
    assert erectctl.nominal_parameters(faulty) == erectctl.nominal_parameters(DEFAULT)
