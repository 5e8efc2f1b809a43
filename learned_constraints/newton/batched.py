"""The Newton projection of :mod:`learned_constraints.newton.rule` in numpy, batched over points.

Used by the learned models (``model.project``), the analytic manifolds, the planners' batched
projections, the dataset generators and the autograd OMPL callbacks; vectorised across points.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..exceptions import InvalidOption
from .rule import MAX_HALVINGS, RIDGE

ValueAndJacobian = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
"""Maps points (N, d) to (h (N, l), J (N, l, d))."""

_TINY = np.finfo(np.float64).tiny


def gauss_newton_step(values: np.ndarray, jacobians: np.ndarray) -> np.ndarray:
    """Minimum-norm step ``J^T (J J^T + RIDGE ||J||_F^2 I)^-1 h`` for each point (:data:`.rule.RIDGE`).

    numpy, batched over points: the step of :func:`project_points`. The numba step of one point
    (:func:`~learned_constraints.newton.point.min_norm_step`) is faster per call, but the analytic
    planners' batched projections would pay more for numba's import and first call than they save
    (``python -m benchmarks.gauss_newton_step``).

    Args:
        values: h at the points, shape (N, l).
        jacobians: J at the points, shape (N, l, d).

    Returns:
        Steps to subtract from the points, shape (N, d); NaN rows where there is none (J = 0, as
        ``min_norm_step``, or a step that is not finite).
    """
    gram = jacobians @ np.swapaxes(jacobians, 1, 2)  # (N, l, l)
    trace = np.einsum("nij,nij->n", jacobians, jacobians)
    gram = gram + RIDGE * np.maximum(trace, _TINY)[:, None, None] * np.eye(gram.shape[1])
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        weights = np.linalg.solve(gram, values[..., None])  # (N, l, 1)
        steps = (np.swapaxes(jacobians, 1, 2) @ weights)[..., 0]
    steps[~((trace > _TINY) & np.isfinite(steps).all(axis=1))] = np.nan
    return steps


def project_points(
    value_and_jacobian: ValueAndJacobian,
    X: np.ndarray,
    tol: float = 1e-5,
    max_iter: int = 200,
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Project every point onto ``h = 0`` by the Newton rule of :mod:`learned_constraints.newton.rule`.

    Minimum-norm Gauss-Newton steps, each halved (up to :data:`.rule.MAX_HALVINGS` times) while it
    does not reduce ||h||; a point whose step cannot reduce ||h|| stops and is reported as not
    converged. Only finite trial points are evaluated.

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
    squared_tolerance = tol * tol
    values, jacobians = value_and_jacobian(X)
    squared_norms = _squared_norms(values)
    active = ~(squared_norms <= squared_tolerance)  # NaN: not converged, and no step either
    active &= np.isfinite(squared_norms)
    for _ in range(max_iter):
        if not active.any():
            break
        index = np.flatnonzero(active)
        if bounds is None:
            step = gauss_newton_step(values[index], jacobians[index])
        else:
            step = _step_within(values[index], jacobians[index], X[index], lower, upper)
        has_step = np.isfinite(step).all(axis=1)
        active[index[~has_step]] = False
        index, step = index[has_step], step[has_step]
        step_size = np.ones(index.size)
        pending = np.ones(index.size, dtype=bool)
        for _ in range(MAX_HALVINGS + 1):
            trying = np.flatnonzero(pending)
            with np.errstate(over="ignore", invalid="ignore"):
                trial = X[index[trying]] - step_size[trying, None] * step[trying]
            if bounds is not None:
                trial = np.clip(trial, lower, upper)
            finite = np.isfinite(trial).all(axis=1)
            trying, trial = trying[finite], trial[finite]
            if trying.size:
                trial_values, trial_jacobians = value_and_jacobian(trial)
                trial_squared_norms = _squared_norms(trial_values)
                better = trial_squared_norms < squared_norms[index[trying]]  # False for NaN
                rows = index[trying[better]]
                X[rows] = trial[better]
                values[rows] = trial_values[better]
                jacobians[rows] = trial_jacobians[better]
                squared_norms[rows] = trial_squared_norms[better]
                pending[trying[better]] = False
            step_size *= 0.5
            if not pending.any():
                break
        active[index[pending]] = False  # no halving reduced ||h||: stop where it is
        active &= ~(squared_norms <= squared_tolerance)
    return X, squared_norms <= squared_tolerance


def _squared_norms(values: np.ndarray) -> np.ndarray:
    """||h||^2 per row, shape (N,), summed in the order of the numba and C++ loops."""
    squared = values * values
    total = squared[:, 0].copy()
    for r in range(1, values.shape[1]):
        total += squared[:, r]
    return total


def _step_within(
    values: np.ndarray, jacobians: np.ndarray, X: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> np.ndarray:
    """The minimum-norm step over the coordinates that may move: those on a bound whose step
    would leave the box are held, until no held coordinate is left to add (at most d rounds).

    Args:
        values: h, shape (N, l). jacobians: J, shape (N, l, d). X: the points, shape (N, d),
        inside ``[lower, upper]`` (each (d,)).

    Returns:
        Steps to subtract from the points, shape (N, d); 0 in the held coordinates, NaN rows where
        there is no step.
    """
    at_lower, at_upper = X <= lower, X >= upper
    held = np.zeros(X.shape, dtype=bool)
    step = gauss_newton_step(values, jacobians)
    for _ in range(X.shape[1]):
        with np.errstate(invalid="ignore"):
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
