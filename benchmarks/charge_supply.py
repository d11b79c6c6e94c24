"""What the limited charge supply changes in the eight paper runs.

For the four paper controllers on both erection cases (compiled engine, the
defaults of :func:`erectctl.simulate`) this prints, for the limited charge
supply (the default, ``charge.supply = "limited"``) and for the unlimited
idealisation (``"unlimited"``, the earlier model), the tracking M_e [deg]
and sync M_e [mm], and the charge flow of each cylinder's circuit (charge
checks plus shuttle, into the lines [L/min]): its peak in motion (outside
+-0.5 s of the stage change) and at the stage change (within it), beside
the charge pump's flow; the peak make-up flow from tank through the
anti-cavitation checks (what the charge circuit does not give) and the
lowest chamber and charge pressures [MPa].  With ``--baseline FILE.npz`` (a file of
``benchmarks/paper_runs_identity.py --save``) it also prints the M_e of the
saved runs, the "before" of a change::

    PYTHONPATH=$PWD python benchmarks/charge_supply.py --baseline /work/baseline/ref-ef02a1f.npz

The stage change is the first time the first stage of cylinder 1 reaches
its stroke (``s1 >= cylinder.stroke1``).
"""

import argparse
import sys

import numpy as np

import erectctl
from erectctl.model import dynamics as dyn

CONTROLLERS = ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC")
#: Half width of the stage-change window [s].
WINDOW = 0.5
#: m^3/s -> L/min.
LPM = 6e4


def charge_flows(result, params, makeup=False):
    """Flow of each cylinder's charge circuit into its lines at every sample [m^3/s].

    Returns an array (n, 2): charge checks plus shuttle of cylinders 1, 2
    (with ``makeup``, the anti-cavitation checks' flow from tank instead),
    from :func:`erectctl.model.dynamics.charge_circuit_flows` at the recorded
    states (the flows the pressures integrated).
    """
    p = params.packed()
    row = 3 if makeup else 0
    return np.array([dyn.charge_circuit_flows(np.ascontiguousarray(x), p)[row]
                     for x in np.asarray(result.states)[:, :dyn.N_STATES]])


def peaks(result, params):
    """(peak in motion, peak at the stage change) of the charge flow [L/min]."""
    q = charge_flows(result, params).max(axis=1) * LPM
    t = np.asarray(result.t)
    hit = np.flatnonzero(np.asarray(result.signals["s1"]) >= params.cylinder.stroke1)
    near = np.abs(t - t[hit[0]]) <= WINDOW if hit.size else np.zeros(t.size, bool)
    return float(q[~near].max()), float(q[near].max()) if near.any() else float("nan")


def baseline_me(path):
    """{(case, controller): (tracking M_e [deg], sync M_e [mm])} of a saved file."""
    ref = np.load(path)
    return {(case, name): (float(np.max(np.abs(np.degrees(
        ref[f"case{case}/{name}/signal/tracking_error"])))),
        float(np.max(np.abs(ref[f"case{case}/{name}/signal/sync_error"]))) * 1e3)
        for case in (1, 2) for name in CONTROLLERS}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", metavar="FILE.npz")
    args = ap.parse_args(argv)
    before = baseline_me(args.baseline) if args.baseline else {}
    limited = erectctl.Parameters()
    unlimited = limited.replace(charge={"supply": "unlimited"})
    print(f"charge pump: {limited.charge.flow * LPM:.1f} L/min per circuit "
          f"(displacement {limited.charge.displacement:g} m^3/rev at {limited.charge.speed:g} "
          f"rpm), accumulator gas volume {limited.charge.acc_volume:g} m^3")
    head = ("case | controller | supply | tracking M_e [deg] | sync M_e [mm] | "
            "charge flow peak in motion [L/min] | at the stage change [L/min] | "
            "make-up peak [L/min] | lowest chamber / charge pressure [MPa]")
    print(head)
    print("|".join(["---"] * 9))
    for case in (1, 2):
        for name in CONTROLLERS:
            if (case, name) in before:
                tr, sy = before[(case, name)]
                print(f"{case} | {name} | baseline file | {tr:.5g} | {sy:.5g} | | | | ")
            for label, params in (("unlimited", unlimited), ("limited", limited)):
                r = erectctl.simulate(name, case=case, params=params)
                motion, stage = peaks(r, params)
                mk = charge_flows(r, params, makeup=True).max() * LPM
                X = np.asarray(r.states)
                low = X[:, [dyn.cylinder_offset(k) + j for k in (0, 1) for j in (2, 3)]].min()
                pc = X[:, [dyn.charge_offset(0), dyn.charge_offset(1)]].min()
                print(f"{case} | {name} | {label} | {r.tracking.Me:.5g} | {r.sync.Me:.5g} | "
                      f"{motion:.1f} | {stage:.1f} | {mk:.1f} | {low * 1e-6:.3f} / "
                      f"{pc * 1e-6:.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
