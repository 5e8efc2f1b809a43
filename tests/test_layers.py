"""Imports run one way: learned_constraints (models, their OMPL constraint) at the bottom, then
problems (manifolds, robots, scenes and their validity checking, datasets, problem definitions),
then planners (SMP), then learned_constraints_cli (the command line and the benchmark runner),
then the benchmark scripts, with no exception: ``python -m learned_constraints`` finds the command
line through the installed console script, not by an import."""

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LAYERS = ("learned_constraints", "problems", "planners", "learned_constraints_cli", "benchmarks")
"""Packages from the bottom up: each may import those before it, never those after it."""


def _imported_packages(path: Path) -> set[str]:
    """Top-level packages a module imports, anywhere in it (also inside functions)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def _modules():
    for layer, package in enumerate(LAYERS):
        for path in sorted((REPO / package).rglob("*.py")):
            yield layer, package, path


@pytest.mark.parametrize("layer, package, path", list(_modules()), ids=lambda v: str(v)[-60:])
def test_no_module_imports_a_package_above_its_own(layer, package, path):
    relative = path.relative_to(REPO).as_posix()
    above = set(LAYERS[layer + 1 :])
    assert not (_imported_packages(path) & above), f"{relative} imports {sorted(_imported_packages(path) & above)}"
