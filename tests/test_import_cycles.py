"""No import cycle among the modules of ``axxb_cv.association``, lazy imports included.

Read with :mod:`ast` from the checkout's files: every ``import`` or ``from ... import`` of a
sibling module, at module level or inside a function, is an edge of the graph; the graph
must have no cycle.  The command (``_cli``) dispatches ``--batch`` to ``_fleet_cli``, which
drives ``fleet``, and both ``_cli`` and ``fleet`` are built on ``recording``; the estimate of
the time offset (``_time_offset``) offers the drift model of ``_clock``, and both rest on the
search of ``_offset_search``.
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
