"""No import cycle among the project's modules, lazy imports included.

Read with :mod:`ast` from the checkout's files: every ``import`` or ``from ... import`` of a
module of the project (core, selection, association; a package's ``__init__`` when a name is
taken from the package), at module level or inside a function, is an edge of the graph; the
graph must have no cycle.  Within ``axxb_cv.association``, the command (``_cli``) dispatches
``--batch`` to ``_fleet_cli``, which drives ``fleet``, and both ``_cli`` and ``fleet`` are built
on ``recording``; the estimate of the time offset (``_time_offset``) offers the drift model of
``_clock``, and both rest on the search of ``_offset_search``.
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDER = ROOT / "association"
PACKAGE = "axxb_cv.association"
MODULES = sorted(p.stem for p in FOLDER.glob("*.py"))


def sibling_imports(source: str, modules=MODULES) -> set:
    """The sibling modules ``source`` imports anywhere (``"__init__"`` for the package itself)."""
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            targets = [(alias.name, []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level > 1:
                continue  # beyond the package: axxb_cv's core
            full = (f"{PACKAGE}.{node.module}" if node.module else PACKAGE) if node.level else node.module
            targets = [(full, [alias.name for alias in node.names])]
        else:
            continue
        for full, names in targets:
            if full == PACKAGE:
                # "from . import x": the submodule x, or a name of the package's __init__.
                out.update(n if n in modules else "__init__" for n in names)
            elif full.startswith(PACKAGE + "."):
                out.add(full[len(PACKAGE) + 1:].split(".")[0])
    return out


def import_graph() -> dict:
    """``{module: siblings it imports}`` for every module of the folder."""
    return {m: sibling_imports((FOLDER / f"{m}.py").read_text(encoding="utf-8")) - {m} for m in MODULES}


def find_cycle(graph: dict) -> list | None:
    """A cycle of ``graph`` as the list of its modules (the first repeated at the end), or None."""
    state, path = {}, []  # state: 1 on the current path, 2 done

    def visit(m):
        state[m] = 1
        path.append(m)
        for n in sorted(graph.get(m, ())):
            if state.get(n) == 1:
                return path[path.index(n):] + [n]
            if n not in state:
                found = visit(n)
                if found:
                    return found
        path.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


# The project's packages and the folders their modules are read from.
PACKAGE_FOLDERS = {"axxb_cv": ROOT / "axxb_cv", "axxb_cv.selection": ROOT / "selection",
                   "axxb_cv.association": FOLDER}


def project_modules() -> dict:
    """``{dotted name: (path, is_package)}`` of every module of the project."""
    out = {}
    for package, folder in PACKAGE_FOLDERS.items():
        for path in folder.rglob("*.py"):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            is_package = parts[-1] == "__init__"
            parts = parts[:-1] if is_package else parts
            out[".".join([package] + parts)] = (path, is_package)
    return out


def project_imports(name: str, source: str, is_package: bool, modules) -> set:
    """The project's modules that module ``name`` imports anywhere."""
    here = name.split(".") if is_package else name.split(".")[:-1]
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                target = alias.name
                while target and target not in modules:
                    target = target.rpartition(".")[0]
                out.update([target] if target else [])
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - (node.level - 1)]
                full = ".".join(base + ([node.module] if node.module else []))
            else:
                full = node.module
            for alias in node.names:
                if f"{full}.{alias.name}" in modules:
                    out.add(f"{full}.{alias.name}")
                elif full in modules:
                    out.add(full)
    return out - {name}


def project_graph() -> dict:
    modules = project_modules()
    return {name: project_imports(name, path.read_text(encoding="utf-8"), is_package, modules)
            for name, (path, is_package) in modules.items()}


def test_no_module_of_the_project_imports_itself_through_others():
    graph = project_graph()
    # the graph is the project's: every package and the façade's edges are in it
    assert {"axxb_cv", "axxb_cv._opencv", "axxb_cv.solvers._tsai", "axxb_cv.selection._pipeline",
            "axxb_cv.association.fleet"} <= set(graph)
    assert {"axxb_cv._motions", "axxb_cv.solvers", "axxb_cv._warning_context"} <= graph["axxb_cv._opencv"]
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_project_graph_resolves_relative_and_package_imports():
    modules = {"p": None, "p.a": None, "p.sub": None, "p.sub.b": None}
    source = ("from .. import a\nfrom ..sub import b\nfrom . import thing\nimport p.sub.b.attr\n"
              "def f():\n    from p import name\n")
    assert project_imports("p.sub.c", source, False, modules) == {"p.a", "p.sub.b", "p.sub", "p"}


def test_no_module_of_association_imports_itself_through_others():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_check_sees_lazy_imports_and_finds_cycles():
    lazy = "def main():\n    from ._fleet_cli import main as batch\n    from . import _cli, options\n"
    assert sibling_imports(lazy) == {"_fleet_cli", "_cli", "options"}
    assert sibling_imports("from axxb_cv.association import read_poses\nimport axxb_cv.association._io\n") == {
        "__init__", "_io"}
    assert sibling_imports("from ..streams import PoseStream\nimport numpy\n") == set()
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_the_layers_of_the_command_and_of_the_time_offset():
    graph = import_graph()
    assert {"_cli", "fleet", "_fleet_cli", "recording", "_clock", "_time_offset", "_offset_search"} <= set(graph)
    assert {"_fleet_cli", "recording"} <= graph["_cli"] and "fleet" in graph["_fleet_cli"]
    assert "recording" in graph["fleet"] and not {"_cli", "_fleet_cli"} & graph["fleet"]
    assert not {"_cli", "fleet", "_fleet_cli"} & graph["recording"]
    assert {"_clock", "_offset_search"} <= graph["_time_offset"] and "_offset_search" in graph["_clock"]
    assert "_time_offset" not in graph["_clock"] and not {"_clock", "_time_offset"} & graph["_offset_search"]
