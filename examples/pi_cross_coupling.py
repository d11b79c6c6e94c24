"""A user's controller on both engines: PI control with cross-coupling of the two cylinders.

The law is written once, as a compiled function of the protocol's signature
(:mod:`erectctl.controllers.protocol`), and wrapped in an
:class:`erectctl.Controller` that names its parameters, states, measurements
and outputs.  The same object gives the python-control block
(``erectctl.controller(ctrl)``), the closed loop (``erectctl.closed_loop``)
and the fast compiled run (``erectctl.simulate(ctrl, case)``).

Block diagram::

    traj --x1d..dddx1d--> +--------+ --u1, u2--> plant --theta, xp1, xp2--+
                          | PI-CC  |                                      |
                          +--------+ <------------------------------------+

* states: int_e1, int_e2 [rad s], the integrals of the cross-coupled errors;
* inputs: the reference x1d, dx1d, ddx1d, dddx1d and the measurements theta
  [rad] (angle encoder), xp1, xp2 [m] (extension transducers);
* outputs: u1, u2 [V], e = x1d - theta [rad], e_sync = xp1 - xp2 [m];
* parameters: kP [V/rad], kI [V/(rad s)], kC [-] (Koren's cross-coupling),
  tau [m/rad] (the lever arm dx_p/dtheta this controller assumes: a constant,
  the user's own simplification of the linkage).

Run ``python examples/pi_cross_coupling.py`` to erect the load on case 1 with
both engines and print M_e, mu, sigma of each.  On the command line the
controller is ``examples/pi_cross_coupling.py:PI_CC``::

    erectctl simulate --controller examples/pi_cross_coupling.py:PI_CC --case 1 --json
    erectctl linearize --angle 30 --controller examples/pi_cross_coupling.py:PI_CC
"""

import argparse

import erectctl
from erectctl import njit

__all__ = ["pi_cc_law", "pi_cross_coupling", "PI_CC"]


@njit
def pi_cc_law(t, xc, ref, meas, cp, y, dxc):
    """PI with cross-coupling: meas = [theta, xp1, xp2], cp = [kP, kI, kC, tau]."""
    kp, ki, kc, tau = cp[0], cp[1], cp[2], cp[3]
    e = ref[0] - meas[0]
    mean = 0.5 * (meas[1] + meas[2])
    e1 = e - (meas[1] - mean) / tau          # the angle error cylinder 1's extension shows
    e2 = e - (meas[2] - mean) / tau
    s1 = e1 + kc * (e1 - e2)
    s2 = e2 + kc * (e2 - e1)
    y[0] = kp * s1 + ki * xc[0]
    y[1] = kp * s2 + ki * xc[1]
    y[2] = e
    y[3] = meas[1] - meas[2]
    dxc[0] = s1
    dxc[1] = s2


def pi_cross_coupling(kP=40.0, kI=80.0, kC=1.5, tau=2.6):
    """The PI-CC controller with the given gains (an :class:`erectctl.Controller`)."""
    return erectctl.Controller(
        "PI-CC", pi_cc_law, parameters={"kP": kP, "kI": kI, "kC": kC, "tau": tau},
        measurements=("theta", "xp1", "xp2"), states=("int_e1", "int_e2"),
        outputs=("u1", "u2", "e", "e_sync"), state_scales=(1e-2, 1e-2))


#: The controller with its default gains: what ``--controller
#: examples/pi_cross_coupling.py:PI_CC`` names on the command line.
PI_CC = pi_cross_coupling()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", type=int, choices=(1, 2), default=1)
    args = parser.parse_args(argv)
    ctrl = PI_CC
    for engine in ("compiled", "control"):
        res = erectctl.simulate(ctrl, case=args.case, engine=engine)
        print(f"{engine:9s} tracking M_e {res.tracking.Me:.4f} deg, mu {res.tracking.mu:.4f}, "
              f"sigma {res.tracking.sigma:.4f}; sync M_e {res.sync.Me:.3f} mm "
              f"({res.wall_s:.2f} s)")


if __name__ == "__main__":
    main()
