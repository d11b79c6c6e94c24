"""Benchmark of the two simulation engines (not a test).

Run from the repository root::

    python benchmarks/bench_engines.py            # all eight runs, both engines
    python benchmarks/bench_engines.py --quick    # compiled engine only

It prints, for each of the eight runs (2 cases x 4 controllers) and both
engines, the wall time of the integration, the right-hand-side evaluations
and the time per evaluation, the speed-up compiled/control measured in this
process, and how far the two engines' error series are apart; the compile
time of a cold and the start-up of a warm process (on-disk cache); the
total wall time of the eight warm compiled runs (integration alone and whole
``simulate`` calls); the cost of one evaluation of the fused right-hand side
inside compiled code, called from Python, and of the python-control closed
loop's right-hand side; and CVODE's work on each run (steps, Jacobians,
Newton iterations).
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import erectctl
from erectctl.blocks import closed_loop, closed_loop_initial_state
from erectctl.simulation import DT_OUT, SETTLE, closed_loop_problem
from erectctl.simulation.cvode import integrate
from erectctl.simulation.tolerances import loop_atol

CASES = (1, 2)
CONTROLLERS = erectctl.CONTROLLER_NAMES


def _process_time(code, cache_dir):
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, env=env,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def compile_times():
    """Cold (empty cache) and warm process times of one short run and of the CLI."""
    short = "import erectctl; erectctl.simulate('RISE-NN-TAS', 1, t_final=0.05)"
    cli = ("import sys; from erectctl.cli import main; "
           "sys.exit(main(['simulate', '--case', '1', '--controller', 'all', '--json']))")
    with tempfile.TemporaryDirectory() as cache:
        cold = _process_time(short, cache)
        warm = _process_time(short, cache)
    with tempfile.TemporaryDirectory() as cache:
        cli_cold = _process_time(cli, cache)
        cli_warm = _process_time(cli, cache)
    return cold, warm, cli_cold, cli_warm


def solver_work():
    """CVODE's statistics on each run (rtol 1e-6, the engine's tolerances)."""
    print("CVODE on the eight runs (rtol 1e-6): RHS evaluations (of which Jacobian "
          "columns), steps, Jacobians, Newton iterations per step")
    for case in CASES:
        for kind in CONTROLLERS:
            prob = closed_loop_problem(kind, case)
            t = np.arange(0.0, prob.traj.duration + SETTLE + 0.5 * DT_OUT, DT_OUT)
            st = integrate(prob.functions.rhs, prob.x0, prob.p, t, rtol=1e-6,
                           atol=loop_atol(prob.controller)).stats
            print(f"  {case} {kind:<12} {st['n_rhs']:>7d} ({st['n_rhs_jac']:>5d})  "
                  f"{st['n_steps']:>6d} steps  {st['n_jac']:>4d} Jacobians  "
                  f"{st['n_nl_iters'] / st['n_steps']:.2f} Newton/step", flush=True)


def series_gap(comp, ctrl):
    """Largest |compiled - control| of the error series, relative to that run's M_e."""
    # M_e is the largest |error| of the series, so the ratio needs no units
    return max(np.max(np.abs(comp.signals[name] - ctrl.signals[name]))
               / np.max(np.abs(ctrl.signals[name]))
               for name in ("tracking_error", "sync_error"))


def rhs_costs(n=20000):
    """Cost of one fused RHS evaluation [s]: in a compiled loop and from Python;
    and of one evaluation of the python-control closed loop's RHS."""
    import numba

    prob = closed_loop_problem("RISE-NN-TAS", 1)
    x, p = prob.x0.copy(), prob.p
    x[0], x[1] = 0.5, 0.05
    rhs = prob.functions.rhs

    @numba.njit
    def loop(x, p, n):
        acc = 0.0
        for i in range(n):
            acc += rhs(1e-6 * i, x, p)[0]
        return acc

    loop(x, p, 10)
    start = time.perf_counter()
    loop(x, p, n)
    compiled = (time.perf_counter() - start) / n
    rhs(0.0, x, p)
    start = time.perf_counter()
    for i in range(n):
        rhs(1e-6 * i, x, p)
    from_python = (time.perf_counter() - start) / n
    sys_ = closed_loop("RISE-NN-TAS", 1)
    x0 = closed_loop_initial_state(sys_)
    m = max(n // 20, 100)
    start = time.perf_counter()
    for i in range(m):
        sys_._rhs(1e-6 * i, x0, np.zeros(0))
    control_path = (time.perf_counter() - start) / m
    return compiled, from_python, control_path


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="compiled engine only")
    args = parser.parse_args(argv)

    cold, warm, cli_cold, cli_warm = compile_times()
    print(f"process with one short run: cold cache {cold:.1f} s, warm cache {warm:.1f} s "
          f"(compile time ~ {cold - warm:.1f} s)")
    print(f"'erectctl simulate --case 1 --controller all --json': cold cache {cli_cold:.1f} s, "
          f"warm cache {cli_warm:.1f} s")
    compiled, from_python, control_path = rhs_costs()
    print(f"one fused RHS evaluation: {compiled * 1e6:.2f} us in a compiled loop, "
          f"{from_python * 1e6:.2f} us called from Python; python-control closed-loop "
          f"RHS: {control_path * 1e6:.0f} us")

    for case in CASES:
        for kind in CONTROLLERS:
            erectctl.simulate(kind, case, t_final=0.05)
    rows, total, total_calls = [], 0.0, 0.0
    header = (f"{'case':>4} {'controller':<12} {'engine':<9} {'wall [s]':>9} {'RHS evals':>10} "
              f"{'us/eval':>8} {'speed-up':>9} {'series gap / M_e':>17}")
    print(header)
    for case in CASES:
        for kind in CONTROLLERS:
            start = time.perf_counter()
            comp = erectctl.simulate(kind, case, engine="compiled")
            total_calls += time.perf_counter() - start
            total += comp.wall_s
            line = (f"{case:>4} {kind:<12} {'compiled':<9} {comp.wall_s:>9.3f} "
                    f"{comp.n_rhs:>10d} {comp.wall_s / comp.n_rhs * 1e6:>8.2f}")
            if args.quick:
                print(line, flush=True)
                continue
            ctrl = erectctl.simulate(kind, case, engine="control")
            speed = ctrl.wall_s / comp.wall_s
            print(line, flush=True)
            print(f"{case:>4} {kind:<12} {'control':<9} {ctrl.wall_s:>9.3f} {ctrl.n_rhs:>10d} "
                  f"{ctrl.wall_s / ctrl.n_rhs * 1e6:>8.1f} {speed:>8.1f}x "
                  f"{series_gap(comp, ctrl):>17.1e}", flush=True)
            rows.append((case, kind, comp, ctrl, speed))
    print(f"total wall time of the eight compiled runs (warm): {total:.2f} s integrating, "
          f"{total_calls:.2f} s of whole erectctl.simulate calls")
    if rows:
        speeds = [r[4] for r in rows]
        print(f"speed-up compiled/control: min {min(speeds):.0f}x, median "
              f"{np.median(speeds):.0f}x, max {max(speeds):.0f}x")
        worst = max(max(abs(r[2].tracking.Me - r[3].tracking.Me) / r[3].tracking.Me,
                        abs(r[2].sync.Me - r[3].sync.Me) / r[3].sync.Me) for r in rows)
        print(f"largest relative difference of M_e between engines: {worst:.2e}")
    solver_work()


if __name__ == "__main__":
    main()
