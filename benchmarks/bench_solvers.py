"""The solvers of the python-control path judged against the reference solution (not a test).

Run from the repository root::

    python benchmarks/bench_solvers.py                      # the table of the README
    python benchmarks/bench_solvers.py --write              # ... and write benchmarks/solvers.json
    python benchmarks/bench_solvers.py --readme             # README's table from solvers.json
    python benchmarks/bench_solvers.py --runs all --methods LSODA --rtols 1e-6
    python benchmarks/bench_solvers.py --converge           # the reference's own convergence
    python benchmarks/bench_solvers.py --marginal           # a sync loop near its limit
    python benchmarks/bench_solvers.py --plant              # the README's open-loop example

For each run (a paper controller or a user's controller on one case, whole
runs) and each :func:`scipy.integrate.solve_ivp` method and ``rtol`` it runs
``erectctl.simulate(..., engine="control")`` (python-control's
``input_output_response`` on ``erectctl.closed_loop``, the per-state absolute
tolerances of :func:`erectctl.simulation.solver_options`) and prints the wall
time, the right-hand-side evaluations and the deviation from
:func:`erectctl.simulation.reference_solution` of the same run (relative to the
reference's M_e, :func:`erectctl.simulation.deviation`): of M_e and of the
whole series, tracking and sync.  The compiled engine at its default is the
first row of each run.  ``--write`` stores the table in benchmarks/solvers.json,
from which the README's solver table is rendered (tests/test_engines.py checks
that the README shows it).  Wall times depend on the machine and its load;
the deviations do not.
"""

import argparse
import importlib.util
import json
import os
import platform
import sys
import time
from pathlib import Path

import erectctl
from erectctl.simulation import deviation, reference_solution
from erectctl.simulation.closed_loop import COMPILED_RTOL

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "solvers.json"
#: The runs of the default table: two of the paper's, a user's sliding-mode controller
#: with a sync term (slow and fast case), and the same with its sync loop near its limit.
DEFAULT_RUNS = ("RISE-TAS/2", "PID-CC/1", "SMC-sync/1", "SMC-sync/2", "SMC-ks100/1")
DEFAULT_METHODS = ("LSODA", "BDF", "Radau")
DEFAULT_RTOLS = (1e-6, 1e-8)


def _example(name, module):
    path = REPO / "examples" / f"{module}.py"
    spec = importlib.util.spec_from_file_location(f"example_{module}", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def user_controllers():
    """The users' controllers of the examples, by name."""
    smc = _example("SMC", "sliding_mode_sync").sliding_mode_sync
    return {"PI-CC-user": _example("PI-CC", "pi_cross_coupling").pi_cross_coupling(),
            "SMC-sync": smc(), "SMC-ks100": smc(ks=100.0)}


def resolve_runs(spec):
    users = user_controllers()
    if spec == ["all"]:
        names = erectctl.CONTROLLER_NAMES + ("PI-CC-user", "SMC-sync")
        spec = [f"{k}/{c}" for k in names for c in (1, 2)]
    runs = []
    for item in spec:
        name, case = item.split("/")
        runs.append((item, users.get(name, name), int(case)))
    return runs


def _row(label, run, ref, wall):
    d = deviation(run, ref)
    return {"run": label, "engine": run.engine, "method": None, "rtol": None, "wall_s": wall,
            "n_rhs": run.n_rhs, "ok": run.ok, "tracking_Me": run.tracking.Me,
            "sync_Me": run.sync.Me, "deviation": d.as_dict(), "worst_Me":
            max(d.tracking.Me, d.sync.Me)}


def _print(row):
    d = row["deviation"]
    solver = "cvode" if row["engine"] == "compiled" else row["method"]
    print(f"{row['run']:<14} {solver:<6} {row['rtol']:<7.0e} {row['wall_s']:8.1f} "
          f"{row['n_rhs']:>8d}  {100 * d['tracking']['Me']:8.3f} "
          f"{100 * d['tracking']['signal']:8.3f}  {100 * d['sync']['Me']:8.3f} "
          f"{100 * d['sync']['signal']:8.3f}", flush=True)


def table(runs, methods, rtols):
    print(f"{'run':<14} {'solver':<6} {'rtol':<7} {'wall[s]':>8} {'n_rhs':>8}  "
          f"{'trMe[%]':>8} {'trSig[%]':>8}  {'syMe[%]':>8} {'sySig[%]':>8}")
    rows, refs = [], {}
    for label, ctrl, case in runs:
        ref = reference_solution(ctrl, case)
        refs[label] = {"tracking_Me": ref.tracking.Me, "sync_Me": ref.sync.Me, "ok": ref.ok}
        start = time.perf_counter()
        run = erectctl.simulate(ctrl, case)
        row = _row(label, run, ref, time.perf_counter() - start) | {"rtol": COMPILED_RTOL}
        rows.append(row)
        _print(row)
        for method in methods:
            for rtol in rtols:
                start = time.perf_counter()
                run = erectctl.simulate(ctrl, case, engine="control", solver=method, rtol=rtol)
                wall = time.perf_counter() - start
                if run.t.size != ref.t.size:
                    print(f"{label:<14} {method:<6} {rtol:<7.0e} stopped at {run.t[-1]:.2f} s",
                          flush=True)
                    continue
                row = _row(label, run, ref, wall) | {"method": method, "rtol": rtol}
                rows.append(row)
                _print(row)
    return rows, refs


def converge(runs):
    """The reference against the same run ten times tighter (rtol and atol)."""
    print("reference (rtol 1e-10, atol x 1e-2) against rtol 1e-11, atol x 1e-3 [% of M_e]")
    for label, ctrl, case in runs:
        ref = reference_solution(ctrl, case)
        tight = reference_solution(ctrl, case, rtol=1e-11, atol_factor=1e-3)
        d = deviation(ref, tight)
        print(f"{label:<14} tracking M_e {100 * d.tracking.Me:.4f} series "
              f"{100 * d.tracking.signal:.4f}; sync M_e {100 * d.sync.Me:.4f} series "
              f"{100 * d.sync.signal:.4f}", flush=True)


def marginal():
    """The sliding-mode controller at ks = 100 V/m: the compiled engine against the
    reference at several tolerances."""
    mod = _example("SMC", "sliding_mode_sync")
    ctrl = mod.sliding_mode_sync(ks=100.0)
    ref = reference_solution(ctrl, 1)
    print(f"SMC-sync ks = 100 V/m, case 1: reference sync M_e {ref.sync.Me:.4f} mm")
    for rtol in (1e-6, 1e-8, 1e-10):
        for factor in (1.0, 1e-2):
            run = reference_solution(ctrl, 1, rtol=rtol, atol_factor=factor)
            d = deviation(run, ref)
            print(f"  compiled rtol {rtol:.0e} atol x {factor:g}: sync M_e {run.sync.Me:.4f} mm "
                  f"({100 * d.sync.Me:.2f} % off)", flush=True)


README = REPO / "README.md"
#: The README's generated solver table sits between these lines.
BEGIN = "<!-- solver table: generated by benchmarks/bench_solvers.py --readme -->"
END = "<!-- end solver table -->"


def _pct(x):
    return f"{100 * x:.2f}"


def render_table(data):
    """The README's table of ``data`` (the contents of benchmarks/solvers.json)."""
    lines = ["| run | solver | rtol | wall [s] | tracking M_e [%] | sync M_e [%] | "
             "sync series [%] |", "|---|---|---|---|---|---|---|"]
    for row in data["rows"]:
        solver = "CVODE (compiled)" if row["engine"] == "compiled" else row["method"]
        d = row["deviation"]
        lines.append(f"| {row['run']} | {solver} | {row['rtol']:.0e} | {row['wall_s']:.1f} | "
                     f"{_pct(d['tracking']['Me'])} | {_pct(d['sync']['Me'])} | "
                     f"{_pct(d['sync']['signal'])} |")
    lines.append("")
    plant = data.get("plant", "an unrecorded plant")
    text = f"Measured by `{data['command']}` ({data['machine']}) on {plant}."
    if plant != plant_description():
        text += (f" **Not the current plant** ({plant_description()}): the numbers describe "
                 f"that model; re-measure with `python benchmarks/bench_solvers.py --write` "
                 f"(about 25 min on an idle 2-core machine).")
    lines.append(text)
    return "\n".join(lines)


def plant_description():
    """The plant the table is measured on, as solvers.json records it: the number of
    states and the charge supply of the default :class:`erectctl.Parameters`."""
    from erectctl.model.dynamics import N_STATES
    return (f"the {N_STATES}-state plant with charge.supply = "
            f"{erectctl.Parameters().charge.supply!r}")


def readme_block(text):
    """The generated block of the README ``text`` (between :data:`BEGIN` and :data:`END`)."""
    start, end = text.index(BEGIN) + len(BEGIN), text.index(END)
    return text[start:end].strip("\n")


def write_readme():
    """Replace the README's solver table by the one rendered from benchmarks/solvers.json."""
    data = json.loads(OUT.read_text(encoding="utf-8"))
    text = README.read_text(encoding="utf-8")
    start, end = text.index(BEGIN) + len(BEGIN), text.index(END)
    tmp = README.with_suffix(".md.tmp")
    tmp.write_text(text[:start] + "\n" + render_table(data) + "\n" + text[end:],
                   encoding="utf-8")
    tmp.replace(README)
    print(f"wrote the solver table of {README.relative_to(REPO)}")


def plant_alone():
    """The README's open-loop example: 1 s of the plant at 5 V, python-control's default
    solver (RK45, scalar tolerances) against solver_options."""
    import control
    import numpy as np

    from erectctl.simulation import solver_options
    plant = erectctl.plant()
    T = np.linspace(0.0, 1.0, 11)
    x0 = erectctl.rest_state()
    print(f"1 s of erectctl.plant() at u1 = u2 = 5 V (load {os.getloadavg()[0]:.1f})")
    for label, kwargs in (("RK45 (python-control's default)", {}),
                          ("solver_options(plant)", solver_options(plant))):
        start = time.perf_counter()
        resp = control.input_output_response(plant, T, [5.0, 5.0, 0.0], x0, **kwargs)
        print(f"  {label:<32} {time.perf_counter() - start:6.1f} s, theta(1 s) = "
              f"{resp.outputs[0][-1]:.6f} rad", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", nargs="+", default=list(DEFAULT_RUNS),
                    help="NAME/CASE items or 'all' (NAME: a paper controller, PI-CC-user or "
                         "SMC-sync)")
    ap.add_argument("--methods", nargs="+", default=list(DEFAULT_METHODS))
    ap.add_argument("--rtols", nargs="+", type=float, default=list(DEFAULT_RTOLS))
    ap.add_argument("--write", action="store_true", help=f"write {OUT.relative_to(REPO)}")
    ap.add_argument("--converge", action="store_true")
    ap.add_argument("--marginal", action="store_true")
    ap.add_argument("--plant", action="store_true", help="the open-loop plant example")
    ap.add_argument("--readme", action="store_true",
                    help=f"only rewrite the README's table from {OUT.relative_to(REPO)}")
    args = ap.parse_args(argv)
    if args.readme:
        write_readme()
        return
    runs = resolve_runs(args.runs)
    if args.converge:
        converge(runs)
        return
    if args.marginal:
        marginal()
        return
    if args.plant:
        plant_alone()
        return
    rows, refs = table(runs, args.methods, args.rtols)
    if args.write:
        data = {"command": "python benchmarks/bench_solvers.py " + " ".join(argv or sys.argv[1:]),
                "plant": plant_description(),
                "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} "
                           f"cores, load {os.getloadavg()[0]:.1f}",
                "references": refs, "rows": rows}
        tmp = OUT.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
        tmp.replace(OUT)
        print(f"wrote {OUT.relative_to(REPO)}")


if __name__ == "__main__":
    main()
