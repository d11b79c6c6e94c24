"""Tests of the reference erection trajectory (erectctl.controllers.trajectory).

They check the physics of the profile (rest-to-rest from 0 to pi/2, the four
caps, constant power, the paper's peak values, C^3 smoothness) and cross-check
the compiled evaluator, the vectorised call and the python-control block.
"""

import dataclasses
import math
import re
from types import SimpleNamespace

import control
import numpy as np
import pytest

from erectctl._jit import njit
from erectctl.blocks import trajectory
from erectctl.controllers.trajectory import (CASE_LIMITS, OUTPUTS, TrajectorySpec,
                                             build_trajectory, reference, reference_eval,
                                             trajectory_duration)
from erectctl.errors import ParameterError

CASES = [1, 2]
# Relative slack on the caps: rounding plus the septic interpolation of the
# constant-power arc (observed below 1e-12; the power tolerance is stated in
# docs/trajectory.md).
CAP_RTOL = 1e-9
POWER_RTOL = 1e-8


@pytest.fixture(scope="module", params=CASES)
def case(request):
    return request.param


@pytest.fixture(scope="module")
def traj(case):
    return build_trajectory(TrajectorySpec.for_case(case))


@pytest.fixture(scope="module")
def dense(traj):
    t = np.linspace(-1.0, traj.t_end + 1.0, 400_001)
    return t, traj(t)


def _piece_limits(traj):
    """Left and right limits of [x, x', x'', x'''] at every interior knot."""
    c, h = traj.coeffs, np.diff(traj.knots)
    k = np.arange(8)
    left = np.empty((len(h) - 1, 4))
    for d in range(4):
        fall = np.prod([k - i for i in range(d)], axis=0) if d else np.ones(8)
        powers = np.where(k >= d, h[:-1, None] ** np.clip(k - d, 0, None), 0.0)
        left[:, d] = (c[:-2] * fall * powers).sum(axis=1)
    right = c[1:-1, :4] * np.array([1.0, 1.0, 2.0, 6.0])
    return left, right


def test_durations_are_plausible_and_fast_case_is_faster():
    durations = {case: trajectory_duration(case) for case in CASES}
    print("trajectory durations [s]:", durations)
    assert 20.0 < durations[2] < durations[1] < 40.0


def test_rest_to_rest_from_zero_to_vertical(traj):
    np.testing.assert_array_equal(reference_eval(0.0, traj.knots, traj.coeffs), 0.0)
    np.testing.assert_array_equal(traj(np.array([-5.0, -1e-9])), 0.0)
    for t in (traj.t_end, traj.t_end + 1e-9, traj.t_end + 100.0):
        np.testing.assert_array_equal(traj(t), [math.pi / 2, 0.0, 0.0, 0.0])
    c, h = traj.coeffs[-2], traj.knots[-1] - traj.knots[-2]
    left = [np.polyval(np.polyder(c[::-1], d), h) for d in range(4)]
    np.testing.assert_allclose(left, [math.pi / 2, 0.0, 0.0, 0.0], rtol=0, atol=1e-12)


def test_caps_hold(traj, dense):
    spec = traj.spec
    _, (x, v, a, j) = dense
    assert v.max() <= spec.omega_max * (1 + CAP_RTOL)
    assert np.abs(a).max() <= spec.a_max * (1 + CAP_RTOL)
    assert np.abs(j).max() <= spec.j_max * (1 + CAP_RTOL)
    power = spec.gravity_moment(x) * v
    assert power.max() <= spec.P_max * (1 + POWER_RTOL)


def test_gravity_moment_stays_positive(traj):
    theta = np.linspace(0.0, traj.spec.theta_end, 1001)
    assert traj.spec.gravity_moment(theta).min() > 0.0


def test_peaks_are_the_papers_values(traj, dense):
    spec = traj.spec
    _, (_, v, a, j) = dense
    assert traj.reaches_omega_max
    assert v.max() == pytest.approx(spec.omega_max, rel=1e-9)
    assert traj.peak_speed == pytest.approx(spec.omega_max, rel=1e-12)
    assert a.max() == pytest.approx(spec.a_max, rel=1e-9)
    assert a.min() == pytest.approx(-spec.a_max, rel=1e-9)
    assert np.abs(j).max() == pytest.approx(spec.j_max, rel=1e-3)


def test_case_caps_are_the_papers(case):
    paper = {1: (0.094, 0.033), 2: (0.133, 0.045)}[case]
    spec = TrajectorySpec.for_case(case)
    assert (spec.omega_max, spec.a_max) == paper
    assert spec.P_max == CASE_LIMITS[case]["P_max"]


def test_power_phase_runs_at_constant_power(traj):
    (_, t0, t1), = [p for p in traj.phases if p[0] == "power"]
    t = np.linspace(t0, t1, 5001)
    np.testing.assert_allclose(traj.power(t), traj.spec.P_max, rtol=POWER_RTOL)
    assert t1 - t0 > 0.5 * traj.duration


def test_phases_cover_the_motion_in_order(traj):
    names = [p[0] for p in traj.phases]
    assert names == ["ramp", "power", "leave", "cruise", "brake"]
    starts = [p[1] for p in traj.phases]
    ends = [p[2] for p in traj.phases]
    assert starts[0] == 0.0 and ends[-1] == pytest.approx(traj.t_end, abs=1e-12)
    np.testing.assert_allclose(starts[1:], ends[:-1], atol=1e-12)


def test_monotone(dense):
    _, (x, v, _, _) = dense
    assert v.min() >= -1e-12
    assert np.diff(x).min() >= -1e-12


def test_c3_at_every_knot(traj):
    left, right = _piece_limits(traj)
    scale = np.array([1.0, traj.spec.omega_max, traj.spec.a_max, traj.spec.j_max])
    assert (np.abs(left - right) / scale).max() < 1e-9


def test_derivatives_are_consistent_by_finite_differences(traj):
    # Central differences err by h^2/6 x^(d+2) in smooth stretches and by at
    # most h/4 times a jump of x^(d+2) next to a knot: far below the bound.
    h = 1e-5
    t = np.linspace(-0.5, traj.t_end + 0.5, 20_001)
    lo, mid, hi = traj(t - h), traj(t), traj(t + h)
    scale = np.array([traj.spec.omega_max, traj.spec.a_max, traj.spec.j_max])
    for d in range(3):
        diff = (hi[d] - lo[d]) / (2 * h)
        assert np.abs(diff - mid[d + 1]).max() < 1e-4 * scale[d]


def test_no_jumps_across_knots_or_ends(traj):
    delta = 1e-9
    t = np.concatenate([traj.knots, [0.0, traj.t_end]])
    jump = np.abs(traj(t + delta) - traj(t - delta))
    scale = np.array([1.0, traj.spec.omega_max, traj.spec.a_max, traj.spec.j_max])
    assert (jump.max(axis=1) / scale).max() < 1e-6


def test_compiled_evaluator_matches_vectorised_call(traj):
    t = np.linspace(-1.0, traj.t_end + 1.0, 997)
    one_by_one = np.array([reference_eval(ti, traj.knots, traj.coeffs) for ti in t]).T
    np.testing.assert_array_equal(one_by_one, traj(t))


def test_evaluator_is_callable_from_compiled_code(traj):
    @njit
    def mean_speed(t_end, knots, coeffs):
        total = 0.0
        n = 1000
        for i in range(n):
            total += reference_eval(t_end * (i + 0.5) / n, knots, coeffs)[1]
        return total / n

    assert mean_speed(traj.t_end, traj.knots, traj.coeffs) * traj.t_end == pytest.approx(
        math.pi / 2, rel=1e-5)


def test_reference_matches_trajectory(case, traj):
    t = np.linspace(0.0, traj.t_end, 101)
    np.testing.assert_array_equal(reference(t, case=case), traj(t))
    assert reference(t).shape == (4, 101)


def test_block_outputs_equal_reference(case):
    block = trajectory(case=case)
    assert block.ninputs == 0 and block.nstates == 0
    assert [block.output_labels[i] for i in range(4)] == list(OUTPUTS)
    T = np.linspace(0.0, trajectory_duration(case), 301)
    for args in ((), (0,)):
        resp = control.input_output_response(block, T, *args)
        np.testing.assert_allclose(resp.outputs, reference(T, case=case), rtol=0,
                                   atol=1e-15)


def test_block_connects_by_signal_name():
    gain = 2.0
    follower = control.nlsys(None, lambda t, x, u, params: gain * u, inputs=["x1d", "dx1d"],
                             outputs=["y", "dy"], name="follower")
    system = control.interconnect([trajectory(case=1, name="traj"), follower], inplist=[],
                                  outlist=["follower.y", "follower.dy", "traj.x1d"],
                                  outputs=["y", "dy", "x1d"], check_unused=False)
    T = np.linspace(0.0, 35.0, 71)
    resp = control.input_output_response(system, T)
    expected = reference(T, case=1)
    np.testing.assert_allclose(resp.outputs[0], gain * expected[0], atol=1e-14)
    np.testing.assert_allclose(resp.outputs[1], gain * expected[1], atol=1e-14)
    np.testing.assert_allclose(resp.outputs[2], expected[0], atol=1e-14)


def test_heavier_load_erects_more_slowly():
    def params(m):
        return SimpleNamespace(load=SimpleNamespace(m=m, g=9.81, L8=4.4, beta2=-0.15))

    base = trajectory_duration(1, params(10_000.0))
    assert base == trajectory_duration(1)
    assert trajectory_duration(1, params(12_000.0)) > base
    assert trajectory_duration(1, params(8_000.0)) < base


def test_power_cap_can_keep_the_speed_below_omega_max():
    spec = dataclasses.replace(TrajectorySpec.for_case(2), j_max=0.05)
    traj = build_trajectory(spec)
    t = np.linspace(0.0, traj.t_end, 100_001)
    x, v = traj(t)[:2]
    assert not traj.reaches_omega_max
    assert v.max() == pytest.approx(traj.peak_speed, rel=1e-9)
    assert traj.peak_speed < spec.omega_max
    assert (spec.gravity_moment(x) * v).max() <= spec.P_max * (1 + POWER_RTOL)
    assert traj(traj.t_end)[0] == math.pi / 2


def test_without_active_power_cap_the_profile_is_an_s_curve():
    spec = dataclasses.replace(TrajectorySpec.for_case(1), P_max=1e9)
    traj = build_trajectory(spec)
    assert [p[0] for p in traj.phases] == ["ramp", "cruise", "brake"]
    v = traj(np.linspace(0.0, traj.t_end, 20_001))[1]
    assert v.max() == pytest.approx(spec.omega_max, rel=1e-9)
    assert traj.duration < trajectory_duration(1)


@pytest.mark.parametrize("case", [0, 3, "1", 1.5, True])
def test_unknown_case_is_rejected(case):
    with pytest.raises(ParameterError, match="trajectory.case"):
        TrajectorySpec.for_case(case)
    with pytest.raises(ParameterError, match="trajectory.case"):
        reference(0.0, case=case)


@pytest.mark.parametrize("name, value", [
    ("omega_max", -1.0), ("omega_max", 0.0), ("a_max", math.nan), ("j_max", math.inf),
    ("P_max", -18e3), ("m", 0.0), ("L8", math.nan), ("g", "9.81"), ("beta2", 0.1),
    ("beta2", -2.0), ("theta_end", 2.0),
])
def test_bad_spec_values_name_the_field(name, value):
    with pytest.raises(ParameterError, match=rf"trajectory\.{name} = ") as info:
        TrajectorySpec(**{name: value})
    # the allowed interval is stated, e.g. "(0, inf)" or "(-1.5708, 0.5)"
    assert re.search(r"\(-?[\d.e+-]+, (inf|-?[\d.e+-]+)[)\]]", str(info.value)), info.value


def test_bad_value_message_states_the_range():
    with pytest.raises(ParameterError) as info:
        TrajectorySpec(omega_max=-1.0)
    assert str(info.value) == "trajectory.omega_max = -1 rad/s is outside (0, inf) rad/s"


def test_caps_too_tight_for_the_power_arc_are_rejected():
    with pytest.raises(ParameterError, match="jerk cap"):
        build_trajectory(TrajectorySpec(j_max=1e-3 * CASE_LIMITS[1]["j_max"]))
