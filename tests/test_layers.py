"""The layers of the package, read from the source: the data flow goes one way.

- The core (``axxb_cv`` outside its ``selection`` and ``association`` subpackages) imports
  nothing from either, lazily or not: named selectors reach it as entry-point plug-ins.
- ``axxb_cv.selection`` may use the core, never ``axxb_cv.association``.
- Private modules (``_name``) and private names are shared within a layer (the core,
  ``selection``, ``association``), and the two layers that build on the core may use
  the core's; ``selection`` and ``association`` never use each other's.
- No module imports itself through others, anywhere in the project.
- The public modules (no part of the name private) are exactly those the README names.

Read with :mod:`ast` from the checkout's files, so lazy imports inside functions count too.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Repository folder -> the package it installs as.
FOLDERS = {ROOT / "axxb_cv": "axxb_cv", ROOT / "selection": "axxb_cv.selection",
           ROOT / "association": "axxb_cv.association"}


def _modules():
    """(installed module name, package name, path) of every source file."""
    for folder, package in FOLDERS.items():
        for path in sorted(folder.rglob("*.py")):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            is_init = parts[-1] == "__init__"
            if is_init:
                parts = parts[:-1]
            module = ".".join([package, *parts])
            pkg = module if is_init else module.rpartition(".")[0]
            yield module, pkg, path


def _imports(path: Path, module: str, package: str):
    """(line, imported module, imported names) of every import in a file, resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name, []
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            yield node.lineno, target, [a.name for a in node.names]


def _package_of(target: str) -> str:
    """The package a module name belongs to (its parent, or itself for a package)."""
    for _, pkg, path in MODULES:
        if pkg == target and path.name == "__init__.py":
            return target
    return target.rpartition(".")[0]


MODULES = list(_modules())
CORE = [(m, p, path) for m, p, path in MODULES
        if not (m.startswith("axxb_cv.selection") or m.startswith("axxb_cv.association"))]


def _is_under(target: str, package: str) -> bool:
    return target == package or target.startswith(package + ".")


@pytest.mark.parametrize("module, package, path", CORE, ids=[m for m, _, _ in CORE])
def test_the_core_never_imports_selection_or_association(module, package, path):
    bad = [(line, target) for line, target, names in _imports(path, module, package)
           for full in [target] + [f"{target}.{n}" for n in names]
           if _is_under(full, "axxb_cv.selection") or _is_under(full, "axxb_cv.association")]
    assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


SELECTION = [(m, p, path) for m, p, path in MODULES if m.startswith("axxb_cv.selection")]


@pytest.mark.parametrize("module, package, path", SELECTION, ids=[m for m, _, _ in SELECTION])
def test_selection_never_imports_association(module, package, path):
    bad = [(line, target) for line, target, names in _imports(path, module, package)
           if _is_under(target, "axxb_cv.association")]
    assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def _layer(package: str) -> str:
    """The layer a package belongs to: the core (``axxb_cv`` and its solvers, vision and
    synthetic subpackages), ``selection`` or ``association``."""
    for layer in ("axxb_cv.selection", "axxb_cv.association"):
        if _is_under(package, layer):
            return layer
    return "axxb_cv"


def _may_use_privates_of(package: str, owner: str) -> bool:
    """Private modules and names are shared within a layer, and a layer that builds on the
    core (selection, association) may use the core's; nothing else crosses."""
    return _layer(owner) in (_layer(package), "axxb_cv")


def _private_imports(module, package, path):
    for line, target, names in _imports(path, module, package):
        if not target.startswith("axxb_cv"):
            continue
        owner = _package_of(target)
        if _may_use_privates_of(package, owner):
            continue
        private_module = any(part.startswith("_") and not part.startswith("__")
                             for part in target.split(".")[1:])
        if private_module:
            yield line, target
        for name in names:
            if name.startswith("_") and not name.startswith("__"):
                yield line, f"{target}.{name}"


@pytest.mark.parametrize("module, package, path", MODULES, ids=[m for m, _, _ in MODULES])
def test_no_private_name_crosses_a_layer(module, package, path):
    bad = list(_private_imports(module, package, path))
    assert not bad, f"{path.relative_to(ROOT)} imports private names of another layer: {bad}"


def test_the_checks_see_the_whole_source():
    names = {m for m, _, _ in MODULES}
    assert {"axxb_cv._api", "axxb_cv.selection._ransac", "axxb_cv.association._cli",
            "axxb_cv.solvers._park", "axxb_cv.synthetic"} <= names
    # A relative import is resolved against the importer's package.
    resolved = {t for _, t, _ in _imports(ROOT / "axxb_cv" / "solvers" / "_park.py",
                                           "axxb_cv.solvers._park", "axxb_cv.solvers")}
    assert "axxb_cv.solvers._common" in resolved and "axxb_cv._motions" in resolved


def _import_graph():
    """``{module: modules it imports}`` over the package, lazy imports included.

    ``from package import name`` counts as an import of the submodule ``name`` when it is
    one (the package's ``__init__`` then only runs first), else of the package.
    """
    known = {m: (p, path) for m, p, path in MODULES}
    graph = {}
    for module, (package, path) in known.items():
        edges = set()
        for _, target, names in _imports(path, module, package):
            submodules = [f"{target}.{n}" for n in names if f"{target}.{n}" in known]
            if names and len(submodules) == len(names):
                edges.update(submodules)
            elif target in known:
                edges.add(target)
        graph[module] = edges
    return graph


def _reachable(graph, start):
    seen, todo = set(), [start]
    while todo:
        for nxt in graph.get(todo.pop(), ()):
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


FACADE_AND_ROBOT_WORLD = ["axxb_cv._opencv", "axxb_cv.robot_world", "axxb_cv._robot_world_api",
                          "axxb_cv._robot_world_constants", "axxb_cv._robot_world_diagnostics",
                          "axxb_cv._robot_world_uncertainty", "axxb_cv.solvers",
                          "axxb_cv.solvers._shah", "axxb_cv.solvers._li",
                          "axxb_cv.solvers._dornaika_horaud",
                          "axxb_cv.solvers._robot_world_likelihood",
                          "axxb_cv.registry"]


GRAPH = _import_graph()


@pytest.mark.parametrize("module", sorted(GRAPH))
def test_no_module_imports_itself_through_others(module):
    # Anywhere in the project (core, selection, association), lazy imports included.
    assert module not in _reachable(GRAPH, module), f"{module} imports itself through its imports"


@pytest.mark.parametrize("module", FACADE_AND_ROBOT_WORLD)
def test_the_facades_and_robot_world_import_one_way(module):
    # The cv2 façades and the robot-world modules: robot_world gathers the names of the
    # others, none of which imports it.
    assert module in GRAPH and GRAPH[module]
    assert "axxb_cv.robot_world" not in _reachable(GRAPH, module) | _reachable(GRAPH, "axxb_cv._opencv")


def test_the_graph_sees_lazy_package_and_relative_imports():
    assert {"axxb_cv._motions", "axxb_cv.solvers", "axxb_cv._warning_context"} <= GRAPH["axxb_cv._opencv"]
    # axxb_cv's lazy OnlineHandEye (module __getattr__), the command's batch dispatch
    assert "axxb_cv._online" in GRAPH["axxb_cv"]
    assert "axxb_cv.association._fleet_cli" in GRAPH["axxb_cv.association._cli"]
    cycle = {"a": {"b"}, "b": {"c"}, "c": {"a"}}
    assert "a" in _reachable(cycle, "a") and "c" not in _reachable({"c": {"d"}}, "c")


def _documented_public_modules() -> set:
    """The modules the README's "What is public" paragraph names (``axxb_cv...`` in backticks;
    ``.options`` after ``axxb_cv.association.recording`` is relative to that package)."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    start = text.index("What is public is what this README documents")
    paragraph = text[start:text.index("\n\n", start)]
    names = set()
    for word in paragraph.split("`")[1::2]:
        if word.startswith("axxb_cv"):
            names.add(word)
        elif word.startswith(".") and word[1:].isidentifier():
            names.add("axxb_cv.association" + word)
    return names


def test_the_public_modules_are_those_the_readme_names():
    documented = _documented_public_modules()
    modules = {m for m, _, _ in MODULES}
    assert documented <= modules, f"named but missing: {sorted(documented - modules)}"
    public = {m for m in modules if not any(p.startswith("_") for p in m.split("."))}
    # a documented subpackage's public submodules (axxb_cv.synthetic.scenes, ...) are its
    # own; the three packages' modules are named one by one
    tops = {"axxb_cv", "axxb_cv.selection", "axxb_cv.association"}
    undocumented = {m for m in public - documented
                    if not any(m.startswith(d + ".") for d in documented - tops)}
    assert not undocumented, f"public but not in the README: {sorted(undocumented)}"
