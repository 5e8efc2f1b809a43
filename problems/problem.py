"""A sequential manifold planning problem: bounds, a sequence of manifolds, start, goal, free space.

The robot moves on manifold ``manifolds[0]`` from ``start`` until it reaches ``manifolds[1]``, then
on ``manifolds[1]`` until ``manifolds[2]``, and so on; the last stage ends at ``goal``. Stage i has
its own validity checker, because the free space may change between stages (a grasped object
moves with the hand).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from learned_constraints.exceptions import DimensionMismatch, InvalidOption

from .analytic.base import AnalyticManifold

ValidityFactory = Callable[[], object]
"""Builds a fresh validity checker (``checker(state) -> bool``, ``checker.is_valid(q)``,
``checker.are_valid(Q)``); a factory, so that every solve and every worker process gets its own."""


@dataclass(frozen=True)
class Problem:
    """One planning task.

    Attributes:
        name: Registry name, e.g. ``"hourglass"``.
        lower: Lower bounds of the configuration space, shape (d,).
        upper: Upper bounds, shape (d,).
        manifolds: The ground-truth manifold of each stage, in order.
        start: Start configuration on ``manifolds[0]``, shape (d,).
        goal: Goal configuration on ``manifolds[-1]``, shape (d,).
        validity: One validity-checker factory per stage.
        learnable: Index of the stage whose manifold a learned model may replace.
        dataset: Name of the dataset (``learned-constraints dataset NAME``) that samples it.
        description: One line for humans.
        tolerance: Largest ||h|| at which start and goal count as on their manifolds.
        stage_names: A label per stage (default: the manifolds' names).
        plot: ``plot(problem, plan_result, png_path)`` draws a plan (robots render with MuJoCo);
            ``None`` uses the 3-D matplotlib picture of point problems.
    """

    name: str
    lower: np.ndarray
    upper: np.ndarray
    manifolds: tuple[AnalyticManifold, ...]
    start: np.ndarray
    goal: np.ndarray
    validity: tuple[ValidityFactory, ...]
    learnable: int
    dataset: str
    description: str = ""
    tolerance: float = 1e-6
    stage_names: tuple[str, ...] = field(default=())
    plot: Callable[[Problem, object, str], None] | None = None

    def __post_init__(self) -> None:
        d = len(self.lower)
        for label, vector in (("upper", self.upper), ("start", self.start), ("goal", self.goal)):
            if np.shape(vector) != (d,):
                raise DimensionMismatch(f"Problem '{self.name}': {label} must have shape ({d},).")
        if np.any(np.asarray(self.lower) >= np.asarray(self.upper)):
            raise InvalidOption(f"Problem '{self.name}': every lower bound must be below its upper bound.")
        if not self.manifolds:
            raise InvalidOption(f"Problem '{self.name}' needs at least one manifold.")
        for manifold in self.manifolds:
            if manifold.ambient_dim != d:
                raise DimensionMismatch(
                    f"Problem '{self.name}': manifold {manifold.name} has d={manifold.ambient_dim}, bounds have d={d}."
                )
        if len(self.validity) != len(self.manifolds):
            raise InvalidOption(f"Problem '{self.name}': give one validity checker per stage.")
        if not 0 <= self.learnable < len(self.manifolds):
            raise InvalidOption(f"Problem '{self.name}': learnable must index a stage.")
        if self.stage_names and len(self.stage_names) != len(self.manifolds):
            raise InvalidOption(f"Problem '{self.name}': give one name per stage.")

    @property
    def ambient_dim(self) -> int:
        """d."""
        return len(self.lower)

    @property
    def n_stages(self) -> int:
        """Number of manifolds in the sequence."""
        return len(self.manifolds)

    def names_of_stages(self) -> tuple[str, ...]:
        """A label per stage (its manifold's name unless given)."""
        return self.stage_names or tuple(m.name for m in self.manifolds)

    def with_endpoints(self, start: Sequence[float] | None = None, goal: Sequence[float] | None = None) -> Problem:
        """A copy with another start and/or goal, e.g. for a user's own query."""
        from dataclasses import replace

        return replace(
            self,
            start=self.start if start is None else np.asarray(start, dtype=np.float64),
            goal=self.goal if goal is None else np.asarray(goal, dtype=np.float64),
        )
