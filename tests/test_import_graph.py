"""The host side is layered by job and its imports only go down: every import of every module of
``ehss/`` (read with ``ast``, function-level ones included) goes to a lower layer or within its
own subpackage, and no modules import each other in a cycle."""

from __future__ import annotations

import ast
from collections.abc import Mapping
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "ehss"
# subpackage -> layer: shared file writing and processes at the bottom, the CLI on top
LAYERS = {"files": 0, "processes": 0, "cosim": 1, "components": 2, "studies": 3, "cli": 4}
TOP = 5  # ``ehss`` itself (the lazy public API): nothing inside imports it


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports(path: Path, name: str, known: set[str]) -> set[str]:
    """The ``ehss`` modules that ``path`` (module ``name``) imports anywhere in its body; ``from
    package import module`` counts as the module."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join([*base, node.module] if node.module else base)
            else:
                target = node.module or ""
            found.add(target)
            found |= {f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in known}
    return {m for m in found if m in known and m != name}


def graph() -> dict[str, set[str]]:
    known = set(modules())
    return {name: imports(path, name, known) for name, path in modules().items()}


def layer(module: str) -> tuple[int, str]:
    """(layer, subpackage) of a module; the top package is above everything."""
    parts = module.split(".")
    if len(parts) == 1:
        return TOP, ""
    if parts[1] not in LAYERS:
        raise AssertionError(f"{module} is in no layer: put it in a subpackage of {list(LAYERS)}")
    return LAYERS[parts[1]], parts[1]


def upward(edges: Mapping[str, set[str]]) -> list[str]:
    """Every import that does not go down a layer or stay in its own subpackage."""
    bad = []
    for source, targets in edges.items():
        if source == "ehss":
            continue
        here, package = layer(source)
        for target in sorted(targets):
            there, other = layer(target)
            if not (there < here or other == package):
                bad.append(f"{source} -> {target}")
    return bad


def cycles(edges: Mapping[str, set[str]]) -> list[list[str]]:
    """One cycle through each strongly connected group of modules that import each other."""
    found, state = [], dict.fromkeys(edges, 0)  # 0 new, 1 on the path, 2 done
    path: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                found.append([*path[path.index(nxt) :], nxt])
            elif state.get(nxt) == 0:
                visit(nxt)
        path.pop()
        state[node] = 2

    for node in sorted(edges):
        if state[node] == 0:
            visit(node)
    return found


def test_every_module_is_in_a_layer() -> None:
    for name in modules():
        layer(name)


def test_imports_only_go_down() -> None:
    assert upward(graph()) == []


def test_no_import_cycle() -> None:
    assert cycles(graph()) == []


def test_the_graph_sees_function_level_and_package_imports() -> None:
    edges = graph()
    assert "ehss.cosim.master" in edges["ehss.cosim.hosts"]  # imported inside a function
    assert "ehss.cosim.hosts" in edges["ehss.studies.hosts_report"]  # from ehss.cosim import hosts
    assert "ehss.studies.sweep_report" in edges["ehss.cli"]


@pytest.mark.parametrize(
    ("edges", "problem"),
    [
        ({"ehss.cosim.master": {"ehss.studies.sweep"}, "ehss.studies.sweep": set()}, "upward"),
        ({"ehss.files.atomic": {"ehss.processes.signals"}, "ehss.processes.signals": set()}, "up"),
        ({"ehss.cosim.ssp": {"ehss"}, "ehss": set()}, "upward"),
        ({"ehss.cosim.a": {"ehss.cosim.b"}, "ehss.cosim.b": {"ehss.cosim.a"}}, "cycle"),
    ],
)
def test_the_checks_catch_what_they_are_for(edges: dict[str, set[str]], problem: str) -> None:
    assert (cycles(edges) if problem == "cycle" else upward(edges)) != []
