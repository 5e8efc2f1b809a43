"""The base class of analytic manifolds: an OMPL constraint that also evaluates batches.

Each analytic manifold is an ``ompl.base.Constraint`` (``function(x, out)``, ``jacobian(x, out)``
for one state, written in numpy as OMPL's own Python demos do) and also the ground truth for arrays
of points: ``h(X)`` (N, d) -> (N, l) and ``jacobians(X)`` (N, d) -> (N, l, d). It is a
:class:`~learned_constraints.batched_constraint.BatchedConstraint`, as the planners want.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import ompl.base as ob

from learned_constraints.newton import project_points
from learned_constraints.validation import check_samples


class AnalyticManifold(ob.Constraint):
    """h(q) = 0 with h known in closed form.

    Args:
        ambient_dim: d, the ambient dimension.
        codim: l, the number of constraints.
        name: Short name used in reports and plots.
    """

    def __init__(self, ambient_dim: int, codim: int, name: str) -> None:
        super().__init__(int(ambient_dim), int(codim))
        self.ambient_dim = int(ambient_dim)
        self.codim = int(codim)
        self.name = name

    # Batched ground truth; subclasses implement both.
    def h(self, X: np.ndarray) -> np.ndarray:
        """X: shape (N, d) -> h, shape (N, l)."""
        raise NotImplementedError

    def jacobians(self, X: np.ndarray) -> np.ndarray:
        """X: shape (N, d) -> dh/dq, shape (N, l, d)."""
        raise NotImplementedError

    # OMPL's single-state interface, derived from the batched one unless a subclass is faster.
    def function(self, x: np.ndarray, out: np.ndarray) -> None:
        out[:] = self.h(x[None, :])[0]

    def jacobian(self, x: np.ndarray, out: np.ndarray) -> None:
        out[:, :] = self.jacobians(x[None, :])[0]

    def value_and_jacobian(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """X: (N, d) -> (h (N, l), J (N, l, d))."""
        return self.h(X), self.jacobians(X)

    def error(self, X: npt.ArrayLike) -> np.ndarray:
        """Constraint violation ||h(q)|| per point. X: (N, d) -> (N,)."""
        X = check_samples(X, ambient_dim=self.ambient_dim)
        return np.linalg.norm(self.h(X), axis=1)

    def project_points(
        self,
        X: npt.ArrayLike,
        tol: float = 1e-10,
        max_iter: int = 100,
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Batched Gauss-Newton projection, inside ``bounds`` (``(lower (d,), upper (d,))``) if given
        (see :func:`~learned_constraints.newton.batched.project_points`).
        X: (N, d) -> (X_projected (N, d), converged (N,))."""
        X = check_samples(X, ambient_dim=self.ambient_dim)
        return project_points(self.value_and_jacobian, X, tol=tol, max_iter=max_iter, bounds=bounds)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(d={self.ambient_dim}, l={self.codim})"
