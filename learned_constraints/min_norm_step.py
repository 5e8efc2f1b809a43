"""The minimum-norm Gauss-Newton step at one point, in numba, for the per-state OMPL callbacks.

``step = J^T (J J^T + ridge I)^-1 h`` moves x onto h = 0 to first order by the shortest step, with
the ridge of :data:`learned_constraints.projection.RIDGE`. The compiled constraint kernels
(:mod:`learned_constraints.constraint.compiled_mlp`), learned and analytic, call it. Kept beside the batched numpy step
(:func:`learned_constraints.projection.gauss_newton_step`) because those callers run inside compiled
code, one point at a time, where numpy's batched solve cannot be called; the torch step
(:func:`learned_constraints.ecomann.losses.gauss_newton_steps`) is the differentiable one.

It is compiled with ``cache=True`` and take the ridge as an argument: numba freezes a
global into the compiled code, and its cache of this file would not notice a change of a constant
defined in another file. For the same reason :mod:`learned_constraints.constraint.compiled_mlp` keeps a digest of
this file's source in the kernels it generates.
"""

from __future__ import annotations

import numba
import numpy as np

_TINY = np.finfo(np.float64).tiny


@numba.njit(cache=True, inline="always")
def min_norm_step(values, jacobian, relative_ridge, step, gram, weights):
    """Write ``J^T (J J^T + relative_ridge ||J||_F^2 I)^-1 h`` into ``step``, by Cholesky.

    Args:
        values: h at the point, shape (l,).
        jacobian: J at the point, shape (l, d).
        relative_ridge: The ridge relative to ||J||_F^2, :data:`learned_constraints.projection.RIDGE`.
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
