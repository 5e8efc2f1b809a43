"""Named planning problems: ``get_problem("hourglass")`` builds a fresh :class:`Problem`."""

from __future__ import annotations

from collections.abc import Callable

from learned_constraints.exceptions import unknown_name_error

from .problem import Problem

_PROBLEMS: dict[str, Callable[[], Problem]] = {}


def register_problem(name: str):
    """Decorator for a zero-argument function that builds the problem called ``name``."""

    def decorator(build: Callable[[], Problem]) -> Callable[[], Problem]:
        _PROBLEMS[name] = build
        return build

    return decorator


def _load_builtin_problems() -> None:
    # Importing the modules registers their problems.
    from . import hourglass  # noqa: F401
    from . import arm_plane, cup_carry, handover  # noqa: F401


def problem_names() -> list[str]:
    """Every registered problem name."""
    _load_builtin_problems()
    return sorted(_PROBLEMS)


def get_problem(name: str) -> Problem:
    """Build the problem called ``name``.

    Raises:
        UnknownName: No such problem; the message lists the available ones.
    """
    _load_builtin_problems()
    if name not in _PROBLEMS:
        raise unknown_name_error("problem", name, _PROBLEMS)
    return _PROBLEMS[name]()
