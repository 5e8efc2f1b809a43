"""Sphere ||q - c|| = r in R^d (l = 1)."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from learned_constraints.exceptions import InvalidOption

from .base import AnalyticManifold


class Sphere(AnalyticManifold):
    """h(q) = ||q - center|| - radius, a signed distance (exact Jacobian, unit norm).

    Args:
        center: Centre, shape (d,).
        radius: Radius (> 0).
    """

    def __init__(self, center: npt.ArrayLike = (0.0, 0.0, 0.0), radius: float = 1.0) -> None:
        center = np.asarray(center, dtype=np.float64)
        if center.ndim != 1 or not np.isfinite(center).all():
            raise InvalidOption(f"Sphere center must be a finite vector, got {center!r}.")
        if not radius > 0:
            raise InvalidOption(f"Sphere radius must be > 0, got {radius}.")
        super().__init__(center.size, 1, "sphere")
        self.center = center
        self.radius = float(radius)
        self._center = center.tolist()

    # OMPL's callbacks, once per state (about 10^5 times a solve): Python floats, not numpy calls,
    # whose per-call overhead on d = 3 would outweigh the arithmetic.
    def function(self, x: np.ndarray, out: np.ndarray) -> None:
        out[0] = math.dist(x.tolist(), self._center) - self.radius

    def jacobian(self, x: np.ndarray, out: np.ndarray) -> None:
        offset = [a - b for a, b in zip(x.tolist(), self._center)]
        norm = math.hypot(*offset)
        if norm < 1e-12:  # the centre: every direction is a normal; pick the first axis.
            out[:, :] = 0.0
            out[0, 0] = 1.0
        else:
            out[0, :] = [component / norm for component in offset]

    def project(self, x: np.ndarray) -> bool:
        """OMPL's projection in one callback: the radial projection, which is where OMPL's Newton
        iteration on this h lands in one step (at the centre: along the first axis, like ``jacobian``)."""
        offset = [a - b for a, b in zip(x.tolist(), self._center)]
        norm = math.hypot(*offset)
        if norm < 1e-12:
            x[:] = self._center
            x[0] += self.radius
            return True
        scale = self.radius / norm
        x[:] = [b + scale * component for b, component in zip(self._center, offset)]
        return True

    def h(self, X: np.ndarray) -> np.ndarray:
        return (np.linalg.norm(X - self.center, axis=1) - self.radius)[:, None]

    def jacobians(self, X: np.ndarray) -> np.ndarray:
        offset = X - self.center
        norm = np.linalg.norm(offset, axis=1, keepdims=True)
        degenerate = norm[:, 0] < 1e-12
        offset[degenerate] = np.eye(self.ambient_dim)[0]
        norm[degenerate] = 1.0
        return (offset / norm)[:, None, :]
