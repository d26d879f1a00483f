"""The library's layers: a lower layer never imports a higher one, and no module's
imports, lazy ones included, come back to it.

The layers, lowest first: the core (``mbold.core``); the science in its own order,
each package a layer: the tasks (``envs``), their datasets (``data``), the networks
and the one training loop (``learning``), playing a controller on the test goals
(``evaluate``), the distances, the planning (the video model and CEM) and the
policies (the baselines); the analysis (``mbold.analysis``), the study
(``mbold.study``) and the report (``mbold.report``). So the planner importing a
baseline, or a distance importing the planner, fails here.
``mbold`` itself (the environment switches every module needs before mujoco and
torch) and the entry points (``mbold.__main__``, ``mbold.system``) sit outside them.
"""
import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "mbold"
LAYERS = {"core": 0, "envs": 1, "data": 2, "learning": 3, "evaluate": 4, "distances": 5, "planning": 6,
          "policies": 7, "analysis": 8, "study": 9, "report": 10}
OUTSIDE = {"mbold", "mbold.__main__", "mbold.system"}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> set[str]:
    """The ``mbold`` modules ``path`` imports anywhere in it (a function's body too),
    each as the longest name that is a module of the library."""
    known = {module_name(p) for p in PACKAGE.rglob("*.py")}
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names = [f"{node.module}.{a.name}" for a in node.names] + [node.module]
        else:
            continue
        for name in names:
            while name and name not in known:
                name = name.rpartition(".")[0]
            if name.split(".")[0] == "mbold":
                out.add(name)
    return out


def graph() -> dict[str, set[str]]:
    """Each module's imports of the library, the packages above it left out (importing
    ``mbold.study.records`` runs ``mbold/study/__init__.py``: that is no dependency back)."""
    g = {module_name(p): imports(p) for p in PACKAGE.rglob("*.py")}
    return {m: {d for d in deps if d != m and not m.startswith(d + ".")} for m, deps in g.items()}


def layer(module: str) -> int | None:
    if module in OUTSIDE:
        return None
    return LAYERS[module.split(".")[1]]


def test_every_module_is_in_a_layer():
    unplaced = [m for m in graph() if m not in OUTSIDE and m.split(".")[1] not in LAYERS]
    assert not unplaced, f"modules outside the layers: {unplaced}"


def test_no_module_imports_a_higher_layer():
    upward = sorted(f"{m} ({layer(m)}) imports {d} ({layer(d)})" for m, deps in graph().items() for d in deps
                    if layer(m) is not None and layer(d) is not None and layer(d) > layer(m))
    assert not upward, "\n".join(upward)


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected group of two or more modules (Tarjan's algorithm)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in g.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle():
    found = cycles(graph())
    assert not found, f"import cycles: {found}"


@pytest.mark.parametrize("g, expected", [({"a": {"b"}, "b": {"a"}}, [["a", "b"]]), ({"a": {"b"}, "b": set()}, []),
                                         ({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}, [["a", "b", "c"]])])
def test_the_cycle_check_finds_cycles(g, expected):
    assert cycles(g) == expected


def test_the_scheduler_is_handed_a_plan_and_imports_none_of_the_runner():
    g, seen, todo = graph(), set(), ["mbold.study.scheduler"]
    while todo:
        for nxt in g.get(todo.pop(), ()):
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    assert not seen & {"mbold.study.runner", "mbold.study.presets", "mbold.study.records", "mbold.study.execution"}


def test_no_function_of_the_library_is_over_60_lines():
    """A function reads in one screen: none of the library's is over 60 lines, its
    docstring included."""
    long = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno >= 60:
                long.append(f"{path.relative_to(PACKAGE.parent)}:{node.lineno} {node.name} "
                            f"({node.end_lineno - node.lineno + 1} lines)")
    assert not long, "\n".join(long)
