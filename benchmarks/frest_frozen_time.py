"""The in-motion linear model against the loop's own Jacobian as the case-1 run passes an angle.

The in-motion model of :func:`erectctl.analysis.margins` is taken at the
steady passage of the angle (:func:`erectctl.analysis.operating.motion_point`,
its velocities set to 0 and the Coulomb slopes by factors).  This script
linearises the closed loop at the state the compiled case-1 run actually has
when its reference passes the angle (plant and controller state, the run's
reference and its speeds: the frozen-time Jacobian of the time-varying
loop), breaks it at the plant input like ``margins`` and prints both common
loops at the lines of ``estimate_frequency_response`` in motion, with their
phase margins::

    PYTHONPATH=$PWD python benchmarks/frest_frozen_time.py --controller RISE-TAS --angle 30

Measured (RISE-TAS, 30 deg, limited supply): PM 4.96 deg frozen-time against
4.95 deg for the in-motion model, every line within 0.07 dB and, from 6 rad/s
up, 0.7 deg of each other (2.7 deg at 2 rad/s); the hold's pressures gave
16.92 deg.  At 2 rad/s both read 62.3 dB where the loop measured in motion
reads 47.7 dB (docs/frest.md): not the operating point.
"""

import argparse
import math
import sys

import numpy as np

import erectctl
from erectctl.analysis import margins
from erectctl.analysis.frequency import scaled_realisation, siso_loops
from erectctl.analysis.frest import default_frequencies
from erectctl.analysis.linear import scaled_jacobian
from erectctl.analysis.nonsmooth import reference_speed
from erectctl.analysis.operating import (REDUCED_INDEX, REDUCED_STATE_NAMES, REL_STEP,
                                         STATE_SCALE, typical_scales)
from erectctl.controllers.nominal import resolve_models
from erectctl.controllers.trajectory import TrajectorySpec, build_trajectory
from erectctl.model.dynamics import N_STATES, plant_rhs
from erectctl.model.sensors import N_MEASUREMENTS, true_measurements
from erectctl.simulation.closed_loop import resolve_controller


def frozen_time_loop(controller, angle):
    """(A, B, C, D) of the loop broken at u, scaled, at the run's state passing ``angle`` [rad]."""
    params, nominal = resolve_models(None, None)
    traj = build_trajectory(TrajectorySpec.for_case(1, nominal))
    ctrl = resolve_controller(controller, params, nominal, traj=traj)
    t_pass, _speed = reference_speed(angle, nominal)
    run = erectctl.simulate(controller, case=1, t_final=t_pass, dt=t_pass / 2000, rtol=1e-10,
                            disturbance=False)
    X = np.asarray(run.states)[-1]
    x, xc = X[:N_STATES].copy(), X[N_STATES:].copy()
    s = run.signals
    ref = np.array([s[k][-1] for k in ("x1d", "dx1d", "ddx1d", "dddx1d")])
    p = params.packed()
    full = np.empty(N_MEASUREMENTS)
    index = ctrl.measurement_index
    keep = np.array([ctrl.states.index(n) for n in ctrl.linear_states])
    n, m = REDUCED_INDEX.size, keep.size

    def split(z):
        xx, cc = x.copy(), xc.copy()
        xx[REDUCED_INDEX], cc[keep] = z[:n], z[n:n + m]
        return xx, cc

    def law(xx, cc):
        true_measurements(np.ascontiguousarray(xx), p, full)
        y, dxc = ctrl.evaluate(t_pass, cc, ref, full[index])
        return y[:2].copy(), dxc

    def rhs(z):
        xx, cc = split(z)
        return np.concatenate([plant_rhs(t_pass, xx, z[n + m], z[n + m + 1], 0.0, p)
                               [REDUCED_INDEX], law(xx, cc)[1][keep]])

    def out(z):
        return law(*split(z))[0]

    u0 = law(x, xc)[0]
    z0 = np.concatenate([x[REDUCED_INDEX], xc[keep], u0])
    xs = np.concatenate([typical_scales(REDUCED_STATE_NAMES, STATE_SCALE),
                         ctrl.state_scales[keep]])
    steps = REL_STEP * np.concatenate([xs, [1.0, 1.0]])
    jf, jg = scaled_jacobian(rhs, z0, steps), scaled_jacobian(out, z0, steps)
    k = n + m
    return scaled_realisation((jf[:, :k], jf[:, k:], jg[:, :k], jg[:, k:]), xs)


def response(L, w):
    """C (jw - A)^-1 B + D of a SISO (A, B, C, D) at ``w`` [rad/s]."""
    A, B, C, D = L
    eye = np.eye(A.shape[0])
    return np.array([(C @ np.linalg.solve(1j * wk * eye - A, B) + D)[0, 0] for wk in w])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="RISE-TAS")
    ap.add_argument("--angle", type=float, default=30.0, help="[deg]")
    args = ap.parse_args(argv)
    import control
    angle = math.radians(args.angle)
    frozen = siso_loops(frozen_time_loop(args.controller, angle))["common"]
    w = default_frequencies(2.0)
    model = margins(angle, args.controller)
    from erectctl.analysis import bode_data
    lin = bode_data(args.controller, [args.angle], loops=("common",), omega=w).curves[0][0]
    fr = response(frozen, w)
    print(f"{args.controller}, common loop, {args.angle:g} deg: frozen-time | in-motion model")
    for wk, a, b in zip(w, fr, lin):
        print(f"  {wk:7.1f} rad/s  {20 * np.log10(abs(a)):8.2f} dB {np.degrees(np.angle(a)):7.1f}"
              f" deg | {20 * np.log10(abs(b)):8.2f} dB {np.degrees(np.angle(b)):7.1f} deg")
    dense = np.logspace(1.0, 3.5, 3000)
    _gm, pm, _sm, _wpc, wgc, _wms = control.stability_margins(
        control.frd(response(frozen, dense), dense))
    c = model["loops"]["common"]
    print(f"PM frozen-time {pm:.2f} deg at {wgc:.1f} rad/s; in-motion model "
          f"{c['phase_margin_deg']:.2f} deg at {c['gain_crossover']:.1f} rad/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
