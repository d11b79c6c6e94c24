"""Cost and accuracy of sampled-data runs against the continuous loop (not a test).

Run from the repository root::

    python benchmarks/bench_sampled.py [--rtol-ref 1e-10] [--repeat 3]

For RISE-TAS and PID-CC in case 1, in one process with a warm cache (each
run is done once first, to compile): the wall time and right-hand-side
evaluations of the continuous run (rtol 1e-6), of the sampled run at 1 kHz
with ``erectctl.realistic_sensors()`` and a computation delay of T/2, of the
same sampled run at 500 Hz and 2 kHz, and of the reference: the 1 kHz
sampled run at ``--rtol-ref`` (the same sensors and seed, so the same noise
sequence).  Printed: wall (best of ``--repeat``), RHS, the ratio of each to
the continuous run, tracking and sync M_e and, for the 1 kHz run, their
relative difference to the reference (the accuracy bound of issue 18: 1 %).
"""

import argparse
import time

import erectctl

__all__ = ["main"]

CASE = 1
LAWS = ("RISE-TAS", "PID-CC")
RATES_HZ = (500.0, 1000.0, 2000.0)


def _run(law, *, repeat, **kwargs):
    best, res = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        res = erectctl.simulate(law, CASE, **kwargs)
        best = min(best, time.perf_counter() - start)
    return best, res


def _sampled(rate_hz):
    T = 1.0 / rate_hz
    return dict(sample_time=T, delay=T / 2, sensors=erectctl.realistic_sensors())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rtol-ref", type=float, default=1e-10)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"{'law':9s} {'run':22s} {'wall [s]':>9s} {'RHS':>9s} {'wall/cont':>9s} "
          f"{'RHS/cont':>9s} {'track Me':>10s} {'sync Me':>10s} {'d track':>8s} "
          f"{'d sync':>8s}")
    for law in LAWS:
        runs = [("continuous", {}, args.repeat)]
        runs += [(f"sampled {r:g} Hz", _sampled(r), args.repeat) for r in RATES_HZ]
        runs.append((f"ref 1 kHz rtol {args.rtol_ref:g}",
                     dict(_sampled(1000.0), rtol=args.rtol_ref), 1))
        for _name, kw, _rep in runs:                      # compile, warm the cache
            erectctl.simulate(law, CASE, t_final=0.5, **kw)
        out = {name: _run(law, repeat=rep, **kw) for name, kw, rep in runs}
        wall0, res0 = out["continuous"]
        _, ref = out[runs[-1][0]]
        for name, (wall, res) in out.items():
            line = (f"{law:9s} {name:22s} {wall:9.3f} {res.n_rhs:9d} {wall / wall0:9.2f} "
                    f"{res.n_rhs / res0.n_rhs:9.2f} {res.tracking.Me:10.5f} "
                    f"{res.sync.Me:10.5f}")
            if name == "sampled 1000 Hz":
                dt = abs(res.tracking.Me / ref.tracking.Me - 1.0)
                ds = abs(res.sync.Me / ref.sync.Me - 1.0)
                line += f" {100 * dt:7.3f}% {100 * ds:7.3f}%"
            print(line, flush=True)


if __name__ == "__main__":
    main()
