"""The goal of an SMP stage: where the next stage's manifold begins.

OMPL's RRT* and RRTConnect grow towards states drawn from a ``GoalSampleableRegion``; this one
draws from a pool of points sampled in advance on M_i ∩ M_{i+1} (on M_{i+1} alone after a free
stage): random points in the bounds (pulled towards a learned constraint's data, where its zeros
are trusted), projected onto the constraints at once without leaving the bounds, kept if they stay
near every learned constraint's data and are valid in both stages' free space. So every reached goal
lies exactly on the manifolds.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import ompl.base as ob

from learned_constraints.batched_constraint import data_support
from learned_constraints.exceptions import InvalidOption

from .constraint_stack import StackedConstraint
from .ompl_setup import write_state


def near_every_data(constraints: Sequence[ob.Constraint | None], X: np.ndarray) -> np.ndarray:
    """Whether each point of X (N, d) lies near the training data of every learned constraint among
    ``constraints`` (None and analytic ones ask nothing; the others through their
    :func:`~learned_constraints.batched_constraint.data_support`), shape (N,) bool: a learned
    constraint's zeros far from its data may be spurious, so no goal or transition point is drawn or
    slid there. Each constraint is asked only about the points the ones before it kept."""
    near = np.ones(len(X), dtype=bool)
    for constraint in constraints:
        if constraint is not None:
            near[near] = data_support(constraint).near_data(X[near])
    return near


def sample_intersection(
    constraints: Sequence[ob.Constraint],
    lower: np.ndarray,
    upper: np.ndarray,
    is_valid: Callable[[np.ndarray], bool],
    n_samples: int,
    rng: np.random.Generator,
    max_rounds: int = 20,
) -> np.ndarray:
    """Valid points on every one of ``constraints`` at once, near the data of every learned one.

    Args:
        constraints: E.g. those of M_i and M_{i+1}: any ``ob.Constraint`` (see
            :class:`~planners.constraint_stack.StackedConstraint`).
        lower: Lower bounds, shape (d,).
        upper: Upper bounds, shape (d,).
        is_valid: Validity of one configuration (both stages' free space).
        n_samples: How many points to return.
        rng: Random source.

    Returns:
        Points, shape (n, d) with n <= n_samples (fewer only if the intersection is hard to hit).
    """
    stack = StackedConstraint(constraints)
    found: list[np.ndarray] = []
    count = 0
    for _ in range(max_rounds):
        X = rng.uniform(lower, upper, size=(4 * n_samples, len(lower)))
        for constraint in constraints:  # a learned constraint's zeros count only near its data
            X = data_support(constraint).toward_data(X)
        # Kept inside the bounds: a free projection lands most starts beyond a joint limit, a bounded
        # one mostly inside. The active set piles some on a limit; those are dropped, as a free
        # projection rarely ends there.
        X, converged = stack.project_points(X, bounds=(lower, upper))
        usable = converged & np.all(((X > lower) & (X < upper)) | (lower == upper), axis=1)
        usable[usable] = near_every_data(constraints, X[usable])
        for x in X[usable]:
            if is_valid(x):
                found.append(x)
                count += 1
                if count >= n_samples:
                    return np.array(found)
    return np.array(found).reshape(-1, len(lower))


class IntersectionGoal(ob.GoalSampleableRegion):
    """Reached when ||h_next(q)|| <= threshold; samples from a pool of intersection points.

    Args:
        space_information: The stage's constrained space information.
        following: Constraint of the next manifold.
        pool: Points on the intersection, shape (n, d), n >= 1.
        threshold: Largest ||h_next|| that counts as on the next manifold.
        rng: Random source for drawing from the pool.
    """

    def __init__(
        self,
        space_information: ob.SpaceInformation,
        following: ob.Constraint,
        pool: np.ndarray,
        threshold: float,
        rng: np.random.Generator,
    ) -> None:
        super().__init__(space_information)
        if len(pool) == 0:
            raise InvalidOption("IntersectionGoal needs at least one point on the intersection.")
        self.setThreshold(float(threshold))
        self.following = following
        self.pool = np.ascontiguousarray(pool, dtype=np.float64)
        self.rng = rng
        self._dim = self.pool.shape[1]
        self._value = np.zeros(int(following.getCoDimension()))

    def distanceGoal(self, state) -> float:
        x = np.fromiter((state[i] for i in range(self._dim)), dtype=np.float64, count=self._dim)
        self.following.function(x, self._value)
        return float(np.linalg.norm(self._value))

    def sampleGoal(self, state) -> None:
        write_state(state, self.pool[self.rng.integers(len(self.pool))])

    def maxSampleCount(self) -> int:
        return int(len(self.pool))

    def couldSample(self) -> bool:
        return True
