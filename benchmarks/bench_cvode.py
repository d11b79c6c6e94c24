"""Benchmarks of erectctl.simulation.cvode beyond the closed-loop runs (not a test).

Run from the repository root::

    python benchmarks/bench_cvode.py closure     # per-process compile of rhs wrappers
    python benchmarks/bench_cvode.py sampled [T] # sampled-data loop at 1/T (default 1 kHz)

``closure``: in fresh processes with a warm on-disk cache, the time to get
the cfunc CVODE calls for (a) the fused closed loop (cached on disk), (b) a
small module-free right-hand side, (c) a closure built at run time that calls
the fused closed loop, (d) a closure that routes the loop itself with the
controller's commands held in ``p`` (the shape of a sampled-data right-hand
side): the first call of the closure from Python (its own compile; the model
comes from the cache), :func:`rhs_cfunc` (the wrapper) and
:func:`jac_cfunc`.

``sampled``: the fused RISE-TAS loop on case 1 with its commands u1, u2
sampled every T and held (zero-order hold, one sample of computation delay:
u from x(t_k) acts on [t_(k+1), t_(k+2))), the plant and the controller's
own states running continuously; numba code drives CVODE segment by segment
through the primitives of :mod:`erectctl.simulation.cvode`.  Strategies:
restart at every sample with CVODE's Jacobian, restart keeping the
Jacobian (``jac="fd"`` + :func:`cv_reuse_jacobian`), and no restart (stop
time only).  The errors are against the same loop restarted at every sample
at rtol 1e-9, atol / 100.
"""

import json
import subprocess
import sys
import textwrap
import time

import numpy as np

from erectctl._jit import njit
from erectctl.controllers import paper as _paper
from erectctl.model.dynamics import N_STATES, OUTPUT_NAMES, plant_rhs
from erectctl.simulation import DT_OUT, SETTLE, closed_loop_problem, fused
from erectctl.simulation.cvode import (CvodeSolver, cv_advance, cv_params, cv_reinit,
                                       cv_reuse_jacobian, cv_set_stop_time, cv_state,
                                       integrate, sample_time, with_held_inputs)
from erectctl.simulation.tolerances import loop_atol, typ_for

# --------------------------------------------------------------------------
# closure: per-process compile of the cfunc wrappers
# --------------------------------------------------------------------------
_CHILD = textwrap.dedent("""
    import json, sys, time
    import numba, numpy as np
    t_import = time.perf_counter()
    from erectctl.controllers import paper as _paper
    from erectctl.model.dynamics import N_STATES, plant_rhs
    from erectctl.simulation import closed_loop_problem, fused, laws
    from erectctl.simulation.cvode import integrate, jac_cfunc, rhs_cfunc
    from erectctl.simulation.tolerances import loop_atol
    t_import = time.perf_counter() - t_import
    mode = sys.argv[1]
    prob = closed_loop_problem("RISE-TAS", 1)
    x, p = prob.x0, prob.p

    law = _paper.rise_tas_law

    def closure_calling_the_loop():
        # what laws.loop_functions builds for a law that is not registered
        @numba.njit
        def rhs(t, x, p):
            return fused.closed_loop_rhs(t, x, p, law)
        return rhs

    def closure_routing_the_loop(n_held):
        m0 = prob.p.shape[0]
        R = fused.N_REFERENCE
        @numba.njit
        def rhs(t, x, pe):
            p = pe[:m0]
            n_out = int(p[fused.H_N_OUT])
            sig = np.empty(R + n_out + 1)
            dxc = fused._loop(t, x, p, law, sig)
            dxs = plant_rhs(t, x[:N_STATES], pe[m0], pe[m0 + 1], sig[R + n_out],
                            fused.plant_vector_of(p))
            dx = np.empty(x.shape[0])
            for i in range(N_STATES):
                dx[i] = dxs[i]
            for i in range(dxc.shape[0]):
                dx[N_STATES + i] = dxc[i]
            return dx
        return rhs

    if mode == "small":
        @numba.njit
        def rhs(t, x, p):
            return -x
        x, p = np.ones(3), np.zeros(0)
    elif mode == "fused":
        rhs = laws.rhs_rise_tas
    elif mode == "calling":
        rhs = closure_calling_the_loop()
    else:
        rhs = closure_routing_the_loop(2)
        p = np.concatenate([prob.p, [0.0, 0.0]])
    out = {"import": t_import}
    start = time.perf_counter()
    if rhs is not laws.rhs_rise_tas:
        rhs(0.0, x, p)
    out["rhs_first_call"] = time.perf_counter() - start
    start = time.perf_counter()
    rhs_cfunc(rhs)
    out["rhs_cfunc"] = time.perf_counter() - start
    start = time.perf_counter()
    jac_cfunc(rhs)
    out["jac_cfunc"] = time.perf_counter() - start
    t = np.linspace(0.0, 0.05, 11)
    atol = loop_atol(prob.controller) if x.shape[0] > 3 else 1e-8
    for key in ("first_integrate", "second_integrate"):
        start = time.perf_counter()
        assert integrate(rhs, x, p, t, atol=atol).success
        out[key] = time.perf_counter() - start
    print(json.dumps(out))
""")


def closure(repeats=3):
    """Time, in fresh processes, to build the cfunc wrappers of four kinds of rhs.

    All children share a fresh numba cache folder, filled by a first run.
    """
    import os
    import tempfile
    env = dict(os.environ, NUMBA_CACHE_DIR=tempfile.mkdtemp(prefix="bench_cvode_"))
    subprocess.run([sys.executable, "-c", _CHILD, "routing"], check=True, env=env,
                   stdout=subprocess.DEVNULL)          # warm the on-disk cache
    print("per-process cost of the cfunc wrappers, fresh process, warm on-disk cache "
          f"(best of {repeats}) [s]:")
    print(f"  {'rhs':<44} {'rhs 1st call':>12} {'rhs_cfunc':>10} {'jac_cfunc':>10} "
          f"{'1st integrate':>13} {'2nd':>7}")
    names = {"fused": "laws.rhs_rise_tas (disk-cached cfunc)",
             "small": "small rhs (-x), no file, not cached",
             "calling": "closure: closed_loop_rhs with a law",
             "routing": "closure routing the loop, u held in p"}
    for mode, label in names.items():
        best = None
        for _ in range(repeats):
            out = subprocess.run([sys.executable, "-c", _CHILD, mode], check=True, env=env,
                                 capture_output=True, text=True).stdout
            r = json.loads(out.strip().splitlines()[-1])
            best = r if best is None else {k: min(best[k], r[k]) for k in r}
        print(f"  {label:<44} {best['rhs_first_call']:>12.3f} {best['rhs_cfunc']:>10.3f} "
              f"{best['jac_cfunc']:>10.3f} {best['first_integrate']:>13.3f} "
              f"{best['second_integrate']:>7.3f}", flush=True)


# --------------------------------------------------------------------------
# sampled: a zero-order-hold controller at 1/T
# --------------------------------------------------------------------------
@njit
def held_rhs(t, x, pe):
    """RISE-TAS's closed_loop_rhs with the plant's u1, u2 taken from the last two
    slots of pe (routing only: fused._loop and plant_rhs, no equation repeated)."""
    m = pe.shape[0]
    p = pe[:m - 2]
    R = fused.N_REFERENCE
    n_out = int(p[fused.H_N_OUT])
    sig = np.empty(R + n_out + 1)
    dxc = fused._loop(t, x, p, _paper.rise_tas_law, sig)
    dxs = plant_rhs(t, x[:N_STATES], pe[m - 2], pe[m - 1], sig[R + n_out],
                    fused.plant_vector_of(p))
    dx = np.empty(x.shape[0])
    for i in range(N_STATES):
        dx[i] = dxs[i]
    for i in range(dxc.shape[0]):
        dx[N_STATES + i] = dxc[i]
    return dx


MODE_REINIT, MODE_CONTINUE = 0, 1


@njit
def march_sampled(h, slot, period, n_samples, t_out, X, mode, reuse):
    """Segment by segment: X[j] = y(t_out[j]); returns (flag, segments done)."""
    y = cv_state(h)
    pe = cv_params(h)
    p = pe[:slot]
    m, n = X.shape
    for i in range(n):
        X[0, i] = y[i]
    j = 1
    tol = 1e-9 * period
    R = fused.N_REFERENCE
    sig = fused.closed_loop_signals(0.0, y, p, _paper.rise_tas_law)   # at t_0, applied from t_1
    u1n, u2n = sig[R], sig[R + 1]
    for k in range(n_samples):
        t1 = sample_time(0.0, period, k + 1)
        cv_set_stop_time(h, t1)
        while j < m and t_out[j] < t1 - tol:
            flag = cv_advance(h, t_out[j])
            if flag < 0:
                return flag, k
            for i in range(n):
                X[j, i] = y[i]
            j += 1
        flag = cv_advance(h, t1)
        if flag < 0:
            return flag, k
        while j < m and t_out[j] <= t1 + tol:
            for i in range(n):
                X[j, i] = y[i]
            j += 1
        pe[slot], pe[slot + 1] = u1n, u2n            # the held commands change at t1
        sig = fused.closed_loop_signals(t1, y, p, _paper.rise_tas_law)
        u1n, u2n = sig[R], sig[R + 1]
        if mode == MODE_REINIT:
            cv_reinit(h, t1)
            if reuse:
                cv_reuse_jacobian(h)
    return 0, n_samples


@njit
def reinit_only(h, count, period):
    for k in range(count):
        cv_reinit(h, sample_time(0.0, period, k))
        cv_set_stop_time(h, sample_time(0.0, period, k + 1))
    return 0


def _run(solver, prob, slot, pe, period, n_samples, t_out, mode, rtol, atol, typ, reuse):
    solver.start(0.0, prob.x0, pe, rtol=rtol, atol=atol, typ=typ, max_steps=10 ** 9)
    X = np.full((t_out.shape[0], prob.x0.shape[0]), np.nan)
    start = time.perf_counter()
    flag, _k = march_sampled(solver.handle, slot, period, n_samples, t_out, X, mode, reuse)
    wall = time.perf_counter() - start
    assert flag >= 0, flag
    return wall, X, solver.stats()


def _errors(prob, t, X):
    s = prob.functions.series(t, X, prob.p)
    cols = list(OUTPUT_NAMES) + list(fused.signal_names(prob.controller))
    return (np.degrees(s[:, cols.index("theta")] - s[:, cols.index("x1d")]),
            1e3 * s[:, cols.index("sync_error")])


def sampled(period=1e-3, kind="RISE-TAS", case=1):
    prob = closed_loop_problem(kind, case)
    n_samples = int(round((prob.traj.duration + SETTLE) / period))
    t_end = n_samples * period
    t_out = np.arange(0.0, t_end + 0.5 * DT_OUT, DT_OUT)
    atol, typ = loop_atol(prob.controller), typ_for(prob.names)
    n = prob.x0.shape[0]
    assert prob.controller.law is _paper.rise_tas_law
    R = fused.N_REFERENCE
    sig0 = fused.closed_loop_signals(0.0, prob.x0, prob.p, _paper.rise_tas_law)
    pe, slot = with_held_inputs(prob.p, [sig0[R], sig0[R + 1]])
    integrate(prob.functions.rhs, prob.x0, prob.p, t_out, rtol=1e-6, atol=atol)
    start = time.perf_counter()
    cont = integrate(prob.functions.rhs, prob.x0, prob.p, t_out, rtol=1e-6, atol=atol)
    w_cont = time.perf_counter() - start
    print(f"{kind} case {case}, {t_end:.2f} s, T = {period * 1e3:g} ms ({n_samples} samples), "
          "rtol 1e-6, per-state atol")
    print(f"  continuous controller (simulate's loop): {1e3 * w_cont:8.1f} ms, "
          f"{cont.n_rhs:8d} RHS, {cont.n_steps} steps, {cont.n_jacobians} Jacobians")
    start = time.perf_counter()
    solvers = {jac: CvodeSolver(held_rhs, n, jac=jac) for jac in ("dq", "fd")}
    print(f"  building the two solvers (per-process cfunc compile of held_rhs's wrappers): "
          f"{time.perf_counter() - start:.2f} s")
    _w, Xref, st_ref = _run(solvers["dq"], prob, slot, pe, period, n_samples, t_out,
                            MODE_REINIT, 1e-9, atol / 100.0, typ, False)
    eref = _errors(prob, t_out, Xref)
    econt = _errors(prob, t_out, cont.x)
    print(f"  reference (restart at every sample, rtol 1e-9, atol/100): {st_ref['n_rhs']} RHS; "
          f"M_e tracking {np.max(np.abs(eref[0])):.4f} deg (continuous "
          f"{np.max(np.abs(econt[0])):.4f}), sync {np.max(np.abs(eref[1])):.4f} mm "
          f"(continuous {np.max(np.abs(econt[1])):.4f})")
    print(f"  {'strategy':<40} {'wall [ms]':>9} {'RHS':>8} {'RHS/sample':>10} {'steps':>7} "
          f"{'Jacobians':>9} {'reused':>7} {'err track/M_e':>13} {'err sync/M_e':>12}")
    for mode, jac, reuse, name in ((MODE_REINIT, "dq", False, "restart, CVODE's DQ Jacobian"),
                                   (MODE_REINIT, "fd", True, "restart, Jacobian kept (fd)"),
                                   (MODE_REINIT, "fd", False, "restart, fd Jacobian not kept"),
                                   (MODE_CONTINUE, "dq", False, "no restart (stop time only)")):
        best = np.inf
        for _ in range(2):               # the first pass compiles
            w, X, st = _run(solvers[jac], prob, slot, pe, period, n_samples, t_out, mode,
                            1e-6, atol, typ, reuse)
            best = min(best, w)
        e = _errors(prob, t_out, X)
        g = [np.max(np.abs(a - b)) / np.max(np.abs(b)) for a, b in zip(e, eref)]
        print(f"  {name:<40} {1e3 * best:>9.1f} {st['n_rhs']:>8d} "
              f"{st['n_rhs'] / n_samples:>10.1f} {st['n_steps']:>7d} {st['n_jac']:>9d} "
              f"{st['n_jac_reused']:>7d} {g[0]:>13.1e} {g[1]:>12.1e}", flush=True)
    s = solvers["dq"]
    count = 33_000
    reinit_only(s.handle, 10, period)
    start = time.perf_counter()
    reinit_only(s.handle, count, period)
    w = time.perf_counter() - start
    print(f"  cv_reinit + cv_set_stop_time alone: {1e9 * w / count:.0f} ns per sample")


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "sampled"
    if what == "closure":
        closure()
    elif what == "sampled":
        sampled(float(sys.argv[2]) if len(sys.argv) > 2 else 1e-3)
    else:
        raise SystemExit(__doc__)
