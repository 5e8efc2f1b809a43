"""Sliding the transition points of a chain of stage paths along their intersections.

A stage solve ends wherever its planner first reached M_i ∩ M_{i+1}; the chain through those
points is rarely the shortest. Each transition point T_i is moved along the intersection to
shorten the two motions it joins (from the last vertex before it on M_i, to the first vertex
after it on M_{i+1}) by a pattern search along the intersection's tangent directions: a move is
projected back onto the intersection and kept when it shortens the chain, and the step is halved
when no move does. Lengths are estimated from chords projected onto each stage's constraint
(batched, no OMPL call); a kept point must pass OMPL's motion checks into and out of it. The
stage paths are re-simplified by OMPL between rounds, so the vertices next to a transition follow
it. Every step is deterministic: it depends on iteration counts, never on the clock.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from learned_constraints.batched_constraint import BatchedConstraint
from learned_constraints.newton import project_points

from .constraint_stack import StackedConstraint
from .ompl_setup import polyline_length


@dataclass
class StagePath:
    """A stage of a chain: its simplified path and how to check and simplify motions on it.

    Attributes:
        vertices: The simplified path's states, shape (K, d), K >= 1; the first is the stage's
            start, the last its end.
        constraint: The stage's constraint (None: a free stage); a plain ``ob.Constraint`` goes
            through :func:`~learned_constraints.batched_constraint.as_batched_constraint` first.
        check_motion: ``check_motion(a (d,), b (d,))``: whether the motion on the stage's manifold
            from a to b is valid (OMPL's motion validator).
        simplify: ``simplify(vertices (K, d)) -> (K', d)``, the same endpoints.
    """

    vertices: np.ndarray
    constraint: BatchedConstraint | None
    check_motion: Callable[[np.ndarray, np.ndarray], bool]
    simplify: Callable[[np.ndarray], np.ndarray]


def _onto(constraint: BatchedConstraint, points: np.ndarray, tolerance: float, max_iterations: int = 12) -> bool:
    """Move points (N, d) onto ``constraint`` in place by the batched Newton projection, with few
    iterations (a cheap estimate); whether all converged."""
    landed, converged = project_points(constraint.value_and_jacobian, points, tol=tolerance, max_iter=max_iterations)
    points[:] = landed
    return bool(converged.all())


def estimated_length(constraint: BatchedConstraint | None, a: np.ndarray, b: np.ndarray, resolution: float) -> float:
    """Length of the motion from a to b (both (d,)) on ``constraint``: the chord's points every
    ``resolution`` projected onto it; inf if the projection fails."""
    n_steps = max(1, int(np.ceil(np.linalg.norm(b - a) / resolution)))
    points = a + np.linspace(0.0, 1.0, n_steps + 1)[:, None] * (b - a)
    if constraint is not None and n_steps > 1 and not _onto(constraint, points[1:-1], 1e-6):
        return float("inf")
    return polyline_length(points)


def _tangent_basis(stack: StackedConstraint, x: np.ndarray) -> np.ndarray:
    """Orthonormal directions along the intersection at x, shape (m, d), m = d - rank(J)."""
    _, jacobian = stack.value_and_jacobian(x[None])
    _, singular, vt = np.linalg.svd(jacobian[0])
    rank = int(np.sum(singular > 1e-9 * max(singular.max(initial=0.0), 1e-300)))
    return vt[rank:]


def _pattern_search(
    stack: StackedConstraint,
    x: np.ndarray,
    cost: Callable[[np.ndarray], float],
    acceptable: Callable[[np.ndarray], bool],
    step: float,
    min_step: float,
    n_evaluations: int,
) -> tuple[np.ndarray, float]:
    """Move x (d,) along the intersection ``stack`` while that lowers ``cost``: try +-step along each
    tangent direction, keep the first acceptable improvement, halve the step when none improves.
    Returns the point reached and the largest step taken (0: it did not move)."""
    best, evaluations, largest_move = cost(x), 1, 0.0
    while step >= min_step and evaluations < n_evaluations:
        moved = False
        for direction in _tangent_basis(stack, x):
            for sign in (1.0, -1.0):
                trial = x + sign * step * direction
                evaluations += 1
                if not bool(stack.project(trial)):
                    continue
                value = cost(trial)
                if value < best - 1e-9 and acceptable(trial):
                    x, best, moved = trial, value, True
                    largest_move = max(largest_move, step)
                    break
            if moved:
                break
        if not moved:
            step /= 2.0
    return x, largest_move


def slide_transitions(
    stages: Sequence[StagePath],
    movable: Sequence[bool],
    lower: np.ndarray,
    upper: np.ndarray,
    is_valid_transition: Callable[[int, np.ndarray], bool],
    initial_step: float,
    resolution: float,
    n_rounds: int = 12,
    n_evaluations: int = 60,
    tolerance: float = 1e-5,
) -> list[np.ndarray]:
    """Shorten a chain by moving its transition points along their intersections.

    Args:
        stages: The chain's stages, in order; stage i ends where stage i + 1 starts.
        movable: Per transition (len(stages) - 1): whether it lies on an intersection it may slide
            along (False for a stage's own goal configuration).
        lower: Lower bounds, shape (d,).
        upper: Upper bounds, shape (d,).
        is_valid_transition: ``(i, x (d,))``: whether x is valid in both stages i and i + 1.
        initial_step: First step of the pattern search [configuration units].
        resolution: Spacing of the projected chord points that estimate lengths.
        n_rounds: Rounds over all transitions, each followed by re-simplifying the stage paths.
        n_evaluations: Length estimates per transition and round at most.
        tolerance: Stop once a round shortens the estimated chain by less than this fraction.

    Returns:
        The stages' new vertices, one array (K_i, d) per stage.
    """
    paths = [np.array(stage.vertices, dtype=np.float64) for stage in stages]
    stacks = [
        StackedConstraint([c for c in (a.constraint, b.constraint) if c is not None]) if move else None
        for a, b, move in zip(stages[:-1], stages[1:], movable)
    ]
    for stack in stacks:
        if stack is not None:
            stack.setTolerance(1e-9)  # transition points lie on the next manifold to the goal's threshold
    min_step = resolution / 8.0
    steps = [initial_step] * len(stacks)  # where each transition's search starts

    def chain_length() -> float:
        return sum(
            estimated_length(stage.constraint, p[k], p[k + 1], resolution)
            for stage, p in zip(stages, paths)
            for k in range(len(p) - 1)
        )

    length = chain_length()
    for _ in range(n_rounds):
        for i, stack in enumerate(stacks):
            if stack is None or len(paths[i]) < 2 or len(paths[i + 1]) < 2:
                continue
            here, there = stages[i], stages[i + 1]
            a, b = paths[i][-2], paths[i + 1][1]

            def cost(x: np.ndarray, here=here, there=there, a=a, b=b) -> float:
                return estimated_length(here.constraint, a, x, resolution) + estimated_length(
                    there.constraint, x, b, resolution
                )

            def acceptable(x: np.ndarray, i=i, here=here, there=there, a=a, b=b) -> bool:
                return (
                    bool(np.all((x >= lower) & (x <= upper)))
                    and is_valid_transition(i, x)
                    and here.check_motion(a, x)
                    and there.check_motion(x, b)
                )

            x, largest_move = _pattern_search(stack, paths[i][-1], cost, acceptable, steps[i], min_step, n_evaluations)
            steps[i] = min(initial_step, max(2.0 * largest_move, 2.0 * min_step))
            paths[i][-1] = x
            paths[i + 1][0] = x
        paths = [stage.simplify(p) if len(p) > 2 else p for stage, p in zip(stages, paths)]
        previous, length = length, chain_length()
        if previous - length <= tolerance * previous:
            break
    return paths
