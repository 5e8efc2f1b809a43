"""The Newton projection of :mod:`learned_constraints.newton.rule` at one point, in numba.

For the per-state OMPL callbacks: the compiled constraint kernels
(:mod:`learned_constraints.constraint.compiled_mlp`), learned and analytic, run
:func:`project_point` with their own jitted ``evaluate`` and the model's packed arrays
(:mod:`learned_constraints.constraint.packed_arrays`). The batched numpy version of the same
rule is :func:`learned_constraints.newton.batched.project_points`; numpy's batched solve cannot be
called inside compiled code, one point at a time. The torch step
(:func:`learned_constraints.ecomann.losses.gauss_newton_steps`) is the differentiable one.

Both functions are compiled with ``cache=True`` and take the rule's constants as arguments: numba
freezes a global into the compiled code, and its cache of this file would not notice a change of a
constant defined in another file. For the same reason
:mod:`learned_constraints.constraint.compiled_mlp` keeps a digest of this file's source in the
kernels it generates, and writes the constants into them.
"""

from __future__ import annotations

import numba
import numpy as np

_TINY = np.finfo(np.float64).tiny


@numba.njit(cache=True, inline="always")
def project_point(evaluate, floats, ints, x, h, J, tolerance, max_iterations, max_halvings, relative_ridge):
    """Project x onto h = 0 in place by the rule of :mod:`learned_constraints.newton.rule`.

    Args:
        evaluate: A jitted ``evaluate(x (d,), h_out (l,), J_out (l, d), floats, ints)`` writing h
            and dh/dx at x for the model in ``floats`` and ``ints``.
        floats: The model's float64 array, passed on to ``evaluate``.
        ints: The model's int64 array, passed on to ``evaluate``.
        x: The start, shape (d,), finite; overwritten with where the projection stops.
        h: h at x, shape (l,); overwritten with h at the landing point.
        J: J at x, shape (l, d); overwritten with J at the landing point.
        tolerance: Converged when ||h|| <= tolerance.
        max_iterations: Newton iterations at most.
        max_halvings: :data:`~learned_constraints.newton.rule.MAX_HALVINGS`.
        relative_ridge: :data:`~learned_constraints.newton.rule.RIDGE`.

    Returns:
        Whether ||h|| <= tolerance at the landing point.
    """
    l, d = J.shape
    squared_tolerance = tolerance * tolerance
    norm = 0.0
    for r in range(l):
        norm += h[r] * h[r]
    step = np.empty(d)
    previous_x, previous_h, previous_J = np.empty(d), np.empty(l), np.empty((l, d))
    gram, weights = np.empty((l, l)), np.empty(l)
    iteration = 0
    while norm > squared_tolerance and iteration < max_iterations:
        iteration += 1
        if not min_norm_step(h, J, relative_ridge, step, gram, weights):
            break
        _copy_point(x, h, J, previous_x, previous_h, previous_J)
        step_size = 1.0
        accepted = False
        for _ in range(max_halvings + 1):
            finite = True
            for j in range(d):
                x[j] = previous_x[j] - step_size * step[j]
                finite = finite and np.isfinite(x[j])
            if finite:
                evaluate(x, h, J, floats, ints)
                trial_norm = 0.0
                for r in range(l):
                    trial_norm += h[r] * h[r]
                if trial_norm < norm:  # False for NaN
                    accepted = True
                    break
            step_size *= 0.5
        if not accepted:  # no step reduces ||h||: stop at the last point, h and J consistent
            _copy_point(previous_x, previous_h, previous_J, x, h, J)
            break
        norm = trial_norm
    return norm <= squared_tolerance


@numba.njit(cache=True)
def _copy_point(from_x, from_h, from_J, to_x, to_h, to_J):
    # Element loops, not slice assignments: numba compiles a slice assignment's broadcasting for
    # seconds, a loop in no time.
    l, d = from_J.shape
    for j in range(d):
        to_x[j] = from_x[j]
    for r in range(l):
        to_h[r] = from_h[r]
        for j in range(d):
            to_J[r, j] = from_J[r, j]


@numba.njit(cache=True, inline="always")
def min_norm_step(values, jacobian, relative_ridge, step, gram, weights):
    """Write ``J^T (J J^T + relative_ridge ||J||_F^2 I)^-1 h`` into ``step``, by Cholesky.

    Args:
        values: h at the point, shape (l,).
        jacobian: J at the point, shape (l, d).
        relative_ridge: The ridge relative to ||J||_F^2, :data:`~learned_constraints.newton.rule.RIDGE`.
        step: Output, shape (d,): the step to subtract from x.
        gram: Scratch, shape (l, l).
        weights: Scratch, shape (l,).

    Returns:
        ``False`` (``step`` not written) where J = 0 or the damped Gram matrix is not positive
        definite in floating point, ``True`` otherwise.
    """
    l, d = jacobian.shape
    trace = 0.0
    for r in range(l):
        for c in range(r + 1):
            s = 0.0
            for j in range(d):
                s += jacobian[r, j] * jacobian[c, j]
            gram[r, c] = s
        trace += gram[r, r]
    if not trace > _TINY:
        return False
    for r in range(l):
        gram[r, r] += relative_ridge * trace
    for c in range(l):  # Cholesky, lower triangle in place
        s = gram[c, c]
        for k in range(c):
            s -= gram[c, k] * gram[c, k]
        if not s > 0.0:
            return False
        pivot = np.sqrt(s)
        gram[c, c] = pivot
        for r in range(c + 1, l):
            t = gram[r, c]
            for k in range(c):
                t -= gram[r, k] * gram[c, k]
            gram[r, c] = t / pivot
    for r in range(l):  # forward substitution L y = h
        s = values[r]
        for k in range(r):
            s -= gram[r, k] * weights[k]
        weights[r] = s / gram[r, r]
    for r in range(l - 1, -1, -1):  # back substitution L^T w = y
        s = weights[r]
        for k in range(r + 1, l):
            s -= gram[k, r] * weights[k]
        weights[r] = s / gram[r, r]
    for j in range(d):
        s = 0.0
        for r in range(l):
            s += jacobian[r, j] * weights[r]
        step[j] = s
    return True
