"""Batched Gauss-Newton projection of points onto the zero set of a constraint h.

Used by the learned models (``model.project``), the analytic manifolds and the dataset
generators: one implementation, vectorised across points.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

ValueAndJacobian = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
"""Maps points (N, d) to (h (N, l), J (N, l, d))."""


def gauss_newton_step(values: np.ndarray, jacobians: np.ndarray, damping: float = 1e-12) -> np.ndarray:
    """Minimum-norm step ``J^T (J J^T + damping I)^-1 h`` for each point.

    Args:
        values: h at the points, shape (N, l).
        jacobians: J at the points, shape (N, l, d).
        damping: Tikhonov term relative to the largest entry of J J^T.

    Returns:
        Steps to subtract from the points, shape (N, d).
    """
    gram = jacobians @ np.swapaxes(jacobians, 1, 2)  # (N, l, l)
    scale = np.maximum(np.abs(gram).max(axis=(1, 2), keepdims=True), 1e-300)
    gram = gram + damping * scale * np.eye(gram.shape[1])
    with np.errstate(invalid="ignore", over="ignore"):  # J == 0 gives NaN steps; callers drop them
        weights = np.linalg.solve(gram, values[..., None])  # (N, l, 1)
        return (np.swapaxes(jacobians, 1, 2) @ weights)[..., 0]


def project_points(
    value_and_jacobian: ValueAndJacobian,
    X: np.ndarray,
    tol: float = 1e-5,
    max_iter: int = 200,
    max_halvings: int = 6,
) -> tuple[np.ndarray, np.ndarray]:
    """Project every point onto ``h = 0`` by Gauss-Newton steps with backtracking.

    A step is halved (up to ``max_halvings`` times) while it does not reduce ||h||; a point
    whose step cannot reduce ||h|| stops and is reported as not converged.

    Args:
        value_and_jacobian: The constraint, see :data:`ValueAndJacobian`.
        X: Start points, shape (N, d).
        tol: Success when ||h(x)|| <= tol.
        max_iter: Gauss-Newton iterations at most.

    Returns:
        ``(X_projected (N, d), converged (N,) bool)``.
    """
    X = np.array(X, dtype=np.float64)
    values, jacobians = value_and_jacobian(X)
    norms = np.linalg.norm(values, axis=1)
    converged = norms <= tol
    active = ~converged
    for _ in range(max_iter):
        if not active.any():
            break
        index = np.flatnonzero(active)
        step = gauss_newton_step(values[index], jacobians[index])
        step[~np.isfinite(step).all(axis=1)] = 0.0  # J == 0 (e.g. saturated tanh): the point is stuck
        step_size = np.ones(index.size)
        pending = np.ones(index.size, dtype=bool)
        for _ in range(max_halvings + 1):
            rows = index[pending]
            trial = X[rows] - step_size[pending, None] * step[pending]
            trial_values, trial_jacobians = value_and_jacobian(trial)
            trial_norms = np.linalg.norm(trial_values, axis=1)
            better = np.isfinite(trial_norms) & (trial_norms < norms[rows])
            accepted = rows[better]
            X[accepted] = trial[better]
            values[accepted] = trial_values[better]
            jacobians[accepted] = trial_jacobians[better]
            norms[accepted] = trial_norms[better]
            still = np.flatnonzero(pending)[~better]
            pending[:] = False
            pending[still] = True
            step_size[still] *= 0.5
            if not pending.any():
                break
        stuck = index[pending]
        active[stuck] = False
        converged = norms <= tol
        active &= ~converged
    return X, converged
