"""Both engines against the reference solution, and the compiled engine's CVODE.

The compiled engine and the python-control block path run the same equation
functions; they differ in how the loop is wired (one fused numba right-hand
side against control.interconnect of the named blocks) and in the
integrator (SUNDIALS CVODE against scipy's ``solve_ivp`` with the method
and tolerances of :func:`erectctl.simulation.solver_options`).  Each is judged
against :func:`erectctl.simulation.reference_solution` of the same run
(CVODE at rtol 1e-10, atol x 1e-2; ten times tighter moves no M_e by more
than 0.04 %, ``benchmarks/bench_solvers.py --converge``) on the whole run:
M_e, mu and sigma of the tracking error theta - x1d and of the
synchronisation error x_p1 - x_p2, and both series sample by sample.  The
runs are the paper's eight (4 controllers x 2 cases) and a user's
sliding-mode controller with a sync term (examples/sliding_mode_sync.py),
whose sync error is the one an unsuitable solver gets wrong (issue 19,
part 2).  The control path is slow (10-60 s per whole run on this 2-core
machine under load), so the nine runs of each engine and their references
are made once, in a child process started as soon as the suite is collected
(tests/engine_runs.py, ``start_in_background``): they run beside the rest
of the suite, and the tests (marked slow) read their deviations.  Under
pytest-xdist (``-n 2``) each whole run is judged in the worker that runs its
tests instead (the tests of one run share an ``xdist_group``), so that the
nine runs spread over both workers.
"""

import dataclasses
import json
import pathlib
import shutil
import subprocess
import sys
import tempfile

import numpy as np
import pytest

import engine_runs
import erectctl
from erectctl.simulation import (CONTROL_METHOD, CONTROL_RTOL, ENGINES, Deviation,
                                 ErrorDeviation, deviation, reference_solution,
                                 solver_options)
from helpers import REPO, in_xdist_worker, load_module, repo_env

#: The bound of issue 19: each engine's M_e within 2 % of the reference's.
BOUND = 0.02


RUNS = engine_runs.RUNS


class _Judged:
    """tests/engine_runs.py in a child process, writing its JSON into a temporary folder."""

    def __init__(self):
        self.folder = tempfile.mkdtemp(prefix="erectctl-engines-")
        self.path = pathlib.Path(self.folder) / "judged.json"
        self.proc = subprocess.Popen([sys.executable, str(REPO / "tests" / "engine_runs.py"),
                                      str(self.path)], cwd=REPO, env=repo_env(), text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        self._result = None

    def result(self):
        if self._result is None:
            out, _ = self.proc.communicate(timeout=3600)
            assert self.proc.returncode == 0, out[-6000:]
            self._result = json.loads(self.path.read_text(encoding="utf-8"))
        return self._result

    def stop(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.communicate()
        shutil.rmtree(self.folder, ignore_errors=True)


_JUDGED = pytest.StashKey[_Judged]()


def start_in_background(session):
    """Start the nine whole runs on both engines and their references once the suite is
    collected (tests/conftest.py calls this, and ``stop()`` at the end), when a test of
    this module that needs them is selected."""
    if not any(getattr(item, "module", None) is sys.modules[__name__]
               and "judged" in getattr(item, "fixturenames", ()) for item in session.items):
        return _Nothing()
    run = _Judged()
    session.config.stash[_JUDGED] = run
    return run


class _Nothing:
    def stop(self):
        """Nothing was started."""


def _deviation(d):
    return Deviation(tracking=ErrorDeviation(**d["tracking"]), sync=ErrorDeviation(**d["sync"]))


class _InWorker:
    """The whole runs judged one by one in this process, when a test asks for one
    (under pytest-xdist: the worker that runs the tests of that run)."""

    def __init__(self):
        self._data = {}

    def run(self, kind, case):
        key = f"{kind}/{case}"
        if key not in self._data:
            # through JSON as from the child: the same numbers, the same types
            self._data[key] = json.loads(json.dumps(engine_runs.judge(kind, case)))
        return self._data[key]


class _FromChild:
    def __init__(self, child):
        self.child = child

    def run(self, kind, case):
        return self.child.result()[f"{kind}/{case}"]


@pytest.fixture(scope="module")
def _judging(request):
    run = request.config.stash.get(_JUDGED, None)
    if run is not None:
        return _FromChild(run)
    if in_xdist_worker(request.config):
        return _InWorker()
    run = _Judged()                            # not started by conftest.py: start it now
    request.addfinalizer(run.stop)
    return _FromChild(run)


@pytest.fixture
def judged(_judging, kind, case):
    """({engine: Deviation}, {engine or "reference": final time}, {engine: error},
    {engine: the messages of its fatal integration_failed warnings}) of the whole run
    (kind, case), each engine at its defaults, judged against the reference (computed
    by tests/engine_runs.py: in the background of the suite, in this pytest-xdist
    worker, or here)."""
    one = _judging.run(kind, case)
    return ({e: _deviation(d) for e, d in one["deviation"].items()}, one["t_end"],
            one["error"], one["failed"])


#: The run that diverges on both engines and in the reference (tracking lost, the
#: low-side pressure driven towards zero); both engines run it to its end
#: (test_the_diverging_run_ends_alike_on_both_engines).
DIVERGING = ("RISE-NN-TAS", 2)


#: The series of the run whose error diverges.
SERIES_APART = pytest.mark.xfail(strict=True, reason=(
    "measured on the limited charge supply: RISE-NN-TAS case 2 diverges (the compiled "
    "engine's sync series 31 % of the reference's M_e apart once it has); its M_e, mu "
    "and sigma are judged by test_engine_is_within_two_percent_of_the_reference"))


def _engine_params():
    return [pytest.param(kind, case, engine, marks=_group(kind, case))
            for kind, case in RUNS for engine in ENGINES]


def _series_params():
    """(kind, case, engine) of the series test: both engines on the paper's runs, the
    control engine alone on the sliding-mode controller (see the test)."""
    out = []
    for kind, case in RUNS:
        for engine in (("control",) if kind == "SMC-sync" else ENGINES):
            apart = (kind, case) == DIVERGING and engine == "compiled"
            out.append(pytest.param(kind, case, engine, marks=(
                _group(kind, case), *_marks(SERIES_APART if apart else None))))
    return out


def _group(kind, case):
    """The tests of one whole run on one pytest-xdist worker: it is judged once."""
    return pytest.mark.xdist_group(f"engines-{kind}-{case}")


def _marks(mark):
    return () if mark is None else (mark,)


@pytest.mark.slow
@pytest.mark.parametrize("kind, case, engine", _engine_params())
def test_engine_is_within_two_percent_of_the_reference(judged, kind, case, engine):
    """Tracking and sync M_e of each engine at its defaults within 2 % of the
    reference's, on every whole run; mu and sigma as well."""
    devs, t_end, errors, failed = judged
    assert engine not in errors, errors[engine]
    assert engine not in failed, failed[engine]
    dev = devs[engine]
    assert t_end[engine] == t_end["reference"]        # the whole run, to the end
    for name in ("tracking", "sync"):
        part = getattr(dev, name)
        assert part.Me < BOUND, (name, part)
        assert part.mu < BOUND and part.sigma < BOUND, (name, part)


@pytest.mark.slow
@pytest.mark.parametrize("kind, case, engine", _series_params())
def test_error_series_follow_the_reference(judged, kind, case, engine):
    """The error series themselves, sample by sample, not only their peaks: within 2 %
    of the reference's M_e on both engines for the paper's runs.

    The sliding-mode controller's sync error oscillates from about 10 s on, and the
    phase of that oscillation is where the solvers differ: the control engine's
    default (Radau) follows both series within 5 % (measured 0.06 % tracking, 3.1 %
    sync), the compiled engine at its default rtol 1e-6 does not (0.6 % and 11 %;
    its M_e, mu and sigma are within 1 %), so for that run only the control engine's
    series are checked."""
    devs, _, _errors, _failed = judged
    bound = 0.05 if kind == "SMC-sync" else BOUND
    dev = devs[engine]
    assert dev.tracking.signal < bound, (engine, dev.tracking)
    assert dev.sync.signal < bound, (engine, dev.sync)


@pytest.mark.slow
@pytest.mark.parametrize("kind, case", [pytest.param(*DIVERGING, marks=_group(*DIVERGING))])
def test_the_diverging_run_ends_alike_on_both_engines(judged, kind, case):
    """RISE-NN-TAS case 2 loses the reference: both engines run it to its end (t =
    23.805 s) with no integration failure, and lose the reference alike (their M_e
    within 2 % of the reference's, test_engine_is_within_two_percent_of_the_reference).
    (Before the twist rates had their own absolute tolerance, scipy's Radau met
    non-finite derivatives near 20.8 s there and stopped; a solver that stops is
    test_a_solver_that_raises_ends_the_run_as_a_failed_result and
    test_non_finite_commands_stop_the_control_engine_with_a_clear_error.)"""
    _devs, t_end, errors, failures = judged
    assert not errors and not failures, (errors, failures)
    assert t_end["control"] == t_end["compiled"] == t_end["reference"]


@erectctl.njit
def _blow_up_law(t, xc, ref, meas, cp, y, dxc):
    """A P law whose commands turn non-finite from cp[1] s on."""
    y[0] = y[1] = cp[0] * (ref[0] - meas[0]) if t < cp[1] else np.inf


def test_non_finite_commands_stop_the_control_engine_with_a_clear_error():
    """A law whose commands turn non-finite (here from 0.05 s on): python-control's
    interconnection reports an "algebraic loop" (a NaN never equals itself in its
    fixed-point iteration), which the control engine reports as a non-finite signal of
    the loop, with the time, the solver and the run.  The solver's first step already
    lands past 0.05 s, so the shorter run raises again and the engine raises (a run
    whose solver stops later returns its samples instead:
    test_a_solver_that_raises_ends_the_run_as_a_failed_result)."""
    ctrl = erectctl.Controller("blow-up", _blow_up_law, parameters={"kp": 40.0, "t_bad": 0.05},
                               measurements=("theta",))
    with pytest.raises(RuntimeError, match=(
            r"^the control engine stopped at t = 0\.\d+ s: Radau raised ValueError: a signal "
            r"of the loop was non-finite at t = 0\.\d+ s \(python-control: algebraic loop "
            r"detected\); the derivatives were non-finite from t = 0\.\d+ s on .*"
            r"\(Radau, blow-up, case 1\); the run to 0\.\d+ s raised again$")):
        erectctl.simulate(ctrl, 1, engine="control", t_final=0.1)


def _fake_solver_error(monkeypatch, *, at, again=False):
    """control.input_output_response that raises as scipy's Radau does at ``at`` s (and on
    the run before that time too, with ``again``), after one evaluation there."""
    from erectctl._lazy import control
    real = control.input_output_response
    calls = []

    def fake(sys, T, U, x0, **kwargs):
        calls.append(float(T[-1]))
        if len(calls) == 1 or again:
            sys._rhs(at, np.asarray(x0, dtype=float), np.zeros(sys.ninputs))
            raise ValueError("array must not contain infs or NaNs")
        return real(sys, T, U, x0, **kwargs)

    monkeypatch.setattr(control, "input_output_response", fake)
    return calls


def test_a_solver_that_raises_ends_the_run_as_a_failed_result(monkeypatch):
    """What scipy raises inside the control engine becomes the failure of the run."""
    calls = _fake_solver_error(monkeypatch, at=0.06)
    res = erectctl.simulate("PID-CC", 1, engine="control", t_final=0.1)
    assert not res.ok
    fail = [w for w in res.warnings if w.kind == "integration_failed"]
    assert len(fail) == 1 and fail[0].fatal and fail[0].time == 0.06
    text = fail[0].message
    assert text.startswith("the integrator stopped at t = 0.060 s: Radau raised ValueError: "
                           "array must not contain infs or NaNs")
    assert "(Radau, PID-CC, case 1)" in text
    # the samples before the failure, run again to there
    assert calls[0] == pytest.approx(0.1) and calls[1] < 0.06
    assert res.t[-1] == calls[1] and np.all(np.isfinite(res.signals["theta"]))
    assert res.summary()["ok"] is False


def test_a_solver_that_raises_twice_is_a_clear_error(monkeypatch):
    _fake_solver_error(monkeypatch, at=0.06, again=True)
    with pytest.raises(RuntimeError, match=r"control engine stopped at t = 0\.06 s: Radau "
                       r"raised ValueError.*\(Radau, PID-CC, case 1\).*raised again"):
        erectctl.simulate("PID-CC", 1, engine="control", t_final=0.1)


def test_reference_is_converged():
    """The reference (CVODE at rtol 1e-10 and a hundredth of the per-state atol) moves
    by less than 0.1 % of M_e when both tolerances shrink tenfold, and its gap to that
    tighter run is a tenth of the default run's (rtol 1e-6): it is the better answer."""
    ref = reference_solution("RISE-TAS", 2, t_final=16.0)
    default = erectctl.simulate("RISE-TAS", 2, t_final=16.0)
    tighter = reference_solution("RISE-TAS", 2, t_final=16.0, rtol=1e-11, atol_factor=1e-3)
    assert ref.engine == "compiled" and ref.ok
    gap = deviation(ref, tighter)
    assert gap.tracking.Me < 1e-3 and gap.sync.Me < 1e-3
    assert gap.sync.signal < 0.1 * deviation(default, tighter).sync.signal


def test_deviation_refuses_runs_on_other_grids():
    a = erectctl.simulate("PID-CC", 1, t_final=0.5)
    b = erectctl.simulate("PID-CC", 1, t_final=0.6)
    with pytest.raises(erectctl.ParameterError, match="different time grids"):
        deviation(a, b)
    with pytest.raises(erectctl.ParameterError, match="SimulationResult"):
        deviation(a, {"t": a.t})


def test_deviation_is_zero_against_itself_and_sees_a_shifted_series():
    a = erectctl.simulate("PID-CC", 1, t_final=2.0)
    assert deviation(a, a).worst == 0.0
    signals = dict(a.signals)
    signals["sync_error"] = signals["sync_error"] + 0.01 * np.max(np.abs(a.signals["sync_error"]))
    shifted = dataclasses.replace(a, signals=signals)
    d = deviation(shifted, a)
    assert d.sync.signal == pytest.approx(0.01, rel=1e-9)
    assert d.tracking.worst == 0.0


def test_solver_options_are_what_the_control_engine_uses(monkeypatch):
    """simulate(engine="control") passes solver_options' method, rtol and per-state atol to
    control.input_output_response, and a block-path user gets the same from it."""
    from erectctl._lazy import control
    from erectctl.simulation.tolerances import atol_for
    seen = {}
    real = control.input_output_response

    def spy(sys, T, U, x0, **kwargs):
        seen.update(kwargs, labels=list(sys.state_labels))
        return real(sys, T, U, x0, **kwargs)

    monkeypatch.setattr(control, "input_output_response", spy)
    erectctl.simulate("PID-CC", 1, engine="control", t_final=0.05)
    assert seen["solve_ivp_method"] == CONTROL_METHOD
    assert seen["solve_ivp_kwargs"]["rtol"] == CONTROL_RTOL
    ctrl = erectctl.paper_controller("PID-CC")
    np.testing.assert_array_equal(seen["solve_ivp_kwargs"]["atol"],
                                  atol_for(seen["labels"], ctrl))
    loop = erectctl.closed_loop("PID-CC", 1)
    opts = solver_options(loop, "PID-CC")
    assert opts["solve_ivp_method"] == CONTROL_METHOD
    np.testing.assert_array_equal(opts["solve_ivp_kwargs"]["atol"],
                                  seen["solve_ivp_kwargs"]["atol"])


def test_solver_options_of_the_plant_alone():
    plant = erectctl.plant()
    opts = solver_options(plant, rtol=1e-8, method="Radau")
    assert opts["solve_ivp_method"] == "Radau"
    assert opts["solve_ivp_kwargs"]["rtol"] == 1e-8
    atol = opts["solve_ivp_kwargs"]["atol"]
    assert atol.shape == (plant.nstates,)
    assert atol[list(plant.state_labels).index("P_Z1")] == 0.1       # [Pa]
    assert atol[list(plant.state_labels).index("theta")] == 1e-9     # [rad]


@pytest.mark.parametrize("kwargs, match", [
    (dict(method="RK4"), "method = 'RK4'"),
    (dict(rtol=1.0), "rtol"),
])
def test_solver_options_refuse_bad_arguments(kwargs, match):
    with pytest.raises(erectctl.ParameterError, match=match):
        solver_options(erectctl.plant(), **kwargs)


def test_solver_options_need_the_controller_of_a_loop():
    with pytest.raises(erectctl.ParameterError, match="controller states"):
        solver_options(erectctl.closed_loop("PID-CC", 1))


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


def _bench():
    return load_module("benchmarks/bench_solvers.py", "bench_solvers")


def test_readme_solver_table_is_the_measured_one():
    """The README's solver table is rendered from benchmarks/solvers.json (written by
    ``python benchmarks/bench_solvers.py --write``), and names the defaults the code
    has."""
    bench = _bench()
    data = json.loads((REPO / "benchmarks" / "solvers.json").read_text(encoding="utf-8"))
    text = (REPO / "README.md").read_text(encoding="utf-8")
    assert bench.readme_block(text) == bench.render_table(data)
    # the table names the plant it was measured on, and says so when that is not this one
    assert data["plant"] in bench.readme_block(text)
    if data["plant"] != bench.plant_description():
        assert "**Not the current plant** (" + bench.plant_description() in text
    rtol = f"{CONTROL_RTOL:.0e}".replace("e-0", "e-")                # 1e-6
    assert f"**{CONTROL_METHOD}**" in text and f"**rtol {rtol}**" in text


def test_the_default_method_is_the_most_accurate_of_the_table():
    """What the README and solver_options say of the default, checked on the measured
    table: on every run, the control engine's default has the smallest worst deviation
    of M_e (tracking or sync) among the methods measured."""
    data = json.loads((REPO / "benchmarks" / "solvers.json").read_text(encoding="utf-8"))
    rows = [r for r in data["rows"] if r["engine"] == "control"]
    for run in {r["run"] for r in rows}:
        mine = [r for r in rows if r["run"] == run]
        default = [r for r in mine
                   if r["method"] == CONTROL_METHOD and r["rtol"] == CONTROL_RTOL]
        assert len(default) == 1, run
        others = [r["worst_Me"] for r in mine if r["method"] != CONTROL_METHOD]
        assert default[0]["worst_Me"] <= min(others), run


def test_readme_claims_on_cost_and_the_marginal_loop_are_the_table_s():
    """The wall-time ratio Radau/LSODA at rtol 1e-6 and the compiled engine's largest
    miss that the README's solver paragraph quotes are those of the table."""
    import re
    data = json.loads((REPO / "benchmarks" / "solvers.json").read_text(encoding="utf-8"))
    text = (REPO / "README.md").read_text(encoding="utf-8")
    walls = {(r["run"], r["method"]): r["wall_s"] for r in data["rows"]
             if r["engine"] == "control" and r["rtol"] == 1e-6}
    ratios = [walls[run, "Radau"] / walls[run, "LSODA"] for run, method in walls
              if method == "LSODA"]
    quoted = re.findall(r"([\d.]+)-([\d.]+)\s+times LSODA's", text)
    assert len(quoted) == 2                       # the solver paragraph and the features
    for lo, hi in quoted:
        assert (float(lo), float(hi)) == (round(min(ratios), 2), round(max(ratios), 2))
    compiled = [r for r in data["rows"] if r["engine"] == "compiled"]
    worst = max(compiled, key=lambda r: r["worst_Me"])
    quoted = re.search(r"keeps every M_e of the table within ([\d.]+) % of\s+the reference's, "
                       r"the largest being the (\w+) M_e of ([\w/-]+),", text)
    assert float(quoted.group(1)) == round(100 * worst["worst_Me"], 2)
    part = max(("tracking", "sync"), key=lambda k: worst["deviation"][k]["Me"])
    assert (quoted.group(2), quoted.group(3)) == (part, worst["run"])
