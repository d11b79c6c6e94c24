"""A module imported on first use.

``import erectctl`` should not pay for python-control (about 1.8 s with its
scipy.signal import) when only the compiled engine, the parameters or the
equations are needed: :data:`control` stands for the ``control`` package in
this package's modules and imports it the first time one of its attributes
is looked up.
"""

import importlib

from ._compat import check_module

__all__ = ["LazyModule", "control"]


class LazyModule:
    """Proxy of the module ``name``, imported when an attribute is first needed.

    Parameters
    ----------
    name : str
        Absolute module name, e.g. ``"control"``.
    """

    def __init__(self, name):
        self.__dict__["_name"] = name
        self.__dict__["_module"] = None

    def _load(self):
        if self.__dict__["_module"] is None:
            module = importlib.import_module(self.__dict__["_name"])
            check_module(self.__dict__["_name"], module)
            self.__dict__["_module"] = module
        return self.__dict__["_module"]

    def __getattr__(self, attr):
        return getattr(self._load(), attr)

    def __dir__(self):
        return dir(self._load())

    def __repr__(self):
        state = "loaded" if self.__dict__["_module"] is not None else "not yet imported"
        return f"<lazy module {self.__dict__['_name']!r} ({state})>"


#: The python-control package, imported on first attribute access.
control = LazyModule("control")
