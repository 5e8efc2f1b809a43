"""Named planning problems: ``get_problem("hourglass")`` builds a fresh :class:`~problems.problem.Problem`.

The built-in problems are listed here by the module and function that build them, and a module is
imported only when one of its problems is asked for (the robot problems import numba kernels,
which the analytic hourglass does not need). The problem modules do not import this one.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module

from learned_constraints.exceptions import InvalidOption, unknown_name_error

from .problem import Problem

BUILTIN_PROBLEMS: dict[str, tuple[str, str]] = {
    "hourglass": ("problems.hourglass", "hourglass"),
    "hourglass-obstacles": ("problems.hourglass", "hourglass_with_obstacles"),
    "arm-plane": ("problems.arm_plane", "arm_plane"),
    "cup-carry": ("problems.cup_carry", "cup_carry"),
    "handover": ("problems.handover", "handover"),
}
"""Problem name -> (module, zero-argument function that builds it)."""

_USER_PROBLEMS: dict[str, Callable[[], Problem]] = {}


def register_problem(name: str):
    """Decorator for a zero-argument function that builds a problem of your own called ``name``.

    Raises:
        InvalidOption: ``name`` is already a built-in problem.
    """
    if name in BUILTIN_PROBLEMS:
        raise InvalidOption(f"'{name}' is a built-in problem; register yours under another name.")

    def decorator(build: Callable[[], Problem]) -> Callable[[], Problem]:
        _USER_PROBLEMS[name] = build
        return build

    return decorator


def problem_names() -> list[str]:
    """Every problem name, built-in and registered."""
    return sorted({*BUILTIN_PROBLEMS, *_USER_PROBLEMS})


def get_problem(name: str) -> Problem:
    """Build the problem called ``name``.

    Raises:
        UnknownName: No such problem; the message lists the available ones.
    """
    if name in _USER_PROBLEMS:
        return _USER_PROBLEMS[name]()
    if name not in BUILTIN_PROBLEMS:
        raise unknown_name_error("problem", name, problem_names())
    module_name, function_name = BUILTIN_PROBLEMS[name]
    return getattr(import_module(module_name), function_name)()
