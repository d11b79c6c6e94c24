"""The law registry: the compiled closed-loop functions of every law, read by every engine.

One closed loop, reference -> law -> plant -> measurements, is routed once,
by the law-generic functions :func:`erectctl.simulation.fused.closed_loop_rhs`,
:func:`~erectctl.simulation.fused.closed_loop_series` and
:func:`erectctl.simulation.sampled.sampled_loop`, which take the law as an
argument.  An engine needs them specialised for one law
(:class:`LoopFunctions`):

* ``rhs(t, x, p)`` and ``series(ts, X, p)``: the continuous loop of the
  compiled engine (:func:`erectctl.simulate`, CVODE);
* ``sampled(h, p, xc0, ...)``: the sampled-data loop (``sample_time=...``).

The python-control engine (:func:`erectctl.closed_loop`) and the linear
analysis (:func:`erectctl.analysis.linearize`) call the law itself through
its :class:`~erectctl.controllers.protocol.Controller` and need nothing
from here.

:func:`loop_functions` gives them for a controller: from this registry for a
registered law; for any other law, the functions of a module generated for
it (:mod:`erectctl.simulation.userlaws`), which numba keeps on disk, so a
user's law compiles once per machine; closures over the generic functions,
built once per law and process, only where no such module can be had (a law
without a source file, nothing writable: numba cannot keep a closure over a
dispatcher on disk).  :func:`register_law` registers a law, optionally with
module-level specialisations, which numba caches on disk like every compiled
function of the package; the paper's three laws are registered that way at
the end of this module, one block each.

Adding a built-in law (``docs/architecture.md``): write the law in its
module of :mod:`erectctl.controllers`, then copy one block of the end of
this module (three specialisations, two CVODE callbacks, one
:func:`register_law` call).

Layer: simulation.  Imports the fused and sampled loops, the CVODE binding
and the paper's laws.
"""

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .._jit import njit
from ..controllers import paper as _paper
from ..controllers.protocol import is_law
from ..errors import ParameterError
from . import fused, userlaws
from .cvcall import jac_into, rhs_into
from .cvode import register_callbacks
from .sampled import sampled_loop

__all__ = ["LoopFunctions", "register_law", "loop_functions", "registered_laws",
           "rhs_rise_tas", "series_rise_tas", "sampled_rise_tas", "rhs_rise_tas_adaptive",
           "series_rise_tas_adaptive", "sampled_rise_tas_adaptive", "rhs_pid_cc",
           "series_pid_cc", "sampled_pid_cc"]


@dataclass(frozen=True)
class LoopFunctions:
    """The compiled functions of one law's closed loop.

    Attributes
    ----------
    rhs : dispatcher
        ``rhs(t, x, p) -> dx`` of the continuous loop, for an integrator
        (``p`` from :func:`erectctl.simulation.fused.pack_closed_loop`).
    series : dispatcher
        ``series(ts, X, p)``: plant outputs and loop signals at the samples.
    sampled : dispatcher
        ``sampled(h, p, xc0, T, tau, n_samples, t_out, X, XC, Y, U, sens,
        rate_sensor, a, seed, max_steps)``: the sampled-data loop
        (:func:`erectctl.simulation.sampled.sampled_loop` of the law).
    cached : bool
        True for module-level specialisations (kept on disk), False for the
        closures built in this process.
    """

    rhs: Callable[..., Any]                 # numba dispatchers
    series: Callable[..., Any]
    sampled: Callable[..., Any]
    cached: bool = False


_REGISTRY: dict[object, LoopFunctions] = {}
_LOCK = threading.Lock()


def _closures(law):
    """The three functions of ``law`` as closures over the generic ones (in memory)."""
    @njit(cache=False)
    def rhs(t, x, p):
        return fused.closed_loop_rhs(t, x, p, law)

    @njit(cache=False)
    def series(ts, X, p):
        return fused.closed_loop_series(ts, X, p, law)

    @njit(cache=False)
    def loop(h, p, xc0, T, tau, n, t_out, X, XC, Y, U, sens, rate, a, seed, steps):
        return sampled_loop(h, law, p, xc0, T, tau, n, t_out, X, XC, Y, U, sens,
                                    rate, a, seed, steps)

    return LoopFunctions(rhs, series, loop, cached=False)


def register_law(law, *, rhs=None, series=None, sampled=None, rhs_callback=None,
                 jac_callback=None):
    """Register ``law`` for every engine; returns its :class:`LoopFunctions`.

    Parameters
    ----------
    law : numba dispatcher
        A control law of the protocol (:mod:`erectctl.controllers.protocol`).
    rhs, series, sampled : dispatcher, optional
        Module-level specialisations of
        :func:`erectctl.simulation.fused.closed_loop_rhs`,
        :func:`~erectctl.simulation.fused.closed_loop_series` and
        :func:`erectctl.simulation.sampled.sampled_loop` for ``law`` (the law
        reached as an attribute of its module), which numba keeps on disk.
        Give all three or none: none registers closures compiled in this
        process (what :func:`loop_functions` builds for an unregistered law).
    rhs_callback, jac_callback : function, optional
        Module-level Python sources of the CVODE callbacks of ``rhs``
        (:func:`erectctl.simulation.cvode.register_callbacks`), so that
        their cfuncs are kept on disk too; only with ``rhs``.

    Returns
    -------
    LoopFunctions

    Raises
    ------
    ParameterError
        For a law that is not compiled, some but not all specialisations,
        callbacks without ``rhs``, or a law already registered with other
        functions.

    Examples
    --------
    A law with a sync term, registered and run on the compiled engine
    (``tests/test_laws.py`` runs such a law on every engine)::

        @erectctl.njit
        def p_sync(t, xc, ref, meas, cp, y, dxc):
            e, s = ref[0] - meas[0], meas[1] - meas[2]
            y[0] = cp[0] * e - cp[1] * s
            y[1] = cp[0] * e + cp[1] * s

        register_law(p_sync)
        ctrl = erectctl.Controller("P-sync", p_sync, {"kp": 40.0, "ks": 300.0},
                                   measurements=("theta", "xp1", "xp2"))
        erectctl.simulate(ctrl, 1)
    """
    if not is_law(law):
        raise ParameterError(f"law must be a numba-compiled function (decorate it with "
                             f"erectctl.njit), got {type(law).__name__}")
    given = [f is not None for f in (rhs, series, sampled)]
    if any(given) and not all(given):
        raise ParameterError("give rhs, series and sampled together (or none of them)")
    if (rhs_callback is None) != (jac_callback is None):
        raise ParameterError("give rhs_callback and jac_callback together")
    if rhs_callback is not None and rhs is None:
        raise ParameterError("rhs_callback and jac_callback need the rhs they call")
    with _LOCK:
        old = _REGISTRY.get(law)
        if all(given):
            fns = LoopFunctions(rhs, series, sampled, cached=True)
            if old is not None and old != fns:
                raise ParameterError(f"law {getattr(law, '__name__', law)!r} is already "
                                     f"registered with other functions")
        else:
            fns = old if old is not None else _closures(law)
        if rhs_callback is not None:
            register_callbacks(rhs, rhs_callback, jac_callback)
        _REGISTRY[law] = fns
    return fns


def loop_functions(controller):
    """The compiled closed-loop functions of ``controller``'s law (:class:`LoopFunctions`).

    From the registry; an unregistered law is registered on first use with
    the functions of its generated module (:func:`erectctl.simulation.userlaws.loop_module`:
    compiled once and kept on disk like the paper's laws), or, for a law
    without a source file or where nothing can be written, with closures
    (compiled the first time they are called in a process and kept for the
    process).
    """
    law = controller.law
    fns = _REGISTRY.get(law)
    if fns is not None:
        return fns
    module = userlaws.loop_module(law)
    if module is None:
        return register_law(law)
    return register_law(law, rhs=module.rhs, series=module.series, sampled=module.sampled,
                        rhs_callback=module.rhs_c, jac_callback=module.jac_c)


def registered_laws():
    """The laws of the registry, in registration order (a new tuple)."""
    with _LOCK:
        return tuple(_REGISTRY)


# --------------------------------------------------------------------------
# The paper's laws: one block each.  Module-level specialisations, so that numba
# keeps them on disk (the law reached as an attribute of its module), the
# CVODE callbacks of the right-hand side, and the registration.
# --------------------------------------------------------------------------

# -- RISE-NN-TAS, RISE-TAS and RFC-TAS (controllers.paper.rise_tas_law)
@njit
def rhs_rise_tas(t, x, p):
    """:func:`~erectctl.simulation.fused.closed_loop_rhs` of RISE-NN-TAS, RISE-TAS, RFC-TAS."""
    return fused.closed_loop_rhs(t, x, p, _paper.rise_tas_law)


@njit
def series_rise_tas(ts, X, p):
    """:func:`~erectctl.simulation.fused.closed_loop_series` of the same."""
    return fused.closed_loop_series(ts, X, p, _paper.rise_tas_law)


@njit
def sampled_rise_tas(h, p, xc0, T, tau, n, t_out, X, XC, Y, U, sens, rate, a, seed, steps):
    """:func:`~erectctl.simulation.sampled.sampled_loop` of the same."""
    return sampled_loop(h, _paper.rise_tas_law, p, xc0, T, tau, n, t_out, X, XC, Y,
                                U, sens, rate, a, seed, steps)


def _rhs_c_rise_tas(t, y, ydot, ud):
    return rhs_into(rhs_rise_tas, t, y, ydot, ud)


def _jac_c_rise_tas(t, y, fy, jac, ud, tmp1, tmp2, tmp3):
    return jac_into(rhs_rise_tas, t, y, fy, jac, ud)


register_law(_paper.rise_tas_law, rhs=rhs_rise_tas, series=series_rise_tas,
             sampled=sampled_rise_tas, rhs_callback=_rhs_c_rise_tas,
             jac_callback=_jac_c_rise_tas)


# -- the same with the adaptive allocation (controllers.paper.rise_tas_adaptive_law)
@njit
def rhs_rise_tas_adaptive(t, x, p):
    """:func:`~erectctl.simulation.fused.closed_loop_rhs` of the adaptive-allocation laws."""
    return fused.closed_loop_rhs(t, x, p, _paper.rise_tas_adaptive_law)


@njit
def series_rise_tas_adaptive(ts, X, p):
    """:func:`~erectctl.simulation.fused.closed_loop_series` of the same."""
    return fused.closed_loop_series(ts, X, p, _paper.rise_tas_adaptive_law)


@njit
def sampled_rise_tas_adaptive(h, p, xc0, T, tau, n, t_out, X, XC, Y, U, sens, rate, a, seed,
                              steps):
    """:func:`~erectctl.simulation.sampled.sampled_loop` of the same."""
    return sampled_loop(h, _paper.rise_tas_adaptive_law, p, xc0, T, tau, n, t_out, X,
                                XC, Y, U, sens, rate, a, seed, steps)


def _rhs_c_rise_tas_adaptive(t, y, ydot, ud):
    return rhs_into(rhs_rise_tas_adaptive, t, y, ydot, ud)


def _jac_c_rise_tas_adaptive(t, y, fy, jac, ud, tmp1, tmp2, tmp3):
    return jac_into(rhs_rise_tas_adaptive, t, y, fy, jac, ud)


register_law(_paper.rise_tas_adaptive_law, rhs=rhs_rise_tas_adaptive,
             series=series_rise_tas_adaptive, sampled=sampled_rise_tas_adaptive,
             rhs_callback=_rhs_c_rise_tas_adaptive, jac_callback=_jac_c_rise_tas_adaptive)


# -- PID-CC (controllers.paper.pid_cc)
@njit
def rhs_pid_cc(t, x, p):
    """:func:`~erectctl.simulation.fused.closed_loop_rhs` of PID-CC."""
    return fused.closed_loop_rhs(t, x, p, _paper.pid_cc)


@njit
def series_pid_cc(ts, X, p):
    """:func:`~erectctl.simulation.fused.closed_loop_series` of PID-CC."""
    return fused.closed_loop_series(ts, X, p, _paper.pid_cc)


@njit
def sampled_pid_cc(h, p, xc0, T, tau, n, t_out, X, XC, Y, U, sens, rate, a, seed, steps):
    """:func:`~erectctl.simulation.sampled.sampled_loop` of PID-CC."""
    return sampled_loop(h, _paper.pid_cc, p, xc0, T, tau, n, t_out, X, XC, Y, U, sens,
                                rate, a, seed, steps)


def _rhs_c_pid_cc(t, y, ydot, ud):
    return rhs_into(rhs_pid_cc, t, y, ydot, ud)


def _jac_c_pid_cc(t, y, fy, jac, ud, tmp1, tmp2, tmp3):
    return jac_into(rhs_pid_cc, t, y, fy, jac, ud)


register_law(_paper.pid_cc, rhs=rhs_pid_cc, series=series_pid_cc, sampled=sampled_pid_cc,
             rhs_callback=_rhs_c_pid_cc, jac_callback=_jac_c_pid_cc)
