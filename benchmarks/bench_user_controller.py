"""First- against second-process time of a user's controller (issue 18, goal 3).

Each round copies ``examples/pi_cross_coupling.py`` to a fresh temporary
folder (so neither its law nor its loop has compiled code anywhere) and, in
three child processes one after the other, imports the copy and runs its
``PI_CC`` on case 1 (``erectctl.simulate(PI_CC, 1)``: what ``erectctl
simulate --controller <copy>:PI_CC --case 1`` runs; the child uses the
Python API so that a checkout without ``--controller FILE:OBJ`` is measured
the same way).

The package's own compiled code comes from the checkout's cache as for any
user who has run erectctl before (run the paper's controllers once
beforehand to warm it); only the user's law and its closed loop differ
between the processes.  Prints the wall and CPU time of each process, the
numba compilations it made (cache misses of ``erectctl._jit.dispatchers()``)
and the machine's load::

    PYTHONPATH=$PWD python benchmarks/bench_user_controller.py [--rounds N] [--repo DIR]

``--repo`` measures another checkout the same way (e.g. a main branch from
before the user laws' loop modules, where every process compiles the loop's
closures again).
"""

import argparse
import json
import os
import pathlib
import resource
import shutil
import subprocess
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parents[1]

#: The child: import the copy (a fixed module name, as the CLI's resolver gives one per
#: path), one case-1 run, then numba's compilations of the package's cached functions.
_CHILD = """
import importlib.util, json, sys
spec = importlib.util.spec_from_file_location("erectctl_bench_user_law", sys.argv[1])
module = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = module
spec.loader.exec_module(module)
import erectctl
from erectctl import _jit
res = erectctl.simulate(module.PI_CC, 1)
used = [d for d in _jit.dispatchers() if d.signatures]
print(json.dumps({"compiled": sum(sum(d.stats.cache_misses.values()) for d in used),
                  "Me": res.tracking.Me}))
"""


def _load():
    return "/".join(f"{v:.2f}" for v in os.getloadavg())


def run_once(repo, law):
    """(wall [s], CPU [s], compilations, tracking M_e [deg]) of one child process."""
    env = dict(os.environ, PYTHONPATH=str(repo))
    env.pop("NUMBA_CACHE_DIR", None)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _CHILD, str(law)], env=env, cwd=repo,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"failed ({proc.returncode}): {proc.stderr.strip()[-2000:]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, out["compiled"], out["Me"]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--repo", type=pathlib.Path, default=HERE)
    args = parser.parse_args(argv)
    repo = args.repo.resolve()
    print(f"checkout {repo}; load before {_load()}")
    print(f"{'round':>5} {'process':>8} {'wall [s]':>9} {'CPU [s]':>8} {'compiled':>9} "
          f"{'tracking M_e [deg]':>19}")
    for r in range(args.rounds):
        with tempfile.TemporaryDirectory(prefix="erectctl-user-law-") as tmp:
            law = pathlib.Path(tmp) / "pi_cc.py"
            shutil.copy(HERE / "examples" / "pi_cross_coupling.py", law)
            for k in (1, 2, 3):
                wall, cpu, compiled, me = run_once(repo, law)
                print(f"{r + 1:>5} {k:>8} {wall:>9.2f} {cpu:>8.2f} {compiled!s:>9} "
                      f"{me:>19.6f}", flush=True)
    print(f"load after {_load()}")


if __name__ == "__main__":
    main()
