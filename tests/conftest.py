"""Shared pytest configuration of the erectctl suite.

* matplotlib draws with the Agg backend (no display is needed);
* ``default_params`` and ``rest_x0`` are the default :class:`erectctl.Parameters`
  and the rest state :func:`erectctl.rest_state` they give, built once per
  session (both are immutable: the parameters are frozen and every test gets
  a fresh copy of the state vector);
* a test module may define ``start_in_background(session)``: it is called once
  the suite is collected, to start child processes whose results its tests
  read later (tests/test_notebooks.py), and what it returns is stopped at the
  end of the session.
"""

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402

import erectctl  # noqa: E402

__all__ = []

#: What ``start_in_background`` of the test modules started (each has ``stop()``).
_BACKGROUND = []


@pytest.fixture(scope="session")
def default_params():
    """The default parameter set (Table 1 plus docs/model.md)."""
    return erectctl.Parameters()


@pytest.fixture(scope="session")
def _rest_state(default_params):
    return erectctl.rest_state(default_params)


@pytest.fixture
def rest_x0(_rest_state):
    """The rest state of the default plant [SI units]; a fresh copy per test."""
    return _rest_state.copy()


def pytest_collection_finish(session):
    """Start the child processes of the modules that ask for it, as soon as the suite is
    collected: a module's ``start_in_background(session)`` (tests/test_notebooks.py) is
    called once and returns what this stops at the end of the session.  Their tests
    wait for the results: the children run beside the rest of the suite, on the other
    core of a 2-core machine."""
    if session.config.option.collectonly:
        return
    modules = {id(item.module): item.module for item in session.items
               if getattr(item, "module", None) is not None}
    for module in modules.values():
        start = getattr(module, "start_in_background", None)
        if start is not None:
            _BACKGROUND.append(start(session))


def pytest_sessionfinish(session):
    """Stop what :func:`pytest_collection_finish` started (a no-op once it has finished)."""
    while _BACKGROUND:
        _BACKGROUND.pop().stop()
