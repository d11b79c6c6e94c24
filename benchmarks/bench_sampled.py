"""Cost and accuracy of sampled-data runs against the continuous loop (not a test).

Run from the repository root::

    python benchmarks/bench_sampled.py [--rtol-ref 1e-10] [--repeat 3] [--spread 1e-8,1e-12]
        [--rtol 1e-6,1e-2] [--no-where]

For RISE-TAS and PID-CC in case 1, in one process with a warm cache (each
run is done once first, to compile):

1. the wall time and right-hand-side evaluations of the continuous run
   (rtol 1e-6), of the sampled run at 1 kHz with
   ``erectctl.realistic_sensors()`` and a computation delay of T/2, of the
   same sampled run at 500 Hz and 2 kHz, and of the reference: the 1 kHz
   sampled run at ``--rtol-ref`` (the same sensors and seed, so the same
   noise sequence).  The sampled runs are repeated at each rtol of
   ``--rtol`` (CVODE, the compiled engine's integrator).  Printed: wall
   (best of ``--repeat``), RHS, the ratio of each to the continuous run,
   tracking and sync M_e and, for the 1 kHz runs, their relative
   difference to the reference (the accuracy bound of issue 18: 1 %);
2. where the evaluations go: CVODE's counters of the 1 kHz run with
   realistic sensors and tau = T/2, with tau = 0, and with ideal sensors,
   per sample (steps, RHS evaluations, error test failures, LU set-ups,
   Jacobians formed), beside the continuous run's per 1 ms of simulated time;
3. with ``--spread``, the 1 kHz reference again at each listed rtol: how far
   the tight references' M_e lie from one another (the conditioning of the
   metric: an integrator cannot be held closer to "the" reference than the
   references are to one another).
"""

import argparse
import math
import pathlib
import sys
import time

__all__ = ["main"]

CASE = 1
LAWS = ("RISE-TAS", "PID-CC")
RATES_HZ = (500.0, 1000.0, 2000.0)


def _run(law, *, repeat, **kwargs):
    import erectctl
    best, res = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        res = erectctl.simulate(law, CASE, **kwargs)
        best = min(best, time.perf_counter() - start)
    return best, res


def _sampled(rate_hz, *, delay_fraction=0.5, ideal=False):
    import erectctl
    T = 1.0 / rate_hz
    sensors = erectctl.Sensors() if ideal else erectctl.realistic_sensors()
    return dict(sample_time=T, delay=delay_fraction * T, sensors=sensors)


def _cost_table(args):
    print(f"{'law':9s} {'run':32s} {'wall [s]':>9s} {'RHS':>9s} {'wall/cont':>9s} "
          f"{'RHS/cont':>9s} {'track Me':>10s} {'sync Me':>10s} {'d track':>8s} "
          f"{'d sync':>8s}")
    import erectctl
    for law in LAWS:
        runs = [("continuous", {}, args.repeat)]
        for rtol in args.rtol:
            runs += [(f"rtol {rtol:g} {r:g} Hz", dict(_sampled(r), rtol=rtol), args.repeat)
                     for r in RATES_HZ]
        runs.append((f"ref 1 kHz rtol {args.rtol_ref:g}",
                     dict(_sampled(1000.0), rtol=args.rtol_ref), 1))
        for _name, kw, _rep in runs:                      # compile, warm the cache
            erectctl.simulate(law, CASE, t_final=0.5, **kw)
        out = {name: _run(law, repeat=rep, **kw) for name, kw, rep in runs}
        wall0, res0 = out["continuous"]
        _, ref = out[runs[-1][0]]
        for name, (wall, res) in out.items():
            line = (f"{law:9s} {name:32s} {wall:9.3f} {res.n_rhs:9d} {wall / wall0:9.2f} "
                    f"{res.n_rhs / res0.n_rhs:9.2f} {res.tracking.Me:10.5f} "
                    f"{res.sync.Me:10.5f}")
            if name.endswith(" 1000 Hz"):
                dt = abs(res.tracking.Me / ref.tracking.Me - 1.0)
                ds = abs(res.sync.Me / ref.sync.Me - 1.0)
                line += f" {100 * dt:7.3f}% {100 * ds:7.3f}%"
            print(line, flush=True)


def _where_table():
    """CVODE's counters per sample (module notes, 2)."""
    from erectctl.simulation.closed_loop import DT_OUT, _grid, closed_loop_problem
    from erectctl.simulation.cvode import integrate
    from erectctl.simulation.sampled import run_sampled
    from erectctl.simulation.tolerances import loop_atol, plant_atol
    print(f"\n{'law':9s} {'1 kHz run':30s} {'per':>7s} {'steps':>7s} {'RHS':>7s} "
          f"{'err fails':>9s} {'LU setups':>9s} {'Jacobians':>9s} {'of them reused':>14s}")
    for law in LAWS:
        prob = closed_loop_problem(law, CASE)
        t = _grid(prob.traj, None, DT_OUT)
        res = integrate(prob.functions.rhs, prob.x0, prob.p, t, rtol=1e-6,
                        atol=loop_atol(prob.controller))
        n_ms = t[-1] / 1e-3
        s = res.stats
        print(f"{law:9s} {'continuous (rtol 1e-6)':30s} {'1 ms':>7s} "
              f"{s['n_steps'] / n_ms:7.2f} {s['n_rhs'] / n_ms:7.2f} "
              f"{s['n_err_fails'] / n_ms:9.3f} {s['n_setups'] / n_ms:9.3f} "
              f"{s['n_jac'] / n_ms:9.4f} {'':>14s}")
        for label, kw in (("realistic sensors, tau = T/2", _sampled(1000.0)),
                          ("realistic sensors, tau = 0", _sampled(1000.0, delay_fraction=0.0)),
                          ("ideal sensors, tau = T/2", _sampled(1000.0, ideal=True))):
            run_sampled(prob, t[:20], sample_time_s=kw["sample_time"], delay=kw["delay"],
                        sensors=kw["sensors"], rtol=1e-6, atol_plant=plant_atol())
            run = run_sampled(prob, t, sample_time_s=kw["sample_time"], delay=kw["delay"],
                              sensors=kw["sensors"], rtol=1e-6, atol_plant=plant_atol())
            s, k = run.stats, max(run.samples, 1)
            print(f"{law:9s} {label:30s} {'sample':>7s} {s['n_steps'] / k:7.2f} "
                  f"{s['n_rhs'] / k:7.2f} {s['n_err_fails'] / k:9.3f} "
                  f"{s['n_setups'] / k:9.3f} {s['n_jac'] / k:9.4f} "
                  f"{s['n_jac_reused'] / k:14.4f}", flush=True)


def _spread_table(rtols, rtol_ref):
    import erectctl
    print(f"\n{'law':9s} {'1 kHz reference':22s} {'RHS':>9s} {'track Me':>10s} {'sync Me':>10s}")
    for law in LAWS:
        rows = []
        for rtol in sorted({*rtols, rtol_ref}, reverse=True):
            res = erectctl.simulate(law, CASE, rtol=rtol, **_sampled(1000.0))
            rows.append((rtol, res))
            print(f"{law:9s} {f'rtol {rtol:g}':22s} {res.n_rhs:9d} {res.tracking.Me:10.5f} "
                  f"{res.sync.Me:10.5f}", flush=True)
        tr = [r.tracking.Me for _, r in rows]
        sy = [r.sync.Me for _, r in rows]
        print(f"{law:9s} {'spread (max/min - 1)':22s} {'':9s} "
              f"{100 * (max(tr) / min(tr) - 1):9.2f}% {100 * (max(sy) / min(sy) - 1):9.2f}%")


def _rtols(ap, option, text):
    """The comma-separated positive rtols of ``option`` (an argparse error otherwise)."""
    try:
        rtols = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        rtols = []
    if not rtols or not all(math.isfinite(r) and r > 0 for r in rtols):
        ap.error(f"{option} must list positive rtols, got {text!r}")
    return rtols


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rtol-ref", type=float, default=1e-10)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--spread", default="",
                    help="comma-separated rtols of extra 1 kHz references (module notes, 3)")
    ap.add_argument("--rtol", default="1e-6",
                    help="comma-separated rtols of the sampled runs")
    ap.add_argument("--no-where", action="store_true",
                    help="leave out the table of CVODE's counters (module notes, 2)")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))   # this tree
    args.rtol = _rtols(ap, "--rtol", args.rtol)
    _cost_table(args)
    if not args.no_where:
        _where_table()
    if args.spread:
        _spread_table(_rtols(ap, "--spread", args.spread), args.rtol_ref)


if __name__ == "__main__":
    main()
