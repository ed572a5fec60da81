"""No import cycle among hintrl's packages, counting the imports inside functions too: a
lazy import hides a cycle at import time, it does not remove it."""

from __future__ import annotations

import ast
import graphlib
from collections.abc import Iterator, Mapping
from pathlib import Path

import pytest

import hint_server
import hint_tune
import hintrl_schemas
import rl_trainer

PACKAGES = (hintrl_schemas, hint_server, rl_trainer, hint_tune)


def modules() -> dict[str, Path]:
    """Every module of the packages, by dotted name."""
    found = {}
    for package in PACKAGES:
        root = Path(package.__file__ or "").parent
        for path in sorted(root.rglob("*.py")):
            parts = path.relative_to(root.parent).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            found[name] = path
    return found


def _type_checking_only(node: ast.AST) -> bool:
    test = node.test if isinstance(node, ast.If) else None
    return isinstance(test, ast.Name) and test.id == "TYPE_CHECKING"


def _imports(tree: ast.AST) -> Iterator[ast.Import | ast.ImportFrom]:
    """Every import statement, at any depth, except under ``if TYPE_CHECKING:``."""
    for node in ast.iter_child_nodes(tree):
        if _type_checking_only(node):
            continue
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node
        yield from _imports(node)


def import_graph(known: Mapping[str, Path]) -> dict[str, set[str]]:
    """Module → the modules of the packages it imports (``from pkg import name`` counts
    as importing ``pkg.name`` where that is a module, else ``pkg``)."""
    graph: dict[str, set[str]] = {}
    for name, path in known.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        edges = graph.setdefault(name, set())
        for node in _imports(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            else:
                base = node.module or ""
                if node.level:
                    anchor = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                    base = f"{anchor}.{base}" if base else anchor
                targets = [
                    f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names
                ]
            edges |= {t for t in targets if t in known and t != name}
    return graph


def first_cycle(graph: Mapping[str, set[str]]) -> list[str] | None:
    try:
        graphlib.TopologicalSorter(graph).prepare()
    except graphlib.CycleError as error:
        return list(error.args[1])
    return None


def test_the_finder_sees_a_cycle_through_a_lazy_import(tmp_path: Path) -> None:
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from pkg.b import f\n")
    (package / "b.py").write_text("def f() -> None:\n    from pkg import a\n")
    (package / "c.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import pkg.a\n"
    )
    known = {f"pkg.{p.stem}": p for p in package.glob("[abc].py")} | {
        "pkg": package / "__init__.py"
    }
    graph = import_graph(known)
    assert graph["pkg.c"] == set()
    assert sorted(set(first_cycle(graph) or [])) == ["pkg.a", "pkg.b"]


def test_the_graph_has_the_lazy_imports() -> None:
    graph = import_graph(modules())
    assert "rl_trainer.algos.masked_dqn" in graph["rl_trainer.train"]  # inside build_model


def test_no_import_cycle_in_the_packages() -> None:
    cycle = first_cycle(import_graph(modules()))
    if cycle is not None:
        pytest.fail("import cycle: " + " -> ".join(cycle))
