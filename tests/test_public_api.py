"""Every name a package lists in ``__all__`` can be imported from it."""

import importlib

import pytest


@pytest.mark.parametrize("package", ["learned_constraints", "planners", "problems", "problems.analytic"])
def test_all_names_import(package):
    module = importlib.import_module(package)
    assert module.__all__, f"{package} exports nothing"
    for name in module.__all__:
        assert getattr(module, name) is not None, f"{package}.{name}"


def test_console_entry_point_runs_help(capsys):
    from learned_constraints.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    assert "plan" in capsys.readouterr().out
