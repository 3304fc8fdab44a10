"""The package's import graph: no cycles, layers in order, imports at the top of modules.

The graph is read with `ast` from the source files (nothing is imported): every ``import`` of a
``wordrobe_lite`` module, at module level or inside a function, is an arrow.  Importing ``a.b.c`` from outside
package ``a.b`` also runs ``a/b/__init__.py``, so that arrow is counted too.
"""
from __future__ import annotations

import ast
from functools import lru_cache
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "wordrobe_lite"
#: Packages a function may import on first use: not installed by default, or (pyrender) picking its OpenGL platform
#: from the environment when imported.
OPTIONAL = {
    "transformers", "huggingface_hub", "diffusers", "k3d", "plotly", "playwright", "onnx",
    "onnxruntime", "onnxscript", "voila", "ipywidgets", "IPython", "pyrender", "OpenGL",
}
#: Modules whose function-level imports this file does not check.
EXEMPT = {"wordrobe_lite"}
#: Lower layers first; a module may import its own layer and those below, never one above.
LAYERS = [
    ["paths", "config", "prompts"],
    ["geometry"],
    ["fileio"],
    ["garments", "data"],
    ["latent", "meshing"],
    ["texture", "viz", "text"],
    ["generation", "results", "studio"],
    ["commands"],
    ["cli"],
]


def _name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


@lru_cache(maxsize=None)
def _imports(module: str):
    """(target module, line, inside a function, top-level package name) for every import statement of ``module``."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []

    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            inside = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import):
                out.extend((a.name, child.lineno, in_function) for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:
                    parts = package.split(".")[: len(package.split(".")) - child.level + 1]
                    base = ".".join(parts + ([base] if base else []))
                for a in child.names:
                    full = f"{base}.{a.name}"
                    out.append((full if full in MODULES else base, child.lineno, in_function))
            visit(child, inside)

    visit(ast.parse(path.read_text()), False)
    return out


def _resolve(name: str) -> str | None:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


@lru_cache(maxsize=None)
def _graph() -> dict[str, set[str]]:
    graph = {m: set() for m in MODULES}
    for m in MODULES:
        for name, _, in_function in _imports(m):
            target = _resolve(name) if name.startswith("wordrobe_lite") else None
            # the root's lazy ``generate`` keeps ``import wordrobe_lite`` light: every submodule import runs it
            if target is None or target == m or (m == "wordrobe_lite" and in_function):
                continue
            graph[m].add(target)
            parent = target.rpartition(".")[0]
            while parent.startswith("wordrobe_lite.") and not m.startswith(parent + "."):
                graph[m].add(parent)  # importing a.b.c from outside a.b runs a/b/__init__.py
                parent = parent.rpartition(".")[0]
    return graph


def _cycles(graph):
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def strong(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return found


def _layer(module: str) -> int | None:
    top = module.split(".")[1] if "." in module else None
    for rank, names in enumerate(LAYERS):
        if top in names:
            return rank
    return None


def test_the_graph_is_read():
    graph = _graph()
    assert "wordrobe_lite.geometry.mesh" in graph["wordrobe_lite.data.udf"]
    assert len(MODULES) > 50 and sum(map(len, graph.values())) > 100


def test_no_import_cycles():
    assert _cycles(_graph()) == []


def test_layer_order():
    bad = []
    for m, targets in _graph().items():
        for t in targets:
            lm, lt = _layer(m), _layer(t)
            if lm is not None and lt is not None and lt > lm:
                bad.append(f"{m} -> {t}")
    assert bad == [], "arrows running back up the layers"


@pytest.mark.parametrize("lower, upper", [
    ("wordrobe_lite.texture", "wordrobe_lite.text"),
    ("wordrobe_lite.text", "wordrobe_lite.generation"), ("wordrobe_lite.text", "wordrobe_lite.studio"),
    ("wordrobe_lite.texture", "wordrobe_lite.generation"), ("wordrobe_lite.texture", "wordrobe_lite.studio"),
    ("wordrobe_lite.geometry", "wordrobe_lite.garments"), ("wordrobe_lite.geometry", "wordrobe_lite.data"),
])
def test_does_not_import(lower, upper):
    bad = [f"{m} -> {t}" for m, ts in _graph().items() if m == lower or m.startswith(lower + ".")
           for t in ts if t == upper or t.startswith(upper + ".")]
    assert bad == []


def test_only_the_cli_imports_commands():
    bad = [f"{m} -> {t}" for m, ts in _graph().items() for t in ts
           if t.startswith("wordrobe_lite.commands") and not m.startswith("wordrobe_lite.commands")
           and m != "wordrobe_lite.cli"]
    assert bad == []


def test_imports_at_the_top():
    """A function imports only optional packages (and the package root its lazy `generate`)."""
    bad = [f"{m}:{line} {name}" for m in MODULES if m not in EXEMPT
           for name, line, in_function in _imports(m)
           if in_function and name.split(".")[0] not in OPTIONAL]
    assert bad == []
