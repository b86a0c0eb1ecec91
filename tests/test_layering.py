"""The plant's rooms (environment, vehicle, dynamics) import nothing from the rooms above."""

import ast
import pathlib

import pytest

SRC = pathlib.Path(__file__).resolve().parents[1] / "src" / "rlvsim"
PLANT = ("environment", "vehicle", "dynamics")
ABOVE = ("control", "sim", "campaign", "analysis", "verify", "cli", "scenario")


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
