"""Benchmark of the campaign engine (not a test): runs/s for 1 and 2 local workers and Dask.

Run from the repository root::

    python benchmarks/bench_campaign.py               # 1000 runs per configuration (~6 min)
    python benchmarks/bench_campaign.py --runs 200    # quicker

The campaign is the issue's: RISE-NN-TAS on case 1 (the whole erection,
33.4 s simulated), six parameters uniform within +-10 % of nominal (load.m,
load.J, load.B, load.A_f, fluid.beta_e, cylinder.Fc1), nominal model fixed.
It prints

* the reference: the mean time (wall and CPU) of a warm
  :func:`erectctl.simulate` call in this process on the plants of the first
  30 samples, and the runs/s it would give per core;
* for 1 and 2 local workers and for a Dask ``LocalCluster`` of 2 worker
  processes (one thread each): the wall time of :func:`erectctl.campaign.run`
  from the call to the written table (pool start and warm-up included;
  the Dask cluster's start is printed apart), runs/s, and the mean time of
  the same 30 runs inside a worker (their ``wall_s``: the sample's
  parameters, the nominal model, simulate, the metrics) against the
  reference;
* the command line end to end, ``erectctl campaign SPEC --workers 2`` in a
  fresh process with a warm numba cache (imports, pool, runs, table,
  summary, report);
* the load average of the machine before, after each line and after (the
  cores are shared).
"""

import argparse
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

import erectctl
from erectctl.campaign import run

PARAMETERS = ("load.m", "load.J", "load.B", "load.A_f", "fluid.beta_e", "cylinder.Fc1")


def spec_text(runs):
    lines = ["[campaign]", 'controllers = ["RISE-NN-TAS"]', "cases = [1]",
             f"samples = {runs}", "seed = 10", ""]
    for name in PARAMETERS:
        lines += [f'[uncertain."{name}"]', 'distribution = "uniform"', "low = -0.10",
                  "high = 0.10", "relative = true", ""]
    return "\n".join(lines)


#: Samples whose runs are repeated as plain simulate calls in this process.
N_SAME = 30


def reference(spec_path, n=N_SAME):
    """Mean wall and CPU time of erectctl.simulate on the first ``n`` samples' plants, in this
    process (the CPU time hardly depends on what else the shared cores run)."""
    from erectctl.campaign import load_spec
    from erectctl.campaign.sampling import sample_parameters, sample_values
    spec = load_spec(spec_path)
    values = sample_values(spec, range(n))
    nominal = erectctl.nominal_parameters()
    erectctl.simulate("RISE-NN-TAS", 1)
    times, cpu = [], []
    for v in values:
        params = sample_parameters(spec.base, spec.parameter_names, v)
        start, start_cpu = time.perf_counter(), time.process_time()
        erectctl.simulate("RISE-NN-TAS", 1, params=params, nominal=nominal)
        times.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return statistics.mean(times), statistics.mean(cpu)


def _line(label, runs, wall, res, t_ref):
    same = res.table[res.table["sample"] < N_SAME]
    per_run = float(same["wall_s"].mean())
    print(f"{label:<28} {wall:7.1f} s  {runs / wall:6.1f} runs/s   one run in a worker "
          f"{per_run * 1e3:6.1f} ms = {per_run / t_ref:4.2f} x simulate   "
          f"errors {res.summary['errors']}   load {os.getloadavg()[0]:.1f}", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--skip-dask", action="store_true")
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f} (2 cores)")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        spec = tmp / "bench.toml"
        spec.write_text(spec_text(args.runs), encoding="utf-8")
        t_ref, cpu_ref = reference(spec)
        print(f"reference: warm erectctl.simulate('RISE-NN-TAS', 1) on the plants of the first "
              f"{N_SAME} samples, in this process: {t_ref * 1e3:.1f} ms per run "
              f"(CPU {cpu_ref * 1e3:.1f} ms) -> {1 / t_ref:.1f} runs/s per core", flush=True)
        for workers in (1, 2):
            start = time.perf_counter()
            res = run(spec, tmp / f"local{workers}", workers=workers, progress=False,
                      report=False)
            _line(f"local, {workers} worker{'s' if workers > 1 else ''}", args.runs,
                  time.perf_counter() - start, res, t_ref)
        if not args.skip_dask:
            from distributed import Client, LocalCluster
            start = time.perf_counter()
            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                              dashboard_address=None, silence_logs=40) as cluster:
                with Client(cluster) as client:
                    client.wait_for_workers(2)
                    print(f"Dask LocalCluster of 2 workers started in "
                          f"{time.perf_counter() - start:.1f} s", flush=True)
                    start = time.perf_counter()
                    res = run(spec, tmp / "dask", scheduler=client, progress=False,
                              report=False)
                    _line("Dask LocalCluster, 2 workers", args.runs,
                          time.perf_counter() - start, res, t_ref)
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "erectctl", "campaign", str(spec), "--out",
                        str(tmp / "cli"), "--workers", "2", "--no-progress"], check=True,
                       stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - start
        print(f"{'erectctl campaign, 2 workers':<28} {wall:7.1f} s  {args.runs / wall:6.1f} "
              f"runs/s   end to end: fresh process, warm cache, table, summary and report   "
              f"load {os.getloadavg()[0]:.1f}", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
