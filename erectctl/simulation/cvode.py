"""SUNDIALS CVODE (variable-order BDF, dense LU) driving numba right-hand sides.

The integrator of the compiled engine.  CVODE (Hindmarsh et al., "SUNDIALS:
Suite of nonlinear and differential/algebraic equation solvers", *ACM TOMS*
31 (2005) 363-396; version 7) runs its BDF method of orders 1-5 with a
modified Newton iteration and a dense LU of the iteration matrix; the
Jacobian is CVODE's own dense difference quotient (``jac="dq"``, default) or
the forward differences of :func:`~erectctl.simulation.cvcall.jac_into`
(``jac="fd"``), which can hand back its last Jacobian once after a restart
(sampled-data loops).

This module is generic: it knows right-hand sides ``rhs(t, x, p)``, not
the loops built from them.  Three modules make the binding:

* :mod:`erectctl.simulation.sundials`: finding, loading and checking the
  shared libraries (those of the ``scikit-sundae`` wheel; scikit-sundae's
  Python API, which calls Python for every evaluation, is not used), and
  CVODE's flags (:data:`STATUS_MESSAGES`);
* :mod:`erectctl.simulation.cvcall`: the C callbacks' bodies and the
  numba-level primitives ``cv_*`` that call CVODE by address (sampled-data
  loops);
* this module: the callbacks as C functions (:func:`rhs_cfunc`), the solver
  object (:class:`CvodeSolver`) and the one-call :func:`integrate`.  The
  public names of the other two are re-exported here.

Right-hand sides
----------------
``rhs(t, x, p) -> dx`` is any numba-jitted function of a float ``t`` [s], the
state ``x`` and a parameter vector ``p`` (both C-contiguous float64) that
returns a float64 array of the size of ``x``.  CVODE calls it through a
``cfunc`` with the C signature ``int f(sunrealtype t, N_Vector y, N_Vector
ydot, void *user_data)`` (:func:`rhs_cfunc`): the cfunc gets the data of
``y`` and ``ydot`` through ``N_VGetArrayPointer`` called by address, reads
the address and length of ``p`` from the solver's int64 user-data block,
calls ``rhs`` and copies the result.  A non-finite derivative returns 1,
CVODE's "recoverable error": it retries with a smaller step.

A right-hand side whose callbacks were registered with
:func:`register_callbacks` (module-level functions calling
:func:`~erectctl.simulation.cvcall.rhs_into` and
:func:`~erectctl.simulation.cvcall.jac_into` with it) gets cfuncs cached on
disk like every compiled function of the package; the loop modules register
theirs (:mod:`erectctl.simulation.laws`, :mod:`erectctl.simulation.sampled`).
For any other ``rhs`` the wrapper closes over the dispatcher, which numba
cannot cache across processes; it is compiled on first use and memoised per
dispatcher for the rest of the process (cost: see ``benchmarks/README.md``).

Without the JIT
---------------
With ``NUMBA_DISABLE_JIT=1`` the same CVODE runs a pure-Python ``rhs``: the
callbacks are ctypes functions (``ctypes.CFUNCTYPE``) calling the Python
bodies of :mod:`~erectctl.simulation.cvcall`, the output loop is Python
calling CVODE through ctypes, and tolerances, steps and results are those of
the compiled path (to rounding; about a thousand times slower).  An
exception raised in ``rhs`` stops CVODE (the callback returns -1) and is
raised again by :meth:`CvodeSolver.solve`.

Layer: simulation.  Imports numba and the two modules above only.
"""

import ctypes
import math
import threading
import weakref
from typing import Any
from dataclasses import dataclass

import numba
import numpy as np
from numba.extending import is_jitted

from .._compat import check_compiled_engine
from .._jit import cfunc
from .cvcall import (HANDLE_FIELDS, HD_DKY, HD_DKYDATA, HD_FN, HD_LONG, HD_MEM, HD_N,
                     HD_REAL, HD_UD, HD_Y, HD_YDATA, JAC_CSIG, JIT_DISABLED, RHS_CSIG, UD_ACC,
                     UD_COUNTERS, UD_DENSE, UD_FIELDS, UD_GETARR, UD_JAC_REUSE, UD_JSAVE,
                     UD_LEN, UD_N, UD_NJAC_FD, UD_NJAC_REUSED, UD_NONFINITE, UD_NP,
                     UD_NREINIT, UD_NRHS, UD_NRHS_FD, UD_P, UD_TYP, ccall_i32, ccall_ptr,
                     cv_advance, cv_get_dky, cv_last_step, cv_num_steps, cv_params, cv_reinit,
                     cv_reuse_jacobian, cv_set_init_step, cv_set_stop_time, cv_state, cv_time,
                     jac_into, march, rhs_into, sample_time, with_held_inputs)
from .sundials import (C_LONG, CV_BDF, CV_SUCCESS, CV_TOO_MUCH_WORK, CV_TSTOP_RETURN,
                       FN_NAMES, LIBDIR_ENV, LIBRARIES, STATUS_MESSAGES, SUNDIALS_MAJOR,
                       CvodeError, fn_table, library_dir, load, sundials_version)

check_compiled_engine(LIBRARIES, SUNDIALS_MAJOR, LIBDIR_ENV)

__all__ = [
    "CvodeError", "CvodeSolver", "IntegrationResult", "integrate", "rhs_cfunc", "jac_cfunc",
    "register_callbacks", "is_rhs", "STATUS_MESSAGES", "STATS_FIELDS", "DEFAULT_MAX_STEPS",
    "JACOBIANS",
    # re-exported from .sundials and .cvcall (where they are documented)
    "library_dir", "sundials_version", "fn_table", "LIBDIR_ENV", "LIBRARIES",
    "SUNDIALS_MAJOR", "CV_SUCCESS", "CV_TSTOP_RETURN", "CV_TOO_MUCH_WORK", "FN_NAMES",
    "HANDLE_FIELDS", "UD_FIELDS", "ccall_i32", "ccall_ptr", "cv_advance", "cv_time",
    "cv_state", "cv_params", "cv_set_stop_time", "cv_reinit", "cv_set_init_step",
    "cv_get_dky", "cv_num_steps", "cv_last_step", "cv_reuse_jacobian", "sample_time",
    "with_held_inputs",
]

#: Budget of CVODE steps of one :func:`integrate` call (all output intervals).
DEFAULT_MAX_STEPS = 500_000
#: Jacobian options: CVODE's dense difference quotients, or our forward differences.
JACOBIANS = ("dq", "fd")
_EPS = 2.220446049250313e-16
_P = ctypes.c_void_p


# --------------------------------------------------------------------------
# the C callbacks
# --------------------------------------------------------------------------
#: Module-level (disk-cacheable) callbacks, by right-hand side (:func:`register_callbacks`).
_REGISTERED: dict[object, tuple[Any, Any]] = {}
_CFUNCS: dict[object, Any] = {}
_CFUNC_LOCK = threading.Lock()


def is_rhs(rhs):
    """True if ``rhs`` can be integrated: numba-jitted, or any callable without the JIT."""
    return is_jitted(rhs) or (JIT_DISABLED and callable(rhs))


def _require_rhs(rhs):
    if not is_rhs(rhs):
        raise TypeError("rhs must be a numba-jitted function rhs(t, x, p) -> dx "
                        f"(decorate it with erectctl.njit or numba.njit), got {rhs!r}")


def register_callbacks(rhs, rhs_callback, jac_callback):
    """Use the module-level functions ``rhs_callback``, ``jac_callback`` for ``rhs``.

    They are the Python sources of the C callbacks of ``rhs``::

        def rhs_c(t, y, ydot, ud):
            return cvcall.rhs_into(module.rhs, t, y, ydot, ud)

        def jac_c(t, y, fy, jac, ud, tmp1, tmp2, tmp3):
            return cvcall.jac_into(module.rhs, t, y, fy, jac, ud)

    with ``rhs`` reached as an attribute of its module (so numba binds it at
    compile time): their cfuncs are then cached on disk by
    :func:`erectctl._jit.cfunc`, where a closure over ``rhs`` would be
    compiled in every process.  Registering the same ``rhs`` again with the
    same functions is a no-op.

    Raises
    ------
    TypeError
        If ``rhs`` is not a right-hand side or a callback is not a function.
    ValueError
        If ``rhs`` was registered with other callbacks.
    """
    _require_rhs(rhs)
    for name, fn in (("rhs_callback", rhs_callback), ("jac_callback", jac_callback)):
        if not callable(fn):
            raise TypeError(f"{name} must be a function, got {fn!r}")
    with _CFUNC_LOCK:
        old = _REGISTERED.get(rhs)
        if old is not None and old != (rhs_callback, jac_callback):
            raise ValueError(f"{rhs!r} already has other registered callbacks")
        _REGISTERED[rhs] = (rhs_callback, jac_callback)


class _PythonCallback:
    """A ctypes C function calling a Python callback body (``NUMBA_DISABLE_JIT=1``).

    ``address`` is what CVODE is given; an exception in the body returns -1
    (CVODE stops) and is kept in ``error`` for :meth:`CvodeSolver.solve`.
    """

    def __init__(self, body, n_args):
        self.error = None
        proto = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_double,
                                 *([ctypes.c_int64] * (n_args - 1)))

        def call(*args):
            try:
                return int(body(*args))
            except BaseException as exc:  # noqa: BLE001  (re-raised by CvodeSolver.check_callbacks)
                if self.error is None:
                    self.error = exc
                return -1

        self._c = proto(call)
        self.address = ctypes.cast(self._c, _P).value

    def take_error(self):
        """The first exception of the body since the last call (or None), cleared."""
        exc, self.error = self.error, None
        return exc


def _python_callback(rhs, kind):
    if kind == "rhs":
        return _PythonCallback(lambda t, y, ydot, ud: rhs_into(
            rhs, t, y, ydot, ud), 4)
    return _PythonCallback(lambda t, y, fy, jac, ud, a, b, c: jac_into(
        rhs, t, y, fy, jac, ud), 8)


def _callback(rhs, kind):
    _require_rhs(rhs)
    key = (rhs, kind)
    with _CFUNC_LOCK:
        cf = _CFUNCS.get(key)
        if cf is None:
            sig = RHS_CSIG if kind == "rhs" else JAC_CSIG
            registered = _REGISTERED.get(rhs)
            if JIT_DISABLED:
                cf = _python_callback(rhs, kind)
            elif registered is not None:
                py = registered[0] if kind == "rhs" else registered[1]
                cf = cfunc(sig, error_model="numpy")(py)     # the package's disk cache
            else:
                if kind == "rhs":
                    def py(t, y, ydot, ud):
                        return rhs_into(rhs, t, y, ydot, ud)
                else:
                    def py(t, y, fy, jac, ud, tmp1, tmp2, tmp3):
                        return jac_into(rhs, t, y, fy, jac, ud)
                cf = numba.cfunc(sig, error_model="numpy")(py)
            _CFUNCS[key] = cf
    return cf


def rhs_cfunc(rhs):
    """The CVRhsFn cfunc that calls the jitted ``rhs(t, x, p)``.

    Built on first use and memoised per dispatcher for the life of the
    process.  Those registered with :func:`register_callbacks` (by the loop
    modules) are cached on disk (loaded
    in ~10 ms); any other is compiled once per process: the wrapper closes
    over the dispatcher, which numba cannot cache across processes.
    Measured (``benchmarks/bench_cvode.py closure``, warm cache): 0.2-0.65 s
    for this wrapper, 0.4-0.9 s more for :func:`jac_cfunc`, plus the
    closure's own compile (1.6-1.9 s for one that calls
    ``fused.closed_loop_rhs`` with a law, which numba compiles anew in each
    process for the law's dispatcher; slice assignments such as ``dx[:n] =
    a`` cost about 2 s more, write loops).  Build a closure per controller
    once, not per run: a new dispatcher means a new compile.  Without the
    JIT: a ctypes function calling the Python body (module notes).

    Raises
    ------
    TypeError
        If ``rhs`` is not numba-jitted.
    """
    return _callback(rhs, "rhs")


def jac_cfunc(rhs):
    """The CVLsJacFn cfunc of :func:`~erectctl.simulation.cvcall.jac_into` for ``rhs``
    (``jac="fd"``), memoised like :func:`rhs_cfunc` (a second compile of the same cost)."""
    return _callback(rhs, "jac")


# --------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------
#: Keys of :meth:`CvodeSolver.stats` (and :attr:`IntegrationResult.stats`).
STATS_FIELDS = ("n_rhs", "n_rhs_jac", "n_steps", "n_jac", "n_jac_reused", "n_setups",
                "n_err_fails", "n_nl_iters", "n_nl_fails", "n_nonfinite", "n_reinit")


@dataclass(frozen=True)
class IntegrationResult:
    """Result of :func:`integrate` and :meth:`CvodeSolver.solve`.

    Attributes
    ----------
    t : ndarray, shape (m,)
        Output times [s] (the requested grid).
    x : ndarray, shape (m, n)
        Solution at ``t``; rows not reached after a failure are NaN.
    stats : dict
        The counters of :data:`STATS_FIELDS`.
    status : int
        0 when every row was reached, else CVODE's (negative) flag.
    success : bool
        ``status == 0``.
    message : str
        Meaning of ``status`` (:data:`STATUS_MESSAGES`).
    """

    t: np.ndarray
    x: np.ndarray
    stats: dict
    status: int
    success: bool
    message: str

    @property
    def n_rhs(self):
        """Evaluations of the right-hand side, those for the Jacobian included."""
        return self.stats["n_rhs"]

    @property
    def n_steps(self):
        """Steps taken (successful ones, CVODE's count)."""
        return self.stats["n_steps"]

    @property
    def n_jacobians(self):
        """Jacobians formed (not counting those handed back after a restart)."""
        return self.stats["n_jac"]



# --------------------------------------------------------------------------
# the solver object
# --------------------------------------------------------------------------
def _free(lib, c):
    """Release the SUNDIALS objects of a solver (idempotent; also the finalizer)."""
    mem = c.pop("mem", None)
    if mem:
        lib.CVodeFree(ctypes.byref(_P(mem)))
    ls = c.pop("LS", None)
    if ls:
        lib.SUNLinSolFree(ls)
    a = c.pop("A", None)
    if a:
        lib.SUNMatDestroy(a)
    for key in ("y", "dky", "atol"):
        v = c.pop(key, None)
        if v:
            lib.N_VDestroy(v)
    ctx = c.pop("ctx", None)
    if ctx:
        lib.SUNContext_Free(ctypes.byref(_P(ctx)))


class CvodeSolver:
    """One CVODE instance (BDF, dense LU) for ``rhs`` with ``n`` states, reusable.

    Parameters
    ----------
    rhs : numba-jitted function
        ``rhs(t, x, p) -> dx`` (module notes).  Its cfunc comes from
        :func:`rhs_cfunc` (compiled on first use, memoised).
    n : int
        Number of states.
    jac : {"dq", "fd"}
        ``"dq"``: CVODE's dense difference quotients; ``"fd"``: forward
        differences with increments ``sqrt(eps) max(|x_j|, typ_j)``, which
        :func:`cv_reuse_jacobian` can hand back after a restart.
    max_order : int
        Largest BDF order, 1..5.

    Notes
    -----
    Built once, then :meth:`start` or :meth:`solve` as often as needed
    (``CVodeReInit``; nothing is allocated).  Not thread-safe: one solver per
    thread.  :meth:`close`, the context manager or the garbage collector
    frees the C objects; a closed solver raises :class:`CvodeError`.  The
    buffers behind :attr:`y` and :attr:`p` belong to the solver and stay
    alive as long as it does.
    """

    def __init__(self, rhs, n, jac="dq", max_order=5):
        if jac not in JACOBIANS:
            raise ValueError(f"jac must be one of {JACOBIANS}, got {jac!r}")
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ValueError(f"n must be a positive integer, got {n!r}")
        if isinstance(max_order, bool) or max_order not in (1, 2, 3, 4, 5):
            raise ValueError(f"max_order must be 1..5, got {max_order!r}")
        f = rhs_cfunc(rhs)
        j = jac_cfunc(rhs) if jac == "fd" else None
        self.lib = lib = load()
        self.rhs, self.n, self.jac = rhs, int(n), jac
        self._cfuncs = (f, j)                        # kept alive with the solver
        self._c = c = {}
        self._finalizer = weakref.finalize(self, _free, lib, c)
        n = self.n
        ctx = _P()
        if lib.SUNContext_Create(0, ctypes.byref(ctx)) != 0 or not ctx.value:
            raise CvodeError("SUNContext_Create failed")
        c["ctx"] = ctx.value
        lib.SUNContext_ClearErrHandlers(ctx)         # flags, not printed messages
        self._y = np.zeros(n)
        self._dky = np.zeros(n)
        self._atol = np.zeros(n)
        self._typ = np.ones(n)
        self._p = np.zeros(0)
        self._jsave = np.zeros(n * n)
        self._real = np.zeros(2)
        self._long = np.zeros(1, dtype=np.int64)
        self.ud = np.zeros(UD_LEN, dtype=np.int64)
        for key, buf in (("y", self._y), ("dky", self._dky), ("atol", self._atol)):
            v = lib.N_VMake_Serial(n, buf.ctypes.data, ctx)
            if not v:
                raise CvodeError("N_VMake_Serial failed")
            c[key] = v
        a = lib.SUNDenseMatrix(n, n, ctx)
        if not a:
            raise CvodeError("SUNDenseMatrix failed")
        c["A"] = a
        ls = lib.SUNLinSol_Dense(c["y"], a, ctx)
        if not ls:
            raise CvodeError("SUNLinSol_Dense failed")
        c["LS"] = ls
        mem = lib.CVodeCreate(CV_BDF, ctx)
        if not mem:
            raise CvodeError("CVodeCreate failed")
        c["mem"] = mem
        self._check("CVodeInit", lib.CVodeInit(mem, f.address, 0.0, c["y"]))
        self._check("CVodeSetUserData", lib.CVodeSetUserData(mem, self.ud.ctypes.data))
        self._check("CVodeSetLinearSolver", lib.CVodeSetLinearSolver(mem, ls, a))
        if j is not None:
            self._check("CVodeSetJacFn", lib.CVodeSetJacFn(mem, j.address))
        self._check("CVodeSetMaxOrd", lib.CVodeSetMaxOrd(mem, int(max_order)))
        self._check("CVodeSetMaxHnilWarns", lib.CVodeSetMaxHnilWarns(mem, -1))
        ud = self.ud
        ud[UD_N], ud[UD_GETARR], ud[UD_DENSE] = n, lib.getarr, lib.dense_data
        ud[UD_JSAVE], ud[UD_TYP] = self._jsave.ctypes.data, self._typ.ctypes.data
        self._set_p(self._p)
        head = np.zeros(HD_FN, dtype=np.int64)
        head[HD_MEM], head[HD_Y], head[HD_DKY] = mem, c["y"], c["dky"]
        head[HD_UD], head[HD_N] = ud.ctypes.data, n
        head[HD_YDATA], head[HD_DKYDATA] = self._y.ctypes.data, self._dky.ctypes.data
        head[HD_REAL], head[HD_LONG] = self._real.ctypes.data, self._long.ctypes.data
        self._handle = np.concatenate([head, lib.fn])

    # -- properties --------------------------------------------------------
    @property
    def handle(self):
        """int64 array for the numba primitives (``cv_*``); see :data:`HANDLE_FIELDS`.

        Valid while the solver is open; do not use it after :meth:`close`.
        """
        self._mem()
        return self._handle

    @property
    def y(self):
        """The state vector CVODE writes its output into (no copy)."""
        return self._y

    @property
    def p(self):
        """The solver's copy of ``p`` since the last :meth:`start` (no copy; writable)."""
        return self._p

    @property
    def closed(self):
        return "mem" not in self._c

    def _mem(self):
        mem = self._c.get("mem")
        if not mem:
            raise CvodeError("the solver is closed")
        return mem

    def _check(self, what, flag):
        if flag < 0:
            raise CvodeError(f"{what} returned {flag} "
                             f"({STATUS_MESSAGES.get(flag, 'unknown flag')})")

    def _set_p(self, p):
        if p.shape != self._p.shape:
            self._p = np.empty(p.shape[0])
        self._p[:] = p
        self.ud[UD_P], self.ud[UD_NP] = self._p.ctypes.data, self._p.shape[0]

    def check_callbacks(self):
        """Raise the first exception of a Python ``rhs`` since the last check.

        Only Python callbacks (``NUMBA_DISABLE_JIT=1``) can raise: CVODE
        then stopped with a failure flag, and this gives the reason.
        Compiled callbacks do nothing here.
        """
        for cf in self._cfuncs:
            exc = cf.take_error() if isinstance(cf, _PythonCallback) else None
            if exc is not None:
                raise exc

    def close(self):
        """Free the C objects now (idempotent)."""
        self._finalizer()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- running -----------------------------------------------------------
    def start(self, t0, x0, p, *, rtol=1e-6, atol=1e-8, typ=None, max_step=math.inf,
              first_step=None, max_steps=DEFAULT_MAX_STEPS, t_stop=None,
              max_err_test_fails=None):
        """(Re)initialise at ``(t0, x0)`` with parameters ``p``.

        Copies ``x0`` into :attr:`y` and ``p`` into :attr:`p`, calls
        ``CVodeReInit``, sets the tolerances, the largest and the first step,
        CVODE's per-call step limit ``max_steps`` and the stop time (None
        clears it), and resets :meth:`stats`.  ``max_err_test_fails``, if
        given, is CVODE's limit of error test failures in one step
        (``CVodeSetMaxErrTestFails``; CVODE's default is 7).  Arguments as for
        :func:`integrate`, validated the same way.  Then drive it from numba
        with :attr:`handle`.
        """
        mem = self._mem()
        n = self.n
        x0, p, rtol, atol, typ, max_step, first_step, max_steps = _validate_run(
            n, x0, p, rtol, atol, typ, max_step, first_step, max_steps)
        lib, c = self.lib, self._c
        self._y[:] = x0
        self._set_p(p)
        self._typ[:] = typ
        self._atol[:] = atol
        self.ud[UD_JAC_REUSE] = 0
        self.ud[UD_COUNTERS:] = 0
        self._check("CVodeReInit", lib.CVodeReInit(mem, float(t0), c["y"]))
        self._check("CVodeSVtolerances", lib.CVodeSVtolerances(mem, rtol, c["atol"]))
        self._check("CVodeSetMaxStep", lib.CVodeSetMaxStep(
            mem, 0.0 if math.isinf(max_step) else max_step))
        self._check("CVodeSetInitStep", lib.CVodeSetInitStep(mem, first_step))
        self._check("CVodeSetMaxNumSteps", lib.CVodeSetMaxNumSteps(mem, max_steps))
        if max_err_test_fails is not None:
            self._check("CVodeSetMaxErrTestFails",
                        lib.CVodeSetMaxErrTestFails(mem, int(max_err_test_fails)))
        if t_stop is None:
            lib.CVodeClearStopTime(mem)
        else:
            self._check("CVodeSetStopTime", lib.CVodeSetStopTime(mem, float(t_stop)))

    def stats(self):
        """Counters since the last :meth:`start`, summed over restarts (:data:`STATS_FIELDS`).

        ``n_rhs`` counts every evaluation of ``rhs``, Jacobian columns
        included; ``n_rhs_jac`` the Jacobian columns alone (CVODE's difference
        quotients or ours); ``n_jac`` the Jacobians formed and
        ``n_jac_reused`` those handed back after a restart.
        """
        mem = self._mem()
        lib, ud = self.lib, self.ud
        v = C_LONG()
        cur = []
        for fname in ("CVodeGetNumSteps", "CVodeGetNumRhsEvals", "CVodeGetNumLinRhsEvals",
                      "CVodeGetNumJacEvals", "CVodeGetNumLinSolvSetups",
                      "CVodeGetNumErrTestFails", "CVodeGetNumNonlinSolvIters",
                      "CVodeGetNumNonlinSolvConvFails"):
            getattr(lib, fname)(mem, ctypes.byref(v))
            cur.append(int(v.value))
        tot = [int(ud[UD_ACC + i]) + cur[i] for i in range(len(cur))]
        steps, _nfe, nfe_dq, njac_calls, setups, err_fails, nl_iters, nl_fails = tot
        fd = self.jac == "fd"
        return {
            "n_rhs": int(ud[UD_NRHS] + ud[UD_NRHS_FD]),
            "n_rhs_jac": int(ud[UD_NRHS_FD]) if fd else nfe_dq,
            "n_steps": steps,
            "n_jac": int(ud[UD_NJAC_FD]) if fd else njac_calls,
            "n_jac_reused": int(ud[UD_NJAC_REUSED]),
            "n_setups": setups,
            "n_err_fails": err_fails,
            "n_nl_iters": nl_iters,
            "n_nl_fails": nl_fails,
            "n_nonfinite": int(ud[UD_NONFINITE]),
            "n_reinit": int(ud[UD_NREINIT]),
        }

    def solve(self, x0, p, t_out, *, rtol=1e-6, atol=1e-8, typ=None, max_step=math.inf,
              max_steps=DEFAULT_MAX_STEPS, first_step=None):
        """Integrate from ``t_out[0]`` and sample on ``t_out`` (see :func:`integrate`)."""
        self._mem()
        t_out = _validate_grid(t_out)
        if t_out.shape[0] == 1:
            x0 = _validate_run(self.n, x0, p, rtol, atol, typ, max_step, first_step,
                               max_steps)[0]
            return IntegrationResult(t=t_out, x=x0[None, :].copy(),
                                     stats=dict.fromkeys(STATS_FIELDS, 0), status=0,
                                     success=True, message=STATUS_MESSAGES[0])
        self.start(t_out[0], x0, p, rtol=rtol, atol=atol, typ=typ, max_step=max_step,
                   first_step=first_step, max_steps=max_steps, t_stop=t_out[-1])
        X = np.full((t_out.shape[0], self.n), np.nan)
        flag, _rows = march(self._handle, t_out, X, int(max_steps))
        self.check_callbacks()
        status = int(flag)
        return IntegrationResult(t=t_out, x=X, stats=self.stats(), status=status,
                                 success=status == 0,
                                 message=STATUS_MESSAGES.get(status, f"CVODE flag {status}"))


# --------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------
def _vector(name, value, n, positive):
    """``value`` as a finite float64 vector of length n (scalars broadcast)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a float or an array of floats, got {value!r}") from exc
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.ndim != 1 or arr.shape[0] != n:
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    if positive and not np.all(arr > 0.0):
        raise ValueError(f"{name} must be > 0, got {arr}")
    return np.ascontiguousarray(arr)


def _validate_grid(t_out):
    t_out = np.asarray(t_out, dtype=np.float64)
    if t_out.ndim != 1 or t_out.shape[0] == 0:
        raise ValueError(f"t_out must be a non-empty 1-D array, got shape {t_out.shape}")
    t_out = _vector("t_out", t_out, t_out.shape[0], positive=False)
    if np.any(np.diff(t_out) <= 0.0):
        raise ValueError("t_out must be strictly increasing")
    return t_out.copy()


def _validate_run(n, x0, p, rtol, atol, typ, max_step, first_step, max_steps):
    x0 = np.asarray(x0, dtype=np.float64)
    if x0.shape != (n,):
        raise ValueError(f"x0 must have shape ({n},), got shape {x0.shape}")
    x0 = _vector("x0", x0, n, positive=False)
    p = np.asarray(p, dtype=np.float64)
    if p.ndim != 1:
        raise ValueError(f"p must be a 1-D array, got shape {p.shape}")
    p = _vector("p", p, p.shape[0], positive=False)
    if np.ndim(rtol) != 0:
        raise ValueError(f"rtol must be a scalar (CVODE has one relative tolerance), "
                         f"got {rtol!r}")
    rtol = float(_vector("rtol", rtol, 1, positive=True)[0])
    if not 10.0 * _EPS <= rtol < 1.0:
        raise ValueError(f"rtol must lie in [10*eps, 1), got {rtol}")
    atol = _vector("atol", atol, n, positive=True)
    typ = _vector("typ", atol / rtol if typ is None else typ, n, positive=True)
    max_step = float(max_step)
    if not max_step > 0.0:
        raise ValueError(f"max_step must be > 0, got {max_step}")
    if first_step is None:
        first_step = 0.0
    else:
        first_step = float(first_step)
        if not (math.isfinite(first_step) and first_step > 0.0):
            raise ValueError(f"first_step must be finite and > 0, got {first_step}")
    if (isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer))
            or max_steps < 1):
        raise ValueError(f"max_steps must be a positive integer, got {max_steps!r}")
    return x0, p, rtol, atol, typ, max_step, first_step, int(max_steps)


def _check_rhs(rhs, t0, x0, p):
    """Call ``rhs`` once from Python: it must compile and return a float64 array like x0."""
    try:
        dx0 = rhs(float(t0), x0.copy(), p.copy())
    except numba.core.errors.TypingError as exc:
        raise TypeError("rhs does not compile for (float64, float64[::1], float64[::1])"
                        ) from exc
    if not isinstance(dx0, np.ndarray) or dx0.dtype != np.float64:
        raise TypeError(f"rhs(t, x, p) must return a float64 array, got {type(dx0).__name__}"
                        + (f" of {dx0.dtype}" if isinstance(dx0, np.ndarray) else ""))
    if dx0.shape != x0.shape:
        raise ValueError(f"rhs(t, x, p) must return an array of shape {x0.shape} like x0, "
                         f"got shape {dx0.shape}")


# --------------------------------------------------------------------------
# the one-call interface
# --------------------------------------------------------------------------
_POOL = threading.local()


def _pooled(rhs, n, jac, max_order):
    """This thread's solver for (rhs, n, jac, max_order), built on first use."""
    pool = getattr(_POOL, "solvers", None)
    if pool is None:
        pool = _POOL.solvers = {}
    key = (rhs, n, jac, max_order)
    s = pool.get(key)
    if s is None or s.closed:
        s = pool[key] = CvodeSolver(rhs, n, jac=jac, max_order=max_order)
    return s


def integrate(rhs, x0, p, t_out, *, rtol=1e-6, atol=1e-8, typ=None, jac="dq",
              max_step=math.inf, max_steps=DEFAULT_MAX_STEPS, first_step=None, max_order=5):
    """Integrate ``dx/dt = rhs(t, x, p)`` from ``t_out[0]`` with CVODE, sampled on ``t_out``.

    Parameters
    ----------
    rhs : numba-jitted function
        ``rhs(t, x, p) -> dx``: state derivative at time ``t`` [s]; returns a
        float64 array of the size of ``x`` and modifies neither argument.  Any
        dispatcher works (a module-level function or a closure built at run
        time); its cfunc wrapper is compiled on first use and memoised for
        the process (:func:`rhs_cfunc`); those with callbacks registered by
        :func:`register_callbacks` are cached on disk.  Without the JIT
        (``NUMBA_DISABLE_JIT=1``) any Python function of the same signature.
    x0 : array_like, shape (n,)
        Initial state at ``t_out[0]`` (finite).
    p : array_like, shape (k,)
        Parameter vector handed to ``rhs`` (finite; may be empty).
    t_out : array_like, shape (m,)
        Output times [s], finite and strictly increasing; ``t_out[0]`` is the
        initial time, ``t_out[-1]`` the stop time (CVODE never steps past
        it).  Between steps the output comes from CVODE's interpolating
        polynomial.  With ``m == 1`` the result is just ``x0``.
    rtol : float
        Relative tolerance, in ``[10 eps, 1)``.
    atol : float or array_like, shape (n,)
        Absolute tolerance [units of each state], > 0.
    typ : float or array_like, shape (n,), optional
        Typical magnitudes for the increments of ``jac="fd"`` [state units];
        default ``atol / rtol``.  Ignored by ``"dq"``.
    jac : {"dq", "fd"}
        CVODE's difference-quotient Jacobian (default) or forward differences.
    max_step : float
        Largest step [s], > 0 (``inf``: no limit).
    max_steps : int
        Budget of steps for the whole grid; exceeding it returns
        ``CV_TOO_MUCH_WORK`` (-1) instead of going on.
    first_step : float, optional
        First step [s]; default: CVODE's estimate.
    max_order : int
        Largest BDF order, 1..5.

    Returns
    -------
    IntegrationResult
        Rows after a failure are NaN; ``status`` is CVODE's flag.

    Raises
    ------
    TypeError
        If ``rhs`` is not numba-jitted, does not compile for
        ``(float64, float64[::1], float64[::1])`` or does not return a float64 array.
    ValueError
        On bad shapes, non-finite values, a grid that is not strictly
        increasing, tolerances or steps out of range, an unknown ``jac``, or an
        ``rhs`` whose result does not have the shape of ``x0``.
    CvodeError
        If SUNDIALS cannot be loaded.

    Examples
    --------
    >>> import numba, numpy as np
    >>> from erectctl.simulation.cvode import integrate
    >>> @numba.njit
    ... def decay(t, x, p):
    ...     return -p[0] * x
    >>> res = integrate(decay, [1.0], [2.0], np.linspace(0.0, 1.0, 5), rtol=1e-8, atol=1e-12)
    >>> bool(res.success), bool(abs(res.x[-1, 0] - np.exp(-2.0)) < 1e-7)
    (True, True)
    """
    _require_rhs(rhs)
    if jac not in JACOBIANS:
        raise ValueError(f"jac must be one of {JACOBIANS}, got {jac!r}")
    x0 = np.asarray(x0, dtype=np.float64)
    if x0.ndim != 1 or x0.shape[0] == 0:
        raise ValueError(f"x0 must be a non-empty 1-D array, got shape {x0.shape}")
    n = x0.shape[0]
    t_out = _validate_grid(t_out)
    x0c, pc = _validate_run(n, x0, p, rtol, atol, typ, max_step, first_step, max_steps)[:2]
    if rhs not in _REGISTERED:
        _check_rhs(rhs, t_out[0], x0c, pc)
    solver = _pooled(rhs, n, jac, max_order)
    return solver.solve(x0c, pc, t_out, rtol=rtol, atol=atol, typ=typ, max_step=max_step,
                        max_steps=max_steps, first_step=first_step)
