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
    "erectctl.cli": 8, "erectctl.__main__": 8,
}
LAYER_NAMES = ("base", "model", "controllers", "adapters", "simulation", "analysis", "reports",
               "campaign", "cli")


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


def test_no_import_cycle_between_modules():
    """Module-level imports form a directed acyclic graph."""
    graph = {}
    for module, path in MODULES.items():
        targets = set()
        for target, _line, top in _imports(module, path):
            if not top:
                continue
            # the module itself, or the package whose __init__ is executed
            while target not in MODULES and "." in target:
                target = target.rpartition(".")[0]
            if target != module:
                targets.add(target)
        graph[module] = targets
    # importing a module executes its parent packages first; that edge is not a cycle
    state, stack, cycles = {}, [], []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in graph.get(node, ()):
            if module_is_parent(nxt, node):
                continue
            if state.get(nxt) == "open":
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = "done"

    def module_is_parent(parent, child):
        return child.startswith(parent + ".")

    for node in graph:
        if node not in state:
            visit(node)
    assert cycles == []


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
