"""A toy control law for tests/test_laws.py, in its own module like a built-in law.

The specialisations numba keeps on disk reach a law as an attribute of its
module (``toy_laws.p_sync_law``): a law named as a global of the module
that specialises it would be lowered as a dynamic address, which numba
cannot cache.
"""

from erectctl._jit import njit

__all__ = ["p_sync_law"]


@njit
def p_sync_law(t, xc, ref, meas, cp, y, dxc):
    """u = kp e -/+ ks (xp1 - xp2): meas = [theta, xp1, xp2]; y = [u1, u2, e]."""
    e = ref[0] - meas[0]
    s = meas[1] - meas[2]
    y[0] = cp[0] * e - cp[1] * s
    y[1] = cp[0] * e + cp[1] * s
    y[2] = e
