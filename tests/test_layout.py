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


# --------------------------------------------------------------------------------------------- package layers
#: The package's layers, top to bottom: a package (a subpackage, or a top-level module) may import the packages of
#: the layers below its own, none of its own layer or above. ``""`` is the root package.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("stages",),  # thin entry points
    ("workflows", "run_archive"),  # orchestration: trains, rolls out and evaluates; archives of run directories
    ("training",),  # the trainer
    ("analysis",),  # measures policies in simulation, statics, closed-loop J, report
    ("rl",),  # policies and checkpoints
    ("envs",),  # the legged_gym port on the simulator
    ("control", "rewards"),
    ("sim", "design"),  # the simulator; the optimisation library (θ, J on roll-outs, BO, baselines)
    ("config", "run_lock", "resume_state", "run_pool", "stage_times"),
    ("robots", "paths"),
    ("errors", "resources", "jsonio", "runtime", ""),
)
#: Packages that may import less than everything below them: the optimisation library imports no simulator,
#: trainer or evaluation, only the robot description, the configuration schemas and the error and JSON helpers.
NARROW: dict[str, frozenset[str]] = {"design": frozenset({"robots", "config", "errors", "jsonio"})}


def package_of(module: str) -> str:
    """``legged_design.design.bo.loop`` -> ``design``; the root package -> ``""``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def layer_violations(graph: dict[str, set[str]], layers: tuple[tuple[str, ...], ...] = LAYERS,
                     narrow: dict[str, frozenset[str]] | None = None) -> list[str]:
    """One line per module import that goes up or sideways in ``layers`` or outside a package's ``narrow`` set,
    and per package that is in no layer."""
    narrow = NARROW if narrow is None else narrow
    level = {pkg: i for i, layer in enumerate(layers) for pkg in layer}
    out = []
    for pkg in sorted({package_of(m) for m in graph} - set(level)):
        out.append(f"package {pkg or '<root>'} is in no layer: add it to LAYERS in tests/test_layout.py")
    for module in sorted(graph):
        a = package_of(module)
        for dep in sorted(graph[module]):
            b = package_of(dep)
            if a == b or a not in level or b not in level:
                continue
            if level[b] <= level[a]:
                where = "its own layer" if level[b] == level[a] else "a layer above"
                out.append(f"{module} imports {dep}: {a} may not import {b or '<root>'} ({where})")
            elif a in narrow and b not in narrow[a]:
                out.append(f"{module} imports {dep}: {a} imports only {', '.join(sorted(narrow[a]))}")
    return out


def test_the_layer_check_names_a_planted_upward_import_and_an_unplaced_package():
    graph = {"legged_design.design.objective": {"legged_design.envs.legged_env", "legged_design.robots.description"},
             "legged_design.envs.legged_env": {"legged_design.design.params", "legged_design.sim.batch_sim"},
             "legged_design.control": {"legged_design.rewards.terms"},
             "legged_design.design.params": {"legged_design.paths"},
             "legged_design.newcomer": {"legged_design.errors"}}
    lines = layer_violations(graph)
    assert "legged_design.design.objective imports legged_design.envs.legged_env: design may not import envs " \
           "(a layer above)" in lines
    assert any(line.startswith("legged_design.control imports legged_design.rewards.terms") and "own layer" in line
               for line in lines)
    assert any(line.startswith("legged_design.design.params imports legged_design.paths: design imports only")
               for line in lines)
    assert any("package newcomer is in no layer" in line for line in lines)
    # the allowed edges of the same graph raise nothing
    assert not any("envs.legged_env imports" in line or "imports legged_design.robots" in line for line in lines)
    assert layer_violations({"legged_design.stages.optimize": {"legged_design.workflows.optimize"},
                             "legged_design.workflows.optimize": {"legged_design.design.bo.loop"}}) == []


def test_imports_follow_the_layers():
    lines = layer_violations(import_graph())
    assert not lines, "\n".join(lines)


def test_the_optimisation_library_imports_no_simulator_trainer_or_evaluation():
    graph = import_graph()
    forbidden = ("envs", "sim", "analysis", "training", "rl", "workflows", "stages")
    offenders = {m: sorted(d for d in deps if package_of(d) in forbidden)
                 for m, deps in graph.items() if package_of(m) == "design"}
    assert {m: d for m, d in offenders.items() if d} == {}
    for name in ("design.params", "design.objective", "design.rollout_file", "design.baselines",
                 "workflows.optimize", "workflows.rollout_recording", "workflows.codesign_loop", "workflows.recipes",
                 "workflows.fine_tune_rounds", "workflows.codesign_compare"):
        assert f"legged_design.{name}" in graph
