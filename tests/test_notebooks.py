"""Every notebook under notebooks/ executes without error (nbclient) and shows its figures.

A cell that draws carries the tag ``figure``; after a fresh kernel has run the
notebook each such cell must hold an image (``image/png``), not the text
``<Figure size ...>``.  Cells whose code plots but lack the tag are refused, so
the check cannot be dodged by forgetting the tag.

The kernels import this checkout's erectctl (``PYTHONPATH``, as the other
child processes of the suite do), not whichever copy is installed.  Each
notebook runs in a fresh kernel of its own, once per session, ``PARALLEL`` of
them at a time: a kernel is a separate process and this one only waits for
it, so two kernels keep both cores of a 2-core machine busy.
"""

import asyncio
import re
from pathlib import Path

import nbformat
import pytest
from helpers import repo_env
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
#: Kernels run at the same time.
PARALLEL = 2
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


@pytest.fixture(scope="module")
def executed(request, tmp_path_factory):
    """{path: the executed notebook, or the exception its execution raised}, for the
    notebooks whose test below is selected."""
    selected = {item.callspec.params["path"] for item in request.session.items
                if item.originalname == "test_notebook_runs_and_shows_its_figures"}
    folders = {path: tmp_path_factory.mktemp(path.stem) for path in NOTEBOOKS
               if path in selected}

    async def run_one(path, gate):
        nb = nbformat.read(path, as_version=4)
        client = NotebookClient(nb, timeout=600, kernel_name="python3",
                                resources={"metadata": {"path": str(folders[path])}})
        async with gate:
            await client.async_execute(env=repo_env())
        return nb

    async def run_all():
        gate = asyncio.Semaphore(PARALLEL)
        # a failure is returned, not raised, and raised again by that notebook's test
        return await asyncio.gather(*(run_one(path, gate) for path in folders),
                                    return_exceptions=True)

    return dict(zip(folders, asyncio.run(run_all())))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs_and_shows_its_figures(path, executed):
    nb = executed[path]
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
