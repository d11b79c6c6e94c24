"""Tests of the package's metadata and public surface."""

import importlib
import importlib.metadata
import pathlib
import pkgutil
import tomllib

import pytest

import erectctl
from erectctl import cli

ROOT = pathlib.Path(__file__).resolve().parents[1]
MODULES = sorted(["erectctl"] + [m.name for m in pkgutil.walk_packages(erectctl.__path__,
                                                                      "erectctl.")])


@pytest.fixture(scope="module")
def pyproject():
    with open(ROOT / "pyproject.toml", "rb") as fh:
        return tomllib.load(fh)


def test_console_script_is_declared(pyproject):
    assert pyproject["project"]["scripts"] == {"erectctl": "erectctl.cli:main"}
    module, _, attr = pyproject["project"]["scripts"]["erectctl"].partition(":")
    assert getattr(importlib.import_module(module), attr) is cli.main


def test_installed_metadata_matches_the_source():
    try:
        dist = importlib.metadata.distribution("erectctl")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("erectctl is not installed")
    assert dist.version == erectctl.__version__
    scripts = {ep.name: ep.value for ep in dist.entry_points if ep.group == "console_scripts"}
    assert scripts.get("erectctl") == "erectctl.cli:main"


def test_runtime_dependencies(pyproject):
    deps = pyproject["project"]["dependencies"]
    names = {d.split(">")[0].split("=")[0].split("<")[0].strip() for d in deps}
    assert {"control", "numpy", "scipy", "matplotlib", "numba", "pandas"} <= names
    assert "control>=0.10.2,<0.11" in deps
    assert pyproject["project"]["requires-python"] == ">=3.11"


def test_private_internals_are_bounded_at_the_versions_tested(pyproject):
    """numba, llvmlite, control and scikit-sundae (whose wheel fixes the SUNDIALS
    major version) have an upper bound that admits the version of
    erectctl._compat.TESTED and excludes the next minor series."""
    from packaging.requirements import Requirement
    from packaging.version import Version

    from erectctl._compat import TESTED
    reqs = {Requirement(d).name: Requirement(d) for d in pyproject["project"]["dependencies"]}
    for name, tested in TESTED.items():
        spec = reqs[name].specifier
        major, minor = Version(tested).release[:2]
        assert spec.contains(tested), (name, str(spec))
        assert not spec.contains(f"{major}.{minor + 1}.0"), (name, str(spec))


def test_license_and_metadata(pyproject):
    project = pyproject["project"]
    assert project["license"] == "BSD-3-Clause"
    assert project["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("BSD 3-Clause License")
    assert "the erectctl developers" in text
    assert project["authors"] and project["keywords"] and project["classifiers"]
    assert "Homepage" in project["urls"] and "Paper" in project["urls"]
    assert (ROOT / "erectctl" / "py.typed").is_file()


def test_installed_metadata_names_license_author_and_home_page():
    """What ``pip show erectctl`` shows: the license expression, the author and
    the home page (a project URL), read from an installation of this checkout."""
    import json
    import sys
    # the installed one, not an erectctl.egg-info a build left in the checkout
    site = [p for p in sys.path if p.endswith(("site-packages", "dist-packages"))]
    dists = list(importlib.metadata.distributions(name="erectctl", path=site))
    if not dists:
        pytest.skip("erectctl is not installed")
    dist = dists[0]
    origin = json.loads(dist.read_text("direct_url.json") or "{}").get("url", "")
    if origin.rstrip("/") != ROOT.as_uri():
        pytest.skip(f"the installed erectctl comes from {origin or 'elsewhere'}, "
                    "not from this checkout")
    meta = dist.metadata
    assert meta["License-Expression"] == "BSD-3-Clause"
    assert meta["Author"] == "the erectctl developers"
    urls = dict(u.split(", ", 1) for u in meta.get_all("Project-URL"))
    assert urls["Homepage"].startswith("https://")


def test_pytest_configuration(pyproject):
    ini = pyproject["tool"]["pytest"]["ini_options"]
    assert ini["testpaths"] == ["tests"]
    assert any(m.startswith("slow:") for m in ini["markers"])


def test_every_public_name_exists():
    assert len(set(erectctl.__all__)) == len(erectctl.__all__)
    missing = [name for name in erectctl.__all__ if not hasattr(erectctl, name)]
    assert missing == []


@pytest.mark.parametrize("name", MODULES)
def test_module_has_docstring_and_all(name):
    module = importlib.import_module(name)
    assert module.__doc__ and module.__doc__.strip(), f"{name} has no docstring"
    assert isinstance(getattr(module, "__all__", None), (list, tuple)), f"{name} has no __all__"
    missing = [n for n in module.__all__ if not hasattr(module, n)]
    assert missing == [], f"{name}.__all__ names missing objects: {missing}"
