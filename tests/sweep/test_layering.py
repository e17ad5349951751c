"""`cosim.sweep` reaches the engine only through `cosim.scenario`: no module of cosim/sweep
imports cosim.engine, cosim.toolchain or cosim.leg, at its top or inside a function."""

import ast
from pathlib import Path

import cosim.sweep

BELOW_SCENARIO = ("cosim.engine", "cosim.toolchain", "cosim.leg")
PACKAGE = Path(cosim.sweep.__file__).parent


def imported(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import statement of a module of cosim.sweep."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level:  # relative: from . (cosim.sweep), from .. (cosim)
                parent = ".".join(["cosim", "sweep"][:3 - node.level])
                module = f"{parent}.{module}" if module else parent
            found += [(node.lineno, module)] + [(node.lineno, f"{module}.{alias.name}") for alias in node.names]
    return sorted(found)


def below(name: str) -> bool:
    return any(name == layer or name.startswith(layer + ".") for layer in BELOW_SCENARIO)


def test_the_sweep_modules_import_nothing_below_the_scenario_layer():
    modules = sorted(PACKAGE.glob("*.py"))
    assert {p.name for p in modules} >= {"__init__.py", "config.py", "runner.py", "metrics.py"}
    offending = [f"{path.name}:{line}: {name}" for path in modules for line, name in imported(path) if below(name)]
    assert offending == []


def test_the_check_sees_imports_in_functions_and_relative_ones(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("def f():\n    from cosim.engine import FmuComponent\n\nfrom .. import leg\nimport cosim.toolchain.builder\n")
    assert [(line, name) for line, name in imported(probe) if below(name)] == [
        (2, "cosim.engine"), (2, "cosim.engine.FmuComponent"), (4, "cosim.leg"), (5, "cosim.toolchain.builder")]
