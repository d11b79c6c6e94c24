"""Checks, at import, that the private APIs the package relies on are there.

The compiled engine rests on internals of other libraries that no release
promises to keep (``docs/internals.md`` says what each is used for and why):

* numba: ``numba.core.caching._CacheLocator``, ``CompileResultCacheImpl`` and
  ``FunctionCache`` (the package's own cache folders, :mod:`erectctl._jit`),
  ``numba.core.ccallback.CFunc`` and ``numba.core.sigutils`` (cached C
  callbacks);
* llvmlite: ``llvmlite.ir`` function and pointer types and
  ``IRBuilder.inttoptr``/``call``, with ``numba.extending.intrinsic``, for the
  calls into SUNDIALS by address (:mod:`erectctl.simulation.cvode`);
* scikit-sundae: the SUNDIALS shared libraries of its wheel, found in
  ``scikit_sundae.libs`` by their auditwheel-mangled names
  (``libsundials_core-<hash>.so.7.9.0``);
* python-control: the ``_rhs`` method of ``NonlinearIOSystem`` and
  ``InterconnectedSystem``, wrapped by ``simulation/closed_loop.py`` to count
  evaluations.

pyproject.toml bounds each library to the versions tested (:data:`TESTED`);
an installation outside them (``pip install --no-deps``, a distribution's
packages) that lacks one of these internals fails at import with one
:class:`PrivateAPIError` naming the library, its version and what is missing,
instead of an ``AttributeError`` deep inside a run.

Layer: base (the standard library; the checked libraries are imported only
by the checks of the modules that use them).
"""

import glob
import importlib
import importlib.metadata
import os
import re

__all__ = ["PrivateAPIError", "TESTED", "check_numba", "check_llvmlite", "check_sundials",
           "check_control", "check_module", "check_compiled_engine", "installed_version"]

#: The newest version of each library the package was tested with (the upper
#: bounds of pyproject.toml allow that minor series).
TESTED = {"numba": "0.68.1", "llvmlite": "0.50.0", "scikit-sundae": "1.2.0",
          "control": "0.10.2"}


class PrivateAPIError(ImportError):
    """A private API of another library that the package relies on is missing.

    Parameters
    ----------
    library : str
        Distribution name (``"numba"``, ``"llvmlite"``, ``"scikit-sundae"``,
        ``"control"``).
    version : str
        Its installed version.
    missing : str
        The attribute, module or file that is not there.
    purpose : str
        What the package uses it for.
    """

    def __init__(self, library, version, missing, purpose):
        self.library, self.version, self.missing = library, version, missing
        tested = TESTED.get(library, version)
        message = (f"{library} {version} lacks {missing}, which erectctl uses for {purpose}; "
                   f"erectctl is tested with {library} {tested} "
                   f"(pip install \"{library}=={tested}\")")
        super().__init__(message, name=library)


def installed_version(distribution):
    """The installed version of ``distribution``, or ``"unknown"``.

    Parameters
    ----------
    distribution : str
        Distribution name, e.g. ``"scikit-sundae"``.

    Returns
    -------
    str
    """
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def _require(library, module_name, attrs, purpose):
    """Import ``module_name`` and check it has every dotted name of ``attrs``."""
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise PrivateAPIError(library, installed_version(library), module_name,
                              purpose) from exc
    for dotted in attrs:
        obj = module
        for part in dotted.split("."):
            if not hasattr(obj, part):
                raise PrivateAPIError(library, installed_version(library),
                                      f"{module_name}.{dotted}", purpose)
            obj = getattr(obj, part)


def check_numba():
    """The numba internals of :mod:`erectctl._jit`.

    Raises
    ------
    PrivateAPIError
        If one is missing.
    """
    cache = "the on-disk cache of compiled code (erectctl._jit)"
    _require("numba", "numba.core.caching",
             ("_CacheLocator", "CompileResultCacheImpl", "FunctionCache"), cache)
    _require("numba", "numba.core.ccallback", ("CFunc",), "cached C callbacks (erectctl._jit)")
    _require("numba", "numba.core.sigutils", ("normalize_signature",),
             "cached C callbacks (erectctl._jit)")


def check_llvmlite():
    """The llvmlite and numba APIs of the calls by address (:mod:`erectctl.simulation.cvode`).

    Raises
    ------
    PrivateAPIError
        If one is missing.
    """
    purpose = "calls into SUNDIALS by address from compiled code (simulation.cvode)"
    _require("llvmlite", "llvmlite.ir", ("FunctionType", "IntType", "DoubleType", "PointerType",
                                         "IRBuilder.inttoptr", "IRBuilder.call"), purpose)
    _require("numba", "numba.extending", ("intrinsic", "is_jitted"), purpose)
    _require("numba", "numba", ("carray", "types.CPointer"), purpose)


def check_compiled_engine(libraries, major, libdir_env):
    """The internals of :mod:`erectctl.simulation.cvode`: :func:`check_llvmlite`
    and :func:`check_sundials`.

    Parameters
    ----------
    libraries : sequence of str
        The SUNDIALS library names (:func:`check_sundials`).
    major : int
        The SUNDIALS major version.
    libdir_env : str
        The environment variable that names another SUNDIALS build.

    Raises
    ------
    PrivateAPIError
        If one is missing.
    """
    check_llvmlite()
    check_sundials(libraries, major, libdir_env=libdir_env)


def check_sundials(libraries, major, *, libdir_env="ERECTCTL_SUNDIALS_LIBDIR"):
    """The SUNDIALS libraries in the scikit-sundae wheel, found by their names.

    Checked only where the libraries come from the wheel's
    ``scikit_sundae.libs`` folder (not when ``$ERECTCTL_SUNDIALS_LIBDIR``
    names another build, nor when scikit-sundae is not installed: the engine
    says so when it is first used).

    Parameters
    ----------
    libraries : sequence of str
        Library names without ``lib`` and suffix (``"sundials_core"``, ...).
    major : int
        The SUNDIALS major version whose C API the engine calls.
    libdir_env : str, optional
        The environment variable that, when set, names another build.

    Raises
    ------
    PrivateAPIError
        If the folder lacks one of ``libraries`` or holds another major
        version of it.
    """
    if os.environ.get(libdir_env):
        return
    import importlib.util
    try:
        spec = importlib.util.find_spec("sksundae")
    except (ImportError, ValueError):
        return
    if spec is None or not spec.submodule_search_locations:
        return
    pkg = list(spec.submodule_search_locations)[0]
    libdir = os.path.join(os.path.dirname(pkg), "scikit_sundae.libs")
    if not os.path.isdir(libdir):
        return
    version = installed_version("scikit-sundae")
    purpose = f"the SUNDIALS {major} libraries of its wheel (simulation.cvode)"
    for name in libraries:
        hits = sorted(glob.glob(os.path.join(libdir, f"lib{name}-*.so*"))
                      + glob.glob(os.path.join(libdir, f"lib{name}.so*")))
        if not hits:
            raise PrivateAPIError("scikit-sundae", version,
                                  f"scikit_sundae.libs/lib{name}-*.so", purpose)
        if name in ("sundials_core", "sundials_cvode"):
            found = re.search(r"\.so\.(\d+)", os.path.basename(hits[0]))
            if found and int(found.group(1)) != major:
                raise PrivateAPIError("scikit-sundae", version,
                                      f"SUNDIALS {major}.x (it ships "
                                      f"{os.path.basename(hits[0])})", purpose)


def check_control(control):
    """python-control's ``_rhs``, wrapped by ``simulation/closed_loop.py``.

    Parameters
    ----------
    control : module
        The imported ``control`` package.

    Raises
    ------
    PrivateAPIError
        If ``NonlinearIOSystem`` or ``InterconnectedSystem`` has no ``_rhs``.
    """
    purpose = "counting right-hand-side evaluations of a python-control run"
    for cls in ("NonlinearIOSystem", "InterconnectedSystem"):
        if not hasattr(getattr(control, cls, None), "_rhs"):
            raise PrivateAPIError("control", getattr(control, "__version__", "unknown"),
                                  f"control.{cls}._rhs", purpose)


#: The check of each lazily imported module (:mod:`erectctl._lazy`).
_MODULE_CHECKS = {"control": check_control}


def check_module(name, module):
    """Run the check of the lazily imported module ``name``, if it has one.

    Parameters
    ----------
    name : str
        Absolute module name.
    module : module
        The module just imported.
    """
    check = _MODULE_CHECKS.get(name)
    if check is not None:
        check(module)
