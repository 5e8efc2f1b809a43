"""The intersection of analytic manifolds: their h stacked (l = sum of the members' l)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from learned_constraints.exceptions import DimensionMismatch

from .base import AnalyticManifold
from .plane import Plane
from .sphere import Sphere


class Intersection(AnalyticManifold):
    """h(q) = [h_1(q); h_2(q); ...]; e.g. sphere and plane give a circle (l = 2).

    Args:
        members: Manifolds of the same ambient dimension.
        name: Report name.
    """

    def __init__(self, members: Sequence[AnalyticManifold], name: str = "intersection") -> None:
        dims = {m.ambient_dim for m in members}
        if len(dims) != 1:
            raise DimensionMismatch(f"Intersected manifolds must share d; got {sorted(dims)}.")
        super().__init__(dims.pop(), sum(m.codim for m in members), name)
        self.members = list(members)

    def h(self, X: np.ndarray) -> np.ndarray:
        return np.concatenate([m.h(X) for m in self.members], axis=1)

    def jacobians(self, X: np.ndarray) -> np.ndarray:
        return np.concatenate([m.jacobians(X) for m in self.members], axis=1)


def UnitCircle3D() -> Intersection:
    """The unit circle x^2 + y^2 = 1 in the plane z = 0 of R^3 (l = 2), the paper's 'circle'."""
    return Intersection([Sphere((0.0, 0.0, 0.0), 1.0), Plane((0.0, 0.0, 1.0), 0.0)], name="circle")
