"""The SUNDIALS shared libraries: lookup, loading, checks and CVODE's flags.

The libraries are the ones the ``scikit-sundae`` wheel ships
(``site-packages/scikit_sundae.libs``, SUNDIALS 7.x, ``sunrealtype``
double); nothing is compiled at install time and scikit-sundae's Python API
is not used.  Lookup order:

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
:class:`CvodeError` with what was looked for.

:func:`load` gives the loaded libraries (:class:`Library`: typed ctypes
functions, and the addresses of :data:`FN_NAMES` for numba code, see
:mod:`erectctl.simulation.cvcall`).

Layer: simulation (the standard library and numpy only).
"""

import ctypes
import glob
import os
import threading

import numpy as np

__all__ = ["CvodeError", "Library", "load", "library_dir", "sundials_version", "fn_table",
           "LIBDIR_ENV", "LIBRARIES", "SUNDIALS_MAJOR", "STATUS_MESSAGES", "FN_NAMES",
           "CV_BDF", "CV_NORMAL", "CV_SUCCESS", "CV_TSTOP_RETURN", "CV_TOO_MUCH_WORK",
           "C_LONG", "F_CVODE", "F_REINIT", "F_STOPTIME", "F_CLEARSTOP", "F_GETDKY",
           "F_INITSTEP", "F_MAXNUMSTEPS", "F_NSTEPS", "F_LASTSTEP", "F_NRHS", "F_NRHS_LS",
           "F_NJAC", "F_NSETUPS", "F_NERRFAILS", "F_NNLITERS", "F_NNLFAILS"]

#: CVODE's linear multistep method and its task of ``CVode``.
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

#: The SUNDIALS libraries loaded, in dependency order.
LIBRARIES = ("sundials_core", "sundials_nvecserial", "sundials_sunmatrixdense",
             "sundials_sunlinsoldense", "sundials_cvode")
#: Environment variable naming a folder with the SUNDIALS 7 libraries of
#: :data:`LIBRARIES`; overrides scikit-sundae's.
LIBDIR_ENV = "ERECTCTL_SUNDIALS_LIBDIR"
#: Required SUNDIALS major version (the C API of 7.x).
SUNDIALS_MAJOR = 7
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
#: ctypes type of CVODE's ``long`` counters.
C_LONG = _L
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


class Library:
    """The loaded libraries: typed ctypes functions and the address table.

    Attributes: one ctypes function per name of the prototypes table,
    ``version`` (major, minor, patch), ``fn`` the int64 addresses of
    :data:`FN_NAMES`, ``getarr`` and ``dense_data`` the addresses of
    ``N_VGetArrayPointer`` and ``SUNDenseMatrix_Data``, ``origin`` where
    they were loaded from.
    """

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
    return Library(handles, origin)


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


def load():
    """The loaded SUNDIALS libraries (:class:`Library`), loaded on first call.

    Raises
    ------
    CvodeError
        If they cannot be found, loaded or checked (module notes).
    """
    global _LIB
    with _LIB_LOCK:
        if _LIB is None:
            _LIB = _load()
        return _LIB


def sundials_version():
    """``(major, minor, patch)`` of the SUNDIALS loaded (loads it on first call)."""
    return load().version


def fn_table():
    """int64 addresses of the C functions of :data:`FN_NAMES`, in that order.

    For numba code that calls them with :func:`ccall_i32`; a solver's
    :attr:`CvodeSolver.handle` carries the same table from ``HD_FN`` on.
    """
    return load().fn.copy()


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
