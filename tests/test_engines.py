"""The compiled engine and the python-control block path give the same results.

Both run the same equation functions; they differ in how the loop is wired
(one fused numba right-hand side against control.interconnect of the named
blocks) and in the integrator (SUNDIALS CVODE against scipy's LSODA), so
agreement to the solvers' tolerance checks the wiring of both paths.  The
control path is slow, so the horizon is shortened to 3 s (start-up from the
stops, lift-off and the first acceleration of the reference); the full
comparison is in benchmarks/bench_engines.py.
"""

import numpy as np
import pytest

import erectctl

HORIZON = 3.0


@pytest.mark.parametrize("case", [1, 2])
@pytest.mark.parametrize("kind", erectctl.CONTROLLER_NAMES)
def test_engines_agree(kind, case):
    fast = erectctl.simulate(kind, case, engine="compiled", t_final=HORIZON)
    slow = erectctl.simulate(kind, case, engine="control", t_final=HORIZON)
    assert type(fast) is type(slow)
    np.testing.assert_array_equal(fast.t, slow.t)
    for name, metric in (("tracking_error", "tracking"), ("sync_error", "sync")):
        a, b = fast.signals[name], slow.signals[name]
        scale = np.max(np.abs(b))
        assert np.max(np.abs(a - b)) < 0.01 * scale, name
        ma, mb = getattr(fast, metric), getattr(slow, metric)
        for field in ("Me", "mu", "sigma"):
            assert getattr(ma, field) == pytest.approx(getattr(mb, field), rel=0.02), field


@pytest.fixture(scope="module")
def radau_reference():
    """RISE-TAS case 1's fused loop over 1 s and scipy's Radau solution of it (rtol 1e-8),
    computed once for both Jacobians of the CVODE test."""
    from scipy.integrate import solve_ivp

    from erectctl.simulation import closed_loop_problem
    from erectctl.simulation.tolerances import loop_atol
    prob = closed_loop_problem("RISE-TAS", 1)
    rhs, p = prob.functions.rhs, prob.p
    t = np.arange(0.0, 1.0 + 1e-9, 5e-3)
    atol = loop_atol(prob.controller)
    ref = solve_ivp(lambda tt, x: rhs(tt, x, p), (0.0, t[-1]), prob.x0, method="Radau",
                    t_eval=t, rtol=1e-8, atol=atol / 100.0)
    assert ref.success
    return prob, t, atol, ref


@pytest.mark.parametrize("jac", ["dq", "fd"])
def test_cvode_on_the_fused_loop_agrees_with_scipy_radau(jac, radau_reference):
    """CVODE (both Jacobians) and scipy's Radau integrate the fused system alike."""
    from erectctl.simulation.cvode import integrate
    from erectctl.simulation.tolerances import typ_for
    from erectctl.model.dynamics import N_STATES
    prob, t, atol, ref = radau_reference
    res = integrate(prob.functions.rhs, prob.x0, prob.p, t, rtol=1e-6, atol=atol, jac=jac,
                    typ=typ_for(prob.names))
    assert res.success, res.message
    for i in (0, 1, N_STATES):                  # theta, theta_dot, RISE integral
        scale = np.max(np.abs(ref.y[i]))
        assert np.max(np.abs(res.x[:, i] - ref.y[i])) < 1e-3 * scale, i


@pytest.mark.parametrize("solver", ["bdf", "dopri5", "rodas4"])
def test_retired_compiled_methods_are_a_clear_error(solver):
    with pytest.raises(erectctl.ParameterError, match="retired.*cvode"):
        erectctl.simulate("RISE-TAS", 1, t_final=0.1, solver=solver)


def test_cvode_is_the_compiled_engine():
    a = erectctl.simulate("RISE-TAS", 1, t_final=0.2)
    b = erectctl.simulate("RISE-TAS", 1, t_final=0.2, solver="cvode")
    np.testing.assert_array_equal(a.signals["tracking_error"], b.signals["tracking_error"])
    assert a.n_rhs == b.n_rhs > 0


def test_unknown_engine_is_a_clear_error():
    with pytest.raises(erectctl.ParameterError, match="engine"):
        erectctl.simulate("RISE-TAS", 1, engine="fortran")


@pytest.mark.parametrize("kwargs, match", [
    (dict(solver="LSODA"), "compiled engine"),
    (dict(case=3), "case"),
])
def test_bad_compiled_run_is_refused_before_any_work(kwargs, match, monkeypatch):
    from erectctl.simulation import closed_loop
    started = []
    monkeypatch.setattr(closed_loop, "integrate", lambda *a, **k: started.append(a))
    args = dict(controller="RISE-TAS", case=1) | kwargs
    with pytest.raises(erectctl.ParameterError, match=match):
        erectctl.simulate(**args)
    assert started == []        # no integration for a run that cannot start


_CACHE_SCRIPT = """
import json, sys, erectctl
res = erectctl.simulate("RISE-NN-TAS", 1, t_final=0.05)
assert res.engine == "compiled"
hits, misses = {}, {}
for modname, m in list(sys.modules.items()):
    if not modname.startswith("erectctl."):
        continue
    mod = modname[len("erectctl."):]
    for name, obj in vars(m).items():
        stats = getattr(getattr(obj, "stats", None), "cache_hits", None)
        if stats is not None and getattr(obj, "py_func", None) is not None:
            hits[mod + "." + name] = sum(obj.stats.cache_hits.values())
            misses[mod + "." + name] = sum(obj.stats.cache_misses.values())
# the cfunc CVODE calls (rhs_rise_tas is linked into it, never loaded alone)
from erectctl.simulation import cvode, laws
cf = cvode.rhs_cfunc(laws.rhs_rise_tas)
hits["simulation.cvode.rhs_cfunc(rhs_rise_tas)"] = cf.cache_hits
misses["simulation.cvode.rhs_cfunc(rhs_rise_tas)"] = int(cf.cache_hits == 0)
print(json.dumps({"hits": hits, "misses": misses}))
"""


def _seed_cache(cache, keep_out=("cvode.", "cvcall.", "sundials.")):
    """Copy this session's cached code of the checkout into the child cache folder ``cache``.

    The layout is numba's for ``NUMBA_CACHE_DIR`` (one ``<folder>_<sha1>``
    per source folder).  The files of the CVODE modules are left out, so the
    first child still compiles (their callbacks and the cfunc linked with the
    loop) and writes into the folder, and the second child must then find
    everything there; the rest only saves the first child a compile that the
    session has already made.
    """
    import shutil

    from erectctl import _jit
    from helpers import REPO
    for pycache in (REPO / "erectctl").rglob("__pycache__"):
        target = cache / _jit._subpath(str(pycache.parent))
        for f in pycache.iterdir():
            if f.suffix in (".nbi", ".nbc") and not f.name.startswith(keep_out):
                target.mkdir(parents=True, exist_ok=True)
                shutil.copy2(f, target / f.name)


def test_second_process_compiles_nothing(tmp_path):
    """numba's on-disk cache serves every compiled function of a run to the next process."""
    import json
    import subprocess
    import sys

    from helpers import repo_env
    erectctl.simulate("RISE-NN-TAS", 1, t_final=0.05)      # the session's cache holds the run
    _seed_cache(tmp_path / "cache")
    env = repo_env(cache_dir=tmp_path / "cache")
    runs = []
    for _ in range(2):
        out = subprocess.run([sys.executable, "-c", _CACHE_SCRIPT], cwd=tmp_path, env=env,
                             capture_output=True, text=True, timeout=900, check=True)
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    first, second = runs
    assert sum(first["misses"].values()) > 0                 # the first one compiled
    assert {k: v for k, v in second["misses"].items() if v} == {}
    for name in ("simulation.cvode.rhs_cfunc(rhs_rise_tas)",
                 "simulation.laws.series_rise_tas", "simulation.cvcall.march"):
        assert second["hits"][name] >= 1, name
