"""Paraboloid z = a (x^2 + y^2) + c in R^3 (l = 1)."""

from __future__ import annotations

import numpy as np

from .base import AnalyticManifold


class Paraboloid(AnalyticManifold):
    """h(q) = a (x^2 + y^2) + c - z, the paper's ``ParaboloidFeature``.

    Args:
        curvature: a (negative opens downwards).
        offset: c, the height of the apex.
    """

    def __init__(self, curvature: float = 0.5, offset: float = 0.5) -> None:
        super().__init__(3, 1, "paraboloid")
        self.curvature = float(curvature)
        self.offset = float(offset)

    def function(self, x: np.ndarray, out: np.ndarray) -> None:
        out[0] = self.curvature * (x[0] * x[0] + x[1] * x[1]) + self.offset - x[2]

    def jacobian(self, x: np.ndarray, out: np.ndarray) -> None:
        out[0, 0] = 2.0 * self.curvature * x[0]
        out[0, 1] = 2.0 * self.curvature * x[1]
        out[0, 2] = -1.0

    def project(self, x: np.ndarray) -> bool:
        """OMPL's projection in one callback: its Newton iteration (minimum-norm steps ``x -= J^+ h``,
        its tolerance and iteration limit) in scalar Python."""
        a, c = self.curvature, self.offset
        px, py, pz = x.tolist()
        tolerance = self.getTolerance()
        for _ in range(self.getMaxIterations()):
            value = a * (px * px + py * py) + c - pz
            if abs(value) <= tolerance:
                x[:] = (px, py, pz)
                return True
            gx, gy = 2.0 * a * px, 2.0 * a * py
            scale = value / (gx * gx + gy * gy + 1.0)
            px, py, pz = px - scale * gx, py - scale * gy, pz + scale
        x[:] = (px, py, pz)
        return abs(a * (px * px + py * py) + c - pz) <= tolerance

    def h(self, X: np.ndarray) -> np.ndarray:
        return (self.curvature * (X[:, 0] ** 2 + X[:, 1] ** 2) + self.offset - X[:, 2])[:, None]

    def jacobians(self, X: np.ndarray) -> np.ndarray:
        J = np.empty((len(X), 1, 3))
        J[:, 0, 0] = 2.0 * self.curvature * X[:, 0]
        J[:, 0, 1] = 2.0 * self.curvature * X[:, 1]
        J[:, 0, 2] = -1.0
        return J
