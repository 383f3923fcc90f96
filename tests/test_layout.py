"""The package's import graph points one way: no cycles, and nothing below ``stages/`` imports a stage.

Every ``import`` counts, module level or inside a function; only ``if TYPE_CHECKING:`` blocks are left out.
"""

from __future__ import annotations

import ast
from pathlib import Path

import legged_design

PACKAGE = Path(legged_design.__file__).resolve().parent


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.AST, modules: set[str]) -> set[str]:
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            # "from pkg import sub" imports the submodule when sub is one
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            names = []
        for name in names:
            while name and name not in modules:
                name = name.rpartition(".")[0]
            if name:
                found.add(name)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return found


def import_graph() -> dict[str, set[str]]:
    files = [p for p in PACKAGE.rglob("*.py") if "_bundled" not in p.parts]
    modules = {_module_name(p) for p in files}
    graph = {}
    for p in files:
        name = _module_name(p)
        # a package's __init__ is imported by its submodules implicitly: not an edge of the graph
        deps = _imports(ast.parse(p.read_text()), modules)
        graph[name] = {m for m in deps if m != name and not name.startswith(m + ".")}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def dfs(u: str) -> list[str] | None:
        state[u] = 1
        stack.append(u)
        for v in sorted(graph.get(u, ())):
            if state.get(v) == 1:
                return stack[stack.index(v):] + [v]
            if state.get(v) is None and (c := dfs(v)):
                return c
        stack.pop()
        state[u] = 2
        return None

    for u in sorted(graph):
        if state.get(u) is None and (c := dfs(u)):
            return c
    return None


def test_the_cycle_finder_finds_a_planted_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None


def test_no_import_cycle_in_the_package():
    cycle = find_cycle(import_graph())
    assert cycle is None, " -> ".join(cycle)


def test_nothing_below_stages_imports_a_stage():
    offenders = {m: sorted(d for d in deps if d.startswith("legged_design.stages"))
                 for m, deps in import_graph().items() if not m.startswith("legged_design.stages")}
    assert {m: d for m, d in offenders.items() if d} == {}


def test_the_layout_modules_exist():
    graph = import_graph()
    for name in ("paths", "errors", "resources", "design.bo.history", "design.bo.surrogates", "design.bo.loop"):
        assert f"legged_design.{name}" in graph


#: Stage modules that others may import: the shared entry glue, and the pipeline, which runs the stages in order.
SHARED_STAGE_MODULES = {"legged_design.stages.common"}
ORCHESTRATOR = "legged_design.stages.pipeline"


def stage_to_stage_imports(graph: dict[str, set[str]]) -> dict[str, list[str]]:
    """Stage modules (other than the pipeline) that import another stage module than the shared glue."""
    stages = {m for m in graph if m.startswith("legged_design.stages.")}
    return {m: sorted(d for d in graph[m] if d in stages and d not in SHARED_STAGE_MODULES)
            for m in sorted(stages - {ORCHESTRATOR}) if any(d in stages - SHARED_STAGE_MODULES for d in graph[m])}


def test_no_stage_calls_another_stage():
    assert stage_to_stage_imports(import_graph()) == {}
    planted = {"legged_design.stages.a": {"legged_design.stages.b", "legged_design.stages.common"},
               "legged_design.stages.b": {"legged_design.stages.common"}, "legged_design.stages.common": set(),
               ORCHESTRATOR: {"legged_design.stages.a"}}
    assert stage_to_stage_imports(planted) == {"legged_design.stages.a": ["legged_design.stages.b"]}
