"""Sphinx configuration of the erectctl documentation site.

Build (offline, warnings as errors, every cross-reference resolved)::

    pip install ".[docs]"
    python -m sphinx -W -n -b html docs docs/_build/html

The intersphinx inventories are files in ``docs/_inventories`` (their
provenance: ``docs/_inventories/README.md``), so the build never uses the
network.  The notebooks of ``notebooks/`` are rendered by myst-nb with the
outputs stored in them (``python notebooks/execute.py`` writes those, and
``tests/test_notebooks.py`` refuses outputs older than the code cells); they
are never executed here (the test suite runs them too).
"""

import inspect
import re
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
               "erectctl.reports", "erectctl.campaign", "erectctl.tune", "erectctl.errors")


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


def _bind_public_names():
    """Bind each public name of a lazily loading package to what its ``__all__``
    names: ``erectctl.reports.discussion`` is a function, but importing the
    module of the same name first (as a module page does) leaves the module
    bound to the package's attribute, and autosummary would document that."""
    import importlib
    for modname in API_MODULES:
        package = importlib.import_module(modname)
        getter = vars(package).get("__getattr__")
        for name in getattr(package, "__all__", ()):
            if getter is not None and inspect.ismodule(getattr(package, name, None)):
                value = getter(name)
                if not inspect.ismodule(value):
                    setattr(package, name, value)


def _write_api_pages():
    """docs/api/<public module>.rst (an autosummary of its ``__all__``) and
    docs/api/by-module/<module>.rst (every other module, its ``__all__`` in full).

    The module pages hold the definitions (a class's canonical name); the
    public pages show the same objects under the names users import.  Sphinx
    reads pages in the order of their names, and "by-module" sorts before
    "generated", so that each definition is read before its re-exports
    (which autodoc marks as aliases of it: no duplicate descriptions).
    """
    import importlib
    out = DOCS / "api"
    (out / "by-module").mkdir(exist_ok=True)
    modules = _module_names()
    for name in modules:
        module = importlib.import_module(name)
        lines = [f"``{name}``", "=" * (len(name) + 4), "", f".. automodule:: {name}", ""]
        parent, _, last = name.rpartition(".")
        if last in getattr(importlib.import_module(parent), "__all__", ()):
            # the package exports a function of that name (erectctl.campaign.run,
            # erectctl.reports.discussion): the name denotes it, not the module
            lines[-1:] = ["   :no-index:", ""]
        lines += [f".. currentmodule:: {name}", ""]
        for member in module.__all__:
            lines.append(f".. {_directive(getattr(module, member))}:: {member}")
            if isinstance(getattr(module, member), type):
                lines += ["   :members:", "   :undoc-members:"]
            lines.append("")
        _write(out / "by-module" / f"{name}.rst", "\n".join(lines))
    index = ["# Modules", "", "Every module of the package, with the names of its `__all__`:",
             "the equations, laws and machinery the public names are built from.", "",
             "```{toctree}", ":maxdepth: 1", ""] + modules + ["```", ""]
    _write(out / "by-module" / "index.md", "\n".join(index))
    for name in API_MODULES:
        module = importlib.import_module(name)
        lines = [name, "=" * len(name), "", f".. automodule:: {name}", "",
                 f".. currentmodule:: {name}", "", ".. autosummary::",
                 "   :toctree: generated/", "   :nosignatures:", ""]
        lines += [f"   {n}" for n in module.__all__]
        _write(out / f"{name}.rst", "\n".join(lines) + "\n")


_write_api_pages()
_bind_public_names()
autosummary_generate = True
autodoc_typehints = "none"         # numpydoc's Parameters sections carry the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = True
numpydoc_validation_checks = set()

#: Type names of the Parameters/Returns sections that are links: every name
#: the site or an inventory documents (filled by :func:`_xref_aliases`), and
#: these short names of other libraries' types.  Every other word of a type
#: ("ndarray, shape (N, 2)", "numba dispatcher") is text, not a reference.
numpydoc_xref_aliases = {
    "NonlinearIOSystem": "control.NonlinearIOSystem",
    "InterconnectedSystem": "control.InterconnectedSystem",
    "StateSpace": "control.StateSpace",
    "TimeResponseData": "control.TimeResponseData",
    "DataFrame": "pandas.DataFrame",
    "Figure": "matplotlib.figure.Figure",
    "Axes": "matplotlib.axes.Axes",
    "Path": "pathlib.Path",
    "Generator": "numpy.random.Generator",
    "path-like": ":term:`path-like <python:path-like object>`",
}
numpydoc_xref_ignore = "all"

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
nitpick_ignore = [
    # private helpers (a leading underscore, in no __all__) that a module's
    # notes name to explain its machinery: no page documents them, by design
    ("py:func", "_jac_into"),          # simulation/cvode.py
    ("py:func", "_march"),             # simulation/cvode.py
    ("py:func", "_sampled_loop"),      # simulation/sampled.py
    ("py:func", "_cylinder"),          # model/dynamics.py
    ("py:class", "_LayeredCache"),     # _jit.py
    # cli.common.ArgumentParser.error inherits argparse's docstring, whose
    # first line is the signature "error(message: string)": no type "string"
    ("py:class", "string"),
]


def _lookup(fullname):
    """The Python object named ``fullname`` (a module, then attributes), or None."""
    import importlib
    import inspect
    parent_name, _, last = fullname.rpartition(".")
    try:
        parent = importlib.import_module(parent_name) if parent_name else None
    except ImportError:
        parent = None
    if parent is not None and last in getattr(parent, "__all__", ()):
        # the package's public name, also where a submodule has the same name
        obj = getattr(parent, last)
        if inspect.ismodule(obj) and hasattr(parent, "__getattr__"):
            obj = parent.__getattr__(last)
        return obj
    parts = fullname.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for attr in parts[i:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return None
        return obj
    return None


def _package_names():
    """{short name: full name} of every class of the package that one name
    denotes (the same object re-exported is one), for the type fields."""
    import importlib
    found = {}
    for modname in API_MODULES + tuple(_module_names()):
        module = importlib.import_module(modname)
        for name in module.__all__:
            obj = getattr(module, name)
            if isinstance(obj, type) and obj.__module__.startswith("erectctl"):
                found.setdefault(name, set()).add(f"{obj.__module__}.{obj.__qualname__}")
    return {name: next(iter(full)) for name, full in found.items() if len(full) == 1}


def _xref_aliases(app, config):
    """Fill numpydoc's aliases: the package's classes by their short names, and
    every Python object of the package and of the inventories by its full name."""
    import sphobjinv
    aliases = dict(_package_names())
    for path in sorted(_INV.glob("*.inv")):
        for obj in sphobjinv.Inventory(path).objects:
            if obj.domain == "py" and obj.role != "parameter":
                aliases.setdefault(obj.name, obj.name)
    for modname in API_MODULES + tuple(_module_names()):
        import importlib
        module = importlib.import_module(modname)
        aliases.setdefault(modname, modname)
        for name in module.__all__:
            aliases.setdefault(f"{modname}.{name}", f"{modname}.{name}")
    aliases.update(config.numpydoc_xref_aliases)
    config.numpydoc_xref_aliases = aliases


def _resolve_in_package(app, env, node, contnode):
    """Resolve a relative reference of a docstring to the package object it names.

    A docstring is written in its own module: ``:data:`RTOL_MIN``` in
    ``erectctl.simulation.closed_loop.simulate`` means that module's
    ``RTOL_MIN``, also where the function is shown as ``erectctl.simulate``,
    and ``:class:`RBFNetwork``` means the one class of the package of that
    name, wherever it is imported from.  Sphinx looks a name up in the page's
    module only; this looks it up (1) in the class and module the docstring
    comes from (named in the node's source) and their parents, as Python's
    name lookup does, then (2) among the documented names of the package
    that end in it, when they all denote one and the same object.
    """
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"].lstrip(".~")
    domain = env.get_domain("py")
    known = domain.objects.keys() | domain.modules.keys()
    source = node.source or ""
    marker = ":docstring of "
    candidates = []
    if marker in source:
        parts = source.split(marker, 1)[1].split(".")
        candidates = [f"{'.'.join(parts[:i])}.{target}" for i in range(len(parts) - 1, 0, -1)]
        candidates = [c for c in candidates if c in known][:1]
    if not candidates:
        ends = [n for n in known if n.startswith("erectctl") and n.endswith("." + target)]
        objects = {id(_lookup(n)) for n in ends}
        if len(objects) == 1 and None not in map(_lookup, ends[:1]):
            # the defining module's name first: the longest
            candidates = sorted(ends, key=lambda n: (-n.count("."), n))[:1]
    if not candidates:
        return None
    new = node.deepcopy()
    new["reftarget"] = candidates[0]
    new["refspecific"] = False
    return domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"],
                               candidates[0], new, contnode)


#: ``|expr|`` in a docstring's prose: a modulus or a norm (``|z| = 1``), never
#: a reST substitution (the package defines none).  Not inside ``literals``,
#: nor on the borders and rows of a grid table.
_MODULUS = re.compile(r"(?<![\w`\\|])\|([^|`\n]+?)\|(?![\w`|])")


def _drop_type_docstrings(app, what, name, obj, options, lines):
    """A constant without a doc comment shows nothing, not the docstring of its
    type (a numpy array's would be numpy's own ndarray documentation)."""
    if what in ("data", "attribute") and lines:
        own = type(obj).__doc__
        # compared by their last lines: the head of a C type's docstring differs
        # (its text signature, "ndarray(shape, ...)\n--")
        tail = [ln.strip() for ln in lines if ln.strip()][-20:]
        if own and tail and tail == [ln.strip() for ln in inspect.cleandoc(own).splitlines()
                                     if ln.strip()][-20:]:
            lines[:] = []


def _escape_moduli(app, what, name, obj, options, lines):
    """Keep ``|x|`` as written: escape the bars so that reST shows them."""
    for i, line in enumerate(lines):
        bare = line.strip()
        if "|" not in line or bare.startswith(("+-", "+=")) or (
                bare.startswith("|") and bare.endswith("|") and bare.count("|") > 2):
            continue
        pieces = re.split(r"(``[^`]*``)", line)
        lines[i] = "".join(p if p.startswith("``") else _MODULUS.sub(r"\\|\1\\|", p)
                           for p in pieces)


def setup(app):
    app.connect("autodoc-process-docstring", _drop_type_docstrings, priority=390)
    app.connect("autodoc-process-docstring", _escape_moduli, priority=400)
    app.connect("config-inited", _xref_aliases, priority=400)
    app.connect("missing-reference", _resolve_in_package)


# -- HTML ---------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"erectctl {release}"
html_static_path = ["_static"]
html_logo = "_static/logo.svg"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "header_links_before_dropdown": 4,
    "use_edit_page_button": False,
}
html_show_sourcelink = False
