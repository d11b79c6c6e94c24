"""Tests of the CVODE integrator (erectctl.simulation.cvode): accuracy against exact
solutions and scipy's Radau, stiff problems, dense output, failure flags and
recovery, the step budget, input validation, reuse and freeing of solvers, the
library lookup, right-hand sides built at run time, the numba-level primitives
of sampled-data loops (a zero-order-hold system against its exact
discretisation) and the on-disk cache."""

import math
import resource
import subprocess
import sys
import textwrap

import numba
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from erectctl._jit import njit
from erectctl.simulation import cvode as C
from erectctl.simulation.cvode import (cv_advance, cv_get_dky, cv_num_steps, cv_params,
                                       cv_reinit, cv_reuse_jacobian, cv_set_stop_time,
                                       cv_state, cv_time, sample_time)
from helpers import repo_env

JACS = C.JACOBIANS


# --------------------------------------------------------------------------
# right-hand sides
# --------------------------------------------------------------------------
@njit
def linear(t, x, p):
    """x' = A x with A = p reshaped to (n, n)."""
    n = x.shape[0]
    return p.reshape(n, n) @ x


@njit
def van_der_pol(t, x, p):
    """Van der Pol oscillator, mu = p[0] (MATLAB's vdp1000 for mu = 1000)."""
    return np.array([x[1], p[0] * (1.0 - x[0] ** 2) * x[1] - x[0]])


@njit
def robertson(t, y, p):
    """Robertson's chemical kinetics (Hairer & Wanner II, IV.1)."""
    return np.array([-0.04 * y[0] + 1e4 * y[1] * y[2],
                     0.04 * y[0] - 1e4 * y[1] * y[2] - 3e7 * y[1] ** 2,
                     3e7 * y[1] ** 2])


@njit
def forced_decay(t, x, p):
    """x' = -x + sin t: x = (x0 + 1/2) e^-t + (sin t - cos t) / 2."""
    return np.array([-x[0] + math.sin(t)])


@njit
def prothero_robinson(t, x, p):
    """x' = -lam (x - sin t) + cos t, lam = p[0]: x = sin t for x(0) = 0 (stiff)."""
    return np.array([-p[0] * (x[0] - math.sin(t)) + math.cos(t)])


@njit
def square(t, x, p):
    """x' = x^2, x(0) = 1: x = 1 / (1 - t), blows up at t = 1."""
    return x * x


@njit
def decay_nan_below_zero(t, x, p):
    """x' = -x, but NaN whenever a (trial) state goes negative."""
    if x[0] < 0.0:
        return np.full(1, np.nan)
    return -x


@njit
def nan_everywhere(t, x, p):
    return np.full(x.shape[0], np.nan)


@njit
def wrong_size(t, x, p):
    return np.zeros(x.shape[0] + 1)


@njit
def integer_result(t, x, p):
    return np.zeros(x.shape[0], dtype=np.int64)


@njit
def held_lti(t, x, p):
    """x' = A x + B u with A (n x n), B (n x m) and the held inputs u in p."""
    n = x.shape[0]
    m = (p.shape[0] - n * n) // (n + 1)
    A = p[:n * n].reshape(n, n)
    B = p[n * n:n * n + n * m].reshape(n, m)
    u = p[n * n + n * m:]
    return A @ x + B @ u


def forced_exact(t, x0=1.0):
    return (x0 + 0.5) * np.exp(-t) + (np.sin(t) - np.cos(t)) / 2.0


def scaled_error(x, ref, rtol, atol):
    """Max over all entries of |x - ref| / (atol + rtol*|ref|)."""
    return float(np.max(np.abs(x - ref) / (atol + rtol * np.abs(ref))))


# --------------------------------------------------------------------------
# accuracy
# --------------------------------------------------------------------------
@pytest.mark.parametrize("jac", JACS)
@pytest.mark.parametrize("tol", [1e-4, 1e-6, 1e-9])
def test_linear_system_matches_matrix_exponential(tol, jac):
    # oscillatory pair (-1 +- 2i), a fast mode (-10) and a slow one (-0.3)
    A = np.array([[-1.0, 2.0, 0.0, 0.0], [-2.0, -1.0, 0.0, 0.0],
                  [0.0, 0.0, -10.0, 1.0], [1.0, 0.0, 0.0, -0.3]])
    x0 = np.array([1.0, -0.5, 2.0, 0.3])
    t = np.linspace(0.0, 5.0, 26)
    exact = np.array([expm(A * tk) @ x0 for tk in t])
    res = C.integrate(linear, x0, A.ravel(), t, rtol=tol, atol=tol, jac=jac)
    assert res.success, res.message
    assert res.x.shape == (26, 4)
    np.testing.assert_array_equal(res.x[0], x0)
    # global error within a small multiple of the local tolerance
    # (measured: 2.8, 4.3, 12.0 at 1e-4, 1e-6, 1e-9)
    assert scaled_error(res.x, exact, tol, tol) < 25.0


@pytest.fixture(scope="module")
def vdp_reference():
    mu = 1000.0
    t = np.linspace(0.0, 3000.0, 31)

    def jac(tk, x):
        return np.array([[0.0, 1.0], [-2.0 * mu * x[0] * x[1] - 1.0, mu * (1.0 - x[0] ** 2)]])

    ref = solve_ivp(lambda tk, x: van_der_pol(tk, x, np.array([mu])), (0.0, 3000.0),
                    [2.0, 0.0], method="Radau", rtol=1e-9, atol=1e-9, jac=jac, t_eval=t)
    assert ref.success
    return t, ref.y.T


@pytest.mark.parametrize("jac", JACS)
def test_stiff_van_der_pol_against_radau(vdp_reference, jac):
    # mu = 1000 over [0, 3000]: two relaxation jumps, stiffness ratio ~1e6
    t, ref = vdp_reference
    res = C.integrate(van_der_pol, [2.0, 0.0], [1000.0], t, rtol=1e-7, atol=1e-7, jac=jac)
    assert res.success, res.message
    assert res.n_steps < 5000          # thousands, not millions (RK45 needs ~1e6)
    assert res.n_jacobians * 10 < res.n_steps      # one Jacobian serves many steps
    # y1 is O(1); the error is dominated by the phase of the jumps
    assert np.max(np.abs(res.x[:, 0] - ref[:, 0])) < 2e-4
    assert np.max(np.abs(res.x[:, 1] - ref[:, 1])) < 2e-5


@pytest.mark.parametrize("jac", JACS)
def test_robertson_against_radau(jac):
    t = np.concatenate([[0.0], np.logspace(-6, 11, 18)])
    atol = np.array([1e-8, 1e-12, 1e-8])
    ref = solve_ivp(lambda tk, y: robertson(tk, y, np.zeros(0)), (0.0, t[-1]), [1.0, 0.0, 0.0],
                    method="Radau", rtol=1e-11, atol=atol * 1e-4, t_eval=t)
    assert ref.success
    res = C.integrate(robertson, [1.0, 0.0, 0.0], np.zeros(0), t, rtol=1e-6, atol=atol,
                      typ=[1.0, 1e-5, 1.0], jac=jac)
    assert res.success, res.message
    assert res.n_steps < 2000          # hundreds for 17 decades of time
    assert scaled_error(res.x, ref.y.T, 1e-6, atol) < 10.0
    # the linear invariant y1 + y2 + y3 = 1 is kept to rounding
    np.testing.assert_allclose(res.x.sum(axis=1), 1.0, rtol=0.0, atol=1e-12)


def test_forced_linear_problem():
    t = np.linspace(0.0, 10.0, 21)
    res = C.integrate(forced_decay, [1.0], np.zeros(0), t, rtol=1e-8, atol=1e-10)
    assert res.success
    assert np.max(np.abs(res.x[:, 0] - forced_exact(t))) < 1e-6


@pytest.mark.parametrize("lam", [1e2, 1e6])
def test_stiff_prothero_robinson(lam):
    t = np.array([0.0, 10.0])
    res = C.integrate(prothero_robinson, [0.0], [lam], t, rtol=1e-6, atol=1e-9)
    assert res.success
    assert res.n_steps < 1000
    assert abs(res.x[-1, 0] - math.sin(10.0)) < 1e-6


def test_dense_output_between_steps():
    # output from CVODE's interpolating polynomial, not from stepping onto the grid
    t = np.linspace(0.0, 10.0, 2001)
    res = C.integrate(forced_decay, [1.0], np.zeros(0), t, rtol=1e-8, atol=1e-10)
    assert res.success
    assert res.n_steps < 1000                        # far fewer steps than grid points
    assert np.max(np.abs(res.x[:, 0] - forced_exact(t))) < 1e-6
    np.testing.assert_array_equal(res.t, t)


def test_large_initial_time():
    # at t ~ 1e9 the time resolution is ~1e-7 s
    A = np.array([[-1.0, 2.0], [-2.0, -1.0]])
    t0 = 1e9
    res = C.integrate(linear, [1.0, 0.0], A.ravel(), [t0, t0 + 1.0, t0 + 2.0], rtol=1e-6,
                      atol=1e-8)
    assert res.success, res.message
    exact = expm(A * 2.0) @ np.array([1.0, 0.0])
    assert np.max(np.abs(res.x[-1] - exact)) < 1e-4


def test_max_step_is_honoured():
    res = C.integrate(forced_decay, [1.0], np.zeros(0), [0.0, 10.0], rtol=1e-3, atol=1e-3,
                      max_step=0.1)
    assert res.success
    assert res.n_steps >= 100


def test_open_loop_plant_erection():
    # 10 s of open-loop erection (pump commands 4 V, disturbance 5e4 sin t):
    # stiff hydraulics, Hertz stops and relief valves, through a right-hand
    # side built at run time around the model's plant_rhs
    import erectctl
    from erectctl.model.dynamics import STATE_NAMES, plant_rhs
    from erectctl.simulation.tolerances import plant_atol

    @numba.njit
    def rhs(t, x, p):
        return plant_rhs(t, x, 4.0, 4.0, 5e4 * math.sin(t), p)

    p = erectctl.Parameters()._packed
    x0 = erectctl.rest_state()
    t = np.linspace(0.0, 10.0, 101)
    atol = plant_atol()
    res = C.integrate(rhs, x0, p, t, rtol=1e-6, atol=atol)
    assert res.success, res.message
    assert np.all(np.isfinite(res.x))
    assert res.n_steps < 20_000
    finer = C.integrate(rhs, x0, p, t, rtol=1e-8, atol=atol / 100.0)
    assert finer.success, finer.message
    scale = np.maximum(np.abs(finer.x).max(axis=0), 1e-3)
    deviation = np.abs(res.x - finer.x) / scale
    # the twist rates are excited only weakly here (|omega_dot| <= 2.1e-3 rad/s, at
    # the scale floor) by the charge circuit's valve switching; measured on the charged
    # circuit, their deviation is 1.1e-3 and 1.6e-3 of their scale at rtol 1e-6, and it
    # converges with the tolerance (2.4e-4 at 1e-7, 3.3e-5 at 1e-8 against 1e-10);
    # every other state stays within 1.4e-4
    twist_rates = [STATE_NAMES.index(n) for n in ("omega1_dot", "omega2_dot")]
    others = [k for k in range(len(STATE_NAMES)) if k not in twist_rates]
    assert np.max(deviation[:, others]) < 1e-3
    assert np.max(deviation[:, twist_rates]) < 3e-3
    middle = C.integrate(rhs, x0, p, t, rtol=1e-7, atol=atol / 10.0)
    closer = np.abs(middle.x - finer.x) / scale
    assert np.max(closer[:, twist_rates]) < 0.3 * np.max(deviation[:, twist_rates])
    slow = [k for k, name in enumerate(STATE_NAMES)
            if name == "theta" or name.startswith(("s1", "s2", "P_"))]
    assert np.max(deviation[:, slow]) < 1e-4


# --------------------------------------------------------------------------
# failures and recovery
# --------------------------------------------------------------------------
def test_blow_up_returns_failure_nan_rows_and_the_solver_recovers():
    t = np.array([0.0, 0.5, 0.9, 2.0])
    res = C.integrate(square, [1.0], np.zeros(0), t, rtol=1e-6, atol=1e-8)
    assert not res.success
    assert res.status in (-3, -4)      # error test or Newton failures at |h| = hmin
    assert res.message == C.STATUS_MESSAGES[res.status]
    np.testing.assert_allclose(res.x[:3, 0], 1.0 / (1.0 - t[:3]), rtol=1e-3)
    assert np.all(np.isnan(res.x[3]))
    # the same (pooled) solver runs a good problem afterwards
    ok = C.integrate(square, [0.1], np.zeros(0), np.linspace(0.0, 1.0, 5), rtol=1e-8,
                     atol=1e-12)
    assert ok.success
    assert ok.x[-1, 0] == pytest.approx(0.1 / 0.9, rel=1e-6)


def test_step_budget():
    res = C.integrate(square, [1.0], np.zeros(0), [0.0, 2.0], max_steps=50)
    assert res.status == C.CV_TOO_MUCH_WORK and not res.success
    assert res.n_steps == 50
    # the budget holds for the whole grid, not per output interval
    many = C.integrate(van_der_pol, [2.0, 0.0], [1000.0], np.linspace(0.0, 3000.0, 301),
                       max_steps=200)
    assert many.status == C.CV_TOO_MUCH_WORK
    assert many.n_steps <= 200
    assert np.isnan(many.x[-1]).all() and np.isfinite(many.x[1]).all()


def test_nonfinite_trial_states_are_retried_and_recovered():
    # the huge first step drives trial states negative, where rhs is NaN
    t = np.array([0.0, 1.0, 4.0])
    res = C.integrate(decay_nan_below_zero, [1.0], np.zeros(0), t, rtol=1e-7, atol=1e-10,
                      first_step=4.0)
    assert res.success, res.message
    assert res.stats["n_nonfinite"] >= 1
    np.testing.assert_allclose(res.x[:, 0], np.exp(-t), rtol=1e-5)


def test_nonfinite_initial_derivative():
    res = C.integrate(nan_everywhere, [1.0, 2.0], np.zeros(0), [0.0, 1.0])
    assert res.status == -9            # CV_FIRST_RHSFUNC_ERR
    assert res.message.startswith("CV_FIRST_RHSFUNC_ERR")
    assert np.all(np.isnan(res.x[1]))


_QUIET_SCRIPT = textwrap.dedent("""
    import numpy as np
    from erectctl._jit import njit
    from erectctl.simulation import cvode as C

    @njit
    def square(t, x, p):
        return x * x

    @njit
    def nan_everywhere(t, x, p):
        return np.full(x.shape[0], np.nan)

    a = C.integrate(square, [1.0], np.zeros(0), [0.0, 2.0])
    b = C.integrate(nan_everywhere, [1.0], np.zeros(0), [0.0, 1.0])
    c = C.integrate(square, [1.0], np.zeros(0), [0.0, 2.0], max_steps=10)
    print(a.status, b.status, c.status)
""")


def test_failures_print_nothing(tmp_path):
    # SUNDIALS' error handlers are cleared: failures are flags, not output
    script = tmp_path / "quiet.py"
    script.write_text(_QUIET_SCRIPT)
    out = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=repo_env(),
                         capture_output=True, text=True, timeout=600, check=True)
    assert out.stderr == ""
    assert out.stdout.split() in (["-4", "-9", "-1"], ["-3", "-9", "-1"])


# --------------------------------------------------------------------------
# inputs and results
# --------------------------------------------------------------------------
def test_single_output_time_returns_initial_state():
    res = C.integrate(forced_decay, [3.0], np.zeros(0), [1.5])
    assert res.success and res.x.shape == (1, 1) and res.x[0, 0] == 3.0


GOOD = dict(x0=[1.0], p=np.zeros(0), t_out=[0.0, 1.0])


@pytest.mark.parametrize("kwargs, match", [
    (dict(x0=[[1.0]]), "x0"),
    (dict(x0=[]), "x0"),
    (dict(x0=[np.nan]), "x0"),
    (dict(p=[[1.0]]), "p must be a 1-D"),
    (dict(p=[np.inf]), "p must be finite"),
    (dict(t_out=[0.0, 1.0, 1.0]), "strictly increasing"),
    (dict(t_out=[1.0, 0.0]), "strictly increasing"),
    (dict(t_out=[0.0, np.nan]), "t_out must be finite"),
    (dict(t_out=[]), "t_out"),
    (dict(rtol=0.0), "rtol"),
    (dict(rtol=1e-17), "rtol"),
    (dict(rtol=1.0), "rtol"),
    (dict(rtol=[1e-6]), "rtol must be a scalar"),
    (dict(atol=-1.0), "atol"),
    (dict(atol=[1e-8, 1e-8]), "atol"),
    (dict(atol="small"), "atol"),
    (dict(typ=0.0), "typ"),
    (dict(max_step=0.0), "max_step"),
    (dict(max_step=np.nan), "max_step"),
    (dict(max_steps=0), "max_steps"),
    (dict(max_steps=2.5), "max_steps"),
    (dict(first_step=-1.0), "first_step"),
    (dict(first_step=np.inf), "first_step"),
    (dict(jac="exact"), "jac"),
])
def test_invalid_inputs_raise_value_error(kwargs, match):
    args = {**GOOD, **kwargs}
    with pytest.raises(ValueError, match=match):
        C.integrate(forced_decay, **args)


def test_bad_right_hand_sides():
    with pytest.raises(TypeError, match="jitted"):
        C.integrate(lambda t, x, p: -x, [1.0], np.zeros(0), [0.0, 1.0])
    with pytest.raises(ValueError, match="shape"):
        C.integrate(wrong_size, [1.0, 2.0], np.zeros(0), [0.0, 1.0])
    with pytest.raises(TypeError, match="float64"):
        C.integrate(integer_result, [1.0], np.zeros(0), [0.0, 1.0])


def test_result_fields_and_statistics():
    res = C.integrate(forced_decay, [1.0], np.zeros(0), [0.0, 1.0])
    assert res.status == 0 and res.success and res.message.startswith("CV_SUCCESS")
    assert tuple(res.stats) == C.STATS_FIELDS
    assert res.n_rhs == res.stats["n_rhs"] > res.stats["n_rhs_jac"] >= res.n_jacobians > 0
    assert res.n_steps > 0 and res.stats["n_nl_iters"] >= res.n_steps


def test_solver_reuse_gives_identical_results_and_close():
    t = np.linspace(0.0, 3000.0, 31)
    with C.CvodeSolver(van_der_pol, 2) as s:
        a = s.solve([2.0, 0.0], [1000.0], t, rtol=1e-6, atol=1e-8)
        b = s.solve([2.0, 0.0], [1000.0], t, rtol=1e-6, atol=1e-8)
    assert a.success and b.success
    np.testing.assert_array_equal(a.x, b.x)          # ReInit restores the same start
    assert a.stats == b.stats                        # and the counters
    assert s.closed
    with pytest.raises(C.CvodeError, match="closed"):
        s.solve([2.0, 0.0], [1000.0], t)
    with pytest.raises(C.CvodeError, match="closed"):
        s.handle
    s.close()                                        # idempotent
    with pytest.raises(ValueError, match="jac"):
        C.CvodeSolver(van_der_pol, 2, jac="exact")
    with pytest.raises(ValueError, match="max_order"):
        C.CvodeSolver(van_der_pol, 2, max_order=6)


def test_no_leak_over_many_solvers_and_runs():
    t = np.linspace(0.0, 1.0, 11)
    A = -np.eye(30).ravel()
    x0 = np.ones(30)
    for _ in range(100):                               # warm up the allocator
        with C.CvodeSolver(linear, 30) as s:
            s.solve(x0, A, t)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    for _ in range(2000):
        s = C.CvodeSolver(linear, 30)
        s.solve(x0, A, t)
        del s                                          # the finalizer frees the C objects
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    assert rss1 - rss0 < 5_000                         # kB (one solver of n = 30: ~40 kB)


# --------------------------------------------------------------------------
# right-hand sides built at run time
# --------------------------------------------------------------------------
def _decay_closure(rate):
    @numba.njit
    def rhs(t, x, p):
        return -rate * x
    return rhs


def test_closures_built_at_run_time_and_their_memoised_cfuncs():
    fast, slow = _decay_closure(3.0), _decay_closure(0.5)
    t = np.linspace(0.0, 1.0, 3)
    a = C.integrate(fast, [1.0], np.zeros(0), t, rtol=1e-9, atol=1e-12)
    b = C.integrate(slow, [1.0], np.zeros(0), t, rtol=1e-9, atol=1e-12)
    assert a.x[-1, 0] == pytest.approx(math.exp(-3.0), rel=1e-6)
    assert b.x[-1, 0] == pytest.approx(math.exp(-0.5), rel=1e-6)
    assert C.rhs_cfunc(fast) is C.rhs_cfunc(fast)          # memoised per dispatcher
    assert C.rhs_cfunc(fast) is not C.rhs_cfunc(slow)
    assert C.rhs_cfunc(fast).address != C.rhs_cfunc(slow).address
    with pytest.raises(TypeError, match="jitted"):
        C.rhs_cfunc(lambda t, x, p: x)


# --------------------------------------------------------------------------
# the libraries
# --------------------------------------------------------------------------
def test_sundials_7_with_double_precision():
    assert C.sundials_version()[0] == C.SUNDIALS_MAJOR == 7
    assert C.fn_table().shape == (len(C.FN_NAMES),) and np.all(C.fn_table() != 0)


def test_libraries_through_scikit_sundaes_extension():
    # the fallback when the wheel's library folder is not found
    import glob
    import os
    from erectctl.simulation import sundials
    pkg = sundials._sksundae_dir()
    ext = glob.glob(os.path.join(pkg, "_cy_cvode*.so"))
    lib = sundials._open(ext[:1], ext[0])
    assert lib.version == C.sundials_version()


_LIBDIR_SCRIPT = textwrap.dedent("""
    import numpy as np
    from erectctl._jit import njit
    from erectctl.simulation import cvode as C
    from erectctl.simulation import sundials

    @njit
    def decay(t, x, p):
        return -x

    try:
        res = C.integrate(decay, [1.0], np.zeros(0), [0.0, 1.0])
        print("ok", res.success, sundials.load().origin)
    except C.CvodeError as exc:
        print("error", exc)
""")


def test_library_folder_override(tmp_path):
    script = tmp_path / "libdir.py"
    script.write_text(_LIBDIR_SCRIPT)
    wheel = C.library_dir()
    runs = {}
    for name, folder in (("wheel", wheel), ("empty", str(tmp_path))):
        env = repo_env()
        env[C.LIBDIR_ENV] = folder
        out = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env,
                             capture_output=True, text=True, timeout=600, check=True)
        runs[name] = out.stdout.strip()
    assert runs["wheel"] == f"ok True {C.LIBDIR_ENV}={wheel}"
    # an override that does not hold the libraries fails loudly, no fallback
    assert runs["empty"].startswith(f"error {C.LIBDIR_ENV}={tmp_path}: libsundials_core")


# --------------------------------------------------------------------------
# numba-level primitives: a sampled-data loop
# --------------------------------------------------------------------------
@njit
def zoh_loop(h, t0, period, n_samples, K, slot, reuse, X, times):
    """State feedback u_k = -K x(t_k), held on [t_k, t_(k+1)), segment by segment."""
    y = cv_state(h)
    p = cv_params(h)
    n = y.shape[0]
    for i in range(n):
        X[0, i] = y[i]
    times[0] = t0
    flag = 0
    for k in range(n_samples):
        u = 0.0
        for i in range(n):
            u -= K[i] * y[i]
        p[slot] = u                                  # the held input of this segment
        if k > 0:
            cv_reinit(h, sample_time(t0, period, k))   # f jumps at t_k: restart there
            if reuse:
                cv_reuse_jacobian(h)
        t1 = sample_time(t0, period, k + 1)
        cv_set_stop_time(h, t1)
        flag = cv_advance(h, t1)
        if flag < 0:
            return flag
        times[k + 1] = cv_time(h)
        for i in range(n):
            X[k + 1, i] = y[i]
    return flag                                      # CV_TSTOP_RETURN: t1 reached exactly


def _zoh_problem():
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])         # lightly damped oscillator
    B = np.array([[0.0], [1.0]])
    K = np.array([2.0, 1.5])
    period, n_samples, t0 = 0.05, 120, 0.3
    p, slot = C.with_held_inputs(np.concatenate([A.ravel(), B.ravel()]), [0.0])
    # exact discretisation: expm of [[A, B], [0, 0]] T
    M = np.zeros((3, 3))
    M[:2, :2], M[:2, 2:] = A, B
    E = expm(M * period)
    Ad, Bd = E[:2, :2], E[:2, 2:]
    x = np.array([1.0, 0.0])
    exact = [x]
    for _ in range(n_samples):
        x = Ad @ x + Bd @ (-K @ x)[None]
        exact.append(x)
    return A, B, K, period, n_samples, t0, p, slot, np.array(exact)


@pytest.mark.parametrize("jac, reuse", [("dq", False), ("fd", False), ("fd", True)])
def test_zero_order_hold_matches_exact_discretisation(jac, reuse):
    A, B, K, period, n_samples, t0, p, slot, exact = _zoh_problem()
    X = np.full((n_samples + 1, 2), np.nan)
    times = np.zeros(n_samples + 1)
    with C.CvodeSolver(held_lti, 2, jac=jac) as s:
        s.start(t0, exact[0], p, rtol=1e-10, atol=1e-12)
        assert s.p is not p and np.array_equal(s.p, p)     # the solver's own copy
        flag = zoh_loop(s.handle, t0, period, n_samples, K, slot, reuse, X, times)
        stats = s.stats()
        assert s.p[slot] == pytest.approx(-K @ exact[-2], abs=1e-8)   # the last held input
    assert flag == C.CV_TSTOP_RETURN
    np.testing.assert_allclose(X, exact, rtol=0.0, atol=1e-8)
    # exact sample instants: t0 + k T from the integer k, hit exactly
    np.testing.assert_array_equal(times, t0 + np.arange(n_samples + 1) * period)
    # statistics add up over the restarts
    assert stats["n_reinit"] == n_samples - 1
    assert stats["n_steps"] > 2 * n_samples
    if reuse:
        # one Jacobian formed, handed back after every restart
        assert stats["n_jac_reused"] == n_samples - 1
        assert stats["n_jac"] < 5
    else:
        assert stats["n_jac_reused"] == 0
        assert stats["n_jac"] >= n_samples           # a restart forms a new one


@njit
def dky_at_end(h, t_end, out0, out1):
    cv_set_stop_time(h, t_end)
    flag = cv_advance(h, t_end)
    f0 = cv_get_dky(h, cv_time(h), 0, out0)
    f1 = cv_get_dky(h, cv_time(h), 1, out1)
    bad = cv_get_dky(h, cv_time(h) + 1.0, 0, out0)   # outside the last step
    return flag, f0, f1, bad, cv_num_steps(h)


def test_interpolant_derivatives_and_step_count():
    A = np.array([[-1.0, 2.0], [-2.0, -1.0]])
    x0 = np.array([1.0, 0.0])
    y0, y1 = np.zeros(2), np.zeros(2)
    with C.CvodeSolver(linear, 2) as s:
        s.start(0.0, x0, A.ravel(), rtol=1e-10, atol=1e-12)
        flag, f0, f1, bad, steps = dky_at_end(s.handle, 1.5, y0, y1)
        assert steps == s.stats()["n_steps"] > 0
    assert (flag, f0, f1, bad) == (C.CV_TSTOP_RETURN, 0, 0, -25)    # -25: CV_BAD_T
    exact = expm(A * 1.5) @ x0
    np.testing.assert_allclose(y0, exact, atol=1e-9)
    np.testing.assert_allclose(y1, A @ exact, atol=1e-6)


def test_sample_time_is_computed_from_the_integer():
    k = np.arange(40_000)
    t = np.array([sample_time(0.25, 1e-3, int(i)) for i in k[::997]])
    np.testing.assert_array_equal(t, 0.25 + k[::997] * 1e-3)
    summed = 0.25
    for _ in range(39_883):
        summed += 1e-3
    assert summed != sample_time(0.25, 1e-3, 39_883)         # accumulating drifts


# --------------------------------------------------------------------------
# numba on-disk cache
# --------------------------------------------------------------------------
_CACHE_MODULE = textwrap.dedent("""
    import json, os, sys
    import numpy as np
    from erectctl._jit import njit
    from erectctl.simulation import cvode as C
    from erectctl.simulation.cvode import cv_advance, cv_params, cv_reinit, cv_set_stop_time

    @njit
    def decay(t, x, p):
        return -p[0] * x

    @njit
    def segments(h, period, n):
        # a user's sampled-data loop built on the primitives: cacheable
        for k in range(n):
            t1 = (k + 1) * period
            cv_set_stop_time(h, t1)
            flag = cv_advance(h, t1)
            if flag < 0:
                return flag
            cv_params(h)[0] = 1.0 + k
            cv_reinit(h, t1)
        return 0

    s = C.CvodeSolver(decay, 1)
    s.start(0.0, [1.0], [1.0])
    assert segments(s.handle, 0.1, 5) == 0
    assert C.integrate(decay, [1.0], [1.0], [0.0, 1.0]).success
    cache = os.environ["NUMBA_CACHE_DIR"]
    files = sum(len(f) for _r, _d, f in os.walk(cache))
    print(json.dumps({"segments": [sum(segments.stats.cache_hits.values()),
                                   sum(segments.stats.cache_misses.values())],
                      "march": [sum(C.march.stats.cache_hits.values()),
                                sum(C.march.stats.cache_misses.values())],
                      "files": files}))
""")


def test_loops_on_the_primitives_are_loaded_from_the_cache(tmp_path):
    import json
    script = tmp_path / "user_loop.py"
    script.write_text(_CACHE_MODULE)
    env = repo_env(cache_dir=tmp_path / "cache")
    runs = []
    for _ in range(2):
        out = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env,
                             capture_output=True, text=True, timeout=600, check=True)
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    first, second = runs
    assert first["segments"] == [0, 1] and first["march"] == [0, 1]
    assert second["segments"] == [1, 0] and second["march"] == [1, 0]
    assert second["files"] == first["files"]          # the cache does not grow
