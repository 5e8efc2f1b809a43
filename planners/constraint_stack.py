"""Several constraints as one: their rows stacked (OMPL's ConstraintIntersection, which the Python
bindings cannot build).

The members may be any ``ompl.base.Constraint``: analytic, learned, or plain ones with only
``function`` and ``jacobian`` (wrapped by :func:`~learned_constraints.batched_constraint.as_batched_constraint`);
each writes into its slice of ``out``. The stack is a
:class:`~learned_constraints.batched_constraint.BatchedConstraint`: batched evaluation uses the
members' ``value_and_jacobian(X)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import ompl.base as ob

from learned_constraints.batched_constraint import as_batched_constraint
from learned_constraints.exceptions import DimensionMismatch, InvalidOption
from learned_constraints.newton import project_points


class StackedConstraint(ob.Constraint):
    """h(q) = [h_1(q); ...; h_m(q)], shape (l_1 + ... + l_m,).

    Args:
        members: ``ob.Constraint`` objects sharing the ambient dimension d.

    Raises:
        InvalidOption: No members, or a member that is not an ``ob.Constraint``.
        DimensionMismatch: The members' d differ.
    """

    def __init__(self, members: Sequence[ob.Constraint]) -> None:
        if not members:
            raise InvalidOption("StackedConstraint needs at least one member constraint.")
        members = [as_batched_constraint(m, f"Member {i} of the stack") for i, m in enumerate(members)]
        dims = {int(m.getAmbientDimension()) for m in members}
        if len(dims) != 1:
            raise DimensionMismatch(f"Stacked constraints must share the ambient dimension; got {sorted(dims)}.")
        self.members = list(members)
        codims = [int(m.getCoDimension()) for m in members]
        self.ambient_dim = dims.pop()
        self.codim = sum(codims)
        super().__init__(self.ambient_dim, self.codim)
        bounds = np.cumsum([0, *codims])
        self._slices = [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:])]

    def function(self, x: np.ndarray, out: np.ndarray) -> None:
        for member, rows in zip(self.members, self._slices):
            member.function(x, out[rows])

    def jacobian(self, x: np.ndarray, out: np.ndarray) -> None:
        for member, rows in zip(self.members, self._slices):
            member.jacobian(x, out[rows])

    def value_and_jacobian(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """X: (N, d) -> (h (N, l), J (N, l, d))."""
        parts = [member.value_and_jacobian(X) for member in self.members]
        return np.concatenate([p[0] for p in parts], axis=1), np.concatenate([p[1] for p in parts], axis=1)

    def project(self, x) -> bool:
        """Newton onto the intersection in place (x: shape (d,), float64, writable) by the project's
        one Newton projection (:func:`~learned_constraints.newton.batched.project_points`), with
        OMPL's tolerance and iteration limit; whether it converged. An OMPL state is first mapped
        to its array by OMPL, which calls back."""
        if not isinstance(x, np.ndarray):
            return bool(ob.Constraint.project(self, x))
        landed, converged = project_points(
            self.value_and_jacobian, x[None], tol=self.getTolerance(), max_iter=self.getMaxIterations()
        )
        x[:] = landed[0]
        return bool(converged[0])

    def project_points(
        self,
        X: np.ndarray,
        tol: float = 1e-8,
        max_iter: int = 100,
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Batched projection onto the intersection, kept inside ``bounds`` (``(lower (d,), upper (d,))``)
        if given (see :func:`~learned_constraints.newton.batched.project_points`).
        X: (N, d) -> (X_projected (N, d), converged (N,))."""
        return project_points(self.value_and_jacobian, X, tol=tol, max_iter=max_iter, bounds=bounds)
