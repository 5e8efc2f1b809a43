"""Batched Gauss-Newton projection of points onto the zero set of a constraint h.

Used by the learned models (``model.project``), the analytic manifolds and the dataset
generators: one implementation, vectorised across points.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .exceptions import InvalidOption

ValueAndJacobian = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
"""Maps points (N, d) to (h (N, l), J (N, l, d))."""

RIDGE = 1e-12
"""The ridge of every minimum-norm step ``J^T (J J^T + ridge I)^-1 h``, relative to the squared
Frobenius norm of J: ``ridge = RIDGE ||J||_F^2 = RIDGE trace(J J^T)`` in float64. The numpy step
(:func:`gauss_newton_step`), the numba one (:func:`~learned_constraints.min_norm_step.min_norm_step`),
the torch one (:func:`~learned_constraints.ecomann.losses.gauss_newton_steps`) and the C++ export all
use it, so that J J^T stays invertible where the rows of J are (nearly) dependent. Defined here, in a
module without numba, so that the numpy-only users of this module do not import numba."""

FLOAT32_RIDGE = 1e-5
""":data:`RIDGE` for float32 (the torch training): float32 rounds J J^T to about 1e-7 of its scale,
which a ridge of ``RIDGE`` would not change."""


def gauss_newton_step(values: np.ndarray, jacobians: np.ndarray) -> np.ndarray:
    """Minimum-norm step ``J^T (J J^T + RIDGE ||J||_F^2 I)^-1 h`` for each point (:data:`RIDGE`).

    numpy, batched over points. Kept beside the numba step (a loop over it is faster per call) because
    the analytic planners' batched projections would pay more for numba's import and first call than
    they save (``python -m benchmarks.gauss_newton_step``).

    Args:
        values: h at the points, shape (N, l).
        jacobians: J at the points, shape (N, l, d).

    Returns:
        Steps to subtract from the points, shape (N, d).
    """
    gram = jacobians @ np.swapaxes(jacobians, 1, 2)  # (N, l, l)
    scale = np.maximum(np.einsum("nij,nij->n", jacobians, jacobians), 1e-300)[:, None, None]
    gram = gram + RIDGE * scale * np.eye(gram.shape[1])
    with np.errstate(invalid="ignore", over="ignore"):  # J == 0 gives NaN steps; callers drop them
        weights = np.linalg.solve(gram, values[..., None])  # (N, l, 1)
        return (np.swapaxes(jacobians, 1, 2) @ weights)[..., 0]


def project_points(
    value_and_jacobian: ValueAndJacobian,
    X: np.ndarray,
    tol: float = 1e-5,
    max_iter: int = 200,
    max_halvings: int = 6,
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Project every point onto ``h = 0`` by Gauss-Newton steps with backtracking.

    A step is halved (up to ``max_halvings`` times) while it does not reduce ||h||; a point
    whose step cannot reduce ||h|| stops and is reported as not converged.

    With ``bounds`` the projection stays in the box: start points are clipped into it, a
    coordinate that sits on a bound and whose step would leave the box is held there (its
    Jacobian column is dropped and the step recomputed, an active set), and every trial point is
    clipped. The result is then a zero of h inside the box, not the nearest zero.

    Args:
        value_and_jacobian: The constraint, see :data:`ValueAndJacobian`.
        X: Start points, shape (N, d).
        tol: Success when ||h(x)|| <= tol.
        max_iter: Gauss-Newton iterations at most.
        bounds: ``(lower (d,), upper (d,))`` with lower <= upper, or ``None`` for no box.

    Returns:
        ``(X_projected (N, d), converged (N,) bool)``.
    """
    X = np.array(X, dtype=np.float64)
    if bounds is not None:
        lower, upper = bounds
        X = np.clip(X, lower, upper)
    values, jacobians = value_and_jacobian(X)
    norms = np.linalg.norm(values, axis=1)
    converged = norms <= tol
    active = ~converged
    for _ in range(max_iter):
        if not active.any():
            break
        index = np.flatnonzero(active)
        if bounds is None:
            step = gauss_newton_step(values[index], jacobians[index])
        else:
            step = _step_within(values[index], jacobians[index], X[index], lower, upper)
        step[~np.isfinite(step).all(axis=1)] = 0.0  # J == 0 (e.g. saturated tanh): the point is stuck
        step_size = np.ones(index.size)
        pending = np.ones(index.size, dtype=bool)
        for _ in range(max_halvings + 1):
            rows = index[pending]
            trial = X[rows] - step_size[pending, None] * step[pending]
            if bounds is not None:
                trial = np.clip(trial, lower, upper)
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


def _step_within(
    values: np.ndarray, jacobians: np.ndarray, X: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> np.ndarray:
    """The minimum-norm step over the coordinates that may move: those on a bound whose step
    would leave the box are held, until no held coordinate is left to add (at most d rounds).

    Args:
        values: h, shape (N, l). jacobians: J, shape (N, l, d). X: the points, shape (N, d),
        inside ``[lower, upper]`` (each (d,)).

    Returns:
        Steps to subtract from the points, shape (N, d); 0 in the held coordinates.
    """
    at_lower, at_upper = X <= lower, X >= upper
    held = np.zeros(X.shape, dtype=bool)
    step = gauss_newton_step(values, jacobians)
    for _ in range(X.shape[1]):
        leaving = ~held & ((at_lower & (step > 0)) | (at_upper & (step < 0)))  # X - step leaves the box
        rows = np.flatnonzero(leaving.any(axis=1))
        if not rows.size:
            break
        held[rows] |= leaving[rows]
        free = jacobians[rows] * ~held[rows, None, :]
        step[rows] = gauss_newton_step(values[rows], free)
    return step


def project_with_options(
    value_and_jacobian: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    X: np.ndarray,
    tol: float,
    max_iter: int,
    bounds: str | tuple | None,
    domain: tuple[np.ndarray, np.ndarray] | None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`project_points` behind a model's ``project(X, tol, max_iter, bounds)``: the options checked,
    ``bounds`` resolved (``"data"``: the model's ``domain``, ``None``: no box, or ``(lower, upper)``).

    Args:
        value_and_jacobian: h and J of the model. X: validated start points, shape (N, d).
        tol, max_iter, bounds: The model's ``project`` arguments.
        domain: The training data's box ``(lower (d,), upper (d,))``, or ``None``.

    Returns:
        ``(X_projected (N, d), converged (N,) bool)``.

    Raises:
        InvalidOption: ``tol`` not a finite number > 0, ``max_iter`` not an integer >= 0, or
            ``bounds`` not one of the above.
    """
    if not (np.isfinite(tol) and tol > 0):
        raise InvalidOption(f"tol must be a finite number > 0, got {tol!r}.")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 0:
        raise InvalidOption(f"max_iter must be an integer >= 0, got {max_iter!r}.")
    box = _resolve_box(bounds, domain, X.shape[1])
    return project_points(value_and_jacobian, X, tol=tol, max_iter=max_iter, bounds=box)


def _resolve_box(bounds, domain, ambient_dim: int) -> tuple[np.ndarray, np.ndarray] | None:
    if isinstance(bounds, str):
        if bounds != "data":
            raise InvalidOption(f"bounds must be 'data', None or (lower, upper), got {bounds!r}.")
        return domain
    if bounds is None:
        return None
    try:
        lower, upper = (np.asarray(side, dtype=np.float64) for side in bounds)
    except (TypeError, ValueError):
        raise InvalidOption(f"bounds must be 'data', None or (lower, upper), got {bounds!r}.") from None
    if lower.shape != (ambient_dim,) or upper.shape != (ambient_dim,):
        raise InvalidOption(
            f"bounds must be two arrays of shape ({ambient_dim},), got shapes {lower.shape} and {upper.shape}."
        )
    if np.isnan(lower).any() or np.isnan(upper).any() or (lower > upper).any():
        raise InvalidOption("bounds must hold no NaN and have lower <= upper in every coordinate.")
    return lower, upper
