"""ECoMaNN's training budget on a benchmark's command line: ``--epochs``, ``--mining-rounds`` and
``--refinement-iterations`` replace its defaults for a small, quick run (a test of ``--write``)."""

from __future__ import annotations

import argparse

BUDGET_OPTIONS = ("epochs", "mining_rounds", "refinement_iterations")
"""ECoMaNN settings the command line may replace; the others stay the defaults."""


def add_budget_arguments(parser: argparse.ArgumentParser) -> None:
    """One integer flag per :data:`BUDGET_OPTIONS` entry, ``None`` (ECoMaNN's default) unless given."""
    for option in BUDGET_OPTIONS:
        flag = "--" + option.replace("_", "-")
        parser.add_argument(flag, type=int, default=None, help=f"ECoMaNN's {option} (default: its default)")


def chosen_budget(args: argparse.Namespace) -> dict[str, int]:
    """The budget options given on the command line, as ECoMaNN keyword arguments."""
    return {option: getattr(args, option) for option in BUDGET_OPTIONS if getattr(args, option) is not None}


def budget_flags(budget: dict[str, int]) -> list[str]:
    """``budget`` as the flags that gave it, e.g. ``["--epochs 1"]``."""
    return [f"--{option.replace('_', '-')} {value}" for option, value in budget.items()]


def budget_phrase(budget: dict[str, int]) -> str:
    """``" except epochs 1, mining_rounds 0"`` for the results page, ``""`` for the defaults."""
    changed = ", ".join(f"{option} {value}" for option, value in budget.items())
    return f" except {changed}" if changed else ""
