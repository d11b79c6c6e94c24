"""Benchmark of one tuning trial (not a test): the wall time of one design's runs.

Run from the repository root::

    python benchmarks/bench_tune_trial.py                       # the three tunes/*.toml
    python benchmarks/bench_tune_trial.py tunes/pid_cc.toml --workers 1

For each spec it evaluates one design, the paper's gains (each design
variable at its paper value, clipped into its bounds), exactly as a trial of
:func:`erectctl.tune.run` does (:func:`erectctl.tune.evaluate.run_design` on
the campaign executor: the spec's samples, its sample time, delay and
sensors), after :func:`erectctl.tune.evaluate.warm_up` in this process (as
the study does: the forked workers start with the compiled functions
loaded), and prints

* the wall time of the trial (pool start included), the sum of the runs'
  own ``wall_s`` and the CPU time of the worker processes (which a shared,
  loaded machine inflates less than the walls);
* what a study of ``tune.trials`` trials would take at that wall, and at
  that CPU on idle cores (the held-out validation, 2 x 5 x the samples and
  the nominal plant, comes on top);
* the load average before and after (the cores are shared).
"""

import argparse
import os
import pathlib
import resource
import time

from erectctl.campaign.executors import make_executor
from erectctl.campaign.sampling import sample_values
from erectctl.controllers.gainfile import GainSet
from erectctl.tune import load_tune_spec
from erectctl.tune.evaluate import (design_chunks, design_gains, run_design, trial_campaign,
                                    warm_up)

SPECS = ("tunes/rise_tas.toml", "tunes/rise_nn_tas.toml", "tunes/pid_cc.toml")


def _paper_design(spec):
    """The paper's gains as a design: a number clipped into its bounds, an option (a
    choice) as the paper's when it is among the choices."""
    paper = GainSet().for_controller(spec.controller)

    def value(d):
        v = getattr(paper, d.name)
        if d.categorical:
            v = getattr(v, "value", v)
            if v not in d.choices:
                raise SystemExit(f"{spec.source}: the paper's {d.name} = {v!r} is not among "
                                 f"the choices {d.choices}")
            return v
        return min(max(float(v), d.low), d.high)

    return {d.name: value(d) for d in spec.design}


def _children_cpu():
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _trial(spec, executor, values):
    """(wall [s], CPU of the worker processes [s], rows) of one trial at the paper's gains."""
    campaign = trial_campaign(spec, design_gains(spec, _paper_design(spec)))
    cpu0 = _children_cpu()
    start = time.perf_counter()
    rows = run_design(campaign, design_chunks(campaign, values), executor)
    # the pool's workers have ended (joined) by now: their CPU is in RUSAGE_CHILDREN
    return time.perf_counter() - start, _children_cpu() - cpu0, rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("specs", nargs="*", default=SPECS)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    for path in args.specs:
        spec = load_tune_spec(pathlib.Path(path))
        executor = make_executor(args.workers)
        values = sample_values(spec.campaign)
        warm_up(spec)          # as erectctl.tune.run does: the forked workers start warm
        wall, cpu, rows = _trial(spec, executor, values)
        in_runs = sum(r["wall_s"] for r in rows)
        passed = sum(1 for r in rows if r["passed"])
        print(f"{path}: {spec.controller}, one trial of {len(rows)} runs on {args.workers} "
              f"workers: {wall:.1f} s wall, {in_runs:.1f} s wall inside the runs, {cpu:.1f} s "
              f"CPU of the workers ({cpu / len(rows):.2f} s per run); {passed}/{len(rows)} "
              f"passed at the paper's gains; {spec.trials} trials at this wall: "
              f"{spec.trials * wall / 60:.0f} min, at this CPU on {args.workers} idle cores: "
              f"{spec.trials * cpu / args.workers / 60:.0f} min (load {os.getloadavg()[0]:.2f})")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
