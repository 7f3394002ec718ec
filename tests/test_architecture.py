"""The architecture of docs/architecture.md, checked on the source: the renderer's domains import only the ones
before them, no module imports another in a circle, the renderer never imports bpy, and each top-level folder
imports only what it may (the add-on nothing of the project's tools; tests, benchmarks, tools and experiments
share the support package, never each other). Read from the files' import statements, so it runs anywhere,
without Warp or Blender."""

from __future__ import annotations

import ast
import os

import pytest

from tests.conftest import ROOT

KERNELS = os.path.join(ROOT, "addon", "kernels")
DOMAINS = ("scene", "sampling", "geometry", "lights", "film", "integrator", "render")
"""The renderer's folders, bottom to top: each may import those before it, never one after it."""
ROOT_MODULES = ("options", "portable", "runtime")
"""Modules at the renderer's root that every domain may import; they import nothing of the domains (runtime
imports portable, to seed Warp's kernel cache when it starts it)."""
ALLOWED = {
    "addon": {"addon"},
    "support": {"addon", "support", "blend_scenes"},
    "tests": {"addon", "support", "blend_scenes", "tests"},
    "benchmarks": {"addon", "support", "blend_scenes", "benchmarks"},
    "tools": {"addon", "support", "blend_scenes"},
    "experiments": {"addon", "support", "blend_scenes", "experiments"},
}
"""Which of the project's top-level packages each folder's Python files may import."""
PROJECT = set(ALLOWED) | {"blend_scenes"}


def python_files(folder: str):
    for dirpath, _, names in os.walk(folder):
        for name in sorted(names):
            if name.endswith(".py"):
                yield os.path.join(dirpath, name)


def module_name(path: str) -> str:
    rel = os.path.relpath(path, ROOT)[:-3].replace(os.sep, ".")
    return rel[: -len(".__init__")] if rel.endswith(".__init__") else rel


def imports(path: str) -> list[str]:
    """The absolute names of the modules ``path`` imports (relative imports resolved; ``from . import x`` as
    the package and its module x)."""
    tree = ast.parse(open(path, encoding="utf-8").read())
    package = module_name(path) if path.endswith("__init__.py") else module_name(path).rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module
            out.append(name)
            out += [f"{name}.{a.name}" for a in node.names]
    return out


def kernels_modules() -> dict[str, list[str]]:
    """Every module of addon/kernels and the modules of addon/kernels it imports."""
    mods = {module_name(p): p for p in python_files(KERNELS)}
    return {m: [i for i in imports(p) if i in mods and i != m] for m, p in mods.items()}


def domain(module: str) -> str | None:
    parts = module.split(".")
    return parts[2] if len(parts) > 2 else None


def test_each_domain_imports_only_those_before_it():
    order = {d: i for i, d in enumerate(DOMAINS)}
    wrong = []
    for module, deps in kernels_modules().items():
        mine = domain(module)
        for dep in deps:
            theirs = domain(dep)
            if mine in ROOT_MODULES and theirs is not None and theirs not in ROOT_MODULES:
                wrong.append(f"{module} (a root module) imports {dep}")
            elif mine in order and theirs in order and order[theirs] > order[mine]:
                wrong.append(f"{module} ({mine}) imports {dep} ({theirs}), a domain after it")
            elif mine in order and dep == "addon.kernels":
                wrong.append(f"{module} imports the renderer's package itself (back up the tree)")
    assert not wrong, "\n".join(wrong)


def test_no_module_imports_another_in_a_circle():
    graph = kernels_modules()
    # The packages' __init__ run before their modules: an edge to a package is an edge to its __init__, and a
    # module's own package __init__ does not count (Python imports it first, whatever the module does).
    state: dict[str, int] = {}
    cycles = []

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for dep in graph.get(m, []):
            if m.startswith(dep + "."):
                continue
            if state.get(dep) == 1:
                cycles.append(" -> ".join(path[path.index(dep):] + [dep]) if dep in path else f"{m} -> {dep}")
            elif dep not in state:
                visit(dep, path + [dep])
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [m])
    assert not cycles, "\n".join(cycles)


def test_the_renderer_never_imports_blender():
    found = [f"{module_name(p)} imports {i}" for p in python_files(KERNELS) for i in imports(p)
             if i.split(".")[0] in {"bpy", "mathutils", "bmesh", "addon_utils"}
             or i.startswith("addon.engine")]
    assert not found, "\n".join(found)


@pytest.mark.parametrize("folder", sorted(ALLOWED))
def test_folders_import_only_what_they_may(folder):
    found = []
    for path in python_files(os.path.join(ROOT, folder)):
        for name in imports(path):
            top = name.split(".")[0]
            if top in PROJECT and top not in ALLOWED[folder]:
                found.append(f"{os.path.relpath(path, ROOT)} imports {name}")
    assert not found, "\n".join(found)


def test_every_domain_says_what_it_owns():
    for name in DOMAINS:
        doc = ast.get_docstring(ast.parse(open(os.path.join(KERNELS, name, "__init__.py")).read()))
        assert doc and len(doc) > 80, f"addon/kernels/{name}/__init__.py has no docstring saying what it owns"
