"""Analytic manifolds, robots and scenes, datasets, and planning problem definitions."""

from importlib import import_module
from typing import TYPE_CHECKING

from .analytic import AffineSubspace, AnalyticManifold, Intersection, Paraboloid, Plane, Sphere, UnitCircle3D
from .problem import Problem
from .registry import get_problem, problem_names, register_problem

_DEFERRED_NAMES = {"load_task": "task_file", "UserRobot": "user_robot", "Attachment": "user_robot"}
"""Names imported on first use (PEP 562): task files load learned models (numba), which the
built-in analytic problems do not need at start-up."""

if TYPE_CHECKING:
    from .task_file import load_task
    from .user_robot import Attachment, UserRobot


def __getattr__(name: str):
    if name in _DEFERRED_NAMES:
        value = getattr(import_module(f".{_DEFERRED_NAMES[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "AffineSubspace",
    "AnalyticManifold",
    "Attachment",
    "Intersection",
    "Paraboloid",
    "Plane",
    "Problem",
    "Sphere",
    "UnitCircle3D",
    "UserRobot",
    "get_problem",
    "load_task",
    "problem_names",
    "register_problem",
]
