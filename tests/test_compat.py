"""erectctl._compat: a missing private API of numba, llvmlite, scikit-sundae or
python-control is reported at import as one PrivateAPIError naming the library,
its version and what is missing."""

import importlib
import subprocess
import sys
import textwrap

import pytest

from erectctl import _compat
from erectctl._compat import PrivateAPIError
from helpers import repo_env


def test_the_installed_libraries_pass_every_check():
    import control
    _compat.check_numba()
    _compat.check_llvmlite()
    _compat.check_control(control)
    from erectctl.simulation import cvode
    _compat.check_sundials(cvode.LIBRARIES, cvode.SUNDIALS_MAJOR)


def test_a_missing_numba_internal_names_library_version_and_attribute(monkeypatch):
    import numba
    import numba.core.caching as caching
    monkeypatch.delattr(caching, "_CacheLocator")
    with pytest.raises(PrivateAPIError) as info:
        _compat.check_numba()
    err = info.value
    assert isinstance(err, ImportError)
    assert (err.library, err.version) == ("numba", numba.__version__)
    assert err.missing == "numba.core.caching._CacheLocator"
    assert f"numba {numba.__version__}" in str(err)
    assert "_CacheLocator" in str(err)


def test_importing_the_package_with_a_missing_internal_fails_with_one_clear_error():
    """The check runs at import: in a fresh interpreter where numba's ccallback
    has lost CFunc, ``import erectctl.model`` raises PrivateAPIError, not an
    AttributeError from inside a compilation."""
    code = textwrap.dedent("""
        import numba.core.ccallback as cc
        del cc.CFunc
        try:
            import erectctl.model
        except ImportError as exc:
            print(type(exc).__name__, exc.name, exc.missing)
    """)
    out = subprocess.run([sys.executable, "-c", code], env=repo_env(), capture_output=True,
                         text=True, timeout=120, check=True)
    assert out.stdout.split() == ["PrivateAPIError", "numba", "numba.core.ccallback.CFunc"]


def test_a_missing_llvmlite_builder_method_is_named(monkeypatch):
    from llvmlite import ir
    monkeypatch.delattr(ir.IRBuilder, "inttoptr")
    with pytest.raises(PrivateAPIError, match=r"llvmlite\.ir\.IRBuilder\.inttoptr") as info:
        _compat.check_llvmlite()
    assert info.value.library == "llvmlite"


def test_python_control_without_rhs_is_refused_when_first_used(monkeypatch):
    import control
    monkeypatch.delattr(control.NonlinearIOSystem, "_rhs")
    monkeypatch.delattr(control.InterconnectedSystem, "_rhs", raising=False)
    from erectctl._lazy import LazyModule
    lazy = LazyModule("control")
    with pytest.raises(PrivateAPIError) as info:
        lazy.ss
    assert info.value.missing == "control.NonlinearIOSystem._rhs"
    assert f"control {control.__version__}" in str(info.value)


def test_sundials_libraries_missing_from_the_wheel_folder(tmp_path, monkeypatch):
    """A scikit-sundae whose ``scikit_sundae.libs`` lacks libsundials_cvode, or
    ships another SUNDIALS major version, is refused by name."""
    pkg = tmp_path / "sksundae"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    libs = tmp_path / "scikit_sundae.libs"
    libs.mkdir()
    core = libs / "libsundials_core-0123abcd.so.7.9.0"
    core.write_text("")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv("ERECTCTL_SUNDIALS_LIBDIR", raising=False)
    importlib.invalidate_caches()
    monkeypatch.delitem(sys.modules, "sksundae", raising=False)
    with pytest.raises(PrivateAPIError, match="libsundials_cvode"):
        _compat.check_sundials(("sundials_core", "sundials_cvode"), 7)
    core.rename(libs / "libsundials_core-0123abcd.so.8.0.0")
    with pytest.raises(PrivateAPIError, match=r"SUNDIALS 7\.x \(it ships "
                                               r"libsundials_core-0123abcd\.so\.8\.0\.0\)"):
        _compat.check_sundials(("sundials_core",), 7)
    # another build named by the variable is checked when it is loaded, not here
    monkeypatch.setenv("ERECTCTL_SUNDIALS_LIBDIR", str(tmp_path))
    _compat.check_sundials(("sundials_core", "sundials_cvode"), 7)
