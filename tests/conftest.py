"""Shared pytest configuration of the erectctl suite.

* matplotlib draws with the Agg backend (no display is needed);
* ``default_params`` and ``rest_x0`` are the default :class:`erectctl.Parameters`
  and the rest state :func:`erectctl.rest_state` they give, built once per
  session (both are immutable: the parameters are frozen and every test gets
  a fresh copy of the state vector);
* a test module may define ``start_in_background(session)``: it is called once
  the suite is collected, to start child processes whose results its tests
  read later (tests/test_notebooks.py), and what it returns is stopped at the
  end of the session.  Under pytest-xdist (``-n 2``, the README's command) it
  is not called: each worker collects the whole suite, so every worker would
  start every child; there the module's fixture starts its child on first use,
  in the one worker that runs the module's tests (they share an
  ``xdist_group``, ``--dist loadgroup`` keeps a group on one worker).
"""

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402

import erectctl  # noqa: E402
from helpers import in_xdist_worker  # noqa: E402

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


def pytest_collection_modifyitems(session, config, items):
    """The tests marked ``dask_client`` (a Dask client in this process) run last, in their
    order: the client leaves a thread behind (distributed's offload pool), and a process
    with a second thread starts the local pool's workers by ``spawn`` instead of ``fork``
    (erectctl.campaign.executors.start_method), each importing the package and loading
    the compiled code again.  Under pytest-xdist the same order is each worker's
    collection, and ``--dist loadgroup`` hands out the ungrouped tests in that order,
    after the groups (largest first)."""
    last = [item for item in items if item.get_closest_marker("dask_client") is not None]
    if last:
        ids = {id(item) for item in last}
        items[:] = [item for item in items if id(item) not in ids] + last
    for item in items:
        if (item.get_closest_marker("xdist_group") is None
                and item.get_closest_marker("dask_client") is None
                and _uses_a_module_fixture(item)):
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::", 1)[0]))


def _uses_a_module_fixture(item):
    """Whether ``item`` uses a module-scoped fixture.  Such tests get their module as
    ``xdist_group`` (``--dist loadgroup``: one worker, in a row), so that the fixture is
    computed once: spread over the workers, each run of the module's tests in a worker
    would compute it again.  A test that marks a group of its own keeps it; the fixtures
    that groups share are session-scoped."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return False
    return any(defs and defs[-1].scope == "module"
               for name in info.names_closure
               for defs in [info.name2fixturedefs.get(name)])


def pytest_collection_finish(session):
    """Start the child processes of the modules that ask for it, as soon as the suite is
    collected: a module's ``start_in_background(session)`` (tests/test_notebooks.py) is
    called once and returns what this stops at the end of the session.  Their tests
    wait for the results: the children run beside the rest of the suite, on the other
    core of a 2-core machine."""
    if session.config.option.collectonly or in_xdist_worker(session.config):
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
