"""Tests of erectctl._lazy: python-control is imported on first use, not by ``import erectctl``."""

import subprocess
import sys

from erectctl import _lazy
from helpers import repo_env


def test_import_erectctl_does_not_import_control():
    code = ("import sys, erectctl; loaded = 'control' in sys.modules; "
            "erectctl.plant(); print(loaded, 'control' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], env=repo_env(), capture_output=True,
                         text=True, timeout=600, check=True)
    assert out.stdout.split() == ["False", "True"]


def test_lazy_module_is_the_module_once_used():
    import control

    proxy = _lazy.LazyModule("control")
    assert "not yet imported" in repr(proxy)
    assert proxy.NonlinearIOSystem is control.NonlinearIOSystem
    assert "loaded" in repr(proxy) and "interconnect" in dir(proxy)
