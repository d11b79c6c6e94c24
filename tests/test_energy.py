"""Power audit (erectctl.analysis.energy, model.dynamics.plant_powers / plant_storage_rates).

* pointwise: at random states and inputs the element powers sum to the rate of
  the stored energy (both circuits; the limited charge supply with and without
  an accumulator, and the unlimited idealisation);
* along every closed-loop run of both cases and all controllers on the default
  (charged) circuit, every passive element's power is <= 0 at every sample (to
  rounding), and E(t) - E(0) equals the integrated power to < 1 % of the pump
  work;
* the paper's ideal three-way valve of Eq. 15 (fluid.circuit = "ideal") fails
  the passivity check: the check can fail;
* the limited charge supply's run: the charge pumps supply work, their reliefs
  dissipate it, the charge circuits store and give back energy; with the
  unlimited idealisation the charge source does the work instead.
"""

import numpy as np
import pytest

import erectctl
from erectctl.analysis import power_balance
from erectctl.analysis.energy import NOT_PASSIVE, PASSIVE, plot_power_balance
from erectctl.model import dynamics as dyn
from erectctl.model import hydraulics as hyd
from erectctl.model.kinematics import cylinder_extension

CHARGED = erectctl.Parameters()
IDEAL = CHARGED.replace(fluid={"circuit": "ideal"})
UNLIMITED = CHARGED.replace(charge={"supply": "unlimited"})
ACCUMULATOR = CHARGED.replace(charge={"acc_volume": 0.02})


def _random_state(rng, params):
    x = erectctl.rest_state(params).copy()
    x[0] = rng.uniform(0.05, 1.5)
    x[1] = rng.normal(0, 0.1)
    x[2:6] = rng.normal(0, [1e-4, 1e-2, 1e-4, 1e-2])
    xp = cylinder_extension(x[0], params.mechanism.geometry)
    for k in range(2):
        o = dyn.cylinder_offset(k)
        x[o] = min(xp, params.cylinder.stroke1) + rng.normal(0, 2e-4)   # near a stop
        x[o + 1] = rng.normal(0, 0.1)
        x[o + 2] = rng.uniform(0.05e6, 22e6)
        x[o + 3] = rng.uniform(0.05e6, 22e6)
        x[o + 4:o + 8] = rng.uniform(0, 0.3, 4)
        if params.charge.supply == "limited":
            # across the accumulator's precharge (0.7 MPa) and its ramp
            x[dyn.charge_offset(k)] = rng.uniform(0.05e6, 1.5e6)
    return x


@pytest.mark.parametrize("params", [CHARGED, IDEAL, UNLIMITED, ACCUMULATOR],
                         ids=["charged", "ideal", "unlimited", "accumulator"])
def test_powers_sum_to_the_storage_rate(params):
    rng = np.random.default_rng(1)
    p = params.packed()
    for _ in range(200):
        x = _random_state(rng, params)
        u1, u2, d = rng.normal(0, 8, 2).tolist() + [rng.normal(0, 5e4)]
        pw = dyn.plant_powers(0.0, x, u1, u2, d, p)
        st = dyn.plant_storage_rates(x, dyn.plant_rhs(0.0, x, u1, u2, d, p), p)
        assert abs(pw.sum() - st.sum()) <= 1e-10 * np.abs(pw).sum()


def test_passive_elements_at_random_states():
    """Valves, leakage, friction and contact damping never deliver energy, at any state
    and input of the charged circuit; the ideal valve does at some of them."""
    rng = np.random.default_rng(2)
    idx = [dyn.POWER_NAMES.index(n) for n in PASSIVE if n not in NOT_PASSIVE]
    ideal = [dyn.POWER_NAMES.index(n) for n in NOT_PASSIVE]
    worst_ideal = 0.0
    for params in (CHARGED, IDEAL, ACCUMULATOR):
        p = params.packed()
        for _ in range(200):
            x = _random_state(rng, params)
            pw = dyn.plant_powers(0.0, x, *rng.normal(0, 8, 2), rng.normal(0, 5e4), p)
            assert np.all(pw[idx] <= 1e-9 * np.abs(pw).max())
            worst_ideal = max(worst_ideal, pw[ideal].max())
    assert worst_ideal > 0.0


def test_check_valve_flow_has_the_sign_of_its_drop():
    dp = np.linspace(-5e5, 5e5, 2001)
    q = np.array([hyd.check_valve_flow(1e6 + a, 1e6, 1e-8, 1e5) for a in dp])
    assert np.all(q * dp >= 0.0)
    assert q[-1] == pytest.approx(1e-8 * 5e5, rel=1e-4)     # open: G dP
    assert abs(q[0]) < 1e-4 * q[-1]     # shut against the back pressure (exp(-2 dP / width))


def test_circuit_presets():
    assert CHARGED.fluid.circuit == "charged" and CHARGED.fluid.replenish == 0.0
    assert IDEAL.fluid.replenish == 1.0 and IDEAL.fluid.G_charge == 0.0
    assert IDEAL.replace(fluid={"circuit": "charged"}).fluid == CHARGED.fluid
    with pytest.raises(erectctl.ParameterError, match="replenish"):
        CHARGED.replace(fluid={"replenish": 1.0})


@pytest.mark.parametrize("case", [1, 2])
@pytest.mark.parametrize("controller", ["RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC"])
def test_runs_are_passive_and_balanced(controller, case):
    r = erectctl.simulate(controller, case=case)
    b = power_balance(r, CHARGED)
    assert b.violations == {}                      # passive elements <= 0 at every sample
    assert b.residual < 0.01                       # E(t) - E(0) vs integrated power
    assert b.rate_residual < 1e-12                 # pointwise identity
    assert b.work["ideal_valve1"] == b.work["ideal_valve2"] == 0.0
    assert b.pump_work > 3e5                       # the pumps do the lifting


def test_the_ideal_valve_fails_the_passivity_check(tmp_path):
    r = erectctl.simulate("RISE-NN-TAS", case=1, params=IDEAL)
    b = power_balance(r, IDEAL)
    assert set(b.violations) == set(NOT_PASSIVE)   # only the Eq. 15 source
    assert not b.passive
    injected = sum(b.positive_work(n) for n in NOT_PASSIVE)
    assert injected > 5e4                          # ~70 kJ while the rod side is above charge
    assert b.residual < 0.01                       # the audit still closes
    fig = plot_power_balance(b, tmp_path / "flow.png", "ideal")
    assert (tmp_path / "flow.png").stat().st_size > 0 and fig.axes


def test_the_limited_supply_is_audited_element_by_element():
    """RISE-TAS, case 1: on the limited supply the charge pumps do the charge work
    ((h(P_c) - h(P_min)) Q_cp > 0), their reliefs dissipate part of it, the Eq. 15
    source is absent, and the charge circuits' stored energy moves; on the unlimited
    idealisation the stiff charge source does that work and no charge pump exists."""
    lim = power_balance(erectctl.simulate("RISE-TAS", case=1), CHARGED)
    unl = power_balance(erectctl.simulate("RISE-TAS", case=1, params=UNLIMITED), UNLIMITED)
    for b in (lim, unl):
        assert b.violations == {} and b.residual < 0.01 and b.rate_residual < 1e-12
    for k in (1, 2):
        assert lim.work[f"charge_pump{k}"] > 0.0 > lim.work[f"charge_relief{k}"]
        assert np.all(lim.powers[f"charge_relief{k}"] <= 0.0)
        assert lim.work[f"charge_supply{k}"] == 0.0
        assert unl.work[f"charge_pump{k}"] == unl.work[f"charge_relief{k}"] == 0.0
        assert unl.work[f"charge_supply{k}"] > 0.0
    assert np.ptp(lim.storage["charge_circuit"]) > 0.0
    assert np.all(unl.storage["charge_circuit"] == 0.0)
    # the charge pumps' work is bounded by what they can give at P_charge + the relief's
    # override: Q_cp h(P_c) over the run
    t = lim.t
    bound = 2 * CHARGED.charge.flow * hyd.oil_potential(CHARGED.fluid.P_charge + 0.1e6,
                                                        CHARGED.fluid.beta_e) * (t[-1] - t[0])
    assert lim.work["charge_pump1"] + lim.work["charge_pump2"] < bound
    # the supply saturates: the tank's anti-cavitation checks feed the lines
    assert lim.work["makeup1"] < 0.0 and unl.work["makeup1"] == 0.0
