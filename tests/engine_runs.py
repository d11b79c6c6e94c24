"""The whole runs that tests/test_engines.py judges, computed in a child process.

``python tests/engine_runs.py OUT.json`` runs each of :data:`RUNS` on both
engines at their defaults and as :func:`erectctl.simulation.reference_solution`,
and writes, per run, each engine's :func:`erectctl.simulation.deviation` from
the reference and the final times of the three runs.  test_engines.py starts
it once the suite is collected (``start_in_background``, tests/conftest.py),
so that the python-control engine's slow whole runs go on beside the rest of
the suite, and reads the file when its tests run.
"""

import dataclasses
import json
import pathlib
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]

__all__ = ["RUNS", "judge", "main"]

RUNS = [(kind, case) for kind in ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC")
        for case in (1, 2)] + [("SMC-sync", 1)]


def _smc():
    from helpers import load_module
    return load_module("examples/sliding_mode_sync.py",
                       "example_sliding_mode_sync").sliding_mode_sync()


def judge(kind, case):
    """{"deviation": {engine: Deviation as a dict}, "t_end": {engine or "reference": t},
    "error": {engine: the exception a run raised}, "failed": {engine: the messages of
    the fatal integration_failed warnings of a run that stopped early}}."""
    import erectctl
    from erectctl.simulation import ENGINES, deviation, reference_solution
    ctrl = _smc() if kind == "SMC-sync" else kind
    ref = reference_solution(ctrl, case)
    out = {"deviation": {}, "t_end": {"reference": float(ref.t[-1])}}
    out["error"], out["failed"] = {}, {}
    for engine in ENGINES:
        try:
            run = erectctl.simulate(ctrl, case, engine=engine)
        except Exception as exc:            # recorded: the test names it
            out["error"][engine] = f"{type(exc).__name__}: {exc}"
            continue
        out["t_end"][engine] = float(run.t[-1])
        failed = [w.message for w in run.warnings if w.kind == "integration_failed"]
        if failed:                          # a run that stopped early: no deviation
            out["failed"][engine] = failed
            continue
        out["deviation"][engine] = dataclasses.asdict(deviation(run, ref))
    return out


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    target = pathlib.Path(argv[0])
    result = {f"{kind}/{case}": judge(kind, case) for kind, case in RUNS}
    tmp = target.with_suffix(".tmp")
    tmp.write_text(json.dumps(result), encoding="utf-8")
    tmp.replace(target)


if __name__ == "__main__":
    main()
