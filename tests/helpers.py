"""Helpers shared by the test modules (imported as ``helpers``)."""

import importlib.util
import os
import sys
from pathlib import Path

from erectctl import cli

__all__ = ["REPO", "repo_env", "run_cli", "load_module", "dense_response",
           "in_xdist_worker"]

#: Root of this checkout.
REPO = Path(__file__).resolve().parents[1]


def repo_env(cache_dir=None):
    """Environment for a child Python that imports this checkout's erectctl.

    ``cache_dir``: numba's cache folder for the child (``NUMBA_CACHE_DIR``);
    default the inherited one.
    """
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    return env


def load_module(path, name):
    """Import the file ``path`` (relative to the repository) as the module ``name``
    (kept in ``sys.modules``: numba caches the laws of a module it can find again)."""
    spec = importlib.util.spec_from_file_location(name, REPO / path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def dense_response(sys_, w):
    """C (s I - A)^-1 B + D of a python-control system by a dense solve at each frequency
    ``w`` [rad/s] (s = jw, or exp(jw dt) for a discrete system): shape (len(w), p, m)."""
    import numpy as np
    A, B, C, D = (np.asarray(m) for m in (sys_.A, sys_.B, sys_.C, sys_.D))
    s = np.exp(1j * np.asarray(w) * sys_.dt) if sys_.dt else 1j * np.asarray(w)
    return np.array([C @ np.linalg.solve(sk * np.eye(A.shape[0]) - A, B) + D for sk in s])


def run_cli(argv, capsys):
    """Run ``erectctl argv`` in-process; return (status, stdout, stderr)."""
    try:
        status = cli.main(argv)
    except SystemExit as exc:
        status = exc.code
    out, err = capsys.readouterr()
    return status, out, err


def in_xdist_worker(config):
    """Whether this pytest process is a pytest-xdist worker (``python -m pytest -n 2``)."""
    return hasattr(config, "workerinput")
