"""Closed-loop runs of the paper's comparison (erectctl.simulate, Section 4).

The eight full runs (four controllers, two cases) are made once per module by
the ``full_runs`` fixture and shared; the other tests use shortened horizons.
The assertions are the paper's physical claims and cross-checks between
independent computations:

* the loop is stable and ends in position (90 deg) for every controller;
* the tracking indexes rank RISE-NN-TAS < RISE-TAS < RFC-TAS < PID-CC;
* the thrust-allocation controllers synchronise better than PID-CC (what
  the model gives; see reports/paper_comparison.md, "Discussion");
* the allocation of Eq. 37 holds at every sample of a closed-loop run;
* (the two engines against the reference solution: tests/test_engines.py);
* the smoothed sign's width eps_sign is a regularisation, not a gain.
"""

import math

import numpy as np
import pytest

import erectctl
from erectctl import CONTROLLER_NAMES, Gains
from erectctl.simulation import fused
from erectctl.simulation.laws import loop_functions
from erectctl.controllers import controller_vector
from erectctl.controllers.paper import paper_controller
from erectctl.model.dynamics import OUTPUT_NAMES
from erectctl.simulation import RESULT_SIGNALS, OpenLoopEvents
from erectctl.controllers.trajectory import TrajectorySpec, build_trajectory

CASES = (1, 2)
TAS = ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS")
#: Measured on the energy-consistent circuit (reports/paper_comparison.md, docs/model.md
#: Section 9): RISE-NN-TAS loses the fast erection at the stage change.
DIVERGED = ("measured (reports/paper_comparison.md): on the charged circuit RISE-NN-TAS loses "
            "case 2 at the stage change (tracking M_e 8.7 deg, sync M_e 12.9 mm with the limited "
            "charge supply; 12.9 deg, 14 mm with the unlimited one): the pumps "
            "saturate at the area switch, which needs ~2.8x the flow of the paper's ideal "
            "valve, and the network's integral action (Gamma |h|^2 ~ 4800 1/s^2, no "
            "anti-windup) winds up to commands of 1e5 V; RISE-TAS with k2 raised to the same "
            "integral gain diverges identically, RISE-TAS with the paper's gains does not "
            "(the paper's law; our Gains(anti_windup='freeze') keeps the run, "
            "tests/test_antiwindup.py)")
CASE_2_DIVERGES = pytest.param(2, marks=pytest.mark.xfail(strict=True, reason=DIVERGED))
#: Half width of the window around the stage change [s] (as erectctl.reports).
WINDOW = 1.0


@pytest.fixture(scope="module")
def full_runs():
    """{(case, controller): SimulationResult} of the eight full runs (compiled engine)."""
    return {(case, name): erectctl.simulate(name, case)
            for case in CASES for name in CONTROLLER_NAMES}


def _stage_change(res, params):
    """First instant either first stage reaches its extended stop [s]."""
    ev = OpenLoopEvents.from_outputs(res.t, res.signals, params)
    return min(ev.stage_change_time)


# -- the full runs -------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("case, name", [
    (case, name) if (case, name) != (2, "RISE-NN-TAS") else pytest.param(
        case, name, marks=pytest.mark.xfail(strict=True, reason=DIVERGED))
    for case in CASES for name in CONTROLLER_NAMES])
def test_closed_loop_is_stable_and_ends_in_position(full_runs, case, name):
    res = full_runs[case, name]
    for signal in ("theta", "theta_dot", "u1", "u2", "P_Z1", "P_Z2", "sync_error"):
        assert np.all(np.isfinite(res.signals[signal])), signal
    final = res.t >= res.t_end + 1.0              # the last second of the hold
    assert abs(math.degrees(res.signals["theta"][-1]) - 90.0) < 0.1
    if name == "RFC-TAS":
        # RFC-TAS (k_r = beta = 0) is still moving slowly through the final hold
        # (reports/paper_comparison.md): bounded, not at rest.
        assert np.max(np.abs(np.degrees(res.signals["theta"][final]) - 90.0)) < 0.05
        assert np.max(np.abs(res.signals["theta_dot"][final])) < 5e-3   # [rad/s]
    else:
        assert np.max(np.abs(res.signals["theta_dot"][final])) < 1e-3   # [rad/s], at rest
    assert res.t[-1] >= res.t_end
    # bounded errors: well below a degree of tracking error for the model-based laws
    assert res.tracking.Me < (3.0 if name == "PID-CC" else 0.5)
    assert res.sync.Me < 5.0


@pytest.mark.slow
@pytest.mark.parametrize("case", [1, CASE_2_DIVERGES])
@pytest.mark.parametrize("metric", ["Me", "mu", "sigma"])
def test_tracking_ranks_rise_nn_rise_rfc_pid(full_runs, case, metric):
    values = [getattr(full_runs[case, name].tracking, metric) for name in CONTROLLER_NAMES]
    assert values == sorted(values), dict(zip(CONTROLLER_NAMES, values))
    assert len(set(values)) == len(values)


@pytest.mark.slow
@pytest.mark.parametrize("case", [1, CASE_2_DIVERGES])
def test_thrust_allocation_synchronises_better_than_pid_cc(full_runs, default_params, case):
    pid = full_runs[case, "PID-CC"].sync.Me
    assert full_runs[case, "RISE-TAS"].sync.Me < pid
    # RFC-TAS and RISE-NN-TAS: what the model gives (reports/paper_comparison.md,
    # "Discussion", gives the margins and where each M_e occurs).  RISE-NN-TAS's M_e
    # is set at the stage change, where its network's adaptation swings the thrust
    # and drives the pumps past +-10 V; away from it, it is well below PID-CC's.
    assert full_runs[case, "RFC-TAS"].sync.Me < pid
    res = full_runs[case, "RISE-NN-TAS"]
    assert res.sync.Me < pid
    away = np.abs(res.t - _stage_change(res, default_params)) > WINDOW
    assert np.max(np.abs(res.signals["sync_error"][away])) * 1e3 < 0.5 * pid


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("name", TAS)
def test_allocation_holds_at_every_sample(full_runs, default_params, case, name):
    """alpha3 l1 = alpha4 l2 and alpha3 + alpha4 = F_t along the run (nominal arms)."""
    res = full_runs[case, name]
    nominal = erectctl.nominal_parameters(default_params)
    traj = build_trajectory(TrajectorySpec.for_case(case, nominal))    # the planner's model
    cp = controller_vector(Gains(), nominal, use_network=name == "RISE-NN-TAS",
                           robust=name != "RFC-TAS", traj=traj)
    ctrl = paper_controller(name, Gains(), nominal, traj=traj)
    np.testing.assert_array_equal(ctrl.parameters, cp)
    p = fused.pack_closed_loop(default_params.packed(), ctrl, knots=traj.knots,
                               coeffs=traj.coeffs, theta0=erectctl.rest_state(default_params)[0],
                               theta_end=traj.spec.theta_end)
    series = loop_functions(ctrl).series(res.t, np.ascontiguousarray(res.states), p)
    cols = list(OUTPUT_NAMES) + list(fused.signal_names(ctrl))
    a3, a4, Ft = (series[:, cols.index(k)] for k in ("alpha3", "alpha4", "F_t"))
    np.testing.assert_allclose(Ft, res.signals["F_t"], rtol=1e-12)   # same loop
    l1, l2 = nominal.twist.l1, nominal.twist.l2
    scale = np.max(np.abs(Ft))
    np.testing.assert_allclose(a3 * l1, a4 * l2, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(a3 + a4, Ft, rtol=0, atol=1e-12 * scale)
    loaded = np.abs(Ft) > 1e-6 * scale
    assert np.all((np.abs(a3) > np.abs(a4))[loaded] == (l1 < l2))


@pytest.mark.slow
def test_to_pandas_has_every_signal(full_runs):
    res = full_runs[1, "RISE-NN-TAS"]
    df = res.to_pandas()
    assert set(RESULT_SIGNALS) <= set(df.columns)
    assert df.index.name == "time"
    assert len(df) == len(res.t)
    np.testing.assert_array_equal(df["tracking_error"].to_numpy(),
                                  df["theta"].to_numpy() - df["x1d"].to_numpy())


# -- shortened horizons ----------------------------------------------------------------

@pytest.fixture(scope="module")
def eps_runs():
    """Full case-1 runs of the RISE controllers at the default width of the smoothed
    sign(z2) and at half of it."""
    eps = Gains().eps_sign
    return {(name, e): erectctl.simulate(name, 1, gains=Gains(eps_sign=e))
            for name in ("RISE-TAS", "RISE-NN-TAS") for e in (eps, eps / 2)}


@pytest.mark.parametrize("name", ["RISE-TAS", "RISE-NN-TAS"])
def test_maxima_do_not_depend_on_eps_sign(eps_runs, name):
    """Halving the width changes M_e and sigma of both errors by a few per cent at most
    (measured at eps_sign = 1e-4 against 5e-5: <= 2.8 % for tracking, <= 1.2 % for sync;
    at 1e-3 against 5e-4 RISE-TAS's M_e moved 12 % and sat at a lift-off transient that
    the wide linear region of the smoothed sign creates and that is gone below 2.5e-4,
    docs/model.md Section 9)."""
    eps = Gains().eps_sign
    a, b = eps_runs[name, eps], eps_runs[name, eps / 2]
    assert b.tracking.Me == pytest.approx(a.tracking.Me, rel=0.05)
    assert b.tracking.sigma == pytest.approx(a.tracking.sigma, rel=0.05)
    assert b.sync.Me == pytest.approx(a.sync.Me, rel=0.05)
    assert b.sync.mu == pytest.approx(a.sync.mu, rel=0.05)


@pytest.mark.xfail(strict=True, reason=(
    "measured on full case-1 runs: halving eps_sign from 1e-4 to 5e-5 rad/s lowers the "
    "mean tracking error mu of RISE-TAS by 16 % (9.67e-5 -> 8.16e-5 deg) and of "
    "RISE-NN-TAS by 18 % (6.36e-5 -> 5.21e-5 deg), and it keeps falling at 2.5e-5: "
    "mu is set by the small steady errors, where beta tanh(z2/eps_sign) acts as a linear "
    "integral gain beta/eps_sign; M_e and sigma have converged"))
@pytest.mark.parametrize("name", ["RISE-TAS", "RISE-NN-TAS"])
def test_mean_tracking_error_does_not_depend_on_eps_sign(eps_runs, name):
    eps = Gains().eps_sign
    a, b = eps_runs[name, eps], eps_runs[name, eps / 2]
    assert b.tracking.mu == pytest.approx(a.tracking.mu, rel=0.05)


def test_results_convert_to_python_control_time_responses():
    res = erectctl.simulate("RISE-TAS", 1, t_final=1.0)
    tr = res.to_time_response()
    assert tr.output_labels == res.output_labels
    i = tr.output_labels.index("theta")
    np.testing.assert_array_equal(tr.outputs[i], res.signals["theta"])
    np.testing.assert_array_equal(tr.time, res.time)
    assert tr.states.shape == (len(res.state_names), res.t.size)
    assert tr.to_pandas().shape[0] == res.t.size
    ol = erectctl.simulation.simulate_open_loop(t_final=1.0, n_points=11, disturbance=False)
    tro = ol.to_time_response()
    np.testing.assert_array_equal(tro.outputs[OUTPUT_NAMES.index("theta")], ol.outputs["theta"])
    assert tro.state_labels == list(erectctl.STATE_NAMES)
