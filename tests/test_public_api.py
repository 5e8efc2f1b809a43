"""Every name a package lists in ``__all__`` can be imported from it."""

import importlib
import subprocess
import sys

import pytest


@pytest.mark.parametrize("package", ["learned_constraints", "planners", "problems", "problems.analytic"])
def test_all_names_import(package):
    module = importlib.import_module(package)
    assert module.__all__, f"{package} exports nothing"
    for name in module.__all__:
        assert getattr(module, name) is not None, f"{package}.{name}"


def test_console_entry_point_runs_help(capsys):
    from learned_constraints_cli.cli import COMMANDS, main

    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    for name, help_text in COMMANDS.items():
        assert name in out and help_text.split()[0] in out


def test_a_command_help_shows_its_arguments(capsys):
    from learned_constraints_cli.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["plan", "--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    assert "sequential manifold planning" in out and "--constraint" in out


def test_build_parser_rejects_an_unknown_command():
    from learned_constraints.exceptions import UnknownName
    from learned_constraints_cli.cli import build_parser

    with pytest.raises(UnknownName, match="Unknown command 'nope'. Available: benchmark, dataset"):
        build_parser("nope")


def _modules_after(statement: str) -> set[str]:
    """The top-level modules a fresh interpreter has imported after running ``statement``."""
    code = f"import sys\n{statement}\nprint(' '.join(sorted({{name.split('.')[0] for name in sys.modules}})))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    return set(done.stdout.split())


@pytest.mark.parametrize(
    "statement",
    [
        "import learned_constraints, planners, problems",
        "from learned_constraints_cli.cli import build_parser; build_parser()",
        "from learned_constraints_cli.cli import build_parser; build_parser('plan').parse_args(['plan', 'hourglass'])",
        "from problems import get_problem; from planners import plan; get_problem('hourglass')",
        "from problems import get_problem; [c.kernels for c in get_problem('arm-plane').stage_constraints()]",
    ],
    ids=["packages", "cli-parser", "cli-plan-parser", "analytic-problem", "compiled-robot-constraint"],
)
def test_analytic_planning_and_the_cli_start_without_torch(statement):
    assert "torch" not in _modules_after(statement)


def test_the_models_load_on_first_use():
    assert "torch" in _modules_after("import learned_constraints as lc; lc.ECoMaNN")
    with pytest.raises(AttributeError, match="has no attribute 'Missing'"):
        import learned_constraints as lc

        lc.Missing  # noqa: B018
