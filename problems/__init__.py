"""Analytic manifolds, robots and scenes, datasets, and planning problem definitions."""

from .analytic import AffineSubspace, AnalyticManifold, Intersection, Paraboloid, Plane, Sphere, UnitCircle3D
from .problem import Problem
from .registry import get_problem, problem_names, register_problem

__all__ = [
    "AffineSubspace",
    "AnalyticManifold",
    "Intersection",
    "Paraboloid",
    "Plane",
    "Problem",
    "Sphere",
    "UnitCircle3D",
    "get_problem",
    "problem_names",
    "register_problem",
]
