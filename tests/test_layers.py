"""Imports run one way: learned_constraints (models, their OMPL constraint) at the bottom, then
problems (manifolds, robots, scenes and their validity checking, datasets, problem definitions),
then planners (SMP), then benchmarks. The command line stands on all of them; it lives in
learned_constraints (the console script's package), and nothing imports it back."""

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LAYERS = ("learned_constraints", "problems", "planners", "benchmarks")
"""Packages from the bottom up: each may import those before it, never those after it."""
COMMAND_LINE = ("learned_constraints/cli.py", "learned_constraints/__main__.py", "learned_constraints/demo.py")
COMMAND_LINE_FOLDERS = ("learned_constraints/commands",)


def _is_command_line(relative: str) -> bool:
    return relative in COMMAND_LINE or relative.startswith(COMMAND_LINE_FOLDERS)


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
    if _is_command_line(relative):
        above = set()
    assert not (_imported_packages(path) & above), f"{relative} imports {sorted(_imported_packages(path) & above)}"


def test_nothing_imports_the_command_line():
    for _, _, path in _modules():
        relative = path.relative_to(REPO).as_posix()
        if _is_command_line(relative):
            continue
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                module = node.module if node.level == 0 else f"learned_constraints.{node.module}"
                assert not module.startswith(("learned_constraints.cli", "learned_constraints.commands")), relative
