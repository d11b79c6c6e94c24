"""Benchmark of the campaign engine (not a test): runs/s, and where one run's CPU goes.

Run from the repository root::

    python benchmarks/bench_campaign.py               # 1000 runs per configuration (~6 min)
    python benchmarks/bench_campaign.py --runs 200    # quicker
    git worktree add --detach /tmp/wt-old d325736     # once: the commit to compare with
    python benchmarks/bench_campaign.py --against /tmp/wt-old --rounds 3 --skip-dask --skip-cli

The campaign is the issue's: RISE-NN-TAS on case 1 (the whole erection,
33.4 s simulated), six parameters uniform within +-10 % of nominal (load.m,
load.J, load.B, load.A_f, fluid.beta_e, cylinder.Fc1), nominal model fixed.
It prints

* the cost of one run (:func:`cost_table`), in this process on the plants of
  the first 30 samples: the CPU time of a warm :func:`erectctl.simulate`
  call, the RHS evaluations of its CVODE run and how many of them are
  Jacobian columns, the Jacobians formed, the Jacobian strategy, the CPU time
  of one evaluation of the fused right-hand side (in a compiled loop over
  the run's own states), the "limit" (RHS evaluations x that cost: what the
  integration would cost with nothing but evaluations), the CPU time of the
  integration, of the output series (plant outputs and loop signals at
  every output time) and of the rest (set-up, metrics, result);
* for 1 and 2 local workers and for a Dask ``LocalCluster`` of 2 worker
  processes (one thread each): the wall time of :func:`erectctl.campaign.run`
  from the call to the written table (pool start and warm-up included;
  the Dask cluster's start is printed apart), runs/s, and the mean wall
  time of the same 30 runs inside a worker (their ``wall_s``; each worker's
  first runs, so on a loaded machine or a short campaign it includes the
  worker's start) against simulate's CPU time; with ``--against``, also the
  CPU time of the pool's worker processes per run, which depends little on
  the load;
* the command line end to end, ``erectctl campaign SPEC --workers 2`` in a
  fresh process with a warm numba cache (imports, pool, runs, table,
  summary, report);
* the load average of the machine on every line (the cores are shared).

``--against TREE`` compares this tree with another checkout (a ``git
worktree`` of an older commit) in one interleaved run: ``--rounds`` rounds,
each running this script's measurements in a separate process on each tree
(``PYTHONPATH`` = the tree), the order of the two trees alternating from
round to round, so that both see the same load; then the median of each
figure over the rounds and the ratio of the runs/s.  The other tree needs
only a warm numba cache (its first process compiles, in a warm-up round
that is not counted).
"""

import argparse
import json
import os
import pathlib
import resource
import statistics
import subprocess
import sys
import tempfile
import time

PARAMETERS = ("load.m", "load.J", "load.B", "load.A_f", "fluid.beta_e", "cylinder.Fc1")
LAW = "RISE-NN-TAS"
#: Samples whose runs are repeated as plain simulate calls in this process.
N_SAME = 30

__all__ = ["spec_text", "cost_table", "main"]


def spec_text(runs):
    lines = ["[campaign]", f'controllers = ["{LAW}"]', "cases = [1]",
             f"samples = {runs}", "seed = 10", ""]
    for name in PARAMETERS:
        lines += [f'[uncertain."{name}"]', 'distribution = "uniform"', "low = -0.10",
                  "high = 0.10", "relative = true", ""]
    return "\n".join(lines)


def _rhs_cost(rhs, t, X, p):
    """CPU time of one evaluation of ``rhs`` [s], in a compiled loop over the rows of X."""
    import numba
    import numpy as np

    @numba.njit
    def loop(f, ts, X, p):
        s = 0.0
        for i in range(X.shape[0]):
            s += f(ts[i], X[i], p)[0]
        return s

    X = np.ascontiguousarray(X)
    loop(rhs, t[:2], X[:2], p)
    best = float("inf")
    for _ in range(3):
        start = time.process_time()
        loop(rhs, t, X, p)
        best = min(best, time.process_time() - start)
    return best / X.shape[0]


def cost_table(spec_path, n=N_SAME):
    """Means over the first ``n`` samples' plants of the cost of one run (module notes)."""
    import erectctl
    from erectctl.campaign import load_spec
    from erectctl.campaign.sampling import sample_parameters, sample_values
    from erectctl.simulation.closed_loop import _grid, closed_loop_problem
    from erectctl.simulation.cvode import integrate
    from erectctl.simulation.tolerances import loop_atol
    spec = load_spec(spec_path)
    values = sample_values(spec, range(n))
    nominal = erectctl.nominal_parameters()
    erectctl.simulate(LAW, 1)
    rows = []
    for v in values:
        params = sample_parameters(spec.base, spec.parameter_names, v)
        start = time.process_time()
        erectctl.simulate(LAW, 1, params=params, nominal=nominal)
        cpu = time.process_time() - start
        prob = closed_loop_problem(LAW, 1, params=params, nominal=nominal)
        t = _grid(prob.traj, None, 5e-3)
        start = time.process_time()
        res = integrate(prob.functions.rhs, prob.x0, prob.p, t, rtol=1e-6,
                        atol=loop_atol(prob.controller))
        cpu_int = time.process_time() - start
        start = time.process_time()
        prob.functions.series(t, res.x, prob.p)
        cpu_series = time.process_time() - start
        rows.append(dict(cpu=cpu, cpu_int=cpu_int, cpu_series=cpu_series,
                         n_rhs=res.stats["n_rhs"], n_rhs_jac=res.stats["n_rhs_jac"],
                         n_jac=res.stats["n_jac"], n_steps=res.stats["n_steps"],
                         rhs_cost=_rhs_cost(prob.functions.rhs, t, res.x, prob.p)))
    out = {k: statistics.mean(r[k] for r in rows) for k in rows[0]}
    out["limit"] = out["n_rhs"] * out["rhs_cost"]
    out["jacobian"] = "CVODE dense difference quotients (dq)"
    return out


def _print_costs(c, label=""):
    print(f"{label}one run ({LAW}, case 1, mean of {N_SAME} samples, CPU): simulate "
          f"{c['cpu'] * 1e3:.1f} ms = integrate {c['cpu_int'] * 1e3:.1f} + output series "
          f"{c['cpu_series'] * 1e3:.1f} + the rest "
          f"{(c['cpu'] - c['cpu_int'] - c['cpu_series']) * 1e3:.1f} ms; RHS "
          f"{c['n_rhs']:.0f} ({c['n_rhs_jac']:.0f} Jacobian columns, {c['n_jac']:.0f} "
          f"Jacobians, {c['n_steps']:.0f} steps; {c['jacobian']}); one RHS "
          f"{c['rhs_cost'] * 1e6:.2f} us -> limit {c['limit'] * 1e3:.1f} ms", flush=True)


def _children_cpu():
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _campaign(spec, out, workers, scheduler=None):
    """Wall time [s], mean wall_s of the first runs [s], errors, and the CPU time [s] of
    the worker processes that ended (the local pool's; not a Dask cluster's)."""
    from erectctl.campaign import run
    start, cpu0 = time.perf_counter(), _children_cpu()
    res = run(spec, out, workers=workers, scheduler=scheduler, progress=False, report=False)
    wall = time.perf_counter() - start
    same = res.table[res.table["sample"] < N_SAME]   # the runs of the cost table
    return wall, float(same["wall_s"].mean()), int(res.summary["errors"]), \
        _children_cpu() - cpu0


def _line(label, runs, wall, per_run, errors, cpu_ref):
    print(f"{label:<28} {wall:7.1f} s  {runs / wall:6.1f} runs/s   one run in a worker "
          f"{per_run * 1e3:6.1f} ms = {per_run / cpu_ref:4.2f} x simulate's CPU   errors "
          f"{errors}   load {os.getloadavg()[0]:.1f}", flush=True)


def _child(args):
    """One tree's measurements, as one JSON line on stdout (``--against``)."""
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        spec = tmp / "bench.toml"
        spec.write_text(spec_text(args.runs), encoding="utf-8")
        costs = cost_table(spec, args.same)
        load0 = os.getloadavg()[0]
        wall, per_run, errors, workers_cpu = _campaign(spec, tmp / "local", args.workers)
        out = dict(costs, wall=wall, per_run=per_run, errors=errors, runs=args.runs,
                   workers_cpu=workers_cpu / args.runs, load=(load0 + os.getloadavg()[0]) / 2)
    print(json.dumps(out), flush=True)


def _run_child(tree, args):
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, os.path.abspath(__file__), "--child", "--runs", str(args.runs),
           "--workers", str(args.workers), "--same", str(args.same)]
    proc = subprocess.run(cmd, cwd=str(tree), env=env, check=True, capture_output=True,
                          text=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _against(args):
    here = pathlib.Path(__file__).resolve().parents[1]
    trees = {"this tree": here, "other": pathlib.Path(args.against).resolve()}
    for name, tree in trees.items():
        head = subprocess.run(["git", "-C", str(tree), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(tree), "status", "--porcelain",
                                "--untracked-files=no"], capture_output=True,
                               text=True).stdout.strip()
        print(f"{name}: {tree} at {head}{' (with uncommitted changes)' if dirty else ''}")
    print(f"interleaved: {args.rounds} rounds of {args.runs} runs on {args.workers} local "
          f"workers per tree, the order alternating; load average before "
          f"{os.getloadavg()[0]:.2f} (2 cores)", flush=True)
    warm = argparse.Namespace(runs=4, workers=1, same=2)
    for tree in trees.values():                  # compile / load caches, not counted
        _run_child(tree, warm)
    results = {name: [] for name in trees}
    order = list(trees)
    for r in range(args.rounds):
        for name in (order if r % 2 == 0 else order[::-1]):
            res = _run_child(trees[name], args)
            results[name].append(res)
            print(f"round {r + 1} {name:<10} {res['wall']:6.1f} s  "
                  f"{res['runs'] / res['wall']:5.1f} runs/s   workers' CPU per run "
                  f"{res['workers_cpu'] * 1e3:5.1f} ms   simulate CPU "
                  f"{res['cpu'] * 1e3:5.1f} ms   RHS {res['n_rhs']:.0f}   load "
                  f"{res['load']:.1f}", flush=True)
    med = {name: {k: statistics.median(r[k] for r in rows) for k in rows[0]
                  if k != "jacobian"} for name, rows in results.items()}
    print("\nmedians over the rounds                 this tree        other")
    fields = (("runs/s (local workers)", lambda m: m["runs"] / m["wall"], "{:.1f}"),
              ("one run in a worker [ms]", lambda m: m["per_run"] * 1e3, "{:.1f}"),
              ("workers' CPU per run [ms]", lambda m: m["workers_cpu"] * 1e3, "{:.1f}"),
              ("simulate, CPU [ms]", lambda m: m["cpu"] * 1e3, "{:.1f}"),
              ("  integrate (CVODE) [ms]", lambda m: m["cpu_int"] * 1e3, "{:.1f}"),
              ("  output series [ms]", lambda m: m["cpu_series"] * 1e3, "{:.1f}"),
              ("RHS evaluations per run", lambda m: m["n_rhs"], "{:.0f}"),
              ("  of them Jacobian columns", lambda m: m["n_rhs_jac"], "{:.0f}"),
              ("Jacobians formed", lambda m: m["n_jac"], "{:.0f}"),
              ("one RHS evaluation [us]", lambda m: m["rhs_cost"] * 1e6, "{:.2f}"),
              ("limit = RHS x one [ms]", lambda m: m["limit"] * 1e3, "{:.1f}"),
              ("load average", lambda m: m["load"], "{:.1f}"))
    for label, fn, fmt in fields:
        print(f"{label:<34} {fmt.format(fn(med['this tree'])):>12} "
              f"{fmt.format(fn(med['other'])):>12}")
    a, b = med["this tree"], med["other"]
    per_round = ", ".join(f"{(x['runs'] / x['wall']) / (y['runs'] / y['wall']):.2f}"
                          for x, y in zip(results["this tree"], results["other"]))
    print(f"throughput ratio this tree / other: "
          f"{(a['runs'] / a['wall']) / (b['runs'] / b['wall']):.2f} (per round: {per_round})")
    print(f"Jacobian strategy, both: {results['this tree'][0]['jacobian']}; "
          f"load average after: {os.getloadavg()[0]:.2f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--skip-dask", action="store_true")
    parser.add_argument("--skip-cli", action="store_true")
    parser.add_argument("--against", metavar="TREE",
                        help="another checkout to compare with, interleaved (module notes)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2, help=argparse.SUPPRESS)
    parser.add_argument("--same", type=int, default=N_SAME, help=argparse.SUPPRESS)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        return _child(args)
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))   # this tree
    if args.against:
        return _against(args)
    print(f"load average before: {os.getloadavg()[0]:.2f} (2 cores)")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        spec = tmp / "bench.toml"
        spec.write_text(spec_text(args.runs), encoding="utf-8")
        costs = cost_table(spec)
        _print_costs(costs)
        for workers in (1, 2):
            wall, per_run, errors, _cpu = _campaign(spec, tmp / f"local{workers}", workers)
            _line(f"local, {workers} worker{'s' if workers > 1 else ''}", args.runs, wall,
                  per_run, errors, costs["cpu"])
        if not args.skip_dask:
            from distributed import Client, LocalCluster
            start = time.perf_counter()
            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                              dashboard_address=None, silence_logs=40) as cluster:
                with Client(cluster) as client:
                    client.wait_for_workers(2)
                    print(f"Dask LocalCluster of 2 workers started in "
                          f"{time.perf_counter() - start:.1f} s", flush=True)
                    wall, per_run, errors, _cpu = _campaign(spec, tmp / "dask", None, client)
                    _line("Dask LocalCluster, 2 workers", args.runs, wall, per_run, errors,
                          costs["cpu"])
        if not args.skip_cli:
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "erectctl", "campaign", str(spec), "--out",
                            str(tmp / "cli"), "--workers", "2", "--no-progress"], check=True,
                           stdout=subprocess.DEVNULL)
            wall = time.perf_counter() - start
            print(f"{'erectctl campaign, 2 workers':<28} {wall:7.1f} s  "
                  f"{args.runs / wall:6.1f} runs/s   end to end: fresh process, warm cache, "
                  f"table, summary and report   load {os.getloadavg()[0]:.1f}", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
