"""The controller protocol (erectctl.controllers.protocol): one law, every engine.

A user's controller (examples/pi_cross_coupling.py, imported from its file as
a user would) runs on the python-control block path and on the compiled
engine and gives the same run; the paper's controllers go through the same
protocol; a controller is refused with a clear error when its definition is
wrong.
"""

import importlib.util
import sys

import control
import numpy as np
import pytest

import erectctl
from erectctl import Controller, ParameterError, njit
from erectctl.controllers.paper import RISE_TAS_OUTPUTS, paper_controller
from erectctl.controllers.rise import rise_law
from erectctl.model.sensors import MEASUREMENT_NAMES
from erectctl.simulation import fused
from erectctl.simulation.laws import loop_functions
from erectctl.simulation.closed_loop import closed_loop_problem
from helpers import REPO


def _user_module():
    path = REPO / "examples" / "pi_cross_coupling.py"
    spec = importlib.util.spec_from_file_location("user_pi_cc", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def user():
    return _user_module()


@njit
def _static_law(t, xc, ref, meas, cp, y, dxc):
    y[0] = cp[0] * (ref[0] - meas[0])
    y[1] = y[0]


# -- definition and validation -----------------------------------------------------

def test_named_parameters_pack_in_order(user):
    ctrl = user.pi_cross_coupling(kP=41.0, kI=79.0)
    assert ctrl.parameter_names == ("kP", "kI", "kC", "tau")
    np.testing.assert_array_equal(ctrl.parameters, [41.0, 79.0, 1.5, 2.6])
    assert ctrl.parameter("kI") == 79.0
    assert ctrl.replace(kC=2.0).parameter("kC") == 2.0
    assert ctrl.parameter("kC") == 1.5                       # frozen: replace copies
    with pytest.raises(ParameterError, match="no parameter"):
        ctrl.replace(kq=1.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(law=lambda *a: None), "numba-compiled"),
    (dict(measurements=("theta", "speed")), "unknown measurement"),
    (dict(outputs=("v1", "v2")), "must start with 'u1', 'u2'"),
    (dict(outputs=("u1", "u2", "theta")), r"'theta' \(.*measurement\) clash with signals"),
    (dict(states=("a", "a")), "duplicate"),
    (dict(states=("theta",)), "plant states"),
    (dict(states=("1x",)), "not a valid signal name"),
    (dict(parameters={"k": float("nan")}), "not finite"),
    (dict(parameters={"k": "fast"}), "real numbers"),
    (dict(states=("a",), x0=[0.0, 1.0]), "x0 must be 1"),
    (dict(name=""), "non-empty"),
])
def test_bad_definitions_are_refused(kwargs, match):
    base = dict(name="P", law=_static_law, parameters={"k": 10.0}, measurements=("theta",))
    base.update(kwargs)
    with pytest.raises(ParameterError, match=match):
        Controller(**base)


def test_measurements_are_what_the_machine_measures():
    assert MEASUREMENT_NAMES == ("theta", "theta_dot", "P_Z1", "P_F1", "P_Z2", "P_F2",
                                 "xp1", "xp2")


# -- the paper's controllers through the protocol ------------------------------------

def test_paper_law_is_the_composition_of_the_papers_laws():
    ctrl = paper_controller("RISE-TAS")
    assert ctrl.outputs == RISE_TAS_OUTPUTS
    rng = np.random.default_rng(3)
    ref = np.array([0.4, 0.05, 0.01, 0.0])
    meas = np.array([0.401, 0.049, 4.1e6, 1.0e6, 3.9e6, 1.0e6])
    xc = rng.normal(size=3) * [0.1, 0.0, 0.0]
    y, dxc = ctrl.evaluate(0.0, xc, ref, meas)
    out, drise = rise_law(xc, ref, meas, np.array(ctrl.parameters))
    np.testing.assert_array_equal(y[2:7], out)                 # F_t, F_t_dot, z1, z2, nn
    np.testing.assert_array_equal(dxc, drise)
    l1, l2 = ctrl.info["nominal"].twist.l1, ctrl.info["nominal"].twist.l2
    assert y[7] * l1 == pytest.approx(y[8] * l2, rel=1e-12)     # Eq. 37
    assert y[7] + y[8] == pytest.approx(y[2], rel=1e-12)


def test_block_and_fused_loop_give_the_same_derivative(user):
    """The python-control closed loop and the fused right-hand side at one state."""
    ctrl = user.pi_cross_coupling()
    sys = erectctl.closed_loop(ctrl, case=1)
    prob = closed_loop_problem(ctrl, case=1)
    rng = np.random.default_rng(7)
    x = prob.x0.copy()
    x[0] += 0.01
    x[-2:] = rng.normal(size=2) * 1e-3
    t = 3.0
    fused_dx = prob.functions.rhs(t, x, prob.p)
    xs = np.empty(sys.nstates)
    for i, name in enumerate(prob.names):
        label = f"plant_{name}" if i < len(erectctl.STATE_NAMES) else f"ctrl_{name}"
        xs[sys.state_index[label]] = x[i]
    block_dx = sys._rhs(t, xs, np.zeros(0))
    for i, name in enumerate(prob.names):
        label = f"plant_{name}" if i < len(erectctl.STATE_NAMES) else f"ctrl_{name}"
        assert block_dx[sys.state_index[label]] == pytest.approx(fused_dx[i], rel=1e-12,
                                                                 abs=1e-12), name


def test_block_signals_are_named(user):
    blk = erectctl.controller(user.pi_cross_coupling(), name="pi")
    assert blk.input_labels == ["x1d", "dx1d", "ddx1d", "dddx1d", "theta", "xp1", "xp2"]
    assert blk.output_labels == ["u1", "u2", "e", "e_sync"]
    assert blk.state_labels == ["int_e1", "int_e2"]
    assert list(blk.params) == ["pi"]
    with pytest.raises(ParameterError, match="carries its own parameters"):
        erectctl.controller(user.pi_cross_coupling(), gains=erectctl.Gains())


def test_static_controller_has_no_states():
    ctrl = Controller("P", _static_law, parameters={"k": 10.0}, measurements=("theta",))
    blk = erectctl.controller(ctrl)
    assert blk.nstates == 0
    resp = control.input_output_response(blk, [0.0, 1.0], np.tile([[0.5], [0], [0], [0],
                                                                   [0.2]], (1, 2)))
    np.testing.assert_allclose(resp.outputs[:2, 0], [3.0, 3.0])


# -- a user's controller on both engines -------------------------------------------

@pytest.mark.slow
def test_user_controller_runs_on_both_engines_and_they_agree(user):
    ctrl = user.pi_cross_coupling()
    fast = erectctl.simulate(ctrl, case=1)
    blocks = erectctl.simulate(ctrl, case=1, engine="control")
    assert fast.controller == blocks.controller == "PI-CC"
    for kind in ("tracking", "sync"):
        a, b = getattr(fast, kind), getattr(blocks, kind)
        assert a.Me == pytest.approx(b.Me, rel=0.01), kind
    gap = np.max(np.abs(fast.signals["tracking_error"] - blocks.signals["tracking_error"]))
    assert gap < 0.01 * np.max(np.abs(blocks.signals["tracking_error"]))
    assert set(ctrl.outputs) <= set(fast.signals)


def test_user_controller_is_linearized_at_a_hold(user):
    """A loop opened at u of a user's controller, its hold state found by least squares."""
    ctrl = user.pi_cross_coupling()
    G = erectctl.linearize(np.radians(30.0), controller=ctrl)
    assert G.ninputs == 2 and G.noutputs == 2
    assert G.nstates == len(erectctl.analysis.REDUCED_STATE_NAMES) + 2
    m = erectctl.margins(np.radians(30.0), ctrl)
    assert m["controller"] == "PI-CC"


def test_paper_controller_by_object_and_by_name_give_the_same_run():
    ctrl = paper_controller("RFC-TAS")
    a = erectctl.simulate(ctrl, case=2, t_final=2.0)
    b = erectctl.simulate("RFC-TAS", case=2, t_final=2.0)
    np.testing.assert_array_equal(a.signals["theta"], b.signals["theta"])


def test_fused_loop_reads_the_declared_measurements_in_order(user):
    ctrl = user.pi_cross_coupling()
    prob = closed_loop_problem(ctrl, case=1)
    fns = loop_functions(ctrl)
    assert fns is loop_functions(ctrl)            # compiled once per process
    x = prob.x0.copy()
    series = fns.series(np.array([1.0]), np.ascontiguousarray(x[None, :]), prob.p)
    cols = list(erectctl.OUTPUT_NAMES) + list(fused.signal_names(ctrl))
    e_sync = series[0, cols.index("e_sync")]
    assert e_sync == pytest.approx(series[0, cols.index("xp1")] - series[0, cols.index("xp2")],
                                   abs=1e-15)


# -- names and bounds a law must keep (issue 20, items 9 and 10) ---------------------

@njit
def _diagnostic_law(t, xc, ref, meas, cp, y, dxc):
    e = ref[0] - meas[0]
    y[0] = cp[0] * e + cp[1] * (ref[1] - meas[1])
    y[1] = y[0]
    y[2] = 57.29577951308232 * e                       # the error in degrees


@pytest.mark.parametrize("name, kind", [("twist", "plant output"), ("omega1", "plant state"),
                                        ("dx1d", "reference signal"), ("P_Z1", "measurement"),
                                        ("d", "loop input"),
                                        ("tracking_error", "derived run signal")])
def test_output_named_like_a_loop_signal_is_refused(name, kind):
    with pytest.raises(ParameterError, match=rf"'{name}' \(.*{kind}.*\) clash with signals"):
        Controller("PD", _diagnostic_law, parameters={"kp": 300.0, "kd": 60.0},
                   outputs=("u1", "u2", name))


@pytest.mark.parametrize("engine, t_final", [("compiled", 1.0), ("control", 0.05)])
def test_diagnostic_output_keeps_its_name_and_the_plant_its_signals(engine, t_final):
    ctrl = Controller("PD", _diagnostic_law, parameters={"kp": 300.0, "kd": 60.0},
                      outputs=("u1", "u2", "e_deg"))
    res = erectctl.simulate(ctrl, case=1, engine=engine, t_final=t_final)
    np.testing.assert_allclose(res.signals["e_deg"], -np.degrees(res.signals["tracking_error"]),
                               rtol=1e-9, atol=1e-12)
    assert np.ptp(res.signals["theta"]) > 0.0          # the plant's own angle, moving
    assert "twist" in res.signals and "e_deg" in res.signals


@njit
def _reads_cp8(t, xc, ref, meas, cp, y, dxc):
    y[0] = cp[0] * (ref[0] - meas[0]) + cp[8]
    y[1] = y[0]


@njit
def _reads_cp8_times_zero(t, xc, ref, meas, cp, y, dxc):
    y[0] = cp[0] * (ref[0] - meas[0]) + 0.0 * cp[8]    # NaN * 0 is still NaN
    y[1] = y[0]


@njit
def _reads_meas1(t, xc, ref, meas, cp, y, dxc):
    y[0] = cp[0] * (ref[0] - meas[0]) - 10.0 * meas[1]
    y[1] = y[0]


@njit
def _reads_xc0(t, xc, ref, meas, cp, y, dxc):
    y[0] = cp[0] * (ref[0] - meas[0]) + xc[0]
    y[1] = y[0]


@njit
def _reads_cp1_in_a_comparison(t, xc, ref, meas, cp, y, dxc):
    y[0] = cp[0] * (ref[0] - meas[0]) if cp[1] < 1.0 else 0.0
    y[1] = y[0]


@njit
def _writes_y2(t, xc, ref, meas, cp, y, dxc):
    y[0] = cp[0] * (ref[0] - meas[0])
    y[1] = y[0]
    y[2] = 1.0


@njit
def _leaves_y1(t, xc, ref, meas, cp, y, dxc):
    y[0] = cp[0] * (ref[0] - meas[0])


@pytest.mark.parametrize("law, match", [
    (_reads_cp8, r"reads past the end of cp \(its parameters: 1 declared\)"),
    (_reads_cp8_times_zero, "reads past the end of cp"),
    (_reads_cp1_in_a_comparison, "reads past the end of cp"),
    (_reads_meas1, r"reads past the end of meas \(its measurements: 1 declared\)"),
    (_reads_xc0, r"reads past the end of xc \(its states: 0 declared\)"),
    (_writes_y2, "writes past the end of y"),
    (_leaves_y1, "does not write u2"),
])
def test_law_reading_or_writing_past_what_it_declares_is_refused(law, match):
    with pytest.raises(ParameterError, match=match):
        Controller("P", law, parameters={"kp": 300.0}, measurements=("theta",))


def test_paper_controllers_and_the_example_read_only_what_they_declare(user):
    for kind in erectctl.CONTROLLER_NAMES:
        assert paper_controller(kind).law is not None
    assert paper_controller("RISE-TAS", allocation="adaptive").n_outputs == \
        len(RISE_TAS_OUTPUTS) + 1
    ctrl = user.pi_cross_coupling()
    assert ctrl.replace(kP=60.0).parameter("kP") == 60.0   # replace checks again, and passes
