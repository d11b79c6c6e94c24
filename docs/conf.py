"""Sphinx configuration of the erectctl documentation site.

Build (offline, warnings as errors, every cross-reference resolved)::

    pip install ".[docs]"
    python -m sphinx -W -n -b html docs docs/_build/html

The intersphinx inventories are files in ``docs/_inventories`` (their
provenance: ``docs/_inventories/README.md``), so the build never uses the
network.  The notebooks of ``notebooks/`` are rendered by myst-nb with the
outputs stored in them; they are never executed here (the test suite runs
them, ``tests/test_notebooks.py``).
"""

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
# autodoc documents the checkout this file belongs to, installed or not
sys.path.insert(0, str(ROOT))

import erectctl  # noqa: E402

project = "erectctl"
author = "the erectctl developers"
copyright = "the erectctl developers"
version = release = erectctl.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.intersphinx",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_nb",
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"
templates_path = ["_templates"]
# _inventories/README.md says where the inventories come from; it is not a page
exclude_patterns = ["_build", "_inventories", "jupyter_execute", "**.ipynb_checkpoints",
                    "Thumbs.db", ".DS_Store"]

# -- the notebooks: rendered with their stored outputs, never executed -------
nb_execution_mode = "off"
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

# -- API pages ----------------------------------------------------------------
#: The public modules; docs/api/<name>.rst is written from each one's
#: ``__all__`` at every build (the generated files are not kept in git), so
#: that every public name has its page (tests/test_docs_site.py checks it).
API_MODULES = ("erectctl", "erectctl.model", "erectctl.controllers", "erectctl.blocks",
               "erectctl.figures", "erectctl.simulation", "erectctl.analysis",
               "erectctl.reports", "erectctl.campaign", "erectctl.errors")


def _module_names():
    """Every module of the package that is not one of :data:`API_MODULES`."""
    import pkgutil
    names = [m.name for m in pkgutil.walk_packages(erectctl.__path__, "erectctl.")]
    return sorted(n for n in names if n not in API_MODULES and n != "erectctl.__main__")


def _directive(obj):
    """The autodoc directive of ``obj`` (numba dispatchers are functions)."""
    if isinstance(obj, type):
        return "autoexception" if issubclass(obj, BaseException) else "autoclass"
    if callable(obj):
        return "autofunction"
    return "autodata"


def _write(path, text):
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def _write_api_pages():
    import importlib
    out = DOCS / "api"
    (out / "modules").mkdir(exist_ok=True)
    modules = _module_names()
    for name in modules:
        module = importlib.import_module(name)
        lines = [f"``{name}``", "=" * (len(name) + 4), "", f".. automodule:: {name}", "",
                 f".. currentmodule:: {name}", ""]
        for member in module.__all__:
            lines += [f".. {_directive(getattr(module, member))}:: {member}", ""]
            if isinstance(getattr(module, member), type):
                lines += ["   :members:", ""]
        _write(out / "modules" / f"{name}.rst", "\n".join(lines))
    index = ["# Modules", "", "Every module of the package, with the names of its `__all__`:",
             "the equations, laws and machinery the public names are built from.", "",
             "```{toctree}", ":maxdepth: 1", ""] + modules + ["```", ""]
    _write(out / "modules" / "index.md", "\n".join(index))
    for name in API_MODULES:
        module = importlib.import_module(name)
        lines = [name, "=" * len(name), "", f".. automodule:: {name}", "",
                 f".. currentmodule:: {name}", "", ".. autosummary::",
                 "   :toctree: generated/", "   :nosignatures:", ""]
        lines += [f"   {n}" for n in module.__all__]
        _write(out / f"{name}.rst", "\n".join(lines) + "\n")


_write_api_pages()
autosummary_generate = True
autodoc_default_options = {"members": False}
autodoc_typehints = "none"         # numpydoc's Parameters sections carry the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = True
numpydoc_validation_checks = set()

#: Short type names in the docstrings' Parameters/Returns sections, mapped to
#: the object that documents them.
numpydoc_xref_aliases = {
    # the package's own types
    "Parameters": "erectctl.Parameters",
    "Mechanism": "erectctl.Mechanism",
    "Load": "erectctl.Load",
    "Cylinder": "erectctl.Cylinder",
    "Pump": "erectctl.Pump",
    "Fluid": "erectctl.Fluid",
    "Collision": "erectctl.Collision",
    "Twist": "erectctl.Twist",
    "Disturbance": "erectctl.Disturbance",
    "Faults": "erectctl.Faults",
    "Gains": "erectctl.Gains",
    "PIDGains": "erectctl.PIDGains",
    "GainSet": "erectctl.GainSet",
    "Controller": "erectctl.Controller",
    "Sensor": "erectctl.Sensor",
    "Sensors": "erectctl.Sensors",
    "SimulationResult": "erectctl.SimulationResult",
    "Metrics": "erectctl.Metrics",
    "OperatingPoint": "erectctl.OperatingPoint",
    "AllocationAdaptation": "erectctl.AllocationAdaptation",
    "ParameterError": "erectctl.ParameterError",
    "OperatingPointError": "erectctl.OperatingPointError",
    "CampaignSpec": "erectctl.campaign.CampaignSpec",
    "CampaignResult": "erectctl.campaign.CampaignResult",
    # other libraries
    "NonlinearIOSystem": "control.NonlinearIOSystem",
    "InterconnectedSystem": "control.InterconnectedSystem",
    "StateSpace": "control.StateSpace",
    "TimeResponseData": "control.TimeResponseData",
    "DataFrame": "pandas.DataFrame",
    "Figure": "matplotlib.figure.Figure",
    "Axes": "matplotlib.axes.Axes",
    "Path": "pathlib.Path",
    "path-like": ":term:`path-like <python:path-like object>`",
    "Generator": "numpy.random.Generator",
}
#: Words of the type descriptions that are not names.
numpydoc_xref_ignore = {"optional", "default", "of", "or", "and", "shape", "the", "a", "an",
                        "each", "per", "same", "as", "with", "in", "to", "from", "one",
                        "keyword-only", "positional", "length", "n", "m", "k", "len", "by"}

# -- cross-references to other projects, from files in _inventories ----------
_INV = DOCS / "_inventories"
intersphinx_mapping = {
    "python": ("https://docs.python.org/3.11/", str(_INV / "python.inv")),
    "numpy": ("https://numpy.org/doc/stable/", str(_INV / "numpy.inv")),
    "scipy": ("https://docs.scipy.org/doc/scipy/", str(_INV / "scipy.inv")),
    "matplotlib": ("https://matplotlib.org/stable/", str(_INV / "matplotlib.inv")),
    "control": ("https://python-control.readthedocs.io/en/0.10.2/", str(_INV / "control.inv")),
    "pandas": ("https://pandas.pydata.org/docs/", str(_INV / "pandas.inv")),
    "distributed": ("https://distributed.dask.org/en/stable/", str(_INV / "distributed.inv")),
    "numba": ("https://numba.readthedocs.io/en/stable/", str(_INV / "numba.inv")),
}
intersphinx_timeout = 1

nitpicky = True
#: Targets that no documentation anywhere describes (each with the reason).
nitpick_ignore = []


def _resolve_in_defining_module(app, env, node, contnode):
    """Resolve a relative reference of a re-exported object's docstring.

    A docstring is written in its own module: ``:data:`RTOL_MIN``` in
    ``erectctl.simulation.closed_loop.simulate`` means that module's
    ``RTOL_MIN``, also where the function is shown as ``erectctl.simulate``.
    Sphinx looks the name up in the page's module only; this looks it up in
    the module the docstring comes from (named in the node's source), as
    Python's own name lookup does.
    """
    if node.get("refdomain") != "py" or node.get("refspecific"):
        return None
    source = node.source or ""
    marker = ":docstring of "
    if marker not in source:
        return None
    owner = source.split(marker, 1)[1]
    target = node["reftarget"]
    domain = env.get_domain("py")
    parts = owner.split(".")
    # the owner's class (for methods and attributes), then its module, then the parents
    for i in range(len(parts) - 1, 0, -1):
        prefix = ".".join(parts[:i])
        if f"{prefix}.{target}" in domain.objects or f"{prefix}.{target}" in domain.modules:
            new = node.deepcopy()
            new["py:module"], new["py:class"] = prefix, None
            new["reftarget"] = f"{prefix}.{target}"
            return domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"],
                                       new["reftarget"], new, contnode)
    return None


def setup(app):
    app.connect("missing-reference", _resolve_in_defining_module)


# -- HTML ---------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"erectctl {release}"
html_static_path = ["_static"]
html_logo = "_static/logo.svg"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "use_edit_page_button": False,
}
html_show_sourcelink = False
