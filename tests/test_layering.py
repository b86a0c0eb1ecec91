"""The plant's rooms (environment, vehicle, dynamics, and the non-ideal components of
realism) import nothing from the rooms above."""

import ast
import pathlib

import pytest

SRC = pathlib.Path(__file__).resolve().parents[1] / "src" / "rlvsim"
PLANT = ("environment", "vehicle", "dynamics", "realism")
ABOVE = ("control", "sim", "campaign", "analysis", "tune", "verify", "cli", "scenario")


def _imports(path: pathlib.Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            yield node.lineno, node.module
        elif isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name


@pytest.mark.parametrize("room", PLANT)
def test_plant_imports_nothing_from_above(room):
    bad = []
    for path in sorted((SRC / room).rglob("*.py")):
        for line, module in _imports(path):
            parts = module.split(".")
            if parts[0] == "rlvsim" and len(parts) > 1 and parts[1] in ABOVE:
                bad.append(f"{path.relative_to(SRC)}:{line}: {module}")
    assert not bad, bad


def test_the_check_sees_lazy_imports(tmp_path):
    """A function-level import (the old rigid_body -> control.attitude_model) is caught."""
    f = tmp_path / "m.py"
    f.write_text("def g():\n    from rlvsim.control.attitude_model import attitude_model\n")
    assert ("rlvsim.control.attitude_model") in [m for _, m in _imports(f)]


# --------------------------------------------------------------------------- rooms and circles

#: the rooms, lowest first: a module imports only from its own room or those below
ROOMS = ("base", "plant", "control", "scenario", "sim", "campaign", "analysis", "tune", "verify", "cli")
#: imports allowed upwards: the package's facade (rlvsim/__init__.py, __main__) and the
#: result object's lazy plotting and metrics-table imports
ALLOWED_UP = {("rlvsim.sim.result", "rlvsim.analysis.plots"), ("rlvsim.sim.result", "rlvsim.analysis.run_table")}


def _room(module: str) -> str:
    parts = module.split(".")
    if len(parts) < 2:
        return "facade"
    if parts[1] in PLANT:
        return "plant"
    if parts[1] in ROOMS:
        return parts[1]
    if parts[1] == "__main__":
        return "facade"
    return "base"


def _module_graph():
    modules = {}
    for path in SRC.rglob("*.py"):
        parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    graph = {m: set() for m in modules}
    for m, path in modules.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("rlvsim"):
                subs = [f"{node.module}.{a.name}" for a in node.names if f"{node.module}.{a.name}" in modules]
                targets = subs if len(subs) == len(node.names) else [node.module, *subs]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names if a.name.startswith("rlvsim")]
            else:
                continue
            graph[m].update(t for t in targets if t in modules and t != m)
    return graph


def _circles(graph):
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_circle():
    assert _circles(_module_graph()) == []


def test_no_room_imports_from_a_room_above():
    bad = []
    for m, targets in _module_graph().items():
        if _room(m) == "facade":
            continue
        for t in sorted(targets):
            a, b = _room(m), _room(t)
            if b != "facade" and ROOMS.index(b) > ROOMS.index(a) and (m, t) not in ALLOWED_UP:
                bad.append(f"{m} ({a}) -> {t} ({b})")
    assert bad == []


def test_the_structure_checks_see_a_circle_and_an_upward_import():
    """The checks can fail: a made-up graph with a circle, and control importing sim."""
    assert _circles({"a": {"b"}, "b": {"a"}, "c": set()}) == [["a", "b"]]
    assert ROOMS.index(_room("rlvsim.sim.run")) > ROOMS.index(_room("rlvsim.control.cafhc"))
    assert _room("rlvsim.dynamics.rigid_body") == "plant" and _room("rlvsim.config") == "base"
