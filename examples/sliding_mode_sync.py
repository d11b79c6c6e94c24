"""A user's sliding-mode controller with a synchronisation term, on both engines.

The angle follows a sliding surface s = (dx1d - theta_dot) + lam (x1d - theta)
with a boundary layer (a tanh of width phi instead of sign(s)) and an
integral of the angle error; the two pump commands differ by a
synchronisation term -/+ ks (x_p1 - x_p2) that drives the extensions
together.  This is the kind of controller of issue 19 (part 2): its
synchronisation error is what the engines are judged on
(tests/test_engines.py, benchmarks/bench_solvers.py).

* states: int_e [rad s], the integral of the angle error;
* inputs: the reference x1d, dx1d, ddx1d, dddx1d and the measurements theta
  [rad], theta_dot [rad/s], xp1, xp2 [m];
* outputs: u1, u2 [V], e = x1d - theta [rad], e_sync = xp1 - xp2 [m];
* parameters: lam [1/s], k [V s/rad], eta [V], phi [rad/s], ki [V/(rad s)],
  ks [V/m].

The synchronisation loop closes through the pumps and the two cylinders'
oil columns.  With the default ks = 30 V/m its error x_p1 - x_p2 oscillates
from about 10 s on; at ks = 100 V/m the loop is nearer its stability limit
and its sync M_e depends on how tightly it is integrated (the SMC-sync and
SMC-ks100 rows of the README's solver table, benchmarks/bench_solvers.py).

Run ``python examples/sliding_mode_sync.py`` to erect the load on case 1 with
both engines and print M_e, mu, sigma of each.
"""

import argparse

import numpy as np

import erectctl
from erectctl import njit

__all__ = ["smc_sync_law", "sliding_mode_sync"]


@njit
def smc_sync_law(t, xc, ref, meas, cp, y, dxc):
    """Sliding mode with sync: meas = [theta, theta_dot, xp1, xp2], cp = [lam, k, eta, phi,
    ki, ks]."""
    lam, k, eta, phi, ki, ks = cp[0], cp[1], cp[2], cp[3], cp[4], cp[5]
    e = ref[0] - meas[0]
    s = (ref[1] - meas[1]) + lam * e
    e_sync = meas[2] - meas[3]
    u = k * s + eta * np.tanh(s / phi) + ki * xc[0]
    y[0] = u - ks * e_sync
    y[1] = u + ks * e_sync
    y[2] = e
    y[3] = e_sync
    dxc[0] = e


def sliding_mode_sync(lam=10.0, k=4.0, eta=1.0, phi=0.01, ki=80.0, ks=30.0):
    """The sliding-mode controller with the given gains (an :class:`erectctl.Controller`)."""
    return erectctl.Controller(
        "SMC-sync", smc_sync_law,
        parameters={"lam": lam, "k": k, "eta": eta, "phi": phi, "ki": ki, "ks": ks},
        measurements=("theta", "theta_dot", "xp1", "xp2"), states=("int_e",),
        outputs=("u1", "u2", "e", "e_sync"), state_scales=(1e-2,))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", type=int, choices=(1, 2), default=1)
    args = parser.parse_args(argv)
    ctrl = sliding_mode_sync()
    for engine in ("compiled", "control"):
        res = erectctl.simulate(ctrl, case=args.case, engine=engine)
        print(f"{engine:9s} tracking M_e {res.tracking.Me:.4f} deg, mu {res.tracking.mu:.4f}, "
              f"sigma {res.tracking.sigma:.4f}; sync M_e {res.sync.Me:.3f} mm "
              f"({res.wall_s:.2f} s)")


if __name__ == "__main__":
    main()
