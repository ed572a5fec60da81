"""No import cycle among hintrl's packages, counting the imports inside functions and under
``if TYPE_CHECKING:`` too: a lazy import hides a cycle at import time, and a type-only one
at run time, neither removes the dependency. And no package-level cycle between the
trainer's settings (``rl_trainer.train``) and the packages that build on them (``running``,
``reporting``)."""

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


def _imports(tree: ast.AST) -> Iterator[ast.Import | ast.ImportFrom]:
    """Every import statement, at any depth (in functions, under ``if TYPE_CHECKING:``)."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node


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
    known = {f"pkg.{p.stem}": p for p in package.glob("[ab].py")} | {"pkg": package / "__init__.py"}
    graph = import_graph(known)
    assert sorted(set(first_cycle(graph) or [])) == ["pkg.a", "pkg.b"]


def test_the_finder_sees_a_cycle_through_a_type_checking_import(tmp_path: Path) -> None:
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from pkg.c import f\n")
    (package / "c.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import pkg.a\n"
    )
    known = {"pkg": package / "__init__.py", "pkg.a": package / "a.py", "pkg.c": package / "c.py"}
    graph = import_graph(known)
    assert graph["pkg.c"] == {"pkg.a"}
    assert sorted(set(first_cycle(graph) or [])) == ["pkg.a", "pkg.c"]


def test_the_graph_has_the_lazy_imports() -> None:
    graph = import_graph(modules())
    assert "rl_trainer.algos.masked_dqn" in graph["rl_trainer.algos.models"]  # in build_model


def test_no_import_cycle_in_the_packages() -> None:
    cycle = first_cycle(import_graph(modules()))
    if cycle is not None:
        pytest.fail("import cycle: " + " -> ".join(cycle))


def unit(module: str) -> str:
    """The trainer's module or subpackage a module belongs to (``rl_trainer.running``);
    another package's name for the other packages."""
    parts = module.split(".")
    return ".".join(parts[:2]) if parts[0] == "rl_trainer" else parts[0]


def package_graph(graph: Mapping[str, set[str]]) -> dict[str, set[str]]:
    collapsed: dict[str, set[str]] = {}
    for module, targets in graph.items():
        edges = collapsed.setdefault(unit(module), set())
        edges |= {unit(t) for t in targets if unit(t) != unit(module)}
    return collapsed


@pytest.mark.parametrize("package", ["rl_trainer.running", "rl_trainer.reporting"])
def test_the_settings_and_the_packages_built_on_them_do_not_import_each_other(
    package: str,
) -> None:
    """``running`` and ``reporting`` build on ``train``'s settings: ``train`` imports
    neither, lazily or for its types."""
    graph = package_graph(import_graph(modules()))
    assert "rl_trainer.train" in graph[package]
    assert package not in graph["rl_trainer.train"]
