"""The times the README states, measured as a reader would meet them.

Each measurement runs the command in a child process with its own empty
numba cache folder (``NUMBA_CACHE_DIR``), so "first run" means a first run,
and prints its wall time with the machine's load average before and after::

    python benchmarks/bench_readme_times.py            # all of them
    python benchmarks/bench_readme_times.py --quick    # the simulate lines only

Measured:

* ``erectctl simulate --case 1 --controller all --json``, first run (it
  compiles the equations) and second run (numba's cache on disk);
* ``erectctl precompile`` into an empty cache.

The suite's time is printed by ``python -m pytest --durations=30`` itself and
is not repeated here.
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time


def _load():
    return "/".join(f"{v:.2f}" for v in os.getloadavg())


def timed(argv, cache):
    """Wall time [s] of ``python -m erectctl argv`` with numba's cache in ``cache``."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    before = _load()
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "erectctl", *argv], env=env,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode not in (0, 3):
        raise SystemExit(f"erectctl {' '.join(argv)} failed ({proc.returncode}): "
                         f"{proc.stderr[-2000:]}")
    print(f"{wall:8.1f} s  erectctl {' '.join(argv):<55} load {before} -> {_load()}")
    return wall


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the simulate lines only")
    args = ap.parse_args(argv)
    print(f"{os.cpu_count()} cores, Python {sys.version.split()[0]}")
    with tempfile.TemporaryDirectory() as cache:
        simulate = ["simulate", "--case", "1", "--controller", "all", "--json"]
        timed(simulate, cache)
        timed(simulate, cache)
    if not args.quick:
        with tempfile.TemporaryDirectory() as cache:
            timed(["precompile"], cache)
    return 0


if __name__ == "__main__":
    sys.exit(main())
