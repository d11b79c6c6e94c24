"""The package's layers: every import points down, never up, and no module imports in a cycle.

The layers, bottom to top (``docs/architecture.md``)::

    base         erectctl._jit, _lazy, _version, errors, _io, _validate, _compat
    model        erectctl.model.*
    controllers  erectctl.controllers.*
    adapters     erectctl.blocks (python-control), erectctl.figures (matplotlib)
    simulation   erectctl.simulation.*
    analysis     erectctl.analysis.*
    reports      erectctl.reports.*
    campaign     erectctl.campaign.*
    cli          erectctl.cli.*, erectctl.__main__

Two checks: a static one reads every ``import`` statement of every module
(also those inside functions) and resolves it; a dynamic one imports each
layer in a fresh interpreter and looks at what came with it.
"""

import ast
import json
import pathlib
import subprocess
import sys

import pytest

from helpers import REPO, repo_env

PACKAGE = REPO / "erectctl"

#: Layer of each module prefix, bottom (0) to top.
LAYERS = {
    "erectctl._jit": 0, "erectctl._lazy": 0, "erectctl._version": 0, "erectctl.errors": 0,
    "erectctl._io": 0, "erectctl._validate": 0, "erectctl._compat": 0,
    "erectctl.model": 1,
    "erectctl.controllers": 2,
    "erectctl.blocks": 3, "erectctl.figures": 3,
    "erectctl.simulation": 4,
    "erectctl.analysis": 5,
    "erectctl.reports": 6,
    "erectctl.campaign": 7,
    "erectctl.tune": 8,
    "erectctl.cli": 9, "erectctl.__main__": 9,
}
LAYER_NAMES = ("base", "model", "controllers", "adapters", "simulation", "analysis", "reports",
               "campaign", "tune", "cli")


def _module_name(path):
    rel = path.relative_to(REPO).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def layer_of(module):
    """Layer of ``module`` (the longest matching prefix of :data:`LAYERS`); None for the
    package itself, which only re-exports."""
    best = None
    for prefix, rank in LAYERS.items():
        if module == prefix or module.startswith(prefix + "."):
            if best is None or len(prefix) > len(best[0]):
                best = (prefix, rank)
    return None if best is None else best[1]


def _imports(module, path):
    """(target module, line, at module level) of every import of erectctl inside ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    top = {id(node) for node in tree.body}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            names = [prefix]
            # "from . import analysis": the target is the submodule, if it is one
            names += [f"{prefix}.{a.name}" for a in node.names if f"{prefix}.{a.name}" in MODULES]
            if len(names) > 1:
                names = names[1:]
        else:
            continue
        for name in names:
            if name == "erectctl" or name.startswith("erectctl."):
                found.append((name, node.lineno, id(node) in top))
    return found


def test_every_module_has_a_layer():
    unplaced = [m for m in MODULES if m != "erectctl" and layer_of(m) is None]
    assert unplaced == []


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m != "erectctl"))
def test_imports_point_down(module):
    rank = layer_of(module)
    upward = []
    for target, line, _top in _imports(module, MODULES[module]):
        if target == "erectctl":
            upward.append(f"line {line}: imports the package root (import the module instead)")
            continue
        target_rank = layer_of(target)
        assert target_rank is not None, f"{module} line {line} imports unknown {target}"
        if target_rank > rank:
            upward.append(f"line {line}: {target} ({LAYER_NAMES[target_rank]} layer)")
    assert upward == [], (f"{module} ({LAYER_NAMES[rank]} layer) imports upward: "
                          + "; ".join(upward))


def _owner(target):
    """The module that ``target`` names: itself, or the nearest package or module above it."""
    while target not in MODULES and "." in target:
        target = target.rpartition(".")[0]
    return target


def import_graph():
    """{module: modules it imports}, from every import statement (module level and inside
    functions).  An import of a module's own parent package is left out: importing the
    module has executed the package already, so that edge can close no cycle."""
    graph = {}
    for module, path in MODULES.items():
        targets = set()
        for target, _line, _top in _imports(module, path):
            target = _owner(target)
            if target != module and not module.startswith(target + "."):
                targets.add(target)
        graph[module] = targets
    return graph


def strongly_connected_components(graph):
    """The strongly connected components of ``graph`` (Tarjan), each a sorted list."""
    index, low, on_stack, stack, components = {}, {}, set(), [], []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            components.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return components


def test_strongly_connected_components_finds_a_cycle():
    """The cycle finder itself: a three-module ring and a self-contained pair are found,
    a chain is not a cycle."""
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"e"}, "e": {"d"}, "f": {"a"}}
    found = sorted(c for c in strongly_connected_components(graph) if len(c) > 1)
    assert found == [["a", "b", "c"], ["d", "e"]]


def test_no_import_cycle_between_modules():
    """Every import statement, at module level or inside a function, forms a directed
    acyclic graph of modules: no strongly connected component has more than one module.
    An import hidden inside a function still couples the two modules both ways."""
    cycles = [c for c in strongly_connected_components(import_graph()) if len(c) > 1]
    assert cycles == [], "import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


_PROBE = """
import json, sys
import {modules}
jit = sys.modules.get("erectctl._jit")
print(json.dumps({{
    "modules": sorted(m for m in sys.modules if m.startswith("erectctl")),
    "compiled": [d.__name__ for d in jit.dispatchers() if d.signatures] if jit else []}}))
"""


@pytest.mark.parametrize("rank", range(len(LAYER_NAMES) - 1))
def test_importing_a_layer_loads_nothing_above_it(rank):
    """A fresh interpreter that imports every module of one layer has no module of a
    higher layer loaded, and has compiled (or loaded from the cache) no numba function:
    module-level code never calls a jitted function (``docs/architecture.md``, Rules)."""
    modules = [m for m in MODULES if m != "erectctl" and layer_of(m) == rank]
    code = _PROBE.format(modules=", ".join(modules))
    out = subprocess.run([sys.executable, "-c", code], env=repo_env(), capture_output=True,
                         text=True, timeout=300, check=True, cwd=pathlib.Path("/"))
    probe = json.loads(out.stdout.strip().splitlines()[-1])
    above = [m for m in probe["modules"] if m != "erectctl" and layer_of(m) is not None
             and layer_of(m) > rank]
    assert above == [], f"importing the {LAYER_NAMES[rank]} layer loaded {above}"
    assert probe["compiled"] == [], f"importing the {LAYER_NAMES[rank]} layer compiled"


def test_layer_table_matches_the_architecture_document():
    text = (REPO / "docs" / "architecture.md").read_text(encoding="utf-8")
    missing = [prefix for prefix in LAYERS if prefix != "erectctl.__main__" and prefix not in text]
    assert missing == []
    for name in LAYER_NAMES:
        assert f"\n {name}" in text, name


# -- public seams ------------------------------------------------------------------

def private_imports():
    """{(importing module, "module.name")} of every ``from X import _name`` of another
    module of the package (module level and inside functions).  Importing a private
    *module* (``from erectctl import _jit``: the base layer's modules are named so) is
    not an underscore name; dunders are not private."""
    found = set()
    for module, path in MODULES.items():
        package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom):
                continue
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if not source.startswith("erectctl") or source == module:
                continue
            for alias in node.names:
                name = alias.name
                if (name.startswith("_") and not name.startswith("__")
                        and f"{source}.{name}" not in MODULES):
                    found.add((module, f"{source}.{name}"))
    return found


#: Cross-module imports of underscore names that stay, each with its reason.
PRIVATE_IMPORTS = {}

#: The issue's target: at most this many cross-module underscore imports, each with a
#: reason (issue 17, item 3).
MAX_PRIVATE_IMPORTS = 10


def test_what_one_module_needs_from_another_is_public_there():
    """Every cross-module import of an underscore name is on an allow-list with its reason
    (PRIVATE_IMPORTS)."""
    allowed = set(PRIVATE_IMPORTS)
    unlisted = sorted(private_imports() - allowed)
    assert unlisted == [], ("private names imported across modules (make them public "
                            "there: rename, __all__, docstring): "
                            + "; ".join(f"{m} imports {n}" for m, n in unlisted))
    reasons = list(PRIVATE_IMPORTS.values())
    assert all(isinstance(r, str) and r for r in reasons), "every entry has a reason"


def test_private_import_allow_lists_have_no_stale_entries():
    """An allow-list entry whose import is gone must be deleted, so the lists only shrink."""
    stale = sorted(set(PRIVATE_IMPORTS) - private_imports())
    assert stale == [], "delete from the allow-list: " + "; ".join(f"{m}: {n}" for m, n in stale)


def test_at_most_ten_private_imports_across_modules():
    assert len(private_imports()) <= MAX_PRIVATE_IMPORTS, sorted(private_imports())


# -- keyword-only arguments ----------------------------------------------------------

#: Most positional parameters a public function with more than four parameters may have.
MAX_POSITIONAL = 3

#: Public functions with more than four parameters and more than three positional ones
#: that stay so, each with its reason.
POSITIONAL_OK = {
    "erectctl.simulation.cvode.integrate":
        "(rhs, x0, p, t_out) is the ODE problem itself, in the order of the right-hand side's "
        "own arguments, as scipy.integrate.solve_ivp(fun, t_span, y0); every option is "
        "keyword-only",
    "erectctl.campaign.worker.run_task":
        "(spec, task, values, run_index) is one item of a chunk, (run index, Task, values) "
        "as run_chunk passes it; the metrics hook is keyword-only",
    "erectctl.simulation.diagnostics.diagnose":
        "(t, signals, params, commands) is the run being diagnosed; every option is "
        "keyword-only",
}



def _public_callables():
    """{qualified name: function} of every public function and method reachable through the
    ``__all__`` of the package's modules, each under the module that defines it.  Methods:
    the public ones and a hand-written ``__init__``/``__call__`` (not one a dataclass
    generates).  numba-compiled functions are left out: they are equations called
    positionally from compiled code, in the python-control order (t, x, u, params)."""
    import importlib
    import inspect

    found = {}

    def add(qualname, func):
        func = inspect.unwrap(func)
        if getattr(func, "__code__", None) is None or func.__code__.co_filename == "<string>":
            return
        found.setdefault(qualname, func)

    for module in sorted(MODULES):
        if module == "erectctl" or module.endswith("__main__"):
            continue
        mod = importlib.import_module(module)
        for name in getattr(mod, "__all__", ()):
            obj = getattr(mod, name)
            owner = getattr(obj, "__module__", None)
            if owner != module:
                continue                        # checked where it is defined
            if type(obj).__name__ in ("CPUDispatcher", "CFunc"):
                continue
            if inspect.isfunction(obj):
                add(f"{module}.{name}", obj)
            elif inspect.isclass(obj):
                for attr, member in vars(obj).items():
                    if attr.startswith("_") and attr not in ("__init__", "__call__"):
                        continue
                    if isinstance(member, (staticmethod, classmethod)):
                        member = member.__func__
                    if inspect.isfunction(member):
                        add(f"{module}.{name}.{attr}", member)
    return found


def _wide_positional(func):
    """True if ``func`` has more than four parameters (``self``/``cls`` aside) and more than
    :data:`MAX_POSITIONAL` of them can be passed by position."""
    import inspect

    params = list(inspect.signature(func).parameters.values())
    if params and params[0].name in ("self", "cls"):
        params = params[1:]
    if any(p.kind is p.VAR_POSITIONAL for p in params):
        return False
    positional = [p for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    named = [p for p in params if p.kind is not p.VAR_KEYWORD]
    return len(named) > 4 and len(positional) > MAX_POSITIONAL


@pytest.fixture(scope="module")
def public_callables():
    return _public_callables()


def test_wide_public_functions_take_keyword_only_arguments(public_callables):
    """Every public function or method with more than four parameters has a keyword-only
    marker after the first three (or is on an allow-list with its reason)."""
    wide = {name for name, func in public_callables.items() if _wide_positional(func)}
    unlisted = sorted(wide - set(POSITIONAL_OK))
    assert unlisted == [], ("more than four parameters and more than three positional "
                            "(add '*' after the first two or three): " + ", ".join(unlisted))


def test_keyword_only_allow_lists_have_no_stale_entries(public_callables):
    wide = {name for name, func in public_callables.items() if _wide_positional(func)}
    stale = sorted((set(POSITIONAL_OK)) - wide)
    assert stale == [], "delete from the allow-list: " + ", ".join(stale)


def test_the_keyword_only_check_sees_a_wide_signature():
    """The check itself: five positional parameters are wide, three and a marker are not,
    nor is a method's self."""
    def wide(a, b, c, d, e=0):
        return a, b, c, d, e

    def marked(a, b, c, *, d=0, e=0):
        return a, b, c, d, e

    class Thing:
        def method(self, a, b, c, *, d=0):
            return a, b, c, d

    assert _wide_positional(wide)
    assert not _wide_positional(marked)
    assert not _wide_positional(Thing.method)
