"""Inequality constraints g(q) <= 0 as ground truth: their ``h`` is the violation, zero inside.

The Nav and Tilt datasets sample a full-dimensional region rather than a manifold. Their ground
truth has the interface of an analytic manifold's (``h(X)`` (N, d) -> (N, l), ``jacobians``,
``error``), with ``h = max(0, g)``: zero on every admissible point, the amount of violation outside.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from learned_constraints.validation import check_samples

from .analytic.sphere import Sphere


class Inequality:
    """Base class: l scalar inequalities g(q) <= 0 in R^d; subclasses implement ``g`` and ``g_jacobians``.

    Args:
        ambient_dim: d, the ambient dimension.
        codim: l, the number of scalar inequalities (the admissible set is d-dimensional).
        name: Short name used in reports.
    """

    kind = "inequality"

    def __init__(self, ambient_dim: int, codim: int, name: str) -> None:
        self.ambient_dim = int(ambient_dim)
        self.codim = int(codim)
        self.name = name

    def g(self, X: np.ndarray) -> np.ndarray:
        """X: shape (N, d) -> g, shape (N, l); admissible where every entry is <= 0."""
        raise NotImplementedError

    def g_jacobians(self, X: np.ndarray) -> np.ndarray:
        """X: shape (N, d) -> dg/dq, shape (N, l, d)."""
        raise NotImplementedError

    def h(self, X: npt.ArrayLike) -> np.ndarray:
        """Violation max(0, g). X: shape (N, d) -> (N, l); zero on admissible points."""
        X = check_samples(X, ambient_dim=self.ambient_dim)
        return np.maximum(self.g(X), 0.0)

    def jacobians(self, X: npt.ArrayLike) -> np.ndarray:
        """d(violation)/dq, shape (N, l, d); zero inside (a subgradient on the boundary)."""
        X = check_samples(X, ambient_dim=self.ambient_dim)
        outside = (self.g(X) > 0.0)[..., None]
        return np.where(outside, self.g_jacobians(X), 0.0)

    def error(self, X: npt.ArrayLike) -> np.ndarray:
        """Norm of the violation per point. X: (N, d) -> (N,)."""
        return np.linalg.norm(self.h(X), axis=1)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(d={self.ambient_dim}, l={self.codim})"


class WithinBall(Inequality):
    """||q - center|| <= radius (the Nav dataset: a 2-D point near a reference point).

    Args:
        center: Reference point, shape (d,).
        radius: Largest admissible distance (> 0).
    """

    def __init__(self, center: npt.ArrayLike = (0.0, 0.0), radius: float = 1.0) -> None:
        self.boundary = Sphere(center, radius)  # checks center and radius
        super().__init__(self.boundary.ambient_dim, 1, "within-ball")
        self.center = self.boundary.center
        self.radius = self.boundary.radius

    def g(self, X: np.ndarray) -> np.ndarray:
        return self.boundary.h(X)

    def g_jacobians(self, X: np.ndarray) -> np.ndarray:
        offset = X - self.center
        norm = np.maximum(np.linalg.norm(offset, axis=1, keepdims=True), 1e-300)
        return (offset / norm)[:, None, :]
