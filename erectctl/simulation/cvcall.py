"""CVODE called by address from numba code: the callbacks and the sampled-data primitives.

A :class:`~erectctl.simulation.cvode.CvodeSolver` exposes
:attr:`~erectctl.simulation.cvode.CvodeSolver.handle`, an int64 array
holding the addresses of its CVODE memory, vectors, user data and the
function table (:data:`~erectctl.simulation.sundials.FN_NAMES`).  Numba code
passes it to the ``cv_*`` functions below, which call CVODE by address:

* :func:`cv_advance` (``CVode``, ``CV_NORMAL``), :func:`cv_time`,
  :func:`cv_state`;
* :func:`cv_set_stop_time`, :func:`cv_reinit` (``CVodeReInit`` from the
  state in :func:`cv_state`), :func:`cv_set_init_step`,
  :func:`cv_get_dky` (``CVodeGetDky``), :func:`cv_num_steps`,
  :func:`cv_last_step`;
* :func:`cv_params`: the solver's own copy of ``p``; held inputs are slots of
  it (:func:`with_held_inputs`) that numba code changes between segments;
* :func:`cv_reuse_jacobian`: the next Jacobian CVODE asks for after a
  restart is the last one formed (``jac="fd"`` only): without it CVODE forms
  a new Jacobian at every restart, since a restarted integrator has no
  history;
* :func:`sample_time`: ``t0 + k T`` from the integer ``k`` (no drift);
* :func:`march`: one ``CVode`` call per output time.

The raw intrinsics :func:`ccall_i32` and :func:`ccall_ptr` call any C
function by address; the addresses are runtime values, never constants, so
every numba function using them is cacheable on disk.  The bodies of the C
callbacks CVODE calls, :func:`rhs_into` (``CVRhsFn``) and :func:`jac_into`
(``CVLsJacFn``), read the solver's int64 user-data block
(:data:`UD_FIELDS`).

Segment ``k`` of a sampled-data loop, in numba (``h = solver.handle``)::

    t1 = sample_time(t0, T, k + 1)
    cv_set_stop_time(h, t1)                   # CVODE never steps past t1
    flag = cv_advance(h, t1)                  # CV_TSTOP_RETURN, y(t1) in cv_state(h)
    p = cv_params(h)
    p[slot] = law(t1, cv_state(h))            # the held input of [t1, t2)
    cv_reinit(h, t1)                          # restart: f jumps at t1
    cv_reuse_jacobian(h)                      # jac="fd": keep the Jacobian

With ``NUMBA_DISABLE_JIT=1`` every function here runs as Python: the
intrinsics become ctypes calls by address (:func:`ccall_i32`,
:func:`ccall_ptr`) and the pointer casts ctypes pointers, so the same code
drives the same CVODE, slowly (for stepping through a law in a debugger or
measuring its coverage).

Layer: simulation.  Imports numba, llvmlite and :mod:`.sundials` only.
"""

import ctypes
import math
from typing import Any

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from .._jit import njit
from .sundials import (CV_NORMAL, CV_TOO_MUCH_WORK, F_CVODE, F_GETDKY, F_INITSTEP,
                       F_LASTSTEP, F_MAXNUMSTEPS, F_NERRFAILS, F_NJAC, F_NNLFAILS, F_NNLITERS,
                       F_NRHS, F_NRHS_LS, F_NSETUPS, F_NSTEPS, F_REINIT, F_STOPTIME)

__all__ = ["ccall_i32", "ccall_ptr", "f64_pointer", "i64_pointer", "rhs_into", "jac_into",
           "cv_advance", "cv_time", "cv_state", "cv_params", "cv_set_stop_time", "cv_reinit",
           "cv_set_init_step", "cv_get_dky", "cv_num_steps", "cv_last_step",
           "cv_reuse_jacobian", "sample_time", "march", "with_held_inputs",
           "UD_FIELDS", "UD_LEN", "UD_COUNTERS", "HANDLE_FIELDS", "RHS_CSIG", "JAC_CSIG",
           "COUNTER_GETTERS", "JIT_DISABLED"] + [
               "UD_N", "UD_P", "UD_NP", "UD_GETARR", "UD_DENSE", "UD_TYP", "UD_JSAVE",
               "UD_JAC_REUSE", "UD_NRHS", "UD_NRHS_FD", "UD_NJAC_FD", "UD_NJAC_REUSED",
               "UD_NONFINITE", "UD_NREINIT", "UD_ACC", "HD_MEM", "HD_Y", "HD_DKY", "HD_UD",
               "HD_N", "HD_YDATA", "HD_DKYDATA", "HD_REAL", "HD_LONG", "HD_FN"]

#: True under ``NUMBA_DISABLE_JIT=1``: everything runs as Python (module notes).
# numba.core.config sets its options at run time from the environment: no stub has them
JIT_DISABLED = bool(numba.config.DISABLE_JIT)  # type: ignore[attr-defined]
_SQRT_EPS = 1.4901161193847656e-08

# --------------------------------------------------------------------------
# numba -> C by address
# --------------------------------------------------------------------------

def _llvm_args(context, builder, tup_type, tup):
    tys = list(tup_type.types) if isinstance(tup_type, types.BaseTuple) else []
    vals = [builder.extract_value(tup, i) for i in range(len(tys))]
    return [context.get_value_type(t) for t in tys], vals


@intrinsic
def ccall_i32(typingctx, addr, args):
    """``int f(args...)`` called at the address ``addr`` (an int64), from numba.

    ``args`` is a tuple; each element is passed as its numba type (int64 for
    pointers, float64 for ``sunrealtype``, ``np.int32(...)`` for ``int``).
    """
    if not isinstance(addr, types.Integer) or not isinstance(args, types.BaseTuple):
        return None

    def codegen(context, builder, signature, llargs):
        lladdr, tup = llargs
        argtys, vals = _llvm_args(context, builder, signature.args[1], tup)
        fn = builder.inttoptr(lladdr, ir.FunctionType(ir.IntType(32), argtys).as_pointer())
        return builder.call(fn, vals)

    return types.int32(addr, args), codegen


@intrinsic
def ccall_ptr(typingctx, addr, args):
    """``void *f(args...)`` called at the address ``addr``; the result as int64."""
    if not isinstance(addr, types.Integer) or not isinstance(args, types.BaseTuple):
        return None

    def codegen(context, builder, signature, llargs):
        lladdr, tup = llargs
        argtys, vals = _llvm_args(context, builder, signature.args[1], tup)
        fn = builder.inttoptr(lladdr, ir.FunctionType(ir.IntType(64), argtys).as_pointer())
        return builder.call(fn, vals)

    return types.int64(addr, args), codegen


@intrinsic
def f64_pointer(typingctx, addr):
    """Address -> ``double *`` (for :func:`numba.carray`)."""
    if not isinstance(addr, types.Integer):
        return None

    def codegen(context, builder, signature, llargs):
        return builder.inttoptr(llargs[0], ir.PointerType(ir.DoubleType()))

    return types.CPointer(types.float64)(addr), codegen


@intrinsic
def i64_pointer(typingctx, addr):
    """Address -> ``int64 *``."""
    if not isinstance(addr, types.Integer):
        return None

    def codegen(context, builder, signature, llargs):
        return builder.inttoptr(llargs[0], ir.PointerType(ir.IntType(64)))

    return types.CPointer(types.int64)(addr), codegen


# -- the same calls from Python (NUMBA_DISABLE_JIT=1): ctypes by address
_PY_PROTOS: dict[object, Any] = {}          # ctypes prototypes by signature


def _ctype_of(value):
    if isinstance(value, np.int32):
        return ctypes.c_int32
    if isinstance(value, (float, np.floating)):
        return ctypes.c_double
    return ctypes.c_int64


def _py_ccall(restype):
    def call(addr, args):
        argtypes = tuple(_ctype_of(a) for a in args)
        key = (restype, argtypes)
        proto = _PY_PROTOS.get(key)
        if proto is None:
            proto = _PY_PROTOS[key] = ctypes.CFUNCTYPE(restype, *argtypes)
        fn = proto(int(addr))
        return fn(*[float(a) if t is ctypes.c_double else int(a)
                    for a, t in zip(args, argtypes)])
    return call


def _py_pointer(ctype):
    def cast(addr):
        return ctypes.cast(int(addr), ctypes.POINTER(ctype))
    return cast


if JIT_DISABLED:        # the intrinsics cannot run as Python: their ctypes stand-ins
    ccall_i32 = _py_ccall(ctypes.c_int32)
    ccall_ptr = _py_ccall(ctypes.c_int64)
    f64_pointer = _py_pointer(ctypes.c_double)
    i64_pointer = _py_pointer(ctypes.c_int64)


# --------------------------------------------------------------------------
# user data block of the C callbacks, and the handle of the numba primitives
# --------------------------------------------------------------------------
#: Words of the int64 user-data block the callbacks read (``UD_*``).  The
#: ``acc_*`` words hold CVODE's counters summed over the segments before the
#: last restart (CVODE resets its own at ``CVodeReInit``).
UD_FIELDS = ("n", "p_addr", "n_p", "getarr_addr", "dense_data_addr", "typ_addr",
             "jac_saved_addr", "jac_reuse", "n_rhs", "n_rhs_fd", "n_jac_fd", "n_jac_reused",
             "n_nonfinite", "n_reinit", "acc_steps", "acc_rhs", "acc_rhs_dq", "acc_jac",
             "acc_setups", "acc_err_fails", "acc_nl_iters", "acc_nl_fails")
(UD_N, UD_P, UD_NP, UD_GETARR, UD_DENSE, UD_TYP, UD_JSAVE, UD_JAC_REUSE, UD_NRHS, UD_NRHS_FD,
 UD_NJAC_FD, UD_NJAC_REUSED, UD_NONFINITE, UD_NREINIT, UD_ACC) = range(15)
#: Length of the user-data block.
UD_LEN = len(UD_FIELDS)
#: First counter word: ``UD_NRHS`` .. the end are counters, reset by ``CvodeSolver.start``.
UD_COUNTERS = UD_NRHS
#: CVODE counters accumulated across restarts by :func:`cv_reinit`, by getter.
COUNTER_GETTERS = (F_NSTEPS, F_NRHS, F_NRHS_LS, F_NJAC, F_NSETUPS, F_NERRFAILS, F_NNLITERS,
                   F_NNLFAILS)

#: Words of :attr:`CvodeSolver.handle` before the function table (``HD_*``);
#: the address of function ``F_x`` is ``handle[HD_FN + F_x]``.
HANDLE_FIELDS = ("mem", "y", "dky", "ud_addr", "n", "y_data", "dky_data", "real_scratch",
                 "long_scratch")
HD_MEM, HD_Y, HD_DKY, HD_UD, HD_N, HD_YDATA, HD_DKYDATA, HD_REAL, HD_LONG = range(9)
HD_FN = len(HANDLE_FIELDS)

#: C signature of CVRhsFn (pointers as int64).
RHS_CSIG = types.int32(types.float64, types.int64, types.int64, types.int64)
#: C signature of CVLsJacFn: (t, y, fy, Jac, user_data, tmp1, tmp2, tmp3).
JAC_CSIG = types.int32(types.float64, types.int64, types.int64, types.int64, types.int64,
                       types.int64, types.int64, types.int64)


# --------------------------------------------------------------------------
# the C callbacks
# --------------------------------------------------------------------------
@numba.njit(inline="always")
def _vec(u, nvec):
    """The data of the serial N_Vector ``nvec`` as a float64 array (no copy)."""
    return numba.carray(f64_pointer(ccall_ptr(u[UD_GETARR], (nvec,))), u[UD_N])


@numba.njit(inline="always")
def rhs_into(rhs, t, y, ydot, ud):
    """Body of the CVRhsFn cfunc: ``ydot = rhs(t, y, p)``; 1 if not finite."""
    u = numba.carray(i64_pointer(ud), UD_LEN)
    x = _vec(u, y)
    dx = _vec(u, ydot)
    p = numba.carray(f64_pointer(u[UD_P]), u[UD_NP])
    f = rhs(t, x, p)
    u[UD_NRHS] += 1
    ok = True
    for i in range(dx.shape[0]):
        v = f[i]
        dx[i] = v
        if not math.isfinite(v):
            ok = False
    if not ok:
        u[UD_NONFINITE] += 1
        return 1            # recoverable: CVODE retries with a smaller step
    return 0


@numba.njit(inline="always")
def jac_into(rhs, t, y, fy, jac, ud):
    """Body of the CVLsJacFn cfunc: forward differences with increments
    ``sqrt(eps) max(|x_j|, typ_j)``, or the last Jacobian once after a restart."""
    u = numba.carray(i64_pointer(ud), UD_LEN)
    n = u[UD_N]
    J = numba.carray(f64_pointer(ccall_ptr(u[UD_DENSE], (jac,))), n * n)   # column-major
    saved = numba.carray(f64_pointer(u[UD_JSAVE]), n * n)
    if u[UD_JAC_REUSE] != 0 and u[UD_NJAC_FD] > 0:
        # after a restart: hand back the last Jacobian once; if the Newton
        # iteration then fails, CVODE asks again and gets a fresh one
        u[UD_JAC_REUSE] = 0
        for k in range(n * n):
            J[k] = saved[k]
        u[UD_NJAC_REUSED] += 1
        return 0
    u[UD_JAC_REUSE] = 0
    x = _vec(u, y)
    f0 = _vec(u, fy)
    p = numba.carray(f64_pointer(u[UD_P]), u[UD_NP])
    typ = numba.carray(f64_pointer(u[UD_TYP]), n)
    xt = x.copy()
    for j in range(n):
        xj = x[j]
        xt[j] = xj + _SQRT_EPS * max(abs(xj), typ[j])
        dj = xt[j] - xj                  # the increment actually taken
        fj = rhs(t, xt, p)
        u[UD_NRHS_FD] += 1
        for i in range(n):
            v = (fj[i] - f0[i]) / dj
            if not math.isfinite(v):
                return 1                 # recoverable: CVODE reduces the step
            J[j * n + i] = v
        xt[j] = xj
    for k in range(n * n):
        saved[k] = J[k]
    u[UD_NJAC_FD] += 1
    return 0



# --------------------------------------------------------------------------
# numba-level primitives (all take the handle of a CvodeSolver)
# --------------------------------------------------------------------------
@njit
def cv_state(h):
    """The solver's state vector (no copy): y at :func:`cv_time` after
    :func:`cv_advance`; the state :func:`cv_reinit` restarts from."""
    return numba.carray(f64_pointer(h[HD_YDATA]), h[HD_N])


@njit
def cv_params(h):
    """The solver's parameter vector ``p`` (no copy), which ``rhs`` reads.

    Writable: held inputs are slots of it (:func:`with_held_inputs`).  Change
    them only between segments, at an instant where CVODE stopped
    (:func:`cv_set_stop_time`): ``rhs`` jumps there, and CVODE's step history
    assumes it smooth.  Then either restart there (:func:`cv_reinit`) or go
    on and let the error test meet the jump by shorter steps (what the
    sampled loop does, :mod:`erectctl.simulation.sampled`).
    """
    u = numba.carray(i64_pointer(h[HD_UD]), UD_LEN)
    return numba.carray(f64_pointer(u[UD_P]), u[UD_NP])


@njit
def cv_advance(h, t_out):
    """``CVode(mem, t_out, y, &t, CV_NORMAL)``: integrate to ``t_out``.

    Returns CVODE's flag: :data:`CV_SUCCESS` (y interpolated at ``t_out``),
    :data:`CV_TSTOP_RETURN` (stopped exactly at the stop time, which CVODE
    then clears) or a negative failure flag (:data:`STATUS_MESSAGES`).  The
    state is in :func:`cv_state`, its time in :func:`cv_time`.
    """
    return ccall_i32(h[HD_FN + F_CVODE], (h[HD_MEM], t_out, h[HD_Y], h[HD_REAL],
                                          np.int32(CV_NORMAL)))


@njit
def cv_time(h):
    """Time [s] of the state returned by the last :func:`cv_advance`."""
    return numba.carray(f64_pointer(h[HD_REAL]), 1)[0]


@njit
def cv_set_stop_time(h, t_stop):
    """``CVodeSetStopTime``: CVODE will not step past ``t_stop`` [s].

    Set it for every segment: CVODE clears it once reached, and a stop time
    not reached survives :func:`cv_reinit`.
    """
    return ccall_i32(h[HD_FN + F_STOPTIME], (h[HD_MEM], t_stop))


@njit
def _accumulate(h):
    """Add CVODE's counters to the ``acc_*`` words (before a restart resets them)."""
    u = numba.carray(i64_pointer(h[HD_UD]), UD_LEN)
    scratch = numba.carray(i64_pointer(h[HD_LONG]), 1)
    for j in range(len(COUNTER_GETTERS)):
        ccall_i32(h[HD_FN + COUNTER_GETTERS[j]], (h[HD_MEM], h[HD_LONG]))
        u[UD_ACC + j] += scratch[0]


@njit
def cv_reinit(h, t0):
    """``CVodeReInit(mem, t0, y)``: restart at ``t0`` from :func:`cv_state`.

    The BDF history is dropped (order 1, new step size estimate, and a new
    Jacobian unless :func:`cv_reuse_jacobian`); tolerances and optional
    inputs stay.  The statistics of :meth:`CvodeSolver.stats` add up over
    restarts.  Returns CVODE's flag.
    """
    _accumulate(h)
    u = numba.carray(i64_pointer(h[HD_UD]), UD_LEN)
    u[UD_NREINIT] += 1
    return ccall_i32(h[HD_FN + F_REINIT], (h[HD_MEM], t0, h[HD_Y]))


@njit
def cv_reuse_jacobian(h):
    """Hand back the last Jacobian the next time CVODE asks for one.

    For ``jac="fd"`` solvers (a no-op with ``"dq"``).  Call it after
    :func:`cv_reinit`: a restarted CVODE forms a new Jacobian at its first
    step (n evaluations of ``rhs``); this returns the stored one instead, once.
    If the Newton iteration fails with it, CVODE asks again and gets a fresh one.
    """
    u = numba.carray(i64_pointer(h[HD_UD]), UD_LEN)
    u[UD_JAC_REUSE] = 1


@njit
def cv_set_init_step(h, step):
    """``CVodeSetInitStep``: first step [s] after the next restart (0: CVODE's estimate)."""
    return ccall_i32(h[HD_FN + F_INITSTEP], (h[HD_MEM], step))


@njit
def cv_get_dky(h, t, k, out):
    """``CVodeGetDky``: the ``k``-th derivative of the interpolant at ``t`` into ``out``.

    ``t`` must lie in the last step taken, ``[t_n - h_u, t_n]``, and ``k``
    in ``0..q`` (CVODE's current order).  Returns CVODE's flag (``out`` is
    left unchanged on failure).
    """
    flag = ccall_i32(h[HD_FN + F_GETDKY], (h[HD_MEM], t, np.int32(k), h[HD_DKY]))
    if flag == 0:
        d = numba.carray(f64_pointer(h[HD_DKYDATA]), h[HD_N])
        for i in range(d.shape[0]):
            out[i] = d[i]
    return flag


@njit
def cv_num_steps(h):
    """Steps since the last (re)start (``CVodeGetNumSteps``)."""
    ccall_i32(h[HD_FN + F_NSTEPS], (h[HD_MEM], h[HD_LONG]))
    return numba.carray(i64_pointer(h[HD_LONG]), 1)[0]


@njit
def cv_last_step(h):
    """Size of the last step taken [s] (``CVodeGetLastStep``)."""
    r = numba.carray(f64_pointer(h[HD_REAL]), 2)
    ccall_i32(h[HD_FN + F_LASTSTEP], (h[HD_MEM], h[HD_REAL] + 8))
    return r[1]


@njit
def sample_time(t0, period, k):
    """Sample instant ``t0 + k period`` [s] of the integer ``k``.

    Computed from ``k`` every time, never by adding ``period`` up, so the
    clock does not drift (``t_k`` is within one rounding of the exact value).
    """
    return t0 + k * period


@njit
def march(h, t_out, X, max_steps):
    """``X[k] = y(t_out[k])`` by one ``CVode`` call per output time.

    The step budget ``max_steps`` holds for the whole grid: each call gets
    what is left of it.  Returns ``(flag, rows filled)``.
    """
    y = cv_state(h)
    m, n = X.shape
    for i in range(n):
        X[0, i] = y[i]
    flag = 0
    for k in range(1, m):
        left = max_steps - cv_num_steps(h)
        if left <= 0:
            return CV_TOO_MUCH_WORK, k
        ccall_i32(h[HD_FN + F_MAXNUMSTEPS], (h[HD_MEM], left))
        flag = cv_advance(h, t_out[k])
        if flag < 0:
            return flag, k
        for i in range(n):
            X[k, i] = y[i]
    return 0, m


def with_held_inputs(p, u0):
    """``(p_ext, first_slot)``: ``p`` with the held inputs ``u0`` appended.

    The right-hand side reads input ``j`` at ``p_ext[first_slot + j]``; numba
    code changes it with ``cv_params(h)[first_slot + j] = value`` between
    segments (:func:`cv_params`).
    """
    p = np.asarray(p, dtype=float).ravel()
    u0 = np.atleast_1d(np.asarray(u0, dtype=float)).ravel()
    return np.concatenate([p, u0]), p.shape[0]

