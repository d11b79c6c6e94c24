"""Write the intersphinx inventories of python-control, numpy and matplotlib.

Neither project's ``objects.inv`` is available offline here (Debian 12 ships
no numpy or matplotlib documentation package, and python-control has none),
so this script writes one by introspecting the installed package and
pointing each object at the page the project's own Sphinx build gives it
(the URL schemes are listed with each writer below).  Run it from the
repository root after installing the versions the site links to::

    pip install sphobjinv
    python docs/_inventories/generate.py

It writes ``control.inv``, ``numpy.inv`` and ``matplotlib.inv`` beside
itself; the other inventories are copied from Debian packages (README.md).
"""

import inspect
import types
from pathlib import Path

import sphobjinv as soi

HERE = Path(__file__).resolve().parent

__all__ = ["control_inventory", "numpy_inventory", "matplotlib_inventory", "main"]


def _inventory(project, version):
    inv = soi.Inventory()
    inv.project, inv.version = project, version
    return inv


def _add(inv, name, role, uri, domain="py", dispname="-"):
    inv.objects.append(soi.DataObjStr(name=name, domain=domain, role=role, priority="1",
                                      uri=uri, dispname=dispname))


def _role(obj):
    if inspect.isclass(obj):
        return "exception" if issubclass(obj, BaseException) else "class"
    if callable(obj):
        return "function"
    return None


def _members(inv, cls, qualname, page):
    """Methods and properties of ``cls`` on the class page ``page``."""
    for attr, value in vars(cls).items():
        if attr.startswith("_"):
            continue
        if isinstance(value, property):
            _add(inv, f"{qualname}.{attr}", "attribute", f"{page}#{qualname}.{attr}")
        elif callable(value) or isinstance(value, (staticmethod, classmethod)):
            _add(inv, f"{qualname}.{attr}", "method", f"{page}#{qualname}.{attr}")


def control_inventory():
    """python-control: ``generated/control.<name>.html`` for every public name
    (the 0.10.2 API reference, one autosummary page per function and class,
    methods on the class page)."""
    import control
    inv = _inventory("python-control", control.__version__)
    _add(inv, "control", "module", "index.html#module-control")
    for name in sorted(dir(control)):
        obj = getattr(control, name)
        if name.startswith("_") or isinstance(obj, types.ModuleType):
            continue
        role = _role(obj)
        if role is None:
            continue
        page = f"generated/control.{name}.html"
        _add(inv, f"control.{name}", role, f"{page}#control.{name}")
        if role == "class":
            _members(inv, obj, f"control.{name}", page)
    return inv


def numpy_inventory():
    """numpy: ``reference/generated/numpy.<name>.html`` for the functions and
    classes of the main namespace and of ``numpy.linalg`` and ``numpy.fft``,
    the random generator's pages, the constants and the glossary terms and
    labels that numpydoc's default type aliases point at."""
    import numpy as np
    inv = _inventory("NumPy", np.__version__)
    _add(inv, "numpy", "module", "reference/index.html#module-numpy")
    for module, prefix in ((np, "numpy"), (np.linalg, "numpy.linalg"), (np.fft, "numpy.fft")):
        for name in sorted(getattr(module, "__all__", dir(module))):
            obj = getattr(module, name, None)
            if name.startswith("_") or obj is None or isinstance(obj, types.ModuleType):
                continue
            role = _role(obj)
            if role is None:
                continue
            page = f"reference/generated/{prefix}.{name}.html"
            _add(inv, f"{prefix}.{name}", role, f"{page}#{prefix}.{name}")
    for attr in ("shape", "dtype", "size", "ndim", "T"):
        _add(inv, f"numpy.ndarray.{attr}", "attribute",
             f"reference/generated/numpy.ndarray.{attr}.html#numpy.ndarray.{attr}")
    for name in ("inf", "nan", "pi", "e", "newaxis"):
        _add(inv, f"numpy.{name}", "data", f"reference/constants.html#numpy.{name}")
    gen = "reference/random/generator.html"
    _add(inv, "numpy.random.Generator", "class", f"{gen}#numpy.random.Generator")
    _add(inv, "numpy.random.default_rng", "function", f"{gen}#numpy.random.default_rng")
    for attr in dir(np.random.Generator):
        if not attr.startswith("_"):
            name = f"numpy.random.Generator.{attr}"
            _add(inv, name, "method", f"reference/random/generated/{name}.html#{name}")
    _add(inv, "numpy.random.RandomState", "class",
         "reference/random/legacy.html#numpy.random.RandomState")
    _add(inv, "numpy.typing.ArrayLike", "data", "reference/typing.html#numpy.typing.ArrayLike")
    _add(inv, "numpy.typing.NDArray", "data", "reference/typing.html#numpy.typing.NDArray")
    for term in ("array_like", "array", "dtype", "ndarray", "view", "broadcast"):
        _add(inv, term, "term", f"glossary.html#term-{term.replace('_', '-')}", domain="std",
             dispname=term)
    _add(inv, "arrays.scalars", "label", "reference/arrays.scalars.html#arrays-scalars",
         domain="std", dispname="Scalars")
    return inv


def matplotlib_inventory():
    """matplotlib: ``api/_as_gen/<module>.<name>.html`` for ``pyplot``
    functions, the Figure, Axes and colour classes and their methods
    (matplotlib's autosummary pages), and the module pages
    ``api/<module>_api.html``."""
    import matplotlib
    import matplotlib.axes
    import matplotlib.colors
    import matplotlib.figure
    import matplotlib.pyplot as plt
    inv = _inventory("Matplotlib", matplotlib.__version__)
    for mod in ("matplotlib.pyplot", "matplotlib.figure", "matplotlib.axes",
                "matplotlib.colors"):
        short = mod.split(".")[-1]
        _add(inv, mod, "module", f"api/{short}_api.html#module-{mod}")
    _add(inv, "matplotlib", "module", "api/matplotlib_configuration_api.html#module-matplotlib")
    for name in sorted(dir(plt)):
        obj = getattr(plt, name)
        if (name.startswith("_") or not inspect.isfunction(obj)
                or getattr(obj, "__module__", "") != "matplotlib.pyplot"):
            continue
        full = f"matplotlib.pyplot.{name}"
        _add(inv, full, "function", f"api/_as_gen/{full}.html#{full}")
    for cls, full in ((matplotlib.figure.Figure, "matplotlib.figure.Figure"),
                      (matplotlib.figure.SubFigure, "matplotlib.figure.SubFigure")):
        page = f"api/_as_gen/{full}.html"
        _add(inv, full, "class", f"{page}#{full}")
        for attr in dir(cls):
            if not attr.startswith("_") and callable(getattr(cls, attr)):
                _add(inv, f"{full}.{attr}", "method", f"{page}#{full}.{attr}")
    _add(inv, "matplotlib.axes.Axes", "class", "api/axes_api.html#matplotlib.axes.Axes")
    for attr in dir(matplotlib.axes.Axes):
        if not attr.startswith("_") and callable(getattr(matplotlib.axes.Axes, attr)):
            full = f"matplotlib.axes.Axes.{attr}"
            _add(inv, full, "method", f"api/_as_gen/{full}.html#{full}")
    for name in ("Colormap", "Normalize", "LinearSegmentedColormap", "ListedColormap"):
        full = f"matplotlib.colors.{name}"
        _add(inv, full, "class", f"api/_as_gen/{full}.html#{full}")
    return inv


def main():
    for name, make in (("control", control_inventory), ("numpy", numpy_inventory),
                       ("matplotlib", matplotlib_inventory)):
        inv = make()
        data = soi.compress(inv.data_file(contract=True))
        soi.writebytes(HERE / f"{name}.inv", data)
        print(f"{name}.inv: {inv.project} {inv.version}, {len(inv.objects)} objects")


if __name__ == "__main__":
    main()
