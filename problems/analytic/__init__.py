"""Analytic manifolds: OMPL constraints with exact Jacobians and batched ground truth."""

from .base import AnalyticManifold
from .intersection import Intersection, UnitCircle3D
from .paraboloid import Paraboloid
from .plane import AffineSubspace, Plane
from .sphere import Sphere

__all__ = ["AnalyticManifold", "AffineSubspace", "Intersection", "UnitCircle3D", "Paraboloid", "Plane", "Sphere"]
