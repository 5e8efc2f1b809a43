"""The one Newton projection rule onto h(x) = 0, and its constants.

Every projection of a point onto a constraint in this project follows it: the models' ``project``,
the analytic manifolds' and the planners' batched projections, the dataset generators, and the
OMPL callbacks of :class:`~learned_constraints.constraint.learned_constraint.LearnedConstraint` and
of the robot constraints.
From a start x (clipped into the box, when the batched version is given one), with h and J at x:

1. While ``||h(x)||^2 > tol^2`` and fewer than ``max_iter`` iterations were made:

   a. the minimum-norm Gauss-Newton step ``s = J^T (J J^T + RIDGE ||J||_F^2 I)^-1 h``; where J = 0
      there is none and the projection stops;
   b. the trial points ``x - 2^-k s`` for k = 0, 1, ..., :data:`MAX_HALVINGS` (each clipped into the
      box, if any), in turn: the first that is finite, with h finite there and ``||h||^2`` strictly
      below the current one, becomes x; when none does, the projection stops at x.

2. Converged iff ``||h(x)||^2 <= tol^2``.

Where full steps reduce ||h|| (near the manifold) this is OMPL's own Newton iteration; far from
the data, where a learned h flattens out and full steps overshoot by orders of magnitude, the
halvings make it converge or give up instead of diverging. There is no limit on the step's length.

Two implementations, held equal by ``tests/learned_constraints/test_newton.py``:
:func:`~learned_constraints.newton.batched.project_points` (numpy, batched over points, for any
Python ``value_and_jacobian``) and :func:`~learned_constraints.newton.point.project_point` (numba,
one point, for the compiled OMPL callbacks). The C++ export
(:mod:`learned_constraints.export.cpp`) mirrors ``project_point`` in its ``project()``, and
``tests/test_cpp_export.py`` holds it to the Python routine. This module imports neither numba
nor torch, so that numpy-only users of the batched version do not pay for them.
"""

from __future__ import annotations

RIDGE = 1e-12
"""The ridge of every minimum-norm step ``J^T (J J^T + ridge I)^-1 h``, relative to the squared
Frobenius norm of J: ``ridge = RIDGE ||J||_F^2 = RIDGE trace(J J^T)`` in float64. The numpy step
(:func:`~learned_constraints.newton.batched.gauss_newton_step`), the numba one
(:func:`~learned_constraints.newton.point.min_norm_step`), the torch one
(:func:`~learned_constraints.ecomann.losses.gauss_newton_steps`) and the C++ export all use it, so
that J J^T stays invertible where the rows of J are (nearly) dependent."""

FLOAT32_RIDGE = 1e-5
""":data:`RIDGE` for float32 (the torch training): float32 rounds J J^T to about 1e-7 of its scale,
which a ridge of ``RIDGE`` would not change."""

MAX_HALVINGS = 10
"""How often a step that does not reduce ||h|| is halved before the projection stops."""
