"""The treatment of the non-smooth terms in the linear models (issue 19, part 1).

At a hold the smoothed Coulomb frictions are at their steepest and act as
large viscous dampers; in motion along the reference they are constant in
sign and their slope is about zero.  These tests check that the in-motion
model is the Jacobian of the plant equations at a moving state, that its
hydraulic mode is the textbook one, that the at-rest model is exactly the
model of before, and what the margins of RISE-TAS become.
"""

import json
import math

import numpy as np
import pytest

from erectctl import ParameterError, Parameters
from erectctl.analysis import linear as an_linear
from erectctl.analysis import margins, margins_table
from erectctl.analysis.linear import linear_model, linearize, scaled_jacobian
from erectctl.analysis.nonsmooth import (TREATMENTS, NonSmooth, nonsmooth_treatment,
                                         reference_speed, smoothed_slope)
from erectctl.analysis.operating import (REDUCED_INDEX, REDUCED_STATE_NAMES, REL_STEP,
                                         STATE_SCALE, typical_scales)
from erectctl.model.dynamics import STATE_NAMES, plant_rhs
from erectctl.model.kinematics import lever_arm

THETA = math.radians(30.0)
VELOCITIES = [REDUCED_STATE_NAMES.index(n) for n in
              ("theta_dot", "omega1_dot", "omega2_dot", "s_dot1", "s_dot2")]


@pytest.fixture(scope="module")
def plant_models():
    return {t: linear_model(THETA, None, treatment=t) for t in TREATMENTS}


def _scaled(A):
    xs = typical_scales(REDUCED_STATE_NAMES, STATE_SCALE)
    return A * xs[None, :] / xs[:, None]


def test_in_motion_slopes_come_from_the_reference_speed():
    params = Parameters()
    ns = nonsmooth_treatment("in_motion", THETA, params, nominal=params)
    t, w = reference_speed(THETA, params)
    tau = float(lever_arm(THETA, params.mechanism.geometry)[0])
    assert 0.0 < t and ns.theta_dot == w > 0.0
    assert ns.rod_speed == pytest.approx(tau * w)
    # the rods pass 30 deg at 80-260 mm/s, far beyond eps_v = 2 mm/s
    assert 0.08 < ns.rod_speed < 0.26
    assert ns.seal_factor == smoothed_slope(ns.rod_speed, params.cylinder.eps_v) \
        / smoothed_slope(0.0, params.cylinder.eps_v) < 1e-12
    assert ns.load_factor < 1e-12
    # z2 is zero on the reference: the sign term keeps its slope
    assert ns.sign_factor == pytest.approx(1.0, abs=1e-8)
    assert smoothed_slope(0.0, 2e-3) == pytest.approx(500.0, rel=1e-8)


def test_in_motion_jacobian_is_that_of_the_plant_at_a_moving_state(plant_models):
    """The velocity columns of A are the plant's Jacobian at the reference's speed."""
    lin, rest = plant_models["in_motion"], plant_models["at_rest"]
    op = lin.op
    p = op.params.packed()
    w = lin.nonsmooth.theta_dot
    x = np.array(op.x)
    x[STATE_NAMES.index("theta_dot")] = w
    assert op.stage == 1  # second stages seated: each sleeve moves with its rod
    for k in (1, 2):
        x[STATE_NAMES.index(f"s_dot{k}")] = lin.nonsmooth.rod_speed

    def rhs(z):
        xx = x.copy()
        xx[REDUCED_INDEX] = z
        return plant_rhs(0.0, xx, op.u[0], op.u[1], 0.0, p)[REDUCED_INDEX]

    jac = _scaled(scaled_jacobian(rhs, x[REDUCED_INDEX], REL_STEP * typical_scales(
        REDUCED_STATE_NAMES, STATE_SCALE)))[:, VELOCITIES]
    moving = _scaled(lin.A)[:, VELOCITIES]
    at_rest = _scaled(rest.A)[:, VELOCITIES]
    scale = np.max(np.abs(jac), axis=1)
    # rows that no velocity enters (the charge pressures): zero in both
    rows = scale > 0.0
    assert np.all(moving[~rows] == 0.0)
    jac, moving, at_rest, scale = jac[rows], moving[rows], at_rest[rows], scale[rows]
    assert np.max(np.abs(jac - moving) / scale[:, None]) < 1e-6
    # the at-rest model's friction slopes are not those of a moving load
    assert np.max(np.abs(jac - at_rest) / scale[:, None]) > 0.05


def test_in_motion_hydraulic_mode_is_the_textbook_one(plant_models):
    """A lightly damped pair at w_h = sqrt(K_h / M_eq), piston sides only.

    At the steady passage the anti-cavitation checks (G_makeup = 2e-7 m^3/(s Pa)) tie
    each rod side to the tank, so only the piston sides are springs:
    K_h = sum_k beta_e A_1Z^2 / V_Zk on the rods, M_eq = J / tau^2 + 2 m_stage.
    """
    params = Parameters()
    cyl, fl = params.cylinder, params.fluid
    op = plant_models["in_motion"].op
    tau = float(lever_arm(THETA, params.mechanism.geometry)[0])
    K = 0.0
    for k in (1, 2):
        s, xp = op.x[f"s{k}"], op.y[f"xp{k}"]
        VZ = cyl.V0Z + cyl.V_line + cyl.A1Z * s + cyl.A2Z * (xp - s)
        K += fl.beta_e * cyl.A1Z ** 2 / VZ
    w_h = math.sqrt(K / (params.load.J / tau ** 2 + 2.0 * cyl.m_stage))
    assert w_h == pytest.approx(29.6, abs=0.05)

    def near(A):
        ev = np.linalg.eigvals(A)
        return ev[(np.abs(np.abs(ev) - w_h) < 0.05 * w_h)]

    pair = near(plant_models["in_motion"].A)
    assert pair.size == 2 and np.all(pair.imag != 0.0)
    assert abs(pair[0]) == pytest.approx(w_h, rel=0.01)       # 29.44 rad/s
    assert -pair[0].real / abs(pair[0]) < 0.05                 # zeta 0.022
    # at rest the seal friction (156 b_v) makes the hydraulic mode real
    assert np.all(near(plant_models["at_rest"].A).imag == 0.0)


@pytest.mark.parametrize("controller", [None, "RISE-TAS"])
def test_at_rest_is_the_model_of_before(controller, monkeypatch):
    """at_rest is the default; the in-motion path at zero speed with unit factors changes
    nothing (the steady passage at 0 rad/s is the hold)."""
    before = linear_model(THETA, controller)
    rest = linear_model(THETA, controller, treatment="at_rest")
    assert rest.nonsmooth.treatment == "at_rest"
    monkeypatch.setattr(an_linear, "nonsmooth_treatment",
                        lambda *a, **k: NonSmooth("in_motion", 0.0, 0.0, 1.0, 1.0, 1.0, 1.0))
    unit = linear_model(THETA, controller, treatment="in_motion")
    for m in (rest, unit):
        for name in "ABCD":
            assert np.array_equal(getattr(m, name), getattr(before, name))


#: Measured (not tuned), RISE-TAS common loop at 30 deg: (PM in motion, disk margin,
#: GM, PM at rest, disk margin at rest) on the limited charge supply (the default) and on
#: the unlimited idealisation.  In motion the model is taken at the steady passage's
#: pressures: with the limited supply the charge pump is saturated there and the rod
#: sides (0.091 MPa) are tied to the tank by the anti-cavitation checks; taken at the
#: hold's pressures (rod sides at P_charge, the charge relief open) the PM read 16.92 deg
#: (13.99 with the unlimited supply), against 4.74 deg measured on the nonlinear loop.
RISE_TAS_MARGINS = {"limited": (4.95, 0.084, 0.68, 35.16, 0.631),
                    "unlimited": (11.74, 0.198, 0.46, 33.03, 0.589)}


@pytest.mark.parametrize("supply", sorted(RISE_TAS_MARGINS))
def test_rise_tas_margins_in_motion_and_at_rest(supply):
    """Measured (not tuned): PM 4.95 deg in motion against 35.16 deg at rest (11.74
    against 33.03 with the unlimited charge supply)."""
    pm, disk, gm, pm_rest, disk_rest = RISE_TAS_MARGINS[supply]
    params = Parameters().replace(charge={"supply": supply})
    motion = margins(THETA, "RISE-TAS", params)
    assert motion["treatment"] == "in_motion"
    assert motion["model"]["label"].startswith("in motion")
    c = motion["loops"]["common"]
    assert c["phase_margin_deg"] == pytest.approx(pm, abs=0.05)
    assert c["disk_margin"] == pytest.approx(disk, abs=0.002)
    assert c["gain_margin"] == pytest.approx(gm, abs=0.02)     # gain may only drop
    assert c["open_loop_unstable_poles"] == 2
    assert motion["closed_loop_stable"]
    rest = margins(THETA, "RISE-TAS", params, treatment="at_rest")["loops"]["common"]
    assert rest["phase_margin_deg"] == pytest.approx(pm_rest, abs=0.05)
    assert rest["disk_margin"] == pytest.approx(disk_rest, abs=0.002)


def test_tables_and_systems_name_their_model():
    rows = margins_table([30.0], "PID-CC", as_frame=False, treatment="excluded")
    assert {r["treatment"] for r in rows} == {"excluded"}
    assert linearize(THETA, treatment="in_motion").name.endswith("in_motion")
    with pytest.raises(ParameterError, match="treatment"):
        margins(THETA, "RISE-TAS", treatment="moving")
    with pytest.raises(ParameterError, match="ideal"):
        linear_model(THETA, None, Parameters().replace(fluid={"circuit": "ideal"}),
                     treatment="in_motion")


def test_command_line_names_its_treatment(capsys):
    from erectctl.cli import main
    from erectctl.cli.analysis import TREATMENT_CHOICES
    assert set(TREATMENT_CHOICES) == set(TREATMENTS)
    assert main(["linearize", "--angle", "30", "--controller", "RISE-TAS", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["treatment"] == "in_motion" and rep["model"]["treatment"] == "in_motion"
    assert rep["margins"]["loops"]["common"]["phase_margin_deg"] == pytest.approx(
        RISE_TAS_MARGINS["limited"][0], abs=0.05)
    assert main(["linearize", "--angle", "30", "--treatment", "at_rest", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["treatment"] == "at_rest"


def test_in_motion_operating_point_is_the_steady_passage():
    """The in-motion model's charge state: the supply saturated, the tank making up the rest.

    At the steady passage of 30 deg the piston sides take (A_1Z - A_1F) x_p_dot more
    than the rod sides return (171 L/min per cylinder at 142 mm/s) and the charge pump
    gives 81 L/min: its relief shuts, the lines take all of it, the anti-cavitation
    checks take the rest from tank with the rod sides below P_min.  At the hold the
    relief passes the whole pump flow and the rod sides sit at P_charge.
    """
    from erectctl.analysis.operating import motion_point, operating_point
    from erectctl.model.dynamics import charge_circuit_flows
    params = Parameters()
    cyl, fl = params.cylinder, params.fluid
    lin = linear_model(THETA, "RISE-TAS", treatment="in_motion")
    ns, op = lin.nonsmooth, lin.op
    assert op.states["theta_dot"] == ns.theta_dot
    assert op.residual < 1e-9 and op.stage == 1
    pump = params.charge.displacement * params.charge.speed / 60.0
    lines, cp, relief, tank = charge_circuit_flows(np.array(op.x), params.packed())
    assert np.allclose(cp, pump)
    assert np.all(relief < 1e-6 * pump)                      # the charge relief shut
    assert np.allclose(lines, pump, rtol=1e-6)               # the lines take all of it
    deficit = (cyl.A1Z - cyl.A1F) * ns.rod_speed
    assert deficit > 2.0 * pump                               # 171 against 81 L/min
    assert np.allclose(lines + tank, deficit, rtol=1e-6)      # the tank makes up the rest
    for k in (1, 2):
        assert op.states[f"P_F{k}"] < fl.P_min < op.states[f"P_c{k}"] < 0.2 * fl.P_charge
    assert ns.charge_saturated and "charge supply saturated" in ns.label
    assert ns.charge["tank"] == pytest.approx(float(tank.max()))
    # at the hold: relief open, rod sides at the charge pressure
    hold = operating_point(THETA, params)
    lines0, _cp, relief0, tank0 = charge_circuit_flows(np.array(hold.x), params.packed())
    assert np.allclose(relief0, pump) and np.all(np.abs(lines0) < 1e-12 * pump)
    assert hold.states["P_F1"] == pytest.approx(fl.P_charge)
    # zero speed is the hold itself
    assert motion_point(THETA, 0.0, params) is not hold
    assert np.array_equal(motion_point(THETA, 0.0, params).x, hold.x)


@pytest.mark.parametrize("supply", ["unlimited", "limited"])
def test_motion_estimate_matches_the_in_motion_model(supply):
    """The loop measured in motion (docs/frest.md) is the in-motion model, not the at-rest one.

    Measured, RISE-TAS at 30 deg, common loop, default 10 mV probe: the estimate's phase
    margin is the in-motion model's within 1.5 deg (limited supply 4.74 against 4.95
    deg; unlimited 10.41 against 11.74, where the lines next to the crossover agree
    within 0.2 deg and the estimate's margin is read between the lines at 210 and 274
    rad/s); from 40 to 1000 rad/s (the crossover near 210 rad/s included) each coherent
    line is within 1 dB and 5 deg of the in-motion model at 30 deg, or within them of
    the range that model spans over the record's angles (21-39 deg: the estimate
    averages a time-varying loop; the limited supply's line at 46 rad/s is 5.1 deg off
    the 30 deg model, 3.1 deg below the phase it has at 21.4 deg).
    """
    from erectctl.analysis import bode_data, estimate_frequency_response
    params = Parameters().replace(charge={"supply": supply})
    est = estimate_frequency_response("RISE-TAS", angle=THETA, loop="common", motion=True,
                                      params=params)
    assert est.linear_model.startswith("in motion")
    assert est.linear_margins["phase_margin_deg"] == pytest.approx(
        margins(THETA, "RISE-TAS", params)["loops"]["common"]["phase_margin_deg"], rel=1e-12)
    assert est.margins["phase_margin_deg"] == pytest.approx(
        est.linear_margins["phase_margin_deg"], abs=1.5)
    w = est.frequencies
    band = (est.coherence >= 0.9) & (w >= 40.0)
    assert band.sum() >= 8
    ends = bode_data("RISE-TAS", list(est.angle_range_deg), params, loops=("common",),
                     omega=w[band]).curves
    H = np.array([est.linear_response[band]] + [c[0] for c in ends])
    g, p = 20.0 * np.log10(np.abs(H)), np.degrees(np.angle(H / H[0]))
    g_est = est.gain_db[band]
    p_est = est.phase_error_deg[band]                  # against the 30 deg model
    assert np.all((g_est >= g.min(axis=0) - 1.0) & (g_est <= g.max(axis=0) + 1.0))
    assert np.all((p_est >= p.min(axis=0) - 5.0) & (p_est <= p.max(axis=0) + 5.0))
    rest = bode_data("RISE-TAS", [30.0], params, loops=("common",), omega=w,
                     treatment="at_rest").curves[0][0]
    rest_db = 20.0 * np.log10(np.abs(est.response[band]) / np.abs(rest[band]))
    assert np.max(np.abs(rest_db)) > 3.0


def test_the_steady_passage_is_the_state_the_run_passes_through():
    """The in-motion operating point against the compiled case-1 run as its reference
    passes 30 deg (RISE-TAS, disturbance on): rod sides, charge circuits, piston sides
    and pump commands within 1 % (measured at most 0.07 %, 0.04 %, 0.78 % (P_Z2: the
    run's twist shares the thrust a little otherwise) and 0.33 %); the hold's rod sides
    (P_charge) are eleven times the run's."""
    import erectctl
    lin = linear_model(THETA, "RISE-TAS", treatment="in_motion")
    op, t_pass = lin.op, lin.nonsmooth.t_pass
    run = erectctl.simulate("RISE-TAS", 1, t_final=t_pass, dt=t_pass / 1000)
    x = dict(zip(run.state_names, np.asarray(run.states)[-1]))
    for name in ("P_F1", "P_F2", "P_c1", "P_c2", "P_Z1", "P_Z2"):
        assert op.states[name] == pytest.approx(x[name], rel=0.01), name
    assert op.u == pytest.approx([run.signals["u1"][-1], run.signals["u2"][-1]], rel=0.01)
    assert Parameters().fluid.P_charge > 10.0 * x["P_F1"]
