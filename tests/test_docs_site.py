"""The documentation site builds with warnings as errors, offline, with a page for
every public name, and its pages render with their images in a browser.

One build per session (``python -m sphinx -W --keep-going -n -b html docs
<tmp>``: the command of docs/conf.py, going on after a warning so that the
other tests look at the pages), started in a child process as soon as the
suite is collected (``start_in_background``, tests/conftest.py), so that it
runs beside the rest of the suite on the other core; skipped when the
``docs`` extra is not installed (``pip install ".[docs]"``; ``.ci/run``
installs it).  The browser checks use headless Chromium and skip where it is
missing.
"""

import importlib
import importlib.util
import json
import os
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile

import pytest

from helpers import REPO, repo_env

DOCS = REPO / "docs"
NEEDED = ("sphinx", "numpydoc", "myst_nb", "pydata_sphinx_theme", "sphobjinv")

pytestmark = pytest.mark.docs


def _api_modules():
    """docs/conf.py's list of the public modules (read, not imported: conf.py
    writes the API pages when it is executed)."""
    text = (DOCS / "conf.py").read_text(encoding="utf-8")
    found = re.search(r"API_MODULES = \(([^)]*)\)", text)
    return re.findall(r'"([\w.]+)"', found.group(1))


class _Build:
    """One ``sphinx-build`` of docs/ into a temporary folder, in a child process."""

    def __init__(self):
        self.out = pathlib.Path(tempfile.mkdtemp(prefix="erectctl-site-"))
        env = repo_env()
        # offline: a build that tried the network would fail here, not hang
        env.update({"http_proxy": "http://127.0.0.1:9", "https_proxy": "http://127.0.0.1:9",
                    "HTTP_PROXY": "http://127.0.0.1:9", "HTTPS_PROXY": "http://127.0.0.1:9"})
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-n", "-q", "-b", "html",
             "-d", str(self.out / "doctrees"), str(DOCS), str(self.out / "html")],
            cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self._result = None

    def result(self):
        """(the finished build as a CompletedProcess, the html folder)."""
        if self._result is None:
            stdout, stderr = self.proc.communicate(timeout=900)
            self._result = subprocess.CompletedProcess(self.proc.args, self.proc.returncode,
                                                       stdout, stderr)
        return self._result, self.out / "html"

    def stop(self):
        """End the build if it still runs and remove its folder."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.communicate()
        shutil.rmtree(self.out, ignore_errors=True)


def _missing():
    return [m for m in NEEDED if importlib.util.find_spec(m) is None]


_BUILD = pytest.StashKey[_Build]()


def start_in_background(session):
    """Start the build once the suite is collected, beside the rest of the suite
    (tests/conftest.py calls this and ``stop()`` of what it returns at the end)."""
    build = _Build() if not _missing() else None
    if build is not None:
        session.config.stash[_BUILD] = build
    return build if build is not None else _NoBuild()


class _NoBuild:
    def stop(self):
        """Nothing was started."""


@pytest.fixture(scope="session")
def site(request):
    missing = _missing()
    if missing:
        pytest.skip(f"the docs extra is not installed (no {', '.join(missing)}): "
                    "pip install '.[docs]'")
    build = request.config.stash.get(_BUILD, None)
    if build is None:                          # not started by conftest.py: start it now
        build = _Build()
        request.addfinalizer(build.stop)
    return build.result()


@pytest.mark.xdist_group("docs-site")  # one build (pytest-xdist)
def test_the_site_builds_with_no_warning(site):
    proc, html = site
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert "WARNING" not in proc.stderr and "ERROR" not in proc.stderr, proc.stderr[-4000:]
    assert (html / "index.html").is_file()


@pytest.mark.xdist_group("docs-site")  # one build (pytest-xdist)
def test_every_public_name_has_an_api_page(site):
    """The autosummary pages are exactly the ``__all__`` of each public module,
    and each page documents its object (the object's anchor is on it)."""
    proc, html = site
    assert (html / "index.html").is_file(), proc.stderr[-4000:]
    generated = html / "api" / "generated"
    pages = {p.stem for p in generated.glob("*.html")}
    expected = set()
    for modname in _api_modules():
        module = importlib.import_module(modname)
        for name in module.__all__:
            expected.add(f"{modname}.{name}")
    assert sorted(expected - pages) == []
    assert sorted(pages - expected) == []
    for full in sorted(expected):
        text = (generated / f"{full}.html").read_text(encoding="utf-8")
        assert f'id="{full}"' in text, full


def test_the_api_covers_every_public_module_of_the_package():
    import erectctl
    listed = set(_api_modules())
    for name in ("erectctl", "erectctl.model", "erectctl.controllers", "erectctl.simulation",
                 "erectctl.analysis", "erectctl.reports", "erectctl.campaign"):
        assert name in listed
    assert set(erectctl._SUBMODULES) - {m.split(".")[-1] for m in listed} == {"cli"}


@pytest.mark.xdist_group("docs-site")  # one build (pytest-xdist)
def test_every_module_has_a_page(site):
    import pkgutil

    import erectctl
    proc, html = site
    assert (html / "index.html").is_file(), proc.stderr[-4000:]
    api = set(_api_modules())
    modules = [m.name for m in pkgutil.walk_packages(erectctl.__path__, "erectctl.")
               if m.name not in api and m.name != "erectctl.__main__"]
    missing = [m for m in modules if not (html / "api" / "by-module" / f"{m}.html").is_file()]
    assert missing == []


@pytest.mark.xdist_group("docs-site")  # one build (pytest-xdist)
def test_cross_references_to_other_projects_point_at_their_sites(site):
    """intersphinx resolved from the shipped inventories: a page of the API
    links to python-control's, numpy's and pandas' own documentation."""
    proc, html = site
    assert (html / "index.html").is_file(), proc.stderr[-4000:]
    text = "".join(p.read_text(encoding="utf-8")
                   for p in (html / "api" / "generated").glob("erectctl.*.html"))
    for url in ("https://python-control.readthedocs.io/en/0.10.2/generated/control.",
                "https://numpy.org/doc/stable/", "https://pandas.pydata.org/docs/",
                "https://docs.python.org/3.11/"):
        assert url in text, url


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("headless Chromium is not installed (apt-get install chromium)")


def _browser(chromium, *args, timeout=180):
    home = os.environ.get("TMPDIR", "/tmp")
    cmd = [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
           "--disable-dev-shm-usage", "--allow-file-access-from-files",
           f"--user-data-dir={home}/erectctl-docs-chromium-{os.getpid()}",
           "--virtual-time-budget=5000", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


_PROBE = """<!doctype html><html><body><pre id="out">pending</pre><script>
const srcs = %s;
Promise.all(srcs.map(src => new Promise(done => {
  const img = new Image();
  img.onload = () => done([src, img.naturalWidth, img.naturalHeight]);
  img.onerror = () => done([src, 0, 0]);
  img.src = src;
}))).then(r => { document.getElementById("out").textContent = JSON.stringify(r); });
</script></body></html>"""


def _stored_figures(notebook):
    """The number of PNG outputs stored in the notebook file ``notebook``."""
    nb = json.loads((REPO / "notebooks" / notebook).read_text(encoding="utf-8"))
    return sum("image/png" in o.get("data", {}) for c in nb["cells"]
               for o in c.get("outputs", []))


@pytest.mark.xdist_group("docs-site")  # one build (pytest-xdist)
@pytest.mark.parametrize("page", ["index.html", "api/generated/erectctl.simulate.html",
                                  "notebooks/plant.html"])
def test_page_renders_with_its_images_in_chromium(site, page, tmp_path):
    """Chromium loads the page (its DOM after scripts have run holds the
    content), and every image the page shows decodes to a picture with a
    size (a probe page loads each ``<img>`` of it); a screenshot is not blank.
    A notebook's page shows the figures stored in the notebook, each one."""
    proc, html = site
    assert (html / "index.html").is_file(), proc.stderr[-4000:]
    chromium = _chromium()
    target = html / page
    dom = _browser(chromium, "--dump-dom", target.as_uri())
    assert dom.returncode == 0, dom.stderr[-2000:]
    assert "bd-main" in dom.stdout                      # the theme's layout rendered
    if page == "index.html":
        assert "Getting started" in dom.stdout
    elif page.startswith("notebooks/"):
        assert "cell_output" in dom.stdout              # myst-nb rendered the stored outputs
    else:
        assert 'id="erectctl.simulate"' in dom.stdout
    srcs = re.findall(r'<img[^>]*\ssrc="([^"]+)"', dom.stdout)
    assert srcs, "the page shows no image"
    if page.startswith("notebooks/"):
        # myst-nb writes each stored PNG output to _images/ (the notebook's text has none)
        shown = [s for s in srcs if "_images/" in s]
        assert len(shown) == _stored_figures(pathlib.Path(page).with_suffix(".ipynb").name)
    uris = [(target.parent / s).resolve().as_uri() for s in srcs if "://" not in s]
    probe = tmp_path / "probe.html"
    probe.write_text(_PROBE % json.dumps(uris), encoding="utf-8")
    out = _browser(chromium, "--dump-dom", probe.as_uri())
    found = re.search(r'<pre id="out">(.*?)</pre>', out.stdout, re.S)
    assert found and found.group(1) != "pending", out.stdout[-2000:]
    loaded = json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    assert [src for src, w, h in loaded if not (w > 0 and h > 0)] == []
    if page == "index.html":
        assert any(src.endswith("case1_tracking.png") for src, _w, _h in loaded)
    shot = tmp_path / "page.png"
    _browser(chromium, f"--screenshot={shot}", "--window-size=1200,900", target.as_uri())
    from PIL import Image
    with Image.open(shot) as img:
        colours = img.convert("L").getextrema()
    assert colours[1] - colours[0] > 100, "the screenshot is blank"


_EQ = re.compile(r"Eqs?\.\s*(\d+)((?:\s*(?:-|,|and)\s*\d+)*)")


def _equations(text):
    """The equation numbers of every "Eq. n", "Eqs. a-b" and "Eqs. a, b" of ``text``."""
    found = set()
    for first, rest in _EQ.findall(text):
        numbers, ranges = [int(first)], re.findall(r"(-|,|and)\s*(\d+)", rest)
        for sep, n in ranges:
            if sep == "-":
                numbers += list(range(numbers[-1] + 1, int(n) + 1))
            else:
                numbers.append(int(n))
        found.update(numbers)
    return found


def test_the_paper_mapping_covers_every_equation_the_docstrings_cite():
    """docs/paper-mapping.md has a row for every equation a docstring of the
    model, controllers, blocks, simulation or analysis layer says it implements."""
    import inspect
    import pkgutil

    import erectctl
    cited = {}
    for info in pkgutil.walk_packages(erectctl.__path__, "erectctl."):
        if info.name.startswith(("erectctl.cli", "erectctl.reports", "erectctl.campaign",
                                 "erectctl.__main__")):
            continue
        module = importlib.import_module(info.name)
        for name in module.__all__:
            doc = inspect.getdoc(getattr(module, name)) if callable(getattr(module, name)) else ""
            for eq in _equations(doc or ""):
                cited.setdefault(eq, f"{info.name}.{name}")
    table = (DOCS / "paper-mapping.md").read_text(encoding="utf-8").split("## Departures")[0]
    rows = set()
    for line in table.splitlines():
        if line.startswith("| Eq"):
            rows |= _equations(line.split("|")[1])
    assert {eq: where for eq, where in cited.items() if eq not in rows} == {}
