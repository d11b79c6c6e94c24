"""Controller references: the text that names a controller on the command line or in a spec.

A reference is one of

* a paper controller's name, :data:`erectctl.CONTROLLER_NAMES`
  (``"RISE-TAS"``), returned as it is;
* ``path/to/file.py:NAME``: the object ``NAME`` of that Python file (a path
  relative to ``base``, by default the working directory);
* ``package.module:NAME``: the object ``NAME`` of an importable module.

``NAME`` may be dotted (``module:holder.ctrl``) and must be an
:class:`~erectctl.controllers.protocol.Controller` (not a function that
builds one: call it in the file, ``PI_CC = pi_cross_coupling()``).
:func:`load_controller` is the one place where such text becomes a
controller: every command with ``--controller`` (``erectctl simulate``,
``linearize``, ``check-gains``, ``frest``, ``report``, ``campaign``), the
campaign specs' ``controllers = [...]`` and ``erectctl tune`` call it.

A file is imported once per process and absolute path, as a module named
``erectctl_user_<stem>_<hash>`` (stable, so that numba's cache of its laws
is found again by the next process); its folder is not put on
``sys.path``.  Importing a file runs it: a reference is code the user
chose to run, as with ``python file.py``.  In a campaign each worker
process (or Dask worker) imports the file itself from its absolute path
(:func:`absolute_reference`), which must exist there.

Layer: controllers.
"""

import hashlib
import importlib
import importlib.util
import inspect
import os
import pathlib
import re
import sys
import threading

from ..errors import ParameterError
from .gains import CONTROLLER_NAMES
from .protocol import Controller

__all__ = ["load_controller", "is_reference", "absolute_reference", "split_reference",
           "describe_controller"]

_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")
_MODULES: dict[str, object] = {}
_LOCK = threading.RLock()


def is_reference(text):
    """True when ``text`` names a user's controller (``FILE.py:NAME`` or ``module:NAME``)."""
    return isinstance(text, str) and ":" in text and text not in CONTROLLER_NAMES


def _is_file(target):
    return target.endswith(".py") or "/" in target or os.sep in target


def split_reference(text):
    """``(target, name, is_file)`` of a reference ``target:NAME`` (checks the syntax only).

    Raises
    ------
    ParameterError
        Naming the reference and what is missing or malformed.
    """
    target, sep, name = str(text).rpartition(":")
    if not sep or not target.strip():
        raise ParameterError(f"controller reference {text!r}: expected FILE.py:NAME or "
                             f"package.module:NAME")
    if not _IDENT.match(name):
        raise ParameterError(f"controller reference {text!r}: {name!r} is not a Python name "
                             f"(the object after the last ':')")
    is_file = _is_file(target)
    if not is_file and not _IDENT.match(target):
        raise ParameterError(f"controller reference {text!r}: {target!r} is neither a .py "
                             f"file nor a dotted module name")
    return target, name, is_file


def absolute_reference(text, *, base=None):
    """``text`` with a relative file made absolute against ``base`` (a paper name unchanged).

    What a campaign gives its workers, whose working directory may differ.
    """
    if not is_reference(text):
        return text
    target, name, is_file = split_reference(text)
    if not is_file:
        return text
    return f"{_resolve_path(target, base)}:{name}"


def _resolve_path(target, base):
    path = pathlib.Path(target).expanduser()
    if not path.is_absolute():
        path = pathlib.Path(base if base is not None else os.getcwd()) / path
    return pathlib.Path(os.path.abspath(path))


def _failure(text, where, exc):
    detail = " ".join(str(exc).split())
    if isinstance(exc, SyntaxError) and exc.lineno is not None:
        detail = f"{exc.msg} (line {exc.lineno})"
    kind = type(exc).__name__
    return ParameterError(f"controller reference {text!r}: importing {where} failed: {kind}"
                          f"{': ' + detail if detail else ''}")


def _import_file(text, path):
    key = str(path)
    with _LOCK:
        if key in _MODULES:
            return _MODULES[key]
        if not path.is_file():
            what = "is not a file" if path.exists() else "no such file"
            raise ParameterError(f"controller reference {text!r}: {path}: {what}")
        stem = re.sub(r"\W", "_", path.stem)
        modname = f"erectctl_user_{stem}_{hashlib.sha1(key.encode()).hexdigest()[:10]}"
        spec = importlib.util.spec_from_file_location(modname, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[modname] = module
        try:
            spec.loader.exec_module(module)
        except (Exception, SystemExit) as exc:  # noqa: BLE001 -- the user's file: any failure
            del sys.modules[modname]
            raise _failure(text, path, exc) from None
        _MODULES[key] = module
        return module


def _import_module(text, target):
    try:
        return importlib.import_module(target)
    except ModuleNotFoundError as exc:
        if exc.name is not None and (target == exc.name or target.startswith(exc.name + ".")):
            raise ParameterError(f"controller reference {text!r}: no module named "
                                 f"{exc.name!r} (is it installed or on PYTHONPATH?)") from None
        raise _failure(text, f"module {target!r}", exc) from None
    except (Exception, SystemExit) as exc:  # noqa: BLE001 -- the user's module: any failure
        raise _failure(text, f"module {target!r}", exc) from None


def _controllers_in(module):
    return sorted(k for k, v in vars(module).items() if isinstance(v, Controller))


def _kind(obj):
    """What ``obj`` is, for the message (a function: how to make a Controller of it)."""
    kind = f"a {type(obj).__name__}"
    if callable(obj) and not isinstance(obj, type):
        kind += f" (call it in the file: NAME = {getattr(obj, '__name__', 'f')}(...))"
    return kind


def load_controller(text, *, base=None):
    """The controller a reference names: a paper name as it is, else the Controller it imports.

    Parameters
    ----------
    text : str
        A name of :data:`erectctl.CONTROLLER_NAMES`, ``path/to/file.py:NAME``
        or ``package.module:NAME`` (module docstring).
    base : path-like, optional
        The folder a relative file is found from (a campaign spec's folder;
        default the working directory).

    Returns
    -------
    str or Controller
        The paper name, or the :class:`~erectctl.controllers.protocol.Controller`.

    Raises
    ------
    ParameterError
        One line naming the reference and what went wrong: an unknown paper
        name, a malformed reference, a missing file or module, the error the
        import raised (type and message; a syntax error with its line), a
        missing name (with the Controllers the module has), or an object
        that is not a Controller (with its type).
    """
    if not isinstance(text, str):
        raise ParameterError(f"a controller reference is a string, got {type(text).__name__}")
    if text in CONTROLLER_NAMES:
        return text
    if ":" not in text:
        raise ParameterError(f"unknown controller {text!r}; choose from "
                             f"{', '.join(CONTROLLER_NAMES)}, or give your own as "
                             f"FILE.py:NAME or package.module:NAME")
    target, name, is_file = split_reference(text)
    if is_file:
        path = _resolve_path(target, base)
        module, where = _import_file(text, path), str(path)
    else:
        module, where = _import_module(text, target), f"module {target!r}"
    obj = module
    for part in name.split("."):
        if not hasattr(obj, part):
            found = _controllers_in(module)
            has = (f"its Controllers: {', '.join(found)}" if found
                   else "it defines no erectctl.Controller at module level")
            raise ParameterError(f"controller reference {text!r}: {where} has no name "
                                 f"{name!r} ({has})")
        obj = getattr(obj, part)
    if not isinstance(obj, Controller):
        raise ParameterError(f"controller reference {text!r}: {name!r} in {where} is "
                             f"{_kind(obj)}, not an erectctl.Controller")
    return obj


def describe_controller(ctrl):
    """What decides a user controller's runs, JSON-ready (a campaign's fingerprint holds it).

    Returns
    -------
    dict
        ``name``, ``parameters`` ({name: value}), ``measurements``,
        ``states``, ``outputs`` and ``law_source_sha256`` (the SHA-256 of the
        file the law is defined in; None where it has none), so that a
        campaign resumed after the controller was edited is recognised as
        another one.
    """
    py_func = getattr(ctrl.law, "py_func", ctrl.law)
    try:
        with open(inspect.getfile(py_func), "rb") as f:
            digest = hashlib.sha256(f.read()).hexdigest()
    except (TypeError, OSError):
        digest = None
    return {"name": ctrl.name,
            "parameters": {k: float(v) for k, v in zip(ctrl.parameter_names, ctrl.parameters)},
            "measurements": list(ctrl.measurements), "states": list(ctrl.states),
            "outputs": list(ctrl.outputs), "law_source_sha256": digest}
