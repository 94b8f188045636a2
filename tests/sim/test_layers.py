"""The layers import one way: sim imports robot, never the reverse; sim imports no figures."""

from __future__ import annotations

import ast
from pathlib import Path

import demoskill

PACKAGE = Path(demoskill.__file__).parent


def _imports(layer: str) -> dict[str, set[str]]:
    """Module -> the demoskill layers it imports (at any depth: module level or in functions)."""
    found = {}
    for path in sorted((PACKAGE / layer).glob("*.py")):
        names = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("demoskill."):
                names.add(node.module.split(".")[1])
            elif isinstance(node, ast.Import):
                names |= {a.name.split(".")[1] for a in node.names if a.name.count(".")}
        found[path.name] = names
    return found


def test_robot_imports_neither_the_simulator_nor_the_experiments():
    robot = _imports("robot")
    assert {"panda.py", "panda_model.py"} <= set(robot)
    assert all(not n & {"sim", "experiments", "viz"} for n in robot.values()), robot


def test_the_simulator_imports_robot_but_no_figures_or_experiments():
    sim = _imports("sim")
    assert "robot" in sim["task.py"] and "robot" in sim["scene.py"]
    assert all(not n & {"experiments", "viz"} for n in sim.values()), sim
