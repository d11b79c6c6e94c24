"""The public API carries type hints, and mypy finds no error in the package.

* mypy runs on the package with the configuration of pyproject.toml
  (``python -m mypy``: ``disallow_untyped_defs`` on the public modules,
  ``disallow_incomplete_defs`` everywhere), in a child process started as soon
  as the suite is collected (``start_in_background``, tests/conftest.py), so
  that it runs beside the rest of the suite; its cache is kept in the user's
  temporary folder, not in the checkout.  Skipped when mypy is not installed
  (the ``lint`` extra has it; ``.ci/run`` installs it).
* Every name of every public module's ``__all__`` (docs/conf.py's
  ``API_MODULES``) is annotated: each parameter and the return of a
  function, of each public method of a class.
* The lazily loaded names of the packages (PEP 562 ``__getattr__``) are
  imported for type checkers too, so that a user's mypy sees
  ``erectctl.simulate`` with its signature instead of ``Any``; and it does:
  a call with a wrong argument type is reported.
"""

import ast
import dataclasses
import importlib
import importlib.util
import inspect
import os
import re
import subprocess
import sys
import tempfile
import textwrap

import pytest

from helpers import REPO, repo_env

#: The lazy packages and the name of their {name: module} map.
LAZY = {"erectctl": "_WHERE", "erectctl.analysis": "_MODULE_OF",
        "erectctl.reports": "_MODULE_OF"}


def _cache_dir():
    """mypy's cache, in the user's temporary folder (one per user)."""
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    return os.path.join(tempfile.gettempdir(), f"erectctl-mypy-cache-{uid}")


def _mypy(*args):
    return [sys.executable, "-m", "mypy", "--cache-dir", _cache_dir(), *args]


def _have_mypy():
    return importlib.util.find_spec("mypy") is not None


class _Mypy:
    """``python -m mypy`` on the package (pyproject.toml's configuration), in a child."""

    def __init__(self):
        self.proc = subprocess.Popen(_mypy(), cwd=REPO, env=repo_env(), text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        self._result = None

    def result(self):
        """(exit status, output) once mypy has finished."""
        if self._result is None:
            out, _ = self.proc.communicate(timeout=900)
            self._result = (self.proc.returncode, out)
        return self._result

    def stop(self):
        """End mypy if it still runs."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.communicate()


class _Nothing:
    def stop(self):
        """Nothing was started."""


_MYPY = pytest.StashKey[_Mypy]()


def start_in_background(session):
    """Start mypy once the suite is collected (tests/conftest.py calls this and
    ``stop()`` of what it returns at the end)."""
    if not _have_mypy():
        return _Nothing()
    run = _Mypy()
    session.config.stash[_MYPY] = run
    return run


@pytest.fixture(scope="module")
def mypy_run(request):
    if not _have_mypy():
        pytest.skip("mypy is not installed: pip install '.[lint]'")
    run = request.config.stash.get(_MYPY, None)
    if run is None:                            # not started by conftest.py: start it now
        run = _Mypy()
        request.addfinalizer(run.stop)
    return run.result()


@pytest.mark.xdist_group("mypy")  # one mypy run (pytest-xdist)
def test_mypy_finds_no_error_in_the_package(mypy_run):
    status, out = mypy_run
    assert status == 0, out[-6000:]
    assert "Success: no issues found" in out


@pytest.mark.xdist_group("mypy")  # one mypy run (pytest-xdist)
def test_a_wrong_argument_type_is_reported_to_a_user(mypy_run, tmp_path):
    """A user's mypy sees the hints through the lazy package attributes: a string
    case number and a misspelt keyword are errors, a right call is not."""
    status, out = mypy_run
    assert status == 0, out[-6000:]
    user = tmp_path / "user.py"
    user.write_text(textwrap.dedent("""\
        import erectctl
        from erectctl import analysis

        ok = erectctl.simulate("RISE-TAS", case=1, t_final=1.0)
        theta_deg: float = ok.tracking.Me
        bad = erectctl.simulate("RISE-TAS", case="1")
        m = analysis.margins(0.5, "RISE-TAS", omega_grid=None)
        """), encoding="utf-8")
    proc = subprocess.run(_mypy("--config-file", str(REPO / "pyproject.toml"), str(user)),
                          cwd=REPO, env=repo_env(), capture_output=True, text=True,
                          timeout=900)
    errors = [line for line in proc.stdout.splitlines() if ": error:" in line]
    lines = sorted({int(re.search(r"user\.py:(\d+):", e).group(1)) for e in errors
                    if "user.py:" in e})
    assert lines == [6, 7], proc.stdout[-4000:]


def _api_modules():
    """docs/conf.py's list of the public modules (read, not imported)."""
    text = (REPO / "docs" / "conf.py").read_text(encoding="utf-8")
    return re.findall(r'"([\w.]+)"', re.search(r"API_MODULES = \(([^)]*)\)", text).group(1))


def _unannotated(fn):
    """The parameters (and "return") of ``fn`` that have no annotation."""
    fn = inspect.unwrap(getattr(fn, "py_func", fn))       # a numba dispatcher: its function
    sig = inspect.signature(fn)
    missing = [p.name for p in sig.parameters.values()
               if p.name not in ("self", "cls") and p.annotation is inspect.Parameter.empty]
    if sig.return_annotation is inspect.Signature.empty and fn.__name__ != "__init__":
        missing.append("return")
    return missing


def _public_objects():
    """{qualified name: object} of every name of the public modules' __all__."""
    found = {}
    for modname in _api_modules():
        module = importlib.import_module(modname)
        getter = vars(module).get("__getattr__")
        for name in module.__all__:
            obj = getattr(module, name)
            if inspect.ismodule(obj) and getter is not None:
                obj = getter(name)             # a function named like its module
            found.setdefault(id(obj), (f"{modname}.{name}", obj))
    return dict(found.values())


def test_every_public_name_is_annotated():
    missing = {}
    for qualname, obj in _public_objects().items():
        if isinstance(obj, type):
            for attr, value in vars(obj).items():
                if attr.startswith("_") and attr not in ("__init__", "__call__"):
                    continue
                if attr == "__init__" and dataclasses.is_dataclass(obj):
                    continue                   # made from the annotated fields
                fn = value.__func__ if isinstance(value, (staticmethod, classmethod)) else value
                fn = fn.fget if isinstance(fn, property) else fn
                if inspect.isfunction(fn) and _unannotated(fn):
                    missing[f"{qualname}.{attr}"] = _unannotated(fn)
            if dataclasses.is_dataclass(obj):
                untyped = [f.name for f in dataclasses.fields(obj)
                           if f.type in (object, "object")]
                if untyped:
                    missing[f"{qualname} fields"] = untyped
        elif callable(obj) and _unannotated(obj):
            missing[qualname] = _unannotated(obj)
    assert missing == {}


def test_the_check_sees_a_missing_annotation():
    def half(x, y: float) -> float:
        return y / 2

    def whole(x: float):
        return x

    assert _unannotated(half) == ["x"]
    assert _unannotated(whole) == ["return"]


def _type_checking_imports(modname):
    """{name: absolute module} imported in the ``if TYPE_CHECKING:`` block of ``modname``."""
    module = importlib.import_module(modname)
    tree = ast.parse(inspect.getsource(module))
    found = {}
    for node in tree.body:
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            for imp in node.body:
                if isinstance(imp, ast.ImportFrom):
                    base = importlib.util.resolve_name("." * imp.level + (imp.module or ""),
                                                       modname)
                    for alias in imp.names:
                        found[alias.asname or alias.name] = base
    return found


@pytest.mark.parametrize("modname", sorted(LAZY))
def test_type_checkers_see_every_lazily_loaded_name(modname):
    """The names the package's ``__getattr__`` loads are the names its TYPE_CHECKING
    block imports, each from the module ``__getattr__`` loads it from."""
    module = importlib.import_module(modname)
    where = getattr(module, LAZY[modname])
    lazy = {name: importlib.util.resolve_name(
        mod if mod.startswith(("erectctl", ".")) else f".{mod}", modname)
        for name, mod in where.items()}
    assert _type_checking_imports(modname) == lazy
