"""The charge supply with a flow limit (issue 19 part 3; docs/model.md Section 4).

* elements: the charge relief passes exactly the charge pump's flow at
  P_charge and is passive; the accumulator follows the polytropic gas law
  above its precharge, is empty below, and its stored energy is the integral
  of P dV (its rate P dV/dP P_dot);
* at a hold the limited supply changes nothing: the same equilibrium as the
  unlimited one, the charge circuits at P_charge;
* along a closed-loop run (RISE-TAS, case 2, the larger flows) the charge
  circuit never delivers more than its pump (0.2 s averages; instantaneous
  peaks above it are the node's oil decompressing, bounded by the node's
  balance), and every pressure stays positive and bounded;
* with a charge pump 10 and 20 times the default the run approaches the
  unlimited idealisation (numbers below);
* an accumulator lets the circuit deliver more than its pump at the stage
  change, no more than the oil it held, and the power audit closes with it.
"""

import math

import numpy as np
import pytest

import erectctl
from erectctl import analysis as an
from erectctl.model import dynamics as dyn
from erectctl.model import hydraulics as hyd

LIMITED = erectctl.Parameters()
UNLIMITED = LIMITED.replace(charge={"supply": "unlimited"})
#: m^3/s -> L/min.
LPM = 6e4


def _flows(result, params):
    """(delivered, pump, relief) flows of each charge circuit at every sample [m^3/s].

    Delivered: charge checks plus shuttle into the lines, from the plant's own
    :func:`erectctl.model.dynamics.charge_circuit_flows` at the recorded states.
    """
    p = params.packed()
    flows = np.array([dyn.charge_circuit_flows(np.ascontiguousarray(x), p)
                      for x in np.asarray(result.states)[:, :dyn.N_STATES]])
    return flows[:, 0], flows[:, 1], flows[:, 2]


def _moving_average(q, t, window):
    n = max(1, int(round(window / (t[1] - t[0]))))
    return np.array([np.convolve(q[:, k], np.ones(n) / n, mode="valid")
                     for k in range(q.shape[1])]).T


def _pressures(result):
    X = np.asarray(result.states)
    chambers = [dyn.cylinder_offset(k) + j for k in (0, 1) for j in (2, 3)]
    return X[:, chambers], X[:, [dyn.charge_offset(0), dyn.charge_offset(1)]]


# -- elements ------------------------------------------------------------------------

def test_the_charge_relief_passes_the_pump_flow_at_the_charge_pressure():
    fl, ch = LIMITED.fluid, LIMITED.charge
    q = hyd.charge_pump_flow(ch.displacement, ch.speed)
    assert q == pytest.approx(ch.flow) and q * LPM == pytest.approx(81.0)
    G = hyd.charge_relief_conductance(q, ch.relief_ratio, fl.P_charge, fl.P_min)
    assert G == pytest.approx(1e-8)                              # 540 L/min at 0.9 MPa
    crack = hyd.charge_relief_crack(q, G, fl.P_charge, fl.P_min, fl.eps_p)
    assert crack == pytest.approx(1.0867e6, abs=100.0)
    at_charge = hyd.charge_relief_flow(fl.P_charge, fl.P_min, G, crack, fl.eps_p)
    assert at_charge == pytest.approx(q, rel=1e-12)
    P = np.linspace(0.0, 2e6, 401)
    flows = np.array([hyd.charge_relief_flow(x, fl.P_min, G, crack, fl.eps_p)
                      for x in P])
    assert np.all(flows * (P - fl.P_min) >= 0.0)                 # passive
    assert np.all(np.diff(flows[P > fl.P_min]) > 0.0)            # opens with pressure
    # 0.3 MPa below the charge pressure it is shut (< 1 % of the pump's flow)
    assert hyd.charge_relief_flow(fl.P_charge - 3e5, fl.P_min, G, crack, fl.eps_p) < 0.01 * q


def test_a_relief_too_small_for_the_pump_is_refused():
    with pytest.raises(erectctl.ParameterError, match=r"charge.relief_ratio = 0.9.*\(1, inf\)"):
        LIMITED.replace(charge={"relief_ratio": 0.9})            # cannot pass the pump's flow
    with pytest.raises(erectctl.ParameterError, match="charge.acc_precharge"):
        LIMITED.replace(charge={"acc_volume": 0.01, "acc_precharge": 1.2e6})


@pytest.mark.parametrize("n", [1.0, 1.4])
def test_accumulator_gas_law_and_energy(n):
    V0, P0, w = 0.02, 0.7e6, 1e4
    assert hyd.accumulator_volume(0.5e6, V0, P0, n, w) == (0.0, 0.0)     # empty below P0
    assert hyd.accumulator_volume(2e6, 0.0, P0, n, w) == (0.0, 0.0)      # no accumulator
    # far above the ramp the gas volume V0 - V_oil follows P V^n = P0 V0^n to within
    # the oil the ramp leaves out (< V0 w / (n P0))
    for P in (1e6, 1.5e6, 3e6):
        gas = V0 - hyd.accumulator_volume(P, V0, P0, n, w)[0]
        assert abs(gas - V0 * (P0 / P) ** (1 / n)) < V0 * w / (n * P0)
    # energy: its derivative is P dV/dP (central differences), it is the gas work
    for P in (0.72e6, 0.75e6, 0.9e6, 1.2e6):
        h = 10.0
        dE = (hyd.accumulator_energy(P + h, V0, P0, n, w)
              - hyd.accumulator_energy(P - h, V0, P0, n, w)) / (2 * h)
        assert dE == pytest.approx(P * hyd.accumulator_volume(P, V0, P0, n, w)[1], rel=1e-6)
    # the volume's slope is the derivative of the volume, continuous at P0 and P0 + w
    for P in (P0 + 1.0, P0 + w, P0 + w + 1.0, 1e6):
        h = 0.5
        dV = (hyd.accumulator_volume(P + h, V0, P0, n, w)[0]
              - hyd.accumulator_volume(P - h, V0, P0, n, w)[0]) / (2 * h)
        assert dV == pytest.approx(hyd.accumulator_volume(P, V0, P0, n, w)[1], rel=1e-5)


# -- the hold --------------------------------------------------------------------------

@pytest.mark.parametrize("deg", [30.0, 60.0])
def test_the_hold_is_unchanged_by_the_flow_limit(deg):
    """Where the lines draw nothing from the charge circuit (a hold), the limited
    supply sits at P_charge and the equilibrium is the unlimited one."""
    a = an.operating_point(math.radians(deg), LIMITED)
    b = an.operating_point(math.radians(deg), UNLIMITED)
    charge = [dyn.charge_offset(0), dyn.charge_offset(1)]
    np.testing.assert_allclose(np.asarray(a.x)[charge], LIMITED.fluid.P_charge, rtol=1e-9)
    others = [i for i in range(dyn.N_STATES) if i not in charge]
    np.testing.assert_allclose(np.asarray(a.x)[others], np.asarray(b.x)[others],
                               rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.u, b.u, rtol=1e-9)
    rates = dyn.plant_rhs(0.0, np.asarray(a.x), a.u[0], a.u[1], 0.0, LIMITED.packed())
    assert np.all(np.abs(rates[charge]) < 1e-3)                 # Pa/s


def test_the_rest_state_has_the_charge_circuits_at_the_charge_pressure():
    x = erectctl.rest_state(LIMITED)
    assert x[dyn.charge_offset(0)] == x[dyn.charge_offset(1)] == LIMITED.fluid.P_charge
    dx = dyn.plant_rhs(0.0, x, 0.0, 0.0, 0.0, LIMITED.packed())
    assert abs(dx[dyn.charge_offset(0)]) < 1e-3                  # Pa/s


# -- closed-loop runs ------------------------------------------------------------------

@pytest.fixture(scope="module")
def case2():
    return erectctl.simulate("RISE-TAS", case=2, params=LIMITED)


def test_the_charge_flow_never_exceeds_the_pump(case2):
    delivered, pump, relief = _flows(case2, LIMITED)
    t = np.asarray(case2.t)
    q = LIMITED.charge.flow
    np.testing.assert_allclose(pump, q)
    # sustained flow (0.2 s averages): never above the pump's (8 % of the main pump's
    # largest flow; the unlimited source delivers 307 L/min in motion here)
    assert _moving_average(delivered, t, 0.2).max() <= 1.01 * q
    # instantaneous: only what the node's oil gives up beyond the pump, as its balance
    # says (V_c / beta_e times the pressure drop), and the relief never flows backwards
    _chambers, Pc = _pressures(case2)
    p = LIMITED.packed()
    X = np.asarray(case2.states)
    rates = np.array([dyn.plant_rhs(0.0, x[:dyn.N_STATES], u1, u2, 0.0, p)
                      for x, u1, u2 in zip(X, case2.signals["u1"], case2.signals["u2"])])
    decompress = -LIMITED.charge.volume / LIMITED.fluid.beta_e * rates[:, [dyn.charge_offset(0),
                                                                            dyn.charge_offset(1)]]
    np.testing.assert_allclose(delivered, pump - relief + decompress, rtol=1e-6,
                               atol=1e-9 * q)
    assert np.all(relief >= 0.0)
    assert delivered.max() < 1.1 * q                             # 83.5 L/min at most


def test_pressures_stay_positive_and_bounded(case2):
    """The low side is held up by the charge pump and, below the tank, by the
    anti-cavitation checks: no absolute pressure below P_min minus the drop at
    which a make-up check passes the main pump's whole flow (its suction cannot
    draw more; 45 kPa); no charge circuit far above P_charge (its relief)."""
    chambers, Pc = _pressures(case2)
    fl, pump = LIMITED.fluid, LIMITED.pump
    floor = fl.P_min - pump.D_p * pump.k_w * pump.u_max / 60.0 / fl.G_makeup
    assert floor > 0.0
    assert chambers.min() > floor and Pc.min() > floor
    assert Pc.max() < fl.P_charge + 0.1e6
    assert chambers.max() < fl.P_relief
    assert Pc.min() < 0.5 * fl.P_charge                           # the supply does saturate


@pytest.fixture(scope="module")
def case1_sizes():
    out = {"unlimited": erectctl.simulate("RISE-TAS", case=1, params=UNLIMITED)}
    for factor in (10, 20):
        params = LIMITED.replace(charge={"displacement": factor * LIMITED.charge.displacement})
        out[factor] = (params, erectctl.simulate("RISE-TAS", case=1, params=params))
    return out


def test_a_large_charge_pump_approaches_the_unlimited_supply(case1_sizes):
    """Measured: tracking M_e 0.016108 deg (unlimited), 0.015901 (x10: 810 L/min),
    0.016029 (x20); sync M_e 0.3420, 0.3365, 0.3399 mm; the lowest charge pressure
    0.952, 0.981 MPa; the charge flow's peak at the stage change 485 L/min in each."""
    ref = case1_sizes["unlimited"]
    gaps = []
    for factor in (10, 20):
        params, r = case1_sizes[factor]
        _chambers, Pc = _pressures(r)
        gaps.append((abs(r.tracking.Me / ref.tracking.Me - 1), abs(r.sync.Me / ref.sync.Me - 1),
                     params.fluid.P_charge - Pc.min()))
        delivered = _flows(r, params)[0]
        assert delivered.max() * LPM > 450.0                      # the stage change is fed
    (tr10, sy10, dp10), (tr20, sy20, dp20) = gaps
    assert tr20 < 0.01 and sy20 < 0.01 and dp20 < 0.025e6         # within 1 %, 25 kPa
    assert tr20 < tr10 and sy20 < sy10 and dp20 < dp10            # and approaching


def test_an_accumulator_feeds_the_stage_change_and_the_audit_closes():
    params = LIMITED.replace(charge={"acc_volume": 0.02})
    r = erectctl.simulate("RISE-TAS", case=1, params=params)
    delivered, pump, relief = _flows(r, params)
    t = np.asarray(r.t)
    q = params.charge.flow
    ch = params.charge
    held = hyd.accumulator_volume(params.fluid.P_charge, ch.acc_volume, ch.acc_precharge,
                                  ch.acc_exponent, 0.1 * params.fluid.eps_p)[0]
    assert held == pytest.approx(0.02 * (1 - 0.7 ** (1 / 1.4)), rel=0.05)   # ~4.4 L
    assert delivered.max() > 2.0 * q                              # 236 L/min at the change
    # what the lines got beyond the pump: no more than the oil the accumulator held
    # (plus the node's compressed oil, 1e-3 m^3 x 1 MPa / beta_e = 1.4 mL)
    beyond = np.trapezoid(np.maximum(delivered - q, 0.0), t, axis=0)
    assert np.all(beyond < held + ch.volume * params.fluid.P_charge / params.fluid.beta_e)
    b = an.power_balance(r, params)
    assert b.violations == {}
    assert b.residual < 0.01 and b.rate_residual < 1e-12
    assert b.work["charge_pump1"] > 0.0 and b.work["charge_relief1"] < 0.0
    assert np.ptp(b.storage["charge_circuit"]) > 0.0
