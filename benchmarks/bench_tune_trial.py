"""Benchmark of one tuning trial (not a test): the wall time of one design's runs.

Run from the repository root::

    python benchmarks/bench_tune_trial.py                       # the three tunes/*.toml
    python benchmarks/bench_tune_trial.py tunes/pid_cc.toml --workers 1

For each spec it evaluates one design, the paper's gains (each design
variable at its paper value, clipped into its bounds), exactly as a trial of
:func:`erectctl.tune.run` does (:func:`erectctl.tune.evaluate.run_design` on
the campaign executor: the spec's samples, its sample time, delay and
sensors), after one warm-up trial so that numba's cache is loaded in the
workers, and prints

* the wall time of the trial (pool start included) and the sum of the runs'
  own ``wall_s`` (the CPU the runs took);
* what a study of ``tune.trials`` trials would take at that wall (the
  held-out validation, 3 x 5 x the samples, comes on top);
* the load average before and after (the cores are shared).
"""

import argparse
import dataclasses
import os
import pathlib
import time

from erectctl.campaign.executors import make_executor
from erectctl.campaign.sampling import sample_values
from erectctl.controllers.gainfile import GainSet
from erectctl.tune import load_tune_spec
from erectctl.tune.evaluate import design_campaign, design_chunks, design_gains, run_design

SPECS = ("tunes/rise_tas.toml", "tunes/rise_nn_tas.toml", "tunes/pid_cc.toml")


def _paper_design(spec):
    paper = GainSet().for_controller(spec.controller)
    return {d.name: min(max(float(getattr(paper, d.name)), d.low), d.high) for d in spec.design}


def _trial(spec, executor, values):
    campaign = design_campaign(spec.campaign, design_gains(spec, _paper_design(spec)))
    start = time.perf_counter()
    rows = run_design(campaign, design_chunks(campaign, values), executor)
    return time.perf_counter() - start, rows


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
        # warm-up: the same scenario set on two samples loads numba's cache in the workers
        small = design_campaign(dataclasses.replace(spec.campaign, samples=2, chunk=1),
                                GainSet())
        run_design(small, design_chunks(small), executor)
        wall, rows = _trial(spec, executor, values)
        cpu = sum(r["wall_s"] for r in rows)
        passed = sum(1 for r in rows if r["passed"])
        print(f"{path}: {spec.controller}, one trial of {len(rows)} runs on {args.workers} "
              f"workers: {wall:.1f} s wall, {cpu:.1f} s in the runs ({cpu / len(rows):.2f} s "
              f"per run), {passed}/{len(rows)} passed at the paper's gains; "
              f"{spec.trials} trials: {spec.trials * wall / 60:.0f} min "
              f"(load {os.getloadavg()[0]:.2f})")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
