"""What the committed tuning studies' design spaces must hold (not a test): two sweeps.

Run from the repository root::

    python benchmarks/design_space.py                 # both sweeps, 2 processes
    python benchmarks/design_space.py --workers 1

Both on the nominal plant, case 1, at 1 kHz with ``erectctl.realistic_sensors()``
and a delay of T/2, as ``tunes/*.toml`` run their trials (CVODE rtol 1e-3),
and print Markdown tables (benchmarks/README.md keeps the output):

1. **The collision compensation of the RISE laws** (``Gains.collision``, the
   paper's other gains): the tracking and sync M_e, whether the load passed
   the full stroke after the end of the reference, and when a relief valve
   opened.  The reference ends at 90 deg, which is the full stroke; the
   paper's reading of its collision term (``"paper"``) has no in-position
   unloading, so a load pushed a few encoder counts past the reference
   presses into the extended stops and the RISE integral winds the pressure
   up to the relief valves.
2. **PID-CC over kP, kI / kP, kD and kC** (a grid): the smallest tracking
   M_e of the designs that complete and open no relief valve, with kD up to
   20 V s/rad (the committed study's earlier bound) and beyond.
"""

import argparse
import itertools
import math
from multiprocessing import Pool

import erectctl
from erectctl import Gains, PIDGains

KW = dict(sample_time=1e-3, delay=5e-4, rtol=1e-3)
COLLISION = ("off", "paper", "events", "full")
GRID = dict(kP=(20, 40, 60, 80, 100, 120, 140, 170, 200), ratio=(0.0, 1.0, 4.6),
            kD=(5, 10, 20, 40, 80, 160), kC=(0.3, 1.0, 3.0, 10.0))


def _warnings(result, kind):
    return [w for w in result.warnings if w.kind == kind]


def _collision_run(args):
    law, mode = args
    gains = Gains(collision=mode, gamma=20.0) if law == "RISE-NN-TAS" else Gains(collision=mode)
    r = erectctl.simulate(law, 1, gains=gains, sensors=erectctl.realistic_sensors(), **KW)
    cyl = erectctl.Parameters().cylinder             # the nominal plant's
    full = cyl.stroke1 + cyl.stroke2
    after = r.t > r.t_end
    passed = bool(max(r.signals["xp1"][after].max(), r.signals["xp2"][after].max()) > full)
    relief = [w.time for w in _warnings(r, "relief_open")]
    return law, mode, r.ok, r.tracking.Me, r.sync.Me, passed, relief, r.t_end


def _pid_run(args):
    kP, ratio, kD, kC = args
    try:
        r = erectctl.simulate("PID-CC", 1, gains=PIDGains(kP=kP, kI=kP * ratio, kD=kD, kC=kC),
                              sensors=erectctl.realistic_sensors(), **KW)
    except erectctl.ParameterError:
        return args, False, math.nan, math.nan
    good = r.ok and not _warnings(r, "relief_open")
    return args, good, r.tracking.Me, r.sync.Me


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    with Pool(args.workers) as pool:
        coll = pool.map(_collision_run, [(law, m) for law in ("RISE-TAS", "RISE-NN-TAS")
                                         for m in COLLISION])
        grid = list(itertools.product(GRID["kP"], GRID["ratio"], GRID["kD"], GRID["kC"]))
        pid = pool.map(_pid_run, grid, chunksize=4)
    print("Nominal plant, case 1, 1 kHz, realistic_sensors(), delay T/2, CVODE rtol 1e-3; "
          "the paper's gains (RISE-NN-TAS with gamma = 20).\n")
    print("| controller | collision | ok | tracking M_e [deg] | sync M_e [mm] | "
          "past the full stroke after the reference | relief opens at [s] |")
    print("|---|---|---|---|---|---|---|")
    for law, mode, ok, tr, sy, passed, relief, t_end in coll:
        times = ", ".join(f"{t:.2f}" for t in relief) or "never"
        print(f"| {law} | {mode} | {ok} | {tr:.3g} | {sy:.3g} | {'yes' if passed else 'no'} "
              f"| {times} (reference ends {t_end:.2f}) |")
    print(f"\nPID-CC on the grid kP in {GRID['kP']}, kI / kP in {GRID['ratio']}, kD in "
          f"{GRID['kD']}, kC in {GRID['kC']} ({len(pid)} designs): the five of least "
          f"tracking M_e among those that complete with no relief opening.\n")
    print("| kD range [V s/rad] | designs without relief | kP | kI | kD | kC | "
          "tracking M_e [deg] | sync M_e [mm] |")
    print("|---|---|---|---|---|---|---|---|")
    for label, keep in (("<= 20", lambda kD: kD <= 20), ("> 20", lambda kD: kD > 20)):
        good = sorted((p for p in pid if p[1] and keep(p[0][2])), key=lambda p: p[2])
        for (kP, ratio, kD, kC), _ok, tr, sy in good[:5]:
            print(f"| {label} | {len(good)} | {kP} | {kP * ratio:.4g} | {kD} | {kC} | "
                  f"{tr:.3g} | {sy:.3g} |")


if __name__ == "__main__":
    main()
