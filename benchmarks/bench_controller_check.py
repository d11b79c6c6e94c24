"""Benchmark of the law check made when a Controller is made (not a test).

Run from the repository root::

    python benchmarks/bench_controller_check.py            # 5 fresh processes per line

:func:`erectctl.controllers.protocol.check_law_bounds` calls each law once
(ten times, on NaN/0.5/-1e6-tailed buffers) when its :class:`erectctl.Controller`
is made.  The first call of a law in a process loads its compiled code from
the disk cache (the same code the python-control engine and
``Controller.evaluate`` use).  This script makes the paper's four controllers
and the adaptive-allocation RISE-TAS in fresh processes on a warm cache and
prints, per controller, the median time spent in the check and the median
time of making all five with the check and with it replaced by a no-op.  The
first run of the script fills the cache (compiles); it is not counted.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

__all__ = ["main"]

REPO = Path(__file__).resolve().parents[1]

_CHILD = r"""
import json, sys, time
from erectctl.controllers import paper, protocol
real = protocol.check_law_bounds
spent = {}
def timed(ctrl):
    start = time.perf_counter()
    real(ctrl)
    spent[ctrl.name] = time.perf_counter() - start
protocol.check_law_bounds = timed if sys.argv[1] == "on" else (lambda ctrl: None)
start = time.perf_counter()
for kind in ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC"):
    paper.paper_controller(kind)
paper.paper_controller("RISE-TAS", allocation="adaptive")
print(json.dumps({"total": time.perf_counter() - start, "check": spent}))
"""


def _child(mode):
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, "-c", _CHILD, mode], env=env, check=True,
                         capture_output=True, text=True, cwd=REPO).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="fresh processes per mode")
    args = parser.parse_args(argv)
    _child("on")                                     # warm the cache
    on = [_child("on") for _ in range(args.repeat)]
    off = [_child("off") for _ in range(args.repeat)]
    for name in on[0]["check"]:
        ms = statistics.median(run["check"][name] for run in on) * 1e3
        print(f"check of {name:26s} {ms:7.2f} ms (median of {args.repeat} processes)")
    for label, runs in (("with the check", on), ("without", off)):
        total = statistics.median(run["total"] for run in runs)
        print(f"making the five controllers {label:15s} {total:6.3f} s")


if __name__ == "__main__":
    main()
