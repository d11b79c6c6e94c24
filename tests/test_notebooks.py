"""Every notebook under notebooks/ executes without error (nbclient) and shows its figures.

A cell that draws carries the tag ``figure``; after a fresh kernel has run the
notebook each such cell must hold an image (``image/png``), not the text
``<Figure size ...>``.  Cells whose code plots but lack the tag are refused, so
the check cannot be dodged by forgetting the tag.

The kernels import this checkout's erectctl (``PYTHONPATH``, as the other
child processes of the suite do), not whichever copy is installed.  Each
notebook runs once per session in a fresh kernel of its own.  A kernel is a
separate process that this one only waits for, so the selected notebooks
start as soon as the suite is collected (:func:`start_in_background`, called
by conftest.py): one kernel at a time beside the rest of the suite (this
process keeps one core of a 2-core machine, the kernel the other), two at a
time when nothing else is selected (this process only waits).  Each
notebook's test waits for its result and checks it.  Under pytest-xdist
(``-n 2``) nothing starts at collection; each notebook runs in the worker
that runs its test, so that they spread over the workers.  The run starts from the
committed file, stored outputs and all (nbclient clears each cell's outputs
before it runs it), and never writes it back: the test checks the file's
bytes are the same after the run.

The outputs stored in the files (what the documentation site shows) are
written by ``python notebooks/execute.py``, which records the SHA-256 of the
code cells' sources in the notebook's metadata; a notebook whose code
changed since is refused here, so its stored outputs cannot go stale
silently.
"""

import asyncio
import importlib.util
import re
import tempfile
import threading
from pathlib import Path

import nbformat
import pytest
from helpers import in_xdist_worker, repo_env
from nbclient import NotebookClient

FOLDER = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(FOLDER.glob("*.ipynb"))
_RUN_TEST = "test_notebook_runs_and_shows_its_figures"
#: Kernels run at the same time: beside other tests, and when only notebooks are selected.
PARALLEL_BESIDE, PARALLEL_ALONE = 1, 2
_PLOTS = re.compile(r"\.plot\(|subplots|bode_by_angle|plot_margins|plot_feasibility|"
                    r"agg_figure|\bfig\s*$", re.MULTILINE)


def _tagged(cell):
    return "figure" in cell.get("metadata", {}).get("tags", [])


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_every_plotting_cell_is_tagged(path):
    nb = nbformat.read(path, as_version=4)
    untagged = [c.source.splitlines()[0] for c in nb.cells
                if c.cell_type == "code" and _PLOTS.search(c.source) and not _tagged(c)]
    assert untagged == []


def _executor():
    """notebooks/execute.py, the command that stores the outputs, as a module."""
    spec = importlib.util.spec_from_file_location("notebooks_execute", FOLDER / "execute.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_stored_outputs_belong_to_the_current_sources(path):
    """The outputs in the file were written by notebooks/execute.py for exactly these
    code cells: every code cell was run, in order, in one kernel, none failed,
    every figure cell holds its image, and the digest of the sources the outputs
    were made from is the digest of the sources now."""
    execute = _executor()
    nb = nbformat.read(path, as_version=4)
    stored = nb.metadata.get(execute.METADATA_KEY, {}).get("sources_sha256")
    assert stored == execute.sources_digest(nb), (
        f"{path.name}: its code changed since its outputs were stored (or they never "
        "were): run `python notebooks/execute.py` and commit the notebook")
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert [c.execution_count for c in code] == list(range(1, len(code) + 1))
    assert [o for c in code for o in c.outputs if o.output_type == "error"] == []
    blank = [c.source.splitlines()[0] for c in code
             if _tagged(c) and not any("image/png" in o.get("data", {}) for o in c.outputs)]
    assert blank == []


def test_the_digest_follows_the_code_not_the_prose():
    """Changing a code cell changes the digest; a markdown cell or a cell's tags do not."""
    execute = _executor()
    nb = nbformat.read(NOTEBOOKS[0], as_version=4)
    digest = execute.sources_digest(nb)
    code = next(c for c in nb.cells if c.cell_type == "code")
    prose = next(c for c in nb.cells if c.cell_type == "markdown")
    prose.source += "\nmore words"
    code.metadata["tags"] = ["other"]
    assert execute.sources_digest(nb) == digest
    code.source += "\nx = 1"
    assert execute.sources_digest(nb) != digest


async def _execute(paths, folder, parallel):
    """[executed notebook, or the exception its execution raised] of each of ``paths``,
    ``parallel`` kernels at a time."""
    gate = asyncio.Semaphore(parallel)

    async def one(path):
        nb = nbformat.read(path, as_version=4)
        cwd = folder / path.stem
        cwd.mkdir()
        client = NotebookClient(nb, timeout=600, kernel_name="python3",
                                resources={"metadata": {"path": str(cwd)}})
        async with gate:
            await client.async_execute(env=repo_env())
        return nb

    # a failure is returned, not raised, and raised again by that notebook's test
    return await asyncio.gather(*(one(path) for path in paths), return_exceptions=True)


class _Execution:
    """The notebooks ``paths`` executed in a thread of their own, ``parallel`` at a time."""

    def __init__(self, paths, parallel):
        self.paths = tuple(paths)
        #: the bytes of each file before the run: the run never writes them
        self.before = {path: path.read_bytes() for path in self.paths}
        self._folder = tempfile.TemporaryDirectory(prefix="erectctl-notebooks-")
        self._loop = asyncio.new_event_loop()
        self._task = self._loop.create_task(_execute(self.paths, Path(self._folder.name),
                                                     parallel))
        self._thread = threading.Thread(target=self._main, name="notebooks", daemon=True)
        self._thread.start()

    def _main(self):
        try:
            self._loop.run_until_complete(self._task)
        except asyncio.CancelledError:         # stop() before the end: nothing to report
            pass
        finally:
            self._loop.close()

    def result(self):
        """{path: executed notebook or exception}, once every notebook has finished."""
        self._thread.join()
        return dict(zip(self.paths, self._task.result()))

    def stop(self):
        """Cancel what still runs (its kernels are shut down) and remove the folders."""
        if self._thread.is_alive():
            self._loop.call_soon_threadsafe(self._task.cancel)
            self._thread.join(timeout=60)
        self._folder.cleanup()


def _selected(items):
    return [path for path in NOTEBOOKS
            if any(getattr(item, "module", None) is not None
                   and item.module.__name__ == __name__ and item.originalname == _RUN_TEST
                   and item.callspec.params["path"] == path for item in items)]


def start_in_background(session):
    """Start executing the notebooks whose test is selected; conftest.py calls this once
    the suite is collected and calls ``stop()`` of what it returns at the end."""
    others = any(getattr(item, "module", None) is None or item.module.__name__ != __name__
                 for item in session.items)
    execution = _Execution(_selected(session.items),
                           PARALLEL_BESIDE if others else PARALLEL_ALONE)
    session.config.stash[_EXECUTION] = execution
    return execution


_EXECUTION = pytest.StashKey[_Execution]()


@pytest.fixture(scope="module")
def execution(request):
    """The execution of the selected notebooks, finished."""
    execution = request.config.stash.get(_EXECUTION, None)
    if execution is None:                      # not started by conftest.py: start it now
        execution = _Execution(_selected(request.session.items), PARALLEL_ALONE)
        request.addfinalizer(execution.stop)
    execution.result()
    return execution


@pytest.fixture
def executed(request, path):
    """(the notebook ``path`` as its run left it, or the exception the run raised; the
    file's bytes before the run).  Under pytest-xdist each notebook runs in the worker
    that runs its test, in a kernel of its own (the other worker keeps the other core),
    so that the notebooks spread over the workers."""
    if in_xdist_worker(request.config):
        one = _Execution([path], PARALLEL_BESIDE)
        try:
            return one.result()[path], one.before[path]
        finally:
            one.stop()
    execution = request.getfixturevalue("execution")
    return execution.result()[path], execution.before[path]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs_and_shows_its_figures(path, executed):
    nb, before = executed
    assert path.read_bytes() == before, "the run rewrote the file"
    if isinstance(nb, BaseException):
        raise nb
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors
    figures = [c for c in nb.cells if c.cell_type == "code" and _tagged(c)]
    assert figures, "a notebook that draws nothing"
    blank = [c.source.splitlines()[0] for c in figures
             if not any("image/png" in o.get("data", {}) for o in c.get("outputs", []))]
    assert blank == []
