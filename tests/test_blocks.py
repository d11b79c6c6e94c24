"""python-control blocks (erectctl.blocks): the plant and the disturbance.

The blocks are thin adapters, so each test cross-checks a block against the
equations it wraps (direct integration of plant_rhs, plant_outputs) and
checks that the python-control conventions hold: named signals, parameters
under the block's own key, no direct feedthrough, the rest state is an
equilibrium.
"""

import math

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import erectctl
from erectctl import Disturbance, ParameterError, Parameters
from erectctl.model import dynamics as dyn
from erectctl.model import kinematics as kin

DEFAULT = Parameters()
REQUIRED_OUTPUTS = ["theta", "theta_dot", "xp1", "xp2", "P_Z1", "P_F1", "P_Z2", "P_F2",
                    "F1", "F2", "sync_error"]
O1, O2 = dyn.cylinder_offset(0), dyn.cylinder_offset(1)
SOLVER = dict(rtol=1e-8, atol=1e-9)


@pytest.fixture(scope="module")
def plant():
    return erectctl.plant()


@pytest.fixture(scope="module")
def rest():
    return erectctl.rest_state()


def _const(T, u):
    return np.outer(u, np.ones(len(T)))


def test_signal_names(plant):
    assert plant.input_labels == ["u1", "u2", "d"]
    assert plant.ninputs == 3
    assert plant.state_labels == list(dyn.STATE_NAMES)
    assert plant.nstates == dyn.N_STATES == 24   # 6 load/twist + 8 per cylinder + 2 charge
    for name in REQUIRED_OUTPUTS:
        assert name in plant.output_labels, name
    assert plant.output_labels == list(dyn.OUTPUT_NAMES)
    assert plant.name == "plant"
    assert erectctl.plant(name="p2").name == "p2"
    assert plant.isctime()


def test_plant_rejects_non_parameters():
    with pytest.raises(ParameterError):
        erectctl.plant(params={"load": {"m": 1.0}})
    with pytest.raises(ParameterError):
        erectctl.plant(params=DEFAULT.packed())


def test_rest_state_is_an_equilibrium_of_the_block(plant, rest):
    dx = plant.dynamics(0.0, rest, [0.0, 0.0, 0.0])
    assert np.array_equal(dx, dyn.plant_rhs(0.0, rest, 0.0, 0.0, 0.0, DEFAULT.packed()))
    grav = dyn.gravity_moment(rest[0], DEFAULT.packed())
    assert abs(dx[1]) < 1e-9 * grav / DEFAULT.load.J
    assert np.all(np.abs(dx[[3, 5]]) < 1e-9 * grav / DEFAULT.twist.J1)
    for o in (O1, O2):
        assert abs(dx[o + 1]) < 1e-6                         # sleeve [m/s^2]
        assert abs(dx[o + 2]) < 1e-3 and abs(dx[o + 3]) < 1e-3   # pressures [Pa/s]
    assert np.all(dx[[0, 2, 4, O1, O2]] == 0.0)
    # and it stays put: a second of simulation with zero inputs
    T = np.linspace(0.0, 1.0, 11)
    r = control.input_output_response(plant, T, 0.0, rest, solve_ivp_method="LSODA",
                                      solve_ivp_kwargs=SOLVER)
    assert np.max(np.abs(r.states[0] - rest[0])) < 1e-9
    assert np.max(np.abs(r.states[O1 + 2] - rest[O1 + 2])) < 1.0


def _states(rest):
    p = DEFAULT
    moving = rest.copy()
    moving[[1, 3, 5, O1 + 1, O2 + 1]] = [0.05, 0.01, -0.02, 0.1, 0.12]
    mid = rest.copy()
    mid[0] = 0.6
    for o in (O1, O2):
        mid[o] = kin.cylinder_extension(0.6, p.mechanism.geometry)
        mid[o + 2] = 3e6
    return {"rest": rest, "moving": moving, "mid": mid}


@pytest.mark.parametrize("key", ["rest", "moving", "mid"])
def test_no_direct_feedthrough(plant, rest, key):
    x = _states(rest)[key]
    y0 = plant.output(0.0, x, [0.0, 0.0, 0.0])
    for u in ([10.0, -10.0, 0.0], [3.0, 3.0, 5e4], [0.0, 0.0, -1e6]):
        assert np.array_equal(plant.output(0.0, x, u), y0)
    assert np.array_equal(y0, dyn.plant_outputs(x, DEFAULT.packed()))
    # while the dynamics do depend on every input
    base = plant.dynamics(0.0, x, [0.0, 0.0, 0.0])
    for j in range(3):
        u = [0.0, 0.0, 0.0]
        u[j] = 1.0 if j < 2 else 1e4
        assert not np.array_equal(plant.dynamics(0.0, x, u), base), j


def test_outputs_are_the_named_quantities(plant, rest):
    x = _states(rest)["moving"]
    y = dict(zip(plant.output_labels, plant.output(0.0, x, [0.0, 0.0, 0.0])))
    pk = DEFAULT.packed()
    xp1, xp2, xd1, xd2 = dyn.cylinder_kinematics(x, pk)[:4]
    assert y["theta"] == x[0] and y["theta_dot"] == x[1]
    assert (y["xp1"], y["xp2"], y["xp1_dot"], y["xp2_dot"]) == (xp1, xp2, xd1, xd2)
    assert (y["P_Z1"], y["P_F1"], y["P_Z2"], y["P_F2"]) == (x[O1 + 2], x[O1 + 3], x[O2 + 2],
                                                          x[O2 + 3])
    assert y["sync_error"] == xp1 - xp2
    assert (y["s1"], y["s2"]) == (x[O1], x[O2])


STEP = np.array([5.0, 5.0, 0.0])
T2 = np.linspace(0.0, 2.0, 201)


@pytest.fixture(scope="module")
def step_response(plant, rest):
    return control.input_output_response(plant, T2, _const(T2, STEP), rest,
                                         solve_ivp_method="LSODA", solve_ivp_kwargs=SOLVER)


def test_block_matches_direct_integration(step_response, rest):
    pk = DEFAULT.packed()
    direct = solve_ivp(lambda t, x: dyn.plant_rhs(t, x, *STEP, pk), (T2[0], T2[-1]), rest,
                       method="LSODA", t_eval=T2, **SOLVER)
    assert direct.success
    X = step_response.states
    assert X.shape == direct.y.shape
    for i, name in enumerate(dyn.STATE_NAMES):
        scale = max(np.max(np.abs(direct.y[i])), 1e-3)
        err = np.max(np.abs(X[i] - direct.y[i]))
        assert err < 1e-5 * scale + 1e-8, (name, err, scale)
    Y = np.array([dyn.plant_outputs(x, pk) for x in direct.y.T]).T
    assert np.allclose(step_response.outputs[0], Y[0], rtol=1e-6, atol=1e-9)
    # the run really goes somewhere: lifted off and erecting at the flow-set speed
    theta = step_response.outputs[0]
    assert theta[-1] > 0.1
    gain = DEFAULT.pump.D_p * DEFAULT.pump.k_w / 60.0
    tau0 = kin.lever_arm(theta[-1], DEFAULT.mechanism.geometry)[0]
    late = T2 > 1.0
    rate = np.polyfit(T2[late], step_response.outputs[0][late], 1)[0]
    assert rate == pytest.approx(gain * 5.0 / DEFAULT.cylinder.A1Z / tau0, rel=0.05)


def test_parameter_override_heavier_load(plant, rest, step_response):
    heavy = DEFAULT.replace(load={"m": 15000.0, "J": 3.5e5})
    r = control.input_output_response(plant, T2, _const(T2, STEP), erectctl.rest_state(heavy),
                                      params={"plant": heavy}, solve_ivp_method="LSODA",
                                      solve_ivp_kwargs=SOLVER)
    y0 = dict(zip(plant.output_labels, step_response.outputs))
    y1 = dict(zip(plant.output_labels, r.outputs))
    assert y1["theta"][-1] < y0["theta"][-1]                      # slower
    late = T2 > 1.0
    # the piston pressure carries the load: ~1.5x for 1.5x the mass
    ratio = y1["P_Z2"][late].mean() / y0["P_Z2"][late].mean()
    assert 1.3 < ratio < 1.6
    # the override does not stick to the block: afterwards it runs like a fresh one
    T = T2[:21]
    again = control.input_output_response(plant, T, _const(T, STEP), rest,
                                          solve_ivp_method="LSODA", solve_ivp_kwargs=SOLVER)
    fresh = control.input_output_response(erectctl.plant(), T, _const(T, STEP), rest,
                                          solve_ivp_method="LSODA", solve_ivp_kwargs=SOLVER)
    assert np.array_equal(again.states, fresh.states)


def test_parameter_override_with_packed_vector_and_bad_values(plant, rest):
    T = np.linspace(0.0, 0.2, 21)
    a = control.input_output_response(plant, T, _const(T, STEP), rest, solve_ivp_method="LSODA",
                                      solve_ivp_kwargs=SOLVER)
    b = control.input_output_response(plant, T, _const(T, STEP), rest,
                                      params={"plant": DEFAULT.packed()},
                                      solve_ivp_method="LSODA", solve_ivp_kwargs=SOLVER)
    assert np.array_equal(a.states, b.states)
    with pytest.raises(ParameterError, match="plant"):
        control.input_output_response(plant, T, _const(T, STEP), rest,
                                      params={"plant": np.zeros(3)})


def test_linearization_at_a_hold(plant):
    """control.linearize (absolute 1e-6 steps) at a first-stage hold: the load feels
    the second-stage piston, d theta_ddot / d P_Z = tau A2Z / J."""
    p = DEFAULT
    pk = p.packed()
    theta = math.radians(30.0)
    x = np.zeros(dyn.N_STATES)
    x[0] = theta
    xp = kin.cylinder_extension(theta, p.mechanism.geometry)
    tau = kin.lever_arm(theta, p.mechanism.geometry)[0]
    F = dyn.gravity_moment(theta, pk) / tau
    cyl = p.cylinder
    for o, share in ((O1, p.twist.l2 / p.twist.l), (O2, p.twist.l1 / p.twist.l)):
        x[o + 3] = p.fluid.P_charge
        x[o + 2] = (F * share + cyl.A1F * x[o + 3]) / cyl.A1Z
        sleeve = (cyl.A1Z - cyl.A2Z) * x[o + 2] - (cyl.A1F - cyl.A2F) * x[o + 3]
        x[o] = xp + (sleeve / p.collision.K_a) ** (1 / p.collision.n)
    x[[dyn.charge_offset(0), dyn.charge_offset(1)]] = p.fluid.P_charge
    lin = control.linearize(plant, x, [0.0, 0.0, 0.0])
    # (1e-6 Pa steps on ~MPa pressures: ~1e-3 rounding, hence the loose rel below)
    A, B, C, D = lin.A, lin.B, lin.C, lin.D
    assert A.shape == (24, 24) and B.shape == (24, 3)
    assert C.shape == (plant.noutputs, 24)
    assert np.all(D == 0.0)                      # no feedthrough
    assert A[1, O1 + 2] == pytest.approx(tau * cyl.A2Z / p.load.J, rel=1e-2)
    assert A[1, O2 + 2] == pytest.approx(tau * cyl.A2Z / p.load.J, rel=1e-2)
    assert B[1, 2] == pytest.approx(-1.0 / p.load.J, rel=1e-3)
    assert A[0, 1] == pytest.approx(1.0, rel=1e-9)
    # the pump command raises the piston pressure at beta Q_per_volt / V_Z
    line = getattr(cyl, "V_line", 0.0)
    VZ = cyl.V0Z + line + cyl.A1Z * x[O1] + cyl.A2Z * (xp - x[O1])
    gain = p.pump.D_p * p.pump.k_w / 60.0
    assert B[O1 + 2, 0] == pytest.approx(p.fluid.beta_e * gain / VZ, rel=1e-3)
    assert B[O2 + 2, 0] == 0.0


# -- disturbance ------------------------------------------------------------------------------

def test_disturbance_block():
    dist = erectctl.disturbance()
    assert dist.ninputs == 0 and dist.nstates == 0 and dist.output_labels == ["d"]
    T = np.linspace(0.0, 10.0, 101)
    r = control.input_output_response(dist, T)
    assert np.allclose(r.outputs, 5e4 * np.sin(T), rtol=0, atol=1e-9)
    other = Disturbance(amplitude=1e4, omega=2.0)
    r = control.input_output_response(dist, T, params={"dist": other})
    assert np.allclose(r.outputs, 1e4 * np.sin(2.0 * T), rtol=0, atol=1e-9)
    custom = erectctl.disturbance(DEFAULT.replace(disturbance={"amplitude": 2e4}))
    assert custom.output(1.0, [], []) == pytest.approx([2e4 * math.sin(1.0)])


def test_plant_with_disturbance_interconnected(rest):
    """Wired by name with the disturbance block: same as integrating plant_rhs with
    d(t) = 5e4 sin(t); both blocks keep their parameters under their own key."""
    plant = erectctl.plant()
    dist = erectctl.disturbance()
    sys = control.interconnect([plant, dist], inputs=["u1", "u2"],
                               outputs=["theta", "P_Z1", "sync_error"], name="closed",
                               check_unused=False)
    assert set(sys.params) >= {"plant", "dist"}
    T = np.linspace(0.0, 1.0, 101)
    r = control.input_output_response(sys, T, _const(T, [5.0, 5.0]), rest,
                                      solve_ivp_method="LSODA", solve_ivp_kwargs=SOLVER)
    pk = DEFAULT.packed()
    direct = solve_ivp(lambda t, x: dyn.plant_rhs(t, x, 5.0, 5.0, 5e4 * math.sin(t), pk),
                       (T[0], T[-1]), rest, method="LSODA", t_eval=T, **SOLVER)
    assert np.allclose(r.outputs[0], direct.y[0], rtol=1e-5, atol=1e-8)
    # and the disturbance is felt: without it the load is ahead (d > 0 opposes erection)
    free = solve_ivp(lambda t, x: dyn.plant_rhs(t, x, 5.0, 5.0, 0.0, pk), (T[0], T[-1]), rest,
                     method="LSODA", t_eval=T, **SOLVER)
    assert np.max(np.abs(free.y[0] - direct.y[0])) > 1e-5
