"""Bit-for-bit identity of the eight paper runs across a change.

The four paper controllers on both erection cases (compiled engine, the
defaults of :func:`erectctl.simulate`), plus the sampled loop of RISE-TAS
and PID-CC in case 1 (1 kHz, delay T/2, :func:`erectctl.realistic_sensors`),
are run and every recorded signal and state is saved (``--save``) or compared
with a saved file using :func:`numpy.array_equal` (``--compare``).  Run
``--save`` on the commit before a refactoring and ``--compare`` after it::

    git stash; python benchmarks/paper_runs_identity.py --save /tmp/ref.npz
    git stash pop; python benchmarks/paper_runs_identity.py --compare /tmp/ref.npz

Exit status 0 when every array is identical, 1 otherwise (each differing
array is named with its largest difference).
"""

import argparse
import sys

import numpy as np

import erectctl

CONTROLLERS = ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC")
SAMPLED = ("RISE-TAS", "PID-CC")


def runs():
    """Yield ``(key, result)`` for every run the identity is checked on."""
    for case in (1, 2):
        for name in CONTROLLERS:
            yield f"case{case}/{name}", erectctl.simulate(name, case=case)
    for name in SAMPLED:
        yield f"sampled/case1/{name}", erectctl.simulate(
            name, case=1, sample_time=1e-3, delay=5e-4,
            sensors=erectctl.realistic_sensors())


def arrays():
    """Every signal, the states and the time grid of every run, by key."""
    out = {}
    for key, res in runs():
        out[f"{key}/t"] = np.asarray(res.t)
        for name, value in res.signals.items():
            out[f"{key}/signal/{name}"] = np.asarray(value)
        if res.states is not None:
            out[f"{key}/states"] = np.asarray(res.states)
        print(f"{key}: tracking M_e {res.tracking.Me:.6g} deg, "
              f"sync M_e {res.sync.Me:.6g} mm", file=sys.stderr)
    return out


def compare(path):
    """Compare the runs with the file ``path``; return the number of differences."""
    ref = dict(np.load(path))
    new = arrays()
    bad = 0
    for key in sorted(set(ref) | set(new)):
        if key not in ref or key not in new:
            print(f"{key}: only in {'the reference' if key in ref else 'this run'}")
            bad += 1
        elif not np.array_equal(ref[key], new[key]):
            a, b = ref[key], new[key]
            diff = (np.nanmax(np.abs(a - b)) if a.shape == b.shape
                    else f"shape {a.shape} != {b.shape}")
            print(f"{key}: differs (max |diff| {diff})")
            bad += 1
    print(f"{len(new)} arrays compared, {bad} differ")
    return bad


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = ap.add_mutually_exclusive_group(required=True)
    group.add_argument("--save", metavar="FILE.npz")
    group.add_argument("--compare", metavar="FILE.npz")
    args = ap.parse_args(argv)
    if args.save:
        np.savez_compressed(args.save, **arrays())
        return 0
    return 1 if compare(args.compare) else 0


if __name__ == "__main__":
    sys.exit(main())
