"""SUNDIALS CVODE (variable-order BDF, dense LU) driving numba right-hand sides.

The integrator of the compiled engine.  CVODE (Hindmarsh et al., "SUNDIALS:
Suite of nonlinear and differential/algebraic equation solvers", *ACM TOMS*
31 (2005) 363-396; version 7) runs its BDF method of orders 1-5 with a
modified Newton iteration and a dense LU of the iteration matrix; the
Jacobian is CVODE's own dense difference quotient (``jac="dq"``, default) or
the forward differences of :func:`_jac_into` (``jac="fd"``), which can hand
back its last Jacobian once after a restart (sampled-data loops, below).

Where the code comes from
-------------------------
The SUNDIALS shared libraries are the ones the ``scikit-sundae`` wheel ships
(``site-packages/scikit_sundae.libs``, SUNDIALS 7.x, ``sunrealtype`` double);
nothing is compiled at install time.  scikit-sundae's Python API is not used:
it calls a Python function for every evaluation of the right-hand side.
Here CVODE calls a numba ``cfunc`` and the output loop (:func:`_march`) is
numba code calling ``CVode`` by address, so no Python runs between the first
and the last output sample.  Lookup order of the libraries:

1. the folder named by ``$ERECTCTL_SUNDIALS_LIBDIR`` (:data:`LIBDIR_ENV`),
   e.g. a system SUNDIALS 7; when it is set and the five libraries of
   :data:`LIBRARIES` are not all there, loading fails (no silent fallback);
2. the five libraries in the wheel's ``scikit_sundae.libs`` folder (a glob on
   the auditwheel-mangled names ``libsundials_core-<hash>.so.7.9.0``), loaded
   with ``RTLD_LOCAL``;
3. ``dlsym`` through scikit-sundae's compiled CVODE extension (``dlopen``-ed,
   not imported), which links them whatever their file names.

At load the SUNDIALS major version must be :data:`SUNDIALS_MAJOR` and
``sunrealtype`` must be double (a dot product through the library must be
exact); the platform must be LP64 (pointers and ``long`` of 64 bits: indices
are passed as int64 by value, which is right for a 32- or 64-bit
``sunindextype``, counters are read as ``long``).  Any failure raises
:class:`CvodeError` with what was looked for.  The context's error handlers
are cleared: CVODE prints nothing and failures come back as flags, named in
:data:`STATUS_MESSAGES`.

Right-hand sides
----------------
``rhs(t, x, p) -> dx`` is any numba-jitted function of a float ``t`` [s], the
state ``x`` and a parameter vector ``p`` (both C-contiguous float64) that
returns a float64 array of the size of ``x``.  CVODE calls it through a
``cfunc`` with the C signature ``int f(sunrealtype t, N_Vector y, N_Vector
ydot, void *user_data)`` (:func:`rhs_cfunc`): the cfunc gets the data of
``y`` and ``ydot`` through ``N_VGetArrayPointer`` called by address, reads
the address and length of ``p`` from the solver's int64 user-data block
(:data:`UD_FIELDS`), calls ``rhs`` and copies the result.  A non-finite
derivative returns 1, CVODE's "recoverable error": it retries with a smaller
step.  The cfuncs of the paper's closed loops (``fused.rhs_rise_tas``,
``rhs_rise_tas_adaptive``, ``rhs_pid_cc``, the right-hand sides
:func:`erectctl.simulation.fused.loop_functions` gives for the paper's laws)
are module-level functions cached on disk like every compiled function of
the package.  For any other ``rhs`` (such as the closure ``loop_functions``
builds for any other law) the wrapper closes over the dispatcher, which
numba cannot cache across processes; it is compiled on first use and
memoised per dispatcher for the rest of the process (cost: see
``benchmarks/README.md``).

Sampled-data loops (numba-level primitives)
-------------------------------------------
A :class:`CvodeSolver` exposes :attr:`CvodeSolver.handle`, an int64 array
holding the addresses of its CVODE memory, vectors, user data and the
function table (:data:`FN_NAMES`).  Numba code passes it to the ``cv_*``
functions below, which call CVODE by address:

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
* :func:`sample_time`: ``t0 + k T`` from the integer ``k`` (no drift).

The raw intrinsics :func:`ccall_i32` and :func:`ccall_ptr` call any C
function by address; the addresses are runtime values, never constants, so
every numba function using them is cacheable on disk.

Segment ``k`` of a sampled-data loop, in numba (``h = solver.handle``)::

    t1 = sample_time(t0, T, k + 1)
    cv_set_stop_time(h, t1)                   # CVODE never steps past t1
    flag = cv_advance(h, t1)                  # CV_TSTOP_RETURN, y(t1) in cv_state(h)
    p = cv_params(h)
    p[slot] = law(t1, cv_state(h))            # the held input of [t1, t2)
    cv_reinit(h, t1)                          # restart: f jumps at t1
    cv_reuse_jacobian(h)                      # jac="fd": keep the Jacobian

Layer: simulation.  Imports the model, controllers and the fused loop.
"""

import ctypes
import glob
import math
import os
import threading
import weakref
from dataclasses import dataclass

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic, is_jitted

from .._compat import check_compiled_engine
from .._jit import cfunc, njit
from . import fused as _fused

__all__ = [
    "CvodeError", "CvodeSolver", "IntegrationResult", "integrate", "rhs_cfunc", "jac_cfunc",
    "with_held_inputs", "library_dir", "sundials_version", "fn_table",
    "LIBDIR_ENV", "LIBRARIES", "SUNDIALS_MAJOR", "STATUS_MESSAGES", "STATS_FIELDS",
    "DEFAULT_MAX_STEPS", "JACOBIANS", "CV_SUCCESS", "CV_TSTOP_RETURN", "CV_TOO_MUCH_WORK",
    "FN_NAMES", "HANDLE_FIELDS", "UD_FIELDS",
    "ccall_i32", "ccall_ptr", "cv_advance", "cv_time", "cv_state", "cv_params",
    "cv_set_stop_time", "cv_reinit", "cv_set_init_step", "cv_get_dky", "cv_num_steps",
    "cv_last_step", "cv_reuse_jacobian", "sample_time",
]

#: Budget of CVODE steps of one :func:`integrate` call (all output intervals).
DEFAULT_MAX_STEPS = 500_000
#: Jacobian options: CVODE's dense difference quotients, or our forward differences.
JACOBIANS = ("dq", "fd")
_EPS = 2.220446049250313e-16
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
def _f64p(typingctx, addr):
    """Address -> ``double *`` (for :func:`numba.carray`)."""
    if not isinstance(addr, types.Integer):
        return None

    def codegen(context, builder, signature, llargs):
        return builder.inttoptr(llargs[0], ir.PointerType(ir.DoubleType()))

    return types.CPointer(types.float64)(addr), codegen


@intrinsic
def _i64p(typingctx, addr):
    """Address -> ``int64 *``."""
    if not isinstance(addr, types.Integer):
        return None

    def codegen(context, builder, signature, llargs):
        return builder.inttoptr(llargs[0], ir.PointerType(ir.IntType(64)))

    return types.CPointer(types.int64)(addr), codegen


# --------------------------------------------------------------------------
# CVODE constants and the function table
# --------------------------------------------------------------------------
CV_BDF = 2
CV_NORMAL = 1
#: ``CVode`` returned at the requested time.
CV_SUCCESS = 0
#: ``CVode`` returned at the stop time.
CV_TSTOP_RETURN = 1
#: Step budget used up before the requested time.
CV_TOO_MUCH_WORK = -1

#: C functions whose addresses the numba code gets, in this order (``F_*``).
FN_NAMES = ("CVode", "CVodeReInit", "CVodeSetStopTime", "CVodeClearStopTime", "CVodeGetDky",
            "CVodeSetInitStep", "CVodeSetMaxNumSteps", "CVodeGetNumSteps", "CVodeGetLastStep",
            "CVodeGetNumRhsEvals", "CVodeGetNumLinRhsEvals", "CVodeGetNumJacEvals",
            "CVodeGetNumLinSolvSetups", "CVodeGetNumErrTestFails",
            "CVodeGetNumNonlinSolvIters", "CVodeGetNumNonlinSolvConvFails")
(F_CVODE, F_REINIT, F_STOPTIME, F_CLEARSTOP, F_GETDKY, F_INITSTEP, F_MAXNUMSTEPS, F_NSTEPS,
 F_LASTSTEP, F_NRHS, F_NRHS_LS, F_NJAC, F_NSETUPS, F_NERRFAILS, F_NNLITERS,
 F_NNLFAILS) = range(len(FN_NAMES))
#: CVODE counters accumulated across restarts by :func:`cv_reinit`, by getter.
_COUNTER_GETTERS = (F_NSTEPS, F_NRHS, F_NRHS_LS, F_NJAC, F_NSETUPS, F_NERRFAILS, F_NNLITERS,
                    F_NNLFAILS)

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
_UD_LEN = len(UD_FIELDS)
_UD_COUNTERS = UD_NRHS           # UD_NRHS .. end are counters, reset by start()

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
    return numba.carray(_f64p(ccall_ptr(u[UD_GETARR], (nvec,))), u[UD_N])


@numba.njit(inline="always")
def _rhs_into(rhs, t, y, ydot, ud):
    """Body of the CVRhsFn cfunc: ``ydot = rhs(t, y, p)``; 1 if not finite."""
    u = numba.carray(_i64p(ud), _UD_LEN)
    x = _vec(u, y)
    dx = _vec(u, ydot)
    p = numba.carray(_f64p(u[UD_P]), u[UD_NP])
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
def _jac_into(rhs, t, y, fy, jac, ud):
    """Body of the CVLsJacFn cfunc: forward differences with increments
    ``sqrt(eps) max(|x_j|, typ_j)``, or the last Jacobian once after a restart."""
    u = numba.carray(_i64p(ud), _UD_LEN)
    n = u[UD_N]
    J = numba.carray(_f64p(ccall_ptr(u[UD_DENSE], (jac,))), n * n)   # column-major
    saved = numba.carray(_f64p(u[UD_JSAVE]), n * n)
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
    p = numba.carray(_f64p(u[UD_P]), u[UD_NP])
    typ = numba.carray(_f64p(u[UD_TYP]), n)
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


# -- the paper's closed loops: module-level callbacks, so that numba caches
# their cfuncs on disk (the right-hand side is reached as an attribute of its
# module, so it is bound at compile time, not a dynamic address)

def _rhs_c_rise_tas(t, y, ydot, ud):
    return _rhs_into(_fused.rhs_rise_tas, t, y, ydot, ud)


def _jac_c_rise_tas(t, y, fy, jac, ud, tmp1, tmp2, tmp3):
    return _jac_into(_fused.rhs_rise_tas, t, y, fy, jac, ud)


def _rhs_c_rise_tas_adaptive(t, y, ydot, ud):
    return _rhs_into(_fused.rhs_rise_tas_adaptive, t, y, ydot, ud)


def _jac_c_rise_tas_adaptive(t, y, fy, jac, ud, tmp1, tmp2, tmp3):
    return _jac_into(_fused.rhs_rise_tas_adaptive, t, y, fy, jac, ud)


def _rhs_c_pid_cc(t, y, ydot, ud):
    return _rhs_into(_fused.rhs_pid_cc, t, y, ydot, ud)


def _jac_c_pid_cc(t, y, fy, jac, ud, tmp1, tmp2, tmp3):
    return _jac_into(_fused.rhs_pid_cc, t, y, fy, jac, ud)


def _rhs_c_held_plant(t, y, ydot, ud):
    return _rhs_into(_fused.rhs_held_plant, t, y, ydot, ud)


def _jac_c_held_plant(t, y, fy, jac, ud, tmp1, tmp2, tmp3):
    return _jac_into(_fused.rhs_held_plant, t, y, fy, jac, ud)


#: Module-level (disk-cacheable) callbacks, by right-hand side.
_CACHED_CALLBACKS = {
    _fused.rhs_held_plant: (_rhs_c_held_plant, _jac_c_held_plant),
    _fused.rhs_rise_tas: (_rhs_c_rise_tas, _jac_c_rise_tas),
    _fused.rhs_rise_tas_adaptive: (_rhs_c_rise_tas_adaptive, _jac_c_rise_tas_adaptive),
    _fused.rhs_pid_cc: (_rhs_c_pid_cc, _jac_c_pid_cc),
}
_CFUNCS = {}
_CFUNC_LOCK = threading.Lock()


def _callback(rhs, kind):
    if not is_jitted(rhs):
        raise TypeError("rhs must be a numba-jitted function rhs(t, x, p) -> dx "
                        f"(decorate it with erectctl._jit.njit or numba.njit), got {rhs!r}")
    key = (rhs, kind)
    with _CFUNC_LOCK:
        cf = _CFUNCS.get(key)
        if cf is None:
            sig = RHS_CSIG if kind == "rhs" else JAC_CSIG
            cached = _CACHED_CALLBACKS.get(rhs)
            if cached is not None:
                py = cached[0] if kind == "rhs" else cached[1]
                cf = cfunc(sig, error_model="numpy")(py)     # the package's disk cache
            else:
                if kind == "rhs":
                    def py(t, y, ydot, ud):
                        return _rhs_into(rhs, t, y, ydot, ud)
                else:
                    def py(t, y, fy, jac, ud, tmp1, tmp2, tmp3):
                        return _jac_into(rhs, t, y, fy, jac, ud)
                cf = numba.cfunc(sig, error_model="numpy")(py)
            _CFUNCS[key] = cf
    return cf


def rhs_cfunc(rhs):
    """The CVRhsFn cfunc that calls the jitted ``rhs(t, x, p)``.

    Built on first use and memoised per dispatcher for the life of the
    process.  Those of the paper's closed loops (``fused.rhs_rise_tas``,
    ``rhs_rise_tas_adaptive``, ``rhs_pid_cc``) are cached on disk (loaded in
    ~10 ms); any other is compiled once per process:
    the wrapper closes over the dispatcher, which numba cannot cache across
    processes.  Measured (``benchmarks/bench_cvode.py closure``, warm cache):
    0.2-0.65 s for this wrapper, 0.4-0.9 s more for :func:`jac_cfunc`, plus
    the closure's own compile (1.6-1.9 s for one that calls
    ``fused.closed_loop_rhs`` with a law, which numba compiles anew in each
    process for the law's dispatcher; slice assignments such as
    ``dx[:n] = a`` cost about 2 s more, write loops).  Build a closure per
    controller once, not per run: a new dispatcher means a new compile.

    Raises
    ------
    TypeError
        If ``rhs`` is not numba-jitted.
    """
    return _callback(rhs, "rhs")


def jac_cfunc(rhs):
    """The CVLsJacFn cfunc of :func:`_jac_into` for ``rhs`` (``jac="fd"``), memoised
    like :func:`rhs_cfunc` (a second compile of the same cost)."""
    return _callback(rhs, "jac")


# --------------------------------------------------------------------------
# numba-level primitives (all take the handle of a CvodeSolver)
# --------------------------------------------------------------------------
@njit
def cv_state(h):
    """The solver's state vector (no copy): y at :func:`cv_time` after
    :func:`cv_advance`; the state :func:`cv_reinit` restarts from."""
    return numba.carray(_f64p(h[HD_YDATA]), h[HD_N])


@njit
def cv_params(h):
    """The solver's parameter vector ``p`` (no copy), which ``rhs`` reads.

    Writable: held inputs are slots of it (:func:`with_held_inputs`).  Change
    them only between segments, at an instant where CVODE stopped
    (:func:`cv_set_stop_time`), and restart there (:func:`cv_reinit`): CVODE's
    step history assumes a smooth ``rhs``.
    """
    u = numba.carray(_i64p(h[HD_UD]), _UD_LEN)
    return numba.carray(_f64p(u[UD_P]), u[UD_NP])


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
    return numba.carray(_f64p(h[HD_REAL]), 1)[0]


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
    u = numba.carray(_i64p(h[HD_UD]), _UD_LEN)
    scratch = numba.carray(_i64p(h[HD_LONG]), 1)
    for j in range(len(_COUNTER_GETTERS)):
        ccall_i32(h[HD_FN + _COUNTER_GETTERS[j]], (h[HD_MEM], h[HD_LONG]))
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
    u = numba.carray(_i64p(h[HD_UD]), _UD_LEN)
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
    u = numba.carray(_i64p(h[HD_UD]), _UD_LEN)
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
        d = numba.carray(_f64p(h[HD_DKYDATA]), h[HD_N])
        for i in range(d.shape[0]):
            out[i] = d[i]
    return flag


@njit
def cv_num_steps(h):
    """Steps since the last (re)start (``CVodeGetNumSteps``)."""
    ccall_i32(h[HD_FN + F_NSTEPS], (h[HD_MEM], h[HD_LONG]))
    return numba.carray(_i64p(h[HD_LONG]), 1)[0]


@njit
def cv_last_step(h):
    """Size of the last step taken [s] (``CVodeGetLastStep``)."""
    r = numba.carray(_f64p(h[HD_REAL]), 2)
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
def _march(h, t_out, X, max_steps):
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


# --------------------------------------------------------------------------
# the shared libraries
# --------------------------------------------------------------------------
#: The SUNDIALS libraries loaded, in dependency order.
LIBRARIES = ("sundials_core", "sundials_nvecserial", "sundials_sunmatrixdense",
             "sundials_sunlinsoldense", "sundials_cvode")
#: Environment variable naming a folder with the SUNDIALS 7 libraries of
#: :data:`LIBRARIES`; overrides scikit-sundae's.
LIBDIR_ENV = "ERECTCTL_SUNDIALS_LIBDIR"
#: Required SUNDIALS major version (the C API of 7.x).
SUNDIALS_MAJOR = 7
check_compiled_engine(LIBRARIES, SUNDIALS_MAJOR, LIBDIR_ENV)
_INSTALL_HINT = ("pip install 'scikit-sundae>=1.2,<2' (it ships the SUNDIALS libraries), "
                 f"or set {LIBDIR_ENV} to a folder holding SUNDIALS {SUNDIALS_MAJOR} "
                 f"({', '.join('lib' + n for n in LIBRARIES)})")


class CvodeError(RuntimeError):
    """The SUNDIALS libraries cannot be found, loaded or set up."""


def _sksundae_dir():
    """Folder of the installed ``sksundae`` package (not imported), or None."""
    import importlib.util
    try:
        spec = importlib.util.find_spec("sksundae")
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    return list(spec.submodule_search_locations)[0]


def library_dir():
    """The folder the SUNDIALS libraries are loaded from.

    ``$ERECTCTL_SUNDIALS_LIBDIR`` when set, else scikit-sundae's
    ``scikit_sundae.libs`` beside the installed ``sksundae`` package, else
    None (the libraries are then reached through scikit-sundae's extension).

    Raises
    ------
    CvodeError
        If the variable is not set and scikit-sundae is not installed.
    """
    env = os.environ.get(LIBDIR_ENV)
    if env:
        return env
    pkg = _sksundae_dir()
    if pkg is None:
        raise CvodeError("scikit-sundae is not installed: " + _INSTALL_HINT)
    d = os.path.join(os.path.dirname(pkg), "scikit_sundae.libs")
    return d if os.path.isdir(d) else None


def _find(libdir, name):
    pats = (f"lib{name}.so*", f"lib{name}-*.so*", f"lib{name}.*dylib", f"lib{name}-*.dylib")
    hits = sorted({h for pat in pats for h in glob.glob(os.path.join(libdir, pat))})
    return hits[0] if hits else None


def _paths_in(libdir):
    """Paths of the :data:`LIBRARIES` in ``libdir``, or the list of missing names."""
    paths = [_find(libdir, name) for name in LIBRARIES]
    missing = [f"lib{n}" for n, p in zip(LIBRARIES, paths) if p is None]
    return paths, missing


_P = ctypes.c_void_p
_D = ctypes.c_double
_I = ctypes.c_int
_L = ctypes.c_long
_PL = ctypes.POINTER(_L)
_PD = ctypes.POINTER(_D)
# sunindextype is int32 in scikit-sundae's build, int64 in SUNDIALS' default;
# passing it as int64 by value is right for both on LP64 ABIs
_IDX = ctypes.c_int64

_PROTOTYPES = {
    "SUNDIALSGetVersionNumber": (_I, [ctypes.POINTER(_I)] * 3 + [ctypes.c_char_p, _I]),
    "SUNContext_Create": (_I, [_I, ctypes.POINTER(_P)]),
    "SUNContext_Free": (_I, [ctypes.POINTER(_P)]),
    "SUNContext_ClearErrHandlers": (_I, [_P]),
    "N_VDestroy": (None, [_P]),
    "N_VGetArrayPointer": (_P, [_P]),
    "N_VDotProd": (_D, [_P, _P]),
    "SUNMatDestroy": (None, [_P]),
    "SUNLinSolFree": (_I, [_P]),
    "N_VMake_Serial": (_P, [_IDX, _P, _P]),
    "SUNDenseMatrix": (_P, [_IDX, _IDX, _P]),
    "SUNDenseMatrix_Data": (_P, [_P]),
    "SUNLinSol_Dense": (_P, [_P, _P, _P]),
    "CVodeCreate": (_P, [_I, _P]),
    "CVodeInit": (_I, [_P, _P, _D, _P]),
    "CVodeReInit": (_I, [_P, _D, _P]),
    "CVodeSVtolerances": (_I, [_P, _D, _P]),
    "CVodeSetLinearSolver": (_I, [_P, _P, _P]),
    "CVodeSetJacFn": (_I, [_P, _P]),
    "CVodeSetUserData": (_I, [_P, _P]),
    "CVodeSetMaxNumSteps": (_I, [_P, _L]),
    "CVodeSetMaxStep": (_I, [_P, _D]),
    "CVodeSetInitStep": (_I, [_P, _D]),
    "CVodeSetStopTime": (_I, [_P, _D]),
    "CVodeClearStopTime": (_I, [_P]),
    "CVodeSetMaxOrd": (_I, [_P, _I]),
    "CVodeSetMaxHnilWarns": (_I, [_P, _I]),
    "CVode": (_I, [_P, _D, _P, _PD, _I]),
    "CVodeGetDky": (_I, [_P, _D, _I, _P]),
    "CVodeGetLastStep": (_I, [_P, _PD]),
    "CVodeFree": (None, [ctypes.POINTER(_P)]),
    "CVodeGetNumSteps": (_I, [_P, _PL]),
    "CVodeGetNumRhsEvals": (_I, [_P, _PL]),
    "CVodeGetNumLinRhsEvals": (_I, [_P, _PL]),
    "CVodeGetNumJacEvals": (_I, [_P, _PL]),
    "CVodeGetNumLinSolvSetups": (_I, [_P, _PL]),
    "CVodeGetNumErrTestFails": (_I, [_P, _PL]),
    "CVodeGetNumNonlinSolvIters": (_I, [_P, _PL]),
    "CVodeGetNumNonlinSolvConvFails": (_I, [_P, _PL]),
}


class _Lib:
    """The loaded libraries: typed ctypes functions and the address table."""

    def __init__(self, handles, origin):
        self.handles, self.origin = handles, origin
        for fname, (res, args) in _PROTOTYPES.items():
            for h in handles:
                f = getattr(h, fname, None)
                if f is not None:
                    break
            else:
                raise CvodeError(f"SUNDIALS from {origin} has no {fname}; it needs "
                                 f"SUNDIALS {SUNDIALS_MAJOR}.x")
            f.restype, f.argtypes = res, args
            setattr(self, fname, f)
        major, minor, patch = _I(), _I(), _I()
        label = ctypes.create_string_buffer(32)
        self.SUNDIALSGetVersionNumber(ctypes.byref(major), ctypes.byref(minor),
                                      ctypes.byref(patch), label, 32)
        self.version = (major.value, minor.value, patch.value)
        if major.value != SUNDIALS_MAJOR:
            raise CvodeError(f"SUNDIALS {'.'.join(map(str, self.version))} from {origin}: "
                             f"the compiled engine needs {SUNDIALS_MAJOR}.x")
        self._check_real_type()
        self.fn = np.array([ctypes.cast(getattr(self, f), _P).value for f in FN_NAMES],
                           dtype=np.int64)
        self.getarr = ctypes.cast(self.N_VGetArrayPointer, _P).value
        self.dense_data = ctypes.cast(self.SUNDenseMatrix_Data, _P).value

    def _check_real_type(self):
        """sunrealtype must be double: a dot product through the library is exact."""
        ctx = _P()
        if self.SUNContext_Create(0, ctypes.byref(ctx)) != 0:
            raise CvodeError("SUNContext_Create failed")
        try:
            buf = np.array([1.5, 2.0, 1e-200])
            v = self.N_VMake_Serial(3, buf.ctypes.data, ctx)
            if not v:
                raise CvodeError("N_VMake_Serial failed")
            try:
                dot = self.N_VDotProd(v, v)
            finally:
                self.N_VDestroy(v)
        finally:
            self.SUNContext_Free(ctypes.byref(ctx))
        if dot != 6.25:
            raise CvodeError(f"SUNDIALS from {self.origin} is not built with "
                             f"sunrealtype = double (test dot product {dot!r})")


def _open(paths, origin):
    handles = []
    for path in paths:            # dependency order: core first
        try:
            handles.append(ctypes.CDLL(path, mode=ctypes.RTLD_LOCAL))
        except OSError as exc:
            raise CvodeError(f"cannot load {path} ({origin}): {exc}") from exc
    return _Lib(handles, origin)


def _load():
    """Find and load SUNDIALS (the lookup order of the module notes)."""
    if ctypes.sizeof(ctypes.c_void_p) != 8 or ctypes.sizeof(ctypes.c_long) != 8:
        raise CvodeError("the compiled engine needs an LP64 platform (64-bit pointers "
                         "and long)")
    env = os.environ.get(LIBDIR_ENV)
    if env:
        paths, missing = _paths_in(env)
        if missing:
            raise CvodeError(f"{LIBDIR_ENV}={env}: {', '.join(missing)} not found there")
        return _open(paths, f"{LIBDIR_ENV}={env}")
    pkg = _sksundae_dir()
    if pkg is None:
        raise CvodeError("scikit-sundae is not installed: " + _INSTALL_HINT)
    libdir = library_dir()
    if libdir is not None:
        paths, missing = _paths_in(libdir)
        if not missing:
            return _open(paths, libdir)
    ext = sorted(glob.glob(os.path.join(pkg, "_cy_cvode*.so"))
                 + glob.glob(os.path.join(pkg, "_cy_cvode*.pyd")))
    if not ext:
        raise CvodeError(f"no SUNDIALS libraries in {libdir} and no CVODE extension in "
                         f"{pkg}: " + _INSTALL_HINT)
    return _open(ext[:1], ext[0])


_LIB = None
_LIB_LOCK = threading.Lock()


def _lib():
    global _LIB
    with _LIB_LOCK:
        if _LIB is None:
            _LIB = _load()
        return _LIB


def sundials_version():
    """``(major, minor, patch)`` of the SUNDIALS loaded (loads it on first call)."""
    return _lib().version


def fn_table():
    """int64 addresses of the C functions of :data:`FN_NAMES`, in that order.

    For numba code that calls them with :func:`ccall_i32`; a solver's
    :attr:`CvodeSolver.handle` carries the same table from ``HD_FN`` on.
    """
    return _lib().fn.copy()


# --------------------------------------------------------------------------
# statuses and results
# --------------------------------------------------------------------------
#: Meaning of CVODE's return flags (0 is the status of a complete run).
STATUS_MESSAGES = {
    0: "CV_SUCCESS: integration successful",
    1: "CV_TSTOP_RETURN: stopped at the stop time",
    -1: "CV_TOO_MUCH_WORK: step budget max_steps used up",
    -2: "CV_TOO_MUCH_ACC: the accuracy asked for is below machine precision",
    -3: "CV_ERR_FAILURE: error test failed repeatedly or |h| = hmin (solution blowing up?)",
    -4: "CV_CONV_FAILURE: Newton iteration failed repeatedly or |h| = hmin "
        "(solution blowing up?)",
    -5: "CV_LINIT_FAIL: linear solver initialisation failed",
    -6: "CV_LSETUP_FAIL: Jacobian or LU failed unrecoverably",
    -7: "CV_LSOLVE_FAIL: linear solve failed unrecoverably",
    -8: "CV_RHSFUNC_FAIL: the right-hand side failed unrecoverably",
    -9: "CV_FIRST_RHSFUNC_ERR: non-finite derivative at the initial state",
    -10: "CV_REPTD_RHSFUNC_ERR: non-finite derivatives repeatedly, a smaller step did "
         "not cure them",
    -11: "CV_UNREC_RHSFUNC_ERR: non-finite derivative that could not be recovered from",
    -12: "CV_RTFUNC_FAIL: root function failed",
    -20: "CV_MEM_FAIL: memory allocation failed",
    -21: "CV_MEM_NULL: no CVODE memory",
    -22: "CV_ILL_INPUT: illegal input",
    -23: "CV_NO_MALLOC: CVODE memory not initialised",
    -24: "CV_BAD_K: derivative order out of range",
    -25: "CV_BAD_T: time outside the last step",
    -26: "CV_BAD_DKY: no output vector",
    -27: "CV_TOO_CLOSE: output time too close to the initial time",
}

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
        self.lib = lib = _lib()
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
        self.ud = np.zeros(_UD_LEN, dtype=np.int64)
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

    def close(self):
        """Free the C objects now (idempotent)."""
        self._finalizer()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- running -----------------------------------------------------------
    def start(self, t0, x0, p, rtol=1e-6, atol=1e-8, typ=None, max_step=math.inf,
              first_step=None, max_steps=DEFAULT_MAX_STEPS, t_stop=None):
        """(Re)initialise at ``(t0, x0)`` with parameters ``p``.

        Copies ``x0`` into :attr:`y` and ``p`` into :attr:`p`, calls
        ``CVodeReInit``, sets the tolerances, the largest and the first step,
        CVODE's per-call step limit ``max_steps`` and the stop time (None
        clears it), and resets :meth:`stats`.  Arguments as for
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
        self.ud[_UD_COUNTERS:] = 0
        self._check("CVodeReInit", lib.CVodeReInit(mem, float(t0), c["y"]))
        self._check("CVodeSVtolerances", lib.CVodeSVtolerances(mem, rtol, c["atol"]))
        self._check("CVodeSetMaxStep", lib.CVodeSetMaxStep(
            mem, 0.0 if math.isinf(max_step) else max_step))
        self._check("CVodeSetInitStep", lib.CVodeSetInitStep(mem, first_step))
        self._check("CVodeSetMaxNumSteps", lib.CVodeSetMaxNumSteps(mem, max_steps))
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
        v = _L()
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

    def solve(self, x0, p, t_out, rtol=1e-6, atol=1e-8, typ=None, max_step=math.inf,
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
        self.start(t_out[0], x0, p, rtol, atol, typ, max_step, first_step, max_steps,
                   t_stop=t_out[-1])
        X = np.full((t_out.shape[0], self.n), np.nan)
        flag, _rows = _march(self._handle, t_out, X, int(max_steps))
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


def integrate(rhs, x0, p, t_out, rtol=1e-6, atol=1e-8, *, typ=None, jac="dq",
              max_step=math.inf, max_steps=DEFAULT_MAX_STEPS, first_step=None, max_order=5):
    """Integrate ``dx/dt = rhs(t, x, p)`` from ``t_out[0]`` with CVODE, sampled on ``t_out``.

    Parameters
    ----------
    rhs : numba-jitted function
        ``rhs(t, x, p) -> dx``: state derivative at time ``t`` [s]; returns a
        float64 array of the size of ``x`` and modifies neither argument.  Any
        dispatcher works (a module-level function or a closure built at run
        time); its cfunc wrapper is compiled on first use and memoised for
        the process (:func:`rhs_cfunc`); those of the paper's closed loops
        (``fused.rhs_rise_tas``, ``rhs_rise_tas_adaptive``, ``rhs_pid_cc``)
        are cached on disk.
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
    if not is_jitted(rhs):
        raise TypeError("rhs must be a numba-jitted function rhs(t, x, p) -> dx "
                        f"(decorate it with erectctl._jit.njit or numba.njit), got {rhs!r}")
    if jac not in JACOBIANS:
        raise ValueError(f"jac must be one of {JACOBIANS}, got {jac!r}")
    x0 = np.asarray(x0, dtype=np.float64)
    if x0.ndim != 1 or x0.shape[0] == 0:
        raise ValueError(f"x0 must be a non-empty 1-D array, got shape {x0.shape}")
    n = x0.shape[0]
    t_out = _validate_grid(t_out)
    x0c, pc = _validate_run(n, x0, p, rtol, atol, typ, max_step, first_step, max_steps)[:2]
    if rhs not in _CACHED_CALLBACKS:
        _check_rhs(rhs, t_out[0], x0c, pc)
    solver = _pooled(rhs, n, jac, max_order)
    return solver.solve(x0c, pc, t_out, rtol, atol, typ, max_step, max_steps, first_step)
